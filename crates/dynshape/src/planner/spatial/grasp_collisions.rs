//! The collision stage of the 3-D planner: a candidate's grasp fingers, placed as
//! `analyze` places them, against the object, each other and the palm, and the palm against the
//! object ([`crate::collision`]'s signed clearances, m).
//!
//! Built once per plan: the hand's [`HandCollisionModel`] (every finger of the hand) and the
//! object's [`ObjectCollision`]. Cached, because a candidate's tests split by what they depend on:
//! - per (pose, finger, contact): the finger's joint angles, its links placed, and its clearances
//!   to the object (fingertip exempt), to itself (non-adjacent links) and to the palm;
//! - per pose: the palm's clearance to the object;
//! - per candidate (not cached): the clearances between its fingers.
//!
//! The fingers of the hand that take no part in the grasp are not tested: as in `analyze` of the
//! grasp's overrides (`grasp.fingers`), the hand then holds only the grasping fingers.
//!
//! The last links are tested under `plan.distal_link` ([`DistalLinkRule`]): the candidate's
//! contact (object frame) gives the contact face the planar planner's rule exempts.
//!
//! A clearance below `-margin` is a collision. The caches fill per batch of candidates, in
//! parallel, before the batch's verdicts: the verdicts do not depend on the thread count.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::search::Candidate;
use crate::collision::{
    DistalLinkRule, GraspClearance, HandCollisionModel, ObjectCollision, PlacedFinger, placed_object_clearance_at,
    placed_pair_clearance,
};
use crate::error::Error;
use crate::hand::collision::HandCollisionGeometry;
use crate::hand::ik::{inverse_kinematics, nearest_posture, rest_posture};
use crate::system::{ObjectPose, SystemModel};

/// What touches what in a grasp's least clearance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Body {
    Finger(usize),
    Palm,
    Object,
}

/// One finger on one contact at one pose.
#[derive(Debug, Clone)]
struct FingerEntry {
    /// `None`: the placement failed (cannot happen after the finger tests; counted a collision).
    placed: Option<PlacedFinger>,
    /// Least of the object, self and palm clearances, m, and the other body.
    least: (f64, Body),
}

/// The collision stage of one plan: models built once, the caches.
pub struct PlanCollisions<'a> {
    model: &'a SystemModel,
    hand: HandCollisionModel,
    object: ObjectCollision,
    margin_m: f64,
    fingers: BTreeMap<(u32, u32, u32), FingerEntry>,
    palm_object: BTreeMap<u32, f64>,
}

/// The joint angles (rad) at which `analyze` ([`crate::system::configuration::configure`]) places
/// finger `i` of `model` on the candidate `c` at `pose`: the sphere's centre at `c + r n`, square
/// fingers by inverse kinematics, redundant ones by the posture rule (as
/// [`super::search::finger_stage`]).
pub fn placement_angles(model: &SystemModel, i: usize, c: &Candidate, pose: &ObjectPose) -> Option<Vec<f64>> {
    let finger = &model.hand.fingers[i];
    let r = &model.restriction;
    let point = pose.transform_point(&c.surface.point);
    let normal = pose.rotation * c.surface.normal;
    let centre = if finger.tip_radius > 0.0 { point + finger.tip_radius * normal } else { point };
    let solved = if finger.dof() == r.point_dim() {
        inverse_kinematics(finger, i, &centre, None)
    } else {
        nearest_posture(finger, i, &r.point_basis, &centre, &rest_posture(finger, None))
    };
    solved.ok().map(|s| s.q)
}

impl<'a> PlanCollisions<'a> {
    /// The stage for `model` (the whole hand) with the hand's collision `geometry` (e.g.
    /// the scenario's), the accepted penetration `margin_m`
    /// (m) and the rule of the last links against the object (`plan.distal_link`).
    ///
    /// # Errors
    /// A geometry that does not match the hand, or an object surface the mesh checks refuse.
    pub fn new(
        model: &'a SystemModel,
        geometry: &HandCollisionGeometry,
        margin_m: f64,
        distal_link: DistalLinkRule,
    ) -> Result<Self, Error> {
        Ok(PlanCollisions {
            model,
            hand: HandCollisionModel::new(&model.hand, geometry)?.with_distal_link(distal_link),
            object: ObjectCollision::new(&model.object, 0.0)?,
            margin_m,
            fingers: BTreeMap::new(),
            palm_object: BTreeMap::new(),
        })
    }

