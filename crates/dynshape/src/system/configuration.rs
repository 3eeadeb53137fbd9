//! Placing the fingers on the contacts for an object pose: inverse kinematics, finger Jacobians,
//! the grasp matrix and the internal-force basis at that configuration.

use nalgebra::{DMatrix, DVector, Vector3};

use super::{ObjectPose, SystemModel};
use crate::error::Infeasibility;
use crate::grasp::grasp_matrix::{grasp_matrix, grasp_pseudo_inverse, grasp_rank};
use crate::grasp::internal_forces::{InternalForces, internal_force_basis};
use crate::hand::ik::{check_joint_limits, inverse_kinematics};
use crate::hand::kinematics::{FingerKinematics, forward_kinematics, tip_jacobian};

/// Smallest accepted ratio of a finger Jacobian's singular values before the configuration is
/// called singular (its inverse enters eq. (6)).
pub const SINGULAR_JACOBIAN_RATIO: f64 = 1e-6;

/// Everything kinematic about a grasp at one object pose.
#[derive(Debug, Clone)]
pub struct GraspConfiguration {
    /// The object pose.
    pub pose: ObjectPose,
    /// Contact points in the hand frame, m.
    pub contact_points: Vec<Vector3<f64>>,
    /// Contact points minus the object's centre of mass (`rho_i`), hand frame, m.
    pub rho: Vec<Vector3<f64>>,
    /// Outward surface normals at the contacts, hand frame.
    pub normals: Vec<Vector3<f64>>,
    /// Joint angles per finger, rad.
    pub finger_angles: Vec<Vec<f64>>,
    /// Forward kinematics per finger.
    pub finger_kinematics: Vec<FingerKinematics>,
    /// All joint angles stacked, rad.
    pub q: DVector<f64>,
    /// Block-diagonal fingertip Jacobian, restricted: (d n x n_q), m/rad. Square.
    pub jacobian: DMatrix<f64>,
    /// Grasp matrix `W`, restricted (m x d n).
    pub grasp_matrix: DMatrix<f64>,
    /// `W+ = W^T (W W^T)^-1` (d n x m).
    pub grasp_pinv: DMatrix<f64>,
    /// Internal-force basis `E` (d n x n_I), `W E = 0`.
    pub internal: InternalForces,
}

/// Place the fingers on the contacts of `model` with the object at `pose`. `seeds` (joint angles
/// per finger) guide numerical inverse kinematics and keep it on one branch along a path.
pub fn configure(
    model: &SystemModel,
    pose: &ObjectPose,
    seeds: Option<&[Vec<f64>]>,
) -> Result<GraspConfiguration, Infeasibility> {
    let r = &model.restriction;
    let d = r.point_dim();
    let nf = model.contacts.len();
    let contact_points: Vec<Vector3<f64>> =
        model.contacts.iter().map(|c| pose.transform_point(&c.surface.point)).collect();
    let rho: Vec<Vector3<f64>> = contact_points.iter().map(|c| c - pose.position).collect();
    let normals: Vec<Vector3<f64>> = model.contacts.iter().map(|c| pose.rotation * c.surface.normal).collect();

    let nq = model.hand.dof();
    let mut jacobian = DMatrix::zeros(d * nf, nq);
    let mut q = DVector::zeros(nq);
    let mut finger_angles = Vec::with_capacity(nf);
    let mut finger_kinematics = Vec::with_capacity(nf);
    let mut offset = 0;
    for (i, finger) in model.hand.fingers.iter().enumerate() {
        if finger.dof() != d {
            return Err(Infeasibility::NonSquareJacobian { finger: i, joints: finger.dof(), force_dim: d });
        }
        let seed = seeds.and_then(|s| s.get(i)).map(Vec::as_slice);
        let ik = inverse_kinematics(finger, i, &contact_points[i], seed)?;
        check_joint_limits(finger, i, &ik.q)?;
        let kin = forward_kinematics(finger, &ik.q);
        let ji = r.point_basis.transpose() * tip_jacobian(finger, &kin);
        let ratio = crate::linalg::inverse_condition(&ji).unwrap_or(0.0);
        if ratio < SINGULAR_JACOBIAN_RATIO {
            return Err(Infeasibility::SingularJacobian { finger: i, ratio });
        }
        jacobian.view_mut((d * i, offset), (d, finger.dof())).copy_from(&ji);
        for (k, a) in ik.q.iter().enumerate() {
            q[offset + k] = *a;
        }
        offset += finger.dof();
        finger_angles.push(ik.q);
        finger_kinematics.push(kin);
    }

    let w = grasp_matrix(&rho, r);
    let grasp_pinv = grasp_pseudo_inverse(&w)
        .ok_or(Infeasibility::RankDeficientGrasp { rank: grasp_rank(&w), expected: r.twist_dim() })?;
    let internal = internal_force_basis(&w, &contact_points, r);
    Ok(GraspConfiguration {
        pose: *pose,
        contact_points,
        rho,
        normals,
        finger_angles,
        finger_kinematics,
        q,
        jacobian,
        grasp_matrix: w,
        grasp_pinv,
        internal,
    })
}
