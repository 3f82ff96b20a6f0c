//! The multi-process co-simulation, with real processes: `rcdpr launch` starts the plant,
//! estimator and controller as child processes that talk over iceoryx2, and records the run
//! in a thread of its own.
//!
//! Every test runs the binary under a watchdog (a hung run fails the test instead of hanging
//! it), uses a run id of its own (so the tests run in parallel without seeing each other),
//! and asserts nothing about wall-clock time. The realtime test takes an exclusive lock so
//! the lockstep tests do not compete with it for the two cores.

mod common;

use std::collections::HashMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock, RwLock};
use std::time::{Duration, Instant};

use common::{Output, Running, WATCHDOG, assert_same_csv, is_zombie, metrics, ok, read};

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

/// Lockstep tests share the machine; the realtime test wants it alone.
static MACHINE: RwLock<()> = RwLock::new(());

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("multiprocess-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run_id(name: &str) -> String {
    format!("t{}-{name}", std::process::id())
}

fn start(args: &[&str], env: &[(&str, &str)]) -> Running {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    common::spawn(cmd, format!("rcdpr {}", args.join(" ")))
}

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    start(args, env).finish()
}

/// A run's `timeseries.csv` bytes and `metrics.json`.
type RunFiles = (Vec<u8>, serde_json::Value);

/// `rcdpr simulate` on the short scenario with `seed`, once per test binary.
fn simulated(seed: u64) -> RunFiles {
    simulated_with(&[&format!("run.seed={seed}")])
}

/// `rcdpr simulate` on the short scenario with these `--set` overrides, once per test binary.
fn simulated_with(sets: &[&str]) -> RunFiles {
    static CACHE: OnceLock<Mutex<HashMap<String, RunFiles>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
    let key = sets.join(" ");
    map.entry(key.clone())
        .or_insert_with(|| {
            let dir = scratch(&format!("simulate-{}", key.replace(|c: char| !c.is_ascii_alphanumeric(), "-")));
            let mut args = vec!["simulate", SHORT, "--out", dir.to_str().expect("utf-8")];
            for set in sets {
                args.extend_from_slice(&["--set", set]);
            }
            ok(run(&args, &[]));
            (read(&dir, "timeseries.csv"), metrics(&dir))
        })
        .clone()
}

fn launch_args<'a>(dir: &'a Path, run: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["launch", SHORT, "--out", dir.to_str().expect("utf-8"), "--run-id", run];
    v.extend_from_slice(extra);
    v
}

