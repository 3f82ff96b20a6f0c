//! Ports: one receive interface ([`Inbox`]) and one send interface ([`Outbox`]) for the
//! samples of the wire, with an in-memory implementation here ([`MemBus`], [`MemInbox`]:
//! `rcdpr simulate`, one thread) and an iceoryx2 one in `rcdpr_bridge::ports` (`rcdpr
//! launch`, one process per role). The stage drivers ([`super::driver`]) only ever see
//! these traits, so a run steps the same code over either.
//!
//! # Where a channel's samples can be acted on in sim time
//!
//! A wrapper that implements [`Inbox`] around another is the place for channel impairments
//! (delay, jitter, drop, decimation): it sees every sample of one channel at the consumer,
//! with its original stamp, and decides when (in sim time) the consumer may use it. The
//! driver calls the same methods with the same sim times in `simulate` and in `launch`'s
//! lockstep, so a wrapper that decides from the sample's stamp, sequence number and the
//! run's seed alone acts identically in both. Its contract:
//! - [`Inbox::wait_for`]`(t)` is about the *producer's progress*: it returns once the inner
//!   port has delivered a sample stamped ≥ `t` (delayed or not), so lockstep never waits
//!   for a sample the wrapper holds back;
//! - [`Inbox::take_newest_upto`]`(t)` returns the newest sample whose *release* time is
//!   ≤ `t`, keeping the stamp it was sent with (the consumer sees it later, and knows how
//!   old it is); dropped samples are never returned.
//!
//! # The checks every inbox applies
//!
//! Before any sample reaches a stage, both implementations pass it through a
//! [`super::check::Gate`]: wrong protocol or source, a repeated or decreasing sequence
//! number, a stamp not after the previous one or beyond the consumer's horizon, a NaN or ∞
//! in any field — rejected, counted ([`Inbox::rejected`]), never returned; too many fail the
//! run naming the publisher. A lockstep wait ([`Inbox::wait_for`]) follows the producer's
//! progress through rejected samples too (their tick then goes stale), so one bad sample
//! does not hang a lockstep run. An impairment wrapper goes *behind* the gate (it sees
//! checked samples), so the checks act identically with or without it.

use core::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use rcdpr_wire::{Command, Estimate, Measurement, Message, Plan, Truth};

use super::check::{Gate, SampleCheck};
use super::error::RuntimeError;
use super::stage::Sample;

/// What the ports return.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// The receiving end of one channel, as a stage driver uses it.
pub trait Inbox<T: Message> {
    /// Moves every sample that has arrived into the port's queue; never blocks.
    fn poll(&mut self) -> Result<()>;
    /// Lockstep: returns once a sample stamped ≥ `t_ns` is queued. `what` names the sample
    /// for an error (timeout, dead peer, or, in memory, a schedule that ran a consumer
    /// before its producer).
    fn wait_for(&mut self, t_ns: u64, what: &dyn Fn() -> String) -> Result<()>;
    /// Removes every queued sample stamped ≤ `t_ns` and returns the newest of them; later
    /// ones stay queued. Only samples that passed the checks are returned; an error once
    /// the channel has had too many bad ones.
    fn take_newest_upto(&mut self, t_ns: u64) -> Result<Option<T>>;
    /// The latest stamp a sample may plausibly carry from now on (the driver sets it
    /// before each tick: [`super::check`], "the horizon").
    fn set_horizon(&mut self, horizon_ns: u64);
    /// The checks of this inbox, with what they rejected.
    fn rejected(&self) -> &SampleCheck;
    /// Removes and returns the oldest queued checked sample if it is stamped ≤ `t_ns` (a
    /// wrapper that sees every sample, e.g. [`super::impair::Impaired`], reads with it).
    fn take_next_upto(&mut self, t_ns: u64) -> Result<Option<T>>;
    /// Whether the port holds samples back ([`super::impair::Impaired`]): the newest sample
    /// stamped ≤ a tick may then be older than the schedule's lockstep bound, by design.
    fn impaired(&self) -> bool {
        false
    }
}

/// The sending end of a stage: publishes each sample on its topic's channel.
pub trait Outbox {
    /// Publishes `sample`; `notify`: wake consumers that may be blocked on it.
    fn send(&mut self, sample: Sample, notify: bool) -> Result<()>;
}

type Queue<T> = Rc<RefCell<VecDeque<T>>>;

/// One in-memory channel: every published sample is appended to each subscriber's queue.
#[derive(Debug)]
pub struct MemTopic<T> {
    subscribers: Vec<Queue<T>>,
}

impl<T> Default for MemTopic<T> {
    fn default() -> Self {
        MemTopic { subscribers: Vec::new() }
    }
}

