//! The one definition of "the requirements" a run is judged against (issue 5, revised in
//! issue 19), used by the tests (`tests/paper.rs`), `rcdpr sweep` and `rcdpr stress`.
//!
//! A scenario's `[requirements]` table sets the bounds; every key is optional and
//! defaults to issue 5's figures for the scenario's noise (`model.noise_scale`):
//!
//! | key | relation | Table-1 noise (`noise_scale > 0`) | noise off (`= 0`) |
//! |---|---|---|---|
//! | `detection_delay_s` | each failure ≤ | 0.3 | 0.3 |
//! | `recovery_time_s` | each failure ≤ (never recovering fails) | 10 | 10 |
//! | `rejoin_offset_spacings` | each failure's `rejoin_offset_m` ≤ this × `path.spacing_m` | 2 | 2 |
//! | `wrong_mode_fraction` | ≤ | 0.01 | 0.01 |
//! | `cross_track_rms_m` | ≤ | 0.002 | 0.0005 |
//! | `cross_track_max_m` | ≤ | inf (not judged) | 0.002 |
//! | `cross_track_smoothed_max_m` | ≤ | 0.002 | inf |
//! | `speed_rms_error_mps` | ≤ | 0.0015 (issue 19; was 0.001) | 0.0005 |
//! | `min_tension_healthy_n` | ≥ | 0.4 | 0.4 |
//! | `estimation_rms_m` | ≤ | 0.0015 | inf |
//! | `path_completed` | required when `true` | true | true |
//! | `ff_only` | judge §6.3 against the feedforward-only run | true | false |
//! | `ff_only_cross_track_rms_ratio` | FF-only / LQR `cross_track_rms_m` ≥ | 1.5 | 1.5 |
//! | `ff_only_set` | the overrides that make the feedforward-only run | see [`DEFAULT_FF_ONLY_SET`] | same |
//! | `pass_rate` | over many seeds, the share of runs a check must pass for the design to hold | 0.95 | 0.95 |
//!
//! Over a set of seeds (`rcdpr sweep`, `rcdpr stress`) each check is reported as the number
//! of runs that met it, the pass rate and its 95 % Wilson score interval
//! ([`wilson_interval`]); a check *holds* when its pass rate is at least `pass_rate`.
//! A bound of `inf` (`-inf` for the tension) leaves the check out. The §6.3 comparison
//! (issue 19: "against the feedforward-only controller at 50 Hz, the LQR design recovers
//! faster and rejoins closer after every failure, and its whole-run cross-track RMS is
//! ≥ 1.5× smaller") needs a second run: the same resolved scenario with `ff_only_set`
//! applied after every other override (by default `paper-ff-only.toml`'s difference from
//! `paper.toml`). A failure the feedforward-only run never recovers from (or never
//! rejoins after) is beaten by any finite figure of the LQR run; if neither recovers, the
//! check fails.

use serde::Serialize;

pub use crate::scenario::RequirementsSection;
use rcdpr_core::metrics::{FailureMetrics, Metrics};

/// The overrides that turn a scenario into its §6.3 comparison: the feedforward alone, no
/// LQR, planned at 50 Hz (`scenarios/paper-ff-only.toml`'s difference from `paper.toml`;
/// the LQR rate is set too so that a scenario with another LQR rate still validates).
pub const DEFAULT_FF_ONLY_SET: [&str; 3] = ["controller.lqr=false", "rates.lqr_hz=50", "rates.ff_hz=50"];

/// The share of runs a check must pass, over a set of seeds, for a design to hold
/// (`[requirements] pass_rate`).
pub const DEFAULT_PASS_RATE: f64 = 0.95;

