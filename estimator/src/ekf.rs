//! One model-matched extended Kalman filter (§4.2): the propagation of eq. (11) and the
//! Joseph-form update of eq. (12) with the Gaussian log-likelihood of eq. (13), for the
//! six-state end-effector model with `H = [I3 0]` (the pose is measured directly).
//!
//! The functions are pure: they take the prior and return the posterior. The model
//! itself (`x⁻ = x + f Δt`, `Φ = I + F Δt`) comes from a [`crate::ModeBank`].

use nalgebra::{SMatrix, SVector};

/// Six-vector `[x, y, φ, ẋ, ẏ, φ̇]`.
pub type Vector6 = SVector<f64, 6>;
/// 6×6 matrix.
pub type Matrix6 = SMatrix<f64, 6, 6>;
/// Measurement-sized vector (pose).
pub type Vector3 = SVector<f64, 3>;
/// Measurement-sized matrix.
pub type Matrix3 = SMatrix<f64, 3, 3>;
/// Gain-shaped matrix.
pub type Matrix6x3 = SMatrix<f64, 6, 3>;

/// `ln 2π`.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// The Gaussian log-likelihood, posterior and innovation of one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Update {
    /// Posterior mean `x̂⁺`.
    pub x: Vector6,
    /// Posterior covariance `P⁺` (Joseph form, symmetrised).
    pub p: Matrix6,
    /// `ln p(ỹ | x̂⁻)` of eq. (13).
    pub log_likelihood: f64,
    /// Innovation `e⁻ = ỹ − H x̂⁻`.
    pub innovation: Vector3,
}

/// `(A + Aᵀ)/2`.
#[inline]
pub fn symmetrize(a: &Matrix6) -> Matrix6 {
    (a + a.transpose()) * 0.5
}

/// Covariance propagation of eq. (11): `P⁻ = Φ P⁺⁰ Φᵀ + Q_d` (symmetrised), where `Q_d` is
/// the per-step process covariance. Only the upper triangle of `(Φ P) Φᵀ` is computed and
/// mirrored, so the result is exactly symmetric.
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

/// Measurement update of eq. (12)–(13) with `H = [I3 0]`:
/// `E = H P⁻ Hᵀ + R`, `K = P⁻ Hᵀ E⁻¹`, `x̂⁺ = x̂⁻ + K e`, and the Joseph form
/// `P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ`, symmetrised.
///
/// Returns `None` if `E` is not positive definite (its Cholesky factorisation fails).
#[inline]
pub fn update(x: &Vector6, p: &Matrix6, z: &Vector3, r: &Matrix3) -> Option<Update> {
    let e = z - x.fixed_rows::<3>(0);
    let pht: Matrix6x3 = p.fixed_columns::<3>(0).into_owned();
    let s: Matrix3 = pht.fixed_rows::<3>(0) + r;
    let chol = s.cholesky()?;
    // K = P Hᵀ E⁻¹  ⇔  Kᵀ = E⁻¹ (P Hᵀ)ᵀ, E symmetric.
    let k: Matrix6x3 = chol.solve(&pht.transpose()).transpose();
    let x_post = x + k * e;
    // Joseph form with A = I − K H and H = [I3 0]: A P = P − K (H P), (A P) Aᵀ =
    // (A P) − (A P) Hᵀ Kᵀ, and K R Kᵀ — the same products as the dense form, without
    // multiplying by the identity and zero blocks of A; the upper triangle, mirrored (so
    // exactly symmetric).
    let hp = p.fixed_rows::<3>(0); // H P (3×6)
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
