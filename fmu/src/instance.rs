//! The FMU instance in Rust, behind both C APIs: start values, the FMI state machine,
//! `doStep` as whole plant steps, the outputs at communication points. The C layers
//! (`fmi2`, `fmi3`) only convert arguments and statuses and forward here, so this is what
//! the tests exercise.
//!
//! **Stepping.** The plant integrates at its own `dt` (parameter `dt`); one `doStep` of
//! size `h` is `n = h / dt` plant steps and `h` must be a whole multiple of `dt` (within
//! 1e-9 relative), else the step is refused ([`FmuError::NotMultiple`]). Each plant step
//! is `integrate` then `measure`, exactly what the native plant stage does per tick, so
//! the noise stream is the native plant's at the plant rate whatever the communication
//! step (measurements between communication points are drawn and dropped). Sub-step `k`
//! starts at `t_start + k·dt` (with `t_start = 0`: the native `k as f64 * dt`).
//!
//! **Cable health.** The inputs `health_in_*` multiply each cable's stiffness factor and
//! are held over the step, like the commanded joints (`Plant::integrate_with_health`).
//! The parameters `failure_at_*` give the FMU a failure ramp of its own (the scenario's
//! `[[failure]]`, evaluated inside the step exactly as the native plant does); they
//! default to never, so by default the health inputs alone decide. The applied health
//! (`health_*` outputs) is the product.
//!
//! **Outputs** are computed at each communication point (after initialisation and after
//! each `doStep`) and do not change when inputs are set afterwards: no direct
//! feed-through (`dependencies=""` in the model structure).

use rcdpr_plant::{
    Body, Cable, CableFailure, Geometry, Joints, NoiseParams, ParamError, Plant, PlantParams, PlantState, Robot,
    SliderParams, WinchParams,
};

use crate::variables::{Causality, G, Type, base_vr, len, var, variables};

/// Where the instance is in the FMI state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// After instantiation: parameters and inputs may be set.
    Instantiated,
    /// Initialization mode: parameters and inputs may still be set.
    Initialization,
    /// Step mode (after `exitInitializationMode`): inputs may be set, `doStep` runs.
    Step,
    /// After `terminate`: only getting values, `reset` and freeing.
    Terminated,
}

/// Why a call was refused (the C layers log it and return an error status).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FmuError {
    /// No variable has this value reference.
    #[error("unknown value reference {0}")]
    UnknownVr(u32),
    /// The variable exists but has another type.
    #[error("variable `{name}` (value reference {vr}) is not of type {expected}")]
    WrongType {
        /// Its name.
        name: String,
        /// Its value reference.
        vr: u32,
        /// The type the call asked for.
        expected: &'static str,
    },
    /// The variable cannot be set now.
    #[error("variable `{name}` ({causality}) cannot be set in phase {phase:?}")]
    NotSettable {
        /// Its name.
        name: String,
        /// Its causality.
        causality: &'static str,
        /// The current phase.
        phase: Phase,
    },
    /// A value that must be finite is not, or a seed out of range.
    #[error("variable `{name}`: value {value} is not allowed ({why})")]
    BadValue {
        /// Its name.
        name: String,
        /// The value.
        value: f64,
        /// What is allowed.
        why: &'static str,
    },
    /// The parameters do not describe a valid plant.
    #[error("invalid parameters: {0}")]
    BadParams(String),
    /// A function called in the wrong phase.
    #[error("{call} is not allowed in phase {phase:?}")]
    WrongPhase {
        /// The function.
        call: &'static str,
        /// The current phase.
        phase: Phase,
    },
    /// The communication step is not a whole multiple of the plant step.
    #[error("communication step {h} s is not a positive whole multiple of the plant step dt = {dt} s")]
    NotMultiple {
        /// Requested communication step.
        h: f64,
        /// Plant step.
        dt: f64,
    },
    /// `doStep` does not start where the previous one ended.
    #[error("doStep starts at {t} s but the FMU is at {now} s")]
    TimeMismatch {
        /// Requested start.
        t: f64,
        /// The FMU's time.
        now: f64,
    },
}

/// One instance of the plant FMU.
#[derive(Clone, Debug)]
pub struct Instance {
    values: Vec<f64>,
    seed: u64,
    phase: Phase,
    plant: Option<Plant>,
    start_time: f64,
    ticks: u64,
    /// Outputs of the initialization-mode preview are stale (a parameter changed).
    preview_stale: bool,
}

impl Default for Instance {
    fn default() -> Self {
        Self::new()
    }
}

