//! Scenario files: TOML in, a validated [`Scenario`] out, before anything runs.
//!
//! Loading happens in three passes, each with errors that name the key and its line:
//! 1. TOML syntax, unknown keys and wrong types (serde with `deny_unknown_fields`; the
//!    `toml` crate reports line and column);
//! 2. ranges and consistency ([`ParamError`]s from every crate's `validate`, plus the
//!    cross-section checks here: rates divide the plant rate, the path lies inside the
//!    frame, failures lie inside the run, no cable fails twice, the failed set is a
//!    working mode);
//! 3. the key path of each range error is looked up in the parsed document for its line.
//!
//! `--set key=value` overrides are applied to the document before pass 1, so a sweep
//! changes a seed or the noise scale without editing files.

use std::fmt;
use std::path::Path;

use rcdpr_controller::ControllerConfig;
use rcdpr_estimator::EstimatorConfig;
use rcdpr_plant::{
    Body, Cable, CableFailure, CableSet, Geometry, Mode, NoiseParams, ParamError, PlantParams, Robot, SliderParams,
    WinchParams,
};
use serde::{Deserialize, Serialize};

// The sections whose types the run-time core owns (its configuration is their schema).
pub use rcdpr_core::config::{
    ClockKind, FmuMap, FmuNoise, FmuParameters, ImpairmentEntry, JitterKind, MAX_IMPAIRMENT_MS, PlantKind,
    PlantSection, StartValue,
};
use rcdpr_core::config::{PathConfig, RunConfig};
use rcdpr_core::schedule::Rates;

/// `[run]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seed of every noise generator (each process derives its own stream from it).
    pub seed: u64,
    /// Clock kind.
    #[serde(default = "default_clock")]
    pub clock: ClockKind,
    /// Real-time factor for `clock = "realtime"`.
    #[serde(default = "one")]
    pub speed: f64,
}

fn default_clock() -> ClockKind {
    ClockKind::Lockstep
}
fn one() -> f64 {
    1.0
}

/// `[rates]`, Hz (§6.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RatesSection {
    /// Plant integration and measurement rate.
    pub plant_hz: f64,
    /// Estimator rate.
    pub estimator_hz: f64,
    /// LQR (command) rate.
    pub lqr_hz: f64,
    /// Feedforward (planning) rate.
    pub ff_hz: f64,
}

impl Default for RatesSection {
    fn default() -> Self {
        Self { plant_hz: 1000.0, estimator_hz: 1000.0, lqr_hz: 50.0, ff_hz: 2.0 }
    }
}

impl RatesSection {
    /// Plant ticks per period of a stage running at `hz` (exact: validated to divide).
    pub fn ticks_per(&self, hz: f64) -> u64 {
        (self.plant_hz / hz).round() as u64
    }
    /// Plant period, s.
    pub fn plant_dt(&self) -> f64 {
        1.0 / self.plant_hz
    }
}

/// `[path]` (§5.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSection {
    /// Polyline vertices, m.
    pub points: Vec<[f64; 2]>,
    /// Waypoint spacing (constant arc length, eq. 16), m.
    pub spacing_m: f64,
    /// Reference speed `v_ref`, m/s (§6.2: 5 mm/s).
    #[serde(default = "default_speed")]
    pub speed_mps: f64,
}

fn default_speed() -> f64 {
    0.005
}

/// One `[[failure]]` entry as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureEntry {
    /// "A" | "B" | "C" | "D".
    pub cable: String,
    /// Onset, s.
    pub at_s: f64,
    /// Stiffness ramp, s (default `[model] failure_ramp_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ramp_s: Option<f64>,
}

/// `[model]`: the robot and plant parameters (MODEL.md, Table 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// Multiplies every noise standard deviation: 0 = no noise, 1 = Table 1.
    #[serde(default = "one")]
    pub noise_scale: f64,
    /// Default stiffness ramp of a failure `Δt_f`, s (Table 1: 0.1 s).
    #[serde(default = "default_ramp")]
    pub failure_ramp_s: f64,
    /// Frame, rails and end-effector.
    #[serde(default)]
    pub geometry: Geometry,
    /// Mass, cable constant, damping.
    #[serde(default)]
    pub body: Body,
    /// Slider dynamics, eq. (1).
    #[serde(default)]
    pub slider: SliderParams,
    /// Winch dynamics, eq. (2).
    #[serde(default)]
    pub winch: WinchParams,
    /// Noise, Table 1.
    #[serde(default)]
    pub noise: NoiseParams,
}

fn default_ramp() -> f64 {
    0.1
}

impl Default for ModelSection {
    fn default() -> Self {
        Self {
            noise_scale: 1.0,
            failure_ramp_s: default_ramp(),
            geometry: Geometry::default(),
            body: Body::default(),
            slider: SliderParams::default(),
            winch: WinchParams::default(),
            noise: NoiseParams::default(),
        }
    }
}

