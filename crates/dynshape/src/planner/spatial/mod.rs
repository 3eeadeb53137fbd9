//! Grasp planning by dynamics shaping in 3-D: any hand and mesh object that `analyze`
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
//!    or plane within `task.angle_tolerance_deg` of the smallest singular vectors, through the
//!    fast kernel ([`kernel::evaluate`], its per (finger, contact) tables built once per pose for
//!    the candidates that need them) when the subset's model is inside [`kernel::fast_path_support`] (square fingers, in
//!    space, the paper's stiffness), else through the general analysis
//!    ([`kernel::general_criterion`]); the counts say how many took each path;
//! 4. lazily, in rank order, only until `top_k` grasps are accepted: first the collisions
//!    ([`collision_stage`], `plan.collisions`, default on: the grasp's finger links against the
//!    object, each other and the palm, the palm against the object, a clearance below
//!    `-plan.collision_margin` m is a collision, the last links under `plan.distal_link`; see
//!    [`grasp_collisions`] for the caches), then the
//!    grip force that holds the object at rest within the friction cones and the effort limits
//!    (the full analysis, [`crate::analysis::analyze`], must find the grasp feasible). The
//!    collision test comes after the criterion because it costs more than the criterion (mesh
//!    distance queries per finger, against one small linear system), and before the grip because
//!    it costs far less than the full analysis (a cone program per grasp): of the candidates that
//!    reach stage 4, only the collision-free ones are analysed. That analysis is also the
//!    re-evaluation of the criterion: a reported grasp's `c` and angle are the general path's,
//!    equal to `analyze` with its overrides.
//!
//! 5. with `plan.refine_starts > 0`, beyond the discrete space: the best reported grasps refined
//!    by a continuous local search over the pose and the contacts sliding on the surface, every
//!    test above a constraint ([`refine`]), reported beside them in [`SpatialPlan::refined`].
//!
//! The survivors of stage 3 are ranked by `c`, largest first, ties by pose, subset and set
//! index: a total order, so the result does not depend on the thread count. With gravity the
//! kernel's `c` differs from the general path's by the error of the latter's finite-difference
//! stiffness (well below [`RERANK_TOLERANCE`] relative), so stage 4 also re-evaluates the survivors
//! whose search `c` is within that tolerance of the `top_k`-th reported `c`, and the reported
//! grasps are ranked by the general path's `c`.
//!
//! **Budget**: the whole space (poses x force-closure sets) is enumerated when it holds at most
//! `plan.budget_evaluations` candidates; beyond, that many are drawn without replacement with
//! `plan.seed`, `plan.sets_per_sampled_pose` contact sets at each drawn pose, so that the
//! candidates of a pose share its stage 2 work.
//!
//! **Parallelism**: the poses of a batch run in parallel, and within a pose each stage runs in
//! parallel over its (finger, contact) cells or its candidates ([`search::evaluate_pose`]), each
//! cell computed once; the result does not depend on the thread count. `plan.budget_s` stops the search between fixed batches of poses (then the result
//! depends on the machine's speed; the evaluation budget alone is deterministic).
//!
//! **Interruption and resumption** ([`plan_spatial_with`]): a cancellation flag, checked before
//! every batch as the time budget is, stops the search with the batches done; the grasps found so
//! far go through stage 4 as usual and the plan says how far it came ([`SearchProgress`]). Its
//! [`SearchState`] (the batches done, the summed counts and every survivor of the criterion),
//! written as a [`checkpoint`], lets the search continue at the next batch: the batches, their
//! order and each pose's work depend only on the settings and the seed, so the resumed plan equals
//! the uninterrupted one.
//!
//! **Memory**: the candidates and the force-closure sets (8 bytes per set); per pose being
//! evaluated (the poses of a batch) a cache of [`search::FINGER_CELL_BYTES`] (32) bytes per finger and
//! candidate and the kernel tables built at that pose ([`search::FINGER_TABLE_BYTES`] (648) bytes
//! each, at most one per finger and candidate), freed after the pose; the survivors of the
//! criterion (40 bytes each); and, when sampled, the drawn candidates: their indices while they
//! are drawn (a `BTreeSet<u64>`) and, grouped by pose, 4 bytes each plus a list per subset and
//! pose holding one. So a sampled search's memory grows with its budget (some 20 bytes per sample),
//! not with the space; `docs/performance.md` gives the measured resident sets. The default work
//! limit (1e12 units at 5e5 per evaluation) caps the budget at 2e6 samples; the memory estimate
//! checked against `limits.max_memory_bytes` counts the poses, not the samples.

