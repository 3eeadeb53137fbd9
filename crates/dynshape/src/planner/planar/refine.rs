//! Continuous refinement beyond the grid: a local search, started from each of the
//! best grid grasps, over the object pose `(x, y, phi)` and the two contacts' positions `s0`, `s1`
//! along their faces, for the largest condition number `c`.
//!
//! **Variables and bounds.** `x`, `y`, `phi` stay within the grid's extent (its first and last
//! nodes; a single-node range keeps the variable fixed); each contact stays on its start's face,
//! `vertex_clearance` from both ends (the same allowed range as the grid's contacts, without the
//! step). Faces are not changed: the refinement answers "what did the grid resolution cost".
//!
//! **Constraints by rejection.** A point is scored `c` if it passes every test of the grid search
//! (force closure with the grid's margin, reach, the elbow branch, joint limits, the Jacobian
//! threshold, the collisions unless `paper_literal`, the criterion's direction test) and `-inf`
//! otherwise. The evaluation is the grid's closed-form kernel ([`super::kernel`]) and collision
//! rules ([`crate::collision::planar`]) on one candidate. Because the optimum usually lies on a
//! constraint's boundary, a refined point must pass the tests with small margins (see
//! [`ANGLE_MARGIN_DEG`], [`LENGTH_MARGIN_M`], [`RATIO_MARGIN`]), so that the general analysis,
//! which rounds differently, agrees with the verdict.
//!
//! **Method.** A Hooke-Jeeves pattern search, deterministic (no randomness, fixed order of the
//! coordinates): exploratory moves of `+-step` along each coordinate, pattern moves along a
//! successful displacement, halving all steps when no move improves. The steps start at the grid's
//! (`x_step`, `y_step`, `phi_step`, `contact_step`); the search stops when every step is below
//! [`MIN_STEP_RATIO`] of its start, then restarts from the point found with the grid's steps
//! while a restart improves, until the hard budget of `refine_evaluations` evaluations per start is
//! spent. It is a local method: it finds a better grasp near each grid optimum, not
//! the global continuous optimum.
//!
//! Every refined grasp is re-analysed by [`crate::analysis::analyze`] (`verified` says whether the
//! analysis is feasible, agrees on `c` and meets the criterion).

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use super::kernel::{
    FingerPoint, FingerStage, GRAM_FALLBACK_RATIO, PlanarHand, PoseFrame, condition_by_svd, direction_and_eigen,
    direction_angle_deg, direction_passes, explicit_pbx, finger_point, pair_gram, stable_lambda_min,
};
use super::space::{ContactCandidate, FORCE_CLOSURE_MARGIN_RAD, PlanSettings, closure_margin, xy};
use super::{GraspSolution, Plan, PlanPose, PlannedGrasp};
use crate::analysis::AnalysisOptions;
use crate::collision::planar::{ObjectOutline, fingers_collide};
use crate::error::Error;
use crate::object::{Polygon, Shape};
use crate::planner::refine::{RefineProgress, RefineSettings};
use crate::progress::Progress;
use crate::system::SystemModel;

/// A refined point keeps its min singular vector this much inside the angle tolerance, degrees.
pub const ANGLE_MARGIN_DEG: f64 = 1e-6;
/// ... its links this much further than `link_radius` from the object and each other, m.
pub const LENGTH_MARGIN_M: f64 = 1e-9;
/// ... and each finger's Jacobian ratio this much (relative) above `min_jacobian_ratio`.
pub const RATIO_MARGIN: f64 = 1e-9;
/// The search stops once every step is below this fraction of its initial (grid) step.
pub const MIN_STEP_RATIO: f64 = 1e-5;
/// One grid grasp and its refinement.
#[derive(Debug, Clone, Serialize)]
pub struct RefinedGrasp {
    /// Rank of the grid grasp it started from (1 for the grid's best).
    pub start_rank: usize,
    /// `c` of the grid grasp.
    pub grid_condition_number: f64,
    /// `grasp.condition_number / grid_condition_number - 1`: what the grid's resolution cost.
    pub improvement: f64,
    /// Refined minus grid: `[dx (m), dy (m), dphi (rad), ds0 (m), ds1 (m)]`.
    pub shift: Vec<f64>,
    /// Candidate evaluations spent (at most the budget).
    pub evaluations: usize,
    /// `true`: the steps shrank below [`MIN_STEP_RATIO`] of the grid's; `false`: the budget ran out.
    pub converged: bool,
    /// Whether the analysis is feasible, its `c` equals the kernel's (to 1e-6, relative) and its min
    /// singular vector lies within the tolerance.
    pub verified: bool,
    /// The refined grasp (its fields appear beside the others in the JSON): its `condition_number`
    /// (kernel) is never below `grid_condition_number`, its contacts lie on the grid grasp's faces,
    /// and its `analysis` is the general analysis of the refined grasp.
    #[serde(flatten)]
    pub grasp: GraspSolution,
}

