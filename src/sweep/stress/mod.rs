//! `rcdpr stress`: a sweep over channel impairments and controller designs, whose verdict
//! is, per design, the largest impairment at which it held: every check's pass rate over
//! the seeds at least `[requirements] pass_rate` (default 95 %, [`crate::requirements`]),
//! there and at every smaller one.
//!
//! `--set` cannot create an `[[impairment]]` entry, so the stress test writes the scenario
//! it sweeps: the given file's text with one `[[impairment]]` table appended (its values
//! the first of each list; `plant.fmu` made absolute, since the copy lives in `--out`), as
//! `<out>/<scenario stem>.toml`. The grid then sets that entry's keys
//! (`impairment[k].delay_ms`, `….jitter_ms`, `….drop_prob`) and
//! `controller.delay_compensation` per design: `paper` = `"none"`, `predict` = `"predict"`.
//!
//! The verdict is read along the *primary* impairment axis — the delay, or the jitter when
//! one delay is given, or the drop probability when one of each: for each design (and each
//! combination of the other impairment values) the largest value such that every run at
//! that value and at every smaller listed value met every requirement.

mod paired;
mod spec;
mod verdict;

use crate::sweep::table::Table;
pub use paired::{Paired, paired_changes};
pub use spec::{DESIGNS, CHANNELS, JITTERS, StressSpec, parse_designs, parse_numbers};
pub use verdict::{Line, lines, primary, run_figures};

/// The verdict as text: per design, the largest impairment at which it held (every check's
/// pass rate ≥ `[requirements] pass_rate`, and at every smaller one), the unmet checks at
/// every value, then the paired changes against the smallest impairment.
pub fn verdict(t: &Table) -> String {
    let mut s = verdict::held_text(t);
    s.push_str(&paired::paired_text(t));
    s
}
