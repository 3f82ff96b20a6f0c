//! The paired change of each judged metric at an impairment against the run of the same
//! design on the same channel with the same seed at the smallest impairment: its median
//! over the seeds and a distribution-free 95 % interval.

use std::fmt::Write as _;

use rcdpr_core::metrics::Metrics;

use super::verdict::{Line, line_name, lines, on_line, primary};
use crate::sweep::table::{Row, RunStatus, Table};

/// The judged metrics whose paired change is reported: the whole-run figures, then each
/// failure's detection delay and recovery time (`None`: the run has no such value, e.g. a
/// failure never recovered from).
fn paired_metrics(m: &Metrics) -> Vec<(String, Option<f64>)> {
    let j = &m.judgement;
    let mut v = vec![
        ("cross-track rms".to_string(), Some(j.cross_track_rms_m)),
        ("cross-track smoothed max".to_string(), Some(j.cross_track_smoothed_max_m)),
        ("speed error rms".to_string(), Some(j.speed_rms_error_mps)),
        ("estimation rms".to_string(), Some(j.estimation_rms_m)),
    ];
    for f in &j.failures {
        v.push((format!("{} detection", f.cable), f.detection_delay_s));
        v.push((format!("{} recovery", f.cable), f.recovery_time_s));
    }
    v
}

/// The paired change of one metric at one impairment against the design's run of the same
/// seed at the smallest impairment (`0` in a stress test from zero).
#[derive(Clone, Debug, PartialEq)]
pub struct Paired {
    /// The metric.
    pub metric: String,
    /// Seeds with the metric in both runs (and a non-zero reference value).
    pub n: usize,
    /// The median relative change, `(value − reference) / reference`.
    pub median: f64,
    /// A distribution-free 95 % interval of that median (order statistics of the binomial
    /// with p = 1/2; with fewer than 6 seeds, the range of the changes, which covers less).
    pub interval: (f64, f64),
}

/// The 1-based order statistic `k` such that `[x_(k), x_(n−k+1)]` covers the median of `n`
/// draws with probability ≥ 95 % (the largest such `k`; 1 when even the range does not).
fn median_rank(n: usize) -> usize {
    // P(Bin(n, ½) ≤ k − 1) ≤ 2.5 %, computed in f64 (n is a number of seeds).
    let mut cdf = 0.0;
    let mut pmf = 0.5f64.powi(n as i32);
    let mut k = 1;
    for i in 0..n {
        cdf += pmf;
        if cdf > 0.025 {
            break;
        }
        k = i + 1;
        pmf *= (n - i) as f64 / (i + 1) as f64;
    }
    k.min(n.div_ceil(2)).max(1)
}

/// Median and 95 % interval of `x` (not empty).
fn median_interval(mut x: Vec<f64>) -> (f64, (f64, f64)) {
    x.sort_by(f64::total_cmp);
    let n = x.len();
    let median = if n % 2 == 1 { x[n / 2] } else { 0.5 * (x[n / 2 - 1] + x[n / 2]) };
    let k = median_rank(n);
    (median, (x[k - 1], x[n - k]))
}

/// For each verdict line (a design on a channel) and each impairment above its smallest,
/// the paired changes of the judged metrics against the line's runs at the smallest (the
/// runs matched by seed; failed runs left out).
pub fn paired_changes(t: &Table) -> Vec<(Line, usize, Vec<Paired>)> {
    let mut out = Vec::new();
    for l in lines(t) {
        let in_line = |r: &&Row, v: usize| r.status == RunStatus::Ok && on_line(t, &l, r, v);
        let Some(&(v0, ..)) = l.points.first() else { continue };
        let reference: Vec<&Row> = t.rows.iter().filter(|r| in_line(r, v0)).collect();
        for &(v, ..) in l.points.iter().skip(1) {
            let mut changes: Vec<(String, Vec<f64>)> = Vec::new();
            for r in t.rows.iter().filter(|r| in_line(r, v)) {
                let Some(r0) = reference.iter().find(|r0| r0.seed == r.seed) else { continue };
                let (Some(m), Some(m0)) = (&r.metrics, &r0.metrics) else { continue };
                for ((name, a), (_, b)) in paired_metrics(m).into_iter().zip(paired_metrics(m0)) {
                    let i = match changes.iter().position(|(n, _)| *n == name) {
                        Some(i) => i,
                        None => {
                            changes.push((name, Vec::new()));
                            changes.len() - 1
                        }
                    };
                    if let (Some(a), Some(b)) = (a, b)
                        && a.is_finite()
                        && b.is_finite()
                        && b != 0.0
                    {
                        changes[i].1.push((a - b) / b);
                    }
                }
            }
            let paired = changes
                .into_iter()
                .filter(|(_, x)| !x.is_empty())
                .map(|(metric, x)| {
                    let n = x.len();
                    let (median, interval) = median_interval(x);
                    Paired { metric, n, median, interval }
                })
                .collect();
            out.push((l.clone(), v, paired));
        }
    }
    out
}

