//! The seven-EKF IMM step as it was before issue 30's speed-up (commit 52fb231), frozen
//! here as the reference: `tests/imm_bitexact.rs` runs it beside the product step and
//! compares every output (to 1e-9 relative: the product step reorders the arithmetic), and
//! `benches/imm_step.rs` times the two in one run. Only
//! tests and benches compile this file; nothing in the product path uses it.
//!
//! It is the old code verbatim except for the plumbing needed to live outside the crate:
//! the generic filter is [`BaselineImm`] (same fields, same `step`), the robot's mode
//! models are [`BaselineRobotModes`] (the old `RobotModes::f_and_jacobian`/`propagate`).

#![allow(dead_code)]

use nalgebra::{Cholesky, SMatrix};
use rcdpr_estimator::ekf::{Matrix3, Matrix6, Vector3, Vector6};
use rcdpr_estimator::{EstimatorConfig, EstimatorError, ImmParams, ModeBank};
use rcdpr_plant::{Dual, Joints, Mode, N_CABLES, N_MODES, Robot, Scalar};

type Matrix6x3 = SMatrix<f64, 6, 3>;

const LN_2PI: f64 = 1.837_877_066_409_345_5;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    pub x: Vector6,
    pub p: Matrix6,
    pub log_likelihood: f64,
    pub innovation: Vector3,
}

#[inline]
pub fn symmetrize(a: &Matrix6) -> Matrix6 {
    (a + a.transpose()) * 0.5
}

