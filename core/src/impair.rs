//! Channel impairments (`[[impairment]]`, issue 19): delay, jitter, drop and decimation on
//! the measurement, estimate and command channels, acting at the consumer's port.
//!
//! # The model, pure
//!
//! [`Impairments`] decides the fate of every sample from the run's seed, the channel and
//! the sample's stamp alone (a SplitMix64 hash of the three gives the drop and jitter
//! draws), so every process computes the same fates without talking, `simulate` and
//! `launch` agree bit for bit, and a rerun with the same seed is the same run:
//!
//! - **decimation** `every = n`: a sample passes if its producer tick index (stamp /
//!   producer period) is a multiple of `n`;
//! - **drop** with probability `drop_prob`;
//! - **delay**: released `delay_ms + jitter` after it was *sent* (jitter uniform on
//!   `[0, jitter_ms]` or exponential with mean `jitter_ms`). A sample keeps its stamp: the
//!   consumer sees it later and knows how old it is.
//!
//! The sample of tick 0 of each channel always passes undelayed: it is the initial state
//! every stage starts from (the plant's first measurement, the estimator's prior, the
//! controller's first command).
//!
//! # Lockstep
//!
//! A consumer takes the newest sample (by stamp) released by its tick; an older one released
//! later is stale and ignored. It still waits for its producer's *progress* as the schedule
//! says, never for a sample held back. One composition needs the model: the estimator
//! skips a tick with no new measurement and stamps its estimate with the measurement it
//! incorporated, so with the measurement channel impaired the estimate published by
//! estimator tick `j` is stamped [`Impairments::estimate_stamp_at`]`(j)`, and an estimate is
//! sent at the first estimator tick its measurement was released by
//! ([`Impairments::send_ns`]). The controller waits for that stamp.
//!
//! # Realtime
//!
//! The same drops and decimation; the delay and jitter are wall time from the moment the
//! consumer's port received the sample (divided by the run's speed, so a sim-time delay
//! stays a sim-time delay at any speed).

use std::collections::VecDeque;
use std::time::Instant;

use rcdpr_wire::{Message, TopicKind};
use serde_json::{Value, json};

use super::error::RuntimeError;
use super::ports::Inbox;
use super::schedule::Schedule;
use crate::config::{ImpairmentEntry, JitterKind};

/// What the impaired port returns.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// One channel's impairment, in ns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelImpairment {
    /// Fixed delay, ns.
    pub delay_ns: u64,
    /// Jitter scale, ns.
    pub jitter_ns: f64,
    /// Jitter distribution.
    pub jitter: JitterKind,
    /// Drop probability.
    pub drop_prob: f64,
    /// Decimation.
    pub every: u64,
}

impl ChannelImpairment {
    fn of(e: &ImpairmentEntry) -> Self {
        ChannelImpairment {
            delay_ns: (e.delay_ms * 1e6).round() as u64,
            jitter_ns: e.jitter_ms * 1e6,
            jitter: e.jitter,
            drop_prob: e.drop_prob,
            every: e.every,
        }
    }
    /// The largest delay it can give, ns (exponential jitter: its 1 − 1e-12 quantile).
    fn max_delay_ns(&self) -> u64 {
        let j = match self.jitter {
            JitterKind::Uniform => self.jitter_ns,
            JitterKind::Exponential => self.jitter_ns * 27.7,
        };
        self.delay_ns + j.ceil() as u64
    }
}

/// What happens to one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fate {
    /// Decimated away.
    Decimated,
    /// Lost.
    Dropped,
    /// Delivered this long after it was sent, ns.
    Delayed(u64),
}

/// The impairments of a run (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Impairments {
    seed: u64,
    sched: Schedule,
    measurement: Option<ChannelImpairment>,
    estimate: Option<ChannelImpairment>,
    command: Option<ChannelImpairment>,
}

/// SplitMix64: a well-mixed 64-bit hash of one word.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform draw in `[0, 1)` from a hash.
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The scenario's name of a channel.
pub fn channel_name(topic: TopicKind) -> &'static str {
    match topic {
        TopicKind::Measurement => "measurement",
        TopicKind::Estimate => "estimate",
        TopicKind::Command => "command",
        _ => "other",
    }
}

fn channel_id(topic: TopicKind) -> u64 {
    match topic {
        TopicKind::Measurement => 1,
        TopicKind::Estimate => 2,
        TopicKind::Command => 3,
        _ => 0,
    }
}

impl Impairments {
    /// A run's impairments (`entries`, at most one per channel), drawn from `seed`; `None`
    /// when there are none.
    pub fn of(entries: &[ImpairmentEntry], seed: u64, sched: Schedule) -> Option<Impairments> {
        if entries.is_empty() {
            return None;
        }
        let get = |c: &str| entries.iter().find(|e| e.channel == c).map(ChannelImpairment::of);
        Some(Impairments {
            seed,
            sched,
            measurement: get("measurement"),
            estimate: get("estimate"),
            command: get("command"),
        })
    }