pub mod checkpoint;
pub mod grasp_collisions;
pub mod kernel;
pub mod refine;
pub mod search;
pub mod shard;
pub mod space;

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::analysis::{Analysis, AnalysisOptions, analyze};
pub use crate::collision::GraspClearance;
use crate::error::Error;
use crate::hand::collision::HandCollisionGeometry;
use crate::planner::Isa;
use crate::progress::Progress;
use crate::system::{ObjectPose, SystemModel};
pub use grasp_collisions::PlanCollisions;
pub use refine::{SpatialRefinedGrasp, SpatialRefinement};
use search::{
    Candidate, SearchInput, contact_candidates, finger_regions, grasp_model, object_frame_restriction, reach_m,
    subset_sets_in,
};
pub use search::{POSE_BATCH, SearchControl, SearchProgress, SearchState, SurvivorRecord};
pub use space::{Orientation, SpatialPlanSettings};

/// The force-closure decisions of every subset's contact sets against the scenario's work budget:
/// three contacts in space (or two in a plane) have an exact closed-form test, more take a cone
/// program each (about 0.2 ms: the Allegro's four fingers give 83,000 of them, 8 s).
fn check_closure_work(settings: &SpatialPlanSettings, regions: &[Vec<u32>]) -> Result<(), Error> {
    use crate::budget::{Estimate, cost, product};
    let mut work = Some(0u64);
    for subset in &settings.finger_subsets {
        let sets = product(&subset.iter().map(|&f| regions[f].len() as u64).collect::<Vec<_>>());
        let per_set = if subset.len() <= 3 { cost::EXACT_CLOSURE_SET } else { cost::CONE_PROGRAM_SET };
        work = work.zip(sets.and_then(|n| n.checked_mul(per_set))).and_then(|(a, b)| a.checked_add(b));
    }
    settings.work_budget.check(
        "plan.finger_subsets",
        Estimate { work, bytes: Some(0) },
        "give subsets of at most three fingers (their force closure has a closed form), or a larger \
         plan.contacts.spacing, or a narrower normal_cone_deg",
    )
}

/// Relative difference between the search's `c` (the fast kernel) and the general path's within
/// which stage 4 re-evaluates survivors beyond the `top_k`-th. The general path's stiffness is a
/// finite difference; the kernel's tests bound the difference of `c` by `1e-5` and the top 5 of
/// `plan trifinger_peg` differ by at most `2.1e-13`: a wide margin over what is seen, small
/// enough that only near-ties are re-evaluated.
pub const RERANK_TOLERANCE: f64 = 1e-6;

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

