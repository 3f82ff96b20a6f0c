//! The control plane: the hello handshake with its protocol-version check, status
//! reporting (state changes and heartbeats) and watching the peers' status.
//!
//! Start-up, as `bridge/README.md` describes it: every process creates its node, its
//! [`Handshake`] (which announces its hello) and all its publishers and subscribers, then
//! reports [`RunState::Ready`]; the launcher waits for every role's hello (refusing a
//! version mismatch) and `Ready`, then the stages run. Both sides of a mismatch refuse: a
//! newcomer sees the older hellos in the service history, the others see its hello.

use core::time::Duration;
use std::time::Instant;

use crate::error::BridgeError;
use crate::transport::{Node, Publisher, Subscriber, Waiter, WakeHandle, WakeReason, WakeSource};
use rcdpr_wire::PROTOCOL_VERSION;
use rcdpr_wire::clock::mono_now_ns;
use rcdpr_wire::samples::{HELLO_MAGIC, Hello, Role, RunState, Status};
use rcdpr_wire::services;

/// Checks a received hello: right magic and our protocol version.
pub fn check_hello(hello: &Hello) -> Result<(), BridgeError> {
    if hello.magic != HELLO_MAGIC {
        return Err(BridgeError::BadHello { pid: hello.pid, magic: hello.magic, expected: HELLO_MAGIC });
    }
    if hello.header.protocol != PROTOCOL_VERSION {
        return Err(BridgeError::ProtocolMismatch {
            ours: PROTOCOL_VERSION,
            theirs: hello.header.protocol,
            role: Role::from_code(hello.role),
            role_code: hello.role,
            pid: hello.pid,
        });
    }
    Ok(())
}

/// Our hello on `control/hello`, and the hellos of everyone else.
///
/// Keep it alive for the whole run: the hello publisher's history (1 sample) is what a
/// process that connects later sees.
#[derive(Debug)]
pub struct Handshake {
    publisher: Publisher<Hello>,
    subscriber: Subscriber<Hello>,
    seen: [Option<Hello>; Role::ALL.len()],
    role: u32,
}

impl Handshake {
    /// Subscribes to the hello service and announces our hello (role, version, pid).
    pub fn new(node: &Node) -> Result<Handshake, BridgeError> {
        let subscriber = node.subscriber(services::HELLO, 64)?;
        let mut publisher = node.publisher(services::HELLO)?;
        let hello = Hello { magic: HELLO_MAGIC, role: node.role().code(), pid: std::process::id(), ..Hello::default() };
        publisher.send(0, hello)?;
        Ok(Handshake { publisher, subscriber, seen: [None; Role::ALL.len()], role: node.role().code() })
    }

    /// Takes the hellos received so far; the first one that fails [`check_hello`] is
    /// returned as the error (and not recorded as seen). When a peer appears that we have
    /// not seen before (new role or new pid), we announce our hello again, so that a peer
    /// that subscribed after our first hello hears from us (history alone is delivered
    /// only when a publisher next sends). Call it from the start-up wait loop.
    pub fn poll(&mut self) -> Result<(), BridgeError> {
        self.subscriber.poll()?;
        let mut result = Ok(());
        let mut new_peer = false;
        let me = std::process::id();
        for hello in self.subscriber.drain() {
            match check_hello(&hello) {
                Ok(()) => {
                    if let Some(role) = Role::from_code(hello.role) {
                        let slot = &mut self.seen[role.code() as usize - 1];
                        let is_me = hello.pid == me && hello.role == self.role;
                        if !is_me && slot.is_none_or(|h| h.pid != hello.pid) {
                            new_peer = true;
                        }
                        *slot = Some(hello);
                    }
                }
                Err(e) => {
                    if result.is_ok() {
                        result = Err(e);
                    }
                }
            }
        }
        if new_peer {
            self.announce_again()?;
        }
        result
    }

    /// The last valid hello seen from `role`.
    pub fn seen(&self, role: Role) -> Option<&Hello> {
        self.seen[role.code() as usize - 1].as_ref()
    }

    /// Waits until a valid hello from each of `roles` has arrived. Errors: a mismatch
    /// ([`BridgeError::ProtocolMismatch`]), [`BridgeError::Timeout`] naming the missing
    /// roles, [`BridgeError::Terminated`].
    pub fn wait_for(&mut self, waiter: &Waiter, roles: &[Role], timeout: Duration) -> Result<(), BridgeError> {
        let start = Instant::now();
        loop {
            self.poll()?;
            let missing: Vec<Role> = roles.iter().copied().filter(|r| self.seen(*r).is_none()).collect();
            if missing.is_empty() {
                return Ok(());
            }
            let waited = start.elapsed();
            if waited >= timeout {
                let names: Vec<&str> = missing.iter().map(|r| r.name()).collect();
                return Err(BridgeError::Timeout {
                    what: format!("the hello of: {}", names.join(", ")),
                    waited,
                    peer: missing.first().copied(),
                });
            }
            if waiter.wait(&[&self.subscriber], timeout - waited)? == WakeReason::Terminated {
                return Err(BridgeError::Terminated);
            }
        }
    }

