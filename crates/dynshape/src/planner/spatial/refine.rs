//! Continuous refinement of the 3-D planner's best grasps: a local search,
//! started from each of the best `plan.refine_starts` reported grasps, over the object pose and
//! the contact points sliding on the mesh surface, for the largest condition number `c`
//! (eq. (13)) under every feasibility test of the search. The 3-D counterpart of the planar
//! planner's [`crate::planner::refine`], with the same settings (`plan.refine_starts`,
//! `plan.refine_evaluations`, [`RefineSettings`]) and the same reporting (start and final `c`,
//! evaluations, convergence, the refined grasp with its `analyze` overrides).
//!
//! **Variables and bounds.** The finger subset stays the start's. Each variable moves only where
//! the search space is continuous:
//! - the centre of mass, when `plan.position` is a `box`: each coordinate within the extent of
//!   the box's grid nodes (an axis with one node stays fixed); a `list` keeps the start's position;
//! - the orientation within its set ([`OrientationFreedom`]): about the axis within `range_deg`
//!   (`kind = "axis"`); tilted within `cone_deg` (two coordinates, the tilt's rotation vector, kept
//!   inside the disk of radius `cone_deg`) and spun within `spin_deg` (`kind = "cone"`); a
//!   `fixed` orientation stays;
//! - each contact, two coordinates: it slides by a step along one of two orthonormal tangent
//!   directions at its current point (the start triangle's `u` axis projected on the current
//!   tangent plane, and the normal cross it) and is projected back on the surface (the closest
//!   point of the mesh, [`crate::object::mesh::TriMesh::closest_point`]), then rebuilt from its
//!   triangle and face coordinates as `analyze` rebuilds `{ face, uv }`. A contact must keep the
//!   candidates' clearance from sharp edges (`plan.contacts.edge_clearance`, at least
//!   `object.shape.edge_clearance_m`) and stay in its finger's region ([`FingerRegion`]: the normal
//!   cone and `within_m`), else the trial point is rejected before any other test.
//!
//! **Constraints by rejection.** A trial point is accepted only if, in this order (the cheap tests
//! first, and the costly ones only for a point that would improve): every finger passes reach,
//! inverse kinematics, joint limits and the distance from singular configurations
//! (`plan.min_jacobian_ratio`, [`super::search::finger_placement`]); the criterion (the fast kernel
//! where the search used it, else the general path) gives a finite `c` with the precision axis or
//! plane within `task.angle_tolerance_deg`; that `c` exceeds the current point's by more than
//! [`IMPROVEMENT_RATIO`] (relative); the contact set is force closure
//! ([`super::search::decide_force_closure`]: the exact three-contact test, else the cone
//! program); no collision (when `plan.collisions`, the same stage as the search's, uncached:
//! [`super::PlanCollisions::grasp_at`]); and the full analysis ([`crate::analysis::analyze`] of the
//! grasp exactly as its overrides build it) finds it feasible (the grip at rest within the friction
//! cones and the effort limits) and within the tolerance, with its `c` above the current point's.
//! Every accepted point, hence the final one, passed every test; the current value is always the
//! full analysis' `c`, so the refined `c` is never below the start's and `analyze` with the
//! refined grasp's overrides gives it exactly.
//!
//! **Method.** A compass search (deterministic: no randomness, a fixed order of the variables):
//! each variable is moved by `+-step` (the sign that last paid first), an improving move is kept
//! and repeated while it pays; when no variable improves, every step is halved, and the search
//! stops when every step is below [`MIN_STEP_RATIO`] of its first value: the grid's steps
//! (`plan.position.step`, `step_deg` or `resolution_deg`, or the mean spacing of seeded
//! orientations) and the candidates' spacing (`plan.contacts.spacing`) for the contacts. It then
//! restarts from the point found with the first steps while a restart improves, until the hard
//! budget of `plan.refine_evaluations` trial points per start is spent. A local method: it finds a
//! better grasp near each start, not the global optimum. Starts run in parallel, each one
//! sequential, so the result does not depend on the thread count.

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;

