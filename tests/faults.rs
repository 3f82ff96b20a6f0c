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

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");
/// The fault the role processes of a case inject: `<role>:<tick>` (error),
/// `<role>:<tick>:abort` (SIGABRT), `<role>:start` (error at start-up), `<role>:protocol:<v>`
/// (announce protocol version `v` and nothing else).
const FAULT: &str = "RCDPR_TEST_FAULT";

/// The injected fault, for the role `role`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    AtStart,
    AtTick { tick: u64, abort: bool },
    Protocol(u32),
}

impl Fault {
    fn of(role: Role) -> Fault {
        let Ok(spec) = std::env::var(FAULT) else { return Fault::None };
        let parts: Vec<&str> = spec.split(':').collect();
        if parts.first() != Some(&role.name()) {
            return Fault::None;
        }
        match parts[1..] {
            ["start"] => Fault::AtStart,
            ["protocol", v] => Fault::Protocol(v.parse().expect("protocol version")),
            [t] => Fault::AtTick { tick: t.parse().expect("tick"), abort: false },
            [t, "abort"] => Fault::AtTick { tick: t.parse().expect("tick"), abort: true },
            _ => panic!("bad {FAULT}={spec}"),
        }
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
        match *self {
            Fault::AtTick { tick, abort } if tick == k => {
                if abort {
                    eprintln!("injected fault ({FAULT}): aborting at tick {k}");
                    std::process::abort();
                }
                anyhow::bail!("injected fault ({FAULT}) at tick {k}")
            }
            _ => Ok(()),
        }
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
    let dir = scratch(name);
    let me = std::env::current_exe().expect("this test binary");
    let mut cmd = Command::new(BIN);
    cmd.args(["launch", SHORT, "--out", dir.to_str().expect("utf-8")])
        .args(["--run-id", &format!("f{}-{name}", std::process::id())])
        .arg("--role-exec")
        .arg(format!("{}={}", role.name(), me.display()))
        .env(FAULT, fault);
    (common::spawn(cmd, format!("rcdpr launch with {fault}")).finish(), dir)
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

const CASES: &[Case] = &[
    ("an_error_exit_mid_run_names_the_role_how_and_why", an_error_exit_mid_run_names_the_role_how_and_why),
    ("a_crash_names_the_role_and_the_signal", a_crash_names_the_role_and_the_signal),
    ("a_failure_at_start_up_names_the_role", a_failure_at_start_up_names_the_role),
    (
        "a_protocol_version_mismatch_is_refused_naming_both_versions",
        a_protocol_version_mismatch_is_refused_naming_both_versions,
    ),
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
    let verdict = if failed.is_empty() { "ok" } else { "FAILED" };
    println!(
        "\ntest result: {verdict}. {passed} passed; {} failed; 0 ignored; 0 measured; 0 filtered out\n",
        failed.len()
    );
    if failed.is_empty() { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::FAILURE }
}
