//! The `[estimator]` section of a scenario: Markov matrix, initial covariance, filter
//! noise and the probability floor, with their defaults and where they come from. The
//! sweeps and seeds they were tuned on are in `TUNING.md` (measured with
//! `tests/detection.rs`, Table-1 plant noise, 1 kHz).
//!
//! # Why the defaults are what they are
//!
//! - **Q** is the filter's process-noise *intensity* on `[x, y, φ, ẋ, ẏ, φ̇]`: the
//!   per-step covariance of eq. (11) is `Q Δt`, exactly how the plant injects its noise
//!   (`ω √Δt`, eq. 7). The default is Table 1, `diag(1e-10 I3, 1e-3 I3)`: the plant's
//!   true noise is strong (≈15 mm/s RMS velocity at rest) and the filter has to believe
//!   it, otherwise every mode's velocity lags and the likelihoods lose their contrast.
//! - **R** is Table 1, `1e-5 I3` (σ ≈ 3.2 mm, 3.2 mrad).
//! - **Markov matrix** `a_ij` = P(mode j at k | mode i at k−1) (Bar-Shalom; rows sum to
//!   1). Not the 2022 setup's 0.70 / 0.05, which at 1 kHz is far too loose. Why: with the
//!   Euler model of eq. (11) the modes differ only in their predicted *velocity*, which
//!   reaches the measured pose a step later, so a mode gathers evidence only while it
//!   keeps its own history, and the per-step log-likelihood ratio between two models is a
//!   Gaussian shift whose mean (`b²/2R`) equals half its variance: a wrong mode's weight
//!   makes excursions of `D` nats above its floor with probability ≈ `e^{−D}`. The depth
//!   `D` is set by the Markov inflow `a_ij` a wrong mode receives every step, so the
//!   diagonal must be very close to 1 ([`DEFAULT_MARKOV_STAY`]; the sweep that chose it is
//!   in `TUNING.md`). A real failure gives ≈1 nat per step once the wrong model's bias has
//!   built up (≈1/ω ≈ 60 ms, the filter bandwidth), so the deeper well costs little delay.
//!
//!   The default ([`EstimatorConfig::no_heal_markov`]) keeps that inflow,
//!   `(1 − 0.99999)/6`, for every switch a robot can make — one or more cables more
//!   failed — and gives the switches that would *restore* a failed cable
//!   [`DEFAULT_MARKOV_HEAL_FACTOR`] (1 %) of it: a snapped cable does not come back. So
//!   mode 1's row is the uniform one (the healthy robot's wells are unchanged), and only
//!   the wells of impossible switches are 4.6 nats deeper. Why: after A has failed, the
//!   motion after C snaps is the same in mode 6 (A, C failed) as in mode 4 (C alone) for
//!   as long as cable A would be slack in mode 4's model, and with equal inflow the two
//!   split the weight, which delayed the detection of C by up to a second (`TUNING.md`).
//!   The paper calls its tuned matrix symmetric (§4.2); this one is not, on purpose. A
//!   wrongly chosen mode is still abandoned (§7; `tests/api.rs`): the healing switch it
//!   needs is rarer, not forbidden, and its floor still lets every mode back.
//! - **Probability floor** ([`DEFAULT_PROB_FLOOR`] = 1e-8): every weight is kept ≥ the
//!   floor, then renormalised. It lies below the inflow (1.7e-6 per step), so with the
//!   default matrix it only binds when a likelihood crushes a mode; it guarantees that a
//!   user matrix with zero entries still lets every mode come back. A floor above the
//!   inflow makes the well shallower (more false steps) and keeps wrong modes' own
//!   (biased) history alive.
//! - **Initial covariance**: the measurement variance on the pose, `(15 mm/s)²` on the
//!   velocities: the filter starts from the first measured pose at zero velocity.

use serde::{Deserialize, Serialize};

use rcdpr_plant::{Mode, N_MODES, ParamError};

/// Default probability of staying in mode 1 (no failure) for one 1 ms step; the rest is
/// split evenly over the six other modes, and `(1 − stay)/6` is every mode's probability of
/// a switch to a mode with more cables failed. Tuned (module docs; `TUNING.md`).
pub const DEFAULT_MARKOV_STAY: f64 = 0.99999;

/// Default share of the switch probability `(1 − stay)/6` given to a switch that would
/// restore a failed cable (module docs).
pub const DEFAULT_MARKOV_HEAL_FACTOR: f64 = 0.01;

/// Default probability floor of each mode weight.
pub const DEFAULT_PROB_FLOOR: f64 = 1e-8;

