//! Wrench-space grasp metrics beside the paper's `c`: the Ferrari-Canny epsilon of the L1 and the
//! L-infinity grasp wrench space, and the volume of the L1 grasp wrench space.
//!
//! **The primitive wrenches.** Each contact's friction cone (eq. (8), restricted to the analysis
//! subspace by [`restricted_cone`]) is replaced by an inscribed pyramid of `k` edges
//! ([`DEFAULT_FRICTION_PYRAMID_EDGES`] in space; in a plane the restricted cone has exactly two
//! edges). Edge `j` of contact `i` is the force of *unit normal component*
//! `f_ij = a_i + mu_i (cos(2 pi j / k) t_i + sin(2 pi j / k) s_i)` (N), `a_i` the unit axis into the
//! object, `t_i, s_i` unit tangents (in space `t_i` is the object-frame coordinate axis least aligned
//! with the normal, turned with the object, so that the pyramid turns with the scene), and its
//! primitive wrench is `w_ij = [f_ij; (rho_i x f_ij) / L]` in the restriction's wrench coordinates,
//! with `rho_i` the contact minus the centre of mass (m) and the moments divided by the same length
//! `L` as the grasp-matrix metrics ([`super::metrics`]): the largest distance from the centre of
//! mass to a contact. The wrenches are then dimensionless (force per unit normal force).
//!
//! **The spaces and the metrics** (Ferrari and Canny, "Planning optimal grasps", ICRA 1992; Roa and
//! Suarez, "Grasp quality measures: review and performance", Auton. Robots 38, 2015, Sec. 3):
//! - L1: `W_1 = conv(U_i {w_ij})`, the wrenches of contact forces whose normal components sum to at
//!   most 1;
//! - L-infinity: `W_inf = +_i conv({0} U {w_ij})` (Minkowski sum), the wrenches of contact forces
//!   whose normal components are each at most 1 (Ferrari and Canny's bound on the largest contact
//!   force; the zero force belongs to each contact's set, without which two opposed contacts in a
//!   plane would span a flat set);
//! - epsilon: the radius of the largest ball about the origin inside the space,
//!   `eps = min_{|u| = 1} h(u)`, `h` the space's support function (`h_1(u) = max_ij u.w_ij`,
//!   `h_inf(u) = sum_i max(0, max_j u.w_ij)`); zero when the origin is not strictly inside (no force
//!   closure with the pyramids);
//! - the volume of `W_1` (in the m-dimensional wrench coordinates, dimensionless), the measure of
//!   Li and Sastry's and Miller and Allen's "volume of the grasp wrench space".
//!
//! **The method: exact facet normals, no general hull.** For a convex polytope `K` with the origin
//! inside, `h(u) >= eps` for every unit `u`, with equality at the normal of the nearest facet; so
//! `eps` is the least `h(u)` over any set of unit vectors that contains every facet normal, and
//! vectors that are not facet normals cannot lower it. Such a set is enumerated from the
//! structure of the primitive wrenches: contact `i`'s wrenches are the vertices of a convex
//! polygon `P_i` (a segment in a plane), whose faces are its vertices, its edges and itself.
//! - A facet of `W_1` is the hull of the faces `F_i` of the `P_i` it touches, and its affine hull
//!   is spanned by at most three points of each (a vertex, an edge's two ends, or three fixed
//!   vertices of the polygon): the normals are those of every choice of one such point set per
//!   contact (or none) whose points span a hyperplane.
//! - A facet of `W_inf` is a sum `F_1 + ... + F_n` of faces of the pyramids `conv({0} U P_i)`, and
//!   its directions are spanned by those of the faces (none, an edge, a triangle, the polygon or
//!   the whole pyramid): the normals are those of every choice of one face per contact whose
//!   directions span a hyperplane.
//!
//! The choices are enumerated depth first, a branch abandoned once its directions span the whole
//! space; their count is at most `(2k + 2)^n` (L1) and `(3k + 3)^n` (L-infinity), a few thousand for
//! three contacts. The volume sums the cones from an interior point over the facets of `W_1`
//! (`V = sum_F (h_F - u_F . c) vol(F) / m`), each facet's volume computed the same way one
//! dimension down. The tests check all three against a brute force over the m-subsets of the
//! primitive wrenches, closed forms and rotations of the scene.

use std::collections::BTreeMap;

use nalgebra::{DVector, Matrix3, Vector3};
use serde::Serialize;

use super::friction::{ContactFrame, least_aligned_axis, restricted_cone};
use crate::space::Restriction;

