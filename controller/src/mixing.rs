//! Input mixing (§5.5): the joint command sent to the plant is the mode-probability
//! weighted sum of the bank's commands, `q = Σ_n w_n q_n`, with the IMM's weights, then
//! clamped to the joint limits.
//!
//! The weights are normalised defensively (the IMM's sum to one up to round-off); NaN, ±∞,
//! negative weights or an all-zero vector are rejected, and so is a non-finite command of a
//! mode that carries weight. A mode with weight 0 is skipped, so its command may be
//! anything.

use rcdpr_plant::{Geometry, Joints, N_CABLES, N_MODES};

use crate::config::JointLimitsConfig;

/// Why weights or commands could not be mixed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MixError {
    /// A weight is NaN or infinite.
    #[error("mode weight {index} is not finite ({value})")]
    NonFiniteWeight {
        /// Mode index 0..7.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// A weight is negative.
    #[error("mode weight {index} is negative ({value})")]
    NegativeWeight {
        /// Mode index 0..7.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// All weights are zero.
    #[error("mode weights sum to zero")]
    ZeroSum,
    /// A mode with positive weight has no command or a non-finite one.
    #[error("mode {index} has weight {weight} but no finite command")]
    MissingCommand {
        /// Mode index 0..7.
        index: usize,
        /// Its weight.
        weight: f64,
    },
}

/// Joint limits of the command: sliders `[slider_min, slider_max]`, winches
/// `[winch_min, winch_max]`, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest slider coordinate.
    pub slider_min_m: f64,
    /// Highest slider coordinate.
    pub slider_max_m: f64,
    /// Shortest winch payout.
    pub winch_min_m: f64,
    /// Longest winch payout.
    pub winch_max_m: f64,
}

impl JointLimits {
    /// Limits from the configuration and the rail span `l_b` of the geometry.
    pub fn new(cfg: &JointLimitsConfig, geometry: &Geometry) -> Self {
        Self {
            slider_min_m: cfg.slider_margin_m,
            slider_max_m: geometry.rail_span_m - cfg.slider_margin_m,
            winch_min_m: cfg.winch_min_m,
            winch_max_m: cfg.winch_max_m,
        }
    }

    /// `q` clamped into the limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        Joints {
            ls: q.ls.map(|v| v.clamp(self.slider_min_m, self.slider_max_m)),
            lc: q.lc.map(|v| v.clamp(self.winch_min_m, self.winch_max_m)),
        }
    }
}

/// The weights divided by their sum; rejects NaN/∞, negative entries and a zero sum.
pub fn normalise_weights(w: &[f64; N_MODES]) -> Result<[f64; N_MODES], MixError> {
    for (index, &value) in w.iter().enumerate() {
        if !value.is_finite() {
            return Err(MixError::NonFiniteWeight { index, value });
        }
        if value < 0.0 {
            return Err(MixError::NegativeWeight { index, value });
        }
    }
    let sum: f64 = w.iter().sum();
    // The weights are finite and ≥ 0 here, so the sum is finite and ≥ 0.
    if sum <= 0.0 {
        return Err(MixError::ZeroSum);
    }
    Ok(w.map(|v| v / sum))
}

/// `q = Σ_n w_n q_n` (§5.5) with the weights normalised, then clamped to `limits`.
pub fn mix(
    commands: &[Option<Joints>; N_MODES],
    weights: &[f64; N_MODES],
    limits: &JointLimits,
) -> Result<Joints, MixError> {
    let w = normalise_weights(weights)?;
    let mut q = Joints { ls: [0.0; N_CABLES], lc: [0.0; N_CABLES] };
    for (index, (cmd, &wn)) in commands.iter().zip(w.iter()).enumerate() {
        if wn == 0.0 {
            continue;
        }
        let Some(qn) = cmd.filter(|c| c.ls.iter().chain(c.lc.iter()).all(|v| v.is_finite())) else {
            return Err(MixError::MissingCommand { index, weight: weights[index] });
        };
        for i in 0..N_CABLES {
            q.ls[i] += wn * qn.ls[i];
            q.lc[i] += wn * qn.lc[i];
        }
    }
    Ok(limits.clamp(&q))
}
