//! The process roles of `rcdpr launch`: `rcdpr plant`, `rcdpr estimator`, `rcdpr controller`
//! and the recorder, each running its stage of [`crate::stages`] — the same step code as
//! `rcdpr simulate` — over the iceoryx2 services of `rcdpr_bridge` (contract:
//! `bridge/README.md`).
//!
//! # Start-up (every role)
//!
//! Node `rcdpr/<run>/<role>`, hello (protocol check, refused with a message naming both
//! versions), status `Starting`, the stage built from the scenario, all ports, status
//! `Ready`; then the role waits for the launcher's status `Running`. A role refuses a
//! mismatched hello up to that point.
//!
//! # Lockstep
//!
//! No wall clock; each stage at tick `k` uses exactly the samples stamped ≤ `k` and blocks
//! (event-driven, [`Waiter`]) only on data it needs:
//! - the plant publishes `Measurement(k)`, `Truth(k)` every tick and, at LQR ticks, waits for
//!   the next `Command` (one per LQR tick, in order) before stepping `k → k+1`; between LQR
//!   ticks it holds the last one — so it runs up to one LQR period ahead of the estimator;
//! - the estimator, at its ticks, waits for `Measurement(k)`, steps, publishes `Estimate(k)`;
//! - the controller, at its ticks, waits for the estimate of the latest estimator tick ≤ `k`
//!   (= `Estimate(k)` at the default rates) and publishes `Command(k)` (and `Plan(k)`).
//!
//! That is the order of `rcdpr simulate`'s loop, so the recording is identical.
//!
//! # Realtime
//!
//! Sim time `t` is due at wall time `t0 + t / speed`. `t0` is the wall send stamp of the
//! launcher's (single) `Running` status plus [`START_LEAD_NS`], so every process derives
//! the same `t0` from the same sample; `--t0-wall-ns` overrides it. Each process sleeps
//! until its own next tick ([`RealtimeClock`]; the estimator's and controller's ticks are
//! offset by a fraction of a plant period, [`phase_ns`]), takes the newest sample stamped
//! ≤ its tick (older ones are dropped, newer ones kept for later) and never waits for a
//! peer:
//! - the plant applies the newest command it has; until the first one it holds the initial
//!   joints;
//! - the estimator steps on the newest measurement when it is newer than the last one used
//!   (the step spans the ticks since that one), otherwise it skips the tick (`stale_ticks`);
//! - the controller uses the newest estimate it has, re-stamped to its own tick (so commands
//!   and plans carry the controller's tick; the estimate's real stamp gives the sample age);
//!   before the first estimate it skips the tick (`stale_ticks`);
//! - the plant's `stale_ticks` counts LQR ticks at which even the previous LQR tick's
//!   command had not arrived.
//!
//! Loop statistics ([`LoopStats`]): period jitter and lateness (wall), deadline misses
//! (ticks starting more than one period late), the age of each input sample at its first
//! use (tick − sample stamp, **sim** seconds) and the wall time from its send to that use.
//!
//! # Timing hand-off and shut-down
//!
//! A role started with `--timing-file <path>` (the launcher passes
//! `<out>/timing-<role>.json`) writes its loop summary there as JSON before reporting
//! `Done`; the launcher merges the files into `metrics.json` under `timing` and removes
//! them. After `Done` a role keeps its ports open until the launcher reports `Done` (or
//! `Failed`, or [`LINGER`] passes), so no subscriber can lose a sample because its
//! publisher went away.
//!
//! # `timing` in `metrics.json`
//!
//! `run_id`; per stage role (`plant`, `estimator`, `controller`; `{"external": true}` for a
//! role provided by a process that left no timing file):
//! - lockstep: `ticks`, `wall_s`, `blocked_s` (waiting for a peer's sample), `busy_s`
//!   (the rest), `step_s` (of `busy_s`, inside the stage's own step code; the remainder is
//!   transport, bookkeeping and waiting for a CPU);
//! - realtime: `speed`, `period_s` (wall), `ticks`, `jitter_{p50,p99,max}_s` (|actual −
//!   scheduled period|, wall), `lateness_{p50,p99,max}_s` (tick start − due time, wall),
//!   `deadline_misses` (ticks starting more than one period late), `samples_used`,
//!   `sample_age_sim_{p50,p99,max}_s` (tick − stamp of each input sample at its first
//!   use, **sim** s), `send_to_use_{p50,p99,max}_s` (wall time from the sample's send to
//!   that use), `stale_ticks` (see above), `wall_s`;
//!
//! `recorder`: `samples` received, `filled_{truth,measurement,estimate}_ticks` (ticks that
//! had no sample of their own, see [`record_run`]; 0 in lockstep), `seq_gaps`; `launcher`:
//! `startup_s` (start to all roles ready), `run_wall_s` (`Running` to the last sample
//! recorded; also `wall_time_s` of the metrics).
//!
//! # Exit codes
//!
//! 0 done; 1 stage error; 2 bad input; 3 protocol mismatch; 4 peer timeout; 5 transport;
//! 130 terminated by SIGINT/SIGTERM.
//!
//! # Fault injection (tests; hidden)
//!
//! - `RCDPR_FAULT=<role>:<tick>` makes that role fail with an error when it reaches the tick
//!   (`<role>:start` at start-up, `<role>:<tick>:abort` aborts the process: SIGABRT);
//! - `RCDPR_PROTOCOL=<role>:<version>` makes that role announce another protocol version.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use rcdpr_bridge::clock::wall_now_ns;
use rcdpr_bridge::samples::{HELLO_MAGIC, error_code};
use rcdpr_bridge::services;
use rcdpr_bridge::transport::WakeSource;
use rcdpr_bridge::wire::Message;
use rcdpr_bridge::{
    BridgeError, Command, Delivery, Estimate, Handshake, Hello, LoopStats, Measurement, Node, PROTOCOL_VERSION, Plan,
    Publisher, RealtimeClock, Role, RunId, RunState, Status, StatusReporter, Subscriber, Tick, Truth, Waiter,
    WakeReason,
};
use serde_json::{Value, json};

use crate::cli::Failure;
use crate::record::Recorder;
use crate::scenario::{ClockKind, Scenario};
use crate::stages::{ControllerStage, EstimatorStage, Initial, PlantStage, tick_ns, tick_of, total_ticks};