/// The collision stage of a grasp: the fingers `fingers` (model indices) on the candidates
/// `contacts` at pose `pose` (index), from the caches of `stage` (filled by
/// [`PlanCollisions::prepare`]); without a stage, not checked. The verdict and the least
/// clearance (m) with the two bodies (`None` when no pair of bodies has geometry).
pub fn collision_stage(
    stage: Option<&PlanCollisions<'_>>,
    pose: u32,
    fingers: &[usize],
    contacts: &[u32],
) -> (CollisionVerdict, Option<GraspClearance>) {
    let Some(stage) = stage else { return (CollisionVerdict::NotChecked, None) };
    let least = stage.grasp(pose, fingers, contacts);
    let verdict =
        if least.as_ref().is_some_and(|l| l.colliding) { CollisionVerdict::Colliding } else { CollisionVerdict::Free };
    (verdict, least)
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
    /// (pose, finger, contact) tables of the fast criterion kernel built.
    pub kernel_tables: u64,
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
    /// Candidates whose criterion the fast kernel computed.
    pub criterion_kernel: u64,
    /// Candidates whose criterion the general analysis computed (outside the kernel's scope: a
    /// redundant finger, a planar restriction, the internal-force stiffness, a finger table that
    /// cannot be built).
    pub criterion_general: u64,
    /// Survivors: the precision axis or plane within tolerance.
    pub precision_direction: u64,
    /// Whether the collision stage ran (`plan.collisions` and a hand collision geometry).
    pub collisions_checked: bool,
    /// Candidates given the collision test (in rank order, until `top_k` passed every stage).
    pub collision_tested: u64,
    /// Of those, free of collisions (all of them when not checked).
    pub collision_free: u64,
    /// Candidates given the grip and feasibility test (the collision-free ones).
    pub grip_tested: u64,
    /// Of those, feasible: force closure, the grip holds within the cones and effort limits.
    pub grip_holds: u64,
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
    /// `c` of eq. (13), re-evaluated through the general path (`analysis.condition_number`).
    pub condition_number: f64,
    /// Precision angle (axis or plane), degrees, re-evaluated through the general path.
    pub angle_deg: f64,
    /// `c` from the search's criterion (the fast kernel or the general path), which ranked it.
    pub search_condition_number: f64,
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
    /// The least clearance and its two bodies (`None`: not checked, or no pair with geometry).
    pub clearance: Option<GraspClearance>,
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
    /// The criterion kernel's instruction set (`"baseline"`, `"avx2"` or `"avx512"`: the same
    /// results on every one; `DYNSHAPE_ISA` forces one, see `planner/isa.rs`).
    pub instruction_set: &'static str,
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
    /// Whether the cancellation flag ([`SearchControl::cancel`]: a front end's Ctrl-C) stopped the
    /// search before it had visited every pose: `top` and `counts` are then those of the batches
    /// done, and [`SpatialPlan::resume_state`] continues it.
    pub interrupted: bool,
    /// How far the search came: batches, poses and candidates done out of how many.
    pub progress: SearchProgress,
    /// The best grasps, best first (empty when no candidate survives every stage).
    pub top: Vec<SpatialPlannedGrasp>,
    /// When the search stopped before its last batch (interrupted, or by `plan.budget_s`): the
    /// state that [`plan_spatial_with`] resumes from (see [`checkpoint`] for its file). Not part
    /// of the JSON result.
    #[serde(skip)]
    pub resume_state: Option<SearchState>,
    /// The continuous refinement of the best grasps (`plan.refine_starts > 0`, [`refine`]); not in
    /// the JSON when off.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refined: Option<refine::SpatialRefinement>,
}

impl SpatialPlan {
    /// The best grasp, if any.
    pub fn best(&self) -> Option<&SpatialPlannedGrasp> {
        self.top.first()
    }

    /// The best grasp found at all, as `--out` draws it: the best refined grasp when the
    /// refinement beat the discrete search's best, else that best; and whether it is refined.
    pub fn best_overall(&self) -> Option<(&SpatialPlannedGrasp, bool)> {
        let best = self.best()?;
        match self.refined.as_ref().and_then(|r| r.best_grasp()) {
            Some(r) if r.condition_number > best.condition_number => Some((&r.grasp, true)),
            _ => Some((best, false)),
        }
    }
}

