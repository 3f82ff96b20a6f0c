//! CPU placement of a launch (`--affinity`): by default a lockstep run on a machine with
//! two or more CPUs puts the three stage roles on one CPU and the recorder thread on the
//! others. Lockstep is a chain — the estimate of a tick needs its measurement, the command
//! that estimate, the next measurement that command — so the stages hardly ever run at the
//! same time, and on one CPU each hand-over is a context switch instead of a cross-CPU
//! wake-up (an inter-processor interrupt, costly in a VM), while the recorder, the one
//! job that can run beside them, never takes their CPU. On the 2-core CI machine this cut
//! the paper run's wall time by about 40 % (`README.md`, "Performance").

use rcdpr_bridge::{Node, Role};

use super::failure;
use crate::exit::{ExitCode, ExitError};
use crate::scenario::{ClockKind, Scenario};

/// Where the launcher runs its processes (`--affinity`; module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Affinity {
    /// Lockstep with two or more CPUs allowed: the stage roles on one CPU, the recorder on
    /// the others. The stage CPU is the last allowed one, stepping down by one for each
    /// other run's live launcher, so concurrent launches spread out. Realtime: no pinning.
    #[default]
    Auto,
    /// No pinning: the scheduler places everything.
    Off,
    /// The stage roles on this CPU; the recorder on the other allowed ones in lockstep, on
    /// every allowed one in realtime.
    Cpu(usize),
}

impl core::str::FromStr for Affinity {
    type Err = String;
    fn from_str(v: &str) -> Result<Self, String> {
        match v {
            "auto" => Ok(Affinity::Auto),
            "off" => Ok(Affinity::Off),
            n => n.parse().map(Affinity::Cpu).map_err(|_| format!("expected auto, off or a CPU number, got {n:?}")),
        }
    }
}

impl Affinity {
    /// The scenario's `[realtime] affinity` (validated: `"auto"`, `"off"` or a CPU number).
    pub fn of_setting(a: &crate::scenario::AffinitySetting) -> Affinity {
        match a {
            crate::scenario::AffinitySetting::Cpu(c) => Affinity::Cpu(usize::try_from(*c).unwrap_or(usize::MAX)),
            crate::scenario::AffinitySetting::Name(n) if n == "off" => Affinity::Off,
            crate::scenario::AffinitySetting::Name(_) => Affinity::Auto,
        }
    }
}

/// The CPUs of the stage roles and of the recorder thread.
#[derive(Debug, Clone)]
pub(super) struct Placement {
    pub(super) stages: usize,
    pub(super) recorder: Vec<usize>,
}

impl Placement {
    /// Resolves `affinity` for this run; `None` when nothing is pinned.
    pub(super) fn resolve(affinity: Affinity, s: &Scenario, node: &Node) -> Result<Option<Placement>, ExitError> {
        let allowed = rustix::thread::sched_getaffinity(None)
            .map_err(|e| failure(ExitCode::Failed, format!("cannot read this process's CPU affinity: {e}")))?;
        let allowed: Vec<usize> = (0..rustix::thread::CpuSet::MAX_CPU).filter(|&c| allowed.is_set(c)).collect();
        let stages = match affinity {
            Affinity::Off => return Ok(None),
            Affinity::Auto if s.file.run.clock != ClockKind::Lockstep || allowed.len() < 2 => return Ok(None),
            Affinity::Auto => {
                let others = node.live_in_other_runs(Role::Launcher)?;
                allowed[allowed.len() - 1 - others % allowed.len()]
            }
            Affinity::Cpu(c) if allowed.contains(&c) => c,
            Affinity::Cpu(c) => {
                return Err(failure(
                    ExitCode::BadInput,
                    format!(
                        "--affinity {c} (or realtime.affinity): CPU {c} is not one this process may run on (allowed: {allowed:?})"
                    ),
                ));
            }
        };
        let mut recorder: Vec<usize> = allowed.iter().copied().filter(|&c| c != stages).collect();
        // Realtime: the recorder keeps every allowed CPU. The stages sleep most of each
        // period (their CPU is nearly idle), and shut out of it on a machine whose other
        // CPUs are busy the recorder was seen silent past its 50 ms limit at the start of a
        // run; under `SCHED_FIFO` the stages preempt it there anyway.
        if recorder.is_empty() || s.file.run.clock == ClockKind::Realtime {
            recorder = allowed;
        }
        Ok(Some(Placement { stages, recorder }))
    }

