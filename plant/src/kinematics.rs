//! Inverse kinematics (§3): prismatic cable lengths `lp`, unit vectors `u` from each
//! attachment point to its anchor, and the wrench matrix `Jw` (eq. 3), generic over the
//! scalar so that derivatives come from the same code.

use nalgebra::{Matrix3x4, Vector3};

use crate::{Geometry, N_CABLES, Scalar};

/// Cable geometry at one pose and slider configuration.
#[derive(Clone, Copy, Debug)]
pub struct CableGeometry<T> {
    /// Prismatic lengths `lp_i = |anchor_i − (p + R(φ) r_i)|`, m.
    pub lp: [T; N_CABLES],
    /// Unit vectors `u_i` from attachment point to anchor.
    pub u: [[T; 2]; N_CABLES],
    /// Attachment offsets `R(φ) r_i` in the world frame.
    pub arm: [[T; 2]; N_CABLES],
}

impl<T: Scalar> CableGeometry<T> {
    /// Column `i` of `Jw`: `[u_i ; (R(φ) r_i) × u_i]`, the wrench a unit tension applies.
    #[inline]
    pub fn wrench_column(&self, i: usize) -> [T; 3] {
        let (u, a) = (self.u[i], self.arm[i]);
        [u[0], u[1], a[0] * u[1] - a[1] * u[0]]
    }
}

/// Inverse kinematics at pose `[x, y, φ]` with slider coordinates `ls`.
#[inline]
pub fn cable_geometry<T: Scalar>(g: &Geometry, pose: &[T; 3], ls: &[T; N_CABLES]) -> CableGeometry<T> {
    let (c, s) = (pose[2].cos(), pose[2].sin());
    let mut out = CableGeometry { lp: [T::cst(0.0); 4], u: [[T::cst(0.0); 2]; 4], arm: [[T::cst(0.0); 2]; 4] };
    for i in 0..N_CABLES {
        let r = g.attachment(i);
        let arm = [c * r[0] - s * r[1], s * r[0] + c * r[1]];
        let anchor = g.anchor(i, ls[i]);
        let d = [anchor[0] - pose[0] - arm[0], anchor[1] - pose[1] - arm[1]];
        let l = (d[0] * d[0] + d[1] * d[1]).sqrt();
        out.lp[i] = l;
        out.u[i] = [d[0] / l, d[1] / l];
        out.arm[i] = arm;
    }
    out
}

/// The full 3×4 wrench matrix `Jw(x_e, l_s)` (columns in cable order).
pub fn wrench_matrix(g: &Geometry, pose: &[f64; 3], ls: &[f64; N_CABLES]) -> Matrix3x4<f64> {
    let cg = cable_geometry(g, pose, ls);
    Matrix3x4::from_fn(|r, c| cg.wrench_column(c)[r])
}

/// The wrench matrix restricted to the cables in `cables`: a 3×n matrix of their columns
/// in cable order.
pub fn wrench_matrix_of(
    g: &Geometry,
    pose: &[f64; 3],
    ls: &[f64; N_CABLES],
    cables: crate::CableSet,
) -> nalgebra::Matrix3xX<f64> {
    let full = wrench_matrix(g, pose, ls);
    let cols: Vec<Vector3<f64>> = cables.iter().map(|c| full.column(c.index()).into_owned()).collect();
    nalgebra::Matrix3xX::from_columns(&cols)
}