use super::kernel::{self, FingerContactTable, MAX_FINGERS, PoseTerms, general_criterion};
use super::search::{
    Candidate, FingerRegion, FingerStage, criterion_template, decide_force_closure, finger_placement, reach_m,
};
use super::space::{Orientation, OrientationFreedom, PositionFreedom, SpatialPlanSettings};
use super::{
    CollisionVerdict, GraspClearance, PlanCollisions, SpatialPlannedGrasp, analyze_grasp, grasp_holds, object_pose,
    planned_grasp,
};
use crate::analysis::{Analysis, AnalysisOptions};
use crate::grasp::friction::ContactFrame;
use crate::object::Shape;
use crate::planner::refine::{RefineProgress, RefineSettings};
use crate::progress::Progress;
use crate::system::{ContactModel, ObjectPose, SystemModel};

/// The search stops once every step is below this fraction of its first value (6 um for contacts
/// 6 mm apart, 0.01 deg for a 10 deg resolution).
pub const MIN_STEP_RATIO: f64 = 1e-3;

/// A trial point improves when its `c` exceeds the current one by more than this (relative): the
/// kernel's `c` and the full analysis' differ by about 1e-13 (see [`super::RERANK_TOLERANCE`]),
/// and a move that gains less is rounding, not progress.
pub const IMPROVEMENT_RATIO: f64 = 1e-12;

/// How many trial points of one start survived each test, in the order they are applied.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RefineCounts {
    /// Trial points tried (the budget counts these).
    pub tried: u64,
    /// Every moved contact on the surface, clear of the sharp edges and in its finger's region.
    pub in_region: u64,
    /// Every finger: within reach, inverse kinematics, joint limits, away from singularity.
    pub fingers_placed: u64,
    /// `N` of full rank (`c` finite).
    pub full_rank: u64,
    /// The precision axis or plane within tolerance.
    pub precision_direction: u64,
    /// `c` above the current point's: the costly tests run only for these.
    pub improving: u64,
    /// The contact set is force closure.
    pub force_closure: u64,
    /// Free of collisions (all of them when not checked).
    pub collision_free: u64,
    /// Accepted: the full analysis is feasible (the grip within the cones and the effort limits),
    /// within the tolerance, and its `c` is above the current point's.
    pub accepted: u64,
    /// Trial points whose criterion the fast kernel computed.
    pub criterion_kernel: u64,
    /// Trial points whose criterion the general path computed.
    pub criterion_general: u64,
}

/// One reported grasp and its refinement.
#[derive(Debug, Clone, Serialize)]
pub struct SpatialRefinedGrasp {
    /// Rank of the reported grasp it started from (1 for the best).
    pub start_rank: usize,
    /// `c` of the start (the full analysis').
    pub start_condition_number: f64,
    /// `c` of the refined grasp (the full analysis'), never below the start's.
    pub condition_number: f64,
    /// `condition_number / start_condition_number - 1`.
    pub improvement: f64,
    /// The free variables, in the search's order: `position.x|y|z` (m), `orientation.angle`,
    /// `orientation.tilt.1|2`, `orientation.spin` (rad), `contact.<finger>.t1|t2` (m).
    pub variables: Vec<String>,
    /// Per test, the trial points that survived it (`tried` the moves tried, `accepted` those kept).
    pub counts: RefineCounts,
    /// `true`: the steps shrank below [`MIN_STEP_RATIO`] of their first values; `false`: the
    /// budget ran out first.
    pub converged: bool,
    /// Refined minus start centre of mass, hand frame, m.
    pub position_shift_m: [f64; 3],
    /// Angle of the rotation from the start's orientation to the refined one, degrees.
    pub rotation_change_deg: f64,
    /// Per contact, the distance from the start's contact point (object frame, straight), m.
    pub contact_shift_m: Vec<f64>,
    /// The refined grasp (rank: the start's), with the `--set` overrides that make `analyze`
    /// reproduce it and its full analysis.
    pub grasp: SpatialPlannedGrasp,
}

