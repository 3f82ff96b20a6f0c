//! A role's connection to its run, apart from its stage: the hello handshake, its status
//! (state changes and heartbeat), and the launcher's status (start, done, failed).
//!
//! Start-up: hello (protocol check, refused with a message naming both versions), status
//! `Starting`, the stage and all its ports, status `Ready`; then the role waits for the
//! launcher's `Running`, refusing a mismatched hello up to then. After its last tick a
//! role reports `Done` and keeps its ports open until the launcher is done (or failed, or
//! [`Timeouts::linger`] passes), so no subscriber can lose a sample because its publisher
//! went away. A failing role likewise keeps its `Failed` status published until the
//! launcher reports `Done` or `Failed`, for at most [`Timeouts::failed_linger`]: iceoryx2
//! delivers a sample of a publisher that is gone only to a subscriber that had received
//! from it while it lived, so a monitor polling every 20 ms could otherwise miss the
//! `Failed` of a role that fails within a few milliseconds of its start.

use std::cell::RefCell;
use std::rc::Rc;
use std::time::Instant;

use anyhow::anyhow;
use rcdpr_bridge::services;
use rcdpr_bridge::transport::WakeSource;
use rcdpr_bridge::{
    BridgeError, Handshake, Node, RealtimeClock, Role, RunState, Status, StatusReporter, Subscriber, Waiter, WakeReason,
};

use super::{RoleError, RoleOptions};
use crate::scenario::{ClockKind, Scenario};
use crate::timeouts::Timeouts;

/// How often a failing role re-publishes its `Failed` while it waits for the launcher's
/// ([`Session::fail`]).
const FAILED_RESEND: std::time::Duration = std::time::Duration::from_millis(10);

/// One process's hello, status and view of the launcher.
pub struct Session {
    hello: Handshake,
    status: Rc<RefCell<StatusReporter>>,
    launcher: Subscriber<Status>,
    launcher_state: Option<RunState>,
    /// The launcher's `Running` has arrived, with its realtime start (`t0_mono_ns`).
    running_stamp: Option<u64>,
    timeouts: Timeouts,
}

impl Session {
    /// Hello and status `Starting`; the heartbeat of a `realtime` or lockstep run.
    pub fn open(node: &Node, timeouts: Timeouts, realtime: bool) -> Result<Session, BridgeError> {
        let launcher = node.subscriber(services::status(Role::Launcher), 16)?;
        let hello = Handshake::new(node)?;
        let status = StatusReporter::new(node, timeouts.heartbeat_for(realtime))?;
        Ok(Session {
            hello,
            status: Rc::new(RefCell::new(status)),
            launcher,
            launcher_state: None,
            running_stamp: None,
            timeouts,
        })
    }

    /// Notes a completed tick (heartbeat).
    pub fn tick(&mut self, t_sim_ns: u64) -> Result<(), BridgeError> {
        self.status.borrow_mut().tick(t_sim_ns)
    }

    /// A tick the stage skipped (realtime, no new input): the process is alive, so its
    /// heartbeat goes on, with its last completed tick unchanged.
    pub fn beat(&mut self) -> Result<(), BridgeError> {
        self.status.borrow_mut().beat()?;
        Ok(())
    }

    /// The status reporter, for the waits of the role's inbox to beat from.
    pub fn status(&self) -> Rc<RefCell<StatusReporter>> {
        self.status.clone()
    }

    fn poll_launcher(&mut self) -> Result<(), BridgeError> {
        self.launcher.poll()?;
        for s in self.launcher.drain() {
            let state = s.run_state();
            if state == Some(RunState::Running) && self.running_stamp.is_none() {
                self.running_stamp = Some(s.t0_mono_ns);
            }
            self.launcher_state = state;
        }
        Ok(())
    }

