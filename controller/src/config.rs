//! Controller configuration (`[controller]` in the scenario): LQR on/off (§6.3), LQR
//! period and weights per motion model (§5.4), joint limits for the mixed command (§5.5),
//! and the feedforward bank's own settings. Every default says where it comes from.

use rcdpr_plant::{MotionModel, ParamError};
use serde::{Deserialize, Serialize};

use crate::feedforward::FeedforwardConfig;

/// Diagonal LQR weights of eq. (26) for one motion model.
///
/// `Q` is over `δx = [x, y, φ, ẋ, ẏ, φ̇]` (m, rad, m/s, rad/s); `R` is the same for every
/// input (§5.4: "the diagonal terms for the joint inputs (R) are weighted equally"), in
/// units of m⁻² of joint correction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrWeights {
    /// Diagonal of `Q`; the ẋ, ẏ entries dominate (§5.4). For the two-cable models the
    /// position and velocity entries are along (`[0]`, `[3]`) and across (`[1]`, `[4]`) the
    /// cable line instead of along x and y ([`crate::lqr::state_weight`]).
    pub q_diag: [f64; 6],
    /// The common diagonal entry of `R`.
    pub r: f64,
    /// Weight on each component of `z = ∫ (p̂ − p_ref) dt`, the integral of the position
    /// error, in (m·s)⁻²; 0 = no integral action (eq. 26 as printed). With a weight the
    /// LQR is designed on the state augmented by `z` (LQI, ours), so a slow disturbance
    /// (friction, a model error, the low-frequency part of the process noise) is cancelled
    /// instead of leaving a position offset.
    pub q_integral: f64,
}

impl Default for LqrWeights {
    /// The four- and three-cable tuning (ours; the paper gives no numbers): see
    /// [`LqrWeightSet::default`].
    fn default() -> Self {
        Self { q_diag: [10.0, 10.0, 1.0, 1000.0, 1000.0, 5.0], r: 1e4, q_integral: 0.0 }
    }
}

impl LqrWeights {
    /// Check ranges: `Q ⪰ 0` (entries ≥ 0), `R ≻ 0`.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        for (i, v) in self.q_diag.iter().enumerate() {
            ParamError::non_negative(errs, prefix, &format!("q_diag[{i}]"), *v);
        }
        ParamError::positive(errs, prefix, "r", self.r);
        ParamError::non_negative(errs, prefix, "q_integral", self.q_integral);
    }
}

/// LQR weights for each motion model.
///
/// Defaults (our tuning, checked by `controller/tests/lqr.rs` and the closed-loop
/// eigenvalues at the test operating points): `Q = diag(10, 10, 1, 1000, 1000, 5)` — the
/// ẋ, ẏ weights dominate (§5.4), `φ̇` gets a little so the rotation the controller does not
/// steer is damped too. With four or three cables `R = 10⁴ I`: the translational poles keep
/// their open-loop frequency (7–14 rad/s) and move to ζ ≈ 0.6–0.9, with gains of a few
/// millimetres of winch per 20 mm/s of velocity, far below what the 10 ms winch lag the LQR
/// ignores could destabilise. With two cables `R = 2000 I`: the slow sideways mode
/// (2.8 rad/s, moved by the sliders) goes from ζ 0.35 to ≈ 0.8; and the ẋ, ẏ weights are
/// 300, not 1000: across its cable line a two-cable robot is moved by the sliders, and a
/// stronger velocity feedback passes the estimate's noise on to them faster than they can
/// follow.
///
/// Integral action (ours) with four and three cables, `q_integral = 10⁶`: under Table-1
/// noise the position error is mostly slow wander the cables' own stiffness cannot hold,
/// and its integral fed back holds it; larger position weights in `Q` did as much with
/// perfect state knowledge but passed the estimation noise on. With two cables
/// `q_integral = 10⁴`, together with the pair tension raised once the mode is confirmed
/// ([`crate::FeedforwardConfig::two_cable_confirmed_tension_n`]): the integral alone, at
/// the soft pair tension, did not help. Measurements for all of these: `TUNING.md`.
///
/// A mode uses these until it is confirmed, then [`ConfirmedWeightSet`].
///
/// A partial table (say `[controller.weights.four_cables] r = 1000`) keeps that motion
/// model's own defaults for the keys it does not give.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "PartialWeightSet")]
pub struct LqrWeightSet {
    /// Mode 1 (four cables, winch inputs).
    pub four_cables: LqrWeights,
    /// Modes 2–5 (three cables, winch inputs).
    pub three_cables: LqrWeights,
    /// Modes 6–7 (two cables, slider and winch inputs).
    pub two_cables: LqrWeights,
}

impl Default for LqrWeightSet {
    fn default() -> Self {
        Self {
            four_cables: LqrWeights { q_integral: 1e6, ..LqrWeights::default() },
            three_cables: LqrWeights { q_integral: 1e6, ..LqrWeights::default() },
            two_cables: LqrWeights { q_diag: [10.0, 10.0, 1.0, 300.0, 300.0, 5.0], r: 2000.0, q_integral: 1e4 },
        }
    }
}

