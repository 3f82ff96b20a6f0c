//! One run, assembled once from its [`RunConfig`]: the schedule, the initial state, the
//! channel impairments, and constructors for the stages and the join. `rcdpr simulate`
//! builds every part of it in one thread; each role of `rcdpr launch` builds its own part
//! in its own process — from the same configuration, so with the same values.

use std::path::Path;

use rcdpr_wire::Estimate;

use crate::config::RunConfig;
use crate::error::RuntimeError;
use crate::fmu_plant::{FmuSummary, HostedPlant};
use crate::impair::Impairments;
use crate::join::{Joiner, RecordSink};
use crate::schedule::Schedule;
use crate::stage::{ControllerStage, EstimatorStage, Initial, PlantModel, PlantStage};
use crate::ticks::TickJoin;
use crate::trigger::PathTriggers;

/// What building a run's parts returns.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// A run's parts (module docs).
#[derive(Clone, Debug)]
pub struct Assembly {
    /// The configuration it was built from.
    pub config: RunConfig,
    /// The tick schedule.
    pub schedule: Schedule,
    /// Where every stage starts.
    pub initial: Initial,
    /// The channel impairments (`None`: an ideal wire).
    pub impairments: Option<Impairments>,
    /// The failures placed by path position, before any has happened (`None`: there are
    /// none).
    pub triggers: Option<PathTriggers>,
}

impl Assembly {
    /// The schedule, the initial state and the impairments of `cfg`.
    pub fn of(cfg: &RunConfig) -> Result<Assembly> {
        let schedule = Schedule::of(cfg)?;
        let initial = Assembly::initial(cfg)?;
        let impairments = Impairments::of(&cfg.impairments, cfg.seed, schedule);
        let triggers = if cfg.path_failures.is_empty() {
            None
        } else {
            let path = rcdpr_controller::Path::from_polyline(&cfg.path.points, cfg.path.spacing_m)
                .map_err(|e| RuntimeError::config_of("path", e))?;
            Some(PathTriggers::new(path, &cfg.path_failures))
        };
        Ok(Assembly { config: cfg.clone(), schedule, initial, impairments, triggers })
    }

    /// Where every stage of `cfg`'s run starts (mode 1's optimal configuration at the path's
    /// first point).
    pub fn initial(cfg: &RunConfig) -> Result<Initial> {
        let start = *cfg.path.points.first().ok_or_else(|| RuntimeError::config("the path has no points"))?;
        Initial::of(&cfg.robot, &cfg.controller.feedforward, start)
    }

    /// The configured plant stage (native, or the FMU unpacked inside `unpack_in`, else in
    /// the system's temporary directory), with the FMU's summary.
    pub fn plant(&self, unpack_in: Option<&Path>) -> Result<(PlantStage<HostedPlant>, Option<FmuSummary>)> {
        let (model, summary) = HostedPlant::new(&self.config, &self.initial, unpack_in)?;
        Ok((self.plant_with(model), summary))
    }

    /// A plant stage hosting a model of the caller's (a plant written against
    /// [`PlantModel`], e.g. `examples/custom_plant.rs`).
    pub fn plant_with<M: PlantModel>(&self, model: M) -> PlantStage<M> {
        PlantStage::new(self.schedule, model, &self.initial).with_triggers(self.triggers.clone())
    }

    /// The estimator stage.
    pub fn estimator(&self) -> Result<EstimatorStage> {
        EstimatorStage::new(self.config.robot.clone(), &self.config.estimator, self.schedule, &self.initial)
    }

    /// The controller stage.
    pub fn controller(&self) -> Result<ControllerStage> {
        let c = &self.config;
        ControllerStage::new(c.robot.clone(), &c.controller, &c.path, &c.plant, self.schedule, &self.initial)
    }

    /// The estimate the estimator publishes at tick 0 (its prior).
    pub fn prior(&self) -> Result<Estimate> {
        Ok(self.estimator()?.prior())
    }

    /// The streams joined by tick for the judged numbers, knowing when the run's failures
    /// happen (those placed by path position from the truth it joins).
    pub fn tick_join(&self) -> TickJoin {
        TickJoin::new(self.schedule, &self.config.plant.failures).with_triggers(self.triggers.clone())
    }

    /// The join feeding `rec`, given the prior.
    pub fn joiner<R: RecordSink>(&self, prior: Estimate, rec: R) -> Result<Joiner<R>> {
        Joiner::new(self.schedule, prior, self.config.is_realtime(), rec)
    }
}
