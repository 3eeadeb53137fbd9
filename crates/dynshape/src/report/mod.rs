//! What a front end shows of a result: the provenance every JSON result records
//! ([`provenance`]), the JSON objects of the commands ([`json`]), and the readable text summaries
//! of an analysis, a Monte Carlo simulation, a map and a plan ([`summary`], [`plan_summary`]). The
//! summaries are [`std::fmt::Display`] values, so a caller prints them, renders them to a `String`
//! (`to_string()`) or writes them into any [`std::fmt::Write`]; the `dynshape` command prints
//! them unchanged.

pub mod finite;
pub mod json;
pub mod plan_summary;
pub mod provenance;
pub mod summary;

pub use finite::{NonFiniteOutput, check_finite};
pub use json::ReportError;
pub use plan_summary::{PlanSummary, PlanView, RefinementSummary, SpatialRefinementSummary};
pub use provenance::{PROGRAM, Program, Provenance};
pub use summary::{AnalysisSummary, MapSummary, MonteCarloSummary, fmt_vec};
