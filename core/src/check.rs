//! The consumer edge: every sample a consumer receives passes these checks before it can
//! be used, in `rcdpr simulate` and in every role of `rcdpr launch` alike (the stages'
//! inboxes through [`Gate`], the recorder's join through [`SampleCheck`]). A sample that
//! fails is **rejected** — never handed to the stage, never recorded — and **counted** by
//! reason ([`Reject`]); the figures go to `timing.<consumer>.rejected` in `metrics.json`.
//!
//! The checks, in this order (the first that fails names the reason):
//! 1. `protocol` is ours ([`rcdpr_wire::PROTOCOL_VERSION`]) — `wrong_protocol`;
//! 2. `source` is the role that publishes the topic — `wrong_source`;
//! 3. `seq` is after the last accepted one's — `seq_repeated` (equal), `seq_backwards`;
//! 4. `t_sim_ns` is after the last accepted one's — `stamp_backwards` (equal or earlier);
//! 5. `t_sim_ns` is not beyond the consumer's horizon — `stamp_ahead` (see below);
//! 6. every `f64` field is finite — `non_finite`.
//!
//! **The horizon** (check 5): the latest stamp a consumer can legitimately receive now. A
//! stage in lockstep: its tick + the lead ([`super::driver::lead_ns`]: four LQR periods and
//! two estimator periods, above what the schedule lets a producer run ahead: one LQR period
//! and one tick, two LQR periods while a consumer's ticks go stale);
//! in realtime: the sim time due now on the run's clock + the same lead. The recorder,
//! which has no tick of its own: the newest stamp it accepted on any stream + its buffer's
//! worth of ticks + the lead, and never past the run's last tick.
//!
//! **When a consumer gives up**: after [`REJECT_IN_A_ROW`] rejected samples in
//! a row on one channel, or [`REJECT_TOTAL`] in all on it, the consumer fails the run with
//! an error naming the publisher ([`BadSamples`]; its status carries error code
//! `10 + publisher role`, so the launcher names it too). A single bad sample is survived: in
//! lockstep the tick it was for goes stale (the stage does what its `OnStale` says: the
//! plant holds its command, the estimator skips the tick, the controller reuses its last
//! estimate), and the recorder fills it like a lost realtime sample.
//!
//! A rejected sample still shows the producer's progress (for a lockstep wait): its stamp
//! when that was not what was wrong (`non_finite`, `seq_repeated`, `seq_backwards`, and
//! `wrong_source` with a stamp after the last accepted one and within the horizon); a
//! lockstep wait that sees any other rejection returns at once (the sample it waited for
//! came, with a stamp that means nothing: the tick goes stale) — so bad samples never
//! deadlock a lockstep run.

use std::collections::VecDeque;

use rcdpr_wire::{Message, PROTOCOL_VERSION, Role, TopicKind};
use serde_json::{Value, json};

/// A consumer fails the run after this many rejected samples in a row on one channel.
pub const REJECT_IN_A_ROW: u32 = 8;
/// … or after this many rejected samples in all on one channel.
pub const REJECT_TOTAL: u64 = 64;

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// `protocol` is not ours.
    WrongProtocol,
    /// `source` is not the topic's publisher.
    WrongSource,
    /// `seq` equals the last accepted sample's.
    SeqRepeated,
    /// `seq` is below the last accepted sample's.
    SeqBackwards,
    /// `t_sim_ns` is not after the last accepted sample's.
    StampBackwards,
    /// `t_sim_ns` is beyond the consumer's horizon.
    StampAhead,
    /// An `f64` field is NaN or infinite.
    NonFinite,
}

impl Reject {
    /// Every reason, in check order.
    pub const ALL: [Reject; 7] = [
        Reject::WrongProtocol,
        Reject::WrongSource,
        Reject::SeqRepeated,
        Reject::SeqBackwards,
        Reject::StampBackwards,
        Reject::StampAhead,
        Reject::NonFinite,
    ];
    /// Its name in `metrics.json` and in messages.
    pub fn name(self) -> &'static str {
        match self {
            Reject::WrongProtocol => "wrong_protocol",
            Reject::WrongSource => "wrong_source",
            Reject::SeqRepeated => "seq_repeated",
            Reject::SeqBackwards => "seq_backwards",
            Reject::StampBackwards => "stamp_backwards",
            Reject::StampAhead => "stamp_ahead",
            Reject::NonFinite => "non_finite",
        }
    }
    /// Whether a sample rejected for this still shows its producer's progress (its stamp
    /// is not what was wrong with it, and it comes from the publisher).
    fn stamp_plausible(self) -> bool {
        matches!(self, Reject::NonFinite | Reject::SeqRepeated | Reject::SeqBackwards)
    }
}

