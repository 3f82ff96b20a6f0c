//! The end-effector dynamics of eq. (3)/(5), written once and generic over the scalar:
//! `ẋ = f(x, q', s)` with `M ẍ_e + D ẋ_e = Jw(x_e, l'_s) τ`, `τ_i = k_i (lp_i − l'_c,i)⁺`
//! and the free-length stiffness `k_i = s_i k0 / l'_c,i` (docs/MODEL.md).
//!
//! The stiffness scale `s` is how each user states what it believes of the cables: the
//! plant passes its failure ramp (1 → 0 over `Δt_f`), an estimator mode or LQR model
//! passes 1 for healthy and 0 for failed cables (§3.3 "static parameters").

use crate::{CableGeometry, N_CABLES, Robot, Scalar, cable_geometry};

/// The joint vector `q = [l_s, l_c]`: slider coordinates and winch payouts (free lengths).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joints<T = f64> {
    /// Slider coordinates `l_s`, m, along each rail from its start.
    pub ls: [T; N_CABLES],
    /// Winch payouts `l_c` (free cable lengths), m.
    pub lc: [T; N_CABLES],
}

impl Joints<f64> {
    /// As one 8-vector `[l_s, l_c]`.
    pub fn to_array(&self) -> [f64; 8] {
        core::array::from_fn(|i| if i < 4 { self.ls[i] } else { self.lc[i - 4] })
    }
    /// From an 8-vector `[l_s, l_c]`.
    pub fn from_array(a: &[f64; 8]) -> Self {
        Self { ls: core::array::from_fn(|i| a[i]), lc: core::array::from_fn(|i| a[i + 4]) }
    }
}

/// Cable stiffness `k_i = s_i k0 / l_c,i` (free-length model, §3).
#[inline]
pub fn stiffness<T: Scalar>(k0: f64, lc: &[T; N_CABLES], scale: &[f64; N_CABLES]) -> [T; N_CABLES] {
    core::array::from_fn(|i| if scale[i] == 0.0 { T::cst(0.0) } else { T::cst(k0 * scale[i]) / lc[i] })
}

/// Cable tensions `τ_i = k_i (lp_i − l_c,i)` when positive, exactly 0 when slack.
#[inline]
pub fn tensions<T: Scalar>(lp: &[T; N_CABLES], lc: &[T; N_CABLES], k: &[T; N_CABLES]) -> [T; N_CABLES] {
    core::array::from_fn(|i| {
        let stretch = lp[i] - lc[i];
        if stretch.re() > 0.0 { k[i] * stretch } else { T::cst(0.0) }
    })
}

/// The wrench `Jw τ` on the end-effector.
#[inline]
pub fn wrench<T: Scalar>(cg: &CableGeometry<T>, tau: &[T; N_CABLES]) -> [T; 3] {
    let mut w = [T::cst(0.0); 3];
    for (i, t) in tau.iter().enumerate() {
        let col = cg.wrench_column(i);
        for r in 0..3 {
            w[r] += col[r] * *t;
        }
    }
    w
}

/// Everything the dynamics computed on the way to `ẋ`, for callers that need tensions.
#[derive(Clone, Copy, Debug)]
pub struct DynamicsEval<T> {
    /// `ẋ = [ẋ_e, ẍ_e]`.
    pub xdot: [T; 6],
    /// Tensions, N.
    pub tau: [T; N_CABLES],
    /// Stiffness, N/m.
    pub k: [T; N_CABLES],
    /// Prismatic lengths, m.
    pub lp: [T; N_CABLES],
}

