//! The typed ports of one topic: a [`Publisher`] stamps each sample's header, sends it
//! zero-copy and notifies the paired event service; a [`Subscriber`] drains iceoryx2 into a
//! local queue of fixed capacity ([`SubscriberStats`] counts what it saw) and, as a
//! [`WakeSource`], can be slept on with a [`Waiter`].

use core::time::Duration;
use std::collections::VecDeque;
use std::time::Instant;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ipc;

use super::waiter::{Waiter, WakeHandle, WakeReason, WakeSource};
use crate::error::BridgeError;
use rcdpr_wire::PROTOCOL_VERSION;
use rcdpr_wire::clock::wall_now_ns;
use rcdpr_wire::samples::Role;
use rcdpr_wire::wire::Message;

/// Publishes samples of one topic: stamps the header, writes into loaned shared memory,
/// sends, then notifies the paired event service.
#[derive(Debug)]
pub struct Publisher<T: Message> {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    seq: u64,
    source: u32,
    name: String,
}

impl<T: Message> Publisher<T> {
    /// The port pair [`Node::publisher`](super::Node::publisher) created, sending as role
    /// code `source`, first sequence number 0.
    pub(super) fn new(
        publisher: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
        notifier: Notifier<ipc::Service>,
        source: u32,
        name: String,
    ) -> Publisher<T> {
        Publisher { publisher, notifier, seq: 0, source, name }
    }

    /// Stamps `sample`'s header (`seq` = next sequence number, `t_sim_ns`, `t_wall_send_ns` =
    /// now, `protocol`, `source` = our role), sends it and notifies. Returns the header sent.
    /// Under [`Delivery::Lossless`] this waits while a subscriber's buffer is full.
    ///
    /// [`Delivery::Lossless`]: crate::Delivery::Lossless
    pub fn send(&mut self, t_sim_ns: u64, sample: T) -> Result<rcdpr_wire::Header, BridgeError> {
        self.send_with(t_sim_ns, sample, true)
    }

    /// As [`Publisher::send`] but without the notification: for a sample no subscriber
    /// blocks on (the contract says which, `bridge/README.md` "Notifications"). Waking a
    /// sleeping consumer for a sample it does not wait for costs it a context switch and
    /// the publisher a system call per listener.
    pub fn send_quiet(&mut self, t_sim_ns: u64, sample: T) -> Result<rcdpr_wire::Header, BridgeError> {
        self.send_with(t_sim_ns, sample, false)
    }

    fn send_with(&mut self, t_sim_ns: u64, mut sample: T, notify: bool) -> Result<rcdpr_wire::Header, BridgeError> {
        let h = sample.header_mut();
        h.seq = self.seq;
        h.t_sim_ns = t_sim_ns;
        h.t_wall_send_ns = wall_now_ns();
        h.protocol = PROTOCOL_VERSION;
        h.source = self.source;
        let header = *h;
        self.put(sample)?;
        if notify {
            self.notify()?;
        }
        self.seq += 1;
        Ok(header)
    }

    /// Sends `sample` exactly as given (header untouched) and notifies: for replaying a
    /// recording, relaying, or a test that impersonates another peer.
    pub fn send_raw(&mut self, sample: T) -> Result<(), BridgeError> {
        self.put(sample)?;
        self.notify()
    }

    fn put(&mut self, sample: T) -> Result<(), BridgeError> {
        let uninit = self.publisher.loan_uninit().map_err(|e| BridgeError::ipc("loan sample", &self.name, e))?;
        uninit.write_payload(sample).send().map_err(|e| BridgeError::ipc("send sample", &self.name, e))?;
        Ok(())
    }

    /// Notifies the paired event service (what [`Publisher::send`] does after the sample).
    /// iceoryx2 makes a system call only for a listener that has taken its previous
    /// notification; one still pending absorbs it.
    pub fn notify(&self) -> Result<(), BridgeError> {
        self.notifier.notify().map_err(|e| BridgeError::ipc("notify", &self.name, e))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last send and delivers the service
    /// history to them (iceoryx2 does this implicitly on every send).
    pub fn update_connections(&self) -> Result<(), BridgeError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher.update_connections().map_err(|e| BridgeError::ipc("update connections", &self.name, e))
    }

    /// The sequence number the next [`Publisher::send`] will use.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }
    /// The service name.
    pub fn service_name(&self) -> &str {
        &self.name
    }
}

/// Counters of a [`Subscriber`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// Samples taken from iceoryx2.
    pub received: u64,
    /// Samples dropped from the local queue because it was full ([`Delivery::LatestWins`]).
    ///
    /// [`Delivery::LatestWins`]: crate::Delivery::LatestWins
    pub dropped: u64,
    /// Sequence numbers skipped (samples iceoryx2 overwrote before we read them). A
    /// sequence number going backwards (a replacement publisher) is not a gap.
    pub seq_gaps: u64,
}