/// A consumer that kept receiving bad samples: the run fails with this.
#[derive(Debug, Clone, thiserror::Error)]
#[error(
    "rejected {in_a_row} bad samples in a row ({total} in all) on {topic} from its publisher, the {publisher}; \
     the last one: {last}"
)]
pub struct BadSamples {
    /// The role that publishes the channel.
    pub publisher: Role,
    /// The channel.
    pub topic: &'static str,
    /// Rejections in a row at the end.
    pub in_a_row: u32,
    /// Rejections in all.
    pub total: u64,
    /// What was wrong with the last one.
    pub last: String,
}

/// The publisher of a topic: a data topic's stage ([`crate::roles::producer`]), a status's
/// role, the launcher for hello.
pub fn publisher_of(topic: TopicKind) -> Role {
    match topic {
        TopicKind::Status(r) => r,
        t => crate::roles::producer(t).unwrap_or(Role::Launcher),
    }
}

/// The service name of a topic within its run (`estimator/estimate`).
pub fn topic_name(topic: TopicKind) -> &'static str {
    match topic {
        TopicKind::Measurement => "plant/measurement",
        TopicKind::Truth => "plant/truth",
        TopicKind::Estimate => "estimator/estimate",
        TopicKind::Command => "controller/command",
        TopicKind::Plan => "controller/plan",
        TopicKind::Hello => "control/hello",
        TopicKind::Status(_) => "<role>/status",
    }
}

/// The data topic whose samples are of type `T` (`Hello` and `Status` are not data).
pub fn topic_of<T: Message>() -> TopicKind {
    use rcdpr_wire::{Command, Estimate, Measurement, Plan, Truth};
    match T::TYPE_NAME {
        n if n == Measurement::TYPE_NAME => TopicKind::Measurement,
        n if n == Truth::TYPE_NAME => TopicKind::Truth,
        n if n == Estimate::TYPE_NAME => TopicKind::Estimate,
        n if n == Command::TYPE_NAME => TopicKind::Command,
        n if n == Plan::TYPE_NAME => TopicKind::Plan,
        _ => TopicKind::Hello,
    }
}

/// The checks of one channel at one consumer, and what they rejected.
#[derive(Debug, Clone)]
pub struct SampleCheck {
    topic: TopicKind,
    name: &'static str,
    publisher: Role,
    last: Option<(u64, u64)>,
    /// The producer's progress: the newest plausible stamp seen, accepted or not.
    progress: Option<u64>,
    counts: [u64; Reject::ALL.len()],
    in_a_row: u32,
    total: u64,
    /// Rejections whose stamp shows nothing of the producer's progress (they end a
    /// lockstep wait at once, see the module docs).
    implausible: u64,
}

impl SampleCheck {
    /// For the channel `topic`.
    pub fn new(topic: TopicKind) -> Self {
        SampleCheck {
            topic,
            name: topic_name(topic),
            publisher: publisher_of(topic),
            last: None,
            progress: None,
            counts: [0; Reject::ALL.len()],
            in_a_row: 0,
            total: 0,
            implausible: 0,
        }
    }

    /// Why `v` must be rejected, if it must; `horizon_ns`: the latest plausible stamp now.
    #[inline]
    pub fn verdict<T: Message>(&self, v: &T, horizon_ns: u64) -> Option<Reject> {
        let h = v.header();
        if h.protocol != PROTOCOL_VERSION {
            return Some(Reject::WrongProtocol);
        }
        if h.source != self.publisher.code() {
            return Some(Reject::WrongSource);
        }
        if let Some((seq, t)) = self.last {
            if h.seq == seq {
                return Some(Reject::SeqRepeated);
            }
            if h.seq < seq {
                return Some(Reject::SeqBackwards);
            }
            if h.t_sim_ns <= t {
                return Some(Reject::StampBackwards);
            }
        }
        if h.t_sim_ns > horizon_ns {
            return Some(Reject::StampAhead);
        }
        if !v.all_finite() {
            return Some(Reject::NonFinite);
        }
        None
    }

