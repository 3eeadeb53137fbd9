//! Collision geometry of a hand: primitives fixed in the finger links' frames and in the palm.
//!
//! Constant (part of the hand's description, computed once); where the links are at a
//! configuration comes from [`crate::hand::kinematics::forward_kinematics`]: a primitive of link
//! `j` given in link `j`'s frame is at `joint_origins[j] + link_rotations[j] * x` in the hand
//! frame. Palm primitives are fixed in the hand frame.
//!
//! Sources, recorded per link in [`LinkGeometrySource`]:
//! - a URDF link's `<collision>` primitives (box, cylinder, capsule, sphere), those of every link
//!   rigidly attached to it folded in ([`crate::hand::urdf::UrdfTree::collision_geometry`]);
//! - a URDF `<collision><mesh>`: the mesh files are not among the built-in assets, so the link is
//!   approximated by a capsule along its kinematic segment (joint to next joint, or to the
//!   fingertip) of radius [`CollisionOptions::mesh_link_radius_m`];
//! - a chain-built finger (the paper's links, or a URDF link without `<collision>`): a capsule
//!   along the segment of radius [`CollisionOptions::link_radius_m`] (the planar planner's
//!   `link_radius`, 4 mm by default).
//!
//! The fingertip sphere (`tip_radius > 0`) is a primitive of the last link, flagged
//! [`FingerCollision::tip_sphere`]: it touches the object at the contact by construction.

use nalgebra::{Matrix3, Vector3};

use crate::hand::kinematics::FingerKinematics;
use crate::hand::{FingerModel, HandModel};

/// One collision primitive in a body frame (a link's or the hand's), m.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionPrimitive {
    /// A ball of `radius` about `center`.
    Sphere {
        /// Centre, m.
        center: Vector3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// The points within `radius` of the segment `a`-`b` (URDF capsules, cylinders, link segments).
    Capsule {
        /// One end of the axis segment, m.
        a: Vector3<f64>,
        /// The other end, m.
        b: Vector3<f64>,
        /// Radius, m.
        radius: f64,
    },
    /// An oriented box: centre, axes (columns of `rotation`) and half edge lengths, m.
    Box {
        /// Centre, m.
        center: Vector3<f64>,
        /// Box axes as the columns, in the body frame.
        rotation: Matrix3<f64>,
        /// Half edge lengths along the box axes, m.
        half_extents: Vector3<f64>,
    },
}

impl CollisionPrimitive {
    /// The primitive moved by the rigid transform `x -> rotation x + translation`.
    pub fn transformed(&self, rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> CollisionPrimitive {
        match self {
            CollisionPrimitive::Sphere { center, radius } => {
                CollisionPrimitive::Sphere { center: rotation * center + translation, radius: *radius }
            }
            CollisionPrimitive::Capsule { a, b, radius } => CollisionPrimitive::Capsule {
                a: rotation * a + translation,
                b: rotation * b + translation,
                radius: *radius,
            },
            CollisionPrimitive::Box { center, rotation: r, half_extents } => CollisionPrimitive::Box {
                center: rotation * center + translation,
                rotation: rotation * r,
                half_extents: *half_extents,
            },
        }
    }
}

/// Where a link's collision geometry comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkGeometrySource {
    /// The URDF's `<collision>` primitives.
    UrdfPrimitives,
    /// A URDF `<collision><mesh>` (file not available): a capsule along the link segment of
    /// [`CollisionOptions::mesh_link_radius_m`] (plus the link's primitives, if any).
    MeshAsSegmentCapsule,
    /// No collision element (a chain-built link, or a URDF link without `<collision>`): a capsule
    /// along the link segment of [`CollisionOptions::link_radius_m`].
    SegmentCapsule,
}

/// The collision geometry of one link, in its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkCollision {
    /// The primitives, link frame, m.
    pub primitives: Vec<CollisionPrimitive>,
    /// Where they come from.
    pub source: LinkGeometrySource,
}

/// The collision geometry of one finger.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerCollision {
    /// Per link (dim dof), link frame.
    pub links: Vec<LinkCollision>,
    /// The fingertip sphere, last link's frame (centre at the fingertip point, radius
    /// `tip_radius`); `None` for a point fingertip. Kept apart from `links` because it touches the
    /// object at the contact by construction.
    pub tip_sphere: Option<CollisionPrimitive>,
}

/// The collision geometry of a hand: fingers in contact order and the palm.
#[derive(Debug, Clone, PartialEq)]
pub struct HandCollisionGeometry {
    /// Per finger, in the order of [`HandModel::fingers`].
    pub fingers: Vec<FingerCollision>,
    /// The palm's primitives, hand frame, m (the URDF root link's and its fixed links'; none for a
    /// chain-built hand).
    pub palm: Vec<CollisionPrimitive>,
}

