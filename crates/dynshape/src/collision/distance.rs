//! Swept spheres (a point, segment or rectangle core with a radius) and the closed-form
//! distances between points, segments and triangles they reduce to (squared, m^2).

use nalgebra::{Matrix3, Vector3};

use crate::hand::collision::CollisionPrimitive;
use crate::object::mesh::closest_on_triangle;

/// The core of a swept sphere, in some frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Core {
    /// A point.
    Point(Vector3<f64>),
    /// A segment between two points.
    Segment(Vector3<f64>, Vector3<f64>),
    /// The rectangle `center + s u + t v`, `|s|, |t| <= 1` (`u`, `v` orthogonal half-axes).
    Rectangle {
        /// Centre, m.
        center: Vector3<f64>,
        /// First half-axis, m.
        u: Vector3<f64>,
        /// Second half-axis, m.
        v: Vector3<f64>,
    },
}

/// The points within `radius` of a core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweptSphere {
    /// The core.
    pub core: Core,
    /// Radius, m.
    pub radius: f64,
}

impl Core {
    /// The core moved by `x -> rotation x + translation`.
    pub fn transformed(&self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> Core {
        match self {
            Core::Point(p) => Core::Point(rotation * p + translation),
            Core::Segment(a, b) => Core::Segment(rotation * a + translation, rotation * b + translation),
            Core::Rectangle { center, u, v } => {
                Core::Rectangle { center: rotation * center + translation, u: rotation * u, v: rotation * v }
            }
        }
    }

    /// The rectangle's two triangles.
    fn rectangle_triangles(center: &Vector3<f64>, u: &Vector3<f64>, v: &Vector3<f64>) -> [[Vector3<f64>; 3]; 2] {
        let (p00, p10, p11, p01) = (center - u - v, center + u - v, center + u + v, center - u + v);
        [[p00, p10, p11], [p00, p11, p01]]
    }

    /// Axis-aligned bounds `(lo, hi)`, m.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Core::Point(p) => (*p, *p),
            Core::Segment(a, b) => (a.inf(b), a.sup(b)),
            Core::Rectangle { center, u, v } => {
                let e = u.abs() + v.abs();
                (center - e, center + e)
            }
        }
    }

    /// One point of the core (for inside tests).
    pub(crate) fn a_point(&self) -> Vector3<f64> {
        match self {
            Core::Point(p) | Core::Segment(p, _) => *p,
            Core::Rectangle { center, .. } => *center,
        }
    }

    /// Centre and radius of a ball holding the core, m.
    pub fn bounding_ball(&self) -> (Vector3<f64>, f64) {
        match self {
            Core::Point(p) => (*p, 0.0),
            Core::Segment(a, b) => ((a + b) * 0.5, (b - a).norm() * 0.5),
            Core::Rectangle { center, u, v } => (*center, (u + v).norm().max((u - v).norm())),
        }
    }
}

impl SweptSphere {
    /// The swept sphere of a hand primitive (boxes as their inscribed rounded box; see the module
    /// documentation).
    pub fn of_primitive(p: &CollisionPrimitive) -> SweptSphere {
        match p {
            CollisionPrimitive::Sphere { center, radius } => {
                SweptSphere { core: Core::Point(*center), radius: *radius }
            }
            CollisionPrimitive::Capsule { a, b, radius } => {
                SweptSphere { core: Core::Segment(*a, *b), radius: *radius }
            }
            CollisionPrimitive::Box { center, rotation, half_extents } => {
                let thin = half_extents.imin();
                let r = half_extents[thin];
                let (i, k) = ((thin + 1) % 3, (thin + 2) % 3);
                let u = rotation.column(i) * (half_extents[i] - r).max(0.0);
                let v = rotation.column(k) * (half_extents[k] - r).max(0.0);
                SweptSphere { core: Core::Rectangle { center: *center, u, v }, radius: r }
            }
        }
    }

