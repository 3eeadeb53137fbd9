//! The hand: fingers as serial chains of revolute joints (eq. (3)).
//!
//! [`FingerModel`] is the constant description of one finger; what is computed at a configuration
//! lives in [`kinematics::FingerKinematics`] and the free functions of [`kinematics`], [`dynamics`]
//! and [`ik`], after Pinocchio's model/data split.
//!
//! Frames: the finger's base frame sits at `base_position` with orientation `base_rotation` in the
//! hand frame. Link `j`'s frame has its origin at joint `j` and the orientation
//! `R_j = R_(j-1) * Rot(joint_axis_j, q_j)` (`R_(-1)` = the base rotation), where `joint_axis_j` is
//! expressed in the frame of link `j-1` (the base frame for the first link). Link `j` extends along
//! its own x axis: joint `j+1`, or the fingertip for the last link, sits at `(length_j, 0, 0)` in
//! link `j`'s frame.

pub mod dynamics;
pub mod ik;
pub mod kinematics;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// One link of a finger and the revolute joint that drives it.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkModel {
    /// Unit joint axis, expressed in the parent link's frame (the base frame for the first link).
    pub joint_axis: Vector3<f64>,
    /// Distance from this joint to the next joint (or the fingertip) along the link's x axis, m.
    pub length: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the link frame, kg m^2.
    pub inertia: Matrix3<f64>,
    /// Joint limits `(lower, upper)`, rad.
    pub limits: (f64, f64),
}

impl LinkModel {
    /// A uniform thin rod along the link's x axis: mass `line_density * length`, centre of mass at
    /// mid-length, inertia `diag(0, m l^2 / 12, m l^2 / 12)` about it. `line_density` in kg/m
    /// (the paper's 10 g/cm is 1.0 kg/m).
    pub fn uniform_rod(length: f64, line_density: f64, joint_axis: Vector3<f64>, limits: (f64, f64)) -> Self {
        let mass = line_density * length;
        let i = mass * length * length / 12.0;
        LinkModel {
            joint_axis,
            length,
            mass,
            com: Vector3::new(0.5 * length, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.0, i, i)),
            limits,
        }
    }
}

/// Which inverse-kinematics branch a finger takes: the sign of its last joint's angle (for a
/// 2-link planar finger, the two elbow postures that reach the same point).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElbowBranch {
    /// Last joint angle in `[0, pi]`.
    Positive,
    /// Last joint angle in `[-pi, 0]`.
    Negative,
}

/// One finger: a serial chain of revolute joints fixed to the hand at its base.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerModel {
    /// A name for reports.
    pub name: String,
    /// Position of the first joint in the hand frame, m.
    pub base_position: Vector3<f64>,
    /// Orientation of the base frame in the hand frame.
    pub base_rotation: Matrix3<f64>,
    /// Links from the base outwards; the fingertip is the end of the last one.
    pub links: Vec<LinkModel>,
    /// Inverse-kinematics branch.
    pub elbow: ElbowBranch,
}

impl FingerModel {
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
