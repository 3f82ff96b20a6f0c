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

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use super::plan::{Axis, AxisValue, SweepSpec, split_list};
use rcdpr_core::metrics::Metrics;

use super::table::{Row, Table};

/// The controller designs compared: the name and the `controller.delay_compensation` value.
pub const DESIGNS: [(&str, &str); 2] = [("paper", "none"), ("predict", "predict")];

/// The channels an impairment acts on.
pub const CHANNELS: [&str; 3] = ["measurement", "estimate", "command"];

/// The distributions of the extra (jitter) delay.
pub const JITTERS: [&str; 2] = ["uniform", "exponential"];

/// What to stress.
#[derive(Clone, Debug)]
pub struct StressSpec {
    /// The scenario file.
    pub scenario: PathBuf,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// The channel.
    pub channel: String,
    /// Fixed delays, ms.
    pub delay_ms: Vec<f64>,
    /// Jitter (extra delay) scales, ms.
    pub jitter_ms: Vec<f64>,
    /// Jitter distribution.
    pub jitter: String,
    /// Drop probabilities.
    pub drop_prob: Vec<f64>,
    /// Decimation (every n-th sample passes).
    pub every: u32,
    /// Designs by name.
    pub designs: Vec<String>,
    /// Seeds.
    pub seeds: Vec<u64>,
}

/// A list of numbers (`0,5,10`), each finite, in `range`, distinct, ascending.
pub fn parse_numbers(flag: &str, spec: &str, range: (f64, f64)) -> Result<Vec<f64>> {
    let mut v = Vec::new();
    for part in split_list(spec) {
        let x: f64 = match part.trim().parse() {
            Ok(x) if f64::is_finite(x) && (range.0..=range.1).contains(&x) => x,
            _ => bail!("{flag} {spec:?}: {:?} is not a number from {} to {}", part.trim(), range.0, range.1),
        };
        if v.last().is_some_and(|&l| x <= l) {
            bail!("{flag} {spec:?}: give the values once each, in ascending order");
        }
        v.push(x);
    }
    Ok(v)
}

/// `--designs paper,predict`: known names, each once.
pub fn parse_designs(spec: &str) -> Result<Vec<String>> {
    let mut v: Vec<String> = Vec::new();
    for d in spec.split(',').map(str::trim) {
        if !DESIGNS.iter().any(|(n, _)| *n == d) {
            bail!("--designs {spec:?}: {d:?} is not a design (one of: paper, predict)");
        }
        if v.iter().any(|x| x == d) {
            bail!("--designs {spec:?}: {d} is given twice");
        }
        v.push(d.to_string());
    }
    Ok(v)
}

/// A number as TOML writes a float (`20.0`, `0.01`).
fn float(x: f64) -> String {
    let s = format!("{x}");
    if s.contains(['.', 'e', 'E']) || !x.is_finite() { s } else { format!("{s}.0") }
}

impl StressSpec {
    /// Refuse what cannot be run, by flag.
    pub fn check(&self) -> Result<()> {
        if !CHANNELS.contains(&self.channel.as_str()) {
            bail!("--channel {:?}: expected one of {}", self.channel, CHANNELS.join(", "));
        }
        if !JITTERS.contains(&self.jitter.as_str()) {
            bail!("--jitter {:?}: expected one of {}", self.jitter, JITTERS.join(", "));
        }
        if self.every == 0 {
            bail!("--every 0: expected a decimation ≥ 1 (1 = every sample)");
        }
        for (flag, v) in [("--delay-ms", &self.delay_ms), ("--jitter-ms", &self.jitter_ms), ("--drop", &self.drop_prob)]
        {
            if v.is_empty() {
                bail!("{flag}: give at least one value");
            }
        }
        if self.designs.is_empty() || self.seeds.is_empty() {
            bail!("give at least one design and one seed");
        }
        Ok(())
    }

    /// The `[[impairment]]` table appended to the scenario (issue 19's schema).
    pub fn impairment_toml(&self) -> String {
        format!(
            "\n# Appended by `rcdpr stress`: the impairment it sweeps (the grid sets its values per run).\n\
             [[impairment]]\nchannel = \"{}\"\ndelay_ms = {}\njitter_ms = {}\njitter = \"{}\"\ndrop_prob = {}\nevery = {}\n",
            self.channel,
            float(self.delay_ms[0]),
            float(self.jitter_ms[0]),
            self.jitter,
            float(self.drop_prob[0]),
            self.every
        )
    }

