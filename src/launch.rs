//! `rcdpr launch`: the multi-process run. Starts the plant, estimator and controller as
//! child processes of this executable (`rcdpr <role> … --run-id <id>`), records the run in
//! a thread of its own (the recorder role, with its own iceoryx2 node), and watches
//! everything until the end.
//!
//! 1. A fresh run id (or `--run-id`), printed first.
//! 2. The launcher's node, hello and status (`Starting`); the recorder thread; the children.
//! 3. Start-up: wait for every role's hello (a protocol mismatch is refused, naming both
//!    versions) and `Ready`. A role given with `--external` is not started: the launcher
//!    prints how to start it and waits up to `--external-timeout-s` for any process that
//!    follows the contract (`bridge/README.md`) to announce it.
//! 4. `Running` (sent once: in realtime runs its wall send stamp is the shared `t0` base).
//! 5. Watch: child exits (reaped with `try_wait`, so a dead child is seen dead by iceoryx2
//!    too), `Failed` statuses, silence, SIGINT/SIGTERM. On any failure: `Failed`, SIGTERM
//!    to the children, SIGKILL after a grace period, reap, exit non-zero naming the role
//!    and how it failed (exit code or signal).
//! 6. When the three stage roles report `Done` and the recorder has drained every stream:
//!    `Done`, merge the roles' timing files, write the outputs (`Recorder::finish`) while
//!    the children exit (they do on seeing `Done`), reap them, print the summary and the
//!    report path.
//!
//! CPU placement (`--affinity`, [`Affinity`]): by default a lockstep run on a machine with
//! two or more CPUs puts the three stage roles on one CPU and the recorder thread on the
//! others. Lockstep is a chain — the estimate of a tick needs its measurement, the command
//! that estimate, the next measurement that command — so the stages hardly ever run at the
//! same time, and on one CPU each hand-over is a context switch instead of a cross-CPU
//! wake-up (an inter-processor interrupt, costly in a VM), while the recorder, the one
//! job that can run beside them, never takes their CPU. On the 2-core CI machine this cut
//! the paper run's wall time by about 40 % (`README.md`, "Performance").

use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::process::{Child, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::anyhow;
use rcdpr_bridge::transport::WakeSource;
use rcdpr_bridge::{BridgeError, Handshake, Node, PeerMonitor, PeerState, Role, RunId, RunState, StatusReporter};

use crate::exit::{ExitCode, ExitError};
use crate::record::Metrics;
use crate::roles::{self, delivery_of};
use crate::runtime::{Initial, Recording};
use crate::scenario::{ClockKind, Scenario};
use crate::timeouts::Timeouts;

/// The stage roles, in start order.
pub const STAGES: [Role; 3] = [Role::Plant, Role::Estimator, Role::Controller];

/// What `rcdpr launch` was asked to do.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// Output directory; the resolved scenario every role loads is written there first
    /// ([`scenario_file`]).
    pub out: PathBuf,
    /// The run id.
    pub run: RunId,
    /// Roles provided by someone else.
    pub external: Vec<Role>,
    /// Timeouts and grace periods.
    pub timeouts: Timeouts,
    /// Roles started from another program than this executable (`--role-exec`).
    pub role_exec: Vec<(Role, PathBuf)>,
    /// CPU placement of the children and the recorder thread.
    pub affinity: Affinity,
}

/// The resolved scenario of a launch in `out`: written before any role starts, it is what
/// every role — ours or external — loads, so `--set` overrides given to the launcher reach
/// them all (`bridge/README.md`, "Scenario and initial state").
pub fn scenario_file(out: &std::path::Path) -> PathBuf {
    out.join("scenario.toml")
}

/// The initial state of a launch in `out` (JSON, as `rcdpr validate --initial` prints it).
pub fn initial_file(out: &std::path::Path) -> PathBuf {
    out.join("initial.json")
}

