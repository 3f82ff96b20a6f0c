//! The Interacting Multiple Model filter of §4.2, eqs. (9)–(15), generic over the bank of
//! mode models and the number of modes `K`.
//!
//! Conventions (docs/MODEL.md): Bar-Shalom's `a_ij` = P(mode j at k | mode i at k−1), rows sum
//! to 1; the mode-probability update multiplies each likelihood by the *predicted*
//! probability `c̄_j` (eq. 14 as printed uses the previous weight); likelihoods are kept
//! as logarithms and normalised by log-sum-exp, so a measurement far from every model
//! does not underflow to 0/0; weights are floored so a mode can come back. The step is
//! allocation-free (fixed-size arrays and matrices) and transactional: on error nothing
//! changes.

use nalgebra::Cholesky;

use crate::EstimatorError;
use crate::ekf::{self, Matrix3, Matrix6, Vector3, Vector6};

/// The motion models of the `K` modes: propagation of eq. (11) for one mode.
pub trait ModeBank<const K: usize> {
    /// The model input (for the robot: the measured joints `q̃'`).
    type Input: ?Sized;

    /// Refuse an input the models cannot use (called once per step, before anything
    /// else).
    fn check_input(&self, input: &Self::Input) -> Result<(), EstimatorError>;

    /// The prediction `x̂⁻ = φ(x̂⁺⁰, q')` and the transition matrix `Φ = ∂φ/∂x` of `mode`
    /// (eq. 11) over one step `dt`.
    fn propagate(&self, mode: usize, x: &Vector6, dt: f64, input: &Self::Input) -> (Vector6, Matrix6);
}

/// IMM parameters: the generic counterpart of [`crate::EstimatorConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImmParams<const K: usize> {
    /// Markov matrix `a_ij` (rows sum to 1).
    pub markov: [[f64; K]; K],
    /// Process-noise intensity `Q`: the per-step covariance is `Q Δt`.
    pub q: Matrix6,
    /// Measurement covariance `R`.
    pub r: Matrix3,
    /// Weight floor (0 = none).
    pub prob_floor: f64,
}

/// The IMM filter state: per-mode estimates and weights, and the combined estimate.
#[derive(Clone, Debug)]
pub struct Imm<B, const K: usize> {
    bank: B,
    params: ImmParams<K>,
    /// Posterior weights `w_k^j`.
    mu: [f64; K],
    /// Per-mode posteriors `x̂⁺ʲ`, `P⁺ʲ`.
    x: [Vector6; K],
    p: [Matrix6; K],
    /// Combined posterior of eq. (15).
    x_comb: Vector6,
    p_comb: Matrix6,
    /// Last step's log-likelihoods `ln p(ỹ | x̂⁻ʲ)` and predicted probabilities `c̄_j`.
    log_lik: [f64; K],
    cbar: [f64; K],
    /// Last step's innovations `e⁻ʲ = ỹ − H x̂⁻ʲ` (eq. 13).
    innov: [Vector3; K],
    /// Steps taken (the full check of the combined covariance runs every
    /// [`FULL_CHECK_EVERY`] steps).
    steps: u64,
}

/// The combined covariance gets a full Cholesky check every this many steps (and at the
/// first); every step gets the cheap checks ([`Imm::step`]).
pub const FULL_CHECK_EVERY: u64 = 64;

impl<B: ModeBank<K>, const K: usize> Imm<B, K> {
    /// A filter whose every mode starts at `(x0, p0)` with weights `mu0`.
    ///
    /// Checks that `x0` is finite, `p0` positive definite and `mu0` a probability vector
    /// (the parameters themselves are validated by the configuration layer).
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

