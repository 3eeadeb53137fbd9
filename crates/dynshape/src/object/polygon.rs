//! Simple polygons in the plane: the outline of a planar object, and the face outlines of a
//! polyhedron. Convex and non-convex (simple) polygons are both supported.
//!
//! Coordinates are metres in whatever frame the caller uses (the shape frame on input, the object
//! frame once an [`ObjectModel`](super::ObjectModel) holds the polygon). Vertices are stored
//! counter-clockwise, so the material lies to the left of every edge.

use nalgebra::Vector2;

use crate::error::Error;

/// Relative tolerance of the construction tests (repeated vertices, zero area, self-intersection),
/// as a fraction of the polygon's bounding-box diagonal. Far below any physical size, far above
/// the rounding of coordinates given in metres.
const REL_TOL: f64 = 1e-10;

/// Slack (m) with which a point counts as lying on the boundary: accepts positions computed in
/// floating point exactly at a face end or on an edge, and is far below any contact tolerance.
pub(crate) const BOUNDARY_TOL_M: f64 = 1e-9;

/// Distances (m) closer than this are ties when choosing among faces; ties are then broken by a
/// fixed rule so that the same point always maps to the same face.
pub(crate) const TIE_TOL_M: f64 = 1e-12;

/// A simple polygon (no self-intersections), vertices counter-clockwise, m.
///
/// Face (edge) `k` runs from vertex `k` to vertex `k + 1` (the last face closes back to vertex 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices: Vec<Vector2<f64>>,
}

/// Second moments of area of a polygon about the origin of its frame, m^4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AreaMoments {
    /// `∫ x² dA`.
    pub xx: f64,
    /// `∫ y² dA`.
    pub yy: f64,
    /// `∫ x y dA` (product of area).
    pub xy: f64,
    /// `∫ (x² + y²) dA`: the polar moment about the origin.
    pub polar: f64,
}

/// The point of a polygon's boundary closest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint2 {
    /// Face (edge) index.
    pub face: usize,
    /// Position along the face from its start vertex, m, in `[0, face_length(face)]`.
    pub s: f64,
    /// The boundary point, polygon frame, m.
    pub point: Vector2<f64>,
    /// Distance from the query point to `point`, m.
    pub distance: f64,
}

impl Polygon {
    /// Validates and builds a polygon from its vertices (m).
    ///
    /// Requires at least three finite vertices, no vertex repeating the next one, non-zero area
    /// and no self-intersection (edges may neither cross nor touch, except neighbours at their
    /// shared vertex). Clockwise input is reordered counter-clockwise keeping vertex 0 first
    /// (`v0, v(n-1), ..., v1`), so face indices then count the other way round. `field` is the
    /// dotted path of the vertex list, used in errors.
    pub fn new(vertices: Vec<Vector2<f64>>, field: &str) -> Result<Self, Error> {
        let n = vertices.len();
        if n < 3 {
            return Err(Error::invalid(
                field,
                format!("a polygon needs at least 3 vertices, got {n}"),
                "give three or more vertices (m), counter-clockwise",
            ));
        }
        if let Some(i) = vertices.iter().position(|v| !(v.x.is_finite() && v.y.is_finite())) {
            return Err(Error::invalid(
                format!("{field}.{i}"),
                "vertex coordinates must be finite",
                "give finite coordinates in metres",
            ));
        }
        let scale = bounding_diagonal(&vertices);
        if scale == 0.0 {
            return Err(Error::geometry(field, "all vertices coincide"));
        }
        let tol = REL_TOL * scale;
        for i in 0..n {
            let j = (i + 1) % n;
            if (vertices[j] - vertices[i]).norm() <= tol {
                return Err(Error::invalid(
                    format!("{field}.{j}"),
                    format!("vertex {j} repeats vertex {i}"),
                    "remove the repeated vertex",
                ));
            }
        }
        let signed = signed_area(&vertices);
        if signed.abs() <= tol * scale {
            return Err(Error::geometry(field, "the polygon has zero area"));
        }
        check_simple(&vertices, tol, field)?;
        let mut vertices = vertices;
        if signed < 0.0 {
            // Keep vertex 0 where the user put it; only the direction of travel changes.
            vertices[1..].reverse();
        }
        Ok(Self { vertices })
    }