/// Realtime runs start this long after the launcher's `Running` status was sent (ns), so
/// every process has seen it before tick 0 is due.
pub const START_LEAD_NS: u64 = 200_000_000;
/// Status heartbeat period (wall time).
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// How long a role stays after `Done` waiting for the launcher's `Done`.
pub const LINGER: Duration = Duration::from_secs(30);

/// Exit code: the stage failed.
pub const EXIT_STAGE: u8 = 1;
/// Exit code: a peer speaks another protocol version.
pub const EXIT_PROTOCOL: u8 = 3;
/// Exit code: a peer did not deliver in time.
pub const EXIT_PEER_TIMEOUT: u8 = 4;
/// Exit code: an iceoryx2 error.
pub const EXIT_TRANSPORT: u8 = 5;
/// Exit code: stopped by SIGINT/SIGTERM.
pub const EXIT_TERMINATED: u8 = 130;

/// How a role process runs, beyond its scenario.
#[derive(Debug, Clone)]
pub struct RoleOptions {
    /// The run.
    pub run: RunId,
    /// Realtime start, wall ns since the epoch (default: from the launcher's `Running`).
    pub t0_wall_ns: Option<u64>,
    /// Where to write the loop summary (JSON) before reporting `Done`.
    pub timing_file: Option<PathBuf>,
    /// Longest wait for a peer's sample in lockstep, and for the launcher at start-up.
    pub peer_timeout: Duration,
}

impl RoleOptions {
    /// Defaults for `run`: no fixed `t0`, no timing file, 20 s peer timeout.
    pub fn new(run: RunId) -> Self {
        Self { run, t0_wall_ns: None, timing_file: None, peer_timeout: Duration::from_secs(20) }
    }
}

/// The delivery rule of a run's data services for its clock.
pub fn delivery_of(s: &Scenario) -> Delivery {
    match s.file.run.clock {
        ClockKind::Lockstep => Delivery::Lossless,
        ClockKind::Realtime => Delivery::LatestWins,
    }
}

/// Set once SIGINT/SIGTERM was seen anywhere in this process. iceoryx2 reports a
/// termination request only to the first caller that asks (its signal flag is swapped), so
/// every wait and check here goes through [`terminated`] / [`wait`], which latch it.
static TERMINATED: AtomicBool = AtomicBool::new(false);

