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
        refused(&["simulate", SHORT, "--set", &set, "--out", "Cargo.toml/never-written"], "run.speed");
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
        refused(&["launch", SHORT, "--clock", "realtime", &speed, "--out", "Cargo.toml/never-written"], "--speed");
        refused(&["plant", SHORT, "--run-id", "x", &speed], "--speed");
    }
}

#[test]
fn timeouts_are_refused_by_name() {
    for flag in ["--peer-timeout-s", "--startup-timeout-s", "--external-timeout-s", "--max-silence-s"] {
        for v in ["NaN", "nan", "inf", "-inf", "-1", "1e9", "x"] {
            let arg = format!("{flag}={v}");
            refused(&["launch", SHORT, &arg, "--out", "Cargo.toml/never-written"], flag);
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
        refused(&["launch", SHORT, &arg, "--out", "Cargo.toml/never-written"], "--affinity");
    }
    for v in ["", "has space", "a/b", &"x".repeat(65)] {
        let arg = format!("--run-id={v}");
        refused(&["launch", SHORT, &arg, "--out", "Cargo.toml/never-written"], "--run-id");
        refused(&["plant", SHORT, &arg], "--run-id");
    }
    for v in ["0", "-1", "4294967296"] {
        let arg = format!("--launcher-pid={v}");
        refused(&["plant", SHORT, "--run-id", "x", &arg], "--launcher-pid");
    }
}

#[test]
fn sweep_stress_and_bench_numbers_are_refused_by_name() {
    // An --out under a regular file can never be created, so nothing runs even if a
    // value were let through.
    const OUT: &str = "Cargo.toml/never-written";
    for v in ["nan", "inf", "0", "1e9", "x", "18446744073709551616", "3..1", "1,nan", ","] {
        let arg = format!("--seeds={v}");
        refused(&["sweep", SHORT, &arg, "--out", OUT], "--seeds");
        refused(&["stress", SHORT, &arg, "--out", OUT], "--seeds");
    }
    for v in ["0", "-1", "nan", "1025", "x"] {
        refused(&["sweep", SHORT, &format!("--jobs={v}"), "--out", OUT], "--jobs");
    }
    for v in ["0/1", "2/1", "1/0", "-1/2", "nan/2", "1/", "18446744073709551616/2"] {
        refused(&["sweep", SHORT, &format!("--shard={v}"), "--out", OUT], "--shard");
    }
    for flag in ["--delay-ms", "--jitter-ms", "--drop"] {
        for v in ["nan", "inf", "-1", "1e9", "x", "1,nan", ""] {
            refused(&["stress", SHORT, "--seeds", "1", &format!("{flag}={v}"), "--out", OUT], flag);
        }
    }
    for v in ["0", "-1", "nan", "4294967296"] {
        refused(&["stress", SHORT, "--seeds", "1", &format!("--every={v}"), "--out", OUT], "--every");
    }
    for v in ["0", "nan", "inf", "1e9", "-1", "18446744073709551616"] {
        refused(&["bench", "ipc", &format!("--samples={v}"), "--out", OUT], "--samples");
    }
}

#[test]
fn an_out_that_cannot_be_written_is_refused_before_any_work() {
    // Not after the runs or the minutes of measuring: up front, naming the directory.
    for args in [
        &["sweep", SHORT, "--seeds", "1", "--out", "Cargo.toml/x"][..],
        &["stress", SHORT, "--seeds", "1", "--out", "Cargo.toml/x"][..],
        &["bench", "ipc", "--samples", "10", "--out", "Cargo.toml/x"][..],
        &["simulate", SHORT, "--out", "Cargo.toml/x"][..],
        &["launch", SHORT, "--out", "Cargo.toml/x"][..],
    ] {
        refused(args, "Cargo.toml/x");
    }
}