/// `[metrics]`: how a run is judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSection {
    /// A recovery window ends when the smoothed cross-track error has stayed below this
    /// for 1 s, m.
    pub recovery_threshold_m: f64,
}

impl Default for MetricsSection {
    fn default() -> Self {
        Self { recovery_threshold_m: 0.001 }
    }
}

/// The data channels a recording can hold, by the short name of their service (the MCAP
/// topic without its leading `/`), in the order `[record] channels` defaults to.
pub const RECORD_CHANNELS: [&str; 5] =
    ["plant/measurement", "plant/truth", "estimator/estimate", "controller/command", "controller/plan"];

/// How `run.mcap`'s chunks are compressed (`[record] compression`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordCompression {
    /// zstd, level 1 (the default).
    #[default]
    Zstd,
    /// LZ4.
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// `[record]`: what `run.mcap` holds and how it is written. `timeseries.csv`, `metrics.json`
/// and the report always use every stream; this only chooses what the MCAP file keeps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordSection {
    /// The data channels written to `run.mcap`, from [`RECORD_CHANNELS`] (default all five).
    pub channels: Vec<String>,
    /// Chunk compression.
    pub compression: RecordCompression,
}

impl Default for RecordSection {
    fn default() -> Self {
        Self { channels: RECORD_CHANNELS.iter().map(|c| c.to_string()).collect(), compression: Default::default() }
    }
}

impl RecordSection {
    /// Whether the channel of short name `name` (e.g. `plant/truth`) is recorded.
    pub fn records(&self, name: &str) -> bool {
        self.channels.iter().any(|c| c == name)
    }

    fn validate(&self, errs: &mut Vec<ParamError>) {
        for (i, c) in self.channels.iter().enumerate() {
            if !RECORD_CHANNELS.contains(&c.as_str()) {
                let known = RECORD_CHANNELS.iter().map(|c| format!("\"{c}\"")).collect::<Vec<_>>().join(", ");
                errs.push(ParamError::new(
                    format!("record.channels[{i}]"),
                    format!("\"{c}\""),
                    format!("one of {known}"),
                ));
            } else if self.channels[..i].contains(c) {
                errs.push(ParamError::new(
                    format!("record.channels[{i}]"),
                    format!("\"{c}\""),
                    "a channel not already listed".into(),
                ));
            }
        }
    }
}

/// The stage roles' scheduling policy (`[realtime] scheduler`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SchedulerKind {
    /// `SCHED_OTHER`, the kernel's default time sharing.
    #[default]
    Other,
    /// `SCHED_FIFO` at `[realtime] priority`, when the process is permitted it.
    Fifo,
}

/// `[realtime] affinity`: `"auto"`, `"off"` or a CPU number, as `rcdpr launch --affinity`
/// takes it (the flag, when given, wins).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AffinitySetting {
    /// The stage roles on this CPU.
    Cpu(u64),
    /// `"auto"` or `"off"` (anything else is refused by the validation, with its line).
    Name(String),
}

impl Default for AffinitySetting {
    fn default() -> Self {
        AffinitySetting::Name("auto".into())
    }
}

impl fmt::Display for AffinitySetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AffinitySetting::Cpu(c) => write!(f, "{c}"),
            AffinitySetting::Name(n) => write!(f, "{n}"),
        }
    }
}

/// The highest `busy_wait_us`, µs (and never a whole plant period, see [`RealtimeSection`]).
pub const MAX_BUSY_WAIT_US: u64 = 10_000;

