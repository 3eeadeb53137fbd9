//! Closed polyhedra: the shape of a spatial object. Faces are planar polygons (convex or not),
//! each with an outward normal and in-face tangent axes that place contacts on it.
//!
//! Coordinates are metres in the caller's frame (the shape frame on input, the object frame once
//! an [`ObjectModel`](super::ObjectModel) holds the polyhedron).

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Matrix3, Vector2, Vector3};

use super::polygon::{BOUNDARY_TOL_M, Polygon, TIE_TOL_M};
use crate::error::Error;

/// Relative tolerance of the hull and face tests, as a fraction of the point set's size.
const REL_TOL: f64 = 1e-9;

/// Largest point set [`Polyhedron::convex_hull`] accepts: the hull tests every triple of points
/// (O(n⁴)), fine for the tens of points that describe an object by hand.
pub const MAX_HULL_POINTS: usize = 200;

/// One planar face of a [`Polyhedron`].
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    /// Indices into [`Polyhedron::vertices`], counter-clockwise seen from outside.
    pub vertices: Vec<usize>,
    /// Unit outward normal.
    pub normal: Vector3<f64>,
    /// Area centroid of the face, m (for a non-convex face it may lie outside the face).
    pub centroid: Vector3<f64>,
    /// First in-face unit tangent axis (along the face's first edge).
    pub u: Vector3<f64>,
    /// Second in-face unit tangent axis, `v = normal × u`, so that `u × v = normal`.
    pub v: Vector3<f64>,
    /// Face area, m².
    pub area: f64,
    /// The face polygon in `(u, v)` coordinates about `centroid`, m.
    pub outline: Polygon,
}

/// A closed polyhedron with outward-oriented planar faces, m.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyhedron {
    vertices: Vec<Vector3<f64>>,
    faces: Vec<Face>,
}

/// The point of a polyhedron's surface closest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint3 {
    /// Face index.
    pub face: usize,
    /// The surface point, polyhedron frame, m.
    pub point: Vector3<f64>,
    /// Distance from the query point to `point`, m.
    pub distance: f64,
}

