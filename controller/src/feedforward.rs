//! The feedforward kinematic controller of one working mode (§5.2–5.3, Fig. 8) and the
//! bank of seven, at the feedforward rate (2 Hz).
//!
//! One tick of mode `n` at time `t` with the state estimate `x̂`:
//!
//! 1. **Carrot** (§5.1): the shared follower drops reached waypoints (driven by `x̂`) and
//!    gives the velocity `v` (`v_ref` on the path; eq. 19's `v_max √κ` when far, κ of this
//!    mode at `x̂`); the target is `p* = p̂ + v Δt_ff` ([`CarrotAnchor::Estimate`], §5.1),
//!    or, by default, from the mode's previous target while `x̂` is near it
//!    ([`CarrotAnchor::PreviousTarget`]: a tracking lag then does not slow the robot, measured
//!    4.6 instead of 5 mm/s on the paper path). The step never passes the waypoint
//!    the follower moves toward (our guard; with the default reach threshold ≥ one
//!    step it never binds on the path). After completion `p*` is the path end.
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
//! ([`two_cable_sliders`]: same slope as now when the sliders stay in range), thresholded
//! at `v_s,max`; the target is `p*` projected on the thresholded line, `φ` aligns the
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
//! start at their own optimum at the start pose, as if each had been the only mode.

use nalgebra::{Matrix3, Vector3};
use rcdpr_plant::{CableSet, Joints, Mode, MotionModel, N_CABLES, N_MODES, ParamError, Robot, cable_geometry};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::fk::{FkError, FkOptions, FkSolution, forward_kinematics};
use crate::indices::{indices, wrench_quality};
use crate::path::{CarrotFollower, Guidance, Path, RejoinConfig};
use crate::redundancy::{SliderSearchConfig, optimal_sliders, threshold_sliders, two_cable_line, two_cable_sliders};
use crate::tension::{TensionError, tension_distribution, winch_setpoints_approx, winch_setpoints_exact};

/// Which inverse of the cable stiffness model gives the winch set-points.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WinchModel {
    /// Eq. (22) with the controller's stiffness approximation `k = k0/l_p` (§3.3).
    Approximate,
    /// The exact inverse of the free-length model, `l_c = k0 l_p / (τ + k0)`.
    Exact,
}

/// Where the carrot step `p* = anchor + v Δt_ff` starts.
///
/// `Estimate` is §5.1: the target leads the state estimate by one step, so the robot's
/// along-path speed is `v_ref` times the fraction of the step it covers in one
/// feedforward period (e.g. a robot that settles 90 % of the way to `x0` per period moves at
/// 0.9 `v_ref`; with the feedforward at 50 Hz and no LQR, §6.3, a step is only 0.1 mm and the
/// fraction much smaller). `PreviousTarget` (our option) advances from the mode's own
/// previous target while the estimate stays within `max_lead_m` of it, so the targets move
/// at exactly `v_ref` whatever the tracking lag; it falls back to the estimate when the
/// robot is further away (after a failure, or at the start), so recovery still starts from
/// where the robot is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CarrotAnchor {
    /// From the state estimate x̂ (§5.1).
    Estimate,
    /// From the mode's previous target, while within `max_lead_m` of x̂ (the default).
    PreviousTarget,
}

/// A value per motion model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerMotionModel {
    /// Mode 1.
    pub four_cables: f64,
    /// Modes 2–5.
    pub three_cables: f64,
    /// Modes 6–7.
    pub two_cables: f64,
}

impl PerMotionModel {
    /// The value for `m`.
    pub fn get(&self, m: MotionModel) -> f64 {
        match m {
            MotionModel::FourCables => self.four_cables,
            MotionModel::ThreeCables => self.three_cables,
            MotionModel::TwoCables => self.two_cables,
        }
    }
}

