//! Deliberately misbehaving roles, as real processes (the pattern of dora's
//! `tests/fault_tolerance`). This test binary is its own faulty role: `rcdpr launch
//! --role-exec <role>=<this binary>` starts it in place of `rcdpr <role>` with the same
//! arguments, and it then runs the real role through the library with [`RoleHooks`] that
//! inject the fault named by `RCDPR_TEST_FAULT` — so no fault hook exists in the shipped
//! binary. Without role arguments it runs the test cases (`harness = false`).
//!
//! Every case runs the launcher under a watchdog and asserts what the user sees: the exit
//! code, the role named with how it failed, the role's own message, the outputs.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{Output, WATCHDOG};

use rcdpr::roles::{RoleHooks, RoleOptions};
use rcdpr_bridge::{Header, Hello, Node, Role, RunId, Signals, services};
use rcdpr_core::Sample;

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");
/// The fault the role processes of a case inject: `<role>:<tick>` (error),
/// `<role>:<tick>:<what>` with `what` one of `abort` (SIGABRT), `kill` (SIGKILL to itself), `hang` (spin without
/// publishing), `stop` (SIGSTOP to itself), and the bad samples from that tick on: `nan`
/// (every sample), `nan-once` (one sample), `seq-repeat`, `seq-back`, `stamp-back`,
/// `stamp-ahead`, `wrong-source`; `slow` (3 ms of wall time before each of 40 ticks); `<role>:start` (error at start-up), `<role>:protocol:<v>`
/// (announce protocol version `v` and nothing else).
const FAULT: &str = "RCDPR_TEST_FAULT";
/// Where the faulty role writes the `CLOCK_MONOTONIC` time (ns) it injected the fault at.
const MARK: &str = "RCDPR_TEST_FAULT_MARK";

/// What a faulty role does to the samples it sends from its fault's tick on.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Corrupt {
    Nan { once: bool },
    SeqRepeat,
    SeqBack,
    StampBack,
    StampAhead,
    WrongSource,
}

/// The injected fault, for the role `role`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    AtStart,
    AtTick {
        tick: u64,
        abort: bool,
    },
    /// SIGKILL to itself before the tick (no last words: no status, no flush).
    Kill {
        tick: u64,
    },
    Hang {
        tick: u64,
        stop: bool,
    },
    /// Sleep 3 ms of wall time before each of 40 ticks from `tick` on (still beating).
    Slow {
        tick: u64,
    },
    Samples {
        tick: u64,
        how: Corrupt,
        now: u64,
        last_seq: Option<u64>,
        done: bool,
    },
    Protocol(u32),
}

impl Fault {
    fn of(role: Role) -> Fault {
        let Ok(spec) = std::env::var(FAULT) else { return Fault::None };
        let parts: Vec<&str> = spec.split(':').collect();
        if parts.first() != Some(&role.name()) {
            return Fault::None;
        }
        let tick = |t: &str| t.parse::<u64>().expect("tick");
        let samples = |t: &str, how| Fault::Samples { tick: tick(t), how, now: 0, last_seq: None, done: false };
        match parts[1..] {
            ["start"] => Fault::AtStart,
            ["protocol", v] => Fault::Protocol(v.parse().expect("protocol version")),
            [t] => Fault::AtTick { tick: tick(t), abort: false },
            [t, "abort"] => Fault::AtTick { tick: tick(t), abort: true },
            [t, "kill"] => Fault::Kill { tick: tick(t) },
            [t, "hang"] => Fault::Hang { tick: tick(t), stop: false },
            [t, "stop"] => Fault::Hang { tick: tick(t), stop: true },
            [t, "slow"] => Fault::Slow { tick: tick(t) },
            [t, "nan"] => samples(t, Corrupt::Nan { once: false }),
            [t, "nan-once"] => samples(t, Corrupt::Nan { once: true }),
            [t, "seq-repeat"] => samples(t, Corrupt::SeqRepeat),
            [t, "seq-back"] => samples(t, Corrupt::SeqBack),
            [t, "stamp-back"] => samples(t, Corrupt::StampBack),
            [t, "stamp-ahead"] => samples(t, Corrupt::StampAhead),
            [t, "wrong-source"] => samples(t, Corrupt::WrongSource),
            _ => panic!("bad {FAULT}={spec}"),
        }
    }
}

