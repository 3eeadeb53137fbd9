//! Collisions of a spatial hand's links with the object, with the other fingers, with the palm,
//! and of the palm with the object (issue 10), as signed clearances, m.
//!
//! Every piece of geometry is a *swept sphere*: the points within `radius` of a core, the core a
//! point (sphere), a segment (capsule) or a rectangle (rounded box). Distances between two swept
//! spheres are the distances of their cores minus the radii, and every core distance reduces to
//! closed forms between points, segments and triangles (a rectangle is two triangles; two triangles
//! that do not meet are closest between an edge of one and the other). The hand's primitives
//! ([`crate::hand::collision`]) become swept spheres exactly, except boxes:
//!
//! - a **box** becomes the rounded box inscribed in it: the rectangle in its mid-plane across the
//!   thinnest axis, shrunk by that half-thickness `r`, swept by `r`. It touches all six faces of
//!   the box and rounds its edges and corners, so it can miss a contact by at most
//!   `(sqrt(3) - 1) r` at a corner (7 mm for the Allegro links' 9.8 mm half-thickness). It is not
//!   conservative; it does not stick out past the box's end faces either (a conservative
//!   rectangle of the full extents would, by `r`, through the fingertip sphere into the object).
//!
//! The object is a closed triangle mesh in its frame: a mesh as it is, a polyhedron's faces
//! triangulated, a planar polygon as the prism of [`ObjectCollision::new`]'s thickness.
//!
//! **Signed clearance** (m): distance between the surfaces when apart, positive. When the core of
//! a link meets the object's surface the clearance is `-radius` (a penetration of at least the
//! radius; the depth is not measured further), and when the core lies wholly inside the object it
//! is `-(distance of the core to the surface) - radius`.
//!
//! **Exemptions** (what touches by construction):
//! - the fingertip sphere against the object: it touches at the contact. It is still tested
//!   against the other fingers and the palm;
//! - a capsule of the last link that ends at the fingertip point (a link segment) is tested
//!   against the object without its last `max(tip_radius, 2 link radius)`: at a point contact a
//!   link of radius `r` reaching the surface at an angle `theta` from the normal clears it from
//!   `r / cos(theta)` behind the tip, so the rule admits links up to 60 degrees from the normal
//!   with a point tip, and every link up to grazing behind a tip sphere at least as thick;
//!   under [`DistalLinkRule::MayLieOnContactFace`] (`plan.distal_link`, `analysis.distal_link`)
//!   the last link's capsule is instead tested whole, against every triangle but those of the
//!   contact's own face, and must start strictly on the outer side of the contact's plane (the
//!   planar planner's rule, [`crate::planner::collision`], in 3-D; see the enum);
//! - adjacent links of one finger, against each other; the first link of every finger against
//!   the palm (they share a joint), and the first links of two fingers against each other: they
//!   are mounted on the palm side by side, and a URDF's finger bases may meet at a hub (the
//!   TriFinger's three base joints are one point on its centre axis, which the segment capsules
//!   standing in for its meshes would join).
//!
//! Frames: finger link poses in the hand frame from [`forward_kinematics`]; the object frame from
//! the [`ObjectPose`] (`x_hand = R x_object + p`). A per (pose, finger, joint angles) object test
//! depends on nothing else, so a planner may cache it.

use nalgebra::{Matrix3, Vector3};

use crate::error::Error;
use crate::hand::HandModel;
use crate::hand::collision::{CollisionPrimitive, HandCollisionGeometry, LinkGeometrySource};
use crate::hand::kinematics::forward_kinematics;
use crate::object::mesh::closest_on_triangle;
use crate::object::{MeshSource, ObjectModel, Polyhedron, Shape, SurfacePoint, TriMesh};
use crate::system::ObjectPose;

/// Largest accepted `|collision margin|`, m: a plausibility bound (a margin beyond the size of a
/// hand is a typo).
pub const MAX_COLLISION_MARGIN_M: f64 = 0.1;

