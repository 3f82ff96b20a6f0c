//! The typed run configuration: everything the run-time core needs to run, as plain data.
//! [`RunConfig`] is built from a scenario file by the command-line package
//! (`Scenario::run_config`), or in code (`examples/custom_plant.rs`); every constructor of
//! the core takes its part of it, never the file.
//!
//! The configuration types the core owns are also the scenario's schema for their sections
//! (serde, as the estimator's and controller's configurations are): `[plant]`
//! ([`PlantSection`]), `[[impairment]]` ([`ImpairmentEntry`]) and the clock ([`ClockKind`]).
//! Ranges and cross-checks are the scenario loader's; a `RunConfig` built in code is checked
//! where it is used ([`crate::Assembly::of`], [`crate::Schedule::new`], the crates'
//! `validate`).

use core::fmt;

use rcdpr_controller::ControllerConfig;
use rcdpr_estimator::EstimatorConfig;
use rcdpr_plant::{Body, Geometry, NoiseParams, PlantParams, Robot, SliderParams, WinchParams};
use serde::{Deserialize, Serialize};

use crate::trigger::PathFailure;

/// A start value of `[plant.start]`: the FMU host's own type (its declared type decides
/// which setter it goes to).
pub use rcdpr_fmi_host::StartValue;

/// A run, as the core sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// A name for the run (the scenario's file stem): the recording's and the progress
    /// bar's label.
    pub name: String,
    /// The stages' rates.
    pub rates: Rates,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seed of every noise generator and of the impairments' draws.
    pub seed: u64,
    /// How time advances: in lockstep the data services are lossless and a stage waits for
    /// its input; in realtime each stage paces to the wall clock.
    pub clock: ClockKind,
    /// Geometry and body (§3), shared by plant, estimator and controller.
    pub robot: Robot,
    /// The simulated plant's parameters: actuators, noise, the failures placed in time.
    pub plant: PlantParams,
    /// The failures placed by path position (`[[failure]] at_path_m`): each happens at the
    /// first tick the true end-effector's progress along the path reaches it
    /// ([`crate::trigger`]).
    pub path_failures: Vec<PathFailure>,
    /// Which plant the run hosts (native or an FMU) and how an FMU is configured.
    pub plant_model: PlantSection,
    /// The path the controller follows.
    pub path: PathConfig,
    /// The IMM (§3.3, §4).
    pub estimator: EstimatorConfig,
    /// The feedforward and LQR banks (§5); its periods are set from [`RunConfig::rates`]
    /// when the controller is built.
    pub controller: ControllerConfig,
    /// Channel impairments, at most one per channel (none: the wire is ideal).
    pub impairments: Vec<ImpairmentEntry>,
}

impl RunConfig {
    /// A run of `duration_s` along `path` with every other value the default the paper's
    /// Table 1 gives (and a scenario file that leaves a key out gets): rates 1 kHz plant and
    /// estimator, 50 Hz LQR, 2 Hz feedforward; seed 1; lockstep; the native plant with
    /// Table-1 noise; no failure; no impairment. Change the fields to taste.
    pub fn new(name: &str, path: PathConfig, duration_s: f64) -> RunConfig {
        RunConfig {
            name: name.to_owned(),
            rates: Rates { plant_hz: 1000.0, estimator_hz: 1000.0, lqr_hz: 50.0, ff_hz: 2.0 },
            duration_s,
            seed: 1,
            clock: ClockKind::Lockstep,
            robot: Robot { geometry: Geometry::default(), body: Body::default() },
            plant: PlantParams {
                slider: SliderParams::default(),
                winch: WinchParams::default(),
                noise: NoiseParams::default(),
                noise_scale: 1.0,
                failures: Vec::new(),
            },
            path_failures: Vec::new(),
            plant_model: PlantSection::default(),
            path,
            estimator: EstimatorConfig::default(),
            controller: ControllerConfig::default(),
            impairments: Vec::new(),
        }
    }

    /// Whether the run is paced by the wall clock.
    pub fn is_realtime(&self) -> bool {
        self.clock == ClockKind::Realtime
    }
}

/// The stages' rates, Hz (what a [`crate::Schedule`] is made from, with the duration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// Plant rate, Hz (its period must be a whole number of ns).
    pub plant_hz: f64,
    /// Estimator rate, Hz.
    pub estimator_hz: f64,
    /// LQR (command) rate, Hz.
    pub lqr_hz: f64,
    /// Feedforward (plan) rate, Hz.
    pub ff_hz: f64,
}

/// The path (§5.1).
#[derive(Clone, Debug, PartialEq)]
pub struct PathConfig {
    /// Polyline vertices, m (at least two).
    pub points: Vec<[f64; 2]>,
    /// Waypoint spacing (constant arc length, eq. 16), m.
    pub spacing_m: f64,
    /// Reference speed `v_ref`, m/s.
    pub speed_mps: f64,
}

/// How time advances in a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Deterministic sim time, as fast as the slowest stage allows.
    Lockstep,
    /// Wall-clock paced at `speed` × real time.
    Realtime,
}

impl fmt::Display for ClockKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ClockKind::Lockstep => "lockstep",
            ClockKind::Realtime => "realtime",
        })
    }
}

