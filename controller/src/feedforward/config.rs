//! The feedforward's settings (`[controller.feedforward]`): the configuration with its
//! defaults and validation, and the choices it selects between — the winch set-point
//! model, where a carrot step and a slider step start, and values per motion model.

use rcdpr_plant::{MotionModel, ParamError};
use serde::{Deserialize, Serialize};

use crate::fk::FkOptions;
use crate::path::RejoinConfig;
use crate::redundancy::SliderSearchConfig;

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
    /// Default 0.75 N = 1.5 `τ_min` (ours; docs/MODEL.md's "fixed `τ_min`" is 0.5): the LQR's
    /// corrections swing the pair tension by about ±0.1 N under Table-1 noise, so at
    /// `τ_min` the healthy cables dip below it. Higher values stiffen further but slow the
    /// detection of the second failure, so this is the tension until the mode is confirmed;
    /// then `two_cable_confirmed_tension_n`. Measurements: `TUNING.md`.
    pub two_cable_tension_n: f64,
    /// The pair tension once the two-cable mode is confirmed, N (ours: 3.5 N, planned with
    /// eq. (22)'s stiffness approximation, so the plant realises 11.7 N: the set-point
    /// `l_c = l_p (1 − τ/k0)` gives the plant's `τ' = τ / (1 − τ/k0)`; lowered where a
    /// winch would pay out less than `two_cable_min_payout_m`). The stiffness across the
    /// cable line is `τ (1/l₁ + 1/l₂)`, so a taut pair holds the path far better under
    /// noise; 3.5 N rather than a tauter pair because it tolerates a late estimate better.
    ///
    /// Planned before the second failure is identified, a taut pair slows the detection: a
    /// mode-6 command mixed in early reels B and D in, the end-effector follows, and cable
    /// C of mode 2's model goes slack too. So the pair stays at `two_cable_tension_n` until
    /// the controller has seen the mode hold weight ≥ 0.99 for `two_cable_confirm_s` and
    /// the robot is back within `confirm_radius_m` of the path, then rises at
    /// `two_cable_tension_rate_n_per_s`; it drops back at once when the mode's weight falls
    /// below [`crate::controller::RELEASE_WEIGHT`]. Measurements: `TUNING.md`.
    pub two_cable_confirmed_tension_n: f64,
    /// How long a mode must hold weight ≥ 0.99, with the robot within `confirm_radius_m`,
    /// before it counts as confirmed, s (ours: 1 s): a two-cable mode's pair tension then
    /// rises, and every mode's LQR switches to the confirmed weights
    /// ([`crate::ConfirmedWeightSet`]).
    pub two_cable_confirm_s: f64,
    /// A mode is confirmed only once the robot is within this distance of the path (of the
    /// return point while far from it), m (ours: 5 cm). The taut pair and the confirmed
    /// gains then come in over the last centimetres of the return instead of after it, so
    /// the robot settles on the path sooner; confirmed anywhere, they come in during the
    /// return and move the rejoin point. Measured against 3 cm, 7 mm and no radius:
    /// `TUNING.md`.
    pub confirm_radius_m: f64,
    /// With the LQR on, while the robot is further than this from where the guidance leads
    /// it (the return point after a failure), the feedforward replans at every LQR tick
    /// instead of at the feedforward rate, m; 0 = never (the paper's 2 Hz throughout).
    pub fast_replan_radius_m: f64,
    /// A two-cable pair's tension is lowered where its planned payout would fall below
    /// this, m (ours: 6 cm, 1 cm above the winches' shortest payout,
    /// [`crate::JointLimitsConfig::winch_min_m`]): the taut pair pays out little (eq.
    /// (22): `l_c = l_p (1 − τ/k0)`), and near a rail a winch at its limit no longer holds
    /// the end-effector on the line.
    pub two_cable_min_payout_m: f64,
    /// How fast a confirmed pair's tension rises, N/s (ours: 4 N/s, the rise from 0.75 to
    /// 3.5 N over two 2 Hz ticks, each ramped over its 0.5 s by the LQR's reference; other
    /// rates measured: `TUNING.md`).
    pub two_cable_tension_rate_n_per_s: f64,
    /// Slider speed threshold `v_s,max` of eq. (20), m/s, per motion model. Default: the
    /// 2022 setup drove 5 mm/s with four cables up to 50 mm/s with two; 25 mm/s for three.
    pub slider_speed_mps: PerMotionModel,
    /// A waypoint is reached within this distance, m (ours: 3 mm, at least one carrot
    /// step `v_ref Δt_ff` = 2.5 mm at 5 mm/s and 2 Hz, so a straight pass always reaches it).
    pub reach_threshold_m: f64,
    /// Eq. (19) applies when the cross-track error exceeds this, m (ours: 7 mm). Nearer the
    /// path the carrot moves at `v_ref`, and the last millimetres of a return at 5 mm/s,
    /// split between closing in and moving on, are slow; a low threshold keeps the faster
    /// return of eq. (19) for longer (measured against 5 mm and 1 cm: `TUNING.md`).
    pub far_threshold_m: f64,
    /// `v_max` of eq. (19), m/s. Ours: 8 cm/s, so that away from the path the sliders
    /// (5 cm/s at most) and not the carrot limit the return (§6.2: during recovery the
    /// robot moves "as fast as dynamically feasible").
    pub far_speed_mps: f64,
    /// After a far excursion, hold at the return point until the robot has settled there
    /// (ours, on by default; [`RejoinConfig`]).
    pub rejoin: RejoinConfig,
    /// Gain on `e` in `v_d = k_e e + v_ref p̂`, 1/s (§5.1 writes `e + v_ref`: 1).
    pub cross_track_gain_per_s: f64,
    /// Winch set-point model: eq. (22)'s approximation (docs/MODEL.md) by default.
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
    /// sliders are still travelling after a failure: a target of low κ asks for large
    /// tensions in the cables that remain, which turn the end-effector until another cable
    /// goes slack and the IMM briefly takes the motion for a double failure. Lower values
    /// measured: `TUNING.md`.
    pub feasible_kappa_min: f64,
    /// With three or four cables eq. (21) is solved with `τ ≥ τ_min + tension_margin_n`, N
    /// (ours: 0.15). The LQR's corrections swing the tensions by about ±0.1–0.3 N under
    /// Table-1 noise, so planning exactly at `τ_min` lets healthy cables dip well below it;
    /// a larger margin lets a cable sag while a failure is being identified. Measurements:
    /// `TUNING.md`.
    pub tension_margin_n: f64,
}

