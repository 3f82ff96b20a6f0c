//! The recorder role: subscribes to every data service of a run, feeds every sample to the
//! run-time core's [`Joiner`] (the same join `rcdpr simulate` uses) and hands back the
//! [`Recording`] when the three stage roles are done. It runs as a thread of the launcher,
//! or as a process of its own (`rcdpr recorder`).

use core::time::Duration;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::anyhow;
use rcdpr_bridge::transport::WakeSource;
use rcdpr_bridge::{
    BridgeError, Command, Estimate, Handshake, Measurement, Node, PeerMonitor, Plan, Role, RunId, RunState,
    StatusReporter, Subscriber, Truth, WakeReason, services,
};
use serde_json::json;

use super::{RoleError, RoleOptions, delivery_of, merge_timing};
use crate::exit::ExitError;
use crate::record::Recorder;
use crate::scenario::{ClockKind, Scenario};
use crate::timeouts::Timeouts;
use rcdpr_core::join::Published;
use rcdpr_core::{Assembly, Joiner, Recording, Sample};

/// How often the lockstep recorder drains the streams (wall time; the waiter's timeouts
/// have millisecond resolution).
pub const LOCKSTEP_DRAIN: Duration = Duration::from_millis(1);
/// In realtime, after a wake-up, how long samples accumulate before a drain (one wake-up
/// per batch, not per sample).
pub const REALTIME_BATCH: Duration = Duration::from_micros(300);

/// The recorder's subscriptions to the five data services.
struct Streams {
    truth: Subscriber<Truth>,
    meas: Subscriber<Measurement>,
    est: Subscriber<Estimate>,
    cmd: Subscriber<Command>,
    plan: Subscriber<Plan>,
}

impl Streams {
    fn subscribe(node: &Node) -> Result<Streams, BridgeError> {
        Ok(Streams {
            truth: node.subscriber(services::TRUTH, 1024)?,
            meas: node.subscriber(services::MEASUREMENT, 1024)?,
            est: node.subscriber(services::ESTIMATE, 1024)?,
            cmd: node.subscriber(services::COMMAND, 64)?,
            plan: node.subscriber(services::PLAN, 64)?,
        })
    }

    /// Feeds everything received to the join and flushes; returns how many samples. The
    /// order within a pass does not matter (the join is by stamp), but commands and plans
    /// go first so rows can flush.
    fn drain(&mut self, joiner: &mut Joiner<Recorder>) -> Result<usize, RoleError> {
        self.cmd.poll()?;
        self.plan.poll()?;
        self.truth.poll()?;
        self.meas.poll()?;
        self.est.poll()?;
        let mut got = 0usize;
        let mut feed = |s: Sample| {
            got += 1;
            joiner.consume(s)
        };
        // The join's errors are the core's, typed (bad samples name their publisher).
        self.cmd.drain().try_for_each(|c| feed(Sample::Command(c)))?;
        self.plan.drain().try_for_each(|p| feed(Sample::Plan(p)))?;
        self.truth.drain().try_for_each(|t| feed(Sample::Truth(t)))?;
        self.meas.drain().try_for_each(|m| feed(Sample::Measurement(m)))?;
        self.est.drain().try_for_each(|e| feed(Sample::Estimate(e)))?;
        joiner.flush()?;
        Ok(got)
    }

    fn sources(&self) -> Vec<&dyn WakeSource> {
        vec![&self.truth, &self.meas, &self.est, &self.cmd, &self.plan]
    }

    fn seq_gaps(&self) -> u64 {
        [self.truth.stats(), self.meas.stats(), self.est.stats(), self.cmd.stats(), self.plan.stats()]
            .iter()
            .map(|s| s.seq_gaps)
            .sum()
    }
}