/// Notes when the fault was injected (for the detection time), once.
fn mark_injection() {
    if let Ok(path) = std::env::var(MARK)
        && !Path::new(&path).exists()
    {
        let _ = std::fs::write(&path, rcdpr_bridge::mono_now_ns().to_string());
    }
}

fn corrupt(sample: &mut Sample, how: Corrupt, last_seq: Option<u64>) {
    let h = match sample {
        Sample::Measurement(m) => {
            if let Corrupt::Nan { .. } = how {
                m.pose[1] = f64::NAN;
            }
            &mut m.header
        }
        Sample::Truth(t) => {
            if let Corrupt::Nan { .. } = how {
                t.tension[2] = f64::NAN;
            }
            &mut t.header
        }
        Sample::Estimate(e) => {
            if let Corrupt::Nan { .. } = how {
                e.p[7] = f64::NAN;
            }
            &mut e.header
        }
        Sample::Command(c) => {
            if let Corrupt::Nan { .. } = how {
                c.q[0] = f64::INFINITY;
            }
            &mut c.header
        }
        Sample::Plan(p) => &mut p.header,
    };
    match how {
        Corrupt::Nan { .. } => {}
        Corrupt::SeqRepeat => h.seq = last_seq.unwrap_or(h.seq),
        Corrupt::SeqBack => h.seq = h.seq.saturating_sub(10),
        Corrupt::StampBack => h.t_sim_ns = h.t_sim_ns.saturating_sub(500_000_000),
        Corrupt::StampAhead => h.t_sim_ns += 100_000_000_000,
        Corrupt::WrongSource => h.source = Role::Launcher.code(),
    }
}

impl RoleHooks for Fault {
    fn at_start(&mut self, _role: Role) -> anyhow::Result<()> {
        match self {
            Fault::AtStart => anyhow::bail!("injected fault ({FAULT}) at start-up"),
            _ => Ok(()),
        }
    }
    fn before_tick(&mut self, _role: Role, k: u64) -> anyhow::Result<()> {
        match self {
            Fault::AtTick { tick, abort } if *tick == k => {
                if *abort {
                    eprintln!("injected fault ({FAULT}): aborting at tick {k}");
                    std::process::abort();
                }
                anyhow::bail!("injected fault ({FAULT}) at tick {k}")
            }
            Fault::Kill { tick } if *tick == k => {
                mark_injection();
                let me = rustix::process::getpid();
                rustix::process::kill_process(me, rustix::process::Signal::KILL).expect("SIGKILL myself");
                unreachable!("SIGKILL cannot be caught")
            }
            Fault::Hang { tick, stop } if *tick == k => {
                mark_injection();
                if *stop {
                    let me = rustix::process::getpid();
                    rustix::process::kill_process(me, rustix::process::Signal::STOP).expect("SIGSTOP myself");
                }
                // Spin without publishing (or, after a SIGCONT, the same): the launcher
                // kills it.
                loop {
                    std::hint::spin_loop();
                }
            }
            Fault::Slow { tick } if (*tick..*tick + 40).contains(&k) => {
                mark_injection();
                std::thread::sleep(Duration::from_millis(3));
                Ok(())
            }
            Fault::Samples { now, .. } => {
                *now = k;
                Ok(())
            }
            _ => Ok(()),
        }
    }
    fn on_send(&mut self, _role: Role, sample: &mut Sample) -> bool {
        if let Fault::Samples { tick, how, now, last_seq, done } = self {
            if *now >= *tick && !*done {
                mark_injection();
                corrupt(sample, *how, *last_seq);
                if matches!(how, Corrupt::Nan { once: true }) && !matches!(sample, Sample::Measurement(_)) {
                    *done = true;
                }
                return true;
            }
            *last_seq = Some(sample.header().seq);
        }
        false
    }
}