/// The refinement of a plan's best grasps.
#[derive(Debug, Clone, Serialize)]
pub struct SpatialRefinement {
    /// The settings used.
    pub settings: RefineSettings,
    /// Wall clock, s.
    pub time_s: f64,
    /// Index in `grasps` of the largest refined `c` (first on ties), if any.
    pub best: Option<usize>,
    /// One per start: in the starts' order from [`refine_spatial`], by refined `c` (largest first,
    /// ties in the starts' order) in a plan ([`SpatialRefinement::by_condition_number`]);
    /// `start_rank` says which reported grasp each started from.
    pub grasps: Vec<SpatialRefinedGrasp>,
}

impl SpatialRefinement {
    /// The same refinement with its grasps by refined `c`, largest first (a stable sort: ties keep
    /// their order), and `best` pointing at the first.
    pub fn by_condition_number(mut self) -> Self {
        self.grasps.sort_by(|a, b| b.condition_number.total_cmp(&a.condition_number));
        self.best = (!self.grasps.is_empty()).then_some(0);
        self
    }

    /// The refined grasp with the largest `c`.
    pub fn best_grasp(&self) -> Option<&SpatialRefinedGrasp> {
        self.best.map(|i| &self.grasps[i])
    }
}

/// A free variable of the search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variable {
    /// Coordinate `k` of the centre of mass.
    Position(usize),
    /// The angle about the orientation set's axis.
    Angle,
    /// Coordinate `k` (0 or 1) of the cone's tilt.
    Tilt(usize),
    /// The spin about the object's axis.
    Spin,
    /// Contact `slot` (of the subset) along tangent direction `dir` (0 or 1).
    Contact {
        /// The contact (index in the subset).
        slot: usize,
        /// The tangent direction.
        dir: usize,
    },
}

/// A point of the search: a pose and one contact per finger of the subset.
#[derive(Debug, Clone, PartialEq)]
struct Point {
    position: [f64; 3],
    /// Coordinates in the orientation set ([`SpatialPlanSettings::orientation_coordinates`]).
    coordinates: [f64; 3],
    orientation: Orientation,
    contacts: Vec<Candidate>,
}

/// What the tests computed at a point, reused by the trial points that keep parts of it.
#[derive(Debug, Clone)]
struct Cache {
    pose: ObjectPose,
    terms: Option<PoseTerms>,
    /// Per finger of the subset: its joint angles (rad) and its kernel table (if any).
    fingers: Vec<(Vec<f64>, Option<FingerContactTable>)>,
}

/// An accepted point: its full analysis (and collision verdict) and its criterion.
#[derive(Debug, Clone)]
struct Accepted {
    c: f64,
    search_c: f64,
    search_angle_deg: f64,
    analysis: Analysis,
    verdict: CollisionVerdict,
    clearance: Option<GraspClearance>,
}

/// Everything constant over one start's trial points.
struct Problem<'a> {
    model: &'a SystemModel,
    settings: &'a SpatialPlanSettings,
    options: &'a AnalysisOptions,
    collisions: Option<&'a PlanCollisions<'a>>,
    /// The subset's fingers (model indices).
    fingers: Vec<usize>,
    regions: Vec<FingerRegion>,
    reach: Vec<f64>,
    /// The criterion's light model of the subset (its contacts set per trial on the general path).
    template: SystemModel,
    /// Per contact, the reference direction of its tangent frame (object frame).
    reference: Vec<Vector3<f64>>,
    variables: Vec<Variable>,
}

