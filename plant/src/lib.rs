//! The reconfigurable cable-driven parallel robot of Raman et al. (2023) as a pure library:
//! geometry and inverse kinematics, the end-effector dynamics written once and generic over
//! the scalar (so estimator and controller take exact derivatives of the same code), and
//! the simulated plant with actuator dynamics, failures and noise.
//!
//! No I/O and no clock: every function takes the time it needs as an argument.

mod dynamics;
mod error;
mod kinematics;
mod model;
mod params;
mod plant;
mod scalar;

pub use dynamics::{
    DynamicsEval, Joints, cable_energy, eval, f, jacobian_q, jacobian_x, mechanical_energy, stiffness, tensions, wrench,
};
pub use error::ParamError;
pub use kinematics::{CableGeometry, cable_geometry, wrench_matrix, wrench_matrix_of};
pub use model::{Body, Cable, CableSet, Geometry, Mode, MotionModel, N_CABLES, N_MODES, Robot};
pub use params::{CableFailure, NoiseParams, PlantParams, SliderParams, WinchParams};
pub use plant::{JointCommand, Plant, PlantMeasurement, PlantState, PlantTruth};
pub use scalar::{Dual, Scalar};
