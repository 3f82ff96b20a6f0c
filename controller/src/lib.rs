//! Fault-tolerant controller (§5).

pub mod config;
pub mod controller;
pub mod feedforward;
pub mod fk;
pub mod indices;
pub mod lqr;
pub mod mixing;
pub mod path;
pub mod predict;
pub mod redundancy;
pub mod riccati;
pub mod tension;

pub use config::{ConfirmedWeightSet, ControllerConfig, JointLimitsConfig, LqrWeightSet, LqrWeights, Reference};
pub use controller::{CommandReport, Controller, ControllerError, PlanReport};
pub use feedforward::{
    CarrotAnchor, FeedforwardBank, FeedforwardConfig, FeedforwardError, ModeFeedforward, ModeInitError, ModeTarget,
    PerMotionModel, SliderOrigin, WinchModel, initial_configuration, mode_initial_configuration,
};
pub use fk::{FkError, FkOptions, FkSolution, forward_kinematics};
pub use indices::{Indices, manipulability, wrench_quality};
pub use lqr::{GainUpdate, Lqr, LqrBank, LqrDesign, LqrError, LqrInputs};
pub use mixing::{JointLimits, MixError, mix, normalise_weights};
pub use path::{CarrotFollower, Guidance, Path, PathError, RejoinConfig};
pub use predict::{DelayCompensation, DelayConfig, Predictor};
pub use redundancy::{SliderOptimum, SliderSearchConfig, optimal_sliders, threshold_sliders};
pub use riccati::{DareSolution, RiccatiError, SdaOptions, dare_residual, discrete_gain, solve_dare, spectral_radius};
pub use tension::{TensionError, TensionSolution, tension_distribution, winch_setpoints_approx, winch_setpoints_exact};
