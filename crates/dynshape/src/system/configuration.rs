//! Placing the fingers on the contacts for an object pose: inverse kinematics (or the posture rule
//! of redundant fingers, or given joint angles), finger Jacobians, the grasp matrix and the
//! internal-force basis at that configuration.
//!
//! Fingertip spheres (`tip_radius = r > 0`): at the nominal configuration the sphere's centre (the
//! finger's tip point) goes to `c + r n` (`c` the contact, `n` the object's outward normal there),
//! and the contact point is from then on a point fixed in the fingertip (no rolling),
//! `u = R_last^T (c - p_centre)` in the last link's frame. At displaced poses
//! ([`configure_near`]) `u` is kept, and every finger computation uses the *contact finger*
//! ([`contact_finger`]): the finger with tip offset `tip_offset + u` and radius 0, whose tip point
//! is the contact point. For `r = 0`, `u = 0` and the contact finger is the finger itself.
//!
//! Redundant fingers (more joints than the `d` force components of a contact): their posture at
//! the nominal configuration follows [`crate::hand::ik::POSTURE_RULE`]; at displaced poses the
//! joint angles are the previous ones moved along the previous self-motion basis by the given
//! self-motion coordinates `s` and projected onto the contact
//! ([`crate::hand::ik::project_onto_contact`], minimum-norm Newton steps). Each redundant finger
//! carries an orthonormal basis `Z_i` of the null space of its contact Jacobian (the self-motion:
//! joint velocities that leave the contact point still), aligned with the previous basis at
//! displaced poses so that `s` means the same motion along a path.

use std::borrow::Cow;

use nalgebra::{DMatrix, DVector, Vector3};

use super::{ObjectPose, SystemModel};
use crate::error::Infeasibility;
use crate::grasp::grasp_matrix::{grasp_matrix, grasp_pseudo_inverse, grasp_rank};
use crate::grasp::internal_forces::{InternalForces, internal_force_basis};
use crate::hand::FingerModel;
use crate::hand::ik::{
    IK_ACCEPT_RESIDUAL_M, check_joint_limits, inverse_kinematics, nearest_posture, project_onto_contact, rest_posture,
    within,
};
use crate::hand::kinematics::{FingerKinematics, forward_kinematics, tip_jacobian};

/// Smallest accepted ratio of a finger Jacobian's singular values before the configuration is
/// called singular (its inverse enters eq. (6)).
pub const SINGULAR_JACOBIAN_RATIO: f64 = 1e-6;

/// Largest accepted distance between the contact point of a finger at its given joint angles and
/// its contact, m.
pub const GIVEN_ANGLES_TOLERANCE_M: f64 = 1e-6;

/// Singular values below this fraction of the largest count as zero in the self-motion basis.
const NULL_SPACE_TOL: f64 = 1e-12;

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
    /// Forward kinematics per finger (`tip` is the finger's tip point: a fingertip sphere's centre).
    pub finger_kinematics: Vec<FingerKinematics>,
    /// All joint angles stacked, rad.
    pub q: DVector<f64>,
    /// Block-diagonal contact Jacobian, restricted: (d n x n_q), m/rad. Square unless a finger is
    /// redundant.
    pub jacobian: DMatrix<f64>,
    /// Grasp matrix `W`, restricted (m x d n).
    pub grasp_matrix: DMatrix<f64>,
    /// `W+ = W^T (W W^T)^-1` (d n x m).
    pub grasp_pinv: DMatrix<f64>,
    /// Internal-force basis `E` (d n x n_I), `W E = 0`.
    pub internal: InternalForces,
    /// Per finger: the contact point relative to the finger's tip point, in the last link's frame
    /// (`u`, fixed in the fingertip), m. Zero for point fingertips.
    pub tip_contact_offsets: Vec<Vector3<f64>>,
    /// Per finger: an orthonormal basis `Z_i` (n_i x (n_i - d)) of the null space of its restricted
    /// contact Jacobian, the self-motion; no columns for a square finger.
    pub self_motion_bases: Vec<DMatrix<f64>>,
    /// Per finger: the rest posture of the posture rule, rad, for redundant fingers; `None` for
    /// square fingers (placed by inverse kinematics or given angles).
    pub rest_postures: Vec<Option<Vec<f64>>>,
}

impl GraspConfiguration {
    /// Number of self-motion coordinates `n_s = sum_i (n_i - d)` (0 for the paper's hands).
    pub fn self_motion_dim(&self) -> usize {
        self.self_motion_bases.iter().map(DMatrix::ncols).sum()
    }