/// True once SIGINT/SIGTERM was received (latched in a private flag: iceoryx2 reports a request only once).
pub fn terminated(node: &Node) -> bool {
    if TERMINATED.load(Ordering::Relaxed) {
        return true;
    }
    if node.termination_requested() {
        TERMINATED.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// [`Waiter::wait`] that latches a termination request and returns
/// [`WakeReason::Terminated`] at once once one was seen.
pub fn wait(waiter: &Waiter, sources: &[&dyn WakeSource], timeout: Duration) -> Result<WakeReason, BridgeError> {
    if TERMINATED.load(Ordering::Relaxed) {
        return Ok(WakeReason::Terminated);
    }
    let r = waiter.wait(sources, timeout)?;
    if r == WakeReason::Terminated {
        TERMINATED.store(true, Ordering::Relaxed);
    }
    Ok(r)
}

/// Realtime schedule offset of a role's ticks, sim ns: the plant's tick `k` is due at
/// `t_k`, the estimator's at `t_k + dt/2`, the controller's at `t_k + 3dt/4` (`dt` = plant
/// period), so each consumer wakes after its producer has had time to send the sample of
/// the same tick. With a common phase every process would wake at the same instant and
/// find the sample of its tick not yet sent most of the time.
pub fn phase_ns(s: &Scenario, role: Role) -> u64 {
    let dt = tick_ns(s, 1);
    match role {
        Role::Estimator => dt / 2,
        Role::Controller => 3 * dt / 4,
        _ => 0,
    }
}

/// Maps an error to its status error code and the process exit code.
pub fn classify(e: &anyhow::Error) -> (u32, u8) {
    match e.downcast_ref::<BridgeError>() {
        Some(BridgeError::ProtocolMismatch { .. } | BridgeError::BadHello { .. }) => {
            (error_code::PROTOCOL_MISMATCH, EXIT_PROTOCOL)
        }
        Some(BridgeError::Timeout { .. } | BridgeError::PeerSilent { .. } | BridgeError::PeerFailed { .. }) => {
            (error_code::PEER_TIMEOUT, EXIT_PEER_TIMEOUT)
        }
        Some(BridgeError::Terminated) => (error_code::TERMINATED, EXIT_TERMINATED),
        Some(BridgeError::Ipc { .. }) => (error_code::TRANSPORT, EXIT_TRANSPORT),
        _ => (error_code::STAGE, EXIT_STAGE),
    }
}

// ---------------------------------------------------------------------------------------
// Fault injection (hidden, for the tests).

/// A fault `RCDPR_FAULT` asks this role for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    None,
    AtStart,
    AtTick { tick: u64, abort: bool },
}

impl Fault {
    fn of(role: Role) -> Fault {
        let Ok(spec) = std::env::var("RCDPR_FAULT") else { return Fault::None };
        let mut parts = spec.split(':');
        if parts.next() != Some(role.name()) {
            return Fault::None;
        }
        match (parts.next(), parts.next()) {
            (Some("start"), _) => Fault::AtStart,
            (Some(t), how) => match t.parse() {
                Ok(tick) => Fault::AtTick { tick, abort: how == Some("abort") },
                Err(_) => Fault::None,
            },
            _ => Fault::None,
        }
    }
    fn check(&self, k: u64) -> anyhow::Result<()> {
        match *self {
            Fault::AtTick { tick, abort } if tick == k => {
                if abort {
                    eprintln!("injected fault (RCDPR_FAULT): aborting at tick {k}");
                    std::process::abort();
                }
                Err(anyhow!("injected fault (RCDPR_FAULT) at tick {k}"))
            }
            _ => Ok(()),
        }
    }
}

/// The protocol version `RCDPR_PROTOCOL=<role>:<version>` makes this role announce.
fn announced_version(role: Role) -> u32 {
    std::env::var("RCDPR_PROTOCOL")
        .ok()
        .and_then(|v| {
            let (r, ver) = v.split_once(':')?;
            (r == role.name()).then(|| ver.parse().ok()).flatten()
        })
        .unwrap_or(PROTOCOL_VERSION)
}

// ---------------------------------------------------------------------------------------
// The hello handshake, optionally impersonating another protocol version.

#[allow(clippy::large_enum_variant)] // one per process, made once
enum HelloPort {
    Real(Handshake),
    /// Announces `version` ≠ ours and refuses peers of any other version, as a process built
    /// from another protocol version would.
    Other {
        publisher: Publisher<Hello>,
        subscriber: Subscriber<Hello>,
        role: Role,
        version: u32,
        seen: Vec<u32>,
    },
}

impl HelloPort {
    fn new(node: &Node) -> Result<HelloPort, BridgeError> {
        let version = announced_version(node.role());
        if version == PROTOCOL_VERSION {
            return Handshake::new(node).map(HelloPort::Real);
        }
        let subscriber = node.subscriber(services::HELLO, 64)?;
        let mut publisher = node.publisher(services::HELLO)?;
        announce(&mut publisher, node.role(), version)?;
        Ok(HelloPort::Other { publisher, subscriber, role: node.role(), version, seen: vec![] })
    }

    fn poll(&mut self) -> Result<(), BridgeError> {
        match self {
            HelloPort::Real(h) => h.poll(),
            HelloPort::Other { publisher, subscriber, role, version, seen } => {
                subscriber.poll()?;
                let me = std::process::id();
                let mut result = Ok(());
                let mut new_peer = false;
                for h in subscriber.drain() {
                    if h.pid == me {
                        continue;
                    }
                    if !seen.contains(&h.pid) {
                        seen.push(h.pid);
                        new_peer = true;
                    }
                    if h.header.protocol != *version && result.is_ok() {
                        let peer = Role::from_code(h.role).map_or(format!("role code {}", h.role), |r| r.to_string());
                        result = Err(BridgeError::ProtocolMismatch {
                            ours: *version,
                            theirs: h.header.protocol,
                            role: format!("{peer} (pid {})", h.pid),
                        });
                    }
                }
                if new_peer {
                    announce(publisher, *role, *version)?;
                }
                result
            }
        }
    }

    fn source(&self) -> &dyn WakeSource {
        match self {
            HelloPort::Real(h) => h,
            HelloPort::Other { subscriber, .. } => subscriber,
        }
    }
}

fn announce(publisher: &mut Publisher<Hello>, role: Role, version: u32) -> Result<(), BridgeError> {
    let hello = Hello {
        header: rcdpr_bridge::Header {
            seq: publisher.next_seq(),
            t_sim_ns: 0,
            t_wall_send_ns: wall_now_ns(),
            protocol: version,
            source: role.code(),
        },
        magic: HELLO_MAGIC,
        role: role.code(),
        pid: std::process::id(),
    };
    publisher.send_raw(hello)
}

// ---------------------------------------------------------------------------------------
// A role's connection to the run.

/// How the launcher started the stages.
#[derive(Debug, Clone, Copy)]
pub enum Start {
    /// Lockstep: step at once.
    Lockstep,
    /// Realtime: the shared clock.
    Realtime(RealtimeClock),
}

/// One process's node, hello, status and the launcher's status: the part of a role that is
/// not its stage.
pub struct Session {
    node: Node,
    waiter: Waiter,
    hello: HelloPort,
    status: StatusReporter,
    launcher: Subscriber<Status>,
    launcher_state: Option<RunState>,
    running_stamp: Option<u64>,
}

impl Session {
    /// Node, hello and status `Starting`.
    pub fn open(run: &RunId, role: Role, delivery: Delivery) -> anyhow::Result<Session> {
        let node = Node::new(run, role, delivery)?;
        let waiter = node.waiter()?;
        let launcher = node.subscriber(services::status(Role::Launcher), 16)?;
        let hello = HelloPort::new(&node)?;
        let status = StatusReporter::new(&node, HEARTBEAT)?;
        Ok(Session { node, waiter, hello, status, launcher, launcher_state: None, running_stamp: None })
    }

    /// The node.
    pub fn node(&self) -> &Node {
        &self.node
    }
    /// The waiter.
    pub fn waiter(&self) -> &Waiter {
        &self.waiter
    }
    /// Notes a completed tick (heartbeat).
    pub fn tick(&mut self, t_sim_ns: u64) -> anyhow::Result<()> {
        self.status.tick(t_sim_ns)?;
        Ok(())
    }

    fn poll_launcher(&mut self) -> Result<(), BridgeError> {
        self.launcher.poll()?;
        for s in self.launcher.drain() {
            let state = s.run_state();
            if state == Some(RunState::Running) && self.running_stamp.is_none() {
                self.running_stamp = Some(s.header.t_wall_send_ns);
            }
            self.launcher_state = state;
        }
        Ok(())
    }

    /// Reports `Ready`, then waits for the launcher's `Running` (refusing mismatched hellos
    /// on the way); returns how to pace the stage.
    pub fn ready_and_wait_start(&mut self, s: &Scenario, opts: &RoleOptions) -> anyhow::Result<Start> {
        self.hello.poll()?;
        self.status.set(RunState::Ready, 0)?;
        let start = Instant::now();
        let mut last_beat = Instant::now();
        loop {
            self.hello.poll()?;
            self.poll_launcher()?;
            if self.running_stamp.is_some() {
                break;
            }
            if self.launcher_state == Some(RunState::Failed) {
                return Err(anyhow!("the launcher reported failure before the start"));
            }
            let waited = start.elapsed();
            if waited >= opts.peer_timeout {
                return Err(BridgeError::Timeout {
                    what: format!("the launcher of run {} to start the run (status Running)", opts.run),
                    waited,
                }
                .into());
            }
            if last_beat.elapsed() >= HEARTBEAT {
                // Re-sent so that a launcher or monitor that subscribed late gets our state.
                self.status.set(RunState::Ready, 0)?;
                last_beat = Instant::now();
            }
            let sources: [&dyn WakeSource; 2] = [self.hello.source(), &self.launcher];
            if wait(&self.waiter, &sources, HEARTBEAT)? == WakeReason::Terminated {
                return Err(BridgeError::Terminated.into());
            }
        }
        self.status.set(RunState::Running, 0)?;
        match s.file.run.clock {
            ClockKind::Lockstep => Ok(Start::Lockstep),
            ClockKind::Realtime => {
                // The default 50 µs timer slack is a quarter of a 1 kHz period at speed 5.
                let _ = rustix::thread::set_current_timer_slack(core::num::NonZeroU64::new(1));
                let t0 = opts.t0_wall_ns.unwrap_or(self.running_stamp.unwrap_or_else(wall_now_ns) + START_LEAD_NS);
                Ok(Start::Realtime(RealtimeClock::new(t0, s.file.run.speed)?))
            }
        }
    }

    /// Reports `Done`, then stays until the launcher is done (or failed, or [`LINGER`]).
    pub fn done_and_linger(&mut self) -> anyhow::Result<()> {
        self.status.set(RunState::Done, 0)?;
        let start = Instant::now();
        while start.elapsed() < LINGER {
            self.poll_launcher()?;
            if matches!(self.launcher_state, Some(RunState::Done | RunState::Failed)) {
                break;
            }
            let sources: [&dyn WakeSource; 1] = [&self.launcher];
            if wait(&self.waiter, &sources, HEARTBEAT)? == WakeReason::Terminated {
                break;
            }
        }
        Ok(())
    }

    /// Reports `Failed` with the code of `e`.
    pub fn fail(&mut self, e: &anyhow::Error) {
        let (code, _) = classify(e);
        let _ = self.status.set(RunState::Failed, code);
    }

    /// Lockstep check for SIGINT/SIGTERM (cheap; call it every few ticks).
    fn check_terminated(&self) -> anyhow::Result<()> {
        if terminated(&self.node) { Err(BridgeError::Terminated.into()) } else { Ok(()) }
    }
}

/// A subscriber with an unbounded local FIFO in front of it: `poll` moves everything
/// iceoryx2 holds into the FIFO, so a lossless publisher never waits on us while we hold
/// samples for later ticks.
struct Inbox<T: Message> {
    sub: Subscriber<T>,
    q: VecDeque<T>,
}

impl<T: Message> Inbox<T> {
    fn new(node: &Node, topic: services::Topic<T>, capacity: usize) -> Result<Self, BridgeError> {
        Ok(Self { sub: node.subscriber(topic, capacity)?, q: VecDeque::with_capacity(capacity) })
    }
    fn poll(&mut self) -> Result<(), BridgeError> {
        loop {
            self.sub.poll()?;
            if self.sub.is_empty() {
                return Ok(());
            }
            self.q.extend(self.sub.drain());
        }
    }
    /// Waits until a sample is queued and takes the oldest.
    fn pop_wait(&mut self, waiter: &Waiter, timeout: Duration, what: &dyn Fn() -> String) -> anyhow::Result<T> {
        let start = Instant::now();
        loop {
            if let Some(v) = self.q.pop_front() {
                return Ok(v);
            }
            self.poll()?;
            if let Some(v) = self.q.pop_front() {
                return Ok(v);
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(BridgeError::Timeout { what: what(), waited }.into());
            }
            if wait(waiter, &[&self.sub], timeout - waited)? == WakeReason::Terminated {
                return Err(BridgeError::Terminated.into());
            }
        }
    }
    /// Removes every queued sample stamped ≤ `t_ns` and returns the newest of them.
    fn take_newest_upto(&mut self, t_ns: u64) -> Option<T> {
        let mut taken = None;
        while self.q.front().is_some_and(|v| v.header().t_sim_ns <= t_ns) {
            taken = self.q.pop_front();
        }
        taken
    }
}

// ---------------------------------------------------------------------------------------
// Loop statistics.

/// Lockstep figures of one role: wall time, and how much of it was spent blocked on peers.
#[derive(Debug, Default)]
struct LockstepStats {
    ticks: u64,
    wait: Duration,
    /// Time inside the stage's own step code (the rest of `busy` is transport and
    /// bookkeeping, or the process waiting for a CPU).
    step: Duration,
}

fn lockstep_json(stats: &LockstepStats, wall: Duration) -> Value {
    json!({
        "clock": "lockstep",
        "ticks": stats.ticks,
        "wall_s": wall.as_secs_f64(),
        "blocked_s": stats.wait.as_secs_f64(),
        "busy_s": wall.saturating_sub(stats.wait).as_secs_f64(),
        "step_s": stats.step.as_secs_f64(),
    })
}

/// Realtime figures of one role.
struct RealtimeStats {
    loop_stats: LoopStats,
    speed: f64,
    stale: u64,
}

impl RealtimeStats {
    fn new(period_sim_ns: u64, speed: f64) -> Self {
        let period_wall = (period_sim_ns as f64 / speed).round() as u64;
        Self { loop_stats: LoopStats::new(period_wall.max(1)), speed, stale: 0 }
    }
    fn tick(&mut self, t: Tick) {
        self.loop_stats.record(t);
    }
    /// A sample used for the first time at tick `k_ns`: its age (sim ns) and the wall time
    /// since it was sent.
    fn used<T: Message>(&mut self, k_ns: u64, sample: &T) {
        let h = sample.header();
        self.loop_stats.record_age(k_ns.saturating_sub(h.t_sim_ns));
        self.loop_stats.record_latency(wall_now_ns().saturating_sub(h.t_wall_send_ns));
    }
    fn json(&self, wall: Duration) -> Value {
        let t = self.loop_stats.summary();
        json!({
            "clock": "realtime",
            "speed": self.speed,
            "wall_s": wall.as_secs_f64(),
            "period_s": t.period_s,
            "ticks": t.ticks,
            "jitter_p50_s": t.jitter_p50_s,
            "jitter_p99_s": t.jitter_p99_s,
            "jitter_max_s": t.jitter_max_s,
            "lateness_p50_s": t.lateness_p50_s,
            "lateness_p99_s": t.lateness_p99_s,
            "lateness_max_s": t.lateness_max_s,
            "deadline_misses": t.deadline_misses,
            "samples_used": t.age_count,
            "sample_age_sim_p50_s": t.age_p50_s,
            "sample_age_sim_p99_s": t.age_p99_s,
            "sample_age_sim_max_s": t.age_max_s,
            "send_to_use_p50_s": t.latency_p50_s,
            "send_to_use_p99_s": t.latency_p99_s,
            "send_to_use_max_s": t.latency_max_s,
            "stale_ticks": self.stale,
        })
    }
}

// ---------------------------------------------------------------------------------------
// The three stage roles.

/// Runs `role` (plant, estimator or controller) for the run: the whole process life from
/// hello to exit. Errors carry the exit code.
pub fn run_stage_role(role: Role, s: &Scenario, opts: &RoleOptions) -> Result<(), Failure> {
    // `top`, `ps -L` and `perf` show the role instead of "rcdpr" (best effort).
    if let Ok(name) = std::ffi::CString::new(format!("rcdpr-{role}")) {
        let _ = rustix::thread::set_name(&name);
    }
    let mut session = Session::open(&opts.run, role, delivery_of(s)).map_err(fail_code)?;
    let result = stage_role_body(role, s, opts, &mut session);
    match result {
        Ok(timing) => {
            if let Some(path) = &opts.timing_file {
                write_timing(path, &timing).map_err(fail_code)?;
            }
            session.done_and_linger().map_err(fail_code)?;
            Ok(())
        }
        Err(e) => {
            session.fail(&e);
            let (_, code) = classify(&e);
            Err(Failure { code, error: e.context(format!("{role}")) })
        }
    }
}

fn fail_code(e: anyhow::Error) -> Failure {
    let (_, code) = classify(&e);
    Failure { code, error: e }
}

fn write_timing(path: &Path, v: &Value) -> anyhow::Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(v)? + "\n").with_context(|| format!("write {}", path.display()))
}

