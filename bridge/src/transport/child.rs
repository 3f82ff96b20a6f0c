//! A child process's exit as something to wait on: [`ChildWatch`], a pidfd that a
//! [`Waiter`](super::Waiter) sleeps on beside the iceoryx2 listeners.

use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::BridgeError;

/// Watches a child process for its exit, as a [`WakeSource`]: a wait on it returns as soon
/// as the child has exited (a pidfd from `pidfd_open(2)`, readable from then on; Linux ≥ 5.3).
///
/// Exiting is a state, not an event: once the child has exited, every wait that includes
/// its watch returns at once with its bit set, so reap the child (`Child::wait`, or
/// `try_wait`, which now succeeds without blocking) and stop waiting on the watch. The
/// watch does not reap: create it while the child is still unreaped (a pid is not reused
/// before then), i.e. right after spawning.
///
/// [`WakeSource`]: super::WakeSource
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

    /// The pidfd, for the waiter's epoll instance.
    pub(super) fn fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }

    /// This watch's identity (unique in the process): a later watch whose pidfd gets the
    /// same number is registered with epoll afresh.
    pub(super) fn id(&self) -> u64 {
        self.id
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
