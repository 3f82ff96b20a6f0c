//! The cable-failure estimator proper: the seven-mode IMM over the robot's motion models
//! (§3.3, §4.1). Each mode runs the plant crate's dynamics `f` (eq. 5) with static
//! stiffness (failed cables `k = 0`, healthy ones `k0 / l̃'_c` from the *measured* payouts)
//! and the measured joints `q̃'` as input — no actuator dynamics. The Euler step of eq.
//! (7)/(11) gives `x̂⁻ = x̂ + f Δt` and `Φ = I + F Δt`, with `F = ∂f/∂x` exact from one
//! dual-number pass over the same code (only `∂a/∂x_e` is non-trivial).

use rcdpr_plant::{Dual, Joints, Mode, N_CABLES, N_MODES, Robot, Scalar};

use crate::ekf::{Matrix3, Matrix6, Vector6};
use crate::imm::{Imm, ImmParams, ModeBank};
use crate::{EstimatorConfig, EstimatorError};

/// The seven mode models (§4.1) of one robot.
#[derive(Clone, Debug)]
pub struct RobotModes {
    robot: Robot,
    /// Stiffness scale of each mode: `mode.healthy().mask()`.
    scales: [[f64; N_CABLES]; N_MODES],
}

impl RobotModes {
    /// The bank for `robot`.
    pub fn new(robot: Robot) -> Self {
        Self { robot, scales: Mode::ALL.map(|m| m.healthy().mask()) }
    }

    /// The robot model.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// `f(x, q̃')` of mode `mode` and its exact Jacobian `F = ∂f/∂x` (eq. 6).
    pub fn f_and_jacobian(&self, mode: usize, x: &Vector6, q: &Joints) -> (Vector6, Matrix6) {
        let xd: [Dual<3>; 6] = core::array::from_fn(|i| if i < 3 { Dual::var(x[i], i) } else { Dual::cst(x[i]) });
        let qd = Joints { ls: q.ls.map(Dual::cst), lc: q.lc.map(Dual::cst) };
        let fd = rcdpr_plant::f(&self.robot, &xd, &qd, &self.scales[mode]);
        let m = self.robot.mass_diag();
        let d = self.robot.body.damping;
        let mut jac = Matrix6::zeros();
        for i in 0..3 {
            jac[(i, i + 3)] = 1.0;
            for j in 0..3 {
                jac[(3 + i, j)] = fd[3 + i].eps[j];
            }
            jac[(3 + i, 3 + i)] = -d[i] / m[i];
        }
        (Vector6::from_fn(|i, _| fd[i].re), jac)
    }
}

impl ModeBank<N_MODES> for RobotModes {
    type Input = Joints;

    fn check_input(&self, q: &Joints) -> Result<(), EstimatorError> {
        for (index, &value) in q.ls.iter().chain(q.lc.iter()).enumerate() {
            if !value.is_finite() || (index >= N_CABLES && value <= 0.0) {
                return Err(EstimatorError::BadJoints { index, value });
            }
        }
        Ok(())
    }

    #[inline]
    fn propagate(&self, mode: usize, x: &Vector6, dt: f64, q: &Joints) -> (Vector6, Matrix6) {
        let (f, jac) = self.f_and_jacobian(mode, x, q);
        (x + f * dt, Matrix6::identity() + jac * dt)
    }
}

/// What the estimator reports each step, as plain arrays (ready for the wire).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Combined state `x̂⁺` of eq. (15): `[x, y, φ, ẋ, ẏ, φ̇]`.
    pub x: [f64; 6],
    /// Combined covariance `P⁺` of eq. (15), row-major.
    pub p: [[f64; 6]; 6],
    /// Mode weights `w_k` (index = mode number − 1).
    pub weights: [f64; N_MODES],
    /// Each mode's posterior state `x̂⁺ʲ`.
    pub mode_x: [[f64; 6]; N_MODES],
    /// Each mode's log-likelihood `ln p(ỹ_k | x̂⁻ʲ)` of eq. (13) (0 before the first step).
    pub log_likelihood: [f64; N_MODES],
    /// The mode with the largest weight.
    pub most_probable: Mode,
}

/// The seven-mode cable-failure IMM of the robot.
#[derive(Clone, Debug)]
pub struct RobotImm {
    imm: Imm<RobotModes, N_MODES>,
    p0: Matrix6,
    mu0: [f64; N_MODES],
    estimate: Estimate,
}

impl RobotImm {
    /// A validated estimator for `robot` starting at `x0` with the configured `P_0` and
    /// initial weights.
    pub fn new(robot: Robot, cfg: &EstimatorConfig, x0: [f64; 6]) -> Result<Self, EstimatorError> {
        cfg.check()?;
        let params = ImmParams {
            markov: cfg.markov,
            q: Matrix6::from_diagonal(&cfg.q.into()),
            r: Matrix3::from_diagonal(&cfg.r.into()),
            prob_floor: cfg.prob_floor,
        };
        let p0 = Matrix6::from_diagonal(&cfg.initial_cov.into());
        let imm = Imm::new(RobotModes::new(robot), params, Vector6::from(x0), p0, cfg.initial_weights)?;
        let mut s = Self { imm, p0, mu0: cfg.initial_weights, estimate: Self::blank() };
        s.refresh();
        Ok(s)
    }

    fn blank() -> Estimate {
        Estimate {
            x: [0.0; 6],
            p: [[0.0; 6]; 6],
            weights: [0.0; N_MODES],
            mode_x: [[0.0; 6]; N_MODES],
            log_likelihood: [0.0; N_MODES],
            most_probable: Mode::ALL[0],
        }
    }

    fn refresh(&mut self) {
        let imm = &self.imm;
        let e = &mut self.estimate;
        e.x = (*imm.x()).into();
        let p = imm.p();
        e.p = core::array::from_fn(|r| core::array::from_fn(|c| p[(r, c)]));
        e.weights = *imm.weights();
        e.mode_x = core::array::from_fn(|j| (*imm.mode_x(j)).into());
        e.log_likelihood = *imm.log_likelihoods();
        e.most_probable = Mode::ALL[imm.most_probable()];
    }

    /// One estimator step over `dt` (s) with the measured pose `ỹ` and measured joints
    /// `q̃'` (eqs. 9–15). On error the estimator is left unchanged.
    pub fn step(&mut self, dt: f64, pose: &[f64; 3], joints: &Joints) -> Result<&Estimate, EstimatorError> {
        self.imm.step(dt, pose, joints)?;
        self.refresh();
        Ok(&self.estimate)
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &Estimate {
        &self.estimate
    }

    /// Restart at `x0` with the configured `P_0` and initial weights.
    pub fn reset(&mut self, x0: [f64; 6]) -> Result<(), EstimatorError> {
        self.imm.reset(Vector6::from(x0), self.p0, self.mu0)?;
        self.refresh();
        Ok(())
    }

    /// The underlying generic IMM (per-mode covariances, predicted weights, …).
    pub fn imm(&self) -> &Imm<RobotModes, N_MODES> {
        &self.imm
    }
}
