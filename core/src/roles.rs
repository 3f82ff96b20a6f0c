//! The loop's roles, written once: per stage role what it reads, what it publishes, at
//! which rate and phase it steps, and what it does when its input is stale. The schedule
//! ([`crate::Schedule`]), the stages' constants ([`crate::Stage`]), the transports' outboxes
//! and the launcher's role lists derive from [`STAGES`]; a test checks that each stage type
//! agrees with its row.
//!
//! The recorder and the launcher are roles of the wire too (they publish a status), but
//! they step no tick and appear in no row here.

use rcdpr_wire::{Role, TopicKind};

use crate::config::Rates;

/// What a stage does at a tick whose input has not arrived (realtime; in lockstep the input
/// is always there).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnStale {
    /// Step without a new input (the plant holds its command).
    Hold,
    /// Do not step this tick (the estimator: nothing new to incorporate).
    Skip,
    /// Step with the last input again, if there ever was one (the controller).
    Reuse,
}

/// Which of the run's rates a stage steps at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RateOf {
    /// `rates.plant_hz` (every tick).
    Plant,
    /// `rates.estimator_hz`.
    Estimator,
    /// `rates.lqr_hz` (the controller's command rate; it plans at `ff_hz` on some of them).
    Lqr,
}

impl RateOf {
    /// The rate, Hz.
    pub fn hz(self, r: &Rates) -> f64 {
        match self {
            RateOf::Plant => r.plant_hz,
            RateOf::Estimator => r.estimator_hz,
            RateOf::Lqr => r.lqr_hz,
        }
    }
}

/// One stage role of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoleSpec {
    /// The role.
    pub role: Role,
    /// The topic it reads (the newest sample the schedule allows).
    pub input: TopicKind,
    /// The topics it publishes at a step, in publication order (the controller's plan only
    /// at feedforward ticks, before its command).
    pub outputs: &'static [TopicKind],
    /// The rate it steps at.
    pub rate: RateOf,
    /// Realtime: where in its plant period its deadline lies, as a fraction
    /// `numerator / denominator` of the period (so a sample published at the phase of one
    /// stage is there for the next one's).
    pub phase: (u64, u64),
    /// What it does at a tick whose input has not arrived or was rejected.
    pub on_stale: OnStale,
}

/// The stage roles, in the order they step within one tick (the data flow).
pub const STAGES: [RoleSpec; 3] = [
    RoleSpec {
        role: Role::Plant,
        input: TopicKind::Command,
        outputs: &[TopicKind::Measurement, TopicKind::Truth],
        rate: RateOf::Plant,
        phase: (0, 1),
        on_stale: OnStale::Hold,
    },
    RoleSpec {
        role: Role::Estimator,
        input: TopicKind::Measurement,
        outputs: &[TopicKind::Estimate],
        rate: RateOf::Estimator,
        phase: (1, 2),
        on_stale: OnStale::Skip,
    },
    RoleSpec {
        role: Role::Controller,
        input: TopicKind::Estimate,
        outputs: &[TopicKind::Plan, TopicKind::Command],
        rate: RateOf::Lqr,
        phase: (3, 4),
        on_stale: OnStale::Reuse,
    },
];

/// The data topics: every stage's outputs, in the table's order (the recorder records each).
pub const DATA_TOPICS: [TopicKind; 5] =
    [TopicKind::Measurement, TopicKind::Truth, TopicKind::Estimate, TopicKind::Plan, TopicKind::Command];

/// The stage roles alone, in data-flow order.
pub const STAGE_ORDER: [Role; 3] = [STAGES[0].role, STAGES[1].role, STAGES[2].role];

/// The row of a stage role (`None` for the recorder and the launcher).
pub const fn spec(role: Role) -> Option<&'static RoleSpec> {
    let mut i = 0;
    while i < STAGES.len() {
        if STAGES[i].role as u32 == role as u32 {
            return Some(&STAGES[i]);
        }
        i += 1;
    }
    None
}

/// The stage role that publishes `topic` (`None` for hello and status).
pub fn producer(topic: TopicKind) -> Option<Role> {
    STAGES.iter().find(|s| s.outputs.contains(&topic)).map(|s| s.role)
}

/// The stage role that reads `topic` (`None` for truth and plan, which only the recorder
/// reads, and for hello and status).
pub fn consumer(topic: TopicKind) -> Option<Role> {
    STAGES.iter().find(|s| s.input == topic).map(|s| s.role)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_data_topic_has_one_producer_and_the_stages_read_each_others_outputs() {
        for t in [TopicKind::Measurement, TopicKind::Truth, TopicKind::Estimate, TopicKind::Command, TopicKind::Plan] {
            assert_eq!(STAGES.iter().filter(|s| s.outputs.contains(&t)).count(), 1, "{t:?}");
        }
        for s in &STAGES {
            assert!(producer(s.input).is_some_and(|p| p != s.role), "{:?} reads a topic no other stage writes", s.role);
            assert_eq!(spec(s.role), Some(s));
        }
        assert_eq!(spec(Role::Recorder), None);
        let outputs: Vec<TopicKind> = STAGES.iter().flat_map(|s| s.outputs.iter().copied()).collect();
        assert_eq!(outputs, DATA_TOPICS, "DATA_TOPICS is the table's outputs");
        assert_eq!(consumer(TopicKind::Truth), None);
    }

    #[test]
    fn the_phases_follow_the_data_flow_within_a_period() {
        let frac = |p: (u64, u64)| p.0 as f64 / p.1 as f64;
        for w in STAGES.windows(2) {
            assert!(frac(w[0].phase) < frac(w[1].phase), "{:?} before {:?}", w[0].role, w[1].role);
        }
        assert!(STAGES.iter().all(|s| frac(s.phase) < 1.0));
    }
}