/// The paired changes as text: per design and channel (and combination of the other
/// impairments), a line per metric, a column per impairment above the smallest.
pub(super) fn paired_text(t: &Table) -> String {
    let p = primary(t);
    let axis = &t.axes[p];
    let all = paired_changes(t);
    let mut s = String::new();
    if all.is_empty() {
        return s;
    }
    let pct = |x: f64| format!("{:+.1}", 100.0 * x);
    let _ = writeln!(
        s,
        "\npaired change against {} = {}, the same design, channel and seed (median % [95 % interval]):",
        axis.column, axis.values[0].label
    );
    let mut i = 0;
    while i < all.len() {
        let line = &all[i].0;
        let group: Vec<&(Line, usize, Vec<Paired>)> =
            all[i..].iter().take_while(|(l, ..)| l.design == line.design && l.rest == line.rest).collect();
        i += group.len();
        let _ = write!(s, "{:<28}", line_name(t, line));
        for (_, v, _) in &group {
            let _ = write!(s, "{:>26}", format!("{} = {}", axis.column, axis.values[*v].label));
        }
        s.push('\n');
        let metrics: Vec<String> = group[0].2.iter().map(|q| q.metric.clone()).collect();
        for m in metrics {
            let _ = write!(s, "  {m:<26}");
            for (_, _, paired) in &group {
                let cell = paired.iter().find(|q| q.metric == m).map_or("—".into(), |q| {
                    format!("{} [{}, {}] n={}", pct(q.median), pct(q.interval.0), pct(q.interval.1), q.n)
                });
                let _ = write!(s, "{cell:>26}");
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::stress::channel::Channel;
    use crate::sweep::stress::spec::{StressSpec, tests::spec};
    use crate::sweep::stress::verdict::tests::{table, table_of};

    #[test]
    fn the_median_interval_uses_the_binomial_order_statistics() {
        // [x_(k), x_(n−k+1)] covers the median with 1 − 2 P(Bin(n, ½) ≤ k − 1) ≥ 95 %.
        assert_eq!(median_rank(30), 10, "P(Bin(30, ½) ≤ 9) = 2.1 %, ≤ 10: 4.9 %");
        assert_eq!(median_rank(10), 2, "P(Bin(10, ½) ≤ 1) = 1.1 %, ≤ 2: 5.5 %");
        assert_eq!(median_rank(6), 1, "P(Bin(6, ½) ≤ 0) = 1.6 %, ≤ 1: 10.9 %");
        assert_eq!(median_rank(3), 1, "too few: the range");
        let (m, (lo, hi)) = median_interval((1..=10).map(f64::from).rev().collect());
        assert_eq!((m, lo, hi), (5.5, 2.0, 9.0));
    }

    #[test]
    fn the_paired_change_of_identical_runs_is_exactly_zero() {
        // Every run of a design has the same metrics at every delay: no change at all.
        let t = table(&[]);
        let all = paired_changes(&t);
        assert_eq!(all.len(), 2 * 3, "two designs, three delays above the smallest");
        for (l, v, paired) in &all {
            assert!(!paired.is_empty(), "design {} at {v}", l.design);
            for q in paired {
                assert_eq!((q.median, q.interval), (0.0, (0.0, 0.0)), "{q:?}");
                assert_eq!(q.n, 2, "both seeds paired: {q:?}");
            }
        }
        let v = crate::sweep::stress::verdict(&t);
        assert!(v.contains("paired change against delay_ms = 0"), "{v}");
        assert!(v.contains("+0.0 [+0.0, +0.0] n=2"), "{v}");
    }

    #[test]
    fn the_paired_change_is_relative_to_the_same_seed_at_the_smallest_impairment() {
        // Seed 2 of the paper design at delay index 2 with a cross-track RMS 3× its own at 0.
        let mut t = table(&[]);
        for r in t.rows.iter_mut().filter(|r| r.point[0] == 0 && r.point[2] == 2 && r.seed == 2) {
            let m = r.metrics.as_mut().expect("metrics");
            m.judgement.cross_track_rms_m *= 3.0;
        }
        let all = paired_changes(&t);
        let (_, _, paired) = all.iter().find(|(l, v, _)| l.design == 0 && *v == 2).expect("paper at index 2");
        let q = paired.iter().find(|q| q.metric == "cross-track rms").expect("judged");
        let near = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert_eq!(q.n, 2);
        assert!(near(q.median, 1.0) && q.interval.0 == 0.0 && near(q.interval.1, 2.0), "changes 0 and +200 %: {q:?}");
    }

    #[test]
    fn the_paired_change_is_against_the_same_channel() {
        // The estimate channel's runs at 0 ms have twice the cross-track RMS of every other
        // run: at 20 ms the estimate line changes by −50 %, the `all` line by nothing.
        let s = StressSpec { channels: vec![Channel::Estimate, Channel::All], ..spec() };
        let mut t = table_of(&s, &|_, _| false);
        for r in t.rows.iter_mut().filter(|r| r.point[1] == 0 && r.point[2] == 0) {
            r.metrics.as_mut().expect("metrics").judgement.cross_track_rms_m *= 2.0;
        }
        let all = paired_changes(&t);
        assert_eq!(all.len(), 2 * 2, "two designs × two channels, one delay above the smallest");
        for (l, v, paired) in &all {
            assert_eq!(*v, 1);
            let q = paired.iter().find(|q| q.metric == "cross-track rms").expect("judged");
            let want = if l.rest[1] == 0 { -0.5 } else { 0.0 };
            assert_eq!((q.median, q.interval, q.n), (want, (want, want), 2), "{}", line_name(&t, l));
        }
        let v = crate::sweep::stress::verdict(&t);
        assert!(v.contains("the same design, channel and seed"), "{v}");
        assert!(v.contains("paper on all") && v.contains("-50.0 [-50.0, -50.0] n=2"), "{v}");
    }
}
