//! The tick schedule of a run, once and pure: for given rates and a plant tick `k`, which
//! stages step, which sample each needs (stamped ≤ which tick, and which stamp a lockstep
//! stage must have seen before it may step), what each publishes, which samples are
//! notified, and how the recording fills a tick that has no sample of its own.
//!
//! No I/O and no clock: `rcdpr simulate` drives it over in-memory ports in one thread, each
//! role of `rcdpr launch` drives its own stage over iceoryx2 ports, and the lockstep and
//! realtime clocks are two ways of pacing the same tick sequence
//! ([`crate::driver`]).
//!
//! # The rule
//!
//! Time is the plant tick `k` = 0 ..= `n` (`n` = duration × plant rate, inclusive: the run
//! has `n + 1` plant samples), sim time `k · dt`. Within a tick the stages go in data-flow
//! order, [`STAGE_ORDER`]:
//!
//! 1. **plant** (every tick): for `k ≥ 1`, step `k−1 → k` holding the newest command
//!    stamped ≤ `k−1` (if `k−1` is a controller tick, lockstep waits for the command of
//!    `k−1` itself); then publish `Measurement(k)` and `Truth(k)`.
//! 2. **estimator** (every `plant_hz / estimator_hz` ticks): wait for `Measurement(k)`,
//!    step (tick 0: the prior), publish `Estimate(k)`.
//! 3. **controller** (every `plant_hz / lqr_hz` ticks, `k < n`: no command is awaited at
//!    the final tick): wait for the estimate of the latest estimator tick ≤ `k`, publish
//!    `Plan(k)` at feedforward ticks, then `Command(k)`.
//!
//! Rates: the estimator and LQR rates must divide the plant rate, and the feedforward rate
//! must divide the LQR rate (a re-plan happens at a controller tick). The estimator and
//! LQR rates need not divide each other: the controller uses the estimate of the latest
//! estimator tick ≤ its own (e.g. estimator 125 Hz, LQR 50 Hz: the command of tick 20 uses
//! the estimate of tick 16). Anything else is refused by [`Schedule::new`].

use rcdpr_wire::{Role, TopicKind};

pub use crate::config::Rates;
use crate::config::RunConfig;

pub use crate::roles::STAGE_ORDER;

/// Why a schedule cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// A rate that is not finite and positive.
    #[error("rates.{key} = {hz}: expected a rate > 0 Hz")]
    NotPositive {
        /// The scenario key under `[rates]`.
        key: &'static str,
        /// The value.
        hz: f64,
    },
    /// The plant period is not a whole number of nanoseconds.
    #[error("rates.plant_hz = {hz}: its period must be a whole number of nanoseconds (sim time is counted in ns)")]
    PlantPeriod {
        /// The value.
        hz: f64,
    },
    /// A stage rate that is not the plant rate divided by a whole number.
    #[error("rates.{key} = {hz}: expected a rate that divides {of_key} = {of_hz} (a whole number of its periods)")]
    NotDividing {
        /// The offending key.
        key: &'static str,
        /// Its value.
        hz: f64,
        /// The key it must divide.
        of_key: &'static str,
        /// That rate.
        of_hz: f64,
    },
    /// A duration that is not finite and positive.
    #[error("run.duration_s = {0}: expected a duration > 0 s")]
    Duration(f64),
}

/// The whole number of `fast` periods in one `slow` period, if there is one.
fn ratio(fast: f64, slow: f64) -> Option<u64> {
    let r = fast / slow;
    (r >= 1.0 - 1e-9 && (r - r.round()).abs() <= 1e-9).then(|| r.round() as u64)
}

/// What a stage reads at one of its ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Need {
    /// The input topic.
    pub topic: TopicKind,
    /// The stage uses the newest sample stamped ≤ this tick.
    pub upto: u64,
    /// In lockstep the stage may not step before a sample stamped ≥ this tick has arrived
    /// (`None`: it holds what it has). In realtime a sample stamped below it at the time of
    /// use counts the tick as stale.
    pub wait_for: Option<u64>,
}

/// One thing that happens at a tick, in order ([`Schedule::events`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// A stage steps, having read `need` (if any).
    Step {
        /// The stage.
        role: Role,
        /// Its input.
        need: Option<Need>,
    },
    /// A stage publishes a sample stamped with the tick; `notify`: the paired event service
    /// is notified (a lockstep consumer may be blocked on it).
    Publish {
        /// The topic.
        topic: TopicKind,
        /// Whether it is notified.
        notify: bool,
    },
    /// The recording fills this tick of `topic`, which has no sample of its own by the
    /// schedule, with the latest sample before it, re-stamped.
    Fill {
        /// The topic.
        topic: TopicKind,
    },
}

