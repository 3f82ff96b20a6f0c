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
//!
//! ```
//! use rcdpr_estimator::{EstimatorConfig, RobotImm};
//! use rcdpr_plant::{Joints, Mode, Robot};
//!
//! let x0 = [0.43, 0.43, 0.785, 0.0, 0.0, 0.0];
//! let mut imm = RobotImm::new(Robot::default(), &EstimatorConfig::default(), x0)?;
//! let joints = Joints { ls: [0.28; 4], lc: [0.30; 4] }; // measured q̃'
//! let e = imm.step(1e-3, &[0.431, 0.429, 0.786], &joints)?; // dt, measured pose ỹ
//! assert_eq!(e.most_probable, Mode::ALL[0]);
//! # Ok::<(), rcdpr_estimator::EstimatorError>(())
//! ```

mod config;
pub mod ekf;
mod error;
pub mod imm;
mod robot;

pub use config::{DEFAULT_MARKOV_HEAL_FACTOR, DEFAULT_MARKOV_STAY, DEFAULT_PROB_FLOOR, EstimatorConfig};
pub use error::EstimatorError;
pub use imm::{Imm, ImmParams, ModeBank, normalize_log};
pub use robot::{Estimate, RobotImm, RobotModes};
