//! Collision geometry and distance queries of a hand and an object: the hand's links with the object, with the other fingers, with the palm,
//! and of the palm with the object, as signed clearances, m.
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
//!   planar planner's rule, [`crate::collision::planar`], in 3-D; see the enum);
//! - adjacent links of one finger, against each other; the first link of every finger against
//!   the palm (they share a joint), and the first links of two fingers against each other: they
//!   are mounted on the palm side by side, and a URDF's finger bases may meet at a hub (the
//!   TriFinger's three base joints are one point on its centre axis, which the segment capsules
//!   standing in for its meshes would join).
//!
//! Frames: finger link poses in the hand frame from [`forward_kinematics`]; the object frame from
//! the [`ObjectPose`] (`x_hand = R x_object + p`). A per (pose, finger, joint angles) object test
//! depends on nothing else, so a planner may cache it.
//!
//! The module takes model types only (a [`crate::hand::HandModel`] with its
//! [`HandCollisionGeometry`], an [`crate::object::ObjectModel`], an
//! [`crate::system::ObjectPose`]): the analysis ([`crate::analysis`]) and the planners use it
//! alike. [`planar`] holds the planar planner's closed forms in the plane.

pub mod check;
pub mod distance;
pub mod hand;
pub mod object;
pub mod planar;
pub mod report;

pub use crate::hand::collision::HandCollisionGeometry;
pub use check::*;
pub use distance::*;
pub use hand::*;
pub use object::*;
pub use report::*;

#[cfg(test)]
mod tests;