/// The schedule of one run (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    rates: Rates,
    dt_ns: u64,
    dt_s: f64,
    last: u64,
    est_every: u64,
    lqr_every: u64,
    plan_every: u64,
}

impl Schedule {
    /// The schedule of a run.
    pub fn of(cfg: &RunConfig) -> Result<Schedule, ScheduleError> {
        // §6.3: feedforward alone re-plans at the LQR rate.
        Schedule::new(cfg.rates, cfg.duration_s, !cfg.controller.lqr)
    }

    /// The schedule for `rates` over `duration_s`. `plan_at_lqr_rate`: the feedforward
    /// re-plans at every controller tick (§6.3's feedforward-only comparison) instead of at
    /// the feedforward rate.
    pub fn new(rates: Rates, duration_s: f64, plan_at_lqr_rate: bool) -> Result<Schedule, ScheduleError> {
        let Rates { plant_hz, estimator_hz, lqr_hz, ff_hz } = rates;
        for (key, hz) in [("plant_hz", plant_hz), ("estimator_hz", estimator_hz), ("lqr_hz", lqr_hz), ("ff_hz", ff_hz)]
        {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(ScheduleError::NotPositive { key, hz });
            }
        }
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(ScheduleError::Duration(duration_s));
        }
        let period = 1e9 / plant_hz;
        if (period - period.round()).abs() > 1e-6 || period.round() < 1.0 {
            return Err(ScheduleError::PlantPeriod { hz: plant_hz });
        }
        let divides =
            |key, hz, of_key, of_hz| ratio(of_hz, hz).ok_or(ScheduleError::NotDividing { key, hz, of_key, of_hz });
        let est_every = divides("estimator_hz", estimator_hz, "plant_hz", plant_hz)?;
        let lqr_every = divides("lqr_hz", lqr_hz, "plant_hz", plant_hz)?;
        let ff_per_lqr = divides("ff_hz", ff_hz, "lqr_hz", lqr_hz)?;
        Ok(Schedule {
            rates,
            dt_ns: period.round() as u64,
            dt_s: 1.0 / plant_hz,
            last: (duration_s * plant_hz).round() as u64,
            est_every,
            lqr_every,
            plan_every: if plan_at_lqr_rate { lqr_every } else { lqr_every * ff_per_lqr },
        })
    }

    /// The rates it was made for.
    pub fn rates(&self) -> Rates {
        self.rates
    }
    /// Plant period, ns.
    pub fn dt_ns(&self) -> u64 {
        self.dt_ns
    }
    /// Plant period, s (`1 / plant_hz`, the one every stage integrates with).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }
    /// Sim time of tick `k`, s (`k · dt_s`).
    pub fn t_s(&self, k: u64) -> f64 {
        k as f64 * self.dt_s
    }
    /// The final plant tick `n` (ticks run 0 ..= n).
    pub fn last_tick(&self) -> u64 {
        self.last
    }
    /// Sim time of tick `k`, ns.
    pub fn t_ns(&self, k: u64) -> u64 {
        k * self.dt_ns
    }
    /// The tick of a sim-time stamp (rounded down).
    pub fn tick_of(&self, t_ns: u64) -> u64 {
        t_ns / self.dt_ns
    }
    /// The first tick at or after `t_ns`.
    pub fn tick_of_ceil(&self, t_ns: u64) -> u64 {
        t_ns.div_ceil(self.dt_ns)
    }
    /// Plant ticks between two steps of `role` (1 for the plant and the recorder).
    pub fn every(&self, role: Role) -> u64 {
        match role {
            Role::Estimator => self.est_every,
            Role::Controller => self.lqr_every,
            _ => 1,
        }
    }
    /// Plant ticks between two plans.
    pub fn plan_every(&self) -> u64 {
        self.plan_every
    }

    /// Whether `role` steps at tick `k`.
    pub fn steps(&self, role: Role, k: u64) -> bool {
        k <= self.last
            && match role {
                Role::Plant => true,
                Role::Estimator => k.is_multiple_of(self.est_every),
                Role::Controller => k < self.last && k.is_multiple_of(self.lqr_every),
                _ => false,
            }
    }

    /// The ticks at which `role` steps, in order.
    pub fn ticks(&self, role: Role) -> impl Iterator<Item = u64> + use<> {
        let (every, end) = match role {
            Role::Plant => (1, self.last + 1),
            Role::Estimator => (self.est_every, self.last + 1),
            Role::Controller => (self.lqr_every, self.last),
            _ => (1, 0),
        };
        (0..end).step_by(every as usize)
    }

    /// The estimator tick whose estimate the controller uses at tick `k`.
    pub fn estimate_for(&self, k: u64) -> u64 {
        k - k % self.est_every
    }

    /// What `role` reads at tick `k` (`None`: nothing, e.g. the plant at tick 0).
    pub fn need(&self, role: Role, k: u64) -> Option<Need> {
        match role {
            Role::Plant => {
                let prev = k.checked_sub(1)?;
                let wait_for = self.steps(Role::Controller, prev).then_some(prev);
                Some(Need { topic: TopicKind::Command, upto: prev, wait_for })
            }
            Role::Estimator => Some(Need { topic: TopicKind::Measurement, upto: k, wait_for: Some(k) }),
            Role::Controller => {
                Some(Need { topic: TopicKind::Estimate, upto: k, wait_for: Some(self.estimate_for(k)) })
            }
            _ => None,
        }
    }

    /// Whether a plan is published with the command of controller tick `k`.
    pub fn plans(&self, k: u64) -> bool {
        self.steps(Role::Controller, k) && k.is_multiple_of(self.plan_every)
    }

    /// Whether the sample of `topic` stamped tick `k` is notified. Every sample is, except
    /// the estimates no lockstep controller waits for: an estimate is notified when it is
    /// the latest estimator tick ≤ some controller tick, and the last one (contract,
    /// "Notifications").
    pub fn notifies(&self, topic: TopicKind, k: u64) -> bool {
        match topic {
            TopicKind::Estimate => {
                let next = k + self.est_every;
                next > self.last || k.div_ceil(self.lqr_every) * self.lqr_every < next
            }
            _ => true,
        }
    }

    /// Whether the recording fills tick `k` of the estimate stream (no estimator tick):
    /// with the latest estimate, re-stamped.
    pub fn fills_estimate(&self, k: u64) -> bool {
        k <= self.last && !k.is_multiple_of(self.est_every)
    }

    /// Everything that happens at tick `k`, in order: steps, publications (with their
    /// notification), fills of the record.
    pub fn events(&self, k: u64) -> Vec<Event> {
        let mut v = Vec::with_capacity(8);
        if k > self.last {
            return v;
        }
        for role in STAGE_ORDER {
            if !self.steps(role, k) {
                if role == Role::Estimator && self.fills_estimate(k) {
                    v.push(Event::Fill { topic: TopicKind::Estimate });
                }
                continue;
            }
            v.push(Event::Step { role, need: self.need(role, k) });
            let outputs = crate::roles::spec(role).map_or(&[][..], |r| r.outputs);
            // The plan only at feedforward ticks.
            for &topic in outputs.iter().filter(|&&t| t != TopicKind::Plan || self.plans(k)) {
                v.push(Event::Publish { topic, notify: self.notifies(topic, k) });
            }
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rates(plant_hz: f64, estimator_hz: f64, lqr_hz: f64, ff_hz: f64) -> Rates {
        Rates { plant_hz, estimator_hz, lqr_hz, ff_hz }
    }

    fn paper() -> Schedule {
        Schedule::new(rates(1000.0, 1000.0, 50.0, 2.0), 150.0, false).unwrap()
    }

    fn step(role: Role, topic: TopicKind, upto: u64, wait_for: Option<u64>) -> Event {
        Event::Step { role, need: Some(Need { topic, upto, wait_for }) }
    }
    fn publish(topic: TopicKind, notify: bool) -> Event {
        Event::Publish { topic, notify }
    }

    #[test]
    fn default_rates_tick_zero_one_and_a_feedforward_tick() {
        use TopicKind::*;
        let s = paper();
        assert_eq!(s.last_tick(), 150_000);
        assert_eq!(s.t_ns(20), 20_000_000);
        assert_eq!(
            s.events(0),
            vec![
                Event::Step { role: Role::Plant, need: None },
                publish(Measurement, true),
                publish(Truth, true),
                step(Role::Estimator, Measurement, 0, Some(0)),
                publish(Estimate, true),
                step(Role::Controller, Estimate, 0, Some(0)),
                publish(Plan, true),
                publish(Command, true),
            ]
        );
        // Tick 1: the plant steps under the command of tick 0, which it had to wait for;
        // the estimate of tick 1 is nobody's lockstep input (the controller's next tick is
        // 20), so it is not notified.
        assert_eq!(
            s.events(1),
            vec![
                step(Role::Plant, Command, 0, Some(0)),
                publish(Measurement, true),
                publish(Truth, true),
                step(Role::Estimator, Measurement, 1, Some(1)),
                publish(Estimate, false),
            ]
        );
        assert_eq!(s.events(2)[0], step(Role::Plant, Command, 1, None), "between LQR ticks the plant holds");
        assert_eq!(s.events(20)[5], step(Role::Controller, Estimate, 20, Some(20)));
        assert!(s.notifies(Estimate, 20) && !s.notifies(Estimate, 19));
        assert!(s.plans(500) && !s.plans(520));
        assert_eq!(s.events(520).last(), Some(&publish(Command, true)));
    }

    #[test]
    fn the_final_tick_has_no_controller_step_and_its_estimate_is_notified() {
        use TopicKind::*;
        let s = paper();
        let n = s.last_tick();
        assert!(n.is_multiple_of(s.every(Role::Controller)));
        assert!(!s.steps(Role::Controller, n));
        assert_eq!(s.ticks(Role::Controller).last(), Some(n - 20));
        assert_eq!(s.ticks(Role::Plant).count() as u64, n + 1);
        assert_eq!(
            s.events(n),
            vec![
                step(Role::Plant, Command, n - 1, None),
                publish(Measurement, true),
                publish(Truth, true),
                step(Role::Estimator, Measurement, n, Some(n)),
                publish(Estimate, true),
            ]
        );
        assert!(s.events(n + 1).is_empty());
    }

    #[test]
    fn non_default_rates_estimator_500_lqr_100_ff_5() {
        use TopicKind::*;
        let s = Schedule::new(rates(1000.0, 500.0, 100.0, 5.0), 2.0, false).unwrap();
        assert_eq!((s.every(Role::Estimator), s.every(Role::Controller), s.plan_every()), (2, 10, 200));
        // Odd ticks: no estimator step; the record fills the estimate.
        assert_eq!(
            s.events(1),
            vec![
                step(Role::Plant, Command, 0, Some(0)),
                publish(Measurement, true),
                publish(Truth, true),
                Event::Fill { topic: Estimate },
            ]
        );
        // Tick 8: the next controller tick (10) comes before the next estimator tick's
        // successor, so this estimate is not the one waited for; tick 10's is.
        assert!(!s.notifies(Estimate, 8) && s.notifies(Estimate, 10));
        assert_eq!(s.events(11)[0], step(Role::Plant, Command, 10, Some(10)));
        assert!(s.plans(200) && !s.plans(210));
        assert_eq!(s.ticks(Role::Estimator).take(3).collect::<Vec<_>>(), vec![0, 2, 4]);
    }

    #[test]
    fn rates_that_do_not_divide_each_other_use_the_latest_estimate() {
        // Estimator 125 Hz (8 ticks), LQR 50 Hz (20 ticks): tick 20 uses tick 16's estimate,
        // which is therefore the one notified; 24's successor 32 is past tick 20 but not 40.
        let s = Schedule::new(rates(1000.0, 125.0, 50.0, 2.0), 1.0, false).unwrap();
        assert_eq!(s.estimate_for(20), 16);
        assert_eq!(s.need(Role::Controller, 20).and_then(|n| n.wait_for), Some(16));
        assert!(s.notifies(TopicKind::Estimate, 16));
        assert!(!s.notifies(TopicKind::Estimate, 24) && !s.notifies(TopicKind::Estimate, 8));
        assert!(s.notifies(TopicKind::Estimate, 40));
    }

    #[test]
    fn rates_that_cannot_be_scheduled_are_refused_by_key() {
        let e = Schedule::new(rates(1000.0, 300.0, 50.0, 2.0), 1.0, false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "rates.estimator_hz = 300: expected a rate that divides plant_hz = 1000 (a whole number of its periods)"
        );
        let e = Schedule::new(rates(1000.0, 1000.0, 50.0, 8.0), 1.0, false).unwrap_err();
        assert!(e.to_string().starts_with("rates.ff_hz = 8: expected a rate that divides lqr_hz = 50"), "{e}");
        let e = Schedule::new(rates(1000.0, 1000.0, 2000.0, 2.0), 1.0, false).unwrap_err();
        assert!(e.to_string().starts_with("rates.lqr_hz = 2000"), "{e}");
        let e = Schedule::new(rates(3000.0, 1000.0, 50.0, 2.0), 1.0, false).unwrap_err();
        assert!(matches!(e, ScheduleError::PlantPeriod { .. }), "{e}");
        let e = Schedule::new(rates(1000.0, f64::NAN, 50.0, 2.0), 1.0, false).unwrap_err();
        assert!(e.to_string().contains("rates.estimator_hz = NaN"), "{e}");
        assert!(matches!(
            Schedule::new(rates(1000.0, 1000.0, 50.0, 2.0), f64::INFINITY, false),
            Err(ScheduleError::Duration(_))
        ));
    }

    #[test]
    fn feedforward_only_replans_at_every_controller_tick() {
        let s = Schedule::new(rates(1000.0, 1000.0, 50.0, 2.0), 1.0, true).unwrap();
        assert!(s.plans(20) && s.plans(40));
    }
}
