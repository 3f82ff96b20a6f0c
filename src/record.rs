//! The recorder: joins the sample streams of a run by tick and turns them into the run's
//! outputs — `timeseries.csv`, `metrics.json`, `run.mcap`, `scenario.toml` and
//! `report.html`. The single-process `simulate` and the recorder process of `launch` feed
//! it the same samples, so they write the same files.
//!
//! `timeseries.csv` has one row per 10 ms (every `plant_hz / 100`-th plant tick; every
//! tick if the plant runs at ≤ 100 Hz), its columns those of [`crate::columns`]; the metrics
//! use every tick.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rcdpr_bridge::{
    ChunkCompression, Command, Estimate, McapWriter, Measurement, Plan, RecordOptions, RunId, TopicKind, Truth,
};

use crate::columns::{self, Column};
use crate::scenario::{RecordCompression, Scenario};
use rcdpr_core::ticks::{Joined, TickJoin};
use rcdpr_core::{RecordSink, RuntimeError, Schedule};

pub use rcdpr_core::metrics::Metrics;

pub use rcdpr_core::ticks::MAX_PENDING_TICKS;

/// The data channels `run.mcap` records.
#[derive(Clone, Copy)]
struct InMcap {
    truth: bool,
    meas: bool,
    est: bool,
    cmd: bool,
    plan: bool,
}

impl InMcap {
    fn of(s: &Scenario) -> InMcap {
        let r = &s.file.record;
        let on = |t: TopicKind| r.records(&t.short_name());
        InMcap {
            truth: on(TopicKind::Truth),
            meas: on(TopicKind::Measurement),
            est: on(TopicKind::Estimate),
            cmd: on(TopicKind::Command),
            plan: on(TopicKind::Plan),
        }
    }
}

/// Joins the streams by tick and writes the outputs.
pub struct Recorder {
    scenario: Scenario,
    sched: Schedule,
    dir: PathBuf,
    path: rcdpr_controller::Path,
    /// `None` once a write to it failed (the rows after are not written; the ticks still
    /// count in the metrics).
    csv: Option<BufWriter<File>>,
    mcap: McapWriter<BufWriter<File>>,
    /// Which data channels go into `run.mcap` (`[record] channels`), by [`TopicKind`].
    in_mcap: InMcap,
    /// `run.mcap`'s messages put in the one order of [`McapOrder`] before they are written.
    order: McapOrder,
    decimate: u64,
    /// The streams joined by tick: the metrics' ticks, and each complete tick for its row.
    join: TickJoin,
    line: String,
    /// The live view's feed (`rcdpr launch --live`): every sample `run.mcap` could get.
    live: Option<crate::live::LiveFeed>,
}