/// Edges of each contact's friction pyramid in a spatial analysis (in a plane the cone has two).
pub const DEFAULT_FRICTION_PYRAMID_EDGES: usize = 8;

/// Most face choices the enumeration of either space visits before it gives up (about 1e7
/// floating-point operations per million): six contacts in space exceed it.
pub const MAX_FACE_CHOICES: u64 = 2_000_000;

/// Relative tolerance of the rank decisions and of the support sets, times the largest primitive
/// wrench.
const TOL: f64 = 1e-10;

/// The wrench-space metrics of a grasp.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WrenchSpaceMetrics {
    /// The length `L` dividing the moments, m: the largest distance from the centre of mass to a
    /// contact (as in the grasp-matrix metrics).
    pub torque_length_m: f64,
    /// Edges of each contact's friction pyramid (2 in a plane).
    pub friction_pyramid_edges: usize,
    /// The normal force each primitive wrench carries, N: 1 (unit normal forces).
    pub normal_force_n: f64,
    /// Primitive wrenches (contacts with a pushing direction in the subspace times the edges).
    pub primitive_wrenches: usize,
    /// Ferrari-Canny epsilon of the L1 space (dimensionless, in units of the normal force); 0
    /// without force closure.
    pub epsilon_l1: f64,
    /// Ferrari-Canny epsilon of the L-infinity space; 0 without force closure.
    pub epsilon_linf: f64,
    /// Volume of the L1 space in the m-dimensional wrench coordinates (dimensionless).
    pub volume_l1: f64,
}

/// The primitive wrenches of a grasp: per contact, its pyramid's wrenches in edge order (empty
/// when the contact has no pushing direction in the subspace), and the length `L`.
#[derive(Debug, Clone, PartialEq)]
pub struct PrimitiveWrenches {
    /// Per contact, `k` wrenches (m components each, moments divided by `length_m`).
    pub wrenches: Vec<Vec<DVector<f64>>>,
    /// Edges per pyramid.
    pub edges: usize,
    /// `L`, m.
    pub length_m: f64,
}

/// The primitive wrenches of `contacts` (hand frame) about the centre of mass `com` (m), with
/// `object_rotation` orienting the spatial pyramids and `edges` edges per spatial pyramid (at
/// least 3; a plane always has 2). `None` without contacts, at a zero length or for a non-finite
/// input.
pub fn primitive_wrenches(
    contacts: &[ContactFrame],
    com: &Vector3<f64>,
    object_rotation: &Matrix3<f64>,
    restriction: &Restriction,
    edges: usize,
) -> Option<PrimitiveWrenches> {
    let length = contacts.iter().map(|c| (c.position - com).norm()).fold(0.0, f64::max);
    if contacts.is_empty() || !(length > 0.0 && length.is_finite()) || !object_rotation.iter().all(|v| v.is_finite()) {
        return None;
    }
    let planar = restriction.point_dim() == 2;
    let k = if planar { 2 } else { edges.max(3) };
    let t = restriction.twist_matrix();
    let mut wrenches = Vec::with_capacity(contacts.len());
    for c in contacts {
        let Some(cone) = restricted_cone(c, restriction) else {
            wrenches.push(Vec::new());
            continue;
        };
        let mu = cone.mu();
        let axis = restriction.embed_point(&cone.axis);
        let rho = c.position - com;
        let forces: Vec<Vector3<f64>> = if planar {
            let tangent = restriction.embed_point(&DVector::from_column_slice(&[-cone.axis[1], cone.axis[0]]));
            vec![axis + tangent * mu, axis - tangent * mu]
        } else {
            let local = object_rotation.transpose() * axis;
            let u = axis.cross(&(object_rotation * least_aligned_axis(&local))).normalize();
            let v = axis.cross(&u);
            (0..k)
                .map(|j| {
                    let th = std::f64::consts::TAU * j as f64 / k as f64;
                    axis + (u * th.cos() + v * th.sin()) * mu
                })
                .collect()
        };
        let set: Vec<DVector<f64>> = forces
            .iter()
            .map(|f| {
                let m = rho.cross(f) / length;
                let w6 = nalgebra::Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
                DVector::from_column_slice((t.transpose() * w6).as_slice())
            })
            .collect();
        if !set.iter().all(|w| w.iter().all(|v| v.is_finite())) {
            return None;
        }
        wrenches.push(set);
    }
    Some(PrimitiveWrenches { wrenches, edges: k, length_m: length })
}

