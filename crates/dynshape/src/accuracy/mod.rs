//! Task accuracy against joint-torque disturbances (Section III): the linearised model of
//! eqs. (9)-(11), the output controllability matrix of eq. (12) with its singular values, vectors
//! and condition number (13), the precision criterion (an axis or a plane within a tolerance of
//! the smallest singular vectors), the task point's covariance predicted by the linear model, and the probability that the task
//! point's error stays within a clearance.

pub mod covariance;
pub mod linearization;
pub mod output_controllability;
pub mod precision;
pub mod success;

#[cfg(test)]
mod task_tests;
#[cfg(test)]
mod tests;
