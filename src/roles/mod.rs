//! The process roles of `rcdpr launch`: `rcdpr plant`, `rcdpr estimator`, `rcdpr controller`
//! and the recorder. Each drives its stage of [`rcdpr_core`] — the same runner, schedule
//! and stages as `rcdpr simulate` — over the iceoryx2 ports of [`rcdpr_bridge::ports`] (contract:
//! `bridge/README.md`).
//!
//! - [`session`]: hello, status and the launcher's start/done;
//! - [`recorder`]: the recorder role (a thread of the launcher, or `rcdpr recorder`);
//! - [`realtime`]: the `[realtime]` options (`SCHED_FIFO`, locked memory, busy-wait)
//!   applied to a stage role's loop thread, and what it got.
//!
//! Lockstep and realtime differ only in the runner's pacing ([`rcdpr_core::driver`]);
//! in realtime `t0` (on `CLOCK_MONOTONIC`, which every process of the machine shares) is
//! the `t0_mono_ns` of the launcher's (single) `Running` status — [`Timeouts::start_lead`]
//! after it was sent — so every process paces from the same sample (`--t0-mono-ns`
//! overrides it).
//!
//! # Timing hand-off
//!
//! A role started with `--timing-file <path>` (the launcher passes
//! `<out>/timing-<role>.json`) writes its loop figures there as JSON
//! ([`rcdpr_core::Runner::timing`]) before reporting `Done`; the launcher merges the
//! files into `metrics.json` under `timing` ([`merge_timing`]) and removes them.
//!
//! # Hooks
//!
//! [`RoleHooks`] lets a program that embeds a role act before each of its ticks — the
//! misbehaving roles of the fault tests (`tests/faults.rs`) are built on it. The shipped
//! binary passes [`NoHooks`].
//!
//! # Errors
//!
//! A role that stops early holds why as a [`RoleError`], typed where the type decides
//! something: the run-time core's [`RuntimeError`] as it is (a consumer of bad samples names
//! their publisher in its status, [`RoleError::status_error`]; a transport failure its exit
//! code), a [`BridgeError`] of its node or session (its exit code), or any other error of
//! this package's edge (a hook's, the outputs', a refused realtime option) as `anyhow`
//! holds it, which fails the role (exit 1).

pub mod realtime;
pub mod recorder;
pub mod session;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, anyhow};
use rcdpr_bridge::{BridgeError, Delivery, Node, Role, RunId, Waiter};
use serde_json::{Value, json};

use self::session::Session;
use crate::exit::{ExitCode, ExitError};
use crate::scenario::{ClockKind, Scenario};
use crate::timeouts::Timeouts;
use rcdpr_bridge::ports::{IpcInbox, IpcOutbox};
use rcdpr_core::check::BadSamples;
use rcdpr_core::driver::phase_ns;
use rcdpr_core::impair::Port;
use rcdpr_core::{Assembly, Outbox, Pacing, ReleaseClock, Runner, RuntimeError, Sample, Stage};

/// How a role process runs, beyond its scenario.
#[derive(Debug, Clone)]
pub struct RoleOptions {
    /// The run.
    pub run: RunId,
    /// Realtime start, `CLOCK_MONOTONIC` ns (default: from the launcher's `Running`).
    pub t0_mono_ns: Option<u64>,
    /// Where to write the loop summary (JSON) before reporting `Done`.
    pub timing_file: Option<PathBuf>,
    /// Timeouts (the peer timeout bounds lockstep waits and the wait for the start).
    pub timeouts: Timeouts,
    /// The directory of the scenario file the role read (a launched run's output
    /// directory): where a plant FMU is unpacked.
    pub scenario_dir: Option<PathBuf>,
}

impl RoleOptions {
    /// Defaults for `run`: no fixed `t0`, no timing file, default timeouts, FMUs unpacked in
    /// the system's temporary directory.
    pub fn new(run: RunId) -> Self {
        Self { run, t0_mono_ns: None, timing_file: None, timeouts: Timeouts::default(), scenario_dir: None }
    }
}

/// What a program embedding a role may do around its ticks (tests build misbehaving roles
/// on it). Every method defaults to doing nothing.
pub trait RoleHooks {
    /// Before anything else, once the role's node exists; an error fails the role (exit 1,
    /// whatever it holds: [`RoleError::Other`]).
    fn at_start(&mut self, _role: Role) -> anyhow::Result<()> {
        Ok(())
    }
    /// Before tick `k`; an error fails the role (exit 1, as [`RoleHooks::at_start`]'s).
    fn before_tick(&mut self, _role: Role, _k: u64) -> anyhow::Result<()> {
        Ok(())
    }
    /// Before each sample the role sends (the fault tests corrupt samples here). Returns
    /// `true` to send the sample as it is, header included (else the publisher stamps the
    /// header's `seq`, `protocol` and `source` itself).
    fn on_send(&mut self, _role: Role, _sample: &mut Sample) -> bool {
        false
    }
}

/// The role's outbox with its hooks' [`RoleHooks::on_send`] in front.
struct HookedOutbox<'h> {
    inner: IpcOutbox,
    hooks: &'h mut dyn RoleHooks,
    role: Role,
}

