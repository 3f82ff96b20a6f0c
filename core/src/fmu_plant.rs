//! The plant as an FMU: [`FmuPlant`], a [`PlantModel`] over an FMI 2.0 / 3.0
//! Co-Simulation FMU hosted by `rcdpr-fmi-host` in this process (`[plant] kind = "fmu"`).
//! The plant stage stays the same: each tick is "write the held command (and the cable
//! health) as inputs, `doStep` over one plant period, read the outputs".
//!
//! What the run configuration decides (`[plant]`, [`crate::config::PlantSection`]):
//! - **parameters**: with `parameters = "scenario"` the FMU is configured as the scenario's
//!   plant through the parameter names of rcdpr's own plant FMU (`rcdpr-fmu`): geometry,
//!   body, actuators, noise, `seed`, `dt`, the initial state, and the failure schedule as
//!   `failure_at_*` / `failure_ramp` (so our exported FMU is the native plant, bit for bit);
//!   otherwise only `[plant.start]`, and the failure schedule reaches the FMU through its
//!   cable-health inputs: each step holds health `h_i(t + dt/2)` of the scenario's ramp (1 →
//!   0 over `ramp_s`), the value at the step's midpoint. A failure placed by path position
//!   (`at_path_m`, [`crate::trigger`]) is known only when it happens, so it always goes
//!   through the health inputs, with parameters `"scenario"` too (then our FMU is the
//!   native plant to within that midpoint hold over the ramp, not bit for bit);
//! - **noise**: the FMU's measured outputs (`meas_*`), or the host's noise on the FMU's true
//!   outputs — the scenario's measurement noise (`[model.noise]` × `noise_scale`), drawn from
//!   a ChaCha8 stream seeded by `run.seed` in the native plant's order (pose x, y, φ, then
//!   the joints);
//! - **map**: FMU variable names of the plant's signals (defaults: rcdpr's FMU).
//!
//! What the FMU does not provide is not invented: its `Truth` fields are NaN (the recorder
//! and the metrics report them as absent, with the reason). The measured joints of an FMU
//! without joint outputs are the commanded joints the host holds (the command the FMU
//! realises; with host noise, plus the joint noise).

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rcdpr_fmi_host::{Fmu, Instance, InstanceOptions, Outputs, StartValue, VariableMap, VariableNames};
use rcdpr_plant::{CableFailure, PlantState};
use rcdpr_wire::{Header, Measurement, Truth};

use super::stage::{Initial, NativePlant, PlantModel};
use crate::config::{FmuMap, FmuNoise, FmuParameters, PlantKind, RunConfig};
use crate::error::RuntimeError;

/// What building and stepping an FMU plant returns.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// An FMU as the plant (see the module docs).
pub struct FmuPlant {
    // Field order is drop order: the instance (terminate, free) before the FMU it came from.
    inst: Instance,
    map: VariableMap,
    fmu: Fmu,
    /// `Some`: the host draws the measurement noise.
    noise: Option<HostNoise>,
    /// `Some`: the failure schedule drives the FMU's health inputs.
    failures: Option<Vec<CableFailure>>,
    /// The health written for the step just taken (for `Truth` when the FMU has no health
    /// outputs).
    health: [f64; 4],
    /// The commanded joints held over the last step.
    q: [f64; 8],
}

/// What was resolved when the plant was built: `rcdpr validate` prints it, the plant role
/// logs it.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuSummary {
    /// The `.fmu`.
    pub path: PathBuf,
    /// Its model name.
    pub model: String,
    /// `"2.0"` / `"3.0"`.
    pub fmi_version: String,
    /// Parameters from the scenario (true) or `[plant.start]` only.
    pub scenario_parameters: bool,
    /// The host draws the noise.
    pub host_noise: bool,
    /// The failure schedule drives health inputs.
    pub health_inputs: bool,
    /// Output groups the FMU has (besides the pose).
    pub outputs: Vec<&'static str>,
    /// Truth fields it lacks (NaN on the wire).
    pub absent: Vec<&'static str>,
}

