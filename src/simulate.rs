//! `rcdpr simulate`: the three stages stepped in one thread in deterministic lockstep (sim
//! time only), over in-memory ports, with the recorder consuming every sample — the
//! run-time core of [`crate::runtime`] with nothing between the stages but queues. Within a
//! tick the stages go in the schedule's data-flow order ([`crate::runtime::STAGE_ORDER`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use rcdpr_bridge::{Role, RunId};

use crate::record::{Metrics, Recorder};
use crate::runtime::{
    ControllerStage, EstimatorStage, Initial, Joiner, MemBus, MemInbox, NativePlant, Pacing, PlantStage, Runner,
    Sample, Schedule,
};
use crate::scenario::Scenario;
use crate::summary::progress;

/// The recorder's subscriptions to the five in-memory channels.
struct RecorderInboxes {
    truth: MemInbox<rcdpr_bridge::Truth>,
    measurement: MemInbox<rcdpr_bridge::Measurement>,
    estimate: MemInbox<rcdpr_bridge::Estimate>,
    command: MemInbox<rcdpr_bridge::Command>,
    plan: MemInbox<rcdpr_bridge::Plan>,
}

impl RecorderInboxes {
    fn subscribe(bus: &mut MemBus) -> Self {
        RecorderInboxes {
            truth: bus.truth.subscribe(),
            measurement: bus.measurement.subscribe(),
            estimate: bus.estimate.subscribe(),
            command: bus.command.subscribe(),
            plan: bus.plan.subscribe(),
        }
    }
    /// Everything queued, to the join.
    fn drain_into(&mut self, joiner: &mut Joiner<Recorder>) -> Result<()> {
        while let Some(s) = self.truth.pop() {
            joiner.consume(Sample::Truth(s))?;
        }
        while let Some(s) = self.measurement.pop() {
            joiner.consume(Sample::Measurement(s))?;
        }
        while let Some(s) = self.estimate.pop() {
            joiner.consume(Sample::Estimate(s))?;
        }
        while let Some(s) = self.plan.pop() {
            joiner.consume(Sample::Plan(s))?;
        }
        while let Some(s) = self.command.pop() {
            joiner.consume(Sample::Command(s))?;
        }
        joiner.flush()
    }
}

/// Run a scenario in one process; write every output into `out`.
pub fn simulate(s: &Scenario, out: &Path) -> Result<(Metrics, PathBuf)> {
    let wall = Instant::now();
    // One thread in sim time is lockstep whatever the scenario's clock says (metrics.json
    // and the recording say so too).
    let mut s = s.clone();
    s.file.run.clock = crate::scenario::ClockKind::Lockstep;
    let s = &s;
    let sched = Schedule::of(s)?;
    let init = Initial::of(s)?;
    let mut bus = MemBus::default();
    let mut plant_in = bus.command.subscribe();
    let mut est_in = bus.measurement.subscribe();
    let mut ctrl_in = bus.estimate.subscribe();
    let mut rec_in = RecorderInboxes::subscribe(&mut bus);
    let mut plant =
        Runner::new(PlantStage::new(sched, NativePlant::new(s, &init), &init), sched, Pacing::Lockstep, false);
    let mut est = Runner::new(EstimatorStage::new(s, sched, &init)?, sched, Pacing::Lockstep, false);
    let mut ctrl = Runner::new(ControllerStage::new(s, sched, &init)?, sched, Pacing::Lockstep, false);
    let run = RunId::new(&format!("simulate-{}", s.name.replace(|c: char| !c.is_ascii_alphanumeric(), "-")))?;
    let mut joiner = Joiner::new(s, sched, Recorder::create(s, out, &run)?)?;
    let hz = s.file.rates.plant_hz.round() as u64;
    let pb = progress(sched.last_tick() / hz.max(1), &format!("simulate {}", s.name));
    for k in sched.ticks(Role::Plant) {
        plant.tick(k, &mut plant_in, &mut bus)?;
        if sched.steps(Role::Estimator, k) {
            est.tick(k, &mut est_in, &mut bus)?;
        }
        if sched.steps(Role::Controller, k) {
            ctrl.tick(k, &mut ctrl_in, &mut bus)?;
        }
        rec_in.drain_into(&mut joiner)?;
        if k.is_multiple_of(hz) {
            pb.set_position(k / hz);
        }
    }
    pb.finish_and_clear();
    joiner.end()?.recorder.finish(wall.elapsed().as_secs_f64(), None)
}