    /// Checks `v`: `Ok(true)` accepted, `Ok(false)` rejected (counted), an error once the
    /// channel has had too many ([`REJECT_IN_A_ROW`], [`REJECT_TOTAL`]).
    #[inline]
    pub fn admit<T: Message>(&mut self, v: &T, horizon_ns: u64) -> Result<bool, BadSamples> {
        let h = v.header();
        match self.verdict(v, horizon_ns) {
            None => {
                self.last = Some((h.seq, h.t_sim_ns));
                self.progress = Some(self.progress.map_or(h.t_sim_ns, |p| p.max(h.t_sim_ns)));
                self.in_a_row = 0;
                Ok(true)
            }
            Some(why) => self.reject(v, why, horizon_ns).map(|()| false),
        }
    }

    #[cold]
    fn reject<T: Message>(&mut self, v: &T, why: Reject, horizon_ns: u64) -> Result<(), BadSamples> {
        let h = v.header();
        // A wrong source's stamp paces a wait too when it is one the stream could carry
        // (after the last accepted, within the horizon): ending the wait at every such
        // sample instead let a consumer run ahead of a publisher sending nothing but wrong
        // sources (the controller stepped an LQR period per rejected 1 kHz estimate, the
        // plant followed its commands, and the faulty estimator saw the plant's measurements
        // beyond its horizon and failed first, naming the plant).
        let paces = why.stamp_plausible()
            || (why == Reject::WrongSource
                && h.t_sim_ns <= horizon_ns
                && self.last.is_none_or(|(_, t)| h.t_sim_ns > t));
        if paces {
            self.progress = Some(self.progress.map_or(h.t_sim_ns, |p| p.max(h.t_sim_ns)));
        } else {
            self.implausible += 1;
        }
        self.counts[why as usize] += 1;
        self.in_a_row += 1;
        self.total += 1;
        let last = self.describe(v, why, horizon_ns);
        if self.total == 1 || self.in_a_row == 1 {
            eprintln!("warning: rejected a sample on {} from the {}: {last}", self.name, self.publisher);
        }
        if self.in_a_row >= REJECT_IN_A_ROW || self.total >= REJECT_TOTAL {
            return Err(BadSamples {
                publisher: self.publisher,
                topic: self.name,
                in_a_row: self.in_a_row,
                total: self.total,
                last,
            });
        }
        Ok(())
    }

    fn describe<T: Message>(&self, v: &T, why: Reject, horizon_ns: u64) -> String {
        let h = v.header();
        let what = match why {
            Reject::WrongProtocol => format!("protocol version {}, ours is {PROTOCOL_VERSION}", h.protocol),
            Reject::WrongSource => format!(
                "source role code {} ({}), expected {} ({})",
                h.source,
                Role::from_code(h.source).map_or("no role", Role::name),
                self.publisher.code(),
                self.publisher
            ),
            Reject::SeqRepeated => format!("sequence number {} repeated", h.seq),
            Reject::SeqBackwards => {
                format!("sequence number {} after {}", h.seq, self.last.map_or(0, |l| l.0))
            }
            Reject::StampBackwards => format!(
                "stamp t = {:.6} s not after the previous sample's t = {:.6} s",
                h.t_sim_ns as f64 * 1e-9,
                self.last.map_or(0, |l| l.1) as f64 * 1e-9
            ),
            Reject::StampAhead => format!(
                "stamp t = {:.6} s beyond the consumer's horizon t = {:.6} s",
                h.t_sim_ns as f64 * 1e-9,
                horizon_ns as f64 * 1e-9
            ),
            Reject::NonFinite => match v.first_non_finite() {
                Some((field, i, x)) => format!("non-finite value {field}[{i}] = {x}"),
                None => "non-finite value".into(),
            },
        };
        format!("{} (seq {}, t = {:.6} s): {what}", why.name(), h.seq, h.t_sim_ns as f64 * 1e-9)
    }

