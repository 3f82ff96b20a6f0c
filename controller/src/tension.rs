//! Tension distribution (eq. 21) and winch set-points (eq. 22).
//!
//! **Eq. (21).** `min τᵀτ` s.t. `J_f τ = 0`, `τ ≥ τ_min`, where `J_f` is the 2×m force
//! part of `Jw` restricted to the mode's cables (orientation is not controlled, so the
//! torque row is not imposed: docs/MODEL.md). Solved with Clarabel as
//! `min ½ τᵀ(2I)τ` s.t. `[J_f; −I] τ + s = [0; −τ_min]`, `s ∈ {0}² × ℝ₊ᵐ`. The status is
//! checked; anything but `Solved`/`AlmostSolved` is a [`TensionError`].
//!
//! **Active-set polish (our addition).** The interior-point answer sits ~1e-9 off an
//! active bound. We take its active set (`τ_i < τ_min + 1e-6`), solve the equality
//! constrained problem with that set fixed in closed form,
//! `τ_F = J_Fᵀ (J_F J_Fᵀ)⁻¹ (−J_A τ_min)`, and keep it if it is a KKT point (free tensions
//! ≥ τ_min, multipliers of the active bounds ≥ 0) close to Clarabel's; otherwise
//! Clarabel's own solution and multipliers are returned.
//!
//! Multipliers follow `2τ = J_fᵀν + μ`, `μ ≥ 0`, `μ_i (τ_i − τ_min) = 0`.
//!
//! **Two cables.** `τ = τ_min` on both (the caller places them collinear, opposed).
//!
//! **Eq. (22).** As printed, `l_c = K_q l_p / (τ + K_q)` mixes a stiffness (N/m) with a
//! tension (N). With the controller's stiffness approximation `k = k0 / l_p` (§3.3) we
//! read it as solving `τ = K_q (l_p − l_c)`, `K_q = diag(k0 / l_p)`:
//! `l_c = l_p (1 − τ / k0)` ([`winch_setpoints_approx`]). Under the plant's own
//! free-length model `τ = (k0 / l_c)(l_p − l_c)` the exact inverse is
//! `l_c = k0 l_p / (τ + k0)` ([`winch_setpoints_exact`]) — which is the printed formula
//! with `K_q` read as `k0`. The approximation commands ≈ τ/(1 − τ/k0): 11 % more tension
//! at τ = τ_min.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT};
use nalgebra::{Matrix2, Vector2};
use rcdpr_plant::{CableSet, Geometry, N_CABLES};
use thiserror::Error;

use crate::indices::force_columns;

/// A solution of eq. (21), over the four cables (failed ones 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TensionSolution {
    /// Tensions `τ`, N (0 for cables outside the set).
    pub tau: [f64; N_CABLES],
    /// Multipliers `ν` of the two force rows (`2τ = J_fᵀν + μ`).
    pub nu: [f64; 2],
    /// Multipliers `μ ≥ 0` of the bounds `τ ≥ τ_min` (0 outside the set).
    pub mu: [f64; N_CABLES],
    /// Whether the active-set polish replaced Clarabel's iterate.
    pub polished: bool,
}

/// Why eq. (21) has no answer.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum TensionError {
    /// Clarabel did not return a solution (e.g. `PrimalInfeasible`: no positive tension
    /// set balances the force at this pose).
    #[error("tension QP not solved: Clarabel status {status}")]
    NotSolved {
        /// The solver status, as Clarabel names it.
        status: String,
    },
    /// Clarabel refused the problem data.
    #[error("tension QP setup failed: {0}")]
    Setup(String),
    /// Fewer than two cables, or more than four.
    #[error("tension distribution needs 2 to 4 cables, got {0}")]
    CableCount(usize),
    /// Non-finite geometry (e.g. an attachment on its anchor).
    #[error("tension QP data is not finite")]
    NonFinite,
}

/// Eq. (21) for the cables in `cables` at `pose` with sliders `ls`.
pub fn tension_distribution(
    g: &Geometry,
    pose: &[f64; 3],
    ls: &[f64; N_CABLES],
    cables: CableSet,
    tau_min: f64,
) -> Result<TensionSolution, TensionError> {
    let (cols, m) = force_columns(g, pose, ls, cables);
    let local = tension_distribution_of(&cols[..m], tau_min)?;
    let mut out = TensionSolution { tau: [0.0; 4], nu: local.nu, mu: [0.0; 4], polished: local.polished };
    for (k, c) in cables.iter().enumerate() {
        out.tau[c.index()] = local.tau[k];
        out.mu[c.index()] = local.mu[k];
    }
    Ok(out)
}

/// Eq. (21) on explicit force columns (the first `cols.len()` entries of the result's
/// arrays are used).
pub fn tension_distribution_of(cols: &[[f64; 2]], tau_min: f64) -> Result<TensionSolution, TensionError> {
    let m = cols.len();
    if !(2..=4).contains(&m) {
        return Err(TensionError::CableCount(m));
    }
    if !cols.iter().all(|c| c[0].is_finite() && c[1].is_finite()) || !tau_min.is_finite() {
        return Err(TensionError::NonFinite);
    }
    if m == 2 {
        let mut tau = [0.0; 4];
        tau[..2].fill(tau_min);
        return Ok(TensionSolution { tau, nu: [0.0; 2], mu: [0.0; 4], polished: false });
    }
    let raw = clarabel_solve(cols, tau_min)?;
    Ok(polish(cols, tau_min, &raw).unwrap_or(raw))
}