impl Instance {
    /// A new instance holding the table's start values.
    pub fn new() -> Self {
        let values = variables().iter().map(|v| v.start.unwrap_or(0.0)).collect();
        let seed = variables()[base_vr(G::Seed) as usize].start.unwrap_or(0.0) as u64;
        Self { values, seed, phase: Phase::Instantiated, plant: None, start_time: 0.0, ticks: 0, preview_stale: true }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Current simulation time, s.
    pub fn time(&self) -> f64 {
        self.t_of(self.ticks)
    }

    /// The hosted plant (after initialisation).
    pub fn plant(&self) -> Option<&Plant> {
        self.plant.as_ref()
    }

    fn t_of(&self, k: u64) -> f64 {
        self.start_time + k as f64 * self.g1(G::Dt)
    }

    fn g(&self, g: G) -> &[f64] {
        let b = base_vr(g) as usize;
        &self.values[b..b + len(g)]
    }
    fn g1(&self, g: G) -> f64 {
        self.values[base_vr(g) as usize]
    }
    fn put(&mut self, g: G, v: &[f64]) {
        let b = base_vr(g) as usize;
        self.values[b..b + len(g)].copy_from_slice(v);
    }

    /// Set a `Float64`/`Real` variable.
    pub fn set_f64(&mut self, vr: u32, value: f64) -> Result<(), FmuError> {
        let v = self.settable(vr, Type::Float64, "Float64")?;
        if !value.is_finite() {
            return Err(FmuError::BadValue { name: v.name.clone(), value, why: "a finite number" });
        }
        self.values[vr as usize] = value;
        if v.causality == Causality::Parameter {
            self.preview_stale = true;
        }
        Ok(())
    }

    /// Get a `Float64`/`Real` variable. In initialization mode the outputs are those the
    /// FMU will have at the start time with the parameters set so far.
    pub fn get_f64(&mut self, vr: u32) -> Result<f64, FmuError> {
        let v = var(vr).ok_or(FmuError::UnknownVr(vr))?;
        if v.ty != Type::Float64 {
            return Err(FmuError::WrongType { name: v.name.clone(), vr, expected: "Float64" });
        }
        if v.group == G::Time {
            return Ok(self.time());
        }
        if v.causality == Causality::Output && self.plant.is_none() && self.preview_stale {
            let mut preview = self.clone();
            preview.build()?;
            self.values = preview.values;
            self.preview_stale = false;
        }
        Ok(self.values[vr as usize])
    }

    /// Set the seed (the one integer variable).
    pub fn set_seed(&mut self, vr: u32, seed: u64) -> Result<(), FmuError> {
        self.settable(vr, Type::Seed, "UInt64")?;
        self.seed = seed;
        self.preview_stale = true;
        Ok(())
    }

    /// Get the seed.
    pub fn get_seed(&self, vr: u32) -> Result<u64, FmuError> {
        let v = var(vr).ok_or(FmuError::UnknownVr(vr))?;
        if v.ty != Type::Seed {
            return Err(FmuError::WrongType { name: v.name.clone(), vr, expected: "UInt64" });
        }
        Ok(self.seed)
    }

    fn settable(&self, vr: u32, ty: Type, tyname: &'static str) -> Result<&'static crate::variables::Var, FmuError> {
        let v = var(vr).ok_or(FmuError::UnknownVr(vr))?;
        if v.ty != ty {
            return Err(FmuError::WrongType { name: v.name.clone(), vr, expected: tyname });
        }
        let ok = match v.causality {
            Causality::Parameter => matches!(self.phase, Phase::Instantiated | Phase::Initialization),
            Causality::Input => self.phase != Phase::Terminated,
            Causality::Output | Causality::Independent => false,
        };
        if !ok {
            return Err(FmuError::NotSettable {
                name: v.name.clone(),
                causality: v.causality.as_str(),
                phase: self.phase,
            });
        }
        Ok(v)
    }

    /// The robot, plant parameters and initial state the parameters describe.
    pub fn plant_config(&self) -> Result<(Robot, PlantParams, PlantState), FmuError> {
        let d = self.g(G::Damping);
        let robot = Robot {
            geometry: Geometry {
                frame_side_m: self.g1(G::FrameSide),
                rail_span_m: self.g1(G::RailSpan),
                ee_width_m: self.g1(G::EeWidth),
                ee_height_m: self.g1(G::EeHeight),
            },
            body: Body { mass_kg: self.g1(G::Mass), k0_n: self.g1(G::K0), damping: [d[0], d[1], d[2]] },
        };
        let pv = self.g(G::ProcessVar);
        let rv = self.g(G::PoseVar);
        let ramp_s = self.g1(G::FailureRamp);
        let failures = self
            .g(G::FailureAt)
            .iter()
            .zip(Cable::ALL)
            .filter(|(at, _)| **at >= 0.0)
            .map(|(at, cable)| CableFailure { cable, at_s: *at, ramp_s })
            .collect();
        let params = PlantParams {
            slider: SliderParams {
                mass_kg: self.g1(G::SliderMass),
                damping_ns_per_m: self.g1(G::SliderDamping),
                gain_n_per_m: self.g1(G::SliderGain),
                max_speed_mps: self.g1(G::SliderMaxSpeed),
            },
            winch: WinchParams {
                settling_s: self.g1(G::WinchSettling),
                min_m: self.g1(G::WinchMin),
                max_m: self.g1(G::WinchMax),
            },
            noise: NoiseParams {
                process_var: [pv[0], pv[1], pv[2], pv[3], pv[4], pv[5]],
                pose_var: [rv[0], rv[1], rv[2]],
                joint_sigma_m: self.g1(G::JointSigma),
            },
            noise_scale: self.g1(G::NoiseScale),
            failures,
        };
        let mut errs = Vec::new();
        robot.geometry.validate("geometry", &mut errs);
        robot.body.validate("body", &mut errs);
        params.slider.validate("slider", &mut errs);
        params.winch.validate("winch", &mut errs);
        params.noise.validate("noise", &mut errs);
        ParamError::non_negative(&mut errs, "", "noise_scale", params.noise_scale);
        ParamError::non_negative(&mut errs, "", "failure_ramp", ramp_s);
        ParamError::positive(&mut errs, "", "dt", self.g1(G::Dt));
        if !errs.is_empty() {
            let msg: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
            return Err(FmuError::BadParams(msg.join("; ")));
        }
        let p0 = self.g(G::Pose0);
        let joints = Joints {
            ls: self.g(G::Ls0).try_into().expect("4 sliders"),
            lc: self.g(G::Lc0).try_into().expect("4 winches"),
        };
        Ok((robot, params, PlantState::at_rest([p0[0], p0[1], p0[2]], joints)))
    }

    /// Set every parameter from a native plant configuration (the inverse of
    /// [`Instance::plant_config`]): what a host does to make the FMU the scenario's plant,
    /// e.g. from `Scenario::robot()`, `plant_params()`, the initial state and `run.seed`.
    /// The FMU has one failure ramp for all cables and at most one failure per cable, so
    /// failures with different ramps or a cable failing twice are refused.
    pub fn configure(
        &mut self,
        robot: &Robot,
        params: &PlantParams,
        initial: &PlantState,
        seed: u64,
        dt: f64,
    ) -> Result<(), FmuError> {
        if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
            return Err(FmuError::WrongPhase { call: "configure", phase: self.phase });
        }
        let mut at = [-1.0; 4];
        let mut ramp = None;
        for f in &params.failures {
            if at[f.cable.index()] >= 0.0 || ramp.is_some_and(|r| r != f.ramp_s) || f.at_s < 0.0 {
                return Err(FmuError::BadParams(format!(
                    "failures must be one per cable at t >= 0 with one common ramp (cable {} at {} s, ramp {} s)",
                    f.cable.letter(),
                    f.at_s,
                    f.ramp_s
                )));
            }
            at[f.cable.index()] = f.at_s;
            ramp = Some(f.ramp_s);
        }
        let (g, b) = (&robot.geometry, &robot.body);
        let (sl, w, n) = (&params.slider, &params.winch, &params.noise);
        let x = &initial.x;
        if x[3..6].iter().any(|v| *v != 0.0) || initial.slider_vel.iter().any(|v| *v != 0.0) {
            return Err(FmuError::BadParams("the FMU starts at rest: initial velocities must be 0".into()));
        }
        let scalars = [
            (G::FrameSide, g.frame_side_m),
            (G::RailSpan, g.rail_span_m),
            (G::EeWidth, g.ee_width_m),
            (G::EeHeight, g.ee_height_m),
            (G::Mass, b.mass_kg),
            (G::K0, b.k0_n),
            (G::SliderMass, sl.mass_kg),
            (G::SliderDamping, sl.damping_ns_per_m),
            (G::SliderGain, sl.gain_n_per_m),
            (G::SliderMaxSpeed, sl.max_speed_mps),
            (G::WinchSettling, w.settling_s),
            (G::WinchMin, w.min_m),
            (G::WinchMax, w.max_m),
            (G::JointSigma, n.joint_sigma_m),
            (G::NoiseScale, params.noise_scale),
            (G::FailureRamp, ramp.unwrap_or(self.g1(G::FailureRamp))),
            (G::Dt, dt),
        ];
        for (grp, v) in scalars {
            self.put(grp, &[v]);
        }
        self.put(G::Damping, &b.damping);
        self.put(G::ProcessVar, &n.process_var);
        self.put(G::PoseVar, &n.pose_var);
        self.put(G::FailureAt, &at);
        self.put(G::Pose0, &x[0..3]);
        self.put(G::Ls0, &initial.joints.ls);
        self.put(G::Lc0, &initial.joints.lc);
        self.seed = seed;
        self.preview_stale = true;
        Ok(())
    }

    /// Build the plant from the parameters and take the outputs at the start time.
    fn build(&mut self) -> Result<(), FmuError> {
        let (robot, params, initial) = self.plant_config()?;
        let mut plant = Plant::new(robot, params, initial, self.seed);
        self.ticks = 0;
        let m = plant.measure(self.t_of(0));
        self.plant = Some(plant);
        self.write_outputs(&m);
        Ok(())
    }

    fn health_in(&self) -> [f64; 4] {
        self.g(G::HealthIn).try_into().expect("4 cables")
    }

    fn write_outputs(&mut self, m: &rcdpr_plant::PlantMeasurement) {
        let t = self.time();
        let h = self.health_in();
        let tr = self.plant.as_ref().expect("built").truth_with_health(t, &h);
        let x = tr.state.x;
        self.put(G::Pose, &x[0..3]);
        self.put(G::Vel, &x[3..6]);
        self.put(G::MeasPose, &m.pose);
        self.put(G::MeasLs, &m.joints.ls);
        self.put(G::MeasLc, &m.joints.lc);
        self.put(G::Ls, &tr.state.joints.ls);
        self.put(G::Lc, &tr.state.joints.lc);
        self.put(G::SliderVel, &tr.state.slider_vel);
        self.put(G::Tension, &tr.tension);
        self.put(G::Stiffness, &tr.stiffness);
        self.put(G::Health, &tr.health);
    }

    /// `enterInitializationMode` at `start_time`.
    pub fn enter_initialization(&mut self, start_time: f64) -> Result<(), FmuError> {
        if self.phase != Phase::Instantiated {
            return Err(FmuError::WrongPhase { call: "enterInitializationMode", phase: self.phase });
        }
        self.start_time = start_time;
        self.preview_stale = true;
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// `exitInitializationMode`: build the plant from the parameters, outputs at the start.
    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        if self.phase != Phase::Initialization {
            return Err(FmuError::WrongPhase { call: "exitInitializationMode", phase: self.phase });
        }
        self.build()?;
        self.phase = Phase::Step;
        Ok(())
    }

    /// `doStep` from `t` over `h` (a whole multiple of `dt`), holding the inputs.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), FmuError> {
        if self.phase != Phase::Step {
            return Err(FmuError::WrongPhase { call: "doStep", phase: self.phase });
        }
        let dt = self.g1(G::Dt);
        let now = self.time();
        let off = (t - now).abs();
        // A host that accumulates `t += h` drifts from our exact k·dt count by rounding
        // (≈ 2.5e-9 s after 150 s at 1 ms): accept a start within 1e-4 of a plant step of
        // ours; the FMU keeps its own count, so the drift never enters the plant.
        let tol = 1e-4 * dt;
        if off.is_nan() || off > tol {
            return Err(FmuError::TimeMismatch { t, now });
        }
        let n = (h / dt).round();
        if !(n >= 1.0 && (h - n * dt).abs() <= 1e-9 * h) {
            return Err(FmuError::NotMultiple { h, dt });
        }
        let cmd = Joints {
            ls: self.g(G::CmdLs).try_into().expect("4 sliders"),
            lc: self.g(G::CmdLc).try_into().expect("4 winches"),
        };
        let health = self.health_in();
        let mut m = None;
        for _ in 0..n as u64 {
            let (t0, t1) = (self.t_of(self.ticks), self.t_of(self.ticks + 1));
            let plant = self.plant.as_mut().expect("built in step mode");
            plant.integrate_with_health(t0, dt, &cmd, &health);
            m = Some(plant.measure(t1));
            self.ticks += 1;
        }
        self.write_outputs(&m.expect("n >= 1"));
        Ok(())
    }

    /// `terminate`.
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        match self.phase {
            Phase::Step | Phase::Initialization => {
                self.phase = Phase::Terminated;
                Ok(())
            }
            phase => Err(FmuError::WrongPhase { call: "terminate", phase }),
        }
    }

    /// `reset`: back to the start values, as after instantiation.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}