/// The 95 % Wilson score interval of a pass rate: `met` of `n` runs passed. `n = 0`: the
/// whole of `[0, 1]`. Unlike the normal approximation it stays inside `[0, 1]` and is not
/// empty at 0 of n or n of n (10 of 10: 0.722–1).
pub fn wilson_interval(met: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    const Z: f64 = 1.959_963_984_540_054; // the standard normal's 97.5 % quantile
    let (n, p) = (n as f64, met as f64 / n as f64);
    let z2n = Z * Z / n;
    let centre = (p + z2n / 2.0) / (1.0 + z2n);
    let half = Z / (1.0 + z2n) * (p * (1.0 - p) / n + z2n / (4.0 * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The bounds in force for one scenario: [`RequirementsSection`] with its defaults filled in.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)] // the keys of the module docs' table
pub struct Requirements {
    pub detection_delay_s: f64,
    pub recovery_time_s: f64,
    pub rejoin_offset_spacings: f64,
    pub wrong_mode_fraction: f64,
    pub cross_track_rms_m: f64,
    pub cross_track_max_m: f64,
    pub cross_track_smoothed_max_m: f64,
    pub speed_rms_error_mps: f64,
    pub min_tension_healthy_n: f64,
    pub estimation_rms_m: f64,
    pub path_completed: bool,
    pub ff_only: bool,
    pub ff_only_cross_track_rms_ratio: f64,
    pub ff_only_set: Vec<String>,
    pub pass_rate: f64,
    /// `path.spacing_m`, for the rejoin bound.
    pub spacing_m: f64,
}

impl Requirements {
    /// Issue 5's defaults for a run with this noise scale (see the module docs).
    pub fn defaults(noise_scale: f64, spacing_m: f64) -> Self {
        let quiet = noise_scale == 0.0;
        Self {
            detection_delay_s: 0.3,
            recovery_time_s: 10.0,
            rejoin_offset_spacings: 2.0,
            wrong_mode_fraction: 0.01,
            cross_track_rms_m: if quiet { 0.0005 } else { 0.002 },
            cross_track_max_m: if quiet { 0.002 } else { f64::INFINITY },
            cross_track_smoothed_max_m: if quiet { f64::INFINITY } else { 0.002 },
            speed_rms_error_mps: if quiet { 0.0005 } else { 0.0015 },
            min_tension_healthy_n: 0.4,
            estimation_rms_m: if quiet { f64::INFINITY } else { 0.0015 },
            path_completed: true,
            ff_only: !quiet,
            ff_only_cross_track_rms_ratio: 1.5,
            ff_only_set: DEFAULT_FF_ONLY_SET.iter().map(|s| s.to_string()).collect(),
            pass_rate: DEFAULT_PASS_RATE,
            spacing_m,
        }
    }

    /// The bounds of a validated scenario.
    pub fn of(s: &crate::scenario::Scenario) -> Self {
        let f = &s.file;
        let d = Self::defaults(f.model.noise_scale, f.path.spacing_m);
        let r = &f.requirements;
        Self {
            detection_delay_s: r.detection_delay_s.unwrap_or(d.detection_delay_s),
            recovery_time_s: r.recovery_time_s.unwrap_or(d.recovery_time_s),
            rejoin_offset_spacings: r.rejoin_offset_spacings.unwrap_or(d.rejoin_offset_spacings),
            wrong_mode_fraction: r.wrong_mode_fraction.unwrap_or(d.wrong_mode_fraction),
            cross_track_rms_m: r.cross_track_rms_m.unwrap_or(d.cross_track_rms_m),
            cross_track_max_m: r.cross_track_max_m.unwrap_or(d.cross_track_max_m),
            cross_track_smoothed_max_m: r.cross_track_smoothed_max_m.unwrap_or(d.cross_track_smoothed_max_m),
            speed_rms_error_mps: r.speed_rms_error_mps.unwrap_or(d.speed_rms_error_mps),
            min_tension_healthy_n: r.min_tension_healthy_n.unwrap_or(d.min_tension_healthy_n),
            estimation_rms_m: r.estimation_rms_m.unwrap_or(d.estimation_rms_m),
            path_completed: r.path_completed.unwrap_or(d.path_completed),
            ff_only: r.ff_only.unwrap_or(d.ff_only),
            ff_only_cross_track_rms_ratio: r.ff_only_cross_track_rms_ratio.unwrap_or(d.ff_only_cross_track_rms_ratio),
            ff_only_set: r.ff_only_set.clone().unwrap_or(d.ff_only_set),
            pass_rate: r.pass_rate.unwrap_or(d.pass_rate),
            spacing_m: d.spacing_m,
        }
    }
}

/// How a check's value is compared with its bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Relation {
    /// value ≤ bound.
    AtMost,
    /// value ≥ bound.
    AtLeast,
    /// value < bound (the §6.3 "faster", "closer").
    Below,
    /// A yes/no requirement: value 1 = yes.
    Holds,
}

impl Relation {
    /// The sign as printed.
    pub fn symbol(self) -> &'static str {
        match self {
            Relation::AtMost => "≤",
            Relation::AtLeast => "≥",
            Relation::Below => "<",
            Relation::Holds => "=",
        }
    }
}

