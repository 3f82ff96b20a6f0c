//! The recorder as a consumer: joins the five data streams by tick before they reach a
//! [`RecordSink`] (the run's `crate::record::Recorder`), filling the ticks that have no sample of their own — the same rule in
//! `rcdpr simulate` and in `rcdpr launch`'s recorder:
//!
//! - a tick with no estimate of its own (between estimator ticks by the schedule,
//!   [`Schedule::fills_estimate`], or skipped in realtime) gets the latest estimate before
//!   it, re-stamped; ticks before the first estimate get the estimator's prior;
//! - a truth or measurement tick that never arrived (realtime overflow) gets the previous
//!   one re-stamped;
//! - rows are flushed only up to the newest command and plan stamp received, so every
//!   command and plan stamped ≤ a row is known when it is written.
//!
//! Fills of estimator ticks, truth and measurement ticks are counted (the recorder's
//! `timing` figures: 0 in lockstep, where nothing is lost).
//!
//! Every sample passes the consumer's checks first ([`super::check`]): a rejected one is
//! not recorded (its tick is filled as if it had been lost) and counted under
//! `rejected.<topic>`; too many on one stream fail the recording, naming the publisher. The
//! recorder has no tick of its own, so its horizon is the newest stamp it accepted on any
//! stream + [`RECORDER_WINDOW_TICKS`] + the lead — in lockstep (lossless, so a producer can
//! be at most its subscriber buffer ahead of the recorder) — and the run's last tick in
//! realtime (where a starved recorder may legitimately jump ahead: lost samples).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use rcdpr_wire::{Command, Estimate, Measurement, Message, Plan, TopicKind, Truth};
use serde_json::{Value, json};

use super::check::SampleCheck;
use super::driver::lead_ns;
use super::error::RuntimeError;
use super::schedule::Schedule;
use super::stage::Sample;

/// What the join and its sink return.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// Where the joined streams go: every sample, tick by tick (a tick's truth, measurement and
/// estimate each exactly once, fills included), and the rows that are complete.
pub trait RecordSink {
    /// A truth sample.
    fn truth(&mut self, s: &Truth) -> Result<()>;
    /// A measurement.
    fn measurement(&mut self, s: &Measurement) -> Result<()>;
    /// An estimate.
    fn estimate(&mut self, s: &Estimate) -> Result<()>;
    /// A command.
    fn command(&mut self, s: &Command) -> Result<()>;
    /// A plan.
    fn plan(&mut self, s: &Plan) -> Result<()>;
    /// Every tick up to `upto` (inclusive) is complete: its commands and plans are known.
    fn flush(&mut self, upto: u64) -> Result<()>;
}

/// How many plant ticks beyond the newest accepted stamp a lockstep recorder accepts (its
/// subscriber buffers hold 1024 samples; module docs).
pub const RECORDER_WINDOW_TICKS: u64 = 1024;

/// The newest stamp the join accepted on each stream, shared with a watcher (the launcher
/// names what a hung process last completed from it).
#[derive(Debug)]
pub struct Published([AtomicU64; 5]);

impl Published {
    /// Nothing accepted yet.
    pub fn new() -> Arc<Published> {
        Arc::new(Published(core::array::from_fn(|_| AtomicU64::new(u64::MAX))))
    }
    /// The slot of a data topic: its place in the role table's [`crate::roles::DATA_TOPICS`]
    /// (samples are only ever data topics here).
    fn index(topic: TopicKind) -> usize {
        crate::roles::DATA_TOPICS.iter().position(|&t| t == topic).unwrap_or(0)
    }
    /// The newest stamp accepted on `topic` (ns).
    pub fn newest(&self, topic: TopicKind) -> Option<u64> {
        let v = self.0[Self::index(topic)].load(Ordering::Relaxed);
        (v != u64::MAX).then_some(v)
    }
}

/// The recorder's checks, one per stream.
struct Checks {
    truth: SampleCheck,
    meas: SampleCheck,
    est: SampleCheck,
    cmd: SampleCheck,
    plan: SampleCheck,
    newest: u64,
}

