//! The hand: fingers as serial chains of revolute joints (eq. (3)).
//!
//! [`FingerModel`] is the constant description of one finger; what is computed at a configuration
//! lives in [`kinematics::FingerKinematics`] and the free functions of [`kinematics`], [`dynamics`]
//! and [`ik`], after Pinocchio's model/data split.
//!
//! Frames: the finger's base frame sits at `base_position` with orientation `base_rotation` in the
//! hand frame. The *end frame* of link `j-1` is link `j-1`'s frame moved by `(length_(j-1), 0, 0)`
//! along its x axis (the base frame itself for `j = 0`). Joint `j`'s frame is that end frame moved
//! by the fixed joint origin (`origin_j`, `origin_rotation_j`, both in the end frame: URDF's
//! `<origin xyz rpy>`), and link `j`'s frame is the joint frame turned by `q_j` about `joint_axis_j`
//! (expressed in the joint frame): `R_j = R_end(j-1) * origin_rotation_j * Rot(joint_axis_j, q_j)`.
//! The fingertip is the last link's end point plus `tip_offset` (last link's frame).
//!
//! The paper's links have identity origins and extend along their x axes (`length`); a URDF's links
//! have `length = 0` and general origins. Both describe the same kind of chain.

pub mod collision;
pub mod dynamics;
pub mod ik;
pub mod kinematics;
pub mod mjcf;
pub mod urdf;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// One link of a finger and the revolute joint that drives it.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkModel {
    /// Name of the joint that drives the link (a URDF joint name, or `<finger>_joint<j>`).
    pub name: String,
    /// Position of the joint frame in the parent link's end frame (see the module doc), m. Zero for
    /// the paper's links.
    pub origin: Vector3<f64>,
    /// Orientation of the joint frame in the parent link's end frame. Identity for the paper's links.
    pub origin_rotation: Matrix3<f64>,
    /// Unit joint axis, expressed in the joint frame (for an identity `origin_rotation`, the parent
    /// link's frame; the base frame for the first link).
    pub joint_axis: Vector3<f64>,
    /// Distance from this joint to the link's end point (the next joint's parent end frame, or the
    /// fingertip) along the link's x axis, m. Zero for URDF links, whose offsets are in `origin`.
    pub length: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the link frame, kg m^2.
    pub inertia: Matrix3<f64>,
    /// Joint limits `(lower, upper)`, rad.
    pub limits: (f64, f64),
    /// Largest joint torque the actuator can apply, N m (URDF `<limit effort>`); `None`: unlimited,
    /// as the paper assumes.
    pub effort_limit: Option<f64>,
}

impl LinkModel {
    /// A uniform thin rod along the link's x axis: mass `line_density * length`, centre of mass at
    /// mid-length, inertia `diag(0, m l^2 / 12, m l^2 / 12)` about it. `line_density` in kg/m
    /// (the paper's 10 g/cm is 1.0 kg/m).
    pub fn uniform_rod(length: f64, line_density: f64, joint_axis: Vector3<f64>, limits: (f64, f64)) -> Self {
        let mass = line_density * length;
        let i = mass * length * length / 12.0;
        LinkModel {
            name: String::new(),
            origin: Vector3::zeros(),
            origin_rotation: Matrix3::identity(),
            joint_axis,
            length,
            mass,
            com: Vector3::new(0.5 * length, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.0, i, i)),
            limits,
            effort_limit: None,
        }
    }
}

/// Which inverse-kinematics branch a finger takes: the sign of its last joint's angle (for a
/// 2-link planar finger, the two elbow postures that reach the same point), or either.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElbowBranch {
    /// Last joint angle in `[0, pi]`.
    Positive,
    /// Last joint angle in `[-pi, 0]`.
    Negative,
    /// Either sign: the solution within the joint limits nearest to their middle
    /// ([`ik::SOLUTION_RULE`] over both branches). It means the same posture on every finger
    /// whatever the signs of their joint axes, where `positive` on a finger whose last axis is
    /// reversed is the other posture. Not for the planar planner, whose closed form takes one
    /// branch.
    Auto,
}

/// The most joints (links) of one finger. A finger's inverse kinematics, Jacobians and dynamics
/// grow with its joints, faster than linearly; real fingers have two to five.
pub const MAX_FINGER_JOINTS: usize = 16;

/// One finger: a serial chain of revolute joints fixed to the hand at its base.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerModel {
    /// A name for reports.
    pub name: String,
    /// Position of the first joint in the hand frame, m.
    pub base_position: Vector3<f64>,
    /// Orientation of the base frame in the hand frame.
    pub base_rotation: Matrix3<f64>,
    /// Links from the base outwards; the fingertip is the end of the last one plus `tip_offset`.
    pub links: Vec<LinkModel>,
    /// Inverse-kinematics branch.
    pub elbow: ElbowBranch,
    /// The fingertip point beyond the last link's end point, in the last link's frame, m. Zero for
    /// the paper's fingers.
    pub tip_offset: Vector3<f64>,
    /// Radius of the fingertip sphere centred at the tip point, m; 0 for a point fingertip (the
    /// paper's). With a radius the contact is where the sphere touches the object, a point fixed
    /// in the fingertip (no rolling).
    pub tip_radius: f64,
    /// Given joint angles at the nominal grasp, rad (dim dof), instead of inverse kinematics: the
    /// fingertip's contact point must then lie on the contact (within 1e-6 m), and for a redundant
    /// finger they are the rest posture of the posture rule (`ik::nearest_posture`). `None`: by
    /// inverse kinematics (the paper's).
    pub joint_angles: Option<Vec<f64>>,
}

impl FingerModel {
    /// A finger of the paper's kind: a point fingertip at the end of the last link. Unnamed joints
    /// get the names `<name>_joint<j>`.
    pub fn new(
        name: impl Into<String>,
        base_position: Vector3<f64>,
        base_rotation: Matrix3<f64>,
        mut links: Vec<LinkModel>,
        elbow: ElbowBranch,
    ) -> Self {
        let name = name.into();
        for (j, l) in links.iter_mut().enumerate() {
            if l.name.is_empty() {
                l.name = format!("{name}_joint{j}");
            }
        }
        FingerModel {
            name,
            base_position,
            base_rotation,
            links,
            elbow,
            tip_offset: Vector3::zeros(),
            tip_radius: 0.0,
            joint_angles: None,
        }
    }

    /// Whether every joint origin is the identity and the tip has no offset: the chain of links
    /// along their x axes that the paper's closed forms (planar inverse kinematics, the planner's
    /// kernel) assume.
    pub fn is_serial_along_x(&self) -> bool {
        self.tip_offset == Vector3::zeros()
            && self.links.iter().all(|l| l.origin == Vector3::zeros() && l.origin_rotation == Matrix3::identity())
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.links.len()
    }
}

/// A hand: fingers mounted on a fixed palm (the hand frame).
#[derive(Debug, Clone, PartialEq)]
pub struct HandModel {
    /// The fingers, in contact order: finger `i` touches contact `i`.
    pub fingers: Vec<FingerModel>,
}

impl HandModel {
    /// Total number of joints.
    pub fn dof(&self) -> usize {
        self.fingers.iter().map(FingerModel::dof).sum()
    }
}