/// `[controller.weights]` as written: each motion model's keys optional.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct PartialWeightSet {
    four_cables: PartialWeights,
    three_cables: PartialWeights,
    two_cables: PartialWeights,
}

/// One motion model's weights as written.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct PartialWeights {
    q_diag: Option<[f64; 6]>,
    r: Option<f64>,
    q_integral: Option<f64>,
}

impl PartialWeights {
    fn over(self, d: LqrWeights) -> LqrWeights {
        LqrWeights {
            q_diag: self.q_diag.unwrap_or(d.q_diag),
            r: self.r.unwrap_or(d.r),
            q_integral: self.q_integral.unwrap_or(d.q_integral),
        }
    }
}

impl PartialWeightSet {
    fn over(self, d: LqrWeightSet) -> LqrWeightSet {
        LqrWeightSet {
            four_cables: self.four_cables.over(d.four_cables),
            three_cables: self.three_cables.over(d.three_cables),
            two_cables: self.two_cables.over(d.two_cables),
        }
    }
}

impl From<PartialWeightSet> for LqrWeightSet {
    fn from(p: PartialWeightSet) -> Self {
        p.over(Self::default())
    }
}

/// The LQR weights a mode's LQR tracks with once the mode is *confirmed*: it has held IMM
/// weight ≥ [`crate::controller::CONFIRM_WEIGHT`] for
/// [`crate::FeedforwardConfig::two_cable_confirm_s`] with the robot back within
/// [`crate::FeedforwardConfig::confirm_radius_m`] of the path. Before that, during a
/// failure and most of its recovery, and again the moment the weight drops below, the
/// mode's LQR uses [`ControllerConfig::weights`].
///
/// Defaults (ours), against [`LqrWeightSet::default`]:
///
/// - four and three cables: `R = 10³` instead of 10⁴, i.e. ten times the gain on
///   everything: tighter tracking for a corrective force the tension margin
///   ([`crate::FeedforwardConfig::tension_margin_n`]) leaves room for (the one-axis figures
///   of `controller/examples/one_axis_bound.rs`: `TUNING.md`).
/// - three cables also leave `φ` and `φ̇` unweighted. The end-effector hangs turned by
///   ≈ 0.7 rad on three cables and its rotation is soft, and an LQR that holds `φ` to the
///   feedforward's pose under the Table-1 noise on `φ̇` pays for it in translation.
/// - two cables: `q_integral = 3·10⁴` instead of 10⁴: more integral action holds the
///   two-cable line tighter but tolerates less delay.
///
/// Used from the start of a failure, the same weights make violent corrections while the
/// mode is still being identified (a cable slack, the second failure detected late), hence
/// the switch. Measured against the same run with these set to the weights: `TUNING.md`.
///
/// A partial table keeps these defaults for the keys it does not give.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "PartialWeightSet", into = "LqrWeightSet")]
pub struct ConfirmedWeightSet(pub LqrWeightSet);

impl Default for ConfirmedWeightSet {
    fn default() -> Self {
        let mut w = LqrWeightSet::default();
        w.four_cables.r = 1e3;
        w.three_cables.r = 1e3;
        w.three_cables.q_diag[2] = 0.0;
        w.three_cables.q_diag[5] = 0.0;
        w.two_cables.q_integral = 3e4;
        Self(w)
    }
}

impl From<PartialWeightSet> for ConfirmedWeightSet {
    fn from(p: PartialWeightSet) -> Self {
        Self(p.over(Self::default().0))
    }
}

impl From<ConfirmedWeightSet> for LqrWeightSet {
    fn from(c: ConfirmedWeightSet) -> Self {
        c.0
    }
}

impl LqrWeightSet {
    /// The weights of one motion model.
    pub fn get(&self, model: MotionModel) -> &LqrWeights {
        match model {
            MotionModel::FourCables => &self.four_cables,
            MotionModel::ThreeCables => &self.three_cables,
            MotionModel::TwoCables => &self.two_cables,
        }
    }

    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        self.four_cables.validate(&format!("{prefix}.four_cables"), errs);
        self.three_cables.validate(&format!("{prefix}.three_cables"), errs);
        self.two_cables.validate(&format!("{prefix}.two_cables"), errs);
    }
}

/// Joint limits the mixed command is clamped to (§5.5).
///
/// Sliders run over `[slider_margin_m, l_b − slider_margin_m]` of the rail (`l_b` from the
/// robot geometry); winches over `[winch_min_m, winch_max_m]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointLimitsConfig {
    /// Distance kept from each rail end, m. Default 0: the whole rail `[0, l_b]`.
    pub slider_margin_m: f64,
    /// Shortest winch payout, m. Default 0.05 m, the plant's winch limit.
    pub winch_min_m: f64,
    /// Longest winch payout, m. Default 1.5 m, the plant's winch limit.
    pub winch_max_m: f64,
}

