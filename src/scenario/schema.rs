//! The scenario file's sections as serde reads them (`deny_unknown_fields`: an unknown
//! key is refused with its line), with their defaults. A section whose type another crate
//! owns (`[controller]`, `[estimator]`, `[model]`'s parts, `[plant]`, `[[impairment]]`) is
//! that crate's configuration. Each section that checks its own values has a `validate`;
//! the cross-section checks are the scenario's `validate` module's.

use std::fmt;

use rcdpr_controller::ControllerConfig;
use rcdpr_estimator::EstimatorConfig;
use rcdpr_plant::{Body, Geometry, NoiseParams, ParamError, SliderParams, WinchParams};
use serde::{Deserialize, Serialize};

use super::{ClockKind, ImpairmentEntry, PlantSection};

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
    /// Onset, s. Exactly one of `at_s` and `at_path_m` places the failure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_s: Option<f64>,
    /// Where it fails: the first plant tick at which the true end-effector's progress
    /// along the path (the metrics' `path_s`, the arc length of the nearest path point)
    /// reaches this, m (`rcdpr_core::trigger`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_path_m: Option<f64>,
    /// Stiffness ramp, s (default `[model] failure_ramp_s`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ramp_s: Option<f64>,
}

/// `[model]`: the robot and plant parameters (docs/MODEL.md, Table 1).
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

    pub(super) fn validate(&self, errs: &mut Vec<ParamError>) {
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

/// `[live]`: what `rcdpr launch --live` serves to Foxglove (`src/live.rs`). Independent of
/// `[record]`: the live view keeps every fifth or tenth sample of the fast channels, the
/// recording keeps what `[record] channels` lists.
#[derive(Clone, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveSection {
    /// `host:port` of the WebSocket server (port 0: any free port, printed); the launch
    /// serves live when this or `--live` is given (the flag wins).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub address: Option<String>,
    /// Every how many samples of a channel one is served, by the channel's short name from
    /// [`RECORD_CHANNELS`] (`every = { "plant/truth" = 10 }`). A channel not listed: the
    /// 1 kHz streams at 100 Hz (every `plant_hz / 100`-th sample), commands and plans all.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub every: std::collections::BTreeMap<String, u64>,
}

impl LiveSection {
    /// Nothing set (then the section is not written out).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Every how many samples of channel `name` (a short name of [`RECORD_CHANNELS`]) are
    /// served, at plant rate `plant_hz`.
    pub fn every_of(&self, name: &str, plant_hz: f64) -> u64 {
        match self.every.get(name) {
            Some(&n) => n,
            None if name.starts_with("controller/") => 1,
            None => ((plant_hz / 100.0).round() as u64).max(1),
        }
    }

    pub(super) fn validate(&self, errs: &mut Vec<ParamError>) {
        if let Some(a) = &self.address
            && let Err(why) = check_address(a)
        {
            errs.push(ParamError::new("live.address".into(), format!("\"{a}\""), why));
        }
        for (name, &n) in &self.every {
            let key = format!("live.every.\"{name}\"");
            if !RECORD_CHANNELS.contains(&name.as_str()) {
                let known = RECORD_CHANNELS.iter().map(|c| format!("\"{c}\"")).collect::<Vec<_>>().join(", ");
                errs.push(ParamError::new(key, format!("\"{name}\""), format!("a channel, one of {known}")));
            } else if n == 0 {
                errs.push(ParamError::new(key, n, "a whole number ≥ 1 (1: every sample)".into()));
            }
        }
    }
}

/// Whether `a` is a `host:port` the live server can bind (`127.0.0.1:8765`, `[::1]:0`,
/// `localhost:8765`); why not, as the expected value of an error. Checked without
/// resolving the host (the launch binds it before the run starts and names it if it
/// cannot).
pub fn check_address(a: &str) -> Result<(), String> {
    let expected = "host:port, e.g. \"127.0.0.1:8765\" (port 0: any free port)".to_string();
    match a.rsplit_once(':') {
        Some((host, port)) if !host.is_empty() && port.parse::<u16>().is_ok() => Ok(()),
        _ => Err(expected),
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

    pub(super) fn validate(&self, rates: &RatesSection, speed: f64, errs: &mut Vec<ParamError>) {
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pass_rate: Option<f64>,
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
        if let Some(v) = self.pass_rate
            && !(v > 0.0 && v <= 1.0)
        {
            errs.push(ParamError::new(key("pass_rate"), v, "a rate in (0, 1]".into()));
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
    /// `[live]` (not written out when nothing is set).
    #[serde(default, skip_serializing_if = "LiveSection::is_default")]
    pub live: LiveSection,
}