/// Makes this role process die with the launcher `launcher_pid` that started it
/// (`PR_SET_PDEATHSIG` = SIGKILL): a killed launcher leaves no role of its run behind. An
/// error if the launcher is already gone.
pub fn die_with_launcher(launcher_pid: u32) -> Result<(), ExitError> {
    rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::KILL))
        .map_err(|e| ExitError::msg(ExitCode::Failed, format!("cannot tie this role to its launcher: {e}")))?;
    // The launcher may have died before the line above: then our parent is someone else.
    let parent = rustix::process::getppid().map_or(0, |p| p.as_raw_nonzero().get() as u32);
    if parent != launcher_pid {
        return Err(ExitError::msg(
            ExitCode::Failed,
            format!("the launcher (pid {launcher_pid}) that started this role is gone"),
        ));
    }
    Ok(())
}

/// Where the launcher runs its processes (`--affinity`; module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Affinity {
    /// Lockstep with two or more CPUs allowed: the stage roles on one CPU, the recorder on
    /// the others. The stage CPU is the last allowed one, stepping down by one for each
    /// other run's live launcher, so concurrent launches spread out. Realtime: no pinning.
    #[default]
    Auto,
    /// No pinning: the scheduler places everything.
    Off,
    /// The stage roles on this CPU, the recorder on the other allowed ones (both clocks).
    Cpu(usize),
}

impl core::str::FromStr for Affinity {
    type Err = String;
    fn from_str(v: &str) -> Result<Self, String> {
        match v {
            "auto" => Ok(Affinity::Auto),
            "off" => Ok(Affinity::Off),
            n => n.parse().map(Affinity::Cpu).map_err(|_| format!("expected auto, off or a CPU number, got {n:?}")),
        }
    }
}

/// The CPUs of the stage roles and of the recorder thread.
#[derive(Debug, Clone)]
struct Placement {
    stages: usize,
    recorder: Vec<usize>,
}

impl Placement {
    /// Resolves `affinity` for this run; `None` when nothing is pinned.
    fn resolve(affinity: Affinity, s: &Scenario, node: &Node) -> Result<Option<Placement>, ExitError> {
        let allowed = rustix::thread::sched_getaffinity(None)
            .map_err(|e| failure(ExitCode::Failed, format!("cannot read this process's CPU affinity: {e}")))?;
        let allowed: Vec<usize> = (0..rustix::thread::CpuSet::MAX_CPU).filter(|&c| allowed.is_set(c)).collect();
        let stages = match affinity {
            Affinity::Off => return Ok(None),
            Affinity::Auto if s.file.run.clock != ClockKind::Lockstep || allowed.len() < 2 => return Ok(None),
            Affinity::Auto => {
                let others = node.live_in_other_runs(Role::Launcher)?;
                allowed[allowed.len() - 1 - others % allowed.len()]
            }
            Affinity::Cpu(c) if allowed.contains(&c) => c,
            Affinity::Cpu(c) => {
                return Err(failure(
                    ExitCode::BadInput,
                    format!("--affinity {c}: CPU {c} is not one this process may run on (allowed: {allowed:?})"),
                ));
            }
        };
        let mut recorder: Vec<usize> = allowed.iter().copied().filter(|&c| c != stages).collect();
        if recorder.is_empty() {
            recorder = allowed;
        }
        Ok(Some(Placement { stages, recorder }))
    }

    fn set(cpus: &[usize]) -> rustix::thread::CpuSet {
        let mut set = rustix::thread::CpuSet::new();
        cpus.iter().for_each(|&c| set.set(c));
        set
    }

    fn json(p: &Option<Placement>) -> serde_json::Value {
        match p {
            Some(p) => serde_json::json!({ "stages": [p.stages], "recorder": p.recorder }),
            None => serde_json::Value::Null,
        }
    }
}

/// One child process.
struct ChildProc {
    role: Role,
    child: Child,
    exit: Option<ExitStatus>,
}

impl ChildProc {
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.exit.is_none() {
            self.exit = self.child.try_wait().ok().flatten();
        }
        self.exit
    }
    fn pid(&self) -> u32 {
        self.child.id()
    }
}

/// "exited with exit code 1" / "was killed by signal 6 (SIGABRT)".
pub fn describe_exit(st: ExitStatus) -> String {
    if let Some(code) = st.code() {
        format!("exited with exit code {code}")
    } else if let Some(sig) = st.signal() {
        format!("was killed by signal {sig} ({})", signal_name(sig))
    } else {
        format!("ended with {st}")
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => "signal",
    }
}