/// Receives samples of one topic into a local queue of fixed capacity (allocated once).
///
/// [`Subscriber::poll`] moves everything iceoryx2 holds into the queue. Under
/// [`Delivery::Lossless`] it stops when the queue is full, leaving the rest in iceoryx2 (so
/// the publisher waits: nothing is lost); under [`Delivery::LatestWins`] the oldest queued
/// sample is dropped instead.
///
/// [`Delivery::Lossless`]: crate::Delivery::Lossless
/// [`Delivery::LatestWins`]: crate::Delivery::LatestWins
#[derive(Debug)]
pub struct Subscriber<T: Message> {
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    queue: VecDeque<T>,
    capacity: usize,
    lossless: bool,
    last_seq: Option<u64>,
    stats: SubscriberStats,
    name: String,
    peer: Option<Role>,
}

impl<T: Message> Subscriber<T> {
    /// The port pair [`Node::subscriber`](super::Node::subscriber) created, with an empty
    /// queue of `capacity` (allocated now); `lossless` for [`Delivery::Lossless`], `peer` the
    /// role that publishes the topic (named in a timeout).
    ///
    /// [`Delivery::Lossless`]: crate::Delivery::Lossless
    pub(super) fn new(
        subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
        listener: Listener<ipc::Service>,
        capacity: usize,
        lossless: bool,
        name: String,
        peer: Option<Role>,
    ) -> Subscriber<T> {
        Subscriber {
            subscriber,
            listener,
            queue: VecDeque::with_capacity(capacity),
            capacity,
            lossless,
            last_seq: None,
            stats: SubscriberStats::default(),
            name,
            peer,
        }
    }

    /// Moves the received samples into the queue; returns how many.
    pub fn poll(&mut self) -> Result<usize, BridgeError> {
        let mut n = 0;
        loop {
            if self.lossless && self.queue.len() == self.capacity {
                break;
            }
            let Some(sample) = self.subscriber.receive().map_err(|e| BridgeError::ipc("receive", &self.name, e))?
            else {
                break;
            };
            let value: T = *sample;
            drop(sample);
            let seq = value.header().seq;
            if let Some(last) = self.last_seq
                && seq > last + 1
            {
                self.stats.seq_gaps += seq - last - 1;
            }
            self.last_seq = Some(seq);
            if self.queue.len() == self.capacity {
                self.queue.pop_front();
                self.stats.dropped += 1;
            }
            self.queue.push_back(value);
            self.stats.received += 1;
            n += 1;
        }
        Ok(n)
    }

    /// Number of queued samples.
    pub fn len(&self) -> usize {
        self.queue.len()
    }
    /// True when nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
    /// The queue capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// The newest queued sample.
    pub fn latest(&self) -> Option<&T> {
        self.queue.back()
    }
    /// The newest queued sample stamped `t_sim_ns ≤ t_ns` (queued samples are in arrival
    /// order, which is stamp order for one publisher).
    pub fn latest_at_or_before(&self, t_ns: u64) -> Option<&T> {
        self.queue.iter().rev().find(|s| s.header().t_sim_ns <= t_ns)
    }
    /// Removes every queued sample stamped `≤ t_ns` and returns the newest of them: "consume
    /// up to tick t". Samples stamped later stay queued.
    pub fn take_at_or_before(&mut self, t_ns: u64) -> Option<T> {
        let mut taken = None;
        while let Some(front) = self.queue.front() {
            if front.header().t_sim_ns > t_ns {
                break;
            }
            taken = self.queue.pop_front();
        }
        taken
    }
    /// Removes and yields every queued sample, oldest first.
    pub fn drain(&mut self) -> std::collections::vec_deque::Drain<'_, T> {
        self.queue.drain(..)
    }
    /// Counters.
    pub fn stats(&self) -> SubscriberStats {
        self.stats
    }
    /// The service name.
    pub fn service_name(&self) -> &str {
        &self.name
    }

    /// Polls, and waits on `waiter` until a sample stamped `t_sim_ns ≥ t_ns` is queued; the
    /// lockstep building block ("block until the sample of tick t has arrived").
    ///
    /// Errors: [`BridgeError::Timeout`] after `timeout` (a hung or dead peer),
    /// [`BridgeError::Terminated`] on SIGINT/SIGTERM, [`BridgeError::QueueFull`] if the queue
    /// is full of older samples under lossless delivery.
    pub fn wait_for(&mut self, waiter: &Waiter, t_ns: u64, timeout: Duration) -> Result<&T, BridgeError> {
        let start = Instant::now();
        loop {
            self.poll()?;
            if let Some(newest) = self.queue.back()
                && newest.header().t_sim_ns >= t_ns
            {
                return Ok(self.queue.back().expect("non-empty"));
            }
            if self.lossless && self.queue.len() == self.capacity {
                return Err(BridgeError::QueueFull {
                    service: self.name.clone(),
                    capacity: self.capacity,
                    newest_ns: self.queue.back().map_or(0, |s| s.header().t_sim_ns),
                    wanted_ns: t_ns,
                });
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(BridgeError::Timeout {
                    what: format!("a sample stamped >= {t_ns} ns on {}", self.name),
                    waited,
                    peer: self.peer,
                });
            }
            if let WakeReason::Terminated = waiter.wait(&[self], timeout - waited)? {
                return Err(BridgeError::Terminated);
            }
        }
    }
}

impl<T: Message> WakeSource for Subscriber<T> {
    fn wake_handle(&self) -> WakeHandle<'_> {
        WakeHandle::listener(&self.listener)
    }
}