/// One requirement judged on one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// Stable identifier, a column name of `sweep.csv` (e.g. `A.detection_delay_s`,
    /// `ff_only.cross_track_rms_ratio`).
    pub id: String,
    /// What is judged, in words with the bound (e.g. `A detection ≤ 0.3 s`).
    pub what: String,
    /// The judged value in SI units (`None`: never happened, e.g. no detection; or the
    /// metric is missing, NaN in `metrics.json`).
    pub value: Option<f64>,
    /// The bound (for [`Relation::Holds`], 1).
    pub bound: f64,
    /// How value and bound compare.
    pub relation: Relation,
    /// Whether the requirement holds.
    pub ok: bool,
    /// The unit the value is printed in and its scale from SI (e.g. `("mm", 1e3)`).
    pub unit: (&'static str, f64),
}

impl Check {
    /// The value in its print unit, 3 decimals (`never` for `None`, yes/no for a flag).
    pub fn value_text(&self) -> String {
        match (self.relation, self.value) {
            (Relation::Holds, Some(v)) => (if v == 1.0 { "yes" } else { "no" }).into(),
            (_, Some(v)) if v.is_finite() => format!("{:.3}", v * self.unit.1),
            (_, Some(v)) => format!("{v}"),
            (_, None) => "never".into(),
        }
    }
}

fn compare(value: Option<f64>, relation: Relation, bound: f64) -> bool {
    let Some(v) = value.filter(|v| !v.is_nan()) else { return false };
    match relation {
        Relation::AtMost => v <= bound,
        Relation::AtLeast => v >= bound,
        Relation::Below => v < bound,
        Relation::Holds => v == 1.0,
    }
}