fn status_error_name(code: u32) -> &'static str {
    use rcdpr_bridge::samples::error_code as e;
    match code {
        e::PROTOCOL_MISMATCH => "protocol mismatch",
        e::PEER_TIMEOUT => "peer timeout",
        e::TRANSPORT => "transport error",
        e::STAGE => "stage failure",
        e::TERMINATED => "terminated by signal",
        _ => "role-specific error",
    }
}

fn send_sigterm(pid: u32) {
    if let Some(pid) = rustix::process::Pid::from_raw(pid as i32) {
        let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
    }
}

/// The arguments that start `role` for this run (printed for `--external`): the role, the
/// resolved scenario, the run id.
pub fn role_command(opts: &LaunchOptions, role: Role) -> Vec<String> {
    vec![
        role.name().to_string(),
        scenario_file(&opts.out).display().to_string(),
        "--run-id".to_string(),
        opts.run.to_string(),
    ]
}

fn shell_quote(a: &str) -> String {
    if a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,".contains(c)) {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', r"'\''"))
    }
}

/// The launcher's state while it runs.
struct Launch<'a> {
    opts: &'a LaunchOptions,
    node: Node,
    waiter: rcdpr_bridge::Waiter,
    hello: Handshake,
    status: StatusReporter,
    monitor: PeerMonitor,
    children: Vec<ChildProc>,
    recorder: Option<JoinHandle<anyhow::Result<Recording>>>,
    stop: Arc<AtomicBool>,
    placement: Option<Placement>,
}

/// Why the launch failed: the message and the exit code.
fn failure(code: ExitCode, msg: String) -> ExitError {
    ExitError { code, error: anyhow!(msg) }
}

