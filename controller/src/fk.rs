//! Forward kinematics (eq. 23–24): the steady-state pose for given joints is the minimum
//! of the cable potential energy `U = ½ Σ k_i ((l_p,i − l_c,i)⁺)²` over the pose
//! `(x, y, φ)`, with all tensions of the mode's cables positive at the solution.
//!
//! Stiffness model: `k_i = k0 / l_c,i` with the given payouts held fixed — the plant's
//! free-length model (docs/MODEL.md), so an FK pose is a true rest pose of the plant. The
//! positive part makes `U` the plant's energy also where a cable is slack during the
//! iteration (it is C¹); a slack cable at the solution is an error (eq. 24).
//!
//! Method: damped Newton with exact derivatives. `∇U = −Jw τ` (since `∂l_p/∂x = −Jwᵀ`),
//! and the Hessian is `−∂(Jw τ)/∂x`, obtained exactly by evaluating the plant's generic
//! wrench with [`Dual<3>`] pose coordinates. Where the Hessian is not positive definite a
//! multiple of the identity is added (Levenberg); steps are capped (5 cm, 0.5 rad) and an
//! Armijo backtracking line search keeps `U` decreasing. Converged when `|∇U| < tol`.

use nalgebra::{Matrix3, Vector3};
use rcdpr_plant::{
    Cable, CableSet, Dual, Joints, N_CABLES, Robot, Scalar, cable_geometry, stiffness, tensions, wrench,
};
use thiserror::Error;

/// Newton settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FkOptions {
    /// Convergence: `|∇U|` (N and N·m, Euclidean) below this.
    pub grad_tol: f64,
    /// Newton iterations at most.
    pub max_iterations: usize,
}

impl Default for FkOptions {
    /// `|∇U| < 1e-10` (an equilibrium error of ~1e-11 m at ~10 N/m cable stiffness), 60
    /// iterations (a few from a nearby start).
    fn default() -> Self {
        Self { grad_tol: 1e-10, max_iterations: 60 }
    }
}

/// An FK solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FkSolution {
    /// Rest pose `[x, y, φ]`.
    pub pose: [f64; 3],
    /// Tensions at the rest pose, N (0 outside the cable set).
    pub tau: [f64; N_CABLES],
    /// Prismatic lengths at the rest pose, m.
    pub lp: [f64; N_CABLES],
    /// `|∇U|` at the solution.
    pub grad_norm: f64,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Why FK has no answer.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum FkError {
    /// Newton did not reach the gradient tolerance.
    #[error("forward kinematics did not converge: |∇U| = {grad_norm:e} after {iterations} iterations")]
    NoConvergence {
        /// Iterations run.
        iterations: usize,
        /// Final `|∇U|`.
        grad_norm: f64,
    },
    /// A cable of the set is slack at the minimum (eq. 24 violated).
    #[error("forward kinematics: cable {cable:?} is slack at the minimum (l_p − l_c = {stretch_m:e} m)")]
    Slack {
        /// The slack cable.
        cable: Cable,
        /// `l_p − l_c`, m.
        stretch_m: f64,
    },
    /// Fewer than two cables, or a non-positive payout.
    #[error("forward kinematics needs at least two cables with positive payouts")]
    BadInput,
    /// The iteration produced NaN or infinity.
    #[error("forward kinematics produced a non-finite value")]
    NonFinite,
}

struct Local {
    u: f64,
    grad: Vector3<f64>,
    hess: Matrix3<f64>,
}

fn local(robot: &Robot, pose: &[f64; 3], q: &Joints, scale: &[f64; N_CABLES]) -> Local {
    let pd: [Dual<3>; 3] = core::array::from_fn(|i| Dual::var(pose[i], i));
    let ls = q.ls.map(Dual::<3>::cst);
    let lc = q.lc.map(Dual::<3>::cst);
    let cg = cable_geometry(&robot.geometry, &pd, &ls);
    let k = stiffness(robot.body.k0_n, &lc, scale);
    let tau = tensions(&cg.lp, &lc, &k);
    let w = wrench(&cg, &tau);
    let u = (0..N_CABLES)
        .map(|i| {
            let s = (cg.lp[i].re() - q.lc[i]).max(0.0);
            0.5 * k[i].re() * s * s
        })
        .sum();
    let grad = Vector3::new(-w[0].re, -w[1].re, -w[2].re);
    let h = Matrix3::from_fn(|r, c| -w[r].eps[c]);
    Local { u, grad, hess: 0.5 * (h + h.transpose()) }
}

