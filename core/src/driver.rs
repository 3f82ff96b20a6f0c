//! The stage driver: one [`Runner`] steps one [`Stage`] through its ticks of the
//! [`Schedule`] over an [`Inbox`] and an [`Outbox`]. Lockstep and realtime are two
//! [`Pacing`]s of the same tick, not two loops:
//!
//! - **lockstep**: no wall clock. Before a tick whose input the schedule says must have
//!   arrived ([`super::Need::wait_for`]), wait for it on the port (in memory: it must
//!   already be there); then take the newest sample stamped ≤ the tick it reads.
//! - **realtime**: sleep until the tick is due (`t0 + (t_k + phase) / speed` on the shared
//!   clock), take the newest sample that has arrived stamped ≤ that tick, never wait for a
//!   peer. A tick whose lockstep input had not arrived counts as stale; the stage then does
//!   what its [`OnStale`] says.
//!
//! The samples a step emits are collected and then published, each notified as the
//! schedule says (in realtime: every one).
//!
//! **Holds** ([`Stage::hold`]): at a lockstep tick whose input was rejected, a stage that
//! would skip it (the estimator) holds instead — republishes what it has, stamped at the
//! tick, so its consumers are not left waiting; in realtime a stage that would reuse its
//! last input (the controller) holds once that input is older than [`hold_after_ns`] (a
//! safe hold). Each hold is said on stderr when it starts and ends, and counted
//! (`hold_ticks`).
//!
//! Before each tick the runner tells the inbox its horizon ([`lead_ns`], the module docs of
//! [`super::check`]). A tick whose input was rejected by the inbox's checks goes stale in
//! lockstep too (counted in `stale_ticks`), and the stage does what its [`OnStale`] says.

use core::time::Duration;
use std::time::Instant;

use rcdpr_wire::clock::{mono_now_ns, wall_now_ns};
use rcdpr_wire::{LoopStats, Message, RealtimeClock, Role, TopicKind};
use serde_json::{Value, json};

use super::error::RuntimeError;
use super::ports::{Inbox, Outbox};
use super::schedule::Schedule;
use super::stage::{OnStale, Sample, Stage};

/// How a runner paces its ticks.
#[derive(Debug, Clone, Copy)]
pub enum Pacing {
    /// Sim time only; wait for the inputs the schedule requires.
    Lockstep,
    /// Each tick at `clock.wall_at(t_k + phase_ns)`; never wait for a peer.
    Realtime {
        /// The run's shared clock.
        clock: RealtimeClock,
        /// This role's offset within a plant period, sim ns ([`phase_ns`]).
        phase_ns: u64,
    },
}

/// Realtime offset of a role's ticks within a plant period (sim ns): plant 0, estimator
/// `dt/2`, controller `3dt/4`, so each consumer wakes after its producer has had time to
/// send the sample of the same tick (with a common phase every process would wake at the
/// same instant and find that sample not yet sent most of the time).
pub fn phase_ns(sched: &Schedule, role: Role) -> u64 {
    crate::roles::spec(role).map_or(0, |r| sched.dt_ns() * r.phase.0 / r.phase.1)
}

/// How far beyond a consumer's tick (lockstep) or the sim time due now (realtime) a
/// sample's stamp may plausibly be: four LQR periods and two estimator periods (the
/// schedule lets a producer run at most one LQR period and one tick ahead of its consumer;
/// two LQR periods while the controller's ticks go stale on rejected estimates).
pub fn lead_ns(sched: &Schedule) -> u64 {
    4 * sched.t_ns(sched.every(Role::Controller)) + 2 * sched.t_ns(sched.every(Role::Estimator))
}

/// Realtime: a controller whose newest estimate is older than this (sim ns) commands a
/// safe hold ([`Stage::hold`]: the last commanded joints, sliders stopped) until estimates
/// come again: two LQR periods, or 25 ms of wall time if that is longer (at speed 5:
/// 125 ms sim), so scheduling noise does not trigger it.
pub fn hold_after_ns(sched: &Schedule, speed: f64) -> u64 {
    let wall = (25e6 * speed).round() as u64;
    (2 * sched.t_ns(sched.every(Role::Controller))).max(wall)
}

/// A human name of a sample of `topic` for messages ("the controller's command").
pub fn describe(topic: TopicKind) -> &'static str {
    match topic {
        TopicKind::Measurement => "the plant's measurement",
        TopicKind::Truth => "the plant's truth",
        TopicKind::Estimate => "the estimator's estimate",
        TopicKind::Command => "the controller's command",
        TopicKind::Plan => "the controller's plan",
        TopicKind::Hello => "a hello",
        TopicKind::Status(_) => "a status",
    }
}