/// The faulty role: `<role> <scenario> --run-id <id> [--flag value]…` as `rcdpr <role>` gets.
fn role_main(args: &[String]) -> std::process::ExitCode {
    let role = Role::from_name(&args[0]).expect("role");
    let value = |flag: &str| args.iter().position(|a| a == flag).map(|i| args[i + 1].clone());
    let s = rcdpr::scenario::load(Path::new(&args[1]), &[]).expect("scenario");
    let run = RunId::new(&value("--run-id").expect("--run-id")).expect("run id");
    if let Some(pid) = value("--launcher-pid") {
        rcdpr::launch::die_with_launcher(pid.parse().expect("pid")).expect("tie to the launcher");
    }
    let mut fault = Fault::of(role);
    if let Fault::Protocol(version) = fault {
        return impersonate(role, &run, version);
    }
    let mut opts = RoleOptions::new(run);
    opts.timing_file = value("--timing-file").map(PathBuf::from);
    match rcdpr::roles::run_stage_role(role, &s, &opts, &mut fault) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {:#}", e.error);
            e.code.into()
        }
    }
}

/// A process of another protocol version: announces `version` in its hello (as a process
/// built from another contract would) until the launcher stops it.
fn impersonate(role: Role, run: &RunId, version: u32) -> std::process::ExitCode {
    let node = Node::with_signals(run, role, rcdpr_bridge::Delivery::Lossless, Signals::Handle).expect("node");
    let mut hello = node.publisher(services::HELLO).expect("hello publisher");
    let start = Instant::now();
    while !node.termination_requested() && start.elapsed() < WATCHDOG {
        let h = Hello {
            header: Header {
                seq: hello.next_seq(),
                t_sim_ns: 0,
                t_wall_send_ns: 0,
                protocol: version,
                source: role.code(),
            },
            magic: rcdpr_bridge::samples::HELLO_MAGIC,
            role: role.code(),
            pid: std::process::id(),
        };
        hello.send_raw(h).expect("send hello");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::process::ExitCode::from(3)
}

// ---------------------------------------------------------------------------------------
// The cases.

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("faults-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `rcdpr launch` of the short scenario with `role` played by this binary, injecting `fault`.
fn launch_with_fault(name: &str, role: Role, fault: &str) -> (Output, PathBuf) {
    let (o, dir, _) = launch_with(name, role, fault, &[]);
    (o, dir)
}

/// What a fault case measured: the launcher's output, its directory, and the times
/// (`CLOCK_MONOTONIC` ns) of the injection, the launcher's detection (its `fault` object)
/// and its exit.
struct Timed {
    injected: Option<u64>,
    exited: u64,
}

/// [`launch_with_fault`] with more launcher arguments; times the fault.
fn launch_with(name: &str, role: Role, fault: &str, extra: &[&str]) -> (Output, PathBuf, Timed) {
    let dir = scratch(name);
    let mark = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("faults-{name}-{}.mark", std::process::id()));
    let _ = std::fs::remove_file(&mark);
    let me = std::env::current_exe().expect("this test binary");
    let mut cmd = Command::new(BIN);
    cmd.args(["launch", SHORT, "--out", dir.to_str().expect("utf-8")])
        .args(["--run-id", &format!("f{}-{name}", std::process::id())])
        .arg("--role-exec")
        .arg(format!("{}={}", role.name(), me.display()))
        .args(extra)
        .env(FAULT, fault)
        .env(MARK, &mark);
    let o = common::spawn(cmd, format!("rcdpr launch with {fault}")).finish();
    let exited = rcdpr_bridge::mono_now_ns();
    let injected = std::fs::read_to_string(&mark).ok().and_then(|t| t.trim().parse().ok());
    let _ = std::fs::remove_file(&mark);
    (o, dir, Timed { injected, exited })
}

/// The outputs of a run that ended in a fault: `metrics.json` with its `fault` object,
/// `timeseries.csv` with whole lines only (every row as many fields as the header),
/// `run.mcap` finished (its summary reads back, every message decodes). Returns the fault.
fn recording_up_to_the_fault(dir: &Path, o: &Output) -> Result<serde_json::Value, String> {
    let text = std::fs::read_to_string(dir.join("metrics.json"));
    check(text.is_ok(), "metrics.json written", o)?;
    let m: serde_json::Value =
        serde_json::from_str(&text.unwrap_or_default()).map_err(|e| format!("metrics.json: {e}"))?;
    check(m["fault"].is_object(), "metrics.json has a fault object", o)?;
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).map_err(|e| format!("timeseries.csv: {e}"))?;
    check(csv.ends_with('\n'), "timeseries.csv ends with a whole line", o)?;
    let mut lines = csv.lines();
    let fields = lines.next().map_or(0, |h| h.split(',').count());
    let rows: Vec<&str> = lines.collect();
    check(rows.iter().all(|l| l.split(',').count() == fields), "every CSV row has every column", o)?;
    check(!rows.is_empty(), "timeseries.csv has the rows up to the fault", o)?;
    let bytes = std::fs::read(dir.join("run.mcap")).map_err(|e| format!("run.mcap: {e}"))?;
    let summary = mcap::Summary::read(&bytes).map_err(|e| format!("run.mcap summary: {e}"))?;
    check(summary.is_some(), "run.mcap finished with its summary", o)?;
    let mut n = 0usize;
    for msg in mcap::MessageStream::new(&bytes).map_err(|e| format!("run.mcap: {e}"))? {
        msg.map_err(|e| format!("run.mcap message {n}: {e}"))?;
        n += 1;
    }
    check(n > 0, "run.mcap holds the messages up to the fault", o)?;
    Ok(m["fault"].clone())
}