/// A candidate through stage 4: colliding (not analysed), or analysed and whether it holds.
enum Stage4 {
    Colliding,
    Analysed(Box<SpatialPlannedGrasp>, bool),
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

/// The object pose of a position (m, hand frame) and an orientation, exactly as `analyze` builds
/// it from `object.pose.position` and `object.pose.rotation`.
pub fn object_pose(position: [f64; 3], orientation: Orientation) -> ObjectPose {
    ObjectPose { position: nalgebra::Vector3::from(position), rotation: orientation.rotation() }
}

/// The full analysis ([`analyze`]) of the fingers `fingers` (model indices) on `contacts` (friction
/// `mu`) with the object at `position` and `orientation`: what `analyze` of the grasp's overrides
/// computes.
pub fn analyze_grasp(
    model: &SystemModel,
    mu: f64,
    fingers: &[usize],
    contacts: &[&Candidate],
    position: [f64; 3],
    orientation: Orientation,
    options: &AnalysisOptions,
) -> Analysis {
    analyze(
        &grasp_model(model, fingers, contacts, mu),
        &object_pose(position, orientation),
        &options.without_collisions(),
    )
}

/// Whether an analysed grasp passes stage 4's grip test and the criterion: feasible (force
/// closure, the grip within the friction cones and the effort limits), every contact's friction
/// margin at least what `min_friction_margin_n` (N, `plan.min_friction_margin_n`) asks, and the
/// precision axis or plane within tolerance.
pub fn grasp_holds(analysis: &Analysis, min_friction_margin_n: Option<f64>) -> bool {
    analysis.feasible
        && analysis.precision_within_tolerance == Some(true)
        && crate::analysis::thinnest_friction_margin(analysis, min_friction_margin_n).is_none()
}

/// The reported form of a grasp analysed by [`analyze_grasp`]: `search` holds the search's `c`
/// and angle (the reported ones are the analysis'), `collisions` its collision verdict and least
/// clearance; the rank is 0 (set by the caller).
pub fn planned_grasp(
    model: &SystemModel,
    fingers: &[usize],
    contacts: &[&Candidate],
    (position, orientation): ([f64; 3], Orientation),
    (search_c, search_angle_deg): (f64, f64),
    (verdict, clearance): (CollisionVerdict, Option<GraspClearance>),
    analysis: Analysis,
) -> SpatialPlannedGrasp {
    let pose = object_pose(position, orientation);
    let names: Vec<String> = fingers.iter().map(|&f| model.hand.fingers[f].name.clone()).collect();
    let planned = contacts
        .iter()
        .zip(&names)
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
    SpatialPlannedGrasp {
        rank: 0,
        condition_number: analysis.condition_number.unwrap_or(search_c),
        angle_deg: analysis.precision_subspace_angle_deg.unwrap_or(search_angle_deg),
        search_condition_number: search_c,
        position,
        rotation_rpy: orientation.rpy,
        analyze_overrides: overrides(position, orientation.rpy, &names, contacts),
        fingers: names,
        contacts: planned,
        collisions: verdict,
        clearance,
        analysis,
    }
}

/// Search `settings`' space for the grasps of `model` that best satisfy the criterion, re-analysing
/// them with `options`. The collision stage runs when `settings.collisions` and `geometry` (the
/// hand's collision geometry) is given.
/// `progress` is called after each pose (stage `"planning"`), then during the refinement (stage
/// `"refinement"`), from any thread.
///
/// # Errors
/// Settings the search cannot run (the field is named). An empty result is not an error: `top` is
/// empty and the counts show where the candidates fell out.
pub fn plan_spatial(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    geometry: Option<&HandCollisionGeometry>,
    progress: Progress<'_>,
) -> Result<SpatialPlan, Error> {
    plan_spatial_with(model, settings, options, geometry, progress, SearchControl::none())
}

/// [`plan_spatial`] that `control.cancel` stops between two batches of [`POSE_BATCH`] poses
/// (stage 4 then runs on the survivors of the batches done, and the plan is marked
/// `interrupted`, with its [`SpatialPlan::resume_state`]), and that continues the search of
/// `control.resume` when given. A search stopped after any batches and resumed, as often as
/// wanted, gives the plan of the search never stopped (the same grasps, `c` and counts; only the
/// timings differ), whatever the thread count: the batches are fixed and run in a fixed order,
/// the counts are sums, and the survivors are ranked by a total order.
///
/// # Errors
/// As [`plan_spatial`], and a `control.resume` state of another search (its space, poses or
/// survivors do not match: the field `checkpoint.search` is named).
pub fn plan_spatial_with(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    geometry: Option<&HandCollisionGeometry>,
    progress: Progress<'_>,
    control: SearchControl<'_>,
) -> Result<SpatialPlan, Error> {
    let start = Instant::now();
    let setup = Setup::new(model, settings, geometry)?;
    let t1 = Instant::now();
    let outcome = search::search(&setup.input(model, settings, options), progress, start, control)?;
    let t2 = Instant::now();
    let search_s = (t2 - t1).as_secs_f64();
    Ok(finish(model, settings, options, setup, outcome, ((t1 - start).as_secs_f64(), search_s, t2), progress))
}

/// The pose-independent work of a search: the instruction set, the collision stage, the contact
/// candidates, the finger regions, the force-closure sets of every subset and the fingers' reach.
pub(crate) struct Setup<'g> {
    isa: Isa,
    stage: Option<PlanCollisions<'g>>,
    candidates: Vec<Candidate>,
    regions: Vec<Vec<u32>>,
    subsets: Vec<search::SubsetSets>,
    reach: Vec<f64>,
}