impl Problem<'_> {
    fn mesh(&self) -> Option<&crate::object::mesh::TriMesh> {
        match &self.model.object.shape {
            Shape::Mesh(m) => Some(m),
            _ => None,
        }
    }

    /// The candidate at `point` (object frame) projected on the surface, rebuilt from its triangle
    /// and face coordinates as `analyze` builds `{ face, uv }`.
    fn project(&self, point: &Vector3<f64>) -> Option<Candidate> {
        let mesh = self.mesh()?;
        let near = mesh.closest_point(point);
        on_face(&self.model.object, near.triangle, &(near.point))
    }

    /// `current` moved by `delta` along `v`; `None` when the move changes nothing (a bound).
    fn moved(&self, current: &Point, v: Variable, delta: f64) -> Option<Point> {
        let mut p = current.clone();
        match v {
            Variable::Position(k) => {
                let PositionFreedom::Box { lower, upper, .. } = &self.settings.position_freedom else { return None };
                p.position[k] = (p.position[k] + delta).clamp(lower[k], upper[k]);
            }
            Variable::Angle => {
                let OrientationFreedom::Axis { range_rad, .. } = &self.settings.orientation_freedom else {
                    return None;
                };
                p.coordinates[0] = (p.coordinates[0] + delta).clamp(range_rad[0], range_rad[1]);
            }
            Variable::Tilt(k) => {
                let OrientationFreedom::Cone { cone_rad, .. } = &self.settings.orientation_freedom else { return None };
                p.coordinates[k] += delta;
                let r = p.coordinates[0].hypot(p.coordinates[1]);
                if r > *cone_rad {
                    // Back on the cone's boundary, radially.
                    p.coordinates[0] *= cone_rad / r;
                    p.coordinates[1] *= cone_rad / r;
                }
            }
            Variable::Spin => {
                let OrientationFreedom::Cone { spin_rad, .. } = &self.settings.orientation_freedom else { return None };
                p.coordinates[2] = (p.coordinates[2] + delta).clamp(spin_rad[0], spin_rad[1]);
            }
            Variable::Contact { slot, dir } => {
                let c = &current.contacts[slot];
                let [t1, t2] = tangents(&c.surface.normal, &self.reference[slot]);
                let target = c.surface.point + delta * if dir == 0 { t1 } else { t2 };
                p.contacts[slot] = self.project(&target)?;
            }
        }
        if matches!(v, Variable::Angle | Variable::Tilt(_) | Variable::Spin) {
            let r = self.settings.orientation_freedom.rotation(&p.coordinates)?;
            p.orientation = Orientation::of_matrix(&r);
        }
        (p != *current).then_some(p)
    }

    /// The finger tests and the kernel table of contact `slot` at `pose`; `None` when a finger
    /// test fails.
    fn place(
        &self,
        slot: usize,
        c: &Candidate,
        pose: &ObjectPose,
        kernel: bool,
    ) -> Option<(Vec<f64>, Option<FingerContactTable>)> {
        let f = self.fingers[slot];
        let (stage, angles) =
            finger_placement(self.model, f, self.reach[slot], c, pose, self.settings.min_jacobian_ratio);
        let q = angles.filter(|_| stage == FingerStage::Pass)?;
        let table = if kernel {
            FingerContactTable::new(self.model, f, &q, &pose.transform_point(&c.surface.point), &pose.position).ok()
        } else {
            None
        };
        Some((q, table))
    }

    /// The cache of `point` (its pose terms and every finger), `None` when a finger test fails.
    fn cache(&self, point: &Point) -> Option<Cache> {
        let pose = object_pose(point.position, point.orientation);
        let terms = PoseTerms::new(&self.template, &pose, self.options).ok();
        let fingers = point
            .contacts
            .iter()
            .enumerate()
            .map(|(k, c)| self.place(k, c, &pose, terms.is_some()))
            .collect::<Option<Vec<_>>>()?;
        Some(Cache { pose, terms, fingers })
    }

    /// Every test on `trial` (moved from the current point, whose cache is `current` and value
    /// `f`, along `v`), counted in `counts`: the accepted point's cache and analysis, or `None`.
    fn try_point(
        &mut self,
        trial: &Point,
        v: Variable,
        current: &Cache,
        f: f64,
        counts: &mut RefineCounts,
    ) -> Option<(Cache, Accepted)> {
        counts.tried += 1;
        let moved_contact = match v {
            Variable::Contact { slot, .. } => Some(slot),
            _ => None,
        };
        if let Some(slot) = moved_contact {
            let c = &trial.contacts[slot];
            let clear = c.edge_clearance_m >= self.settings.edge_clearance_m;
            let distinct =
                trial.contacts.iter().enumerate().all(|(k, o)| k == slot || o.surface.point != c.surface.point);
            if !(clear && distinct && self.regions[slot].contains(c)) {
                return None;
            }
        }
        counts.in_region += 1;
        // Only what the move changed is recomputed: a contact move re-places its finger, a pose
        // move every finger.
        let cache = match moved_contact {
            Some(slot) => {
                let mut c = current.clone();
                c.fingers[slot] = self.place(slot, &trial.contacts[slot], &c.pose, c.terms.is_some())?;
                c
            }
            None => self.cache(trial)?,
        };
        counts.fingers_placed += 1;
        let tables: Option<Vec<&FingerContactTable>> = cache.fingers.iter().map(|(_, t)| t.as_ref()).collect();
        let fast = match (&cache.terms, tables) {
            (Some(t), Some(tables)) if !tables.is_empty() && tables.len() <= MAX_FINGERS => {
                kernel::evaluate(t, &tables).ok()
            }
            _ => None,
        };
        let criterion = match fast {
            Some(c) => {
                counts.criterion_kernel += 1;
                c
            }
            None => {
                counts.criterion_general += 1;
                self.template.contacts =
                    trial.contacts.iter().map(|c| ContactModel { surface: c.surface, mu: self.settings.mu }).collect();
                general_criterion(&self.template, &cache.pose, self.options).ok()?
            }
        };
        let (Some(c), Some(angle)) = (
            criterion.condition_number.filter(|v| v.is_finite()),
            criterion.precision_angle_deg.filter(|v| v.is_finite()),
        ) else {
            return None;
        };
        counts.full_rank += 1;
        if angle > self.settings.angle_tolerance_deg {
            return None;
        }
        counts.precision_direction += 1;
        if c <= f * (1.0 + IMPROVEMENT_RATIO) {
            return None;
        }
        counts.improving += 1;
        // Force closure depends on the contacts only: a pose move keeps the current set's verdict.
        if moved_contact.is_some() {
            let frames: Vec<ContactFrame> = trial
                .contacts
                .iter()
                .map(|c| ContactFrame { position: c.surface.point, normal: c.surface.normal, mu: self.settings.mu })
                .collect();
            if !decide_force_closure(&frames, &self.model.restriction).force_closure() {
                return None;
            }
        }
        counts.force_closure += 1;
        let cs: Vec<&Candidate> = trial.contacts.iter().collect();
        let (verdict, clearance) = match self.collisions {
            None => (CollisionVerdict::NotChecked, None),
            Some(stage) => {
                let least = stage.grasp_at(&cache.pose, &self.fingers, &cs);
                if least.as_ref().is_some_and(|l| l.colliding) {
                    return None;
                }
                (CollisionVerdict::Free, least)
            }
        };
        counts.collision_free += 1;
        let analysis = analyze_grasp(
            self.model,
            self.settings.mu,
            &self.fingers,
            &cs,
            trial.position,
            trial.orientation,
            self.options,
        );
        let c_full = analysis.condition_number.filter(|v| v.is_finite())?;
        if !grasp_holds(&analysis, self.settings.min_friction_margin_n) || c_full <= f * (1.0 + IMPROVEMENT_RATIO) {
            return None;
        }
        counts.accepted += 1;
        Some((cache, Accepted { c: c_full, search_c: c, search_angle_deg: angle, analysis, verdict, clearance }))
    }
}