#[test]
fn lockstep_launch_is_byte_identical_to_simulate_and_to_its_rerun() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let (reference, sim_metrics) = simulated(1);
    let mut csvs = Vec::new();
    // The rerun leaves CPU placement to the scheduler: placement must not change a bit;
    // the third serves the run live (issue 29), which must not change a bit either.
    let cpus = rustix::thread::sched_getaffinity(None).map_or(1, |set| set.count());
    let variants = [&[][..], &["--affinity", "off"][..], &["--live", "127.0.0.1:0"][..]];
    for (i, extra) in variants.into_iter().enumerate() {
        let dir = scratch(&format!("lockstep-{i}"));
        let id = run_id(&format!("lockstep-{i}"));
        let o = ok(run(&launch_args(&dir, &id, extra), &[]));
        assert!(o.stdout.contains(&format!("run id: {id}")), "the run id is printed: {}", o.describe());
        assert!(o.stdout.contains("report: "), "the report path is printed: {}", o.describe());
        for f in ["metrics.json", "timeseries.csv", "run.mcap", "scenario.toml"] {
            assert!(dir.join(f).exists(), "{f} written");
        }
        assert!(!dir.join("timing-plant.json").exists(), "timing files are merged and removed");
        let m = metrics(&dir);
        assert_eq!(m["clock"], "lockstep");
        // Same samples, same judgement.
        for key in ["cross_track_rms_m", "estimation_rms_m", "wrong_mode_fraction", "failures"] {
            assert_eq!(m[key], sim_metrics[key], "{key}");
        }
        let t = &m["timing"];
        for role in ["plant", "estimator", "controller"] {
            assert_eq!(t[role]["clock"], "lockstep", "{role}: {t}");
            assert!(t[role]["ticks"].as_u64().is_some_and(|n| n > 0), "{role}: {t}");
            let (busy, step) = (t[role]["busy_s"].as_f64(), t[role]["step_s"].as_f64());
            assert!(step.is_some_and(|s| s > 0.0) && step <= busy, "{role}: step_s within busy_s: {t}");
        }
        let placement = &t["launcher"]["affinity"];
        if i != 1 && cpus > 1 {
            let stages = placement["stages"].as_array().expect("stages pinned by default");
            let recorder = placement["recorder"].as_array().expect("recorder CPUs");
            assert!(stages.len() == 1 && !recorder.is_empty() && !recorder.contains(&stages[0]), "{placement}");
        } else {
            assert!(placement.is_null(), "not pinned: {placement}");
        }
        assert_eq!(t["recorder"]["filled_truth_ticks"], 0, "lossless: nothing to fill in");
        assert_eq!(t["recorder"]["filled_estimate_ticks"], 0);
        assert_eq!(t["recorder"]["seq_gaps"], 0);
        csvs.push(read(&dir, "timeseries.csv"));
    }
    assert_same_csv(&reference, &csvs[0], "launch vs simulate");
    assert_same_csv(&csvs[0], &csvs[1], "launch vs its rerun (unpinned)");
    assert_same_csv(&reference, &csvs[2], "launch --live vs simulate");
}

#[test]
fn two_launches_at_the_same_time_do_not_interfere() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    // Different seeds: if samples crossed between the runs, neither would match its solo run.
    let runs: Vec<(u64, PathBuf, String)> = [1u64, 2]
        .iter()
        .map(|&seed| (seed, scratch(&format!("parallel-{seed}")), run_id(&format!("par{seed}"))))
        .collect();
    let sets: Vec<String> = runs.iter().map(|(seed, ..)| format!("run.seed={seed}")).collect();
    let started: Vec<Running> =
        runs.iter().zip(&sets).map(|((_, dir, id), set)| start(&launch_args(dir, id, &["--set", set]), &[])).collect();
    let outputs: Vec<Output> = started.into_iter().map(Running::finish).collect();
    for ((seed, dir, _), o) in runs.iter().zip(outputs) {
        ok(o);
        let (reference, _) = simulated(*seed);
        assert_same_csv(&reference, &read(dir, "timeseries.csv"), &format!("parallel launch, seed {seed}"));
    }
}

