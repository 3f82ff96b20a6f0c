//! Ranges and consistency: every crate's own `validate` ([`ParamError`]s with their key
//! paths), and the cross-section checks — rates divide the plant rate, the path lies inside
//! the frame, failures lie inside the run, no cable fails twice, the failed set is a
//! working mode, the plant and impairment entries are consistent.

use std::path::Path;

use rcdpr_core::trigger::PathFailure;
use rcdpr_plant::{Cable, CableFailure, CableSet, Mode, ParamError};

use super::schema::ScenarioFile;
use super::{ImpairmentEntry, MAX_IMPAIRMENT_MS, PlantKind, PlantSection, StartValue};

/// The longest run, s (about 11.6 days of sim time): sim time is counted in ns in a `u64`,
/// and a realtime run at the slowest speed must still end within that count.
pub const MAX_DURATION_S: f64 = 1e6;

/// The accepted real-time factors `run.speed` (`--speed`): from a thousandth to a thousand
/// times real time.
pub const SPEED_RANGE: (f64, f64) = (1e-3, 1e3);

/// The most plant ticks in one period of a stage (and LQR periods in a feedforward period).
pub const MAX_TICKS_PER_PERIOD: f64 = 1e9;

/// The finest waypoint spacing `path.spacing_m`, m: 0.1 mm, the joint noise σ (Table 1).
/// Finer spacings only multiply the waypoints (a spacing near 0 would never finish).
pub const MIN_SPACING_M: f64 = 1e-4;

/// `[plant]`: what can be checked without opening the FMU (its variables are checked when
/// the plant is built: `rcdpr validate` and the launcher do that before a run starts).
fn validate_plant(p: &PlantSection, errs: &mut Vec<ParamError>) {
    match (p.kind, &p.fmu) {
        (PlantKind::Fmu, None) => errs.push(ParamError::new(
            "plant.fmu".into(),
            "missing",
            "the path of the .fmu file (plant.kind = \"fmu\")".into(),
        )),
        (PlantKind::Fmu, Some(f)) => {
            if !Path::new(f).is_file() {
                errs.push(ParamError::new(
                    "plant.fmu".into(),
                    format!("\"{f}\""),
                    "an existing .fmu file (a relative path is taken from the scenario file's directory)".into(),
                ));
            }
        }
        (PlantKind::Native, _) => {
            let native = PlantSection { kind: PlantKind::Native, ..PlantSection::default() };
            if *p != native {
                errs.push(ParamError::new(
                    "plant.kind".into(),
                    "\"native\"",
                    "\"fmu\" when plant.fmu, plant.parameters, plant.noise, [plant.start] or [plant.map] are given"
                        .into(),
                ));
            }
        }
    }
    for (name, v) in &p.start {
        if let StartValue::Real(x) = v
            && !x.is_finite()
        {
            errs.push(ParamError::new(format!("plant.start.{name}"), x, "a finite number".into()));
        }
    }
    for (key, len, names) in p.map.entries() {
        let Some(names) = names else { continue };
        if names.len() != len || names.iter().any(|n| n.is_empty()) {
            errs.push(ParamError::new(
                format!("plant.map.{key}"),
                format!("{names:?}"),
                format!("{len} non-empty FMU variable names"),
            ));
        }
    }
}

/// `[[impairment]]`: known channels, each at most once, values in range.
fn validate_impairments(imps: &[ImpairmentEntry], errs: &mut Vec<ParamError>) {
    let mut seen: Vec<&str> = Vec::new();
    for (i, m) in imps.iter().enumerate() {
        let key = |k: &str| format!("impairment[{i}].{k}");
        if !["measurement", "estimate", "command"].contains(&m.channel.as_str()) {
            errs.push(ParamError::new(
                key("channel"),
                format!("\"{}\"", m.channel),
                "one of \"measurement\", \"estimate\", \"command\"".into(),
            ));
        } else if seen.contains(&m.channel.as_str()) {
            errs.push(ParamError::new(
                key("channel"),
                format!("\"{}\"", m.channel),
                "a channel not impaired by an earlier entry (one entry per channel)".into(),
            ));
        }
        seen.push(&m.channel);
        for (k, v) in [("delay_ms", m.delay_ms), ("jitter_ms", m.jitter_ms)] {
            if !(v.is_finite() && (0.0..=MAX_IMPAIRMENT_MS).contains(&v)) {
                errs.push(ParamError::new(key(k), v, format!("a number of ms from 0 to {MAX_IMPAIRMENT_MS}")));
            }
        }
        if !(m.drop_prob.is_finite() && (0.0..1.0).contains(&m.drop_prob)) {
            errs.push(ParamError::new(key("drop_prob"), m.drop_prob, "a probability 0 ≤ p < 1".into()));
        }
        if m.every == 0 || m.every > 1_000_000 {
            errs.push(ParamError::new(key("every"), m.every, "a whole number from 1 to 1000000".into()));
        }
    }
}