/// Feedforward settings (`[controller.feedforward]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeedforwardConfig {
    /// Minimum tension `τ_min`, N (Table 1: 0.5 N).
    pub tension_min_n: f64,
    /// Tension of each cable in a two-cable mode, N (at least `tension_min_n`). With two
    /// cables the only stiffness across their line is the geometric one, `τ / l` per cable,
    /// so this tension sets how far the process noise pushes the end-effector off the line.
    /// Default 0.75 N = 1.5 `τ_min` (ours; MODEL.md's "fixed `τ_min`" is 0.5): with
    /// Table-1 noise the LQR's corrections swing the pair tension by about ±0.1 N, so at
    /// exactly `τ_min` the healthy cables dipped to 0.395 N (seeds 1, 3, 7 of 1–10) and the
    /// two-cable stretch carried 3 mm RMS cross-track error; at 0.75 N the minimum over the
    /// ten seeds is 0.431 N, the whole-run cross-track RMS 1.45–1.85 mm (was 1.42–2.19), and
    /// noise off every requirement still holds. Higher values stiffen further but slow the
    /// detection of the second failure (0.145 s at 1 N, 1.0 s at 2 N, seed 1), so this is
    /// the tension until the mode is confirmed; then `two_cable_confirmed_tension_n`.
    pub two_cable_tension_n: f64,
    /// The pair tension once the two-cable mode is confirmed, N (ours: 3.5 N, planned with
    /// eq. (22)'s stiffness approximation, so the plant realises 11.7 N: the set-point
    /// `l_c = l_p (1 − τ/k0)` gives the plant's `τ' = τ / (1 − τ/k0)`, which is 0.88 N for
    /// the base 0.75 N and 11.7 N for 3.5 N; lowered where a winch would pay out less than
    /// `two_cable_min_payout_m`). Seeds 1–10 with the confirmed LQR weights: the recovery
    /// after C within 10 s in 10 of them at 3.5 N (longest 8.4 s), in 10 at 4 N (7.1 s), in
    /// 8 at 3 N (11.2 s); with the estimate 10 ms late (a stress, not a requirement) 7, 18
    /// and 11 of issue 5's checks were unmet, so the tauter 4 N was not taken. The
    /// stiffness across the cable line is `τ (1/l₁ + 1/l₂)`, so a taut pair holds the path
    /// far better under noise, but planned before the second failure is identified it
    /// slowed the detection (C: 1.7–2.0 s at 2.5 N, seeds 1–2): a mode-6 command mixed in
    /// early reels B and D in, the end-effector follows, and cable C of mode 2's model goes
    /// slack too. So the pair stays at
    /// `two_cable_tension_n` until the controller has seen the mode hold weight ≥ 0.99 for
    /// `two_cable_confirm_s` and the robot is back within `confirm_radius_m` of the path,
    /// then rises at `two_cable_tension_rate_n_per_s`; it drops back at once when the
    /// mode's weight falls below [`crate::controller::RELEASE_WEIGHT`].
    pub two_cable_confirmed_tension_n: f64,
    /// How long a mode must hold weight ≥ 0.99, with the robot within `confirm_radius_m`,
    /// before it counts as confirmed, s (ours: 1 s): a two-cable mode's pair tension then
    /// rises, and every mode's LQR switches to the confirmed weights
    /// ([`crate::ConfirmedWeightSet`]).
    pub two_cable_confirm_s: f64,
    /// A mode is confirmed only once the robot is within this distance of the path (of
    /// the return point while far from it), m (ours: 5 cm). Seeds 1–40 against the far
    /// threshold (7 mm) used before: the recovery after C median 6.39 s (was 7.65), 90th
    /// percentile 7.89 (10.50), over 10 s in 3 of 40 (6); its rejoin offset median 2.1 mm
    /// (4.7), 90th percentile 10.0 (18.5), over 20 mm in 3 (3); the recovery after A
    /// median 4.24 s (4.33). The taut pair and the confirmed gains then come in over the
    /// last centimetres of the return instead of after it, so the robot settles on the
    /// path sooner. Noise off: both rejoin offsets ≤ 0.04 mm, C recovered in 6.02 s (6.07).
    /// With 3 cm: 7 unmet checks on seeds 11–40 against 5 at 5 cm; with no radius at all
    /// (confirmed anywhere) the rejoin after C exceeded 20 mm in 5 of 40. With the estimate
    /// 10 ms late (a stress, not a requirement) seeds 1–10 meet as many checks at 5 cm as
    /// at 7 mm. (Measured with the 3 N confirmed pair of earlier versions.)
    pub confirm_radius_m: f64,
    /// A two-cable pair's tension is lowered where its planned payout would fall below
    /// this, m (ours: 6 cm, 1 cm above the winches' shortest payout,
    /// [`crate::JointLimitsConfig::winch_min_m`]): the taut pair pays out little (eq.
    /// (22): `l_c = l_p (1 − τ/k0)`), and near a rail a winch at its limit no longer holds
    /// the end-effector on the line.
    pub two_cable_min_payout_m: f64,
    /// How fast a confirmed pair's tension rises, N/s (ours: 4 N/s, the rise from 0.75 to
    /// 3.5 N over two 2 Hz ticks, each ramped over its 0.5 s by the LQR's reference; seeds
    /// 1–10 with the 3 N pair of earlier versions: the recovery after C ended within 10 s
    /// in 4 of them at 4 N/s, in 2 at 1 N/s, and nothing else moved; at 3.5 N, 6 N/s — one
    /// tick — met the same checks, C recovered in a median 6.17 s against 6.35).
    pub two_cable_tension_rate_n_per_s: f64,
    /// Slider speed threshold `v_s,max` of eq. (20), m/s, per motion model. Default: the
    /// 2022 setup drove 5 mm/s with four cables up to 50 mm/s with two; 25 mm/s for three.
    pub slider_speed_mps: PerMotionModel,
    /// A waypoint is reached within this distance, m (ours: 3 mm, at least one carrot
    /// step `v_ref Δt_ff` = 2.5 mm at 5 mm/s and 2 Hz, so a straight pass always reaches it).
    pub reach_threshold_m: f64,
    /// Eq. (19) applies when the cross-track error exceeds this, m (ours: 7 mm). Nearer
    /// the path the carrot moves at `v_ref`, and the last millimetres of a return at
    /// 5 mm/s, split between closing in and moving on, are slow: seeds 1–10, the rejoin
    /// after C within 20 mm in 4 of them at 7 mm (2 at 1 cm), A recovered in 4.1–6.3 s
    /// (4.7–7.6 s); noise off, A in 4.2 s instead of 6.1. At 5 mm the recovery after C
    /// ended later in one seed.
    pub far_threshold_m: f64,
    /// `v_max` of eq. (19), m/s. Ours: 8 cm/s, so that away from the path the sliders
    /// (5 cm/s at most) and not the carrot limit the return (§6.2: during recovery the
    /// robot moves "as fast as dynamically feasible"); tuned on the paper scenario.
    pub far_speed_mps: f64,
    /// After a far excursion, hold at the return point until the robot has settled there
    /// (ours, on by default; [`RejoinConfig`]).
    pub rejoin: RejoinConfig,
    /// Gain on `e` in `v_d = k_e e + v_ref p̂`, 1/s (§5.1 writes `e + v_ref`: 1).
    pub cross_track_gain_per_s: f64,
    /// Winch set-point model: eq. (22)'s approximation (MODEL.md) by default.
    pub winch_model: WinchModel,
    /// Slider search.
    pub slider_search: SliderSearchConfig,
    /// IK–FK consistency tolerance on `|p_FK − p*|`, m.
    pub consistency_tol_m: f64,
    /// IK–FK consistency passes at most per tick.
    pub consistency_max_iterations: usize,
    /// FK convergence, `|∇U|` in N / N·m.
    pub fk_grad_tol: f64,
    /// FK Newton iterations at most.
    pub fk_max_iterations: usize,
    /// Where each tick's carrot step starts: the estimate (§5.1) or, by default, the
    /// mode's previous target (see [`CarrotAnchor`]).
    pub carrot_anchor: CarrotAnchor,
    /// With [`CarrotAnchor::PreviousTarget`]: the previous target is used only while it is
    /// within this distance of x̂, m (ours: 1 cm, four carrot steps).
    pub max_lead_m: f64,
    /// Where each tick's slider step starts (see [`SliderOrigin`]).
    pub slider_origin: SliderOrigin,
    /// A 3/4-cable target whose wrench quality κ at the mode's sliders is below this is
    /// moved to the nearest point where it is not (ours: 0.4). Only ever binds while the
    /// sliders are still travelling after a failure. Tuned on the paper scenario: with 0.1
    /// the first target after cable A snaps asks for 7 N in B and D, which turns the
    /// end-effector until C goes slack, and the IMM briefly takes the motion for mode 6;
    /// 0.3 was enough with the weaker LQR of earlier versions; with the integral action
    /// and the tension margin C still went slack after A in 1 of seeds 1–10 (detection
    /// 0.38 s), at 0.4 in none (0.18 s at most).
    pub feasible_kappa_min: f64,
    /// With three or four cables eq. (21) is solved with `τ ≥ τ_min + tension_margin_n`,
    /// N (ours: 0.15). The LQR's corrections swing the tensions by about ±0.1–0.3 N under
    /// Table-1 noise; planning exactly at `τ_min` let healthy cables dip to 0.34 N (seeds
    /// 1–10 with the integral action). With the confirmed modes' tighter tracking
    /// ([`crate::ConfirmedWeightSet`]) the lowest is 0.42 N at 0.15 (0.36 N at 0.1, below
    /// 0.4 in half the seeds); 0.25 N let cable C sag to 0.17 N while A's failure was being
    /// identified (seed 5: detected after 0.38 s).
    pub tension_margin_n: f64,
}