impl FmuSummary {
    /// As JSON.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "fmu": self.path.display().to_string(),
            "model": self.model,
            "fmi_version": self.fmi_version,
            "parameters": if self.scenario_parameters { "scenario" } else { "none" },
            "noise": if self.host_noise { "host" } else { "fmu" },
            "failures": if self.health_inputs { "health inputs" } else { "parameters" },
            "outputs": self.outputs,
            "absent_from_truth": self.absent,
        })
    }
}

/// The host's measurement noise.
struct HostNoise {
    rng: ChaCha8Rng,
    pose_sigma: [f64; 3],
    joint_sigma: f64,
}

impl HostNoise {
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }
}

/// The FMU variable names of our own plant FMU (`rcdpr-fmu`), read from its variable table
/// (one table: the names cannot drift from the FMU's): per cable `_A`..`_D`, per pose
/// coordinate `_x`/`_y`/`_phi`. The defaults of `[plant.map]`.
pub fn rcdpr_names() -> VariableNames {
    use rcdpr_fmu::variables::{G, variables};
    fn group<const N: usize>(g: G) -> [String; N] {
        let names: Vec<String> = variables().iter().filter(|v| v.group == g).map(|v| v.name.clone()).collect();
        let n = names.len();
        names.try_into().unwrap_or_else(|_| panic!("rcdpr-fmu's variable group {g:?} has {n} variables, not {N}"))
    }
    let joints = |ls: G, lc: G| -> [String; 8] {
        let (s, c): ([String; 4], [String; 4]) = (group(ls), group(lc));
        std::array::from_fn(|i| if i < 4 { s[i].clone() } else { c[i - 4].clone() })
    };
    VariableNames {
        q: joints(G::CmdLs, G::CmdLc),
        health: group(G::HealthIn),
        pose: group(G::Pose),
        velocity: group(G::Vel),
        joints: joints(G::Ls, G::Lc),
        slider_vel: group(G::SliderVel),
        tension: group(G::Tension),
        stiffness: group(G::Stiffness),
        health_out: group(G::Health),
        meas_pose: group(G::MeasPose),
        meas_joints: joints(G::MeasLs, G::MeasLc),
    }
}

/// The FMU variable names the scenario's `[plant.map]` gives, over our FMU's
/// ([`rcdpr_names`]).
pub fn variable_names(map: &FmuMap) -> VariableNames {
    fn set<const N: usize>(slot: &mut [String; N], names: &Option<Vec<String>>) {
        if let Some(n) = names
            && let Ok(a) = <[String; N]>::try_from(n.clone())
        {
            *slot = a;
        }
    }
    let mut v = rcdpr_names();
    set(&mut v.q, &map.q);
    set(&mut v.health, &map.health);
    set(&mut v.pose, &map.pose);
    set(&mut v.velocity, &map.velocity);
    set(&mut v.joints, &map.joints);
    set(&mut v.slider_vel, &map.slider_vel);
    set(&mut v.tension, &map.tension);
    set(&mut v.stiffness, &map.stiffness);
    set(&mut v.health_out, &map.health_out);
    set(&mut v.meas_pose, &map.meas_pose);
    set(&mut v.meas_joints, &map.meas_joints);
    v
}

/// The start values that make an FMU with rcdpr's plant parameters the scenario's plant:
/// every parameter of `rcdpr-fmu`'s table, computed by that crate's own `configure` (the
/// one table, so the names and values cannot drift from the FMU's).
fn scenario_parameters(run: &RunConfig, init: &Initial) -> Result<Vec<(String, StartValue)>> {
    use rcdpr_fmu::variables::{Causality, Type, variables};
    let mut cfg = rcdpr_fmu::Instance::new();
    cfg.configure(
        &run.robot,
        &run.plant,
        &PlantState::at_rest(init.pose, init.joints),
        run.seed,
        1.0 / run.rates.plant_hz,
    )
    .map_err(|e| RuntimeError::config(format!("the scenario cannot be expressed in the FMU's parameters: {e}")))?;
    let mut out = Vec::new();
    for v in variables().iter().filter(|v| v.causality == Causality::Parameter) {
        let value = match v.ty {
            Type::Float64 => StartValue::Real(cfg.get_f64(v.vr).map_err(|e| RuntimeError::config(e.to_string()))?),
            Type::Seed => StartValue::UInt64(cfg.get_seed(v.vr).map_err(|e| RuntimeError::config(e.to_string()))?),
        };
        out.push((v.name.clone(), value));
    }
    Ok(out)
}

