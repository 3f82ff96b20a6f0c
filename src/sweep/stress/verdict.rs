//! The stress verdict: per design and channel, the largest impairment along the primary
//! axis at which it held there and at every smaller value; and the figures' numbers of a
//! run.

use std::fmt::Write as _;

use crate::sweep::table::{Row, RunStatus, Table};

/// Axis indices of a stress table ([`super::StressSpec::axes`]): design, channel, then the
/// impairments (delay, jitter, drop).
pub(super) const DESIGN: usize = 0;
const CHANNEL: usize = 1;
const IMPAIRMENTS: [usize; 3] = [2, 3, 4];

/// The primary impairment axis: the first with more than one value (delay if none).
pub fn primary(t: &Table) -> usize {
    IMPAIRMENTS.into_iter().find(|&a| t.axes.get(a).is_some_and(|x| x.values.len() > 1)).unwrap_or(IMPAIRMENTS[0])
}

/// One line of the stress verdict: a design on a channel at a combination of the other
/// impairments.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// The design's value index.
    pub design: usize,
    /// The value index of every axis but the design and the primary (those are
    /// `usize::MAX`): the channel's, and the other impairments'.
    pub rest: Vec<usize>,
    /// The primary axis values in order, with the checks not met there (over every seed;
    /// a failed run counts one), the runs, and whether the design holds there (every
    /// check's pass rate over the seeds ≥ `[requirements] pass_rate`).
    pub points: Vec<(usize, usize, usize, bool)>,
    /// The largest primary value index up to which the design held at every value (`None`:
    /// not even at the smallest).
    pub held_up_to: Option<usize>,
}

/// The verdict lines of a stress table.
pub fn lines(t: &Table) -> Vec<Line> {
    let p = primary(t);
    let mut out: Vec<Line> = Vec::new();
    for r in &t.rows {
        let mut rest = r.point.clone();
        rest[DESIGN] = usize::MAX;
        rest[p] = usize::MAX;
        let design = r.point[DESIGN];
        let i = match out.iter().position(|l| l.design == design && l.rest == rest) {
            Some(i) => i,
            None => {
                out.push(Line { design, rest, points: Vec::new(), held_up_to: None });
                out.len() - 1
            }
        };
        let unmet = if r.status == RunStatus::Ok { r.unmet() } else { 1 };
        let pts = &mut out[i].points;
        match pts.iter_mut().find(|(v, _, _, _)| *v == r.point[p]) {
            Some(e) => {
                e.1 += unmet;
                e.2 += 1;
            }
            None => pts.push((r.point[p], unmet, 1, t.not_holding_at(&r.point).is_empty())),
        }
    }
    for l in &mut out {
        l.points.sort_by_key(|e| e.0);
        l.held_up_to = l.points.iter().take_while(|e| e.3).last().map(|e| e.0);
    }
    out
}

/// A line as printed: `paper on estimate`, with the other impairment values that vary
/// (`, jitter_ms=5`).
pub fn line_name(t: &Table, l: &Line) -> String {
    let mut name = t.axes[DESIGN].values[l.design].label.clone();
    for (i, (a, &v)) in t.axes.iter().zip(&l.rest).enumerate() {
        if v == usize::MAX {
            continue;
        }
        if i == CHANNEL {
            let _ = write!(name, " on {}", a.values[v].label);
        } else if a.values.len() > 1 {
            let _ = write!(name, ", {}={}", a.column, a.values[v].label);
        }
    }
    name
}

/// Whether row `r` is on line `l` at primary value `v` (a run of that design and channel at
/// those impairments, failed or not).
pub fn on_line(t: &Table, l: &Line, r: &Row, v: usize) -> bool {
    r.point[DESIGN] == l.design
        && r.point[primary(t)] == v
        && r.point.iter().zip(&l.rest).all(|(a, b)| *b == usize::MAX || a == b)
}