/// One measured fault, for the table the run prints at the end.
struct Measured {
    case: &'static str,
    detection_s: f64,
    exit_after_detection_s: f64,
}

static MEASURED: std::sync::Mutex<Vec<Measured>> = std::sync::Mutex::new(Vec::new());

/// Checks the detection and exit times of a fault against their bounds, and notes them.
fn timed(case: &'static str, t: &Timed, fault: &serde_json::Value, bound_s: f64, o: &Output) -> Result<(), String> {
    let injected = t.injected.ok_or_else(|| format!("the fault was never injected\n{}", o.describe()))?;
    let detected = fault["detected_mono_ns"].as_u64().ok_or("fault.detected_mono_ns")?;
    let detection_s = detected.saturating_sub(injected) as f64 * 1e-9;
    let exit_s = t.exited.saturating_sub(detected) as f64 * 1e-9;
    MEASURED.lock().unwrap().push(Measured { case, detection_s, exit_after_detection_s: exit_s });
    check(detected >= injected, "detected after it was injected", o)?;
    check(detection_s <= bound_s, &format!("detected within {bound_s} s (took {detection_s:.3} s)"), o)?;
    let exited_at = fault["children_exited_mono_ns"].as_u64();
    let stopped_at = fault["recorder_stopped_mono_ns"].as_u64();
    check(
        exited_at.zip(stopped_at).is_some_and(|(e, r)| detected <= e && e <= r && r <= t.exited),
        "the fault says when every role had exited and when the recorder had stopped (in that order)",
        o,
    )?;
    // Where the time went, for a slow exit: the roles' exits, the recorder's stop, the outputs.
    let after = |key: &str| {
        fault[key].as_u64().map_or("?".to_string(), |t| format!("{:.3} s", t.saturating_sub(detected) as f64 * 1e-9))
    };
    check(
        exit_s <= 1.0,
        &format!(
            "the launcher exits within 1 s of the detection (took {exit_s:.3} s; every role had exited after {}, \
             the recorder had stopped after {}, then the outputs)",
            after("children_exited_mono_ns"),
            after("recorder_stopped_mono_ns")
        ),
        o,
    )
}