/// The refinement of a plan's best grid grasps.
#[derive(Debug, Clone, Serialize)]
pub struct Refinement {
    /// The settings used.
    pub settings: RefineSettings,
    /// Wall clock, s.
    pub time_s: f64,
    /// Index in `grasps` of the largest refined `c`: 0, unless there are none.
    pub best: Option<usize>,
    /// One per start, by refined `c` (largest first; ties in the grid's rank order);
    /// `start_rank` says which grid grasp each started from.
    pub grasps: Vec<RefinedGrasp>,
}

impl Refinement {
    /// The refined grasp with the largest `c`.
    pub fn best_grasp(&self) -> Option<&RefinedGrasp> {
        self.best.map(|i| &self.grasps[i])
    }
}

/// Number of continuous variables: `x, y, phi, s0, s1`.
const DIM: usize = 5;
type Point = [f64; DIM];

/// A candidate accepted by the kernel.
#[derive(Debug, Clone, Copy)]
struct Evaluation {
    c: f64,
    angle_deg: f64,
    fingers: [FingerPoint; 2],
}

/// The refinement problem of one start: everything constant over its evaluations.
struct Problem<'a> {
    hand: &'a PlanarHand,
    polygon: &'a Polygon,
    outline: &'a ObjectOutline,
    settings: &'a PlanSettings,
    mu: [f64; 2],
    task_point: Vector2<f64>,
    precision_axis: Vector2<f64>,
    faces: [usize; 2],
    lower: Point,
    upper: Point,
}

impl Problem<'_> {
    fn contact(&self, face: usize, s: f64) -> Option<ContactCandidate> {
        let point = self.polygon.point_on_face(face, s)?;
        let normal = self.polygon.outward_normal(face)?;
        Some(ContactCandidate { face, s, point, normal })
    }

    /// The kernel's verdict on `v`, with the refinement's margins when `strict`.
    fn evaluate(&self, v: &Point, strict: bool) -> Option<Evaluation> {
        let [x, y, phi, s0, s1] = *v;
        let s = self.settings;
        let (angle_margin, length_margin, ratio_margin) =
            if strict { (ANGLE_MARGIN_DEG, LENGTH_MARGIN_M, RATIO_MARGIN) } else { (0.0, 0.0, 0.0) };
        let contacts = [self.contact(self.faces[0], s0)?, self.contact(self.faces[1], s1)?];
        if closure_margin(&contacts[0], &contacts[1], self.mu) <= FORCE_CLOSURE_MARGIN_RAD {
            return None;
        }
        let com = Vector2::new(x, y);
        let tol = (s.angle_tolerance_deg - angle_margin).max(angle_margin);
        let frame = PoseFrame::new(self.hand, com, phi, self.task_point, self.precision_axis, tol);
        let (rot, inv) = (frame.rot, frame.rot.transpose());
        let ratio = s.min_jacobian_ratio * (1.0 + ratio_margin);
        let radius = s.link_radius + length_margin;
        let collisions = !s.paper_literal;
        let mut chains = [[Vector2::zeros(); 3]; 2];
        let mut fingers = [None, None];
        for (f, c) in contacts.iter().enumerate() {
            let finger = &self.hand.fingers[f];
            let fp = finger_point(finger, com + rot * c.point, &frame, ratio);
            if fp.stage != FingerStage::Pass {
                return None;
            }
            let base = inv * (finger.base - com);
            let elbow = inv * (fp.elbow - com);
            if collisions && self.outline.finger_collides(base, elbow, c.point, c.face, c.normal, radius) {
                return None;
            }
            chains[f] = [base, elbow, c.point];
            fingers[f] = Some(fp);
        }
        let fingers = [fingers[0]?, fingers[1]?];
        let g = pair_gram(&frame, &fingers[0].a, &fingers[0].q_gram, &fingers[1].a, &fingers[1].q_gram);
        if !direction_passes(&frame, g) {
            return None;
        }
        if collisions && fingers_collide(&chains[0], &chains[1], radius) {
            return None;
        }
        let (_, lmax, _) = direction_and_eigen(&frame, g);
        let lmin = stable_lambda_min(g, lmax);
        let c = if lmin > GRAM_FALLBACK_RATIO * lmax {
            (lmax / lmin).sqrt()
        } else {
            condition_by_svd(&explicit_pbx(&frame, &fingers[0], &fingers[1]))?
        };
        c.is_finite().then_some(Evaluation { c, angle_deg: direction_angle_deg(g), fingers })
    }
}

