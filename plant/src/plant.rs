//! The simulated plant (§3, §6.1): end-effector dynamics eq. (3), slider dynamics eq. (1),
//! winch lag eq. (2), failure ramps, process and measurement noise.
//!
//! **Integrator.** Classical RK4 over the deterministic part of the joint state
//! (end-effector, sliders, winches) with the command held over the step (zero-order hold),
//! then the actuator limits as a projection, then the process noise as an Euler–Maruyama
//! increment `ω √Δt` (eq. 7). RK4 because the cable forces are stiff-ish and lightly
//! damped (≈7 rad/s translational, ≈17 rad/s rotational at the default tension): at 1 kHz
//! its error is ~1e-12 per step and it dissipates no visible energy, where explicit Euler
//! would inject energy into the undamped modes. The noise is additive, so Euler–Maruyama
//! is exact for it. Convergence (4th order as `dt` halves) is a test.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::{CableFailure, Joints, N_CABLES, PlantParams, Robot, dynamics};

/// The plant's full physical state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState {
    /// End-effector state `[x, y, φ, ẋ, ẏ, φ̇]`.
    pub x: [f64; 6],
    /// Realized joints `q' = [l'_s, l'_c]`.
    pub joints: Joints,
    /// Slider velocities `l̇'_s`, m/s.
    pub slider_vel: [f64; N_CABLES],
}

impl PlantState {
    /// At rest at `pose` with realized joints equal to `joints`.
    pub fn at_rest(pose: [f64; 3], joints: Joints) -> Self {
        Self { x: [pose[0], pose[1], pose[2], 0.0, 0.0, 0.0], joints, slider_vel: [0.0; 4] }
    }
}

/// The command to the joint controllers: desired `q = [l_s, l_c]`.
pub type JointCommand = Joints;

/// What the plant's sensors report (§3.3): noisy pose and noisy realized joints. (The wire
/// sample the plant process publishes is `rcdpr_bridge::Measurement`, converted from this
/// at the edge, in the root package.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantMeasurement {
    /// Sim time the measurement is valid for, s.
    pub t: f64,
    /// Measured pose `ỹ = x_e + v`.
    pub pose: [f64; 3],
    /// Measured joints `q̃' = q' + v'`.
    pub joints: Joints,
}

/// Ground truth, for recording and judging a run (never seen by estimator or controller).
/// (Its wire sample is `rcdpr_bridge::Truth`.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantTruth {
    /// Sim time, s.
    pub t: f64,
    /// True state.
    pub state: PlantState,
    /// Cable tensions, N.
    pub tension: [f64; N_CABLES],
    /// Cable stiffness, N/m.
    pub stiffness: [f64; N_CABLES],
    /// Failure factor of each cable (1 intact, 0 failed).
    pub health: [f64; N_CABLES],
}

/// The simulated plant. Pure: time is passed in, noise comes from its own seeded ChaCha8
/// generator, so a run is reproducible from `(params, initial state, seed)`.
#[derive(Clone, Debug)]
pub struct Plant {
    robot: Robot,
    params: PlantParams,
    state: PlantState,
    rng: ChaCha8Rng,
    process_sigma: [f64; 6],
    pose_sigma: [f64; 3],
    joint_sigma: f64,
}

#[derive(Clone, Copy)]
struct Deriv {
    x: [f64; 6],
    ls: [f64; 4],
    vs: [f64; 4],
    lc: [f64; 4],
}

impl Plant {
    /// A plant starting in `initial`, with noise seeded by `seed`.
    pub fn new(robot: Robot, params: PlantParams, initial: PlantState, seed: u64) -> Self {
        let s = params.noise_scale;
        let process_sigma = params.noise.process_var.map(|v| s * v.sqrt());
        let pose_sigma = params.noise.pose_var.map(|v| s * v.sqrt());
        let joint_sigma = s * params.noise.joint_sigma_m;
        Self {
            robot,
            params,
            state: initial,
            rng: ChaCha8Rng::seed_from_u64(seed),
            process_sigma,
            pose_sigma,
            joint_sigma,
        }
    }

