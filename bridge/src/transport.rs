//! iceoryx2 transport: a [`Node`] per process, typed [`Publisher`]s that send zero-copy and
//! notify, [`Subscriber`]s that drain into a fixed-capacity queue, and a [`Waiter`] on an
//! epoll instance over the iceoryx2 event listeners for event-driven wake-ups with a timeout
//! (what iceoryx2's `WaitSet` does, with the listeners kept registered between waits). A
//! [`ChildWatch`] (a pidfd) lets the same wait end when a child process exits.
//!
//! Signals: a [`Node`] created with [`Signals::Handle`] (the default) installs iceoryx2's
//! SIGINT/SIGTERM handler at once, so those signals no longer kill the process: they set a
//! flag that [`Node::termination_requested`] and [`Waiter::wait`] report, and the role shuts
//! down cleanly (status `Failed`/`TERMINATED`, recorder finishes its file). The request is
//! latched process-wide in [`crate::termination`], so it is reported to every later check,
//! not just the first.

use core::mem::MaybeUninit;
use core::time::Duration;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, OwnedFd, RawFd};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use iceoryx2::config::Config;
use iceoryx2::identifiers::UniqueListenerId;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::FileDescriptorBased;
use iceoryx2::prelude::{
    BackpressureStrategy, CallbackProgression, LogLevel, NodeBuilder, NodeName, ServiceName, SignalHandlingMode, ipc,
};
use rustix::event::epoll;

use crate::error::BridgeError;
use crate::termination;
use rcdpr_wire::PROTOCOL_VERSION;
use rcdpr_wire::clock::wall_now_ns;
use rcdpr_wire::samples::Role;
use rcdpr_wire::services::{Delivery, Qos, RunId, Topic, names};
use rcdpr_wire::wire::Message;

/// Whether the node takes over SIGINT/SIGTERM (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Signals {
    /// Catch SIGINT/SIGTERM and report them ([`Node::termination_requested`]).
    #[default]
    Handle,
    /// Leave the default signal dispositions alone (the signal kills the process).
    Default,
}

/// Sets iceoryx2's log level to `Error` unless the environment variable `IOX2_LOG_LEVEL`
/// says otherwise. [`Node::new`] calls it; errors reach the caller as [`BridgeError`]s.
pub fn quiet_iceoryx2_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

/// One process's iceoryx2 node in one run, named `rcdpr/<run>/<role>`.
///
/// It uses iceoryx2's built-in default configuration (no config file is searched, so no
/// "No config file was loaded" warning); isolation between runs comes from the service
/// names, see [`crate::services`].
#[derive(Debug)]
pub struct Node {
    inner: iceoryx2::node::Node<ipc::Service>,
    run: RunId,
    role: Role,
    delivery: Delivery,
    signals: Signals,
}

/// What [`Node::peer`] found about a role's node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerState {
    /// A node of that role exists and its process is alive.
    Alive {
        /// Its process id.
        pid: u32,
    },
    /// A node of that role exists but its process is gone (crashed, killed, or exited
    /// without being reaped: the launcher must `wait()` on its children).
    Dead,
    /// No node of that role in this run.
    Absent,
}

impl Node {
    /// Creates the node of `role` in `run`, with [`Signals::Handle`].
    pub fn new(run: &RunId, role: Role, delivery: Delivery) -> Result<Node, BridgeError> {
        Node::with_signals(run, role, delivery, Signals::Handle)
    }

    /// As [`Node::new`], choosing the signal handling.
    pub fn with_signals(run: &RunId, role: Role, delivery: Delivery, signals: Signals) -> Result<Node, BridgeError> {
        quiet_iceoryx2_logs();
        let name = names::node(run, role);
        let node_name = NodeName::new(&name).map_err(|e| BridgeError::ipc("node name", &name, e))?;
        let mode = match signals {
            Signals::Handle => SignalHandlingMode::HandleTerminationRequests,
            Signals::Default => SignalHandlingMode::Disabled,
        };
        let inner = NodeBuilder::new()
            .name(&node_name)
            .config(&Config::default())
            .signal_handling_mode(mode)
            .create::<ipc::Service>()
            .map_err(|e| BridgeError::ipc("create node", &name, e))?;
        if signals == Signals::Handle {
            // Installs iceoryx2's handler now rather than at the first wait.
            termination::install_handler();
        }
        Ok(Node { inner, run: run.clone(), role, delivery, signals })
    }