/// The validated collision margin of field `field`, m (default 0): finite, within
/// [`MAX_COLLISION_MARGIN_M`] of zero. A clearance below `-margin` is a collision.
///
/// # Errors
/// A margin out of range, naming `field`.
pub fn collision_margin_m(margin: Option<f64>, field: &str) -> Result<f64, Error> {
    let m = margin.unwrap_or(0.0);
    if m.is_finite() && m.abs() <= MAX_COLLISION_MARGIN_M {
        Ok(m)
    } else {
        Err(Error::invalid(
            field,
            format!("must lie in [-{MAX_COLLISION_MARGIN_M}, {MAX_COLLISION_MARGIN_M}] m, got {m}"),
            "give the accepted penetration in m (e.g. 0.001), or a negative value for a required gap",
        ))
    }
}

/// What the last link of a finger may touch on the object (`plan.distal_link`,
/// `analysis.distal_link`). Only the link's capsules that end at the fingertip point are concerned;
/// the fingertip sphere is exempt under both rules, every other piece is tested whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistalLinkRule {
    /// The default: the capsule is tested against the whole object without its last
    /// `max(tip_radius, 2 link radius)` (the module documentation's exemption): any link up to 60
    /// degrees from the contact normal, whatever the face.
    #[default]
    ClearOfObjectButTip,
    /// The planar planner's rule ([`crate::planner::collision`]) in 3-D: the capsule may lie on
    /// the contact's own face (the fingertip pad pressed on it, at most its radius deep), but must
    /// keep its clearance from every other triangle of the mesh, and its start (the last joint)
    /// must lie strictly on the outer side of the contact's plane. The *own face* is every
    /// triangle in the contact's plane with the contact's outward normal (within
    /// [`CONTACT_FACE_TOLERANCE_M`]).
    ///
    /// Why the segment (the capsule's core) then stays outside the object: it runs from a point
    /// strictly on the outer side of the contact plane to the fingertip, so it meets that plane
    /// at the fingertip at most, and none of the exempt triangles elsewhere. Leaving the fingertip
    /// it enters the outer half-space, outside the object near a contact inside its face; to
    /// enter the object anywhere else it would have to cross the surface at a point off the
    /// contact plane, on a tested triangle, at distance 0 from it, which the clearance test
    /// refuses. In the plane this is the planar planner's argument (the link meets the contact
    /// face's line only at the fingertip; crossing any other edge puts it at distance 0 from
    /// that edge).
    MayLieOnContactFace,
}

impl DistalLinkRule {
    /// Whether this is the default rule (the resolved scenario and the JSON leave it out).
    pub fn is_default(&self) -> bool {
        *self == DistalLinkRule::default()
    }
}

/// Tolerance of "in the contact's plane" for [`DistalLinkRule::MayLieOnContactFace`], m: every
/// vertex of an exempt triangle within this distance of the plane (1 nm, as the mesh's inside
/// test), its unit normal within `1e-9` of the contact's.
pub const CONTACT_FACE_TOLERANCE_M: f64 = 1e-9;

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
    fn a_point(&self) -> Vector3<f64> {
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

// ---------------------------------------------------------------------------------------------
// Closed-form distances between points, segments and triangles (squared, m^2).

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

// ---------------------------------------------------------------------------------------------
// The object.

/// The object's surface as a closed triangle mesh in the object frame, for collision tests.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectCollision {
    mesh: TriMesh,
    /// Radius of a ball about the object frame's origin holding the surface, m.
    bounding_radius: f64,
}

impl ObjectCollision {
    /// The collision surface of `object`: a mesh as it is, a polyhedron with its faces
    /// triangulated (ear clipping in each face's plane), a planar polygon as the prism of
    /// `planar_thickness_m` (m, centred on the plate's plane z = 0).
    ///
    /// # Errors
    /// A planar object with a thickness that is not positive, or a surface the mesh checks refuse
    /// (field `object.shape`).
    pub fn new(object: &ObjectModel, planar_thickness_m: f64) -> Result<Self, Error> {
        let polyhedron_mesh = |p: &Polyhedron| {
            TriMesh::new(
                p.vertices().to_vec(),
                p.triangulated_faces(),
                MeshSource { field: "object.shape", file: "the polyhedron's faces" },
            )
        };
        let mesh = match &object.shape {
            Shape::Mesh(m) => (**m).clone(),
            Shape::Polyhedron(p) => polyhedron_mesh(p)?,
            Shape::Polygon(p) => {
                if !(planar_thickness_m.is_finite() && planar_thickness_m > 0.0) {
                    return Err(Error::invalid(
                        "object.shape",
                        format!("a planar object is tested as a prism, and its thickness is {planar_thickness_m} m"),
                        "give a positive thickness (m) for the collision tests",
                    ));
                }
                polyhedron_mesh(&Polyhedron::prism(p, planar_thickness_m, "object.shape")?)?
            }
        };
        let bounding_radius = mesh.vertices().iter().map(|v| v.norm()).fold(0.0, f64::max);
        Ok(ObjectCollision { mesh, bounding_radius })
    }