impl Polyhedron {
    /// A box of edge lengths `size` (m) along x, y, z, centred at the origin.
    ///
    /// Built as the prism of a rectangle, so faces are numbered as in [`Polyhedron::prism`]:
    /// 0: -y, 1: +x, 2: +y, 3: -x, 4: -z (bottom), 5: +z (top).
    pub fn cuboid(size: &Vector3<f64>, field: &str) -> Result<Self, Error> {
        if !size.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(Error::invalid(
                field,
                format!("box edge lengths must be finite and positive, got [{}, {}, {}] m", size.x, size.y, size.z),
                "give three positive lengths in metres",
            ));
        }
        let (a, b) = (size.x / 2.0, size.y / 2.0);
        let rect = Polygon::new(
            vec![Vector2::new(-a, -b), Vector2::new(a, -b), Vector2::new(a, b), Vector2::new(-a, b)],
            field,
        )?;
        Self::prism(&rect, size.z, field)
    }

    /// The polygon (x-y plane, m) extruded by `depth` (m) along z, centred at z = 0.
    ///
    /// Face `k < n` is the side wall over polygon face `k` (so planar and spatial face indices
    /// agree); face `n` is the bottom (-z), face `n + 1` the top (+z). Vertex `i` is polygon vertex
    /// `i` at z = -depth/2, vertex `n + i` the same at z = +depth/2. On a side wall the face axis
    /// `u` runs along the polygon edge and `v` is +z. A non-convex polygon gives a non-convex prism
    /// with non-convex caps.
    pub fn prism(polygon: &Polygon, depth: f64, field: &str) -> Result<Self, Error> {
        if !(depth.is_finite() && depth > 0.0) {
            return Err(Error::invalid(
                field,
                format!("prism depth must be finite and positive, got {depth} m"),
                "give a positive depth in metres",
            ));
        }
        let base = polygon.vertices();
        let n = base.len();
        let h = depth / 2.0;
        let vertices: Vec<Vector3<f64>> = base
            .iter()
            .map(|p| Vector3::new(p.x, p.y, -h))
            .chain(base.iter().map(|p| Vector3::new(p.x, p.y, h)))
            .collect();
        let mut loops: Vec<Vec<usize>> = (0..n)
            .map(|k| {
                let j = (k + 1) % n;
                // Counter-clockwise from outside: along the polygon edge at the bottom, back at the top.
                vec![k, j, n + j, n + k]
            })
            .collect();
        // The bottom is seen from -z, so its loop runs clockwise in x-y.
        loops.push(std::iter::once(0).chain((1..n).rev()).collect());
        loops.push((n..2 * n).collect());
        Self::from_loops(vertices, loops, field)
    }

    /// The convex hull of `points` (m); coplanar hull triangles are merged into one face polygon
    /// and points inside the hull, or inside a face or edge, are dropped.
    ///
    /// Errors on fewer than four distinct points, on collinear or coplanar input, on more than
    /// [`MAX_HULL_POINTS`] points, and on non-finite coordinates.
    pub fn convex_hull(points: &[Vector3<f64>], field: &str) -> Result<Self, Error> {
        if points.len() > MAX_HULL_POINTS {
            return Err(Error::invalid(
                field,
                format!("{} points given, the hull takes at most {MAX_HULL_POINTS}", points.len()),
                "give the object's corner points only",
            ));
        }
        if let Some(i) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(
                format!("{field}.{i}"),
                "point coordinates must be finite",
                "give finite coordinates in metres",
            ));
        }
        let Some(first) = points.first() else {
            return Err(Error::geometry(field, "no points given for the convex hull"));
        };
        let (mut lo, mut hi) = (*first, *first);
        for p in points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let scale = (hi - lo).norm();
        let tol = REL_TOL * scale;
        // Merge coincident points first, or two copies of a corner could split its faces.
        let mut pts: Vec<Vector3<f64>> = Vec::new();
        for p in points {
            if pts.iter().all(|q| (p - q).norm() > tol) {
                pts.push(*p);
            }
        }
        check_spans_volume(&pts, tol, field)?;

        // Every supporting plane through three points is a hull face plane; the points on it,
        // as a set, identify the face, which merges coplanar triangles.
        let n = pts.len();
        let mut planes: BTreeMap<Vec<usize>, Vector3<f64>> = BTreeMap::new();
        for i in 0..n {
            for j in (i + 1)..n {
                for k in (j + 1)..n {
                    let normal = (pts[j] - pts[i]).cross(&(pts[k] - pts[i]));
                    let norm = normal.norm();
                    if norm <= tol * scale {
                        continue;
                    }
                    let normal = normal / norm;
                    let side: Vec<f64> = pts.iter().map(|p| normal.dot(&(p - pts[i]))).collect();
                    let outward = if side.iter().all(|s| *s <= tol) {
                        normal
                    } else if side.iter().all(|s| *s >= -tol) {
                        -normal
                    } else {
                        continue;
                    };
                    let on: Vec<usize> = (0..n).filter(|&m| side[m].abs() <= tol).collect();
                    planes.entry(on).or_insert(outward);
                }
            }
        }
        let mut loops = Vec::with_capacity(planes.len());
        for (on, normal) in &planes {
            loops.push(face_loop(&pts, on, normal, tol));
        }
        // Keep only the points the faces use, in input order.
        let used: BTreeSet<usize> = loops.iter().flatten().copied().collect();
        let remap: BTreeMap<usize, usize> = used.iter().enumerate().map(|(a, &b)| (b, a)).collect();
        let vertices = used.iter().map(|&i| pts[i]).collect();
        let loops = loops.into_iter().map(|l| l.into_iter().filter_map(|i| remap.get(&i).copied()).collect()).collect();
        Self::from_loops(vertices, loops, field)
            .map_err(|e| Error::geometry(field, format!("convex hull failed (nearly coplanar points?): {e}")))
    }

    /// Builds faces from vertex loops (counter-clockwise from outside) and checks that they close
    /// the surface: every edge is shared by exactly two faces, in opposite directions, and the
    /// enclosed volume is positive.
    fn from_loops(vertices: Vec<Vector3<f64>>, loops: Vec<Vec<usize>>, field: &str) -> Result<Self, Error> {
        let mut faces = Vec::with_capacity(loops.len());
        for (k, l) in loops.into_iter().enumerate() {
            faces.push(make_face(&vertices, l, &format!("{field}.faces.{k}"))?);
        }
        let mut edges: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for f in &faces {
            let m = f.vertices.len();
            for i in 0..m {
                *edges.entry((f.vertices[i], f.vertices[(i + 1) % m])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &count) in &edges {
            if count != 1 || edges.get(&(b, a)) != Some(&1) {
                return Err(Error::geometry(
                    field,
                    format!(
                        "the faces do not close the surface: edge {a}-{b} is not shared by exactly two oppositely oriented faces"
                    ),
                ));
            }
        }
        let poly = Polyhedron { vertices, faces };
        let (volume, _, _) = poly.integrals();
        if !(volume.is_finite() && volume > 0.0) {
            return Err(Error::geometry(
                field,
                format!("the enclosed volume is {volume} m³, not positive (faces turned inward?)"),
            ));
        }
        Ok(poly)
    }

    /// The vertices, m.
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    /// The faces.
    pub fn faces(&self) -> &[Face] {
        &self.faces
    }

    /// Face `k`, or `None` if there is no such face.
    pub fn face(&self, k: usize) -> Option<&Face> {
        self.faces.get(k)
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        self.integrals().0
    }

    /// Centroid of the volume (uniform density), m.
    pub fn centroid(&self) -> Vector3<f64> {
        self.integrals().1
    }

    /// Inertia tensor (kg m²) of a uniform solid of `mass` (kg) about its centroid, axes of the
    /// polyhedron's frame.
    pub fn inertia_about_centroid(&self, mass: f64) -> Matrix3<f64> {
        self.inertia_about(mass, &self.centroid())
    }

    /// Inertia tensor (kg m²) of a uniform solid of `mass` (kg) about `point` (m), axes of the
    /// polyhedron's frame.
    pub fn inertia_about(&self, mass: f64, point: &Vector3<f64>) -> Matrix3<f64> {
        let (volume, centroid, cov) = self.integrals();
        // Parallel-axis shift of the second moment, then I = rho (tr(C) 1 - C).
        let d = centroid - point;
        let c = cov + d * d.transpose() * volume;
        (Matrix3::identity() * c.trace() - c) * (mass / volume)
    }

    /// The same polyhedron moved by `offset` (m).
    pub fn translated(&self, offset: &Vector3<f64>) -> Polyhedron {
        Polyhedron {
            vertices: self.vertices.iter().map(|v| v + offset).collect(),
            faces: self.faces.iter().map(|f| Face { centroid: f.centroid + offset, ..f.clone() }).collect(),
        }
    }

    /// Unit outward normal of face `k`.
    pub fn outward_normal(&self, k: usize) -> Option<Vector3<f64>> {
        self.faces.get(k).map(|f| f.normal)
    }

    /// The point of face `k` at `uv` (m along the face axes `u`, `v` from the face centroid);
    /// `None` if there is no such face or the point lies outside the face polygon (by more than
    /// 1 nm).
    pub fn point_on_face(&self, k: usize, uv: &Vector2<f64>) -> Option<Vector3<f64>> {
        let f = self.faces.get(k)?;
        (uv.iter().all(|c| c.is_finite()) && f.outline.point_in_polygon(uv))
            .then(|| f.centroid + f.u * uv.x + f.v * uv.y)
    }

    /// Every face cut into triangles (vertex indices, counter-clockwise seen from outside) by ear
    /// clipping in the face's plane ([`crate::object::polygon::triangulate_polygon`]).
    pub fn triangulated_faces(&self) -> Vec<[usize; 3]> {
        let mut out = Vec::new();
        for f in &self.faces {
            // In-face coordinates: (u, v, normal) is right-handed, so counter-clockwise from
            // outside stays counter-clockwise in (u, v).
            let flat: Vec<Vector2<f64>> = f
                .vertices
                .iter()
                .map(|&i| {
                    let d = self.vertices[i] - f.centroid;
                    Vector2::new(d.dot(&f.u), d.dot(&f.v))
                })
                .collect();
            out.extend(
                crate::object::polygon::triangulate_polygon(&flat).into_iter().map(|t| t.map(|k| f.vertices[k])),
            );
        }
        out
    }

    /// The corners of face `k` in order (counter-clockwise from outside), m: for drawing.
    pub fn face_vertices(&self, k: usize) -> Option<Vec<Vector3<f64>>> {
        self.faces.get(k).map(|f| f.vertices.iter().map(|&i| self.vertices[i]).collect())
    }

    /// The surface point closest to `p` (m), and the `(u, v)` coordinates of it on its face.
    ///
    /// When several faces are equally close (a point on or near a shared edge or corner), a face
    /// whose interior holds the point wins, then the lowest face index.
    pub fn closest_surface_point(&self, p: &Vector3<f64>) -> SurfacePoint3 {
        self.closest_with_uv(p).0
    }

    /// [`Polyhedron::closest_surface_point`] together with the face coordinates `(u, v)` (m).
    pub fn closest_with_uv(&self, p: &Vector3<f64>) -> (SurfacePoint3, Vector2<f64>) {
        let mut best: Option<(SurfacePoint3, Vector2<f64>, bool)> = None;
        for (k, f) in self.faces.iter().enumerate() {
            let d = p - f.centroid;
            let uv = Vector2::new(f.u.dot(&d), f.v.dot(&d));
            let rim = f.outline.closest_surface_point(&uv);
            let inside = f.outline.point_in_polygon(&uv);
            let (uv_q, distance) = if inside {
                (uv, f.normal.dot(&d).abs())
            } else {
                let q = f.centroid + f.u * rim.point.x + f.v * rim.point.y;
                (rim.point, (p - q).norm())
            };
            let interior = inside && rim.distance > BOUNDARY_TOL_M;
            let cand = SurfacePoint3 { face: k, point: f.centroid + f.u * uv_q.x + f.v * uv_q.y, distance };
            let better = match &best {
                None => true,
                Some((b, _, b_interior)) => {
                    cand.distance < b.distance - TIE_TOL_M
                        || (cand.distance <= b.distance + TIE_TOL_M && interior && !b_interior)
                }
            };
            if better {
                best = Some((cand, uv_q, interior));
            }
        }
        // from_loops guarantees faces, so `best` is set; the fallback is never used.
        best.map(|(sp, uv, _)| (sp, uv))
            .unwrap_or((SurfacePoint3 { face: 0, point: *p, distance: f64::INFINITY }, Vector2::zeros()))
    }

    /// Whether `p` (m) lies inside the solid or on its surface (within 1 nm).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        if self.closest_surface_point(p).distance <= BOUNDARY_TOL_M {
            return true;
        }
        // Winding number: the solid angle the closed surface subtends at p, over 4 pi, is 1
        // inside and 0 outside, for non-convex solids too.
        let mut solid_angle = 0.0;
        for f in &self.faces {
            let a = self.vertices[f.vertices[0]] - p;
            for w in f.vertices[1..].windows(2) {
                let b = self.vertices[w[0]] - p;
                let c = self.vertices[w[1]] - p;
                let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
                let num = a.dot(&b.cross(&c));
                let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
                solid_angle += 2.0 * num.atan2(den);
            }
        }
        solid_angle / (4.0 * std::f64::consts::PI) > 0.5
    }

    /// Volume (m³), centroid (m) and second moment `∫ r r^T dV` about the centroid (m^5).
    fn integrals(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        // Signed tetrahedra from a reference point to each triangle of a fan over each face: the
        // fans cover every face exactly (non-convex faces by cancellation), so the signed sums are
        // exact integrals over the solid. The reference is the vertex mean, to keep products small.
        let r = self.vertices.iter().sum::<Vector3<f64>>() / self.vertices.len().max(1) as f64;
        let mut volume = 0.0;
        let mut first = Vector3::zeros();
        let mut second = Matrix3::zeros();
        for f in &self.faces {
            let a = self.vertices[f.vertices[0]] - r;
            for w in f.vertices[1..].windows(2) {
                let b = self.vertices[w[0]] - r;
                let c = self.vertices[w[1]] - r;
                let vt = a.dot(&b.cross(&c)) / 6.0;
                let s = a + b + c;
                volume += vt;
                first += s * (vt / 4.0);
                // Exact covariance of a tetrahedron with one vertex at the origin:
                // ∫ x x^T dV = V/20 (Σ w_i w_i^T + (Σ w_i)(Σ w_i)^T).
                second += (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose()) * (vt / 20.0);
            }
        }
        let c = first / volume;
        (volume, r + c, second - c * c.transpose() * volume)
    }
}