impl Outbox for HookedOutbox<'_> {
    fn send(&mut self, mut sample: Sample, notify: bool) -> Result<(), RuntimeError> {
        if self.hooks.on_send(self.role, &mut sample) {
            self.inner.send_as_is(sample)
        } else {
            self.inner.send(sample, notify)
        }
    }
}

/// Why a role (a stage role or the recorder) stopped early (module docs).
#[derive(Debug)]
pub enum RoleError {
    /// The run-time core's error: a stage's, a port's, the join's.
    Core(RuntimeError),
    /// The bridge's: the role's node, hello, status, waits, the launcher's start.
    Bridge(BridgeError),
    /// Any other (a hook, the outputs, a realtime option refused): exit 1.
    Other(anyhow::Error),
}

impl RoleError {
    /// The exit code it ends the role with: by its type ([`ExitCode::of_runtime`],
    /// [`ExitCode::of_bridge`]), [`ExitCode::Failed`] for any other.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            RoleError::Core(e) => ExitCode::of_runtime(e),
            RoleError::Bridge(e) => ExitCode::of_bridge(e),
            RoleError::Other(_) => ExitCode::Failed,
        }
    }
    /// The bad samples a consumer refused, if that is why it stopped.
    pub fn bad_samples(&self) -> Option<&BadSamples> {
        match self {
            RoleError::Core(e) => e.bad_samples(),
            RoleError::Bridge(_) | RoleError::Other(_) => None,
        }
    }
    /// The status error code the role reports with `Failed`: a consumer that kept
    /// receiving bad samples names their publisher, any other failure its exit code's.
    pub fn status_error(&self) -> u32 {
        match self.bad_samples() {
            Some(b) => rcdpr_bridge::samples::error_code::BAD_SAMPLES_FROM + b.publisher.code(),
            None => self.exit_code().status_error(),
        }
    }
    /// As `anyhow` holds it (its message and chain unchanged).
    pub fn into_anyhow(self) -> anyhow::Error {
        match self {
            RoleError::Core(e) => e.into(),
            RoleError::Bridge(e) => e.into(),
            RoleError::Other(e) => e,
        }
    }
}

impl From<RuntimeError> for RoleError {
    fn from(e: RuntimeError) -> Self {
        RoleError::Core(e)
    }
}

impl From<BridgeError> for RoleError {
    fn from(e: BridgeError) -> Self {
        RoleError::Bridge(e)
    }
}

impl From<RoleError> for ExitError {
    fn from(e: RoleError) -> Self {
        ExitError::new(e.exit_code(), e.into_anyhow())
    }
}

/// The hooks of the shipped binary: none.
pub struct NoHooks;
impl RoleHooks for NoHooks {}

/// The delivery rule of a run's data services for its clock.
pub fn delivery_of(s: &Scenario) -> Delivery {
    match s.file.run.clock {
        ClockKind::Lockstep => Delivery::Lossless,
        ClockKind::Realtime => Delivery::LatestWins,
    }
}

/// Runs `role` (plant, estimator or controller) for the run: the whole process life from
/// hello to exit, with `hooks` around its ticks.
pub fn run_stage_role(
    role: Role,
    s: &Scenario,
    opts: &RoleOptions,
    hooks: &mut dyn RoleHooks,
) -> Result<(), ExitError> {
    // `top`, `ps -L` and `perf` show the role instead of "rcdpr" (best effort: only the
    // name shown changes).
    if let Ok(name) = std::ffi::CString::new(format!("rcdpr-{role}")) {
        let _ = rustix::thread::set_name(&name);
    }
    let node = Node::new(&opts.run, role, delivery_of(s))?;
    let waiter = node.waiter()?;
    let realtime = s.file.run.clock == ClockKind::Realtime;
    let mut session = Session::open(&node, opts.timeouts, realtime)?;
    let result = (|| -> Result<Value, RoleError> {
        hooks.at_start(role).map_err(RoleError::Other)?;
        let parts = Assembly::of(&s.run_config())?;
        let sess = &mut session;
        match role {
            Role::Plant => {
                // An FMU is unpacked next to the resolved scenario (the run's output
                // directory), where the launcher removes what a killed plant leaves.
                let (stage, summary) = parts.plant(opts.scenario_dir.as_deref())?;
                if let Some(f) = summary {
                    eprintln!("plant: hosting FMU {}", f.to_json());
                }
                drive(stage, s, &parts, &node, &waiter, sess, opts, hooks)
            }
            Role::Estimator => drive(parts.estimator()?, s, &parts, &node, &waiter, sess, opts, hooks),
            Role::Controller => drive(parts.controller()?, s, &parts, &node, &waiter, sess, opts, hooks),
            other => Err(RoleError::Other(anyhow!("{other} is not a stage role"))),
        }
    })();
    match result {
        Ok(timing) => {
            if let Some(path) = &opts.timing_file {
                write_timing(path, &timing).map_err(ExitError::failed)?;
            }
            session.done_and_linger(&waiter)?;
            Ok(())
        }
        Err(e) => {
            // A consumer that kept receiving bad samples names their publisher in its status.
            session.fail(e.status_error(), &waiter);
            Err(ExitError::new(e.exit_code(), e.into_anyhow().context(format!("{role}"))))
        }
    }
}

