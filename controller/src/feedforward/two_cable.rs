//! The two-cable modes' equilibrium (modes 6 and 7; module docs of
//! [`crate::feedforward`]): the target projected on the anchor line, the orientation that
//! aligns the attachment diagonal with it, the pair tension (base, confirmed, and lowered
//! where a winch would pay out too little) and the correction along the line.

use rcdpr_plant::{CableSet, Joints, N_CABLES, Robot, cable_geometry};

use super::consistency::{Settled, winches};
use super::{FeedforwardConfig, FeedforwardError, WinchModel};
use crate::fk::forward_kinematics;
use crate::redundancy::two_cable_line;

/// The largest tension whose winch set-point for prismatic length `lp` is a payout of at
/// least `min_payout`, N (both set-point models pay out less the higher the tension).
fn max_tension_for_payout(model: WinchModel, lp: f64, k0: f64, min_payout: f64) -> f64 {
    match model {
        WinchModel::Approximate => k0 * (1.0 - min_payout / lp),
        WinchModel::Exact => k0 * (lp / min_payout - 1.0),
    }
}

/// The pair tension of a two-cable mode that is not confirmed, N.
pub(super) fn base_pair_tension(cfg: &FeedforwardConfig) -> f64 {
    cfg.two_cable_tension_n.max(cfg.tension_min_n)
}

/// Steps 3–5 for an opposite pair: the target is `p_star` projected on the anchor line of
/// `ls0`, the orientation aligns the attachment diagonal with it, `tau_pair` on both.
#[allow(clippy::too_many_arguments)]
pub(super) fn settle_two_cables(
    robot: &Robot,
    cfg: &FeedforwardConfig,
    cables: CableSet,
    p_star: [f64; 2],
    phi: f64,
    ls0: &[f64; N_CABLES],
    offset: [f64; 2],
    lc_keep: &[f64; N_CABLES],
    tau_pair: f64,
) -> Result<(Settled, [f64; 2]), FeedforwardError> {
    let g = &robot.geometry;
    let k0 = robot.body.k0_n;
    let line = two_cable_line(g, ls0, cables, phi).ok_or(FeedforwardError::NoTwoCableLine)?;
    let d = line.direction;
    let rel = [p_star[0] - line.origin[0], p_star[1] - line.origin[1]];
    let s = rel[0] * d[0] + rel[1] * d[1];
    let p_line = [line.origin[0] + s * d[0], line.origin[1] + s * d[1]];
    // Only the along-line part of an offset is meaningful.
    let mut a = offset[0] * d[0] + offset[1] * d[1];
    let mut start = [p_line[0], p_line[1], line.phi];
    let mut best: Option<Settled> = None;
    let pose_at = |a: f64| [p_line[0] + a * d[0], p_line[1] + a * d[1], line.phi];
    let lp0 = cable_geometry(g, &pose_at(a), ls0).lp;
    let tau_pair = cables
        .iter()
        .map(|c| max_tension_for_payout(cfg.winch_model, lp0[c.index()], k0, cfg.two_cable_min_payout_m))
        .fold(tau_pair, f64::min)
        .max(cfg.tension_min_n);
    let tau: [f64; N_CABLES] = core::array::from_fn(|i| if cables.contains_index(i) { tau_pair } else { 0.0 });
    for _ in 0..cfg.consistency_max_iterations.max(1) {
        let lp = cable_geometry(g, &pose_at(a), ls0).lp;
        let lc_set = winches(cfg, k0, &lp, &tau);
        let lc = core::array::from_fn(|i| if cables.contains_index(i) { lc_set[i] } else { lc_keep[i] });
        let q = Joints { ls: *ls0, lc };
        let fk = forward_kinematics(robot, &q, cables, &start, &cfg.fk_options())?;
        let r = [p_line[0] - fk.pose[0], p_line[1] - fk.pose[1]];
        let residual = r[0].hypot(r[1]);
        let off = [a * d[0], a * d[1]];
        if best.as_ref().is_none_or(|b| residual < b.residual) {
            best = Some(Settled { q, fk, offset: off, residual });
        }
        if residual < cfg.consistency_tol_m {
            break;
        }
        a += r[0] * d[0] + r[1] * d[1];
        start = fk.pose;
    }
    Ok((best.expect("at least one pass"), p_line))
}