    /// The newest plausible stamp seen (accepted, or rejected with a plausible stamp).
    pub fn progress(&self) -> Option<u64> {
        self.progress
    }
    /// Rejections so far, in all.
    pub fn total(&self) -> u64 {
        self.total
    }
    /// Rejections so far of samples whose stamp means nothing.
    pub fn implausible(&self) -> u64 {
        self.implausible
    }
    /// The topic.
    pub fn topic(&self) -> TopicKind {
        self.topic
    }
    /// The counts as JSON: `{"topic", "publisher", "total", <reason>: n …}`.
    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        m.insert("topic".into(), json!(self.name));
        m.insert("publisher".into(), json!(self.publisher.name()));
        m.insert("total".into(), json!(self.total));
        for r in Reject::ALL {
            m.insert(r.name().into(), json!(self.counts[r as usize]));
        }
        Value::Object(m)
    }
}

/// The check in front of a stage's queue: samples enter the queue unchecked (pushed by an
/// in-memory publisher, or moved from iceoryx2), and are checked, oldest first, before the
/// stage may see them — rejected ones are taken out of the queue. The queue's first
/// `checked` samples have passed.
#[derive(Debug, Clone)]
pub struct Gate {
    check: SampleCheck,
    checked: usize,
    horizon_ns: u64,
}

