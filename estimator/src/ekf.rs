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

/// The lower Cholesky factor of a 3×3 matrix given by its lower triangle
/// `[s00, s10, s20, s11, s21, s22]`, computed as nalgebra's `Cholesky::new` computes it
/// (column by column, `s_rj − l_jk l_rk` for `k = 0, 1, …`, then `√` and division), so the
/// same bits; `None` exactly when nalgebra refuses (a pivot not `> 0`).
#[inline]
fn cholesky3(s: [f64; 6]) -> Option<[f64; 6]> {
    let [s00, s10, s20, s11, s21, s22] = s;
    let pivot = |v: f64| if v > 0.0 { Some(v.sqrt()) } else { None };
    let l00 = pivot(s00)?;
    let (l10, l20) = (s10 / l00, s20 / l00);
    let l11 = pivot(-l10 * l10 + s11)?;
    let l21 = (-l10 * l20 + s21) / l11;
    let l22 = pivot(-l21 * l21 + (-l20 * l20 + s22))?;
    Some([l00, l10, l20, l11, l21, l22])
}

/// Solves `L Lᵀ x = b` for one right-hand side, as nalgebra's `Cholesky::solve` does
/// (forward substitution by columns, back substitution by dot products accumulated from
/// `+0`), so the same bits.
#[inline]
fn cholesky3_solve(l: &[f64; 6], b: [f64; 3]) -> [f64; 3] {
    let [l00, l10, l20, l11, l21, l22] = *l;
    let y0 = b[0] / l00;
    let b1 = -y0 * l10 + b[1];
    let b2 = -y0 * l20 + b[2];
    let y1 = b1 / l11;
    let y2 = (-y1 * l21 + b2) / l22;
    let x2 = (y2 - 0.0) / l22;
    let x1 = (y1 - (0.0 + l21 * x2)) / l11;
    let x0 = (y0 - (0.0 + l10 * x1 + l20 * x2)) / l00;
    [x0, x1, x2]
}

/// Whether nalgebra's `Cholesky::new` accepts each of the symmetric 6×6 matrices `m`
/// (reading their lower triangles): the same factorisation, operation by operation, so
/// the same answer, without building the factors' matrix type. The matrices are factored
/// side by side (every operation for all of them before the next), so that their chains
/// of square roots and divisions overlap; a matrix refused at some pivot is carried on
/// with whatever that gives, and ignored.
#[inline]
pub(crate) fn cholesky_accepts_all<const K: usize>(m: &[Matrix6; K]) -> [bool; K] {
    // l[c][r][lane]
    let mut l: [[[f64; K]; 6]; 6] =
        core::array::from_fn(|c| core::array::from_fn(|r| core::array::from_fn(|n| m[n].data.0[c][r])));
    let mut ok = [true; K];
    for j in 0..6 {
        for k in 0..j {
            let factor: [f64; K] = core::array::from_fn(|n| -l[k][j][n]);
            for r in j..6 {
                for n in 0..K {
                    l[j][r][n] += factor[n] * l[k][r][n];
                }
            }
        }
        let mut denom = [0.0; K];
        for n in 0..K {
            let diag = l[j][j][n];
            ok[n] &= diag > 0.0;
            denom[n] = diag.sqrt();
        }
        for r in j + 1..6 {
            for n in 0..K {
                l[j][r][n] /= denom[n];
            }
        }
    }
    ok
}

/// Measurement update of eq. (12)–(13) with `H = [I3 0]`:
/// `E = H P⁻ Hᵀ + R`, `K = P⁻ Hᵀ E⁻¹`, `x̂⁺ = x̂⁻ + K e`, and the Joseph form
/// `P⁺ = (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ`, symmetrised.
///
/// `H` only selects: `H P⁻ Hᵀ` is the top-left block of `P⁻`, `P⁻ Hᵀ` its first three
/// columns, and with `A = I − K H`, `A P⁻ = P⁻ − K (H P⁻)` and `(A P⁻) Aᵀ = (A P⁻) −
/// (A P⁻) Hᵀ Kᵀ`: the products of the dense form without multiplying by the identity and
/// zero blocks. The small factorisations and products are written out in nalgebra's own
/// order of operations (its `Cholesky`, `solve`, `gemm` and `dot`), so the results are
/// those of the nalgebra expressions to the bit, without their temporaries; only the upper
/// triangle of `P⁺` is computed and mirrored (so exactly symmetric).
///
/// Returns `None` if `E` is not positive definite (its Cholesky factorisation fails).
#[inline]
pub fn update(x: &Vector6, p: &Matrix6, z: &Vector3, r: &Matrix3) -> Option<Update> {
    let x = &x.data.0[0];
    let p = &p.data.0; // p[c][r] = P_rc
    let z = &z.data.0[0];
    let rm = &r.data.0; // rm[c][r] = R_rc
    let e = [z[0] - x[0], z[1] - x[1], z[2] - x[2]];
    // E = H P Hᵀ + R, lower triangle.
    let s = |a: usize, b: usize| p[b][a] + rm[b][a];
    let l = cholesky3([s(0, 0), s(1, 0), s(2, 0), s(1, 1), s(2, 1), s(2, 2)])?;
    // Kᵀ = E⁻¹ (P Hᵀ)ᵀ, column by column: row `i` of K solves E k = (P_i0, P_i1, P_i2).
    let mut k = [[0.0; 3]; 6]; // k[i][c] = K_ic (row-major here)
    for (i, ki) in k.iter_mut().enumerate() {
        *ki = cholesky3_solve(&l, [p[0][i], p[1][i], p[2][i]]);
    }
    // x⁺ = x + K e.
    let x_post = Vector6::from_fn(|i, _| x[i] + (k[i][2] * e[2] + (k[i][1] * e[1] + k[i][0] * e[0])));
    // A P = P − K (H P); K R.
    let mut ap = [[0.0; 6]; 6]; // ap[c][r]
    for c in 0..6 {
        for i in 0..6 {
            ap[c][i] = p[c][i] - (k[i][2] * p[c][2] + (k[i][1] * p[c][1] + k[i][0] * p[c][0]));
        }
    }
    let kr: [[f64; 3]; 6] = core::array::from_fn(|i| {
        core::array::from_fn(|c| k[i][2] * rm[c][2] + (k[i][1] * rm[c][1] + k[i][0] * rm[c][0]))
    });
    // P⁺ = (A P) − (A P) Hᵀ Kᵀ + K R Kᵀ, upper triangle, mirrored.
    let mut pp = [[0.0; 6]; 6];
    for j in 0..6 {
        for i in 0..j + 1 {
            let mut v = ap[j][i];
            for c in 0..3 {
                v += kr[i][c] * k[j][c] - ap[c][i] * k[j][c];
            }
            pp[j][i] = v;
            pp[i][j] = v;
        }
    }
    let ln_det = 2.0 * (l[0].ln() + l[3].ln() + l[5].ln());
    let u = cholesky3_solve(&l, e);
    let maha = e[0] * u[0] + e[1] * u[1] + e[2] * u[2];
    let log_likelihood = -0.5 * (maha + ln_det + 3.0 * LN_2PI);
    Some(Update {
        x: x_post,
        p: Matrix6::from_data(nalgebra::ArrayStorage(pp)),
        log_likelihood,
        innovation: Vector3::from(e),
    })
}