/// Records run `run` into `out`: subscribes to every data service, reports `Ready`, feeds
/// every sample to a [`Joiner`] until the plant, estimator and controller report `Done`,
/// and returns the recording unfinished. Stops with an error when `stop` is set, on
/// SIGINT/SIGTERM, or when a stage role reports `Failed`.
///
/// In lockstep it drains every stream every [`LOCKSTEP_DRAIN`] of wall time (and when a
/// stage role's status changes): 100 plant ticks and 5 commands at 100x real time, well
/// inside the 256- and 16-sample buffers (and a full buffer only holds its publisher back:
/// the delivery is lossless). A stage never wakes it. In realtime it wakes on every data
/// service and, after a wake-up, lets [`REALTIME_BATCH`] of samples accumulate before
/// draining (the buffers hold 256 samples, more than 2 ms of a 1 kHz stream at 100x real
/// time).
pub fn record_run(
    s: &Scenario,
    run: &RunId,
    out: &Path,
    stop: &AtomicBool,
    timeouts: Timeouts,
    board: Option<std::sync::Arc<Published>>,
    live: Option<crate::live::LiveFeed>,
) -> Result<Recording<Recorder>, RecordFailure> {
    let fail = |error: RoleError| RecordFailure { error, partial: None };
    let node = Node::new(run, Role::Recorder, delivery_of(s)).map_err(|e| fail(e.into()))?;
    let waiter = node.waiter().map_err(|e| fail(e.into()))?;
    let mut hello = Handshake::new(&node).map_err(|e| fail(e.into()))?;
    let mut status = StatusReporter::new(&node, timeouts.heartbeat_for(s.file.run.clock == ClockKind::Realtime))
        .map_err(|e| fail(e.into()))?;
    let setup = || -> Result<_, RoleError> {
        let streams = Streams::subscribe(&node)?;
        let monitor = PeerMonitor::new(&node, &rcdpr_core::roles::STAGE_ORDER)?;
        let parts = Assembly::of(&s.run_config())?;
        let mut joiner =
            parts.joiner(parts.prior()?, Recorder::create(s, out, run).map_err(RoleError::Other)?.with_live(live))?;
        if let Some(b) = board {
            joiner.publish_to(b);
        }
        Ok((streams, monitor, joiner))
    };
    let (mut streams, mut monitor, mut joiner) = match setup() {
        Ok(v) => v,
        Err(e) => {
            // Best effort: the error itself goes back to the caller.
            let _ = status.set(RunState::Failed, e.exit_code().status_error());
            return Err(fail(e));
        }
    };
    let result = (|| -> Result<(), RoleError> {
        // A mismatched hello is the launcher's to refuse; the recorder only answers hellos.
        let _ = hello.poll();
        status.set(RunState::Ready, 0)?;
        let lockstep = s.file.run.clock == ClockKind::Lockstep;
        let mut last_beat = Instant::now();
        loop {
            // Beaten here, before draining: a recorder catching up on a backlog (after the
            // scheduler kept it off the CPU on a loaded machine) drains for as long as
            // samples keep arriving, and is busy, not hung (a realtime run whose recorder
            // drained 56 ms without a beat was failed as hung at its start).
            if last_beat.elapsed() >= status.heartbeat() {
                status.tick(0)?;
                last_beat = Instant::now();
            }
            if streams.drain(&mut joiner)? > 0 {
                continue; // keep draining while samples come in
            }
            monitor.poll()?;
            monitor.check(Duration::MAX)?;
            if monitor.all_in(RunState::Done) {
                // Everything was sent before `Done`: two more passes pick up the rest.
                if streams.drain(&mut joiner)? + streams.drain(&mut joiner)? == 0 {
                    return Ok(());
                }
                continue;
            }
            if stop.load(Ordering::Relaxed) {
                return Err(RoleError::Other(anyhow!("recorder stopped by the launcher")));
            }
            // Lockstep: drain every LOCKSTEP_DRAIN of wall time, woken early only by the
            // stage roles' status. No data stream wakes us, so no stage pays a system call
            // (and, on another CPU, an inter-processor interrupt) per sample for us: our
            // listeners stay notified and absorb every further notification. Realtime: wake
            // on every stream, then let a batch accumulate.
            let (sources, timeout): (Vec<&dyn WakeSource>, Duration) = if lockstep {
                (monitor.sources(), LOCKSTEP_DRAIN)
            } else {
                let mut v = streams.sources();
                v.extend(monitor.sources());
                (v, status.heartbeat())
            };
            match waiter.wait(&sources, timeout)? {
                WakeReason::Terminated => return Err(BridgeError::Terminated.into()),
                WakeReason::Notified(_) if !lockstep => std::thread::sleep(REALTIME_BATCH),
                _ => {}
            }
        }
    })();
    let failed = |status: &mut StatusReporter, error: &RoleError| {
        // Best effort: the error itself goes back to the caller.
        let _ = status.set(RunState::Failed, error.status_error());
    };
    match result {
        Ok(()) => {
            let seq_gaps = streams.seq_gaps();
            let done = joiner.end().map_err(RoleError::from).and_then(|mut recording| {
                recording.timing["seq_gaps"] = json!(seq_gaps);
                status.set(RunState::Done, 0)?;
                Ok(recording)
            });
            done.map_err(|error| {
                failed(&mut status, &error);
                fail(error)
            })
        }
        Err(error) => {
            failed(&mut status, &error);
            // Whatever came before the stop is still in the streams: take it too.
            let _ = streams.drain(&mut joiner);
            let mut partial = joiner.abort();
            partial.timing["seq_gaps"] = json!(streams.seq_gaps());
            Err(RecordFailure { error, partial: Some(Box::new(partial)) })
        }
    }
}

/// A recording that failed or was stopped: why, and what was recorded up to then (to be
/// finished with a `fault`, [`Recorder::finish_with`]); `None` if it never started.
pub struct RecordFailure {
    /// Why it stopped (bad samples: typed, naming their publisher).
    pub error: RoleError,
    /// The recording so far.
    pub partial: Option<Box<Recording<Recorder>>>,
}

/// `rcdpr recorder`: the recorder as a process of its own, e.g. a second recording of a
/// launched run. Start it before the launcher reaches `Running` (lossless delivery covers
/// connected subscribers only; the launcher waits for one recorder, its own thread). Merges
/// `<out>/timing-<role>.json` files present at the end (none unless the roles wrote there).
pub fn run_recorder_role(s: &Scenario, opts: &RoleOptions, out: &Path) -> Result<(), ExitError> {
    let stop = AtomicBool::new(false);
    let wall = Instant::now();
    let recording =
        record_run(s, &opts.run, out, &stop, opts.timeouts, None, None).map_err(|f| ExitError::from(f.error))?;
    let timing = merge_timing(out, &rcdpr_core::roles::STAGE_ORDER, recording.timing, &opts.run);
    let (metrics, report) =
        recording.recorder.finish(wall.elapsed().as_secs_f64(), Some(timing)).map_err(ExitError::failed)?;
    crate::summary::print_summary(&metrics);
    println!("report: {}", report.display());
    Ok(())
}
