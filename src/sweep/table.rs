//! The rows of a sweep: `sweep.csv` (grid values, seed, every metric, each requirement's
//! pass/fail) and the verdict table printed at the end.

use std::fmt::Write as _;

use super::Axis;
use crate::requirements::{Check, DEFAULT_PASS_RATE, Relation, wilson_interval};
use rcdpr_core::metrics::Metrics;

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// It finished and was judged.
    Ok,
    /// It (or its feedforward-only run) failed: why.
    Failed(String),
}

/// One grid run.
#[derive(Clone, Debug)]
pub struct Row {
    /// The value index on each axis.
    pub point: Vec<usize>,
    /// Its seed.
    pub seed: u64,
    /// Its directory name.
    pub name: String,
    /// How it ended.
    pub status: RunStatus,
    /// Its metrics.
    pub metrics: Option<Metrics>,
    /// The directory of its feedforward-only run, if judged against one.
    pub ff_only_name: Option<String>,
    /// That run's metrics.
    pub ff_only: Option<Metrics>,
    /// Its requirements, judged.
    pub checks: Vec<Check>,
    /// The share of runs each check must pass for the design to hold
    /// (`[requirements] pass_rate`).
    pub pass_rate: f64,
}

/// A check over a set of runs: met in how many of how many judged by it, the pass rate, its
/// 95 % Wilson interval, and whether it holds (rate ≥ the runs' `pass_rate`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rate {
    /// Runs that met it.
    pub met: usize,
    /// Runs judged by it (a failed run counts as judged and not met).
    pub n: usize,
    /// `met / n`.
    pub rate: f64,
    /// The 95 % Wilson score interval of the rate.
    pub interval: (f64, f64),
    /// `rate ≥ pass_rate`.
    pub holds: bool,
}

impl Rate {
    /// `met` of `n` against `pass_rate`.
    pub fn of(met: usize, n: usize, pass_rate: f64) -> Rate {
        let rate = if n == 0 { 0.0 } else { met as f64 / n as f64 };
        Rate { met, n, rate, interval: wilson_interval(met, n), holds: n > 0 && rate >= pass_rate }
    }
    /// As printed: `92.3 % [66.7–98.6]`.
    pub fn text(&self) -> String {
        format!("{:.1} % [{:.1}–{:.1}]", 100.0 * self.rate, 100.0 * self.interval.0, 100.0 * self.interval.1)
    }
}

impl Row {
    /// Every requirement held (a failed run holds none).
    pub fn all_met(&self) -> bool {
        self.status == RunStatus::Ok && self.checks.iter().all(|c| c.ok)
    }
    /// The checks not met.
    pub fn unmet(&self) -> usize {
        self.checks.iter().filter(|c| !c.ok).count()
    }
}

/// A sweep's rows with its axes.
#[derive(Clone, Debug)]
pub struct Table {
    /// The grid axes.
    pub axes: Vec<Axis>,
    /// One row per run.
    pub rows: Vec<Row>,
}

/// `metrics.json` flattened to `(column, value)`: the top-level numbers, each failure's
/// fields as `<cable>.<field>`; `stretches`, `timing`, `unavailable`, `impairments` and
/// `fault` left out (they are
/// in the run's `metrics.json`). `null` is the empty string.
pub fn flatten(m: &Metrics) -> Vec<(String, String)> {
    let v = serde_json::to_value(m).unwrap_or_default();
    let mut out = Vec::new();
    let text = |v: &serde_json::Value| match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let Some(obj) = v.as_object() else { return out };
    for (k, v) in obj {
        match k.as_str() {
            "stretches" | "timing" | "unavailable" | "impairments" | "fault" => {}
            "failures" => {
                for f in v.as_array().into_iter().flatten() {
                    let cable = f.get("cable").and_then(|c| c.as_str()).unwrap_or("?");
                    for (fk, fv) in f.as_object().into_iter().flatten().filter(|(fk, _)| *fk != "cable") {
                        out.push((format!("{cable}.{fk}"), text(fv)));
                    }
                }
            }
            _ => out.push((k.clone(), text(v))),
        }
    }
    out
}

/// A CSV field, quoted when it must be.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// Columns in order of first appearance over the rows.
fn union(lists: impl Iterator<Item = Vec<String>>) -> Vec<String> {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for l in lists {
        for c in l {
            if seen.insert(c.clone()) {
                out.push(c);
            }
        }
    }
    out
}