    /// The block-diagonal self-motion basis `Z` (n_q x n_s): `J Z = 0`, `Z^T Z = I`.
    pub fn self_motion_basis(&self) -> DMatrix<f64> {
        let nq = self.q.len();
        let mut z = DMatrix::zeros(nq, self.self_motion_dim());
        let (mut row, mut col) = (0, 0);
        for (zi, qi) in self.self_motion_bases.iter().zip(&self.finger_angles) {
            z.view_mut((row, col), (zi.nrows(), zi.ncols())).copy_from(zi);
            row += qi.len();
            col += zi.ncols();
        }
        z
    }
}

/// The finger whose tip point is the contact point `u` (m, last link's frame, relative to the tip
/// point) of `finger`: tip offset `tip_offset + u`, radius 0. The finger itself when `u = 0`, so
/// that point fingertips keep their arithmetic to the bit.
pub fn contact_finger<'a>(finger: &'a FingerModel, u: &Vector3<f64>) -> Cow<'a, FingerModel> {
    if *u == Vector3::zeros() && finger.tip_radius == 0.0 {
        Cow::Borrowed(finger)
    } else {
        Cow::Owned(FingerModel { tip_offset: finger.tip_offset + u, tip_radius: 0.0, ..finger.clone() })
    }
}

/// How the fingers are placed.
enum Placement<'a> {
    /// Nominal: spheres touch at `c + r n`, redundant fingers by the posture rule, given angles.
    Nominal,
    /// Inverse kinematics seeded per finger (spheres as at the nominal configuration).
    Seeds(&'a [Vec<f64>]),
    /// Near a previous configuration: its contact offsets `u` kept, its angles as seeds, moved by
    /// the self-motion coordinates (stacked, n_s).
    Near(&'a GraspConfiguration, Option<&'a DVector<f64>>),
}

/// Place the fingers on the contacts of `model` with the object at `pose`. `seeds` (joint angles
/// per finger) guide numerical inverse kinematics and keep it on one branch along a path. Without
/// seeds this is the nominal configuration: fingertip spheres touch at `c + r n`, given joint
/// angles are used (and checked), redundant fingers take the posture of
/// [`crate::hand::ik::POSTURE_RULE`]. With seeds, redundant fingers are projected onto the
/// contact from their seeds.
pub fn configure(
    model: &SystemModel,
    pose: &ObjectPose,
    seeds: Option<&[Vec<f64>]>,
) -> Result<GraspConfiguration, Infeasibility> {
    match seeds {
        Some(s) => place(model, pose, Placement::Seeds(s)),
        None => place(model, pose, Placement::Nominal),
    }
}

/// The configuration at `pose` reached continuously from `previous` (a nearby pose): each
/// fingertip sphere keeps its contact point `u` (no rolling), square fingers are solved by inverse
/// kinematics seeded with the previous angles (for point fingertips exactly
/// `configure(model, pose, Some(&previous.finger_angles))`), and redundant fingers start from
/// `q_prev + Z_prev s` (`self_motion`: the stacked coordinates `s`, rad, dim n_s; `None` = 0) and
/// are projected onto the contact. The self-motion bases are aligned with the previous ones.
pub fn configure_near(
    model: &SystemModel,
    pose: &ObjectPose,
    previous: &GraspConfiguration,
    self_motion: Option<&DVector<f64>>,
) -> Result<GraspConfiguration, Infeasibility> {
    place(model, pose, Placement::Near(previous, self_motion))
}

/// `n` rotated within its column span to be nearest to `previous` (same number of columns):
/// `n Q` with `Q` the orthogonal polar factor of `n^T previous` (orthogonal Procrustes).
fn align_basis(n: &DMatrix<f64>, previous: &DMatrix<f64>) -> DMatrix<f64> {
    if n.ncols() != previous.ncols() || n.nrows() != previous.nrows() || n.ncols() == 0 {
        return n.clone();
    }
    match crate::linalg::svd(&(n.transpose() * previous)) {
        Ok(s) => n * (&s.u * s.v.transpose()),
        Err(_) => n.clone(),
    }
}