    /// The scenario text the stress test sweeps and the index of its appended entry: the
    /// file's text (with a relative `plant.fmu` made absolute against `base`, the file's
    /// directory) and the `[[impairment]]` table.
    pub fn scenario_text(&self, text: &str, base: &Path) -> Result<(String, usize)> {
        let mut doc: toml_edit::DocumentMut = text.parse().with_context(|| format!("{}", self.scenario.display()))?;
        let existing = match doc.get("impairment") {
            None => 0,
            Some(i) => match i.as_array_of_tables() {
                Some(a) => a.len(),
                None => bail!("{}: `impairment` is not an array of [[impairment]] tables", self.scenario.display()),
            },
        };
        if let Some(fmu) = doc.get("plant").and_then(|p| p.get("fmu")).and_then(|f| f.as_str())
            && Path::new(fmu).is_relative()
            && !fmu.is_empty()
        {
            let joined = base.join(fmu);
            let abs = std::path::absolute(&joined).unwrap_or(joined).display().to_string();
            doc["plant"]["fmu"] = toml_edit::value(abs);
        }
        let mut out = doc.to_string();
        if !out.ends_with('\n') {
            out.push('\n');
        }
        out.push_str(&self.impairment_toml());
        Ok((out, existing))
    }

    /// The grid over the impairment `k` and the designs: design slowest, then delay,
    /// jitter and drop.
    pub fn axes(&self, k: usize) -> Vec<Axis> {
        let design = Axis {
            column: "design".into(),
            key: "controller.delay_compensation".into(),
            values: self
                .designs
                .iter()
                .map(|d| {
                    let set = DESIGNS.iter().find(|(n, _)| n == d).map_or("none", |(_, v)| v);
                    AxisValue { label: d.clone(), set: format!("\"{set}\"") }
                })
                .collect(),
        };
        let numeric = |column: &str, field: &str, v: &[f64]| Axis {
            column: column.into(),
            key: format!("impairment[{k}].{field}"),
            values: v.iter().map(|&x| AxisValue { label: format!("{x}"), set: float(x) }).collect(),
        };
        vec![
            design,
            numeric("delay_ms", "delay_ms", &self.delay_ms),
            numeric("jitter_ms", "jitter_ms", &self.jitter_ms),
            numeric("drop_prob", "drop_prob", &self.drop_prob),
        ]
    }

    /// Write the swept scenario into `out` and return the sweep over it.
    pub fn sweep_spec(&self, out: &Path) -> Result<SweepSpec> {
        self.check()?;
        let text = std::fs::read_to_string(&self.scenario)
            .with_context(|| format!("cannot read scenario {}", self.scenario.display()))?;
        let base = self.scenario.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let (text, k) = self.scenario_text(&text, base)?;
        std::fs::create_dir_all(out).with_context(|| format!("create {}", out.display()))?;
        let stem = self.scenario.file_stem().map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
        let path = out.join(format!("{stem}.toml"));
        std::fs::write(&path, text).with_context(|| format!("write {}", path.display()))?;
        Ok(SweepSpec { scenario: path, sets: self.sets.clone(), axes: self.axes(k), seeds: Some(self.seeds.clone()) })
    }
}

/// Axis indices of a stress table: design, then the impairments (delay, jitter, drop).
const DESIGN: usize = 0;
const IMPAIRMENTS: [usize; 3] = [1, 2, 3];

/// The primary impairment axis: the first with more than one value (delay if none).
pub fn primary(t: &Table) -> usize {
    IMPAIRMENTS.into_iter().find(|&a| t.axes.get(a).is_some_and(|x| x.values.len() > 1)).unwrap_or(IMPAIRMENTS[0])
}

/// One line of the stress verdict: a design at a combination of the other impairments.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// The design's value index.
    pub design: usize,
    /// The value index of every axis but the design and the primary (those are `usize::MAX`).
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
        let unmet = if r.status == super::table::RunStatus::Ok { r.unmet() } else { 1 };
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

