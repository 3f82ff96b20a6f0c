//! The feedforward kinematic controller of one working mode (§5.2–5.3, Fig. 8) and the
//! bank of seven, at the feedforward rate (2 Hz).
//!
//! One tick of mode `n` at time `t` with the state estimate `x̂`:
//!
//! 1. **Carrot** (§5.1): the shared follower drops reached waypoints (driven by `x̂`) and
//!    gives the velocity `v` (`v_ref` on the path; eq. 19's `v_max √κ` when far, κ of this
//!    mode at `x̂`); the target is `p* = p̂ + v Δt_ff` ([`CarrotAnchor::Estimate`], §5.1),
//!    or, by default, from the mode's previous target while `x̂` is near it
//!    ([`CarrotAnchor::PreviousTarget`]: a tracking lag then does not slow the robot;
//!    `TUNING.md`). The step never passes the waypoint the follower moves toward (our
//!    guard; with the default reach threshold ≥ one step it never binds on the path).
//!    After completion `p*` is the path end.
//! 2. **Sliders** (eq. 20): `l*_s = argmax κ·λ` at `(p*, φ)` by compass search warm-started
//!    from `l_s,0`, then `l_s,0 ← l_s,0 + clamp(l*_s − l_s,0, ±v_s,max Δt_ff)` with the
//!    motion model's `v_s,max` ([`crate::redundancy`]).
//! 3. **Tensions** `τ*` from eq. (21) at `(p_cmd, φ, l_s,0)` ([`crate::tension`]).
//! 4. **Winches** from eq. (22) (`l_c = l_p (1 − τ/k0)`, or the exact free-length inverse:
//!    [`WinchModel`]).
//! 5. **FK** (eq. 23–24) → `x0,n`.
//!
//! **IK–FK consistency correction (our addition).** With the force rows only, eq. (21)
//! leaves the torque unbalanced, and eq. (22)'s stiffness approximation is ≈10 % off in
//! tension, so the FK equilibrium of step 5 is not at `p*` (the end-effector rotates and
//! shifts by millimetres). Steps 3–5 are repeated with the inverse-kinematics position
//! shifted by the FK residual, `p_cmd ← p_cmd + (p* − p_FK)`, and `φ` taken from the FK,
//! until `|p_FK − p*| < consistency_tol_m` (at most `consistency_max_iterations`). The
//! final offset `p_cmd − p*` warm-starts the next tick, so usually one or two passes
//! suffice. `x0,n` is always the FK pose of the returned `q0,n`: the pair is a true rest
//! point of the mode model, which is what the LQR linearises about.
//!
//! **Two cables** (modes 6: B, D left; 7: A, C left). Equilibrium needs the cables
//! collinear through the attachment diagonal (B/D and A/C are diagonal corners, so the
//! line passes through the centre). The sliders place the anchor line through `p*`
//! ([`crate::redundancy::two_cable_sliders`]: same slope as now when the sliders stay in
//! range), thresholded at `v_s,max`; the target is `p*` projected on the thresholded line, `φ` aligns the
//! diagonal with the line, the pair tension on both (`two_cable_tension_n`, raised to
//! `two_cable_confirmed_tension_n` once the controller has seen the mode hold the
//! weight), winches from eq. (22) and the correction along the line. Equal tensions err
//! equally under eq. (22), so the pose is an exact equilibrium and FK confirms it.
//!
//! **Failed cables** of a mode do not enter its computation; in the published `q0,n` their
//! slider and winch carry mode 1's values (so a naive mix `Σ w_n q_n` does not drag a
//! healthy cable toward a stale value while the estimator gives that mode some weight).
//!
//! **Infeasible modes** (QP infeasible, FK failing) keep their previous target, marked
//! `valid = false`; their slider state still advances, so they can become feasible again.
//!
//! **Initial state.** Mode 1 starts from the caller's joints (see
//! [`initial_configuration`]); modes 2–7, whose sliders the real robot never constrained,
//! start at their own optimum at the start pose, as if each had been the only mode; a mode
//! without one there is an error ([`ModeInitError`]), not a silent start from mode 1's
//! joints.
//!
//! **Layout.** This module holds the bank and the carrot part of the tick (step 1, shared
//! by the seven modes); the rest is split by concept:
//! - `config`: [`FeedforwardConfig`] and the choices it selects ([`WinchModel`],
//!   [`CarrotAnchor`], [`SliderOrigin`], [`PerMotionModel`]);
//! - `step`: one mode's controller [`ModeFeedforward`] and its tick (steps 2–5), the
//!   [`ModeTarget`] it publishes and the [`FeedforwardError`] of a failed tick;
//! - `consistency`: the IK–FK consistency correction for three or four cables;
//! - `two_cable`: the equilibrium of an opposite pair and its tension;
//! - `initial`: the initial configuration ([`initial_configuration`],
//!   [`mode_initial_configuration`]).

mod config;
mod consistency;
mod initial;
mod step;
mod two_cable;