impl Launch<'_> {
    fn child_of(&mut self, role: Role) -> Option<&mut ChildProc> {
        self.children.iter_mut().find(|c| c.role == role)
    }

    /// Checks everything that can go wrong at any time: a protocol mismatch, a child that
    /// exited (during the run only a non-zero exit, or a zero exit before its `Done`), a
    /// `Failed` status, the recorder thread ending, a termination signal.
    fn check(&mut self, running: bool) -> Result<(), ExitError> {
        if roles::terminated(&self.node) {
            return Err(failure(ExitCode::Terminated, "terminated by SIGINT/SIGTERM; stopped every role".into()));
        }
        if let Err(e) = self.hello.poll() {
            return Err(failure(ExitCode::Protocol, format!("{e}")));
        }
        self.monitor.poll()?;
        for i in 0..self.children.len() {
            let role = self.children[i].role;
            if let Some(st) = self.children[i].poll() {
                let done = self.monitor.status(role).is_some_and(|s| s.run_state() == Some(RunState::Done));
                if !st.success() || !running || !done {
                    return Err(self.child_failed(role, st));
                }
            }
        }
        for role in STAGES.into_iter().chain([Role::Recorder]) {
            if let Some(s) = self.monitor.status(role).copied()
                && s.run_state() == Some(RunState::Failed)
            {
                // Give the process a moment to exit, to report how; our recorder thread,
                // to return its error (what failed, not just that it did).
                let deadline = Instant::now() + self.opts.timeouts.failed_exit;
                while Instant::now() < deadline {
                    if let Some(c) = self.child_of(role)
                        && let Some(st) = c.poll()
                    {
                        return Err(self.child_failed(role, st));
                    }
                    if role == Role::Recorder {
                        if self.recorder.as_ref().is_some_and(|h| h.is_finished()) {
                            return Err(self.recorder_failed());
                        }
                    } else if self.child_of(role).is_none() {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
                let how = format!("reported failure ({}, error code {})", status_error_name(s.error), s.error);
                let who = if self.opts.external.contains(&role) { "external " } else { "" };
                return Err(failure(ExitCode::Failed, format!("the {who}{role} (pid {}) {how}", s.pid)));
            }
        }
        if self.recorder.as_ref().is_some_and(|h| h.is_finished()) && !running {
            return Err(self.recorder_failed());
        }
        Ok(())
    }

    fn child_failed(&mut self, role: Role, st: ExitStatus) -> ExitError {
        let pid = self.child_of(role).map_or(0, |c| c.pid());
        // A refused hello is the root cause even if another role noticed it first.
        if let Err(e @ BridgeError::ProtocolMismatch { .. }) = self.hello.poll() {
            return failure(ExitCode::Protocol, format!("{e}"));
        }
        let reported = self
            .monitor
            .status(role)
            .filter(|s| s.run_state() == Some(RunState::Failed))
            .map(|s| format!(" after reporting failure ({}, error code {})", status_error_name(s.error), s.error))
            .unwrap_or_default();
        failure(ExitCode::Failed, format!("the {role} (pid {pid}) {}{reported}", describe_exit(st)))
    }

    fn recorder_failed(&mut self) -> ExitError {
        match self.recorder.take().map(|h| h.join()) {
            Some(Ok(Err(e))) => ExitError::new(ExitCode::Failed, e.context("the recorder failed")),
            Some(Err(_)) => failure(ExitCode::Failed, "the recorder thread panicked".into()),
            _ => failure(ExitCode::Failed, "the recorder stopped early".into()),
        }
    }

    fn wait_a_bit(&self, timeout: Duration) -> Result<(), ExitError> {
        let mut sources: Vec<&dyn WakeSource> = vec![&self.hello];
        sources.extend(self.monitor.sources());
        match roles::wait(&self.waiter, &sources, timeout) {
            Ok(_) => Ok(()),
            Err(e) => Err(e.into()),
        }
    }

    /// Start-up: every role's hello and `Ready`.
    fn startup(&mut self) -> Result<(), ExitError> {
        let all: Vec<Role> = STAGES.into_iter().chain([Role::Recorder]).collect();
        let start = Instant::now();
        let mut last_beat = Instant::now();
        loop {
            self.check(false)?;
            let ready = |r: Role| self.monitor.status(r).is_some_and(|s| s.run_state() == Some(RunState::Ready));
            let missing: Vec<Role> =
                all.iter().copied().filter(|&r| self.hello.seen(r).is_none() || !ready(r)).collect();
            if missing.is_empty() {
                return Ok(());
            }
            let waited = start.elapsed();
            let ext_missing: Vec<Role> = missing.iter().copied().filter(|r| self.opts.external.contains(r)).collect();
            let own_missing: Vec<Role> = missing.iter().copied().filter(|r| !self.opts.external.contains(r)).collect();
            if !ext_missing.is_empty() && waited >= self.opts.timeouts.external {
                let names: Vec<&str> = ext_missing.iter().map(|r| r.name()).collect();
                return Err(failure(
                    ExitCode::PeerTimeout,
                    format!(
                        "timed out after {:.0} s waiting for the external {}: no process announced itself as {} of run {} (start one with `{}`)",
                        waited.as_secs_f64(),
                        names.join(", "),
                        if names.len() == 1 { "that role" } else { "those roles" },
                        self.opts.run,
                        self.command_line(ext_missing[0])
                    ),
                ));
            }
            if !own_missing.is_empty() && waited >= self.opts.timeouts.startup {
                let names: Vec<&str> = own_missing.iter().map(|r| r.name()).collect();
                return Err(failure(
                    ExitCode::PeerTimeout,
                    format!(
                        "timed out after {:.0} s waiting for {} to get ready",
                        waited.as_secs_f64(),
                        names.join(", ")
                    ),
                ));
            }
            if last_beat.elapsed() >= self.opts.timeouts.heartbeat {
                // Re-sent so that a role that subscribed after our first status gets it.
                let _ = self.status.set(RunState::Starting, 0);
                last_beat = Instant::now();
            }
            self.wait_a_bit(Duration::from_millis(50))?;
        }
    }

    fn command_line(&self, role: Role) -> String {
        let exe = std::env::current_exe().map_or("rcdpr".into(), |p| p.display().to_string());
        std::iter::once(exe).chain(role_command(self.opts, role)).map(|a| shell_quote(&a)).collect::<Vec<_>>().join(" ")
    }

    /// The run: until every stage role is `Done` and the recorder has everything.
    fn watch(&mut self, s: &Scenario) -> Result<Recording, ExitError> {
        let pb = crate::simulate::progress(s.file.run.duration_s.round() as u64, &format!("launch {}", s.name));
        let result = loop {
            self.check(true)?;
            if let Some(st) = self.monitor.status(Role::Plant) {
                pb.set_position(st.header.t_sim_ns / 1_000_000_000);
            }
            if let Err(e) = self.monitor.check(self.opts.timeouts.max_silence) {
                let role = STAGES.into_iter().find(|r| e.to_string().contains(r.name()));
                if let Some(role) = role
                    && self.opts.external.contains(&role)
                    && self.node.peer(role).ok() == Some(PeerState::Dead)
                {
                    break Err(failure(
                        ExitCode::Failed,
                        format!("the external {role} died (its iceoryx2 node is dead)"),
                    ));
                }
                break Err(ExitError::new(ExitCode::Failed, e));
            }
            // The recorder reports `Done` (or `Failed`) as its last act: join it then
            // rather than a heartbeat later. (A second recorder of the run, `rcdpr
            // recorder`, reports under the same role, but only `Done` gets here — `Failed`
            // ends the watch above — and it is `Done` only once every stage is, when ours
            // is finishing too.)
            let recorder_ended = self
                .monitor
                .status(Role::Recorder)
                .is_some_and(|st| matches!(st.run_state(), Some(RunState::Done | RunState::Failed)));
            if self.recorder.as_ref().is_some_and(|h| recorder_ended || h.is_finished()) {
                match self.recorder.take().map(|h| h.join()) {
                    Some(Ok(Ok(rec))) => break Ok(rec),
                    Some(Ok(Err(e))) => break Err(ExitError::new(ExitCode::Failed, e.context("the recorder failed"))),
                    _ => break Err(failure(ExitCode::Failed, "the recorder thread panicked".into())),
                }
            }
            self.wait_a_bit(self.opts.timeouts.heartbeat)?;
        };
        pb.finish_and_clear();
        result
    }

    /// Tells everyone to stop, then makes sure every child is gone and reaped.
    fn teardown(&mut self) {
        let _ = self.status.set(RunState::Failed, rcdpr_bridge::samples::error_code::PEER_TIMEOUT);
        self.stop.store(true, Ordering::Relaxed);
        for c in &mut self.children {
            if c.poll().is_none() {
                send_sigterm(c.pid());
            }
        }
        self.reap(self.opts.timeouts.terminate_grace);
        if let Some(h) = self.recorder.take() {
            let _ = h.join();
        }
    }

    /// Waits up to `grace` for every child to exit, then kills and reaps the rest.
    fn reap(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline && self.children.iter_mut().any(|c| c.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(20));
        }
        for c in &mut self.children {
            if c.poll().is_none() {
                let _ = c.child.kill();
                c.exit = c.child.wait().ok();
            }
        }
    }
}