/// Where a mode's slider step of eq. (20) starts.
///
/// §5.3 propagates each mode's own desired joints "as if it were the only mode", and
/// §5.2.2 computes the winch set-points for those sliders, assuming the real sliders are
/// there. For a mode that has had no weight so far they are not: its sliders sit where
/// *it* would have driven them, up to tens of centimetres from the real ones. When the IMM
/// hands such a mode the weight, its winch payouts belong to a slider configuration the
/// robot does not have, and the cables go slack (measured on the paper scenario: every
/// cable slack 0.5 s after cable A snaps, 20 cm of drift). `Applied` starts every mode's
/// step from the sliders last commanded to the robot, less the LQR's correction (the
/// controller passes the mixed feedforward sliders, see [`crate::Controller`]), so its
/// winch payouts always match sliders at most one thresholded step away from the real ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SliderOrigin {
    /// The sliders last commanded to the robot, without the LQR's correction (ours, the
    /// default).
    Applied,
    /// The mode's own propagated sliders (§5.3 as printed).
    Own,
}

impl Default for FeedforwardConfig {
    fn default() -> Self {
        Self {
            tension_min_n: 0.5,
            two_cable_tension_n: 0.75,
            two_cable_confirmed_tension_n: 3.5,
            two_cable_confirm_s: 1.0,
            confirm_radius_m: 0.05,
            two_cable_min_payout_m: 0.06,
            two_cable_tension_rate_n_per_s: 4.0,
            slider_speed_mps: PerMotionModel { four_cables: 0.005, three_cables: 0.025, two_cables: 0.05 },
            reach_threshold_m: 0.003,
            far_threshold_m: 0.007,
            far_speed_mps: 0.08,
            rejoin: RejoinConfig::default(),
            cross_track_gain_per_s: 1.0,
            winch_model: WinchModel::Approximate,
            slider_search: SliderSearchConfig::default(),
            consistency_tol_m: 1e-7,
            consistency_max_iterations: 6,
            fk_grad_tol: 1e-10,
            fk_max_iterations: 60,
            carrot_anchor: CarrotAnchor::PreviousTarget,
            max_lead_m: 0.01,
            slider_origin: SliderOrigin::Applied,
            feasible_kappa_min: 0.4,
            tension_margin_n: 0.15,
        }
    }
}