    /// Reports `Ready`, then waits for the launcher's `Running` (refusing mismatched hellos
    /// on the way); returns the realtime clock of the run, `None` in lockstep.
    pub fn ready_and_wait_start(
        &mut self,
        s: &Scenario,
        opts: &RoleOptions,
        waiter: &Waiter,
    ) -> Result<Option<RealtimeClock>, RoleError> {
        self.hello.poll()?;
        self.status.borrow_mut().set(RunState::Ready, 0)?;
        let start = Instant::now();
        loop {
            self.hello.poll()?;
            self.poll_launcher()?;
            if self.running_stamp.is_some() {
                break;
            }
            if self.launcher_state == Some(RunState::Failed) {
                return Err(RoleError::Other(anyhow!("the launcher reported failure before the start")));
            }
            let waited = start.elapsed();
            if waited >= self.timeouts.peer {
                return Err(BridgeError::Timeout {
                    what: format!("the launcher of run {} to start the run (status Running)", opts.run),
                    waited,
                    peer: Some(Role::Launcher),
                }
                .into());
            }
            // Re-sent every heartbeat: a launcher or monitor that subscribed late gets it.
            self.status.borrow_mut().beat()?;
            let sources: [&dyn WakeSource; 2] = [&self.hello, &self.launcher];
            let until_beat = self.status.borrow().until_beat();
            if waiter.wait(&sources, until_beat)? == WakeReason::Terminated {
                return Err(BridgeError::Terminated.into());
            }
        }
        self.status.borrow_mut().set(RunState::Running, 0)?;
        match s.file.run.clock {
            ClockKind::Lockstep => Ok(None),
            ClockKind::Realtime => {
                // The default 50 µs timer slack is a quarter of a 1 kHz period at speed 5.
                let _ = rustix::thread::set_current_timer_slack(core::num::NonZeroU64::new(1));
                let t0 = match (opts.t0_mono_ns, self.running_stamp) {
                    (Some(t0), _) => t0,
                    (None, Some(t0)) if t0 > 0 => t0,
                    _ => {
                        return Err(RoleError::Other(anyhow!(
                            "the launcher's Running status carries no realtime start (t0_mono_ns = 0); \
                             give one with --t0-mono-ns"
                        )));
                    }
                };
                Ok(Some(RealtimeClock::from_mono(t0, s.file.run.speed).map_err(BridgeError::from)?))
            }
        }
    }

    /// Reports `Done`, then stays until the launcher is done (or failed, or the linger time).
    pub fn done_and_linger(&mut self, waiter: &Waiter) -> Result<(), BridgeError> {
        self.status.borrow_mut().set(RunState::Done, 0)?;
        let start = Instant::now();
        while start.elapsed() < self.timeouts.linger {
            self.poll_launcher()?;
            if matches!(self.launcher_state, Some(RunState::Done | RunState::Failed)) {
                break;
            }
            self.status.borrow_mut().beat()?;
            let sources: [&dyn WakeSource; 1] = [&self.launcher];
            let until_beat = self.status.borrow().until_beat();
            if waiter.wait(&sources, until_beat)? == WakeReason::Terminated {
                break;
            }
        }
        Ok(())
    }

    /// Reports `Failed` with the status error code `error`, then stays (re-publishing it
    /// every `FAILED_RESEND`, 10 ms: each send also hands the history to a subscriber that
    /// connected since) until the launcher reports `Done` or `Failed`, at most
    /// [`Timeouts::failed_linger`].
    pub fn fail(&mut self, error: u32, waiter: &Waiter) {
        let start = Instant::now();
        loop {
            // Best effort: the role is failing anyway, and its exit code says how.
            let _ = self.status.borrow_mut().set(RunState::Failed, error);
            let left = self.timeouts.failed_linger.saturating_sub(start.elapsed());
            if left.is_zero()
                || self.poll_launcher().is_err()
                || matches!(self.launcher_state, Some(RunState::Done | RunState::Failed))
            {
                break;
            }
            let sources: [&dyn WakeSource; 1] = [&self.launcher];
            match waiter.wait(&sources, left.min(FAILED_RESEND)) {
                // A pending SIGINT/SIGTERM ends every wait at once: sleep instead.
                Ok(WakeReason::Terminated) | Err(_) => std::thread::sleep(left.min(FAILED_RESEND)),
                Ok(_) => {}
            }
        }
    }
}
