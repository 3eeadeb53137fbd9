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
    /// Index (0 = x, 1 = y, 2 = z) of the task-frame axis that needs precision. With a
    /// [`TaskFrame::precision_plane`] it is the plane's first axis (so that single-axis users, the
    /// planar planner and the 2-D figures, still see an axis of the plane); the criterion then uses
    /// the plane.
    pub precision_axis: usize,
    /// Two task-frame axes spanning a precision *plane* (a peg inserted along its axis needs
    /// precision in the two lateral directions), or `None` for the single precision axis.
    pub precision_plane: Option<[usize; 2]>,
    /// Largest accepted principal angle between the precision subspace and the span of the
    /// corresponding smallest left singular vectors of `N` (eq. (12)), degrees. The paper's
    /// planner uses 5.
    pub angle_tolerance_deg: f64,
    /// What the output `y = C x` of eq. (10) measures.
    pub output: TaskOutput,
    /// The clearance the task point's error must stay within, m: radial for a precision plane,
    /// the half-width for an axis (the success probability of the accuracy analysis); `None`:
    /// not given.
    pub clearance_m: Option<f64>,
    /// The probability whose clearance is reported, in (0, 1).
    pub target_probability: f64,
}

/// Default probability whose clearance is reported (`task.target_probability`).
pub const DEFAULT_TARGET_PROBABILITY: f64 = 0.99;

/// Default of [`TaskFrame::angle_tolerance_deg`], degrees (the paper's planner, Section IV).
pub const DEFAULT_ANGLE_TOLERANCE_DEG: f64 = 5.0;

impl TaskFrame {
    /// A task frame with the paper's criterion and output: precision along `precision_axis`,
    /// tolerance [`DEFAULT_ANGLE_TOLERANCE_DEG`], position output.
    pub fn with_axis(point: Vector3<f64>, rotation: Matrix3<f64>, precision_axis: usize) -> Self {
        TaskFrame {
            point,
            rotation,
            precision_axis,
            precision_plane: None,
            angle_tolerance_deg: DEFAULT_ANGLE_TOLERANCE_DEG,
            output: TaskOutput::Position,
            clearance_m: None,
            target_probability: DEFAULT_TARGET_PROBABILITY,
        }
    }

    /// The task-frame axes (indices) spanning the precision subspace: one axis or two for a plane.
    pub fn precision_axes(&self) -> Vec<usize> {
        match self.precision_plane {
            Some(p) => p.to_vec(),
            None => vec![self.precision_axis],
        }
    }
}

/// The output of the linear model (eq. (10)): what "task accuracy" measures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TaskOutput {
    /// The task point's displacement, m (the paper): `d` rows (2 planar, 3 spatial).
    #[default]
    Position,
    /// Beyond the paper (its future work): `[dp; L dtheta]`, the task point's displacement (m) and
    /// the task frame's small rotation (rad, hand frame) times a characteristic length `L` (m), so
    /// that both blocks are lengths and commensurable. 6 rows in space, 3 in a plane
    /// (`[dx, dy, L dphi]`). A rotation `dtheta` weighs like a displacement `L dtheta` (the motion
    /// it gives a point at distance `L`).
    Pose {
        /// `L`, m (> 0).
        characteristic_length_m: f64,
    },
}

impl TaskOutput {
    /// The characteristic length `L` (m), `None` for the position output.
    pub fn characteristic_length_m(&self) -> Option<f64> {
        match self {
            TaskOutput::Position => None,
            TaskOutput::Pose { characteristic_length_m } => Some(*characteristic_length_m),
        }
    }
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
