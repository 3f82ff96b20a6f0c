//! A stage role's `[realtime]` options applied to its loop thread, and what it got.
//!
//! In a realtime run (`run.clock = "realtime"`), before the role reports `Ready`:
//! 1. `lock_memory`: `mlockall(MCL_CURRENT | MCL_FUTURE)` ([`rcdpr_bridge::rt::lock_memory`]);
//! 2. `scheduler = "fifo"`: `SCHED_FIFO` for this thread only, at `priority` for the
//!    plant and just below it for the estimator and the controller ([`priority_of`])
//!    ([`rcdpr_bridge::rt::set_fifo`]; the recorder is a thread of the launcher and keeps
//!    normal priority). On a kernel with the default real-time throttling
//!    (`sched_rt_runtime_us` 950000 of 1000000) a runaway loop cannot take more than 95 %
//!    of a CPU;
//! 3. `busy_wait_us`: handed to the runner ([`rcdpr_core::Runner::busy_wait`]).
//!
//! An option that cannot be had is a warning on standard error naming what is missing
//! (`CAP_SYS_NICE`, the `RLIMIT_RTPRIO` or `RLIMIT_MEMLOCK` limit) and the role runs
//! without it, unless `require = true`: then the role fails with that message. In
//! lockstep nothing is applied (a lockstep run has no deadlines; `affinity` is the
//! launcher's). Either way the role reports under `timing.<role>.realtime` what it asked
//! for and what its thread actually runs with (policy, priority, CPUs, busy-wait window,
//! locked memory), so a run's timing figures say their conditions.

use anyhow::anyhow;
use rcdpr_bridge::Role;
use rcdpr_bridge::rt::{self, Policy};
use serde_json::{Value, json};

use crate::scenario::{RealtimeSection, SchedulerKind};

/// What [`apply`] did.
#[derive(Debug, Clone)]
pub struct Applied {
    /// The busy-wait window for the runner, wall ns (0 in lockstep).
    pub busy_wait_ns: u64,
    /// Whether `mlockall` succeeded.
    pub memory_locked: bool,
    /// Why an option was not had (each also printed as a warning).
    pub warnings: Vec<String>,
}

/// Applies `rt` to the calling thread of `role` (module docs); `realtime`: the run's clock.
pub fn apply(role: Role, rt: &RealtimeSection, realtime: bool) -> anyhow::Result<Applied> {
    let mut warnings = Vec::new();
    let mut memory_locked = false;
    if !realtime {
        return Ok(Applied { busy_wait_ns: 0, memory_locked, warnings });
    }
    let mut refuse = |option: &str, why: String| -> anyhow::Result<()> {
        if rt.require {
            return Err(anyhow!("{option} with realtime.require = true: {why}"));
        }
        let w = format!("{option}: {why}; running without it (realtime.require = true makes this an error)");
        // One write (`eprintln!` writes the line and its newline separately, and the roles
        // of a run share standard error).
        let _ = std::io::Write::write_all(&mut std::io::stderr(), format!("{role}: warning: {w}\n").as_bytes());
        warnings.push(w);
        Ok(())
    };
    if rt.lock_memory {
        match rt::lock_memory() {
            Ok(()) => memory_locked = true,
            Err(e) => refuse("realtime.lock_memory = true", e)?,
        }
    }
    if rt.scheduler == SchedulerKind::Fifo {
        let priority = priority_of(role, rt.priority);
        if let Err(e) = rt::set_fifo(priority) {
            refuse("realtime.scheduler = \"fifo\"", format!("{e}; this role runs as SCHED_OTHER"))?;
        }
    }
    Ok(Applied { busy_wait_ns: rt.busy_wait_us * 1000, memory_locked, warnings })
}

/// The `SCHED_FIFO` priority of `role` for `[realtime] priority = p` (1–99): rate-monotonic,
/// the plant `p`, the estimator `p − 1`, the controller `p − 2` (at least 1). The stages
/// may share one CPU (`affinity`), where a `SCHED_FIFO` thread runs until it blocks unless
/// one of higher priority wakes: the controller's feedforward plan (2 Hz, a millisecond or
/// two) must not hold up a 1 kHz plant or estimator tick, and the plant's tick comes first.
pub fn priority_of(role: Role, p: u64) -> u8 {
    let below = match role {
        Role::Estimator => 1,
        Role::Controller => 2,
        _ => 0,
    };
    p.saturating_sub(below).clamp(1, 99) as u8
}

/// `timing.<role>.realtime`: what was asked for (`requested`; `priority` is this role's,
/// [`priority_of`]), whether it was applied (realtime runs only) and what the thread runs with
/// now (`scheduler`, `priority`, `cpus`), the busy-wait window, locked memory, warnings.
pub fn report(role: Role, rt: &RealtimeSection, applied: &Applied, realtime: bool) -> Value {
    let now = rt::current();
    json!({
        "requested": {
            "scheduler": match rt.scheduler { SchedulerKind::Other => "other", SchedulerKind::Fifo => "fifo" },
            "priority": priority_of(role, rt.priority),
            "busy_wait_us": rt.busy_wait_us,
            "lock_memory": rt.lock_memory,
            "require": rt.require,
            "affinity": rt.affinity.to_string(),
        },
        "applied": realtime,
        "scheduler": now.policy.name(),
        "priority": if matches!(now.policy, Policy::Fifo | Policy::RoundRobin) { now.priority } else { 0 },
        "cpus": now.cpus,
        "busy_wait_us": applied.busy_wait_ns / 1000,
        "memory_locked": applied.memory_locked,
        "warnings": applied.warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn priorities_are_rate_monotonic_and_stay_in_range() {
        let of = |p| rcdpr_core::roles::STAGE_ORDER.map(|r| priority_of(r, p));
        assert_eq!(of(10), [10, 9, 8]);
        assert_eq!(of(99), [99, 98, 97]);
        assert_eq!(of(2), [2, 1, 1]);
        assert_eq!(of(1), [1, 1, 1]);
    }

    #[test]
    fn lockstep_applies_nothing_and_reports_the_thread_as_it_is() {
        let rt =
            RealtimeSection { scheduler: SchedulerKind::Fifo, busy_wait_us: 50, require: true, ..Default::default() };
        let a = apply(Role::Plant, &rt, false).expect("lockstep never fails");
        assert_eq!((a.busy_wait_ns, a.memory_locked, a.warnings.len()), (0, false, 0));
        let r = report(Role::Estimator, &rt, &a, false);
        assert_eq!(r["applied"], false);
        assert_eq!(r["requested"]["scheduler"], "fifo");
        assert_eq!(r["requested"]["priority"], 9);
        assert_eq!(r["busy_wait_us"], 0);
        assert!(r["cpus"].as_array().is_some_and(|c| !c.is_empty()), "{r}");
    }
}