/// Two orthonormal tangent directions at a point of outward normal `n`: `reference` projected on
/// the tangent plane (another axis when it is nearly normal), and `n` cross it.
fn tangents(n: &Vector3<f64>, reference: &Vector3<f64>) -> [Vector3<f64>; 2] {
    let mut t = reference - reference.dot(n) * n;
    if t.norm() < 1e-6 {
        let other = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        t = other - other.dot(n) * n;
    }
    let t1 = t.normalize();
    [t1, n.cross(&t1)]
}

/// The candidate at `point` (object frame, m) of triangle `face`, rebuilt from its face coordinates
/// (as `grasp.contacts = [{ face, uv }]` builds it); `None` when off the triangle.
fn on_face(object: &crate::object::ObjectModel, face: usize, point: &Vector3<f64>) -> Option<Candidate> {
    let Shape::Mesh(mesh) = &object.shape else { return None };
    let (o, u, v) = mesh.triangle_frame(face)?;
    let d = point - o;
    let uv = [d.dot(&u), d.dot(&v)];
    let surface = object.surface_point_on_face(face, &uv, "plan.refine").ok()?;
    Some(Candidate { surface, uv, edge_clearance_m: object.vertex_clearance(&surface) })
}

/// The compass search of one start: its trial budget, counts and the last sign that paid per
/// variable.
struct Compass<'a, 'b> {
    problem: &'a mut Problem<'b>,
    budget: usize,
    counts: RefineCounts,
    signs: Vec<f64>,
    tally: &'a RefineProgress<'a>,
}

