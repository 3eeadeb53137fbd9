//! The search space of Section V: object poses on a grid and contact points along the allowed
//! faces ([`PlanSettings`], built from plain values: a scenario's `[plan]` section is converted to
//! it in `scenario/`), the paper's values of every setting ([`paper`]), and the contact pairs that
//! are force closure (decided once, in the object frame).

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use crate::error::{Error, num};
use crate::grasp::force_closure::two_finger_planar;
use crate::grasp::friction::ContactFrame;
use crate::object::{ObjectModel, Shape};
use crate::space::Restriction;

/// The paper's Section V search: the default of every planner setting (and so of a scenario's
/// `[plan]` section). Ranges are `[lower, upper]`.
pub mod paper {
    /// Range of the object's centre-of-mass x in the hand frame, m.
    pub const X_RANGE_M: [f64; 2] = [-0.05, 0.05];
    /// Range of the centre-of-mass y, m.
    pub const Y_RANGE_M: [f64; 2] = [0.05, 0.10];
    /// Step of x and of y, m.
    pub const XY_STEP_M: f64 = 0.01;
    /// Range of the object's orientation phi, rad.
    pub const PHI_RANGE_RAD: [f64; 2] = [-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2];
    /// Step of phi, rad.
    pub const PHI_STEP_RAD: f64 = 0.035;
    /// Step of the contact points along a face, m.
    pub const CONTACT_STEP_M: f64 = 0.0005;
    /// Distance of every contact from both ends of its face, m.
    pub const VERTEX_CLEARANCE_M: f64 = 0.005;
    /// Largest angle between the min singular vector and the precision axis, degrees.
    pub const ANGLE_TOLERANCE_DEG: f64 = 5.0;
    /// Grasps reported.
    pub const TOP_K: usize = 10;
    /// Radius of the finger links in the collision checks, m: links 8 mm thick, below the vertex
    /// clearance so that every allowed contact can be reached (not from the paper, which does not
    /// check collisions).
    pub const LINK_RADIUS_M: f64 = crate::hand::collision::DEFAULT_LINK_RADIUS_M;
    /// Smallest accepted `sigma_min / sigma_max` of a finger's tip Jacobian (not from the paper).
    pub const MIN_JACOBIAN_RATIO: f64 = 0.05;
}

/// The planner's search space and criterion. Build it from plain values and check it with
/// [`PlanSettings::validated`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanSettings {
    /// Object x positions of the centre of mass, hand frame, m.
    pub xs: Vec<f64>,
    /// Object y positions, m.
    pub ys: Vec<f64>,
    /// Object orientations, rad.
    pub phis: Vec<f64>,
    /// Contact step along a face, m.
    pub contact_step: f64,
    /// Clearance of every contact from the vertices of its face, m.
    pub vertex_clearance: f64,
    /// Faces on which contacts may lie (indices of the object's faces), ascending.
    pub faces: Vec<usize>,
    /// Largest angle between the min singular vector and the precision axis, degrees.
    pub angle_tolerance_deg: f64,
    /// Number of grasps kept.
    pub top_k: usize,
    /// Radius of the finger links for collision checks, m.
    pub link_radius: f64,
    /// Whether collision checks are off (the paper's search, literally).
    pub paper_literal: bool,
    /// Smallest accepted `sigma_min / sigma_max` of a finger's tip Jacobian.
    pub min_jacobian_ratio: f64,
}

/// Most nodes of one axis of the pose grid; the product of the axes is checked against the
/// [`crate::budget::WorkBudget`] of the run.
pub const MAX_GRID_NODES: u64 = 10_000_000;