impl Recorder {
    /// Create the output directory and files.
    pub fn create(scenario: &Scenario, dir: &Path, run: &RunId) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("create output directory {}", dir.display()))?;
        std::fs::write(dir.join("scenario.toml"), scenario.to_toml()).context("write scenario.toml")?;
        let csv_path = dir.join("timeseries.csv");
        let mut csv =
            BufWriter::new(File::create(&csv_path).with_context(|| format!("create {}", csv_path.display()))?);
        writeln!(csv, "{}", columns::header())?;
        // Lockstep runs leave the wall stamps out so reruns give the same bytes; realtime
        // runs keep them (publish_time = send time: the latency a user came to measure).
        let deterministic = scenario.file.run.clock == crate::scenario::ClockKind::Lockstep;
        let compression = match scenario.file.record.compression {
            RecordCompression::Zstd => ChunkCompression::Zstd,
            RecordCompression::Lz4 => ChunkCompression::Lz4,
            RecordCompression::None => ChunkCompression::None,
        };
        let mcap =
            McapWriter::create(&dir.join("run.mcap"), RecordOptions { run: run.clone(), deterministic, compression })
                .context("create run.mcap")?;
        let path = rcdpr_controller::Path::from_polyline(&scenario.file.path.points, scenario.file.path.spacing_m)
            .context("the scenario's path")?;
        let r = &scenario.file.rates;
        let decimate = ((r.plant_hz / 100.0).round() as u64).max(1);
        let sched = Schedule::of(&scenario.run_config())?;
        let join = TickJoin::new(sched, &scenario.failures).with_triggers(
            (!scenario.path_failures.is_empty())
                .then(|| rcdpr_core::PathTriggers::new(path.clone(), &scenario.path_failures)),
        );
        Ok(Self {
            scenario: scenario.clone(),
            sched,
            dir: dir.to_path_buf(),
            path,
            csv: Some(csv),
            mcap,
            in_mcap: InMcap::of(scenario),
            order: McapOrder::new(&sched),
            decimate,
            join,
            line: String::with_capacity(2048),
            live: None,
        })
    }

    /// Also feeds every sample to the live view (`rcdpr launch --live`, [`crate::live`]).
    pub fn with_live(mut self, live: Option<crate::live::LiveFeed>) -> Self {
        self.live = live;
        self
    }

    /// A plant truth sample.
    pub fn truth(&mut self, s: &Truth) -> Result<()> {
        self.order.arrived(Pending::Truth(*s), self.in_mcap.truth);
        self.write_ordered(false)?;
        if let Some(l) = &mut self.live {
            l.sample(TopicKind::Truth, s);
        }
        Ok(self.join.truth(s)?)
    }
    /// A measurement.
    pub fn measurement(&mut self, s: &Measurement) -> Result<()> {
        self.order.arrived(Pending::Meas(*s), self.in_mcap.meas);
        self.write_ordered(false)?;
        if let Some(l) = &mut self.live {
            l.sample(TopicKind::Measurement, s);
        }
        Ok(self.join.measurement(s)?)
    }
    /// An estimate.
    pub fn estimate(&mut self, s: &Estimate) -> Result<()> {
        self.order.arrived(Pending::Est(*s), self.in_mcap.est);
        self.write_ordered(false)?;
        if let Some(l) = &mut self.live {
            l.sample(TopicKind::Estimate, s);
        }
        Ok(self.join.estimate(s)?)
    }
    /// A command.
    pub fn command(&mut self, s: &Command) -> Result<()> {
        self.order.arrived(Pending::Cmd(*s), self.in_mcap.cmd);
        self.write_ordered(false)?;
        if let Some(l) = &mut self.live {
            l.sample(TopicKind::Command, s);
        }
        Ok(self.join.command(s)?)
    }
    /// A plan.
    pub fn plan(&mut self, s: &Plan) -> Result<()> {
        self.order.arrived(Pending::Plan(*s), self.in_mcap.plan);
        self.write_ordered(false)?;
        if let Some(l) = &mut self.live {
            l.sample(TopicKind::Plan, s);
        }
        Ok(self.join.plan(s)?)
    }

    /// Writes to `run.mcap` every message no later arrival can precede in [`McapOrder`]'s
    /// order (`all`: every message held, at the end of the run).
    fn write_ordered(&mut self, all: bool) -> Result<()> {
        while let Some(m) = self.order.next(all) {
            let w = match &m {
                Pending::Meas(s) => self.mcap.write(TopicKind::Measurement, s),
                Pending::Truth(s) => self.mcap.write(TopicKind::Truth, s),
                Pending::Est(s) => self.mcap.write(TopicKind::Estimate, s),
                Pending::Plan(s) => self.mcap.write(TopicKind::Plan, s),
                Pending::Cmd(s) => self.mcap.write(TopicKind::Command, s),
            };
            w.with_context(|| mcap_failed(&self.dir))?;
        }
        Ok(())
    }

    /// Write every complete tick up to `upto` (inclusive). Commands and plans stamped ≤ a
    /// tick must have been fed before it is flushed.
    pub fn flush(&mut self, upto: u64) -> Result<()> {
        let Self { join, csv, line, path, decimate, dir, .. } = self;
        join.flush(upto, |j| {
            if !j.k.is_multiple_of(*decimate) {
                return Ok(());
            }
            Self::row(line, path, j);
            if let Some(w) = csv.as_mut()
                && let Err(e) = w.write_all(line.as_bytes())
            {
                return Err(anyhow::Error::new(e).context(format!("write {}", dir.join("timeseries.csv").display())));
            }
            Ok(())
        })
        .inspect_err(|_| {
            if self.csv.is_some() {
                self.csv_failed();
            }
        })
    }

    /// Number of ticks written so far.
    pub fn ticks_done(&self) -> u64 {
        self.join.ticks_done()
    }

    /// The CSV row of a joined tick into `l`.
    fn row(l: &mut String, path: &rcdpr_controller::Path, j: &Joined) {
        let Joined { t, truth: tr, meas: m, est: e, cmd, plan, sample, .. } = j;
        let (t, tr, m, e) = (*t, tr, m, e);
        let (s, ct) = path.nearest_arc(sample.pos);
        let mp = (e.most_probable as usize).clamp(1, 7) - 1;
        let (kappa, lambda) = plan.map_or((f64::NAN, f64::NAN), |p| (p.kappa[mp], p.lambda[mp]));
        let q = cmd.map_or([f64::NAN; 8], |c| c.q);
        // "No carrot" is a flag on the wire (protocol 3) and NaN in the CSV, as before.
        let carrot = cmd.and_then(|c| c.carrot()).unwrap_or([f64::NAN; 2]);
        let vdes = cmd.map_or([f64::NAN; 2], |c| c.v_des);
        let true_mode = sample.true_mode;
        let path_done = sample.path_done;
        let value = |c: Column| -> f64 {
            match c {
                Column::Time => t,
                // state = [x, y, φ, vx, vy, …]
                Column::TruePose(a) => tr.state[a.index()],
                Column::TrueVelocity(a) => tr.state[3 + a.index()],
                Column::EstPose(a) => e.x[a.index()],
                Column::MeasPose(a) => m.pose[a.index()],
                Column::Weight(mode) => e.weights[mode.index()],
                Column::ModeEst => e.most_probable as f64,
                Column::ModeTrue => true_mode as f64,
                Column::CmdJoint(j, c) => q[j.index(c)],
                Column::TrueJoint(j, c) => tr.joints[j.index(c)],
                Column::MeasJoint(j, c) => m.joints[j.index(c)],
                Column::Tension(c) => tr.tension[c.index()],
                Column::Health(c) => tr.health[c.index()],
                Column::Kappa => kappa,
                Column::Lambda => lambda,
                Column::CrossTrack => ct,
                Column::PathS => s,
                Column::Carrot(a) => carrot[a.index()],
                Column::VDes(a) => vdes[a.index()],
                Column::PathDone => f64::from(u8::from(path_done)),
            }
        };
        l.clear();
        // Byte for byte what `write!(l, "{v}")` writes, without `core::fmt`'s cost.
        for (i, c) in Column::ALL.into_iter().enumerate() {
            if i > 0 {
                l.push(',');
            }
            rcdpr_bridge::wire::push_f64_display(l, value(c));
        }
        l.push('\n');
    }

    /// After a failed write to `timeseries.csv`: drop the rows still buffered (never
    /// written later, behind a cut) and cut the file after its last whole line.
    fn csv_failed(&mut self) {
        if let Some(csv) = self.csv.take() {
            let (file, _unwritten) = csv.into_parts();
            drop(file);
            let path = self.dir.join("timeseries.csv");
            if let Err(e) = crate::recover::cut_torn_line(&path) {
                eprintln!("warning: cannot cut the torn last line of {}: {e}", path.display());
            }
        }
    }

    /// Judge the run and write `metrics.json`, finish `run.mcap` and write `report.html`.
    pub fn finish(self, wall_time_s: f64, timing: Option<serde_json::Value>) -> Result<(Metrics, PathBuf)> {
        self.finish_with(wall_time_s, timing, None)
    }

    /// [`Recorder::finish`] of a run that ended early: every tick that is complete is
    /// written (whole lines only), `metrics.json` judges the run up to there and carries
    /// `fault`, `run.mcap` is finished with its summary.
    pub fn finish_with(
        mut self,
        wall_time_s: f64,
        timing: Option<serde_json::Value>,
        fault: Option<serde_json::Value>,
    ) -> Result<(Metrics, PathBuf)> {
        // Every output is attempted even when one fails (a full disk, a file-size limit):
        // what can be written is, and the error lists what could not.
        let mut failed: Vec<anyhow::Error> = Vec::new();
        if let Err(e) = self.flush(u64::MAX) {
            failed.push(e);
            // The CSV is off now: the rest of the ticks still reach the metrics.
            if let Err(e) = self.flush(u64::MAX) {
                failed.push(e);
            }
        }
        if let Some(csv) = &mut self.csv
            && let Err(e) = csv.flush()
        {
            self.csv_failed();
            failed.push(anyhow::Error::new(e).context(format!("write {}", self.dir.join("timeseries.csv").display())));
        }
        let judgement = self.join.judge(
            &self.path,
            self.scenario.file.path.speed_mps,
            self.scenario.file.metrics.recovery_threshold_m,
        );
        let sim_time_s = self.join.ticks().last().map_or(0.0, |t| t.t);
        let metrics = Metrics {
            scenario: self.scenario.name.clone(),
            seed: self.scenario.file.run.seed,
            clock: self.scenario.file.run.clock.to_string(),
            noise_scale: self.scenario.file.model.noise_scale,
            sim_time_s,
            wall_time_s,
            realtime_factor: if wall_time_s > 0.0 { sim_time_s / wall_time_s } else { 0.0 },
            impairments: rcdpr_core::Impairments::of(
                &self.scenario.file.impairment,
                self.scenario.file.run.seed,
                self.sched,
            )
            .map(|m| m.counts()),
            unavailable: unavailable(&judgement),
            judgement,
            timing,
            fault,
        };
        let metrics_path = self.dir.join("metrics.json");
        if let Err(e) = serde_json::to_string_pretty(&metrics)
            .map_err(anyhow::Error::from)
            .and_then(|t| Ok(std::fs::write(&metrics_path, t + "\n")?))
        {
            // A half-written metrics.json would read as a broken run: none is clearer.
            let _ = std::fs::remove_file(&metrics_path);
            failed.push(e.context(format!("write {}", metrics_path.display())));
        }
        if let Err(e) = self.write_ordered(true) {
            failed.push(e);
        }
        if let Err(e) = self.mcap.finish() {
            failed.push(anyhow::Error::new(e).context(format!(
                "finish {} (it holds what was written before; `rcdpr recover {}` makes a finished file of \
                 its whole chunks once there is space)",
                self.dir.join("run.mcap").display(),
                self.dir.display()
            )));
        }
        let report = crate::report::write_report(&self.dir).context("write report.html");
        match (failed.len(), report) {
            (0, Ok(report)) => Ok((metrics, report)),
            (_, report) => {
                if let Err(e) = report {
                    failed.push(e);
                }
                let mut list = failed.iter().map(|e| format!("{e:#}")).collect::<Vec<_>>();
                list.dedup();
                anyhow::bail!("{}", list.join("; "))
            }
        }
    }
}