type Case = (&'static str, fn() -> Result<(), String>);

fn check(cond: bool, what: &str, o: &Output) -> Result<(), String> {
    if cond { Ok(()) } else { Err(format!("{what}\n{}", o.describe())) }
}

fn an_error_exit_mid_run_names_the_role_how_and_why() -> Result<(), String> {
    let (o, _) = launch_with_fault("exit", Role::Estimator, "estimator:500");
    check(o.status.code() == Some(1), "exit code 1", &o)?;
    check(o.stderr.contains("the estimator (pid"), "names the role", &o)?;
    check(o.stderr.contains("exited with exit code 1"), "says how", &o)?;
    check(o.stderr.contains("injected fault (RCDPR_TEST_FAULT) at tick 500"), "shows the role's own message", &o)
}

fn a_crash_names_the_role_and_the_signal() -> Result<(), String> {
    let (o, _) = launch_with_fault("abort", Role::Controller, "controller:200:abort");
    check(!o.status.success(), "fails", &o)?;
    check(o.stderr.contains("the controller (pid"), "names the role", &o)?;
    check(o.stderr.contains("killed by signal 6 (SIGABRT)"), "says how", &o)
}

fn a_failure_at_start_up_names_the_role() -> Result<(), String> {
    let (o, dir) = launch_with_fault("start", Role::Plant, "plant:start");
    check(!o.status.success(), "fails", &o)?;
    check(o.stderr.contains("the plant (pid"), "names the role", &o)?;
    check(o.stderr.contains("exited with exit code 1"), "says how", &o)?;
    check(!dir.join("metrics.json").exists(), "nothing ran", &o)
}

fn a_protocol_version_mismatch_is_refused_naming_both_versions() -> Result<(), String> {
    let (o, dir) = launch_with_fault("protocol", Role::Estimator, "estimator:protocol:99");
    check(o.status.code() == Some(3), "exit code 3 = protocol mismatch", &o)?;
    check(o.stderr.contains("protocol version mismatch"), "says what", &o)?;
    check(
        o.stderr.contains("the estimator (pid") && o.stderr.contains("speaks protocol version 99"),
        "names the peer and its version",
        &o,
    )?;
    let ours = format!("this process speaks version {}", rcdpr_bridge::PROTOCOL_VERSION);
    check(o.stderr.contains(&ours), "names our version", &o)?;
    check(!dir.join("metrics.json").exists(), "nothing ran", &o)
}

fn a_role_hung_at_a_step_in_lockstep_is_named_with_its_last_tick() -> Result<(), String> {
    let (o, dir, t) = launch_with("hang", Role::Estimator, "estimator:300:hang", &[]);
    check(o.status.code() == Some(4), "exit code 4 (a hung peer)", &o)?;
    check(
        o.stderr.contains("the estimator (pid") && o.stderr.contains("is hung: no status for"),
        "names the hung role",
        &o,
    )?;
    check(o.stderr.contains("it last completed tick 299"), "says what it last completed", &o)?;
    let f = recording_up_to_the_fault(&dir, &o)?;
    check(
        f["process"] == "estimator" && f["kind"] == "silent" && f["last_completed_tick"] == 299,
        "the fault object",
        &o,
    )?;
    // Lockstep: the silence limit (--max-silence-s, 3 s) plus a heartbeat and a margin.
    timed("hang at step 300, lockstep (spinning)", &t, &f, 3.5, &o)
}

fn a_sigstopped_role_in_lockstep_is_named() -> Result<(), String> {
    let (o, dir, t) = launch_with("stop-lockstep", Role::Controller, "controller:40:stop", &["--max-silence-s", "1"]);
    check(o.status.code() == Some(4), "exit code 4 (a hung peer)", &o)?;
    check(o.stderr.contains("the controller (pid") && o.stderr.contains("is hung"), "names the stopped role", &o)?;
    let f = recording_up_to_the_fault(&dir, &o)?;
    check(f["process"] == "controller" && f["kind"] == "silent", "the fault object", &o)?;
    timed("SIGSTOP at step 40, lockstep, --max-silence-s 1", &t, &f, 1.5, &o)
}

fn a_sigstopped_role_in_realtime_is_seen_within_100_ms() -> Result<(), String> {
    let (o, dir, t) =
        launch_with("stop-realtime", Role::Estimator, "estimator:2000:stop", &["--clock", "realtime", "--speed", "2"]);
    check(o.status.code() == Some(4), "exit code 4 (a hung peer)", &o)?;
    check(
        o.stderr.contains("the estimator (pid") && o.stderr.contains("the realtime limit is 0.050 s"),
        "names it",
        &o,
    )?;
    check(o.stderr.contains("it last completed tick 1999"), "says what it last completed", &o)?;
    let f = recording_up_to_the_fault(&dir, &o)?;
    check(f["process"] == "estimator" && f["kind"] == "silent", "the fault object", &o)?;
    timed("SIGSTOP at step 2000, realtime ×2", &t, &f, 0.1, &o)
}

fn a_role_spinning_without_publishing_in_realtime_is_seen_within_100_ms() -> Result<(), String> {
    let (o, dir, t) =
        launch_with("hang-realtime", Role::Plant, "plant:1500:hang", &["--clock", "realtime", "--speed", "2"]);
    check(o.status.code() == Some(4), "exit code 4 (a hung peer)", &o)?;
    check(o.stderr.contains("the plant (pid") && o.stderr.contains("is hung"), "names it", &o)?;
    let f = recording_up_to_the_fault(&dir, &o)?;
    check(f["process"] == "plant" && f["kind"] == "silent", "the fault object", &o)?;
    timed("hang at step 1500, realtime ×2 (spinning)", &t, &f, 0.1, &o)
}

/// A publisher that keeps sending bad samples: its consumer fails the run naming it.
fn bad_samples(case: &'static str, name: &str, role: Role, fault: &str, reason: &str) -> Result<(), String> {
    let (o, dir, t) = launch_with(name, role, fault, &[]);
    check(o.status.code() == Some(1), "exit code 1", &o)?;
    let from = format!("kept receiving bad samples from the {role} (pid");
    check(o.stderr.contains(&from), "the launcher names the publisher", &o)?;
    check(o.stderr.contains(reason), &format!("the consumer says why ({reason})"), &o)?;
    let f = recording_up_to_the_fault(&dir, &o)?;
    check(f["process"] == role.name() && f["kind"] == "bad samples", "the fault object names the publisher", &o)?;
    check(f["detected_by"].is_string() && f["detected_by"] != "launcher", "and the consumer that saw it", &o)?;
    timed(case, &t, &f, 1.0, &o)
}

fn nan_samples_are_rejected_and_fail_the_run_naming_the_publisher() -> Result<(), String> {
    bad_samples("NaN in every estimate from step 500", "nan", Role::Estimator, "estimator:500:nan", "non_finite")
}

fn a_repeated_sequence_number_is_rejected() -> Result<(), String> {
    bad_samples("repeated seq from step 400 (plant)", "seq-repeat", Role::Plant, "plant:400:seq-repeat", "seq_repeated")
}

fn a_backwards_sequence_number_is_rejected() -> Result<(), String> {
    bad_samples("backwards seq from step 400 (plant)", "seq-back", Role::Plant, "plant:400:seq-back", "seq_backwards")
}

fn a_backwards_stamp_is_rejected() -> Result<(), String> {
    bad_samples(
        "backwards stamp from step 400 (estimator)",
        "stamp-back",
        Role::Estimator,
        "estimator:400:stamp-back",
        "stamp_backwards",
    )
}

fn a_stamp_far_ahead_is_rejected() -> Result<(), String> {
    bad_samples(
        "stamp 100 s ahead from step 400 (estimator)",
        "stamp-ahead",
        Role::Estimator,
        "estimator:400:stamp-ahead",
        "stamp_ahead",
    )
}

fn a_wrong_source_is_rejected() -> Result<(), String> {
    bad_samples(
        "wrong source from step 400 (estimator)",
        "wrong-source",
        Role::Estimator,
        "estimator:400:wrong-source",
        "wrong_source",
    )
}

fn a_silent_estimate_stream_makes_the_realtime_controller_hold_safely() -> Result<(), String> {
    let (o, dir, _) =
        launch_with("hold", Role::Estimator, "estimator:3000:slow", &["--clock", "realtime", "--speed", "2"]);
    check(o.status.success(), "the run completes (the estimator only fell behind)", &o)?;
    check(
        o.stderr.contains("controller: at t = ") && o.stderr.contains("(sim) (newest: t = "),
        "the hold is said",
        &o,
    )?;
    check(o.stderr.contains("holding") && o.stderr.contains("the hold from t = "), "when it starts and ends", &o)?;
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("metrics.json")).map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?;
    let held = m["timing"]["controller"]["hold_ticks"].as_u64().unwrap_or(0);
    check(held >= 1, &format!("and counted (hold_ticks = {held})"), &o)?;
    check(m["timing"]["plant"]["hold_ticks"] == 0, "the plant only holds its last command", &o)
}

