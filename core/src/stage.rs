//! The stages of the closed loop behind one interface, [`Stage`]: a step at a tick with the
//! input sample the schedule allows, emitting wire samples. `rcdpr simulate` and every role
//! of `rcdpr launch` run exactly these; only the ports differ. Conversions between wire
//! samples and the math crates' types happen here, at the edge.
//!
//! - [`PlantStage`], generic over the [`PlantModel`] it hosts ([`NativePlant`]: the
//!   `rcdpr-plant` simulation; an FMU-hosted plant is one more model);
//! - [`EstimatorStage`]: the IMM of `rcdpr-estimator`;
//! - [`ControllerStage`]: the feedforward and LQR banks of `rcdpr-controller`.
//!
//! A new role (a replay source, a second estimator) is one more implementation.

use rcdpr_controller::{Controller, ControllerConfig, DelayCompensation, FeedforwardConfig, Path, Predictor};
use rcdpr_estimator::{EstimatorConfig, RobotImm};
use rcdpr_plant::{CableFailure, Joints, N_MODES, Plant, PlantMeasurement, PlantParams, PlantState, PlantTruth, Robot};
use rcdpr_wire::services::{COMMAND, ESTIMATE, MEASUREMENT};
use rcdpr_wire::{Command, Estimate, Header, Measurement, Message, Plan, Role, Topic, TopicKind, Truth};

use super::schedule::Schedule;
use crate::config::PathConfig;
use crate::error::RuntimeError;
use crate::roles::{RoleSpec, spec};
use crate::trigger::PathTriggers;

/// What the stages' functions return.
type Result<T, E = RuntimeError> = core::result::Result<T, E>;

/// A sample a stage emits (one of the five data topics).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)] // moved once per emission, never stored in bulk
pub enum Sample {
    /// `plant/measurement`.
    Measurement(Measurement),
    /// `plant/truth`.
    Truth(Truth),
    /// `estimator/estimate`.
    Estimate(Estimate),
    /// `controller/command`.
    Command(Command),
    /// `controller/plan`.
    Plan(Plan),
}

impl Sample {
    /// Its topic.
    pub fn topic(&self) -> TopicKind {
        match self {
            Sample::Measurement(_) => TopicKind::Measurement,
            Sample::Truth(_) => TopicKind::Truth,
            Sample::Estimate(_) => TopicKind::Estimate,
            Sample::Command(_) => TopicKind::Command,
            Sample::Plan(_) => TopicKind::Plan,
        }
    }
    /// Its header.
    pub fn header(&self) -> &Header {
        match self {
            Sample::Measurement(s) => s.header(),
            Sample::Truth(s) => s.header(),
            Sample::Estimate(s) => s.header(),
            Sample::Command(s) => s.header(),
            Sample::Plan(s) => s.header(),
        }
    }
}

pub use crate::roles::OnStale;

/// One stage of the loop: steps at its ticks (the [`Schedule`] says which) on the newest
/// input sample stamped ≤ the tick it needs, and emits samples.
pub trait Stage {
    /// Its input sample type.
    type Input: Message;
    /// The role it plays.
    const ROLE: Role;
    /// The topic it reads.
    const INPUT: Topic<Self::Input>;
    /// What it does at a tick without a new input.
    const ON_STALE: OnStale;
    /// Steps at tick `k`. `input`: the input to use (a new one, or with [`OnStale::Reuse`]
    /// the last one again); `None` only with [`OnStale::Hold`]. Every sample produced goes
    /// to `emit`, in publication order.
    fn step(&mut self, k: u64, input: Option<&Self::Input>, emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<()>;
    /// Tick `k` without a usable input where the driver asks for a hold (a lockstep tick
    /// whose input was rejected, for an [`OnStale::Skip`] stage; a realtime controller tick
    /// whose estimate stream has gone silent): emit what the stage holds. Returns `false`
    /// if the stage has no hold (the driver then does what [`Stage::ON_STALE`] says).
    fn hold(&mut self, _k: u64, _emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<bool> {
        Ok(false)
    }
}

/// The role table's row of a stage role (a compile-time error for any other role).
const fn row(role: Role) -> &'static RoleSpec {
    match spec(role) {
        Some(r) => r,
        None => panic!("not a stage role"),
    }
}

fn header(s: &Schedule, role: Role, seq: u64, k: u64) -> Header {
    Header { seq, t_sim_ns: s.t_ns(k), t_wall_send_ns: 0, protocol: rcdpr_wire::PROTOCOL_VERSION, source: role.code() }
}

/// Where every stage starts: the plant at rest at the path start in mode 1's optimal
/// configuration (`rcdpr_controller::initial_configuration`). Every process computes it from
/// the run configuration alone; `rcdpr validate --initial` prints it.
#[derive(Clone, Copy, Debug)]
pub struct Initial {
    /// Rest pose `[x, y, φ]` (m, m, rad).
    pub pose: [f64; 3],
    /// Joints, commanded = realized: `[l_s A..D, l_c A..D]` (m).
    pub joints: Joints,
}

impl Initial {
    /// Compute it for `robot` at the path's first point `start`, as the feedforward (`ff`)
    /// plans it.
    pub fn of(robot: &Robot, ff: &FeedforwardConfig, start: [f64; 2]) -> Result<Initial> {
        let (pose, joints) = rcdpr_controller::initial_configuration(robot, ff, start)
            .map_err(|e| RuntimeError::config(format!("no initial configuration at the path start {start:?}: {e}")))?;
        Ok(Initial { pose, joints })
    }

