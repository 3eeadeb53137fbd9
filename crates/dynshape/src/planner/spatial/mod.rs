//! Grasp planning by dynamics shaping in 3-D (issue 10): any hand and mesh object that `analyze`
//! accepts, `nf` fingers in space (the paper's method beyond its planar Section V).
//!
//! **Search space** ([`space`], from the scenario's `[plan]` section): object poses (centre-of-mass
//! positions on a box grid or a list, times orientations: fixed, about an axis, or within a cone
//! of a nominal axis on a grid or seeded), finger subsets (given, or every k-subset), and contact
//! candidates on the mesh (a Poisson-disk set `plan.contacts.spacing` apart, kept from sharp edges;
//! each finger takes only the candidates whose normal faces its base). A *candidate* is a pose,
//! a finger subset and one contact per finger of the subset (a *contact set*).
//!
//! **Stages**, cheapest first; [`SpatialStageCounts`] counts every one:
//! 1. pose-independent, once per contact set in the object frame: distinct contacts, then force
//!    closure ([`search::decide_force_closure`]): for three contacts in space the exact closed
//!    form [`crate::grasp::force_closure::three_contact_margin`] rejects (necessary test) or
//!    accepts (sufficient test) every set outside a rounding band, and the cone program
//!    ([`crate::grasp::force_closure::force_closure`]) decides the sets left open;
//! 2. per pose, per (finger, contact), computed once and kept in the pose's table: reach (the
//!    sum of the link lengths), inverse kinematics (the analysis' own placement: sphere centre at
//!    `c + r n`, the posture rule for redundant fingers), joint limits, and distance from a
//!    singular configuration (`plan.min_jacobian_ratio`);
//! 3. per candidate whose fingers all pass: the criterion, `c` (eq. (13)) and the precision axis
//!    or plane within `task.angle_tolerance_deg` of the smallest singular vectors, through
//!    [`search::criterion_general`] (the swap point for the fast kernel);
//! 4. lazily, in rank order, only until `top_k` grasps are accepted: the grip force that holds the
//!    object at rest within the friction cones and the effort limits (the full analysis,
//!    [`crate::analysis::analyze`], must find the grasp feasible), then the collisions
//!    ([`collision_stage`], the swap point for `planner::spatial::collision`; until it lands it
//!    reports "not checked").
//!
//! The survivors of stage 3 are ranked by `c`, largest first, ties by pose, subset and set
//! index: a total order, so the result does not depend on the thread count.
//!
//! **Budget**: the whole space (poses x force-closure sets) is enumerated when it holds at most
//! `plan.budget_evaluations` candidates; beyond, that many are drawn without replacement with
//! `plan.seed`. `plan.budget_s` stops the search between fixed batches of poses (then the result
//! depends on the machine's speed; the evaluation budget alone is deterministic).
//!
//! **Memory**: the candidates and the force-closure sets (8 bytes per set), one finger table per
//! pose being evaluated (one byte per finger and candidate), and the survivors of the criterion
//! (40 bytes each).

pub mod collision;
pub mod kernel;
pub mod search;
pub mod space;

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::analysis::{Analysis, AnalysisOptions, analyze};
use crate::error::Error;
use crate::progress::Progress;
use crate::system::{ObjectPose, SystemModel};
use search::{Candidate, SearchInput, contact_candidates, finger_regions, grasp_model, reach_m, subset_sets};
pub use space::{Orientation, SpatialPlanSettings, spatial_plan_settings};

/// The collision verdict of one grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionVerdict {
    /// No collision test ran.
    NotChecked,
    /// The finger links clear the object, each other and the palm.
    Free,
    /// Some link collides.
    Colliding,
}

/// The collision stage of a grasp: `model` is the whole hand (the fingers out of the grasp stay at
/// rest), `grasp` the grasp's model (its fingers at `joint_angles`, rad) and `pose` the object's.
/// THE swap point for `planner::spatial::collision` (finger links as capsules or URDF primitives
/// against the object mesh, the other fingers and the palm); until then: not checked.
pub fn collision_stage(
    model: &SystemModel,
    grasp: &SystemModel,
    pose: &ObjectPose,
    joint_angles: &[Vec<f64>],
) -> CollisionVerdict {
    let _ = (model, grasp, pose, joint_angles);
    CollisionVerdict::NotChecked
}

