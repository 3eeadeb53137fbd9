//! Settings of the continuous refinement of the best grasps a search found, shared by the planar
//! ([`super::planar::refine`]) and the spatial ([`super::spatial::refine`]) refinements: how many
//! grasps are refined and the hard budget of evaluations each.

use serde::Serialize;

use crate::error::Error;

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
