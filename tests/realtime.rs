//! The `[realtime]` options (issue 19, "Real-time quality on a stock kernel"): each bad
//! value refused by name and line; a short realtime launch with a busy-wait window,
//! `SCHED_FIFO`, locked memory and pinning from the scenario completes and reports under
//! `timing.<role>.realtime` what each role got; where `SCHED_FIFO` is not permitted the
//! role says what is missing and runs as `SCHED_OTHER`, or fails when `require = true`.
//!
//! The runs are 2 s of realtime at speed 1, one at a time (they want the machine alone),
//! under the common watchdog; nothing asserts a wall-clock figure.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use common::{Output, metrics, ok};
use rcdpr::scenario::{self, ScenarioError};

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");
const SHORT_TEXT: &str = include_str!("../scenarios/short.toml");

/// One realtime run at a time.
static MACHINE: Mutex<()> = Mutex::new(());

fn refused(overrides: &[&str]) -> String {
    common::refused_scenario(SHORT_TEXT, "short.toml", overrides)
}

#[test]
fn each_bad_realtime_option_is_named_with_its_line() {
    // Out of range: named with the key, the value, the range and the line of the override.
    let msg = refused(&["realtime.busy_wait_us=1000", "realtime.priority=0", "realtime.affinity=fast"]);
    assert!(msg.contains("`realtime.busy_wait_us` = 1000") && msg.contains("1000 µs"), "{msg}");
    assert!(msg.contains("`realtime.priority` = 0") && msg.contains("from 1 to 99"), "{msg}");
    assert!(
        msg.contains("`realtime.affinity` = \"fast\"") && msg.contains("\"auto\", \"off\" or a CPU number"),
        "{msg}"
    );
    assert_eq!(msg.matches("line ").count(), 3, "each with its line: {msg}");
    assert!(refused(&["realtime.priority=100"]).contains("`realtime.priority` = 100"));
    assert!(refused(&["realtime.busy_wait_us=20000", "run.speed=0.01"]).contains("from 0 to 10000"));
    // The window must be shorter than a plant period of wall time: 200 µs at speed 5.
    let msg = refused(&["realtime.busy_wait_us=200", "run.speed=5"]);
    assert!(msg.contains("realtime.busy_wait_us") && msg.contains("200 µs"), "{msg}");
    // Wrong words and types: the parser names the value and shows its line.
    let msg = refused(&["realtime.scheduler=rr"]);
    assert!(msg.contains("unknown variant `rr`, expected `other` or `fifo`"), "{msg}");
    let msg = refused(&["realtime.busywait_us=5"]);
    assert!(msg.contains("unknown field `busywait_us`"), "{msg}");
    let msg = refused(&["realtime.busy_wait_us=-5"]);
    assert!(msg.contains("busy_wait_us") || msg.contains("-5"), "{msg}");
    let msg = refused(&["realtime.lock_memory=yes"]);
    assert!(msg.contains("lock_memory") || msg.contains("boolean"), "{msg}");
    assert!(matches!(
        scenario::parse(SHORT_TEXT, "short.toml", "short", &["realtime.require=1".into()]),
        Err(ScenarioError::Parse { .. })
    ));
}

