//! Event-driven sleeping: a [`Waiter`] (an epoll instance of its own) sleeps on several
//! [`WakeSource`]s — iceoryx2 listeners, [`ChildWatch`]es — with a timeout, and ends early
//! on a termination request; [`WakeHandle`] is what it watches of a source, [`WakeReason`]
//! why a wait returned. The one `unsafe` of the transport is here: a listener's descriptor
//! borrowed for epoll.

use core::mem::MaybeUninit;
use core::time::Duration;
use std::cell::RefCell;
use std::os::fd::{AsRawFd, BorrowedFd, OwnedFd, RawFd};
use std::time::Instant;

use iceoryx2::identifiers::UniqueListenerId;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::FileDescriptorBased;
use iceoryx2::prelude::ipc;
use rustix::event::epoll;

use super::child::ChildWatch;
use crate::error::BridgeError;
use crate::termination;

/// Something a [`Waiter`] can sleep on: an iceoryx2 listener (a [`Subscriber`]'s paired
/// event service) or a child process ([`ChildWatch`]). Implement it for a type of your own
/// by handing out the [`WakeHandle`] of a subscriber, listener or watch it holds.
///
/// [`Subscriber`]: super::Subscriber
pub trait WakeSource {
    /// What the waiter watches for this source.
    fn wake_handle(&self) -> WakeHandle<'_>;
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
            Handle::Child(c) => c.fd(),
        }
    }

    fn id(&self) -> SourceId {
        match self.0 {
            Handle::Listener(l) => SourceId::Listener(l.id()),
            Handle::Child(c) => SourceId::Child(c.id()),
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
///
/// [`Subscriber::poll`]: super::Subscriber::poll
#[derive(Debug)]
pub struct Waiter {
    epoll: OwnedFd,
    handle_signals: bool,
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
    /// A waiter that reports SIGINT/SIGTERM if `handle_signals` (the node's
    /// [`Signals::Handle`](super::Signals::Handle)), termination requests in any case.
    pub(super) fn new(handle_signals: bool) -> Result<Waiter, BridgeError> {
        let epoll = epoll::create(epoll::CreateFlags::CLOEXEC)
            .map_err(|e| BridgeError::ipc("create epoll instance", "waiter", e))?;
        // Level-triggered: once a termination was requested every wait ends at once.
        let wake = termination::wake_fd().map_err(|e| BridgeError::ipc("create the wake-up eventfd", "waiter", e))?;
        epoll::add(&epoll, wake, epoll::EventData::new_u64(WAKE_TOKEN), epoll::EventFlags::IN)
            .map_err(|e| BridgeError::ipc("register the wake-up eventfd with epoll", "waiter", e))?;
        Ok(Waiter { epoll, handle_signals, registered: RefCell::new(Vec::new()) })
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
        termination::check(self.handle_signals)
    }
}

/// Takes a listener's pending notifications; returns how many.
fn drain(listener: &Listener<ipc::Service>) -> Result<u64, BridgeError> {
    listener.try_wait(|_| {}).map_err(|e| BridgeError::ipc("take pending notifications", "listener", e))
}