    /// The impairment of `topic`'s channel, if any.
    pub fn channel(&self, topic: TopicKind) -> Option<&ChannelImpairment> {
        match topic {
            TopicKind::Measurement => self.measurement.as_ref(),
            TopicKind::Estimate => self.estimate.as_ref(),
            TopicKind::Command => self.command.as_ref(),
            _ => None,
        }
    }

    /// Plant ticks per producer sample of `topic`.
    fn producer_every(&self, topic: TopicKind) -> u64 {
        match topic {
            TopicKind::Estimate => self.sched.every(rcdpr_wire::Role::Estimator),
            TopicKind::Command => self.sched.every(rcdpr_wire::Role::Controller),
            _ => 1,
        }
    }

    /// The fate of the sample of `topic` stamped at plant tick `k`.
    pub fn fate(&self, topic: TopicKind, k: u64) -> Fate {
        let Some(c) = self.channel(topic) else { return Fate::Delayed(0) };
        if k == 0 {
            return Fate::Delayed(0);
        }
        if !(k / self.producer_every(topic)).is_multiple_of(c.every) {
            return Fate::Decimated;
        }
        let h = splitmix(self.seed ^ splitmix(channel_id(topic) << 56 ^ k));
        if c.drop_prob > 0.0 && unit(h) < c.drop_prob {
            return Fate::Dropped;
        }
        let u = unit(splitmix(h));
        let j = match c.jitter {
            JitterKind::Uniform => u * c.jitter_ns,
            JitterKind::Exponential => -(1.0 - u).ln() * c.jitter_ns,
        };
        Fate::Delayed(c.delay_ns + j.round() as u64)
    }

    /// When (sim ns) the sample of `topic` stamped at tick `k` is sent: at its stamp, except
    /// an estimate under an impaired measurement channel, sent at the first estimator tick
    /// by which its measurement was released.
    pub fn send_ns(&self, topic: TopicKind, k: u64) -> u64 {
        let t = self.sched.t_ns(k);
        if topic != TopicKind::Estimate || self.measurement.is_none() {
            return t;
        }
        match self.fate(TopicKind::Measurement, k) {
            Fate::Delayed(d) => {
                let every = self.sched.every(rcdpr_wire::Role::Estimator);
                let released = self.sched.tick_of_ceil(t + d);
                self.sched.t_ns(released.div_ceil(every) * every)
            }
            // No estimate is stamped with a measurement that never arrived.
            _ => t,
        }
    }

    /// When (sim ns) the sample of `topic` stamped at tick `k` is released to its consumer,
    /// `None` if it never is.
    pub fn release_ns(&self, topic: TopicKind, k: u64) -> Option<u64> {
        match self.fate(topic, k) {
            Fate::Delayed(d) => Some(self.send_ns(topic, k) + d),
            _ => None,
        }
    }

    /// The stamp (plant tick) of the newest estimate the estimator has published by its
    /// tick `j`: the newest measurement released by then (tick 0, the prior, at least).
    pub fn estimate_stamp_at(&self, j: u64) -> u64 {
        let Some(c) = self.measurement else { return j };
        let t = self.sched.t_ns(j);
        // Released by t means stamped ≤ t − delay; scan down from there.
        let first = self.sched.tick_of(t.saturating_sub(c.delay_ns)).min(j);
        let window = self.sched.tick_of_ceil(c.max_delay_ns()) + 1;
        let mut m = first;
        loop {
            if m == 0 {
                return 0;
            }
            if self.release_ns(TopicKind::Measurement, m).is_some_and(|r| r <= t) {
                return m;
            }
            // Beyond the longest possible delay every sample is released or lost: keep
            // scanning only past losses.
            if first - m > window && matches!(self.fate(TopicKind::Measurement, m), Fate::Delayed(_)) {
                return m;
            }
            m -= 1;
        }
    }

