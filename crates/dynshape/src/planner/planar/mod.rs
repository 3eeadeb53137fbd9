//! Grasp planning by dynamics shaping (the paper's Sections IV-V) for a planar two-fingered hand in
//! a horizontal plane.
//!
//! **Search space** ([`space`]): object poses `(x, y, phi)` of the centre of mass in the hand
//! frame on a grid, and contact points every `contact_step` along the allowed faces, kept
//! `vertex_clearance` from both ends of every face; finger 0 takes contact `a`, finger 1 contact
//! `b`. A *candidate* is one pose with one ordered pair `(a, b)`.
//!
//! **Stages**, cheapest first; [`StageCounts`] says how many candidates survive each:
//! 1. two-finger force closure ([`crate::grasp::force_closure::two_finger_planar`]), decided once
//!    per pair in the object frame (it does not depend on the pose);
//! 2. reachability of both contacts; 3. inverse kinematics on each finger's elbow branch (closed
//!    form: never fails once reachable, counted for completeness); 4. joint limits; 5. distance from
//!    a singular configuration: each finger Jacobian's `sigma_min / sigma_max >=
//!    min_jacobian_ratio`; 6. collisions of each finger with the object ([`crate::collision::planar`]);
//! 7. the criterion's first part: the min singular vector of `N` within `angle_tolerance_deg` of
//!    the task frame's precision axis (as lines); 8. collisions of the fingers with each other
//!    (after 7 because it is the dearer test and depends on the pair);
//!
//! then the criterion's second part, the largest condition number `c`, ranks the survivors (ties:
//! see [`super::top_k`]). Stages 2-6 depend on one finger and one contact at a pose and are computed once
//! per (pose, finger, contact) ([`kernel`]). With `paper_literal` stages 6 and 8 are skipped, as in
//! the paper's search: the best grasps can then have a finger passing through the object.
//!
//! **Physics**: the paper's examples (no gravity, `G = 0`, so `c` and the singular vectors are those
//! of `P B_x`, eq. (12)); the kernel's closed forms equal the general path of
//! [`crate::analysis::analyze`], which re-analyses every reported grasp (joint torques, friction
//! margins, singular values and vectors come from it).
//!
//! Memory is bounded: per thread, the per-pose finger tables and the top K; the search runs on
//! every core (rayon) and reports progress through a callback.
//!
//! **Speed** (`cargo bench -p dynshape --bench plan_peg`): the pair kernel works in task
//! coordinates (see [`kernel`]), so a pair costs about 60 floating-point operations; the two hot
//! loops are compiled three times, for the build target's baseline, AVX2 and AVX-512, and the copy
//! is chosen at run time ([`super::isa`]; the plan's `timings.instruction_set` says which ran, and all
//! give the same bits). The full Section V peg grid sends 40 million candidates to the pair kernel;
//! its timings are in `docs/performance.md`.
//!
//! **For drawings and simulations** of a planned grasp (Figs. 7-10): [`with_contacts`] and
//! [`object_pose`] turn a planned grasp ([`GraspSolution`], in [`PlannedGrasp`] and
//! [`refine::RefinedGrasp`]) into the [`SystemModel`] and [`ObjectPose`] that the analysis (and the
//! simulation) take; [`GraspSolution::analyze_overrides`] does the same through the scenario file.
//!
//! **Beyond the grid** ([`refine`]): with `plan.refine_starts > 0`, [`plan_and_refine`] refines the
//! best grid grasps by a continuous local search over the pose and the contacts along their faces,
//! and reports them beside the grid's in [`Plan::refined`].

pub mod kernel;
pub mod refine;
mod search;
pub mod shard;
pub mod space;

#[cfg(test)]
mod tests;

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

pub use space::{ContactCandidate, PlanSettings};