impl<'g> Setup<'g> {
    /// The setup of `settings`' search of `model`, with the collision stage when
    /// `settings.collisions` and `geometry` is given.
    pub(crate) fn new(
        model: &'g SystemModel,
        settings: &SpatialPlanSettings,
        geometry: Option<&'g HandCollisionGeometry>,
    ) -> Result<Self, Error> {
        let isa = Isa::detect()?;
        let stage = match geometry {
            Some(g) if settings.collisions => {
                Some(PlanCollisions::new(model, g, settings.collision_margin_m, settings.distal_link)?)
            }
            _ => None,
        };
        let candidates = contact_candidates(&model.object, settings)?;
        let regions = finger_regions(model, settings, &candidates)?;
        let closure_restriction = object_frame_restriction(model, &settings.nominal_orientation.rotation());
        check_closure_work(settings, &regions)?;
        let subsets = settings
            .finger_subsets
            .iter()
            .map(|f| subset_sets_in(&closure_restriction, f, &regions, &candidates, settings.mu))
            .collect::<Result<Vec<_>, _>>()?;
        let reach: Vec<f64> = model.hand.fingers.iter().map(reach_m).collect();
        Ok(Setup { isa, stage, candidates, regions, subsets, reach })
    }

    /// The search's input.
    pub(crate) fn input<'a>(
        &'a self,
        model: &'a SystemModel,
        settings: &'a SpatialPlanSettings,
        options: &'a AnalysisOptions,
    ) -> SearchInput<'a> {
        SearchInput {
            model,
            settings,
            options,
            candidates: &self.candidates,
            subsets: &self.subsets,
            reach: &self.reach,
            fast_kernel: true,
            isa: self.isa,
        }
    }
}