    /// As JSON: `pose` `[x, y, φ]`, `velocity` (zero: at rest), `joints` (the wire order
    /// `[l_s A..D, l_c A..D]`), and the same split into `sliders_m` and `cable_lengths_m`.
    pub fn to_json(&self) -> serde_json::Value {
        let q = self.joints.to_array();
        serde_json::json!({
            "pose": self.pose,
            "velocity": [0.0, 0.0, 0.0],
            "joints": q,
            "sliders_m": &q[..4],
            "cable_lengths_m": &q[4..],
        })
    }
}

/// What the plant stage needs of the plant it hosts: the samples of an instant and a step
/// under held joints. The stage stamps the headers and keeps the time.
pub trait PlantModel {
    /// The measurement (noise drawn now) and the truth at sim time `t` (s); headers are
    /// ignored. Fields a model cannot provide are NaN.
    fn observe(&mut self, t: f64) -> Result<(Measurement, Truth)>;
    /// Integrates `t → t + dt` holding the commanded joints `q`.
    fn advance(&mut self, t: f64, dt: f64, q: &[f64; 8]) -> Result<()>;
    /// Fails a cable from now on: a failure placed by path position (`[[failure]]
    /// at_path_m`, [`crate::trigger`]) whose position the end-effector reached at the tick
    /// just observed, with onset `f.at_s` = that tick's time. A model that can fail no
    /// cable at run time keeps this default, which refuses.
    fn fail(&mut self, f: CableFailure) -> Result<()> {
        Err(RuntimeError::ModelAt {
            t_s: f.at_s,
            source: format!(
                "cable {} is placed to fail here (at_path_m), but this plant model cannot fail a cable while it runs",
                f.cable.letter()
            )
            .into(),
        })
    }
}

/// The native plant: `rcdpr-plant`'s simulation (§3) with the scenario's noise and failure
/// ramps.
pub struct NativePlant(Plant);

impl NativePlant {
    /// `robot` with `params` at rest at the initial configuration, its noise drawn from
    /// `seed`.
    pub fn new(robot: Robot, params: PlantParams, init: &Initial, seed: u64) -> NativePlant {
        NativePlant(Plant::new(robot, params, PlantState::at_rest(init.pose, init.joints), seed))
    }
}

/// The wire samples of `rcdpr-plant`'s measurement and truth (headers left for the stage to
/// stamp): what [`NativePlant`] observes, and what any model built on `rcdpr_plant::Plant`
/// reports.
pub fn wire_samples(m: &PlantMeasurement, tr: &PlantTruth) -> (Measurement, Truth) {
    let meas = Measurement { header: Header::default(), pose: m.pose, joints: m.joints.to_array() };
    let truth = Truth {
        header: Header::default(),
        state: tr.state.x,
        joints: tr.state.joints.to_array(),
        slider_vel: tr.state.slider_vel,
        tension: tr.tension,
        stiffness: tr.stiffness,
        health: tr.health,
    };
    (meas, truth)
}

impl PlantModel for NativePlant {
    fn observe(&mut self, t: f64) -> Result<(Measurement, Truth)> {
        let m = self.0.measure(t);
        Ok(wire_samples(&m, &self.0.truth(t)))
    }
    fn advance(&mut self, t: f64, dt: f64, q: &[f64; 8]) -> Result<()> {
        self.0.integrate(t, dt, &Joints::from_array(q));
        Ok(())
    }
    fn fail(&mut self, f: CableFailure) -> Result<()> {
        self.0.add_failure(f);
        Ok(())
    }
}

/// The plant stage: at tick `k ≥ 1` steps `k−1 → k` holding the newest command, then
/// publishes `Measurement(k)` and `Truth(k)`.
pub struct PlantStage<M: PlantModel> {
    sched: Schedule,
    model: M,
    dt: f64,
    q: [f64; 8],
    seq: u64,
    /// The failures placed by path position still to happen.
    triggers: Option<PathTriggers>,
}

impl<M: PlantModel> PlantStage<M> {
    /// Hosting `model`, holding the initial joints until the first command.
    pub fn new(sched: Schedule, model: M, init: &Initial) -> Self {
        Self { sched, model, dt: sched.dt_s(), q: init.joints.to_array(), seq: 0, triggers: None }
    }

