//! The run-time core every way of running a scenario plugs into:
//!
//! - [`schedule`]: the tick schedule, pure — who steps at tick `k`, what each reads and
//!   publishes, what is notified, how the record fills a tick;
//! - [`stage`]: the plant (generic over its [`stage::PlantModel`]), estimator and
//!   controller behind one [`stage::Stage`] interface;
//! - [`fmu_plant`]: an FMI Co-Simulation FMU as the plant model (`[plant] kind = "fmu"`);
//! - [`impair`]: channel impairments (delay, jitter, drop, decimation) as an [`Inbox`]
//!   wrapper, decided by a pure model of the run's seed;
//! - [`ports`]: the send/receive interface with its in-memory implementation (the iceoryx2
//!   one is `crate::roles::ipc`), and the place where channel impairments act;
//! - [`driver`]: the [`driver::Runner`] that steps a stage through its ticks, paced in
//!   lockstep or realtime;
//! - [`join`]: the recorder as a consumer, joining and filling the streams by tick;
//! - [`check`]: the consumer edge — every received sample checked, bad ones rejected and
//!   counted before any stage or the record sees them.
//!
//! `rcdpr simulate` ([`crate::simulate`]) drives the three runners in one thread over
//! in-memory ports; each process role of `rcdpr launch` ([`crate::roles`]) drives one over
//! iceoryx2 ports. Same schedule, same stages, same join: the same bytes.

pub mod check;
pub mod driver;
pub mod fmu_plant;
pub mod impair;
pub mod join;
pub mod ports;
pub mod schedule;
pub mod stage;

pub use driver::{Pacing, Runner};
pub use fmu_plant::{FmuPlant, FmuSummary, HostedPlant};
pub use impair::{Fate, Impaired, Impairments, ReleaseClock};
pub use join::{Joiner, RecordSink, Recording};
pub use ports::{Inbox, MemBus, MemInbox, Outbox};
pub use schedule::{Event, Need, Rates, STAGE_ORDER, Schedule, ScheduleError};
pub use stage::{
    ControllerStage, EstimatorStage, Initial, NativePlant, OnStale, PlantModel, PlantStage, Sample, Stage,
};

use crate::scenario::Scenario;

impl Schedule {
    /// The schedule of a (validated) scenario.
    pub fn of(s: &Scenario) -> Result<Schedule, ScheduleError> {
        let r = &s.file.rates;
        Schedule::new(
            Rates { plant_hz: r.plant_hz, estimator_hz: r.estimator_hz, lqr_hz: r.lqr_hz, ff_hz: r.ff_hz },
            s.file.run.duration_s,
            !s.file.controller.lqr, // §6.3: feedforward alone re-plans at the LQR rate
        )
    }
}