/// How many candidates survive each stage (see the module documentation for the order).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SpatialStageCounts {
    /// Object poses in the space.
    pub poses: u64,
    /// Poses visited (all with an exhaustive search and no time budget).
    pub poses_visited: u64,
    /// Contact candidates on the mesh.
    pub contact_candidates: u64,
    /// Per finger (model order), the candidates in its normal cone.
    pub finger_region_candidates: Vec<u64>,
    /// Finger subsets.
    pub finger_subsets: u64,
    /// Contact sets (product of the regions, summed over the subsets).
    pub contact_sets: u64,
    /// Sets with distinct contacts.
    pub distinct_sets: u64,
    /// Distinct sets that pass the cheap necessary tests of force closure (the others are
    /// rejected without the cone program).
    pub necessary_force_closure: u64,
    /// Of those, sets accepted by the cheap sufficient test (force closure, no cone program).
    pub sufficient_force_closure: u64,
    /// Of those, sets the cone program decided (the cheap tests left them open).
    pub cone_program_force_closure: u64,
    /// Sets that are force closure.
    pub force_closure_sets: u64,
    /// Candidates in the space: poses x force-closure sets.
    pub space: u64,
    /// Whether the whole space was enumerated (else sampled).
    pub exhaustive: bool,
    /// Candidates evaluated.
    pub evaluated: u64,
    /// (pose, finger, contact) entries of the finger tables computed.
    pub finger_table_entries: u64,
    /// Survivors: every finger within reach.
    pub reachable: u64,
    /// Survivors: inverse kinematics solved.
    pub inverse_kinematics: u64,
    /// Survivors: joint limits.
    pub joint_limits: u64,
    /// Survivors: away from singular configurations.
    pub non_singular: u64,
    /// Survivors: the whole grasp configured (grasp matrix of full rank).
    pub configured: u64,
    /// Survivors: `N` of full rank (`c` finite).
    pub full_rank: u64,
    /// Survivors: the precision axis or plane within tolerance.
    pub precision_direction: u64,
    /// Candidates given the grip and feasibility test (in rank order, until `top_k` passed).
    pub grip_tested: u64,
    /// Of those, feasible: force closure, the grip holds within the cones and effort limits.
    pub grip_holds: u64,
    /// Whether the collision stage ran a test.
    pub collisions_checked: bool,
    /// Candidates given the collision test.
    pub collision_tested: u64,
    /// Of those, free of collisions (all of them when not checked).
    pub collision_free: u64,
    /// Grasps reported.
    pub reported: u64,
}

/// A planned contact.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpatialPlannedContact {
    /// The finger on it.
    pub finger: String,
    /// Mesh triangle.
    pub face: usize,
    /// Face coordinates from the triangle's centroid, m.
    pub uv: [f64; 2],
    /// Position, object frame (origin at the centre of mass), m.
    pub point_object: Vec<f64>,
    /// Outward normal, object frame.
    pub normal_object: Vec<f64>,
    /// Position, hand frame, m.
    pub position: Vec<f64>,
    /// Distance from the nearest sharp edge, m (infinite: none).
    pub edge_clearance_m: f64,
}

/// One planned grasp, ranked.
#[derive(Debug, Clone, Serialize)]
pub struct SpatialPlannedGrasp {
    /// 1 for the best.
    pub rank: usize,
    /// `c` of eq. (13) from the search's criterion.
    pub condition_number: f64,
    /// Precision angle (axis or plane), degrees, from the search's criterion.
    pub angle_deg: f64,
    /// Centre of mass, hand frame, m.
    pub position: [f64; 3],
    /// Orientation: roll, pitch, yaw, rad.
    pub rotation_rpy: [f64; 3],
    /// The fingers that touch, in contact order.
    pub fingers: Vec<String>,
    /// The contacts.
    pub contacts: Vec<SpatialPlannedContact>,
    /// The collision verdict.
    pub collisions: CollisionVerdict,
    /// `--set` overrides that make `dynshape analyze` of the same scenario analyse this grasp.
    pub analyze_overrides: Vec<String>,
    /// The general analysis of this grasp.
    pub analysis: Analysis,
}