    /// The triangle mesh (object frame).
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Signed clearance (m) between `volume` (object frame) and the object, or `limit_m` when it
    /// is at least that (the bounding-volume descent stops there; `f64::INFINITY` for the exact
    /// value).
    pub fn clearance(&self, volume: &SweptSphere, limit_m: f64) -> f64 {
        self.clearance_beside(volume, None, limit_m)
    }

    /// [`ObjectCollision::clearance`] without the triangles of the contact face through `plane`
    /// (a point and the unit outward normal, object frame): those in the plane with that normal
    /// ([`CONTACT_FACE_TOLERANCE_M`]). `None`: every triangle.
    pub fn clearance_beside(
        &self,
        volume: &SweptSphere,
        plane: Option<(&Vector3<f64>, &Vector3<f64>)>,
        limit_m: f64,
    ) -> f64 {
        let on_plane = |t: &[Vector3<f64>; 3]| {
            plane.is_some_and(|(p, n)| {
                let tn = (t[1] - t[0]).cross(&(t[2] - t[0]));
                let len = tn.norm();
                len > 0.0
                    && tn.dot(n) >= (1.0 - 1e-9) * len
                    && t.iter().all(|v| (v - p).dot(n).abs() <= CONTACT_FACE_TOLERANCE_M)
            })
        };
        let (c, r) = volume.core.bounding_ball();
        let far = c.norm() - r - self.bounding_radius - volume.radius;
        if far >= limit_m {
            return limit_m;
        }
        let reach = limit_m + volume.radius;
        let (lo, hi) = volume.core.bounds();
        let limit2 = if reach.is_finite() { reach * reach } else { f64::INFINITY };
        let d2 = self.mesh.min_distance2_near(&lo, &hi, limit2, &mut |t| {
            if on_plane(t) { f64::INFINITY } else { core_triangle_distance2(&volume.core, t) }
        });
        if d2 >= limit2 {
            // Farther than the limit from the surface: outside, or deep inside.
            if self.mesh.contains(&volume.core.a_point()) {
                let depth = self.mesh.closest_point(&volume.core.a_point()).distance;
                return -depth - volume.radius;
            }
            return limit_m;
        }
        let d = d2.sqrt();
        if d > 0.0 && self.mesh.contains(&volume.core.a_point()) {
            return -d - volume.radius;
        }
        d - volume.radius
    }
}

// ---------------------------------------------------------------------------------------------
// The hand.

/// The swept spheres of one link, its frame.
#[derive(Debug, Clone, PartialEq)]
struct LinkVolumes {
    /// Every piece, for the tests between links and with the palm.
    all: Vec<SweptSphere>,
    /// The pieces tested against the object (the fingertip exemption applied).
    against_object: Vec<SweptSphere>,
    /// Under [`DistalLinkRule::MayLieOnContactFace`]: the pieces tested whole against the object
    /// (all but the capsules ending at the fingertip point, and the fingertip sphere).
    whole_against_object: Vec<SweptSphere>,
    /// The capsules ending at the fingertip point, untrimmed (last link only).
    tip_capsules: Vec<SweptSphere>,
}

/// The constant collision model of a hand: per finger and link, swept spheres in the link frame;
/// the palm's in the hand frame. Built once; queries take joint angles.
#[derive(Debug, Clone, PartialEq)]
pub struct HandCollisionModel {
    hand: HandModel,
    geometry: HandCollisionGeometry,
    /// Per finger, per link.
    links: Vec<Vec<LinkVolumes>>,
    palm: Vec<SweptSphere>,
    distal_link: DistalLinkRule,
}

/// A finger's swept spheres placed at joint angles, hand frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedFinger {
    /// Per link: every piece (the fingertip sphere with the last link).
    pub links: Vec<Vec<SweptSphere>>,
    /// Per link: the pieces tested against the object.
    pub against_object: Vec<Vec<SweptSphere>>,
    /// Under [`DistalLinkRule::MayLieOnContactFace`] (else `None`): the pieces of that rule.
    pub on_contact_face: Option<OnContactFace>,
}