    /// Failing the model's cables where `triggers` say (after observing each tick, from
    /// its true position).
    pub fn with_triggers(mut self, triggers: Option<PathTriggers>) -> Self {
        self.triggers = triggers.filter(|t| !t.is_done());
        self
    }
}

impl<M: PlantModel> Stage for PlantStage<M> {
    type Input = Command;
    const ROLE: Role = Role::Plant;
    const INPUT: Topic<Command> = COMMAND;
    const ON_STALE: OnStale = row(Role::Plant).on_stale;

    fn step(&mut self, k: u64, input: Option<&Command>, emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<()> {
        let t_of = |j: u64| j as f64 * self.dt;
        if let Some(c) = input {
            if let Some(v) = c.q.iter().find(|v| !v.is_finite()) {
                return Err(RuntimeError::stage(
                    Role::Plant,
                    k,
                    format!(
                        "command of tick {} has a non-finite joint value {v}",
                        self.sched.tick_of(c.header.t_sim_ns)
                    ),
                ));
            }
            self.q = c.q;
        }
        if let Some(prev) = k.checked_sub(1) {
            self.model.advance(t_of(prev), self.dt, &self.q)?;
        }
        let (mut m, mut tr) = self.model.observe(t_of(k))?;
        if let Some(trig) = &mut self.triggers {
            // The onset is the tick's time as the join computes it (`k / plant_hz`).
            for f in trig.fire(k as f64 / self.sched.rates().plant_hz, [tr.state[0], tr.state[1]]) {
                self.model.fail(f)?;
            }
        }
        let h = header(&self.sched, Role::Plant, self.seq, k);
        self.seq += 1;
        m.header = h;
        tr.header = h;
        emit(Sample::Measurement(m))?;
        emit(Sample::Truth(tr))
    }
}

/// The estimator stage: the IMM over the measurement of its tick; publishes `Estimate`
/// stamped with the measurement it incorporated (tick 0: the prior).
pub struct EstimatorStage {
    sched: Schedule,
    imm: RobotImm,
    dt: f64,
    seq: u64,
    last_tick: Option<u64>,
}

impl EstimatorStage {
    /// The IMM of `cfg` for `robot`, with the prior at the initial configuration, stepping
    /// at the schedule's estimator rate.
    pub fn new(robot: Robot, cfg: &EstimatorConfig, sched: Schedule, init: &Initial) -> Result<Self> {
        let x0 = [init.pose[0], init.pose[1], init.pose[2], 0.0, 0.0, 0.0];
        let imm = RobotImm::new(robot, cfg, x0).map_err(|e| RuntimeError::config_of("estimator configuration", e))?;
        Ok(Self { sched, imm, dt: 1.0 / sched.rates().estimator_hz, seq: 0, last_tick: None })
    }

    /// The estimate of the prior (what the estimator publishes at tick 0).
    pub fn prior(&self) -> Estimate {
        self.to_wire(0, 0)
    }