    /// Sends our hello again.
    pub fn announce_again(&mut self) -> Result<(), BridgeError> {
        let hello = Hello { magic: HELLO_MAGIC, role: self.role, pid: std::process::id(), ..Hello::default() };
        self.publisher.send(0, hello).map(|_| ())
    }
}

impl WakeSource for Handshake {
    fn wake_handle(&self) -> WakeHandle<'_> {
        self.subscriber.wake_handle()
    }
}

/// Publishes this process's [`Status`] on `<role>/status`: immediately on every state
/// change, and as a heartbeat when `heartbeat` (monotonic time) has passed since the last
/// send, from [`Self::tick`] while stepping and [`Self::beat`] while waiting.
#[derive(Debug)]
pub struct StatusReporter {
    publisher: Publisher<Status>,
    status: Status,
    heartbeat_ns: u64,
    last_sent_ns: u64,
}

impl StatusReporter {
    /// Creates the publisher and sends `Starting`.
    pub fn new(node: &Node, heartbeat: Duration) -> Result<StatusReporter, BridgeError> {
        let publisher = node.publisher(services::status(node.role()))?;
        let status = Status {
            role: node.role().code(),
            pid: std::process::id(),
            state: RunState::Starting.code(),
            ..Status::default()
        };
        let mut r = StatusReporter { publisher, status, heartbeat_ns: heartbeat.as_nanos() as u64, last_sent_ns: 0 };
        r.send()?;
        Ok(r)
    }
    /// Changes the state (and error code, 0 unless `Failed`) and sends at once
    /// (`t0_mono_ns` unchanged: 0 unless [`StatusReporter::set_running`] set it).
    pub fn set(&mut self, state: RunState, error: u32) -> Result<(), BridgeError> {
        self.status.state = state.code();
        self.status.error = error;
        self.send()
    }
    /// The launcher's start of the run: `Running` carrying the shared realtime start
    /// `t0_mono_ns` (`CLOCK_MONOTONIC` ns, [`crate::clock::mono_now_ns`] scale; 0 in a
    /// lockstep run), sent at once. Every later status of this reporter carries it too.
    pub fn set_running(&mut self, t0_mono_ns: u64) -> Result<(), BridgeError> {
        self.status.t0_mono_ns = t0_mono_ns;
        self.set(RunState::Running, 0)
    }
    /// Notes that the tick stamped `t_sim_ns` is complete; sends a heartbeat if one is due.
    pub fn tick(&mut self, t_sim_ns: u64) -> Result<(), BridgeError> {
        self.status.header.t_sim_ns = t_sim_ns;
        self.status.ticks += 1;
        self.beat().map(|_| ())
    }
    /// Re-sends the current status (no tick counted) if a heartbeat period has passed since
    /// the last send; returns whether it sent. Call it from every loop that waits rather
    /// than ticks (a launcher, a role waiting for a peer or for `Running`), with a wait
    /// timeout of at most [`StatusReporter::until_beat`], so the status goes out at least
    /// every heartbeat period as the contract requires.
    pub fn beat(&mut self) -> Result<bool, BridgeError> {
        if self.until_beat().is_zero() {
            self.send()?;
            return Ok(true);
        }
        Ok(false)
    }
    /// Time until the next heartbeat is due (zero if it is).
    pub fn until_beat(&self) -> Duration {
        let next = self.last_sent_ns.saturating_add(self.heartbeat_ns);
        Duration::from_nanos(next.saturating_sub(mono_now_ns()))
    }
    /// The heartbeat period.
    pub fn heartbeat(&self) -> Duration {
        Duration::from_nanos(self.heartbeat_ns)
    }
    /// The current status.
    pub fn status(&self) -> &Status {
        &self.status
    }
    fn send(&mut self) -> Result<(), BridgeError> {
        let t = self.status.header.t_sim_ns;
        self.publisher.send(t, self.status)?;
        self.last_sent_ns = mono_now_ns();
        Ok(())
    }
}

/// Watches the status of some roles: last status, when it arrived, failures, silence.
#[derive(Debug)]
pub struct PeerMonitor {
    peers: Vec<Peer>,
}