fn energy(robot: &Robot, pose: &[f64; 3], q: &Joints, scale: &[f64; N_CABLES]) -> f64 {
    let cg = cable_geometry(&robot.geometry, pose, &q.ls);
    let k = stiffness(robot.body.k0_n, &q.lc, scale);
    (0..N_CABLES).map(|i| 0.5 * k[i] * (cg.lp[i] - q.lc[i]).max(0.0).powi(2)).sum()
}

/// Largest translation (m) and rotation (rad) of one Newton step.
const MAX_STEP: [f64; 2] = [0.05, 0.5];

/// The minimum-energy pose (eq. 23) of the cables in `cables` at joints `q`, by damped
/// Newton from `initial` (the current estimate); every cable of the set must be taut at
/// the solution (eq. 24).
pub fn forward_kinematics(
    robot: &Robot,
    q: &Joints,
    cables: CableSet,
    initial: &[f64; 3],
    opts: &FkOptions,
) -> Result<FkSolution, FkError> {
    if cables.len() < 2 || cables.iter().any(|c| q.lc[c.index()].is_nan() || q.lc[c.index()] <= 0.0) {
        return Err(FkError::BadInput);
    }
    let scale = cables.mask();
    let mut x = *initial;
    let mut it = 0;
    let mut loc = local(robot, &x, q, &scale);
    loop {
        let gn = loc.grad.norm();
        if !gn.is_finite() || !loc.u.is_finite() {
            return Err(FkError::NonFinite);
        }
        if gn < opts.grad_tol {
            break;
        }
        if it >= opts.max_iterations {
            return Err(FkError::NoConvergence { iterations: it, grad_norm: gn });
        }
        it += 1;
        let d = newton_direction(&loc);
        let mut d = d;
        let (tn, rn) = (d[0].hypot(d[1]), d[2].abs());
        let shrink = (MAX_STEP[0] / tn.max(1e-300)).min(MAX_STEP[1] / rn.max(1e-300)).min(1.0);
        d *= shrink;
        let slope = loc.grad.dot(&d);
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..40 {
            let xn = [x[0] + alpha * d[0], x[1] + alpha * d[1], x[2] + alpha * d[2]];
            let un = energy(robot, &xn, q, &scale);
            // Armijo, with room for rounding once the decrease is below U's precision.
            if un <= loc.u + 1e-4 * alpha * slope + 1e-14 * loc.u.abs() {
                accepted = Some(xn);
                break;
            }
            alpha *= 0.5;
        }
        let Some(xn) = accepted else {
            return Err(FkError::NoConvergence { iterations: it, grad_norm: gn });
        };
        let ln = local(robot, &xn, q, &scale);
        // Near the minimum U stops resolving progress; insist that a rounding-level
        // acceptance at least reduces the gradient.
        if ln.u > loc.u + 1e-4 * alpha * slope && ln.grad.norm() >= gn {
            return Err(FkError::NoConvergence { iterations: it, grad_norm: gn });
        }
        x = xn;
        loc = ln;
    }
    let cg = cable_geometry(&robot.geometry, &x, &q.ls);
    let k = stiffness(robot.body.k0_n, &q.lc, &scale);
    for c in cables.iter() {
        let stretch = cg.lp[c.index()] - q.lc[c.index()];
        if stretch.is_nan() || stretch <= 0.0 {
            return Err(FkError::Slack { cable: c, stretch_m: stretch });
        }
    }
    let tau = tensions(&cg.lp, &q.lc, &k);
    Ok(FkSolution { pose: x, tau, lp: cg.lp, grad_norm: loc.grad.norm(), iterations: it })
}

/// Newton direction `−(H + μI)⁻¹ g`, with the smallest `μ ≥ 0` (from a doubling sequence)
/// that makes `H + μI` positive definite; steepest descent if none does.
fn newton_direction(loc: &Local) -> Vector3<f64> {
    let hn = loc.hess.norm().max(1e-12);
    let mut mu = 0.0;
    for _ in 0..60 {
        let m = loc.hess + Matrix3::identity() * mu;
        if let Some(ch) = m.cholesky() {
            let d = -ch.solve(&loc.grad);
            if d.iter().all(|v| v.is_finite()) && d.dot(&loc.grad) < 0.0 {
                return d;
            }
        }
        mu = if mu == 0.0 { 1e-10 * hn } else { mu * 4.0 };
    }
    -loc.grad / hn
}
