//! The launcher's child processes: each watched by a pidfd ([`ChildWatch`]) in the same
//! wait as the iceoryx2 listeners, so an exit is seen the moment it happens; how an exit is
//! described; stopping and reaping.

use std::os::unix::process::ExitStatusExt;
use std::process::{Child, ExitStatus};

use rcdpr_bridge::{ChildWatch, Role};

/// One child process, watched for its exit.
pub(super) struct ChildProc {
    pub(super) role: Role,
    child: Child,
    watch: ChildWatch,
    exit: Option<ExitStatus>,
}

impl ChildProc {
    /// Watches `child`, just spawned (not reaped).
    pub(super) fn new(role: Role, child: Child) -> Result<ChildProc, rcdpr_bridge::BridgeError> {
        let watch = ChildWatch::new(&child)?;
        Ok(ChildProc { role, child, watch, exit: None })
    }
    /// Its exit status once it has exited (reaped then; no system call before its watch
    /// has fired).
    pub(super) fn poll(&mut self) -> Option<ExitStatus> {
        if self.exit.is_none() && self.watch.has_exited().unwrap_or(true) {
            self.exit = self.child.try_wait().ok().flatten();
        }
        self.exit
    }
    /// Its exit status if it has exited before (no system call).
    pub(super) fn exit(&self) -> Option<ExitStatus> {
        self.exit
    }
    /// The source that wakes a wait when it exits: `None` once it has (an exited child's
    /// watch would end every wait at once).
    pub(super) fn watch(&self) -> Option<&ChildWatch> {
        self.exit.is_none().then_some(&self.watch)
    }
    pub(super) fn pid(&self) -> u32 {
        self.child.id()
    }
    /// SIGKILL and reap (after the grace period).
    pub(super) fn kill(&mut self) {
        if self.poll().is_none() {
            // ESRCH only: it exited since, and `wait` reaps it either way.
            let _ = self.child.kill();
            self.exit = self.child.wait().ok();
        }
    }
}

/// "exited with exit code 1" / "was killed by signal 6 (SIGABRT)".
pub fn describe_exit(st: ExitStatus) -> String {
    if let Some(code) = st.code() {
        format!("exited with exit code {code}")
    } else if let Some(sig) = st.signal() {
        format!("was killed by signal {sig} ({})", signal_name(sig))
    } else {
        format!("ended with {st}")
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => "signal",
    }
}

pub(super) fn status_error_name(code: u32) -> &'static str {
    use rcdpr_bridge::samples::error_code as e;
    match code {
        e::PROTOCOL_MISMATCH => "protocol mismatch",
        e::PEER_TIMEOUT => "peer timeout",
        e::TRANSPORT => "transport error",
        e::STAGE => "stage failure",
        e::TERMINATED => "terminated by signal",
        _ => "role-specific error",
    }
}

pub(super) fn send_sigterm(pid: u32) {
    if let Some(pid) = rustix::process::Pid::from_raw(pid as i32) {
        // ESRCH only: the child exited since; the reaping that follows sees it.
        let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
    }
}

pub(super) fn shell_quote(a: &str) -> String {
    if a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,".contains(c)) {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', r"'\''"))
    }
}