    /// Restart every mode at `(x0, p0)` with weights `mu0`.
    pub fn reset(&mut self, x0: Vector6, p0: Matrix6, mu0: [f64; K]) -> Result<(), EstimatorError> {
        if let Some((index, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EstimatorError::NonFiniteState { index, value });
        }
        let p0 = ekf::symmetrize(&p0);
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

    /// One IMM cycle (eqs. 9–15) over `dt` with the pose measurement `z` and the model
    /// input. On error the filter is left unchanged.
    ///
    /// What it guarantees of the result, checked at a cost that does not show in a run:
    /// every mode's posterior `P⁺ʲ` is exactly symmetric (computed so) and positive definite
    /// (its Cholesky factorisation, every step, every mode); every mode's `x̂⁺ʲ`, the weights,
    /// `x̂⁺` and every entry of `P⁺` are finite, the weights ≥ 0 with sum 1 (±1e-9) and the
    /// diagonal of `P⁺` > 0 (every step). The combined `P⁺ = Σ w_j (P⁺ʲ + d dᵀ)` is then
    /// symmetric positive definite by construction (a convex combination of SPD matrices
    /// plus PSD terms, summed on the upper triangle and mirrored); a full Cholesky
    /// factorisation of it confirms this at the first step and every [`FULL_CHECK_EVERY`]
    /// steps. Any failure is an error, never a published NaN.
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
        let qn = ekf::ProcessNoise::new(&self.params.q, dt);

        // 1. Interaction and mixing, eqs. (9)–(10): c̄_j = Σ_i w_i a_ij, w_(i|j) = w_i a_ij / c̄_j.
        let mut cbar = [0.0; K];
        for (j, c) in cbar.iter_mut().enumerate() {
            *c = (0..K).map(|i| self.mu[i] * a[i][j]).sum();
        }
        // The modes are independent within a step, so each stage runs over all of them
        // before the next (the processor overlaps their long division and square-root
        // chains), and the first failure is reported afterwards, in the order the checks
        // would have met it mode after mode: the same error, and nothing changed.
        let mut x_pred = [Vector6::zeros(); K];
        let mut p_pred = [Matrix6::zeros(); K];
        let mut pred_finite = [true; K];
        let mixing = Mixing::new(&self.x, &self.p, &self.x_comb);
        for j in 0..K {
            // A mode nobody can enter (c̄_j = 0, only with a zero floor) gets weight 0
            // anyway; mix it from the current weights so its filter stays defined.
            let w: [f64; K] = if cbar[j] > 0.0 {
                let inv = 1.0 / cbar[j];
                core::array::from_fn(|i| self.mu[i] * a[i][j] * inv)
            } else {
                self.mu
            };
            let mut x0 = Vector6::zeros();
            for (xi, wi) in self.x.iter().zip(w) {
                x0 += xi * wi;
            }
            let p0 = mixing.spread(&w);

            // 2. Model-matched filtering, eqs. (11)–(13).
            let (xp, phi) = self.bank.propagate(j, &x0, dt, input);
            pred_finite[j] = all_finite(xp.as_slice()) & all_finite(phi.as_slice());
            x_pred[j] = xp;
            p_pred[j] = ekf::predict_cov_with(&phi, &p0, &qn);
        }
        let mut x_post = x_pred;
        let mut p_post = p_pred;
        let mut log_lik = [0.0; K];
        let mut innov = [Vector3::zeros(); K];
        let mut gain_ok = [true; K];
        for j in 0..K {
            match ekf::update(&x_pred[j], &p_pred[j], &z, &self.params.r) {
                Some(up) => {
                    x_post[j] = up.x;
                    p_post[j] = up.p;
                    log_lik[j] = up.log_likelihood;
                    innov[j] = up.innovation;
                }
                None => gain_ok[j] = false,
            }
        }
        let post_pd = ekf::cholesky_accepts_all(&p_post);
        for j in 0..K {
            if !pred_finite[j] {
                return Err(EstimatorError::NonFinitePrediction { mode: j });
            }
            if !gain_ok[j] {
                return Err(EstimatorError::NotPositiveDefinite { mode: j, what: "innovation covariance E" });
            }
            if !post_pd[j] {
                return Err(EstimatorError::NotPositiveDefinite { mode: j, what: "posterior covariance P+" });
            }
            if !all_finite(x_post[j].as_slice()) {
                return Err(EstimatorError::NonFinitePrediction { mode: j });
            }
        }

        // 3. Mode probability update, eq. (14) with the predicted probabilities, in logs.
        let ln_w: [f64; K] = core::array::from_fn(|j| log_lik[j] + cbar[j].ln());
        let mu = normalize_log(&ln_w, self.params.prob_floor);

        // 4. Combination, eq. (15).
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

    /// Combined estimate `x̂⁺` of eq. (15).
    pub fn x(&self) -> &Vector6 {
        &self.x_comb
    }
    /// Combined covariance `P⁺` of eq. (15).
    pub fn p(&self) -> &Matrix6 {
        &self.p_comb
    }
    /// Mode weights `w_k`.
    pub fn weights(&self) -> &[f64; K] {
        &self.mu
    }
    /// Mode `j`'s posterior mean `x̂⁺ʲ`.
    pub fn mode_x(&self, j: usize) -> &Vector6 {
        &self.x[j]
    }
    /// Mode `j`'s posterior covariance `P⁺ʲ`.
    pub fn mode_p(&self, j: usize) -> &Matrix6 {
        &self.p[j]
    }
    /// Last step's log-likelihoods `ln p(ỹ_k | x̂⁻ʲ)` (eq. 13).
    pub fn log_likelihoods(&self) -> &[f64; K] {
        &self.log_lik
    }
    /// Last step's predicted mode probabilities `c̄_j` (eq. 9).
    pub fn predicted_weights(&self) -> &[f64; K] {
        &self.cbar
    }
    /// Last step's innovations `e⁻ʲ = ỹ_k − H x̂⁻ʲ` (eq. 13).
    pub fn innovations(&self) -> &[Vector3; K] {
        &self.innov
    }
    /// Index of the most probable mode (the first on a tie).
    pub fn most_probable(&self) -> usize {
        let mut best = 0;
        for j in 1..K {
            if self.mu[j] > self.mu[best] {
                best = j;
            }
        }
        best
    }
    /// The mode models.
    pub fn bank(&self) -> &B {
        &self.bank
    }
    /// The parameters.
    pub fn params(&self) -> &ImmParams<K> {
        &self.params
    }
}

/// The cheap checks of a step's combined result (weights a distribution, `x̂⁺` and `P⁺`
/// finite, `diag P⁺ > 0`) and, when `full`, a Cholesky factorisation of `P⁺` ([`Imm::step`]).
#[inline]
fn check_combined<const K: usize>(mu: &[f64; K], xc: &Vector6, pc: &Matrix6, full: bool) -> Result<(), EstimatorError> {
    let sum: f64 = mu.iter().sum();
    if !all_finite(mu) || mu.iter().any(|w| *w < 0.0) || (sum - 1.0).abs() > 1e-9 {
        return Err(EstimatorError::NotPositiveDefinite { mode: K, what: "mode weights (not a distribution)" });
    }
    if let Some((index, &value)) = xc.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EstimatorError::NonFiniteEstimate { index, value });
    }
    if !all_finite(pc.as_slice()) || (0..6).any(|i| pc[(i, i)] <= 0.0) {
        return Err(EstimatorError::NotPositiveDefinite {
            mode: K,
            what: "combined covariance P+ (non-finite or diagonal ≤ 0)",
        });
    }
    if full && !ekf::cholesky_accepts_all(&[*pc])[0] {
        return Err(EstimatorError::NotPositiveDefinite { mode: K, what: "combined covariance P+" });
    }
    Ok(())
}

