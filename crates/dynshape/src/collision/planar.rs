//! Collisions of finger links, modelled as segments with a radius (capsules), with the object and
//! with the other finger. All in the object frame (origin at the centre of mass), m.
//!
//! The rules (the paper's search has none; see [`crate::planner`]):
//! - **proximal link** (first joint to elbow): its capsule must not reach any face of the object
//!   (distance to every edge `> radius`), and the elbow must lie outside the object;
//! - **distal link** (elbow to fingertip): the fingertip is the contact, so the link's capsule may
//!   lie on the contact's own face (the fingertip pad), but must keep `> radius` from every other
//!   edge, and the elbow must lie strictly on the outer side of the contact face's line (the link
//!   reaches the contact from outside). Together these keep the whole distal segment outside the
//!   object: it meets the contact face's line only at the fingertip, and crossing any other edge
//!   would put it at distance 0 from that edge;
//! - **finger against finger**: every link capsule of one finger keeps `> 2 radius` from every link
//!   of the other.
//!
//! With `radius = 0` the tests reduce to "no link passes through the object or the other finger".

use nalgebra::Vector2;

use crate::object::Polygon;

/// Squared distance from `p` to the segment `a`-`b`, m^2.
#[inline]
pub fn point_segment_dist2(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let ap = p - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { (ap.dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (ap - ab * t).norm_squared()
}

#[inline]
fn orient(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// Whether the closed segments `a`-`b` and `c`-`d` meet (touching counts).
#[inline]
pub fn segments_intersect(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        return true;
    }
    // Touching or collinear: the endpoint distances below are then zero.
    o1 == 0.0 && point_segment_dist2(c, a, b) == 0.0
        || o2 == 0.0 && point_segment_dist2(d, a, b) == 0.0
        || o3 == 0.0 && point_segment_dist2(a, c, d) == 0.0
        || o4 == 0.0 && point_segment_dist2(b, c, d) == 0.0
}

/// Squared distance between the segments `a`-`b` and `c`-`d`, m^2.
#[inline]
pub fn segment_segment_dist2(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>, d: Vector2<f64>) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    point_segment_dist2(a, c, d)
        .min(point_segment_dist2(b, c, d))
        .min(point_segment_dist2(c, a, b))
        .min(point_segment_dist2(d, a, b))
}

/// The object's outline prepared for link tests, object frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectOutline {
    /// The polygon (object frame).
    pub polygon: Polygon,
    /// Edge `k` runs from `edges[k].0` to `edges[k].1`.
    pub edges: Vec<(Vector2<f64>, Vector2<f64>)>,
    /// Midpoint and half-length of each edge (its bounding circle), m.
    pub edge_circles: Vec<(Vector2<f64>, f64)>,
    /// Radius of the circle about the origin that holds the outline, m.
    pub bounding_radius: f64,
}

impl ObjectOutline {
    /// The outline of `polygon` (object frame).
    pub fn new(polygon: &Polygon) -> Self {
        let n = polygon.face_count();
        let edges: Vec<_> = (0..n).filter_map(|k| polygon.face_ends(k)).collect();
        let edge_circles = edges.iter().map(|(a, b)| ((a + b) * 0.5, (b - a).norm() * 0.5)).collect();
        let bounding_radius = polygon.vertices().iter().map(|v| v.norm()).fold(0.0, f64::max);
        ObjectOutline { polygon: polygon.clone(), edges, edge_circles, bounding_radius }
    }

