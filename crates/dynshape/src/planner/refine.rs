//! Settings of the continuous refinement of the best grasps a search found, shared by the planar
//! ([`super::planar::refine`]) and the spatial ([`super::spatial::refine`]) refinements: how many
//! grasps are refined and the hard budget of evaluations each.

use std::sync::atomic::{AtomicU64, Ordering};

use serde::Serialize;

use crate::error::Error;
use crate::progress::{Progress, ProgressUpdate, REFINEMENT};

/// Largest accepted `plan.refine_evaluations`.
pub const MAX_REFINE_EVALUATIONS: usize = 1_000_000;

/// Default budget of candidate evaluations per start.
pub const DEFAULT_REFINE_EVALUATIONS: usize = 5000;

/// The refinement's settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RefineSettings {
    /// Grid grasps refined, best first (0: none). More than the grid found: all of them.
    pub starts: usize,
    /// Hard budget: candidate evaluations per start.
    pub max_evaluations: usize,
}

impl RefineSettings {
    /// `starts` grid grasps refined with at most `max_evaluations` evaluations each, which must lie
    /// in [1, [`MAX_REFINE_EVALUATIONS`]]; errors name the field of this type.
    pub fn new(starts: usize, max_evaluations: usize) -> Result<Self, Error> {
        if !(1..=MAX_REFINE_EVALUATIONS).contains(&max_evaluations) {
            return Err(Error::invalid(
                "max_evaluations",
                format!("must lie in [1, {MAX_REFINE_EVALUATIONS}], got {max_evaluations}"),
                format!("give the evaluations allowed per start (the default is {DEFAULT_REFINE_EVALUATIONS})"),
            ));
        }
        Ok(RefineSettings { starts, max_evaluations })
    }

    /// Whether no grasp is refined (`starts == 0`).
    pub fn is_off(&self) -> bool {
        self.starts == 0
    }
}

/// The progress of a refinement (stage [`REFINEMENT`]): trial points spent over the starts'
/// budgets; a start that converges before its budget is spent counts its whole budget when it
/// ends, so the total is reached exactly when the last start ends. Shared by the parallel starts.
pub(crate) struct RefineProgress<'a> {
    progress: Progress<'a>,
    done: AtomicU64,
    total: u64,
    budget: u64,
}

impl<'a> RefineProgress<'a> {
    /// The progress of `starts` starts of `budget` trial points each, reported to `progress`.
    pub(crate) fn new(progress: Progress<'a>, starts: usize, budget: usize) -> Self {
        let p = RefineProgress {
            progress,
            done: AtomicU64::new(0),
            total: (starts * budget) as u64,
            budget: budget as u64,
        };
        if starts > 0 {
            p.add(0);
        }
        p
    }

    /// `n` more trial points spent.
    pub(crate) fn add(&self, n: u64) {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        (self.progress)(ProgressUpdate { stage: REFINEMENT, done, total: self.total });
    }

    /// A start ended, [`Self::add`] having reported `reported` of its trial points: the rest of
    /// its budget counts as spent.
    pub(crate) fn finished(&self, reported: u64) {
        self.add(self.budget - reported.min(self.budget));
    }
}

#[cfg(test)]
mod progress_tests {
    use std::sync::Mutex;

    use super::*;

    #[test]
    fn a_refinements_progress_ends_at_its_total_whatever_the_starts_spent() {
        let seen = Mutex::new(Vec::new());
        let record = |u: ProgressUpdate<'_>| seen.lock().unwrap().push((u.stage.to_string(), u.done, u.total));
        let p = RefineProgress::new(&record, 3, 10);
        // A start that spent its budget, reported trial by trial.
        for _ in 0..10 {
            p.add(1);
        }
        p.finished(10);
        // One that converged after 4 trials, reported; one that reported nothing.
        p.add(4);
        p.finished(4);
        p.finished(0);
        let seen = seen.into_inner().unwrap();
        assert_eq!(seen.first(), Some(&(REFINEMENT.to_string(), 0, 30)));
        assert_eq!(seen.last(), Some(&(REFINEMENT.to_string(), 30, 30)));
        assert!(seen.windows(2).all(|w| w[0].1 <= w[1].1), "{seen:?}");
    }
}