    /// The vertices, counter-clockwise, m.
    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices
    }

    /// Area, m².
    pub fn area(&self) -> f64 {
        signed_area(&self.vertices)
    }

    /// Centroid of the area (uniform density), m.
    pub fn centroid(&self) -> Vector2<f64> {
        // Shoelace-weighted vertex sums, taken about vertex 0 to keep the products small.
        let o = self.vertices[0];
        let mut acc = Vector2::zeros();
        let mut twice_area = 0.0;
        for (a, b) in self.edges() {
            let (a, b) = (a - o, b - o);
            let c = a.perp(&b);
            twice_area += c;
            acc += (a + b) * c;
        }
        o + acc / (3.0 * twice_area)
    }

    /// Second moments of area about the origin of the polygon's frame, m^4.
    pub fn second_moment_about_origin(&self) -> AreaMoments {
        let (mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0);
        for (a, b) in self.edges() {
            // Green's theorem over each edge, exact for polygons.
            let c = a.perp(&b);
            xx += c * (a.x * a.x + a.x * b.x + b.x * b.x);
            yy += c * (a.y * a.y + a.y * b.y + b.y * b.y);
            xy += c * (a.x * b.y + 2.0 * a.x * a.y + 2.0 * b.x * b.y + b.x * a.y);
        }
        let (xx, yy, xy) = (xx / 12.0, yy / 12.0, xy / 24.0);
        AreaMoments { xx, yy, xy, polar: xx + yy }
    }

    /// The same polygon moved by `offset` (m).
    pub fn translated(&self, offset: &Vector2<f64>) -> Polygon {
        Polygon { vertices: self.vertices.iter().map(|v| v + offset).collect() }
    }

    /// Whether the polygon is convex (straight 180° vertices allowed).
    pub fn is_convex(&self) -> bool {
        let n = self.vertices.len();
        (0..n).all(|i| {
            let prev = self.vertices[(i + n - 1) % n];
            let here = self.vertices[i];
            let next = self.vertices[(i + 1) % n];
            let (e1, e2) = (here - prev, next - here);
            e1.perp(&e2) >= -REL_TOL * e1.norm() * e2.norm()
        })
    }

    /// Number of faces (edges), equal to the number of vertices.
    pub fn face_count(&self) -> usize {
        self.vertices.len()
    }

    /// Start and end vertex of face `k`, m; `None` if there is no such face.
    pub fn face_ends(&self, k: usize) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let n = self.vertices.len();
        (k < n).then(|| (self.vertices[k], self.vertices[(k + 1) % n]))
    }

    /// Length of face `k`, m.
    pub fn face_length(&self, k: usize) -> Option<f64> {
        self.face_ends(k).map(|(a, b)| (b - a).norm())
    }

    /// Start vertex of face `k`, m.
    pub fn face_start(&self, k: usize) -> Option<Vector2<f64>> {
        self.face_ends(k).map(|(a, _)| a)
    }

    /// Unit tangent of face `k`, pointing from its start vertex to its end vertex.
    pub fn face_tangent(&self, k: usize) -> Option<Vector2<f64>> {
        self.face_ends(k).map(|(a, b)| (b - a).normalize())
    }

    /// Unit outward normal of face `k` (pointing out of the material).
    pub fn outward_normal(&self, k: usize) -> Option<Vector2<f64>> {
        // Counter-clockwise order puts the material on the left, so outward is the tangent turned
        // clockwise by 90°.
        self.face_tangent(k).map(|t| Vector2::new(t.y, -t.x))
    }

    /// The point `s` metres along face `k` from its start vertex; `None` if there is no such face
    /// or `s` lies outside `[0, length]` (by more than 1 nm, which is absorbed).
    pub fn point_on_face(&self, k: usize, s: f64) -> Option<Vector2<f64>> {
        let (a, b) = self.face_ends(k)?;
        let len = (b - a).norm();
        if !s.is_finite() || s < -BOUNDARY_TOL_M || s > len + BOUNDARY_TOL_M {
            return None;
        }
        Some(a + (b - a) * (s.clamp(0.0, len) / len))
    }

    /// The boundary point closest to `p` (m).
    ///
    /// When several faces are equally close (a point at or near a shared vertex), a face whose
    /// interior holds the projection wins, then the lowest face index.
    pub fn closest_surface_point(&self, p: &Vector2<f64>) -> SurfacePoint2 {
        let mut best: Option<(SurfacePoint2, bool)> = None;
        for (k, (a, b)) in self.edges().enumerate() {
            let d = b - a;
            let len2 = d.norm_squared();
            let t_raw = (p - a).dot(&d) / len2;
            let t = t_raw.clamp(0.0, 1.0);
            let interior = t_raw > 0.0 && t_raw < 1.0;
            let point = a + d * t;
            let cand = SurfacePoint2 { face: k, s: t * len2.sqrt(), point, distance: (p - point).norm() };
            let better = match &best {
                None => true,
                Some((b, b_interior)) => {
                    cand.distance < b.distance - TIE_TOL_M
                        || (cand.distance <= b.distance + TIE_TOL_M && interior && !b_interior)
                }
            };
            if better {
                best = Some((cand, interior));
            }
        }
        // A polygon always has at least three faces, so `best` is set; the fallback is never used.
        best.map(|(sp, _)| sp).unwrap_or(SurfacePoint2 {
            face: 0,
            s: 0.0,
            point: self.vertices[0],
            distance: (p - self.vertices[0]).norm(),
        })
    }

    /// Whether `p` (m) lies inside the polygon or on its boundary (within 1 nm).
    pub fn point_in_polygon(&self, p: &Vector2<f64>) -> bool {
        if self.closest_surface_point(p).distance <= BOUNDARY_TOL_M {
            return true;
        }
        // Even-odd crossing count of a ray towards +x: valid for any simple polygon.
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Faces as (start, end) vertex pairs.
    fn edges(&self) -> impl Iterator<Item = (Vector2<f64>, Vector2<f64>)> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |k| (self.vertices[k], self.vertices[(k + 1) % n]))
    }
}