impl FeedforwardConfig {
    /// Check ranges; keys are reported under `prefix`.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "tension_min_n", self.tension_min_n);
        let sp = format!("{prefix}.slider_speed_mps");
        ParamError::positive(errs, &sp, "four_cables", self.slider_speed_mps.four_cables);
        ParamError::positive(errs, &sp, "three_cables", self.slider_speed_mps.three_cables);
        ParamError::positive(errs, &sp, "two_cables", self.slider_speed_mps.two_cables);
        ParamError::positive(errs, prefix, "reach_threshold_m", self.reach_threshold_m);
        ParamError::positive(errs, prefix, "far_threshold_m", self.far_threshold_m);
        ParamError::non_negative(errs, prefix, "far_speed_mps", self.far_speed_mps);
        self.rejoin.validate(&format!("{prefix}.rejoin"), errs);
        ParamError::non_negative(errs, prefix, "cross_track_gain_per_s", self.cross_track_gain_per_s);
        self.slider_search.validate(&format!("{prefix}.slider_search"), errs);
        ParamError::positive(errs, prefix, "consistency_tol_m", self.consistency_tol_m);
        ParamError::in_range(
            errs,
            prefix,
            "consistency_max_iterations",
            self.consistency_max_iterations as f64,
            1.0,
            100.0,
        );
        ParamError::positive(errs, prefix, "fk_grad_tol", self.fk_grad_tol);
        ParamError::in_range(errs, prefix, "fk_max_iterations", self.fk_max_iterations as f64, 1.0, 1000.0);
        ParamError::positive(errs, prefix, "max_lead_m", self.max_lead_m);
        ParamError::positive(errs, prefix, "two_cable_tension_n", self.two_cable_tension_n);
        ParamError::positive(errs, prefix, "two_cable_confirmed_tension_n", self.two_cable_confirmed_tension_n);
        ParamError::non_negative(errs, prefix, "two_cable_confirm_s", self.two_cable_confirm_s);
        ParamError::positive(errs, prefix, "confirm_radius_m", self.confirm_radius_m);
        ParamError::positive(errs, prefix, "two_cable_min_payout_m", self.two_cable_min_payout_m);
        ParamError::positive(errs, prefix, "two_cable_tension_rate_n_per_s", self.two_cable_tension_rate_n_per_s);
        ParamError::in_range(errs, prefix, "feasible_kappa_min", self.feasible_kappa_min, 0.0, 1.0);
        ParamError::non_negative(errs, prefix, "tension_margin_n", self.tension_margin_n);
    }

    fn fk_options(&self) -> FkOptions {
        FkOptions { grad_tol: self.fk_grad_tol, max_iterations: self.fk_max_iterations }
    }
}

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
    mode: Mode,
    cables: CableSet,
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
    pair_tension: f64,
}

