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

/// The process-noise term of eq. (11) as [`predict_cov`] adds it: the upper triangle of
/// `(Q_d + Q_dᵀ)/2`, entry by entry `0.5 (Q_d,ij + Q_d,ji)`. The IMM computes it once per
/// step for all its modes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ProcessNoise {
    /// `sym[j][i]` for `i ≤ j` (column-major, like nalgebra's storage).
    sym: [[f64; 6]; 6],
    /// Whether some entry is `−0` — the one case where the structured product of
    /// [`predict_cov_with`] could differ from the dense one (in the sign of a zero), so it is
    /// not used.
    neg_zero: bool,
}

impl ProcessNoise {
    /// The term for the per-step covariance `Q Δt` (`Q_d,ij = Q_ij Δt`, as `Q * Δt` forms it).
    #[inline]
    pub(crate) fn new(q: &Matrix6, dt: f64) -> Self {
        let q = &q.data.0; // q[c][r] = Q_rc
        let mut sym = [[0.0; 6]; 6];
        let mut neg_zero = false;
        for j in 0..6 {
            for i in 0..j + 1 {
                let v = 0.5 * (q[j][i] * dt + q[i][j] * dt);
                neg_zero |= v == 0.0 && v.is_sign_negative();
                sym[j][i] = v;
            }
        }
        Self { sym, neg_zero }
    }
}

/// Covariance propagation of eq. (11): `P⁻ = Φ P⁺⁰ Φᵀ + Q_d` (symmetrised), where `Q_d` is
/// the per-step process covariance. Only the upper triangle of `(Φ P) Φᵀ` is computed and
/// mirrored, so the result is exactly symmetric.
///
/// When `Φ` has the structure of the Euler step of a second-order model,
/// `[[I, diag c], [A, diag d]]` (every robot mode's has), the identity and zero blocks are
/// not multiplied: each entry is the same sum of the same nonzero products in the same
/// order as the dense product, so the result is the same to the bit (a skipped term is a
/// `±0`, which changes a sum only in the sign of an exact zero, and the `+ Q_d` term that
/// ends every entry turns a `−0` into `+0` unless that term is itself `−0`, the case in
/// which the dense product is used).
#[inline]
pub fn predict_cov(phi: &Matrix6, p: &Matrix6, qd: &Matrix6) -> Matrix6 {
    predict_cov_with(phi, p, &ProcessNoise::new(qd, 1.0))
}

/// [`predict_cov`] with the noise term precomputed.
#[inline]
pub(crate) fn predict_cov_with(phi: &Matrix6, p: &Matrix6, qn: &ProcessNoise) -> Matrix6 {
    let f = &phi.data.0; // f[c][r] = Φ_rc
    let structured = !qn.neg_zero
        && (0..3).all(|c| {
            (0..3).all(|r| f[c][r] == if r == c { 1.0 } else { 0.0 })
                && (0..3).all(|r| r == c || (f[c + 3][r] == 0.0 && f[c + 3][r + 3] == 0.0))
        });
    if structured { predict_cov_kinematic(f, &p.data.0, qn) } else { predict_cov_dense(phi, p, qn) }
}