/// One watched role: its status subscriber and its last status with the time it came
/// (`CLOCK_MONOTONIC` ns, so a step of the system clock fakes no silence).
type Peer = (Role, Subscriber<Status>, Option<(Status, u64)>);

impl PeerMonitor {
    /// Subscribes to the status of each of `roles` (history: the last status is delivered
    /// even if it was sent before).
    pub fn new(node: &Node, roles: &[Role]) -> Result<PeerMonitor, BridgeError> {
        let peers = roles
            .iter()
            .map(|&r| Ok((r, node.subscriber(services::status(r), 16)?, None)))
            .collect::<Result<Vec<_>, BridgeError>>()?;
        Ok(PeerMonitor { peers })
    }
    /// Takes the received statuses.
    pub fn poll(&mut self) -> Result<(), BridgeError> {
        let now = mono_now_ns();
        for (_, sub, last) in &mut self.peers {
            sub.poll()?;
            if let Some(s) = sub.drain().next_back() {
                *last = Some((s, now));
            }
        }
        Ok(())
    }
    /// The last status of `role`.
    pub fn status(&self, role: Role) -> Option<&Status> {
        self.peers.iter().find(|p| p.0 == role).and_then(|p| p.2.as_ref().map(|(s, _)| s))
    }
    /// True when every watched role's last status is `state`.
    pub fn all_in(&self, state: RunState) -> bool {
        self.peers.iter().all(|p| p.2.is_some_and(|(s, _)| s.run_state() == Some(state)))
    }
    /// Errors if a watched role reported `Failed` ([`BridgeError::PeerFailed`]) or, having
    /// reported before and not being `Done`, has been silent longer than `max_silence`
    /// ([`BridgeError::PeerSilent`]).
    ///
    /// Of several silent roles the one silent longest is named: the one that stopped first,
    /// not one that went quiet waiting for it.
    pub fn check(&self, max_silence: Duration) -> Result<(), BridgeError> {
        let now = mono_now_ns();
        let mut silent: Option<(Role, Duration)> = None;
        for (role, _, last) in &self.peers {
            if let Some((s, at)) = last {
                match s.run_state() {
                    Some(RunState::Failed) => {
                        return Err(BridgeError::PeerFailed { role: *role, code: s.error });
                    }
                    Some(RunState::Done) => {}
                    _ => {
                        let quiet = Duration::from_nanos(now.saturating_sub(*at));
                        if quiet > max_silence && silent.is_none_or(|(_, d)| quiet > d) {
                            silent = Some((*role, quiet));
                        }
                    }
                }
            }
        }
        match silent {
            Some((role, silent_for)) => Err(BridgeError::PeerSilent { role, silent_for }),
            None => Ok(()),
        }
    }

    /// When the next silence check can first fail: the time until the earliest watched
    /// running role would have been silent longer than `max_silence` (zero if one has).
    pub fn until_silent(&self, max_silence: Duration) -> Duration {
        let now = mono_now_ns();
        self.peers
            .iter()
            .filter_map(|(_, _, last)| *last)
            .filter(|(s, _)| !matches!(s.run_state(), Some(RunState::Done | RunState::Failed)))
            .map(|(_, at)| Duration::from_nanos((at + max_silence.as_nanos() as u64 + 1).saturating_sub(now)))
            .min()
            .unwrap_or(Duration::MAX)
    }
    /// Waits until every watched role reports `state`, checking failures on the way.
    pub fn wait_all(&mut self, waiter: &Waiter, state: RunState, timeout: Duration) -> Result<(), BridgeError> {
        let start = Instant::now();
        loop {
            self.poll()?;
            self.check(Duration::MAX)?;
            if self.all_in(state) {
                return Ok(());
            }
            let waited = start.elapsed();
            if waited >= timeout {
                let missing: Vec<Role> = self
                    .peers
                    .iter()
                    .filter(|p| !p.2.is_some_and(|(s, _)| s.run_state() == Some(state)))
                    .map(|p| p.0)
                    .collect();
                let names: Vec<&str> = missing.iter().map(|r| r.name()).collect();
                return Err(BridgeError::Timeout {
                    what: format!("status {state:?} from: {}", names.join(", ")),
                    waited,
                    peer: missing.first().copied(),
                });
            }
            let sources: Vec<&dyn WakeSource> = self.peers.iter().map(|p| &p.1 as &dyn WakeSource).collect();
            if waiter.wait(&sources, timeout - waited)? == WakeReason::Terminated {
                return Err(BridgeError::Terminated);
            }
        }
    }
    /// The subscribers, to wait on together with other sources.
    pub fn sources(&self) -> Vec<&dyn WakeSource> {
        self.peers.iter().map(|p| &p.1 as &dyn WakeSource).collect()
    }
}