/// Whether `fmu` has every parameter of rcdpr's plant FMU (so `parameters = "auto"` means
/// `"scenario"`).
fn has_rcdpr_parameters(fmu: &Fmu) -> bool {
    use rcdpr_fmu::variables::{Causality, variables};
    variables()
        .iter()
        .filter(|v| v.causality == Causality::Parameter)
        .all(|v| fmu.description().variable(&v.name).is_some())
}

impl FmuPlant {
    /// Loads the scenario's FMU (unpacked in a temporary directory inside `unpack_in`, or
    /// the system's; removed when the plant is dropped), resolves the variable map,
    /// instantiates, sets the start values, writes the initial joints, initialises.
    pub fn new(run: &RunConfig, init: &Initial, unpack_in: Option<&Path>) -> Result<(FmuPlant, FmuSummary)> {
        let p = &run.plant_model;
        if p.kind != PlantKind::Fmu {
            return Err(RuntimeError::config("plant.kind is not \"fmu\""));
        }
        let path = PathBuf::from(p.fmu.as_deref().ok_or_else(|| RuntimeError::config("plant.fmu is not set"))?);
        let fmu = match unpack_in {
            Some(dir) => Fmu::load_in(&path, dir),
            None => Fmu::load(&path),
        }
        .map_err(|e| RuntimeError::config_of(format!("plant FMU {}", path.display()), e))?;
        let what = || format!("plant FMU {} ({})", fmu.name(), path.display());
        let map =
            VariableMap::resolve(&fmu, &variable_names(&p.map)).map_err(|e| RuntimeError::config_of(what(), e))?;

        let scenario_params = match p.parameters {
            FmuParameters::Scenario => true,
            FmuParameters::None => false,
            FmuParameters::Auto => has_rcdpr_parameters(&fmu),
        };
        let mut starts: Vec<(String, StartValue)> = Vec::new();
        if scenario_params {
            if !has_rcdpr_parameters(&fmu) {
                use rcdpr_fmu::variables::{Causality, variables};
                let missing: Vec<&str> = variables()
                    .iter()
                    .filter(|v| v.causality == Causality::Parameter && fmu.description().variable(&v.name).is_none())
                    .map(|v| v.name.as_str())
                    .collect();
                return Err(RuntimeError::config(format!(
                    "{}: plant.parameters = \"scenario\" needs rcdpr's plant parameters, but the FMU lacks {}",
                    what(),
                    missing.join(", ")
                )));
            }
            starts = scenario_parameters(run, init).map_err(|e| RuntimeError::config_of(what(), e))?;
        }
        for (name, v) in &p.start {
            starts.retain(|(n, _)| n != name);
            starts.push((name.clone(), *v));
        }

        // The health inputs carry the failures the parameters cannot: every one when the
        // parameters are not rcdpr's, and those placed by path position (known only when
        // they happen, [`PlantModel::fail`]) when they are.
        let (needs_inputs, by_inputs) = if scenario_params {
            (!run.path_failures.is_empty(), Vec::new())
        } else {
            (!run.plant.failures.is_empty() || !run.path_failures.is_empty(), run.plant.failures.clone())
        };
        let failures = if !needs_inputs {
            None
        } else if map.health.is_some() {
            Some(by_inputs)
        } else if scenario_params {
            return Err(RuntimeError::config(format!(
                "{}: the scenario places {} [[failure]] entries by path position (at_path_m); such a failure \
                 reaches an FMU through its cable-health inputs (plant.map.health), and the FMU has none",
                what(),
                run.path_failures.len()
            )));
        } else {
            return Err(RuntimeError::config(format!(
                "{}: the scenario has {} [[failure]] entries, but the FMU has no cable-health inputs (plant.map.health) \
                 and its parameters are not rcdpr's (plant.parameters), so no failure would reach it",
                what(),
                run.plant.failures.len() + run.path_failures.len()
            )));
        };
        let host_noise = match p.noise {
            FmuNoise::Host => true,
            FmuNoise::Fmu => {
                if map.meas_pose.is_none() {
                    return Err(RuntimeError::config(format!(
                        "{}: plant.noise = \"fmu\" but the FMU has no measured pose outputs (plant.map.meas_pose)",
                        what()
                    )));
                }
                false
            }
            FmuNoise::Auto => map.meas_pose.is_none(),
        };
        let noise = host_noise.then(|| {
            let m = &run.plant;
            HostNoise {
                rng: ChaCha8Rng::seed_from_u64(run.seed),
                pose_sigma: m.noise.pose_var.map(|v| m.noise_scale * v.sqrt()),
                joint_sigma: m.noise_scale * m.noise.joint_sigma_m,
            }
        });

        let options =
            InstanceOptions { start_time: 0.0, stop_time: Some(run.duration_s), ..InstanceOptions::default() };
        let start_refs: Vec<(&str, StartValue)> = starts.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        let mut inst = Instance::with_start_values(&fmu, "plant", &start_refs, &options)
            .map_err(|e| RuntimeError::config_of(what(), e))?;
        let q = init.joints.to_array();
        let health = [1.0; 4];
        map.write_inputs(&mut inst, &q, failures.as_ref().map(|_| &health))
            .map_err(|e| RuntimeError::config_of(what(), e))?;
        inst.exit_initialization().map_err(|e| RuntimeError::config_of(what(), e))?;

        let mut outputs = Vec::new();
        let mut absent = Vec::new();
        for (name, has) in [
            ("velocity", map.velocity.is_some()),
            ("joints", map.joints.is_some()),
            ("slider_vel", map.slider_vel.is_some()),
            ("tension", map.tension.is_some()),
            ("stiffness", map.stiffness.is_some()),
            ("health", map.health_out.is_some() || failures.is_some()),
            ("meas_pose", map.meas_pose.is_some()),
            ("meas_joints", map.meas_joints.is_some()),
        ] {
            if has {
                outputs.push(name);
            } else if !name.starts_with("meas_") {
                absent.push(name);
            }
        }
        let summary = FmuSummary {
            path: path.clone(),
            model: fmu.name().to_owned(),
            fmi_version: fmu.version().to_string(),
            scenario_parameters: scenario_params,
            host_noise,
            health_inputs: failures.is_some(),
            outputs,
            absent,
        };
        Ok((FmuPlant { inst, map, fmu, noise, failures, health, q }, summary))
    }

