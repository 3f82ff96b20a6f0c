//! One working mode's feedforward controller and its tick (steps 2–5 of the module docs of
//! [`crate::feedforward`]): the propagated slider state, the slider step of eq. (20), the
//! feasible target, and the operating point `(x0,n, q0,n)` it publishes; an infeasible
//! tick keeps the previous target, marked invalid.

use nalgebra::Matrix3;
use rcdpr_plant::{CableSet, Geometry, Joints, Mode, MotionModel, N_CABLES, Robot};
use thiserror::Error;

use super::FeedforwardConfig;
use super::consistency::{Settled, settle};
use super::two_cable::{base_pair_tension, settle_two_cables};
use crate::fk::FkError;
use crate::indices::{indices, wrench_quality};
use crate::redundancy::{optimal_sliders, threshold_sliders, two_cable_sliders};
use crate::tension::TensionError;

/// The output of one mode's feedforward: the operating point `(x0,n, q0,n)` (§5.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeTarget {
    /// The mode.
    pub mode: Mode,
    /// Sim time of the tick that produced it, s.
    pub t_s: f64,
    /// `x0,n`: the FK rest pose of `q0,n` and zero velocity.
    pub x0: [f64; 6],
    /// `q0,n = [l_s,0, l_c,0]` (failed cables: mode 1's values, see the module docs).
    pub q0: Joints,
    /// Tensions of the mode's cables at `(x0,n, q0,n)` under the plant's model, N.
    pub tension: [f64; N_CABLES],
    /// Wrench quality κ at `x0,n`.
    pub kappa: f64,
    /// Manipulability λ at `x0,n`.
    pub lambda: f64,
    /// The carrot target `p*` this tick aimed at, m.
    pub target: [f64; 2],
    /// `|p_FK − p_target|` after the consistency correction, m.
    pub residual_m: f64,
    /// False when this tick failed (QP infeasible, FK failed): the operating point is the
    /// previous one.
    pub valid: bool,
}