fn stage_role_body(role: Role, s: &Scenario, opts: &RoleOptions, session: &mut Session) -> anyhow::Result<Value> {
    let fault = Fault::of(role);
    if fault == Fault::AtStart {
        return Err(anyhow!("injected fault (RCDPR_FAULT) at start-up"));
    }
    let init = Initial::of(s)?;
    match role {
        Role::Plant => plant_role(s, opts, session, &init, fault),
        Role::Estimator => estimator_role(s, opts, session, &init, fault),
        Role::Controller => controller_role(s, opts, session, &init, fault),
        other => Err(anyhow!("{other} is not a stage role")),
    }
}

fn plant_role(
    s: &Scenario,
    opts: &RoleOptions,
    session: &mut Session,
    init: &Initial,
    fault: Fault,
) -> anyhow::Result<Value> {
    let node = session.node();
    let mut meas_pub = node.publisher(services::MEASUREMENT)?;
    let mut truth_pub = node.publisher(services::TRUTH)?;
    let mut cmds = Inbox::new(node, services::COMMAND, 64)?;
    let mut plant = PlantStage::new(s, init);
    let n = total_ticks(s);
    let lqr_every = s.file.rates.ticks_per(s.file.rates.lqr_hz);
    let start = session.ready_and_wait_start(s, opts)?;
    let wall = Instant::now();
    match start {
        Start::Lockstep => {
            let mut st = LockstepStats::default();
            for k in 0..=n {
                fault.check(k)?;
                let t = Instant::now();
                let (m, tr) = plant.observe();
                st.step += t.elapsed();
                meas_pub.send(m.header.t_sim_ns, m)?;
                truth_pub.send(tr.header.t_sim_ns, tr)?;
                session.tick(m.header.t_sim_ns)?;
                st.ticks += 1;
                if k == n {
                    break;
                }
                if k.is_multiple_of(lqr_every) {
                    let t = Instant::now();
                    let what = || {
                        format!(
                            "the controller's command for tick {k} (t = {:.3} s)",
                            k as f64 * 1e-9 * tick_ns(s, 1) as f64
                        )
                    };
                    let cmd = cmds.pop_wait(session.waiter(), opts.peer_timeout, &what)?;
                    st.wait += t.elapsed();
                    if cmd.header.t_sim_ns > tick_ns(s, k) {
                        return Err(anyhow!(
                            "lockstep violated: at tick {k} the next command is stamped tick {}",
                            tick_of(s, cmd.header.t_sim_ns)
                        ));
                    }
                    plant.apply(&cmd)?;
                } else if k.is_multiple_of(64) {
                    session.check_terminated()?;
                }
                let t = Instant::now();
                plant.advance();
                st.step += t.elapsed();
            }
            Ok(lockstep_json(&st, wall.elapsed()))
        }
        Start::Realtime(clock) => {
            let mut st = RealtimeStats::new(tick_ns(s, 1), clock.speed());
            let mut held: Option<u64> = None;
            for k in 0..=n {
                fault.check(k)?;
                let k_ns = tick_ns(s, k);
                st.tick(clock.sleep_until(k_ns));
                session.check_terminated()?;
                let (m, tr) = plant.observe();
                meas_pub.send(k_ns, m)?;
                truth_pub.send(k_ns, tr)?;
                session.tick(k_ns)?;
                if k == n {
                    break;
                }
                cmds.poll()?;
                if let Some(cmd) = cmds.take_newest_upto(k_ns) {
                    st.used(k_ns, &cmd);
                    held = Some(cmd.header.t_sim_ns);
                    plant.apply(&cmd)?;
                }
                // A command stamped at an LQR tick arrives just after it: stale means the
                // command of the previous LQR tick has not arrived either.
                if k >= lqr_every && k.is_multiple_of(lqr_every) && held.is_none_or(|t| t < tick_ns(s, k - lqr_every)) {
                    st.stale += 1;
                }
                plant.advance();
            }
            Ok(st.json(wall.elapsed()))
        }
    }
}