use crate::analysis::{Analysis, AnalysisOptions, analyze};
use crate::collision::planar::ObjectOutline;
use crate::error::Error;
use crate::object::{Shape, SurfacePoint};
use crate::progress::{Cancel, NEVER, Progress};
use crate::rotation::rot_z;
use crate::system::{ContactModel, ObjectPose, StiffnessModel, SystemModel};
use kernel::{FingerStage, PlanarHand, direction_angle_deg, pair_gram};
use search::{SearchInput, evaluate_finger, pose_setup};
use space::{closure_pairs, contact_candidates, xy};

/// How many candidates survive each stage (see the module documentation for the order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StageCounts {
    /// Object poses on the grid.
    pub poses: u64,
    /// Contact candidates along the allowed faces.
    pub contact_points: u64,
    /// Ordered contact pairs (finger 0, finger 1).
    pub pairs: u64,
    /// Pairs that are force closure.
    pub pairs_force_closure: u64,
    /// Candidates: poses x pairs.
    pub candidates: u64,
    /// Survivors of stage 1, force closure (poses x force-closure pairs).
    pub force_closure: u64,
    /// Survivors of stage 2, both contacts within reach.
    pub reachable: u64,
    /// Survivors of stage 3, inverse kinematics on the elbow branches.
    pub inverse_kinematics: u64,
    /// Survivors of stage 4, joint limits.
    pub joint_limits: u64,
    /// Survivors of stage 5, away from singular configurations.
    pub non_singular: u64,
    /// Survivors of stage 6, no finger link through the object (equal to `non_singular` when
    /// collisions are not checked).
    pub object_collision_free: u64,
    /// Survivors of stage 7, min singular vector along the precision axis.
    pub precision_direction: u64,
    /// Survivors of stage 8, fingers clear of each other: the ranked candidates.
    pub finger_collision_free: u64,
    /// Whether stages 6 and 8 were checked (`false` with `paper_literal`).
    pub collisions_checked: bool,
}

/// An object pose on the grid, hand frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanPose {
    /// Centre of mass x, m.
    pub x: f64,
    /// Centre of mass y, m.
    pub y: f64,
    /// Orientation, rad.
    pub phi: f64,
}

/// A planned contact.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlannedContact {
    /// Face index.
    pub face: usize,
    /// Distance along the face from its start vertex, m.
    pub s: f64,
    /// Position, object frame (origin at the centre of mass), m.
    pub point_object: Vec<f64>,
    /// Position, hand frame, m.
    pub position: Vec<f64>,
}

/// A planned grasp, whoever found it (the grid search, [`plan`], or the continuous refinement,
/// [`refine`]): the kernel's criterion values, the object pose, the contacts, the joint angles and
/// the general analysis. Built by [`GraspSolution::new`].
#[derive(Debug, Clone, Serialize)]
pub struct GraspSolution {
    /// `c` of eq. (13) from the planner's kernel.
    pub condition_number: f64,
    /// Angle between the min singular vector and the precision axis, as lines, degrees (kernel).
    pub angle_deg: f64,
    /// The object pose.
    pub object_pose: PlanPose,
    /// Finger 0's contact, then finger 1's.
    pub contacts: Vec<PlannedContact>,
    /// Joint angles per finger, rad (kernel).
    pub joint_angles: Vec<Vec<f64>>,
    /// `--set` overrides that make `dynshape analyze` of the same scenario analyse this grasp.
    pub analyze_overrides: Vec<String>,
    /// The general analysis of this grasp (torques, friction margins, singular values and vectors).
    pub analysis: Analysis,
}