/// `s` padded on the right to `n` characters (the verdict's columns).
fn pad(s: &str, n: usize) -> String {
    format!("{s}{}", " ".repeat(n.saturating_sub(s.chars().count())))
}

/// `s` padded on the left to `n` characters.
fn lpad(s: &str, n: usize) -> String {
    format!("{}{s}", " ".repeat(n.saturating_sub(s.chars().count())))
}

/// Without a grid, up to this many seeds get a column each in the verdict; more, a summary.
const SEED_COLUMNS: usize = 12;
/// How many seeds the many-seed summary lists where a requirement was not met.
const UNMET_SEEDS_LISTED: usize = 12;

impl Table {
    /// The requirement ids over every row, in order of first appearance (the columns of
    /// `sweep.csv`: each run judged against its own bound).
    pub fn requirement_ids(&self) -> Vec<String> {
        union(self.rows.iter().map(|r| r.checks.iter().map(|c| c.id.clone()).collect()))
    }

    /// The requirements as worded with their bounds, in order of first appearance: one
    /// line of the verdict each (a grid that changes a bound, e.g. over the noise, gives
    /// one line per bound).
    pub fn requirement_labels(&self) -> Vec<String> {
        union(self.rows.iter().map(|r| r.checks.iter().map(|c| c.what.clone()).collect()))
    }

    /// `sweep.csv`: a header, then one line per row.
    pub fn to_csv(&self) -> String {
        let metric_cols =
            union(self.rows.iter().map(|r| {
                r.metrics.as_ref().map(|m| flatten(m).into_iter().map(|(k, _)| k).collect()).unwrap_or_default()
            }));
        let ff_cols =
            union(self.rows.iter().map(|r| {
                r.ff_only.as_ref().map(|m| flatten(m).into_iter().map(|(k, _)| k).collect()).unwrap_or_default()
            }));
        let reqs = self.requirement_ids();
        let mut header: Vec<String> = self.axes.iter().map(|a| a.column.clone()).collect();
        header.extend(["seed", "run", "status"].map(String::from));
        // `seed` is in metrics.json too: one column of a name.
        let metric_cols: Vec<String> = metric_cols.into_iter().filter(|c| !header.contains(c)).collect();
        header.extend(metric_cols.iter().cloned());
        header.push("ff_only.run".into());
        header.extend(ff_cols.iter().map(|c| format!("ff_only.{c}")));
        header.extend(reqs.iter().map(|id| format!("req.{id}")));
        header.push("all_met".into());
        let mut s = header.iter().map(|h| field(h)).collect::<Vec<_>>().join(",");
        s.push('\n');
        for r in &self.rows {
            let mut line: Vec<String> =
                self.axes.iter().zip(&r.point).map(|(a, &v)| a.values[v].label.clone()).collect();
            line.push(r.seed.to_string());
            line.push(r.name.clone());
            line.push(match &r.status {
                RunStatus::Ok => "ok".into(),
                RunStatus::Failed(e) => format!("failed: {e}"),
            });
            let lookup = |m: &Option<Metrics>, cols: &[String]| -> Vec<String> {
                let flat = m.as_ref().map(flatten).unwrap_or_default();
                cols.iter()
                    .map(|c| flat.iter().find(|(k, _)| k == c).map(|(_, v)| v.clone()).unwrap_or_default())
                    .collect()
            };
            line.extend(lookup(&r.metrics, &metric_cols));
            line.push(r.ff_only_name.clone().unwrap_or_default());
            line.extend(lookup(&r.ff_only, &ff_cols));
            for id in &reqs {
                line.push(match r.checks.iter().find(|c| c.id == *id) {
                    Some(c) if c.ok => "pass".into(),
                    Some(_) => "fail".into(),
                    None if r.status != RunStatus::Ok => "fail".into(),
                    None => String::new(),
                });
            }
            line.push(r.all_met().to_string());
            s.push_str(&line.iter().map(|f| field(f)).collect::<Vec<_>>().join(","));
            s.push('\n');
        }
        s
    }