/// The Hooke-Jeeves search of one start: counts evaluations against the budget.
struct PatternSearch<'a, 'b> {
    problem: &'a Problem<'b>,
    budget: usize,
    evaluations: usize,
}

impl PatternSearch<'_, '_> {
    fn clamp(&self, mut v: Point) -> Point {
        for (k, x) in v.iter_mut().enumerate() {
            *x = x.clamp(self.problem.lower[k], self.problem.upper[k]);
        }
        v
    }

    /// `c` at `v` (strict margins), `-inf` when infeasible or the budget is spent.
    fn score(&mut self, v: &Point) -> f64 {
        if self.evaluations >= self.budget {
            return f64::NEG_INFINITY;
        }
        self.evaluations += 1;
        self.problem.evaluate(v, true).map_or(f64::NEG_INFINITY, |e| e.c)
    }

    /// Coordinate-wise `+-step` moves from `(v, fv)`, each kept if it improves.
    fn explore(&mut self, mut v: Point, mut fv: f64, step: &Point) -> (Point, f64) {
        for k in 0..DIM {
            if step[k] == 0.0 {
                continue;
            }
            for sign in [1.0, -1.0] {
                let mut t = v;
                t[k] += sign * step[k];
                let t = self.clamp(t);
                if t == v {
                    continue;
                }
                let ft = self.score(&t);
                if ft > fv {
                    (v, fv) = (t, ft);
                    break;
                }
            }
        }
        (v, fv)
    }

    /// Maximise from `start` (whose value is `f_start`) with initial steps `step0`; returns the best
    /// point, its value and whether the steps converged (rather than the budget running out).
    fn run(&mut self, start: Point, f_start: f64, step0: Point) -> (Point, f64, bool) {
        let (mut base, mut fbase) = (start, f_start);
        let mut step = step0;
        loop {
            if self.evaluations >= self.budget {
                return (base, fbase, false);
            }
            let (mut x, mut fx) = self.explore(base, fbase, &step);
            if fx > fbase {
                // Pattern moves while they pay.
                loop {
                    let prev = base;
                    (base, fbase) = (x, fx);
                    let p = self.clamp(std::array::from_fn(|k| 2.0 * x[k] - prev[k]));
                    let fp = if p == base { fbase } else { self.score(&p) };
                    (x, fx) = self.explore(p, fp, &step);
                    if fx <= fbase {
                        break;
                    }
                }
            } else {
                for s in &mut step {
                    *s *= 0.5;
                }
                if step.iter().zip(&step0).all(|(s, s0)| *s <= MIN_STEP_RATIO * s0) {
                    return (base, fbase, true);
                }
            }
        }
    }
}