    fn to_wire(&self, seq: u64, k: u64) -> Estimate {
        let e = self.imm.estimate();
        let mut p = [0.0; 36];
        for i in 0..6 {
            for j in 0..6 {
                p[6 * i + j] = e.p[i][j];
            }
        }
        Estimate {
            header: header(&self.sched, Role::Estimator, seq, k),
            x: e.x,
            p,
            weights: e.weights,
            mode_x: e.mode_x,
            most_probable: e.most_probable.number() as u32,
            _pad: 0,
        }
    }
}

impl Stage for EstimatorStage {
    type Input = Measurement;
    const ROLE: Role = Role::Estimator;
    const INPUT: Topic<Measurement> = MEASUREMENT;
    const ON_STALE: OnStale = row(Role::Estimator).on_stale;

    fn step(&mut self, k: u64, input: Option<&Measurement>, emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<()> {
        let m = input.ok_or_else(|| {
            RuntimeError::stage(Role::Estimator, k, format!("estimator tick {k} stepped without a measurement"))
        })?;
        // The estimate is valid for the measurement's tick (older than `k` in realtime).
        let km = self.sched.tick_of(m.header.t_sim_ns);
        if km > 0 {
            let joints = Joints::from_array(&m.joints);
            let dt = match self.last_tick {
                Some(prev) => (km - prev) as f64 * self.sched.dt_s(),
                None => self.dt,
            };
            self.imm.step(dt, &m.pose, &joints).map_err(|e| RuntimeError::Stage {
                role: Role::Estimator,
                tick: km,
                what: format!("estimator at tick {km} (t = {:.3} s)", self.sched.t_s(km)),
                source: Some(e.into()),
            })?;
        }
        self.last_tick = Some(km);
        let e = self.to_wire(self.seq, km);
        self.seq += 1;
        emit(Sample::Estimate(e))
    }
    /// The current estimate again, stamped `k` (nothing new incorporated; the next step's
    /// `dt` spans the gap).
    fn hold(&mut self, k: u64, emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<bool> {
        let e = self.to_wire(self.seq, k);
        self.seq += 1;
        emit(Sample::Estimate(e))?;
        Ok(true)
    }
}

/// The controller stage: at its ticks, from the newest estimate, the command (and at
/// feedforward ticks first the plan), both stamped with the controller's tick.
pub struct ControllerStage {
    sched: Schedule,
    ctrl: Controller,
    seq_cmd: u64,
    seq_plan: u64,
    /// `delay_compensation = "predict"`: the state predicted over the estimate's age and the
    /// command latency (`[controller.delay]`).
    predictor: Option<Predictor>,
    /// The last commanded joints (what a safe hold holds).
    last_q: [f64; 8],
}

/// The oldest estimate the predictor predicts over in full, s (older ones: from the oldest
/// realised joints it keeps).
const PREDICT_KEEP_S: f64 = 1.0;

impl ControllerStage {
    /// The banks of `cfg` for `robot` along `path`, at the schedule's LQR and feedforward
    /// rates, planned from the initial configuration. `plant`: what the delay compensation
    /// (`cfg.delay_compensation = "predict"`) knows of the actuators.
    pub fn new(
        robot: Robot,
        cfg: &ControllerConfig,
        path: &PathConfig,
        plant: &PlantParams,
        sched: Schedule,
        init: &Initial,
    ) -> Result<Self> {
        let polyline =
            Path::from_polyline(&path.points, path.spacing_m).map_err(|e| RuntimeError::config_of("path", e))?;
        let mut cfg = cfg.clone();
        cfg.lqr_period_s = 1.0 / sched.rates().lqr_hz;
        cfg.ff_period_s = 1.0 / sched.rates().ff_hz;
        let predictor = (cfg.delay_compensation == DelayCompensation::Predict).then(|| {
            let keep = (PREDICT_KEEP_S / sched.dt_s()).round() as u64;
            let initial = PlantState::at_rest(init.pose, init.joints);
            let latency = (cfg.delay.command_latency_ms * 1e-3 / sched.dt_s()).round() as u64;
            Predictor::new(robot.clone(), plant, initial, sched.dt_s(), keep, latency)
        });
        let ctrl = Controller::new(robot, cfg, polyline, path.speed_mps, &init.pose, &init.joints)
            .map_err(|e| RuntimeError::config_of("controller", e))?;
        Ok(Self { sched, ctrl, seq_cmd: 0, seq_plan: 0, predictor, last_q: init.joints.to_array() })
    }
}

impl Stage for ControllerStage {
    type Input = Estimate;
    const ROLE: Role = Role::Controller;
    const INPUT: Topic<Estimate> = ESTIMATE;
    const ON_STALE: OnStale = row(Role::Controller).on_stale;

    fn step(&mut self, k: u64, input: Option<&Estimate>, emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<()> {
        let e = input.ok_or_else(|| {
            RuntimeError::stage(Role::Controller, k, format!("controller tick {k} stepped without an estimate"))
        })?;
        if let Some(v) = e.x.iter().chain(e.weights.iter()).find(|v| !v.is_finite()) {
            return Err(RuntimeError::stage(
                Role::Controller,
                k,
                format!("estimate of tick {} has a non-finite value {v}", self.sched.tick_of(e.header.t_sim_ns)),
            ));
        }
        // The estimate is valid at its stamp; with delay compensation, predict it to the tick
        // this command takes effect at (`k` plus the command latency it was told) and plan
        // and command for that time. Without either, the estimate of `k` at `k`.
        let at = k + self.predictor.as_ref().map_or(0, Predictor::latency);
        let t = self.sched.t_s(at);
        let x = match &mut self.predictor {
            Some(p) => p.predict(self.sched.tick_of(e.header.t_sim_ns), at, &e.x, &e.weights),
            None => e.x,
        };
        if self.sched.plans(k) {
            self.ctrl.plan(t, &x);
            let mut p = Plan { header: header(&self.sched, Role::Controller, self.seq_plan, k), ..Plan::default() };
            self.seq_plan += 1;
            for (i, tg) in self.ctrl.targets().iter().enumerate().take(N_MODES) {
                p.x0[i] = tg.x0;
                p.q0[i] = tg.q0.to_array();
                p.kappa[i] = tg.kappa;
                p.lambda[i] = tg.lambda;
                p.valid[i] = tg.valid as u32;
            }
            emit(Sample::Plan(p))?;
        }
        let q = self.ctrl.command(t, &x, &e.weights);
        if let Some(p) = &mut self.predictor {
            p.sent(k, q);
        }
        let g = self.ctrl.guidance();
        let cmd = Command {
            header: header(&self.sched, Role::Controller, self.seq_cmd, k),
            q: q.to_array(),
            v_des: g.map_or([0.0; 2], |g| g.v),
            // No carrot: a finite [0, 0] and the flag clear (protocol 3: no NaN on the wire).
            carrot: g.map_or([0.0; 2], |g| g.to),
            path_done: self.ctrl.is_completed() as u32,
            flags: if g.is_some() { rcdpr_wire::samples::command_flags::CARROT } else { 0 },
        };
        self.seq_cmd += 1;
        self.last_q = cmd.q;
        emit(Sample::Command(cmd))
    }
    /// A safe hold: the last commanded (feasible) joints, so the sliders stop; no desired
    /// velocity, no carrot, flag `HOLD`.
    fn hold(&mut self, k: u64, emit: &mut dyn FnMut(Sample) -> Result<()>) -> Result<bool> {
        let cmd = Command {
            header: header(&self.sched, Role::Controller, self.seq_cmd, k),
            q: self.last_q,
            v_des: [0.0; 2],
            carrot: [0.0; 2],
            path_done: self.ctrl.is_completed() as u32,
            flags: rcdpr_wire::samples::command_flags::HOLD,
        };
        self.seq_cmd += 1;
        emit(Sample::Command(cmd))?;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agrees<S: Stage>() {
        let r = row(S::ROLE);
        assert_eq!(S::INPUT.kind(), r.input, "{:?} reads what its row says", S::ROLE);
        assert_eq!(S::ON_STALE, r.on_stale);
    }

    #[test]
    fn every_stage_type_agrees_with_its_row_of_the_role_table() {
        agrees::<PlantStage<NativePlant>>();
        agrees::<EstimatorStage>();
        agrees::<ControllerStage>();
    }
}