/// One face from its vertex loop: Newell normal (robust for non-convex loops), tangent axes along
/// the first edge, and the outline polygon in face coordinates.
fn make_face(vertices: &[Vector3<f64>], loop_: Vec<usize>, field: &str) -> Result<Face, Error> {
    if loop_.len() < 3 || loop_.iter().any(|&i| i >= vertices.len()) {
        return Err(Error::geometry(field, "a face needs three or more existing vertices"));
    }
    let pts: Vec<Vector3<f64>> = loop_.iter().map(|&i| vertices[i]).collect();
    let m = pts.len();
    let area_vector = (0..m).map(|i| pts[i].cross(&pts[(i + 1) % m])).sum::<Vector3<f64>>() / 2.0;
    let area = area_vector.norm();
    let mut size: f64 = 0.0;
    for p in &pts {
        size = size.max((p - pts[0]).norm());
    }
    if !(area.is_finite() && area > REL_TOL * size * size) {
        return Err(Error::geometry(field, "the face has zero area"));
    }
    let normal = area_vector / area;
    if pts.iter().any(|p| normal.dot(&(p - pts[0])).abs() > REL_TOL * size) {
        return Err(Error::geometry(field, "the face is not planar"));
    }
    let e = pts[1] - pts[0];
    let u = (e - normal * normal.dot(&e)).normalize();
    let v = normal.cross(&u);
    let local: Vec<Vector2<f64>> =
        pts.iter().map(|p| Vector2::new(u.dot(&(p - pts[0])), v.dot(&(p - pts[0])))).collect();
    // The Newell normal follows the loop, so the outline is already counter-clockwise.
    let outline = Polygon::new(local, field)?;
    let c2 = outline.centroid();
    Ok(Face {
        vertices: loop_,
        normal,
        centroid: pts[0] + u * c2.x + v * c2.y,
        u,
        v,
        area,
        outline: outline.translated(&-c2),
    })
}