#[test]
fn realtime_at_speed_5_completes_tracks_and_reports_loop_statistics() {
    let _machine = MACHINE.write().unwrap_or_else(|e| e.into_inner());
    // Noise off on both sides: what is compared is the effect of the clock (sample age, rate
    // mismatch, jitter), not two draws of the Table-1 noise — with noise, a realtime run is
    // another realization and a single-tick flicker of the mode weights can move the
    // detection time by up to 0.5 s (seen in about 1 of 6 runs).
    let noise_off = "model.noise_scale=0";
    let (lockstep_csv, lockstep) = simulated_with(&["run.seed=1", noise_off]);
    let dir = scratch("realtime");
    let id = run_id("realtime");
    let o = ok(run(&launch_args(&dir, &id, &["--clock", "realtime", "--speed", "5", "--set", noise_off]), &[]));
    let m = metrics(&dir);
    assert_eq!(m["clock"], "realtime", "{}", o.describe());
    let t = &m["timing"];
    let finite = |v: &serde_json::Value| v.as_f64().is_some_and(f64::is_finite);
    for role in ["plant", "estimator", "controller"] {
        let r = &t[role];
        assert_eq!(r["clock"], "realtime", "{role}: {r}");
        assert_eq!(r["speed"], 5.0, "{role}");
        assert!(r["ticks"].as_u64().is_some_and(|n| n > 0), "{role}: {r}");
        assert!(r["samples_used"].as_u64().is_some_and(|n| n > 0), "{role} used samples: {r}");
        for key in [
            "period_s",
            "jitter_p50_s",
            "jitter_p99_s",
            "jitter_max_s",
            "lateness_p50_s",
            "lateness_p99_s",
            "sample_age_sim_p50_s",
            "sample_age_sim_p99_s",
            "sample_age_sim_max_s",
            "send_to_use_p50_s",
        ] {
            assert!(finite(&r[key]), "{role}.{key} = {}", r[key]);
            assert!(r[key].as_f64().unwrap_or(-1.0) >= 0.0, "{role}.{key} = {}", r[key]);
        }
        assert!(r["jitter_p50_s"].as_f64() <= r["jitter_p99_s"].as_f64(), "{role}: quantiles ordered");
        assert!(r["jitter_p99_s"].as_f64() <= r["jitter_max_s"].as_f64(), "{role}: quantiles ordered");
        assert!(r["deadline_misses"].as_u64().is_some(), "{role}");
    }
    // Every plant tick is recorded once (the recorder keeps up at 5 kHz of wall time).
    let rows = read(&dir, "timeseries.csv").iter().filter(|&&b| b == b'\n').count();
    let lockstep_rows = lockstep_csv.iter().filter(|&&b| b == b'\n').count();
    assert_eq!(rows, lockstep_rows, "same number of rows as lockstep");

    // Tracking within tolerances of the lockstep run. Realtime differs by design (samples
    // one tick older, commands applied a tick or two late, skipped estimator ticks), so it
    // is judged against lockstep with margins, not for equality:
    // - each failure detected within 0.3 s (issue 5's requirement), if lockstep detects it;
    // - cross-track RMS and estimation RMS at most 1.5x lockstep's + 0.5 mm;
    // - wrong-mode fraction at most lockstep's + 2 %.
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    for key in ["cross_track_rms_m", "estimation_rms_m"] {
        let (rt, ls) = (f(&m, key), f(&lockstep, key));
        assert!(rt <= 1.5 * ls + 0.0005, "{key}: realtime {rt} vs lockstep {ls}");
    }
    let (rt, ls) = (f(&m, "wrong_mode_fraction"), f(&lockstep, "wrong_mode_fraction"));
    assert!(rt <= ls + 0.02, "wrong_mode_fraction: realtime {rt} vs lockstep {ls}");
    let failures = m["failures"].as_array().expect("failures");
    let ls_failures = lockstep["failures"].as_array().expect("failures");
    assert_eq!(failures.len(), ls_failures.len());
    for (a, b) in failures.iter().zip(ls_failures) {
        if b["detection_delay_s"].is_number() {
            let d = f(a, "detection_delay_s");
            assert!(d <= 0.3, "cable {} detected after {d} s in realtime", a["cable"]);
        }
    }
}

#[test]
fn a_recorder_that_cannot_write_says_why() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    // Misbehaving stage roles are in tests/faults.rs. Here: the recorder cannot write its
    // outputs, and the launcher says what went wrong, not only that the recorder failed.
    let dir = scratch("fault-recorder");
    std::fs::create_dir_all(dir.join("timeseries.csv")).unwrap();
    let o = run(&launch_args(&dir, &run_id("fault-recorder"), &[]), &[]);
    assert!(!o.status.success(), "{}", o.describe());
    assert!(o.stderr.contains("the recorder failed"), "names the recorder: {}", o.describe());
    assert!(o.stderr.contains("timeseries.csv: Is a directory"), "says why: {}", o.describe());
}

#[test]
fn an_external_role_started_by_hand_completes_the_run() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let (reference, _) = simulated(1);
    let dir = scratch("external");
    let id = run_id("external");
    let launcher = start(&launch_args(&dir, &id, &["--external", "estimator"]), &[]);
    // Any process following the contract can take the role; here, our own estimator.
    let estimator = start(&["estimator", SHORT, "--run-id", &id], &[]);
    let lo = ok(launcher.finish());
    ok(estimator.finish());
    assert!(lo.stderr.contains("waiting for an external estimator"), "{}", lo.describe());
    assert_same_csv(&reference, &read(&dir, "timeseries.csv"), "launch with an external estimator");
    assert_eq!(metrics(&dir)["timing"]["estimator"]["external"], true);
}

