//! The constant collision model of a hand ([`HandCollisionModel`]): its links' swept spheres,
//! placed at joint angles and tested against the object, each other and the palm.

use super::distance::{Core, SweptSphere, swept_clearance};
use super::object::ObjectCollision;
use super::report::CollisionReport;
use crate::error::Error;
use crate::hand::HandModel;
use crate::hand::collision::{HandCollisionGeometry, LinkGeometrySource};
use crate::hand::kinematics::forward_kinematics;
use crate::object::SurfacePoint;
use crate::system::ObjectPose;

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
    /// The planar planner's rule ([`crate::collision::planar`]) in 3-D: the capsule may lie on
    /// the contact's own face (the fingertip pad pressed on it, at most its radius deep), but must
    /// keep its clearance from every other triangle of the mesh, and its start (the last joint)
    /// must lie strictly on the outer side of the contact's plane. The *own face* is every
    /// triangle in the contact's plane with the contact's outward normal (within
    /// [`super::CONTACT_FACE_TOLERANCE_M`]).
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