/// The wrench-space metrics of `contacts` about `com` (see [`primitive_wrenches`]); `None` when
/// the wrenches cannot be formed or the enumeration exceeds [`MAX_FACE_CHOICES`].
pub fn wrench_space_metrics(
    contacts: &[ContactFrame],
    com: &Vector3<f64>,
    object_rotation: &Matrix3<f64>,
    restriction: &Restriction,
    edges: usize,
) -> Option<WrenchSpaceMetrics> {
    let p = primitive_wrenches(contacts, com, object_rotation, restriction, edges)?;
    Some(WrenchSpaceMetrics {
        torque_length_m: p.length_m,
        friction_pyramid_edges: p.edges,
        normal_force_n: 1.0,
        primitive_wrenches: p.wrenches.iter().map(Vec::len).sum(),
        epsilon_l1: epsilon_l1(&p)?,
        epsilon_linf: epsilon_linf(&p)?,
        volume_l1: volume_l1(&p)?,
    })
}

/// The Ferrari-Canny epsilon of the L1 space `conv(U_i {w_ij})`; `None` past
/// [`MAX_FACE_CHOICES`].
pub fn epsilon_l1(p: &PrimitiveWrenches) -> Option<f64> {
    let points: Vec<&DVector<f64>> = p.wrenches.iter().flatten().collect();
    let scale = scale_of(&points);
    let candidates = l1_facet_candidates(p)?;
    let eps = candidates
        .iter()
        .flat_map(|c| [c.normal.clone(), -&c.normal])
        .map(|u| support_l1(&points, &u))
        .fold(f64::INFINITY, f64::min);
    Some(clamp_epsilon(eps, scale))
}

/// The Ferrari-Canny epsilon of the L-infinity space `+_i conv({0} U {w_ij})`; `None` past
/// [`MAX_FACE_CHOICES`].
pub fn epsilon_linf(p: &PrimitiveWrenches) -> Option<f64> {
    let dim = dim_of(p);
    let sets: Vec<&Vec<DVector<f64>>> = p.wrenches.iter().filter(|s| !s.is_empty()).collect();
    let points: Vec<&DVector<f64>> = sets.iter().flat_map(|s| s.iter()).collect();
    let scale = scale_of(&points);
    // Per contact, the faces of `conv({0} U P_i)`: none, an edge (of the polygon, or from the
    // zero force to a vertex), a triangle from the zero force, the polygon, or the whole pyramid.
    let options: Vec<Vec<Vec<DVector<f64>>>> = sets
        .iter()
        .map(|s| {
            let k = s.len();
            let mut o = vec![Vec::new()];
            let edges = if k == 2 { 1 } else { k };
            for j in 0..edges {
                o.push(vec![&s[(j + 1) % k] - &s[j]]);
            }
            o.extend(s.iter().map(|w| vec![w.clone()]));
            if k >= 3 {
                for j in 0..k {
                    o.push(vec![s[j].clone(), s[(j + 1) % k].clone()]);
                }
                o.push(vec![&s[1] - &s[0], &s[2] - &s[0]]);
            }
            o.push(s.iter().take(3).cloned().collect());
            o
        })
        .collect();
    let count: u64 = options.iter().map(|o| o.len() as u64).product();
    if count > MAX_FACE_CHOICES {
        return None;
    }
    let mut eps = f64::INFINITY;
    let mut visit = |normal: &DVector<f64>| {
        for u in [normal.clone(), -normal] {
            let h: f64 = sets.iter().map(|s| s.iter().map(|w| u.dot(w)).fold(0.0, f64::max)).sum();
            eps = eps.min(h);
        }
    };
    let mut basis = Basis::new(dim, TOL * scale);
    enumerate_directions(&options, 0, &mut basis, &mut visit);
    Some(clamp_epsilon(eps, scale))
}

/// The volume of the L1 space (dimensionless); 0 when it is not full-dimensional; `None` past
/// [`MAX_FACE_CHOICES`].
pub fn volume_l1(p: &PrimitiveWrenches) -> Option<f64> {
    let points: Vec<DVector<f64>> = p.wrenches.iter().flatten().cloned().collect();
    let candidates = l1_facet_candidates(p)?;
    Some(volume_from_candidates(&points, dim_of(p), candidates))
}

/// The volume of the convex hull of `points` (all of dimension `dim`), by the generic
/// enumeration of affinely independent `dim`-subsets: for small sets (the facets of a wrench
/// space, a test's polytope). 0 when the hull is not full-dimensional.
pub fn hull_volume(points: &[DVector<f64>], dim: usize) -> f64 {
    if dim == 0 || points.is_empty() {
        return 0.0;
    }
    if dim == 1 {
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[0]), h.max(p[0])));
        return hi - lo;
    }
    let refs: Vec<&DVector<f64>> = points.iter().collect();
    let scale = scale_of(&refs);
    let mut candidates = Vec::new();
    let mut basis = Basis::new(dim, TOL * scale);
    let mut chosen = Vec::new();
    subsets(points, 0, &mut basis, &mut chosen, &mut candidates);
    volume_from_candidates(points, dim, candidates)
}