/// Lockstep loop figures.
#[derive(Debug, Default)]
struct LockstepStats {
    ticks: u64,
    /// Blocked waiting for a peer's sample.
    wait: Duration,
    /// Inside the stage's own step code.
    step: Duration,
    /// Ticks whose input was rejected by the inbox's checks.
    stale: u64,
}

/// Realtime loop figures.
struct RealtimeStats {
    loop_stats: LoopStats,
    speed: f64,
    stale: u64,
    /// Time spun before deadlines (busy-wait), ns.
    spun_ns: u64,
    /// Ticks whose sleep ended after the deadline despite a busy-wait window.
    overslept: u64,
    /// The latest tick start (lateness, ns) and its sim time (ns).
    worst: (u64, u64),
}

/// Steps one stage through its ticks (module docs).
pub struct Runner<S: Stage> {
    stage: S,
    sched: Schedule,
    pacing: Pacing,
    /// The last input used (held by [`OnStale::Reuse`] stages, and for staleness).
    last: Option<S::Input>,
    emitted: Vec<Sample>,
    timed: bool,
    lockstep: LockstepStats,
    realtime: Option<RealtimeStats>,
    lead_ns: u64,
    /// Realtime: an input older than this (sim ns) makes a holding stage hold ([`hold_after_ns`]).
    hold_after_ns: u64,
    /// Since when the stage holds.
    holding: Option<u64>,
    hold_ticks: u64,
    /// Notify every sample, not only those the schedule says a consumer blocks on (a run
    /// with impairments: consumers then wait for other stamps).
    notify_all: bool,
    /// Realtime: sleep to this long (wall ns) before each deadline, then spin.
    busy_wait_ns: u64,
}

impl<S: Stage> Runner<S> {
    /// A runner of `stage`; `timed`: measure wait and step times (the roles' `timing`).
    pub fn new(stage: S, sched: Schedule, pacing: Pacing, timed: bool) -> Self {
        let realtime = match pacing {
            Pacing::Lockstep => None,
            Pacing::Realtime { clock, .. } => {
                let period_wall = (sched.t_ns(sched.every(S::ROLE)) as f64 / clock.speed()).round() as u64;
                Some(RealtimeStats {
                    loop_stats: LoopStats::new(period_wall.max(1)),
                    speed: clock.speed(),
                    stale: 0,
                    spun_ns: 0,
                    overslept: 0,
                    worst: (0, 0),
                })
            }
        };
        Runner {
            stage,
            sched,
            pacing,
            last: None,
            emitted: Vec::with_capacity(2),
            timed,
            lockstep: LockstepStats::default(),
            realtime,
            lead_ns: lead_ns(&sched),
            hold_after_ns: match pacing {
                Pacing::Realtime { clock, .. } => hold_after_ns(&sched, clock.speed()),
                Pacing::Lockstep => u64::MAX,
            },
            holding: None,
            hold_ticks: 0,
            notify_all: false,
            busy_wait_ns: 0,
        }
    }

    /// Realtime: sleep until `ns` of wall time before each deadline and spin the rest
    /// ([`RealtimeClock::wait_until`]; `[realtime] busy_wait_us`); returns the runner.
    pub fn busy_wait(mut self, ns: u64) -> Self {
        self.busy_wait_ns = ns;
        self
    }

    /// Notify every sample published (see the field); returns the runner.
    pub fn notify_all(mut self, on: bool) -> Self {
        self.notify_all = on;
        self
    }

    /// The stage.
    pub fn stage(&self) -> &S {
        &self.stage
    }

    /// The ticks this stage steps at.
    pub fn ticks(&self) -> impl Iterator<Item = u64> + use<S> {
        self.sched.ticks(S::ROLE)
    }

