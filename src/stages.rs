//! The three stages of the closed loop — plant, estimator, controller — as step machines
//! over the wire samples of `rcdpr_bridge`. The single-process `rcdpr simulate` and the
//! process roles of `rcdpr launch` run exactly this code; only who carries the samples
//! differs. Conversions between wire samples and library types happen here, at the edge.
//!
//! Time is the plant tick `k` (sim time `k · dt`, `dt` = 1 / `rates.plant_hz`). At tick
//! `k` each stage uses exactly the samples stamped ≤ `k`:
//! - the plant publishes `Measurement`/`Truth` for tick `k`, then steps `k → k+1` holding
//!   the latest `Command` stamped ≤ `k`; at LQR ticks that is the command *of* tick `k`;
//! - the estimator turns `Measurement(k)` into `Estimate(k)` (tick 0 is the prior);
//! - the controller, at its ticks (every `plant_hz / lqr_hz` plant ticks), turns
//!   `Estimate(k)` into `Command(k)`, and at feedforward ticks first re-plans (`Plan(k)`).

use anyhow::{Context, Result, anyhow};
use rcdpr_bridge::{Command, Estimate, Header, Measurement, Plan, Role, Truth};
use rcdpr_controller::{Controller, Path};
use rcdpr_estimator::RobotImm;
use rcdpr_plant::{Joints, N_MODES, Plant, PlantState};

use crate::scenario::Scenario;

/// Sim time of tick `k` in ns.
pub fn tick_ns(s: &Scenario, k: u64) -> u64 {
    k * plant_dt_ns(s)
}

/// Plant period in ns (the scenario checks that it is an integer).
pub fn plant_dt_ns(s: &Scenario) -> u64 {
    (1e9 / s.file.rates.plant_hz).round() as u64
}

/// The tick of a sim-time stamp.
pub fn tick_of(s: &Scenario, t_ns: u64) -> u64 {
    t_ns / plant_dt_ns(s)
}

/// Number of plant ticks in the run.
pub fn total_ticks(s: &Scenario) -> u64 {
    (s.file.run.duration_s * s.file.rates.plant_hz).round() as u64
}

fn header(s: &Scenario, role: Role, seq: u64, k: u64) -> Header {
    Header {
        seq,
        t_sim_ns: tick_ns(s, k),
        t_wall_send_ns: 0,
        protocol: rcdpr_bridge::PROTOCOL_VERSION,
        source: role.code(),
    }
}

/// Where every stage starts: the plant at rest at the path start in mode 1's optimal
/// configuration. Every process computes it from the scenario alone.
#[derive(Clone, Copy, Debug)]
pub struct Initial {
    /// Rest pose `[x, y, φ]`.
    pub pose: [f64; 3],
    /// Joints (commanded = realized).
    pub joints: Joints,
}

impl Initial {
    /// Compute it.
    pub fn of(s: &Scenario) -> Result<Initial> {
        let robot = s.robot();
        let start = s.file.path.points[0];
        let (pose, joints) = rcdpr_controller::initial_configuration(&robot, &s.file.controller.feedforward, start)
            .map_err(|e| anyhow!("no initial configuration at the path start {start:?}: {e}"))?;
        Ok(Initial { pose, joints })
    }
}

/// The plant stage.
pub struct PlantStage {
    scenario: Scenario,
    plant: Plant,
    k: u64,
    dt: f64,
    cmd: Joints,
    cmd_tick: Option<u64>,
    lqr_every: u64,
    seq: u64,
}

impl PlantStage {
    /// At tick 0, at rest at the initial configuration, holding its joints.
    pub fn new(s: &Scenario, init: &Initial) -> Self {
        let plant =
            Plant::new(s.robot(), s.plant_params(), PlantState::at_rest(init.pose, init.joints), s.file.run.seed);
        Self {
            scenario: s.clone(),
            plant,
            k: 0,
            dt: s.file.rates.plant_dt(),
            cmd: init.joints,
            cmd_tick: None,
            lqr_every: s.file.rates.ticks_per(s.file.rates.lqr_hz),
            seq: 0,
        }
    }

    /// Current tick.
    pub fn tick(&self) -> u64 {
        self.k
    }

    /// The command tick the next step must wait for, if it is an LQR tick whose command
    /// has not arrived yet.
    pub fn waits_for(&self) -> Option<u64> {
        let need = self.k.is_multiple_of(self.lqr_every);
        (need && self.cmd_tick.is_none_or(|c| c < self.k)).then_some(self.k)
    }

    /// Take a command (it applies from its own tick on). Commands stamped after the
    /// current tick must not be applied yet: the caller keeps them until then.
    pub fn apply(&mut self, c: &Command) -> Result<()> {
        if let Some(v) = c.q.iter().find(|v| !v.is_finite()) {
            return Err(anyhow!(
                "command of tick {} has a non-finite joint value {v}",
                tick_of(&self.scenario, c.header.t_sim_ns)
            ));
        }
        self.cmd = Joints::from_array(&c.q);
        self.cmd_tick = Some(tick_of(&self.scenario, c.header.t_sim_ns));
        Ok(())
    }

    /// Samples of the current tick (measurement draws its noise now).
    pub fn observe(&mut self) -> (Measurement, Truth) {
        let t = self.k as f64 * self.dt;
        let m = self.plant.measure(t);
        let tr = self.plant.truth(t);
        let seq = self.seq;
        self.seq += 1;
        let h = header(&self.scenario, Role::Plant, seq, self.k);
        let meas = Measurement { header: h, pose: m.pose, joints: m.joints.to_array() };
        let truth = Truth {
            header: h,
            state: tr.state.x,
            joints: tr.state.joints.to_array(),
            slider_vel: tr.state.slider_vel,
            tension: tr.tension,
            stiffness: tr.stiffness,
            health: tr.health,
        };
        (meas, truth)
    }