/// The verdict as text: per design, the largest impairment at which it held (every check's
/// pass rate ≥ `[requirements] pass_rate`, and at every smaller one), and the unmet checks
/// at every value.
pub fn verdict(t: &Table) -> String {
    let p = primary(t);
    let axis = &t.axes[p];
    let mut s = String::new();
    let ls = lines(t);
    let _ = write!(s, "{:<28}", format!("design (unmet checks per {})", axis.column));
    for v in &axis.values {
        let _ = write!(s, "{:>9}", v.label);
    }
    let pass_rate = t.rows.first().map_or(crate::requirements::DEFAULT_PASS_RATE, |r| r.pass_rate);
    let _ = writeln!(s, "   holds up to (pass rate ≥ {:.0} %)", 100.0 * pass_rate);
    for l in &ls {
        let mut name = t.axes[DESIGN].values[l.design].label.clone();
        for (a, &v) in t.axes.iter().zip(&l.rest) {
            if v != usize::MAX && a.values.len() > 1 {
                let _ = write!(name, ", {}={}", a.column, a.values[v].label);
            }
        }
        let _ = write!(s, "{name:<28}");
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
    s.push_str(&paired_text(t));
    s
}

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

/// For each verdict line and each impairment above its smallest, the paired changes of the
/// judged metrics against the smallest (the runs matched by seed; failed runs left out).
pub fn paired_changes(t: &Table) -> Vec<(Line, usize, Vec<Paired>)> {
    let p = primary(t);
    let mut out = Vec::new();
    for l in lines(t) {
        let in_line = |r: &&Row, v: usize| {
            r.status == super::table::RunStatus::Ok
                && r.point[DESIGN] == l.design
                && r.point[p] == v
                && r.point.iter().zip(&l.rest).all(|(a, b)| *b == usize::MAX || a == b)
        };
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

/// The paired changes as text: per design (and combination of the other impairments), a
/// line per metric, a column per impairment above the smallest.
fn paired_text(t: &Table) -> String {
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
        "\npaired change against {} = {}, the same design and seed (median % [95 % interval]):",
        axis.column, axis.values[0].label
    );
    let mut i = 0;
    while i < all.len() {
        let line = &all[i].0;
        let group: Vec<&(Line, usize, Vec<Paired>)> =
            all[i..].iter().take_while(|(l, ..)| l.design == line.design && l.rest == line.rest).collect();
        i += group.len();
        let mut name = t.axes[DESIGN].values[line.design].label.clone();
        for (a, &v) in t.axes.iter().zip(&line.rest) {
            if v != usize::MAX && a.values.len() > 1 {
                let _ = write!(name, ", {}={}", a.column, a.values[v].label);
            }
        }
        let _ = write!(s, "{name:<28}");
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
mod tests {
    use super::*;
    use crate::sweep::table::tests::{metrics, row};

    fn spec() -> StressSpec {
        StressSpec {
            scenario: concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml").into(),
            sets: vec![],
            channel: "estimate".into(),
            delay_ms: vec![0.0, 20.0],
            jitter_ms: vec![5.0],
            jitter: "uniform".into(),
            drop_prob: vec![0.01],
            every: 1,
            designs: vec!["paper".into(), "predict".into()],
            seeds: vec![1, 2],
        }
    }

    #[test]
    fn the_appended_impairment_follows_the_schema() {
        let s = spec();
        let text = std::fs::read_to_string(&s.scenario).unwrap();
        let (out, k) = s.scenario_text(&text, Path::new("scenarios")).unwrap();
        assert_eq!(k, 0);
        assert!(out.starts_with(&text), "the file's text is kept as written");
        let doc: toml::Table = toml::from_str(&out).expect("valid TOML");
        let imp = doc["impairment"].as_array().unwrap();
        assert_eq!(imp.len(), 1);
        let e = imp[0].as_table().unwrap();
        assert_eq!(e["channel"].as_str(), Some("estimate"));
        assert_eq!(e["delay_ms"].as_float(), Some(0.0));
        assert_eq!(e["jitter_ms"].as_float(), Some(5.0));
        assert_eq!(e["jitter"].as_str(), Some("uniform"));
        assert_eq!(e["drop_prob"].as_float(), Some(0.01));
        assert_eq!(e["every"].as_integer(), Some(1));
        assert_eq!(e.len(), 6);
        // A second entry goes after an existing one, and the grid addresses it.
        let (out2, k2) = s.scenario_text(&out, Path::new(".")).unwrap();
        assert_eq!(k2, 1);
        let doc: toml::Table = toml::from_str(&out2).unwrap();
        assert_eq!(doc["impairment"].as_array().unwrap().len(), 2);
        assert_eq!(s.axes(k2)[1].key, "impairment[1].delay_ms");
        // A relative FMU path is made absolute (the copy lives in --out).
        let (out3, _) = s.scenario_text("[plant]\nkind = \"fmu\"\nfmu = \"x.fmu\"\n", Path::new("/data/sc")).unwrap();
        assert!(out3.contains("fmu = \"/data/sc/x.fmu\""), "{out3}");
    }

    #[test]
    fn the_grid_sets_the_impairment_and_the_design() {
        let axes = spec().axes(0);
        let keys: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "controller.delay_compensation",
                "impairment[0].delay_ms",
                "impairment[0].jitter_ms",
                "impairment[0].drop_prob"
            ]
        );
        let design: Vec<(&str, &str)> = axes[0].values.iter().map(|v| (v.label.as_str(), v.set.as_str())).collect();
        assert_eq!(design, [("paper", "\"none\""), ("predict", "\"predict\"")]);
        assert_eq!(axes[1].values[1].set, "20.0");
        assert_eq!(axes[1].values[1].label, "20");
        let name = crate::sweep::run_name(&[("design".into(), "paper".into()), ("delay_ms".into(), "20".into())]);
        assert_eq!(name, "design=paper,delay_ms=20");
    }

    #[test]
    fn flags_are_checked_by_name() {
        assert_eq!(parse_numbers("--delay-ms", "0,5,10", (0.0, 1e4)).unwrap(), [0.0, 5.0, 10.0]);
        assert!(parse_numbers("--delay-ms", "0,x", (0.0, 1e4)).unwrap_err().to_string().contains("--delay-ms"));
        assert!(parse_numbers("--drop", "0.5,2", (0.0, 1.0)).is_err());
        assert!(parse_numbers("--delay-ms", "5,0", (0.0, 1e4)).unwrap_err().to_string().contains("ascending"));
        assert!(parse_designs("paper,predict").is_ok());
        assert!(parse_designs("paper,lqr").unwrap_err().to_string().contains("\"lqr\""));
        let mut s = spec();
        s.channel = "truth".into();
        assert!(s.check().unwrap_err().to_string().contains("--channel"));
        let mut s = spec();
        s.jitter = "normal".into();
        assert!(s.check().unwrap_err().to_string().contains("--jitter"));
    }

    /// Two designs × delays 0, 5, 10, 20 × two seeds; `bad(design, delay, seed)` = the runs
    /// that miss a check.
    fn table(bad: &[(usize, usize, u64)]) -> Table {
        let s = StressSpec { delay_ms: vec![0.0, 5.0, 10.0, 20.0], ..spec() };
        let axes = s.axes(0);
        let mut rows = Vec::new();
        for d in 0..2 {
            for delay in 0..4 {
                for seed in [1, 2] {
                    let mut m = metrics(1);
                    m.judgement.failures[0].rejoin_offset_m = Some(0.001);
                    if bad.contains(&(d, delay, seed)) {
                        m.judgement.cross_track_smoothed_max_m = 0.0025;
                    }
                    rows.push(row(&axes, vec![d, delay, 0, 0], seed, m));
                }
            }
        }
        Table { axes, rows }
    }

    #[test]
    fn verdict_is_the_largest_impairment_below_which_everything_held_per_design() {
        // paper: fails at 10 ms in seed 2 (and passes again at 20 ms by luck: not counted);
        // predict: holds everywhere.
        let t = table(&[(0, 2, 2)]);
        assert_eq!(primary(&t), 1);
        let ls = lines(&t);
        assert_eq!(ls.len(), 2);
        assert_eq!(ls[0].held_up_to, Some(1), "paper holds up to 5 ms");
        assert_eq!(ls[0].points, [(0, 0, 2, true), (1, 0, 2, true), (2, 1, 2, false), (3, 0, 2, true)]);
        assert_eq!(ls[1].held_up_to, Some(3), "predict holds up to 20 ms");
        let v = verdict(&t);
        assert!(v.contains("delay_ms = 5\n") && v.contains("delay_ms = 20\n"), "{v}");
        let t = table(&[(1, 0, 1)]);
        assert_eq!(lines(&t)[1].held_up_to, None);
        assert!(verdict(&t).contains("none (not met at delay_ms = 0)"));
    }

    #[test]
    fn stress_csv_has_four_rows_per_design_for_two_delays_and_two_seeds() {
        let s = spec();
        let axes = s.axes(0);
        let mut rows = Vec::new();
        for d in 0..2 {
            for delay in 0..2 {
                for seed in [1, 2] {
                    rows.push(row(&axes, vec![d, delay, 0, 0], seed, metrics(1)));
                }
            }
        }
        let t = Table { axes, rows };
        let csv = t.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("design,delay_ms,jitter_ms,drop_prob,seed,run,status,"), "{}", lines[0]);
        for design in ["paper", "predict"] {
            assert_eq!(lines[1..].iter().filter(|l| l.starts_with(&format!("{design},"))).count(), 4);
        }
        assert!(lines[1].starts_with("paper,0,5,0.01,1,\"design=paper,delay_ms=0,jitter_ms=5,drop_prob=0.01,seed=1\""));
        let html = crate::report::stress_html(&t, "short");
        assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
        for title in ["Detection delay", "Worst cross-track error", "Recovery time", "Recovered failures"] {
            assert!(html.contains(title), "no figure {title}");
        }
        assert!(!html.contains("http"), "self-contained");
    }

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
        let v = verdict(&t);
        assert!(v.contains("paired change against delay_ms = 0"), "{v}");
        assert!(v.contains("+0.0 [+0.0, +0.0] n=2"), "{v}");
    }

    #[test]
    fn the_paired_change_is_relative_to_the_same_seed_at_the_smallest_impairment() {
        // Seed 2 of the paper design at delay index 2 with a cross-track RMS 3× its own at 0.
        let mut t = table(&[]);
        for r in t.rows.iter_mut().filter(|r| r.point[DESIGN] == 0 && r.point[1] == 2 && r.seed == 2) {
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
}