/// The state of a search: the point, its cache and its accepted analysis (`None`: the start).
#[derive(Debug, Clone)]
struct State {
    point: Point,
    cache: Cache,
    f: f64,
    accepted: Option<Accepted>,
}

impl Compass<'_, '_> {
    fn spent(&self) -> bool {
        self.counts.tried as usize >= self.budget
    }

    /// Try `v` moved by `delta` from `state`; on success `state` becomes the trial point.
    fn step(&mut self, state: &mut State, v: Variable, delta: f64) -> bool {
        let Some(trial) = self.problem.moved(&state.point, v, delta) else { return false };
        let tried = self.counts.tried;
        let accepted = self.problem.try_point(&trial, v, &state.cache, state.f, &mut self.counts);
        self.tally.add(self.counts.tried - tried);
        match accepted {
            Some((cache, acc)) => {
                *state = State { point: trial, cache, f: acc.c, accepted: Some(acc) };
                true
            }
            None => false,
        }
    }

    /// Maximise from `state` with first steps `step0` (0: the variable is fixed); whether the
    /// steps converged (rather than the budget running out).
    fn run(&mut self, state: &mut State, step0: &[f64]) -> bool {
        let mut step = step0.to_vec();
        let n = self.problem.variables.len();
        loop {
            let mut improved = false;
            for (k, &h) in step.iter().enumerate().take(n) {
                if h == 0.0 {
                    continue;
                }
                let v = self.problem.variables[k];
                for sign in [self.signs[k], -self.signs[k]] {
                    if self.spent() {
                        return false;
                    }
                    if self.step(state, v, sign * h) {
                        self.signs[k] = sign;
                        improved = true;
                        // The same move again while it pays.
                        while !self.spent() && self.step(state, v, sign * h) {}
                        break;
                    }
                }
            }
            if !improved {
                for s in &mut step {
                    *s *= 0.5;
                }
                if step.iter().zip(step0).all(|(s, s0)| *s <= MIN_STEP_RATIO * s0) {
                    return true;
                }
            }
        }
    }
}

/// The free variables of a subset of `nf` fingers under `settings`, with their first steps and
/// names (`finger_names` of the subset).
fn variables(settings: &SpatialPlanSettings, finger_names: &[String]) -> Vec<(Variable, f64, String)> {
    let mut out = Vec::new();
    if let PositionFreedom::Box { lower, upper, step } = &settings.position_freedom {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if upper[k] > lower[k] {
                out.push((Variable::Position(k), *step, format!("position.{axis}")));
            }
        }
    }
    match &settings.orientation_freedom {
        OrientationFreedom::Fixed => {}
        OrientationFreedom::Axis { range_rad, step_rad, .. } => {
            if range_rad[1] > range_rad[0] {
                out.push((Variable::Angle, *step_rad, "orientation.angle".into()));
            }
        }
        OrientationFreedom::Cone { cone_rad, spin_rad, step_rad, .. } => {
            if *cone_rad > 0.0 {
                out.push((Variable::Tilt(0), *step_rad, "orientation.tilt.1".into()));
                out.push((Variable::Tilt(1), *step_rad, "orientation.tilt.2".into()));
            }
            if spin_rad[1] > spin_rad[0] {
                out.push((Variable::Spin, *step_rad, "orientation.spin".into()));
            }
        }
    }
    for (slot, name) in finger_names.iter().enumerate() {
        for dir in 0..2 {
            out.push((
                Variable::Contact { slot, dir },
                // An explicit `contacts.list` keeps the listed contacts (no step: dropped below).
                settings.contact_spacing_m.unwrap_or(0.0),
                format!("contact.{name}.t{}", dir + 1),
            ));
        }
    }
    out.retain(|(_, s, _)| *s > 0.0 && s.is_finite());
    out
}

