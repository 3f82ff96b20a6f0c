//! FMUs as the plant (`[plant] kind = "fmu"`), with real processes:
//!
//! - our own plant exported as an FMU (FMI 2.0 and 3.0) is the native plant bit for bit,
//!   noise on, in `simulate` and in a lockstep `launch`;
//! - a third-party FMU (the point mass on four springs of `fmi-host/tests/fmus/springs.c`,
//!   compiled here) runs the closed loop: the failure schedule reaches it through its
//!   health inputs, its outputs reach the wire, and what it cannot provide is absent, not
//!   invented;
//! - a faulty FMU (SIGSEGV, `fmi2Error`, a hang, at a given step): only the plant process
//!   dies or is stopped, the launcher exits non-zero naming the plant, the FMU and the
//!   cause, and the recording up to the fault is readable.
//!
//! The exported FMU packages `librcdpr_fmu.so`, which cargo builds with the `rcdpr` binary
//! (the root package depends on `rcdpr-fmu`, whose library is also a `cdylib`).

mod common;

#[path = "../fmi-host/tests/support/mod.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Instant;

use common::{Output, Running, assert_same_csv, is_zombie, metrics, ok, read};

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fmu-plant-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn start(args: &[&str]) -> Running {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    common::spawn(cmd, format!("rcdpr {}", args.join(" ")))
}

fn run(args: &[&str]) -> Output {
    start(args).finish()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Our plant exported as an FMU of FMI version `v` (2 or 3), once per test binary.
fn our_fmu(v: u8) -> PathBuf {
    static FMUS: OnceLock<[PathBuf; 2]> = OnceLock::new();
    let fmus = FMUS.get_or_init(|| {
        let dir = scratch("export");
        // The library cargo built with the binary (found by `fmu export` itself).
        [2, 3].map(|v| {
            let out = dir.join(format!("rcdpr_plant_fmi{v}.fmu"));
            ok(run(&["fmu", "export", "--fmi", &v.to_string(), "--out", s(&out)]));
            out
        })
    });
    fmus[(v - 2) as usize].clone()
}

/// `rcdpr simulate` of the short scenario with the native plant, once.
fn native() -> (Vec<u8>, serde_json::Value) {
    static NATIVE: OnceLock<(Vec<u8>, serde_json::Value)> = OnceLock::new();
    NATIVE
        .get_or_init(|| {
            let dir = scratch("native");
            ok(run(&["simulate", SHORT, "--out", s(&dir)]));
            (read(&dir, "timeseries.csv"), metrics(&dir))
        })
        .clone()
}

#[test]
fn our_exported_fmu_is_the_native_plant_bit_for_bit_in_simulate_and_launch() {
    let (reference, m_native) = native();
    for v in [2u8, 3] {
        let fmu = our_fmu(v);
        let plant = ["--set", "plant.kind=fmu", "--set"];
        let set_fmu = format!("plant.fmu={}", s(&fmu));
        // simulate
        let dir = scratch(&format!("sim-fmi{v}"));
        let mut args = vec!["simulate", SHORT, "--out", s(&dir)];
        args.extend_from_slice(&plant);
        args.push(&set_fmu);
        ok(run(&args));
        assert_same_csv(&reference, &read(&dir, "timeseries.csv"), &format!("simulate, FMI {v} FMU vs native plant"));
        let m = metrics(&dir);
        for key in ["failures", "cross_track_rms_m", "estimation_rms_m", "min_tension_healthy_n"] {
            assert_eq!(m[key], m_native[key], "FMI {v}: {key}");
        }
        assert!(m.get("unavailable").is_none(), "our FMU provides every truth field: {m}");
        let unpacked: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with("rcdpr-fmu-"))
            .collect();
        assert!(unpacked.is_empty(), "the unpacked FMU is removed after the run");
        // launch (lockstep, separate processes)
        let dir = scratch(&format!("launch-fmi{v}"));
        let id = format!("t{}-fmu{v}", std::process::id());
        let mut args = vec!["launch", SHORT, "--out", s(&dir), "--run-id", &id];
        args.extend_from_slice(&plant);
        args.push(&set_fmu);
        ok(run(&args));
        assert_same_csv(&reference, &read(&dir, "timeseries.csv"), &format!("launch, FMI {v} FMU vs native plant"));
        let resolved = String::from_utf8(read(&dir, "scenario.toml")).unwrap();
        assert!(resolved.contains("kind = \"fmu\"") && resolved.contains(s(&fmu)), "resolved scenario: {resolved}");
    }
}

