//! Nonlinear simulation of the whole manipulation system under joint-torque disturbances, and the
//! Monte Carlo check of the linear accuracy predictions (Section III-C of the paper, and the
//! closed-form covariances of [`crate::accuracy::covariance`]).
//!
//! - [`dynamics`]: forward dynamics of eq. (7) with the velocity terms `h_sys`, integrated by a
//!   fourth-order Runge-Kutta method on the object's pose (rotations through the exponential map),
//!   with the friction constraint of eq. (8) checked along the motion.
//! - [`disturbance`]: seeded Gaussian joint-torque disturbances `d` of eq. (3), white noise held
//!   over a sample period or one draw held over the horizon.
//! - [`export`]: each run's disturbance and trajectory as CSV with a JSON index, for replay.
//! - [`monte_carlo`]: many runs, the scatter of the task point and its agreement with the linear
//!   model's prediction at the run count.

pub mod disturbance;
pub mod dynamics;
pub mod export;
pub mod monte_carlo;

pub use disturbance::{DisturbanceKind, DisturbanceModel};

use crate::error::{Error, Infeasibility};

/// Why a simulation could not be started.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimulationError {
    /// Bad settings (step, horizon, sample period, run count).
    #[error(transparent)]
    Invalid(#[from] Error),
    /// The grasp cannot be realised at the starting pose, so there is nothing to simulate.
    #[error("the grasp at the starting pose is infeasible: {0}")]
    Infeasible(#[from] Infeasibility),
}
