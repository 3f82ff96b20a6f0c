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
//! 4. `Running`, sent once; in realtime runs it carries the shared start `t0_mono_ns`
//!    ([`Timeouts::start_lead`] from now, on `CLOCK_MONOTONIC`).
//! 5. Watch, in one event-driven wait (`supervise.rs`): child exits (each child's pidfd
//!    wakes the wait the moment it exits; it is then reaped, so iceoryx2 sees it dead too),
//!    `Failed` statuses, silence, SIGINT/SIGTERM. On any failure: `Failed`, SIGTERM
//!    to the children, SIGKILL after a grace period, reap, exit non-zero naming the role
//!    and how it failed (exit code or signal).
//! 6. When the three stage roles report `Done` and the recorder has drained every stream:
//!    `Done`, merge the roles' timing files, write the outputs (`Recorder::finish`) while
//!    the children exit (they do on seeing `Done`), reap them, print the summary and the
//!    report path.
//!
//! CPU placement (`--affinity`, [`Affinity`], `placement.rs`): by default a lockstep run on a machine with
//! two or more CPUs puts the three stage roles on one CPU and the recorder thread on the
//! others. Lockstep is a chain — the estimate of a tick needs its measurement, the command
//! that estimate, the next measurement that command — so the stages hardly ever run at the
//! same time, and on one CPU each hand-over is a context switch instead of a cross-CPU
//! wake-up (an inter-processor interrupt, costly in a VM), while the recorder, the one
//! job that can run beside them, never takes their CPU. On the 2-core CI machine this cut
//! the paper run's wall time by about 40 % (`README.md`, "Performance").

mod children;
mod placement;
mod supervise;

pub use children::describe_exit;
pub use placement::Affinity;

use std::path::PathBuf;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::anyhow;
use rcdpr_bridge::{Handshake, Node, PeerMonitor, Role, RunId, RunState, StatusReporter};

use self::children::ChildProc;
use self::placement::Placement;
use self::supervise::Launch;
use crate::exit::{ExitCode, ExitError};
use crate::record::Metrics;
use crate::roles::recorder::RecordFailure;
use crate::roles::{self, delivery_of};
use crate::scenario::{ClockKind, Scenario};
use crate::timeouts::Timeouts;
use rcdpr_core::Assembly;

/// The stage roles, in start order.
pub const STAGES: [Role; 3] = rcdpr_core::roles::STAGE_ORDER;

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
    /// The live view (`--live` / `[live]`): where to serve it, what to decimate.
    pub live: Option<crate::live::LiveOptions>,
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

/// The arguments that start `role` for this run (printed for `--external`, and what the
/// launcher's own children get before `--launcher-pid`): the role, the resolved scenario,
/// the run id, the timing file the launcher merges into `metrics.json`, the peer timeout.
pub fn role_command(opts: &LaunchOptions, role: Role) -> Vec<String> {
    vec![
        role.name().to_string(),
        scenario_file(&opts.out).display().to_string(),
        "--run-id".to_string(),
        opts.run.to_string(),
        // Its loop figures reach metrics.json (`timing.<role>`) through this file, and it
        // waits for its peers as long as the launcher's children do.
        "--timing-file".to_string(),
        roles::timing_file(&opts.out, role).display().to_string(),
        "--peer-timeout-s".to_string(),
        opts.timeouts.peer.as_secs_f64().to_string(),
    ]
}

/// Why the launch failed: the message and the exit code.
fn failure(code: ExitCode, msg: String) -> ExitError {
    ExitError { code, error: anyhow!(msg) }
}