/// Stage 4 on the survivors of `outcome`, the counts and the refinement: the plan of a search
/// whose setup took `setup_s` and search `search_s` (s) and ended at `t2`.
pub(crate) fn finish(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    setup: Setup<'_>,
    outcome: search::SearchOutcome,
    (setup_s, search_s, t2): (f64, f64, Instant),
    progress: Progress<'_>,
) -> SpatialPlan {
    let Setup { isa, mut stage, candidates, regions, subsets, reach: _ } = setup;
    // Stage 4, lazily in rank order: the collisions, then the full analysis (grip, friction,
    // effort limits) of the collision-free, in parallel batches whose results are taken in order.
    let k = settings.top_k;
    let batch = k.max(2 * rayon::current_num_threads()).max(4);
    let mut top: Vec<SpatialPlannedGrasp> = Vec::new();
    let (mut grip_tested, mut grip_holds, mut collision_tested, mut collision_free) = (0u64, 0u64, 0u64, 0u64);
    // Once `k` grasps hold: the search c below which no survivor can beat the k-th reported one.
    let floor = |top: &[SpatialPlannedGrasp]| {
        let mut cs: Vec<f64> = top.iter().map(|g| g.condition_number).collect();
        cs.sort_by(|a, b| b.total_cmp(a));
        cs.get(k.wrapping_sub(1)).map(|kth| kth * (1.0 - RERANK_TOLERANCE))
    };
    'batches: for chunk in outcome.survivors.chunks(batch) {
        if floor(&top).is_some_and(|f| chunk[0].condition_number < f) {
            break;
        }
        let decoded: Vec<Vec<u32>> = chunk.iter().map(|s| subsets[s.subset as usize].decode(s.set)).collect();
        if let Some(st) = stage.as_mut() {
            let needs: Vec<(u32, ObjectPose, u32, u32)> = chunk
                .iter()
                .zip(&decoded)
                .flat_map(|(s, idx)| {
                    let pose = settings.pose(s.pose as usize);
                    subsets[s.subset as usize].fingers.iter().zip(idx).map(move |(&f, &c)| (s.pose, pose, f as u32, c))
                })
                .collect();
            st.prepare(&needs, &candidates);
        }
        let stage_ref = stage.as_ref();
        let done: Vec<Stage4> = chunk
            .par_iter()
            .zip(&decoded)
            .map(|(s, idx)| {
                let sub = &subsets[s.subset as usize];
                let (verdict, clearance) = collision_stage(stage_ref, s.pose, &sub.fingers, idx);
                if verdict == CollisionVerdict::Colliding {
                    return Stage4::Colliding;
                }
                let cs: Vec<&Candidate> = idx.iter().map(|&i| &candidates[i as usize]).collect();
                let (position, orientation) = settings.pose_parts(s.pose as usize);
                let analysis = analyze_grasp(model, settings.mu, &sub.fingers, &cs, position, orientation, options);
                let holds = grasp_holds(&analysis, settings.min_friction_margin_n);
                let grasp = planned_grasp(
                    model,
                    &sub.fingers,
                    &cs,
                    (position, orientation),
                    (s.condition_number, s.angle_deg),
                    (verdict, clearance),
                    analysis,
                );
                Stage4::Analysed(Box::new(grasp), holds)
            })
            .collect();
        for (s, result) in chunk.iter().zip(done) {
            if floor(&top).is_some_and(|f| s.condition_number < f) {
                break 'batches;
            }
            collision_tested += 1;
            let Stage4::Analysed(grasp, holds) = result else { continue };
            collision_free += 1;
            grip_tested += 1;
            if !holds {
                continue;
            }
            grip_holds += 1;
            top.push(*grasp);
        }
    }
    // Ranked by the general path's c (stable: ties keep the search's order), the best k.
    top.sort_by(|a, b| b.condition_number.total_cmp(&a.condition_number));
    top.truncate(k);
    for (i, g) in top.iter_mut().enumerate() {
        g.rank = i + 1;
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
        kernel_tables: c.kernel_tables,
        reachable: c.finger_pass[0],
        inverse_kinematics: c.finger_pass[1],
        joint_limits: c.finger_pass[2],
        non_singular: c.finger_pass[3],
        configured: c.configured,
        full_rank: c.full_rank,
        criterion_kernel: c.criterion_kernel,
        criterion_general: c.criterion_general,
        precision_direction: c.precision_direction,
        grip_tested,
        grip_holds,
        collisions_checked: stage.is_some(),
        collision_tested,
        collision_free,
        reported: top.len() as u64,
    };
    let timings = SpatialPlanTimings {
        setup_s,
        search_s,
        report_s: t2.elapsed().as_secs_f64(),
        candidates_per_s: if search_s > 0.0 { outcome.evaluated_here as f64 / search_s } else { 0.0 },
        instruction_set: isa.name(),
    };
    // Beyond the discrete space: the best grasps refined continuously (its own time_s).
    let refined = (!settings.refine.is_off()).then(|| {
        refine::refine_spatial(model, settings, options, stage.as_ref(), &top, progress).by_condition_number()
    });
    SpatialPlan {
        settings: settings.clone(),
        timings,
        counts,
        stopped_by_time: outcome.stopped_by_time,
        interrupted: outcome.interrupted,
        progress: outcome.progress,
        top,
        resume_state: outcome.state,
        refined,
    }
}
#[cfg(test)]
#[path = "planar_scene_tests.rs"]
mod planar_scene_tests;
#[cfg(test)]
mod tests;