    /// Tick `k`: pace, take the input, step, publish. Returns the sim time of the tick when
    /// the stage stepped, `None` when it skipped the tick (realtime, [`OnStale`]).
    pub fn tick(
        &mut self,
        k: u64,
        inbox: &mut dyn Inbox<S::Input>,
        out: &mut dyn Outbox,
    ) -> Result<Option<u64>, RuntimeError> {
        let need = self.sched.need(S::ROLE, k);
        let mut input = None;
        let mut rejected_stale = false;
        match self.pacing {
            Pacing::Lockstep => {
                if let Some(need) = need {
                    inbox.set_horizon(self.sched.t_ns(k) + self.lead_ns);
                    if let Some(w) = need.wait_for {
                        let w_ns = self.sched.t_ns(w);
                        if inbox.impaired() || self.last.is_none_or(|l| l.header().t_sim_ns < w_ns) {
                            let t = self.timed.then(Instant::now);
                            let what =
                                || format!("{} of tick {w} (t = {:.3} s)", describe(need.topic), self.sched.t_s(w));
                            inbox.wait_for(w_ns, &what)?;
                            if let Some(t) = t {
                                self.lockstep.wait += t.elapsed();
                            }
                        }
                    }
                    input = inbox.take_newest_upto(self.sched.t_ns(need.upto))?;
                    if let Some(w) = need.wait_for
                        && !inbox.impaired()
                    {
                        let got =
                            input.as_ref().or(self.last.as_ref()).map(|v| self.sched.tick_of(v.header().t_sim_ns));
                        if got.is_none_or(|g| g < w) && inbox.rejected().total() > 0 {
                            // Its sample came and was rejected (now or at an earlier
                            // poll): a stale tick.
                            self.lockstep.stale += 1;
                            rejected_stale = true;
                        } else if got.is_none_or(|g| g < w) {
                            return Err(RuntimeError::Lockstep {
                                role: S::ROLE,
                                tick: k,
                                awaited: format!("{} of tick {w}", describe(need.topic)),
                                upto: need.upto,
                                newest: got,
                            });
                        }
                    }
                }
                self.lockstep.ticks += 1;
            }
            Pacing::Realtime { clock, phase_ns } => {
                let wait = clock.wait_until(self.sched.t_ns(k) + phase_ns, self.busy_wait_ns);
                let st = self.realtime.as_mut().expect("realtime stats");
                st.loop_stats.record(wait.tick);
                st.spun_ns += wait.spun_ns;
                st.overslept += u64::from(wait.overslept);
                if wait.tick.lateness_ns() > st.worst.0 {
                    st.worst = (wait.tick.lateness_ns(), self.sched.t_ns(k));
                }
                if let Some(need) = need {
                    inbox.set_horizon(clock.sim_at(mono_now_ns()) + self.lead_ns);
                    inbox.poll()?;
                    input = inbox.take_newest_upto(self.sched.t_ns(need.upto))?;
                    if let Some(v) = &input {
                        let h = v.header();
                        st.loop_stats.record_age(self.sched.t_ns(k).saturating_sub(h.t_sim_ns));
                        st.loop_stats.record_latency(wall_now_ns().saturating_sub(h.t_wall_send_ns));
                    }
                    if let Some(w) = need.wait_for {
                        let newest = input.as_ref().or(self.last.as_ref()).map(|v| v.header().t_sim_ns);
                        if newest.is_none_or(|t| t < self.sched.t_ns(w)) {
                            st.stale += 1;
                        }
                    }
                }
            }
        }
        let fresh = input.is_some();
        if let Some(v) = input {
            self.last = Some(v);
        }
        let hold = match self.pacing {
            Pacing::Lockstep => rejected_stale && S::ON_STALE == OnStale::Skip,
            Pacing::Realtime { .. } => {
                S::ON_STALE == OnStale::Reuse
                    && self
                        .last
                        .as_ref()
                        .is_some_and(|l| self.sched.t_ns(k).saturating_sub(l.header().t_sim_ns) > self.hold_after_ns)
            }
        };
        if hold != self.holding.is_some() {
            self.note_hold(k, hold);
        }
        if hold {
            let emitted = &mut self.emitted;
            if self.stage.hold(k, &mut |s| {
                emitted.push(s);
                Ok(())
            })? {
                self.hold_ticks += 1;
                self.publish(out)?;
                return Ok(Some(self.sched.t_ns(k)));
            }
        }
        let arg = match (fresh, S::ON_STALE) {
            (true, _) | (false, OnStale::Reuse) => match &self.last {
                Some(v) => Some(v),
                None => return Ok(None),
            },
            (false, OnStale::Hold) => None,
            (false, OnStale::Skip) => return Ok(None),
        };
        let t = self.timed.then(Instant::now);
        let emitted = &mut self.emitted;
        self.stage.step(k, arg, &mut |s| {
            emitted.push(s);
            Ok(())
        })?;
        if let Some(t) = t {
            self.lockstep.step += t.elapsed();
        }
        self.publish(out)?;
        Ok(Some(self.sched.t_ns(k)))
    }