/// Whether every entry is finite (no early exit: a branch-free fold the compiler
/// vectorises).
#[inline]
fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// The mixing spreads of eq. (10), `P⁰ʲ = Σ_i w_(i|j) (P_i + (x_i − m_j)(x_i − m_j)ᵀ)`
/// for every mode `j`, as one product over the modes: about a common centre `c` (the
/// previous combined estimate, which every `x_i` is near), with `D_i = x_i − c` and
/// `δ_j = Σ_i w_(i|j) D_i = m_j − c`, `P⁰ʲ = Σ_i w_(i|j) M_i − δ_j δ_jᵀ` where
/// `M_i = P_i + D_i D_iᵀ` is computed once for all `j` — 21 multiply-adds per pair
/// `(i, j)` instead of 21 outer products about each `m_j`, and contiguous, so they
/// vectorise. The same value (`Σ_i w_(i|j) = 1`); the centre keeps the cancellation in
/// `− δ δᵀ` to the size of the modes' disagreement.
struct Mixing<const K: usize> {
    /// `D_i`.
    d: [[f64; 6]; K],
    /// `M_i`, the upper triangle packed column by column (`(a, b)`, `a ≤ b`).
    m: [[f64; 21]; K],
}

impl<const K: usize> Mixing<K> {
    #[inline]
    fn new(x: &[Vector6; K], p: &[Matrix6; K], c: &Vector6) -> Self {
        let c = &c.data.0[0];
        let d: [[f64; 6]; K] = core::array::from_fn(|i| core::array::from_fn(|a| x[i].data.0[0][a] - c[a]));
        let mut m = [[0.0; 21]; K];
        for i in 0..K {
            let (pi, di) = (&p[i].data.0, &d[i]);
            let mut e = 0;
            for b in 0..6 {
                for a in 0..b + 1 {
                    m[i][e] = pi[b][a] + di[a] * di[b];
                    e += 1;
                }
            }
        }
        Self { d, m }
    }