fn estimator_role(
    s: &Scenario,
    opts: &RoleOptions,
    session: &mut Session,
    init: &Initial,
    fault: Fault,
) -> anyhow::Result<Value> {
    let node = session.node();
    let mut est_pub = node.publisher(services::ESTIMATE)?;
    let mut meas = Inbox::new(node, services::MEASUREMENT, 512)?;
    let mut est = EstimatorStage::new(s, init)?;
    let every = est.every();
    let n = total_ticks(s);
    // The estimates a lockstep controller blocks on (contract, "Notifications"): that of the
    // latest estimator tick ≤ each controller tick, and the last one. The others are sent
    // without waking anyone.
    let lqr_every = s.file.rates.ticks_per(s.file.rates.lqr_hz);
    let waited_for = |k: u64| k + every > n || k.div_ceil(lqr_every) * lqr_every < k + every;
    let start = session.ready_and_wait_start(s, opts)?;
    let wall = Instant::now();
    match start {
        Start::Lockstep => {
            let mut st = LockstepStats::default();
            for k in (0..=n).step_by(every as usize) {
                fault.check(k)?;
                let want = tick_ns(s, k);
                let t = Instant::now();
                let m = loop {
                    let what = || format!("the plant's measurement of tick {k}");
                    let m = meas.pop_wait(session.waiter(), opts.peer_timeout, &what)?;
                    match m.header.t_sim_ns.cmp(&want) {
                        core::cmp::Ordering::Less => continue, // between estimator ticks
                        core::cmp::Ordering::Equal => break m,
                        core::cmp::Ordering::Greater => {
                            return Err(anyhow!(
                                "lockstep violated: waiting for the measurement of tick {k}, got tick {}",
                                tick_of(s, m.header.t_sim_ns)
                            ));
                        }
                    }
                };
                st.wait += t.elapsed();
                let t = Instant::now();
                let e = est.step(&m)?;
                st.step += t.elapsed();
                if waited_for(k) {
                    est_pub.send(e.header.t_sim_ns, e)?;
                } else {
                    est_pub.send_quiet(e.header.t_sim_ns, e)?;
                }
                session.tick(e.header.t_sim_ns)?;
                st.ticks += 1;
                if k.is_multiple_of(64) {
                    session.check_terminated()?;
                }
            }
            Ok(lockstep_json(&st, wall.elapsed()))
        }
        Start::Realtime(clock) => {
            let mut st = RealtimeStats::new(tick_ns(s, every), clock.speed());
            let mut last: Option<u64> = None;
            for k in (0..=n).step_by(every as usize) {
                fault.check(k)?;
                let k_ns = tick_ns(s, k);
                st.tick(clock.sleep_until(k_ns + phase_ns(s, Role::Estimator)));
                session.check_terminated()?;
                meas.poll()?;
                match meas.take_newest_upto(k_ns) {
                    Some(m) if last.is_none_or(|l| m.header.t_sim_ns > l) => {
                        st.used(k_ns, &m);
                        let e = est.step(&m)?;
                        last = Some(m.header.t_sim_ns);
                        est_pub.send(e.header.t_sim_ns, e)?;
                        session.tick(e.header.t_sim_ns)?;
                    }
                    _ => st.stale += 1,
                }
            }
            Ok(st.json(wall.elapsed()))
        }
    }
}

