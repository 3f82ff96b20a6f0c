//! The IK–FK consistency correction for three or four cables (our addition; module docs
//! of [`crate::feedforward`]): steps 3–5 — tensions of eq. (21), winches of eq. (22), FK of
//! eq. (23)–(24) — repeated with the inverse-kinematics pose shifted by the FK residual
//! until the rest pose is at the target; and the winch set-points both loops use.

use nalgebra::{Matrix3, Vector3};
use rcdpr_plant::{CableSet, Joints, N_CABLES, Robot, cable_geometry};

use super::{FeedforwardConfig, FeedforwardError, WinchModel};
use crate::fk::{FkSolution, forward_kinematics};
use crate::tension::{tension_distribution, winch_setpoints_approx, winch_setpoints_exact};

/// What the consistency loop settled on.
pub(super) struct Settled {
    pub(super) q: Joints,
    pub(super) fk: FkSolution,
    pub(super) offset: [f64; 2],
    pub(super) residual: f64,
}

/// Winch set-points for tensions `tau` at the prismatic lengths `lp`.
pub(super) fn winches(
    cfg: &FeedforwardConfig,
    k0: f64,
    lp: &[f64; N_CABLES],
    tau: &[f64; N_CABLES],
) -> [f64; N_CABLES] {
    match cfg.winch_model {
        WinchModel::Approximate => winch_setpoints_approx(lp, tau, k0),
        WinchModel::Exact => winch_setpoints_exact(lp, tau, k0),
    }
}

/// Steps 3–5 with the IK–FK consistency correction, for three or four cables.
/// `lc_keep` supplies the payouts of cables outside the set.
#[allow(clippy::too_many_arguments)]
pub(super) fn settle(
    robot: &Robot,
    cfg: &FeedforwardConfig,
    cables: CableSet,
    p_star: [f64; 2],
    phi: f64,
    ls0: &[f64; N_CABLES],
    offset: [f64; 2],
    lc_keep: &[f64; N_CABLES],
    jac: &mut Matrix3<f64>,
) -> Result<(Settled, [f64; 2]), FeedforwardError> {
    let g = &robot.geometry;
    let k0 = robot.body.k0_n;
    let mut offset = offset;
    let mut phi_k = phi;
    let mut start = [p_star[0], p_star[1], phi];
    let mut best: Option<Settled> = None;
    let mut prev: Option<(Vector3<f64>, Vector3<f64>)> = None;
    for _ in 0..cfg.consistency_max_iterations.max(1) {
        let pose_cmd = [p_star[0] + offset[0], p_star[1] + offset[1], phi_k];
        let tau = tension_distribution(g, &pose_cmd, ls0, cables, cfg.tension_min_n + cfg.tension_margin_n)?.tau;
        let lp = cable_geometry(g, &pose_cmd, ls0).lp;
        let lc_set = winches(cfg, k0, &lp, &tau);
        let lc = core::array::from_fn(|i| if cables.contains_index(i) { lc_set[i] } else { lc_keep[i] });
        let q = Joints { ls: *ls0, lc };
        let fk = forward_kinematics(robot, &q, cables, &start, &cfg.fk_options())?;
        let r = [p_star[0] - fk.pose[0], p_star[1] - fk.pose[1]];
        let residual = r[0].hypot(r[1]);
        let done = residual < cfg.consistency_tol_m;
        if best.as_ref().is_none_or(|b| residual < b.residual) {
            best = Some(Settled { q, fk, offset, residual });
        }
        if done {
            break;
        }
        // Unknowns z = (offset, φ), residual F = (p* − p_FK, φ_FK − φ); the plain update
        // z += F is Broyden's method with the Jacobian estimate −I, refined by Broyden's
        // rank-one update from the second pass on (superlinear instead of linear).
        let z = Vector3::new(offset[0], offset[1], phi_k);
        let f = Vector3::new(r[0], r[1], fk.pose[2] - phi_k);
        if let Some((z_prev, f_prev)) = prev {
            let (dz, df) = (z - z_prev, f - f_prev);
            let dz2 = dz.norm_squared();
            if dz2 > 0.0 {
                *jac += (df - *jac * dz) * dz.transpose() / dz2;
            }
        }
        prev = Some((z, f));
        let plain = f;
        let step = jac.try_inverse().map(|ji| -(ji * f)).filter(|d| d.norm() <= 10.0 * plain.norm()).unwrap_or(plain);
        offset = [z[0] + step[0], z[1] + step[1]];
        phi_k = z[2] + step[2];
        start = fk.pose;
    }
    Ok((best.expect("at least one pass"), p_star))
}