use rcdpr_plant::{Joints, Mode, MotionModel, N_CABLES, N_MODES, Robot};

pub use config::{CarrotAnchor, FeedforwardConfig, PerMotionModel, SliderOrigin, WinchModel};
pub use initial::{ModeInitError, initial_configuration, mode_initial_configuration};
pub use step::{FeedforwardError, ModeFeedforward, ModeTarget};

use crate::indices::wrench_quality;
use crate::path::{CarrotFollower, Guidance, Path};
use two_cable::base_pair_tension;

/// The bank of seven feedforward controllers sharing one path and carrot follower.
#[derive(Clone, Debug)]
pub struct FeedforwardBank {
    robot: Robot,
    cfg: FeedforwardConfig,
    path: Path,
    follower: CarrotFollower,
    v_ref: f64,
    modes: [ModeFeedforward; N_MODES],
    targets: [ModeTarget; N_MODES],
    guidance: Option<Guidance>,
    applied: Option<[f64; N_CABLES]>,
}

impl FeedforwardBank {
    /// A bank at rest at `initial_pose` with mode 1 at `initial_joints` (normally from
    /// [`initial_configuration`]), modes 2–7 at their own optimum there
    /// ([`mode_initial_configuration`]), following `path` at `v_ref_mps`. Runs one
    /// zero-length tick so every target is computed.
    ///
    /// A mode 2–7 with no rest configuration at the start pose is an error: the bank does
    /// not start such a mode from mode 1's joints, which belong to another cable set.
    pub fn new(
        robot: Robot,
        cfg: FeedforwardConfig,
        path: Path,
        v_ref_mps: f64,
        initial_pose: [f64; 3],
        initial_joints: Joints,
    ) -> Result<Self, ModeInitError> {
        let follower = CarrotFollower::new(&path, cfg.reach_threshold_m, cfg.far_threshold_m).with_rejoin(cfg.rejoin);
        let mut modes = Mode::ALL.map(|mode| ModeFeedforward::new(mode, initial_pose, initial_joints));
        let start = [initial_pose[0], initial_pose[1]];
        for m in modes.iter_mut().skip(1) {
            let mode = m.mode;
            let (pose, joints) =
                mode_initial_configuration(&robot, &cfg, mode, start, initial_pose[2], &initial_joints.ls)
                    .map_err(|source| ModeInitError { mode: mode.number(), source })?;
            *m = ModeFeedforward::new(mode, pose, joints);
        }
        let targets = core::array::from_fn(|i: usize| *modes[i].target());
        let mut bank =
            Self { robot, cfg, path, follower, v_ref: v_ref_mps, modes, targets, guidance: None, applied: None };
        let x_hat = [initial_pose[0], initial_pose[1], initial_pose[2], 0.0, 0.0, 0.0];
        bank.tick(0.0, 0.0, &x_hat);
        Ok(bank)
    }

    /// Before a tick over `dt_ff`: the pair tension of each two-cable mode rises toward
    /// `two_cable_confirmed_tension_n` while `confirmed` says the controller has seen that
    /// mode hold the weight, and is back at `two_cable_tension_n` otherwise.
    pub fn set_confirmed(&mut self, confirmed: &[bool; N_MODES], dt_ff: f64) {
        let base = base_pair_tension(&self.cfg);
        for (m, &ok) in self.modes.iter_mut().zip(confirmed) {
            if m.mode.motion_model() != MotionModel::TwoCables {
                continue;
            }
            m.pair_tension = if ok {
                let top = self.cfg.two_cable_confirmed_tension_n.max(base);
                (m.pair_tension.max(base) + self.cfg.two_cable_tension_rate_n_per_s * dt_ff).min(top)
            } else {
                base
            };
        }
    }

    /// The pair tension a two-cable mode's next tick plans with, N (the base for the
    /// other modes).
    pub fn pair_tension(&self, mode: Mode) -> f64 {
        self.modes[mode.index()].pair_tension.max(base_pair_tension(&self.cfg))
    }

    /// The sliders last commanded to the robot, without the LQR's correction (the
    /// [`crate::Controller`] passes the mixed feedforward sliders); with
    /// [`SliderOrigin::Applied`] every mode's next slider step starts there.
    pub fn set_applied_sliders(&mut self, ls: &[f64; N_CABLES]) {
        self.applied = Some(*ls);
    }

