//! Pose-quality indices of §5.2.1 on the translational (force) rows of `Jw`, the two
//! degrees of freedom the controller controls (orientation is not controlled, §5):
//!
//! - manipulability `λ = σ_min / σ_max` of the 2×m force rows (eq. 17), `0 ≤ λ ≤ 1`;
//! - wrench quality `κ` by the null-space recipe of §5.2.1 / eq. (18), implemented as
//!   written with `n = 2`: every combination of `n + 1 = 3` columns (the others dropped),
//!   the null vector of each 2×3 submatrix (unit length, as `null()` returns it), kept if
//!   all its elements have one sign (made positive), expanded with zeros for the dropped
//!   columns and summed into `z`; zeros of `z` dropped; `κ = min|z| / max|z|` if at least
//!   `n + 1` elements remain, else `κ = 0`. With three cables there is one combination,
//!   so `κ` is the min/max ratio of the single null vector (or 0).
//!
//! "One sign" ignores elements that are zero to rounding (|n_j| ≤ 1e-12 after
//! normalisation): at a symmetric pose with axis-aligned cables the null vectors have
//! exact zeros (e.g. `(1, 0, 1)/√2`), and the recipe must see them.
//!
//! **Two cables (our definition).** The recipe needs `m ≥ n + 1`; with two cables the
//! 2×2 force matrix has a null vector only when the cables are collinear, which rounding
//! makes a measure-zero event. We define `κ = max(0, −u₁·u₂)`: 1 exactly when the cables
//! are opposed (the 2×2 null vector `(1, 1)` is positive, the recipe's κ = 1), falling to
//! 0 when they are perpendicular or pull the same way. It is continuous, so eq. (19)'s
//! `v_max √κ` does not stall on rounding.

use rcdpr_plant::{CableSet, Geometry, N_CABLES, cable_geometry};

/// Elements of a unit null vector this small are zero for the sign test.
const ZERO_TOL: f64 = 1e-12;

/// The pair of indices of one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Indices {
    /// Wrench quality `κ` (eq. 18), in `[0, 1]`.
    pub kappa: f64,
    /// Manipulability `λ` (eq. 17), in `[0, 1]`.
    pub lambda: f64,
}

/// The force (translational) columns `u_i` of `Jw` for the cables in `cables`, in cable
/// order; the first `cables.len()` entries are used.
pub fn force_columns(g: &Geometry, pose: &[f64; 3], ls: &[f64; N_CABLES], cables: CableSet) -> ([[f64; 2]; 4], usize) {
    let cg = cable_geometry(g, pose, ls);
    let mut cols = [[0.0; 2]; 4];
    let mut n = 0;
    for c in cables.iter() {
        cols[n] = cg.u[c.index()];
        n += 1;
    }
    (cols, n)
}

/// `λ = σ_min/σ_max` of the 2×m matrix whose columns are `cols` (eq. 17); 0 for no column.
pub fn manipulability_of(cols: &[[f64; 2]]) -> f64 {
    // Singular values are the square roots of the eigenvalues of the 2×2 Gram matrix J Jᵀ.
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for u in cols {
        a += u[0] * u[0];
        b += u[0] * u[1];
        c += u[1] * u[1];
    }
    let half_tr = 0.5 * (a + c);
    let disc = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (e_max, e_min) = (half_tr + disc, (half_tr - disc).max(0.0));
    if e_max <= 0.0 { 0.0 } else { (e_min / e_max).sqrt().clamp(0.0, 1.0) }
}

/// The unit null vector of the 2×3 matrix `[a b c]` (cross product of its rows), or
/// `None` if its rank is below 2 (the null space is not a single direction).
fn null_vector_2x3(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Option<[f64; 3]> {
    let n = [b[0] * c[1] - c[0] * b[1], c[0] * a[1] - a[0] * c[1], a[0] * b[1] - b[0] * a[1]];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    let scale = a[0].hypot(a[1]) * b[0].hypot(b[1]) * c[0].hypot(c[1]);
    if len.is_nan() || len <= 1e-14 * scale.max(f64::MIN_POSITIVE) {
        return None;
    }
    Some([n[0] / len, n[1] / len, n[2] / len])
}

/// The null vector made non-negative if all its non-zero elements share one sign; tiny
/// elements are set to exactly 0.
fn one_signed(n: [f64; 3]) -> Option<[f64; 3]> {
    let n = n.map(|v| if v.abs() <= ZERO_TOL { 0.0 } else { v });
    if n.iter().all(|&v| v >= 0.0) {
        Some(n)
    } else if n.iter().all(|&v| v <= 0.0) {
        Some(n.map(|v| -v))
    } else {
        None
    }
}

/// Wrench quality `κ` (eq. 18) of the force columns `cols` by the §5.2.1 recipe with
/// `n = 2` (module docs; two cables: our continuous definition).
pub fn wrench_quality_of(cols: &[[f64; 2]]) -> f64 {
    let m = cols.len();
    match m {
        0 | 1 => 0.0,
        2 => {
            let (a, b) = (cols[0], cols[1]);
            let (na, nb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
            if na == 0.0 || nb == 0.0 { 0.0 } else { (-(a[0] * b[0] + a[1] * b[1]) / (na * nb)).clamp(0.0, 1.0) }
        }
        _ => {
            // Up to four cables on the stack, no allocation (this runs hundreds of times per
            // feedforward tick inside the slider search); more columns are still accepted.
            let mut on_stack = [0.0; N_CABLES];
            let mut on_heap = Vec::new();
            let z: &mut [f64] = if m <= N_CABLES {
                &mut on_stack[..m]
            } else {
                on_heap.resize(m, 0.0);
                &mut on_heap
            };
            for i in 0..m {
                for j in i + 1..m {
                    for k in j + 1..m {
                        if let Some(n) = null_vector_2x3(cols[i], cols[j], cols[k]).and_then(one_signed) {
                            z[i] += n[0];
                            z[j] += n[1];
                            z[k] += n[2];
                        }
                    }
                }
            }
            let kept = z.iter().filter(|&&v| v > ZERO_TOL);
            if kept.clone().count() < 3 {
                return 0.0;
            }
            let (lo, hi) = kept.fold((f64::INFINITY, 0.0_f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            lo / hi
        }
    }
}

/// `λ` (eq. 17) of the cables in `cables` at `pose` with sliders `ls`.
pub fn manipulability(g: &Geometry, pose: &[f64; 3], ls: &[f64; N_CABLES], cables: CableSet) -> f64 {
    let (cols, n) = force_columns(g, pose, ls, cables);
    manipulability_of(&cols[..n])
}

/// `κ` (eq. 18) of the cables in `cables` at `pose` with sliders `ls`.
pub fn wrench_quality(g: &Geometry, pose: &[f64; 3], ls: &[f64; N_CABLES], cables: CableSet) -> f64 {
    let (cols, n) = force_columns(g, pose, ls, cables);
    wrench_quality_of(&cols[..n])
}

/// Both indices at once (one inverse-kinematics evaluation).
pub fn indices(g: &Geometry, pose: &[f64; 3], ls: &[f64; N_CABLES], cables: CableSet) -> Indices {
    let (cols, n) = force_columns(g, pose, ls, cables);
    Indices { kappa: wrench_quality_of(&cols[..n]), lambda: manipulability_of(&cols[..n]) }
}