    /// Publishes what the step emitted, each notified as the schedule says (in realtime:
    /// every one).
    fn publish(&mut self, out: &mut dyn Outbox) -> Result<(), RuntimeError> {
        let realtime = matches!(self.pacing, Pacing::Realtime { .. }) || self.notify_all;
        for s in self.emitted.drain(..) {
            let notify = realtime || self.sched.notifies(s.topic(), self.sched.tick_of(s.header().t_sim_ns));
            out.send(s, notify)?;
        }
        Ok(())
    }

    /// Says when a hold starts and ends (stderr), and remembers since when.
    #[cold]
    fn note_hold(&mut self, k: u64, hold: bool) {
        let what = describe(S::INPUT.kind());
        let newest = self
            .last
            .as_ref()
            .map_or("none".to_string(), |l| format!("t = {:.3} s", l.header().t_sim_ns as f64 * 1e-9));
        if hold {
            let why = match self.pacing {
                Pacing::Lockstep => "was rejected".to_string(),
                Pacing::Realtime { .. } => {
                    format!("has been silent more than {:.3} s (sim)", self.hold_after_ns as f64 * 1e-9)
                }
            };
            eprintln!("{}: at t = {:.3} s {what} {why} (newest: {newest}): holding", S::ROLE, self.sched.t_s(k));
            self.holding = Some(k);
        } else if let Some(from) = self.holding.take() {
            eprintln!(
                "{}: at t = {:.3} s {what} is back (newest: {newest}): the hold from t = {:.3} s ends",
                S::ROLE,
                self.sched.t_s(k),
                self.sched.t_s(from)
            );
        }
    }

    /// The loop figures for `timing` in `metrics.json` (`wall`: the loop's wall time).
    ///
    /// Lockstep: `ticks`, `wall_s`, `blocked_s` (waiting for a peer's sample), `busy_s` (the
    /// rest), `step_s` (of `busy_s`, inside the stage's step). Realtime: `speed`, `period_s`,
    /// `ticks`, `jitter_*`, `lateness_*`, `deadline_misses`, `samples_used`,
    /// `sample_age_sim_*` (tick − stamp of each new input, sim s), `send_to_use_*` (wall
    /// time from its send to that use), `stale_ticks` (ticks whose lockstep input had not
    /// arrived), `wall_s`, `busy_wait_us` (the window), `busy_wait_spun_s` (time spun in
    /// it), `busy_wait_overslept_ticks` (ticks whose sleep ended past the deadline despite
    /// the window), `lateness_max_at_s` (the sim time of the latest tick).
    pub fn timing(&self, wall: Duration) -> Value {
        match &self.realtime {
            None => json!({
                "clock": "lockstep",
                "ticks": self.lockstep.ticks,
                "wall_s": wall.as_secs_f64(),
                "blocked_s": self.lockstep.wait.as_secs_f64(),
                "busy_s": wall.saturating_sub(self.lockstep.wait).as_secs_f64(),
                "step_s": self.lockstep.step.as_secs_f64(),
                "stale_ticks": self.lockstep.stale,
                "hold_ticks": self.hold_ticks,
            }),
            Some(st) => {
                let t = st.loop_stats.summary();
                json!({
                    "clock": "realtime",
                    "speed": st.speed,
                    "wall_s": wall.as_secs_f64(),
                    "period_s": t.period_s,
                    "ticks": t.ticks,
                    "jitter_p50_s": t.jitter_p50_s,
                    "jitter_p99_s": t.jitter_p99_s,
                    "jitter_max_s": t.jitter_max_s,
                    "lateness_p50_s": t.lateness_p50_s,
                    "lateness_p99_s": t.lateness_p99_s,
                    "lateness_max_s": t.lateness_max_s,
                    "deadline_misses": t.deadline_misses,
                    "samples_used": t.age_count,
                    "sample_age_sim_p50_s": t.age_p50_s,
                    "sample_age_sim_p99_s": t.age_p99_s,
                    "sample_age_sim_max_s": t.age_max_s,
                    "send_to_use_p50_s": t.latency_p50_s,
                    "send_to_use_p99_s": t.latency_p99_s,
                    "send_to_use_max_s": t.latency_max_s,
                    "stale_ticks": st.stale,
                    "hold_ticks": self.hold_ticks,
                    "busy_wait_us": self.busy_wait_ns as f64 * 1e-3,
                    "busy_wait_spun_s": st.spun_ns as f64 * 1e-9,
                    "busy_wait_overslept_ticks": st.overslept,
                    "lateness_max_at_s": st.worst.1 as f64 * 1e-9,
                })
            }
        }
    }
}