/// `[plant]`: which plant the run hosts. Default: the native plant (`rcdpr-plant`); with
/// `kind = "fmu"` an FMI 2.0 / 3.0 Co-Simulation FMU hosted in the plant process
/// ([`crate::FmuPlant`]).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// `"native"` or `"fmu"`.
    #[serde(default)]
    pub kind: PlantKind,
    /// The `.fmu` file (`kind = "fmu"`). Written relative to the scenario file's directory;
    /// resolved to an absolute path when the scenario is loaded from a file (so the resolved
    /// scenario a launch writes names it absolutely).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu: Option<String>,
    /// Where the FMU's parameters come from: `"scenario"` — the FMU is configured as this
    /// scenario's plant through the parameter names of rcdpr's own plant FMU (geometry,
    /// body, actuators, noise, `seed`, `dt`, the initial state, and the failure schedule as
    /// `failure_at_*` / `failure_ramp`); `"none"` — only `[plant.start]` (the failure
    /// schedule drives the FMU's cable-health inputs); `"auto"` (default) — `"scenario"` when
    /// the FMU has every one of those parameters, else `"none"`.
    #[serde(default)]
    pub parameters: FmuParameters,
    /// Where the measurement's noise comes from: `"fmu"` — the FMU's own measured outputs
    /// (`meas_pose_*`, `meas_*` joints); `"host"` — the host adds the scenario's measurement
    /// noise (`[model.noise]` × `noise_scale`, seeded by `run.seed`) to the FMU's true
    /// outputs; `"auto"` (default) — `"fmu"` when the FMU has measured outputs, else `"host"`.
    #[serde(default)]
    pub noise: FmuNoise,
    /// Start values by FMU variable name (parameters or inputs; numbers, integers or
    /// booleans), set after those `parameters` implies, so they win.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub start: std::collections::BTreeMap<String, StartValue>,
    /// FMU variable names of the plant's signals; defaults: the names of rcdpr's own FMU.
    #[serde(default, skip_serializing_if = "FmuMap::is_empty")]
    pub map: FmuMap,
}

impl PlantSection {
    /// Whether this is the default section: the native plant, nothing else set.
    pub fn is_native_default(&self) -> bool {
        *self == PlantSection::default()
    }
}

/// `plant.kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// `rcdpr-plant`, in the plant process.
    #[default]
    Native,
    /// An FMU, hosted in the plant process.
    Fmu,
}

/// `plant.parameters`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FmuParameters {
    /// `scenario` if the FMU has all of rcdpr's plant parameters, else `none`.
    #[default]
    Auto,
    /// From the scenario, by rcdpr's plant FMU parameter names.
    Scenario,
    /// Only `[plant.start]`.
    None,
}

/// `plant.noise`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FmuNoise {
    /// `fmu` if the FMU has measured outputs, else `host`.
    #[default]
    Auto,
    /// The FMU's measured outputs.
    Fmu,
    /// The host's noise on the FMU's true outputs.
    Host,
}

/// `[plant.map]`: FMU variable names per plant signal (each, when given, with exactly its
/// length; order as on the wire: cables A..D, joints sliders then cable lengths, pose x, y, φ).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // each field is a signal of `rcdpr_fmi_host::VariableNames`, same name
pub struct FmuMap {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub health: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slider_vel: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub health_out: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meas_pose: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub meas_joints: Option<Vec<String>>,
}

impl FmuMap {
    /// Whether no signal is mapped (every name the default).
    pub fn is_empty(&self) -> bool {
        *self == FmuMap::default()
    }

    /// Each signal: its key, its length, and the names given.
    pub fn entries(&self) -> [(&'static str, usize, Option<&Vec<String>>); 11] {
        [
            ("q", 8, self.q.as_ref()),
            ("health", 4, self.health.as_ref()),
            ("pose", 3, self.pose.as_ref()),
            ("velocity", 3, self.velocity.as_ref()),
            ("joints", 8, self.joints.as_ref()),
            ("slider_vel", 4, self.slider_vel.as_ref()),
            ("tension", 4, self.tension.as_ref()),
            ("stiffness", 4, self.stiffness.as_ref()),
            ("health_out", 4, self.health_out.as_ref()),
            ("meas_pose", 3, self.meas_pose.as_ref()),
            ("meas_joints", 8, self.meas_joints.as_ref()),
        ]
    }
}

/// One `[[impairment]]` entry: what a channel of the wire does to its samples on the way
/// to its consumer (issue 19). In lockstep it acts in sim time, decided per sample from the
/// run's seed, the channel and the sample's stamp alone ([`crate::impair`]), so a
/// stressed run is reproducible and `launch` ≡ `simulate`; in realtime it acts in wall time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpairmentEntry {
    /// `"measurement"` (plant → estimator), `"estimate"` (estimator → controller) or
    /// `"command"` (controller → plant).
    pub channel: String,
    /// Fixed delay, ms of sim time (realtime: of wall time at speed 1).
    #[serde(default)]
    pub delay_ms: f64,
    /// Extra delay drawn per sample, ms: its scale (see `jitter`).
    #[serde(default)]
    pub jitter_ms: f64,
    /// Distribution of the extra delay: `"uniform"` on `[0, jitter_ms]` or `"exponential"`
    /// with mean `jitter_ms`.
    #[serde(default)]
    pub jitter: JitterKind,
    /// Probability a sample is lost, `0 ≤ p < 1`.
    #[serde(default)]
    pub drop_prob: f64,
    /// Decimation: only every n-th of the producer's samples passes (by stamp), `n ≥ 1`.
    #[serde(default = "one_u64")]
    pub every: u64,
}

fn one_u64() -> u64 {
    1
}

/// `impairment[i].jitter`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JitterKind {
    /// Uniform on `[0, jitter_ms]`.
    #[default]
    Uniform,
    /// Exponential with mean `jitter_ms`.
    Exponential,
}

/// The longest delay or jitter scale of an impairment, ms (a minute of sim time).
pub const MAX_IMPAIRMENT_MS: f64 = 60_000.0;