impl GraspSolution {
    /// The grasp of `model` at `pose` with finger 0 on `contacts[0]` and finger 1 on `contacts[1]`,
    /// given the kernel's `condition_number`, `angle_deg` (degrees) and `joint_angles` (per
    /// finger, rad): maps the contacts to the hand frame, writes the `analyze` overrides and runs
    /// the general analysis ([`analyze`] with `options`).
    pub fn new(
        model: &SystemModel,
        options: &AnalysisOptions,
        pose: PlanPose,
        contacts: [&ContactCandidate; 2],
        condition_number: f64,
        angle_deg: f64,
        joint_angles: Vec<Vec<f64>>,
    ) -> Self {
        let PlanPose { x, y, phi } = pose;
        let [ca, cb] = contacts;
        let op = object_pose(&pose);
        let contact = |c: &ContactCandidate| {
            let h = op.transform_point(&Vector3::new(c.point.x, c.point.y, 0.0));
            PlannedContact { face: c.face, s: c.s, point_object: vec![c.point.x, c.point.y], position: vec![h.x, h.y] }
        };
        let analysis = analyze(&with_contacts(model, ca, cb), &op, &options.without_collisions());
        GraspSolution {
            condition_number,
            angle_deg,
            object_pose: pose,
            contacts: vec![contact(ca), contact(cb)],
            joint_angles,
            analyze_overrides: vec![
                format!("object.pose.position=[{x:?}, {y:?}]"),
                format!("object.pose.rotation=[{phi:?}]"),
                format!(
                    "grasp.contacts=[{{ face = {}, s = {:?} }}, {{ face = {}, s = {:?} }}]",
                    ca.face, ca.s, cb.face, cb.s
                ),
            ],
            analysis,
        }
    }
}

/// One grasp of the grid search, ranked.
#[derive(Debug, Clone, Serialize)]
pub struct PlannedGrasp {
    /// 1 for the best.
    pub rank: usize,
    /// The grasp (its fields appear beside `rank` in the JSON).
    #[serde(flatten)]
    pub grasp: GraspSolution,
}

/// Where a search spent its time (wall clock), s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanTimings {
    /// Contact candidates and the force-closure pairs.
    pub pairs_s: f64,
    /// The parallel search over the poses.
    pub search_s: f64,
    /// The general re-analysis of the top K.
    pub report_s: f64,
    /// The instruction set of the search's hot loops: `"avx512"`, `"avx2"` or `"baseline"` (the
    /// build target's, SSE2 on x86-64); the results are bit-identical on each.
    pub instruction_set: &'static str,
}

/// The result of a search.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The settings searched.
    pub settings: PlanSettings,
    /// Where the time went.
    pub timings: PlanTimings,
    /// Survivors per stage.
    pub counts: StageCounts,
    /// The best grasps, best first (empty when no candidate survives every stage).
    pub top: Vec<PlannedGrasp>,
    /// The continuous refinement of the best grid grasps ([`plan_and_refine`]); `None` when not
    /// asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refined: Option<refine::Refinement>,
}

impl Plan {
    /// The best grasp, if any.
    pub fn best(&self) -> Option<&PlannedGrasp> {
        self.top.first()
    }

    /// The best grasp found at all, as `--out` draws it: the best refined grasp when the
    /// refinement beat the grid's best, else that best; and whether it is refined.
    pub fn best_overall(&self) -> Option<(&GraspSolution, bool)> {
        let best = self.best()?;
        match self.refined.as_ref().and_then(|r| r.best_grasp()) {
            Some(r) if r.grasp.condition_number > best.grasp.condition_number => Some((&r.grasp, true)),
            _ => Some((&best.grasp, false)),
        }
    }
}

/// [`plan`], then, when `refine_settings.starts > 0`, the continuous refinement of the best grid
/// grasps ([`refine::refine`]) in [`Plan::refined`].
///
/// # Errors
/// As [`plan`].
pub fn plan_and_refine(
    model: &SystemModel,
    settings: &PlanSettings,
    refine_settings: &crate::planner::refine::RefineSettings,
    options: &AnalysisOptions,
    progress: Progress<'_>,
) -> Result<Plan, Error> {
    let Some(p) = plan_and_refine_cancellable(model, settings, refine_settings, options, progress, &NEVER)? else {
        unreachable!("the request NEVER is never made")
    };
    Ok(p)
}