    /// Replaces the state (e.g. a predictor restarting from an estimate).
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
    }

    /// Current state.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// The shared robot model.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The plant parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// Adds a failure to the schedule while the plant runs: a cable placed by the path
    /// position it is reached at (`at_path_m`) fails from the tick that position is
    /// reached, so its onset `f.at_s` is that tick's time, not earlier than the plant's
    /// last integration. The same as having had `f` in [`PlantParams::failures`] from the
    /// start: the ramp is 1 up to its onset.
    pub fn add_failure(&mut self, f: CableFailure) {
        self.params.failures.push(f);
    }

    /// Failure factor of each cable at time `t`.
    pub fn health(&self, t: f64) -> [f64; N_CABLES] {
        let mut h = [1.0; N_CABLES];
        for f in &self.params.failures {
            h[f.cable.index()] *= f.factor(t);
        }
        h
    }

    /// Failure factor of each cable at time `t` when an outside source (an FMU's health
    /// inputs) also scales the stiffness: the failure ramp times `health_in`.
    pub fn health_with(&self, t: f64, health_in: &[f64; N_CABLES]) -> [f64; N_CABLES] {
        let mut h = self.health(t);
        for (h, s) in h.iter_mut().zip(health_in) {
            *h *= s;
        }
        h
    }

    /// Truth at time `t` for the current state.
    pub fn truth(&self, t: f64) -> PlantTruth {
        self.truth_with_health(t, &[1.0; N_CABLES])
    }

    /// [`Plant::truth`] with the failure ramp scaled by `health_in` (see
    /// [`Plant::integrate_with_health`]).
    pub fn truth_with_health(&self, t: f64, health_in: &[f64; N_CABLES]) -> PlantTruth {
        let health = self.health_with(t, health_in);
        let e = dynamics::eval(&self.robot, &self.state.x, &self.state.joints, &health);
        PlantTruth { t, state: self.state, tension: e.tau, stiffness: e.k, health }
    }

    /// A measurement of the current state, stamped `t` (draws measurement noise).
    pub fn measure(&mut self, t: f64) -> PlantMeasurement {
        let mut pose = [self.state.x[0], self.state.x[1], self.state.x[2]];
        for (p, s) in pose.iter_mut().zip(self.pose_sigma) {
            *p += s * self.normal();
        }
        let mut joints = self.state.joints;
        for v in joints.ls.iter_mut().chain(joints.lc.iter_mut()) {
            *v += self.joint_sigma * self.normal();
        }
        PlantMeasurement { t, pose, joints }
    }

    #[inline]
    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    fn deriv(
        &self,
        t: f64,
        x: &[f64; 6],
        j: &Joints,
        vs: &[f64; 4],
        cmd: &JointCommand,
        health_in: &[f64; N_CABLES],
    ) -> Deriv {
        let health = self.health_with(t, health_in);
        let xd = dynamics::f(&self.robot, x, j, &health);
        let sp = &self.params.slider;
        let lb = self.robot.geometry.rail_span_m;
        let ts = self.params.winch.settling_s;
        let mut d = Deriv { x: xd, ls: *vs, vs: [0.0; 4], lc: [0.0; 4] };
        for i in 0..N_CABLES {
            let target = cmd.ls[i].clamp(0.0, lb);
            d.vs[i] = (sp.gain_n_per_m * (target - j.ls[i]) - sp.damping_ns_per_m * vs[i]) / sp.mass_kg;
            let wtarget = cmd.lc[i].clamp(self.params.winch.min_m, self.params.winch.max_m);
            d.lc[i] = (wtarget - j.lc[i]) / ts;
        }
        d
    }

    /// Advance from `t` to `t + dt` holding `cmd`; returns the measurement and truth at
    /// `t + dt`.
    pub fn step(&mut self, t: f64, dt: f64, cmd: &JointCommand) -> (PlantMeasurement, PlantTruth) {
        self.integrate(t, dt, cmd);
        let t1 = t + dt;
        let m = self.measure(t1);
        (m, self.truth(t1))
    }

    /// Advance the state from `t` to `t + dt` (RK4, limits, process noise) without
    /// measuring.
    pub fn integrate(&mut self, t: f64, dt: f64, cmd: &JointCommand) {
        self.integrate_with_health(t, dt, cmd, &[1.0; N_CABLES]);
    }

    /// [`Plant::integrate`] with each cable's failure factor multiplied by `health_in`
    /// (1 intact → 0 failed), held over the step like the command. For a host that drives
    /// the cable health from outside (the FMU's health inputs) instead of, or on top of,
    /// the scheduled [`crate::CableFailure`] ramps; `[1.0; 4]` is exactly
    /// [`Plant::integrate`] (multiplying by one is exact).
    pub fn integrate_with_health(&mut self, t: f64, dt: f64, cmd: &JointCommand, health_in: &[f64; N_CABLES]) {
        let s0 = self.state;
        let stage = |s: &PlantState, d: &Deriv, h: f64| -> PlantState {
            let mut o = *s;
            for i in 0..6 {
                o.x[i] += h * d.x[i];
            }
            for i in 0..N_CABLES {
                o.joints.ls[i] += h * d.ls[i];
                o.slider_vel[i] += h * d.vs[i];
                o.joints.lc[i] += h * d.lc[i];
            }
            o
        };
        let k1 = self.deriv(t, &s0.x, &s0.joints, &s0.slider_vel, cmd, health_in);
        let s1 = stage(&s0, &k1, 0.5 * dt);
        let k2 = self.deriv(t + 0.5 * dt, &s1.x, &s1.joints, &s1.slider_vel, cmd, health_in);
        let s2 = stage(&s0, &k2, 0.5 * dt);
        let k3 = self.deriv(t + 0.5 * dt, &s2.x, &s2.joints, &s2.slider_vel, cmd, health_in);
        let s3 = stage(&s0, &k3, dt);
        let k4 = self.deriv(t + dt, &s3.x, &s3.joints, &s3.slider_vel, cmd, health_in);
        let w = dt / 6.0;
        let mut n = s0;
        for i in 0..6 {
            n.x[i] += w * (k1.x[i] + 2.0 * k2.x[i] + 2.0 * k3.x[i] + k4.x[i]);
        }
        let vmax = self.params.slider.max_speed_mps;
        let lb = self.robot.geometry.rail_span_m;
        for i in 0..N_CABLES {
            n.slider_vel[i] += w * (k1.vs[i] + 2.0 * k2.vs[i] + 2.0 * k3.vs[i] + k4.vs[i]);
            let dl = w * (k1.ls[i] + 2.0 * k2.ls[i] + 2.0 * k3.ls[i] + k4.ls[i]);
            n.joints.lc[i] += w * (k1.lc[i] + 2.0 * k2.lc[i] + 2.0 * k3.lc[i] + k4.lc[i]);
            // Screw actuator: speed limit, then hard stops at the rail ends.
            n.slider_vel[i] = n.slider_vel[i].clamp(-vmax, vmax);
            n.joints.ls[i] = s0.joints.ls[i] + dl.clamp(-vmax * dt, vmax * dt);
            if n.joints.ls[i] <= 0.0 {
                n.joints.ls[i] = 0.0;
                n.slider_vel[i] = n.slider_vel[i].max(0.0);
            } else if n.joints.ls[i] >= lb {
                n.joints.ls[i] = lb;
                n.slider_vel[i] = n.slider_vel[i].min(0.0);
            }
            n.joints.lc[i] = n.joints.lc[i].clamp(self.params.winch.min_m, self.params.winch.max_m);
        }
        // Euler–Maruyama increment of the additive process noise (eq. 7).
        let sq = dt.sqrt();
        for i in 0..6 {
            let s = self.process_sigma[i];
            if s > 0.0 {
                n.x[i] += s * sq * self.normal();
            }
        }
        self.state = n;
    }
}