impl Gate {
    /// For `topic`.
    pub fn new(topic: TopicKind) -> Self {
        Gate { check: SampleCheck::new(topic), checked: 0, horizon_ns: 0 }
    }
    /// The latest plausible stamp from now on (the driver sets it every tick).
    pub fn set_horizon(&mut self, horizon_ns: u64) {
        self.horizon_ns = horizon_ns;
    }
    /// Checks the samples of `q` not checked yet, removing the rejected ones.
    #[inline]
    pub fn admit<T: Message>(&mut self, q: &mut VecDeque<T>) -> Result<(), BadSamples> {
        while self.checked < q.len() {
            if self.check.admit(&q[self.checked], self.horizon_ns)? {
                self.checked += 1;
            } else {
                q.remove(self.checked);
            }
        }
        Ok(())
    }
    /// The newest plausible stamp seen: what a lockstep wait compares with.
    pub fn progress(&self) -> Option<u64> {
        self.check.progress()
    }
    /// Whether a lockstep wait for a sample stamped ≥ `t_ns` is over: one came (or was
    /// rejected with a plausible stamp), or a sample with an implausible stamp was rejected
    /// since the wait began (`before`: [`SampleCheck::implausible`] then).
    pub fn waited(&self, t_ns: u64, before: u64) -> bool {
        self.progress().is_some_and(|p| p >= t_ns) || self.check.implausible() > before
    }
    /// Checks what is new, then removes every sample stamped ≤ `t_ns` from the front of
    /// `q` and returns the newest of them.
    #[inline]
    pub fn take_newest_upto<T: Message>(&mut self, q: &mut VecDeque<T>, t_ns: u64) -> Result<Option<T>, BadSamples> {
        self.admit(q)?;
        let mut taken = None;
        while q.front().is_some_and(|v| v.header().t_sim_ns <= t_ns) {
            taken = q.pop_front();
            self.checked -= 1;
        }
        Ok(taken)
    }
    /// Checks what is new, then removes and returns the front of `q` if it is stamped ≤
    /// `t_ns` (a wrapper that sees every checked sample reads with it).
    pub fn take_next_upto<T: Message>(&mut self, q: &mut VecDeque<T>, t_ns: u64) -> Result<Option<T>, BadSamples> {
        self.admit(q)?;
        if q.front().is_some_and(|v| v.header().t_sim_ns <= t_ns) {
            self.checked -= 1;
            Ok(q.pop_front())
        } else {
            Ok(None)
        }
    }
    /// The checks and their counts.
    pub fn check(&self) -> &SampleCheck {
        &self.check
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcdpr_wire::{Command, Header};

    fn cmd(seq: u64, k: u64) -> Command {
        Command {
            header: Header {
                seq,
                t_sim_ns: k * 1_000_000,
                t_wall_send_ns: 0,
                protocol: PROTOCOL_VERSION,
                source: Role::Controller.code(),
            },
            ..Command::default()
        }
    }

    #[test]
    fn every_reason_is_detected_and_counted() {
        let mut c = SampleCheck::new(TopicKind::Command);
        let far = 1_000_000_000;
        assert!(c.admit(&cmd(0, 0), far).unwrap());
        assert!(c.admit(&cmd(1, 20), far).unwrap());
        let mut bad = cmd(2, 40);
        bad.header.protocol = 2;
        assert_eq!(c.verdict(&bad, far), Some(Reject::WrongProtocol));
        let mut bad = cmd(2, 40);
        bad.header.source = Role::Plant.code();
        assert_eq!(c.verdict(&bad, far), Some(Reject::WrongSource));
        assert_eq!(c.verdict(&cmd(1, 40), far), Some(Reject::SeqRepeated));
        assert_eq!(c.verdict(&cmd(0, 40), far), Some(Reject::SeqBackwards));
        assert_eq!(c.verdict(&cmd(2, 20), far), Some(Reject::StampBackwards));
        assert_eq!(c.verdict(&cmd(2, 10), far), Some(Reject::StampBackwards));
        assert_eq!(c.verdict(&cmd(2, 2000), far), Some(Reject::StampAhead));
        let mut bad = cmd(2, 40);
        bad.q[3] = f64::NAN;
        assert_eq!(c.verdict(&bad, far), Some(Reject::NonFinite));
        assert!(!c.admit(&bad, far).unwrap());
        assert!(c.describe(&bad, Reject::NonFinite, far).contains("non-finite value q[3] = NaN"));
        assert_eq!(c.progress(), Some(40_000_000), "a NaN sample still shows the producer's progress");
        let mut bad = cmd(3, 60);
        bad.carrot[1] = f64::INFINITY;
        assert!(!c.admit(&bad, far).unwrap());
        assert!(c.admit(&cmd(4, 80), far).unwrap(), "good again");
        let j = c.to_json();
        assert_eq!(
            (j["total"].as_u64(), j["non_finite"].as_u64(), j["publisher"].as_str()),
            (Some(2), Some(2), Some("controller"))
        );
    }

    #[test]
    fn a_channel_that_keeps_sending_bad_samples_fails_naming_the_publisher() {
        let mut c = SampleCheck::new(TopicKind::Command);
        c.admit(&cmd(0, 0), u64::MAX).unwrap();
        for i in 1..REJECT_IN_A_ROW {
            assert!(!c.admit(&cmd(0, i as u64), u64::MAX).unwrap());
        }
        let e = c.admit(&cmd(0, 99), u64::MAX).unwrap_err();
        assert_eq!(e.publisher, Role::Controller);
        let msg = e.to_string();
        assert!(
            msg.contains(
                "rejected 8 bad samples in a row (8 in all) on controller/command from its publisher, the controller"
            ),
            "{msg}"
        );
        assert!(msg.contains("seq_repeated"), "{msg}");
        // Alternating good and bad: the total limit.
        let mut c = SampleCheck::new(TopicKind::Command);
        let mut failed = None;
        for i in 0..2 * REJECT_TOTAL {
            let mut s = cmd(i, i);
            if i % 2 == 1 {
                s.v_des[0] = f64::NAN;
            }
            if let Err(e) = c.admit(&s, u64::MAX) {
                failed = Some((i, e.total));
                break;
            }
        }
        assert_eq!(failed, Some((2 * REJECT_TOTAL - 1, REJECT_TOTAL)));
    }

    #[test]
    fn the_gate_takes_rejected_samples_out_of_the_queue() {
        let mut g = Gate::new(TopicKind::Command);
        g.set_horizon(100_000_000);
        let mut bad = cmd(1, 20);
        bad.q[0] = f64::NAN;
        let mut q: VecDeque<Command> = [cmd(0, 0), bad, cmd(2, 40), cmd(3, 60)].into();
        assert_eq!(g.take_newest_upto(&mut q, 30_000_000).unwrap().map(|c| c.header.seq), Some(0));
        assert_eq!(q.len(), 2, "the NaN one is gone");
        assert_eq!(g.progress(), Some(60_000_000));
        q.push_back(cmd(4, 80));
        assert_eq!(g.take_newest_upto(&mut q, 80_000_000).unwrap().map(|c| c.header.seq), Some(4));
        assert!(q.is_empty());
        assert_eq!(g.check().total(), 1);
    }
}