/// A hyperplane through affinely independent primitive wrenches: its unit normal, one point on
/// it and an orthonormal basis of its directions.
#[derive(Debug, Clone)]
struct Candidate {
    normal: DVector<f64>,
    point: DVector<f64>,
    directions: Vec<DVector<f64>>,
}

/// Every hyperplane through a choice of point sets of the contacts' polygons (see the module
/// documentation); `None` past [`MAX_FACE_CHOICES`].
fn l1_facet_candidates(p: &PrimitiveWrenches) -> Option<Vec<Candidate>> {
    let dim = dim_of(p);
    let sets: Vec<&Vec<DVector<f64>>> = p.wrenches.iter().filter(|s| !s.is_empty()).collect();
    let points: Vec<&DVector<f64>> = sets.iter().flat_map(|s| s.iter()).collect();
    let scale = scale_of(&points);
    // Per contact: nothing, a vertex, an edge's two ends, or three vertices spanning the polygon.
    let options: Vec<Vec<Vec<&DVector<f64>>>> = sets
        .iter()
        .map(|s| {
            let k = s.len();
            let mut o = vec![Vec::new()];
            o.extend(s.iter().map(|w| vec![w]));
            let edges = if k == 2 { 1 } else { k };
            for j in 0..edges {
                o.push(vec![&s[j], &s[(j + 1) % k]]);
            }
            if k >= 3 {
                o.push(vec![&s[0], &s[k / 3], &s[2 * k / 3]]);
            }
            o
        })
        .collect();
    let count: u64 = options.iter().map(|o| o.len() as u64).product();
    if count > MAX_FACE_CHOICES {
        return None;
    }
    let mut out = Vec::new();
    let mut basis = Basis::new(dim, TOL * scale);
    enumerate_points(&options, 0, None, &mut basis, &mut out);
    Some(out)
}

/// Depth-first over the contacts' point-set options, keeping the first point and an orthonormal
/// basis of the differences; a branch ends once the differences span the space.
fn enumerate_points(
    options: &[Vec<Vec<&DVector<f64>>>],
    i: usize,
    origin: Option<&DVector<f64>>,
    basis: &mut Basis,
    out: &mut Vec<Candidate>,
) {
    if i == options.len() {
        if let (Some(o), Some(normal)) = (origin, basis.normal()) {
            out.push(Candidate { normal, point: o.clone(), directions: basis.vectors.clone() });
        }
        return;
    }
    for option in &options[i] {
        let saved = basis.vectors.len();
        let mut o = origin;
        for q in option {
            match o {
                None => o = Some(*q),
                Some(o) => {
                    basis.push(&(*q - o));
                }
            }
        }
        if !basis.is_full() {
            enumerate_points(options, i + 1, o, basis, out);
        }
        basis.vectors.truncate(saved);
    }
}

/// Depth-first over the contacts' direction options, calling `visit` with the normal of every
/// choice whose directions span a hyperplane.
fn enumerate_directions(
    options: &[Vec<Vec<DVector<f64>>>],
    i: usize,
    basis: &mut Basis,
    visit: &mut dyn FnMut(&DVector<f64>),
) {
    if i == options.len() {
        if let Some(normal) = basis.normal() {
            visit(&normal);
        }
        return;
    }
    for option in &options[i] {
        let saved = basis.vectors.len();
        for v in option {
            basis.push(v);
        }
        if !basis.is_full() {
            enumerate_directions(options, i + 1, basis, visit);
        }
        basis.vectors.truncate(saved);
    }
}

/// Depth-first over the subsets of `points` that add to the affine rank (each affinely
/// independent `dim`-subset once, in index order), collecting their hyperplanes.
fn subsets(
    points: &[DVector<f64>],
    start: usize,
    basis: &mut Basis,
    chosen: &mut Vec<usize>,
    out: &mut Vec<Candidate>,
) {
    if chosen.len() == basis.dim {
        if let Some(normal) = basis.normal() {
            out.push(Candidate { normal, point: points[chosen[0]].clone(), directions: basis.vectors.clone() });
        }
        return;
    }
    for k in start..points.len() {
        let saved = basis.vectors.len();
        let grows = match chosen.first() {
            None => true,
            Some(&o) => basis.push(&(&points[k] - &points[o])),
        };
        if grows {
            chosen.push(k);
            subsets(points, k + 1, basis, chosen, out);
            chosen.pop();
        }
        basis.vectors.truncate(saved);
    }
}