/// A message for `run.mcap`, held until its place in the order is certain.
enum Pending {
    Meas(Measurement),
    Truth(Truth),
    Est(Estimate),
    Plan(Plan),
    Cmd(Command),
}

impl Pending {
    /// Its stream, in the order messages of one stamp are written (the order `simulate`'s
    /// stages publish them in a tick: the plant's measurement and truth, the estimate, the
    /// plan, the command).
    fn rank(&self) -> usize {
        match self {
            Pending::Meas(_) => 0,
            Pending::Truth(_) => 1,
            Pending::Est(_) => 2,
            Pending::Plan(_) => 3,
            Pending::Cmd(_) => 4,
        }
    }
    fn stamp(&self) -> u64 {
        match self {
            Pending::Meas(s) => s.header.t_sim_ns,
            Pending::Truth(s) => s.header.t_sim_ns,
            Pending::Est(s) => s.header.t_sim_ns,
            Pending::Plan(s) => s.header.t_sim_ns,
            Pending::Cmd(s) => s.header.t_sim_ns,
        }
    }
}

/// The one order of `run.mcap`'s messages, whatever order the five streams arrive in: by
/// stamp, then by stream ([`Pending::rank`]), then by arrival (a stream's own order).
/// `simulate` feeds the recorder in that order already; the launcher's recorder drains five
/// subscriptions as they come (a command before the truth of its tick, a burst of truths
/// before their estimates), so without it a launched run's `run.mcap` held the same
/// messages as the simulated one's in another interleaving. Each stream arrives in stamp
/// order and on its schedule, so a message is written as soon as no stream can still bring
/// one that goes before it — in `simulate` within its own tick; what is held when the run
/// ends (a fault included) is written then. Holding every message until the sparsest
/// stream (the 2 Hz plan) had passed its stamp cost `simulate` 8–20 % of its time.
struct McapOrder {
    /// Per stream, the stamp of its latest sample (recorded in `run.mcap` or not).
    latest: [Option<u64>; 5],
    /// Per stream, the sim time between two of its samples on the schedule, ns: the
    /// recorder's measurement, truth and estimate streams have one every plant tick (the
    /// join fills the estimate between estimator ticks), commands one every LQR tick,
    /// plans one every feedforward tick. No sample of a stream can come stamped between
    /// its latest and the latest plus this.
    period_ns: [u64; 5],
    /// Per stream, its messages not yet written, in arrival (= stamp) order: the next one
    /// to write is the head first in (stamp, stream).
    held: [std::collections::VecDeque<Pending>; 5],
}