    /// Whether `p` lies strictly inside the outline (crossing number; points on an edge count as
    /// outside, which the distance tests cover).
    pub fn contains(&self, p: Vector2<f64>) -> bool {
        let mut inside = false;
        for &(a, b) in &self.edges {
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if x > p.x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Whether the segment `p`-`q` comes within `radius` of edge `k`: a bounding-circle test, then
    /// the exact distance.
    #[inline]
    fn near_edge(&self, k: usize, p: Vector2<f64>, q: Vector2<f64>, radius: f64) -> bool {
        let (m, h) = self.edge_circles[k];
        let reach = h + radius;
        if point_segment_dist2(m, p, q) > reach * reach {
            return false;
        }
        let (c, d) = self.edges[k];
        segment_segment_dist2(p, q, c, d) <= radius * radius
    }

    /// Whether a finger with first joint `base`, elbow `elbow` and fingertip on the contact `tip`
    /// (on face `face` with outward normal `normal`), all object frame, collides with the object
    /// under the rules of this module, with link radius `radius` (m).
    pub fn finger_collides(
        &self,
        base: Vector2<f64>,
        elbow: Vector2<f64>,
        tip: Vector2<f64>,
        face: usize,
        normal: Vector2<f64>,
        radius: f64,
    ) -> bool {
        if (elbow - tip).dot(&normal) <= 0.0 {
            return true;
        }
        // Proximal link: a cheap bound first (the segment far from the bounding circle).
        let reach = self.bounding_radius + radius;
        let far = point_segment_dist2(Vector2::zeros(), base, elbow) > reach * reach;
        if !far {
            if self.contains(elbow) {
                return true;
            }
            if (0..self.edges.len()).any(|k| self.near_edge(k, base, elbow, radius)) {
                return true;
            }
        }
        (0..self.edges.len()).any(|k| k != face && self.near_edge(k, elbow, tip, radius))
    }
}

/// Whether two fingers, each given as `[base, elbow, tip]` (same frame), come within `2 radius`
/// of each other.
pub fn fingers_collide(f0: &[Vector2<f64>; 3], f1: &[Vector2<f64>; 3], radius: f64) -> bool {
    let lim = 4.0 * radius * radius;
    for i in 0..2 {
        for j in 0..2 {
            if segment_segment_dist2(f0[i], f0[i + 1], f1[j], f1[j + 1]) <= lim {
                return true;
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    #[test]
    fn segment_distances() {
        assert_eq!(segment_segment_dist2(v(0.0, 0.0), v(1.0, 0.0), v(0.5, -1.0), v(0.5, 1.0)), 0.0);
        assert!((segment_segment_dist2(v(0.0, 0.0), v(1.0, 0.0), v(0.0, 1.0), v(1.0, 1.0)) - 1.0).abs() < 1e-15);
        assert!((segment_segment_dist2(v(0.0, 0.0), v(1.0, 0.0), v(2.0, 1.0), v(3.0, 5.0)) - 2.0).abs() < 1e-15);
        // Touching at an endpoint.
        assert_eq!(segment_segment_dist2(v(0.0, 0.0), v(1.0, 0.0), v(1.0, 0.0), v(1.0, 1.0)), 0.0);
        // Collinear, overlapping.
        assert_eq!(segment_segment_dist2(v(0.0, 0.0), v(2.0, 0.0), v(1.0, 0.0), v(3.0, 0.0)), 0.0);
    }

    #[test]
    fn finger_through_a_square_collides() {
        let sq = Polygon::new(vec![v(-1.0, -1.0), v(1.0, -1.0), v(1.0, 1.0), v(-1.0, 1.0)], "sq").unwrap();
        let o = ObjectOutline::new(&sq);
        // Contact on the right face (face 1, normal +x), finger coming from the right: free.
        let tip = v(1.0, 0.0);
        assert!(!o.finger_collides(v(4.0, -3.0), v(3.0, 0.0), tip, 1, v(1.0, 0.0), 0.1));
        // Elbow on the far side: the distal link passes through the square.
        assert!(o.finger_collides(v(-4.0, 0.0), v(-3.0, 0.0), tip, 1, v(1.0, 0.0), 0.0));
        // Proximal link crossing the square.
        assert!(o.finger_collides(v(-3.0, 0.5), v(3.0, 0.5), tip, 1, v(1.0, 0.0), 0.0));
        // Distal link grazing the top face within the radius.
        assert!(o.finger_collides(v(5.0, 1.5), v(3.0, 1.05), v(1.0, 0.9), 1, v(1.0, 0.0), 0.2));
    }

    #[test]
    fn crossing_fingers_collide_and_apart_ones_do_not() {
        let left = [v(-3.0, 0.0), v(-4.0, 5.0), v(-1.0, 6.0)];
        let right = [v(3.0, 0.0), v(4.0, 5.0), v(1.0, 6.0)];
        assert!(!fingers_collide(&left, &right, 0.5));
        // Tips 2 apart: clear with radius 0.9, touching with radius 1.
        assert!(!fingers_collide(&left, &right, 0.99));
        assert!(fingers_collide(&left, &right, 1.0));
        // The right finger's distal link crossing the left finger's proximal link.
        let crossing = [v(3.0, 0.0), v(0.0, 5.0), v(-5.0, 2.0)];
        assert!(fingers_collide(&left, &crossing, 0.0));
    }

    #[test]
    fn crossing_number_agrees_with_the_polygon() {
        let l = Polygon::new(vec![v(0.0, 0.0), v(5.0, 0.0), v(5.0, 2.0), v(2.0, 2.0), v(2.0, 6.0), v(0.0, 6.0)], "l")
            .unwrap();
        let o = ObjectOutline::new(&l);
        for i in 0..40 {
            for j in 0..40 {
                let p = v(-1.0 + 0.17 * f64::from(i), -1.0 + 0.21 * f64::from(j));
                assert_eq!(o.contains(p), l.point_in_polygon(&p), "{p:?}");
            }
        }
    }
}
