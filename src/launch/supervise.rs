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
use crate::roles::recorder::RecordFailure;
use crate::scenario::Scenario;
use rcdpr_core::Recording;

/// The launcher's state while it runs.
pub(super) struct Launch<'a> {
    pub(super) opts: &'a LaunchOptions,
    pub(super) node: Node,
    pub(super) waiter: Waiter,
    pub(super) hello: Handshake,
    pub(super) status: StatusReporter,
    pub(super) monitor: PeerMonitor,
    pub(super) children: Vec<ChildProc>,
    pub(super) recorder: Option<JoinHandle<Result<Recording<Recorder>, RecordFailure>>>,
    /// The recorder's partial recording, once its thread has been joined after a failure.
    pub(super) partial: Option<Box<Recording<Recorder>>>,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) placement: Option<Placement>,
    /// The `.fmu` the plant hosts (`[plant] kind = "fmu"`), named with the plant in messages.
    pub(super) plant_fmu: Option<String>,
    /// The silence after which a running role counts as hung ([`crate::timeouts::Timeouts::silence_for`]).
    pub(super) silence: Duration,
    /// A realtime run.
    pub(super) realtime: bool,
    /// What the recorder has accepted of each stream.
    pub(super) board: Arc<rcdpr_core::join::Published>,
    /// What went wrong first, for the `fault` object of `metrics.json`.
    pub(super) fault: Option<FaultNote>,
    /// The stamp of the last sample the faulty process published, when known.
    pub(super) last_completed: Option<u64>,
    /// When the run started (`Running` sent), if it did.
    pub(super) run_start: Option<Instant>,
    /// After a failure, on `CLOCK_MONOTONIC` (ns): when every child had exited, and when the
    /// recorder's thread had then stopped too ([`Self::teardown`]); the `fault` object
    /// reports both, so a slow exit says which part was slow.
    pub(super) stopped_mono_ns: Option<(u64, u64)>,
    /// When a role's `Failed` status was seen ([`Self::reported_failure`]): the fault is
    /// detected then, not when the process exits after it.
    pub(super) failed_seen: Option<(Instant, u64)>,
    /// The live view, when served (`--live`).
    pub(super) live: Option<Arc<crate::live::LiveServer>>,
    /// The status last sent to the live view, and when ([`Self::live_status`]).
    pub(super) live_last: Option<(String, Instant)>,
}

