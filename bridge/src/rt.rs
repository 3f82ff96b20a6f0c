//! Real-time settings of a stage loop's thread on a stock Linux kernel: the scheduling
//! policy (`SCHED_FIFO` when permitted), locked memory, and what the thread actually runs
//! with, so a run's timing figures can say their conditions.
//!
//! - [`set_fifo`]: `sched_setscheduler(0, SCHED_FIFO | SCHED_RESET_ON_FORK, priority)` for
//!   the calling thread only (on Linux the call acts on one thread; other threads of the
//!   process and any child it starts keep `SCHED_OTHER`). Refused with `EPERM` unless the
//!   process has `CAP_SYS_NICE` or its `RLIMIT_RTPRIO` allows the priority; the error
//!   ([`FifoRefused`]) says which of the two is missing and how to get it.
//! - [`lock_memory`]: `mlockall(MCL_CURRENT | MCL_FUTURE)`, so no page of the process is
//!   paged out or faulted in lazily mid-run (needs `CAP_IPC_LOCK` or a `RLIMIT_MEMLOCK`
//!   as large as the process).
//! - [`current`]: the calling thread's policy, priority and allowed CPUs.
//!
//! The only `unsafe` calls are `sched_setscheduler`, `sched_getscheduler` and
//! `sched_getparam` (no safe wrapper exists in `rustix`); each takes plain integers and a
//! pointer to a local `sched_param`.

use core::fmt;

/// `SCHED_RESET_ON_FORK`: a child of a `SCHED_FIFO` thread starts as `SCHED_OTHER`.
const SCHED_RESET_ON_FORK: libc::c_int = 0x4000_0000;

/// `CAP_SYS_NICE`, the capability that allows any real-time priority.
const CAP_SYS_NICE: u32 = 23;

/// A scheduling policy as the kernel reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// `SCHED_OTHER` (the default time-sharing policy).
    Other,
    /// `SCHED_FIFO` (real-time, first in first out).
    Fifo,
    /// `SCHED_RR` (real-time, round robin).
    RoundRobin,
    /// `SCHED_BATCH`.
    Batch,
    /// `SCHED_IDLE`.
    Idle,
    /// Another policy number (e.g. `SCHED_DEADLINE`).
    Unknown(i32),
}

impl Policy {
    fn of(raw: libc::c_int) -> Policy {
        match raw & !SCHED_RESET_ON_FORK {
            libc::SCHED_OTHER => Policy::Other,
            libc::SCHED_FIFO => Policy::Fifo,
            libc::SCHED_RR => Policy::RoundRobin,
            libc::SCHED_BATCH => Policy::Batch,
            libc::SCHED_IDLE => Policy::Idle,
            n => Policy::Unknown(n),
        }
    }
    /// The lower-case name (`"other"`, `"fifo"`, …), as in a scenario's `[realtime]`.
    pub fn name(self) -> String {
        match self {
            Policy::Other => "other".into(),
            Policy::Fifo => "fifo".into(),
            Policy::RoundRobin => "rr".into(),
            Policy::Batch => "batch".into(),
            Policy::Idle => "idle".into(),
            Policy::Unknown(n) => format!("policy {n}"),
        }
    }
}

/// What the calling thread runs with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ThreadSched {
    /// Its policy.
    pub policy: Policy,
    /// Its static priority (1–99 for `SCHED_FIFO`/`SCHED_RR`, 0 otherwise).
    pub priority: i32,
    /// The CPUs it may run on.
    pub cpus: Vec<usize>,
}

/// The calling thread's policy, priority and allowed CPUs (`None` where the kernel refused
/// to say, which it does not for the calling thread).
pub fn current() -> ThreadSched {
    // SAFETY: `sched_getscheduler(0)` reads the calling thread's policy; no pointers.
    #[allow(unsafe_code)]
    let raw = unsafe { libc::sched_getscheduler(0) };
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid, writable `sched_param` for the duration of the call.
    #[allow(unsafe_code)]
    let ok = unsafe { libc::sched_getparam(0, &mut param) } == 0;
    let cpus = rustix::thread::sched_getaffinity(None)
        .map(|set| (0..rustix::thread::CpuSet::MAX_CPU).filter(|&c| set.is_set(c)).collect())
        .unwrap_or_default();
    ThreadSched {
        policy: if raw < 0 { Policy::Unknown(raw) } else { Policy::of(raw) },
        priority: if ok { param.sched_priority } else { 0 },
        cpus,
    }
}

/// Why `SCHED_FIFO` was not granted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FifoRefused {
    /// `EPERM`: neither `CAP_SYS_NICE` nor an `RLIMIT_RTPRIO` of at least the priority.
    NotPermitted {
        /// The priority asked for.
        priority: u8,
        /// The soft `RLIMIT_RTPRIO` (`None`: unlimited).
        rtprio_limit: Option<u64>,
        /// Whether the process has `CAP_SYS_NICE` in its effective set (if it has, the
        /// refusal came from elsewhere: a container's seccomp policy, or the cgroup's
        /// real-time budget `cpu.rt_runtime_us` being 0).
        cap_sys_nice: bool,
    },
    /// Another error of `sched_setscheduler` (`EINVAL`: a priority outside 1–99).
    Failed {
        /// The priority asked for.
        priority: u8,
        /// The system error.
        error: String,
    },
}