/// [`plan_and_refine`] that stops early when `cancel` is set (checked after every pose of the
/// grid search, and before the refinement): `Ok(None)` then, as there is no partial plan.
///
/// # Errors
/// As [`plan`].
pub fn plan_and_refine_cancellable(
    model: &SystemModel,
    settings: &PlanSettings,
    refine_settings: &crate::planner::refine::RefineSettings,
    options: &AnalysisOptions,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<Plan>, Error> {
    let Some(mut p) = plan_cancellable(model, settings, options, progress, cancel)? else {
        return Ok(None);
    };
    if refine_settings.starts > 0 {
        if cancel.is_cancelled() {
            return Ok(None);
        }
        p.refined = Some(refine::refine(model, &p, settings, refine_settings, options, progress)?);
    }
    Ok(Some(p))
}

/// The contact candidates of `settings` on the object of `model`.
pub fn candidates_for(model: &SystemModel, settings: &PlanSettings) -> Vec<ContactCandidate> {
    contact_candidates(&model.object, settings)
}

/// `model` with its contacts replaced by `a` (finger 0) and `b` (finger 1), keeping each
/// contact's friction coefficient.
pub fn with_contacts(model: &SystemModel, a: &ContactCandidate, b: &ContactCandidate) -> SystemModel {
    let mut m = model.clone();
    let mu = |i: usize| model.contacts.get(i).map_or(0.5, |c| c.mu);
    m.contacts = [a, b]
        .iter()
        .enumerate()
        .map(|(i, c)| ContactModel {
            surface: SurfacePoint {
                face: c.face,
                point: Vector3::new(c.point.x, c.point.y, 0.0),
                normal: Vector3::new(c.normal.x, c.normal.y, 0.0),
            },
            mu: mu(i),
        })
        .collect();
    m
}

/// The object pose of a grid pose.
pub fn object_pose(p: &PlanPose) -> ObjectPose {
    ObjectPose { position: Vector3::new(p.x, p.y, 0.0), rotation: rot_z(p.phi) }
}

/// Search `settings`' grid for the grasps of `model` (a planar two-fingered hand, no gravity)
/// that best satisfy the criterion, re-analysing the top K with `options`. `progress` is called
/// after each pose (stage `"planning"`, counting poses), from any thread.
///
/// # Errors
/// A model the kernel does not handle (the field is named), or `analysis.stiffness` other than the
/// paper's. An empty result (no candidate survives) is not an error: `top` is empty and the counts
/// show where the candidates fell out.
pub fn plan(
    model: &SystemModel,
    settings: &PlanSettings,
    options: &AnalysisOptions,
    progress: Progress<'_>,
) -> Result<Plan, Error> {
    let Some(p) = plan_cancellable(model, settings, options, progress, &NEVER)? else {
        unreachable!("the request NEVER is never made")
    };
    Ok(p)
}

/// [`plan`] that skips the poses left once `cancel` is set and then returns `Ok(None)`.
fn plan_cancellable(
    model: &SystemModel,
    settings: &PlanSettings,
    options: &AnalysisOptions,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<Plan>, Error> {
    with_search(model, settings, options, |input, isa, t0| {
        let t1 = std::time::Instant::now();
        let (raw, ranked) = search::search(input, isa, progress, cancel);
        if cancel.is_cancelled() {
            return Ok(None);
        }
        let t2 = std::time::Instant::now();
        let times = ((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), t2);
        Ok(Some(finish(model, settings, options, input, isa, (raw, ranked), times)))
    })
}

/// Run `f` on the search's input (everything pose-independent: the hand, the contact candidates,
/// the force-closure pairs), the instruction set and the time the setup began.
pub(crate) fn with_search<T>(
    model: &SystemModel,
    settings: &PlanSettings,
    options: &AnalysisOptions,
    f: impl FnOnce(&SearchInput<'_>, super::isa::Isa, std::time::Instant) -> Result<T, Error>,
) -> Result<T, Error> {
    let hand = PlanarHand::from_model(model)?;
    if options.stiffness != StiffnessModel::Paper {
        return Err(Error::invalid(
            "analysis.stiffness",
            "the planner implements the paper's linearisation (G only; zero without gravity)",
            "set `stiffness = \"paper\"` or drop the field",
        ));
    }
    let Shape::Polygon(poly) = &model.object.shape else {
        return Err(Error::invalid("object.shape", "the planner needs a planar polygon", "use a polygon shape"));
    };
    if model.contacts.len() != 2 {
        return Err(Error::invalid("grasp.contacts", "the planner needs two contacts (their mu is used)", "give two"));
    }
    let t0 = std::time::Instant::now();
    let outline = ObjectOutline::new(poly);
    let candidates = contact_candidates(&model.object, settings);
    let mu = [model.contacts[0].mu, model.contacts[1].mu];
    let pairs = closure_pairs(&candidates, mu);
    let task = &model.task;
    let axis: Vector3<f64> = task.rotation.column(task.precision_axis).into();
    let input = SearchInput {
        hand: &hand,
        settings,
        candidates: &candidates,
        pairs: &pairs,
        outline: &outline,
        task_point: xy(&task.point),
        precision_axis: Vector2::new(axis.x, axis.y),
    };
    let isa = super::isa::Isa::detect()?;
    f(&input, isa, t0)
}

/// The plan of the search of `input` whose counts and best `top_k` are `raw` and `ranked`: the
/// stage counts and the general re-analysis of the ranked grasps; the setup took `pairs_s` and
/// the search `search_s` (s), ended at `t2`.
pub(crate) fn finish(
    model: &SystemModel,
    settings: &PlanSettings,
    options: &AnalysisOptions,
    input: &SearchInput<'_>,
    isa: super::isa::Isa,
    (raw, ranked): (search::RawCounts, Vec<crate::planner::top_k::Ranked>),
    (pairs_s, search_s, t2): (f64, f64, std::time::Instant),
) -> Plan {
    let (candidates, pairs) = (input.candidates, input.pairs);
    let poses = settings.pose_count() as u64;
    let n = candidates.len() as u64;
    let fc = poses * pairs.count;
    let mut left = fc;
    let mut after = [0u64; kernel::FINGER_STAGES];
    for (k, slot) in after.iter_mut().enumerate().take(FingerStage::Pass as usize) {
        left -= raw.finger_fail[k];
        *slot = left;
    }
    let direction = left - raw.direction_fail;
    let counts = StageCounts {
        poses,
        contact_points: n,
        pairs: n * n,
        pairs_force_closure: pairs.count,
        candidates: poses * n * n,
        force_closure: fc,
        reachable: after[FingerStage::Unreachable as usize],
        inverse_kinematics: after[FingerStage::IkFailed as usize],
        joint_limits: after[FingerStage::JointLimit as usize],
        non_singular: after[FingerStage::Singular as usize],
        object_collision_free: after[FingerStage::ObjectCollision as usize],
        precision_direction: direction,
        finger_collision_free: direction - raw.finger_collision_fail,
        collisions_checked: !settings.paper_literal,
    };
    debug_assert_eq!(counts.finger_collision_free, raw.ranked);
    let top = ranked
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (x, y, phi) = settings.pose(r.pose as usize);
            let pose = PlanPose { x, y, phi };
            let (ca, cb) = (&candidates[r.a as usize], &candidates[r.b as usize]);
            let ps = pose_setup(input, r.pose as usize);
            let fa = evaluate_finger(input, &ps, 0, ca);
            let fb = evaluate_finger(input, &ps, 1, cb);
            let g = pair_gram(&ps, &fa.a, &fa.q_gram, &fb.a, &fb.q_gram);
            let joint_angles = vec![fa.joint_angles().to_vec(), fb.joint_angles().to_vec()];
            let grasp = GraspSolution::new(model, options, pose, [ca, cb], r.c, direction_angle_deg(g), joint_angles);
            PlannedGrasp { rank: i + 1, grasp }
        })
        .collect();
    let timings = PlanTimings { pairs_s, search_s, report_s: t2.elapsed().as_secs_f64(), instruction_set: isa.name() };
    Plan { settings: settings.clone(), timings, counts, top, refined: None }
}
