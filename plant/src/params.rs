//! Plant-only parameters: actuators, noise and failures, with defaults and validation.
//! Every default here is ours (the paper gives none) unless its comment names Table 1.

use serde::{Deserialize, Serialize};

use crate::{Cable, ParamError};

/// Slider dynamics, eq. (1): `m_s l̈ + d_s l̇ = g_p (l_cmd − l)`, `|l̇| ≤ v_max`.
///
/// Defaults: a critically damped loop (`ω = √(g_p/m_s) = 40 rad/s`, `ζ = 1`) whose speed
/// limit makes the screw actuator the slow part, as §3.1 intends: any move longer than
/// `v_max / ω ≈ 1.3 mm` runs at the limit. `v_max` = 50 mm/s is the fastest the 2022 setup
/// drove its sliders (with two cables); the controller thresholds lower per motion model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SliderParams {
    /// Moving mass `m_s`, kg.
    pub mass_kg: f64,
    /// Viscous friction `d_s`, N·s/m.
    pub damping_ns_per_m: f64,
    /// Proportional gain `g_p,ls`, N/m.
    pub gain_n_per_m: f64,
    /// Speed limit `|l̇|max`, m/s.
    pub max_speed_mps: f64,
}

impl Default for SliderParams {
    fn default() -> Self {
        Self { mass_kg: 0.2, damping_ns_per_m: 16.0, gain_n_per_m: 320.0, max_speed_mps: 0.05 }
    }
}

/// Winch dynamics, eq. (2), read as a unit-gain first-order lag `T_s l̇' = l_cmd − l'`
/// (the printed form has a DC gain below one; docs/MODEL.md) with position limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WinchParams {
    /// Time constant `T_s`, s. Default 0.01 s: fast against the 20 ms LQR period (§5.4
    /// assumes the joint loops are fast next to the LQR) and far faster than the sliders.
    pub settling_s: f64,
    /// Shortest payout, m (the winch cannot reel the cable in further).
    pub min_m: f64,
    /// Longest payout, m (spool capacity; longer than the frame diagonal).
    pub max_m: f64,
}

impl Default for WinchParams {
    fn default() -> Self {
        Self { settling_s: 0.01, min_m: 0.05, max_m: 1.5 }
    }
}

/// Noise of Table 1 and §3.3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseParams {
    /// Diagonal of the process noise covariance `Q` on `[x, y, φ, ẋ, ẏ, φ̇]`, entering as
    /// `ω √Δt` (eq. 7). Table 1: `diag(1e-10 I3, 1e-3 I3)`.
    pub process_var: [f64; 6],
    /// Diagonal of the pose measurement noise covariance `R` (m², m², rad²). Table 1:
    /// `1e-5 I3`.
    pub pose_var: [f64; 3],
    /// Standard deviation of the joint measurement noise `v'` (§3.3), m. Not in the paper;
    /// 0.1 mm is an encoder-class figure (docs/MODEL.md).
    pub joint_sigma_m: f64,
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self { process_var: [1e-10, 1e-10, 1e-10, 1e-3, 1e-3, 1e-3], pose_var: [1e-5; 3], joint_sigma_m: 1e-4 }
    }
}

/// One scheduled cable failure (a `[[failure]]` entry of the scenario, validated).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CableFailure {
    /// Which cable snaps.
    pub cable: Cable,
    /// Onset, s of sim time.
    pub at_s: f64,
    /// Stiffness ramp `Δt_f`, s (Table 1: 0.1 s).
    pub ramp_s: f64,
}

impl CableFailure {
    /// Stiffness factor at time `t`: 1 before onset, linear to 0 over `ramp_s`, then 0.
    pub fn factor(&self, t: f64) -> f64 {
        if t <= self.at_s {
            1.0
        } else if self.ramp_s <= 0.0 || t >= self.at_s + self.ramp_s {
            0.0
        } else {
            1.0 - (t - self.at_s) / self.ramp_s
        }
    }
}

/// Everything the simulated plant needs beyond the shared [`crate::Robot`].
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PlantParams {
    /// Sliders.
    pub slider: SliderParams,
    /// Winches.
    pub winch: WinchParams,
    /// Noise (Table 1).
    pub noise: NoiseParams,
    /// Multiplies every noise standard deviation: 0 = no noise, 1 = Table 1.
    pub noise_scale: f64,
    /// Scheduled failures.
    pub failures: Vec<CableFailure>,
}

impl SliderParams {
    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "mass_kg", self.mass_kg);
        ParamError::positive(errs, prefix, "damping_ns_per_m", self.damping_ns_per_m);
        ParamError::positive(errs, prefix, "gain_n_per_m", self.gain_n_per_m);
        ParamError::positive(errs, prefix, "max_speed_mps", self.max_speed_mps);
    }
}

impl WinchParams {
    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::positive(errs, prefix, "settling_s", self.settling_s);
        ParamError::positive(errs, prefix, "min_m", self.min_m);
        if !(self.max_m.is_finite() && self.max_m > self.min_m) {
            errs.push(ParamError::new(
                format!("{prefix}.max_m"),
                self.max_m,
                format!("greater than min_m = {}", self.min_m),
            ));
        }
    }
}

impl NoiseParams {
    /// Check ranges.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        for (i, v) in self.process_var.iter().enumerate() {
            ParamError::non_negative(errs, prefix, &format!("process_var[{i}]"), *v);
        }
        for (i, v) in self.pose_var.iter().enumerate() {
            ParamError::non_negative(errs, prefix, &format!("pose_var[{i}]"), *v);
        }
        ParamError::non_negative(errs, prefix, "joint_sigma_m", self.joint_sigma_m);
    }
}