fn place(model: &SystemModel, pose: &ObjectPose, placement: Placement) -> Result<GraspConfiguration, Infeasibility> {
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
    let mut tip_contact_offsets = Vec::with_capacity(nf);
    let mut self_motion_bases = Vec::with_capacity(nf);
    let mut rest_postures = Vec::with_capacity(nf);
    let mut offset = 0;
    let mut s_offset = 0;
    let all_free = |n: usize| vec![true; n];
    for (i, finger) in model.hand.fingers.iter().enumerate() {
        let n = finger.dof();
        if n < d {
            return Err(Infeasibility::NonSquareJacobian { finger: i, joints: n, force_dim: d });
        }
        let redundant = n > d;
        let c = contact_points[i];
        let rest = redundant.then(|| rest_posture(finger, finger.joint_angles.as_deref()));
        let (angles, u) = match &placement {
            Placement::Near(prev, s) => {
                let u = prev.tip_contact_offsets.get(i).copied().unwrap_or_else(Vector3::zeros);
                let eff = contact_finger(finger, &u);
                let seed = prev.finger_angles.get(i).map(Vec::as_slice);
                let angles = if redundant {
                    let mut qi: Vec<f64> = seed.map(<[f64]>::to_vec).unwrap_or_else(|| vec![0.0; n]);
                    if let (Some(s), Some(z)) = (s, prev.self_motion_bases.get(i))
                        && z.nrows() == n
                    {
                        let move_ = z * s.rows(s_offset, z.ncols());
                        for (a, m) in qi.iter_mut().zip(move_.iter()) {
                            *a += m;
                        }
                    }
                    let residual = project_onto_contact(&eff, &r.point_basis, &c, &mut qi, &all_free(n));
                    if !within(residual, IK_ACCEPT_RESIDUAL_M) {
                        return Err(Infeasibility::IkNotConverged { finger: i, residual_m: residual });
                    }
                    qi
                } else {
                    inverse_kinematics(&eff, i, &c, seed)?.q
                };
                (angles, u)
            }
            Placement::Nominal | Placement::Seeds(_) => {
                let seed = match &placement {
                    Placement::Seeds(s) => s.get(i).map(Vec::as_slice),
                    _ => None,
                };
                // A sphere's centre sits at c + r n: the sphere touches the surface at c.
                let centre = if finger.tip_radius > 0.0 { c + finger.tip_radius * normals[i] } else { c };
                let angles = match (&finger.joint_angles, seed) {
                    (Some(given), None) => {
                        let distance = (forward_kinematics(finger, given).tip - centre).norm();
                        if !within(distance, GIVEN_ANGLES_TOLERANCE_M) {
                            return Err(Infeasibility::GivenAnglesOffContact { finger: i, distance_m: distance });
                        }
                        given.clone()
                    }
                    _ if !redundant => inverse_kinematics(finger, i, &centre, seed)?.q,
                    (_, Some(seed)) => {
                        let mut qi = seed.to_vec();
                        let residual = project_onto_contact(finger, &r.point_basis, &centre, &mut qi, &all_free(n));
                        if !within(residual, IK_ACCEPT_RESIDUAL_M) {
                            return Err(Infeasibility::IkNotConverged { finger: i, residual_m: residual });
                        }
                        qi
                    }
                    (None, None) => {
                        nearest_posture(finger, i, &r.point_basis, &centre, rest.as_deref().unwrap_or(&[]))?.q
                    }
                };
                let u = if finger.tip_radius > 0.0 {
                    let kin = forward_kinematics(finger, &angles);
                    let last = kin.link_rotations.last().copied().unwrap_or(finger.base_rotation);
                    last.transpose() * (c - kin.tip)
                } else {
                    Vector3::zeros()
                };
                (angles, u)
            }
        };
        check_joint_limits(finger, i, &angles)?;
        let kin = forward_kinematics(finger, &angles);
        let eff = contact_finger(finger, &u);
        let ji = match &eff {
            Cow::Borrowed(_) => r.point_basis.transpose() * tip_jacobian(finger, &kin),
            Cow::Owned(e) => r.point_basis.transpose() * tip_jacobian(e, &forward_kinematics(e, &angles)),
        };
        let ratio = crate::linalg::inverse_condition(&ji).unwrap_or(0.0);
        if ratio < SINGULAR_JACOBIAN_RATIO {
            return Err(Infeasibility::SingularJacobian { finger: i, ratio });
        }
        let z = if redundant {
            let zi = crate::linalg::null_space(&ji, NULL_SPACE_TOL)
                .map_err(|_| Infeasibility::SingularJacobian { finger: i, ratio: 0.0 })?;
            match &placement {
                Placement::Near(prev, _) => match prev.self_motion_bases.get(i) {
                    Some(p) => align_basis(&zi, p),
                    None => zi,
                },
                _ => zi,
            }
        } else {
            DMatrix::zeros(n, 0)
        };
        jacobian.view_mut((d * i, offset), (d, n)).copy_from(&ji);
        for (k, a) in angles.iter().enumerate() {
            q[offset + k] = *a;
        }
        offset += n;
        s_offset += z.ncols();
        finger_angles.push(angles);
        finger_kinematics.push(kin);
        tip_contact_offsets.push(u);
        self_motion_bases.push(z);
        rest_postures.push(rest);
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
        tip_contact_offsets,
        self_motion_bases,
        rest_postures,
    })
}
