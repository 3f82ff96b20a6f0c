//! The iceoryx2 ports of a role: [`IpcInbox`] (a subscriber with an unbounded local FIFO in
//! front of it, waiting event-driven on the role's [`Waiter`]) and [`IpcOutbox`] (the
//! role's publishers, one per topic it emits). They implement the run-time core's
//! [`Inbox`] / [`Outbox`], so a role drives exactly the runner `rcdpr simulate` drives; their
//! bridge errors reach the core as its [`RuntimeError::Transport`] ([`bridge_failure`]).

use core::time::Duration;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;
use std::time::Instant;

use rcdpr_core::check::{Gate, SampleCheck};
use rcdpr_core::ports::{Inbox, Outbox};
use rcdpr_core::{RuntimeError, Sample, Stage, TransportError, TransportFailure};
use rcdpr_wire::services::{self, Topic};
use rcdpr_wire::{Command, Estimate, Measurement, Message, Plan, Role, TopicKind, Truth};

use crate::control::StatusReporter;
use crate::error::BridgeError;
use crate::transport::{Node, Publisher, Subscriber, Waiter, WakeReason};

/// A bridge error where the run-time core's ports fail: a [`RuntimeError::Transport`] whose
/// [`TransportFailure`] classifies it (the `rcdpr` package's exit code follows from that),
/// the error itself its source (displayed unchanged).
pub fn bridge_failure(e: BridgeError) -> RuntimeError {
    let kind = match &e {
        BridgeError::ProtocolMismatch { .. } | BridgeError::BadHello { .. } => TransportFailure::Protocol,
        BridgeError::Timeout { peer, .. } => TransportFailure::Timeout { peer: *peer },
        BridgeError::PeerSilent { role, .. } | BridgeError::PeerFailed { role, .. } => {
            TransportFailure::PeerGone { peer: *role }
        }
        BridgeError::Terminated => TransportFailure::Terminated,
        BridgeError::Ipc { .. } => TransportFailure::Ipc,
        _ => TransportFailure::Other,
    };
    RuntimeError::Transport(TransportError::new(kind, e))
}

/// What the ports return.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// A subscriber with an unbounded local FIFO in front of it: `poll` moves everything
/// iceoryx2 holds into the FIFO, so a lossless publisher never waits on us while we hold
/// samples for later ticks.
pub struct IpcInbox<'w, T: Message> {
    sub: Subscriber<T>,
    q: VecDeque<T>,
    waiter: &'w Waiter,
    timeout: Duration,
    /// The role that publishes the topic (named in a timeout).
    peer: Option<Role>,
    gate: Gate,
    /// The role's status, beaten while a lockstep wait blocks (so only a stopped or stuck
    /// process goes silent).
    status: Option<Rc<RefCell<StatusReporter>>>,
}

impl<'w, T: Message> IpcInbox<'w, T> {
    /// Subscribes to `topic`; lockstep waits give up after `timeout`.
    pub fn new(
        node: &Node,
        waiter: &'w Waiter,
        topic: Topic<T>,
        capacity: usize,
        timeout: Duration,
    ) -> Result<Self, BridgeError> {
        let peer = match topic.kind() {
            TopicKind::Hello => None,
            t => Some(rcdpr_core::check::publisher_of(t)),
        };
        Ok(Self {
            sub: node.subscriber(topic, capacity)?,
            q: VecDeque::with_capacity(capacity),
            waiter,
            timeout,
            peer,
            gate: Gate::new(topic.kind()),
            status: None,
        })
    }

    /// Re-publishes `status` every heartbeat while a wait blocks.
    pub fn beat_with(&mut self, status: Rc<RefCell<StatusReporter>>) {
        self.status = Some(status);
    }
}