impl McapOrder {
    fn new(sched: &Schedule) -> McapOrder {
        let dt = sched.dt_ns();
        let lqr = sched.every(rcdpr_bridge::Role::Controller) * dt;
        McapOrder { latest: [None; 5], period_ns: [dt, dt, dt, sched.plan_every() * dt, lqr], held: Default::default() }
    }

    /// A sample arrived; `record`: it goes into `run.mcap` (its channel is recorded).
    fn arrived(&mut self, m: Pending, record: bool) {
        let (rank, stamp) = (m.rank(), m.stamp());
        self.latest[rank] = Some(self.latest[rank].map_or(stamp, |l| l.max(stamp)));
        if record {
            self.held[rank].push_back(m);
        }
    }

    /// The next message to write: the first held one in (stamp, stream), once no stream
    /// can still bring a sample stamped at or before it (or `all`).
    fn next(&mut self, all: bool) -> Option<Pending> {
        let (rank, stamp) = self
            .held
            .iter()
            .enumerate()
            .filter_map(|(rank, q)| q.front().map(|m| (rank, m.stamp())))
            .min_by_key(|&(rank, stamp)| (stamp, rank))?;
        // Stream `s` can still bring one before it if its next sample on the schedule
        // could be stamped earlier, or as early from a stream written before it.
        let settled = |(s, l): (usize, &Option<u64>)| {
            l.is_some_and(|l| {
                let next = l.saturating_add(self.period_ns[s]);
                l >= stamp || next > stamp || (next == stamp && s > rank)
            })
        };
        let ready = self.latest.iter().enumerate().all(settled);
        (all || ready).then(|| self.held[rank].pop_front().expect("a head"))
    }
}