/// Nodes `k step` (integer `k`) within `[lo, hi]`: the grid is anchored at zero, so zero is a node
/// whenever the range holds it. A range with `lo == hi` is the single node `lo`.
pub fn grid_nodes(range: &[f64], step: f64, field: &str, step_field: &str, unit: &str) -> Result<Vec<f64>, Error> {
    let [lo, hi] = range else {
        return Err(Error::invalid(
            field,
            format!("needs two numbers, got {}", range.len()),
            format!("write `[lower, upper]` in {unit}"),
        ));
    };
    let (lo, hi) = (*lo, *hi);
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return Err(Error::invalid(
            field,
            format!("[{lo}, {hi}] is not a finite range with lower <= upper"),
            format!("write `[lower, upper]` in {unit}"),
        ));
    }
    if lo == hi {
        return Ok(vec![lo]);
    }
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::invalid(
            step_field,
            format!("the step must be positive and finite, got {step} {unit}"),
            format!("give a step > 0 {unit}"),
        ));
    }
    if step > hi - lo {
        return Err(Error::invalid(
            step_field,
            format!("the step {step} {unit} is larger than its range [{lo}, {hi}] ({} {unit})", hi - lo),
            format!("give a step <= {} {unit}, or a range with lower = upper for a single value", hi - lo),
        ));
    }
    // A step below the spacing of floats at the range: lo + step == lo (or hi + step == hi)
    // would collapse the grid.
    if lo + step == lo || hi + step == hi {
        return Err(Error::invalid(
            step_field,
            format!("the step {} {unit} is below the resolution of numbers near [{}, {}]", num(step), num(lo), num(hi)),
            format!(
                "give a step of at least {} {unit}, or a narrower `{field}`",
                num(1e-12 * lo.abs().max(hi.abs()).max(1e-300))
            ),
        ));
    }
    // The node indices in floating point first, so that nothing saturates or wraps: every
    // accepted index is below 2^53, where floats are exact integers.
    let eps = 1e-9 * step;
    let (k0, k1) = (((lo - eps) / step).ceil(), ((hi + eps) / step).floor());
    let count = k1 - k0 + 1.0;
    if !(count.is_finite() && k0.abs() < 9.0e15 && k1.abs() < 9.0e15) || count > MAX_GRID_NODES as f64 {
        return Err(Error::invalid(
            step_field,
            format!(
                "{} nodes on [{}, {}] {unit} are too many (at most {MAX_GRID_NODES} per axis)",
                num(count),
                num(lo),
                num(hi)
            ),
            format!("give a larger step or a narrower `{field}`"),
        ));
    }
    let (k0, k1) = (k0 as i64, k1 as i64);
    let nodes: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
    if nodes.is_empty() {
        return Err(Error::invalid(
            field,
            format!("no multiple of the step {step} {unit} lies in [{lo}, {hi}]"),
            "widen the range or change the step",
        ));
    }
    Ok(nodes)
}