/// Where the time went (wall clock), s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpatialPlanTimings {
    /// Contact candidates and the force closure of the contact sets.
    pub setup_s: f64,
    /// The parallel search over the poses.
    pub search_s: f64,
    /// The grip and collision stages and the report of the top K.
    pub report_s: f64,
    /// Candidates evaluated per second of `search_s`.
    pub candidates_per_s: f64,
}

/// The result of a 3-D search.
#[derive(Debug, Clone, Serialize)]
pub struct SpatialPlan {
    /// The settings searched.
    pub settings: SpatialPlanSettings,
    /// Where the time went.
    pub timings: SpatialPlanTimings,
    /// Survivors per stage.
    pub counts: SpatialStageCounts,
    /// Whether `plan.budget_s` stopped the search before it had visited every pose.
    pub stopped_by_time: bool,
    /// The best grasps, best first (empty when no candidate survives every stage).
    pub top: Vec<SpatialPlannedGrasp>,
}

impl SpatialPlan {
    /// The best grasp, if any.
    pub fn best(&self) -> Option<&SpatialPlannedGrasp> {
        self.top.first()
    }
}

fn vec3(v: &nalgebra::Vector3<f64>) -> Vec<f64> {
    vec![v.x, v.y, v.z]
}

/// The `--set` overrides of a grasp.
fn overrides(position: [f64; 3], rpy: [f64; 3], fingers: &[String], contacts: &[&Candidate]) -> Vec<String> {
    let [x, y, z] = position;
    let [r, p, w] = rpy;
    let names: Vec<String> = fingers.iter().map(|f| format!("{f:?}")).collect();
    let cs: Vec<String> = contacts
        .iter()
        .map(|c| format!("{{ face = {}, uv = [{:?}, {:?}] }}", c.surface.face, c.uv[0], c.uv[1]))
        .collect();
    vec![
        format!("object.pose.position=[{x:?}, {y:?}, {z:?}]"),
        format!("object.pose.rotation=[{r:?}, {p:?}, {w:?}]"),
        format!("grasp.fingers=[{}]", names.join(", ")),
        format!("grasp.contacts=[{}]", cs.join(", ")),
    ]
}