/// Joins and fills the streams by tick (module docs).
pub struct Joiner<R: RecordSink> {
    sched: Schedule,
    rec: R,
    last_truth: Option<Truth>,
    last_meas: Option<Measurement>,
    last_est: Estimate,
    est_upto: Option<u64>,
    cmd_upto: Option<u64>,
    plan_upto: Option<u64>,
    samples: u64,
    filled_truth: u64,
    filled_meas: u64,
    filled_est: u64,
    checks: Checks,
    realtime: bool,
    window_ns: u64,
    board: Option<Arc<Published>>,
}

/// What the join hands back at the end: the sink, ready to finish, and its figures.
pub struct Recording<R> {
    /// Every sample fed (a `Recorder`: call its `finish` with the merged timing).
    pub recorder: R,
    /// The join's figures (samples, ticks filled in), for `timing.recorder`.
    pub timing: Value,
}

impl<R: RecordSink> Joiner<R> {
    /// Feeding `rec`; `prior` is the estimate of tick 0 (what the estimator publishes first,
    /// [`crate::EstimatorStage::prior`]), which fills the estimate stream until the first one
    /// arrives; `realtime`: the run is paced by the wall clock (samples may be missing).
    pub fn new(sched: Schedule, prior: Estimate, realtime: bool, rec: R) -> Result<Self> {
        Ok(Self {
            sched,
            rec,
            last_truth: None,
            last_meas: None,
            last_est: prior,
            est_upto: None,
            cmd_upto: None,
            plan_upto: None,
            samples: 0,
            filled_truth: 0,
            filled_meas: 0,
            filled_est: 0,
            checks: Checks {
                truth: SampleCheck::new(TopicKind::Truth),
                meas: SampleCheck::new(TopicKind::Measurement),
                est: SampleCheck::new(TopicKind::Estimate),
                cmd: SampleCheck::new(TopicKind::Command),
                plan: SampleCheck::new(TopicKind::Plan),
                newest: 0,
            },
            realtime,
            window_ns: sched.t_ns(RECORDER_WINDOW_TICKS) + lead_ns(&sched),
            board: None,
        })
    }

    /// Keeps `board` up to date with the newest accepted stamp of each stream.
    pub fn publish_to(&mut self, board: Arc<Published>) {
        self.board = Some(board);
    }

    /// The latest plausible stamp now (module docs).
    fn horizon(&self) -> u64 {
        let end = self.sched.t_ns(self.sched.last_tick());
        if self.realtime { end } else { end.min(self.checks.newest.saturating_add(self.window_ns)) }
    }

    /// Checks `sample` on its stream: whether to record it.
    fn admit(&mut self, sample: &Sample) -> Result<bool> {
        let h = self.horizon();
        let c = &mut self.checks;
        let ok = match sample {
            Sample::Truth(v) => c.truth.admit(v, h),
            Sample::Measurement(v) => c.meas.admit(v, h),
            Sample::Estimate(v) => c.est.admit(v, h),
            Sample::Command(v) => c.cmd.admit(v, h),
            Sample::Plan(v) => c.plan.admit(v, h),
        }
        .map_err(RuntimeError::RecorderBadSamples)?;
        if ok {
            let t = sample.header().t_sim_ns;
            c.newest = c.newest.max(t);
            if let Some(b) = &self.board {
                b.0[Published::index(sample.topic())].store(t, Ordering::Relaxed);
            }
        }
        Ok(ok)
    }

    /// What the checks rejected, per stream (`rejected` of the recorder's `timing`).
    pub fn rejected(&self) -> Value {
        let c = &self.checks;
        let mut m = serde_json::Map::new();
        let total: u64 = [&c.truth, &c.meas, &c.est, &c.cmd, &c.plan].iter().map(|c| c.total()).sum();
        m.insert("total".into(), json!(total));
        for c in [&c.truth, &c.meas, &c.est, &c.cmd, &c.plan] {
            m.insert(super::check::topic_name(c.topic()).into(), c.to_json());
        }
        Value::Object(m)
    }

