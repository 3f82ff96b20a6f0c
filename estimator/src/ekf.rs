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
/// the per-step process covariance.
#[inline]
pub fn predict_cov(phi: &Matrix6, p: &Matrix6, qd: &Matrix6) -> Matrix6 {
    symmetrize(&(phi * p * phi.transpose() + qd))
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
    let mut a = Matrix6::identity();
    {
        let mut a_k = a.fixed_columns_mut::<3>(0);
        a_k -= &k;
    }
    let p_post = symmetrize(&(a * p * a.transpose() + k * r * k.transpose()));
    let l = chol.l_dirty();
    let ln_det = 2.0 * (l[(0, 0)].ln() + l[(1, 1)].ln() + l[(2, 2)].ln());
    let maha = e.dot(&chol.solve(&e));
    let log_likelihood = -0.5 * (maha + ln_det + 3.0 * LN_2PI);
    Some(Update { x: x_post, p: p_post, log_likelihood, innovation: e })
}