/// The dense `(Φ P) Φᵀ + Q_d`: nalgebra's product, then the upper triangle.
#[inline]
fn predict_cov_dense(phi: &Matrix6, p: &Matrix6, qn: &ProcessNoise) -> Matrix6 {
    let t = phi * p;
    let mut out = Matrix6::zeros();
    for i in 0..6 {
        for j in i..6 {
            let mut v = 0.0;
            for k in 0..6 {
                v += t[(i, k)] * phi[(j, k)];
            }
            let v = v + qn.sym[j][i];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// `(Φ P) Φᵀ + Q_d` for `Φ = [[I, diag c], [A, diag d]]` (checked by the caller), column-major
/// arrays `f[c][r] = Φ_rc`, `p[c][r] = P_rc`. The sums are those of the dense product
/// (nalgebra's `gemm` adds the terms `Φ_rk P_kc` for `k = 0, 1, …` in turn, and the loop
/// of [`predict_cov_dense`] the terms `T_ik Φ_jk`) with the zero terms left out.
#[inline]
fn predict_cov_kinematic(f: &[[f64; 6]; 6], p: &[[f64; 6]; 6], qn: &ProcessNoise) -> Matrix6 {
    let c: [f64; 3] = core::array::from_fn(|r| f[r + 3][r]);
    let d: [f64; 3] = core::array::from_fn(|r| f[r + 3][r + 3]);
    // T = Φ P, t[col][row].
    let mut t = [[0.0; 6]; 6];
    for col in 0..6 {
        let pc = &p[col];
        for r in 0..3 {
            t[col][r] = c[r] * pc[r + 3] + pc[r];
            t[col][r + 3] = d[r] * pc[r + 3] + (f[2][r + 3] * pc[2] + (f[1][r + 3] * pc[1] + f[0][r + 3] * pc[0]));
        }
    }
    // out_ij = Σ_k T_ik Φ_jk + Q_d term, j ≥ i, mirrored.
    let mut out = [[0.0; 6]; 6];
    for j in 0..6 {
        for i in 0..j + 1 {
            let v = if j < 3 {
                t[j][i] + t[j + 3][i] * c[j]
            } else {
                let a = j - 3;
                t[0][i] * f[0][j] + t[1][i] * f[1][j] + t[2][i] * f[2][j] + t[j][i] * d[a]
            };
            let v = v + qn.sym[j][i];
            out[j][i] = v;
            out[i][j] = v;
        }
    }
    Matrix6::from_data(nalgebra::ArrayStorage(out))
}

/// Whether each of the symmetric 6×6 matrices `m` (reading their lower triangles) is
/// positive definite: a Cholesky factorisation without square roots (`LDLᵀ`, the
/// columns kept unnormalised and each pivot's reciprocal taken once), accepting exactly
/// when every pivot is `> 0`. The matrices are factored side by side (every operation for
/// all of them before the next), so that the compiler packs them into vector lanes and
/// their divisions overlap; a matrix refused at some pivot is carried on with whatever
/// that gives, and ignored.
#[inline]
pub(crate) fn cholesky_accepts_all<const K: usize>(m: &[Matrix6; K]) -> [bool; K] {
    // l[c][r][lane]: column c of the unnormalised factor, u_rc = a_rc − Σ_k u_rk u_ck / d_k.
    let mut l: [[[f64; K]; 6]; 6] =
        core::array::from_fn(|c| core::array::from_fn(|r| core::array::from_fn(|n| m[n].data.0[c][r])));
    let mut rinv = [[0.0; K]; 6];
    let mut ok = [true; K];
    for j in 0..6 {
        for k in 0..j {
            let factor: [f64; K] = core::array::from_fn(|n| -l[k][j][n] * rinv[k][n]);
            for r in j..6 {
                for n in 0..K {
                    l[j][r][n] += factor[n] * l[k][r][n];
                }
            }
        }
        for n in 0..K {
            let diag = l[j][j][n];
            ok[n] &= diag > 0.0;
            rinv[j][n] = 1.0 / diag;
        }
    }
    ok
}

/// Measurement update of eq. (12)–(13) with `H = [I3 0]`:
/// `E = H P⁻ Hᵀ + R`, `K = P⁻ Hᵀ E⁻¹`, `x̂⁺ = x̂⁻ + K e`, and the Joseph form
/// `P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ`, symmetric by construction.
///
/// `H` only selects: `H P⁻ Hᵀ` is the top-left block `P₁₁` of `P⁻` and `P⁻ Hᵀ` its first
/// three columns `P₁`. `E = L Lᵀ` by Cholesky with each pivot's reciprocal taken once, so
/// the seven substitutions (`K`'s six rows and `E⁻¹ e`) multiply instead of dividing
/// (three divisions per update instead of 45), and `ln det E` is one logarithm of the
/// product of the pivots. (The adjugate `E⁻¹`, one division, was tried: it agreed with
/// filterpy 100× less closely than this.) With `A = I − KH`, `A P⁻ = P⁻ − K P₁ᵀ`, and the
/// Joseph form is exactly `A P⁻ + G Kᵀ` with the gain residual `G = K E − P₁`
/// (`(A P⁻) Hᵀ = P₁ − K P₁₁`, so `KR − (A P⁻) Hᵀ = K E − P₁`): the dense form's value
/// without multiplying by the identity and zero blocks of `H`; only the upper triangle is
/// computed and mirrored.
///
/// Returns `None` if `E` is not positive definite.
#[inline]
pub fn update(x: &Vector6, p: &Matrix6, z: &Vector3, r: &Matrix3) -> Option<Update> {
    let x = &x.data.0[0];
    let p = &p.data.0; // p[c][r] = P_rc
    let z = &z.data.0[0];
    let rm = &r.data.0; // rm[c][r] = R_rc
    let e = [z[0] - x[0], z[1] - x[1], z[2] - x[2]];
    // E = P₁₁ + R (symmetric: the lower triangle, as the dense form's Cholesky reads it).
    let s = |a: usize, b: usize| p[b][a] + rm[b][a];
    let (s00, s10, s20, s11, s21, s22) = (s(0, 0), s(1, 0), s(2, 0), s(1, 1), s(2, 1), s(2, 2));
    // E = L Lᵀ, each pivot's reciprocal taken once; a pivot not `> 0` (or NaN) refuses E,
    // as nalgebra's `Cholesky::new` does.
    let pivot = |v: f64| (v > 0.0).then_some(v);
    let l00 = pivot(s00)?.sqrt();
    let i0 = 1.0 / l00;
    let (l10, l20) = (s10 * i0, s20 * i0);
    let d1 = pivot(s11 - l10 * l10)?;
    let l11 = d1.sqrt();
    let i1 = 1.0 / l11;
    let l21 = (s21 - l10 * l20) * i1;
    let d2 = pivot(s22 - l20 * l20 - l21 * l21)?;
    let l22 = d2.sqrt();
    let i2 = 1.0 / l22;
    // E⁻¹ b by forward and back substitution.
    let solve = |b: [f64; 3]| {
        let y0 = b[0] * i0;
        let y1 = (b[1] - l10 * y0) * i1;
        let y2 = (b[2] - l20 * y0 - l21 * y1) * i2;
        let x2 = y2 * i2;
        let x1 = (y1 - l21 * x2) * i1;
        let x0 = (y0 - l10 * x1 - l20 * x2) * i0;
        [x0, x1, x2]
    };
    let em = [[s00, s10, s20], [s10, s11, s21], [s20, s21, s22]];
    // K = P₁ E⁻¹ and G = K E − P₁, row by row (k[i][c] = K_ic).
    let k: [[f64; 3]; 6] = core::array::from_fn(|i| solve([p[0][i], p[1][i], p[2][i]]));
    let g: [[f64; 3]; 6] = core::array::from_fn(|i| {
        core::array::from_fn(|c| k[i][0] * em[0][c] + k[i][1] * em[1][c] + k[i][2] * em[2][c] - p[c][i])
    });
    let x_post = Vector6::from_fn(|i, _| x[i] + (k[i][0] * e[0] + k[i][1] * e[1] + k[i][2] * e[2]));
    // P⁺ = P − K P₁ᵀ + G Kᵀ, upper triangle, mirrored.
    let mut pp = [[0.0; 6]; 6];
    for j in 0..6 {
        for i in 0..j + 1 {
            let kp = k[i][0] * p[j][0] + k[i][1] * p[j][1] + k[i][2] * p[j][2];
            let gk = g[i][0] * k[j][0] + g[i][1] * k[j][1] + g[i][2] * k[j][2];
            let v = (p[j][i] - kp) + gk;
            pp[j][i] = v;
            pp[i][j] = v;
        }
    }
    let u = solve(e);
    let maha = e[0] * u[0] + e[1] * u[1] + e[2] * u[2];
    let log_likelihood = -0.5 * (maha + (s00 * d1 * d2).ln() + 3.0 * LN_2PI);
    Some(Update {
        x: x_post,
        p: Matrix6::from_data(nalgebra::ArrayStorage(pp)),
        log_likelihood,
        innovation: Vector3::from(e),
    })
}