    /// Per impaired channel, over the samples the run publishes: how many, decimated,
    /// dropped, delayed (delay > 0), and the delay's mean and maximum (ms). Lockstep: exactly
    /// what the consumer saw; realtime: the same losses, the delays in wall time (the
    /// consumer's own figures are in its `timing`).
    pub fn counts(&self) -> Value {
        let mut out = serde_json::Map::new();
        for topic in [TopicKind::Measurement, TopicKind::Estimate, TopicKind::Command] {
            let Some(_) = self.channel(topic) else { continue };
            let stamps: Vec<u64> = match topic {
                TopicKind::Measurement => (0..=self.sched.last_tick()).collect(),
                TopicKind::Command => self.sched.ticks(rcdpr_wire::Role::Controller).collect(),
                _ => {
                    let mut v: Vec<u64> =
                        self.sched.ticks(rcdpr_wire::Role::Estimator).map(|j| self.estimate_stamp_at(j)).collect();
                    v.dedup();
                    v
                }
            };
            let (mut dec, mut drop, mut delayed, mut sum, mut max) = (0u64, 0u64, 0u64, 0.0f64, 0u64);
            for &k in &stamps {
                match self.fate(topic, k) {
                    Fate::Decimated => dec += 1,
                    Fate::Dropped => drop += 1,
                    Fate::Delayed(d) => {
                        let total = self.send_ns(topic, k) - self.sched.t_ns(k) + d;
                        if total > 0 {
                            delayed += 1;
                        }
                        sum += total as f64;
                        max = max.max(total);
                    }
                }
            }
            let passed = stamps.len() as u64 - dec - drop;
            out.insert(
                channel_name(topic).to_owned(),
                json!({
                    "samples": stamps.len(),
                    "decimated": dec,
                    "dropped": drop,
                    "delayed": delayed,
                    "age_at_release_mean_ms": if passed > 0 { sum / passed as f64 * 1e-6 } else { 0.0 },
                    "age_at_release_max_ms": max as f64 * 1e-6,
                }),
            );
        }
        Value::Object(out)
    }
}

/// Counts of what an [`Impaired`] port did (its consumer's view), for `timing`.
#[derive(Debug, Default, Clone, Copy)]
pub struct PortCounts {
    /// Samples received from the inner port.
    pub received: u64,
    /// Decimated away.
    pub decimated: u64,
    /// Dropped.
    pub dropped: u64,
    /// Released but not used: older than one already used, or replaced by a newer one
    /// released by the same tick (a consumer slower than its producer supersedes most).
    pub superseded: u64,
    /// Used.
    pub used: u64,
}

/// How an [`Impaired`] port paces its releases.
#[derive(Debug, Clone, Copy)]
pub enum ReleaseClock {
    /// Sim time ([`Impairments::release_ns`]).
    Sim,
    /// Wall time from receipt, delays divided by `speed`.
    Wall {
        /// The run's real-time factor.
        speed: f64,
    },
}

/// An [`Inbox`] that impairs one channel (module docs).
pub struct Impaired<'a, T: Message> {
    inner: &'a mut dyn Inbox<T>,
    model: Impairments,
    topic: TopicKind,
    clock: ReleaseClock,
    /// Received, not yet taken: the sample and its release (sim ns, or wall ns since
    /// `epoch` in realtime).
    held: VecDeque<(T, u64)>,
    epoch: Instant,
    /// Stamp of the newest sample used.
    newest: Option<u64>,
    counts: PortCounts,
}

impl<'a, T: Message> Impaired<'a, T> {
    /// Impairs `topic`'s samples arriving on `inner`.
    pub fn new(inner: &'a mut dyn Inbox<T>, model: Impairments, topic: TopicKind, clock: ReleaseClock) -> Self {
        Impaired {
            inner,
            model,
            topic,
            clock,
            held: VecDeque::new(),
            epoch: Instant::now(),
            newest: None,
            counts: PortCounts::default(),
        }
    }

    /// What it did so far.
    pub fn counts(&self) -> PortCounts {
        self.counts
    }

    /// The counts as JSON (`timing`).
    pub fn counts_json(&self) -> Value {
        let c = self.counts;
        json!({
            "channel": channel_name(self.topic),
            "received": c.received,
            "decimated": c.decimated,
            "dropped": c.dropped,
            "superseded": c.superseded,
            "used": c.used,
        })
    }

    /// Moves every sample the inner port holds stamped ≤ `upto_ns` (lockstep: all of them)
    /// into `held`, deciding each one's fate.
    fn admit(&mut self, upto_ns: u64) -> Result<()> {
        let sched = &self.model.sched;
        while let Some(v) = self.inner.take_next_upto(upto_ns)? {
            self.counts.received += 1;
            let k = sched.tick_of(v.header().t_sim_ns);
            let fate = self.model.fate(self.topic, k);
            let release = match (fate, self.clock) {
                (Fate::Decimated, _) => {
                    self.counts.decimated += 1;
                    continue;
                }
                (Fate::Dropped, _) => {
                    self.counts.dropped += 1;
                    continue;
                }
                (Fate::Delayed(d), ReleaseClock::Sim) => self.model.send_ns(self.topic, k) + d,
                (Fate::Delayed(d), ReleaseClock::Wall { speed }) => {
                    self.epoch.elapsed().as_nanos() as u64 + (d as f64 / speed).round() as u64
                }
            };
            self.held.push_back((v, release));
        }
        Ok(())
    }
}