/// Where a mode's slider step of eq. (20) starts.
///
/// §5.3 propagates each mode's own desired joints "as if it were the only mode", and
/// §5.2.2 computes the winch set-points for those sliders, assuming the real sliders are
/// there. For a mode that has had no weight so far they are not: its sliders sit where
/// *it* would have driven them, up to tens of centimetres from the real ones. When the IMM
/// hands such a mode the weight, its winch payouts belong to a slider configuration the
/// robot does not have, and the cables go slack (on the paper scenario, every cable soon
/// after cable A snaps: `TUNING.md`). `Applied` starts every mode's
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
            fast_replan_radius_m: 0.0,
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
        ParamError::non_negative(errs, prefix, "fast_replan_radius_m", self.fast_replan_radius_m);
        ParamError::positive(errs, prefix, "two_cable_min_payout_m", self.two_cable_min_payout_m);
        ParamError::positive(errs, prefix, "two_cable_tension_rate_n_per_s", self.two_cable_tension_rate_n_per_s);
        ParamError::in_range(errs, prefix, "feasible_kappa_min", self.feasible_kappa_min, 0.0, 1.0);
        ParamError::non_negative(errs, prefix, "tension_margin_n", self.tension_margin_n);
    }

    pub(super) fn fk_options(&self) -> FkOptions {
        FkOptions { grad_tol: self.fk_grad_tol, max_iterations: self.fk_max_iterations }
    }
}