    /// At grid point `p`, how many runs met the requirement worded `what`, of how many
    /// judged by it (a failed run counts as judged and not met); `None` if none was.
    pub fn met_at(&self, p: &[usize], what: &str) -> Option<(usize, usize)> {
        let rows: Vec<&Row> = self.rows.iter().filter(|r| r.point == p).collect();
        let failed = rows.iter().filter(|r| r.status != RunStatus::Ok).count();
        let judged: Vec<bool> =
            rows.iter().filter_map(|r| r.checks.iter().find(|c| c.what == what).map(|c| c.ok)).collect();
        if judged.is_empty() {
            return None;
        }
        Some((judged.iter().filter(|ok| **ok).count(), judged.len() + failed))
    }

    /// At grid point `p`, the rate of the requirement worded `what` ([`Table::met_at`]) against
    /// the point's `pass_rate`.
    pub fn rate_at(&self, p: &[usize], what: &str) -> Option<Rate> {
        let pass_rate = self.rows.iter().find(|r| r.point == p).map_or(DEFAULT_PASS_RATE, |r| r.pass_rate);
        self.met_at(p, what).map(|(met, n)| Rate::of(met, n, pass_rate))
    }

    /// At grid point `p`, the requirements whose rate is below the pass rate (empty: the
    /// design holds there).
    pub fn not_holding_at(&self, p: &[usize]) -> Vec<String> {
        self.requirement_labels().into_iter().filter(|w| self.rate_at(p, w).is_some_and(|r| !r.holds)).collect()
    }

    /// The line saying whether the design holds at `p` over its seeds.
    fn holds_line(&self, p: &[usize], label: &str) -> String {
        let pass_rate = self.rows.iter().find(|r| r.point == p).map_or(DEFAULT_PASS_RATE, |r| r.pass_rate);
        let below = self.not_holding_at(p);
        let verdict =
            if below.is_empty() { "holds".to_string() } else { format!("does not hold: {}", below.join("; ")) };
        format!("{label}every check's pass rate ≥ {:.0} %: {verdict}", 100.0 * pass_rate)
    }

    /// The distinct grid points of the rows, in row order.
    pub fn points(&self) -> Vec<Vec<usize>> {
        let mut pts: Vec<Vec<usize>> = Vec::new();
        for r in &self.rows {
            if !pts.contains(&r.point) {
                pts.push(r.point.clone());
            }
        }
        pts
    }

