//! Issue 20, "bad input never panics", for the command line: every flag that takes a
//! number refuses NaN, infinity, negative and absurd values by name with exit code 2,
//! before anything runs, instead of panicking deep inside (`Duration::from_secs_f64`, an
//! overflowing deadline). Each case runs the binary and reads its exit code and stderr.

use std::process::Command;

fn rcdpr(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rcdpr"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rcdpr");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Exit code 2, the flag or key named, no panic.
fn refused(args: &[&str], names: &str) {
    let (code, err) = rcdpr(args);
    assert!(!err.contains("panicked at"), "{args:?} panicked:\n{err}");
    assert_eq!(code, Some(2), "{args:?}:\n{err}");
    assert!(err.contains(names), "{args:?} does not name {names}:\n{err}");
}

const SHORT: &str = "scenarios/short.toml";

#[test]
fn scenario_numbers_given_with_set_are_refused_by_key() {
    for v in ["nan", "inf", "-inf", "-1", "0", "1e-308", "1e308", "NaN", "x", ""] {
        let set = format!("run.speed={v}");
        refused(&["simulate", SHORT, "--set", &set, "--out", "/nonexistent/never-written"], "run.speed");
    }
    for (set, key) in [
        ("run.duration_s=1e308", "run.duration_s"),
        ("run.duration_s=nan", "run.duration_s"),
        ("rates.ff_hz=3e-62", "rates.ff_hz"),
        ("path.spacing_m=5e-324", "path.spacing_m"),
        ("failure[99].at_s=1", "failure[99].at_s"),
        ("run.seed=", "run.seed="),
    ] {
        refused(&["validate", SHORT, "--set", set], key);
    }
}

#[test]
fn speed_is_refused_by_name() {
    for v in ["nan", "NaN", "inf", "-inf", "-1", "0", "1e-308", "1e308", "fast"] {
        let speed = format!("--speed={v}");
        refused(&["launch", SHORT, "--clock", "realtime", &speed, "--out", "/nonexistent/never-written"], "--speed");
        refused(&["plant", SHORT, "--run-id", "x", &speed], "--speed");
    }
}

#[test]
fn timeouts_are_refused_by_name() {
    for flag in ["--peer-timeout-s", "--startup-timeout-s", "--external-timeout-s", "--max-silence-s"] {
        for v in ["NaN", "nan", "inf", "-inf", "-1", "1e9", "x"] {
            let arg = format!("{flag}={v}");
            refused(&["launch", SHORT, &arg, "--out", "/nonexistent/never-written"], flag);
        }
    }
    for v in ["NaN", "inf", "-1", "1e300"] {
        let arg = format!("--peer-timeout-s={v}");
        refused(&["estimator", SHORT, "--run-id", "x", &arg], "--peer-timeout-s");
    }
}

#[test]
fn integer_flags_are_refused_by_name() {
    // A start near u64::MAX overflowed the realtime deadlines `t0 + t / speed`.
    for v in [&u64::MAX.to_string(), "18446744073709551616", "-1", "nan", "1e9"] {
        let arg = format!("--t0-mono-ns={v}");
        refused(&["controller", SHORT, "--run-id", "x", "--clock", "realtime", &arg], "--t0-mono-ns");
    }
    for v in ["-1", "x", "99999999999999999999999"] {
        let arg = format!("--affinity={v}");
        refused(&["launch", SHORT, &arg, "--out", "/nonexistent/never-written"], "--affinity");
    }
    for v in ["", "has space", "a/b", &"x".repeat(65)] {
        let arg = format!("--run-id={v}");
        refused(&["launch", SHORT, &arg, "--out", "/nonexistent/never-written"], "--run-id");
        refused(&["plant", SHORT, &arg], "--run-id");
    }
    for v in ["0", "-1", "4294967296"] {
        let arg = format!("--launcher-pid={v}");
        refused(&["plant", SHORT, "--run-id", "x", &arg], "--launcher-pid");
    }
}