/// Errors unless the points span a volume: finds a far pair, a point far off their line and a
/// point far off their plane.
fn check_spans_volume(pts: &[Vector3<f64>], tol: f64, field: &str) -> Result<(), Error> {
    let far = |dist: &dyn Fn(&Vector3<f64>) -> f64| {
        pts.iter().copied().map(|p| (dist(&p), p)).fold((0.0, pts[0]), |acc, x| if x.0 > acc.0 { x } else { acc })
    };
    let p0 = pts[0];
    let (d1, p1) = far(&|p| (p - p0).norm());
    if d1 <= tol {
        return Err(Error::geometry(field, "the hull points all coincide"));
    }
    let axis = (p1 - p0) / d1;
    let (d2, p2) = far(&|p| (p - p0 - axis * axis.dot(&(p - p0))).norm());
    if d2 <= tol {
        return Err(Error::geometry(field, "the hull points are collinear"));
    }
    let normal = axis.cross(&(p2 - p0)).normalize();
    let (d3, _) = far(&|p| normal.dot(&(p - p0)).abs());
    if d3 <= tol {
        return Err(Error::geometry(field, "the hull points are coplanar: they enclose no volume"));
    }
    Ok(())
}

/// The corner loop of a hull face: the 2-D convex hull (monotone chain, collinear points dropped)
/// of the points on the face plane, counter-clockwise about the outward `normal`.
fn face_loop(pts: &[Vector3<f64>], on: &[usize], normal: &Vector3<f64>, tol: f64) -> Vec<usize> {
    let helper = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = normal.cross(&helper).normalize();
    let e2 = normal.cross(&e1);
    let mut flat: Vec<(Vector2<f64>, usize)> =
        on.iter().map(|&i| (Vector2::new(e1.dot(&pts[i]), e2.dot(&pts[i])), i)).collect();
    flat.sort_by(|a, b| a.0.x.total_cmp(&b.0.x).then(a.0.y.total_cmp(&b.0.y)));
    let turn = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
        let (da, db) = (a - o, b - o);
        da.perp(&db) > tol * da.norm().max(db.norm())
    };
    let mut hull: Vec<(Vector2<f64>, usize)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let seq: Box<dyn Iterator<Item = &(Vector2<f64>, usize)>> =
            if pass == 0 { Box::new(flat.iter()) } else { Box::new(flat.iter().rev()) };
        for q in seq {
            while hull.len() >= start + 2 && !turn(&hull[hull.len() - 2].0, &hull[hull.len() - 1].0, &q.0) {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop(); // the last point starts the other chain
    }
    // e1 x e2 = normal, so counter-clockwise in (e1, e2) is counter-clockwise from outside.
    hull.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    fn rel_close(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64) -> bool {
        (a - b).norm() <= tol * b.norm()
    }

    fn l_polygon() -> Polygon {
        let pts = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 3.0), (0.0, 3.0)];
        Polygon::new(pts.iter().map(|&(x, y)| Vector2::new(x, y) * 0.01).collect(), "l").unwrap()
    }

    /// Tiny seeded generator, enough for scattering test points.
    fn lcg(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*state >> 11) as f64) / ((1u64 << 53) as f64)
    }

    fn assert_closed(p: &Polyhedron) {
        let flux: Vector3<f64> = p.faces().iter().map(|f| f.normal * f.area).sum();
        let size: f64 = p.faces().iter().map(|f| f.area).sum();
        assert!(flux.norm() < 1e-12 * size, "sum of area * normal = {flux}");
        for f in p.faces() {
            assert!((f.u.cross(&f.v) - f.normal).norm() < 1e-12);
            assert!((f.normal.norm() - 1.0).abs() < 1e-12);
        }
    }

    fn assert_normals_outward(p: &Polyhedron) {
        for (k, f) in p.faces().iter().enumerate() {
            let on = p.point_on_face(k, &Vector2::zeros()).expect("centroid on face");
            let eps = 1e-5;
            assert!(!p.contains(&(on + f.normal * eps)), "face {k} normal inward");
            assert!(p.contains(&(on - f.normal * eps)), "face {k}");
        }
    }

    #[test]
    fn cuboid_volume_and_inertia() {
        let (a, b, c) = (0.04, 0.02, 0.06);
        let m = 0.066;
        let p = Polyhedron::cuboid(&Vector3::new(a, b, c), "box").unwrap();
        assert_eq!(p.face_count(), 6);
        assert!((p.volume() - a * b * c).abs() < 1e-18);
        assert!(p.centroid().norm() < 1e-17);
        let expected = Matrix3::from_diagonal(&Vector3::new(
            m * (b * b + c * c) / 12.0,
            m * (a * a + c * c) / 12.0,
            m * (a * a + b * b) / 12.0,
        ));
        assert!(rel_close(&p.inertia_about_centroid(m), &expected, 1e-12));
        assert_closed(&p);
        assert_normals_outward(&p);
        assert_eq!(p.outward_normal(1), Some(Vector3::x()));
        assert_eq!(p.outward_normal(5), Some(Vector3::z()));
        assert_eq!(p.outward_normal(6), None);
        assert!(Polyhedron::cuboid(&Vector3::new(a, 0.0, c), "box").is_err());
    }

    #[test]
    fn prism_of_rectangle_is_cuboid() {
        let (a, b, c) = (0.04, 0.02, 0.06);
        let rect = Polygon::new(
            vec![
                Vector2::new(1.0, 1.0),
                Vector2::new(1.0 + a, 1.0),
                Vector2::new(1.0 + a, 1.0 + b),
                Vector2::new(1.0, 1.0 + b),
            ],
            "r",
        )
        .unwrap();
        let prism = Polyhedron::prism(&rect, c, "p").unwrap();
        let cuboid = Polyhedron::cuboid(&Vector3::new(a, b, c), "c").unwrap();
        assert_eq!(prism.face_count(), 6);
        assert!((prism.volume() - cuboid.volume()).abs() < 1e-15 * cuboid.volume() * 1e3);
        let shift = Vector3::new(1.0 + a / 2.0, 1.0 + b / 2.0, 0.0);
        assert!((prism.centroid() - shift).norm() < 1e-14);
        assert!(rel_close(&prism.inertia_about_centroid(0.1), &cuboid.inertia_about_centroid(0.1), 1e-9));
        // The centred cuboid moved to the prism's place is the same solid.
        let moved = cuboid.translated(&shift);
        for k in 0..6 {
            assert!((moved.face(k).unwrap().centroid - prism.face(k).unwrap().centroid).norm() < 1e-14);
        }
    }

    #[test]
    fn non_convex_prism() {
        let depth = 0.01;
        let p = Polyhedron::prism(&l_polygon(), depth, "l").unwrap();
        assert_eq!(p.face_count(), 8);
        assert!((p.volume() - 4e-4 * depth).abs() < 1e-18);
        assert!((p.centroid() - Vector3::new(0.0075, 0.0125, 0.0)).norm() < 1e-15);
        assert_closed(&p);
        assert_normals_outward(&p);
        // The reflex corner is outside; the cap faces are the non-convex L.
        assert!(!p.contains(&Vector3::new(0.015, 0.015, 0.0)));
        assert!(p.contains(&Vector3::new(0.005, 0.025, 0.0)));
        assert!(!p.face(7).unwrap().outline.is_convex());
        assert_eq!(p.outward_normal(3), Some(Vector3::x()));
        // A point on the top cap over the missing corner is off the face.
        let top = p.face(7).unwrap();
        let d = Vector3::new(0.015, 0.015, depth / 2.0) - top.centroid;
        assert!(p.point_on_face(7, &Vector2::new(top.u.dot(&d), top.v.dot(&d))).is_none());
        // Inertia about z of the uniform L plate extruded: m (polar moment / area) about the COM.
        let m = 0.0324;
        let lc = l_polygon().translated(&-l_polygon().centroid());
        let izz = m * lc.second_moment_about_origin().polar / lc.area();
        assert!((p.inertia_about_centroid(m)[(2, 2)] - izz).abs() < 1e-12 * izz);
    }

    #[test]
    fn hull_of_cube_with_interior_points() {
        let mut pts = Vec::new();
        for i in 0..8 {
            pts.push(Vector3::new(
                if i & 1 == 0 { -0.01 } else { 0.01 },
                if i & 2 == 0 { -0.01 } else { 0.01 },
                if i & 4 == 0 { -0.01 } else { 0.01 },
            ));
        }
        let mut s = 7u64;
        for _ in 0..12 {
            pts.push(Vector3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)).map(|c| (c - 0.5) * 0.019));
        }
        // A point in a face, one on an edge, and a repeated corner.
        pts.push(Vector3::new(0.01, 0.003, -0.002));
        pts.push(Vector3::new(0.01, 0.01, 0.004));
        pts.push(pts[0]);
        let hull = Polyhedron::convex_hull(&pts, "hull").unwrap();
        assert_eq!(hull.face_count(), 6);
        assert_eq!(hull.vertices().len(), 8);
        assert!(hull.faces().iter().all(|f| f.vertices.len() == 4));
        assert!((hull.volume() - 8e-6).abs() < 1e-18);
        let cube = Polyhedron::cuboid(&Vector3::repeat(0.02), "c").unwrap();
        assert!(rel_close(&hull.inertia_about_centroid(0.05), &cube.inertia_about_centroid(0.05), 1e-12));
        assert_closed(&hull);
        assert_normals_outward(&hull);
    }

    #[test]
    fn hull_inertia_rotates_with_points() {
        let mut s = 42u64;
        let pts: Vec<Vector3<f64>> =
            (0..30).map(|_| Vector3::new(lcg(&mut s), 0.5 * lcg(&mut s), 0.3 * lcg(&mut s)) * 0.05).collect();
        let r = from_rpy(&Vector3::new(0.4, -0.9, 2.1));
        let rotated: Vec<Vector3<f64>> = pts.iter().map(|p| r * p).collect();
        let a = Polyhedron::convex_hull(&pts, "a").unwrap();
        let b = Polyhedron::convex_hull(&rotated, "b").unwrap();
        assert_closed(&a);
        assert_closed(&b);
        assert_normals_outward(&a);
        assert!((a.volume() - b.volume()).abs() < 1e-12 * a.volume());
        assert!((r * a.centroid() - b.centroid()).norm() < 1e-14);
        let ia = a.inertia_about_centroid(0.2);
        let ib = b.inertia_about_centroid(0.2);
        assert!(rel_close(&(r * ia * r.transpose()), &ib, 1e-10));
        // Every input point lies in the hull.
        assert!(pts.iter().all(|p| a.contains(p)));
    }

    #[test]
    fn hull_rejects_degenerate_input() {
        let flat: Vec<Vector3<f64>> = (0..6).map(|i| Vector3::new(i as f64, (i * i) as f64, 0.0) * 0.01).collect();
        assert!(matches!(Polyhedron::convex_hull(&flat, "h"), Err(Error::Geometry { .. })));
        let line: Vec<Vector3<f64>> = (0..5).map(|i| Vector3::repeat(i as f64)).collect();
        assert!(Polyhedron::convex_hull(&line, "h").is_err());
        assert!(Polyhedron::convex_hull(&[], "h").is_err());
        assert!(Polyhedron::convex_hull(&[Vector3::zeros(); 4], "h").is_err());
    }

    #[test]
    fn closest_point_round_trip() {
        let p = Polyhedron::prism(&l_polygon(), 0.01, "l").unwrap();
        for k in 0..p.face_count() {
            let uv = Vector2::new(0.0012, -0.0007);
            let Some(on) = p.point_on_face(k, &uv) else {
                continue;
            };
            let n = p.outward_normal(k).unwrap();
            let (sp, uv2) = p.closest_with_uv(&(on + n * 1e-4));
            assert_eq!(sp.face, k);
            assert!((sp.point - on).norm() < 1e-15);
            assert!((uv2 - uv).norm() < 1e-15);
            assert!((sp.distance - 1e-4).abs() < 1e-15);
        }
        assert!(p.point_on_face(99, &Vector2::zeros()).is_none());
        assert!(p.face_vertices(99).is_none());
        assert_eq!(p.face_vertices(7).unwrap().len(), 6);
    }
}
