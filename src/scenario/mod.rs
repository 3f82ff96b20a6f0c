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

//!
//! The module's parts: [`schema`] (the file's sections, as serde reads them), `overrides`
//! (`--set` written into the document), `validate` (ranges and cross-checks), `locate` (a
//! key path's line in the text).

mod locate;
mod overrides;
pub mod schema;
mod validate;

use std::fmt;
use std::path::Path;

use rcdpr_plant::{CableFailure, CableSet, Mode, ParamError, PlantParams, Robot};

// The sections whose types the run-time core owns (its configuration is their schema).
pub use rcdpr_core::config::{
    ClockKind, FmuMap, FmuNoise, FmuParameters, ImpairmentEntry, JitterKind, MAX_IMPAIRMENT_MS, PlantKind,
    PlantSection, StartValue,
};
use rcdpr_core::config::{PathConfig, RunConfig};
use rcdpr_core::schedule::Rates;
use rcdpr_core::trigger::PathFailure;
pub use schema::*;
pub use validate::{MAX_DURATION_S, MAX_TICKS_PER_PERIOD, MIN_SPACING_M, SPEED_RANGE};

use self::locate::line_of;
use self::overrides::apply_overrides;
use self::validate::validate;

/// A validated scenario: everything a run needs, every value in range.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name (the file stem).
    pub name: String,
    /// The resolved file, with defaults filled in.
    pub file: ScenarioFile,
    /// The failures placed in time (`at_s`), in onset order, cables parsed.
    pub failures: Vec<CableFailure>,
    /// The failures placed by path position (`at_path_m`), in position order: each happens
    /// at the first plant tick the true end-effector's progress along the path reaches it.
    pub path_failures: Vec<PathFailure>,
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
    /// The true working mode at time `t` (the failures placed in time with onset ≤ t; one
    /// placed by path position happens when the run reaches it).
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
            path_failures: self.path_failures.clone(),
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
    Ok(Scenario { name: name.to_string(), file, failures: failures.timed, path_failures: failures.placed })
}