/// A placed finger's pieces under [`DistalLinkRule::MayLieOnContactFace`], hand frame.
#[derive(Debug, Clone, PartialEq)]
pub struct OnContactFace {
    /// Per link: the pieces tested whole against the object.
    pub whole: Vec<Vec<SweptSphere>>,
    /// The last link's capsules ending at the fingertip point: tested against every triangle
    /// but the contact face's, and their start must lie on the outer side of the contact plane.
    pub tip_capsules: Vec<SweptSphere>,
}

/// A clearance (m) in JSON: `null` when infinite (no geometry to test), which JSON cannot hold.
fn clearance_json<S: serde::Serializer>(c: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_some(&c.is_finite().then_some(*c))
}

/// [`clearance_json`] of each.
fn clearances_json<S: serde::Serializer>(cs: &[f64], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(cs.iter().map(|c| c.is_finite().then_some(*c)))
}

/// [`clearance_json`] of each pair's clearance.
fn pair_clearances_json<S: serde::Serializer>(ps: &[(usize, usize, f64)], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(ps.iter().map(|&(i, k, c)| (i, k, c.is_finite().then_some(c))))
}

/// Every collision test of one grasp: signed clearances (m) and which are collisions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CollisionReport {
    /// Per finger: clearance of its links (fingertip exempt) to the object, m.
    #[serde(serialize_with = "clearances_json")]
    pub object_clearance_m: Vec<f64>,
    /// Per pair of fingers `(i, k)`, `i < k`: clearance between them, m.
    #[serde(serialize_with = "pair_clearances_json")]
    pub finger_pairs: Vec<(usize, usize, f64)>,
    /// Per finger: clearance between its non-adjacent links, m (infinite with fewer than 3 links;
    /// `null` in JSON, as every infinite clearance: there is nothing to test).
    #[serde(serialize_with = "clearances_json")]
    pub self_clearance_m: Vec<f64>,
    /// Per finger: clearance to the palm (first link exempt), m; infinite without palm geometry.
    #[serde(serialize_with = "clearances_json")]
    pub palm_clearance_m: Vec<f64>,
    /// Clearance between the palm and the object, m; infinite without palm geometry.
    #[serde(serialize_with = "clearance_json")]
    pub palm_object_clearance_m: f64,
    /// Per finger: whether it collides with the object (clearance below `-tolerance`).
    pub object: Vec<bool>,
    /// Pairs of fingers that collide.
    pub fingers: Vec<(usize, usize)>,
    /// Whether the palm collides with a finger or the object.
    pub palm: bool,
    /// Whether nothing collides.
    pub collision_free: bool,
    /// The tolerance of the verdicts, m: a clearance above `-tolerance` is no collision.
    pub tolerance_m: f64,
}

impl HandCollisionModel {
    /// The collision model of `hand` with the geometry `geometry` (one entry per finger and link).
    ///
    /// # Errors
    /// A geometry whose fingers or links do not match the hand's (field `hand`).
    pub fn new(hand: &HandModel, geometry: &HandCollisionGeometry) -> Result<Self, Error> {
        if geometry.fingers.len() != hand.fingers.len()
            || geometry.fingers.iter().zip(&hand.fingers).any(|(g, f)| g.links.len() != f.dof())
        {
            return Err(Error::invalid(
                "hand",
                "the collision geometry does not have one entry per finger and link",
                "build it from the same hand (HandCollisionGeometry::segment_capsules or the URDF's)",
            ));
        }
        let mut links = Vec::with_capacity(hand.fingers.len());
        for (finger, g) in hand.fingers.iter().zip(&geometry.fingers) {
            let n = finger.dof();
            let tip = crate::hand::collision::link_segment_end(finger, n.saturating_sub(1));
            let mut per_link = Vec::with_capacity(n);
            for (j, lc) in g.links.iter().enumerate() {
                let mut all: Vec<SweptSphere> = lc.primitives.iter().map(SweptSphere::of_primitive).collect();
                let mut against_object = all.clone();
                let ends_at_tip = |v: &SweptSphere| matches!(v.core, Core::Segment(_, b) if (b - tip).norm() <= 1e-12);
                let (tip_capsules, whole_against_object): (Vec<SweptSphere>, Vec<SweptSphere>) = if j + 1 == n {
                    all.iter().copied().partition(|v| ends_at_tip(v))
                } else {
                    (Vec::new(), all.clone())
                };
                if j + 1 == n {
                    against_object = against_object
                        .into_iter()
                        .filter_map(|v| match v.core {
                            Core::Segment(a, b) if (b - tip).norm() <= 1e-12 => {
                                let exempt = finger.tip_radius.max(2.0 * v.radius);
                                let len = (b - a).norm();
                                (len > exempt).then(|| SweptSphere {
                                    core: Core::Segment(a, a + (b - a) * ((len - exempt) / len)),
                                    radius: v.radius,
                                })
                            }
                            _ => Some(v),
                        })
                        .collect();
                    if let Some(t) = &g.tip_sphere {
                        all.push(SweptSphere::of_primitive(t));
                    }
                }
                per_link.push(LinkVolumes { all, against_object, whole_against_object, tip_capsules });
            }
            links.push(per_link);
        }
        let palm = geometry.palm.iter().map(SweptSphere::of_primitive).collect();
        Ok(HandCollisionModel {
            hand: hand.clone(),
            geometry: geometry.clone(),
            links,
            palm,
            distal_link: DistalLinkRule::default(),
        })
    }