/// Which variables a refinement may move (all by default; the tests fix some).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Freedom {
    /// The pose (position and orientation, where the space is continuous).
    pub pose: bool,
    /// The contacts.
    pub contacts: bool,
}

impl Default for Freedom {
    fn default() -> Self {
        Freedom { pose: true, contacts: true }
    }
}

/// Refine the best `settings.refine.starts` grasps of `top` (reported by [`super::plan_spatial`]
/// for `model` with `settings` and `options`; `collisions`: its collision stage, if it ran),
/// reporting the trial points spent to `progress` (stage [`crate::progress::REFINEMENT`]).
pub fn refine_spatial(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    collisions: Option<&PlanCollisions<'_>>,
    top: &[SpatialPlannedGrasp],
    progress: Progress<'_>,
) -> SpatialRefinement {
    refine_spatial_with(model, settings, options, collisions, top, Freedom::default(), progress)
}

/// [`refine_spatial`] with only the variables `freedom` allows.
pub fn refine_spatial_with(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    collisions: Option<&PlanCollisions<'_>>,
    top: &[SpatialPlannedGrasp],
    freedom: Freedom,
    progress: Progress<'_>,
) -> SpatialRefinement {
    let t0 = std::time::Instant::now();
    let starts: Vec<&SpatialPlannedGrasp> = top.iter().take(settings.refine.starts).collect();
    let tally = RefineProgress::new(progress, starts.len(), settings.refine.max_evaluations);
    let grasps: Vec<SpatialRefinedGrasp> = starts
        .par_iter()
        .map(|g| {
            let r = refine_one(model, settings, options, collisions, g, freedom, &tally);
            tally.finished(r.counts.tried);
            r
        })
        .collect();
    let best = grasps
        .iter()
        .enumerate()
        .fold(None, |acc: Option<(usize, f64)>, (i, r)| match acc {
            Some((_, c)) if c >= r.condition_number => acc,
            _ => Some((i, r.condition_number)),
        })
        .map(|(i, _)| i);
    SpatialRefinement { settings: settings.refine, time_s: t0.elapsed().as_secs_f64(), best, grasps }
}

/// The start's grasp unchanged (a start the refinement cannot rebuild, which does not happen for
/// a grasp the planner reported).
fn unrefined(g: &SpatialPlannedGrasp) -> SpatialRefinedGrasp {
    SpatialRefinedGrasp {
        start_rank: g.rank,
        start_condition_number: g.condition_number,
        condition_number: g.condition_number,
        improvement: 0.0,
        variables: Vec::new(),
        counts: RefineCounts::default(),
        converged: true,
        position_shift_m: [0.0; 3],
        rotation_change_deg: 0.0,
        contact_shift_m: vec![0.0; g.contacts.len()],
        grasp: g.clone(),
    }
}

