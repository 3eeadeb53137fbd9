//! Shards of a 3-D search: the search's fixed batches of poses ([`super::search::Schedule`], the
//! same for every shard: the sampling and the order are drawn from `plan.seed`) split into `N`
//! contiguous ranges ([`Part`]); a shard searches its range and keeps its counts and every
//! survivor of the criterion ([`SpatialPart`]); the merge sums the counts, ranks the survivors
//! of all shards by the search's total order and runs stage 4 (collisions, grip) and the
//! refinement on them as the whole search does after its last batch. So the merged plan equals
//! the unsharded one, whatever `N` and the order of the shards.
//!
//! A shard keeps every survivor, not only its best `top_k`: stage 4 drops colliding and
//! infeasible grasps, so the merged ranking may need survivors below any shard's `top_k`-th.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::search::{
    self, POSE_BATCH, PoseCounts, SearchControl, SearchOutcome, SearchProgress, Survivor, SurvivorRecord,
};
use super::{Setup, SpatialPlan, SpatialPlanSettings, finish};
use crate::analysis::AnalysisOptions;
use crate::error::Error;
use crate::hand::collision::HandCollisionGeometry;
use crate::planner::part::{Part, check_cover};
use crate::progress::{Cancel, Progress};
use crate::system::SystemModel;

/// What a shard of a 3-D search found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialPart {
    /// Which part.
    pub part: Part,
    /// Its batches of [`POSE_BATCH`] poses, `[start, end)`.
    pub batch_range: [u64; 2],
    /// Batches of the whole search.
    pub batches: u64,
    /// Candidates in the space (poses x force-closure sets).
    pub space: u64,
    /// Candidates the whole search evaluates.
    pub candidates: u64,
    /// Poses this part visited.
    pub poses_visited: u64,
    /// This part's counts.
    pub counts: PoseCounts,
    /// Every survivor of the criterion in this part, ranked (`c` and the angle as `f64` bits).
    pub survivors: Vec<SurvivorRecord>,
    /// Wall-clock time of this part's search, s.
    pub search_s: f64,
}

/// The field the errors of a merge name.
const FIELD: &str = "shards";

/// Search part `part` of `settings`' space of `model` (stages 1-3; stage 4 runs at the merge).
/// `Ok(None)` when `cancel` stopped it (a shard is complete or nothing).
///
/// # Errors
/// As [`super::plan_spatial`], and a wall-clock budget (`plan.budget_s`: a shard must search its
/// whole part, so that the merge equals the whole search).
pub fn search_spatial_part(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    part: Part,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<SpatialPart>, Error> {
    if settings.budget_s.is_some() {
        return Err(Error::invalid(
            "plan.budget_s",
            "a shard searches its whole part: a wall-clock budget would make the merge depend on the machines",
            "drop plan.budget_s (and a --budget in seconds); bound the search by plan.budget_evaluations",
        ));
    }
    let start = Instant::now();
    let setup = Setup::new(model, settings, None)?;
    let input = setup.input(model, settings, options);
    let t1 = Instant::now();
    let control = SearchControl { cancel, resume: None };
    let outcome = search::search_part(&input, progress, start, control, Some(part))?;
    if outcome.interrupted {
        return Ok(None);
    }
    let batches = outcome.progress.batches;
    let range = part.range(batches as usize);
    Ok(Some(SpatialPart {
        part,
        batch_range: [range.start as u64, range.end as u64],
        batches,
        space: outcome.space,
        candidates: outcome.progress.candidates,
        poses_visited: outcome.poses_visited,
        counts: outcome.counts,
        survivors: outcome.survivors.iter().map(SurvivorRecord::from).collect(),
        search_s: t1.elapsed().as_secs_f64(),
    }))
}

/// The plan of the whole search from its parts `parts` (every part of one search, any order):
/// the counts summed, the survivors ranked, then stage 4 and the refinement, as
/// [`super::plan_spatial`] of `model`, `settings`, `options` and `geometry` gives.
///
/// # Errors
/// As [`super::plan_spatial`], and parts that are not the parts of this search (another space, a
/// gap or an overlap of their ranges, a survivor that is no candidate of the space): the field
/// `shards` is named.
pub fn merge_spatial_parts(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    geometry: Option<&HandCollisionGeometry>,
    parts: &[SpatialPart],
) -> Result<SpatialPlan, Error> {
    let start = Instant::now();
    let setup = Setup::new(model, settings, geometry)?;
    let input = setup.input(model, settings, options);
    let schedule = search::schedule(&input)?;
    let batches = schedule.batches() as u64;
    let candidates = schedule.candidates(settings);
    let fix = "merge the shards that `dynshape plan SCENARIO --shard I/N` wrote for one scenario, with the same \
               overrides and program version";
    let refuse = |what: String| Error::invalid(FIELD, what, fix);
    for p in parts {
        let range = p.part.range(batches as usize);
        if p.space != schedule.space || p.batches != batches || p.candidates != candidates {
            return Err(refuse(format!(
                "shard {} searched a space of {} candidates in {} batches; this search has {} in {batches}",
                p.part, p.space, p.batches, schedule.space
            )));
        }
        if p.batch_range != [range.start as u64, range.end as u64] {
            return Err(refuse(format!("shard {} holds batches {:?}, not its part {range:?}", p.part, p.batch_range)));
        }
    }
    let ranges: Vec<[u64; 2]> = parts.iter().map(|p| p.batch_range).collect();
    check_cover(&ranges, batches).map_err(|e| refuse(format!("the shards do not cover the search: {e}")))?;
    let mut counts = PoseCounts::default();
    let mut survivors: Vec<Survivor> = Vec::new();
    let (mut visited, mut search_s) = (0u64, 0.0);
    for p in parts {
        counts.add(&p.counts);
        visited += p.poses_visited;
        search_s += p.search_s;
        for (k, &SurvivorRecord(pose, subset, set, c, a)) in p.survivors.iter().enumerate() {
            let known = setup.subsets.get(subset as usize).is_some_and(|s| s.closed.binary_search(&set).is_ok());
            let (c, a) = (f64::from_bits(c), f64::from_bits(a));
            if (pose as usize) >= settings.pose_count() || !known || !c.is_finite() || !a.is_finite() {
                return Err(refuse(format!("survivor {k} of shard {} is not a candidate of this search", p.part)));
            }
            survivors.push(Survivor { condition_number: c, angle_deg: a, pose, subset, set });
        }
    }
    let poses = schedule.poses.len() as u64;
    if counts.evaluated != candidates || visited != poses {
        return Err(refuse(format!(
            "the shards evaluated {} candidates at {visited} poses; the search evaluates {candidates} at {poses}",
            counts.evaluated
        )));
    }
    survivors.sort_by(Survivor::rank_cmp);
    debug_assert_eq!(poses.div_ceil(POSE_BATCH as u64), batches);
    let outcome = SearchOutcome {
        survivors,
        counts,
        poses_visited: visited,
        exhaustive: schedule.exhaustive,
        stopped_by_time: false,
        interrupted: false,
        space: schedule.space,
        progress: SearchProgress {
            batches_done: batches,
            batches,
            poses_done: poses,
            poses,
            candidates_done: counts.evaluated,
            candidates,
        },
        evaluated_here: counts.evaluated,
        state: None,
    };
    let setup_s = start.elapsed().as_secs_f64();
    Ok(finish(model, settings, options, setup, outcome, (setup_s, search_s, Instant::now()), crate::progress::SILENT))
}
