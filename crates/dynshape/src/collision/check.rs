//! The collision test of an analysed grasp, resolved once: the hand's and the object's collision
//! models and the accepted penetration.

use std::sync::Arc;

use super::hand::{DistalLinkRule, HandCollisionModel};
use super::object::ObjectCollision;
use super::report::CollisionReport;
use crate::error::Error;
use crate::hand::collision::HandCollisionGeometry;
use crate::object::SurfacePoint;
use crate::system::{ObjectPose, SystemModel};

/// Thickness of the prism a planar object is tested as, m: the links of a planar hand lie in the
/// object's plane, where the clearances do not depend on it (only a depth inside is capped at
/// half of it).
pub const PLANAR_COLLISION_THICKNESS_M: f64 = 1.0;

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

/// Default least clearance between bodies not in contact, m (`analysis.min_clearance_m`,
/// `plan.min_clearance_m`): 1 mm. A chosen value: above the fingers' joint backlash and a
/// scanned mesh's noise, below the gaps of most built-in hands' nominal grasps.
pub const DEFAULT_MIN_CLEARANCE_M: f64 = 0.001;

/// The validated least clearance of field `field`, m (default [`DEFAULT_MIN_CLEARANCE_M`]):
/// finite, in `[0, MAX_COLLISION_MARGIN_M]`.
///
/// # Errors
/// A clearance out of range, naming `field`.
pub fn min_clearance_m(clearance: Option<f64>, field: &str) -> Result<f64, Error> {
    let m = clearance.unwrap_or(DEFAULT_MIN_CLEARANCE_M);
    if m.is_finite() && (0.0..=MAX_COLLISION_MARGIN_M).contains(&m) {
        Ok(m)
    } else {
        Err(Error::invalid(
            field,
            format!("must lie in [0, {MAX_COLLISION_MARGIN_M}] m, got {m}"),
            "give the gap to keep between bodies not in contact, in m (e.g. 0.001; 0 keeps none)",
        ))
    }
}

/// The collision test of an analysed grasp, resolved: the hand's and the object's collision
/// models and the accepted penetration (`analysis.check_collisions`, `analysis.collision_margin`,
/// `analysis.distal_link`).
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionSettings {
    /// The hand's collision model, its last links under the rule of `analysis.distal_link`.
    pub hand: Arc<HandCollisionModel>,
    /// The object's collision surface (a planar object as the prism of
    /// [`PLANAR_COLLISION_THICKNESS_M`]).
    pub object: Arc<ObjectCollision>,
    /// The accepted penetration, m: a clearance below `-margin_m` is a collision.
    pub margin_m: f64,
}

impl CollisionSettings {
    /// The settings of `model`'s grasp with the hand's collision `geometry` (one entry per finger
    /// and link of `model.hand`), the accepted penetration `margin_m` (m) and the rule of the last
    /// links against the object.
    ///
    /// # Errors
    /// A geometry that does not match the hand, or an object surface the mesh checks refuse.
    pub fn new(
        model: &SystemModel,
        geometry: &HandCollisionGeometry,
        margin_m: f64,
        distal_link: DistalLinkRule,
    ) -> Result<Self, Error> {
        Ok(CollisionSettings {
            hand: Arc::new(HandCollisionModel::new(&model.hand, geometry)?.with_distal_link(distal_link)),
            object: Arc::new(ObjectCollision::new(&model.object, PLANAR_COLLISION_THICKNESS_M)?),
            margin_m,
        })
    }

    /// Every collision test of `model`'s grasp with the object at `pose` and the fingers at
    /// `joint_angles` (rad, per finger): the last links tested at `model.contacts` (one per
    /// finger).
    pub fn report(&self, model: &SystemModel, pose: &ObjectPose, joint_angles: &[Vec<f64>]) -> CollisionReport {
        let contacts: Vec<SurfacePoint> = model.contacts.iter().map(|c| c.surface).collect();
        self.hand.report_at_contacts(joint_angles, Some(&contacts), &self.object, pose, self.margin_m)
    }
}