/// The volume of `conv(points)` from candidate hyperplanes that include every facet's: the
/// supporting ones are the facets (deduplicated by their point sets), each the base of a cone
/// from the centroid, its own volume one dimension down.
fn volume_from_candidates(points: &[DVector<f64>], dim: usize, candidates: Vec<Candidate>) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let refs: Vec<&DVector<f64>> = points.iter().collect();
    let tol = TOL * scale_of(&refs);
    let centroid = points.iter().fold(DVector::zeros(dim), |a, p| a + p) / points.len() as f64;
    let mut facets: BTreeMap<Vec<usize>, (f64, Vec<DVector<f64>>)> = BTreeMap::new();
    for c in candidates {
        for sign in [1.0, -1.0] {
            let u = &c.normal * sign;
            let h = u.dot(&c.point);
            if points.iter().any(|q| u.dot(q) > h + tol) {
                continue;
            }
            let on: Vec<usize> = (0..points.len()).filter(|&k| u.dot(&points[k]) >= h - tol).collect();
            let height = h - u.dot(&centroid);
            if height <= tol || facets.contains_key(&on) {
                continue;
            }
            // The facet's points in coordinates of its hyperplane.
            let projected: Vec<DVector<f64>> = on
                .iter()
                .map(|&k| {
                    let d = &points[k] - &c.point;
                    DVector::from_iterator(dim - 1, c.directions.iter().map(|b| b.dot(&d)))
                })
                .collect();
            facets.insert(on, (height, projected));
        }
    }
    facets.values().map(|(height, face)| height * hull_volume(face, dim - 1) / dim as f64).sum()
}

/// An orthonormal basis grown one vector at a time (Gram-Schmidt, twice), refusing vectors whose
/// residual is within the tolerance.
struct Basis {
    dim: usize,
    tol: f64,
    vectors: Vec<DVector<f64>>,
}

impl Basis {
    fn new(dim: usize, tol: f64) -> Self {
        Basis { dim, tol, vectors: Vec::with_capacity(dim) }
    }

    fn is_full(&self) -> bool {
        self.vectors.len() >= self.dim
    }

    /// Add `v` if it leaves the span; whether it did.
    fn push(&mut self, v: &DVector<f64>) -> bool {
        if self.is_full() {
            return false;
        }
        let mut r = v.clone();
        for _ in 0..2 {
            for b in &self.vectors {
                let c = b.dot(&r);
                r.axpy(-c, b, 1.0);
            }
        }
        let n = r.norm();
        if n > self.tol && n.is_finite() {
            self.vectors.push(r / n);
            true
        } else {
            false
        }
    }

    /// The unit normal of a basis of `dim - 1` vectors (the coordinate axis least in their span,
    /// orthogonalised), else `None`.
    fn normal(&self) -> Option<DVector<f64>> {
        if self.vectors.len() + 1 != self.dim {
            return None;
        }
        let mut best: Option<DVector<f64>> = None;
        for axis in 0..self.dim {
            let mut r = DVector::zeros(self.dim);
            r[axis] = 1.0;
            for _ in 0..2 {
                for b in &self.vectors {
                    let c = b.dot(&r);
                    r.axpy(-c, b, 1.0);
                }
            }
            if best.as_ref().is_none_or(|b| r.norm() > b.norm()) {
                best = Some(r);
            }
        }
        best.map(|r| r.normalize())
    }
}

/// `max_p u . p`.
fn support_l1(points: &[&DVector<f64>], u: &DVector<f64>) -> f64 {
    points.iter().map(|p| u.dot(p)).fold(f64::NEG_INFINITY, f64::max)
}

/// An epsilon within the tolerance of zero, or none found (no hyperplane: a lower-dimensional
/// space), is zero.
fn clamp_epsilon(eps: f64, scale: f64) -> f64 {
    if eps.is_finite() && eps > TOL * scale { eps } else { 0.0 }
}

/// The largest norm of the points (1 when there are none or all are zero).
fn scale_of(points: &[&DVector<f64>]) -> f64 {
    let s = points.iter().map(|p| p.norm()).fold(0.0, f64::max);
    if s > 0.0 && s.is_finite() { s } else { 1.0 }
}

/// The wrench dimension of `p` (3 or 6).
fn dim_of(p: &PrimitiveWrenches) -> usize {
    p.wrenches.iter().flatten().next().map_or(0, |w| w.len())
}

#[cfg(test)]
#[path = "wrench_space_tests.rs"]
mod tests;
