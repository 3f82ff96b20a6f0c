//! The launcher's watch over a run: start-up (every role's hello and `Ready`), the run
//! (until every stage is `Done` and the recorder has everything) and tear-down — one
//! event-driven wait over the hello and status listeners and the children's exits.

use core::time::Duration;
use std::process::ExitStatus;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Instant;

use rcdpr_bridge::transport::WakeSource;
use rcdpr_bridge::{BridgeError, Handshake, Node, PeerMonitor, PeerState, Role, RunState, StatusReporter, Waiter};

use super::children::{ChildProc, describe_exit, send_sigterm, shell_quote, status_error_name};
use super::placement::Placement;
use super::{LaunchOptions, STAGES, failure, role_command};
use crate::exit::{ExitCode, ExitError};
use crate::record::Recorder;
use crate::runtime::Recording;
use crate::scenario::Scenario;

/// The launcher's state while it runs.
pub(super) struct Launch<'a> {
    pub(super) opts: &'a LaunchOptions,
    pub(super) node: Node,
    pub(super) waiter: Waiter,
    pub(super) hello: Handshake,
    pub(super) status: StatusReporter,
    pub(super) monitor: PeerMonitor,
    pub(super) children: Vec<ChildProc>,
    pub(super) recorder: Option<JoinHandle<anyhow::Result<Recording<Recorder>>>>,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) placement: Option<Placement>,
    /// The `.fmu` the plant hosts (`[plant] kind = "fmu"`), named with the plant in messages.
    pub(super) plant_fmu: Option<String>,
}