    /// One feedforward tick at time `t` over `dt_ff` with the state estimate `x_hat`
    /// (module docs); returns the seven targets.
    pub fn tick(&mut self, t: f64, dt_ff: f64, x_hat: &[f64; 6]) -> &[ModeTarget; N_MODES] {
        let p_hat = [x_hat[0], x_hat[1]];
        self.follower.update(t, p_hat);
        let gd = self.follower.guidance(p_hat, self.v_ref, self.cfg.cross_track_gain_per_s);
        self.guidance = Some(gd);
        let pose_hat = [x_hat[0], x_hat[1], x_hat[2]];
        for (i, m) in self.modes.iter_mut().enumerate() {
            // Where the carrot step starts: x̂ (§5.1), or this mode's previous target when
            // it is valid and within `max_lead_m` of x̂ (CarrotAnchor::PreviousTarget).
            let prev = m.target();
            let anchor = match self.cfg.carrot_anchor {
                CarrotAnchor::PreviousTarget
                    if prev.valid
                        && keeps_lead(&self.cfg, &self.follower, self.v_ref, m.mode, prev.target, p_hat, &gd) =>
                {
                    prev.target
                }
                _ => p_hat,
            };
            let gda = if anchor == p_hat {
                gd
            } else {
                self.follower.guidance(anchor, self.v_ref, self.cfg.cross_track_gain_per_s)
            };
            let p_star = if gda.completed {
                self.path.end()
            } else {
                let kappa = if gda.far || gda.rejoining {
                    wrench_quality(&self.robot.geometry, &pose_hat, m.sliders(), m.cables)
                } else {
                    1.0
                };
                let mut v = gda.velocity(self.cfg.far_speed_mps, kappa);
                let step = v[0].hypot(v[1]) * dt_ff;
                let to_go = (gda.goal[0] - anchor[0]).hypot(gda.goal[1] - anchor[1]);
                if step > to_go && step > 0.0 {
                    let s = to_go / step;
                    v = [v[0] * s, v[1] * s];
                }
                [anchor[0] + v[0] * dt_ff, anchor[1] + v[1] * dt_ff]
            };
            let max_step = self.cfg.slider_speed_mps.get(m.mode.motion_model()) * dt_ff;
            if let (SliderOrigin::Applied, Some(a)) = (self.cfg.slider_origin, self.applied.as_ref()) {
                m.rebase_sliders(a);
            }
            // A failed step is not the bank's error: the mode keeps its previous target,
            // marked invalid, and the reason in `ModeFeedforward::last_error` (module docs,
            // "Infeasible modes"); the LQR bank then keeps that mode's gain.
            let stepped = m.step(&self.robot, &self.cfg, t, p_star, max_step).is_ok();
            debug_assert_eq!(stepped, m.target().valid);
            self.targets[i] = *m.target();
        }
        // Failed cables of modes 2–7 carry mode 1's joints (module docs).
        let q1 = self.targets[0].q0;
        for tgt in self.targets.iter_mut().skip(1) {
            for c in tgt.mode.failed().iter() {
                tgt.q0.ls[c.index()] = q1.ls[c.index()];
                tgt.q0.lc[c.index()] = q1.lc[c.index()];
            }
        }
        &self.targets
    }

    /// The latest seven targets.
    pub fn targets(&self) -> &[ModeTarget; N_MODES] {
        &self.targets
    }

    /// The latest target of `mode`.
    pub fn target(&self, mode: Mode) -> &ModeTarget {
        &self.targets[mode.index()]
    }

    /// One mode's controller (its slider state and last error).
    pub fn mode(&self, mode: Mode) -> &ModeFeedforward {
        &self.modes[mode.index()]
    }

    /// The shared carrot follower.
    pub fn follower(&self) -> &CarrotFollower {
        &self.follower
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the path is completed.
    pub fn is_completed(&self) -> bool {
        self.follower.is_completed()
    }

    /// The carrot guidance of the last tick.
    pub fn last_guidance(&self) -> Option<&Guidance> {
        self.guidance.as_ref()
    }

    /// The reference speed `v_ref`, m/s.
    pub fn v_ref_mps(&self) -> f64 {
        self.v_ref
    }

    /// The robot model.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The configuration.
    pub fn config(&self) -> &FeedforwardConfig {
        &self.cfg
    }
}

/// Whether a mode's carrot step starts from its previous target `prev` rather than the
/// estimate `p_hat` ([`CarrotAnchor::PreviousTarget`]): while `prev` is within
/// `max_lead_m` of `p_hat`; and, for a two-cable mode away from the path (`gd` at
/// `p_hat` far), while `prev` is nearer the path than `p_hat`. A two-cable robot
/// swings across its cable line after the second failure: stepping from the estimate, the
/// target follows the swing back down, and from the bottom of the fall no line through it
/// reaches both rails, so the return is slower than the sliders allow (`TUNING.md`).
fn keeps_lead(
    cfg: &FeedforwardConfig,
    follower: &CarrotFollower,
    v_ref: f64,
    mode: Mode,
    prev: [f64; 2],
    p_hat: [f64; 2],
    gd: &Guidance,
) -> bool {
    if (prev[0] - p_hat[0]).hypot(prev[1] - p_hat[1]) <= cfg.max_lead_m {
        return true;
    }
    if !(gd.far && mode.motion_model() == MotionModel::TwoCables) {
        return false;
    }
    let e_prev = follower.guidance(prev, v_ref, cfg.cross_track_gain_per_s).e;
    e_prev[0].hypot(e_prev[1]) < gd.e[0].hypot(gd.e[1])
}