fn clarabel_solve(cols: &[[f64; 2]], tau_min: f64) -> Result<TensionSolution, TensionError> {
    let m = cols.len();
    // P = 2I (upper triangle), q = 0.
    let p = CscMatrix::new(m, m, (0..=m).collect(), (0..m).collect(), vec![2.0; m]);
    let q = vec![0.0; m];
    // A = [J_f; −I]: column j has J_f[0][j], J_f[1][j], −1 at row 2 + j.
    let mut colptr = Vec::with_capacity(m + 1);
    let mut rowval = Vec::with_capacity(3 * m);
    let mut nzval = Vec::with_capacity(3 * m);
    colptr.push(0);
    for (j, c) in cols.iter().enumerate() {
        rowval.extend_from_slice(&[0, 1, 2 + j]);
        nzval.extend_from_slice(&[c[0], c[1], -1.0]);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(2 + m, m, colptr, rowval, nzval);
    let mut b = vec![0.0; 2 + m];
    b[2..].fill(-tau_min);
    let cones = [ZeroConeT(2), NonnegativeConeT(m)];
    let settings = DefaultSettings { verbose: false, ..DefaultSettings::default() };
    let mut solver =
        DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| TensionError::Setup(e.to_string()))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return Err(TensionError::NotSolved { status: format!("{:?}", sol.status) });
    }
    // Clarabel's KKT: P x + Aᵀ z = 0, so 2τ = −J_fᵀ z_eq + z_ineq.
    let mut out = TensionSolution { tau: [0.0; 4], nu: [-sol.z[0], -sol.z[1]], mu: [0.0; 4], polished: false };
    for j in 0..m {
        out.tau[j] = sol.x[j];
        out.mu[j] = sol.z[2 + j].max(0.0);
    }
    if !out.tau.iter().all(|t| t.is_finite()) {
        return Err(TensionError::NonFinite);
    }
    Ok(out)
}

/// The KKT point of eq. (21) with the active set fixed to `active` (bit j: `τ_j = τ_min`),
/// if the free columns have rank 2: `τ_F = J_Fᵀ (J_F J_Fᵀ)⁻¹ r`, `r = −J_A τ_min`,
/// `ν = 2 (J_F J_Fᵀ)⁻¹ r`, `μ_A = 2τ_min − J_Aᵀ ν`, `μ_F = 0`. Feasibility (`τ_F ≥ τ_min`,
/// `μ_A ≥ 0`) is not checked here.
pub fn kkt_with_active_set(cols: &[[f64; 2]], tau_min: f64, active: u8) -> Option<TensionSolution> {
    let m = cols.len();
    let mut g = Matrix2::zeros();
    let mut r = Vector2::zeros();
    for (j, c) in cols.iter().enumerate() {
        let u = Vector2::new(c[0], c[1]);
        if active & (1 << j) != 0 {
            r -= u * tau_min;
        } else {
            g += u * u.transpose();
        }
    }
    let scale = g.norm().max(f64::MIN_POSITIVE);
    if g.determinant().abs() <= 1e-12 * scale * scale {
        return None;
    }
    let w = g.try_inverse()? * r; // (J_F J_Fᵀ)⁻¹ r
    let nu = 2.0 * w;
    let mut out = TensionSolution { tau: [0.0; 4], nu: [nu[0], nu[1]], mu: [0.0; 4], polished: true };
    for (j, c) in cols.iter().enumerate().take(m) {
        let u = Vector2::new(c[0], c[1]);
        if active & (1 << j) != 0 {
            out.tau[j] = tau_min;
            out.mu[j] = 2.0 * tau_min - u.dot(&nu);
        } else {
            out.tau[j] = u.dot(&w);
        }
    }
    Some(out)
}

fn polish(cols: &[[f64; 2]], tau_min: f64, raw: &TensionSolution) -> Option<TensionSolution> {
    let m = cols.len();
    let band = 1e-6 * tau_min.abs().max(1e-3);
    let active = (0..m).filter(|&j| raw.tau[j] < tau_min + band).fold(0u8, |acc, j| acc | (1 << j));
    let s = kkt_with_active_set(cols, tau_min, active)?;
    let tol = 1e-9 * tau_min.abs().max(1.0);
    let ok = (0..m).all(|j| {
        let is_active = active & (1 << j) != 0;
        (is_active && s.mu[j] >= -tol) || (!is_active && s.tau[j] >= tau_min - tol)
    }) && (0..m)
        .all(|j| (s.tau[j] - raw.tau[j]).abs() <= 1e-4 * raw.tau[j].abs().max(tau_min.abs()).max(1e-6));
    ok.then(|| {
        let mut s = s;
        for j in 0..m {
            s.mu[j] = s.mu[j].max(0.0);
        }
        s
    })
}

/// Eq. (22) with the controller's stiffness approximation `k = k0 / l_p` (§3.3):
/// `l_c = l_p (1 − τ / k0)`.
pub fn winch_setpoints_approx(lp: &[f64; N_CABLES], tau: &[f64; N_CABLES], k0: f64) -> [f64; N_CABLES] {
    core::array::from_fn(|i| lp[i] * (1.0 - tau[i] / k0))
}

/// The exact inverse of the free-length model `τ = (k0 / l_c)(l_p − l_c)`:
/// `l_c = k0 l_p / (τ + k0)` (eq. 22 as printed with `K_q = k0`).
pub fn winch_setpoints_exact(lp: &[f64; N_CABLES], tau: &[f64; N_CABLES], k0: f64) -> [f64; N_CABLES] {
    core::array::from_fn(|i| k0 * lp[i] / (tau[i] + k0))
}