    /// The FMU's model name.
    pub fn name(&self) -> &str {
        self.fmu.name()
    }

    fn health_at(&self, t: f64) -> Option<[f64; 4]> {
        self.failures.as_ref().map(|fs| {
            let mut h = [1.0; 4];
            for f in fs {
                h[f.cable.index()] *= f.factor(t);
            }
            h
        })
    }
}

impl PlantModel for FmuPlant {
    fn observe(&mut self, t: f64) -> Result<(Measurement, Truth)> {
        let o: Outputs =
            self.map.read_outputs(&mut self.inst).map_err(|e| RuntimeError::ModelAt { t_s: t, source: e.into() })?;
        let nan3 = [f64::NAN; 3];
        let joints_true = o.joints;
        let mut pose;
        let mut joints;
        match &mut self.noise {
            None => {
                pose = o.meas_pose.expect("noise = fmu needs meas_pose (checked when built)");
                joints = o.meas_joints.or(joints_true).unwrap_or(self.q);
            }
            Some(n) => {
                pose = o.pose;
                for (p, s) in pose.iter_mut().zip(n.pose_sigma) {
                    *p += s * n.normal();
                }
                joints = joints_true.unwrap_or(self.q);
                for v in joints.iter_mut() {
                    *v += n.joint_sigma * n.normal();
                }
            }
        }
        let vel = o.velocity.unwrap_or(nan3);
        let state = [o.pose[0], o.pose[1], o.pose[2], vel[0], vel[1], vel[2]];
        let truth = Truth {
            header: Header::default(),
            state,
            joints: joints_true.unwrap_or([f64::NAN; 8]),
            slider_vel: o.slider_vel.unwrap_or([f64::NAN; 4]),
            tension: o.tension.unwrap_or([f64::NAN; 4]),
            stiffness: o.stiffness.unwrap_or([f64::NAN; 4]),
            health: o.health.or(self.failures.as_ref().map(|_| self.health)).unwrap_or([f64::NAN; 4]),
        };
        Ok((Measurement { header: Header::default(), pose, joints }, truth))
    }

