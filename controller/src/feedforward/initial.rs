//! Where every mode starts: mode 1's optimal rest configuration at the path start (which
//! the plant is started in) and each mode's own optimum at a pose, by a cold slider search
//! alternated with the consistency loop and the orientation the FK predicts.

use nalgebra::Matrix3;
use rcdpr_plant::{CableSet, Joints, Mode, MotionModel, N_CABLES, Robot};
use thiserror::Error;

use super::consistency::settle;
use super::two_cable::{base_pair_tension, settle_two_cables};
use super::{FeedforwardConfig, FeedforwardError};
use crate::redundancy::{optimal_sliders, two_cable_sliders};

/// Why a [`super::FeedforwardBank`] could not be built: a mode has no rest configuration
/// at the start pose.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("feedforward of mode {mode}: no initial configuration at the start pose: {source}")]
pub struct ModeInitError {
    /// Mode number 2..=7 (mode 1 starts from the caller's joints).
    pub mode: u8,
    /// Why [`mode_initial_configuration`] failed.
    pub source: FeedforwardError,
}

/// A mode's own optimal configuration at rest at `start`: sliders maximising κ·λ (a cold
/// search: grid then compass, from `ls_init` too), winches by the consistency loop, and
/// the exact FK rest pose; alternated with the orientation the FK predicts until both
/// settle. The force-only tensions leave a torque that turns the end-effector, and from a
/// poor orientation guess a cable can go slack on the way; the guesses
/// `φ_guess, φ_guess ± 0.3, ± 0.6, ± 0.9` rad are tried in turn.
pub fn mode_initial_configuration(
    robot: &Robot,
    cfg: &FeedforwardConfig,
    mode: Mode,
    start: [f64; 2],
    phi_guess: f64,
    ls_init: &[f64; N_CABLES],
) -> Result<([f64; 3], Joints), FeedforwardError> {
    let g = &robot.geometry;
    let cables = mode.healthy();
    let lc_keep = ls_init.map(|_| 0.3);
    if mode.motion_model() == MotionModel::TwoCables {
        let ls = two_cable_sliders(g, start, ls_init, cables).ok_or(FeedforwardError::NoTwoCableLine)?;
        let (s, _) =
            settle_two_cables(robot, cfg, cables, start, phi_guess, &ls, [0.0; 2], &lc_keep, base_pair_tension(cfg))?;
        return Ok((s.fk.pose, s.q));
    }
    let mut first_err = None;
    for dphi in [0.0, 0.3, -0.3, 0.6, -0.6, 0.9, -0.9] {
        match settle_from(robot, cfg, cables, start, phi_guess + dphi, ls_init, &lc_keep) {
            Ok(out) => return Ok(out),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    Err(first_err.expect("at least one guess"))
}

fn settle_from(
    robot: &Robot,
    cfg: &FeedforwardConfig,
    cables: CableSet,
    start: [f64; 2],
    phi_guess: f64,
    ls_init: &[f64; N_CABLES],
    lc_keep: &[f64; N_CABLES],
) -> Result<([f64; 3], Joints), FeedforwardError> {
    let g = &robot.geometry;
    let mut phi = phi_guess;
    let mut ls = *ls_init;
    let mut offset = [0.0; 2];
    let mut jac = -Matrix3::identity();
    let mut out: Option<([f64; 3], Joints, f64)> = None;
    for pass in 0..10 {
        let pose = [start[0], start[1], phi];
        let warm = optimal_sliders(g, &pose, &ls, cables, &cfg.slider_search);
        let opt = if pass == 0 {
            let mut cold_cfg = cfg.slider_search.clone();
            cold_cfg.max_evaluations += cold_cfg.grid_levels.pow(cables.len() as u32);
            let cold = crate::redundancy::optimal_sliders_cold(g, &pose, cables, &cold_cfg);
            if cold.objective > warm.objective { cold } else { warm }
        } else {
            warm
        };
        let moved = (0..N_CABLES).map(|i| (opt.ls[i] - ls[i]).abs()).fold(0.0, f64::max);
        ls = opt.ls;
        let s = match settle(robot, cfg, cables, start, phi, &ls, offset, lc_keep, &mut jac) {
            Ok((s, _)) => s,
            // A later pass failing keeps the last good configuration.
            Err(e) => match out {
                Some(_) => break,
                None => return Err(e),
            },
        };
        let dphi = (s.fk.pose[2] - phi).abs();
        phi = s.fk.pose[2];
        offset = s.offset;
        if out.as_ref().is_none_or(|o| s.residual <= o.2 || s.residual < cfg.consistency_tol_m) {
            out = Some((s.fk.pose, s.q, s.residual));
        }
        if pass > 0 && moved < 1e-9 && dphi < 1e-9 {
            break;
        }
    }
    let (pose, q, _) = out.expect("at least one pass");
    Ok((pose, q))
}

/// Mode 1's optimal configuration at rest at the path start: the pose `[x, y, φ]` (the
/// exact FK rest pose of the joints, within `consistency_tol_m` of `start`) and the
/// joints, so the plant can be started at rest there.
pub fn initial_configuration(
    robot: &Robot,
    cfg: &FeedforwardConfig,
    start: [f64; 2],
) -> Result<([f64; 3], Joints), FeedforwardError> {
    let mid = [0.5 * robot.geometry.rail_span_m; N_CABLES];
    let mode1 = Mode::new(1).expect("mode 1");
    // docs/MODEL.md: with equal payouts at the centre the end-effector rests near 0.6 rad.
    mode_initial_configuration(robot, cfg, mode1, start, 0.5, &mid)
}