    /// `P⁰` for the mixing weights `w` (which sum to 1).
    #[inline]
    fn spread(&self, w: &[f64; K]) -> Matrix6 {
        let mut acc = [0.0; 21];
        for (mi, &wi) in self.m.iter().zip(w) {
            for (s, v) in acc.iter_mut().zip(mi) {
                *s += wi * v;
            }
        }
        let delta: [f64; 6] = core::array::from_fn(|a| (0..K).map(|i| w[i] * self.d[i][a]).sum());
        let mut out = [[0.0; 6]; 6];
        let mut e = 0;
        for b in 0..6 {
            for a in 0..b + 1 {
                let v = acc[e] - delta[a] * delta[b];
                out[b][a] = v;
                out[a][b] = v;
                e += 1;
            }
        }
        Matrix6::from_data(nalgebra::ArrayStorage(out))
    }
}

/// `Σ_i w_i (P_i + (x_i − m)(x_i − m)ᵀ)` over the modes with `w_i ≠ 0` — the spread of a
/// Gaussian mixture about `m` (eqs. 10 and 15). The `P_i` are symmetric, so only the upper
/// triangle is summed and mirrored: the same operations entry by entry as the dense sum,
/// in half the work, and the result exactly symmetric.
#[inline]
fn spread<const K: usize>(x: &[Vector6; K], p: &[Matrix6; K], w: &[f64; K], m: &Vector6) -> Matrix6 {
    let m = &m.data.0[0];
    let mut out = [[0.0; 6]; 6]; // out[b][a] = entry (a, b), column-major
    for ((xi, pi), &wi) in x.iter().zip(p).zip(w) {
        if wi != 0.0 {
            let (xi, pi) = (&xi.data.0[0], &pi.data.0);
            let d: [f64; 6] = core::array::from_fn(|a| xi[a] - m[a]);
            for b in 0..6 {
                for a in 0..b + 1 {
                    out[b][a] += (pi[b][a] + d[a] * d[b]) * wi;
                }
            }
        }
    }
    for b in 0..6 {
        for a in b + 1..6 {
            out[b][a] = out[a][b];
        }
    }
    Matrix6::from_data(nalgebra::ArrayStorage(out))
}

/// Weights from log-weights: `w_j = exp(ℓ_j − ln Σ exp ℓ_i)` (log-sum-exp), then each
/// floored at `floor` and the vector renormalised.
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