#[test]
fn a_missing_external_role_times_out_with_a_clear_message() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("external-missing");
    let id = run_id("external-missing");
    let o = run(&launch_args(&dir, &id, &["--external-plant", "--external-timeout-s", "1"]), &[]);
    assert!(!o.status.success(), "{}", o.describe());
    assert!(o.stderr.contains("timed out after"), "{}", o.describe());
    assert!(o.stderr.contains("waiting for the external plant"), "{}", o.describe());
    let resolved = dir.join("scenario.toml");
    assert!(
        o.stderr.contains(&format!("plant {} --run-id {id}", resolved.display())),
        "says how to start it, on the resolved scenario: {}",
        o.describe()
    );
}

#[test]
fn an_external_role_runs_the_overrides_given_only_to_the_launcher() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let (reference, _) = simulated_with(&["run.seed=2", "failure[0].at_s=8"]);
    let dir = scratch("external-overrides");
    let id = run_id("external-overrides");
    let sets = ["--set", "run.seed=2", "--set", "failure[0].at_s=8", "--external", "estimator"];
    let launcher = start(&launch_args(&dir, &id, &sets), &[]);
    // The external estimator is started as the launcher says: on the resolved scenario it
    // wrote, with no --set of its own.
    let resolved = dir.join("scenario.toml");
    let t = Instant::now();
    while !resolved.exists() && t.elapsed() < WATCHDOG {
        std::thread::sleep(Duration::from_millis(20));
    }
    let estimator = start(&["estimator", resolved.to_str().expect("utf-8"), "--run-id", &id], &[]);
    ok(launcher.finish());
    ok(estimator.finish());
    assert_same_csv(&reference, &read(&dir, "timeseries.csv"), "external estimator on the launcher's overrides");
    let initial: serde_json::Value = serde_json::from_slice(&read(&dir, "initial.json")).expect("initial.json");
    assert_eq!(initial["joints"].as_array().map(Vec::len), Some(8), "{initial}");
}

#[test]
fn lockstep_launch_is_byte_identical_to_simulate_at_non_default_rates() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let rates = ["rates.estimator_hz=500", "rates.lqr_hz=100", "rates.ff_hz=5"];
    let (reference, sim) = simulated_with(&rates);
    let dir = scratch("rates");
    let mut args = launch_args(&dir, "", &[]);
    let id = run_id("rates");
    args[5] = &id;
    for r in &rates {
        args.extend_from_slice(&["--set", r]);
    }
    ok(run(&args, &[]));
    assert_same_csv(
        &reference,
        &read(&dir, "timeseries.csv"),
        "launch vs simulate, estimator 500 Hz, LQR 100 Hz, FF 5 Hz",
    );
    let m = metrics(&dir);
    assert_eq!(m["failures"], sim["failures"]);
    // Half the estimator ticks, twice the commands: the timing says so.
    let ticks = |role: &str| m["timing"][role]["ticks"].as_u64().unwrap_or(0);
    assert_eq!(ticks("estimator"), ticks("plant") / 2 + 1, "{}", m["timing"]);
}

/// The processes whose command line mentions `needle`.
fn processes_with(needle: &str) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline"))
            && String::from_utf8_lossy(&cmd).contains(needle)
            && pid != std::process::id()
        {
            v.push(pid);
        }
    }
    v
}