#[inline]
pub fn predict_cov(phi: &Matrix6, p: &Matrix6, qd: &Matrix6) -> Matrix6 {
    let t = phi * p;
    let mut out = Matrix6::zeros();
    for i in 0..6 {
        for j in i..6 {
            let mut v = 0.0;
            for k in 0..6 {
                v += t[(i, k)] * phi[(j, k)];
            }
            let v = v + 0.5 * (qd[(i, j)] + qd[(j, i)]);
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

#[inline]
pub fn update(x: &Vector6, p: &Matrix6, z: &Vector3, r: &Matrix3) -> Option<Update> {
    let e = z - x.fixed_rows::<3>(0);
    let pht: Matrix6x3 = p.fixed_columns::<3>(0).into_owned();
    let s: Matrix3 = pht.fixed_rows::<3>(0) + r;
    let chol = s.cholesky()?;
    let k: Matrix6x3 = chol.solve(&pht.transpose()).transpose();
    let x_post = x + k * e;
    let hp = p.fixed_rows::<3>(0);
    let ap: Matrix6 = p - k * hp;
    let kr: Matrix6x3 = k * r;
    let mut p_post = Matrix6::zeros();
    for i in 0..6 {
        for j in i..6 {
            let mut v = ap[(i, j)];
            for c in 0..3 {
                v += kr[(i, c)] * k[(j, c)] - ap[(i, c)] * k[(j, c)];
            }
            p_post[(i, j)] = v;
            p_post[(j, i)] = v;
        }
    }
    let l = chol.l_dirty();
    let ln_det = 2.0 * (l[(0, 0)].ln() + l[(1, 1)].ln() + l[(2, 2)].ln());
    let maha = e.dot(&chol.solve(&e));
    let log_likelihood = -0.5 * (maha + ln_det + 3.0 * LN_2PI);
    Some(Update { x: x_post, p: p_post, log_likelihood, innovation: e })
}

pub const FULL_CHECK_EVERY: u64 = 64;

/// The old `Imm<B, K>`.
#[derive(Clone, Debug)]
pub struct BaselineImm<B, const K: usize> {
    bank: B,
    params: ImmParams<K>,
    mu: [f64; K],
    x: [Vector6; K],
    p: [Matrix6; K],
    x_comb: Vector6,
    p_comb: Matrix6,
    log_lik: [f64; K],
    cbar: [f64; K],
    innov: [Vector3; K],
    steps: u64,
}

impl<B: ModeBank<K>, const K: usize> BaselineImm<B, K> {
    pub fn new(bank: B, params: ImmParams<K>, x0: Vector6, p0: Matrix6, mu0: [f64; K]) -> Result<Self, EstimatorError> {
        let mut imm = Self {
            bank,
            params,
            mu: mu0,
            x: [x0; K],
            p: [p0; K],
            x_comb: x0,
            p_comb: p0,
            log_lik: [0.0; K],
            cbar: mu0,
            innov: [Vector3::zeros(); K],
            steps: 0,
        };
        imm.reset(x0, p0, mu0)?;
        Ok(imm)
    }

    pub fn reset(&mut self, x0: Vector6, p0: Matrix6, mu0: [f64; K]) -> Result<(), EstimatorError> {
        if let Some((index, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EstimatorError::NonFiniteState { index, value });
        }
        let p0 = symmetrize(&p0);
        if Cholesky::new(p0).is_none() {
            return Err(EstimatorError::NotPositiveDefinite { mode: K, what: "initial covariance P0" });
        }
        let s: f64 = mu0.iter().sum();
        if mu0.iter().any(|m| !(m.is_finite() && *m >= 0.0)) || !(s.is_finite() && s > 0.0) {
            return Err(EstimatorError::NotPositiveDefinite { mode: K, what: "initial weight vector" });
        }
        self.mu = mu0.map(|m| m / s);
        self.x = [x0; K];
        self.p = [p0; K];
        self.x_comb = x0;
        self.p_comb = p0;
        self.log_lik = [0.0; K];
        self.cbar = self.mu;
        self.innov = [Vector3::zeros(); K];
        self.steps = 0;
        Ok(())
    }

    pub fn step(&mut self, dt: f64, z: &[f64; 3], input: &B::Input) -> Result<(), EstimatorError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(EstimatorError::BadTimeStep(dt));
        }
        if let Some((index, &value)) = z.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EstimatorError::NonFiniteMeasurement { index, value });
        }
        self.bank.check_input(input)?;
        let a = &self.params.markov;
        let z = Vector3::from(*z);
        let qd = self.params.q * dt;

        let mut cbar = [0.0; K];
        for (j, c) in cbar.iter_mut().enumerate() {
            *c = (0..K).map(|i| self.mu[i] * a[i][j]).sum();
        }
        let mut x_post = [Vector6::zeros(); K];
        let mut p_post = [Matrix6::zeros(); K];
        let mut log_lik = [0.0; K];
        let mut innov = [Vector3::zeros(); K];
        for j in 0..K {
            let w: [f64; K] =
                if cbar[j] > 0.0 { core::array::from_fn(|i| self.mu[i] * a[i][j] / cbar[j]) } else { self.mu };
            let mut x0 = Vector6::zeros();
            for (xi, wi) in self.x.iter().zip(w) {
                x0 += xi * wi;
            }
            let p0 = spread(&self.x, &self.p, &w, &x0);

            let (x_pred, phi) = self.bank.propagate(j, &x0, dt, input);
            if x_pred.iter().chain(phi.iter()).any(|v| !v.is_finite()) {
                return Err(EstimatorError::NonFinitePrediction { mode: j });
            }
            let p_pred = predict_cov(&phi, &p0, &qd);
            let up = update(&x_pred, &p_pred, &z, &self.params.r)
                .ok_or(EstimatorError::NotPositiveDefinite { mode: j, what: "innovation covariance E" })?;
            if Cholesky::new(up.p).is_none() {
                return Err(EstimatorError::NotPositiveDefinite { mode: j, what: "posterior covariance P+" });
            }
            if !up.x.iter().fold(true, |ok, v| ok & v.is_finite()) {
                return Err(EstimatorError::NonFinitePrediction { mode: j });
            }
            x_post[j] = up.x;
            p_post[j] = up.p;
            log_lik[j] = up.log_likelihood;
            innov[j] = up.innovation;
        }

        let ln_w: [f64; K] = core::array::from_fn(|j| log_lik[j] + cbar[j].ln());
        let mu = normalize_log(&ln_w, self.params.prob_floor);

        let mut xc = Vector6::zeros();
        for j in 0..K {
            xc += x_post[j] * mu[j];
        }
        let pc = spread(&x_post, &p_post, &mu, &xc);
        check_combined(&mu, &xc, &pc, self.steps.is_multiple_of(FULL_CHECK_EVERY))?;

        self.steps += 1;
        self.mu = mu;
        self.x = x_post;
        self.p = p_post;
        self.x_comb = xc;
        self.p_comb = pc;
        self.log_lik = log_lik;
        self.cbar = cbar;
        self.innov = innov;
        Ok(())
    }

    pub fn x(&self) -> &Vector6 {
        &self.x_comb
    }
    pub fn p(&self) -> &Matrix6 {
        &self.p_comb
    }
    pub fn weights(&self) -> &[f64; K] {
        &self.mu
    }
    pub fn mode_x(&self, j: usize) -> &Vector6 {
        &self.x[j]
    }
    pub fn mode_p(&self, j: usize) -> &Matrix6 {
        &self.p[j]
    }
    pub fn log_likelihoods(&self) -> &[f64; K] {
        &self.log_lik
    }
    pub fn predicted_weights(&self) -> &[f64; K] {
        &self.cbar
    }
    pub fn innovations(&self) -> &[Vector3; K] {
        &self.innov
    }
}