fn one_nan_sample_is_rejected_counted_and_survived() -> Result<(), String> {
    let (o, dir, _) = launch_with("nan-once", Role::Estimator, "estimator:700:nan-once", &[]);
    check(o.status.success(), "the run completes", &o)?;
    check(o.stderr.contains("warning: rejected a sample on estimator/estimate from the estimator"), "says so", &o)?;
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("metrics.json")).map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?;
    check(m.get("fault").is_none(), "no fault object", &o)?;
    let c = &m["timing"]["controller"]["rejected"];
    check(c["non_finite"] == 1 && c["total"] == 1 && c["publisher"] == "estimator", "the controller counted it", &o)?;
    let r = &m["timing"]["recorder"]["rejected"]["estimator/estimate"];
    check(r["non_finite"] == 1, "the recorder counted it", &o)?;
    check(m["timing"]["controller"]["stale_ticks"].as_u64() <= Some(1), "at most one stale controller tick", &o)?;
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).map_err(|e| e.to_string())?;
    check(!csv.contains(",NaN,NaN,NaN,NaN,NaN,NaN,NaN"), "no NaN estimate row recorded", &o)?;
    check(csv.lines().count() == 2001 + 1, "every row recorded", &o)
}

/// SIGKILL of `role` at plant tick `tick` of a realtime run at speed 2: the launcher sees
/// the exit at once (the child's pidfd), names the role and the signal, exits within 1 s,
/// and the recording up to there is finished.
fn sigkill(case: &'static str, role: Role, tick: u64) -> Result<(), String> {
    let name = format!("kill-{}-{tick}", role.name());
    let fault = format!("{}:{tick}:kill", role.name());
    let (o, dir, t) = launch_with(&name, role, &fault, &["--clock", "realtime", "--speed", "2"]);
    check(o.status.code() == Some(1), "exit code 1", &o)?;
    check(o.stderr.contains(&format!("the {role} (pid")), "names the role", &o)?;
    check(o.stderr.contains("was killed by signal 9 (SIGKILL)"), "says how", &o)?;
    let f = recording_up_to_the_fault(&dir, &o)?;
    check(f["process"] == role.name() && f["kind"] == "killed by signal", "the fault object", &o)?;
    let _ = std::fs::remove_dir_all(&dir);
    timed(case, &t, &f, 0.1, &o)
}

