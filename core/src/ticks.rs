//! The joined streams by tick: every complete tick (truth, measurement and estimate of that
//! tick, with the newest command and plan stamped ≤ it) becomes one [`TickSample`] for the
//! judged numbers ([`crate::metrics::judge`]), and is handed to the caller for whatever else
//! it writes (the `rcdpr` package's recorder writes `timeseries.csv` rows from it).
//!
//! [`TickJoin`] is a [`RecordSink`]: behind the [`crate::Joiner`] (which fills the ticks a
//! stream has no sample of its own for) it sees every tick's three samples, in any order
//! across streams.

use std::collections::VecDeque;

use rcdpr_controller::Path;
use rcdpr_plant::{CableFailure, CableSet, Mode};
use rcdpr_wire::{Command, Estimate, Measurement, Plan, Truth};

use crate::error::RuntimeError;
use crate::join::RecordSink;
use crate::metrics::{Judgement, Onset, TickSample, judge};
use crate::schedule::Schedule;
use crate::trigger::{PathFailure, PathTriggers};

/// How many ticks the join holds while waiting for a tick's last sample (65.5 s at 1 kHz,
/// about 80 MB).
pub const MAX_PENDING_TICKS: u64 = 1 << 16;

#[derive(Default, Clone, Copy)]
struct Slot {
    truth: Option<Truth>,
    meas: Option<Measurement>,
    est: Option<Estimate>,
}

/// One complete tick, as [`TickJoin::flush`] hands it over.
#[derive(Debug, Clone, Copy)]
pub struct Joined {
    /// The plant tick.
    pub k: u64,
    /// Its sim time, s (`k / plant_hz`).
    pub t: f64,
    /// The plant's truth of the tick.
    pub truth: Truth,
    /// The measurement of the tick.
    pub meas: Measurement,
    /// The estimate of the tick.
    pub est: Estimate,
    /// The newest command stamped ≤ the tick.
    pub cmd: Option<Command>,
    /// The newest plan stamped ≤ the tick.
    pub plan: Option<Plan>,
    /// The metrics' view of the tick.
    pub sample: TickSample,
}

/// Joins the streams by tick (module docs).
pub struct TickJoin {
    sched: Schedule,
    /// The failures that have happened or are placed in time, by onset.
    failures: Vec<CableFailure>,
    /// The failures placed by path position still to happen.
    triggers: Option<PathTriggers>,
    /// Those that have not happened, once the join is judged (cable, ramp).
    placed: Vec<PathFailure>,
    /// The ticks from `next` on that are not complete yet: `pending[i]` is tick `next + i`.
    pending: VecDeque<Slot>,
    commands: Vec<Command>,
    plans: Vec<Plan>,
    ticks: Vec<TickSample>,
    next: u64,
}

/// The true working mode at `t` under `failures` (those with onset ≤ t).
pub fn true_mode(failures: &[CableFailure], t: f64) -> Mode {
    let failed = failures.iter().filter(|f| f.at_s <= t).fold(CableSet::EMPTY, |s, f| s.with(f.cable));
    Mode::from_failed(failed).unwrap_or(Mode::ALL[0])
}

impl TickJoin {
    /// For a run on `sched` whose plant fails as `failures` say (the true mode of a tick).
    pub fn new(sched: Schedule, failures: &[CableFailure]) -> TickJoin {
        TickJoin {
            sched,
            failures: failures.to_vec(),
            triggers: None,
            placed: Vec::new(),
            pending: VecDeque::new(),
            commands: Vec::new(),
            plans: Vec::new(),
            ticks: Vec::new(),
            next: 0,
        }
    }

    /// Also placing the failures `triggers` watch where the truth it joins reaches them
    /// (as the plant stage does: [`crate::trigger`]), so that the onset of each is the time
    /// it happened.
    pub fn with_triggers(mut self, triggers: Option<PathTriggers>) -> TickJoin {
        self.placed = triggers.as_ref().map_or(Vec::new(), |t| t.pending().to_vec());
        self.triggers = triggers;
        self
    }

    /// The failures that have happened (or are placed in time), by onset.
    pub fn failures(&self) -> &[CableFailure] {
        &self.failures
    }

    /// The slot of the tick a sample stamped `t_ns` belongs to; `None` for a tick already
    /// joined (a repeated sample). Errors for a tick so far ahead of the oldest incomplete
    /// one that holding every tick between would take more than [`MAX_PENDING_TICKS`]
    /// slots (a bad stamp, or a stream that stopped long ago).
    fn slot(&mut self, t_ns: u64) -> Result<Option<&mut Slot>, RuntimeError> {
        let k = self.sched.tick_of(t_ns);
        let Some(i) = k.checked_sub(self.next) else { return Ok(None) };
        if i >= MAX_PENDING_TICKS {
            return Err(RuntimeError::Join(format!(
                "a sample stamped tick {k} is {i} ticks ahead of tick {}, the oldest one still missing a \
                 sample (at most {MAX_PENDING_TICKS} ticks are held)",
                self.next
            )));
        }
        let i = i as usize;
        if i >= self.pending.len() {
            self.pending.resize_with(i + 1, Slot::default);
        }
        Ok(Some(&mut self.pending[i]))
    }