/// Why one mode's tick failed.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum FeedforwardError {
    /// Eq. (21) has no solution at the commanded pose.
    #[error("tension distribution: {0}")]
    Tension(#[from] TensionError),
    /// The forward kinematics failed.
    #[error("forward kinematics: {0}")]
    Fk(#[from] FkError),
    /// Two cables: no anchor line through the target reaches both rails.
    #[error("two-cable mode: no anchor line through the target reaches both rails")]
    NoTwoCableLine,
}

/// One working mode's feedforward controller: its own desired joints `q0,n`, propagated
/// as if it were the only mode (§5.3).
#[derive(Clone, Debug)]
pub struct ModeFeedforward {
    pub(super) mode: Mode,
    pub(super) cables: CableSet,
    /// `l_s,0`.
    ls0: [f64; N_CABLES],
    /// Orientation of the last FK pose.
    phi: f64,
    /// Warm start of the consistency correction, `p_cmd − p*`.
    offset: [f64; 2],
    /// Broyden estimate of the consistency residual's Jacobian, kept across ticks.
    jac: Matrix3<f64>,
    target: ModeTarget,
    last_error: Option<FeedforwardError>,
    /// Two cables: the pair tension of the next tick, N (0 until raised: the base
    /// `two_cable_tension_n` applies).
    pub(super) pair_tension: f64,
}

impl ModeFeedforward {
    /// A mode whose state is `(pose, joints)`; its target is that point, marked invalid
    /// until a tick computes it.
    pub fn new(mode: Mode, pose: [f64; 3], joints: Joints) -> Self {
        let target = ModeTarget {
            mode,
            t_s: 0.0,
            x0: [pose[0], pose[1], pose[2], 0.0, 0.0, 0.0],
            q0: joints,
            tension: [0.0; N_CABLES],
            kappa: 0.0,
            lambda: 0.0,
            target: [pose[0], pose[1]],
            residual_m: 0.0,
            valid: false,
        };
        Self {
            mode,
            cables: mode.healthy(),
            ls0: joints.ls,
            phi: pose[2],
            offset: [0.0; 2],
            jac: -Matrix3::identity(),
            target,
            last_error: None,
            pair_tension: 0.0,
        }
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The latest target (the previous one if the last tick failed).
    pub fn target(&self) -> &ModeTarget {
        &self.target
    }

    /// Why the last tick failed, if it did.
    pub fn last_error(&self) -> Option<&FeedforwardError> {
        self.last_error.as_ref()
    }

    /// The propagated slider state `l_s,0`.
    pub fn sliders(&self) -> &[f64; N_CABLES] {
        &self.ls0
    }

    /// Start the next slider step from `ls` (the sliders commanded to the robot) for this
    /// mode's cables ([`SliderOrigin::Applied`](super::SliderOrigin::Applied)).
    pub fn rebase_sliders(&mut self, ls: &[f64; N_CABLES]) {
        for i in 0..N_CABLES {
            if self.cables.contains_index(i) && ls[i].is_finite() {
                self.ls0[i] = ls[i];
            }
        }
    }

    /// One tick toward the carrot target `p_star` with slider travel at most
    /// `max_slider_step_m` (= `v_s,max Δt_ff`). On error the previous target is kept
    /// (marked invalid) and the error returned.
    pub fn step(
        &mut self,
        robot: &Robot,
        cfg: &FeedforwardConfig,
        t: f64,
        p_star: [f64; 2],
        max_slider_step_m: f64,
    ) -> Result<&ModeTarget, &FeedforwardError> {
        let result = if self.mode.motion_model() == MotionModel::TwoCables {
            self.step_two_cables(robot, cfg, p_star, max_slider_step_m)
        } else {
            let pose = [p_star[0], p_star[1], self.phi];
            let opt = optimal_sliders(&robot.geometry, &pose, &self.ls0, self.cables, &cfg.slider_search);
            self.ls0 = threshold_sliders(&self.ls0, &opt.ls, max_slider_step_m, self.cables);
            let p_feasible =
                nearest_feasible(&robot.geometry, p_star, self.phi, &self.ls0, self.cables, cfg.feasible_kappa_min);
            settle(
                robot,
                cfg,
                self.cables,
                p_feasible,
                self.phi,
                &self.ls0,
                self.offset,
                &self.target.q0.lc,
                &mut self.jac,
            )
        };
        match result {
            Ok((s, commanded)) => {
                self.phi = s.fk.pose[2];
                self.offset = s.offset;
                let ix = indices(&robot.geometry, &s.fk.pose, &self.ls0, self.cables);
                self.target = ModeTarget {
                    mode: self.mode,
                    t_s: t,
                    x0: [s.fk.pose[0], s.fk.pose[1], s.fk.pose[2], 0.0, 0.0, 0.0],
                    q0: s.q,
                    tension: s.fk.tau,
                    kappa: ix.kappa,
                    lambda: ix.lambda,
                    target: commanded,
                    residual_m: s.residual,
                    valid: true,
                };
                self.last_error = None;
                Ok(&self.target)
            }
            Err(e) => {
                self.offset = [0.0; 2];
                self.jac = -Matrix3::identity();
                self.target.valid = false;
                self.target.t_s = t;
                Err(&*self.last_error.insert(e))
            }
        }
    }

    fn step_two_cables(
        &mut self,
        robot: &Robot,
        cfg: &FeedforwardConfig,
        p_star: [f64; 2],
        max_slider_step_m: f64,
    ) -> Result<(Settled, [f64; 2]), FeedforwardError> {
        let g = &robot.geometry;
        let ls_star = two_cable_sliders(g, p_star, &self.ls0, self.cables).ok_or(FeedforwardError::NoTwoCableLine)?;
        self.ls0 = threshold_sliders(&self.ls0, &ls_star, max_slider_step_m, self.cables);
        let tau_pair = self.pair_tension.max(base_pair_tension(cfg));
        settle_two_cables(
            robot,
            cfg,
            self.cables,
            p_star,
            self.phi,
            &self.ls0,
            self.offset,
            &self.target.q0.lc,
            tau_pair,
        )
    }
}

/// The point nearest `p` (on rings of 2 mm pitch out to 15 cm, 24 directions each) where
/// the wrench quality at the sliders `ls` is at least `kappa_min`; `p` itself if it
/// qualifies or nothing does. While the sliders travel after a failure the path point may
/// not be reachable yet: the target then waits at the edge of what is.
fn nearest_feasible(
    g: &Geometry,
    p: [f64; 2],
    phi: f64,
    ls: &[f64; N_CABLES],
    cables: CableSet,
    kappa_min: f64,
) -> [f64; 2] {
    let kappa_at = |q: [f64; 2]| wrench_quality(g, &[q[0], q[1], phi], ls, cables);
    if kappa_min <= 0.0 || kappa_at(p) >= kappa_min {
        return p;
    }
    for ring in 1..=75 {
        let r = 0.002 * ring as f64;
        let mut best: Option<([f64; 2], f64)> = None;
        for k in 0..24 {
            let a = core::f64::consts::TAU * k as f64 / 24.0;
            let q = [p[0] + r * a.cos(), p[1] + r * a.sin()];
            let kq = kappa_at(q);
            if kq >= kappa_min && best.is_none_or(|b| kq > b.1) {
                best = Some((q, kq));
            }
        }
        if let Some((q, _)) = best {
            return q;
        }
    }
    p
}