    /// A grid point as printed: `key=value` joined by commas (`all` without a grid).
    pub fn point_label(&self, p: &[usize]) -> String {
        if self.axes.is_empty() {
            return "all".into();
        }
        self.axes
            .iter()
            .zip(p)
            .map(|(a, &v)| format!("{}={}", a.column, a.values[v].label))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// Without a grid and more than [`SEED_COLUMNS`] seeds, one line per requirement instead
    /// of a column per seed: met in how many, the median and the worst value with its seed,
    /// and the seeds where it was not met (the first [`UNMET_SEEDS_LISTED`]).
    fn seed_summary(&self, reqs: &[String], w: usize) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}{}{}{}{}{}  not met in seeds",
            pad(&format!("requirement ({} seeds)", self.rows.len()), w),
            lpad("met", 9),
            lpad("rate [95 % interval]", 24),
            lpad("median", 10),
            lpad("worst", 10),
            lpad("(seed)", 8)
        );
        for what in reqs {
            let checks: Vec<(u64, &Check)> = self
                .rows
                .iter()
                .filter_map(|r| r.checks.iter().find(|c| c.what == *what).map(|c| (r.seed, c)))
                .collect();
            let met = checks.iter().filter(|(_, c)| c.ok).count();
            let unmet: Vec<String> = checks.iter().filter(|(_, c)| !c.ok).map(|(seed, _)| seed.to_string()).collect();
            // Worst: the largest value of an upper bound, the smallest of a lower bound; a
            // value that never happened (`None`) is worse than any.
            let relation = checks.first().map(|(_, c)| c.relation);
            let key = |c: &Check| -> f64 {
                match (c.value.filter(|v| v.is_finite()), relation) {
                    (None, _) => f64::INFINITY,
                    (Some(v), Some(Relation::AtLeast)) => -v,
                    (Some(v), _) => v,
                }
            };
            let worst = checks.iter().rev().max_by(|a, b| key(a.1).total_cmp(&key(b.1)));
            let mut values: Vec<f64> = checks.iter().filter_map(|(_, c)| c.value.filter(|v| v.is_finite())).collect();
            values.sort_by(f64::total_cmp);
            let unit = checks.first().map_or(1.0, |(_, c)| c.unit.1);
            let median = match (relation, values.len()) {
                (Some(Relation::Holds), _) | (_, 0) => "—".to_string(),
                (_, n) => format!(
                    "{:.3}",
                    if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) } * unit
                ),
            };
            let (worst_text, worst_seed) =
                worst.map_or(("—".into(), String::new()), |(seed, c)| (c.value_text(), format!("({seed})")));
            let listed = unmet.iter().take(UNMET_SEEDS_LISTED).cloned().collect::<Vec<_>>().join(",");
            let more =
                if unmet.len() > UNMET_SEEDS_LISTED { format!(" … ({} in all)", unmet.len()) } else { String::new() };
            let rate = self.rate_at(&[], what).map_or("—".into(), |r| r.text());
            let _ = writeln!(
                s,
                "{}{}{}{}{}{}  {listed}{more}",
                pad(what, w),
                lpad(&format!("{met}/{}{}", checks.len(), if met == checks.len() { " " } else { "*" }), 9),
                lpad(&rate, 24),
                lpad(&median, 10),
                lpad(&worst_text, 10),
                lpad(&worst_seed, 8)
            );
        }
        s
    }

    /// The verdict table: each requirement against each grid point, met in how many seeds
    /// (`*` when not in all); without a grid, each seed's value (`*` = not met), or for
    /// more than `SEED_COLUMNS` (12) seeds a summary line per requirement. Then the failed runs
    /// and the totals.
    pub fn verdict(&self) -> String {
        let mut s = String::new();
        let reqs = self.requirement_labels();
        const SEED_HEAD: &str = "requirement (value per seed, * = not met)";
        let w = reqs.iter().map(|w| w.chars().count()).max().unwrap_or(10).max(SEED_HEAD.len()) + 2;
        if self.axes.is_empty() && self.rows.len() > SEED_COLUMNS {
            s.push_str(&self.seed_summary(&reqs, w));
        } else if self.axes.is_empty() {
            let _ = write!(s, "{}", pad(SEED_HEAD, w));
            for r in &self.rows {
                let _ = write!(s, "{}", lpad(&format!("seed {}", r.seed), 10));
            }
            let _ = writeln!(s, "{}", lpad("met", 8));
            for what in &reqs {
                let _ = write!(s, "{}", pad(what, w));
                let (mut met, mut judged) = (0, 0);
                for r in &self.rows {
                    let cell = match r.checks.iter().find(|c| c.what == *what) {
                        Some(c) => {
                            met += usize::from(c.ok);
                            judged += 1;
                            format!("{}{}", c.value_text(), if c.ok { " " } else { "*" })
                        }
                        None => "— ".into(),
                    };
                    let _ = write!(s, "{}", lpad(&cell, 10));
                }
                let _ = writeln!(s, "{}", lpad(&format!("{met}/{judged}"), 8));
                // A comparison's bound differs per run (the feedforward-only run's value).
                fn below<'r>(r: &'r Row, what: &str) -> Option<&'r Check> {
                    r.checks.iter().find(|c| c.what == what && c.relation == Relation::Below)
                }
                if self.rows.iter().any(|r| below(r, what).is_some()) {
                    let _ = write!(s, "{}", pad("  the FF-only run's", w));
                    for r in &self.rows {
                        let cell = below(r, what).map_or("—".into(), |c| {
                            if c.bound.is_finite() { format!("{:.3} ", c.bound * c.unit.1) } else { "never ".into() }
                        });
                        let _ = write!(s, "{}", lpad(&cell, 10));
                    }
                    s.push('\n');
                }
            }
        } else {
            let pts = self.points();
            let labels: Vec<String> = pts.iter().map(|p| self.point_label(p)).collect();
            let _ =
                writeln!(s, "grid points (runs meeting it / runs judged by it, * = not all; — = not judged there):");
            for (i, l) in labels.iter().enumerate() {
                let _ = writeln!(s, "  [{}] {l}", i + 1);
            }
            let _ = write!(s, "{}", pad("requirement", w));
            for i in 0..pts.len() {
                let _ = write!(s, "{}", lpad(&format!("[{}]", i + 1), 9));
            }
            s.push('\n');
            for what in &reqs {
                let _ = write!(s, "{}", pad(what, w));
                for p in &pts {
                    let cell = match self.met_at(p, what) {
                        Some((met, n)) => format!("{met}/{n}{}", if met == n { " " } else { "*" }),
                        None => "— ".into(),
                    };
                    let _ = write!(s, "{}", lpad(&cell, 9));
                }
                s.push('\n');
            }
            for (i, p) in pts.iter().enumerate() {
                let _ = writeln!(s, "{}", self.holds_line(p, &format!("[{}] ", i + 1)));
            }
        }
        if self.axes.is_empty() && !self.rows.is_empty() {
            let _ = writeln!(s, "{}", self.holds_line(&[], &format!("over {} seeds, ", self.rows.len())));
        }
        for r in &self.rows {
            if let RunStatus::Failed(e) = &r.status {
                let _ = writeln!(s, "run {} failed: {e}", r.name);
            }
        }
        let all = self.rows.iter().filter(|r| r.all_met()).count();
        let unmet: usize = self.rows.iter().map(|r| r.unmet()).sum();
        let _ = writeln!(
            s,
            "{all} of {} runs met every requirement; {unmet} requirement checks not met{}",
            self.rows.len(),
            if self.rows.iter().any(|r| r.status != RunStatus::Ok) { " (failed runs count as not met)" } else { "" }
        );
        s
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::requirements::{Requirements, judge};
    use crate::sweep::{AxisValue, parse_grid};
    use rcdpr_core::metrics::{FailureMetrics, Judgement};

    /// A plausible paper-seed `metrics.json` (cross-track rms 0.9 mm × `scale`).
    pub(crate) fn metrics(scale: u32) -> Metrics {
        let s = f64::from(scale);
        Metrics {
            scenario: "paper".into(),
            seed: 1,
            clock: "lockstep".into(),
            noise_scale: 1.0,
            sim_time_s: 150.0,
            wall_time_s: 1.3,
            realtime_factor: 115.0,
            judgement: Judgement {
                failures: vec![FailureMetrics {
                    cable: "A".into(),
                    at_s: 40.0,
                    at_path_m: None,
                    mode: 2,
                    detected_at_s: Some(40.08),
                    detection_delay_s: Some(0.08),
                    recovery_time_s: Some(4.0 * s),
                    rejoin_offset_m: None,
                    post_failure_max_cross_track_m: 0.048,
                }],
                wrong_mode_fraction: 0.0,
                cross_track_rms_m: 0.0009 * s,
                cross_track_max_m: 0.003,
                cross_track_smoothed_max_m: 0.0015,
                speed_rms_error_mps: 0.0013,
                min_tension_healthy_n: 0.44,
                estimation_rms_m: 0.0006,
                path_completed: true,
                completion_time_s: Some(121.0),
                stretches: vec![],
            },
            timing: None,
            unavailable: Default::default(),
            impairments: None,
            fault: None,
        }
    }

    pub(crate) fn row(axes: &[Axis], point: Vec<usize>, seed: u64, m: Metrics) -> Row {
        let req = Requirements::defaults(1.0, 0.01);
        let mut ff = metrics(3);
        ff.judgement.failures[0].rejoin_offset_m = Some(0.01);
        let checks = judge(&req, &m, Some(&ff));
        let parts: Vec<(String, String)> = axes
            .iter()
            .zip(&point)
            .map(|(a, &v)| (a.column.clone(), a.values[v].label.clone()))
            .chain([("seed".to_string(), seed.to_string())])
            .collect();
        Row {
            point,
            seed,
            name: crate::sweep::run_name(&parts),
            status: RunStatus::Ok,
            metrics: Some(m),
            ff_only_name: Some("ff".into()),
            ff_only: Some(ff),
            checks,
            pass_rate: req.pass_rate,
        }
    }

    #[test]
    fn csv_has_grid_values_seed_every_metric_and_each_requirement() {
        let axes = vec![parse_grid("model.noise_scale=0.5,1").unwrap()];
        let mut m = metrics(1);
        m.judgement.failures[0].rejoin_offset_m = Some(0.001);
        let mut t = Table {
            axes: axes.clone(),
            rows: vec![row(&axes, vec![0], 1, m.clone()), row(&axes, vec![1], 2, metrics(3))],
        };
        t.rows.push(Row {
            status: RunStatus::Failed("exit status: 101: panicked, at x, y".into()),
            metrics: None,
            ff_only: None,
            checks: vec![],
            ..row(&axes, vec![1], 3, m)
        });
        let csv = t.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        let header: Vec<&str> = lines[0].split(',').collect();
        for (i, h) in header.iter().enumerate() {
            assert!(!header[..i].contains(h), "column {h} twice");
        }
        for col in [
            "model.noise_scale",
            "seed",
            "run",
            "status",
            "A.detection_delay_s",
            "A.rejoin_offset_m",
            "sim_time_s",
            "cross_track_rms_m",
            "path_completed",
            "ff_only.run",
            "ff_only.cross_track_rms_m",
            "req.A.detection_delay_s",
            "req.A.ff_only.recovery_time_s",
            "req.ff_only.cross_track_rms_ratio",
            "all_met",
        ] {
            assert!(header.contains(&col), "no column {col} in {header:?}");
        }
        let cell = |line: usize, col: &str| -> String {
            let i = header.iter().position(|h| *h == col).unwrap();
            split_csv(lines[line])[i].clone()
        };
        assert_eq!(cell(1, "model.noise_scale"), "0.5");
        assert_eq!(cell(1, "run"), "model.noise_scale=0.5,seed=1");
        assert_eq!(cell(1, "A.rejoin_offset_m"), "0.001");
        assert_eq!(cell(1, "cross_track_rms_m"), "0.0009");
        assert_eq!(cell(1, "all_met"), "true");
        // Seed 2: recovery 12 s (> 10 s, and not faster than FF-only's 12 s), rejoin never.
        assert_eq!(cell(2, "A.rejoin_offset_m"), "");
        assert_eq!(cell(2, "req.A.recovery_time_s"), "fail");
        assert_eq!(cell(2, "req.A.detection_delay_s"), "pass");
        assert_eq!(cell(2, "all_met"), "false");
        assert_eq!(cell(3, "status"), "failed: exit status: 101: panicked, at x, y");
        assert_eq!(cell(3, "req.path_completed"), "fail");
        assert_eq!(cell(3, "cross_track_rms_m"), "");
        let v = t.verdict();
        assert!(v.contains("[2] model.noise_scale=1"), "{v}");
        assert!(v.contains("1 of 3 runs met every requirement"), "{v}");
        assert!(v.contains("run model.noise_scale=1,seed=3 failed"), "{v}");
    }

    #[test]
    fn verdict_without_grid_lists_each_seeds_value() {
        let mut good = metrics(1);
        good.judgement.failures[0].rejoin_offset_m = Some(0.00072);
        let t = Table { axes: vec![], rows: vec![row(&[], vec![], 1, good.clone()), row(&[], vec![], 2, good)] };
        let v = t.verdict();
        let line = v.lines().find(|l| l.starts_with("A rejoin ≤ 20 mm")).expect(&v);
        assert!(line.contains("0.720") && line.ends_with("2/2"), "{line}");
        assert!(v.contains("2 of 2 runs met every requirement; 0 requirement checks not met"), "{v}");
        let i = v.lines().position(|l| l.starts_with("A recovers faster than FF-only")).expect(&v);
        let ff = v.lines().nth(i + 1).unwrap();
        assert!(ff.starts_with("  the FF-only run's") && ff.contains("12.000"), "{ff}");
    }

    #[test]
    fn verdict_of_many_seeds_summarises_each_requirement() {
        let rows = (1..=13)
            .map(|seed| {
                let mut m = metrics(1);
                m.judgement.failures[0].rejoin_offset_m = Some(if seed == 7 { 0.030 } else { 0.001 * seed as f64 });
                row(&[], vec![], seed, m)
            })
            .collect();
        let v = Table { axes: vec![], rows }.verdict();
        assert!(v.starts_with("requirement (13 seeds)"), "{v}");
        assert!(!v.contains("seed 13"), "no column per seed: {v}");
        let line = v.lines().find(|l| l.starts_with("A rejoin ≤ 20 mm")).expect(&v);
        // 1..13 mm with 30 for 7: sorted 1..6, 8..13, 30; the median (7th) is 8 mm.
        assert!(
            line.contains("12/13*") && line.contains("8.000") && line.contains("30.000") && line.contains("(7)"),
            "{line}"
        );
        assert!(line.trim_end().ends_with(" 7"), "the seed not met is listed: {line}");
        assert!(
            v.contains(
                "A detection ≤ 0.3 s                           13/13     100.0 % [77.2–100.0]     0.080     0.080     (1)"
            ),
            "ties name the first seed: {v}"
        );
    }

    #[test]
    fn wilson_intervals_are_the_known_ones() {
        use crate::requirements::wilson_interval;
        let close = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 5e-5 && (a.1 - b.1).abs() < 5e-5;
        // Wilson's score interval at 95 % (z = 1.96): the textbook values.
        assert!(close(wilson_interval(5, 10), (0.2366, 0.7634)), "{:?}", wilson_interval(5, 10));
        assert!(close(wilson_interval(10, 10), (0.7225, 1.0)), "{:?}", wilson_interval(10, 10));
        assert!(close(wilson_interval(0, 10), (0.0, 0.2775)), "{:?}", wilson_interval(0, 10));
        assert!(close(wilson_interval(19, 20), (0.7639, 0.9911)), "{:?}", wilson_interval(19, 20));
        assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
    }

    /// 20 seeds; the rejoin after A missed in `missed` of them.
    fn twenty_seeds(missed: u64) -> Table {
        let rows = (1..=20)
            .map(|seed| {
                let mut m = metrics(1);
                m.judgement.failures[0].rejoin_offset_m = Some(if seed <= missed { 0.030 } else { 0.001 });
                row(&[], vec![], seed, m)
            })
            .collect();
        Table { axes: vec![], rows }
    }

    #[test]
    fn a_check_holds_when_its_pass_rate_reaches_the_pass_rate() {
        const REJOIN: &str = "A rejoin ≤ 20 mm";
        // 19 of 20 = 95 %: holds at the default 0.95; 18 of 20 = 90 %: does not.
        let t = twenty_seeds(1);
        let r = t.rate_at(&[], REJOIN).expect("judged");
        assert_eq!((r.met, r.n), (19, 20));
        assert!((r.rate - 0.95).abs() < 1e-12 && r.holds, "{r:?}");
        assert!(t.not_holding_at(&[]).is_empty(), "{:?}", t.not_holding_at(&[]));
        let v = t.verdict();
        assert!(v.contains("over 20 seeds, every check's pass rate ≥ 95 %: holds"), "{v}");
        let line = v.lines().find(|l| l.starts_with(REJOIN)).expect(&v);
        assert!(line.contains("19/20*") && line.contains("95.0 % [76.4–99.1]"), "{line}");

        let t = twenty_seeds(2);
        let r = t.rate_at(&[], REJOIN).expect("judged");
        assert_eq!((r.met, r.n, r.holds), (18, 20, false));
        // (the 30 mm rejoins are not closer than the FF-only run's 10 mm either)
        assert!(t.not_holding_at(&[]).contains(&REJOIN.to_string()), "{:?}", t.not_holding_at(&[]));
        assert!(t.verdict().contains(&format!("every check's pass rate ≥ 95 %: does not hold: {REJOIN}")));

        // A stricter pass rate: 19 of 20 no longer holds.
        let mut t = twenty_seeds(1);
        t.rows.iter_mut().for_each(|r| r.pass_rate = 1.0);
        assert!(!t.rate_at(&[], REJOIN).expect("judged").holds);
    }

    /// Split one CSV line (quoted fields as `field` writes them).
    pub(crate) fn split_csv(line: &str) -> Vec<String> {
        let (mut out, mut cur, mut q, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
        while let Some(c) = chars.next() {
            match c {
                '"' if q && chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                '"' => q = !q,
                ',' if !q => out.push(std::mem::take(&mut cur)),
                c => cur.push(c),
            }
        }
        out.push(cur);
        out
    }

    #[test]
    fn axis_value_labels_drop_quotes() {
        assert_eq!(AxisValue::of(" \"none\" ").label, "none");
        assert_eq!(AxisValue::of(" \"none\" ").set, "\"none\"");
    }
}