fn controller_role(
    s: &Scenario,
    opts: &RoleOptions,
    session: &mut Session,
    init: &Initial,
    fault: Fault,
) -> anyhow::Result<Value> {
    let node = session.node();
    let mut cmd_pub = node.publisher(services::COMMAND)?;
    let mut plan_pub = node.publisher(services::PLAN)?;
    let mut ests = Inbox::new(node, services::ESTIMATE, 512)?;
    let mut ctrl = ControllerStage::new(s, init)?;
    let every = ctrl.every();
    let est_every = s.file.rates.ticks_per(s.file.rates.estimator_hz);
    let n = total_ticks(s);
    let start = session.ready_and_wait_start(s, opts)?;
    let wall = Instant::now();
    let mut publish = |session: &mut Session, cmd: Command, plan: Option<Plan>| -> anyhow::Result<()> {
        if let Some(p) = plan {
            plan_pub.send(p.header.t_sim_ns, p)?;
        }
        cmd_pub.send(cmd.header.t_sim_ns, cmd)?;
        session.tick(cmd.header.t_sim_ns)
    };
    match start {
        Start::Lockstep => {
            let mut st = LockstepStats::default();
            let mut last: Option<Estimate> = None;
            for k in (0..n).step_by(every as usize) {
                fault.check(k)?;
                // The latest estimate stamped ≤ k is that of the latest estimator tick ≤ k.
                let want = tick_ns(s, k - k % est_every);
                let t = Instant::now();
                while last.is_none_or(|e| e.header.t_sim_ns < want) {
                    let what = || format!("the estimator's estimate of tick {}", tick_of(s, want));
                    last = Some(ests.pop_wait(session.waiter(), opts.peer_timeout, &what)?);
                }
                st.wait += t.elapsed();
                let e = last.expect("set above");
                if e.header.t_sim_ns > want {
                    return Err(anyhow!(
                        "lockstep violated: waiting for the estimate of tick {}, got tick {}",
                        tick_of(s, want),
                        tick_of(s, e.header.t_sim_ns)
                    ));
                }
                let t = Instant::now();
                let (cmd, plan) = ctrl.step(&e)?;
                st.step += t.elapsed();
                publish(session, cmd, plan)?;
                st.ticks += 1;
                session.check_terminated()?;
            }
            Ok(lockstep_json(&st, wall.elapsed()))
        }
        Start::Realtime(clock) => {
            let mut st = RealtimeStats::new(tick_ns(s, every), clock.speed());
            let mut last: Option<Estimate> = None;
            for k in (0..n).step_by(every as usize) {
                fault.check(k)?;
                let k_ns = tick_ns(s, k);
                st.tick(clock.sleep_until(k_ns + phase_ns(s, Role::Controller)));
                session.check_terminated()?;
                ests.poll()?;
                if let Some(e) = ests.take_newest_upto(k_ns) {
                    last = Some(e);
                }
                let Some(e) = last else {
                    st.stale += 1;
                    continue;
                };
                st.used(k_ns, &e);
                let mut at_tick = e;
                at_tick.header.t_sim_ns = k_ns;
                let (cmd, plan) = ctrl.step(&at_tick)?;
                publish(session, cmd, plan)?;
            }
            Ok(st.json(wall.elapsed()))
        }
    }
}

// ---------------------------------------------------------------------------------------
// The recorder.

/// What the recorder loop hands back: the recorder, ready to `finish`, and its figures.
pub struct Recording {
    /// Every sample fed; call [`Recorder::finish`] with the merged timing.
    pub recorder: Recorder,
    /// The recorder's own figures (samples, ticks filled in), for `timing.recorder`.
    pub timing: Value,
}

/// Joins and fills the streams by tick (rules: [`record_run`]).
struct Joiner {
    scenario: Scenario,
    rec: Recorder,
    last_truth: Option<Truth>,
    last_meas: Option<Measurement>,
    last_est: Estimate,
    est_upto: Option<u64>,
    cmd_upto: Option<u64>,
    plan_upto: Option<u64>,
    samples: u64,
    filled_truth: u64,
    filled_meas: u64,
    filled_est: u64,
}