#[test]
fn sigterm_to_the_launcher_stops_and_reaps_every_role() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("sigterm");
    let id = run_id("sigterm");
    // A long run (the paper path, no failures needed), stopped early.
    let long = ["--set", "run.duration_s=600"];
    let running = start(&launch_args(&dir, &id, &long), &[]);
    // Wait until all three roles run (their processes exist and the plant has started).
    let t = Instant::now();
    while processes_with(&id).len() < 4 && t.elapsed() < WATCHDOG {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1500));
    let pid = rustix::process::Pid::from_raw(running.child.id() as i32).expect("pid");
    rustix::process::kill_process(pid, rustix::process::Signal::TERM).expect("send SIGTERM");
    let o = running.finish();
    assert_eq!(o.status.code(), Some(130), "{}", o.describe());
    assert!(o.stderr.contains("terminated by SIGINT/SIGTERM"), "{}", o.describe());
    let left = processes_with(&id);
    assert!(left.is_empty(), "every role is gone and reaped, left: {left:?}");
}

#[test]
fn a_killed_launcher_takes_its_roles_with_it_and_the_next_launch_needs_no_clean_up() {
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("kill9");
    let id = run_id("kill9");
    let running = start(&launch_args(&dir, &id, &["--set", "run.duration_s=600"]), &[]);
    let t = Instant::now();
    while processes_with(&id).len() < 4 && t.elapsed() < WATCHDOG {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(processes_with(&id).len(), 4, "the launcher and its three roles run");
    let pid = rustix::process::Pid::from_raw(running.child.id() as i32).expect("pid");
    rustix::process::kill_process(pid, rustix::process::Signal::KILL).expect("send SIGKILL");
    let o = running.finish();
    assert_eq!(o.status.signal(), Some(9), "{}", o.describe());
    std::thread::sleep(Duration::from_secs(1));
    let left: Vec<u32> = processes_with(&id).into_iter().filter(|&p| !is_zombie(p)).collect();
    assert!(left.is_empty(), "1 s after kill -9 of the launcher no role of its run is alive: {left:?}");
    // The next launch starts as if nothing had happened.
    let (reference, _) = simulated(1);
    let again = scratch("kill9-again");
    ok(run(&launch_args(&again, &run_id("kill9-again"), &[]), &[]));
    assert_same_csv(&reference, &read(&again, "timeseries.csv"), "the launch after a killed one");
}

#[test]
fn a_failing_role_keeps_its_failed_status_published_until_the_launcher_answers() {
    use rcdpr_bridge::samples::error_code;
    use rcdpr_bridge::{Delivery, Node, PeerMonitor, Role, RunId, RunState};
    let _machine = MACHINE.read().unwrap_or_else(|e| e.into_inner());
    // A monitor of the run (no launcher): the estimator waits for a `Running` that never
    // comes, times out, reports `Failed` (error 2) and, with no launcher to answer, stays
    // the whole 100 ms with it published ("Heartbeat and shut-down").
    let id = run_id("failed-linger");
    let node = Node::new(&RunId::new(&id).expect("run id"), Role::Recorder, Delivery::Lossless).expect("node");
    let mut monitor = PeerMonitor::new(&node, &[Role::Estimator]).expect("monitor");
    let mut cmd = Command::new(BIN);
    cmd.args(["estimator", SHORT, "--run-id", &id, "--peer-timeout-s", "0.5"]);
    let mut child = cmd.stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().expect("start");
    let t0 = Instant::now();
    let mut failed_seen = None;
    let exited = loop {
        monitor.poll().expect("poll");
        if let Some(st) = monitor.status(Role::Estimator)
            && st.run_state() == Some(RunState::Failed)
        {
            assert_eq!(st.error, error_code::PEER_TIMEOUT, "the Failed names the peer timeout");
            failed_seen.get_or_insert_with(Instant::now);
        }
        if let Some(st) = child.try_wait().expect("try_wait") {
            break (st, Instant::now());
        }
        assert!(t0.elapsed() < WATCHDOG, "the estimator did not exit");
        std::thread::sleep(Duration::from_millis(2));
    };
    assert_eq!(exited.0.code(), Some(4), "exit code 4 (peer timeout)");
    let seen = failed_seen.expect("the monitor saw the estimator's Failed while it lived");
    let stayed = exited.1.duration_since(seen);
    assert!(stayed >= Duration::from_millis(60), "it stayed with Failed published (exited {stayed:?} after it)");
}