/// The springs FMU (FMI `v`) built in `dir`, with `edit` applied to its model description.
fn springs(v: support::V, dir: &Path, edit: impl FnOnce(String) -> String) -> PathBuf {
    support::build_with(v, dir, edit)
}

/// Drops the tension outputs from the springs model description (FMI 3 form).
fn without_tension(xml: String) -> String {
    xml.lines()
        .filter(|l| !l.contains("name=\"tension_") && !l.contains("valueReference=\"5"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The short scenario with a third-party FMU as the plant: its parameters from
/// `[plant.start]`, host noise, the failure through its health inputs.
fn thirdparty_args<'a>(fmu: &'a str, extra: &[&'a str]) -> Vec<String> {
    let mut v: Vec<String> =
        ["--set", "plant.kind=fmu", "--set", &format!("plant.fmu={fmu}"), "--set", "plant.noise=host"]
            .iter()
            .map(|x| x.to_string())
            .collect();
    v.extend(extra.iter().map(|x| x.to_string()));
    v
}

#[test]
fn a_third_party_fmu_gets_the_failure_through_its_health_inputs_and_absent_outputs_stay_absent() {
    let dir = scratch("springs");
    let fmu = springs(support::V::Three, &dir, without_tension);
    // Anchored where the springs hold the mass at the paper's start pose: x0, y0 there.
    let sets = thirdparty_args(s(&fmu), &["--set", "plant.start.x0=0.25", "--set", "plant.start.y0=0.43"]);
    let out = dir.join("run");
    let mut args = vec!["simulate", SHORT, "--out", s(&out)];
    args.extend(sets.iter().map(String::as_str));
    ok(run(&args));
    let m = metrics(&out);
    assert!(m["min_tension_healthy_n"].is_null(), "no tension outputs: the metric is null, not invented: {m}");
    let why = m["unavailable"]["min_tension_healthy_n"].as_str().unwrap_or("");
    assert!(why.contains("tension"), "and says why: {m}");
    // The truth on the wire: the health the host applies follows the scenario's ramp for
    // cable A (fails at 10 s over 0.1 s), the others stay 1; the tensions the FMU lacks are
    // NaN, never a number.
    let csv = String::from_utf8(read(&out, "timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("{name} in {header:?}"));
    let (t, ha, hb, ta, x) = (col("t_s"), col("health_A"), col("health_B"), col("tension_A_N"), col("x_m"));
    let mut seen_before = false;
    let mut seen_after = false;
    for line in csv.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        assert!(f[ta].is_nan() && f[x].is_finite(), "tension absent, pose present: {line}");
        if f[t] < 9.9 {
            assert_eq!((f[ha], f[hb]), (1.0, 1.0), "healthy before the failure: {line}");
            seen_before = true;
        } else if f[t] > 10.2 {
            assert_eq!((f[ha], f[hb]), (0.0, 1.0), "cable A failed, B intact: {line}");
            seen_after = true;
        }
    }
    assert!(seen_before && seen_after, "the run covers the failure");
}

#[test]
fn a_bad_fmu_map_is_refused_by_validate_naming_the_variable() {
    let dir = scratch("badmap");
    let fmu = springs(support::V::Two, &dir, |x| x);
    let mut args = vec!["validate".to_string(), SHORT.to_string()];
    args.extend(thirdparty_args(s(&fmu), &["--set", "plant.map.pose=[\"pose_x\",\"pose_y\",\"theta\"]"]));
    let o = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2), "bad input: {}", o.describe());
    assert!(
        o.stderr.contains("theta") && o.stderr.contains("springs"),
        "names the variable and the FMU: {}",
        o.describe()
    );
    // A missing file is refused by key.
    let o = run(&["validate", SHORT, "--set", "plant.kind=fmu", "--set", "plant.fmu=/nonexistent/p.fmu"]);
    assert_eq!(o.status.code(), Some(2), "{}", o.describe());
    assert!(o.stderr.contains("plant.fmu") && o.stderr.contains("/nonexistent/p.fmu"), "{}", o.describe());
    // The good map validates, opening the FMU.
    let mut args = vec!["validate".to_string(), SHORT.to_string()];
    args.extend(thirdparty_args(s(&fmu), &[]));
    let o = ok(run(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    assert!(o.stdout.contains("plant FMU: opened"), "{}", o.describe());
}

/// How a faulty run ended, and when: the launcher's output, the output directory, and
/// the wall time from the plant process's end (or, for a hang, from the start of the
/// launch) to the launcher's exit.
struct Faulted {
    o: Output,
    out: PathBuf,
    /// Plant process gone (dead or a zombie) → launcher exited, s; `None` if the plant
    /// outlived the launcher's exit check.
    plant_end_to_exit_s: Option<f64>,
    /// Launch start → launcher exit, s.
    wall_s: f64,
}

/// The pid of the process of `role` whose command line names run `id`.
fn role_pid(id: &str, role: &str) -> Option<u32> {
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            let args: Vec<String> = cmd.split(|b| *b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
            if args.iter().any(|a| a == id) && args.get(1).is_some_and(|a| a == role) {
                return Some(pid);
            }
        }
    }
    None
}

/// A launch of the short scenario with the springs FMU that faults at step `at` (a
/// `[plant.start]` parameter: `crash_at_step`, `fail_at_step`, `hang_at_step`).
fn faulty_launch(name: &str, fault: &str, at: u32, extra: &[&str]) -> Faulted {
    let dir = scratch(name);
    let fmu = springs(support::V::Two, &dir, |x| x);
    let out = dir.join("run");
    let id = format!("t{}-{name}", std::process::id());
    let mut args: Vec<String> =
        ["launch", SHORT, "--out", s(&out), "--run-id", &id].iter().map(|x| x.to_string()).collect();
    args.extend(thirdparty_args(
        s(&fmu),
        &[
            "--set",
            "plant.start.x0=0.25",
            "--set",
            "plant.start.y0=0.43",
            "--set",
            &format!("plant.start.{fault}={at}"),
        ],
    ));
    args.extend(extra.iter().map(|x| x.to_string()));
    let t0 = Instant::now();
    let mut running = start(&args.iter().map(String::as_str).collect::<Vec<_>>());
    // Watch the plant process: when it ends, the clock of the launcher's reaction starts.
    let mut plant = None;
    let mut plant_end = None;
    while t0.elapsed() < common::WATCHDOG {
        if running.child.try_wait().expect("try_wait").is_some() {
            break;
        }
        match plant {
            None => plant = role_pid(&id, "plant"),
            Some(pid) if plant_end.is_none() && is_zombie(pid) => plant_end = Some(Instant::now()),
            _ => {}
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let o = running.finish();
    let exit = Instant::now();
    Faulted {
        o,
        out,
        plant_end_to_exit_s: plant_end.map(|t| exit.duration_since(t).as_secs_f64()),
        wall_s: t0.elapsed().as_secs_f64(),
    }
}

/// What every faulty-FMU run must show: a non-zero exit naming the plant and the FMU, a
/// recording up to the fault that reads back.
fn check_fault(o: &Output, out: &Path, cause: &str) {
    assert!(!o.status.success(), "the run fails: {}", o.describe());
    let all = format!("{}{}", o.stdout, o.stderr);
    assert!(
        all.contains("plant (pid") && all.contains("hosting FMU") && all.contains("springs2.fmu"),
        "names the plant and the FMU: {}",
        o.describe()
    );
    assert!(all.contains(cause), "names the cause `{cause}`: {}", o.describe());
    let mcap = read(out, "run.mcap");
    assert!(
        mcap.len() > 1000 && mcap.starts_with(b"\x89MCAP0\r\n") && mcap.ends_with(b"\x89MCAP0\r\n"),
        "run.mcap is finished"
    );
    let csv = String::from_utf8(read(out, "timeseries.csv")).unwrap();
    assert!(csv.lines().count() > 10 && csv.ends_with('\n'), "timeseries.csv up to the fault, no torn line");
}

#[test]
fn a_segfaulting_fmu_kills_only_the_plant_and_the_launcher_names_it() {
    let f = faulty_launch("segv", "crash_at_step", 3000, &[]);
    check_fault(&f.o, &f.out, "SIGSEGV");
    let react = f.plant_end_to_exit_s.expect("the plant died before the launcher exited");
    eprintln!("FMU SIGSEGV at step 3000: plant dead → launcher exit {:.0} ms", react * 1e3);
    // The bound of the issue, generously: a crash is seen at once (a pidfd per child).
    assert!(react < 1.0, "launcher exit {react:.3} s after the plant died (bound 1 s)");
}

#[test]
fn an_fmu_returning_error_ends_the_run_with_the_fmus_message() {
    let f = faulty_launch("error", "fail_at_step", 3000, &[]);
    check_fault(&f.o, &f.out, "fmi2DoStep");
    assert!(
        f.o.stderr.contains("Error") && f.o.stderr.contains("t = 2.999 s"),
        "the status and the sim time: {}",
        f.o.describe()
    );
    let react = f.plant_end_to_exit_s.expect("the plant exited before the launcher");
    eprintln!("FMU fmi2Error at step 3000: plant exit → launcher exit {:.0} ms", react * 1e3);
    assert!(react < 1.0, "launcher exit {react:.3} s after the plant ended (bound 1 s)");
}

#[test]
fn an_fmu_hanging_in_do_step_is_stopped_within_the_silence_timeout() {
    // Lockstep: a plant hung in doStep stops its heartbeat; the launcher's `--max-silence-s`
    // names it. Its peers wait in lockstep up to `--peer-timeout-s`, longer here, so the
    // launcher is the one that sees it.
    let f = faulty_launch("hang", "hang_at_step", 3000, &["--peer-timeout-s", "10", "--max-silence-s", "1"]);
    check_fault(&f.o, &f.out, "is hung: no status for");
    assert!(f.o.stderr.contains("it last completed tick 2999 (t = 2.999 s"), "how far it got: {}", f.o.describe());
    let m: serde_json::Value = serde_json::from_slice(&read(&f.out, "metrics.json")).expect("metrics.json");
    assert_eq!(m["fault"]["process"], "plant", "the fault object names the plant: {}", m["fault"]);
    eprintln!("FMU hang at step 3000: launch wall {:.2} s (max silence 1 s)", f.wall_s);
    assert!(f.wall_s < 30.0, "stopped by the silence timeout, not the watchdog: {} s", f.wall_s);
}

#[test]
fn a_failure_placed_by_path_position_reaches_our_fmu_through_its_health_inputs_at_the_native_tick() {
    let placed = "failure[0].at_path_m=0.05";
    let native = scratch("placed-native");
    ok(run(&["simulate", SHORT, "--set", placed, "--out", s(&native)]));
    let fmu = our_fmu(3);
    let dir = scratch("placed-fmu");
    let set_fmu = format!("plant.fmu={}", s(&fmu));
    ok(run(&["simulate", SHORT, "--set", placed, "--set", "plant.kind=fmu", "--set", &set_fmu, "--out", s(&dir)]));
    let (a, b) = (metrics(&native), metrics(&dir));
    let (fa, fb) = (&a["failures"][0], &b["failures"][0]);
    assert!(fa["at_s"].as_f64().is_some_and(|t| t > 5.0), "{fa}");
    // The same tick: up to the onset the two runs are the same plant, bit for bit.
    assert_eq!(fa["at_s"], fb["at_s"]);
    assert_eq!(fa["at_path_m"], fb["at_path_m"]);
    // After it the FMU holds each step's midpoint health, the native plant ramps within the
    // step: the same recovery to within a few ticks.
    let (ra, rb) = (fa["recovery_time_s"].as_f64().unwrap(), fb["recovery_time_s"].as_f64().unwrap());
    assert!((ra - rb).abs() < 0.05, "recovery {ra} s native, {rb} s FMU");
}