impl<T: Message> Inbox<T> for IpcInbox<'_, T> {
    fn poll(&mut self) -> Result<()> {
        loop {
            self.sub.poll().map_err(bridge_failure)?;
            if self.sub.is_empty() {
                self.gate.admit(&mut self.q)?;
                return Ok(());
            }
            self.q.extend(self.sub.drain());
        }
    }

    fn wait_for(&mut self, t_ns: u64, what: &dyn Fn() -> String) -> Result<()> {
        let start = Instant::now();
        let before = self.gate.check().implausible();
        loop {
            if self.gate.waited(t_ns, before) {
                return Ok(());
            }
            self.poll()?;
            if self.gate.waited(t_ns, before) {
                return Ok(());
            }
            let waited = start.elapsed();
            if waited >= self.timeout {
                return Err(bridge_failure(BridgeError::Timeout { what: what(), waited, peer: self.peer }));
            }
            let mut slice = self.timeout - waited;
            if let Some(st) = &self.status {
                let mut st = st.borrow_mut();
                st.beat().map_err(bridge_failure)?;
                slice = slice.min(st.until_beat());
            }
            if self.waiter.wait(&[&self.sub], slice).map_err(bridge_failure)? == WakeReason::Terminated {
                return Err(bridge_failure(BridgeError::Terminated));
            }
        }
    }

    fn take_newest_upto(&mut self, t_ns: u64) -> Result<Option<T>> {
        Ok(self.gate.take_newest_upto(&mut self.q, t_ns)?)
    }

    fn set_horizon(&mut self, horizon_ns: u64) {
        self.gate.set_horizon(horizon_ns);
    }

    fn rejected(&self) -> &SampleCheck {
        self.gate.check()
    }

    fn take_next_upto(&mut self, t_ns: u64) -> Result<Option<T>> {
        Ok(self.gate.take_next_upto(&mut self.q, t_ns)?)
    }
}

/// The publishers of one role, by topic.
#[derive(Default)]
pub struct IpcOutbox {
    measurement: Option<Publisher<Measurement>>,
    truth: Option<Publisher<Truth>>,
    estimate: Option<Publisher<Estimate>>,
    command: Option<Publisher<Command>>,
    plan: Option<Publisher<Plan>>,
}

impl IpcOutbox {
    /// The publishers stage `S` emits on.
    pub fn for_stage<S: Stage>(node: &Node) -> Result<IpcOutbox, BridgeError> {
        let mut o = IpcOutbox::default();
        // What the role table says the stage publishes.
        for &topic in rcdpr_core::roles::spec(S::ROLE).map_or(&[][..], |r| r.outputs) {
            match topic {
                TopicKind::Measurement => o.measurement = Some(node.publisher(services::MEASUREMENT)?),
                TopicKind::Truth => o.truth = Some(node.publisher(services::TRUTH)?),
                TopicKind::Estimate => o.estimate = Some(node.publisher(services::ESTIMATE)?),
                TopicKind::Command => o.command = Some(node.publisher(services::COMMAND)?),
                TopicKind::Plan => o.plan = Some(node.publisher(services::PLAN)?),
                TopicKind::Hello | TopicKind::Status(_) => {}
            }
        }
        Ok(o)
    }
}

/// A role asked to send on a topic it has no publisher of.
fn no_publisher(topic: &str) -> RuntimeError {
    RuntimeError::Transport(TransportError::new(
        TransportFailure::Other,
        format!("this role has no publisher on {topic}"),
    ))
}

fn put_as_is<T: Message>(p: &mut Option<Publisher<T>>, mut s: T, topic: &str) -> Result<()> {
    let p = p.as_mut().ok_or_else(|| no_publisher(topic))?;
    s.header_mut().t_wall_send_ns = rcdpr_wire::wall_now_ns();
    p.send_raw(s).map_err(bridge_failure)
}

impl IpcOutbox {
    /// Sends `sample` with its header as it is (only the wall stamp set), notified: what a
    /// test's misbehaving role uses to send a header of its own making.
    pub fn send_as_is(&mut self, sample: Sample) -> Result<()> {
        match sample {
            Sample::Measurement(s) => put_as_is(&mut self.measurement, s, "plant/measurement"),
            Sample::Truth(s) => put_as_is(&mut self.truth, s, "plant/truth"),
            Sample::Estimate(s) => put_as_is(&mut self.estimate, s, "estimator/estimate"),
            Sample::Command(s) => put_as_is(&mut self.command, s, "controller/command"),
            Sample::Plan(s) => put_as_is(&mut self.plan, s, "controller/plan"),
        }
    }
}

fn put<T: Message>(p: &mut Option<Publisher<T>>, s: T, notify: bool, topic: &str) -> Result<()> {
    let p = p.as_mut().ok_or_else(|| no_publisher(topic))?;
    let t = s.header().t_sim_ns;
    if notify { p.send(t, s) } else { p.send_quiet(t, s) }.map(drop).map_err(bridge_failure)
}

impl Outbox for IpcOutbox {
    fn send(&mut self, sample: Sample, notify: bool) -> Result<()> {
        match sample {
            Sample::Measurement(s) => put(&mut self.measurement, s, notify, "plant/measurement"),
            Sample::Truth(s) => put(&mut self.truth, s, notify, "plant/truth"),
            Sample::Estimate(s) => put(&mut self.estimate, s, notify, "estimator/estimate"),
            Sample::Command(s) => put(&mut self.command, s, notify, "controller/command"),
            Sample::Plan(s) => put(&mut self.plan, s, notify, "controller/plan"),
        }
    }
}