#[test]
fn realtime_options_default_off_and_round_trip_through_the_resolved_scenario() {
    let s = scenario::parse(SHORT_TEXT, "short.toml", "short", &[]).expect("short");
    let rt = &s.file.realtime;
    assert_eq!(
        (rt.busy_wait_us, rt.scheduler, rt.lock_memory, rt.require),
        (0, scenario::SchedulerKind::Other, false, false)
    );
    assert_eq!(rt.affinity, scenario::AffinitySetting::Name("auto".into()));
    // All off: the resolved scenario does not mention the section (its text is unchanged).
    assert!(!s.to_toml().contains("[realtime]"), "{}", s.to_toml());
    let on: Vec<String> =
        ["realtime.busy_wait_us=50", "realtime.scheduler=fifo", "realtime.priority=20", "realtime.affinity=0"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    let s = scenario::parse(SHORT_TEXT, "short.toml", "short", &on).expect("options on");
    assert_eq!(s.file.realtime.affinity, scenario::AffinitySetting::Cpu(0));
    let again = scenario::parse(&s.to_toml(), "resolved", "short", &[]).expect("resolved");
    assert_eq!(again.file, s.file);
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("realtime-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `rcdpr launch` of the short scenario for 2 s of realtime at speed 1, noise off, with
/// `sets` (run from the calling thread: its capabilities are the child's).
fn launch(name: &str, sets: &[&str]) -> (PathBuf, Output) {
    let dir = scratch(name);
    let mut cmd = Command::new(BIN);
    cmd.args(["launch", SHORT, "--out"]).arg(&dir).args(["--clock", "realtime", "--run-id"]);
    cmd.arg(format!("t{}-rt-{name}", std::process::id()));
    for s in ["run.duration_s=2", "failure[0].at_s=1", "model.noise_scale=0"].iter().chain(sets) {
        cmd.args(["--set", s]);
    }
    let o = common::spawn(cmd, format!("rcdpr launch ({name})")).finish();
    (dir, o)
}

const ROLES: [(&str, i64); 3] = [("plant", 10), ("estimator", 9), ("controller", 8)];

/// Whether this process may use `SCHED_FIFO` at priority 10.
fn fifo_permitted() -> bool {
    rcdpr_bridge::rt::has_cap_sys_nice() || rcdpr_bridge::rt::rtprio_limit().is_none_or(|l| l >= 10)
}

#[test]
fn a_realtime_run_with_busy_wait_fifo_locked_memory_and_pinning_completes_and_says_what_it_got() {
    let _machine = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let set = rustix::thread::sched_getaffinity(None).expect("affinity");
    let cpu = (0..rustix::thread::CpuSet::MAX_CPU).rev().find(|&c| set.is_set(c)).expect("a CPU");
    let permitted = fifo_permitted();
    let affinity = format!("realtime.affinity={cpu}");
    let (dir, o) =
        launch("on", &["realtime.busy_wait_us=100", "realtime.scheduler=fifo", "realtime.lock_memory=true", &affinity]);
    let o = ok(o);
    let m = metrics(&dir);
    assert_eq!(m["timing"]["launcher"]["affinity"]["stages"], serde_json::json!([cpu]), "the scenario's affinity");
    for (role, priority) in ROLES {
        let t = &m["timing"][role];
        let rt = &t["realtime"];
        assert_eq!(rt["applied"], true, "{role}: {rt}");
        assert_eq!(rt["busy_wait_us"], 100, "{role}: {rt}");
        assert_eq!(t["busy_wait_us"], 100.0, "{role}: {t}");
        assert!(t["busy_wait_spun_s"].as_f64().is_some_and(|s| s > 0.0), "{role} spun before its deadlines: {t}");
        assert_eq!(rt["cpus"], serde_json::json!([cpu]), "{role} pinned: {rt}");
        assert_eq!(rt["requested"]["priority"], priority, "{role}: rate-monotonic priority");
        if permitted {
            assert_eq!(
                (rt["scheduler"].as_str(), rt["priority"].as_i64()),
                (Some("fifo"), Some(priority)),
                "{role}: {rt}"
            );
        } else {
            assert_eq!(rt["scheduler"], "other", "{role}: {rt}");
            assert!(o.stderr.contains(&format!("{role}: warning: realtime.scheduler = \"fifo\"")), "{}", o.describe());
        }
        let warned_mlock =
            rt["warnings"].as_array().is_some_and(|w| w.iter().any(|w| w.to_string().contains("mlockall")));
        assert!(rt["memory_locked"] == true || warned_mlock, "{role}: locked or said why not: {rt}");
        assert_eq!(t["ticks"].as_u64().map(|n| n > 0), Some(true), "{role}: {t}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_permission_fifo_falls_back_to_other_with_the_reason_or_fails_when_required() {
    let _machine = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    // A thread of its own, without CAP_SYS_NICE in its bounding set: a root process it
    // starts then has no CAP_SYS_NICE (the capability bounding set is per thread and
    // inherited), and the RLIMIT_RTPRIO of 0 leaves it no real-time priority.
    let (fallback, required) = std::thread::spawn(|| {
        if rcdpr_bridge::rt::has_cap_sys_nice() {
            rustix::thread::remove_capability_from_bounding_set(rustix::thread::CapabilitySet::SYS_NICE)
                .expect("drop CAP_SYS_NICE from this thread's bounding set (needs CAP_SETPCAP)");
        }
        if rcdpr_bridge::rt::rtprio_limit().is_none_or(|l| l > 0) {
            let lim = rustix::process::Rlimit {
                current: Some(0),
                maximum: rustix::process::getrlimit(rustix::process::Resource::Rtprio).maximum,
            };
            rustix::process::setrlimit(rustix::process::Resource::Rtprio, lim).expect("lower RLIMIT_RTPRIO to 0");
        }
        let fifo = ["realtime.scheduler=fifo", "realtime.busy_wait_us=50"];
        let fallback = launch("fallback", &fifo);
        let required = launch("required", &[fifo[0], fifo[1], "realtime.require=true"]);
        (fallback, required)
    })
    .join()
    .expect("launch thread");

    let (dir, o) = fallback;
    let o = ok(o);
    for (role, _) in ROLES {
        let line = o.stderr.lines().find(|l| l.starts_with(&format!("{role}: warning: realtime.scheduler = \"fifo\"")));
        let line = line.unwrap_or_else(|| panic!("{role} warns: {}", o.describe()));
        for what in ["EPERM", "CAP_SYS_NICE", "RLIMIT_RTPRIO is 0", "runs as SCHED_OTHER", "realtime.require = true"] {
            assert!(line.contains(what), "{role}'s warning names {what:?}: {line}");
        }
    }
    let m = metrics(&dir);
    for (role, _) in ROLES {
        let rt = &m["timing"][role]["realtime"];
        assert_eq!((rt["scheduler"].as_str(), rt["priority"].as_i64()), (Some("other"), Some(0)), "{role}: {rt}");
        assert_eq!(rt["requested"]["scheduler"], "fifo", "{role}: {rt}");
        assert!(rt["warnings"][0].as_str().is_some_and(|w| w.contains("CAP_SYS_NICE")), "{role}: {rt}");
        assert_eq!(rt["busy_wait_us"], 50, "{role}: the other options still act: {rt}");
    }
    let _ = std::fs::remove_dir_all(&dir);

    let (dir, o) = required;
    assert_eq!(o.status.code(), Some(1), "require = true fails the run: {}", o.describe());
    assert!(
        o.stderr.contains("realtime.scheduler = \"fifo\" with realtime.require = true")
            && o.stderr.contains("CAP_SYS_NICE"),
        "{}",
        o.describe()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