/// Runs the launch; on success returns the metrics and the report path.
pub fn launch(s: &Scenario, opts: &LaunchOptions) -> Result<(Metrics, PathBuf), ExitError> {
    let wall = Instant::now();
    // Creatable, writable and with room for the run's outputs, before anything starts.
    crate::outdir::check(&opts.out, s)?;
    // Bound before anything starts: an address in use is refused now, by name.
    let live = opts.live.as_ref().map(|o| crate::live::LiveServer::start(o, s, &opts.run)).transpose()?;
    println!("run id: {}", opts.run);
    if let Some(l) = &live {
        eprintln!("live: ws://{} (Foxglove: Open connection → Foxglove WebSocket)", l.addr());
    }
    // The resolved scenario and the initial state, before any role starts: every role loads
    // this file, so the launcher's overrides reach them all.
    let init = Assembly::initial(&s.run_config())?;
    let write = |path: PathBuf, text: String| {
        std::fs::write(&path, text)
            .map_err(|e| failure(ExitCode::Failed, format!("cannot write {}: {e}", path.display())))
    };
    write(scenario_file(&opts.out), s.to_toml())?;
    write(initial_file(&opts.out), serde_json::to_string_pretty(&init.to_json()).map_err(ExitError::failed)? + "\n")?;
    let delivery = delivery_of(s);
    let realtime = s.file.run.clock == ClockKind::Realtime;
    let lqr_period_wall = core::time::Duration::from_secs_f64(1.0 / s.file.rates.lqr_hz / s.file.run.speed);
    let node = Node::new(&opts.run, Role::Launcher, delivery)?;
    let setup = || -> anyhow::Result<_> {
        let waiter = node.waiter()?;
        let monitor = PeerMonitor::new(&node, &[STAGES[0], STAGES[1], STAGES[2], Role::Recorder])?;
        let hello = Handshake::new(&node)?;
        let status = StatusReporter::new(&node, opts.timeouts.heartbeat_for(realtime))?;
        Ok((waiter, monitor, hello, status))
    };
    let (waiter, monitor, hello, status) = setup().map_err(|e| ExitError::new(ExitCode::Failed, e))?;
    let placement = Placement::resolve(opts.affinity, s, &node)?;
    let stop = Arc::new(AtomicBool::new(false));
    let board = rcdpr_core::join::Published::new();
    let recorder = {
        let (s, run, out, stop, timeouts, board) =
            (s.clone(), opts.run.clone(), opts.out.clone(), stop.clone(), opts.timeouts, board.clone());
        let feed = live.as_ref().map(|l| l.feed());
        let recorder_cpus = placement.as_ref().map(|p| Placement::set(&p.recorder));
        std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                if let Some(set) = &recorder_cpus {
                    rustix::thread::sched_setaffinity(None, set).map_err(|e| RecordFailure {
                        error: roles::RoleError::Other(anyhow!("cannot pin the recorder thread to its CPUs: {e}")),
                        partial: None,
                    })?;
                }
                roles::recorder::record_run(&s, &run, &out, &stop, timeouts, Some(board), feed)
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
        plant_fmu: (s.file.plant.kind == crate::scenario::PlantKind::Fmu)
            .then(|| s.file.plant.fmu.clone().unwrap_or_default()),
        silence: opts.timeouts.silence_for(realtime, lqr_period_wall),
        realtime,
        board,
        fault: None,
        last_completed: None,
        run_start: None,
        partial: None,
        stopped_mono_ns: None,
        failed_seen: None,
        live,
        live_last: None,
    };
    let result = run_launch(&mut l, s, wall);
    if let Err(e) = &result {
        let partial = l.teardown();
        match (l.run_start, partial) {
            (Some(start), Some(rec)) => write_fault_outputs(&l, s, e, start, rec),
            _ => l.live_failed(&serde_json::json!({ "exit_code": e.code.code(), "message": format!("{:#}", e.error) })),
        }
    }
    result
}

