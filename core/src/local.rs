//! A whole run in one thread: the three stages stepped in deterministic lockstep (sim time
//! only) over in-memory ports, in the schedule's data-flow order within each tick
//! ([`crate::STAGE_ORDER`]), with the join consuming every sample as it is sent (in one
//! thread the recorder needs no queue: it consumes in publication order). Channel
//! impairments act at each consumer's port, in sim time. `rcdpr simulate` is this with the
//! `rcdpr` package's recorder as the sink; `examples/custom_plant.rs` runs it with a plant
//! of its own.

use rcdpr_wire::{Role, TopicKind};

use crate::assembly::Assembly;
use crate::driver::{Pacing, Runner};
use crate::error::{BoxError, RuntimeError};
use crate::impair::{Port, ReleaseClock};
use crate::join::{Joiner, RecordSink, Recording};
use crate::ports::{MemBus, Outbox};
use crate::stage::{PlantModel, PlantStage, Sample};

/// The in-memory wire of one thread: every sample a stage sends goes to the queues of the
/// stages that read it and, as it is sent, to the join.
struct LocalBus<R: RecordSink> {
    bus: MemBus,
    joiner: Joiner<R>,
}

impl<R: RecordSink> Outbox for LocalBus<R> {
    fn send(&mut self, sample: Sample, notify: bool) -> Result<(), RuntimeError> {
        self.bus.send(sample, notify)?;
        self.joiner.consume(sample)
    }
}

/// A run that stopped early: the error, the tick it happened at, and what was recorded up
/// to there (the join aborted: whole ticks only).
pub struct LocalFailure<R> {
    /// What went wrong (a stage error, or a sink that could not write).
    pub error: RuntimeError,
    /// The tick being stepped.
    pub tick: u64,
    /// The recording up to the fault.
    pub recording: Recording<R>,
}

/// Runs `parts` to its last tick with `plant` (built by [`Assembly::plant`] or
/// [`Assembly::plant_with`]) and the assembly's estimator and controller, feeding the sink
/// `make_sink` makes once the stages are built. `progress` is called with each plant tick
/// before it is stepped. The outer error: the run could not start (a stage or the sink
/// could not be built) or its recording is incomplete at the end; the inner one: it
/// stopped at a tick. A sink that cannot be made is a [`RuntimeError::Sink`] (its error
/// unchanged).
pub fn run_local<M: PlantModel, R: RecordSink, E: Into<BoxError>>(
    parts: &Assembly,
    plant: PlantStage<M>,
    make_sink: impl FnOnce() -> Result<R, E>,
    mut progress: impl FnMut(u64),
) -> Result<Result<Recording<R>, LocalFailure<R>>, RuntimeError> {
    let sched = parts.schedule;
    let mut bus = MemBus::default();
    let mut plant_in = bus.command.subscribe();
    let mut est_in = bus.measurement.subscribe();
    let mut ctrl_in = bus.estimate.subscribe();
    let mut plant = Runner::new(plant, sched, Pacing::Lockstep, false);
    let est = parts.estimator()?;
    let prior = est.prior();
    let mut est = Runner::new(est, sched, Pacing::Lockstep, false);
    let mut ctrl = Runner::new(parts.controller()?, sched, Pacing::Lockstep, false);
    let imp = parts.impairments.as_ref();
    let mut plant_in = Port::new(&mut plant_in, imp, TopicKind::Command, ReleaseClock::Sim);
    let mut est_in = Port::new(&mut est_in, imp, TopicKind::Measurement, ReleaseClock::Sim);
    let mut ctrl_in = Port::new(&mut ctrl_in, imp, TopicKind::Estimate, ReleaseClock::Sim);
    let mut bus = LocalBus { bus, joiner: parts.joiner(prior, make_sink().map_err(RuntimeError::sink)?)? };
    let mut at = 0;
    let stepped = (|| -> Result<(), RuntimeError> {
        for k in sched.ticks(Role::Plant) {
            at = k;
            progress(k);
            plant.tick(k, plant_in.get(), &mut bus)?;
            if sched.steps(Role::Estimator, k) {
                est.tick(k, est_in.get(), &mut bus)?;
            }
            if sched.steps(Role::Controller, k) {
                ctrl.tick(k, ctrl_in.get(), &mut bus)?;
            }
            bus.joiner.flush()?;
        }
        Ok(())
    })();
    Ok(match stepped {
        Ok(()) => Ok(bus.joiner.end()?),
        Err(error) => Err(LocalFailure { error, tick: at, recording: bus.joiner.abort() }),
    })
}
