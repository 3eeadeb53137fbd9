//! # dynshape
//!
//! Grasp planning for multi-fingered hands by *dynamics shaping*: choose the grasp so that a task
//! point on the grasped object (a peg tip, a tool tip) stays accurate against unknown joint-torque
//! disturbances.
//!
//! Data flows one way: a [`scenario`] file describes a hand ([`hand`]), an object ([`object`]) and a
//! grasp ([`grasp`]); the whole manipulation system of the paper's eq. (7) is built from them
//! ([`system`]); its linearisation gives the output controllability matrix of eq. (12) and the
//! accuracy measures ([`accuracy`]); an [`analysis`] bundles the results for reporting; the nonlinear
//! [`simulation`] checks the linear predictions by Monte Carlo; [`sweep`] maps an analysis over two
//! scenario fields; the [`planner`] searches object poses and contacts for the grasp that best
//! shapes them (Section V); [`figures`] draws the results (SVG and PNG) and [`reproduce`]
//! regenerates the paper's figures.
//!
//! Units are SI throughout: metres, kilograms, seconds, newtons, radians. Every vector is expressed
//! in the hand frame unless its doc comment says otherwise.
//!
//! Planar and spatial systems share one physics: kinematics and dynamics are always computed in 3-D,
//! and a planar system is the spatial one restricted to a plane by selection ([`space`]).

#![warn(missing_docs)]

pub mod accuracy;
pub mod analysis;
pub mod error;
pub mod figures;
pub mod grasp;
pub mod hand;
pub mod linalg;
pub mod object;
pub mod planner;
pub mod reproduce;
pub mod rotation;
pub mod scenario;
pub mod simulation;
pub mod space;
pub mod sweep;
pub mod system;
#[cfg(test)]
pub(crate) mod testing;

pub use error::{Error, Infeasibility};