impl<T: Message> MemTopic<T> {
    /// A new subscriber; it receives every sample published from now on (checked as a
    /// sample of the data topic of type `T`).
    pub fn subscribe(&mut self) -> MemInbox<T> {
        self.subscribe_as(super::check::topic_of::<T>())
    }
    /// A new subscriber of `topic`; it receives every sample published from now on.
    pub fn subscribe_as(&mut self, topic: rcdpr_wire::TopicKind) -> MemInbox<T> {
        let q: Queue<T> = Rc::default();
        self.subscribers.push(q.clone());
        MemInbox { q, gate: Gate::new(topic) }
    }
    /// Appends `v` to every subscriber's queue (what the producer's [`Outbox`] does).
    pub fn publish(&self, v: T) {
        for s in &self.subscribers {
            s.borrow_mut().push_back(v);
        }
    }
}

/// The receiving end of an in-memory channel, checked ([`Gate`]).
#[derive(Debug)]
pub struct MemInbox<T> {
    q: Queue<T>,
    gate: Gate,
}

impl<T: Message> MemInbox<T> {
    /// Takes the oldest queued sample (unchecked).
    pub fn pop(&mut self) -> Option<T> {
        self.q.borrow_mut().pop_front()
    }
}

impl<T: Message> Inbox<T> for MemInbox<T> {
    fn poll(&mut self) -> Result<()> {
        self.gate.admit(&mut self.q.borrow_mut())?;
        Ok(())
    }
    fn wait_for(&mut self, t_ns: u64, what: &dyn Fn() -> String) -> Result<()> {
        let before = self.gate.check().implausible();
        self.gate.admit(&mut self.q.borrow_mut())?;
        if self.gate.waited(t_ns, before) { Ok(()) } else { Err(RuntimeError::NotPublished { awaited: what() }) }
    }
    fn take_newest_upto(&mut self, t_ns: u64) -> Result<Option<T>> {
        Ok(self.gate.take_newest_upto(&mut self.q.borrow_mut(), t_ns)?)
    }
    fn set_horizon(&mut self, horizon_ns: u64) {
        self.gate.set_horizon(horizon_ns);
    }
    fn rejected(&self) -> &SampleCheck {
        self.gate.check()
    }
    fn take_next_upto(&mut self, t_ns: u64) -> Result<Option<T>> {
        Ok(self.gate.take_next_upto(&mut self.q.borrow_mut(), t_ns)?)
    }
}

/// The five data channels of a run in memory; every stage sends into it.
#[derive(Debug, Default)]
pub struct MemBus {
    /// `plant/measurement`.
    pub measurement: MemTopic<Measurement>,
    /// `plant/truth`.
    pub truth: MemTopic<Truth>,
    /// `estimator/estimate`.
    pub estimate: MemTopic<Estimate>,
    /// `controller/command`.
    pub command: MemTopic<Command>,
    /// `controller/plan`.
    pub plan: MemTopic<Plan>,
}

impl Outbox for MemBus {
    fn send(&mut self, sample: Sample, _notify: bool) -> Result<()> {
        match sample {
            Sample::Measurement(s) => self.measurement.publish(s),
            Sample::Truth(s) => self.truth.publish(s),
            Sample::Estimate(s) => self.estimate.publish(s),
            Sample::Command(s) => self.command.publish(s),
            Sample::Plan(s) => self.plan.publish(s),
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamped(t_ns: u64) -> Command {
        let mut c = Command::default();
        c.header.t_sim_ns = t_ns;
        c.header.seq = t_ns;
        c.header.protocol = rcdpr_wire::PROTOCOL_VERSION;
        c.header.source = rcdpr_wire::Role::Controller.code();
        c
    }

    #[test]
    fn every_subscriber_gets_every_sample_and_takes_the_newest_up_to_a_stamp() {
        let mut bus = MemBus::default();
        let mut a = bus.command.subscribe();
        let mut b = bus.command.subscribe();
        a.set_horizon(u64::MAX);
        for t in [0, 20, 40] {
            bus.send(Sample::Command(stamped(t)), true).unwrap();
        }
        assert!(a.wait_for(40, &|| "x".into()).is_ok());
        let e = a.wait_for(60, &|| "the command of tick 60".into()).unwrap_err().to_string();
        assert!(e.contains("schedule violation: the command of tick 60"), "{e}");
        assert_eq!(a.take_newest_upto(30).unwrap().map(|c| c.header.t_sim_ns), Some(20));
        assert_eq!(a.take_newest_upto(30).unwrap(), None, "taken");
        assert_eq!(a.take_newest_upto(40).unwrap().map(|c| c.header.t_sim_ns), Some(40));
        assert_eq!(b.pop().map(|c| c.header.t_sim_ns), Some(0), "b has its own queue");
    }
}