impl<T: Message> Inbox<T> for Impaired<'_, T> {
    fn poll(&mut self) -> Result<()> {
        self.inner.poll()
    }

    fn wait_for(&mut self, t_ns: u64, what: &dyn Fn() -> String) -> Result<()> {
        // The producer's progress: the estimator's stamps lag behind its ticks when its
        // measurements are impaired.
        let progress = match self.topic {
            TopicKind::Estimate => {
                let sched = self.model.sched;
                sched.t_ns(self.model.estimate_stamp_at(sched.tick_of(t_ns)))
            }
            _ => t_ns,
        };
        if self.newest.is_some_and(|n| n >= progress)
            || self.held.back().is_some_and(|(v, _)| v.header().t_sim_ns >= progress)
        {
            return Ok(());
        }
        self.inner.wait_for(progress, what)
    }

    fn take_newest_upto(&mut self, t_ns: u64) -> Result<Option<T>> {
        // Lockstep releases by the consumer's sim time; every sample the producer has sent
        // by then is stamped ≤ it. Realtime releases by the wall clock.
        self.admit(t_ns)?;
        let now = match self.clock {
            ReleaseClock::Sim => t_ns,
            ReleaseClock::Wall { .. } => self.epoch.elapsed().as_nanos() as u64,
        };
        let mut best: Option<T> = None;
        let newest = &mut self.newest;
        let counts = &mut self.counts;
        self.held.retain(|(v, release)| {
            if *release > now {
                return true;
            }
            let stamp = v.header().t_sim_ns;
            if newest.is_some_and(|n| stamp <= n) || best.is_some_and(|b| b.header().t_sim_ns >= stamp) {
                counts.superseded += 1;
            } else {
                if best.is_some() {
                    counts.superseded += 1;
                }
                best = Some(*v);
            }
            false
        });
        if let Some(b) = &best {
            self.newest = Some(b.header().t_sim_ns);
            self.counts.used += 1;
        }
        Ok(best)
    }

    /// The oldest held sample released by `t_ns` (one older than a sample already used is
    /// superseded). No run reads an impaired port this way — its consumer is a stage, which
    /// takes the newest — but a wrapper around it would (the port contract,
    /// [`crate::conformance`]).
    fn take_next_upto(&mut self, t_ns: u64) -> Result<Option<T>> {
        self.admit(t_ns)?;
        let now = match self.clock {
            ReleaseClock::Sim => t_ns,
            ReleaseClock::Wall { .. } => self.epoch.elapsed().as_nanos() as u64,
        };
        while let Some(i) = self.held.iter().position(|&(_, release)| release <= now) {
            let Some((v, _)) = self.held.remove(i) else { break };
            let stamp = v.header().t_sim_ns;
            if self.newest.is_some_and(|n| stamp <= n) {
                self.counts.superseded += 1;
                continue;
            }
            self.newest = Some(stamp);
            self.counts.used += 1;
            return Ok(Some(v));
        }
        Ok(None)
    }

    fn set_horizon(&mut self, horizon_ns: u64) {
        self.inner.set_horizon(horizon_ns);
    }

    fn rejected(&self) -> &crate::check::SampleCheck {
        self.inner.rejected()
    }

    fn impaired(&self) -> bool {
        true
    }
}

/// A consumer's port: as received, or impaired.
#[allow(clippy::large_enum_variant)] // one per role, built once
pub enum Port<'a, T: Message> {
    /// No impairment on this channel.
    Plain(&'a mut dyn Inbox<T>),
    /// Impaired.
    Impaired(Impaired<'a, T>),
}

impl<'a, T: Message> Port<'a, T> {
    /// `inner`, impaired if `model` impairs `topic` — or, for the estimate, the
    /// measurement channel (the estimator's stamps then lag its ticks: the controller
    /// waits for the stamps the model says, [`Impairments::estimate_stamp_at`]).
    pub fn new(
        inner: &'a mut dyn Inbox<T>,
        model: Option<&Impairments>,
        topic: TopicKind,
        clock: ReleaseClock,
    ) -> Self {
        let affected = |m: &&Impairments| {
            m.channel(topic).is_some() || (topic == TopicKind::Estimate && m.channel(TopicKind::Measurement).is_some())
        };
        match model.filter(affected) {
            Some(m) => Port::Impaired(Impaired::new(inner, m.clone(), topic, clock)),
            None => Port::Plain(inner),
        }
    }
    /// The port to read.
    pub fn get(&mut self) -> &mut dyn Inbox<T> {
        match self {
            Port::Plain(p) => &mut **p,
            Port::Impaired(p) => p,
        }
    }
    /// What the impairment did (`None`: not impaired).
    pub fn counts_json(&self) -> Option<Value> {
        match self {
            Port::Plain(_) => None,
            Port::Impaired(p) => Some(p.counts_json()),
        }
    }
}