/// `f(x, q, s)` of eq. (5) with the intermediate quantities.
#[inline]
pub fn eval<T: Scalar>(robot: &Robot, x: &[T; 6], q: &Joints<T>, scale: &[f64; N_CABLES]) -> DynamicsEval<T> {
    let pose = [x[0], x[1], x[2]];
    let cg = cable_geometry(&robot.geometry, &pose, &q.ls);
    let k = stiffness(robot.body.k0_n, &q.lc, scale);
    let tau = tensions(&cg.lp, &q.lc, &k);
    let w = wrench(&cg, &tau);
    let m = robot.mass_diag();
    let d = robot.body.damping;
    let xdot =
        [x[3], x[4], x[5], (w[0] - x[3] * d[0]) / m[0], (w[1] - x[4] * d[1]) / m[1], (w[2] - x[5] * d[2]) / m[2]];
    DynamicsEval { xdot, tau, k, lp: cg.lp }
}

/// `ẋ = f(x, q, s)` of eq. (5).
#[inline]
pub fn f<T: Scalar>(robot: &Robot, x: &[T; 6], q: &Joints<T>, scale: &[f64; N_CABLES]) -> [T; 6] {
    eval(robot, x, q, scale).xdot
}

/// Potential energy stored in the cables, `Σ ½ k_i ((lp_i − l_c,i)⁺)²`, with `k` held
/// fixed (free-length stiffness at the given payouts).
pub fn cable_energy(robot: &Robot, pose: &[f64; 3], q: &Joints, scale: &[f64; N_CABLES]) -> f64 {
    let cg = cable_geometry(&robot.geometry, pose, &q.ls);
    let k = stiffness(robot.body.k0_n, &q.lc, scale);
    (0..N_CABLES).map(|i| 0.5 * k[i] * (cg.lp[i] - q.lc[i]).max(0.0).powi(2)).sum()
}

/// Kinetic plus cable potential energy of state `x` at joints `q`.
pub fn mechanical_energy(robot: &Robot, x: &[f64; 6], q: &Joints, scale: &[f64; N_CABLES]) -> f64 {
    let m = robot.mass_diag();
    let kin: f64 = (0..3).map(|i| 0.5 * m[i] * x[3 + i] * x[3 + i]).sum();
    kin + cable_energy(robot, &[x[0], x[1], x[2]], q, scale)
}

/// Exact Jacobians of `f` at `(x, q)`: `∂f/∂x` (6×6) and `∂f/∂q` (6×8), by dual numbers.
///
/// `∂f/∂x` has the structure `[[0, I], [∂a/∂x_e, −M⁻¹D]]`; only `∂a/∂x_e` needs the dual
/// pass, seeded on the three pose coordinates.
pub fn jacobian_x(robot: &Robot, x: &[f64; 6], q: &Joints, scale: &[f64; N_CABLES]) -> [[f64; 6]; 6] {
    use crate::Dual;
    let xd: [Dual<3>; 6] = core::array::from_fn(|i| if i < 3 { Dual::var(x[i], i) } else { Dual::cst(x[i]) });
    let qd = Joints { ls: q.ls.map(Dual::cst), lc: q.lc.map(Dual::cst) };
    let fd = f(robot, &xd, &qd, scale);
    let m = robot.mass_diag();
    let d = robot.body.damping;
    let mut jac = [[0.0; 6]; 6];
    for i in 0..3 {
        jac[i][i + 3] = 1.0;
        for j in 0..3 {
            jac[3 + i][j] = fd[3 + i].eps[j];
        }
        jac[3 + i][3 + i] = -d[i] / m[i];
    }
    jac
}

/// `∂f/∂q` (6×8, columns `[l_s, l_c]`) by dual numbers; the first three rows are zero.
pub fn jacobian_q(robot: &Robot, x: &[f64; 6], q: &Joints, scale: &[f64; N_CABLES]) -> [[f64; 8]; 6] {
    use crate::Dual;
    let xd: [Dual<8>; 6] = x.map(Dual::cst);
    let qd = Joints {
        ls: core::array::from_fn(|i| Dual::var(q.ls[i], i)),
        lc: core::array::from_fn(|i| Dual::var(q.lc[i], 4 + i)),
    };
    let fd = f(robot, &xd, &qd, scale);
    core::array::from_fn(|r| fd[r].eps)
}