/// The verdict as text: per design and channel, the largest impairment at which it held (every check's
/// pass rate ≥ `[requirements] pass_rate`, and at every smaller one), and the unmet checks
/// at every value.
pub fn held_text(t: &Table) -> String {
    let p = primary(t);
    let axis = &t.axes[p];
    let mut s = String::new();
    let ls = lines(t);
    let head = format!("design on channel (unmet checks per {})", axis.column);
    let w = ls.iter().map(|l| line_name(t, l).chars().count()).chain([head.chars().count()]).max().unwrap_or(0) + 1;
    let _ = write!(s, "{head:<w$}");
    for v in &axis.values {
        let _ = write!(s, "{:>9}", v.label);
    }
    let pass_rate = t.rows.first().map_or(crate::requirements::DEFAULT_PASS_RATE, |r| r.pass_rate);
    let _ = writeln!(s, "   holds up to (pass rate ≥ {:.0} %)", 100.0 * pass_rate);
    for l in &ls {
        let _ = write!(s, "{:<w$}", line_name(t, l));
        for v in 0..axis.values.len() {
            let cell = l.points.iter().find(|e| e.0 == v).map_or("—".into(), |e| e.1.to_string());
            let _ = write!(s, "{cell:>9}");
        }
        let held = match l.held_up_to {
            Some(v) => format!("{} = {}", axis.column, axis.values[v].label),
            None => format!("none (not met at {} = {})", axis.column, axis.values[0].label),
        };
        let _ = writeln!(s, "   {held}");
    }
    s
}