/// Vertices of a regular `n`-gon of circumradius `circumradius` (m) centred at the origin,
/// counter-clockwise, vertex 0 at angle `rotation_rad` from the x axis. A hexagon with a vertex on
/// top is `regular_polygon(6, a, FRAC_PI_2)`. Validate with [`Polygon::new`].
pub fn regular_polygon(n: usize, circumradius: f64, rotation_rad: f64) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|k| {
            let angle = rotation_rad + std::f64::consts::TAU * k as f64 / n as f64;
            Vector2::new(circumradius * angle.cos(), circumradius * angle.sin())
        })
        .collect()
}

/// Signed area (m², positive counter-clockwise) by the shoelace formula.
fn signed_area(v: &[Vector2<f64>]) -> f64 {
    let n = v.len();
    let o = v[0];
    (0..n).map(|k| (v[k] - o).perp(&(v[(k + 1) % n] - o))).sum::<f64>() / 2.0
}

/// Diagonal of the axis-aligned bounding box, m: the length scale of the tolerances.
fn bounding_diagonal(v: &[Vector2<f64>]) -> f64 {
    let mut lo = v[0];
    let mut hi = v[0];
    for p in v {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).norm()
}

/// Rejects self-intersections: non-neighbouring edges must keep a distance, neighbouring edges
/// must not fold back onto each other.
fn check_simple(v: &[Vector2<f64>], tol: f64, field: &str) -> Result<(), Error> {
    let n = v.len();
    let edge = |k: usize| (v[k], v[(k + 1) % n]);
    for i in 0..n {
        let (a, b) = edge(i);
        // The neighbour after edge i shares vertex i + 1.
        let c = v[(i + 2) % n];
        let (d1, d2) = (b - a, c - b);
        if d1.perp(&d2).abs() <= REL_TOL * d1.norm() * d2.norm() && d1.dot(&d2) < 0.0 {
            return Err(Error::geometry(
                field,
                format!(
                    "edges {i} and {} fold back onto each other at vertex {}: the polygon must be simple",
                    (i + 1) % n,
                    (i + 1) % n
                ),
            ));
        }
        for j in (i + 2)..n {
            if i == 0 && j == n - 1 {
                continue; // neighbours through vertex 0
            }
            let (c, d) = edge(j);
            if segment_distance(&a, &b, &c, &d) <= tol {
                return Err(Error::geometry(
                    field,
                    format!("edges {i} and {j} intersect: the polygon must be simple (no self-intersections)"),
                ));
            }
        }
    }
    Ok(())
}