    fn advance(&mut self, t: f64, dt: f64, q: &[f64; 8]) -> Result<()> {
        self.q = *q;
        let health = self.health_at(t + 0.5 * dt);
        if let Some(h) = health {
            self.health = h;
        }
        // The host's errors name the FMU, the function and the time already.
        self.map.write_inputs(&mut self.inst, q, health.as_ref()).map_err(RuntimeError::model)?;
        self.inst.do_step(t, dt).map_err(RuntimeError::model)
    }

    /// A failure placed by path position, from now on through the health inputs (every
    /// FMU that can fail at run time has them: checked when built).
    fn fail(&mut self, f: CableFailure) -> Result<()> {
        match &mut self.failures {
            Some(fs) => {
                fs.push(f);
                Ok(())
            }
            None => Err(RuntimeError::ModelAt {
                t_s: f.at_s,
                source: format!("cable {} is placed to fail here, but the FMU has no health inputs", f.cable.letter())
                    .into(),
            }),
        }
    }
}

/// The plant a scenario hosts (`[plant] kind`): the native one or an FMU. One type, so
/// `simulate` and the plant role build one plant stage whatever the kind.
#[allow(clippy::large_enum_variant)] // one per run; the native plant inline, no indirection per tick
pub enum HostedPlant {
    /// `rcdpr-plant`.
    Native(NativePlant),
    /// An FMU.
    Fmu(Box<FmuPlant>),
}

impl HostedPlant {
    /// The scenario's plant at the initial configuration; an FMU is unpacked inside
    /// `unpack_in` (or the system's temporary directory). The summary: `None` for the
    /// native plant.
    pub fn new(run: &RunConfig, init: &Initial, unpack_in: Option<&Path>) -> Result<(HostedPlant, Option<FmuSummary>)> {
        Ok(match run.plant_model.kind {
            PlantKind::Native => {
                (HostedPlant::Native(NativePlant::new(run.robot.clone(), run.plant.clone(), init, run.seed)), None)
            }
            PlantKind::Fmu => {
                let (p, summary) = FmuPlant::new(run, init, unpack_in)?;
                (HostedPlant::Fmu(Box::new(p)), Some(summary))
            }
        })
    }
}

impl PlantModel for HostedPlant {
    #[inline]
    fn observe(&mut self, t: f64) -> Result<(Measurement, Truth)> {
        match self {
            HostedPlant::Native(p) => p.observe(t),
            HostedPlant::Fmu(p) => p.observe(t),
        }
    }
    #[inline]
    fn advance(&mut self, t: f64, dt: f64, q: &[f64; 8]) -> Result<()> {
        match self {
            HostedPlant::Native(p) => p.advance(t, dt, q),
            HostedPlant::Fmu(p) => p.advance(t, dt, q),
        }
    }
    fn fail(&mut self, f: CableFailure) -> Result<()> {
        match self {
            HostedPlant::Native(p) => p.fail(f),
            HostedPlant::Fmu(p) => p.fail(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn our_fmus_names_are_its_variable_tables() {
        let n = rcdpr_names();
        assert_eq!(n.q[0], "q_ls_A");
        assert_eq!(n.q[7], "q_lc_D");
        assert_eq!(n.health, ["health_in_A", "health_in_B", "health_in_C", "health_in_D"]);
        assert_eq!(n.pose, ["pose_x", "pose_y", "pose_phi"]);
        assert_eq!(n.velocity, ["vel_x", "vel_y", "vel_phi"]);
        assert_eq!(n.joints[0], "ls_A");
        assert_eq!(n.joints[4], "lc_A");
        assert_eq!(n.health_out[3], "health_D");
        assert_eq!(n.meas_pose[2], "meas_pose_phi");
        assert_eq!(n.meas_joints[7], "meas_lc_D");
        assert_eq!(n.slider_vel[1], "slider_vel_B");
        assert_eq!((n.tension[2].as_str(), n.stiffness[0].as_str()), ("tension_C", "stiffness_A"));
    }
}