#[inline]
fn check_combined<const K: usize>(mu: &[f64; K], xc: &Vector6, pc: &Matrix6, full: bool) -> Result<(), EstimatorError> {
    let finite = |v: &[f64]| v.iter().fold(true, |ok, x| ok & x.is_finite());
    let sum: f64 = mu.iter().sum();
    if !finite(mu) || mu.iter().any(|w| *w < 0.0) || (sum - 1.0).abs() > 1e-9 {
        return Err(EstimatorError::NotPositiveDefinite { mode: K, what: "mode weights (not a distribution)" });
    }
    if let Some((index, &value)) = xc.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EstimatorError::NonFiniteEstimate { index, value });
    }
    if !finite(pc.as_slice()) || (0..6).any(|i| pc[(i, i)] <= 0.0) {
        return Err(EstimatorError::NotPositiveDefinite {
            mode: K,
            what: "combined covariance P+ (non-finite or diagonal ≤ 0)",
        });
    }
    if full && Cholesky::new(*pc).is_none() {
        return Err(EstimatorError::NotPositiveDefinite { mode: K, what: "combined covariance P+" });
    }
    Ok(())
}

#[inline]
fn spread<const K: usize>(x: &[Vector6; K], p: &[Matrix6; K], w: &[f64; K], m: &Vector6) -> Matrix6 {
    let mut out = Matrix6::zeros();
    for ((xi, pi), &wi) in x.iter().zip(p).zip(w) {
        if wi != 0.0 {
            let d = xi - m;
            for a in 0..6 {
                for b in a..6 {
                    out[(a, b)] += (pi[(a, b)] + d[a] * d[b]) * wi;
                }
            }
        }
    }
    for a in 0..6 {
        for b in a + 1..6 {
            out[(b, a)] = out[(a, b)];
        }
    }
    out
}

pub fn normalize_log<const K: usize>(ln_w: &[f64; K], floor: f64) -> [f64; K] {
    let max = ln_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut w: [f64; K] = core::array::from_fn(|j| (ln_w[j] - max).exp());
    let s: f64 = w.iter().sum();
    for v in w.iter_mut() {
        *v = (*v / s).max(floor);
    }
    let s: f64 = w.iter().sum();
    w.map(|v| v / s)
}

/// The old `RobotModes`: `propagate` through `f_and_jacobian`, one `Dual<3>` pass of the
/// plant dynamics per mode.
#[derive(Clone, Debug)]
pub struct BaselineRobotModes {
    robot: Robot,
    scales: [[f64; N_CABLES]; N_MODES],
}

impl BaselineRobotModes {
    pub fn new(robot: Robot) -> Self {
        Self { robot, scales: Mode::ALL.map(|m| m.healthy().mask()) }
    }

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

impl ModeBank<N_MODES> for BaselineRobotModes {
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

/// The old `RobotImm::new`, minus the `Estimate` plumbing: the same parameters, `P_0`
/// and weights from a configuration.
pub fn baseline_robot_imm(
    robot: Robot,
    cfg: &EstimatorConfig,
    x0: [f64; 6],
) -> Result<BaselineImm<BaselineRobotModes, N_MODES>, EstimatorError> {
    cfg.check()?;
    let params = ImmParams {
        markov: cfg.markov,
        q: Matrix6::from_diagonal(&cfg.q.into()),
        r: Matrix3::from_diagonal(&cfg.r.into()),
        prob_floor: cfg.prob_floor,
    };
    let p0 = Matrix6::from_diagonal(&cfg.initial_cov.into());
    BaselineImm::new(BaselineRobotModes::new(robot), params, Vector6::from(x0), p0, cfg.initial_weights)
}
