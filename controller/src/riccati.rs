//! The discrete algebraic Riccati equation (DARE) of the LQR (§5.4, eq. 26), solved by the
//! structure-preserving doubling algorithm (SDA), and the *discrete* gain of eq. (27).
//!
//! For `x_{k+1} = A x_k + B u_k` with cost `Σ x_kᵀ Q x_k + u_kᵀ R u_k` the stabilising
//! solution `X` of
//!
//! $$ X = AᵀXA − AᵀXB (R + BᵀXB)^{-1} BᵀXA + Q $$
//!
//! is the limit of `H_k` in the doubling recursion (NOTES.md, "Riccati"):
//! `A₀ = A`, `G₀ = B R⁻¹ Bᵀ`, `H₀ = Q`; `W = I + G_k H_k`;
//! `A_{k+1} = A_k W⁻¹ A_k`, `G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ`,
//! `H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k`. It converges quadratically (≈ 20 iterations where the
//! plain Riccati recursion needs thousands), uses only LU solves, and every iterate is
//! symmetrised so round-off cannot break the symmetry of `G` and `H`.
//!
//! Fixed-size nalgebra matrices (`N` states, `M` inputs) keep one solve allocation-free.

use nalgebra::{Const, DimMin, SMatrix};

/// Stopping rule of the doubling iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SdaOptions {
    /// Stop when `‖H_{k+1} − H_k‖_F ≤ tol · ‖H_{k+1}‖_F`.
    pub tol: f64,
    /// Give up after this many doublings (each one squares the convergence factor, so 60
    /// covers any closed-loop spectral radius not within ~1e-16 of 1).
    pub max_iter: usize,
}

impl Default for SdaOptions {
    fn default() -> Self {
        Self { tol: 1e-14, max_iter: 60 }
    }
}

/// Why a Riccati solve or a gain could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// An input or an iterate holds NaN or ±∞.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
    },
    /// `R` (or `R + BᵀXB` for the gain) is not symmetric positive definite.
    #[error("{what} is not positive definite")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// `W = I + G_k H_k` is singular: the pair is not stabilisable/detectable.
    #[error("I + G_k H_k is singular at doubling {iteration}")]
    SingularW {
        /// Doubling index `k`.
        iteration: usize,
    },
    /// The doubling did not settle within `max_iter` steps.
    #[error("no convergence after {iterations} doublings (relative change {change:e})")]
    NoConvergence {
        /// Doublings done.
        iterations: usize,
        /// Last relative change `‖H_{k+1} − H_k‖_F / ‖H_{k+1}‖_F`.
        change: f64,
    },
}

/// The stabilising DARE solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DareSolution<const N: usize> {
    /// `X` (symmetric, positive semi-definite).
    pub x: SMatrix<f64, N, N>,
    /// Doublings used.
    pub iterations: usize,
}

fn check_finite<const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
    what: &'static str,
) -> Result<(), RiccatiError> {
    if m.iter().all(|v| v.is_finite()) { Ok(()) } else { Err(RiccatiError::NonFinite { what }) }
}

#[inline]
fn symmetrise<const N: usize>(m: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

/// Solve the DARE for `(A, B, Q, R)` by the structure-preserving doubling algorithm.
///
/// `Q` must be symmetric positive semi-definite with `(A, Q^{1/2})` detectable, `R`
/// symmetric positive definite and `(A, B)` stabilisable; then the limit is the unique
/// stabilising solution. Violations surface as [`RiccatiError::SingularW`] or
/// [`RiccatiError::NoConvergence`], never as a panic.
pub fn solve_dare<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    opts: &SdaOptions,
) -> Result<DareSolution<N>, RiccatiError>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    check_finite(a, "A")?;
    check_finite(b, "B")?;
    check_finite(q, "Q")?;
    check_finite(r, "R")?;
    // G₀ = B R⁻¹ Bᵀ through a Cholesky solve (R is SPD).
    let r_chol = r.cholesky().ok_or(RiccatiError::NotPositiveDefinite { what: "R" })?;
    let r_inv_bt = r_chol.solve(&b.transpose());
    let mut g: SMatrix<f64, N, N> = b * r_inv_bt;
    symmetrise(&mut g);
    let mut h = *q;
    symmetrise(&mut h);
    let mut ak = *a;
    let eye = SMatrix::<f64, N, N>::identity();
    let mut change = f64::INFINITY;
    for k in 0..opts.max_iter {
        let w = eye + g * h;
        let lu = w.lu();
        let w_inv_a = lu.solve(&ak).ok_or(RiccatiError::SingularW { iteration: k })?;
        let w_inv_g = lu.solve(&g).ok_or(RiccatiError::SingularW { iteration: k })?;
        let a_t = ak.transpose();
        let mut h_next = h + a_t * h * w_inv_a;
        let mut g_next = g + ak * w_inv_g * a_t;
        let a_next = ak * w_inv_a;
        symmetrise(&mut h_next);
        symmetrise(&mut g_next);
        check_finite(&h_next, "H_k")?;
        check_finite(&g_next, "G_k")?;
        check_finite(&a_next, "A_k")?;
        let norm = h_next.norm();
        change = (h_next - h).norm() / norm.max(f64::MIN_POSITIVE);
        h = h_next;
        g = g_next;
        ak = a_next;
        if change <= opts.tol {
            return Ok(DareSolution { x: h, iterations: k + 1 });
        }
    }
    Err(RiccatiError::NoConvergence { iterations: opts.max_iter, change })
}

/// The discrete LQR gain of eq. (27), `K = (R + BᵀXB)⁻¹ BᵀXA`, so that `u = −K x`.
///
/// (Not the continuous-time `R⁻¹BᵀX`, which destabilises a sampled loop; NOTES.md.)
pub fn discrete_gain<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    r: &SMatrix<f64, M, M>,
    x: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, M, N>, RiccatiError> {
    let bt_x = b.transpose() * x;
    let s = r + bt_x * b;
    let chol = s.cholesky().ok_or(RiccatiError::NotPositiveDefinite { what: "R + BᵀXB" })?;
    let k = chol.solve(&(bt_x * a));
    check_finite(&k, "K")?;
    Ok(k)
}

/// Relative DARE residual `‖AᵀXA − X − AᵀXB (R + BᵀXB)⁻¹ BᵀXA + Q‖_F / ‖X‖_F`
/// (`∞` if `R + BᵀXB` is not positive definite).
pub fn dare_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    x: &SMatrix<f64, N, N>,
) -> f64 {
    let Ok(k) = discrete_gain(a, b, r, x) else {
        return f64::INFINITY;
    };
    let at_x = a.transpose() * x;
    // AᵀXB (R + BᵀXB)⁻¹ BᵀXA = AᵀXB K.
    let res = at_x * a - x - at_x * b * k + q;
    res.norm() / x.norm().max(f64::MIN_POSITIVE)
}

/// Spectral radius `ρ(M)` of a square matrix (largest eigenvalue modulus, via Schur; a
/// dynamic copy keeps the bounds simple, this is for checks, not the 50 Hz path).
pub fn spectral_radius<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    let d = nalgebra::DMatrix::from_column_slice(N, N, m.as_slice());
    d.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}