/// `[realtime]`: how the stage roles of a realtime launch (`run.clock = "realtime"`) are
/// scheduled. Every option is off by default; in lockstep only `affinity` acts (the others
/// are checked and ignored: a lockstep run has no deadlines). What each role actually got
/// is in `metrics.json` under `timing.<role>.realtime`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// Sleep until this many µs before each tick's deadline, then spin on
    /// `CLOCK_MONOTONIC` to it (0: sleep only). At most [`MAX_BUSY_WAIT_US`] and less than
    /// one plant period of wall time (`1 / (plant_hz · speed)`).
    pub busy_wait_us: u64,
    /// `"other"` (default) or `"fifo"`: `SCHED_FIFO` at `priority` for each stage role's
    /// loop thread (the recorder and the launcher stay at normal priority).
    pub scheduler: SchedulerKind,
    /// The `SCHED_FIFO` priority of the plant, 1–99; the estimator runs one below it, the
    /// controller two below (at least 1), so a long controller step never delays a 1 kHz tick.
    pub priority: u64,
    /// An option that cannot be had (`SCHED_FIFO` not permitted, memory not lockable) fails
    /// the role instead of a warning and running without it.
    pub require: bool,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` in each stage role.
    pub lock_memory: bool,
    /// CPU placement (`rcdpr launch --affinity`, which overrides it when given).
    pub affinity: AffinitySetting,
}

impl Default for RealtimeSection {
    fn default() -> Self {
        Self {
            busy_wait_us: 0,
            scheduler: SchedulerKind::Other,
            priority: 10,
            require: false,
            lock_memory: false,
            affinity: AffinitySetting::default(),
        }
    }
}

impl RealtimeSection {
    /// Every option at its default (then the section is not written out).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    fn validate(&self, rates: &RatesSection, speed: f64, errs: &mut Vec<ParamError>) {
        let period_us = 1e6 / (rates.plant_hz * speed);
        if self.busy_wait_us > MAX_BUSY_WAIT_US
            || (period_us.is_finite() && period_us > 0.0 && self.busy_wait_us as f64 >= period_us)
        {
            errs.push(ParamError::new(
                "realtime.busy_wait_us".into(),
                self.busy_wait_us,
                format!(
                    "a whole number of µs from 0 to {MAX_BUSY_WAIT_US}, less than one plant period of wall time \
                     (1 / (plant_hz · speed) = {period_us} µs)"
                ),
            ));
        }
        if !(1..=99).contains(&self.priority) {
            errs.push(ParamError::new(
                "realtime.priority".into(),
                self.priority,
                "a SCHED_FIFO priority from 1 to 99".into(),
            ));
        }
        if let AffinitySetting::Name(n) = &self.affinity
            && n != "auto"
            && n != "off"
        {
            errs.push(ParamError::new(
                "realtime.affinity".into(),
                format!("\"{n}\""),
                "\"auto\", \"off\" or a CPU number".into(),
            ));
        }
    }
}

/// `[requirements]` as written: every bound optional, defaults and meaning in
/// [`crate::requirements`] (which judges a run against them).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // each field is the key of the table in the module docs, same name
pub struct RequirementsSection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_delay_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recovery_time_s: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejoin_offset_spacings: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrong_mode_fraction: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_track_rms_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_track_max_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_track_smoothed_max_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_rms_error_mps: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_tension_healthy_n: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation_rms_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path_completed: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ff_only: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ff_only_cross_track_rms_ratio: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ff_only_set: Option<Vec<String>>,
}

impl RequirementsSection {
    /// Nothing written: every bound its default (the resolved scenario leaves the table out).
    pub fn is_unset(&self) -> bool {
        *self == Self::default()
    }

    /// Range checks, keys under `prefix` (`requirements`): every bound a number (not NaN;
    /// `inf` leaves the check out), upper bounds ≥ 0, the ratio > 0, the overrides
    /// `key=value` with a non-empty key.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        let key = |name: &str| format!("{prefix}.{name}");
        for (name, v) in [
            ("detection_delay_s", self.detection_delay_s),
            ("recovery_time_s", self.recovery_time_s),
            ("rejoin_offset_spacings", self.rejoin_offset_spacings),
            ("wrong_mode_fraction", self.wrong_mode_fraction),
            ("cross_track_rms_m", self.cross_track_rms_m),
            ("cross_track_max_m", self.cross_track_max_m),
            ("cross_track_smoothed_max_m", self.cross_track_smoothed_max_m),
            ("speed_rms_error_mps", self.speed_rms_error_mps),
            ("estimation_rms_m", self.estimation_rms_m),
        ] {
            if let Some(v) = v
                && (v.is_nan() || v < 0.0)
            {
                errs.push(ParamError::new(key(name), v, "an upper bound ≥ 0 (inf: not judged)".into()));
            }
        }
        if let Some(v) = self.min_tension_healthy_n
            && v.is_nan()
        {
            errs.push(ParamError::new(key("min_tension_healthy_n"), v, "a lower bound, N (-inf: not judged)".into()));
        }
        if let Some(v) = self.ff_only_cross_track_rms_ratio
            && (v.is_nan() || v <= 0.0)
        {
            errs.push(ParamError::new(key("ff_only_cross_track_rms_ratio"), v, "a ratio > 0 (inf: not judged)".into()));
        }
        for (i, o) in self.ff_only_set.iter().flatten().enumerate() {
            if o.split_once('=').is_none_or(|(k, _)| k.trim().is_empty()) {
                errs.push(ParamError::new(
                    format!("{prefix}.ff_only_set[{i}]"),
                    format!("\"{o}\""),
                    "an override key=value, e.g. \"controller.lqr=false\"".into(),
                ));
            }
        }
    }
}

/// The file as written (after overrides), before cross-checks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// `[run]`.
    pub run: RunSection,
    /// `[rates]`.
    #[serde(default)]
    pub rates: RatesSection,
    /// `[path]`.
    pub path: PathSection,
    /// `[[failure]]`.
    #[serde(default)]
    pub failure: Vec<FailureEntry>,
    /// `[controller]`.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// `[estimator]`.
    #[serde(default)]
    pub estimator: EstimatorConfig,
    /// `[model]`.
    #[serde(default)]
    pub model: ModelSection,
    /// `[metrics]`.
    #[serde(default)]
    pub metrics: MetricsSection,
    /// `[requirements]`: the bounds a run is judged against ([`crate::requirements`]; not
    /// written out when every bound is its default).
    #[serde(default, skip_serializing_if = "RequirementsSection::is_unset")]
    pub requirements: RequirementsSection,
    /// `[[impairment]]`: channel impairments (none by default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub impairment: Vec<ImpairmentEntry>,
    /// `[plant]` (not written out when it is the default, the native plant).
    #[serde(default, skip_serializing_if = "PlantSection::is_native_default")]
    pub plant: PlantSection,
    /// `[record]`.
    #[serde(default)]
    pub record: RecordSection,
    /// `[realtime]` (not written out when every option is off).
    #[serde(default, skip_serializing_if = "RealtimeSection::is_default")]
    pub realtime: RealtimeSection,
}

/// A validated scenario: everything a run needs, every value in range.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name (the file stem).
    pub name: String,
    /// The resolved file, with defaults filled in.
    pub file: ScenarioFile,
    /// Failures in onset order, cables parsed.
    pub failures: Vec<CableFailure>,
}

impl Scenario {
    /// The shared robot model.
    pub fn robot(&self) -> Robot {
        Robot { geometry: self.file.model.geometry.clone(), body: self.file.model.body.clone() }
    }
    /// The plant parameters.
    pub fn plant_params(&self) -> PlantParams {
        let m = &self.file.model;
        PlantParams {
            slider: m.slider.clone(),
            winch: m.winch.clone(),
            noise: m.noise.clone(),
            noise_scale: m.noise_scale,
            failures: self.failures.clone(),
        }
    }
    /// The true working mode at time `t` (the failures with onset ≤ t).
    pub fn true_mode(&self, t: f64) -> Mode {
        let failed = self.failures.iter().filter(|f| f.at_s <= t).fold(CableSet::EMPTY, |s, f| s.with(f.cable));
        Mode::from_failed(failed).unwrap_or(Mode::ALL[0])
    }
    /// What the run-time core needs of it: the typed run configuration.
    pub fn run_config(&self) -> RunConfig {
        let f = &self.file;
        let r = &f.rates;
        RunConfig {
            name: self.name.clone(),
            rates: Rates { plant_hz: r.plant_hz, estimator_hz: r.estimator_hz, lqr_hz: r.lqr_hz, ff_hz: r.ff_hz },
            duration_s: f.run.duration_s,
            seed: f.run.seed,
            clock: f.run.clock,
            robot: self.robot(),
            plant: self.plant_params(),
            plant_model: f.plant.clone(),
            path: PathConfig {
                points: f.path.points.clone(),
                spacing_m: f.path.spacing_m,
                speed_mps: f.path.speed_mps,
            },
            estimator: f.estimator.clone(),
            controller: f.controller.clone(),
            impairments: f.impairment.clone(),
        }
    }
    /// The resolved configuration as TOML (defaults filled in).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.file).unwrap_or_else(|e| format!("# cannot print the configuration: {e}\n"))
    }
}

/// Why a scenario was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A `--set` override is malformed.
    #[error("bad override `{0}`: expected key=value with a dotted key, e.g. run.seed=3 or failure[1].at_s=55")]
    Override(String),
    /// A `--set` override indexes a `[[table]]` entry the scenario does not have.
    #[error("bad override `{key}`: the scenario has {len} [[{table}]] entries (indices from 0)")]
    OverrideIndex {
        /// The override as given.
        key: String,
        /// The array of tables.
        table: String,
        /// How many entries it has.
        len: usize,
    },
    /// TOML syntax, an unknown key or a wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// Values out of range or inconsistent.
    #[error("{path}: invalid scenario:\n{}", .errors.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n"))]
    Invalid {
        /// The file.
        path: String,
        /// Each problem, with its line.
        errors: Vec<LocatedError>,
    },
}

/// A [`ParamError`] with the line of the key in the file, where it is written there.
#[derive(Debug, Clone, PartialEq)]
pub struct LocatedError {
    /// The error.
    pub error: ParamError,
    /// 1-based line of the key, if the key appears in the file.
    pub line: Option<usize>,
    /// The key is not written in the file: the value checked is its default. False when
    /// the line could not be looked up (text `toml` reads but `toml_edit` cannot, e.g. an
    /// integer beyond `i64`).
    pub default: bool,
}

impl fmt::Display for LocatedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "line {l}: {}", self.error),
            None if self.default => write!(f, "{} (default value)", self.error),
            None => write!(f, "{}", self.error),
        }
    }
}

/// The longest run, s (about 11.6 days of sim time): sim time is counted in ns in a `u64`,
/// and a realtime run at the slowest speed must still end within that count.
pub const MAX_DURATION_S: f64 = 1e6;

/// The accepted real-time factors `run.speed` (`--speed`): from a thousandth to a thousand
/// times real time.
pub const SPEED_RANGE: (f64, f64) = (1e-3, 1e3);

/// The most plant ticks in one period of a stage (and LQR periods in a feedforward period).
pub const MAX_TICKS_PER_PERIOD: f64 = 1e9;

/// The finest waypoint spacing `path.spacing_m`, m: 0.1 mm, the joint noise σ (Table 1).
/// Finer spacings only multiply the waypoints (a spacing near 0 would never finish).
pub const MIN_SPACING_M: f64 = 1e-4;

/// Load, override and validate a scenario file.
pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ScenarioError::Io { path: path.display().to_string(), source })?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "scenario".into());
    let base = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    parse_in(&text, &path.display().to_string(), &name, overrides, base)
}

/// Parse, override and validate scenario text; `origin` names it in messages. Relative
/// paths in it (`plant.fmu`) are taken relative to the current directory.
pub fn parse(text: &str, origin: &str, name: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    parse_in(text, origin, name, overrides, Path::new("."))
}

/// [`parse`] with relative paths taken relative to `base` (the scenario file's directory).
fn parse_in(
    text: &str,
    origin: &str,
    name: &str,
    overrides: &[String],
    base: &Path,
) -> Result<Scenario, ScenarioError> {
    let text = apply_overrides(text, origin, overrides)?;
    // The line and column are those of the file with the overrides written into it (in
    // place, so the other lines keep their numbers): say which overrides those are, since
    // the text shown may be one the user typed on the command line, not in the file.
    let file: ScenarioFile = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
        path: match overrides {
            [] => origin.to_string(),
            o => format!("{origin} with --set {}", o.join(" --set ")),
        },
        message: e.to_string(),
    })?;
    let mut file = file;
    if let Some(fmu) = &mut file.plant.fmu {
        let p = Path::new(fmu.as_str());
        if p.is_relative() && !fmu.is_empty() {
            let joined = base.join(p);
            *fmu = std::path::absolute(&joined).unwrap_or(joined).display().to_string();
        }
    }
    let (failures, errors) = validate(&file);
    if !errors.is_empty() {
        let doc = toml_edit::Document::parse(text.as_str()).ok();
        let errors = errors
            .into_iter()
            .map(|error| {
                let line = doc.as_ref().and_then(|d| line_of(d, &text, &error.key));
                LocatedError { line, default: line.is_none() && doc.is_some(), error }
            })
            .collect();
        return Err(ScenarioError::Invalid { path: origin.to_string(), errors });
    }
    Ok(Scenario { name: name.to_string(), file, failures })
}

fn apply_overrides(text: &str, origin: &str, overrides: &[String]) -> Result<String, ScenarioError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| ScenarioError::Parse { path: origin.into(), message: e.to_string() })?;
    for o in overrides {
        let (key, value) = o.split_once('=').ok_or_else(|| ScenarioError::Override(o.clone()))?;
        let parts: Vec<&str> = key.trim().split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(ScenarioError::Override(o.clone()));
        }
        let value: toml_edit::Value = value
            .trim()
            .parse()
            .or_else(|_| {
                // A bare word is a string: `run.clock=realtime`.
                format!("\"{}\"", value.trim()).parse()
            })
            .map_err(|_| ScenarioError::Override(o.clone()))?;
        let mut table = doc.as_table_mut();
        for p in &parts[..parts.len() - 1] {
            // `failure[1]`: the second `[[failure]]` table (0-based, as the error messages
            // count), which must exist.
            if let Some((name, index)) = p.strip_suffix(']').and_then(|p| p.split_once('[')) {
                let index: usize = index.parse().map_err(|_| ScenarioError::Override(o.clone()))?;
                let n = table.get(name).and_then(|i| i.as_array_of_tables()).map_or(0, |a| a.len());
                table = table
                    .get_mut(name)
                    .and_then(|i| i.as_array_of_tables_mut())
                    .and_then(|a| a.get_mut(index))
                    .ok_or_else(|| ScenarioError::OverrideIndex { key: o.clone(), table: name.into(), len: n })?;
                continue;
            }
            let entry = table.entry(p).or_insert(toml_edit::Item::Table(toml_edit::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| ScenarioError::Override(o.clone()))?;
        }
        table.insert(parts[parts.len() - 1], toml_edit::Item::Value(value));
    }
    Ok(doc.to_string())
}

/// `[plant]`: what can be checked without opening the FMU (its variables are checked when
/// the plant is built: `rcdpr validate` and the launcher do that before a run starts).
fn validate_plant(p: &PlantSection, errs: &mut Vec<ParamError>) {
    match (p.kind, &p.fmu) {
        (PlantKind::Fmu, None) => errs.push(ParamError::new(
            "plant.fmu".into(),
            "missing",
            "the path of the .fmu file (plant.kind = \"fmu\")".into(),
        )),
        (PlantKind::Fmu, Some(f)) => {
            if !Path::new(f).is_file() {
                errs.push(ParamError::new(
                    "plant.fmu".into(),
                    format!("\"{f}\""),
                    "an existing .fmu file (a relative path is taken from the scenario file's directory)".into(),
                ));
            }
        }
        (PlantKind::Native, _) => {
            let native = PlantSection { kind: PlantKind::Native, ..PlantSection::default() };
            if *p != native {
                errs.push(ParamError::new(
                    "plant.kind".into(),
                    "\"native\"",
                    "\"fmu\" when plant.fmu, plant.parameters, plant.noise, [plant.start] or [plant.map] are given"
                        .into(),
                ));
            }
        }
    }
    for (name, v) in &p.start {
        if let StartValue::Real(x) = v
            && !x.is_finite()
        {
            errs.push(ParamError::new(format!("plant.start.{name}"), x, "a finite number".into()));
        }
    }
    for (key, len, names) in p.map.entries() {
        let Some(names) = names else { continue };
        if names.len() != len || names.iter().any(|n| n.is_empty()) {
            errs.push(ParamError::new(
                format!("plant.map.{key}"),
                format!("{names:?}"),
                format!("{len} non-empty FMU variable names"),
            ));
        }
    }
}

/// `[[impairment]]`: known channels, each at most once, values in range.
fn validate_impairments(imps: &[ImpairmentEntry], errs: &mut Vec<ParamError>) {
    let mut seen: Vec<&str> = Vec::new();
    for (i, m) in imps.iter().enumerate() {
        let key = |k: &str| format!("impairment[{i}].{k}");
        if !["measurement", "estimate", "command"].contains(&m.channel.as_str()) {
            errs.push(ParamError::new(
                key("channel"),
                format!("\"{}\"", m.channel),
                "one of \"measurement\", \"estimate\", \"command\"".into(),
            ));
        } else if seen.contains(&m.channel.as_str()) {
            errs.push(ParamError::new(
                key("channel"),
                format!("\"{}\"", m.channel),
                "a channel not impaired by an earlier entry (one entry per channel)".into(),
            ));
        }
        seen.push(&m.channel);
        for (k, v) in [("delay_ms", m.delay_ms), ("jitter_ms", m.jitter_ms)] {
            if !(v.is_finite() && (0.0..=MAX_IMPAIRMENT_MS).contains(&v)) {
                errs.push(ParamError::new(key(k), v, format!("a number of ms from 0 to {MAX_IMPAIRMENT_MS}")));
            }
        }
        if !(m.drop_prob.is_finite() && (0.0..1.0).contains(&m.drop_prob)) {
            errs.push(ParamError::new(key("drop_prob"), m.drop_prob, "a probability 0 ≤ p < 1".into()));
        }
        if m.every == 0 || m.every > 1_000_000 {
            errs.push(ParamError::new(key("every"), m.every, "a whole number from 1 to 1000000".into()));
        }
    }
}

/// Cross-section checks plus every crate's own range checks.
fn validate(file: &ScenarioFile) -> (Vec<CableFailure>, Vec<ParamError>) {
    let mut errs = Vec::new();
    let run = &file.run;
    let r = &file.rates;
    if !(run.duration_s.is_finite() && run.duration_s > 0.0 && run.duration_s <= MAX_DURATION_S) {
        errs.push(ParamError::new(
            "run.duration_s".into(),
            run.duration_s,
            format!("a finite number > 0 and at most {MAX_DURATION_S:e} s"),
        ));
    } else if r.plant_hz.is_finite() && r.plant_hz > 0.0 && run.duration_s * r.plant_hz < 1.0 - 1e-9 {
        errs.push(ParamError::new(
            "run.duration_s".into(),
            run.duration_s,
            format!("at least one plant period, 1 / plant_hz = {} s", 1.0 / r.plant_hz),
        ));
    }
    if i64::try_from(run.seed).is_err() {
        // TOML integers are i64: a larger seed would not print into the resolved scenario
        // every launched role reads.
        errs.push(ParamError::new("run.seed".into(), run.seed, format!("an integer from 0 to {}", i64::MAX)));
    }
    if !(run.speed.is_finite() && (SPEED_RANGE.0..=SPEED_RANGE.1).contains(&run.speed)) {
        errs.push(ParamError::new(
            "run.speed".into(),
            run.speed,
            format!("a real-time factor from {} to {}", SPEED_RANGE.0, SPEED_RANGE.1),
        ));
    }

    ParamError::positive(&mut errs, "rates", "plant_hz", r.plant_hz);
    let period_ns = 1e9 / r.plant_hz;
    if r.plant_hz.is_finite() && r.plant_hz > 0.0 && ((period_ns - period_ns.round()).abs() > 1e-6 || period_ns < 1.0) {
        errs.push(ParamError::new(
            "rates.plant_hz".into(),
            r.plant_hz,
            "a rate whose period is a whole number of nanoseconds, at most 1e9 Hz (sim time is counted in ns)".into(),
        ));
    }
    // Each stage runs every whole number of ticks of the stage it is paced by (the feedforward
    // by the LQR, §5.4), and no more than MAX_TICKS_PER_PERIOD of them: past that the ratio
    // is no longer an exact integer in f64 and the schedule's tick counts overflow.
    for (name, hz, of_name, of_hz) in [
        ("estimator_hz", r.estimator_hz, "plant_hz", r.plant_hz),
        ("lqr_hz", r.lqr_hz, "plant_hz", r.plant_hz),
        ("ff_hz", r.ff_hz, "lqr_hz", r.lqr_hz),
    ] {
        if !(hz.is_finite() && hz > 0.0) {
            errs.push(ParamError::new(format!("rates.{name}"), hz, "a rate > 0 Hz".into()));
        } else if of_hz.is_finite() && of_hz > 0.0 {
            let ratio = of_hz / hz;
            if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-9 || ratio > MAX_TICKS_PER_PERIOD {
                errs.push(ParamError::new(
                    format!("rates.{name}"),
                    hz,
                    format!(
                        "a rate that divides {of_name} = {of_hz} (an integer number of its periods, at most \
                         {MAX_TICKS_PER_PERIOD:e})"
                    ),
                ));
            }
        }
    }

    let m = &file.model;
    ParamError::non_negative(&mut errs, "model", "noise_scale", m.noise_scale);
    ParamError::non_negative(&mut errs, "model", "failure_ramp_s", m.failure_ramp_s);
    m.geometry.validate("model.geometry", &mut errs);
    m.body.validate("model.body", &mut errs);
    m.slider.validate("model.slider", &mut errs);
    m.winch.validate("model.winch", &mut errs);
    m.noise.validate("model.noise", &mut errs);
    file.controller.validate("controller", &mut errs);
    // The commanded sliders stay in [margin, l_b − margin]: an empty interval leaves no
    // command to clamp to (and `f64::clamp` panics on it).
    let margin = file.controller.limits.slider_margin_m;
    if margin.is_finite() && m.geometry.rail_span_m.is_finite() && 2.0 * margin >= m.geometry.rail_span_m {
        errs.push(ParamError::new(
            "controller.limits.slider_margin_m".into(),
            margin,
            format!("less than half the rail span, model.geometry.rail_span_m / 2 = {}", m.geometry.rail_span_m / 2.0),
        ));
    }
    file.estimator.validate("estimator", &mut errs);
    ParamError::positive(&mut errs, "metrics", "recovery_threshold_m", file.metrics.recovery_threshold_m);
    file.record.validate(&mut errs);
    file.realtime.validate(&file.rates, run.speed, &mut errs);

    let p = &file.path;
    if !(p.spacing_m.is_finite() && p.spacing_m >= MIN_SPACING_M) {
        errs.push(ParamError::new(
            "path.spacing_m".into(),
            p.spacing_m,
            format!("a finite number ≥ {MIN_SPACING_M} m (the path holds one waypoint per spacing)"),
        ));
    }
    ParamError::positive(&mut errs, "path", "speed_mps", p.speed_mps);
    if p.points.len() < 2 {
        errs.push(ParamError::new("path.points".into(), p.points.len(), "at least 2 points".into()));
    }
    let side = m.geometry.frame_side_m;
    let margin = 0.5 * m.geometry.ee_width_m.hypot(m.geometry.ee_height_m);
    let mut length = 0.0;
    for (i, q) in p.points.iter().enumerate() {
        let inside = q.iter().all(|c| c.is_finite() && *c >= margin && *c <= side - margin);
        if !inside {
            errs.push(ParamError::new(
                format!("path.points[{i}]"),
                format!("[{}, {}]", q[0], q[1]),
                format!("a point inside the frame, {margin:.3} m clear of its sides (0..{side} m)"),
            ));
        }
        if i > 0 {
            let d = (q[0] - p.points[i - 1][0]).hypot(q[1] - p.points[i - 1][1]);
            if d == 0.0 {
                errs.push(ParamError::new(
                    format!("path.points[{i}]"),
                    "a repeated point",
                    "distinct consecutive points".into(),
                ));
            }
            length += d;
        }
    }
    if p.spacing_m > 0.0 && length > 0.0 && p.spacing_m > length {
        errs.push(ParamError::new(
            "path.spacing_m".into(),
            p.spacing_m,
            format!("at most the path length {length:.4} m"),
        ));
    }

    validate_plant(&file.plant, &mut errs);
    file.requirements.validate("requirements", &mut errs);
    validate_impairments(&file.impairment, &mut errs);

    let mut failures = Vec::new();
    let mut failed = CableSet::EMPTY;
    for (i, f) in file.failure.iter().enumerate() {
        let cable = Cable::parse(&f.cable);
        if cable.is_none() {
            errs.push(ParamError::new(
                format!("failure[{i}].cable"),
                format!("\"{}\"", f.cable),
                "one of \"A\", \"B\", \"C\", \"D\"".into(),
            ));
        }
        if !(f.at_s.is_finite() && f.at_s > 0.0 && f.at_s < run.duration_s) {
            errs.push(ParamError::new(
                format!("failure[{i}].at_s"),
                f.at_s,
                format!("a time inside the run, 0 < at_s < run.duration_s = {}", run.duration_s),
            ));
        }
        let ramp = f.ramp_s.unwrap_or(m.failure_ramp_s);
        if !(ramp.is_finite() && ramp >= 0.0) {
            errs.push(ParamError::new(format!("failure[{i}].ramp_s"), ramp, "a finite number ≥ 0".into()));
        }
        let Some(cable) = cable else { continue };
        if failed.contains(cable) {
            errs.push(ParamError::new(
                format!("failure[{i}].cable"),
                format!("\"{}\"", f.cable),
                "a cable that has not failed already (each cable fails at most once)".into(),
            ));
        }
        failed = failed.with(cable);
        failures.push(CableFailure { cable, at_s: f.at_s, ramp_s: ramp });
    }
    if Mode::from_failed(failed).is_none() {
        errs.push(ParamError::new(
            "failure".into(),
            failed.iter().map(|c| c.letter().to_string()).collect::<Vec<_>>().join("+"),
            "failures that leave a working mode (none, one cable, A+C or B+D; MODEL.md)".into(),
        ));
    }
    failures.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    (failures, errs)
}

/// A place in the parsed document while following a key path.
#[derive(Clone, Copy)]
enum Node<'a> {
    Table(&'a toml_edit::Table),
    Item(&'a toml_edit::Item),
    Value(&'a toml_edit::Value),
}

impl<'a> Node<'a> {
    fn span(self) -> Option<std::ops::Range<usize>> {
        match self {
            Node::Table(t) => t.span(),
            Node::Item(i) => i.span(),
            Node::Value(v) => v.span(),
        }
    }
    fn child(self, name: &str) -> Option<Node<'a>> {
        match self {
            Node::Table(t) => t.get(name).map(Node::Item),
            Node::Item(toml_edit::Item::Table(t)) => t.get(name).map(Node::Item),
            Node::Item(toml_edit::Item::Value(v)) | Node::Value(v) => v.as_inline_table()?.get(name).map(Node::Value),
            Node::Item(_) => None,
        }
    }
    fn index(self, ix: usize) -> Option<Node<'a>> {
        match self {
            Node::Item(toml_edit::Item::ArrayOfTables(a)) => a.get(ix).map(Node::Table),
            Node::Item(toml_edit::Item::Value(v)) | Node::Value(v) => v.as_array()?.get(ix).map(Node::Value),
            _ => None,
        }
    }
}

/// The 1-based line of a dotted key path (`a.b[2].c`) in the parsed document: the deepest
/// part of the path that is written in the file.
fn line_of(doc: &toml_edit::Document<&str>, text: &str, key: &str) -> Option<usize> {
    let mut node = Node::Table(doc.as_table());
    let mut best = None;
    for part in key.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((nm, rest)) => (nm, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let Some(next) = node.child(name) else { break };
        node = next;
        best = node.span().or(best);
        if let Some(ix) = index {
            let Some(next) = node.index(ix) else { break };
            node = next;
            best = node.span().or(best);
        }
    }
    best.map(|s| line_at(text, s))
}

fn line_at(text: &str, span: std::ops::Range<usize>) -> usize {
    text[..span.start.min(text.len())].bytes().filter(|b| *b == b'\n').count() + 1
}