    /// Fill the caches for `needs`: (pose index, pose, finger, candidate index), in parallel.
    pub fn prepare(&mut self, needs: &[(u32, ObjectPose, u32, u32)], candidates: &[Candidate]) {
        let mut fresh: Vec<&(u32, ObjectPose, u32, u32)> =
            needs.iter().filter(|(p, _, f, k)| !self.fingers.contains_key(&(*p, *f, *k))).collect();
        fresh.sort_by_key(|(p, _, f, k)| (*p, *f, *k));
        fresh.dedup_by_key(|(p, _, f, k)| (*p, *f, *k));
        let this = &*self;
        let entries: Vec<((u32, u32, u32), FingerEntry)> = fresh
            .par_iter()
            .map(|(p, pose, f, k)| ((*p, *f, *k), this.finger_entry(*f as usize, &candidates[*k as usize], pose)))
            .collect();
        let mut poses: Vec<(u32, ObjectPose)> =
            needs.iter().filter(|(p, ..)| !self.palm_object.contains_key(p)).map(|(p, pose, ..)| (*p, *pose)).collect();
        poses.sort_by_key(|(p, _)| *p);
        poses.dedup_by_key(|(p, _)| *p);
        let palms: Vec<(u32, f64)> =
            poses.par_iter().map(|(p, pose)| (*p, this.hand.palm_object_clearance(&this.object, pose))).collect();
        self.fingers.extend(entries);
        self.palm_object.extend(palms);
    }

    fn finger_entry(&self, f: usize, c: &Candidate, pose: &ObjectPose) -> FingerEntry {
        let Some(q) = placement_angles(self.model, f, c, pose) else {
            return FingerEntry { placed: None, least: (f64::NEG_INFINITY, Body::Object) };
        };
        let placed = self.hand.place(f, &q);
        let mut least =
            (placed_object_clearance_at(&placed, Some(&c.surface), &self.object, pose, f64::INFINITY), Body::Object);
        for (value, body) in
            [(self.hand.self_clearance(f, &q), Body::Finger(f)), (self.hand.palm_clearance(f, &q), Body::Palm)]
        {
            if value < least.0 {
                least = (value, body);
            }
        }
        FingerEntry { placed: Some(placed), least }
    }

    /// The least clearance of the grasp of `fingers` (model indices) on `contacts` (candidate
    /// indices, one per finger) at pose `pose` (index): the caches must hold them
    /// ([`PlanCollisions::prepare`]). `None` without any pair of bodies to test.
    ///
    /// # Panics
    /// If [`PlanCollisions::prepare`] was not given this grasp (a bug of the caller).
    pub fn grasp(&self, pose: u32, fingers: &[usize], contacts: &[u32]) -> Option<GraspClearance> {
        let entries: Vec<&FingerEntry> =
            fingers.iter().zip(contacts).map(|(&f, &k)| &self.fingers[&(pose, f as u32, k)]).collect();
        self.least(self.palm_object[&pose], fingers, &entries)
    }

    /// [`PlanCollisions::grasp`] of any grasp, uncached: the fingers `fingers` (model indices) on
    /// the contacts `contacts` (one per finger, anywhere on the surface) with the object at
    /// `pose` (the continuous refinement's trial points).
    pub fn grasp_at(&self, pose: &ObjectPose, fingers: &[usize], contacts: &[&Candidate]) -> Option<GraspClearance> {
        let entries: Vec<FingerEntry> =
            fingers.iter().zip(contacts).map(|(&f, c)| self.finger_entry(f, c, pose)).collect();
        let refs: Vec<&FingerEntry> = entries.iter().collect();
        self.least(self.hand.palm_object_clearance(&self.object, pose), fingers, &refs)
    }

    /// The least clearance of a grasp from its palm-object clearance (m) and its finger entries.
    fn least(&self, palm_object: f64, fingers: &[usize], entries: &[&FingerEntry]) -> Option<GraspClearance> {
        let mut least: Option<(f64, Body, Body)> = None;
        let mut take = |v: f64, a: Body, b: Body| {
            if (v.is_finite() || v == f64::NEG_INFINITY) && least.is_none_or(|(l, ..)| v < l) {
                least = Some((v, a, b));
            }
        };
        take(palm_object, Body::Palm, Body::Object);
        for (&f, e) in fingers.iter().zip(entries) {
            take(e.least.0, Body::Finger(f), e.least.1);
        }
        for (a, (&fa, ea)) in fingers.iter().zip(entries).enumerate() {
            for (&fb, eb) in fingers.iter().zip(entries).skip(a + 1) {
                if let (Some(pa), Some(pb)) = (&ea.placed, &eb.placed) {
                    take(placed_pair_clearance(pa, pb), Body::Finger(fa), Body::Finger(fb));
                }
            }
        }
        let name = |b: Body| match b {
            Body::Finger(f) => self.model.hand.fingers[f].name.clone(),
            Body::Palm => "palm".to_string(),
            Body::Object => "object".to_string(),
        };
        least.map(|(v, a, b)| GraspClearance {
            min_clearance_m: v,
            between: [name(a), name(b)],
            colliding: v < -self.margin_m,
            margin_m: self.margin_m,
        })
    }
}
