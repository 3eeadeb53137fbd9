//! Shards of a planar search: the grid's poses split into `N` contiguous ranges ([`Part`]); a
//! shard searches its poses and keeps its counts and its best `top_k` ([`PlanarPart`]); the merge
//! sums the counts, keeps the best `top_k` of the shards' lists by the ranking's total order (ties
//! by pose and contact indices, see [`crate::planner::top_k`]) and re-analyses and refines them as
//! the whole search does. The best `top_k` of the whole grid are among the shards' best `top_k`,
//! so the merged plan equals the unsharded one, whatever `N` and the order of the shards.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::search::{RawCounts, search_poses};
use super::{Plan, PlanSettings, finish, with_search};
use crate::analysis::AnalysisOptions;
use crate::error::Error;
use crate::planner::part::{Part, check_cover};
use crate::planner::refine::RefineSettings;
use crate::planner::top_k::{Ranked, TopK};
use crate::progress::{Cancel, Progress};
use crate::system::SystemModel;

/// A ranked candidate as a shard stores it: `[c bits, pose, contact a, contact b]`, `c` as the
/// bits of its `f64` (`f64::to_bits`), so that the merge ranks exactly the same values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RankedRecord(pub u64, pub u32, pub u32, pub u32);

/// What a shard of a planar search found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarPart {
    /// Which part.
    pub part: Part,
    /// Its poses, `[start, end)` (pose indices of the grid).
    pub pose_range: [u64; 2],
    /// Poses of the grid.
    pub poses: u64,
    /// Contact candidates along the allowed faces.
    pub contact_points: u64,
    /// The candidates that fell out at each stage, in this part.
    pub counts: RawCounts,
    /// This part's best `top_k`, best first.
    pub top: Vec<RankedRecord>,
    /// Wall-clock time of this part's search, s.
    pub search_s: f64,
}

/// Search part `part` of `settings`' grid for `model`; `Ok(None)` when `cancel` stopped it.
///
/// # Errors
/// As [`super::plan`].
pub fn search_planar_part(
    model: &SystemModel,
    settings: &PlanSettings,
    options: &AnalysisOptions,
    part: Part,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<PlanarPart>, Error> {
    with_search(model, settings, options, |input, isa, _| {
        let t1 = Instant::now();
        let poses = settings.pose_count();
        let range = part.range(poses);
        let (counts, top) = search_poses(input, isa, progress, cancel, range.clone());
        if cancel.is_cancelled() {
            return Ok(None);
        }
        Ok(Some(PlanarPart {
            part,
            pose_range: [range.start as u64, range.end as u64],
            poses: poses as u64,
            contact_points: input.candidates.len() as u64,
            counts,
            top: top.iter().map(|r| RankedRecord(r.c.to_bits(), r.pose, r.a, r.b)).collect(),
            search_s: t1.elapsed().as_secs_f64(),
        }))
    })
}

/// The plan of the whole grid from its parts `parts` (every part of one search, any order), then
/// refined by `refine_settings`: what [`super::plan_and_refine`] gives.
///
/// # Errors
/// As [`super::plan`], and parts that are not the parts of this search (another grid, a gap or an
/// overlap of their poses, a candidate outside the grid): the field `shards` is named.
pub fn merge_planar_parts(
    model: &SystemModel,
    settings: &PlanSettings,
    refine_settings: &RefineSettings,
    options: &AnalysisOptions,
    parts: &[PlanarPart],
) -> Result<Plan, Error> {
    let fix = "merge the shards that `dynshape plan SCENARIO --shard I/N` wrote for one scenario, with the same \
               overrides and program version";
    let refuse = |what: String| Error::invalid("shards", what, fix);
    let mut plan = with_search(model, settings, options, |input, isa, t0| {
        let poses = settings.pose_count() as u64;
        let n = input.candidates.len() as u32;
        let k = settings.top_k;
        let mut counts = RawCounts::default();
        let mut top = TopK::new(k);
        let mut search_s = 0.0;
        for p in parts {
            let range = p.part.range(poses as usize);
            if p.poses != poses || p.contact_points != u64::from(n) {
                return Err(refuse(format!(
                    "shard {} searched {} poses and {} contact points; this grid has {poses} and {n}",
                    p.part, p.poses, p.contact_points
                )));
            }
            if p.pose_range != [range.start as u64, range.end as u64] || p.top.len() > k {
                return Err(refuse(format!("shard {} is not its part {range:?} of the grid", p.part)));
            }
            for &RankedRecord(c, pose, a, b) in &p.top {
                let c = f64::from_bits(c);
                if !(range.contains(&(pose as usize)) && a < n && b < n) || c.is_nan() {
                    return Err(refuse(format!("shard {} holds a candidate outside its part", p.part)));
                }
                top.offer(Ranked { c, pose, a, b });
            }
            counts.add(&p.counts);
            search_s += p.search_s;
        }
        let ranges: Vec<[u64; 2]> = parts.iter().map(|p| p.pose_range).collect();
        check_cover(&ranges, poses).map_err(|e| refuse(format!("the shards do not cover the grid: {e}")))?;
        let pairs_s = t0.elapsed().as_secs_f64();
        Ok(finish(model, settings, options, input, isa, (counts, top.into_vec()), (pairs_s, search_s, Instant::now())))
    })?;
    if refine_settings.starts > 0 {
        plan.refined =
            Some(super::refine::refine(model, &plan, settings, refine_settings, options, crate::progress::SILENT)?);
    }
    Ok(plan)
}