    /// One received sample, of any stream, in any order across streams (in order within
    /// one).
    pub fn consume(&mut self, sample: Sample) -> Result<()> {
        self.samples += 1;
        if !self.admit(&sample)? {
            return Ok(());
        }
        match sample {
            Sample::Truth(tr) => {
                for f in self.gap(self.last_truth, &tr) {
                    self.rec.truth(&f)?;
                    self.filled_truth += 1;
                }
                self.rec.truth(&tr)?;
                self.last_truth = Some(tr);
            }
            Sample::Measurement(m) => {
                for f in self.gap(self.last_meas, &m) {
                    self.rec.measurement(&f)?;
                    self.filled_meas += 1;
                }
                self.rec.measurement(&m)?;
                self.last_meas = Some(m);
            }
            Sample::Estimate(e) => {
                let k = self.sched.tick_of(e.header.t_sim_ns);
                if self.est_upto.is_some_and(|u| k <= u) {
                    return Ok(()); // already filled past it (cannot happen with one estimator)
                }
                self.fill_estimates(k)?;
                self.rec.estimate(&e)?;
                self.last_est = e;
                self.est_upto = Some(k);
            }
            Sample::Command(c) => {
                self.cmd_upto = Some(self.sched.tick_of(c.header.t_sim_ns));
                self.rec.command(&c)?;
            }
            Sample::Plan(p) => {
                self.plan_upto = Some(self.sched.tick_of(p.header.t_sim_ns));
                self.rec.plan(&p)?;
            }
        }
        Ok(())
    }

    /// `prev` re-stamped at each tick strictly between it and `next` (none before the first
    /// sample of a stream): the fill of lost realtime samples.
    fn gap<T: Message>(&self, prev: Option<T>, next: &T) -> impl Iterator<Item = T> + use<T, R> {
        let sched = self.sched;
        let ticks = match prev {
            Some(p) => sched.tick_of(p.header().t_sim_ns) + 1..sched.tick_of(next.header().t_sim_ns),
            None => 0..0,
        };
        ticks.map(move |j| {
            let mut f = prev.expect("a gap has a previous sample");
            f.header_mut().t_sim_ns = sched.t_ns(j);
            f
        })
    }

    /// Fills ticks up to `upto` (exclusive) with the last estimate.
    fn fill_estimates(&mut self, upto: u64) -> Result<()> {
        let from = self.est_upto.map_or(0, |t| t + 1);
        for j in from..upto {
            let mut f = self.last_est;
            f.header.t_sim_ns = self.sched.t_ns(j);
            self.rec.estimate(&f)?;
            // Between estimator ticks a fill is the schedule; count only the estimator
            // ticks that had no estimate of their own.
            if !self.sched.fills_estimate(j) {
                self.filled_est += 1;
            }
        }
        if upto > from {
            self.est_upto = Some(upto - 1);
        }
        Ok(())
    }

    /// Writes every complete row whose commands and plans are known.
    pub fn flush(&mut self) -> Result<()> {
        if let (Some(c), Some(p)) = (self.cmd_upto, self.plan_upto) {
            self.rec.flush(c.min(p))?;
        }
        Ok(())
    }

    /// Hands the recorder back as it is, for a run that ended early: the ticks complete so
    /// far are what the outputs hold (no fill to the final tick). `timing` as [`Self::end`].
    pub fn abort(mut self) -> Recording<R> {
        // Best effort: a sink that cannot flush says so when it is finished.
        let _ = self.flush();
        let timing = self.timing();
        Recording { recorder: self.rec, timing }
    }

    fn timing(&self) -> Value {
        json!({
            "samples": self.samples,
            "filled_truth_ticks": self.filled_truth,
            "filled_measurement_ticks": self.filled_meas,
            "filled_estimate_ticks": self.filled_est,
            "rejected": self.rejected(),
        })
    }

    /// Completes every stream up to the final tick and hands the recorder back; an error
    /// if the plant's streams stop short of it.
    pub fn end(mut self) -> Result<Recording<R>> {
        let n = self.sched.last_tick();
        let last = self.last_truth.map(|t| self.sched.tick_of(t.header.t_sim_ns));
        let last_meas = self.last_meas.map(|m| self.sched.tick_of(m.header.t_sim_ns));
        if last != Some(n) || last_meas != Some(n) {
            return Err(RuntimeError::Join(format!(
                "the recording is incomplete: plant samples up to tick {last:?} of {n} (the plant stopped early?)"
            )));
        }
        self.fill_estimates(n + 1)?;
        let timing = self.timing();
        Ok(Recording { recorder: self.rec, timing })
    }
}
