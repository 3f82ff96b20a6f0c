//! Scenario loading: the shipped scenarios are valid; each kind of bad input is refused
//! before anything runs, with a message naming the key (and its line), and `rcdpr
//! validate` maps that to exit code 2 without a panic.

mod common;

use std::process::Command;

use rcdpr::scenario::{self, ScenarioError};

const PAPER: &str = include_str!("../scenarios/paper.toml");

fn with(from: &str, to: &str) -> String {
    assert!(PAPER.contains(from), "test fixture: `{from}` not in paper.toml");
    PAPER.replacen(from, to, 1)
}

fn refused(text: &str) -> String {
    match scenario::parse(text, "test.toml", "test", &[]) {
        Ok(_) => panic!("accepted a bad scenario"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_scenarios_are_valid() {
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            scenario::load(&path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
    let s = scenario::parse(PAPER, "paper.toml", "paper", &[]).unwrap();
    assert_eq!(s.failures.len(), 2);
    assert_eq!(s.true_mode(0.0).number(), 1);
    assert_eq!(s.true_mode(50.0).number(), 2);
    assert_eq!(s.true_mode(100.0).number(), 6);
    // The resolved configuration parses back to the same scenario.
    let again = scenario::parse(&s.to_toml(), "resolved", "paper", &[]).unwrap();
    assert_eq!(again.file, s.file);
}

#[test]
fn misspelt_key_is_named_with_its_line() {
    let msg = refused(&with("k0_n = 5.0", "k0n = 5.0"));
    assert!(msg.contains("unknown field `k0n`"), "{msg}");
    assert!(msg.contains("line 91"), "{msg}");
}

#[test]
fn unknown_cable_is_named() {
    let msg = refused(&with("cable = \"C\"", "cable = \"E\""));
    assert!(msg.contains("failure[1].cable") && msg.contains("\"E\""), "{msg}");
}

#[test]
fn negative_rate_is_named() {
    let msg = refused(&with("lqr_hz = 50.0", "lqr_hz = -50.0"));
    assert!(msg.contains("rates.lqr_hz") && msg.contains("-50") && msg.contains("line 18"), "{msg}");
}

#[test]
fn rate_must_divide_the_plant_rate() {
    let msg = refused(&with("lqr_hz = 50.0", "lqr_hz = 300.0"));
    assert!(msg.contains("rates.lqr_hz") && msg.contains("divides plant_hz"), "{msg}");
}

#[test]
fn failure_after_the_end_of_the_run_is_named() {
    let msg = refused(&with("at_s = 80.0", "at_s = 180.0"));
    assert!(msg.contains("failure[1].at_s") && msg.contains("180"), "{msg}");
}

#[test]
fn a_cable_cannot_fail_twice_and_the_result_must_be_a_working_mode() {
    let msg = refused(&with("cable = \"C\"", "cable = \"A\""));
    assert!(msg.contains("failure[1].cable") && msg.contains("fails at most once"), "{msg}");
    let msg = refused(&with("cable = \"C\"", "cable = \"B\""));
    assert!(msg.contains("A+B") && msg.contains("working mode"), "{msg}");
}

#[test]
fn path_outside_the_frame_is_named() {
    let msg = refused(&with("[0.2500, 0.4300]", "[0.9, 0.43]"));
    assert!(msg.contains("path.points[0]"), "{msg}");
}

#[test]
fn out_of_range_model_parameter_is_named_with_its_line() {
    let msg = refused(&with("mass_kg = 0.5", "mass_kg = -0.5"));
    assert!(msg.contains("model.body.mass_kg") && msg.contains("line 90"), "{msg}");
}

#[test]
fn overrides_are_applied_before_validation() {
    let s = scenario::parse(PAPER, "p", "p", &["run.seed=42".into(), "model.noise_scale=0".into()]).unwrap();
    assert_eq!(s.file.run.seed, 42);
    assert_eq!(s.file.model.noise_scale, 0.0);
    let e = scenario::parse(PAPER, "p", "p", &["run.seed".into()]).unwrap_err();
    assert!(matches!(e, ScenarioError::Override(_)));
    let msg = scenario::parse(PAPER, "p", "p", &["rates.ff_hz=-1".into()]).unwrap_err().to_string();
    assert!(msg.contains("rates.ff_hz"), "{msg}");
    // An entry of an array of tables, 0-based like the error messages.
    let s = scenario::parse(PAPER, "p", "p", &["run.duration_s=60".into(), "failure[1].at_s=55".into()]).unwrap();
    assert_eq!((s.failures[0].at_s, s.failures[1].at_s), (40.0, 55.0));
    let e = scenario::parse(PAPER, "p", "p", &["failure[2].at_s=55".into()]).unwrap_err();
    assert!(e.to_string().contains("has 2 [[failure]] entries"), "{e}");
    let e = scenario::parse(PAPER, "p", "p", &["failure[x].at_s=55".into()]).unwrap_err();
    assert!(matches!(e, ScenarioError::Override(_)), "{e}");
}

#[test]
fn validate_command_exit_codes() {
    let exe = env!("CARGO_BIN_EXE_rcdpr");
    let ok = Command::new(exe)
        .args(["validate", "scenarios/paper.toml"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(ok.status.code(), Some(0), "{}", String::from_utf8_lossy(&ok.stderr));
    let out = String::from_utf8_lossy(&ok.stdout);
    assert!(out.contains("[model.slider]") && out.contains("noise_scale"), "{out}");

    let dir = std::env::temp_dir().join(format!("rcdpr-validate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (from, to, key)) in [
        ("k0_n = 5.0", "k0n = 5.0", "k0n"),
        ("cable = \"C\"", "cable = \"E\"", "failure[1].cable"),
        ("lqr_hz = 50.0", "lqr_hz = -50.0", "rates.lqr_hz"),
        ("at_s = 80.0", "at_s = 180.0", "failure[1].at_s"),
    ]
    .into_iter()
    .enumerate()
    {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, with(from, to)).unwrap();
        let out = Command::new(exe).arg("validate").arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(key), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let missing = Command::new(exe).args(["validate", "/nonexistent/x.toml"]).output().unwrap();
    assert_eq!(missing.status.code(), Some(2));
}

// Regression tests for what the property test (`tests/scenario_props.rs`) found: each input
// was accepted and then panicked, overflowed or never finished while building the run.

fn refused_with(overrides: &[&str]) -> String {
    common::refused_scenario(PAPER, "test.toml", overrides)
}

#[test]
fn a_waypoint_spacing_near_zero_is_refused_not_an_endless_path() {
    // Was accepted (> 0), and `Path::from_polyline` then pushed waypoints until out of memory.
    for v in ["1e-300", "5e-324", "1e-5"] {
        let msg = refused_with(&[&format!("path.spacing_m={v}")]);
        assert!(msg.contains("path.spacing_m") && msg.contains("line 63"), "{msg}");
    }
}

#[test]
fn a_rate_too_far_below_its_pacing_rate_is_refused_not_an_overflow() {
    // 50 Hz / 3e-62 Hz is a whole number in f64: was accepted, and `Schedule::new` then
    // overflowed multiplying the tick counts.
    let msg = refused_with(&["rates.ff_hz=3.3e-62"]);
    assert!(msg.contains("rates.ff_hz") && msg.contains("divides lqr_hz"), "{msg}");
    let msg = refused_with(&["rates.lqr_hz=1e-300"]);
    assert!(msg.contains("rates.lqr_hz") && msg.contains("divides plant_hz"), "{msg}");
}

#[test]
fn the_feedforward_rate_must_divide_the_lqr_rate() {
    // 40 Hz divides 1000 Hz but not 50 Hz: was accepted, and the run then failed to build
    // its schedule, with no key or line.
    let msg = refused_with(&["rates.ff_hz=40"]);
    assert!(msg.contains("rates.ff_hz") && msg.contains("divides lqr_hz = 50") && msg.contains("line 19"), "{msg}");
    let msg = refused_with(&["rates.ff_hz=100"]);
    assert!(msg.contains("rates.ff_hz") && msg.contains("divides lqr_hz"), "{msg}");
}

#[test]
fn an_absurd_duration_or_speed_is_refused_by_name() {
    // Sim time is counted in ns in a u64: 1e308 s was accepted and its tick count saturated.
    let msg = refused_with(&["run.duration_s=1e308"]);
    assert!(msg.contains("run.duration_s") && msg.contains("line 10"), "{msg}");
    // Shorter than one plant tick: a run of no step.
    let msg = refused_with(&["run.duration_s=1e-9"]);
    assert!(msg.contains("run.duration_s") && msg.contains("one plant period"), "{msg}");
    // A realtime deadline is t / speed: 1e-308 made it infinite.
    for v in ["1e-308", "1e308", "nan", "inf", "-1", "0"] {
        let msg = refused_with(&[&format!("run.speed={v}")]);
        assert!(msg.contains("run.speed") && msg.contains("real-time factor"), "{v}: {msg}");
    }
    // A plant rate above 1 GHz has a period under the 1 ns sim-time unit.
    let msg = refused_with(&["rates.plant_hz=1e16"]);
    assert!(msg.contains("rates.plant_hz") && msg.contains("at most 1e9 Hz"), "{msg}");
}

#[test]
fn a_slider_margin_of_half_the_rail_or_more_is_refused_not_a_clamp_panic() {
    // Was accepted, and `JointLimits::clamp` then panicked (`f64::clamp` with min > max)
    // building the controller.
    let msg = refused_with(&["controller.limits.slider_margin_m=1"]);
    assert!(msg.contains("controller.limits.slider_margin_m") && msg.contains("rail_span_m / 2 = 0.28"), "{msg}");
    assert!(scenario::parse(PAPER, "p", "p", &["controller.limits.slider_margin_m=0.1".into()]).is_ok());
}

#[test]
fn a_seed_toml_cannot_print_is_refused() {
    // u64::MAX was accepted, and the resolved scenario every launched role reads then read
    // "# cannot print the configuration" (TOML integers are i64).
    let msg = refused(&with("seed = 1 ", "seed = 18446744073709551615 "));
    assert!(msg.contains("run.seed") && msg.contains("9223372036854775807"), "{msg}");
    // `toml` reads the integer, `toml_edit` (the line lookup) does not: the message must not
    // call the written value a default.
    assert!(!msg.contains("default value"), "{msg}");
    let s = scenario::parse(PAPER, "p", "p", &[format!("run.seed={}", i64::MAX)]).unwrap();
    assert!(scenario::parse(&s.to_toml(), "resolved", "p", &[]).is_ok());
}

#[test]
fn record_section_defaults_to_every_channel_zstd_and_refuses_unknown_or_repeated_channels() {
    let s = scenario::parse(PAPER, "paper.toml", "paper", &[]).unwrap();
    assert_eq!(s.file.record.channels, scenario::RECORD_CHANNELS);
    assert_eq!(s.file.record.compression, scenario::RecordCompression::Zstd);
    let subset =
        ["record.channels=[\"plant/truth\", \"controller/plan\"]".to_string(), "record.compression=lz4".into()];
    let s = scenario::parse(PAPER, "paper.toml", "paper", &subset).unwrap();
    assert!(s.file.record.records("plant/truth") && !s.file.record.records("plant/measurement"));
    assert_eq!(s.file.record.compression, scenario::RecordCompression::Lz4);
    let again = scenario::parse(&s.to_toml(), "resolved", "paper", &[]).unwrap();
    assert_eq!(again.file.record, s.file.record, "the resolved scenario keeps the subset");

    let all = "channels = [\"plant/measurement\", \"plant/truth\", \"estimator/estimate\", \"controller/command\", \"controller/plan\"]";
    let bad = with(all, "channels = [\"plant/truth\", \"plant/tru\", \"plant/truth\"]");
    let msg = refused(&bad);
    let line = bad.lines().position(|l| l.starts_with("channels = [")).unwrap() + 1;
    assert!(msg.contains(&format!("line {line}: `record.channels[1]` = \"plant/tru\"")), "{msg}");
    assert!(msg.contains("expected one of \"plant/measurement\", \"plant/truth\""), "{msg}");
    assert!(msg.contains("`record.channels[2]` = \"plant/truth\": expected a channel not already listed"), "{msg}");
    let msg = refused(&with("compression = \"zstd\"", "compression = \"gzip\""));
    assert!(msg.contains("unknown variant `gzip`, expected one of `zstd`, `lz4`, `none`"), "{msg}");
}

#[test]
fn a_pass_rate_outside_0_to_1_is_refused_by_name() {
    for v in ["0", "-0.5", "1.01", "nan", "inf"] {
        let msg = refused_with(&[&format!("requirements.pass_rate={v}")]);
        assert!(msg.contains("requirements.pass_rate") && msg.contains("a rate in (0, 1]"), "{v}: {msg}");
    }
    let s = rcdpr::scenario::parse(PAPER, "test.toml", "test", &["requirements.pass_rate=0.9".to_string()])
        .expect("0.9 is a pass rate");
    assert_eq!(rcdpr::requirements::Requirements::of(&s).pass_rate, 0.9);
}
