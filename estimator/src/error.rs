//! The typed errors of the estimator: bad input refused before it can corrupt the filter
//! state, and numerical failures detected instead of propagated as NaN.
//!
//! A step that returns an error leaves the filter exactly as it was before the call.

use rcdpr_plant::ParamError;

/// Why the estimator refused a step (or a construction).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    /// The time step is not a finite number > 0.
    #[error("time step dt = {0} s: expected a finite number > 0")]
    BadTimeStep(f64),
    /// A component of the pose measurement `ỹ` is NaN or infinite.
    #[error("pose measurement component {index} is {value}: expected a finite number")]
    NonFiniteMeasurement {
        /// Component 0..3 (`x`, `y`, `φ`).
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A measured joint `q̃'` is NaN or infinite, or a payout is not positive (the
    /// free-length stiffness `k0 / l_c` needs `l_c > 0`).
    #[error(
        "measured joint {index} (0..4 sliders l_s, 4..8 payouts l_c) is {value}: expected a finite number (payouts > 0)"
    )]
    BadJoints {
        /// Index into `[l_s, l_c]`.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// The state given to the constructor or to `reset` is not finite.
    #[error("initial state component {index} is {value}: expected a finite number")]
    NonFiniteState {
        /// Component 0..6.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A step's combined estimate `x̂⁺` came out non-finite (never published).
    #[error("combined estimate component {index} is {value}: the filter diverged")]
    NonFiniteEstimate {
        /// Component 0..6.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// A mode's model produced a non-finite prediction (e.g. a mixed pose on an anchor).
    #[error("mode index {mode}: the motion model produced a non-finite prediction")]
    NonFinitePrediction {
        /// Mode index 0..K.
        mode: usize,
    },
    /// A covariance that must be symmetric positive definite is not (its Cholesky
    /// factorisation failed).
    #[error("mode index {mode}: {what} is not positive definite")]
    NotPositiveDefinite {
        /// Mode index 0..K (for the combined covariance: K).
        mode: usize,
        /// Which matrix: "innovation covariance E", "posterior covariance P+", …
        what: &'static str,
    },
    /// The configuration did not validate.
    #[error("invalid estimator configuration: {}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Config(Vec<ParamError>),
}