    /// The run.
    pub fn run(&self) -> &RunId {
        &self.run
    }
    /// This process's role.
    pub fn role(&self) -> Role {
        self.role
    }
    /// The delivery rule of the run's data services.
    pub fn delivery(&self) -> Delivery {
        self.delivery
    }
    /// The underlying iceoryx2 node, for anything this wrapper does not cover.
    pub fn iceoryx2(&self) -> &iceoryx2::node::Node<ipc::Service> {
        &self.inner
    }

    /// True once SIGINT or SIGTERM was received (with [`Signals::Handle`]) or
    /// [`crate::termination::request_termination`] was called; sticky (latched
    /// process-wide, see [`crate::termination`]).
    pub fn termination_requested(&self) -> bool {
        termination::check(self.signals == Signals::Handle)
    }

    /// Whether a node of `role` exists in this run and is alive. Dead nodes' resources are
    /// cleaned up on the way (iceoryx2 does this too when a node or service is created).
    pub fn peer(&self, role: Role) -> Result<PeerState, BridgeError> {
        let wanted = names::node(&self.run, role);
        let mut state = PeerState::Absent;
        iceoryx2::node::Node::<ipc::Service>::list(self.inner.config(), |node| {
            let (details, alive) = match &node {
                NodeState::Alive(v) => (v.details().clone(), true),
                NodeState::Dead(v) => (v.details().clone(), false),
                _ => (None, false),
            };
            if let Some(d) = details
                && d.name().as_str() == wanted
            {
                state = if alive { PeerState::Alive { pid: d.process_id().value() as u32 } } else { PeerState::Dead };
                if alive {
                    return CallbackProgression::Stop;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BridgeError::ipc("list nodes", &wanted, e))?;
        if state == PeerState::Dead {
            let _ = self.inner.try_cleanup_dead_nodes();
        }
        Ok(state)
    }

    /// How many live nodes of `role` belong to runs other than ours (concurrent launches,
    /// say, for [`Role::Launcher`]).
    pub fn live_in_other_runs(&self, role: Role) -> Result<usize, BridgeError> {
        let ours = names::node(&self.run, role);
        let suffix = format!("/{}", role.name());
        let mut n = 0;
        iceoryx2::node::Node::<ipc::Service>::list(self.inner.config(), |node| {
            if let NodeState::Alive(v) = &node
                && let Some(d) = v.details()
            {
                let name = d.name().as_str();
                if name.starts_with("rcdpr/") && name.ends_with(&suffix) && name != ours {
                    n += 1;
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BridgeError::ipc("list nodes", &ours, e))?;
        Ok(n)
    }

    /// Opens (or creates) the publish-subscribe service of `topic` with the contract's QoS;
    /// returns its full name, the QoS and the service.
    fn pubsub_service<T: Message>(&self, topic: Topic<T>) -> Result<(String, Qos, PubSubService<T>), BridgeError> {
        let name = topic.service_name(&self.run);
        let qos = topic.qos(self.delivery);
        let service_name = ServiceName::new(&name).map_err(|e| BridgeError::ipc("service name", &name, e))?;
        let service = self
            .inner
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            .subscriber_max_buffer_size(qos.buffer)
            .history_size(qos.history)
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .enable_safe_overflow(qos.safe_overflow)
            .open_or_create()
            .map_err(|e| BridgeError::ipc("open publish-subscribe service", &name, e))?;
        Ok((name, qos, service))
    }

    fn event_ports(&self, name: &str, qos_publishers: usize) -> Result<EventService, BridgeError> {
        let service_name = ServiceName::new(name).map_err(|e| BridgeError::ipc("service name", name, e))?;
        self.inner
            .service_builder(&service_name)
            .event()
            .max_notifiers(qos_publishers.max(2) * 2)
            .max_listeners(16)
            .open_or_create()
            .map_err(|e| BridgeError::ipc("open event service", name, e))
    }

    /// A publisher on `topic` (creating the service if this is the first port).
    pub fn publisher<T: Message>(&self, topic: Topic<T>) -> Result<Publisher<T>, BridgeError> {
        let (name, qos, service) = self.pubsub_service(topic)?;
        let publisher = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(|e| BridgeError::ipc("create publisher", &name, e))?;
        let notifier = self
            .event_ports(&name, qos.max_publishers)?
            .notifier_builder()
            .create()
            .map_err(|e| BridgeError::ipc("create notifier", &name, e))?;
        Ok(Publisher { publisher, notifier, seq: 0, source: self.role.code(), name })
    }

    /// A subscriber on `topic` whose local queue holds `capacity` samples (at least the
    /// service buffer is sensible, so a full iceoryx2 buffer always fits).
    pub fn subscriber<T: Message>(&self, topic: Topic<T>, capacity: usize) -> Result<Subscriber<T>, BridgeError> {
        let (name, qos, service) = self.pubsub_service(topic)?;
        let subscriber =
            service.subscriber_builder().create().map_err(|e| BridgeError::ipc("create subscriber", &name, e))?;
        let listener = self
            .event_ports(&name, qos.max_publishers)?
            .listener_builder()
            .create()
            .map_err(|e| BridgeError::ipc("create listener", &name, e))?;
        let capacity = capacity.max(1);
        Ok(Subscriber {
            subscriber,
            listener,
            queue: VecDeque::with_capacity(capacity),
            capacity,
            lossless: !qos.safe_overflow,
            last_seq: None,
            stats: SubscriberStats::default(),
            name,
            peer: topic.kind().publisher(),
        })
    }

    /// A [`Waiter`] for this process.
    pub fn waiter(&self) -> Result<Waiter, BridgeError> {
        Waiter::new(self.signals)
    }
}

type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;
type PubSubService<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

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
    /// Stamps `sample`'s header (`seq` = next sequence number, `t_sim_ns`, `t_wall_send_ns` =
    /// now, `protocol`, `source` = our role), sends it and notifies. Returns the header sent.
    /// Under [`Delivery::Lossless`] this waits while a subscriber's buffer is full.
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

/// Something a [`Waiter`] can sleep on: an iceoryx2 listener (a [`Subscriber`]'s paired
/// event service) or a child process ([`ChildWatch`]). Implement it for a type of your own
/// by handing out the [`WakeHandle`] of a subscriber, listener or watch it holds.
pub trait WakeSource {
    /// What the waiter watches for this source.
    fn wake_handle(&self) -> WakeHandle<'_>;
}

impl<T: Message> WakeSource for Subscriber<T> {
    fn wake_handle(&self) -> WakeHandle<'_> {
        WakeHandle::listener(&self.listener)
    }
}

impl WakeSource for Listener<ipc::Service> {
    fn wake_handle(&self) -> WakeHandle<'_> {
        WakeHandle::listener(self)
    }
}

impl WakeSource for ChildWatch {
    fn wake_handle(&self) -> WakeHandle<'_> {
        WakeHandle(Handle::Child(self))
    }
}

/// One source as the [`Waiter`] sees it: a descriptor to watch, the identity of what owns
/// it, and how to take what is pending.
#[derive(Debug, Clone, Copy)]
pub struct WakeHandle<'a>(Handle<'a>);

#[derive(Debug, Clone, Copy)]
enum Handle<'a> {
    Listener(&'a Listener<ipc::Service>),
    Child(&'a ChildWatch),
}

/// What owns a registered descriptor: the number can be reused by a later source once the
/// first is closed (which also removed it from epoll).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SourceId {
    Listener(UniqueListenerId),
    Child(u64),
}

impl<'a> WakeHandle<'a> {
    /// An iceoryx2 listener: woken by its notifications, which a wait takes (drains).
    pub fn listener(listener: &'a Listener<ipc::Service>) -> WakeHandle<'a> {
        WakeHandle(Handle::Listener(listener))
    }

    fn fd(&self) -> BorrowedFd<'a> {
        match self.0 {
            Handle::Listener(l) => listener_fd(l),
            Handle::Child(c) => c.fd.as_fd(),
        }
    }

    fn id(&self) -> SourceId {
        match self.0 {
            Handle::Listener(l) => SourceId::Listener(l.id()),
            Handle::Child(c) => SourceId::Child(c.id),
        }
    }

    /// Before blocking: takes a listener's pending notifications, checks whether a child
    /// has exited. True if the source has fired.
    fn take_pending(&self) -> Result<bool, BridgeError> {
        match self.0 {
            Handle::Listener(l) => Ok(drain(l)? > 0),
            Handle::Child(c) => c.has_exited(),
        }
    }

    /// After epoll reported the descriptor: takes a listener's notifications.
    fn take_ready(&self) -> Result<(), BridgeError> {
        match self.0 {
            Handle::Listener(l) => drain(l).map(|_| ()),
            Handle::Child(_) => Ok(()),
        }
    }
}

/// Watches a child process for its exit, as a [`WakeSource`]: a wait on it returns as soon
/// as the child has exited (a pidfd from `pidfd_open(2)`, readable from then on; Linux ≥ 5.3).
///
/// Exiting is a state, not an event: once the child has exited, every wait that includes
/// its watch returns at once with its bit set, so reap the child (`Child::wait`, or
/// `try_wait`, which now succeeds without blocking) and stop waiting on the watch. The
/// watch does not reap: create it while the child is still unreaped (a pid is not reused
/// before then), i.e. right after spawning.
#[derive(Debug)]
pub struct ChildWatch {
    fd: OwnedFd,
    pid: u32,
    id: u64,
}

impl ChildWatch {
    /// Watches `child` (not reaped yet).
    pub fn new(child: &std::process::Child) -> Result<ChildWatch, BridgeError> {
        ChildWatch::from_pid(child.id())
    }

    /// Watches the process `pid` (a child of ours not reaped yet, or any process whose pid
    /// cannot have been reused).
    pub fn from_pid(pid: u32) -> Result<ChildWatch, BridgeError> {
        static NEXT_ID: AtomicU64 = AtomicU64::new(0);
        let what = format!("pid {pid}");
        let raw = rustix::process::Pid::from_raw(pid as i32)
            .ok_or_else(|| BridgeError::ipc("watch a child process", &what, rustix::io::Errno::INVAL))?;
        let fd = rustix::process::pidfd_open(raw, rustix::process::PidfdFlags::empty())
            .map_err(|e| BridgeError::ipc("pidfd_open", &what, e))?;
        Ok(ChildWatch { fd, pid, id: NEXT_ID.fetch_add(1, Ordering::Relaxed) })
    }

    /// The process id watched.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// True once the process has exited (without blocking; it is not reaped).
    pub fn has_exited(&self) -> Result<bool, BridgeError> {
        use rustix::event::{PollFd, PollFlags, poll};
        let mut fds = [PollFd::new(&self.fd, PollFlags::IN)];
        let zero = rustix::time::Timespec { tv_sec: 0, tv_nsec: 0 };
        loop {
            match poll(&mut fds, Some(&zero)) {
                Ok(n) => return Ok(n > 0 && fds[0].revents().intersects(PollFlags::IN | PollFlags::HUP)),
                Err(rustix::io::Errno::INTR) => continue,
                Err(e) => return Err(BridgeError::ipc("poll the pidfd", &format!("pid {}", self.pid), e)),
            }
        }
    }
}

/// Why [`Waiter::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WakeReason {
    /// Sources fired; bit `i` is set when `sources[i]` was notified or (a [`ChildWatch`])
    /// its child has exited (sources beyond 64 are reported in bit 63).
    Notified(u64),
    /// The timeout passed with no notification.
    Timeout,
    /// SIGINT or SIGTERM was received, or termination requested
    /// ([`crate::termination`]).
    Terminated,
}

/// Event-driven sleeping on several [`WakeSource`]s with a timeout, on an epoll instance of
/// its own that keeps each source's descriptor registered from one call to the next.
///
/// iceoryx2's `WaitSet` does the same job, but its attachments borrow the listener, so they
/// cannot outlive one call here, and attaching costs an `epoll_ctl` plus opening and reading
/// `/proc/sys/fs/epoll/max_user_watches` (its capacity check), detaching another
/// `epoll_ctl`. A lockstep role waits thousands of times a second on the same one or two
/// listeners, so that was most of the cost of a wait. Here a descriptor is registered the
/// first time it is waited on, edge-triggered, and stays registered until it is closed
/// (closing removes it from epoll); in steady state a wait is one `epoll_wait`. A source
/// is known by its identity (iceoryx2's listener id, a [`ChildWatch`]'s own), so a new
/// source that got the number of a closed one is registered afresh.
///
/// Edge-triggered, because a source registered by an earlier call and not waited on now
/// must not end every wait at once, and only its owner can drain it: its notifications
/// wake a wait at most once each, which then goes back to sleep. Each woken listener is
/// drained (its notifications, never samples); nothing else is consumed: the caller then
/// [`Subscriber::poll`]s. Callers poll before they wait, so a notification taken on the
/// way never hides a sample. A [`ChildWatch`] is checked before blocking, so a child that
/// exited while nobody waited on its watch is still reported.
///
/// Every waiter also watches the process's termination eventfd ([`crate::termination`]).
#[derive(Debug)]
pub struct Waiter {
    epoll: OwnedFd,
    signals: Signals,
    registered: RefCell<Vec<Registration>>,
}

/// A descriptor known to the epoll instance and the identity of its source.
#[derive(Debug, Clone, Copy)]
struct Registration {
    fd: RawFd,
    id: SourceId,
}

/// The epoll data of [`termination::wake_fd`] (descriptors are registered with their number).
const WAKE_TOKEN: u64 = u64::MAX;

/// The listener's socket descriptor, borrowed for as long as the listener is.
fn listener_fd(listener: &Listener<ipc::Service>) -> BorrowedFd<'_> {
    // SAFETY: the descriptor is owned by the listener and open for its whole lifetime (iceoryx2
    // documents on `file_descriptor` that it never changes); the borrow returned is tied to
    // the listener's, so it cannot outlive it.
    #[allow(unsafe_code)]
    unsafe {
        BorrowedFd::borrow_raw(listener.file_descriptor().native_handle())
    }
}