impl Joiner {
    fn new(s: &Scenario, rec: Recorder) -> anyhow::Result<Self> {
        let init = Initial::of(s)?;
        let prior = EstimatorStage::new(s, &init)?.step(&Measurement::default())?;
        Ok(Self {
            scenario: s.clone(),
            rec,
            last_truth: None,
            last_meas: None,
            last_est: prior,
            est_upto: None,
            cmd_upto: None,
            plan_upto: None,
            samples: 0,
            filled_truth: 0,
            filled_meas: 0,
            filled_est: 0,
        })
    }
    fn next_tick(last: Option<u64>) -> u64 {
        last.map_or(0, |t| t + 1)
    }
    fn truth(&mut self, tr: Truth) -> anyhow::Result<()> {
        self.samples += 1;
        let gap = self.gap(self.last_truth.as_ref(), &tr);
        if let Some((prev, ticks)) = self.last_truth.zip(gap) {
            for f in Self::repeats(&self.scenario, prev, ticks) {
                self.rec.truth(&f)?;
                self.filled_truth += 1;
            }
        }
        self.rec.truth(&tr)?;
        self.last_truth = Some(tr);
        Ok(())
    }
    fn measurement(&mut self, m: Measurement) -> anyhow::Result<()> {
        self.samples += 1;
        let gap = self.gap(self.last_meas.as_ref(), &m);
        if let Some((prev, ticks)) = self.last_meas.zip(gap) {
            for f in Self::repeats(&self.scenario, prev, ticks) {
                self.rec.measurement(&f)?;
                self.filled_meas += 1;
            }
        }
        self.rec.measurement(&m)?;
        self.last_meas = Some(m);
        Ok(())
    }
    /// The ticks strictly between the previous sample of a stream and `next` (none before
    /// the first sample).
    fn gap<T: Message>(&self, prev: Option<&T>, next: &T) -> Option<core::ops::Range<u64>> {
        let prev = prev?;
        let from = tick_of(&self.scenario, prev.header().t_sim_ns) + 1;
        Some(from..tick_of(&self.scenario, next.header().t_sim_ns))
    }
    /// `prev` restamped at each of `ticks`: the fill of a lost realtime sample.
    fn repeats<T: Message>(s: &Scenario, prev: T, ticks: core::ops::Range<u64>) -> impl Iterator<Item = T> + '_ {
        ticks.map(move |j| {
            let mut f = prev;
            f.header_mut().t_sim_ns = tick_ns(s, j);
            f
        })
    }
    /// Fills ticks up to `upto` (exclusive) with the last estimate.
    fn fill_estimates(&mut self, upto: u64) -> anyhow::Result<()> {
        let from = Self::next_tick(self.est_upto);
        let every = self.scenario.file.rates.ticks_per(self.scenario.file.rates.estimator_hz);
        for j in from..upto {
            let mut f = self.last_est;
            f.header.t_sim_ns = tick_ns(&self.scenario, j);
            self.rec.estimate(&f)?;
            // Between estimator ticks a fill is the schedule (as in `simulate`); count
            // only the estimator ticks that had no estimate of their own.
            if j.is_multiple_of(every) {
                self.filled_est += 1;
            }
        }
        if upto > from {
            self.est_upto = Some(upto - 1);
        }
        Ok(())
    }
    fn estimate(&mut self, e: Estimate) -> anyhow::Result<()> {
        self.samples += 1;
        let k = tick_of(&self.scenario, e.header.t_sim_ns);
        if self.est_upto.is_some_and(|u| k <= u) {
            return Ok(()); // already filled past it (cannot happen with one estimator)
        }
        self.fill_estimates(k)?;
        self.rec.estimate(&e)?;
        self.last_est = e;
        self.est_upto = Some(k);
        Ok(())
    }
    fn command(&mut self, c: Command) -> anyhow::Result<()> {
        self.samples += 1;
        self.cmd_upto = Some(tick_of(&self.scenario, c.header.t_sim_ns));
        self.rec.command(&c)
    }
    fn plan(&mut self, p: Plan) -> anyhow::Result<()> {
        self.samples += 1;
        self.plan_upto = Some(tick_of(&self.scenario, p.header.t_sim_ns));
        self.rec.plan(&p)
    }
    fn flush(&mut self) -> anyhow::Result<()> {
        if let (Some(c), Some(p)) = (self.cmd_upto, self.plan_upto) {
            self.rec.flush(c.min(p))?;
        }
        Ok(())
    }
    /// Completes every stream up to the last plant tick and hands the recorder back.
    fn end(mut self, n: u64) -> anyhow::Result<Recording> {
        let last = self.last_truth.map(|t| tick_of(&self.scenario, t.header.t_sim_ns));
        if last != Some(n) || self.last_meas.map(|m| tick_of(&self.scenario, m.header.t_sim_ns)) != Some(n) {
            return Err(anyhow!(
                "the recording is incomplete: plant samples up to tick {last:?} of {n} (the plant stopped early?)"
            ));
        }
        self.fill_estimates(n + 1)?;
        let timing = json!({
            "samples": self.samples,
            "filled_truth_ticks": self.filled_truth,
            "filled_measurement_ticks": self.filled_meas,
            "filled_estimate_ticks": self.filled_est,
        });
        Ok(Recording { recorder: self.rec, timing })
    }
}

/// How often the lockstep recorder drains the streams (wall time; the waiter's timeouts
/// have millisecond resolution).
pub const LOCKSTEP_DRAIN: Duration = Duration::from_millis(1);