/// Search `settings`' space for the grasps of `model` that best satisfy the criterion, re-analysing
/// them with `options`. `progress` is called after each pose (stage `"planning"`), from any thread.
///
/// # Errors
/// Settings the search cannot run (the field is named). An empty result is not an error: `top` is
/// empty and the counts show where the candidates fell out.
pub fn plan_spatial(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    progress: Progress<'_>,
) -> Result<SpatialPlan, Error> {
    let start = Instant::now();
    let candidates = contact_candidates(&model.object, settings)?;
    let regions = finger_regions(model, settings, &candidates)?;
    let subsets = settings
        .finger_subsets
        .iter()
        .map(|f| subset_sets(model, f, &regions, &candidates, settings.mu))
        .collect::<Result<Vec<_>, _>>()?;
    let reach: Vec<f64> = model.hand.fingers.iter().map(reach_m).collect();
    let t1 = Instant::now();
    let input = SearchInput { model, settings, options, candidates: &candidates, subsets: &subsets, reach: &reach };
    let outcome = search::search(&input, progress, start)?;
    let t2 = Instant::now();

    // Stage 4, lazily in rank order: the full analysis (grip, friction, effort limits), then the
    // collisions, in parallel batches whose results are taken in order.
    let k = settings.top_k;
    let batch = k.max(2 * rayon::current_num_threads()).max(4);
    let mut top: Vec<SpatialPlannedGrasp> = Vec::new();
    let (mut grip_tested, mut grip_holds, mut collision_tested, mut collision_free) = (0u64, 0u64, 0u64, 0u64);
    let mut checked = false;
    'batches: for chunk in outcome.survivors.chunks(batch) {
        let done: Vec<(SpatialPlannedGrasp, bool, CollisionVerdict)> = chunk
            .par_iter()
            .map(|s| {
                let sub = &subsets[s.subset as usize];
                let idx = sub.decode(s.set);
                let cs: Vec<&Candidate> = idx.iter().map(|&i| &candidates[i as usize]).collect();
                let gm = grasp_model(model, &sub.fingers, &cs, settings.mu);
                let pose = settings.pose(s.pose as usize);
                let analysis = analyze(&gm, &pose, options);
                let holds = analysis.feasible && analysis.precision_within_tolerance == Some(true);
                let angles = analysis.joint_angles.clone().unwrap_or_default();
                let verdict =
                    if holds { collision_stage(model, &gm, &pose, &angles) } else { CollisionVerdict::NotChecked };
                let (position, orientation) = settings.pose_parts(s.pose as usize);
                let fingers: Vec<String> = sub.fingers.iter().map(|&f| model.hand.fingers[f].name.clone()).collect();
                let contacts = cs
                    .iter()
                    .zip(&fingers)
                    .map(|(c, f)| SpatialPlannedContact {
                        finger: f.clone(),
                        face: c.surface.face,
                        uv: c.uv,
                        point_object: vec3(&c.surface.point),
                        normal_object: vec3(&c.surface.normal),
                        position: vec3(&pose.transform_point(&c.surface.point)),
                        edge_clearance_m: c.edge_clearance_m,
                    })
                    .collect();
                let grasp = SpatialPlannedGrasp {
                    rank: 0,
                    condition_number: s.condition_number,
                    angle_deg: s.angle_deg,
                    position,
                    rotation_rpy: orientation.rpy,
                    analyze_overrides: overrides(position, orientation.rpy, &fingers, &cs),
                    fingers,
                    contacts,
                    collisions: verdict,
                    analysis,
                };
                (grasp, holds, verdict)
            })
            .collect();
        for (mut grasp, holds, verdict) in done {
            grip_tested += 1;
            if !holds {
                continue;
            }
            grip_holds += 1;
            collision_tested += 1;
            if verdict == CollisionVerdict::Colliding {
                checked = true;
                continue;
            }
            checked |= verdict == CollisionVerdict::Free;
            collision_free += 1;
            grasp.rank = top.len() + 1;
            top.push(grasp);
            if top.len() == k {
                break 'batches;
            }
        }
    }
    let c = &outcome.counts;
    let counts = SpatialStageCounts {
        poses: settings.pose_count() as u64,
        poses_visited: outcome.poses_visited,
        contact_candidates: candidates.len() as u64,
        finger_region_candidates: regions.iter().map(|r| r.len() as u64).collect(),
        finger_subsets: subsets.len() as u64,
        contact_sets: subsets.iter().map(|s| s.sets).sum(),
        distinct_sets: subsets.iter().map(|s| s.distinct).sum(),
        necessary_force_closure: subsets.iter().map(|s| s.necessary).sum(),
        sufficient_force_closure: subsets.iter().map(|s| s.sufficient).sum(),
        cone_program_force_closure: subsets.iter().map(|s| s.cone_program).sum(),
        force_closure_sets: subsets.iter().map(|s| s.closed.len() as u64).sum(),
        space: outcome.space,
        exhaustive: outcome.exhaustive,
        evaluated: c.evaluated,
        finger_table_entries: c.finger_entries,
        reachable: c.finger_pass[0],
        inverse_kinematics: c.finger_pass[1],
        joint_limits: c.finger_pass[2],
        non_singular: c.finger_pass[3],
        configured: c.configured,
        full_rank: c.full_rank,
        precision_direction: c.precision_direction,
        grip_tested,
        grip_holds,
        collisions_checked: checked,
        collision_tested,
        collision_free,
        reported: top.len() as u64,
    };
    let search_s = (t2 - t1).as_secs_f64();
    let timings = SpatialPlanTimings {
        setup_s: (t1 - start).as_secs_f64(),
        search_s,
        report_s: t2.elapsed().as_secs_f64(),
        candidates_per_s: if search_s > 0.0 { c.evaluated as f64 / search_s } else { 0.0 },
    };
    Ok(SpatialPlan { settings: settings.clone(), timings, counts, stopped_by_time: outcome.stopped_by_time, top })
}
#[cfg(test)]
mod tests;