impl fmt::Display for FifoRefused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FifoRefused::NotPermitted { priority, rtprio_limit, cap_sys_nice: false } => {
                let limit = rtprio_limit.map_or("unlimited".to_string(), |l| l.to_string());
                write!(
                    f,
                    "sched_setscheduler(SCHED_FIFO, priority {priority}) was refused (EPERM): this process lacks \
                     CAP_SYS_NICE and its real-time priority limit RLIMIT_RTPRIO is {limit} (it needs ≥ {priority}); \
                     raise the limit (`ulimit -r {priority}`, or an `rtprio` line in /etc/security/limits.conf) \
                     or grant CAP_SYS_NICE (`setcap cap_sys_nice+ep` on the binary)"
                )
            }
            FifoRefused::NotPermitted { priority, .. } => write!(
                f,
                "sched_setscheduler(SCHED_FIFO, priority {priority}) was refused (EPERM) although this process has \
                 CAP_SYS_NICE: a container policy (seccomp) or a cgroup without real-time budget \
                 (cpu.rt_runtime_us = 0) forbids it"
            ),
            FifoRefused::Failed { priority, error } => {
                write!(f, "sched_setscheduler(SCHED_FIFO, priority {priority}) failed: {error}")
            }
        }
    }
}

impl std::error::Error for FifoRefused {}

/// Whether the process has `CAP_SYS_NICE` in its effective capability set (read from
/// `/proc/self/status`; false when that cannot be read).
pub fn has_cap_sys_nice() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("CapEff:"))?;
            u64::from_str_radix(line["CapEff:".len()..].trim(), 16).ok()
        })
        .is_some_and(|caps| caps & (1 << CAP_SYS_NICE) != 0)
}

/// The soft `RLIMIT_RTPRIO` (`None`: unlimited).
pub fn rtprio_limit() -> Option<u64> {
    rustix::process::getrlimit(rustix::process::Resource::Rtprio).current
}

/// Puts the calling thread under `SCHED_FIFO` at `priority` (1–99), with
/// `SCHED_RESET_ON_FORK` (module docs).
pub fn set_fifo(priority: u8) -> Result<(), FifoRefused> {
    let param = libc::sched_param { sched_priority: i32::from(priority) };
    // SAFETY: `param` is a valid `sched_param` for the duration of the call; pid 0 is the
    // calling thread.
    #[allow(unsafe_code)]
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO | SCHED_RESET_ON_FORK, &param) };
    if r == 0 {
        return Ok(());
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EPERM) {
        Err(FifoRefused::NotPermitted { priority, rtprio_limit: rtprio_limit(), cap_sys_nice: has_cap_sys_nice() })
    } else {
        Err(FifoRefused::Failed { priority, error: e.to_string() })
    }
}

/// Locks every current and future page of the process in memory
/// (`mlockall(MCL_CURRENT | MCL_FUTURE)`). The error names the limit when it is the cause.
pub fn lock_memory() -> Result<(), String> {
    use rustix::mm::MlockAllFlags;
    rustix::mm::mlockall(MlockAllFlags::CURRENT | MlockAllFlags::FUTURE).map_err(|e| {
        let limit = rustix::process::getrlimit(rustix::process::Resource::Memlock)
            .current
            .map_or("unlimited".to_string(), |l| format!("{} KiB", l / 1024));
        format!(
            "mlockall(MCL_CURRENT | MCL_FUTURE) failed ({e}): locking needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK \
             (now {limit}) as large as the process (`ulimit -l unlimited`)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_current_thread_reports_its_policy_and_cpus() {
        let s = current();
        assert!(!s.cpus.is_empty(), "{s:?}");
        assert!(matches!(s.policy, Policy::Other | Policy::Fifo | Policy::RoundRobin | Policy::Batch), "{s:?}");
    }

    #[test]
    fn fifo_is_granted_or_refused_with_what_is_missing() {
        // In a thread of its own: a granted policy then ends with the thread.
        std::thread::spawn(|| match set_fifo(1) {
            Ok(()) => {
                let s = current();
                assert_eq!((s.policy, s.priority), (Policy::Fifo, 1));
            }
            Err(e @ FifoRefused::NotPermitted { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains("CAP_SYS_NICE") && msg.contains("EPERM"), "{msg}");
                assert_eq!(current().policy, Policy::Other);
            }
            Err(e) => panic!("unexpected: {e}"),
        })
        .join()
        .expect("thread");
    }

    #[test]
    fn a_priority_outside_1_to_99_is_an_error_not_a_policy() {
        std::thread::spawn(|| {
            let e = set_fifo(100).unwrap_err();
            // EINVAL when permitted; EPERM first when not.
            assert!(e.to_string().contains("priority 100"), "{e}");
            assert_ne!(current().policy, Policy::Fifo);
        })
        .join()
        .expect("thread");
    }

    #[test]
    fn the_refusal_names_the_missing_capability_and_limit() {
        let e = FifoRefused::NotPermitted { priority: 10, rtprio_limit: Some(0), cap_sys_nice: false };
        let msg = e.to_string();
        assert!(msg.contains("CAP_SYS_NICE") && msg.contains("RLIMIT_RTPRIO is 0") && msg.contains("≥ 10"), "{msg}");
        let e = FifoRefused::NotPermitted { priority: 10, rtprio_limit: Some(0), cap_sys_nice: true };
        assert!(e.to_string().contains("seccomp"), "{e}");
    }
}