/// What the consistency loop settled on.
struct Settled {
    q: Joints,
    fk: FkSolution,
    offset: [f64; 2],
    residual: f64,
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
    /// mode's cables ([`SliderOrigin::Applied`]).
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
    g: &rcdpr_plant::Geometry,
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

/// Winch set-points for tensions `tau` at the prismatic lengths `lp`.
fn winches(cfg: &FeedforwardConfig, k0: f64, lp: &[f64; N_CABLES], tau: &[f64; N_CABLES]) -> [f64; N_CABLES] {
    match cfg.winch_model {
        WinchModel::Approximate => winch_setpoints_approx(lp, tau, k0),
        WinchModel::Exact => winch_setpoints_exact(lp, tau, k0),
    }
}

/// Steps 3–5 with the IK–FK consistency correction, for three or four cables.
/// `lc_keep` supplies the payouts of cables outside the set.
#[allow(clippy::too_many_arguments)]
fn settle(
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

/// The largest tension whose winch set-point for prismatic length `lp` is a payout of at
/// least `min_payout`, N (both set-point models pay out less the higher the tension).
fn max_tension_for_payout(model: WinchModel, lp: f64, k0: f64, min_payout: f64) -> f64 {
    match model {
        WinchModel::Approximate => k0 * (1.0 - min_payout / lp),
        WinchModel::Exact => k0 * (lp / min_payout - 1.0),
    }
}

/// The pair tension of a two-cable mode that is not confirmed, N.
fn base_pair_tension(cfg: &FeedforwardConfig) -> f64 {
    cfg.two_cable_tension_n.max(cfg.tension_min_n)
}

/// Steps 3–5 for an opposite pair: the target is `p_star` projected on the anchor line of
/// `ls0`, the orientation aligns the attachment diagonal with it, `tau_pair` on both.
#[allow(clippy::too_many_arguments)]
fn settle_two_cables(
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
    // MODEL.md: with equal payouts at the centre the end-effector rests near 0.6 rad.
    mode_initial_configuration(robot, cfg, mode1, start, 0.5, &mid)
}

/// Whether a mode's carrot step starts from its previous target `prev` rather than the
/// estimate `p_hat` ([`CarrotAnchor::PreviousTarget`]): while `prev` is within
/// `max_lead_m` of `p_hat`; and, for a two-cable mode away from the path (`gd` at
/// `p_hat` far), while `prev` is nearer the path than `p_hat`. A two-cable robot
/// swings across its cable line after the second failure (±6 cm, noise off): stepping
/// from the estimate, the target followed the swing back down, and from the bottom of
/// the fall no line through it reached both rails, so the return took 5 s instead of
/// the sliders' 3.2 s.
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
    /// [`initial_configuration`]), modes 2–7 at their own optimum there, following `path`
    /// at `v_ref_mps`. Runs one zero-length tick so every target is computed.
    pub fn new(
        robot: Robot,
        cfg: FeedforwardConfig,
        path: Path,
        v_ref_mps: f64,
        initial_pose: [f64; 3],
        initial_joints: Joints,
    ) -> Self {
        let follower = CarrotFollower::new(&path, cfg.reach_threshold_m, cfg.far_threshold_m).with_rejoin(cfg.rejoin);
        let modes = core::array::from_fn(|i| {
            let mode = Mode::from_index(i).expect("seven modes");
            if i == 0 {
                return ModeFeedforward::new(mode, initial_pose, initial_joints);
            }
            let start = [initial_pose[0], initial_pose[1]];
            match mode_initial_configuration(&robot, &cfg, mode, start, initial_pose[2], &initial_joints.ls) {
                Ok((pose, joints)) => ModeFeedforward::new(mode, pose, joints),
                Err(_) => ModeFeedforward::new(mode, initial_pose, initial_joints),
            }
        });
        let targets = core::array::from_fn(|i: usize| *modes[i].target());
        let mut bank =
            Self { robot, cfg, path, follower, v_ref: v_ref_mps, modes, targets, guidance: None, applied: None };
        let x_hat = [initial_pose[0], initial_pose[1], initial_pose[2], 0.0, 0.0, 0.0];
        bank.tick(0.0, 0.0, &x_hat);
        bank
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
            let _ = m.step(&self.robot, &self.cfg, t, p_star, max_step);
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