fn check(
    id: String,
    what: String,
    value: Option<f64>,
    relation: Relation,
    bound: f64,
    unit: (&'static str, f64),
) -> Check {
    let ok = compare(value, relation, bound);
    Check { id, what, value, bound, relation, ok, unit }
}

fn nan_none(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// Judge a run's metrics against `req`; `ff_only` is the paired feedforward-only run's
/// (required when `req.ff_only`: without it the §6.3 checks are reported as not met).
/// Checks with an infinite bound are left out. Order: per failure (detection, recovery,
/// rejoin, then its §6.3 pair), then the whole-run figures, then the §6.3 ratio.
pub fn judge(req: &Requirements, m: &Metrics, ff_only: Option<&Metrics>) -> Vec<Check> {
    let j = &m.judgement;
    let mut c = Vec::new();
    let push_at_most = |c: &mut Vec<Check>, id: String, what: &str, v: Option<f64>, b: f64, u: (&'static str, f64)| {
        if b.is_finite() {
            let what = format!("{what} ≤ {} {}", trim(b * u.1), u.0).trim_end().to_string();
            c.push(check(id, what, v, Relation::AtMost, b, u));
        }
    };
    let rejoin_bound = req.rejoin_offset_spacings * req.spacing_m;
    for f in &j.failures {
        let cable = &f.cable;
        push_at_most(
            &mut c,
            format!("{cable}.detection_delay_s"),
            &format!("{cable} detection"),
            f.detection_delay_s,
            req.detection_delay_s,
            ("s", 1.0),
        );
        push_at_most(
            &mut c,
            format!("{cable}.recovery_time_s"),
            &format!("{cable} recovery"),
            f.recovery_time_s,
            req.recovery_time_s,
            ("s", 1.0),
        );
        push_at_most(
            &mut c,
            format!("{cable}.rejoin_offset_m"),
            &format!("{cable} rejoin"),
            f.rejoin_offset_m,
            rejoin_bound,
            ("mm", 1e3),
        );
        if req.ff_only {
            let other: Option<&FailureMetrics> =
                ff_only.and_then(|ff| ff.judgement.failures.iter().find(|g| g.cable == f.cable));
            // A failure the feedforward-only run never had (placed where this run's
            // happened, and never reached there) is no comparison: not met.
            let never = other.is_some_and(|g| !g.at_s.is_finite());
            let missing = if ff_only.is_none() {
                " (no feedforward-only run)"
            } else if never {
                " (the feedforward-only run never reached where it failed)"
            } else {
                ""
            };
            for (id, what, unit, lqr, ffv) in [
                (
                    "recovery_time_s",
                    "recovers faster than FF-only",
                    ("s", 1.0),
                    f.recovery_time_s,
                    other.map(|g| g.recovery_time_s),
                ),
                (
                    "rejoin_offset_m",
                    "rejoins closer than FF-only",
                    ("mm", 1e3),
                    f.rejoin_offset_m,
                    other.map(|g| g.rejoin_offset_m),
                ),
            ] {
                // The FF-only run never recovering (rejoining) is beaten by any finite value.
                let bound = match ffv {
                    Some(_) if never => f64::NAN,
                    Some(v) => v.unwrap_or(f64::INFINITY),
                    None => f64::NAN,
                };
                let ch = check(
                    format!("{cable}.ff_only.{id}"),
                    format!("{cable} {what}{missing}"),
                    lqr,
                    Relation::Below,
                    bound,
                    unit,
                );
                c.push(ch);
            }
        }
    }
    push_at_most(
        &mut c,
        "wrong_mode_fraction".into(),
        "wrong mode",
        nan_none(j.wrong_mode_fraction),
        req.wrong_mode_fraction,
        ("%", 100.0),
    );
    push_at_most(
        &mut c,
        "cross_track_rms_m".into(),
        "cross-track rms",
        nan_none(j.cross_track_rms_m),
        req.cross_track_rms_m,
        ("mm", 1e3),
    );
    push_at_most(
        &mut c,
        "cross_track_max_m".into(),
        "cross-track max",
        nan_none(j.cross_track_max_m),
        req.cross_track_max_m,
        ("mm", 1e3),
    );
    push_at_most(
        &mut c,
        "cross_track_smoothed_max_m".into(),
        "cross-track smoothed max",
        nan_none(j.cross_track_smoothed_max_m),
        req.cross_track_smoothed_max_m,
        ("mm", 1e3),
    );
    push_at_most(
        &mut c,
        "speed_rms_error_mps".into(),
        "speed error rms",
        nan_none(j.speed_rms_error_mps),
        req.speed_rms_error_mps,
        ("mm/s", 1e3),
    );
    if req.min_tension_healthy_n > f64::NEG_INFINITY {
        let b = req.min_tension_healthy_n;
        c.push(check(
            "min_tension_healthy_n".into(),
            format!("min healthy tension ≥ {} N", trim(b)),
            nan_none(j.min_tension_healthy_n),
            Relation::AtLeast,
            b,
            ("N", 1.0),
        ));
    }
    push_at_most(
        &mut c,
        "estimation_rms_m".into(),
        "estimation rms",
        nan_none(j.estimation_rms_m),
        req.estimation_rms_m,
        ("mm", 1e3),
    );
    if req.path_completed {
        c.push(check(
            "path_completed".into(),
            "path completed".into(),
            Some(if j.path_completed { 1.0 } else { 0.0 }),
            Relation::Holds,
            1.0,
            ("", 1.0),
        ));
    }
    if req.ff_only && req.ff_only_cross_track_rms_ratio.is_finite() {
        let b = req.ff_only_cross_track_rms_ratio;
        let ratio = ff_only.map(|ff| ff.judgement.cross_track_rms_m / j.cross_track_rms_m).and_then(nan_none);
        let missing = if ff_only.is_none() { " (no feedforward-only run)" } else { "" };
        c.push(check(
            "ff_only.cross_track_rms_ratio".into(),
            format!("FF-only / LQR cross-track rms ≥ {}{missing}", trim(b)),
            ratio,
            Relation::AtLeast,
            b,
            ("", 1.0),
        ));
    }
    c
}

/// A bound as printed: no trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" { "0".into() } else { s.into() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcdpr_core::metrics::Judgement;

    fn failure(cable: &str, det: Option<f64>, rec: Option<f64>, rejoin: Option<f64>) -> FailureMetrics {
        FailureMetrics {
            cable: cable.into(),
            at_s: 40.0,
            at_path_m: None,
            mode: 2,
            detected_at_s: det.map(|d| 40.0 + d),
            detection_delay_s: det,
            recovery_time_s: rec,
            rejoin_offset_m: rejoin,
            post_failure_max_cross_track_m: 0.05,
        }
    }

    fn metrics(failures: Vec<FailureMetrics>, rms: f64) -> Metrics {
        Metrics {
            scenario: "t".into(),
            seed: 1,
            clock: "lockstep".into(),
            noise_scale: 1.0,
            sim_time_s: 150.0,
            wall_time_s: 1.0,
            realtime_factor: 150.0,
            judgement: Judgement {
                failures,
                wrong_mode_fraction: 0.0,
                cross_track_rms_m: rms,
                cross_track_max_m: 0.003,
                cross_track_smoothed_max_m: 0.0015,
                speed_rms_error_mps: 0.0013,
                min_tension_healthy_n: 0.45,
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

    fn by_id<'a>(c: &'a [Check], id: &str) -> &'a Check {
        c.iter().find(|c| c.id == id).unwrap_or_else(|| panic!("no check {id}"))
    }

    #[test]
    fn table1_defaults_pass_a_good_run_and_name_each_bound() {
        let req = Requirements::defaults(1.0, 0.01);
        let m = metrics(vec![failure("A", Some(0.08), Some(4.0), Some(0.001))], 0.0009);
        let ff = metrics(vec![failure("A", Some(0.08), Some(9.0), Some(0.004))], 0.0020);
        let c = judge(&req, &m, Some(&ff));
        assert!(c.iter().all(|c| c.ok), "{c:#?}");
        // Table-1 noise judges no raw maximum, and the speed bound is issue 19's 1.5 mm/s.
        assert!(c.iter().all(|c| c.id != "cross_track_max_m"));
        let s = by_id(&c, "speed_rms_error_mps");
        assert_eq!((s.bound, s.what.as_str()), (0.0015, "speed error rms ≤ 1.5 mm/s"));
        assert_eq!(by_id(&c, "A.rejoin_offset_m").bound, 0.02);
        let r = by_id(&c, "ff_only.cross_track_rms_ratio");
        assert!((r.value.unwrap() - 0.0020 / 0.0009).abs() < 1e-12 && r.bound == 1.5);
        assert_eq!(by_id(&c, "A.ff_only.recovery_time_s").bound, 9.0);
    }

    #[test]
    fn each_bound_fails_on_its_own() {
        let req = Requirements::defaults(1.0, 0.01);
        let ff = metrics(vec![failure("A", Some(0.08), Some(9.0), Some(0.004))], 0.0020);
        let failing = |m: Metrics| -> Vec<String> {
            judge(&req, &m, Some(&ff)).into_iter().filter(|c| !c.ok).map(|c| c.id).collect()
        };
        let good = || metrics(vec![failure("A", Some(0.08), Some(4.0), Some(0.001))], 0.0009);
        assert_eq!(failing(good()), Vec::<String>::new());
        let mut m = good();
        m.judgement.failures[0].detection_delay_s = None;
        assert_eq!(failing(m), ["A.detection_delay_s"]);
        let mut m = good();
        m.judgement.failures[0].recovery_time_s = Some(9.5);
        assert_eq!(failing(m), ["A.ff_only.recovery_time_s"], "9.5 s ≤ 10 s but slower than FF-only's 9 s");
        let mut m = good();
        m.judgement.failures[0].rejoin_offset_m = Some(0.021);
        assert_eq!(failing(m), ["A.rejoin_offset_m", "A.ff_only.rejoin_offset_m"]);
        let mut m = good();
        m.judgement.speed_rms_error_mps = 0.0016;
        assert_eq!(failing(m), ["speed_rms_error_mps"]);
        let mut m = good();
        m.judgement.min_tension_healthy_n = f64::NAN; // an FMU without tensions: not met
        assert_eq!(failing(m), ["min_tension_healthy_n"]);
        let mut m = good();
        m.judgement.path_completed = false;
        assert_eq!(failing(m), ["path_completed"]);
        let mut m = good();
        m.judgement.cross_track_rms_m = 0.0015; // 2.0 / 1.5 = 1.33 < 1.5
        assert_eq!(failing(m), ["ff_only.cross_track_rms_ratio"]);
    }

    #[test]
    fn ff_only_that_never_recovers_is_beaten_by_a_recovery_but_not_by_none() {
        let req = Requirements::defaults(1.0, 0.01);
        let ff = metrics(vec![failure("C", Some(0.1), None, None)], 0.01);
        let c = judge(&req, &metrics(vec![failure("C", Some(0.1), Some(7.0), Some(0.002))], 0.001), Some(&ff));
        assert!(by_id(&c, "C.ff_only.recovery_time_s").ok && by_id(&c, "C.ff_only.rejoin_offset_m").ok);
        let c = judge(&req, &metrics(vec![failure("C", Some(0.1), None, None)], 0.001), Some(&ff));
        assert!(!by_id(&c, "C.ff_only.recovery_time_s").ok && !by_id(&c, "C.ff_only.rejoin_offset_m").ok);
        // Without the paired run the §6.3 checks are there, and not met.
        let c = judge(&req, &metrics(vec![failure("C", Some(0.1), Some(7.0), Some(0.002))], 0.001), None);
        let unmet: Vec<&str> = c.iter().filter(|c| !c.ok).map(|c| c.id.as_str()).collect();
        assert_eq!(unmet, ["C.ff_only.recovery_time_s", "C.ff_only.rejoin_offset_m", "ff_only.cross_track_rms_ratio"]);
        assert!(c.iter().filter(|c| !c.ok).all(|c| c.what.ends_with("(no feedforward-only run)")));
        // A failure the feedforward-only run never had (placed by position, never reached):
        // no comparison, not met, and said so.
        let mut never = failure("C", None, None, None);
        never.at_s = f64::NAN;
        let ff = metrics(vec![never], 0.01);
        let c = judge(&req, &metrics(vec![failure("C", Some(0.1), Some(7.0), Some(0.002))], 0.001), Some(&ff));
        for id in ["C.ff_only.recovery_time_s", "C.ff_only.rejoin_offset_m"] {
            let ch = by_id(&c, id);
            assert!(!ch.ok && ch.what.ends_with("(the feedforward-only run never reached where it failed)"), "{ch:?}");
        }
    }

    #[test]
    fn noise_off_defaults_are_issue_5s() {
        let req = Requirements::defaults(0.0, 0.01);
        let c = judge(&req, &metrics(vec![], 0.0004), None);
        let ids: Vec<&str> = c.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "wrong_mode_fraction",
                "cross_track_rms_m",
                "cross_track_max_m",
                "speed_rms_error_mps",
                "min_tension_healthy_n",
                "path_completed"
            ]
        );
        let unmet: Vec<&str> = c.iter().filter(|c| !c.ok).map(|c| c.id.as_str()).collect();
        assert_eq!(unmet, ["cross_track_max_m", "speed_rms_error_mps"], "3 mm > 2 mm, 1.3 mm/s > 0.5 mm/s");
    }

    #[test]
    fn value_text_and_bounds_print_in_their_units() {
        let req = Requirements::defaults(1.0, 0.01);
        let c = judge(&req, &metrics(vec![failure("A", None, Some(4.1224), Some(0.00072))], 0.0009), None);
        assert_eq!(by_id(&c, "A.detection_delay_s").value_text(), "never");
        assert_eq!(by_id(&c, "A.rejoin_offset_m").value_text(), "0.720");
        assert_eq!(by_id(&c, "A.rejoin_offset_m").what, "A rejoin ≤ 20 mm");
        assert_eq!(by_id(&c, "path_completed").value_text(), "yes");
        assert_eq!(by_id(&c, "wrong_mode_fraction").what, "wrong mode ≤ 1 %");
    }

    #[test]
    fn the_scenario_table_overrides_a_bound_and_is_checked_by_key_and_line() {
        let short = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml")).unwrap();
        let s = crate::scenario::parse(&short, "short.toml", "short", &[]).unwrap();
        assert_eq!(Requirements::of(&s), Requirements::defaults(1.0, 0.01), "nothing written: the defaults");
        let text = format!("{short}\n[requirements]\nspeed_rms_error_mps = 0.002\nff_only = false\n");
        let s = crate::scenario::parse(&text, "t.toml", "t", &["model.noise_scale=0".into()]).unwrap();
        let r = Requirements::of(&s);
        assert_eq!((r.speed_rms_error_mps, r.ff_only, r.cross_track_rms_m), (0.002, false, 0.0005));
        assert!(s.to_toml().contains("[requirements]\nspeed_rms_error_mps = 0.002"), "written out as given");
        let line = text.lines().count() - 1;
        let bad = text.replace("speed_rms_error_mps = 0.002", "speed_rms_error_mps = -0.002");
        let e = crate::scenario::parse(&bad, "t.toml", "t", &[]).unwrap_err().to_string();
        assert!(e.contains(&format!("line {line}: `requirements.speed_rms_error_mps` = -0.002")), "{e}");
        let e = crate::scenario::parse(&short, "t.toml", "t", &["requirements.ff_only_set=[\"lqr\"]".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("requirements.ff_only_set[0]"), "{e}");
        let e =
            crate::scenario::parse(&short, "t.toml", "t", &["requirements.speed=1".into()]).unwrap_err().to_string();
        assert!(e.contains("unknown field `speed`"), "{e}");
    }
}