/// The outputs of a run that failed after its start: everything recorded up to the fault,
/// and the `fault` object (bridge/README.md has none of this: it is `metrics.json`'s).
fn write_fault_outputs(
    l: &Launch<'_>,
    s: &Scenario,
    e: &ExitError,
    start: Instant,
    rec: Box<rcdpr_core::Recording<crate::record::Recorder>>,
) {
    let sched = rcdpr_core::Schedule::of(&s.run_config()).ok();
    let fault = match &l.fault {
        Some(f) => {
            let last = l.monitor.status(f.role).copied();
            // What it last published (the recorder saw it) or else its last status says.
            let published = match f.role {
                Role::Plant => l.board.newest(rcdpr_bridge::TopicKind::Truth),
                Role::Estimator => l.board.newest(rcdpr_bridge::TopicKind::Estimate),
                Role::Controller => l.board.newest(rcdpr_bridge::TopicKind::Command),
                _ => None,
            };
            let tick = l.last_completed.or(published).or(last.filter(|st| st.ticks > 0).map(|st| st.header.t_sim_ns));
            serde_json::json!({
                "process": f.role.name(),
                "pid": f.pid,
                "kind": f.kind,
                "how": f.how,
                "detected_by": f.detected_by.map_or("launcher", |r| r.name()),
                "last_completed_tick": tick.and_then(|t| sched.map(|sc| sc.tick_of(t))),
                "last_completed_t_s": tick.map(|t| t as f64 * 1e-9),
                "ticks_completed": last.map_or(0, |st| st.ticks),
                "detected_after_s": f.at.duration_since(start).as_secs_f64(),
                "detected_mono_ns": f.at_mono_ns,
                "children_exited_mono_ns": l.stopped_mono_ns.map(|s| s.0),
                "recorder_stopped_mono_ns": l.stopped_mono_ns.map(|s| s.1),
                "exit_code": e.code.code(),
                "message": format!("{:#}", e.error),
            })
        }
        None => {
            serde_json::json!({ "process": null, "kind": "unknown", "exit_code": e.code.code(), "message": format!("{:#}", e.error) })
        }
    };
    let mut timing = roles::merge_timing(&l.opts.out, &STAGES, rec.timing, &l.opts.run);
    if let Some(t) = timing.as_object_mut() {
        t.insert("launcher".into(), serde_json::json!({ "run_wall_s": start.elapsed().as_secs_f64() }));
    }
    l.live_failed(&fault);
    match rec.recorder.finish_with(start.elapsed().as_secs_f64(), Some(timing), Some(fault)) {
        Ok(_) => eprintln!("the outputs up to the fault are in {} (metrics.json has the fault)", l.opts.out.display()),
        Err(err) => eprintln!("could not write every output up to the fault into {}: {err:#}", l.opts.out.display()),
    }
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
        l.children.push(ChildProc::new(role, child)?);
    }
    l.startup()?;
    let startup_s = wall.elapsed().as_secs_f64();
    let t0 = match s.file.run.clock {
        ClockKind::Realtime => rcdpr_bridge::mono_now_ns() + l.opts.timeouts.start_lead.as_nanos() as u64,
        ClockKind::Lockstep => 0,
    };
    l.status.set_running(t0)?;
    let run_start = Instant::now();
    l.run_start = Some(run_start);
    let recording = l.watch(s)?;
    let run_wall = run_start.elapsed();
    l.status.set(RunState::Done, 0)?;
    l.live_status("done");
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
    // A child that has not exited within the grace period is killed; one that exited with
    // an error still fails the launch (its outputs are written).
    l.reap(l.opts.timeouts.exit_grace);
    for (c, exit) in l.exits() {
        if let Some(st) = exit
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

    #[test]
    fn the_external_command_carries_the_timing_file_and_the_peer_timeout() {
        let timeouts = Timeouts { peer: std::time::Duration::from_secs_f64(7.5), ..Timeouts::default() };
        let opts = LaunchOptions {
            out: PathBuf::from("/tmp/out"),
            run: RunId::new("r1").unwrap(),
            external: vec![Role::Estimator],
            timeouts,
            role_exec: Vec::new(),
            affinity: Affinity::Off,
            live: None,
        };
        let args = role_command(&opts, Role::Estimator);
        let after = |flag: &str| args.iter().position(|a| a == flag).map(|i| args[i + 1].clone());
        assert_eq!(args[..2], ["estimator".to_string(), "/tmp/out/scenario.toml".to_string()]);
        assert_eq!(after("--run-id").as_deref(), Some("r1"));
        assert_eq!(after("--timing-file").as_deref(), Some("/tmp/out/timing-estimator.json"));
        assert_eq!(after("--peer-timeout-s").as_deref(), Some("7.5"));
    }
}