impl Waiter {
    fn new(signals: Signals) -> Result<Waiter, BridgeError> {
        let epoll = epoll::create(epoll::CreateFlags::CLOEXEC)
            .map_err(|e| BridgeError::ipc("create epoll instance", "waiter", e))?;
        // Level-triggered: once a termination was requested every wait ends at once.
        let wake = termination::wake_fd().map_err(|e| BridgeError::ipc("create the wake-up eventfd", "waiter", e))?;
        epoll::add(&epoll, wake, epoll::EventData::new_u64(WAKE_TOKEN), epoll::EventFlags::IN)
            .map_err(|e| BridgeError::ipc("register the wake-up eventfd with epoll", "waiter", e))?;
        Ok(Waiter { epoll, signals, registered: RefCell::new(Vec::new()) })
    }

    /// Registers the descriptors of `sources` not registered yet (no system call otherwise).
    fn register(&self, sources: &[&dyn WakeSource]) -> Result<(), BridgeError> {
        let mut regs = self.registered.borrow_mut();
        for s in sources {
            let handle = s.wake_handle();
            let fd = handle.fd();
            let reg = Registration { fd: fd.as_raw_fd(), id: handle.id() };
            let known = regs.iter().position(|r| r.fd == reg.fd);
            if known.is_some_and(|i| regs[i].id == reg.id) {
                continue;
            }
            let flags = epoll::EventFlags::IN | epoll::EventFlags::ET;
            epoll::add(&self.epoll, fd, epoll::EventData::new_u64(reg.fd as u64), flags)
                .map_err(|e| BridgeError::ipc("register a wake source with epoll", "waiter", e))?;
            match known {
                Some(i) => regs[i] = reg, // the number of a closed source, reused
                None => regs.push(reg),
            }
        }
        Ok(())
    }