macro_rules! sigkill_cases {
    ($($f:ident: $role:ident at $tick:literal, $case:literal;)*) => {
        $(fn $f() -> Result<(), String> { sigkill($case, Role::$role, $tick) })*
    };
}

sigkill_cases! {
    sigkill_plant_at_0_3_s: Plant at 300, "SIGKILL of the plant at 0.3 s, realtime ×2";
    sigkill_plant_at_1_s: Plant at 1000, "SIGKILL of the plant at 1 s, realtime ×2";
    sigkill_plant_at_2_s: Plant at 2000, "SIGKILL of the plant at 2 s, realtime ×2";
    sigkill_estimator_at_0_3_s: Estimator at 300, "SIGKILL of the estimator at 0.3 s, realtime ×2";
    sigkill_estimator_at_1_s: Estimator at 1000, "SIGKILL of the estimator at 1 s, realtime ×2";
    sigkill_estimator_at_2_s: Estimator at 2000, "SIGKILL of the estimator at 2 s, realtime ×2";
    sigkill_controller_at_0_3_s: Controller at 300, "SIGKILL of the controller at 0.3 s, realtime ×2";
    sigkill_controller_at_1_s: Controller at 1000, "SIGKILL of the controller at 1 s, realtime ×2";
    sigkill_controller_at_2_s: Controller at 2000, "SIGKILL of the controller at 2 s, realtime ×2";
}

