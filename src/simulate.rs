//! `rcdpr simulate`: the three stages stepped in one thread in deterministic lockstep (sim
//! time only), over in-memory ports, with the recorder's join consuming every sample as it
//! is sent — the run-time core of [`crate::runtime`] with nothing between the stages but
//! queues. Within a
//! tick the stages go in the schedule's data-flow order ([`crate::runtime::STAGE_ORDER`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use rcdpr_bridge::{Role, RunId, TopicKind};

use crate::record::{Metrics, Recorder};
use crate::runtime::impair::Port;
use crate::runtime::{
    ControllerStage, EstimatorStage, HostedPlant, Impairments, Initial, Joiner, MemBus, Outbox, Pacing, PlantStage,
    ReleaseClock, Runner, Sample, Schedule,
};
use crate::scenario::Scenario;
use crate::summary::progress;

/// The in-memory wire of one thread: every sample a stage sends goes to the queues of the
/// stages that read it and, as it is sent, to the recorder's join (in one thread the
/// recorder needs no queue of its own: it consumes in publication order).
struct SimBus {
    bus: MemBus,
    joiner: Joiner<Recorder>,
}

impl Outbox for SimBus {
    fn send(&mut self, sample: Sample, notify: bool) -> Result<()> {
        self.bus.send(sample, notify)?;
        self.joiner.consume(sample)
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
    // An FMU plant is unpacked in the output directory (removed when the plant is dropped).
    crate::outdir::check(out, s).map_err(|e| e.error)?;
    let (model, _) = HostedPlant::new(s, &init, Some(out))?;
    let mut plant = Runner::new(PlantStage::new(sched, model, &init), sched, Pacing::Lockstep, false);
    let mut est = Runner::new(EstimatorStage::new(s, sched, &init)?, sched, Pacing::Lockstep, false);
    let mut ctrl = Runner::new(ControllerStage::new(s, sched, &init)?, sched, Pacing::Lockstep, false);
    // Channel impairments act at each consumer's port, in sim time.
    let imp = Impairments::of(s, sched);
    let mut plant_in = Port::new(&mut plant_in, imp.as_ref(), TopicKind::Command, ReleaseClock::Sim);
    let mut est_in = Port::new(&mut est_in, imp.as_ref(), TopicKind::Measurement, ReleaseClock::Sim);
    let mut ctrl_in = Port::new(&mut ctrl_in, imp.as_ref(), TopicKind::Estimate, ReleaseClock::Sim);
    let run = RunId::new(&format!("simulate-{}", s.name.replace(|c: char| !c.is_ascii_alphanumeric(), "-")))?;
    let mut bus = SimBus { bus, joiner: Joiner::new(s, sched, Recorder::create(s, out, &run)?)? };
    let hz = s.file.rates.plant_hz.round() as u64;
    let pb = progress(sched.last_tick() / hz.max(1), &format!("simulate {}", s.name));
    let mut at = 0;
    let stepped = (|| -> Result<()> {
        for k in sched.ticks(Role::Plant) {
            at = k;
            plant.tick(k, plant_in.get(), &mut bus)?;
            if sched.steps(Role::Estimator, k) {
                est.tick(k, est_in.get(), &mut bus)?;
            }
            if sched.steps(Role::Controller, k) {
                ctrl.tick(k, ctrl_in.get(), &mut bus)?;
            }
            bus.joiner.flush()?;
            if k.is_multiple_of(hz) {
                pb.set_position(k / hz);
            }
        }
        Ok(())
    })();
    pb.finish_and_clear();
    if let Err(e) = stepped {
        // A stage error or an output that cannot be written (a full disk): the outputs up
        // to here, with the `fault` object, as `launch` writes them.
        let fault = serde_json::json!({
            "process": "simulate",
            "kind": "failed",
            "last_completed_tick": at.checked_sub(1),
            "last_completed_t_s": at.checked_sub(1).map(|k| sched.t_ns(k) as f64 * 1e-9),
            "message": format!("{e:#}"),
        });
        match bus.joiner.abort().recorder.finish_with(wall.elapsed().as_secs_f64(), None, Some(fault)) {
            Ok(_) => eprintln!("the outputs up to the fault are in {} (metrics.json has the fault)", out.display()),
            Err(err) => eprintln!("could not write every output up to the fault into {}: {err:#}", out.display()),
        }
        return Err(e);
    }
    bus.joiner.end()?.recorder.finish(wall.elapsed().as_secs_f64(), None)
}