    /// Step `k → k+1` with the command held.
    pub fn advance(&mut self) {
        let t = self.k as f64 * self.dt;
        self.plant.integrate(t, self.dt, &self.cmd);
        self.k += 1;
    }
}

/// The estimator stage.
pub struct EstimatorStage {
    scenario: Scenario,
    imm: RobotImm,
    dt: f64,
    seq: u64,
    last_tick: Option<u64>,
}

impl EstimatorStage {
    /// With the prior at the initial configuration.
    pub fn new(s: &Scenario, init: &Initial) -> Result<Self> {
        let x0 = [init.pose[0], init.pose[1], init.pose[2], 0.0, 0.0, 0.0];
        let imm = RobotImm::new(s.robot(), &s.file.estimator, x0).context("estimator configuration")?;
        Ok(Self { scenario: s.clone(), imm, dt: 1.0 / s.file.rates.estimator_hz, seq: 0, last_tick: None })
    }

    /// Ticks between estimator updates.
    pub fn every(&self) -> u64 {
        self.scenario.file.rates.ticks_per(self.scenario.file.rates.estimator_hz)
    }

    /// Process the measurement of its tick (tick 0: publish the prior).
    pub fn step(&mut self, m: &Measurement) -> Result<Estimate> {
        let k = tick_of(&self.scenario, m.header.t_sim_ns);
        if k > 0 {
            let joints = Joints::from_array(&m.joints);
            let dt = match self.last_tick {
                Some(prev) => (k - prev) as f64 * self.scenario.file.rates.plant_dt(),
                None => self.dt,
            };
            self.imm.step(dt, &m.pose, &joints).with_context(|| {
                format!("estimator at tick {k} (t = {:.3} s)", k as f64 * self.scenario.file.rates.plant_dt())
            })?;
        }
        self.last_tick = Some(k);
        let e = self.imm.estimate();
        let seq = self.seq;
        self.seq += 1;
        let mut p = [0.0; 36];
        for i in 0..6 {
            for j in 0..6 {
                p[6 * i + j] = e.p[i][j];
            }
        }
        Ok(Estimate {
            header: header(&self.scenario, Role::Estimator, seq, k),
            x: e.x,
            p,
            weights: e.weights,
            mode_x: e.mode_x,
            most_probable: e.most_probable.number() as u32,
            _pad: 0,
        })
    }
}

/// The controller stage.
pub struct ControllerStage {
    scenario: Scenario,
    ctrl: Controller,
    lqr_every: u64,
    plan_every: u64,
    seq_cmd: u64,
    seq_plan: u64,
}

impl ControllerStage {
    /// Planned from the initial configuration.
    pub fn new(s: &Scenario, init: &Initial) -> Result<Self> {
        let path = Path::from_polyline(&s.file.path.points, s.file.path.spacing_m).context("path")?;
        let mut cfg = s.file.controller.clone();
        cfg.lqr_period_s = 1.0 / s.file.rates.lqr_hz;
        cfg.ff_period_s = 1.0 / s.file.rates.ff_hz;
        let ctrl = Controller::new(s.robot(), cfg, path, s.file.path.speed_mps, &init.pose, &init.joints)
            .context("controller")?;
        let r = &s.file.rates;
        let lqr_every = r.ticks_per(r.lqr_hz);
        // §6.3: feedforward alone re-plans at the LQR rate.
        let plan_every = if s.file.controller.lqr { r.ticks_per(r.ff_hz) } else { lqr_every };
        Ok(Self { scenario: s.clone(), ctrl, lqr_every, plan_every, seq_cmd: 0, seq_plan: 0 })
    }

    /// Ticks between commands.
    pub fn every(&self) -> u64 {
        self.lqr_every
    }

    /// Whether tick `k` is a controller tick.
    pub fn is_tick(&self, k: u64) -> bool {
        k.is_multiple_of(self.lqr_every)
    }

    /// The command (and, at feedforward ticks, the plan) for the estimate of its tick.
    pub fn step(&mut self, e: &Estimate) -> Result<(Command, Option<Plan>)> {
        let k = tick_of(&self.scenario, e.header.t_sim_ns);
        let t = k as f64 * self.scenario.file.rates.plant_dt();
        if let Some(v) = e.x.iter().chain(e.weights.iter()).find(|v| !v.is_finite()) {
            return Err(anyhow!("estimate of tick {k} has a non-finite value {v}"));
        }
        let plan = if k.is_multiple_of(self.plan_every) {
            self.ctrl.plan(t, &e.x);
            let seq = self.seq_plan;
            self.seq_plan += 1;
            let mut p = Plan { header: header(&self.scenario, Role::Controller, seq, k), ..Plan::default() };
            for (i, tg) in self.ctrl.targets().iter().enumerate().take(N_MODES) {
                p.x0[i] = tg.x0;
                p.q0[i] = tg.q0.to_array();
                p.kappa[i] = tg.kappa;
                p.lambda[i] = tg.lambda;
                p.valid[i] = tg.valid as u32;
            }
            Some(p)
        } else {
            None
        };
        let q = self.ctrl.command(t, &e.x, &e.weights);
        let seq = self.seq_cmd;
        self.seq_cmd += 1;
        let g = self.ctrl.guidance();
        let cmd = Command {
            header: header(&self.scenario, Role::Controller, seq, k),
            q: q.to_array(),
            v_des: g.map_or([0.0; 2], |g| g.v),
            carrot: g.map_or([f64::NAN; 2], |g| g.to),
            path_done: self.ctrl.is_completed() as u32,
            _pad: 0,
        };
        Ok((cmd, plan))
    }
}