/// Estimator configuration (§4.2, Table 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Markov transition matrix, `markov[i][j]` = `a_ij` = P(mode j+1 at k | mode i+1 at
    /// k−1) (Bar-Shalom's convention, rows sum to 1). Default:
    /// [`EstimatorConfig::no_heal_markov`] with [`DEFAULT_MARKOV_STAY`] and
    /// [`DEFAULT_MARKOV_HEAL_FACTOR`] (tuned, see the module docs; the 2022 setup used a
    /// uniform 0.70 / 0.05).
    pub markov: [[f64; N_MODES]; N_MODES],
    /// Initial mode weights `w_0` (sum 1). Default: certain of mode 1 (no failure) up to
    /// the probability floor.
    pub initial_weights: [f64; N_MODES],
    /// Diagonal of the initial covariance `P_0` of every mode filter (m², m², rad², then
    /// per s²). Default: the measurement variance on the pose, `(15 mm/s)²` on the
    /// velocities (the plant's RMS velocity at rest).
    pub initial_cov: [f64; 6],
    /// Diagonal of the filter's process-noise intensity `Q` (per-step covariance `Q Δt`).
    /// Default Table 1: `diag(1e-10 I3, 1e-3 I3)`.
    pub q: [f64; 6],
    /// Diagonal of the pose measurement covariance `R`. Default Table 1: `1e-5 I3`.
    pub r: [f64; 3],
    /// Floor of every mode weight (weights are floored, then renormalised). 0 disables
    /// it (as in `filterpy`). Must be below `1/7`.
    pub prob_floor: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        let mut initial_weights = [DEFAULT_PROB_FLOOR; N_MODES];
        initial_weights[0] = 1.0 - (N_MODES - 1) as f64 * DEFAULT_PROB_FLOOR;
        Self {
            markov: Self::no_heal_markov(DEFAULT_MARKOV_STAY, DEFAULT_MARKOV_HEAL_FACTOR),
            initial_weights,
            initial_cov: [1e-5, 1e-5, 1e-5, 2.25e-4, 2.25e-4, 2.25e-4],
            q: [1e-10, 1e-10, 1e-10, 1e-3, 1e-3, 1e-3],
            r: [1e-5; 3],
            prob_floor: DEFAULT_PROB_FLOOR,
        }
    }
}

/// Whether `s` is 1 within 1e-9 (false for NaN).
fn sums_to_one(s: f64) -> bool {
    (s - 1.0).abs() <= 1e-9
}

impl EstimatorConfig {
    /// A symmetric Markov matrix with `stay` on the diagonal and `(1 − stay)/6` elsewhere.
    pub fn uniform_markov(stay: f64) -> [[f64; N_MODES]; N_MODES] {
        let off = (1.0 - stay) / (N_MODES - 1) as f64;
        core::array::from_fn(|i| core::array::from_fn(|j| if i == j { stay } else { off }))
    }

    /// A Markov matrix in which cables do not heal: from mode `i`, a switch to a mode `j`
    /// whose failed cables include all of `i`'s (and more) has probability
    /// `(1 − stay)/6`, any other switch (one that would restore a failed cable)
    /// `heal_factor` times that, and the diagonal takes the rest. Mode 1's row is
    /// [`EstimatorConfig::uniform_markov`]'s; `heal_factor = 1` gives that matrix.
    pub fn no_heal_markov(stay: f64, heal_factor: f64) -> [[f64; N_MODES]; N_MODES] {
        let off = (1.0 - stay) / (N_MODES - 1) as f64;
        core::array::from_fn(|i| {
            let from = Mode::ALL[i].failed();
            let mut row: [f64; N_MODES] = core::array::from_fn(|j| {
                let to = Mode::ALL[j].failed();
                let worsens = to != from && to.includes(from);
                match (i == j, worsens) {
                    (true, _) => 0.0,
                    (false, true) => off,
                    (false, false) => off * heal_factor,
                }
            });
            row[i] = 1.0 - row.iter().sum::<f64>();
            row
        })
    }

    /// Check ranges; keys are reported under `prefix` (e.g. `estimator`).
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        let key = |name: String| if prefix.is_empty() { name } else { format!("{prefix}.{name}") };
        for (i, row) in self.markov.iter().enumerate() {
            for (j, a) in row.iter().enumerate() {
                ParamError::in_range(errs, prefix, &format!("markov[{i}][{j}]"), *a, 0.0, 1.0);
            }
            let s: f64 = row.iter().sum();
            if !sums_to_one(s) {
                errs.push(ParamError::new(key(format!("markov[{i}]")), s, "a row summing to 1 (±1e-9)".into()));
            }
        }
        for (i, w) in self.initial_weights.iter().enumerate() {
            ParamError::in_range(errs, prefix, &format!("initial_weights[{i}]"), *w, 0.0, 1.0);
        }
        let s: f64 = self.initial_weights.iter().sum();
        if !sums_to_one(s) {
            errs.push(ParamError::new(key("initial_weights".into()), s, "weights summing to 1 (±1e-9)".into()));
        }
        for (i, v) in self.initial_cov.iter().enumerate() {
            ParamError::positive(errs, prefix, &format!("initial_cov[{i}]"), *v);
        }
        for (i, v) in self.q.iter().enumerate() {
            ParamError::non_negative(errs, prefix, &format!("q[{i}]"), *v);
        }
        for (i, v) in self.r.iter().enumerate() {
            ParamError::positive(errs, prefix, &format!("r[{i}]"), *v);
        }
        if !(self.prob_floor.is_finite() && self.prob_floor >= 0.0 && self.prob_floor < 1.0 / N_MODES as f64) {
            errs.push(ParamError::new(key("prob_floor".into()), self.prob_floor, "a number in [0, 1/7)".into()));
        }
    }

    /// Validate, turning the collected errors into [`crate::EstimatorError::Config`].
    pub fn check(&self) -> Result<(), crate::EstimatorError> {
        let mut errs = Vec::new();
        self.validate("estimator", &mut errs);
        if errs.is_empty() { Ok(()) } else { Err(crate::EstimatorError::Config(errs)) }
    }
}
