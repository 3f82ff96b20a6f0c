//! `rcdpr-core`: the run-time core of rcdpr as a library — everything a run needs between
//! its configuration and its transport, with no command line, no scenario file format and
//! no inter-process transport in it:
//!
//! - [`config`]: the typed run configuration, [`RunConfig`], built from a scenario file by
//!   the command-line package or in code;
//! - [`assembly`]: one run's schedule, initial state, impairments and stages, built from a
//!   [`RunConfig`] — what `rcdpr simulate` and every role of `rcdpr launch` build;
//! - [`roles`]: the one table of the stage roles — inputs, outputs, rate, phase, what a
//!   stale input does — that the schedule, stages, transports and launcher derive from;
//! - [`schedule`]: the tick schedule, pure — who steps at tick `k`, what each reads and
//!   publishes, what is notified, how the record fills a tick;
//! - [`stage`]: the plant (generic over its [`stage::PlantModel`]), estimator and
//!   controller behind one [`stage::Stage`] interface;
//! - [`fmu_plant`]: an FMI Co-Simulation FMU as the plant model (`[plant] kind = "fmu"`);
//! - [`impair`]: channel impairments (delay, jitter, drop, decimation) as an [`Inbox`]
//!   wrapper, decided by a pure model of the run's seed;
//! - [`ports`]: the send/receive interface with its in-memory implementation (a transport
//!   such as the iceoryx2 one in `rcdpr-bridge` implements the same traits and runs
//!   [`conformance`] against its inbox);
//! - [`driver`]: the [`driver::Runner`] that steps a stage through its ticks, paced in
//!   lockstep or realtime;
//! - [`join`]: the recorder as a consumer, joining and filling the streams by tick;
//! - [`local`]: a whole run in one thread over in-memory ports (`rcdpr simulate`, and a
//!   program using this crate as a library);
//! - [`check`]: the consumer edge — every received sample checked, bad ones rejected and
//!   counted before any stage or the record sees them;
//! - [`ticks`]: the streams joined by tick, for the judged numbers and any per-tick output;
//! - [`trigger`]: failures placed by path position, decided alike by the plant stage and
//!   the join;
//! - [`metrics`]: the judged numbers of a run, from every tick;
//! - [`conformance`]: the port contract as a test suite every transport's inbox runs;
//! - [`error`]: [`RuntimeError`], the one error type of all of them.
//!
//! `rcdpr simulate` drives the three runners in one thread over in-memory ports; each
//! process role of `rcdpr launch` drives one over iceoryx2 ports. Same schedule, same
//! stages, same join: the same bytes.

pub mod assembly;
pub mod check;
pub mod config;
pub mod conformance;
pub mod driver;
pub mod error;
pub mod fmu_plant;
pub mod impair;
pub mod join;
pub mod local;
pub mod metrics;
pub mod ports;
pub mod roles;
pub mod schedule;
pub mod stage;
pub mod ticks;
pub mod trigger;

pub use assembly::Assembly;
pub use config::{ClockKind, ImpairmentEntry, PathConfig, PlantSection, RunConfig};
pub use driver::{Pacing, Runner};
pub use error::{BoxError, RuntimeError, TransportError, TransportFailure};
pub use fmu_plant::{FmuPlant, FmuSummary, HostedPlant};
pub use impair::{Fate, Impaired, Impairments, ReleaseClock};
pub use join::{Joiner, RecordSink, Recording};
pub use local::{LocalFailure, run_local};
pub use ports::{Inbox, MemBus, MemInbox, Outbox};
pub use schedule::{Event, Need, Rates, STAGE_ORDER, Schedule, ScheduleError};
pub use stage::{
    ControllerStage, EstimatorStage, Initial, NativePlant, OnStale, PlantModel, PlantStage, Sample, Stage,
};
pub use trigger::{PathFailure, PathTriggers};