/// Radius of the capsule of a link without collision geometry, m: the paper's planar planner's
/// link radius (4 mm).
pub const DEFAULT_LINK_RADIUS_M: f64 = 0.004;

/// Radii of the capsules that stand in for missing geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionOptions {
    /// Radius of a link without collision geometry, m (the planar planner's `link_radius`).
    pub link_radius_m: f64,
    /// Radius of a link whose collision geometry is a mesh, m; `None`: the finger's fingertip
    /// radius when it has one (a TriFinger's lower link is about as thick as its 10 mm tip), else
    /// `link_radius_m`.
    pub mesh_link_radius_m: Option<f64>,
}

impl Default for CollisionOptions {
    fn default() -> Self {
        CollisionOptions { link_radius_m: DEFAULT_LINK_RADIUS_M, mesh_link_radius_m: None }
    }
}

impl CollisionOptions {
    /// The capsule radius of a meshed link of `finger`, m.
    pub fn mesh_radius_for(&self, finger: &FingerModel) -> f64 {
        self.mesh_link_radius_m.unwrap_or(if finger.tip_radius > 0.0 { finger.tip_radius } else { self.link_radius_m })
    }
}

/// The end of link `j`'s kinematic segment in its own frame: the next joint's position, or the
/// fingertip for the last link, m.
pub fn link_segment_end(finger: &FingerModel, j: usize) -> Vector3<f64> {
    let end = Vector3::new(finger.links.get(j).map_or(0.0, |l| l.length), 0.0, 0.0);
    match finger.links.get(j + 1) {
        Some(next) => end + next.origin,
        None => end + finger.tip_offset,
    }
}

/// The capsule along link `j`'s segment, link frame.
pub fn segment_capsule(finger: &FingerModel, j: usize, radius: f64) -> CollisionPrimitive {
    CollisionPrimitive::Capsule { a: Vector3::zeros(), b: link_segment_end(finger, j), radius }
}

/// The fingertip sphere of `finger` in its last link's frame, if it has a radius.
pub fn tip_sphere(finger: &FingerModel) -> Option<CollisionPrimitive> {
    let last = finger.links.len().checked_sub(1)?;
    (finger.tip_radius > 0.0)
        .then(|| CollisionPrimitive::Sphere { center: link_segment_end(finger, last), radius: finger.tip_radius })
}

impl HandCollisionGeometry {
    /// Capsules along every link segment of radius `options.link_radius_m`, fingertip spheres, no
    /// palm: the geometry of a chain-built hand.
    pub fn segment_capsules(hand: &HandModel, options: &CollisionOptions) -> Self {
        let fingers = hand
            .fingers
            .iter()
            .map(|f| FingerCollision {
                links: (0..f.dof())
                    .map(|j| LinkCollision {
                        primitives: vec![segment_capsule(f, j, options.link_radius_m)],
                        source: LinkGeometrySource::SegmentCapsule,
                    })
                    .collect(),
                tip_sphere: tip_sphere(f),
            })
            .collect();
        HandCollisionGeometry { fingers, palm: Vec::new() }
    }
}

/// The primitive `p` of link `j` (link frame) in the hand frame at the kinematic state `kin`.
pub fn primitive_in_hand(kin: &FingerKinematics, j: usize, p: &CollisionPrimitive) -> CollisionPrimitive {
    p.transformed(&kin.link_rotations[j], &kin.joint_origins[j])
}

/// Whether the primitive `p` lies inside the sphere `sphere` (both in one frame; 1 nm slack).
pub fn inside_sphere(p: &CollisionPrimitive, sphere: &CollisionPrimitive) -> bool {
    let CollisionPrimitive::Sphere { center, radius } = sphere else { return false };
    let reach = |x: &Vector3<f64>, r: f64| (x - center).norm() + r <= radius + 1e-9;
    match p {
        CollisionPrimitive::Sphere { center: c, radius: r } => reach(c, *r),
        CollisionPrimitive::Capsule { a, b, radius: r } => reach(a, *r) && reach(b, *r),
        CollisionPrimitive::Box { center: c, rotation, half_extents: h } => (0..8).all(|k| {
            let s = Vector3::new(
                if k & 1 == 0 { -h.x } else { h.x },
                if k & 2 == 0 { -h.y } else { h.y },
                if k & 4 == 0 { -h.z } else { h.z },
            );
            reach(&(c + rotation * s), 0.0)
        }),
    }
}
