//! The commands, one function each, shared by every front end: [`analyze()`], [`simulate()`],
//! [`map()`], [`plan()`], [`reproduce()`] and the [`scenarios`] listing. A command takes a request
//! (the scenario's source and overrides, the flags, an optional output directory) and the
//! front end's [`Hooks`] (progress, cancellation, live notes), makes every decision (the planner
//! by the scenario's dimension, the work-budget checks, what is drawn and written) and returns a
//! [`CommandResult`]: the typed result, the JSON, the readable summary, the [`Outcome`], the
//! figures written and the notes for the user. The command line and the Python extension only
//! map their arguments to a request and the result to their own output.
//!
//! Below the commands: the disturbance scatter of a grasp ([`scatter`]), and the figures every
//! command draws ([`draw`], with the `figures` feature).

pub mod analyze;
pub mod batch;
pub mod command;
pub mod draw;
pub mod map;
pub mod plan;
#[cfg(feature = "figures")]
pub mod reproduce;
pub mod robustness;
pub mod scatter;
pub mod scenarios;
pub mod shard;
pub mod simulate;

pub use analyze::{AnalyzeRequest, analyze, analyze_scenario};
pub use batch::{BatchObjects, BatchRequest, BatchSummary, plan_batch};
pub use command::{
    CommandError, CommandResult, EXIT_INFEASIBLE, EXIT_INTERRUPTED, Hooks, Input, Outcome, Source, error_text,
    is_non_finite, load, load_text,
};
#[cfg(feature = "figures")]
pub use draw::draw_grasp;
pub use map::{AxisRequest, Map, MapRequest, map};
pub use plan::{
    DEFAULT_REFINE_STARTS, PlanBudget, PlanFlags, PlanRequest, PlanResult, RefineRequest, plan, plan_spatial_scenario,
    plan_spatial_scenario_with, spatial_checkpoint,
};
#[cfg(feature = "figures")]
pub use reproduce::reproduce;
pub use robustness::{Robustness, RobustnessRequest, robustness};
pub use scatter::{DisturbanceScatter, check_simulation_budget, disturbance_scatter, disturbance_scatter_cancellable};
pub use scenarios::{export_scenario, scenarios};
pub use shard::{MergeRequest, ShardFile, ShardRequest, merge, merge_shards, plan_shard};
pub use simulate::{SimulateRequest, Simulation, simulate};

#[cfg(test)]
#[path = "metrics_table_tests.rs"]
mod metrics_table_tests;