    /// The model with the last links tested under `rule` against the object.
    pub fn with_distal_link(mut self, rule: DistalLinkRule) -> Self {
        self.distal_link = rule;
        self
    }

    /// The rule of the last links against the object.
    pub fn distal_link(&self) -> DistalLinkRule {
        self.distal_link
    }

    /// The geometry the model was built from.
    pub fn geometry(&self) -> &HandCollisionGeometry {
        &self.geometry
    }

    /// Where each link's geometry comes from, per finger and link.
    pub fn sources(&self) -> Vec<Vec<LinkGeometrySource>> {
        self.geometry.fingers.iter().map(|f| f.links.iter().map(|l| l.source).collect()).collect()
    }

    /// Finger `finger`'s swept spheres at the joint angles `q` (rad, dim dof), hand frame.
    pub fn place(&self, finger: usize, q: &[f64]) -> PlacedFinger {
        let kin = forward_kinematics(&self.hand.fingers[finger], q);
        let place = |vs: &[SweptSphere], j: usize| -> Vec<SweptSphere> {
            vs.iter().map(|v| v.transformed(&kin.link_rotations[j], &kin.joint_origins[j])).collect()
        };
        let lv = &self.links[finger];
        let on_contact_face = (self.distal_link == DistalLinkRule::MayLieOnContactFace).then(|| OnContactFace {
            whole: lv.iter().enumerate().map(|(j, l)| place(&l.whole_against_object, j)).collect(),
            tip_capsules: lv.iter().enumerate().flat_map(|(j, l)| place(&l.tip_capsules, j)).collect(),
        });
        PlacedFinger {
            links: lv.iter().enumerate().map(|(j, l)| place(&l.all, j)).collect(),
            against_object: lv.iter().enumerate().map(|(j, l)| place(&l.against_object, j)).collect(),
            on_contact_face,
        }
    }

    /// Signed clearance (m) of finger `finger` at `q` (rad) to the object at `pose`: its links
    /// with the fingertip exemption of the module documentation.
    pub fn finger_object_clearance(
        &self,
        finger: usize,
        q: &[f64],
        object: &ObjectCollision,
        pose: &ObjectPose,
    ) -> f64 {
        placed_object_clearance(&self.place(finger, q), object, pose, f64::INFINITY)
    }

    /// Signed clearance (m) between fingers `i` at `qi` and `k` at `qk` (rad), every piece
    /// including the fingertip spheres, but not their first links against each other.
    pub fn finger_finger_clearance(&self, i: usize, qi: &[f64], k: usize, qk: &[f64]) -> f64 {
        placed_pair_clearance(&self.place(i, qi), &self.place(k, qk))
    }

    /// Signed clearance (m) between the non-adjacent links of finger `finger` at `q` (rad);
    /// infinite with fewer than three links.
    pub fn self_clearance(&self, finger: usize, q: &[f64]) -> f64 {
        let p = self.place(finger, q);
        let mut best = f64::INFINITY;
        for j in 0..p.links.len() {
            for l in j + 2..p.links.len() {
                best = best.min(volumes_clearance(&p.links[j], &p.links[l]));
            }
        }
        best
    }