/// After every kill above (and the other faults), a launch with no clean-up in between.
fn the_next_launch_after_the_kills_needs_no_clean_up() -> Result<(), String> {
    let (o, dir, _) =
        launch_with("after-kills", Role::Plant, "nobody", &["--set", "run.duration_s=2", "--set", "failure[0].at_s=1"]);
    check(o.status.success(), "the run completes", &o)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

const CASES: &[Case] = &[
    ("an_error_exit_mid_run_names_the_role_how_and_why", an_error_exit_mid_run_names_the_role_how_and_why),
    ("a_crash_names_the_role_and_the_signal", a_crash_names_the_role_and_the_signal),
    ("a_failure_at_start_up_names_the_role", a_failure_at_start_up_names_the_role),
    (
        "a_protocol_version_mismatch_is_refused_naming_both_versions",
        a_protocol_version_mismatch_is_refused_naming_both_versions,
    ),
    (
        "a_role_hung_at_a_step_in_lockstep_is_named_with_its_last_tick",
        a_role_hung_at_a_step_in_lockstep_is_named_with_its_last_tick,
    ),
    ("a_sigstopped_role_in_lockstep_is_named", a_sigstopped_role_in_lockstep_is_named),
    ("a_sigstopped_role_in_realtime_is_seen_within_100_ms", a_sigstopped_role_in_realtime_is_seen_within_100_ms),
    (
        "a_role_spinning_without_publishing_in_realtime_is_seen_within_100_ms",
        a_role_spinning_without_publishing_in_realtime_is_seen_within_100_ms,
    ),
    (
        "nan_samples_are_rejected_and_fail_the_run_naming_the_publisher",
        nan_samples_are_rejected_and_fail_the_run_naming_the_publisher,
    ),
    ("a_repeated_sequence_number_is_rejected", a_repeated_sequence_number_is_rejected),
    ("a_backwards_sequence_number_is_rejected", a_backwards_sequence_number_is_rejected),
    ("a_backwards_stamp_is_rejected", a_backwards_stamp_is_rejected),
    ("a_stamp_far_ahead_is_rejected", a_stamp_far_ahead_is_rejected),
    ("a_wrong_source_is_rejected", a_wrong_source_is_rejected),
    ("one_nan_sample_is_rejected_counted_and_survived", one_nan_sample_is_rejected_counted_and_survived),
    (
        "a_silent_estimate_stream_makes_the_realtime_controller_hold_safely",
        a_silent_estimate_stream_makes_the_realtime_controller_hold_safely,
    ),
    ("sigkill_plant_at_0_3_s", sigkill_plant_at_0_3_s),
    ("sigkill_plant_at_1_s", sigkill_plant_at_1_s),
    ("sigkill_plant_at_2_s", sigkill_plant_at_2_s),
    ("sigkill_estimator_at_0_3_s", sigkill_estimator_at_0_3_s),
    ("sigkill_estimator_at_1_s", sigkill_estimator_at_1_s),
    ("sigkill_estimator_at_2_s", sigkill_estimator_at_2_s),
    ("sigkill_controller_at_0_3_s", sigkill_controller_at_0_3_s),
    ("sigkill_controller_at_1_s", sigkill_controller_at_1_s),
    ("sigkill_controller_at_2_s", sigkill_controller_at_2_s),
    ("the_next_launch_after_the_kills_needs_no_clean_up", the_next_launch_after_the_kills_needs_no_clean_up),
];

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().and_then(|a| Role::from_name(a)).is_some() {
        return role_main(&args);
    }
    // Test mode: the cases whose name contains every filter argument given (flags ignored).
    let filters: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let selected: Vec<&Case> =
        CASES.iter().filter(|(name, _)| filters.iter().all(|f| name.contains(f.as_str()))).collect();
    println!("\nrunning {} tests", selected.len());
    let (mut passed, mut failed) = (0, Vec::new());
    for (name, case) in selected {
        match case() {
            Ok(()) => {
                println!("test {name} ... ok");
                passed += 1;
            }
            Err(e) => {
                println!("test {name} ... FAILED\n{e}");
                failed.push(*name);
            }
        }
    }
    let measured = MEASURED.lock().unwrap();
    if !measured.is_empty() {
        println!("\n| fault | detection (injection → launcher's verdict) | launcher exit after detection |");
        println!("|---|---:|---:|");
        for m in measured.iter() {
            println!("| {} | {:.1} ms | {:.1} ms |", m.case, m.detection_s * 1e3, m.exit_after_detection_s * 1e3);
        }
    }
    let verdict = if failed.is_empty() { "ok" } else { "FAILED" };
    println!(
        "\ntest result: {verdict}. {passed} passed; {} failed; 0 ignored; 0 measured; 0 filtered out\n",
        failed.len()
    );
    if failed.is_empty() { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::FAILURE }
}