/// Runs the launch; on success returns the metrics and the report path.
pub fn launch(s: &Scenario, opts: &LaunchOptions) -> Result<(Metrics, PathBuf), ExitError> {
    let wall = Instant::now();
    std::fs::create_dir_all(&opts.out).map_err(|e| {
        failure(ExitCode::Failed, format!("cannot create the output directory {}: {e}", opts.out.display()))
    })?;
    println!("run id: {}", opts.run);
    // The resolved scenario and the initial state, before any role starts: every role loads
    // this file, so the launcher's overrides reach them all.
    let init = Initial::of(s)?;
    let write = |path: PathBuf, text: String| {
        std::fs::write(&path, text)
            .map_err(|e| failure(ExitCode::Failed, format!("cannot write {}: {e}", path.display())))
    };
    write(scenario_file(&opts.out), s.to_toml())?;
    write(initial_file(&opts.out), serde_json::to_string_pretty(&init.to_json()).map_err(anyhow::Error::from)? + "\n")?;
    let delivery = delivery_of(s);
    let node = Node::new(&opts.run, Role::Launcher, delivery)?;
    let setup = || -> anyhow::Result<_> {
        let waiter = node.waiter()?;
        let monitor = PeerMonitor::new(&node, &[Role::Plant, Role::Estimator, Role::Controller, Role::Recorder])?;
        let hello = Handshake::new(&node)?;
        let status = StatusReporter::new(&node, opts.timeouts.heartbeat)?;
        Ok((waiter, monitor, hello, status))
    };
    let (waiter, monitor, hello, status) = setup().map_err(|e| ExitError::new(ExitCode::Failed, e))?;
    let placement = Placement::resolve(opts.affinity, s, &node)?;
    let stop = Arc::new(AtomicBool::new(false));
    let recorder = {
        let (s, run, out, stop, timeouts) =
            (s.clone(), opts.run.clone(), opts.out.clone(), stop.clone(), opts.timeouts);
        let recorder_cpus = placement.as_ref().map(|p| Placement::set(&p.recorder));
        std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                if let Some(set) = &recorder_cpus {
                    rustix::thread::sched_setaffinity(None, set)
                        .map_err(|e| anyhow::anyhow!("cannot pin the recorder thread to its CPUs: {e}"))?;
                }
                roles::recorder::record_run(&s, &run, &out, &stop, timeouts)
            })
            .map_err(|e| failure(ExitCode::Failed, format!("cannot start the recorder thread: {e}")))?
    };
    let mut l = Launch {
        opts,
        node,
        waiter,
        hello,
        status,
        monitor,
        children: Vec::new(),
        recorder: Some(recorder),
        stop,
        placement,
    };
    let result = run_launch(&mut l, s, wall);
    if result.is_err() {
        l.teardown();
    }
    result
}