/// Distance between segments `ab` and `cd`, m.
fn segment_distance(a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>, d: &Vector2<f64>) -> f64 {
    let orient = |p: &Vector2<f64>, q: &Vector2<f64>, r: &Vector2<f64>| (q - p).perp(&(r - p));
    let (o1, o2) = (orient(c, d, a), orient(c, d, b));
    let (o3, o4) = (orient(a, b, c), orient(a, b, d));
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        return 0.0; // proper crossing
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

/// Distance from `p` to segment `ab`, m.
fn point_segment_distance(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let d = b - a;
    let t = ((p - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
    (p - (a + d * t)).norm()
}

/// Twice the signed area of the triangle `a, b, c` (positive: counter-clockwise).
fn cross2(a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>) -> f64 {
    (b - a).perp(&(c - a))
}

/// Triangles (index triples, counter-clockwise) covering a simple counter-clockwise polygon, by
/// ear clipping; a polygon it cannot clip (collinear or self-touching vertices) is finished as a
/// fan, which is exact for the convex faces that most shapes have.
pub fn triangulate_polygon(p: &[Vector2<f64>]) -> Vec<[usize; 3]> {
    let mut ring: Vec<usize> = (0..p.len()).collect();
    let mut out = Vec::with_capacity(p.len().saturating_sub(2));
    let scale = p.iter().map(|v| v.norm()).fold(0.0, f64::max).max(1e-300);
    let tol = 1e-12 * scale * scale;
    while ring.len() > 3 {
        let m = ring.len();
        let ear = (0..m).find(|&i| {
            let (a, b, c) = (ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]);
            if cross2(&p[a], &p[b], &p[c]) <= tol {
                return false;
            }
            // No other vertex inside or on the candidate ear.
            ring.iter().all(|&k| {
                k == a
                    || k == b
                    || k == c
                    || cross2(&p[a], &p[b], &p[k]) < -tol
                    || cross2(&p[b], &p[c], &p[k]) < -tol
                    || cross2(&p[c], &p[a], &p[k]) < -tol
            })
        });
        let Some(i) = ear else { break };
        out.push([ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]]);
        ring.remove(i);
    }
    for k in 1..ring.len().saturating_sub(1) {
        out.push([ring[0], ring[k], ring[k + 1]]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn poly(pts: &[(f64, f64)]) -> Polygon {
        Polygon::new(pts.iter().map(|&(x, y)| Vector2::new(x, y)).collect(), "test").expect("valid polygon")
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    /// The L of two 2 x 1 rectangles: [0,2]x[0,1] and [0,1]x[1,3].
    fn l_shape() -> Vec<(f64, f64)> {
        vec![(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 3.0), (0.0, 3.0)]
    }

    #[test]
    fn rectangle_moments() {
        let (w, h) = (0.4, 0.1);
        let p = poly(&[(1.0, 2.0), (1.0 + w, 2.0), (1.0 + w, 2.0 + h), (1.0, 2.0 + h)]);
        assert!(close(p.area(), w * h));
        assert!((p.centroid() - Vector2::new(1.0 + w / 2.0, 2.0 + h / 2.0)).norm() < 1e-14);
        let c = p.translated(&-p.centroid()).second_moment_about_origin();
        assert!(close(c.xx, w.powi(3) * h / 12.0));
        assert!(close(c.yy, w * h.powi(3) / 12.0));
        assert!(c.xy.abs() < 1e-15);
        assert!(close(c.polar, w * h * (w * w + h * h) / 12.0));
        assert!(p.is_convex());
    }

    #[test]
    fn right_triangle_moments() {
        let (a, b) = (0.3, 0.2);
        let p = poly(&[(0.0, 0.0), (a, 0.0), (0.0, b)]);
        assert!(close(p.area(), a * b / 2.0));
        assert!((p.centroid() - Vector2::new(a / 3.0, b / 3.0)).norm() < 1e-15);
        let m = p.second_moment_about_origin();
        assert!(close(m.xx, a.powi(3) * b / 12.0));
        assert!(close(m.yy, a * b.powi(3) / 12.0));
        assert!(close(m.xy, a * a * b * b / 24.0));
    }

    #[test]
    fn l_shape_moments() {
        let p = poly(&l_shape());
        assert!(close(p.area(), 4.0));
        assert!((p.centroid() - Vector2::new(0.75, 1.25)).norm() < 1e-14);
        let m = p.second_moment_about_origin();
        assert!(close(m.xx, 10.0 / 3.0));
        assert!(close(m.yy, 28.0 / 3.0));
        assert!(close(m.xy, 3.0));
        assert!(!p.is_convex());
        // The reflex corner: inside just below-left of (1, 1), outside above-right.
        assert!(p.point_in_polygon(&Vector2::new(0.9, 1.1)));
        assert!(!p.point_in_polygon(&Vector2::new(1.1, 1.1)));
    }

    #[test]
    fn clockwise_input_is_reordered() {
        let mut cw = l_shape();
        cw[1..].reverse();
        let p = poly(&cw);
        assert!(close(p.area(), 4.0));
        assert_eq!(p.vertices()[0], Vector2::new(0.0, 0.0));
        assert_eq!(p.vertices()[1], Vector2::new(2.0, 0.0));
        assert_eq!(p.outward_normal(0), Some(Vector2::new(0.0, -1.0)));
    }

    #[test]
    fn bow_tie_is_rejected() {
        let v = vec![Vector2::new(0.0, 0.0), Vector2::new(1.0, 1.0), Vector2::new(1.0, 0.0), Vector2::new(0.0, 1.0)];
        let e = Polygon::new(v, "object.shape.vertices").unwrap_err();
        assert!(matches!(e, Error::Geometry { ref field, .. } if field == "object.shape.vertices"));
    }

    #[test]
    fn degenerate_inputs_are_rejected() {
        let v = |pts: &[(f64, f64)]| pts.iter().map(|&(x, y)| Vector2::new(x, y)).collect();
        assert!(Polygon::new(v(&[(0.0, 0.0), (1.0, 0.0)]), "f").is_err());
        assert!(Polygon::new(v(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]), "f").is_err());
        assert!(Polygon::new(v(&[(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.0, 1.0)]), "f").is_err());
        assert!(Polygon::new(v(&[(0.0, 0.0), (f64::NAN, 0.0), (0.0, 1.0)]), "f").is_err());
        // A spike folding back along its own edge.
        assert!(Polygon::new(v(&[(0.0, 0.0), (2.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]), "f").is_err());
        // A vertex touching a non-neighbouring edge.
        assert!(Polygon::new(v(&[(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (1.0, 0.0), (0.0, 2.0)]), "f").is_err());
    }

    #[test]
    fn hexagon_area_and_polar_moment() {
        let a = 0.025;
        let p = Polygon::new(regular_polygon(6, a, FRAC_PI_2), "hex").unwrap();
        assert!(close(p.area(), 3.0 * 3f64.sqrt() / 2.0 * a * a));
        assert!(p.centroid().norm() < 1e-17);
        assert!(close(p.second_moment_about_origin().polar, 5.0 * 3f64.sqrt() / 8.0 * a.powi(4)));
        assert!(p.is_convex());
        // Vertex 0 on top, so faces 1 and 4 are the vertical sides, left and right.
        assert!((p.vertices()[0] - Vector2::new(0.0, a)).norm() < 1e-17);
        let n = p.outward_normal(1).unwrap();
        assert!((n - Vector2::new(-1.0, 0.0)).norm() < 1e-15);
        let n = p.outward_normal(4).unwrap();
        assert!((n - Vector2::new(1.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn faces_and_closest_points() {
        let p = poly(&l_shape());
        assert_eq!(p.face_count(), 6);
        assert_eq!(p.face_length(3), Some(2.0));
        assert_eq!(p.face_start(3), Some(Vector2::new(1.0, 1.0)));
        assert_eq!(p.face_tangent(3), Some(Vector2::new(0.0, 1.0)));
        assert_eq!(p.outward_normal(3), Some(Vector2::new(1.0, 0.0)));
        assert_eq!(p.point_on_face(3, 0.5), Some(Vector2::new(1.0, 1.5)));
        assert_eq!(p.point_on_face(3, 2.5), None);
        assert_eq!(p.point_on_face(3, -0.1), None);
        assert_eq!(p.point_on_face(6, 0.0), None);
        assert_eq!(p.face_length(6), None);
        for k in 0..p.face_count() {
            let len = p.face_length(k).unwrap();
            let q = p.point_on_face(k, 0.3 * len).unwrap();
            let n = p.outward_normal(k).unwrap();
            let sp = p.closest_surface_point(&(q + n * 1e-3));
            assert_eq!(sp.face, k);
            assert!((sp.s - 0.3 * len).abs() < 1e-12);
            assert!((sp.distance - 1e-3).abs() < 1e-12);
            assert!(!p.point_in_polygon(&(q + n * 1e-6)));
            assert!(p.point_in_polygon(&(q - n * 1e-6)));
        }
        // A shared vertex goes deterministically to the lower face index.
        let sp = p.closest_surface_point(&Vector2::new(2.0, 0.0));
        assert_eq!((sp.face, sp.s), (0, 2.0));
        let sp = p.closest_surface_point(&Vector2::new(0.0, 0.0));
        assert_eq!((sp.face, sp.s), (0, 0.0));
    }
}