impl PlanSettings {
    /// Check the physical meaning of the settings for `object` (whose face count the face list is
    /// checked against) and put the faces in ascending order without repeats. The grids (`xs`,
    /// `ys`, `phis`) come from [`grid_nodes`], which checks them. Errors name the field of this type
    /// (e.g. `contact_step`), in the order of the fields.
    pub fn validated(mut self, object: &ObjectModel) -> Result<Self, Error> {
        for (nodes, field) in [(&self.xs, "xs"), (&self.ys, "ys"), (&self.phis, "phis")] {
            if nodes.is_empty() || nodes.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    field,
                    "needs at least one finite node",
                    "build the grid with `grid_nodes`",
                ));
            }
        }
        if !(self.contact_step.is_finite() && self.contact_step > 0.0) {
            return Err(Error::invalid(
                "contact_step",
                format!("must be positive, got {} m", self.contact_step),
                format!("give a step > 0 m (the paper: {})", paper::CONTACT_STEP_M),
            ));
        }
        if !(self.vertex_clearance.is_finite() && self.vertex_clearance >= 0.0) {
            return Err(Error::invalid(
                "vertex_clearance",
                format!("must not be negative, got {} m", self.vertex_clearance),
                format!("give a clearance >= 0 m (the paper: {})", paper::VERTEX_CLEARANCE_M),
            ));
        }
        let count = object.face_count();
        if self.faces.is_empty() {
            return Err(Error::invalid(
                "faces",
                "the list names no face",
                format!("name faces from 0 to {}, or drop the field for every face", count.saturating_sub(1)),
            ));
        }
        if let Some(bad) = self.faces.iter().find(|&&f| f >= count) {
            return Err(Error::invalid(
                "faces",
                format!("face {bad} does not exist: the object has {count} faces"),
                format!("use face indices from 0 to {}", count.saturating_sub(1)),
            ));
        }
        self.faces.sort_unstable();
        self.faces.dedup();
        if let Shape::Polygon(poly) = &object.shape {
            let longest = self.faces.iter().filter_map(|&f| poly.face_length(f)).fold(0.0, f64::max);
            if longest + self.contact_step == longest {
                return Err(Error::invalid(
                    "contact_step",
                    format!(
                        "the step {} m is below the resolution of distances along a face of {} m",
                        num(self.contact_step),
                        num(longest)
                    ),
                    format!("give a step > 0 m (the paper: {})", paper::CONTACT_STEP_M),
                ));
            }
        }
        let tol = self.angle_tolerance_deg;
        if !(tol.is_finite() && tol > 0.0 && tol <= 90.0) {
            return Err(Error::invalid(
                "angle_tolerance_deg",
                format!("must lie in (0, 90] degrees, got {tol}"),
                format!("give a tolerance in degrees (the default is {})", paper::ANGLE_TOLERANCE_DEG),
            ));
        }
        if self.top_k == 0 || self.top_k > 100_000 {
            return Err(Error::invalid(
                "top_k",
                format!("must lie in [1, 100000], got {}", self.top_k),
                format!("give the number of grasps to keep (the default is {})", paper::TOP_K),
            ));
        }
        if !(self.link_radius.is_finite() && self.link_radius >= 0.0) {
            return Err(Error::invalid(
                "link_radius",
                format!("must not be negative, got {} m", self.link_radius),
                "give the links' radius in metres",
            ));
        }
        let ratio = self.min_jacobian_ratio;
        if !(crate::system::configuration::SINGULAR_JACOBIAN_RATIO..1.0).contains(&ratio) {
            return Err(Error::invalid(
                "min_jacobian_ratio",
                format!("must lie in [{:e}, 1), got {ratio}", crate::system::configuration::SINGULAR_JACOBIAN_RATIO),
                "give the smallest accepted sigma_min / sigma_max of a finger Jacobian",
            ));
        }
        Ok(self)
    }

    /// Number of object poses on the grid.
    pub fn pose_count(&self) -> usize {
        self.xs.len() * self.ys.len() * self.phis.len()
    }

    /// Pose number `i` (x slowest, phi fastest): `(x, y, phi)`, m, m, rad.
    pub fn pose(&self, i: usize) -> (f64, f64, f64) {
        let np = self.phis.len();
        let ny = self.ys.len();
        let (ix, rest) = (i / (ny * np), i % (ny * np));
        (self.xs[ix], self.ys[rest / np], self.phis[rest % np])
    }
}

/// A candidate contact point, object frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactCandidate {
    /// Face index.
    pub face: usize,
    /// Distance along the face from its start vertex, m.
    pub s: f64,
    /// Position, object frame (origin at the centre of mass), m.
    pub point: Vector2<f64>,
    /// Outward normal of the face, object frame.
    pub normal: Vector2<f64>,
}

/// The number of [`contact_candidates`], counted without making them (`None` past `u64`), so that
/// a step too fine for the budget is refused before anything is allocated.
pub fn contact_candidate_count(object: &ObjectModel, settings: &PlanSettings) -> Option<u64> {
    let Shape::Polygon(poly) = &object.shape else {
        return Some(0);
    };
    let step = settings.contact_step;
    let eps = 1e-9 * step;
    let mut total = 0u64;
    for &face in &settings.faces {
        let Some(len) = poly.face_length(face) else { continue };
        let (lo, hi) = (settings.vertex_clearance, len - settings.vertex_clearance);
        if hi < lo - eps {
            continue;
        }
        let (k0, k1) = (((lo - eps) / step).ceil().max(0.0), ((hi + eps) / step).floor());
        total = total.checked_add(crate::budget::count_of(k1 - k0 + 1.0)?)?;
    }
    Some(total)
}