/// The extent of a grid and its step (0 for a single node).
fn extent(nodes: &[f64]) -> (f64, f64, f64) {
    let (lo, hi) = (nodes[0], nodes[nodes.len() - 1]);
    let step = if nodes.len() > 1 { nodes[1] - nodes[0] } else { 0.0 };
    (lo, hi, step)
}

/// Refine the best `refine.starts` grid grasps of `plan` (found by [`super::plan`] on `model` with
/// `settings`), re-analysing each refined grasp with `options`. Starts run in parallel; each is
/// deterministic, so the result does not depend on the threads.
///
/// # Errors
/// A model the kernel does not handle (as [`super::plan`]).
pub fn refine(
    model: &SystemModel,
    plan: &Plan,
    settings: &PlanSettings,
    refine: &RefineSettings,
    options: &AnalysisOptions,
    progress: Progress<'_>,
) -> Result<Refinement, Error> {
    let t0 = std::time::Instant::now();
    let hand = PlanarHand::from_model(model)?;
    let Shape::Polygon(polygon) = &model.object.shape else {
        return Err(Error::invalid("object.shape", "the planner needs a planar polygon", "use a polygon shape"));
    };
    if model.contacts.len() != 2 {
        return Err(Error::invalid("grasp.contacts", "the planner needs two contacts (their mu is used)", "give two"));
    }
    let outline = ObjectOutline::new(polygon);
    let task = &model.task;
    let axis: Vector3<f64> = task.rotation.column(task.precision_axis).into();
    let mu = [model.contacts[0].mu, model.contacts[1].mu];
    let (xl, xh, xs) = extent(&settings.xs);
    let (yl, yh, ys) = extent(&settings.ys);
    let (pl, ph, ps) = extent(&settings.phis);
    let starts: Vec<_> = plan.top.iter().take(refine.starts).collect();
    // Per start: a start's evaluations take microseconds.
    let tally = RefineProgress::new(progress, starts.len(), refine.max_evaluations);
    let grasps: Vec<RefinedGrasp> = starts
        .par_iter()
        .map(|g| {
            let faces = [g.grasp.contacts[0].face, g.grasp.contacts[1].face];
            let range = |f: usize| {
                let len = polygon.face_length(f).unwrap_or(0.0);
                (settings.vertex_clearance, (len - settings.vertex_clearance).max(settings.vertex_clearance))
            };
            let (r0, r1) = (range(faces[0]), range(faces[1]));
            let problem = Problem {
                hand: &hand,
                polygon,
                outline: &outline,
                settings,
                mu,
                task_point: xy(&task.point),
                precision_axis: Vector2::new(axis.x, axis.y),
                faces,
                lower: [xl, yl, pl, r0.0, r1.0],
                upper: [xh, yh, ph, r0.1, r1.1],
            };
            let pose = &g.grasp.object_pose;
            let start: Point = [pose.x, pose.y, pose.phi, g.grasp.contacts[0].s, g.grasp.contacts[1].s];
            let step0: Point = [
                xs,
                ys,
                ps,
                if r0.1 > r0.0 { settings.contact_step } else { 0.0 },
                if r1.1 > r1.0 { settings.contact_step } else { 0.0 },
            ];
            let mut search = PatternSearch { problem: &problem, budget: refine.max_evaluations, evaluations: 0 };
            // Restarts with the grid's steps from each converged point, while they improve: the
            // coordinate moves stall where the optimum lies on a constraint's slanted boundary.
            let (mut best, mut f_best, mut converged) = search.run(start, g.grasp.condition_number, step0);
            while converged {
                let (b, f, c) = search.run(best, f_best, step0);
                if f <= f_best {
                    break;
                }
                (best, f_best, converged) = (b, f, c);
            }
            // The start itself is scored by the grid (no margins), so an unimproved start is the
            // grid grasp.
            let eval = problem.evaluate(&best, best != start);
            let contacts = [problem.contact(faces[0], best[3]), problem.contact(faces[1], best[4])];
            let Some(contacts) = contacts[0].zip(contacts[1]).map(|(a, b)| [a, b]) else {
                unreachable!("the search keeps the contacts on their faces")
            };
            let found = Found { start, best, eval, contacts, evaluations: search.evaluations, converged };
            let r = report(model, options, settings, g, &found);
            tally.finished(0);
            r
        })
        .collect();
    // By refined c, largest first (a stable sort: ties keep the grid's rank order), as the 3-D
    // refinement reports them; `start_rank` says where each began.
    let mut grasps = grasps;
    grasps.sort_by(|a, b| b.grasp.condition_number.total_cmp(&a.grasp.condition_number));
    let best = (!grasps.is_empty()).then_some(0);
    Ok(Refinement { settings: *refine, time_s: t0.elapsed().as_secs_f64(), best, grasps })
}