/// The figures' numbers for one run: worst detection delay, worst cross-track error,
/// worst recovery time (of the failures that recovered), and the recovered and total
/// failure counts.
pub fn run_figures(r: &Row) -> Option<(f64, f64, f64, usize, usize)> {
    let m = r.metrics.as_ref()?;
    let j = &m.judgement;
    let worst = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::NAN, f64::max);
    let det = worst(&mut j.failures.iter().map(|f| f.detection_delay_s.unwrap_or(f64::INFINITY)));
    let rec = worst(&mut j.failures.iter().filter_map(|f| f.recovery_time_s));
    let recovered = j.failures.iter().filter(|f| f.recovery_time_s.is_some()).count();
    Some((det, j.cross_track_max_m, rec, recovered, j.failures.len()))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sweep::stress::channel::Channel;
    use crate::sweep::stress::spec::{StressSpec, tests::spec};
    use crate::sweep::table::tests::{metrics, row};

    /// The rows of `s`'s grid, one per point and seed, with the same metrics everywhere
    /// but at the runs `bad(point, seed)`, which miss a check.
    pub(crate) fn table_of(s: &StressSpec, bad: &dyn Fn(&[usize], u64) -> bool) -> Table {
        let axes = s.axes();
        let mut rows = Vec::new();
        let n: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
        for p in 0..n.iter().product() {
            let mut point = vec![0; n.len()];
            let mut rest = p;
            for i in (0..n.len()).rev() {
                point[i] = rest % n[i];
                rest /= n[i];
            }
            for &seed in &s.seeds {
                let mut m = metrics(1);
                m.judgement.failures[0].rejoin_offset_m = Some(0.001);
                if bad(&point, seed) {
                    m.judgement.cross_track_smoothed_max_m = 0.0025;
                }
                rows.push(row(&axes, point.clone(), seed, m));
            }
        }
        Table { axes, rows }
    }

    /// Two designs × the estimate channel × delays 0, 5, 10, 20 × two seeds;
    /// `bad(design, delay, seed)` = the runs that miss a check.
    pub(crate) fn table(bad: &[(usize, usize, u64)]) -> Table {
        let s = StressSpec { delay_ms: vec![0.0, 5.0, 10.0, 20.0], ..spec() };
        table_of(&s, &|p, seed| bad.contains(&(p[DESIGN], p[2], seed)))
    }

    #[test]
    fn verdict_is_the_largest_impairment_below_which_everything_held_per_design() {
        // paper: fails at 10 ms in seed 2 (and passes again at 20 ms by luck: not counted);
        // predict: holds everywhere.
        let t = table(&[(0, 2, 2)]);
        assert_eq!(primary(&t), 2);
        let ls = lines(&t);
        assert_eq!(ls.len(), 2);
        assert_eq!(ls[0].held_up_to, Some(1), "paper holds up to 5 ms");
        assert_eq!(ls[0].points, [(0, 0, 2, true), (1, 0, 2, true), (2, 1, 2, false), (3, 0, 2, true)]);
        assert_eq!(ls[1].held_up_to, Some(3), "predict holds up to 20 ms");
        let v = held_text(&t);
        assert!(v.contains("paper on estimate") && v.contains("predict on estimate"), "{v}");
        assert!(v.contains("delay_ms = 5\n") && v.contains("delay_ms = 20\n"), "{v}");
        let t = table(&[(1, 0, 1)]);
        assert_eq!(lines(&t)[1].held_up_to, None);
        assert!(held_text(&t).contains("none (not met at delay_ms = 0)"));
    }

    #[test]
    fn each_design_on_each_channel_has_its_verdict_line() {
        // paper on all fails from 20 ms; paper on estimate and predict everywhere hold.
        let s = StressSpec { channels: vec![Channel::Estimate, Channel::All], jitter_ms: vec![0.0], ..spec() };
        let t = table_of(&s, &|p, _| p == [0, 1, 1, 0, 0]);
        let ls = lines(&t);
        let names: Vec<String> = ls.iter().map(|l| line_name(&t, l)).collect();
        assert_eq!(names, ["paper on estimate", "paper on all", "predict on estimate", "predict on all"]);
        let held: Vec<Option<usize>> = ls.iter().map(|l| l.held_up_to).collect();
        assert_eq!(held, [Some(1), Some(0), Some(1), Some(1)]);
        let v = held_text(&t);
        let line = v.lines().find(|l| l.starts_with("paper on all")).expect(&v);
        assert!(line.ends_with("delay_ms = 0") && line.contains(" 0 ") && line.contains(" 2 "), "{line}");
        // Each line holds the runs of its design and channel only.
        for l in &ls {
            for &(v, _, n, _) in &l.points {
                assert_eq!(n, 2, "two seeds");
                assert_eq!(t.rows.iter().filter(|r| on_line(&t, l, r, v)).count(), 2);
            }
        }
    }

    #[test]
    fn stress_csv_has_a_channel_column_and_four_rows_per_design_and_channel() {
        let s = StressSpec { channels: vec![Channel::Estimate, Channel::All], ..spec() };
        let t = table_of(&s, &|_, _| false);
        let csv = t.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("design,channel,delay_ms,jitter_ms,drop_prob,seed,run,status,"), "{}", lines[0]);
        for design in ["paper", "predict"] {
            for channel in ["estimate", "all"] {
                let head = format!("{design},{channel},");
                assert_eq!(lines[1..].iter().filter(|l| l.starts_with(&head)).count(), 4, "{head}");
            }
        }
        assert!(
            lines[1].starts_with(
                "paper,estimate,0,5,0.01,1,\"design=paper,channel=estimate,delay_ms=0,jitter_ms=5,drop_prob=0.01,seed=1\""
            ),
            "{}",
            lines[1]
        );
        let html = crate::report::stress_html(&t, "short");
        assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
        for title in ["Detection delay", "Worst cross-track error", "Recovery time", "Recovered failures"] {
            assert!(html.contains(title), "no figure {title}");
        }
        for line in ["paper on estimate", "paper on all", "predict on estimate", "predict on all"] {
            assert!(html.contains(line), "no line {line}");
        }
        assert!(html.contains("Requirements against channel"), "the channel is an axis of the page");
        assert!(!html.contains("http"), "self-contained");
    }
}