fn run_launch(l: &mut Launch<'_>, s: &Scenario, wall: Instant) -> Result<(Metrics, PathBuf), ExitError> {
    let own =
        std::env::current_exe().map_err(|e| failure(ExitCode::Failed, format!("cannot find this executable: {e}")))?;
    for role in STAGES {
        if l.opts.external.contains(&role) {
            eprintln!("waiting for an external {role}; start it with:\n  {}", l.command_line(role));
            continue;
        }
        let exe = l.opts.role_exec.iter().find(|(r, _)| *r == role).map_or(own.clone(), |(_, p)| p.clone());
        let child = std::process::Command::new(&exe)
            .args(role_command(l.opts, role))
            .arg("--timing-file")
            .arg(roles::timing_file(&l.opts.out, role))
            .arg("--peer-timeout-s")
            .arg(l.opts.timeouts.peer.as_secs_f64().to_string())
            .arg("--launcher-pid")
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| failure(ExitCode::Failed, format!("cannot start the {role} ({}): {e}", exe.display())))?;
        if let Some(p) = &l.placement {
            // Set from here, at once: the child has created no thread yet, and the CPU of
            // its first instructions does not matter. ESRCH: it has already exited, which
            // the watch reports with its exit status.
            match rustix::thread::sched_setaffinity(
                Some(rustix::process::Pid::from_child(&child)),
                &Placement::set(&[p.stages]),
            ) {
                Ok(()) | Err(rustix::io::Errno::SRCH) => {}
                Err(e) => {
                    return Err(failure(
                        ExitCode::Failed,
                        format!("cannot pin the {role} (pid {}) to CPU {}: {e}", child.id(), p.stages),
                    ));
                }
            }
        }
        l.children.push(ChildProc { role, child, exit: None });
    }
    l.startup()?;
    let startup_s = wall.elapsed().as_secs_f64();
    l.status.set(RunState::Running, 0)?;
    let run_start = Instant::now();
    let recording = l.watch(s)?;
    let run_wall = run_start.elapsed();
    l.status.set(RunState::Done, 0)?;
    // The stage roles wrote their timing files before reporting `Done`, so the outputs can
    // be written while the children exit (they do on seeing our `Done`).
    let mut timing = roles::merge_timing(&l.opts.out, &STAGES, recording.timing, &l.opts.run);
    if let Some(t) = timing.as_object_mut() {
        t.insert(
            "launcher".into(),
            serde_json::json!({
                "startup_s": startup_s,
                "run_wall_s": run_wall.as_secs_f64(),
                "affinity": Placement::json(&l.placement),
            }),
        );
        for &r in &l.opts.external {
            if t.get(r.name()).is_some_and(|v| v.is_null()) {
                t.insert(r.name().into(), serde_json::json!({ "external": true }));
            }
        }
    }
    let (metrics, report) = recording
        .recorder
        .finish(run_wall.as_secs_f64(), Some(timing))
        .map_err(|e| ExitError::new(ExitCode::Failed, e.context("write the outputs")))?;
    // Any child that has not exited by now is killed; one that exited with an error still
    // fails the launch (its outputs are written).
    let deadline = Instant::now() + l.opts.timeouts.exit_grace;
    while Instant::now() < deadline && l.children.iter_mut().any(|c| c.poll().is_none()) {
        std::thread::sleep(Duration::from_millis(10));
    }
    l.reap(Duration::ZERO);
    for c in &l.children {
        if let Some(st) = c.exit
            && !st.success()
        {
            return Err(failure(
                ExitCode::Failed,
                format!("the {} (pid {}) {} at the end of the run", c.role, c.pid(), describe_exit(st)),
            ));
        }
    }
    Ok((metrics, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn allowed() -> Vec<usize> {
        let set = rustix::thread::sched_getaffinity(None).expect("affinity");
        (0..rustix::thread::CpuSet::MAX_CPU).filter(|&c| set.is_set(c)).collect()
    }

    fn node(name: &str) -> (Scenario, Node) {
        let s = crate::scenario::load(std::path::Path::new("scenarios/paper.toml"), &[]).expect("paper scenario");
        let run = RunId::new(&format!("affinity-{name}-{}", std::process::id())).expect("run id");
        let node =
            Node::with_signals(&run, Role::Launcher, delivery_of(&s), rcdpr_bridge::Signals::Default).expect("node");
        (s, node)
    }

    #[test]
    fn affinity_parses_auto_off_and_a_cpu_number() {
        assert_eq!("auto".parse::<Affinity>(), Ok(Affinity::Auto));
        assert_eq!("off".parse::<Affinity>(), Ok(Affinity::Off));
        assert_eq!("3".parse::<Affinity>(), Ok(Affinity::Cpu(3)));
        let e = "fast".parse::<Affinity>().unwrap_err();
        assert!(e.contains("auto, off or a CPU number") && e.contains("\"fast\""), "{e}");
    }

    #[test]
    fn a_cpu_this_process_may_not_use_is_refused_by_number() {
        let (s, node) = node("bad");
        let cpu = rustix::thread::CpuSet::MAX_CPU - 1;
        assert!(!allowed().contains(&cpu));
        let e = Placement::resolve(Affinity::Cpu(cpu), &s, &node).unwrap_err();
        assert_eq!(e.code, ExitCode::BadInput);
        let msg = e.error.to_string();
        assert!(msg.contains(&format!("CPU {cpu} is not one this process may run on")), "{msg}");
    }

    #[test]
    fn the_stages_get_one_cpu_and_the_recorder_the_others() {
        let (s, node) = node("split");
        let allowed = allowed();
        assert_eq!(Placement::resolve(Affinity::Off, &s, &node).unwrap().map(|p| p.stages), None);
        let p = Placement::resolve(Affinity::Cpu(allowed[0]), &s, &node).unwrap().expect("pinned");
        assert_eq!(p.stages, allowed[0]);
        if allowed.len() > 1 {
            assert_eq!(p.recorder, allowed[1..].to_vec());
        } else {
            assert_eq!(p.recorder, allowed, "one CPU: the recorder shares it");
        }
        // Auto pins lockstep runs only, and only with a CPU to spare for the recorder.
        let auto = Placement::resolve(Affinity::Auto, &s, &node).unwrap();
        assert_eq!(auto.is_some(), allowed.len() > 1);
        if let Some(p) = auto {
            assert!(allowed.contains(&p.stages) && !p.recorder.contains(&p.stages));
        }
        let realtime =
            crate::scenario::load(std::path::Path::new("scenarios/paper.toml"), &["run.clock=realtime".to_string()])
                .expect("realtime scenario");
        assert!(Placement::resolve(Affinity::Auto, &realtime, &node).unwrap().is_none());
    }
}