/// What went wrong, as the launcher saw it: the faulty process, how, and what it had last
/// completed (its last status).
#[derive(Debug, Clone)]
pub(super) struct FaultNote {
    /// The faulty process's role (the publisher, for bad samples).
    pub(super) role: Role,
    /// Its pid (0 if unknown).
    pub(super) pid: u32,
    /// How: `exited`, `killed by signal`, `reported failure`, `silent`, `bad samples`,
    /// `terminated`, `protocol mismatch`, `recorder failed`.
    pub(super) kind: &'static str,
    /// The same in words.
    pub(super) how: String,
    /// Who saw it, when not the launcher (the consumer that rejected bad samples).
    pub(super) detected_by: Option<Role>,
    /// When the launcher saw it.
    pub(super) at: Instant,
    /// The same on `CLOCK_MONOTONIC` (ns; comparable across the processes of the machine).
    pub(super) at_mono_ns: u64,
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
            self.note(Role::Launcher, std::process::id(), "terminated", "terminated by SIGINT/SIGTERM".into(), None);
            return Err(failure(ExitCode::Terminated, "terminated by SIGINT/SIGTERM; stopped every role".into()));
        }
        if let Err(e) = self.hello.poll() {
            if let BridgeError::ProtocolMismatch { role: Some(r), pid, .. } = &e {
                self.note(*r, *pid, "protocol mismatch", format!("{e}"), None);
            }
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
        self.failed_seen.get_or_insert_with(|| (Instant::now(), rcdpr_bridge::mono_now_ns()));
        // Answer at once: a failing role keeps its `Failed` published until the launcher
        // reports `Failed` (bridge/README.md, "Heartbeat and shut-down"). Best effort, as
        // in the tear-down, which reports it again.
        let _ = self.status.set(RunState::Failed, rcdpr_bridge::samples::error_code::PEER_TIMEOUT);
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
        let how = format!("reported failure ({}, error code {})", self.error_name(s.error), s.error);
        let who = if self.opts.external.contains(&role) { "external " } else { "" };
        self.note_failure(role, s.pid, "reported failure", &how, s.error);
        failure(ExitCode::Failed, format!("the {who}{} {how}", self.who(role, s.pid)))
    }

    /// A status error code in words; bad samples name their publisher with its pid.
    fn error_name(&self, code: u32) -> String {
        match rcdpr_bridge::samples::error_code::bad_samples_from(code) {
            Some(p) => format!("kept receiving bad samples from the {p}{}", self.pid_of(p)),
            None => status_error_name(code).to_string(),
        }
    }

    fn pid_of(&self, role: Role) -> String {
        let pid = self
            .children
            .iter()
            .find(|c| c.role == role)
            .map(|c| c.pid())
            .or_else(|| self.monitor.status(role).map(|s| s.pid).filter(|p| *p != 0));
        pid.map_or(String::new(), |p| format!(" (pid {p})"))
    }

    /// Notes the fault (the first one only).
    fn note(&mut self, role: Role, pid: u32, kind: &'static str, how: String, detected_by: Option<Role>) {
        if self.fault.is_none() {
            let (at, at_mono_ns) = self.failed_seen.unwrap_or_else(|| (Instant::now(), rcdpr_bridge::mono_now_ns()));
            self.fault = Some(FaultNote { role, pid, kind, how, detected_by, at, at_mono_ns });
        }
    }

    /// Notes the failure of `role` (`error`: its status error code): bad samples are the
    /// publisher's fault, seen by `role`.
    fn note_failure(&mut self, role: Role, pid: u32, kind: &'static str, how: &str, error: u32) {
        match rcdpr_bridge::samples::error_code::bad_samples_from(error) {
            Some(p) => {
                let ppid = self.children.iter().find(|c| c.role == p).map_or(0, |c| c.pid());
                self.note(p, ppid, "bad samples", format!("published bad samples: the {role} {how}"), Some(role));
            }
            None => self.note(role, pid, kind, how.to_string(), None),
        }
    }

    fn child_failed(&mut self, role: Role, st: ExitStatus) -> ExitError {
        let pid = self.child_of(role).map_or(0, |c| c.pid());
        // A refused hello is the root cause even if another role noticed it first.
        if let Err(e @ BridgeError::ProtocolMismatch { .. }) = self.hello.poll() {
            return failure(ExitCode::Protocol, format!("{e}"));
        }
        let failed = self.monitor.status(role).filter(|s| s.run_state() == Some(RunState::Failed)).copied();
        let reported = failed
            .map(|s| format!(" after reporting failure ({}, error code {})", self.error_name(s.error), s.error))
            .unwrap_or_default();
        let how = format!("{}{reported}", describe_exit(st));
        let kind = if st.code().is_some() { "exited" } else { "killed by signal" };
        self.note_failure(role, pid, kind, &how, failed.map_or(0, |s| s.error));
        failure(ExitCode::Failed, format!("the {} {how}", self.who(role, pid)))
    }

    fn recorder_failed(&mut self) -> ExitError {
        match self.recorder.take().map(|h| h.join()) {
            Some(Ok(Err(f))) => self.recorder_error(f),
            Some(Err(_)) => {
                self.note(Role::Recorder, std::process::id(), "recorder failed", "panicked".into(), None);
                failure(ExitCode::Failed, "the recorder thread panicked".into())
            }
            _ => failure(ExitCode::Failed, "the recorder stopped early".into()),
        }
    }

    /// The recorder thread's failure: noted (bad samples: the publisher's fault), its
    /// partial recording kept for the outputs.
    fn recorder_error(&mut self, f: RecordFailure) -> ExitError {
        let bad = f.error.bad_samples().cloned();
        let error = f.error.into_anyhow();
        let how = format!("{error:#}");
        let pid = std::process::id();
        self.partial = f.partial;
        match bad {
            Some(b) => {
                let code = rcdpr_bridge::samples::error_code::BAD_SAMPLES_FROM + b.publisher.code();
                let how = format!("{}: {b}", self.error_name(code));
                self.note_failure(Role::Recorder, pid, "recorder failed", &how, code);
                failure(ExitCode::Failed, format!("the recorder {how}"))
            }
            None => {
                self.note(Role::Recorder, pid, "recorder failed", how, None);
                ExitError::new(ExitCode::Failed, error.context("the recorder failed"))
            }
        }
    }

    /// Each role's state, pid and status error, as the live view's status shows them.
    fn roles_json(&self) -> serde_json::Value {
        let roles = STAGES.into_iter().chain([Role::Recorder]).map(|r| {
            let st = self.monitor.status(r);
            let state = st.and_then(|s| s.run_state()).map_or("unknown".into(), |s| format!("{s:?}").to_lowercase());
            let pid = self.children.iter().find(|c| c.role == r).map(|c| c.pid()).or(st.map(|s| s.pid));
            let v = serde_json::json!({ "state": state, "pid": pid, "error": st.map_or(0, |s| s.error) });
            (r.name().to_string(), v)
        });
        serde_json::Value::Object(roles.collect())
    }

    /// The launcher's status on the live view ([`crate::live::STATUS_TOPIC`]), in `phase`:
    /// sent when it changes and once a second (for a client that connects later), and only
    /// when a client listens.
    pub(super) fn live_status(&mut self, phase: &str) {
        let Some(live) = self.live.as_ref().filter(|l| l.watched()) else { return };
        let value = serde_json::json!({ "phase": phase, "roles": self.roles_json(), "fault": null });
        let key = value.to_string();
        if self.live_last.as_ref().is_some_and(|(k, at)| *k == key && at.elapsed() < Duration::from_secs(1)) {
            return;
        }
        live.status(self.board.newest(rcdpr_bridge::TopicKind::Truth).unwrap_or(0), value);
        self.live_last = Some((key, Instant::now()));
    }

    /// The run failed with `fault` (`metrics.json`'s): the live view's last status.
    pub(super) fn live_failed(&self, fault: &serde_json::Value) {
        if let Some(live) = &self.live {
            let value = serde_json::json!({ "phase": "failed", "roles": self.roles_json(), "fault": fault });
            live.status(self.board.newest(rcdpr_bridge::TopicKind::Truth).unwrap_or(0), value);
        }
    }

    /// Re-publishes the launcher's status when a heartbeat period has passed since the
    /// last send, so that it, too, is never silent longer than that.
    fn beat(&mut self) -> Result<(), ExitError> {
        self.status.beat()?;
        Ok(())
    }

    /// Sleeps until a hello, a status or a child's exit arrives, or `timeout` passes (or a
    /// watched role's silence would pass the limit).
    fn wait_for_events(&self, timeout: Duration) -> Result<(), ExitError> {
        let timeout =
            if self.run_start.is_some() { timeout.min(self.monitor.until_silent(self.silence_now())) } else { timeout };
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
            self.live_status("starting");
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
            if let Err(e) = self.monitor.check(self.silence_now()) {
                if let Some(role) = e.peer()
                    && self.opts.external.contains(&role)
                    && self.node.peer(role).ok() == Some(PeerState::Dead)
                {
                    self.note(role, 0, "died", "its iceoryx2 node is dead".into(), None);
                    break Err(failure(
                        ExitCode::Failed,
                        format!("the external {role} died (its iceoryx2 node is dead)"),
                    ));
                }
                if let BridgeError::PeerSilent { role, silent_for } = e {
                    break Err(self.silent(role, silent_for, s));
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
                    Some(Ok(Err(f))) => break Err(self.recorder_error(f)),
                    _ => break Err(failure(ExitCode::Failed, "the recorder thread panicked".into())),
                }
            }
            self.live_status("running");
            self.beat()?;
            self.wait_for_events(self.status.until_beat())?;
        };
        pb.finish_and_clear();
        result
    }

    /// A running role has been silent too long: hung (stopped, or stuck without
    /// publishing). The error names it with what it last completed.
    fn silent(&mut self, role: Role, silent_for: Duration, s: &Scenario) -> ExitError {
        let last = self.monitor.status(role).copied();
        let pid = last.map_or(0, |st| st.pid);
        let clock = if s.file.run.clock == crate::scenario::ClockKind::Realtime { "realtime" } else { "lockstep" };
        let tick_of = |t: u64| rcdpr_core::Schedule::of(&s.run_config()).map_or(0, |sc| sc.tick_of(t));
        // What it last published (the recorder's view, exact) or else its last status.
        let topic = match role {
            Role::Plant => Some(rcdpr_bridge::TopicKind::Truth),
            Role::Estimator => Some(rcdpr_bridge::TopicKind::Estimate),
            Role::Controller => Some(rcdpr_bridge::TopicKind::Command),
            _ => None,
        };
        let published = topic.and_then(|t| self.board.newest(t).map(|ns| (t, ns)));
        let done = match (published, last) {
            (Some((t, ns)), _) => format!(
                "it last completed tick {} (t = {:.3} s: its last {} sample)",
                tick_of(ns),
                ns as f64 * 1e-9,
                rcdpr_core::check::topic_name(t)
            ),
            (None, Some(st)) if st.ticks > 0 => format!(
                "it last completed tick {} (t = {:.3} s, its last status)",
                tick_of(st.header.t_sim_ns),
                st.header.t_sim_ns as f64 * 1e-9
            ),
            _ => "it had completed no tick".into(),
        };
        self.last_completed = published.map(|(_, ns)| ns);
        let how = format!(
            "is hung: no status for {:.3} s (the {clock} limit is {:.3} s); {done}",
            silent_for.as_secs_f64(),
            self.silence.as_secs_f64()
        );
        self.note(role, pid, "silent", how.clone(), None);
        failure(ExitCode::PeerTimeout, format!("the {} {how}", self.who(role, pid)))
    }

    /// The silence limit now: realtime roles sleep until the shared start, `start_lead`
    /// after `Running`, so no heartbeat is due from them before their first tick.
    fn silence_now(&self) -> Duration {
        let lead = self.opts.timeouts.start_lead + self.silence;
        if self.realtime && self.run_start.is_some_and(|t| t.elapsed() < lead) {
            self.silence + self.opts.timeouts.start_lead
        } else {
            self.silence
        }
    }

    /// Tells everyone to stop, then makes sure every child is gone and reaped; a silent
    /// (hung) one is killed at once (a stopped process cannot act on SIGTERM). Returns the
    /// recording up to the fault, if the recorder had one.
    pub(super) fn teardown(&mut self) -> Option<Box<Recording<Recorder>>> {
        // Best effort: the children are stopped by signal below whatever they saw.
        let _ = self.status.set(RunState::Failed, rcdpr_bridge::samples::error_code::PEER_TIMEOUT);
        self.stop.store(true, Ordering::Relaxed);
        let hung = self.fault.as_ref().filter(|f| f.kind == "silent").map(|f| f.role);
        for c in &mut self.children {
            if Some(c.role) == hung {
                c.kill();
            } else if c.poll().is_none() {
                send_sigterm(c.pid());
            }
        }
        self.reap(self.opts.timeouts.terminate_grace);
        let children_exited = rcdpr_bridge::mono_now_ns();
        let rec = match self.recorder.take().map(|h| h.join()) {
            Some(Ok(Err(f))) => f.partial,
            // Stopped after a complete recording: it is the run so far all the same.
            Some(Ok(Ok(rec))) => Some(Box::new(rec)),
            _ => self.partial.take(),
        };
        self.stopped_mono_ns = Some((children_exited, rcdpr_bridge::mono_now_ns()));
        rec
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
