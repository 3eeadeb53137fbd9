//! The whole manipulation system: hand, object and contacts together (eqs. (1)-(7)).
//!
//! [`SystemModel`] is the constant description. [`configuration::configure`] places the fingers on
//! the contacts for an object pose (inverse kinematics), [`whole_system::whole_system`] computes the
//! matrices of eq. (7) there, and [`equilibrium::equilibrium`] the joint torques that hold the
//! nominal internal force at rest.

pub mod configuration;
pub mod equilibrium;
pub mod whole_system;

use nalgebra::{Matrix3, Vector3};

use crate::grasp::grip::InternalForceRule;
use crate::hand::HandModel;
use crate::object::{ObjectModel, SurfacePoint};
use crate::space::Restriction;

/// A point contact with friction, fixed on the object's surface (the fingertip does not roll or
/// slide).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactModel {
    /// Where on the surface, object frame.
    pub surface: SurfacePoint,
    /// Coulomb friction coefficient (eq. (8)).
    pub mu: f64,
}

/// The task frame fixed on the object (a peg tip, a tool tip).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskFrame {
    /// Origin (the task point), object frame, m.
    pub point: Vector3<f64>,
    /// Orientation of the task frame in the object frame.
    pub rotation: Matrix3<f64>,
    /// Index (0 = x, 1 = y, 2 = z) of the task-frame axis that needs precision.
    pub precision_axis: usize,
}

/// Pose of the object frame (at the centre of mass) in the hand frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectPose {
    /// Centre of mass, m.
    pub position: Vector3<f64>,
    /// Orientation.
    pub rotation: Matrix3<f64>,
}

impl ObjectPose {
    /// The pose moved by the small displacement `[dp; dtheta]` (m, rad, hand frame): the
    /// coordinates in which the linearised model of eq. (9) is written.
    pub fn displaced(&self, dp: &Vector3<f64>, dtheta: &Vector3<f64>) -> Self {
        ObjectPose { position: self.position + dp, rotation: crate::rotation::exp_so3(dtheta) * self.rotation }
    }

    /// A point of the object frame, in the hand frame.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.position + self.rotation * p
    }
}

/// How the linearisation treats the internal force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessModel {
    /// The paper's `G = d g_sys / d x_O` only (gravity through the configuration).
    #[default]
    Paper,
    /// Also the geometric stiffness of the internal force: with the joint torques held, moving the
    /// object turns `J` and `E` and leaves a first-order torque imbalance. This is what the
    /// nonlinear simulation contains.
    WithInternalForce,
}

/// The constant description of a manipulation system.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemModel {
    /// The hand; finger `i` touches contact `i`.
    pub hand: HandModel,
    /// The grasped object.
    pub object: ObjectModel,
    /// The contacts, one per finger.
    pub contacts: Vec<ContactModel>,
    /// The task frame on the object.
    pub task: TaskFrame,
    /// Which motions and forces the analysis keeps (planar or spatial).
    pub restriction: Restriction,
    /// Gravitational acceleration in the hand frame, m/s^2 (the paper's examples: zero in a
    /// horizontal plane).
    pub gravity: Vector3<f64>,
    /// Nominal squeeze between every contact pair, N (the paper's `f_I = 10 N`).
    pub internal_force_n: f64,
    /// How the internal force at rest is chosen: the paper's pairwise squeeze of
    /// `internal_force_n` (default), or the largest friction margin for a grip force
    /// ([`crate::grasp::grip`]).
    pub internal_force_rule: InternalForceRule,
}

#[cfg(test)]
mod tests;