/// Records run `run` into `out`: subscribes to every data service, reports `Ready`, feeds
/// every sample to a [`Recorder`] until the plant, estimator and controller report `Done`,
/// and returns it unfinished. Stops with an error when `stop` is set, on SIGINT/SIGTERM, or
/// when a stage role reports `Failed`.
///
/// The streams are joined by tick before they reach the [`Recorder`]:
/// - a tick with no estimate of its own (between estimator ticks, or skipped in realtime)
///   gets the latest estimate before it, re-stamped — what `simulate` does between
///   estimator ticks; ticks before the first estimate get the estimator's prior;
/// - a truth or measurement tick that never arrived (realtime overflow) gets the previous
///   one re-stamped; both kinds of fill are counted in the `timing.recorder` figures;
/// - rows are flushed only up to the newest command and plan stamp received, so every
///   command and plan stamped ≤ a row is known when it is written.
///
/// In lockstep it drains every stream every [`LOCKSTEP_DRAIN`] of wall time (and when a
/// stage role's status changes): 100 plant ticks and 5 commands at 100x real time, well
/// inside the 256- and 16-sample buffers (and a full buffer only holds its publisher back:
/// the delivery is lossless). A stage never wakes it. In realtime it wakes on every data
/// service and, after a wake-up, lets 0.3 ms of samples accumulate before draining (one
/// wake-up per batch, not per sample; the buffers hold 256 samples, more than 2 ms of a
/// 1 kHz stream at 100x real time).
pub fn record_run(s: &Scenario, run: &RunId, out: &Path, stop: &AtomicBool) -> anyhow::Result<Recording> {
    let node = Node::new(run, Role::Recorder, delivery_of(s))?;
    let waiter = node.waiter()?;
    let mut hello = Handshake::new(&node)?;
    let mut status = StatusReporter::new(&node, HEARTBEAT)?;
    let result = (|| -> anyhow::Result<Recording> {
        let mut truth = node.subscriber(services::TRUTH, 1024)?;
        let mut meas = node.subscriber(services::MEASUREMENT, 1024)?;
        let mut est = node.subscriber(services::ESTIMATE, 1024)?;
        let mut cmd = node.subscriber(services::COMMAND, 64)?;
        let mut plan = node.subscriber(services::PLAN, 64)?;
        let stages = [Role::Plant, Role::Estimator, Role::Controller];
        let mut monitor = rcdpr_bridge::PeerMonitor::new(&node, &stages)?;
        let rec = Recorder::create(s, out, run)?;
        let mut joiner = Joiner::new(s, rec)?;
        hello.poll().ok();
        status.set(RunState::Ready, 0)?;
        let n = total_ticks(s);
        let lockstep = s.file.run.clock == ClockKind::Lockstep;
        let mut last_beat = Instant::now();
        loop {
            // Drain every stream; the order within a pass does not matter (the recorder
            // joins by stamp), but commands and plans go first so rows can flush.
            let mut got = 0usize;
            cmd.poll()?;
            for c in cmd.drain() {
                joiner.command(c)?;
                got += 1;
            }
            plan.poll()?;
            for p in plan.drain() {
                joiner.plan(p)?;
                got += 1;
            }
            truth.poll()?;
            for t in truth.drain() {
                joiner.truth(t)?;
                got += 1;
            }
            meas.poll()?;
            for m in meas.drain() {
                joiner.measurement(m)?;
                got += 1;
            }
            est.poll()?;
            for e in est.drain() {
                joiner.estimate(e)?;
                got += 1;
            }
            joiner.flush()?;
            if got > 0 {
                continue; // keep draining while samples come in
            }
            monitor.poll()?;
            monitor.check(Duration::MAX)?;
            if monitor.all_in(RunState::Done) {
                // Everything was sent before `Done`: one more pass picks up the rest.
                let mut again = 0;
                for _ in 0..2 {
                    cmd.poll()?;
                    plan.poll()?;
                    truth.poll()?;
                    meas.poll()?;
                    est.poll()?;
                    again += cmd.len() + plan.len() + truth.len() + meas.len() + est.len();
                    for c in cmd.drain() {
                        joiner.command(c)?;
                    }
                    for p in plan.drain() {
                        joiner.plan(p)?;
                    }
                    for t in truth.drain() {
                        joiner.truth(t)?;
                    }
                    for m in meas.drain() {
                        joiner.measurement(m)?;
                    }
                    for e in est.drain() {
                        joiner.estimate(e)?;
                    }
                }
                if again == 0 {
                    let mut recording = joiner.end(n)?;
                    let st = [truth.stats(), meas.stats(), est.stats(), cmd.stats(), plan.stats()];
                    recording.timing["seq_gaps"] = json!(st.iter().map(|s| s.seq_gaps).sum::<u64>());
                    status.set(RunState::Done, 0)?;
                    return Ok(recording);
                }
                continue;
            }
            if stop.load(Ordering::Relaxed) {
                return Err(anyhow!("recorder stopped by the launcher"));
            }
            if last_beat.elapsed() >= HEARTBEAT {
                status.tick(0)?;
                last_beat = Instant::now();
            }
            // Lockstep: drain every LOCKSTEP_DRAIN of wall time, woken early only by the
            // stage roles' status. No data stream wakes us, so no stage pays a system call
            // (and, on another CPU, an inter-processor interrupt) per sample for us: our
            // listeners stay notified and absorb every further notification. Realtime: wake
            // on every stream, then let a batch accumulate (see the docs above).
            let (sources, timeout): (Vec<&dyn WakeSource>, Duration) = if lockstep {
                (monitor.sources(), LOCKSTEP_DRAIN)
            } else {
                let mut v: Vec<&dyn WakeSource> = vec![&truth, &meas, &est, &cmd, &plan];
                v.extend(monitor.sources());
                (v, HEARTBEAT)
            };
            match wait(&waiter, &sources, timeout)? {
                WakeReason::Terminated => return Err(BridgeError::Terminated.into()),
                WakeReason::Notified(_) if !lockstep => std::thread::sleep(Duration::from_micros(300)),
                _ => {}
            }
        }
    })();
    if let Err(e) = &result {
        let (code, _) = classify(e);
        let _ = status.set(RunState::Failed, code);
    }
    result
}

/// `rcdpr recorder`: the recorder as a process of its own, e.g. a second recording of a
/// launched run. Start it before the launcher reaches `Running` (lossless delivery covers
/// connected subscribers only; the launcher waits for one recorder, its own thread). Merges
/// `<out>/timing-<role>.json` files present at the end (none unless the roles wrote there).
pub fn run_recorder_role(s: &Scenario, opts: &RoleOptions, out: &Path) -> Result<(), Failure> {
    let stop = Arc::new(AtomicBool::new(false));
    let wall = Instant::now();
    let recording = record_run(s, &opts.run, out, &stop).map_err(fail_code)?;
    let timing = merge_timing(out, &[Role::Plant, Role::Estimator, Role::Controller], recording.timing, &opts.run);
    let (metrics, report) = recording.recorder.finish(wall.elapsed().as_secs_f64(), Some(timing))?;
    crate::cli::print_summary(&metrics);
    println!("report: {}", report.display());
    Ok(())
}

/// The timing file of `role` in `out`.
pub fn timing_file(out: &Path, role: Role) -> PathBuf {
    out.join(format!("timing-{}.json", role.name()))
}

/// Reads and removes the roles' timing files from `out`; returns the `timing` object of
/// `metrics.json`: one entry per role (`null` when a role left none, e.g. an external
/// process), plus the recorder's figures and the run id.
pub fn merge_timing(out: &Path, roles: &[Role], recorder: Value, run: &RunId) -> Value {
    let mut t = serde_json::Map::new();
    t.insert("run_id".into(), json!(run.as_str()));
    for &r in roles {
        let path = timing_file(out, r);
        let v = std::fs::read_to_string(&path)
            .ok()
            .and_then(|text| serde_json::from_str::<Value>(&text).ok())
            .unwrap_or(Value::Null);
        let _ = std::fs::remove_file(&path);
        t.insert(r.name().into(), v);
    }
    t.insert("recorder".into(), recorder);
    Value::Object(t)
}
