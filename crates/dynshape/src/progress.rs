//! One progress-callback type for every long computation: the planner's search over poses and its
//! refinement, the Monte Carlo runs, the map's nodes and the reproduction of the paper's figures.
//!
//! A [`Progress`] is a plain callback, so a front end can drive a progress bar, a log line or a
//! notebook widget from it; [`SILENT`] ignores every update. Callbacks may be called from any
//! thread (the planner and the Monte Carlo runs are parallel), hence the `Sync` bound, and they are
//! called once per unit of work (a pose, a run, a node), never per candidate grasp, so that the
//! planner's hot loop stays free of them.

use std::sync::atomic::{AtomicBool, Ordering};

/// How far a computation has come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProgressUpdate<'s> {
    /// What is running, e.g. `"planning"` or `"Fig. 3 Monte Carlo"`.
    pub stage: &'s str,
    /// Units of work finished so far (poses, runs, nodes). Updates from several threads can arrive
    /// out of order, so a bar should treat `done` as a position, not as an increment.
    pub done: u64,
    /// Units of work in this stage.
    pub total: u64,
}

/// The stage of the planners' search over poses.
pub const PLANNING: &str = "planning";
/// The stage of the planners' continuous refinement of their best grasps.
pub const REFINEMENT: &str = "refinement";

/// What `done` and `total` count in the library's stage `stage` (a progress bar's unit), read
/// from the stage's last word so that relabelled stages keep theirs (`"Fig. 7 planning"`):
/// `"poses"` for [`PLANNING`], `"trial points"` for [`REFINEMENT`], `"runs"` for the Monte Carlo
/// runs and their export, `"nodes"` for a map, `"draws"` for the robustness analysis' perturbed
/// models (and the plan's robust ranking), `"steps"` otherwise.
pub fn unit(stage: &str) -> &'static str {
    let ends = |s: &str| stage.ends_with(s);
    if ends(PLANNING) {
        "poses"
    } else if ends(REFINEMENT) {
        "trial points"
    } else if ends("Monte Carlo") || ends("write runs") {
        "runs"
    } else if ends("map") {
        "nodes"
    } else if ends("robustness") || ends("robust ranking") {
        "draws"
    } else {
        "steps"
    }
}

/// A progress callback (see the module documentation).
pub type Progress<'a> = &'a (dyn Fn(ProgressUpdate<'_>) + Sync);

/// The callback that ignores every update.
pub const SILENT: Progress<'static> = &|_: ProgressUpdate<'_>| {};

/// A request to stop a long computation early, made from another thread (a front end's Ctrl-C).
///
/// The cancellable entry points ([`crate::planner::planar::plan_and_refine_cancellable`],
/// [`crate::simulation::monte_carlo::monte_carlo_cancellable`],
/// [`crate::sweep::condition_map_cancellable`], [`crate::pipeline::disturbance_scatter_cancellable`])
/// check it once per unit of work (a pose, a run, a node), skip the units left once it is set, and
/// then return `None` instead of a result: a cancelled computation has no partial result. The 3-D
/// planner ([`crate::planner::spatial::plan_spatial_with`],
/// [`crate::pipeline::plan_spatial_scenario_with`]) is the exception: it checks the request
/// between batches of poses and returns the grasps found so far, marked `interrupted`, with the
/// state to resume from.
#[derive(Debug, Default)]
pub struct Cancel(AtomicBool);

impl Cancel {
    /// A request not (yet) made.
    pub const fn new() -> Self {
        Cancel(AtomicBool::new(false))
    }

    /// Ask the computation to stop (from any thread).
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether [`Cancel::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// The request that is never made: what the non-cancellable entry points pass.
pub static NEVER: Cancel = Cancel::new();

/// `progress`, with every update's stage replaced by `stage` (a caller's name for a sub-task, e.g.
/// the reproduction's `"Fig. 7 planning"` around the planner's `"planning"`).
pub fn relabel<'a>(progress: Progress<'a>, stage: &'a str) -> impl Fn(ProgressUpdate<'_>) + Sync + 'a {
    move |u: ProgressUpdate<'_>| progress(ProgressUpdate { stage, ..u })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn every_stage_the_library_reports_has_its_unit() {
        assert_eq!(unit(PLANNING), "poses");
        assert_eq!(unit("Fig. 7 planning"), "poses");
        assert_eq!(unit(REFINEMENT), "trial points");
        assert_eq!(unit("Fig. 3 Monte Carlo"), "runs");
        assert_eq!(unit("write runs"), "runs");
        assert_eq!(unit("Fig. 5 map"), "nodes");
        assert_eq!(unit("robustness"), "draws");
        assert_eq!(unit("robust ranking"), "draws");
        assert_eq!(unit("something else"), "steps");
    }

    #[test]
    fn relabel_keeps_the_counts_and_replaces_the_stage() {
        let seen = Mutex::new(Vec::new());
        let record = |u: ProgressUpdate<'_>| seen.lock().unwrap().push((u.stage.to_string(), u.done, u.total));
        let outer = relabel(&record, "Fig. 7 planning");
        outer(ProgressUpdate { stage: "planning", done: 4, total: 9 });
        SILENT(ProgressUpdate { stage: "ignored", done: 1, total: 1 });
        assert_eq!(*seen.lock().unwrap(), vec![("Fig. 7 planning".to_string(), 4, 9)]);
    }

    #[test]
    fn a_cancel_request_is_seen_from_another_thread() {
        let c = Cancel::new();
        assert!(!c.is_cancelled());
        std::thread::scope(|s| {
            s.spawn(|| c.cancel());
        });
        assert!(c.is_cancelled());
        assert!(!NEVER.is_cancelled());
    }
}
