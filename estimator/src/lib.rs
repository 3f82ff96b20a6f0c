//! IMM cable-failure estimator (§3.3, §4 of Raman et al. 2023): a bank of seven extended
//! Kalman filters, one per working mode, mixed by an Interacting Multiple Model filter and
//! run at 1 kHz on end-effector pose measurements and measured joints.
//!
//! - [`ekf`]: one model-matched EKF (propagation eq. 11, Joseph update eqs. 12–13).
//! - [`imm`]: the generic IMM (eqs. 9–15) over any [`ModeBank`].
//! - [`RobotImm`]: the seven-mode bank of the robot, with its [`Estimate`].
//! - [`EstimatorConfig`]: the `[estimator]` scenario section and its tuning.
//!
//! Pure and allocation-free in the step: time comes in as `dt`, nothing is read from a
//! clock or a file.

mod config;
pub mod ekf;
mod error;
pub mod imm;
mod robot;

pub use config::{DEFAULT_MARKOV_STAY, DEFAULT_PROB_FLOOR, EstimatorConfig};
pub use error::EstimatorError;
pub use imm::{Imm, ImmParams, ModeBank, normalize_log};
pub use robot::{Estimate, RobotImm, RobotModes};
