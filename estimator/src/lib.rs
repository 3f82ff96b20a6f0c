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
//! ## Speed
//!
//! Issue 30 asks for the seven-EKF step at its floor. Counting each add, subtract and
//! multiply (a multiply-add is two), one [`RobotImm::step`] does ≈ 14 100 flops, ≈ 7 100
//! multiply-add pairs:
//!
//! | stage | flops |
//! |---|---|
//! | mixing: `c̄`, weights, `x⁰ʲ`, the shared `M_i`, seven spreads ([`imm`]) | ≈ 4 050 |
//! | the modes' `f` and `∂a/∂x_e` over the taut cables (20 of 28 at the paper's modes) | ≈ 2 430 |
//! | `x⁻`, `Φ` | ≈ 280 |
//! | `Φ P Φᵀ + Q_d` without `Φ`'s identity and zero blocks, one triangle | ≈ 2 100 |
//! | update: Cholesky of `E`, `K`, Joseph `P⁺` (one triangle), likelihood | ≈ 3 870 |
//! | the seven `P⁺` positive-definiteness checks (`LDLᵀ`) | ≈ 600 |
//! | weights, combination, its checks | ≈ 800 |
//!
//! plus ≈ 175 divisions, 49 square roots and 28 libm calls (`sin_cos`, `ln`, `exp`).
//! `cargo bench -p rcdpr-estimator --bench imm_step`'s `fma_throughput` measures
//! ≈ 11.9 G multiply-adds/s on this machine when it is quiet (1.34 µs for 16 000; 8.2–8.5
//! G/s under the load of other jobs), so the multiply-adds alone take ≈ 0.6 µs; the
//! divisions, roots and calls are not timed by the bench (if each costs ten multiply-adds,
//! ≈ 0.2 µs more). Floor ≈ 0.6–0.8 µs. The step measures ≈ 1.78 µs beside the
//! pre-issue-30 step's ≈ 2.75 µs in the same run (1.55×, quiet machine): ≈ 2.2–3× its
//! floor, the rest being the scalar code's loads, stores and dependency chains (nothing
//! is vectorised across the modes: the build targets baseline x86-64 and an attempt with
//! the modes side by side in lanes made the step slower). The Joseph form's gain-residual
//! term `G Kᵀ` costs ≈ 10 % of the step and is kept (eq. 12).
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