    /// Signed clearance (m) between finger `finger` at `q` (rad) and the palm, the finger's first
    /// link exempt; infinite without palm geometry.
    pub fn palm_clearance(&self, finger: usize, q: &[f64]) -> f64 {
        let p = self.place(finger, q);
        p.links.iter().skip(1).map(|l| volumes_clearance(l, &self.palm)).fold(f64::INFINITY, f64::min)
    }

    /// Signed clearance (m) between the palm and the object at `pose`; infinite without palm
    /// geometry.
    pub fn palm_object_clearance(&self, object: &ObjectCollision, pose: &ObjectPose) -> f64 {
        volumes_object_clearance(&self.palm, object, pose, f64::INFINITY)
    }

    /// Every test of a grasp: joint angles per finger (rad), the object at `pose`. A clearance
    /// below `-tolerance_m` is a collision (a small tolerance absorbs the contact's rounding).
    pub fn report(
        &self,
        joint_angles: &[Vec<f64>],
        object: &ObjectCollision,
        pose: &ObjectPose,
        tolerance_m: f64,
    ) -> CollisionReport {
        self.report_at_contacts(joint_angles, None, object, pose, tolerance_m)
    }

    /// [`HandCollisionModel::report`] with the fingers' contacts (object frame, one per finger),
    /// which [`DistalLinkRule::MayLieOnContactFace`] needs; without them (`None`, or a finger
    /// without its entry) a finger's last link is tested under the default rule.
    pub fn report_at_contacts(
        &self,
        joint_angles: &[Vec<f64>],
        contacts: Option<&[SurfacePoint]>,
        object: &ObjectCollision,
        pose: &ObjectPose,
        tolerance_m: f64,
    ) -> CollisionReport {
        let placed: Vec<PlacedFinger> =
            (0..self.hand.fingers.len()).map(|i| self.place(i, joint_angles.get(i).map_or(&[][..], |q| q))).collect();
        let object_clearance_m: Vec<f64> = placed
            .iter()
            .enumerate()
            .map(|(i, p)| placed_object_clearance_at(p, contacts.and_then(|c| c.get(i)), object, pose, f64::INFINITY))
            .collect();
        let mut finger_pairs = Vec::new();
        for i in 0..placed.len() {
            for k in i + 1..placed.len() {
                finger_pairs.push((i, k, placed_pair_clearance(&placed[i], &placed[k])));
            }
        }
        let self_clearance_m = (0..placed.len())
            .map(|i| self.self_clearance(i, joint_angles.get(i).map_or(&[][..], |q| q)))
            .collect::<Vec<_>>();
        let palm_clearance_m: Vec<f64> = placed
            .iter()
            .map(|p| p.links.iter().skip(1).map(|l| volumes_clearance(l, &self.palm)).fold(f64::INFINITY, f64::min))
            .collect();
        let palm_object_clearance_m = self.palm_object_clearance(object, pose);
        let hit = |c: f64| c < -tolerance_m;
        let object_hits: Vec<bool> = object_clearance_m.iter().map(|&c| hit(c)).collect();
        let fingers: Vec<(usize, usize)> =
            finger_pairs.iter().filter(|(_, _, c)| hit(*c)).map(|&(i, k, _)| (i, k)).collect();
        let palm = palm_clearance_m.iter().any(|&c| hit(c)) || hit(palm_object_clearance_m);
        let collision_free =
            !object_hits.iter().any(|&b| b) && fingers.is_empty() && !palm && !self_clearance_m.iter().any(|&c| hit(c));
        CollisionReport {
            object_clearance_m,
            finger_pairs,
            self_clearance_m,
            palm_clearance_m,
            palm_object_clearance_m,
            object: object_hits,
            fingers,
            palm,
            collision_free,
            tolerance_m,
        }
    }
}

