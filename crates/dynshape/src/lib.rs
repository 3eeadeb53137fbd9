//! # dynshape
//!
//! Grasp planning for multi-fingered hands by *dynamics shaping*: choose the grasp so that a task
//! point on the grasped object (a peg tip, a tool tip) stays accurate against unknown joint-torque
//! disturbances.
//!
//! Data flows one way: a [`scenario`] file describes a hand ([`hand`]), an object ([`object`]) and a
//! grasp ([`grasp`]); the whole manipulation system of the paper's eq. (7) is built from them
//! ([`system`]); its linearisation gives the output controllability matrix of eq. (12) and the
//! accuracy measures ([`accuracy`]); [`collision`] tests the hand's links against the object, each
//! other and the palm; an [`analysis`] bundles the results for reporting; the nonlinear
//! [`simulation`] checks the linear predictions by Monte Carlo; [`sweep`] maps an analysis over two
//! scenario fields; the [`planner`] searches object poses and contacts for the grasp that best
//! shapes them (Section V); [`report`] renders results as JSON and text and records their
//! provenance; `figures` draws the results (SVG and PNG); [`pipeline`] holds the commands
//! (analyze, simulate, map, plan, reproduce) that every front end calls, and [`progress`] is the
//! one progress-callback type of every long computation.
//!
//! Cargo features: `figures` (on by default) provides the `figures` module, the
//! figures of the [`pipeline`] commands and `pipeline::reproduce`; it pulls in plotters and an embedded font. A physics-only
//! user depends on `dynshape` with `default-features = false`.
//!
//! ## Layers
//!
//! Each layer uses only the layers before it:
//!
//! ```text
//! scenario (TOML schema, overrides, ScenarioError)
//!   -> settings (scenario::settings: schema sections to each layer's own settings type)
//!   -> model    (hand, object, grasp, system: SystemModel, ObjectPose;
//!                collision: HandCollisionModel, ObjectCollision -> CollisionReport)
//!   -> analysis (accuracy, analysis: AnalysisOptions -> Analysis; simulation: DisturbanceModel)
//!   -> plan     (planner: PlanSettings, RefineSettings -> Plan)
//!   -> report   (sweep, report, figures)
//!   -> pipeline (the commands; the CLI and the Python extension above it)
//! ```
//!
//! The layers below `scenario` never see the file format: the simulation takes a
//! [`simulation::DisturbanceModel`], the planner a [`planner::PlanSettings`] and a
//! [`planner::refine::RefineSettings`], the analysis an [`analysis::AnalysisOptions`] (its
//! collision test a [`collision::CollisionSettings`]). They check
//! the physical meaning of their own settings and name the fields of their own types; the
//! conversion from the schema ([`scenario::settings`], and the methods of
//! [`scenario::BuiltScenario`]) turns those names into the scenario's field paths. Each default is
//! defined once, in the layer it belongs to (e.g. [`planner::space::paper`],
//! [`simulation::disturbance::PAPER_RUNS`]), and the schema refers to it. Bad input is an
//! [`Error`] (a field, what is wrong, the fix) or, with its origin, a [`scenario::ScenarioError`];
//! a grasp that cannot be realised is an [`Infeasibility`], a reported result. [`sweep`] and
//! [`pipeline`] sit above `scenario`: they re-read scenario text with more overrides.
//!
//! Units are SI throughout: metres, kilograms, seconds, newtons, radians. Every vector is expressed
//! in the hand frame unless its doc comment says otherwise.
//!
//! Planar and spatial systems share one physics: kinematics and dynamics are always computed in 3-D,
//! and a planar system is the spatial one restricted to a plane by selection ([`space`]).

#![warn(missing_docs)]

pub mod accuracy;
pub mod analysis;
pub mod budget;
pub mod collision;
pub mod error;
#[cfg(feature = "figures")]
pub mod figures;
#[cfg(any(test, feature = "fuzzing"))]
pub mod fuzzing;
pub mod grasp;
pub mod hand;
pub mod linalg;
pub mod object;
pub mod output;
pub mod pipeline;
pub mod planner;
pub mod progress;
pub mod report;
pub mod robustness;
pub mod rotation;
pub mod scenario;
pub mod simulation;
pub mod space;
pub mod sweep;
pub mod system;
#[cfg(test)]
pub(crate) mod testing;

pub use error::{Error, Infeasibility};
