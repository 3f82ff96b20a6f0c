//! A process-wide, sticky "stop" flag.
//!
//! iceoryx2's signal handler (installed by a [`crate::Node`] with
//! [`crate::Signals::Handle`]) reports a SIGINT/SIGTERM only to the first caller that asks:
//! its flag is swapped back on reading. Every check in this crate
//! ([`crate::Node::termination_requested`], [`crate::Waiter::wait`], [`termination_requested`])
//! therefore latches the request here, so every later check in any thread of the process sees
//! it too. [`request_termination`] sets the latch directly (a process that wants to stop
//! itself, a test) and wakes every [`crate::Waiter`] of the process at once, in whichever
//! thread it sleeps; a waiter that notices a signal does the same for the others.
//!
//! The latch is never cleared. In a test binary (threads share the process) a test that
//! calls [`request_termination`] therefore ends the waits of every other test: give it a
//! test binary of its own.

use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2_bb_posix::signal::SignalHandler;
use rustix::event::{EventfdFlags, eventfd};

/// Set once termination was requested (signal or [`request_termination`]).
static REQUESTED: AtomicBool = AtomicBool::new(false);
/// Set once a node installed iceoryx2's SIGINT/SIGTERM handler in this process: only then
/// is the handler asked (asking installs it).
static HANDLER: AtomicBool = AtomicBool::new(false);
/// An eventfd in every waiter's epoll set, written on a request so that sleeping waiters wake.
static WAKE: OnceLock<OwnedFd> = OnceLock::new();

/// Asks this process to stop: from now on [`termination_requested`] is true and every
/// [`crate::Waiter::wait`] returns [`crate::WakeReason::Terminated`] (sleeping ones at once).
pub fn request_termination() {
    REQUESTED.store(true, Ordering::SeqCst);
    if let Some(fd) = WAKE.get() {
        // Non-blocking; a full counter (never, in practice) already wakes everyone.
        let _ = rustix::io::write(fd, &1u64.to_ne_bytes());
    }
}

/// True once SIGINT/SIGTERM was received (if a node of this process handles them) or
/// [`request_termination`] was called. Sticky.
pub fn termination_requested() -> bool {
    check(HANDLER.load(Ordering::SeqCst))
}

/// The latch, after asking iceoryx2's handler when `signals` (and latching what it says).
pub(crate) fn check(signals: bool) -> bool {
    if REQUESTED.load(Ordering::SeqCst) {
        return true;
    }
    if signals && SignalHandler::termination_requested() {
        request_termination();
        return true;
    }
    false
}

/// Installs iceoryx2's SIGINT/SIGTERM handler now (rather than at the first check) and
/// remembers that it is installed.
pub(crate) fn install_handler() {
    HANDLER.store(true, Ordering::SeqCst);
    let _ = check(true);
}

/// The process's wake-up eventfd (created on first use), readable once termination was
/// requested through [`request_termination`].
pub(crate) fn wake_fd() -> rustix::io::Result<BorrowedFd<'static>> {
    if WAKE.get().is_none() {
        let fd = eventfd(0, EventfdFlags::CLOEXEC | EventfdFlags::NONBLOCK)?;
        let _ = WAKE.set(fd); // a concurrent first use won: ours is closed
    }
    Ok(WAKE.get().expect("set above").as_fd())
}