impl Default for JointLimitsConfig {
    fn default() -> Self {
        Self { slider_margin_m: 0.0, winch_min_m: 0.05, winch_max_m: 1.5 }
    }
}

impl JointLimitsConfig {
    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::non_negative(errs, prefix, "slider_margin_m", self.slider_margin_m);
        ParamError::positive(errs, prefix, "winch_min_m", self.winch_min_m);
        if !(self.winch_max_m.is_finite() && self.winch_max_m > self.winch_min_m) {
            errs.push(ParamError::new(
                join(prefix, "winch_max_m"),
                self.winch_max_m,
                format!("greater than winch_min_m = {}", self.winch_min_m),
            ));
        }
    }
}

/// About what each mode's LQR acts between two feedforward ticks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reference {
    /// Eq. (27) as printed: `q0_n − K_n (x̂ − x0_n)` about the latest operating point, a
    /// rest point (zero velocity), held until the next tick.
    Hold,
    /// Ramp from the previous operating point to the latest over one feedforward period,
    /// with the ramp's velocity (ours, the default). About a rest point the LQR damps the
    /// 5 mm/s the path asks for as if it were an error: with stronger gains the robot fell
    /// more than the lead the carrot allows behind its target and slowed to 2.5–3 mm/s
    /// (perfect state knowledge, `R = 100`); on the ramp it keeps 5 mm/s.
    Ramp,
}

/// The controller's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// LQR stabilisation on (§5.4). `false` is the comparison study of §6.3: feedforward
    /// alone, planned at the LQR rate, no feedback.
    pub lqr: bool,
    /// LQR period, s. Default 0.02 s (50 Hz, §6.1). Not a scenario key: the scenario's
    /// `[rates] lqr_hz` sets it, so the rate is stated once.
    #[serde(skip)]
    pub lqr_period_s: f64,
    /// Feedforward period, s, when the LQR is on. Default 0.5 s (2 Hz, §6.1). With
    /// `lqr = false` the feedforward runs at `lqr_period_s` instead (§6.3). Not a scenario
    /// key: `[rates] ff_hz` sets it.
    #[serde(skip)]
    pub ff_period_s: f64,
    /// About what each mode's LQR acts between feedforward ticks (see [`Reference`]).
    pub reference: Reference,
    /// LQR weights per motion model.
    pub weights: LqrWeightSet,
    /// LQR weights per motion model once a mode is confirmed (see [`ConfirmedWeightSet`]).
    pub confirmed_weights: ConfirmedWeightSet,
    /// A mode's position-error integral (weights with `q_integral > 0`) is held at zero
    /// while its position error exceeds this, m (ours: 5 mm; during a recovery the
    /// feedforward, not the integral, brings the robot back).
    pub integral_reset_m: f64,
    /// Joint limits of the mixed command.
    pub limits: JointLimitsConfig,
    /// The feedforward bank (§5.1–5.3), `[controller.feedforward]`.
    pub feedforward: FeedforwardConfig,
    /// What the controller does about the age of its estimate (issue 19): `"none"` (the
    /// paper's design, default) or `"predict"` ([`crate::predict`]).
    pub delay_compensation: crate::predict::DelayCompensation,
    /// What the delay compensation is told, `[controller.delay]` ([`crate::DelayConfig`]).
    pub delay: crate::predict::DelayConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            lqr: true,
            lqr_period_s: 0.02,
            ff_period_s: 0.5,
            reference: Reference::Ramp,
            weights: LqrWeightSet::default(),
            confirmed_weights: ConfirmedWeightSet::default(),
            integral_reset_m: 0.005,
            limits: JointLimitsConfig::default(),
            feedforward: FeedforwardConfig::default(),
            delay_compensation: crate::predict::DelayCompensation::None,
            delay: crate::predict::DelayConfig::default(),
        }
    }
}

impl ControllerConfig {
    /// Check ranges; keys are reported under `prefix`.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "lqr_period_s", self.lqr_period_s);
        ParamError::positive(errs, prefix, "ff_period_s", self.ff_period_s);
        if self.ff_period_s.is_finite() && self.lqr_period_s.is_finite() && self.ff_period_s < self.lqr_period_s {
            errs.push(ParamError::new(
                join(prefix, "ff_period_s"),
                self.ff_period_s,
                format!("at least lqr_period_s = {}", self.lqr_period_s),
            ));
        }
        self.weights.validate(&join(prefix, "weights"), errs);
        self.confirmed_weights.0.validate(&join(prefix, "confirmed_weights"), errs);
        ParamError::positive(errs, prefix, "integral_reset_m", self.integral_reset_m);
        self.limits.validate(&join(prefix, "limits"), errs);
        self.feedforward.validate(&join(prefix, "feedforward"), errs);
        self.delay.validate(&join(prefix, "delay"), errs);
    }
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") }
}