fn refine_one(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    options: &AnalysisOptions,
    collisions: Option<&PlanCollisions<'_>>,
    g: &SpatialPlannedGrasp,
    freedom: Freedom,
    tally: &RefineProgress<'_>,
) -> SpatialRefinedGrasp {
    // The start as the search built it: the subset, the contacts from their faces and face
    // coordinates, the pose and its coordinates in the orientation set.
    let fingers: Option<Vec<usize>> =
        g.fingers.iter().map(|n| model.hand.fingers.iter().position(|f| &f.name == n)).collect();
    let contacts: Option<Vec<Candidate>> = g
        .contacts
        .iter()
        .map(|c| {
            let surface = model.object.surface_point_on_face(c.face, &c.uv, "plan.refine").ok()?;
            Some(Candidate { surface, uv: c.uv, edge_clearance_m: model.object.vertex_clearance(&surface) })
        })
        .collect();
    let (Some(fingers), Some(contacts)) = (fingers, contacts) else { return unrefined(g) };
    let trial_options = AnalysisOptions { classical_metrics: false, ..options.clone() };
    let orientation = Orientation { rpy: g.rotation_rpy };
    let coordinates =
        settings.orientations.iter().position(|o| *o == orientation).map(|i| settings.orientation_coordinates[i]);
    let names = g.fingers.clone();
    let mut vars = variables(settings, &names);
    vars.retain(|(v, ..)| match v {
        Variable::Contact { .. } => freedom.contacts,
        // An orientation the set does not list (cannot happen) keeps the start's orientation.
        Variable::Angle | Variable::Tilt(_) | Variable::Spin => freedom.pose && coordinates.is_some(),
        Variable::Position(_) => freedom.pose,
    });
    let reference = contacts
        .iter()
        .map(|c| {
            let Shape::Mesh(mesh) = &model.object.shape else { return Vector3::x() };
            mesh.triangle_frame(c.surface.face).map_or_else(Vector3::x, |(_, u, _)| u)
        })
        .collect();
    let mut problem = Problem {
        model,
        settings,
        // The trial points' analyses skip the classical metrics (a hull enumeration each), which
        // only the reported grasp carries: it is analysed again below with `options`.
        options: &trial_options,
        collisions,
        regions: fingers.iter().map(|&f| FingerRegion::new(model, settings, f)).collect(),
        reach: fingers.iter().map(|&f| reach_m(&model.hand.fingers[f])).collect(),
        template: criterion_template(model, &fingers, options),
        fingers: fingers.clone(),
        reference,
        variables: vars.iter().map(|(v, ..)| *v).collect(),
    };
    let start = Point { position: g.position, coordinates: coordinates.unwrap_or([0.0; 3]), orientation, contacts };
    let Some(cache) = problem.cache(&start) else { return unrefined(g) };
    let step0: Vec<f64> = vars.iter().map(|(_, s, _)| *s).collect();
    let mut state = State { point: start.clone(), cache, f: g.condition_number, accepted: None };
    let n = vars.len();
    let mut compass = Compass {
        problem: &mut problem,
        budget: settings.refine.max_evaluations,
        counts: RefineCounts::default(),
        signs: vec![1.0; n],
        tally,
    };
    // Restarts with the first steps from each converged point, while they improve: the
    // coordinate moves stall where the optimum lies on a constraint's slanted boundary.
    let mut converged = compass.run(&mut state, &step0);
    while converged {
        let before = state.f;
        converged = compass.run(&mut state, &step0);
        if state.f <= before {
            break;
        }
    }
    let counts = compass.counts;
    let Some(acc) = state.accepted.clone() else {
        return SpatialRefinedGrasp {
            variables: vars.into_iter().map(|(.., name)| name).collect(),
            counts,
            converged,
            ..unrefined(g)
        };
    };
    let p = &state.point;
    let cs: Vec<&Candidate> = p.contacts.iter().collect();
    // The accepted analysis again, with the classical metrics (the same c: the model is the same).
    let analysis = analyze_grasp(model, settings.mu, &fingers, &cs, p.position, p.orientation, options);
    debug_assert_eq!(analysis.condition_number, acc.analysis.condition_number);
    let mut grasp = planned_grasp(
        model,
        &fingers,
        &cs,
        (p.position, p.orientation),
        (acc.search_c, acc.search_angle_deg),
        (acc.verdict, acc.clearance),
        analysis,
    );
    grasp.rank = g.rank;
    let r_change = p.orientation.rotation() * orientation.rotation().transpose();
    SpatialRefinedGrasp {
        start_rank: g.rank,
        start_condition_number: g.condition_number,
        condition_number: grasp.condition_number,
        improvement: grasp.condition_number / g.condition_number - 1.0,
        variables: vars.into_iter().map(|(.., name)| name).collect(),
        counts,
        converged,
        position_shift_m: std::array::from_fn(|k| p.position[k] - g.position[k]),
        rotation_change_deg: ((r_change.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees(),
        contact_shift_m: p
            .contacts
            .iter()
            .zip(&start.contacts)
            .map(|(a, b)| (a.surface.point - b.surface.point).norm())
            .collect(),
        grasp,
    }
}

#[cfg(test)]
#[path = "refine_tests.rs"]
mod tests;
