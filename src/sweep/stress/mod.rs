//! `rcdpr stress`: a sweep over channel impairments, the channels they act on and the
//! controller designs, whose verdict is, per design and channel, the largest impairment at
//! which it held: every check's pass rate over the seeds at least `[requirements]
//! pass_rate` (default 95 %, [`crate::requirements`]), there and at every smaller one.
//!
//! The channels (`--channel`, a list) are the links of the loop — `measurement` (plant →
//! estimator), `estimate` (estimator → controller), `command` (controller → plant) — and
//! `all`, the impairment split over the three so that the chain as a whole sees it: the
//! delay and the jitter in whole milliseconds when the total is whole, the remainder to the
//! earlier links in the order measurement, estimate, command (20 ms → 7/7/6, 5 → 2/2/1),
//! in thirds otherwise; the drop probability per link `1 − (1 − p)^(1/3)`, so that a
//! sample's chain is lost with probability `p`; the decimation on the first link
//! ([`Channel::share`]). The channel is an axis of the grid like the design: a column of
//! `stress.csv`, a verdict line per design and channel.
//!
//! `--set` cannot create an `[[impairment]]` entry, so the stress test writes the scenario
//! it sweeps: the given file's text with one `[[impairment]]` table appended per link the
//! channels touch, in chain order, each impairing nothing (`plant.fmu` made absolute, since
//! the copy lives in `--out`), as `<out>/<scenario stem>.toml`; a link the file impairs
//! already is refused. Each grid point then sets `controller.delay_compensation` (`paper` =
//! `"none"`, `predict` = `"predict"`) and every value of every appended entry: its share of
//! the point's impairment, or zero on a link the point's channel does not touch
//! ([`StressSpec::point_sets`], given to [`crate::sweep::Plan::with_point_sets`]). So every
//! channel at zero impairment is one configuration, run once and shared by their rows.
//!
//! The verdict is read along the *primary* impairment axis — the delay, or the jitter when
//! one delay is given, or the drop probability when one of each: for each design on each
//! channel (and each combination of the other impairment values) the largest value such
//! that the design held at that value and at every smaller listed value. The paired change
//! of each judged metric is against the same design's run on the same channel with the
//! same seed at the smallest value.

mod channel;
mod paired;
mod spec;
mod verdict;

use crate::sweep::table::Table;
pub use channel::{CHANNELS, Channel, LINKS, Share, parse_channels, split_drop, split_ms};
pub use paired::{Paired, paired_changes};
pub use spec::{DESIGNS, JITTERS, StressSpec, StressSweep, parse_designs, parse_numbers};
pub use verdict::{Line, line_name, lines, on_line, primary, run_figures};

/// The verdict as text: per design and channel, the largest impairment at which it held
/// (every check's pass rate ≥ `[requirements] pass_rate`, and at every smaller one), the
/// unmet checks at every value, then the paired changes against the smallest impairment.
pub fn verdict(t: &Table) -> String {
    let mut s = verdict::held_text(t);
    s.push_str(&paired::paired_text(t));
    s
}