    /// Sleeps until one of `sources` is notified (a listener) or has exited (a
    /// [`ChildWatch`]), `timeout` passes, or termination is requested (a signal, or
    /// [`crate::termination::request_termination`] from any thread). Pending notifications
    /// count: a sample published before the call wakes it at once; so does a child that has
    /// already exited. With no sources it sleeps for `timeout` (still ended by a termination
    /// request). The timeout is rounded up to whole milliseconds (`epoll_pwait`;
    /// `epoll_pwait2` needs Linux 5.11).
    pub fn wait(&self, sources: &[&dyn WakeSource], timeout: Duration) -> Result<WakeReason, BridgeError> {
        if self.termination_requested() {
            return Ok(WakeReason::Terminated);
        }
        // Take pending notifications before blocking. iceoryx2's event skips the system
        // call for a listener whose state says "notified"; a notification that lands while
        // the listener drains its socket leaves that state set with the socket empty, and
        // from then on every notification is absorbed and epoll never reports it — a lost
        // wake-up (seen as a rare lockstep hang under load). Draining here resets the state,
        // so the next notification makes a system call again; a notification absorbed just
        // before the reset left its event bit set, which this drain counts, and the caller
        // goes back to its queue instead of sleeping.
        let mut mask = 0u64;
        for (i, source) in sources.iter().enumerate() {
            if source.wake_handle().take_pending()? {
                mask |= 1u64 << i.min(63);
            }
        }
        if mask != 0 {
            return Ok(WakeReason::Notified(mask));
        }
        self.register(sources)?;
        let start = Instant::now();
        let mut events = [MaybeUninit::<epoll::Event>::uninit(); 16];
        loop {
            let remaining = timeout.saturating_sub(start.elapsed());
            let spec = rustix::time::Timespec {
                tv_sec: remaining.as_secs().min(i64::MAX as u64) as i64,
                tv_nsec: remaining.subsec_nanos() as _,
            };
            match epoll::wait(&self.epoll, &mut events[..], Some(&spec)) {
                Ok((ready, _)) => {
                    for ev in ready.iter() {
                        if ev.data.u64() == WAKE_TOKEN {
                            return Ok(WakeReason::Terminated);
                        }
                        let fd = ev.data.u64() as RawFd;
                        for (i, source) in sources.iter().enumerate() {
                            let handle = source.wake_handle();
                            if handle.fd().as_raw_fd() == fd {
                                handle.take_ready()?;
                                mask |= 1u64 << i.min(63);
                            }
                        }
                    }
                }
                // A signal interrupted the wait: if it was SIGINT/SIGTERM, say so.
                Err(rustix::io::Errno::INTR) => {
                    if self.termination_requested() {
                        return Ok(WakeReason::Terminated);
                    }
                }
                Err(e) => return Err(BridgeError::ipc("wait on listeners", "waiter", e)),
            }
            if mask != 0 {
                return Ok(WakeReason::Notified(mask));
            }
            if start.elapsed() >= timeout {
                return Ok(WakeReason::Timeout);
            }
        }
    }

    fn termination_requested(&self) -> bool {
        termination::check(self.signals == Signals::Handle)
    }
}

/// Takes a listener's pending notifications; returns how many.
fn drain(listener: &Listener<ipc::Service>) -> Result<u64, BridgeError> {
    listener.try_wait(|_| {}).map_err(|e| BridgeError::ipc("take pending notifications", "listener", e))
}