impl Launch<'_> {
    /// `role (pid P)`, and for a plant hosting an FMU `plant (pid P, hosting FMU F)`.
    fn who(&self, role: Role, pid: u32) -> String {
        match (&self.plant_fmu, role) {
            (Some(f), Role::Plant) => format!("{role} (pid {pid}, hosting FMU {f})"),
            _ => format!("{role} (pid {pid})"),
        }
    }

    fn child_of(&mut self, role: Role) -> Option<&mut ChildProc> {
        self.children.iter_mut().find(|c| c.role == role)
    }

    /// Checks everything that can go wrong at any time: a termination signal, a protocol
    /// mismatch, a child that exited (during the run only a non-zero exit, or a zero exit
    /// before its `Done`), a `Failed` status, the recorder thread ending.
    fn check(&mut self, running: bool) -> Result<(), ExitError> {
        if self.node.termination_requested() {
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
                return Err(self.reported_failure(role, s));
            }
        }
        if self.recorder.as_ref().is_some_and(|h| h.is_finished()) && !running {
            return Err(self.recorder_failed());
        }
        Ok(())
    }

    /// A role reported `Failed`: give its process a moment to exit, to say how; our
    /// recorder thread, to return its error (what failed, not just that it did).
    fn reported_failure(&mut self, role: Role, s: rcdpr_bridge::Status) -> ExitError {
        let deadline = Instant::now() + self.opts.timeouts.failed_exit;
        while Instant::now() < deadline {
            if let Some(c) = self.child_of(role)
                && let Some(st) = c.poll()
            {
                return self.child_failed(role, st);
            }
            if role == Role::Recorder {
                if self.recorder.as_ref().is_some_and(|h| h.is_finished()) {
                    return self.recorder_failed();
                }
            } else if self.child_of(role).is_none() {
                break;
            }
            // Woken by the child's exit (or the recorder's last status) at once.
            let sources: Vec<&dyn WakeSource> =
                self.children.iter().filter_map(|c| c.watch()).map(|w| w as &dyn WakeSource).collect();
            if self.waiter.wait(&sources, Duration::from_millis(20)).is_err() {
                break;
            }
        }
        let how = format!("reported failure ({}, error code {})", status_error_name(s.error), s.error);
        let who = if self.opts.external.contains(&role) { "external " } else { "" };
        failure(ExitCode::Failed, format!("the {who}{} {how}", self.who(role, s.pid)))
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
        failure(ExitCode::Failed, format!("the {} {}{reported}", self.who(role, pid), describe_exit(st)))
    }

    fn recorder_failed(&mut self) -> ExitError {
        match self.recorder.take().map(|h| h.join()) {
            Some(Ok(Err(e))) => ExitError::new(ExitCode::Failed, e.context("the recorder failed")),
            Some(Err(_)) => failure(ExitCode::Failed, "the recorder thread panicked".into()),
            _ => failure(ExitCode::Failed, "the recorder stopped early".into()),
        }
    }

    /// Re-publishes the launcher's status when a heartbeat period has passed since the
    /// last send, so that it, too, is never silent longer than that.
    fn beat(&mut self) -> Result<(), ExitError> {
        self.status.beat()?;
        Ok(())
    }

    /// Sleeps until a hello, a status or a child's exit arrives, or `timeout` passes.
    fn wait_for_events(&self, timeout: Duration) -> Result<(), ExitError> {
        let mut sources: Vec<&dyn WakeSource> = vec![&self.hello];
        sources.extend(self.monitor.sources());
        sources.extend(self.children.iter().filter_map(|c| c.watch()).map(|w| w as &dyn WakeSource));
        self.waiter.wait(&sources, timeout)?;
        Ok(())
    }

    /// Start-up: every role's hello and `Ready`.
    pub(super) fn startup(&mut self) -> Result<(), ExitError> {
        let all: Vec<Role> = STAGES.into_iter().chain([Role::Recorder]).collect();
        let start = Instant::now();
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
            // Re-sent every heartbeat: a role that subscribed after our first status gets it.
            self.beat()?;
            self.wait_for_events(self.status.until_beat())?;
        }
    }

    pub(super) fn command_line(&self, role: Role) -> String {
        let exe = std::env::current_exe().map_or("rcdpr".into(), |p| p.display().to_string());
        std::iter::once(exe).chain(role_command(self.opts, role)).map(|a| shell_quote(&a)).collect::<Vec<_>>().join(" ")
    }

    /// The run: until every stage role is `Done` and the recorder has everything.
    pub(super) fn watch(&mut self, s: &Scenario) -> Result<Recording<Recorder>, ExitError> {
        let pb = crate::summary::progress(s.file.run.duration_s.round() as u64, &format!("launch {}", s.name));
        let result = loop {
            self.check(true)?;
            if let Some(st) = self.monitor.status(Role::Plant) {
                pb.set_position(st.header.t_sim_ns / 1_000_000_000);
            }
            if let Err(e) = self.monitor.check(self.opts.timeouts.max_silence) {
                if let Some(role) = e.peer()
                    && self.opts.external.contains(&role)
                    && self.node.peer(role).ok() == Some(PeerState::Dead)
                {
                    break Err(failure(
                        ExitCode::Failed,
                        format!("the external {role} died (its iceoryx2 node is dead)"),
                    ));
                }
                if let BridgeError::PeerSilent { role, silent_for } = &e {
                    // Name the silent process, and what it last completed.
                    let last = self.monitor.status(*role).copied();
                    let pid = last.map_or(0, |st| st.pid);
                    let done = last.map_or(String::new(), |st| {
                        format!(
                            "; its last status (heartbeat) reported sim time t = {:.3} s",
                            st.header.t_sim_ns as f64 * 1e-9
                        )
                    });
                    break Err(failure(
                        ExitCode::Failed,
                        format!(
                            "the {} has been silent for {silent_for:.2?} (no status heartbeat){done}",
                            self.who(*role, pid)
                        ),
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
            self.beat()?;
            self.wait_for_events(self.status.until_beat())?;
        };
        pb.finish_and_clear();
        result
    }

    /// Tells everyone to stop, then makes sure every child is gone and reaped.
    pub(super) fn teardown(&mut self) {
        // Best effort: the children are stopped by signal below whatever they saw.
        let _ = self.status.set(RunState::Failed, rcdpr_bridge::samples::error_code::PEER_TIMEOUT);
        self.stop.store(true, Ordering::Relaxed);
        for c in &mut self.children {
            if c.poll().is_none() {
                send_sigterm(c.pid());
            }
        }
        self.reap(self.opts.timeouts.terminate_grace);
        if let Some(h) = self.recorder.take() {
            // Its result no longer matters: the launch has failed already.
            let _ = h.join();
        }
    }

    /// Waits up to `grace` for every child to exit (woken by each exit), then kills and
    /// reaps the rest.
    pub(super) fn reap(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        loop {
            let running: Vec<&dyn WakeSource> = self
                .children
                .iter_mut()
                .filter_map(|c| if c.poll().is_none() { Some(c as &ChildProc) } else { None })
                .filter_map(|c| c.watch())
                .map(|w| w as &dyn WakeSource)
                .collect();
            let left = deadline.saturating_duration_since(Instant::now());
            if running.is_empty() || left.is_zero() || self.waiter.wait(&running, left).is_err() {
                break;
            }
        }
        self.children.iter_mut().for_each(ChildProc::kill);
    }

    /// Every child's exit status after [`Self::reap`].
    pub(super) fn exits(&self) -> impl Iterator<Item = (&ChildProc, Option<ExitStatus>)> {
        self.children.iter().map(|c| (c, c.exit()))
    }
}
