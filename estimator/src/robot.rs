//! The cable-failure estimator proper: the seven-mode IMM over the robot's motion models
//! (§3.3, §4.1). Each mode runs the plant crate's dynamics `f` (eq. 5) with static
//! stiffness (failed cables `k = 0`, healthy ones `k0 / l̃'_c` from the *measured* payouts)
//! and the measured joints `q̃'` as input — no actuator dynamics. The Euler step of eq.
//! (7)/(11) gives `x̂⁻ = x̂ + f Δt` and `Φ = I + F Δt`, with `F = ∂f/∂x` exact from one
//! dual-number pass over the same code (only `∂a/∂x_e` is non-trivial).

use rcdpr_plant::{Joints, Mode, N_CABLES, N_MODES, Robot};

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
    ///
    /// `f` is the plant crate's [`rcdpr_plant::f`] operation for operation (so the same
    /// bits). `F` is written out rather than carried through the dual-number pass of the
    /// same code (which multiplies out every zero and unit of the seed gradients):
    /// `F = [[0, I], [∂a/∂x_e, −M⁻¹D]]` with, over the taut cables (`τ_i > 0`),
    /// `∂(Jw τ)/∂x_e = Σ_i (τ_i ∂c_i/∂x_e − k_i c_i c_iᵀ)`, where `c_i = (u_i, r_i × u_i)` is
    /// the wrench column (`∂l_i/∂x_e = −c_iᵀ`, so `∂τ_i/∂x_e = −k_i c_iᵀ`) and
    /// `∂u_i/∂x_e = (∂d_i/∂x_e + u_i c_iᵀ) / l_i` with `∂d_i/∂x_e = [−I₂ | (r_i,y, −r_i,x)]`
    /// (`r_i` the rotated attachment arm). The same derivative as the dual pass to
    /// rounding (`tests/imm_bitexact.rs` holds it to 1e-12 of the row's scale), in about
    /// a third of the operations.
    pub fn f_and_jacobian(&self, mode: usize, x: &Vector6, q: &Joints) -> (Vector6, Matrix6) {
        let (f, j) = self.f_and_accel_jacobian(mode, &x.data.0[0], q);
        let m = self.robot.mass_diag();
        let d = self.robot.body.damping;
        let mut jac = Matrix6::zeros();
        for i in 0..3 {
            jac[(i, i + 3)] = 1.0;
            for c in 0..3 {
                jac[(3 + i, c)] = j[i][c];
            }
            jac[(3 + i, 3 + i)] = -d[i] / m[i];
        }
        (Vector6::from(f), jac)
    }

    /// `f(x, q̃')` and `∂a/∂x_e` (`j[r][c] = ∂a_r/∂x_c`) of mode `mode` ([`Self::f_and_jacobian`]).
    #[inline]
    fn f_and_accel_jacobian(&self, mode: usize, x: &[f64; 6], q: &Joints) -> ([f64; 6], [[f64; 3]; 3]) {
        let g = &self.robot.geometry;
        let scale = &self.scales[mode];
        let k0 = self.robot.body.k0_n;
        let (sn, cs) = x[2].sin_cos();
        let mut w = [0.0; 3];
        let mut jw = [[0.0; 3]; 3]; // jw[r][c] = ∂w_r/∂x_c
        for i in 0..N_CABLES {
            let r = g.attachment(i);
            let arm = [cs * r[0] - sn * r[1], sn * r[0] + cs * r[1]];
            let anchor = g.anchor(i, q.ls[i]);
            let dv = [anchor[0] - x[0] - arm[0], anchor[1] - x[1] - arm[1]];
            let l = (dv[0] * dv[0] + dv[1] * dv[1]).sqrt();
            let il = 1.0 / l;
            let u = [dv[0] * il, dv[1] * il];
            let col = [u[0], u[1], arm[0] * u[1] - arm[1] * u[0]];
            let stretch = l - q.lc[i];
            if scale[i] == 0.0 || stretch.is_nan() || stretch <= 0.0 {
                // Slack or failed: no tension, no contribution (the dual pass adds zeros).
                continue;
            }
            let k = k0 * scale[i] * (1.0 / q.lc[i]);
            let tau = k * stretch;
            for (wr, cr) in w.iter_mut().zip(col) {
                *wr += cr * tau;
            }
            // ∂u/∂x_e, columns x, y, φ.
            let du = [
                [(u[0] * u[0] - 1.0) * il, (u[0] * u[1]) * il, (arm[1] + u[0] * col[2]) * il],
                [(u[0] * u[1]) * il, (u[1] * u[1] - 1.0) * il, (u[1] * col[2] - arm[0]) * il],
            ];
            // ∂(r × u)/∂x_e: r depends on φ only (∂r/∂φ = (−r_y, r_x)).
            let arm_dot_u = arm[0] * u[0] + arm[1] * u[1];
            let dc2 = [
                arm[0] * du[1][0] - arm[1] * du[0][0],
                arm[0] * du[1][1] - arm[1] * du[0][1],
                arm[0] * du[1][2] - arm[1] * du[0][2] - arm_dot_u,
            ];
            let dcol = [du[0], du[1], dc2];
            for rr in 0..3 {
                for c in 0..3 {
                    jw[rr][c] += tau * dcol[rr][c] - k * col[rr] * col[c];
                }
            }
        }
        let m = self.robot.mass_diag();
        let d = self.robot.body.damping;
        let f =
            [x[3], x[4], x[5], (w[0] - x[3] * d[0]) / m[0], (w[1] - x[4] * d[1]) / m[1], (w[2] - x[5] * d[2]) / m[2]];
        let im = m.map(|v| 1.0 / v);
        let j = core::array::from_fn(|rr| core::array::from_fn(|c| jw[rr][c] * im[rr]));
        (f, j)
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

    /// `x⁻ = x + f Δt` and `Φ = I + F Δt`, entry by entry as the matrix expressions
    /// compute them (the same bits), without forming `F`.
    #[inline]
    fn propagate(&self, mode: usize, x: &Vector6, dt: f64, q: &Joints) -> (Vector6, Matrix6) {
        let xa = &x.data.0[0];
        let (f, j) = self.f_and_accel_jacobian(mode, xa, q);
        let m = self.robot.mass_diag();
        let d = self.robot.body.damping;
        let mut phi = Matrix6::identity();
        for i in 0..3 {
            phi[(i, i + 3)] = 1.0 * dt;
            for c in 0..3 {
                phi[(3 + i, c)] = 0.0 + j[i][c] * dt;
            }
            phi[(3 + i, 3 + i)] = 1.0 + (-d[i] / m[i]) * dt;
        }
        (Vector6::from_fn(|i, _| xa[i] + f[i] * dt), phi)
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