/// A scenario's failures: those placed in time, by onset, and those placed by path
/// position, by position.
pub(super) struct Failures {
    pub(super) timed: Vec<CableFailure>,
    pub(super) placed: Vec<PathFailure>,
}

/// Cross-section checks plus every crate's own range checks.
pub(super) fn validate(file: &ScenarioFile) -> (Failures, Vec<ParamError>) {
    let mut errs = Vec::new();
    let run = &file.run;
    let r = &file.rates;
    if !(run.duration_s.is_finite() && run.duration_s > 0.0 && run.duration_s <= MAX_DURATION_S) {
        errs.push(ParamError::new(
            "run.duration_s".into(),
            run.duration_s,
            format!("a finite number > 0 and at most {MAX_DURATION_S:e} s"),
        ));
    } else if r.plant_hz.is_finite() && r.plant_hz > 0.0 && run.duration_s * r.plant_hz < 1.0 - 1e-9 {
        errs.push(ParamError::new(
            "run.duration_s".into(),
            run.duration_s,
            format!("at least one plant period, 1 / plant_hz = {} s", 1.0 / r.plant_hz),
        ));
    }
    if i64::try_from(run.seed).is_err() {
        // TOML integers are i64: a larger seed would not print into the resolved scenario
        // every launched role reads.
        errs.push(ParamError::new("run.seed".into(), run.seed, format!("an integer from 0 to {}", i64::MAX)));
    }
    if !(run.speed.is_finite() && (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&run.speed)) {
        errs.push(ParamError::new(
            "run.speed".into(),
            run.speed,
            format!("a real-time factor from {} to {}", SPEED_RANGE.0, SPEED_RANGE.1),
        ));
    }

    ParamError::positive(&mut errs, "rates", "plant_hz", r.plant_hz);
    let period_ns = 1e9 / r.plant_hz;
    if r.plant_hz.is_finite() && r.plant_hz > 0.0 && ((period_ns - period_ns.round()).abs() > 1e-6 || period_ns < 1.0) {
        errs.push(ParamError::new(
            "rates.plant_hz".into(),
            r.plant_hz,
            "a rate whose period is a whole number of nanoseconds, at most 1e9 Hz (sim time is counted in ns)".into(),
        ));
    }
    // Each stage runs every whole number of ticks of the stage it is paced by (the feedforward
    // by the LQR, §5.4), and no more than MAX_TICKS_PER_PERIOD of them: past that the ratio
    // is no longer an exact integer in f64 and the schedule's tick counts overflow.
    for (name, hz, of_name, of_hz) in [
        ("estimator_hz", r.estimator_hz, "plant_hz", r.plant_hz),
        ("lqr_hz", r.lqr_hz, "plant_hz", r.plant_hz),
        ("ff_hz", r.ff_hz, "lqr_hz", r.lqr_hz),
    ] {
        if !(hz.is_finite() && hz > 0.0) {
            errs.push(ParamError::new(format!("rates.{name}"), hz, "a rate > 0 Hz".into()));
        } else if of_hz.is_finite() && of_hz > 0.0 {
            let ratio = of_hz / hz;
            if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-9 || ratio > MAX_TICKS_PER_PERIOD {
                errs.push(ParamError::new(
                    format!("rates.{name}"),
                    hz,
                    format!(
                        "a rate that divides {of_name} = {of_hz} (an integer number of its periods, at most \
                         {MAX_TICKS_PER_PERIOD:e})"
                    ),
                ));
            }
        }
    }

    let m = &file.model;
    ParamError::non_negative(&mut errs, "model", "noise_scale", m.noise_scale);
    ParamError::non_negative(&mut errs, "model", "failure_ramp_s", m.failure_ramp_s);
    m.geometry.validate("model.geometry", &mut errs);
    m.body.validate("model.body", &mut errs);
    m.slider.validate("model.slider", &mut errs);
    m.winch.validate("model.winch", &mut errs);
    m.noise.validate("model.noise", &mut errs);
    file.controller.validate("controller", &mut errs);
    // The commanded sliders stay in [margin, l_b − margin]: an empty interval leaves no
    // command to clamp to (and `f64::clamp` panics on it).
    let margin = file.controller.limits.slider_margin_m;
    if margin.is_finite() && m.geometry.rail_span_m.is_finite() && 2.0 * margin >= m.geometry.rail_span_m {
        errs.push(ParamError::new(
            "controller.limits.slider_margin_m".into(),
            margin,
            format!("less than half the rail span, model.geometry.rail_span_m / 2 = {}", m.geometry.rail_span_m / 2.0),
        ));
    }
    file.estimator.validate("estimator", &mut errs);
    ParamError::positive(&mut errs, "metrics", "recovery_threshold_m", file.metrics.recovery_threshold_m);
    file.record.validate(&mut errs);
    file.live.validate(&mut errs);
    file.realtime.validate(&file.rates, run.speed, &mut errs);

    let p = &file.path;
    if !(p.spacing_m.is_finite() && p.spacing_m >= MIN_SPACING_M) {
        errs.push(ParamError::new(
            "path.spacing_m".into(),
            p.spacing_m,
            format!("a finite number ≥ {MIN_SPACING_M} m (the path holds one waypoint per spacing)"),
        ));
    }
    ParamError::positive(&mut errs, "path", "speed_mps", p.speed_mps);
    if p.points.len() < 2 {
        errs.push(ParamError::new("path.points".into(), p.points.len(), "at least 2 points".into()));
    }
    let side = m.geometry.frame_side_m;
    let margin = 0.5 * m.geometry.ee_width_m.hypot(m.geometry.ee_height_m);
    let mut length = 0.0;
    for (i, q) in p.points.iter().enumerate() {
        let inside = q.iter().all(|c| c.is_finite() && *c >= margin && *c <= side - margin);
        if !inside {
            errs.push(ParamError::new(
                format!("path.points[{i}]"),
                format!("[{}, {}]", q[0], q[1]),
                format!("a point inside the frame, {margin:.3} m clear of its sides (0..{side} m)"),
            ));
        }
        if i > 0 {
            let d = (q[0] - p.points[i - 1][0]).hypot(q[1] - p.points[i - 1][1]);
            if d == 0.0 {
                errs.push(ParamError::new(
                    format!("path.points[{i}]"),
                    "a repeated point",
                    "distinct consecutive points".into(),
                ));
            }
            length += d;
        }
    }
    if p.spacing_m > 0.0 && length > 0.0 && p.spacing_m > length {
        errs.push(ParamError::new(
            "path.spacing_m".into(),
            p.spacing_m,
            format!("at most the path length {length:.4} m"),
        ));
    }

    validate_plant(&file.plant, &mut errs);
    file.requirements.validate("requirements", &mut errs);
    validate_impairments(&file.impairment, &mut errs);

    let mut failures = Vec::new();
    let mut placed = Vec::new();
    let mut failed = CableSet::EMPTY;
    for (i, f) in file.failure.iter().enumerate() {
        let cable = Cable::parse(&f.cable);
        if cable.is_none() {
            errs.push(ParamError::new(
                format!("failure[{i}].cable"),
                format!("\"{}\"", f.cable),
                "one of \"A\", \"B\", \"C\", \"D\"".into(),
            ));
        }
        match (f.at_s, f.at_path_m) {
            (Some(at_s), None) => {
                if !(at_s.is_finite() && at_s > 0.0 && at_s < run.duration_s) {
                    errs.push(ParamError::new(
                        format!("failure[{i}].at_s"),
                        at_s,
                        format!("a time inside the run, 0 < at_s < run.duration_s = {}", run.duration_s),
                    ));
                }
            }
            (None, Some(at)) => {
                if !(at.is_finite() && at > 0.0 && at < length) {
                    errs.push(ParamError::new(
                        format!("failure[{i}].at_path_m"),
                        at,
                        format!("a position along the path, 0 < at_path_m < the path length {length:.4} m"),
                    ));
                }
            }
            (Some(at_s), Some(_)) => errs.push(ParamError::new(
                format!("failure[{i}].at_path_m"),
                format!("{} together with at_s = {at_s}", f.at_path_m.unwrap_or(f64::NAN)),
                "one of at_s (a time) and at_path_m (a position along the path), not both".into(),
            )),
            (None, None) => errs.push(ParamError::new(
                format!("failure[{i}].at_s"),
                "missing",
                "a time (at_s) or a position along the path (at_path_m) at which the cable fails".into(),
            )),
        }
        let ramp = f.ramp_s.unwrap_or(m.failure_ramp_s);
        if !(ramp.is_finite() && ramp >= 0.0) {
            errs.push(ParamError::new(format!("failure[{i}].ramp_s"), ramp, "a finite number ≥ 0".into()));
        }
        let Some(cable) = cable else { continue };
        if failed.contains(cable) {
            errs.push(ParamError::new(
                format!("failure[{i}].cable"),
                format!("\"{}\"", f.cable),
                "a cable that has not failed already (each cable fails at most once)".into(),
            ));
        }
        failed = failed.with(cable);
        match (f.at_s, f.at_path_m) {
            (Some(at_s), None) => failures.push(CableFailure { cable, at_s, ramp_s: ramp }),
            (None, Some(at_path_m)) => placed.push(PathFailure { cable, at_path_m, ramp_s: ramp }),
            _ => {}
        }
    }
    if Mode::from_failed(failed).is_none() {
        errs.push(ParamError::new(
            "failure".into(),
            failed.iter().map(|c| c.letter().to_string()).collect::<Vec<_>>().join("+"),
            "failures that leave a working mode (none, one cable, A+C or B+D; docs/MODEL.md)".into(),
        ));
    }
    failures.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    placed.sort_by(|a, b| a.at_path_m.total_cmp(&b.at_path_m));
    (Failures { timed: failures, placed }, errs)
}