/// The outcome of one start's search.
struct Found {
    start: Point,
    best: Point,
    eval: Option<Evaluation>,
    contacts: [ContactCandidate; 2],
    evaluations: usize,
    converged: bool,
}

fn report(
    model: &SystemModel,
    options: &AnalysisOptions,
    settings: &PlanSettings,
    g: &PlannedGrasp,
    found: &Found,
) -> RefinedGrasp {
    let (start, best) = (&found.start, &found.best);
    let [x, y, phi, _, _] = *best;
    let pose = PlanPose { x, y, phi };
    let grid_c = g.grasp.condition_number;
    // The kernel accepted the start in the grid search, so `eval` is `None` only by rounding, and
    // then `best` is the start: report the grid's values.
    let (c, angle_deg, joint_angles) = found.eval.as_ref().map_or_else(
        || (grid_c, g.grasp.angle_deg, g.grasp.joint_angles.clone()),
        |e| (e.c.max(grid_c), e.angle_deg, e.fingers.iter().map(|f| f.joint_angles().to_vec()).collect()),
    );
    let [ca, cb] = &found.contacts;
    let grasp = GraspSolution::new(model, options, pose, [ca, cb], c, angle_deg, joint_angles);
    let analysis = &grasp.analysis;
    let verified = analysis.feasible
        && analysis.condition_number.is_some_and(|ca| (ca - c).abs() <= 1e-6 * c)
        && analysis.min_vector_to_precision_axis_deg.is_some_and(|a| a <= settings.angle_tolerance_deg);
    RefinedGrasp {
        start_rank: g.rank,
        grid_condition_number: grid_c,
        improvement: c / grid_c - 1.0,
        shift: (0..DIM).map(|k| best[k] - start[k]).collect(),
        evaluations: found.evaluations,
        converged: found.converged,
        verified,
        grasp,
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Vector2, Vector3};

    use super::*;
    use crate::analysis::analyze;
    use crate::hand::ik::jacobian_conditioning;
    use crate::hand::kinematics::forward_kinematics;
    use crate::planner::planar::{PlannedContact, object_pose, plan_and_refine, with_contacts};
    use crate::scenario::{self, BuiltScenario, LoadedScenario};

    fn load(name: &str, overrides: &[&str]) -> (LoadedScenario, BuiltScenario) {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let loaded = scenario::load(name, &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        (loaded, built)
    }

    fn planned(name: &str, overrides: &[&str]) -> (LoadedScenario, BuiltScenario, PlanSettings, Plan) {
        let (loaded, built) = load(name, overrides);
        let settings = crate::scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
        let r = crate::scenario::refine_settings(&loaded.scenario).unwrap();
        let p =
            plan_and_refine(&built.model, &settings, &r, &built.analysis_options(), crate::progress::SILENT).unwrap();
        (loaded, built, settings, p)
    }

    /// Every feasibility test and the criterion through the general path, on `g`.
    fn check_general(name: &str, built: &BuiltScenario, s: &PlanSettings, g: &RefinedGrasp) {
        let model = &built.model;
        let Shape::Polygon(poly) = &model.object.shape else { panic!("planar") };
        let outline = ObjectOutline::new(poly);
        let cand = |c: &PlannedContact| {
            let point = poly.point_on_face(c.face, c.s).unwrap();
            assert!((point - Vector2::new(c.point_object[0], c.point_object[1])).norm() < 1e-12);
            ContactCandidate { face: c.face, s: c.s, point, normal: poly.outward_normal(c.face).unwrap() }
        };
        let (ca, cb) = (cand(&g.grasp.contacts[0]), cand(&g.grasp.contacts[1]));
        let m = with_contacts(model, &ca, &cb);
        let op = object_pose(&g.grasp.object_pose);
        let an = analyze(&m, &op, &built.analysis_options());
        let what = format!("{name} start {}", g.start_rank);
        assert!(an.feasible, "{what}: {:?}", an.reasons);
        assert!(an.force_closure.force_closure, "{what}");
        assert!(closure_margin(&ca, &cb, [m.contacts[0].mu, m.contacts[1].mu]) > FORCE_CLOSURE_MARGIN_RAD);
        let c = an.condition_number.unwrap();
        assert!((c - g.grasp.condition_number).abs() <= 1e-9 * c, "{what}: {c} vs {}", g.grasp.condition_number);
        assert!(c >= g.grid_condition_number * (1.0 - 1e-12), "{what}: {c} < grid {}", g.grid_condition_number);
        assert!(an.min_vector_to_precision_axis_deg.unwrap() <= s.angle_tolerance_deg, "{what}");
        let q = an.joint_angles.as_ref().unwrap();
        for (i, f) in m.hand.fingers.iter().enumerate() {
            assert!(jacobian_conditioning(f, &q[i]) >= s.min_jacobian_ratio, "{what}: finger {i} singular");
            for (k, l) in f.links.iter().enumerate() {
                assert!((l.limits.0..=l.limits.1).contains(&q[i][k]), "{what}: finger {i} joint {k} limit");
            }
        }
        if !s.paper_literal {
            let to_obj = |p: &Vector3<f64>| {
                let l = op.rotation.transpose() * (p - op.position);
                Vector2::new(l.x, l.y)
            };
            let chain = |i: usize| {
                let k = forward_kinematics(&m.hand.fingers[i], &q[i]);
                [to_obj(&k.joint_origins[0]), to_obj(&k.joint_origins[1]), to_obj(&k.tip)]
            };
            let (f0, f1) = (chain(0), chain(1));
            for (f, c) in [(&f0, &ca), (&f1, &cb)] {
                assert!(!outline.finger_collides(f[0], f[1], c.point, c.face, c.normal, s.link_radius), "{what}");
            }
            assert!(!fingers_collide(&f0, &f1, s.link_radius), "{what}");
        }
        // The allowed ranges: pose within the grid's extent, contacts clear of the vertices.
        let p = &g.grasp.object_pose;
        let inside = |v: f64, nodes: &[f64]| v >= nodes[0] && v <= nodes[nodes.len() - 1];
        assert!(inside(p.x, &s.xs) && inside(p.y, &s.ys) && inside(p.phi, &s.phis), "{what}: {p:?}");
        for c in &g.grasp.contacts {
            let len = poly.face_length(c.face).unwrap();
            assert!(c.s >= s.vertex_clearance && c.s <= len - s.vertex_clearance, "{what}: s = {}", c.s);
        }
        assert!(g.verified && g.grasp.analysis.feasible, "{what}");
    }

    #[test]
    fn refined_grasps_beat_their_starts_and_pass_the_general_path() {
        for (name, extra) in
            [("peg", None), ("peg_offset", None), ("l_shape_x", None), ("l_shape_y", Some("plan.paper_literal=true"))]
        {
            let mut o = vec!["plan.contact_step=0.001", "plan.phi_step=0.07", "plan.refine_starts=3"];
            o.extend(extra);
            let (_, built, s, p) = planned(name, &o);
            let r = p.refined.as_ref().unwrap();
            assert_eq!(r.grasps.len(), 3.min(p.top.len()));
            // Sorted by refined c; every start once.
            assert!(r.grasps.windows(2).all(|w| w[0].grasp.condition_number >= w[1].grasp.condition_number), "{name}");
            assert_eq!(r.best, Some(0));
            let mut ranks: Vec<usize> = r.grasps.iter().map(|g| g.start_rank).collect();
            ranks.sort_unstable();
            assert_eq!(ranks, p.top.iter().take(3).map(|t| t.rank).collect::<Vec<_>>());
            for g in &r.grasps {
                let top = p.top.iter().find(|t| t.rank == g.start_rank).unwrap();
                assert_eq!(g.grid_condition_number, top.grasp.condition_number);
                assert!(g.grasp.condition_number >= g.grid_condition_number, "{name}");
                assert!(g.evaluations <= r.settings.max_evaluations);
                assert_eq!(g.grasp.contacts[0].face, top.grasp.contacts[0].face);
                assert_eq!(g.grasp.contacts[1].face, top.grasp.contacts[1].face);
                check_general(name, &built, &s, g);
            }
            let best = r.best_grasp().unwrap();
            assert!(r.grasps.iter().all(|g| g.grasp.condition_number <= best.grasp.condition_number));
        }
    }

    #[test]
    fn refined_grasp_analyses_through_the_scenario_file() {
        let fast = ["plan.contact_step=0.001", "plan.phi_step=0.07", "plan.refine_starts=1"];
        let (_, _, s, p) = planned("peg", &fast);
        let g = p.refined.as_ref().unwrap().best_grasp().unwrap();
        let mut o: Vec<&str> = fast.to_vec();
        o.extend(g.grasp.analyze_overrides.iter().map(String::as_str));
        let (_, b) = load("peg", &o);
        let an = analyze(&b.model, &b.pose, &b.analysis_options());
        assert!(an.feasible, "{:?}", an.reasons);
        let c = an.condition_number.unwrap();
        assert!((c - g.grasp.condition_number).abs() <= 1e-9 * c);
        assert!(an.min_vector_to_precision_axis_deg.unwrap() <= s.angle_tolerance_deg);
    }

    #[test]
    fn refinement_is_deterministic_and_keeps_its_budget() {
        let o = ["plan.contact_step=0.001", "plan.phi_step=0.07", "plan.refine_starts=4"];
        let (_, _, _, a) = planned("l_shape_x", &o);
        let (_, _, _, b) = planned("l_shape_x", &o);
        let text = |p: &Plan| serde_json::to_string(&p.refined.as_ref().unwrap().grasps).unwrap();
        assert_eq!(text(&a), text(&b));
        // A tiny budget: spent exactly, never exceeded, and the result still no worse than the grid.
        let o = ["plan.contact_step=0.001", "plan.phi_step=0.07", "plan.refine_starts=2", "plan.refine_evaluations=7"];
        let (_, built, s, p) = planned("peg", &o);
        for g in &p.refined.as_ref().unwrap().grasps {
            assert_eq!(g.evaluations, 7);
            assert!(!g.converged);
            assert!(g.grasp.condition_number >= g.grid_condition_number);
            check_general("peg (budget 7)", &built, &s, g);
        }
        // No refinement asked: no field.
        let (_, _, _, p) = planned("peg", &["plan.contact_step=0.001", "plan.phi_step=0.07"]);
        assert!(p.refined.is_none());
        assert!(!serde_json::to_string(&p).unwrap().contains("\"refined\""));
    }

    #[test]
    fn bad_refinement_fields_name_the_field() {
        for (o, field) in [
            ("plan.refine_starts=11", "plan.refine_starts"),
            ("plan.refine_evaluations=0", "plan.refine_evaluations"),
            ("plan.refine_evaluations=2000000", "plan.refine_evaluations"),
        ] {
            let (loaded, _) = load("peg", &[o]);
            let e = scenario::refine_settings(&loaded.scenario).unwrap_err();
            assert!(e.to_string().contains(field), "{o}: {e}");
        }
    }
}