    pub(super) fn set(cpus: &[usize]) -> rustix::thread::CpuSet {
        let mut set = rustix::thread::CpuSet::new();
        cpus.iter().for_each(|&c| set.set(c));
        set
    }

    pub(super) fn json(p: &Option<Placement>) -> serde_json::Value {
        match p {
            Some(p) => serde_json::json!({ "stages": [p.stages], "recorder": p.recorder }),
            None => serde_json::Value::Null,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::roles::delivery_of;
    use rcdpr_bridge::RunId;

    fn allowed() -> Vec<usize> {
        let set = rustix::thread::sched_getaffinity(None).expect("affinity");
        (0..rustix::thread::CpuSet::MAX_CPU).filter(|&c| set.is_set(c)).collect()
    }

    fn node(name: &str) -> (Scenario, Node) {
        let s = crate::scenario::load(std::path::Path::new("scenarios/paper.toml"), &[]).expect("paper scenario");
        let run = RunId::new(&format!("affinity-{name}-{}", std::process::id())).expect("run id");
        let node =
            Node::with_signals(&run, Role::Launcher, delivery_of(&s), rcdpr_bridge::Signals::Default).expect("node");
        (s, node)
    }

    #[test]
    fn affinity_parses_auto_off_and_a_cpu_number() {
        assert_eq!("auto".parse::<Affinity>(), Ok(Affinity::Auto));
        assert_eq!("off".parse::<Affinity>(), Ok(Affinity::Off));
        assert_eq!("3".parse::<Affinity>(), Ok(Affinity::Cpu(3)));
        let e = "fast".parse::<Affinity>().unwrap_err();
        assert!(e.contains("auto, off or a CPU number") && e.contains("\"fast\""), "{e}");
    }

    #[test]
    fn a_cpu_this_process_may_not_use_is_refused_by_number() {
        let (s, node) = node("bad");
        let cpu = rustix::thread::CpuSet::MAX_CPU - 1;
        assert!(!allowed().contains(&cpu));
        let e = Placement::resolve(Affinity::Cpu(cpu), &s, &node).unwrap_err();
        assert_eq!(e.code, ExitCode::BadInput);
        let msg = e.error.to_string();
        assert!(msg.contains(&format!("CPU {cpu} is not one this process may run on")), "{msg}");
    }

    #[test]
    fn the_stages_get_one_cpu_and_the_recorder_the_others() {
        let (s, node) = node("split");
        let allowed = allowed();
        assert_eq!(Placement::resolve(Affinity::Off, &s, &node).unwrap().map(|p| p.stages), None);
        let p = Placement::resolve(Affinity::Cpu(allowed[0]), &s, &node).unwrap().expect("pinned");
        assert_eq!(p.stages, allowed[0]);
        if allowed.len() > 1 {
            assert_eq!(p.recorder, allowed[1..].to_vec());
        } else {
            assert_eq!(p.recorder, allowed, "one CPU: the recorder shares it");
        }
        // Auto pins lockstep runs only, and only with a CPU to spare for the recorder.
        let auto = Placement::resolve(Affinity::Auto, &s, &node).unwrap();
        assert_eq!(auto.is_some(), allowed.len() > 1);
        if let Some(p) = auto {
            assert!(allowed.contains(&p.stages) && !p.recorder.contains(&p.stages));
        }
        let realtime =
            crate::scenario::load(std::path::Path::new("scenarios/paper.toml"), &["run.clock=realtime".to_string()])
                .expect("realtime scenario");
        assert!(Placement::resolve(Affinity::Auto, &realtime, &node).unwrap().is_none());
        // Realtime and pinned: the stages on their CPU, the recorder keeps every CPU.
        let p = Placement::resolve(Affinity::Cpu(allowed[0]), &realtime, &node).unwrap().expect("pinned");
        assert_eq!((p.stages, p.recorder), (allowed[0], allowed.clone()));
    }
}