/// The context of a failed write to `run.mcap` in `dir`.
fn mcap_failed(dir: &Path) -> String {
    format!("write {}", dir.join("run.mcap").display())
}

/// The metrics that are `null` because the plant's truth lacks what they need, with the
/// reason.
fn unavailable(j: &rcdpr_core::metrics::Judgement) -> std::collections::BTreeMap<String, String> {
    let mut u = std::collections::BTreeMap::new();
    if j.min_tension_healthy_n.is_nan() {
        u.insert(
            "min_tension_healthy_n".to_owned(),
            "the plant provides no cable tensions (plant/truth tension is NaN: an FMU without tension outputs)"
                .to_owned(),
        );
    }
    u
}

/// The recorder is where the run-time core's join ([`rcdpr_core::Joiner`]) delivers; what it
/// cannot write is the core's [`RuntimeError::Sink`], its message and chain unchanged.
impl RecordSink for Recorder {
    fn truth(&mut self, s: &Truth) -> Result<(), RuntimeError> {
        Recorder::truth(self, s).map_err(RuntimeError::sink)
    }
    fn measurement(&mut self, s: &Measurement) -> Result<(), RuntimeError> {
        Recorder::measurement(self, s).map_err(RuntimeError::sink)
    }
    fn estimate(&mut self, s: &Estimate) -> Result<(), RuntimeError> {
        Recorder::estimate(self, s).map_err(RuntimeError::sink)
    }
    fn command(&mut self, s: &Command) -> Result<(), RuntimeError> {
        Recorder::command(self, s).map_err(RuntimeError::sink)
    }
    fn plan(&mut self, s: &Plan) -> Result<(), RuntimeError> {
        Recorder::plan(self, s).map_err(RuntimeError::sink)
    }
    fn flush(&mut self, upto: u64) -> Result<(), RuntimeError> {
        Recorder::flush(self, upto).map_err(RuntimeError::sink)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorder(name: &str) -> (Scenario, Recorder, PathBuf) {
        let s = crate::scenario::load(Path::new("scenarios/paper.toml"), &[]).expect("paper scenario");
        let dir = std::env::temp_dir().join(format!("rcdpr-record-{name}-{}", std::process::id()));
        let rec = Recorder::create(&s, &dir, &RunId::new("test").expect("run id")).expect("recorder");
        (s, rec, dir)
    }

    fn stamped<T: rcdpr_bridge::Message>(s: &Scenario, k: u64) -> T {
        let mut v = T::default();
        v.header_mut().t_sim_ns = Schedule::of(&s.run_config()).expect("schedule").t_ns(k);
        v
    }

    /// `run.mcap`'s order whatever the arrival order: by stamp, then measurement, truth,
    /// estimate, plan, command; a message waits only while a stream could still bring one
    /// before it on the schedule.
    #[test]
    fn mcap_messages_are_written_in_one_order_whatever_order_they_arrive_in() {
        let s = crate::scenario::load(Path::new("scenarios/paper.toml"), &[]).expect("paper scenario");
        let mut order = McapOrder::new(&Schedule::of(&s.run_config()).expect("schedule"));
        let mut written = Vec::new();
        let mut feed = |order: &mut McapOrder, m: Pending| {
            order.arrived(m, true);
            while let Some(m) = order.next(false) {
                written.push((m.rank(), m.stamp() / 1_000_000));
            }
            written.len()
        };
        // Tick 0 as the launcher's recorder may drain it: command and plan first.
        assert_eq!(feed(&mut order, Pending::Cmd(stamped(&s, 0))), 0);
        assert_eq!(feed(&mut order, Pending::Plan(stamped(&s, 0))), 0);
        assert_eq!(feed(&mut order, Pending::Truth(stamped(&s, 0))), 0);
        assert_eq!(feed(&mut order, Pending::Meas(stamped(&s, 0))), 0, "the estimate of tick 0 can still come");
        assert_eq!(feed(&mut order, Pending::Est(stamped(&s, 0))), 5);
        // Tick 1: the truth waits for its measurement, which goes first; no command or
        // plan is due before tick 20 and 500.
        assert_eq!(feed(&mut order, Pending::Truth(stamped(&s, 1))), 5);
        assert_eq!(feed(&mut order, Pending::Meas(stamped(&s, 1))), 7);
        assert_eq!(feed(&mut order, Pending::Est(stamped(&s, 1))), 8);
        assert_eq!(written, [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (0, 1), (1, 1), (2, 1)]);
        // What is held at the end is written in the same order.
        order.arrived(Pending::Est(stamped(&s, 2)), true);
        order.arrived(Pending::Truth(stamped(&s, 2)), true);
        let rest: Vec<_> = std::iter::from_fn(|| order.next(true)).map(|m| m.rank()).collect();
        assert_eq!(rest, [1, 2]);
    }

    #[test]
    fn a_tick_is_written_once_all_three_streams_have_it() {
        let (s, mut rec, dir) = recorder("join");
        // Out of order across streams and ticks, as the recorder thread may see them.
        rec.estimate(&stamped::<Estimate>(&s, 1)).unwrap();
        rec.truth(&stamped::<Truth>(&s, 1)).unwrap();
        rec.truth(&stamped::<Truth>(&s, 0)).unwrap();
        rec.measurement(&stamped::<Measurement>(&s, 0)).unwrap();
        rec.flush(u64::MAX).unwrap();
        assert_eq!(rec.ticks_done(), 0, "tick 0 has no estimate yet");
        rec.estimate(&stamped::<Estimate>(&s, 0)).unwrap();
        rec.flush(u64::MAX).unwrap();
        assert_eq!(rec.ticks_done(), 1, "tick 1 has no measurement yet");
        rec.measurement(&stamped::<Measurement>(&s, 1)).unwrap();
        // A repeat of a written tick is ignored.
        rec.truth(&stamped::<Truth>(&s, 0)).unwrap();
        rec.flush(0).unwrap();
        assert_eq!(rec.ticks_done(), 1, "flush stops at the tick asked for");
        rec.flush(1).unwrap();
        assert_eq!(rec.ticks_done(), 2);
        drop(rec);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn metrics_json_reads_back_as_written() {
        let judgement = rcdpr_core::metrics::judge(
            &[],
            1e-3,
            &rcdpr_controller::Path::from_polyline(&[[0.0, 0.0], [1.0, 0.0]], 0.1).unwrap(),
            &[],
            0.005,
            0.001,
        );
        let m = Metrics {
            scenario: "paper".into(),
            seed: 3,
            clock: "lockstep".into(),
            noise_scale: 1.0,
            sim_time_s: 150.0,
            // A run whose position went non-finite: serde_json writes NaN and ∞ as null.
            wall_time_s: f64::NAN,
            realtime_factor: f64::INFINITY,
            judgement: rcdpr_core::metrics::Judgement {
                cross_track_rms_m: f64::NAN,
                completion_time_s: Some(12.5),
                ..judgement
            },
            timing: Some(serde_json::json!({ "controller": { "mean_us": 41.5 } })),
            impairments: None,
            unavailable: [("min_tension_healthy_n".to_owned(), "no tensions".to_owned())].into(),
            fault: None,
        };
        let json = serde_json::to_string(&m).unwrap();
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
        assert!(back.wall_time_s.is_nan() && back.judgement.cross_track_rms_m.is_nan());
        assert_eq!((back.seed, back.judgement.completion_time_s), (3, Some(12.5)));
    }

    #[test]
    fn a_sample_stamped_far_ahead_is_an_error_naming_its_tick() {
        let (s, mut rec, dir) = recorder("ahead");
        rec.truth(&stamped::<Truth>(&s, MAX_PENDING_TICKS - 1)).expect("within the window");
        let err = rec.estimate(&stamped::<Estimate>(&s, MAX_PENDING_TICKS)).unwrap_err().to_string();
        assert!(err.contains(&format!("tick {MAX_PENDING_TICKS}")) && err.contains("ticks ahead of tick 0"), "{err}");
        drop(rec);
        let _ = std::fs::remove_dir_all(dir);
    }
}