/// Every collision test of a scenario's grasp: the hand's geometry from the scenario
/// ([`crate::scenario::build::hand_collision_geometry`]), the object at the built pose, the joint
/// angles per finger (rad; e.g. [`crate::analysis::Analysis::joint_angles`]). A planar object is
/// tested as a prism of `planar_thickness_m` (m). The last links are tested under `distal_link`
/// at the scenario's contacts (`built.model.contacts`, one per finger).
///
/// # Errors
/// The URDF cannot be read, or a planar object without a positive thickness.
pub fn scenario_grasp_collisions(
    scenario: &crate::scenario::schema::Scenario,
    built: &crate::scenario::build::BuiltScenario,
    joint_angles: &[Vec<f64>],
    options: &crate::hand::collision::CollisionOptions,
    planar_thickness_m: f64,
    tolerance_m: f64,
    distal_link: DistalLinkRule,
) -> Result<CollisionReport, Error> {
    let g = crate::scenario::build::hand_collision_geometry(scenario, &built.model.hand, options)?;
    let m = HandCollisionModel::new(&built.model.hand, &g)?.with_distal_link(distal_link);
    let o = ObjectCollision::new(&built.model.object, planar_thickness_m)?;
    let contacts: Vec<SurfacePoint> = built.model.contacts.iter().map(|c| c.surface).collect();
    Ok(m.report_at_contacts(joint_angles, Some(&contacts), &o, &built.pose, tolerance_m))
}

/// Least clearance (m) of swept spheres (hand frame) to the object at `pose`, capped at `limit_m`.
fn volumes_object_clearance(vs: &[SweptSphere], object: &ObjectCollision, pose: &ObjectPose, limit_m: f64) -> f64 {
    let to_object = pose.rotation.transpose();
    let shift = -(to_object * pose.position);
    let mut best = limit_m;
    for v in vs {
        best = best.min(object.clearance(&v.transformed(&to_object, &shift), best));
    }
    best
}

/// Least clearance (m) of a placed finger's object-tested pieces to the object, capped at
/// `limit_m`, under the default [`DistalLinkRule`].
pub fn placed_object_clearance(p: &PlacedFinger, object: &ObjectCollision, pose: &ObjectPose, limit_m: f64) -> f64 {
    p.against_object.iter().fold(limit_m, |best, l| best.min(volumes_object_clearance(l, object, pose, best)))
}

/// Least clearance (m) of a placed finger on `contact` (object frame) to the object, capped at
/// `limit_m`: under [`DistalLinkRule::MayLieOnContactFace`] (when the finger was placed under it
/// and the contact is given) the whole pieces and the fingertip capsules beside the contact face,
/// a capsule starting on or behind the contact plane counting `-radius` (its core enters the
/// object at the fingertip); otherwise [`placed_object_clearance`].
pub fn placed_object_clearance_at(
    p: &PlacedFinger,
    contact: Option<&SurfacePoint>,
    object: &ObjectCollision,
    pose: &ObjectPose,
    limit_m: f64,
) -> f64 {
    let (Some(rule), Some(contact)) = (&p.on_contact_face, contact) else {
        return placed_object_clearance(p, object, pose, limit_m);
    };
    let mut best = rule.whole.iter().fold(limit_m, |best, l| best.min(volumes_object_clearance(l, object, pose, best)));
    let to_object = pose.rotation.transpose();
    let shift = -(to_object * pose.position);
    let plane = (&contact.point, &contact.normal);
    for v in &rule.tip_capsules {
        let v = v.transformed(&to_object, &shift);
        let Core::Segment(start, _) = v.core else { continue };
        if (start - contact.point).dot(&contact.normal) <= 0.0 {
            best = best.min(-v.radius);
        } else {
            best = best.min(object.clearance_beside(&v, Some(plane), best));
        }
    }
    best
}

/// Least clearance (m) between two sets of swept spheres (one frame), with a bounding-ball test
/// first.
fn volumes_clearance(xs: &[SweptSphere], ys: &[SweptSphere]) -> f64 {
    let mut best = f64::INFINITY;
    for x in xs {
        let (cx, rx) = x.bounding_ball();
        for y in ys {
            let (cy, ry) = y.bounding_ball();
            if (cx - cy).norm() - rx - ry >= best {
                continue;
            }
            best = best.min(swept_clearance(x, y));
        }
    }
    best
}

/// Least clearance (m) between two placed fingers, every piece but the pair of first links.
pub fn placed_pair_clearance(a: &PlacedFinger, b: &PlacedFinger) -> f64 {
    let mut best = f64::INFINITY;
    for (j, x) in a.links.iter().enumerate() {
        for (l, y) in b.links.iter().enumerate() {
            if j > 0 || l > 0 {
                best = best.min(volumes_clearance(x, y));
            }
        }
    }
    best
}

#[cfg(test)]
#[path = "collision_tests.rs"]
mod tests;