/// A stage role's loop: its ports, the start, every tick of the schedule.
#[allow(clippy::too_many_arguments)]
fn drive<S: Stage>(
    stage: S,
    s: &Scenario,
    parts: &Assembly,
    node: &Node,
    waiter: &Waiter,
    session: &mut Session,
    opts: &RoleOptions,
    hooks: &mut dyn RoleHooks,
) -> Result<Value, RoleError> {
    let sched = parts.schedule;
    let out = IpcOutbox::for_stage::<S>(node)?;
    let mut ipc_in = IpcInbox::new(node, waiter, S::INPUT, 512, opts.timeouts.peer)?;
    ipc_in.beat_with(session.status());
    // Before `Ready`: memory locked with everything mapped so far, the policy set on this
    // (the loop's) thread.
    let rt_opts = &s.file.realtime;
    let applied =
        realtime::apply(S::ROLE, rt_opts, s.file.run.clock == ClockKind::Realtime).map_err(RoleError::Other)?;
    let pacing = match session.ready_and_wait_start(s, opts, waiter)? {
        None => Pacing::Lockstep,
        Some(clock) => Pacing::Realtime { clock, phase_ns: phase_ns(&sched, S::ROLE) },
    };
    // Channel impairments act at the consumer's port: in sim time in lockstep, in wall
    // time in realtime.
    let release = match pacing {
        Pacing::Lockstep => ReleaseClock::Sim,
        Pacing::Realtime { clock, .. } => ReleaseClock::Wall { speed: clock.speed() },
    };
    let imp = parts.impairments.clone();
    let mut inbox = Port::new(&mut ipc_in, imp.as_ref(), S::INPUT.kind(), release);
    let realtime = matches!(pacing, Pacing::Realtime { .. });
    let mut runner = Runner::new(stage, sched, pacing, true).notify_all(imp.is_some()).busy_wait(applied.busy_wait_ns);
    let wall = Instant::now();
    let mut out = HookedOutbox { inner: out, hooks, role: S::ROLE };
    for k in runner.ticks() {
        out.hooks.before_tick(S::ROLE, k).map_err(RoleError::Other)?;
        match runner.tick(k, inbox.get(), &mut out)? {
            Some(t) => session.tick(t)?,
            // Skipped (its producer went quiet): still alive, so the launcher names the
            // process that stopped, not this one waiting for it.
            None => session.beat()?,
        }
        // A realtime role checks for SIGINT/SIGTERM every tick; a lockstep one every 64
        // (its waits wake on the signal themselves).
        if (realtime || k.is_multiple_of(64)) && node.termination_requested() {
            return Err(BridgeError::Terminated.into());
        }
    }
    let mut timing = runner.timing(wall.elapsed());
    timing["rejected"] = inbox.get().rejected().to_json();
    timing["realtime"] = realtime::report(S::ROLE, rt_opts, &applied, realtime);
    if let Some(c) = inbox.counts_json() {
        timing["impairment"] = c;
    }
    Ok(timing)
}

fn write_timing(path: &Path, v: &Value) -> anyhow::Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(v)? + "\n").with_context(|| format!("write {}", path.display()))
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
        // A file that is not there is what `null` says; nothing else to do.
        let _ = std::fs::remove_file(&path);
        t.insert(r.name().into(), v);
    }
    t.insert("recorder".into(), recorder);
    Value::Object(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcdpr_bridge::samples::error_code;

    #[test]
    fn a_role_error_takes_its_exit_code_and_status_error_from_its_type() {
        let waited = std::time::Duration::from_millis(5);
        let timeout = || BridgeError::Timeout { what: "the launcher".into(), waited, peer: Some(Role::Launcher) };
        let cases = [
            (RoleError::from(timeout()), ExitCode::PeerTimeout, error_code::PEER_TIMEOUT),
            (RoleError::from(BridgeError::Terminated), ExitCode::Terminated, error_code::TERMINATED),
            (
                RoleError::from(rcdpr_bridge::ports::bridge_failure(timeout())),
                ExitCode::PeerTimeout,
                error_code::PEER_TIMEOUT,
            ),
            (RoleError::from(RuntimeError::stage(Role::Plant, 1, "diverged")), ExitCode::Failed, error_code::STAGE),
            (RoleError::Other(anyhow!("injected fault")), ExitCode::Failed, error_code::STAGE),
        ];
        for (e, code, status) in cases {
            let text = format!("{e:?}");
            assert_eq!((e.exit_code(), e.status_error()), (code, status), "{text}");
            let exit = ExitError::from(e);
            assert_eq!(exit.code, code, "{text}");
        }
        let e = ExitError::from(RoleError::from(timeout()));
        assert_eq!(format!("{:#}", e.error), "timed out after 5ms waiting for the launcher");
    }
}