/// Contact points at `s = k step` from each allowed face's start vertex, at least `clearance`
/// from both of its ends (inclusive, to 1e-9 of the step), in face order.
pub fn contact_candidates(object: &ObjectModel, settings: &PlanSettings) -> Vec<ContactCandidate> {
    let Shape::Polygon(poly) = &object.shape else {
        return Vec::new();
    };
    let step = settings.contact_step;
    let eps = 1e-9 * step;
    let mut out = Vec::new();
    for &face in &settings.faces {
        let (Some(len), Some(n)) = (poly.face_length(face), poly.outward_normal(face)) else {
            continue;
        };
        let lo = settings.vertex_clearance;
        let hi = len - settings.vertex_clearance;
        if hi < lo - eps {
            continue;
        }
        let k0 = ((lo - eps) / step).ceil().max(0.0) as i64;
        let k1 = ((hi + eps) / step).floor() as i64;
        for k in k0..=k1 {
            let s = (k as f64 * step).clamp(0.0, len);
            if let Some(p) = poly.point_on_face(face, s) {
                out.push(ContactCandidate { face, s, point: p, normal: n });
            }
        }
    }
    out
}

/// The force-closure contact pairs `(a, b)` (finger 0 on candidate `a`, finger 1 on `b`), as runs
/// of consecutive `b` per `a`: `runs[offsets[a]..offsets[a + 1]]` are half-open `b` ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosurePairs {
    /// Start of each `a`'s runs in `runs`; length candidates + 1.
    pub offsets: Vec<usize>,
    /// Half-open ranges `[lo, hi)` of `b`.
    pub runs: Vec<(u32, u32)>,
    /// Number of force-closure pairs.
    pub count: u64,
}

/// Angular margin (rad) by which a pair must be force closure: pairs on the boundary of the
/// friction cones (a contact-to-contact segment exactly at `atan(mu)` from a normal, which the grid
/// produces) would otherwise be decided by rounding, and their mirror images could disagree.
pub const FORCE_CLOSURE_MARGIN_RAD: f64 = 1e-9;