    fn latest<T: Copy>(list: &[T], t_ns: u64, stamp: impl Fn(&T) -> u64) -> Option<T> {
        let i = list.partition_point(|c| stamp(c) <= t_ns);
        (i > 0).then(|| list[i - 1])
    }

    /// Join every complete tick up to `upto` (inclusive), handing each to `row` in tick
    /// order. Commands and plans stamped ≤ a tick must have been fed before it is flushed.
    /// A tick `row` fails on is still joined (it counts in the metrics); the error is
    /// returned at once.
    pub fn flush<E>(&mut self, upto: u64, mut row: impl FnMut(&Joined) -> Result<(), E>) -> Result<(), E> {
        while self.next <= upto {
            let k = self.next;
            let Some(&Slot { truth: Some(truth), meas: Some(meas), est: Some(est) }) = self.pending.front() else {
                break;
            };
            self.pending.pop_front();
            let t_ns = self.sched.t_ns(k);
            let t = k as f64 / self.sched.rates().plant_hz;
            if let Some(trig) = &mut self.triggers {
                for f in trig.fire(t, [truth.state[0], truth.state[1]]) {
                    self.placed.retain(|p| p.cable != f.cable);
                    self.failures.push(f);
                }
            }
            let cmd = Self::latest(&self.commands, t_ns, |c| c.header.t_sim_ns);
            let plan = Self::latest(&self.plans, t_ns, |p| p.header.t_sim_ns);
            let failed: [bool; 4] =
                core::array::from_fn(|c| self.failures.iter().any(|f| f.cable.index() == c && f.at_s <= t));
            let sample = TickSample {
                t,
                pos: [truth.state[0], truth.state[1]],
                est: [est.x[0], est.x[1]],
                most_probable: est.most_probable as u8,
                true_mode: true_mode(&self.failures, t).number(),
                tension: truth.tension,
                failed,
                path_done: cmd.is_some_and(|c| c.path_done != 0),
            };
            self.ticks.push(sample);
            self.next += 1;
            row(&Joined { k, t, truth, meas, est, cmd, plan, sample })?;
        }
        Ok(())
    }

    /// Number of ticks joined so far.
    pub fn ticks_done(&self) -> u64 {
        self.next
    }

    /// The joined ticks.
    pub fn ticks(&self) -> &[TickSample] {
        &self.ticks
    }

    /// The judged numbers of the ticks joined: along `path` at reference speed `v_ref`, a
    /// recovery ending once the smoothed cross-track error stays below `threshold_m` for 1 s.
    pub fn judge(&self, path: &Path, v_ref: f64, threshold_m: f64) -> Judgement {
        let mut onsets: Vec<Onset> = self
            .failures
            .iter()
            .map(|f| Onset { cable: f.cable.letter(), at_s: f.at_s, mode: true_mode(&self.failures, f.at_s).number() })
            .collect();
        onsets.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        // A failure placed by path position the run never reached: judged as one that
        // never happened (onset NaN, never detected nor recovered from), in the mode it
        // would have led to after every other.
        for p in &self.placed {
            let mut all = self.failures.clone();
            all.push(CableFailure { cable: p.cable, at_s: f64::NEG_INFINITY, ramp_s: p.ramp_s });
            onsets.push(Onset {
                cable: p.cable.letter(),
                at_s: f64::NAN,
                mode: true_mode(&all, f64::INFINITY).number(),
            });
        }
        judge(&self.ticks, 1.0 / self.sched.rates().plant_hz, path, &onsets, v_ref, threshold_m)
    }
}

impl RecordSink for TickJoin {
    fn truth(&mut self, s: &Truth) -> Result<(), RuntimeError> {
        if let Some(slot) = self.slot(s.header.t_sim_ns)? {
            slot.truth = Some(*s);
        }
        Ok(())
    }
    fn measurement(&mut self, s: &Measurement) -> Result<(), RuntimeError> {
        if let Some(slot) = self.slot(s.header.t_sim_ns)? {
            slot.meas = Some(*s);
        }
        Ok(())
    }
    fn estimate(&mut self, s: &Estimate) -> Result<(), RuntimeError> {
        if let Some(slot) = self.slot(s.header.t_sim_ns)? {
            slot.est = Some(*s);
        }
        Ok(())
    }
    fn command(&mut self, s: &Command) -> Result<(), RuntimeError> {
        self.commands.push(*s);
        Ok(())
    }
    fn plan(&mut self, s: &Plan) -> Result<(), RuntimeError> {
        self.plans.push(*s);
        Ok(())
    }
    fn flush(&mut self, upto: u64) -> Result<(), RuntimeError> {
        TickJoin::flush(self, upto, |_| Ok(()))
    }
}