    /// The swept sphere moved by `x -> rotation x + translation`.
    pub fn transformed(&self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> SweptSphere {
        SweptSphere { core: self.core.transformed(rotation, translation), radius: self.radius }
    }

    /// Centre and radius of a ball holding the swept sphere, m.
    pub fn bounding_ball(&self) -> (Vector3<f64>, f64) {
        let (c, r) = self.core.bounding_ball();
        (c, r + self.radius)
    }
}

/// Squared distance from `p` to the segment `a`-`b`, m^2.
pub fn point_segment_distance2(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm_squared()
}

/// Squared distance between the segments `p1`-`q1` and `p2`-`q2`, m^2: the closest parameters
/// of the two lines clamped to the segments (Ericson, *Real-Time Collision Detection*, 5.1.9),
/// with degenerate (point) segments handled.
pub fn segment_segment_distance2(p1: &Vector3<f64>, q1: &Vector3<f64>, p2: &Vector3<f64>, q2: &Vector3<f64>) -> f64 {
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let tiny = 1e-30;
    let (s, t);
    if a <= tiny && e <= tiny {
        return r.norm_squared();
    }
    if a <= tiny {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= tiny {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > 1e-14 * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    ((p1 + d1 * s) - (p2 + d2 * t)).norm_squared()
}

/// Squared distance from `p` to the triangle `t`, m^2.
pub fn point_triangle_distance2(p: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> f64 {
    (p - closest_on_triangle(p, &t[0], &t[1], &t[2])).norm_squared()
}

/// Whether the segment `a`-`b` meets the triangle `t` (its interior or boundary) when it crosses
/// the triangle's plane (a segment in the plane is left to the edge distances).
fn segment_crosses_triangle(a: &Vector3<f64>, b: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> bool {
    let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
    let da = n.dot(&(a - t[0]));
    let db = n.dot(&(b - t[0]));
    if da * db > 0.0 || da == db {
        return false;
    }
    let x = a + (b - a) * (da / (da - db));
    let n2 = n.norm_squared();
    (0..3).all(|k| {
        let (p, q) = (t[(k + 1) % 3], t[(k + 2) % 3]);
        (p - x).cross(&(q - x)).dot(&n) >= -1e-12 * n2
    })
}

/// Squared distance between the segment `a`-`b` and the triangle `t`, m^2: zero when the segment
/// pierces it, else the least of the endpoints' distances to the triangle and the segment's
/// distances to the three edges.
pub fn segment_triangle_distance2(a: &Vector3<f64>, b: &Vector3<f64>, t: &[Vector3<f64>; 3]) -> f64 {
    if segment_crosses_triangle(a, b, t) {
        return 0.0;
    }
    let mut d = point_triangle_distance2(a, t).min(point_triangle_distance2(b, t));
    for k in 0..3 {
        d = d.min(segment_segment_distance2(a, b, &t[k], &t[(k + 1) % 3]));
    }
    d
}

/// Squared distance between two triangles, m^2: the least distance of an edge of one to the other.
pub fn triangle_triangle_distance2(s: &[Vector3<f64>; 3], t: &[Vector3<f64>; 3]) -> f64 {
    let mut d = f64::INFINITY;
    for k in 0..3 {
        d = d.min(segment_triangle_distance2(&s[k], &s[(k + 1) % 3], t));
        d = d.min(segment_triangle_distance2(&t[k], &t[(k + 1) % 3], s));
        if d == 0.0 {
            break;
        }
    }
    d
}

/// Squared distance from a core to a triangle, m^2.
pub fn core_triangle_distance2(core: &Core, t: &[Vector3<f64>; 3]) -> f64 {
    match core {
        Core::Point(p) => point_triangle_distance2(p, t),
        Core::Segment(a, b) => segment_triangle_distance2(a, b, t),
        Core::Rectangle { center, u, v } => {
            let [r0, r1] = Core::rectangle_triangles(center, u, v);
            triangle_triangle_distance2(&r0, t).min(triangle_triangle_distance2(&r1, t))
        }
    }
}

/// Squared distance between two cores, m^2.
pub fn core_core_distance2(x: &Core, y: &Core) -> f64 {
    match (x, y) {
        (Core::Point(p), Core::Point(q)) => (p - q).norm_squared(),
        (Core::Point(p), Core::Segment(a, b)) | (Core::Segment(a, b), Core::Point(p)) => {
            point_segment_distance2(p, a, b)
        }
        (Core::Segment(a, b), Core::Segment(c, d)) => segment_segment_distance2(a, b, c, d),
        (Core::Rectangle { center, u, v }, other) | (other, Core::Rectangle { center, u, v }) => {
            let [r0, r1] = Core::rectangle_triangles(center, u, v);
            core_triangle_distance2(other, &r0).min(core_triangle_distance2(other, &r1))
        }
    }
}

/// Signed clearance between two swept spheres, m (distance of the cores minus the radii).
pub fn swept_clearance(x: &SweptSphere, y: &SweptSphere) -> f64 {
    core_core_distance2(&x.core, &y.core).sqrt() - x.radius - y.radius
}