/// Decide two-finger force closure (the test of [`two_finger_planar`], as [`closure_margin`], with
/// a margin above [`FORCE_CLOSURE_MARGIN_RAD`]) once per ordered pair, in the object frame (closure is invariant
/// under the object's rigid motion).
pub fn closure_pairs(candidates: &[ContactCandidate], mu: [f64; 2]) -> ClosurePairs {
    use rayon::prelude::*;
    let per_a: Vec<Vec<(u32, u32)>> = candidates
        .par_iter()
        .map(|ca| {
            let mut runs = Vec::new();
            let mut start: Option<u32> = None;
            for (b, cb) in candidates.iter().enumerate() {
                // Closure needs the segment strictly inside both cones, whose half-angles are below
                // 90 degrees: a segment that does not point into the object at both contacts
                // cannot be closure, and skips the full test.
                let d = cb.point - ca.point;
                let ok = d.dot(&ca.normal) < 0.0
                    && d.dot(&cb.normal) > 0.0
                    && closure_margin(ca, cb, mu) > FORCE_CLOSURE_MARGIN_RAD;
                match (ok, start) {
                    (true, None) => start = Some(b as u32),
                    (false, Some(s)) => {
                        runs.push((s, b as u32));
                        start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = start {
                runs.push((s, candidates.len() as u32));
            }
            runs
        })
        .collect();
    let mut offsets = Vec::with_capacity(candidates.len() + 1);
    let mut runs = Vec::new();
    let mut count = 0u64;
    offsets.push(0);
    for r in per_a {
        count += r.iter().map(|(lo, hi)| u64::from(hi - lo)).sum::<u64>();
        runs.extend(r);
        offsets.push(runs.len());
    }
    ClosurePairs { offsets, runs, count }
}

/// The margin of [`two_finger_planar`] for two contacts with in-plane unit normals, without its
/// allocations: for each contact, `atan(mu)` minus the angle between the segment to the other
/// contact and the inward normal; the smaller of the two, rad. A test checks the verdicts agree
/// with [`two_finger_planar`] on every pair of the built-ins.
pub fn closure_margin(ca: &ContactCandidate, cb: &ContactCandidate, mu: [f64; 2]) -> f64 {
    let d = cb.point - ca.point;
    if d.norm() <= 1e-12 {
        return 0.0;
    }
    let mut margin = f64::INFINITY;
    for (c, dir, mu) in [(ca, d, mu[0]), (cb, -d, mu[1])] {
        let axis = -c.normal;
        let cross = axis.x * dir.y - axis.y * dir.x;
        let angle = cross.abs().atan2(axis.dot(&dir));
        margin = margin.min(mu.atan() - angle);
    }
    margin
}

/// The verdict of [`two_finger_planar`] with the planner's margin, for the tests.
pub fn closure_by_general_test(ca: &ContactCandidate, cb: &ContactCandidate, mu: [f64; 2]) -> bool {
    let frame = |c: &ContactCandidate, mu: f64| ContactFrame {
        position: Vector3::new(c.point.x, c.point.y, 0.0),
        normal: Vector3::new(c.normal.x, c.normal.y, 0.0),
        mu,
    };
    let fc = two_finger_planar(&frame(ca, mu[0]), &frame(cb, mu[1]), &Restriction::planar());
    fc.force_closure && fc.margin > FORCE_CLOSURE_MARGIN_RAD
}

/// A point of the object frame as a 2-vector.
pub(crate) fn xy(v: &Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_margin_agrees_with_the_general_two_finger_test() {
        for name in ["peg", "peg_offset", "l_shape_x", "hexagon"] {
            let loaded = crate::scenario::load(name, &["plan.contact_step=0.001".into()]).unwrap();
            let built = crate::scenario::build(&loaded.scenario).unwrap();
            let s = crate::scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
            let cands = contact_candidates(&built.model.object, &s);
            let mu = [0.5, 0.3];
            let pairs = closure_pairs(&cands, mu);
            let mut count = 0;
            for (a, ca) in cands.iter().enumerate() {
                let runs = &pairs.runs[pairs.offsets[a]..pairs.offsets[a + 1]];
                for (b, cb) in cands.iter().enumerate() {
                    let listed = runs.iter().any(|&(lo, hi)| (lo as usize..hi as usize).contains(&b));
                    assert_eq!(listed, closure_by_general_test(ca, cb, mu), "{name}: ({a}, {b})");
                    count += u64::from(listed);
                }
            }
            assert_eq!(count, pairs.count);
            assert!(count > 0);
        }
    }

    #[test]
    fn grid_is_anchored_at_zero() {
        let phi =
            grid_nodes(&[-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2], 0.035, "f", "s", "rad").unwrap();
        assert_eq!(phi.len(), 89);
        assert!(phi.contains(&0.0));
        let x = grid_nodes(&[-0.05, 0.05], 0.01, "f", "s", "m").unwrap();
        assert_eq!(x.len(), 11);
        let y = grid_nodes(&[0.05, 0.1], 0.01, "f", "s", "m").unwrap();
        assert_eq!(y.len(), 6);
        assert_eq!(grid_nodes(&[0.07, 0.07], 0.01, "f", "s", "m").unwrap(), vec![0.07]);
    }

    #[test]
    fn bad_grids_name_their_field() {
        for (range, step) in [(vec![0.0, 1.0], 0.0), (vec![0.0, 1.0], 2.0), (vec![1.0, 0.0], 0.1), (vec![0.0], 0.1)] {
            let e = grid_nodes(&range, step, "plan.x", "plan.x_step", "m").unwrap_err();
            let text = e.to_string();
            assert!(text.contains("plan.x"), "{text}");
        }
        // Any range at least one step wide holds a node.
        assert_eq!(grid_nodes(&[0.011, 0.019], 0.005, "plan.x", "plan.x_step", "m").unwrap(), vec![0.015]);
    }
}
