//! Forward kinematics, fingertip Jacobian and its time derivative.
//!
//! Everything here is expressed in the hand frame, with the frame conventions of [`crate::hand`].
//! Joint-space arguments (`q`, rad; `qd`, rad/s) have dimension `finger.dof()`; missing entries
//! read as zero and extra entries are ignored, so that a malformed slice never panics.

use nalgebra::{Matrix3, Matrix3xX, Vector3};

use crate::hand::FingerModel;
use crate::rotation::axis_angle;

/// A finger's kinematic state at one configuration, in the hand frame. Every vector has one entry
/// per joint (`finger.dof()`), link `j` being the one driven by joint `j`.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerKinematics {
    /// Position of joint `j` (the origin of link `j`'s frame), m.
    pub joint_origins: Vec<Vector3<f64>>,
    /// Unit axis of joint `j`.
    pub joint_axes: Vec<Vector3<f64>>,
    /// Orientation `R_j` of link `j`'s frame.
    pub link_rotations: Vec<Matrix3<f64>>,
    /// Centre of mass of link `j`, m.
    pub com_positions: Vec<Vector3<f64>>,
    /// The fingertip (the end of the last link), m.
    pub tip: Vector3<f64>,
}

impl FingerKinematics {
    /// Vector from joint `j` to the next joint (or the fingertip for the last link), m;
    /// `j < dof` (crate-internal, so every caller iterates over the links).
    pub(crate) fn link_vector(&self, j: usize) -> Vector3<f64> {
        let next = self.joint_origins.get(j + 1).unwrap_or(&self.tip);
        next - self.joint_origins[j]
    }
}

/// Entry `j` of a joint-space slice, zero when the slice is too short.
pub(crate) fn entry(v: &[f64], j: usize) -> f64 {
    v.get(j).copied().unwrap_or(0.0)
}

/// The unit direction of `v`; a zero axis stays zero instead of becoming NaN.
fn unit_or_zero(v: &Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 0.0 { v / n } else { Vector3::zeros() }
}

/// Forward kinematics at the joint angles `q` (rad, dim dof).
pub fn forward_kinematics(finger: &FingerModel, q: &[f64]) -> FingerKinematics {
    let n = finger.dof();
    let mut joint_origins = Vec::with_capacity(n);
    let mut joint_axes = Vec::with_capacity(n);
    let mut link_rotations = Vec::with_capacity(n);
    let mut com_positions = Vec::with_capacity(n);
    let mut rotation = finger.base_rotation;
    let mut origin = finger.base_position;
    for (j, link) in finger.links.iter().enumerate() {
        // The fixed joint origin first (URDF's <origin>); identity for the paper's links, where
        // it is skipped so that their arithmetic is unchanged to the bit.
        if link.origin != Vector3::zeros() {
            origin += rotation * link.origin;
        }
        if link.origin_rotation != Matrix3::identity() {
            rotation *= link.origin_rotation;
        }
        // The axis is fixed in the joint frame, so it is the same vector before and after the
        // joint's own rotation.
        joint_axes.push(unit_or_zero(&(rotation * link.joint_axis)));
        rotation *= axis_angle(&link.joint_axis, entry(q, j));
        joint_origins.push(origin);
        link_rotations.push(rotation);
        com_positions.push(origin + rotation * link.com);
        origin += rotation * Vector3::new(link.length, 0.0, 0.0);
    }
    if finger.tip_offset != Vector3::zeros() {
        origin += rotation * finger.tip_offset;
    }
    FingerKinematics { joint_origins, joint_axes, link_rotations, com_positions, tip: origin }
}

/// Fingertip Jacobian `J` (3 x dof, m/rad): `v_tip = J qd`, hand frame. Column `i` is
/// `z_i x (p_tip - o_i)`.
pub fn tip_jacobian(finger: &FingerModel, kin: &FingerKinematics) -> Matrix3xX<f64> {
    let n = finger.dof().min(kin.joint_axes.len());
    let mut jac = Matrix3xX::zeros(n);
    for i in 0..n {
        let col = kin.joint_axes[i].cross(&(kin.tip - kin.joint_origins[i]));
        jac.set_column(i, &col);
    }
    jac
}

/// Angular velocities of the links and linear velocities of the joint origins and the fingertip.
pub(crate) struct ChainVelocities {
    /// Angular velocity of link `j`, rad/s.
    pub omega: Vec<Vector3<f64>>,
    /// Linear velocity of joint `j`'s origin, m/s.
    pub origin_velocity: Vec<Vector3<f64>>,
    /// Linear velocity of the fingertip, m/s.
    pub tip_velocity: Vector3<f64>,
}

/// Propagates velocities from the fixed base outwards.
pub(crate) fn chain_velocities(kin: &FingerKinematics, qd: &[f64]) -> ChainVelocities {
    let n = kin.joint_axes.len();
    let mut omega = Vec::with_capacity(n);
    let mut origin_velocity = Vec::with_capacity(n);
    let mut w = Vector3::zeros();
    let mut v = Vector3::zeros();
    for j in 0..n {
        w += kin.joint_axes[j] * entry(qd, j);
        origin_velocity.push(v);
        omega.push(w);
        v += w.cross(&kin.link_vector(j));
    }
    ChainVelocities { omega, origin_velocity, tip_velocity: v }
}

/// Time derivative `Jdot` (3 x dof, m/(rad s)) of the fingertip Jacobian along the joint velocity
/// `qd` (rad/s) at `q` (rad), as used in eq. (6).
///
/// Analytic: joint axis `i` is fixed in link `i-1`, so `zdot_i = w_(i-1) x z_i`, and column `i`
/// differentiates to `zdot_i x (p - o_i) + z_i x (pdot - odot_i)`.
pub fn tip_jacobian_dot(finger: &FingerModel, q: &[f64], qd: &[f64]) -> Matrix3xX<f64> {
    let kin = forward_kinematics(finger, q);
    let vel = chain_velocities(&kin, qd);
    let n = finger.dof();
    let mut jdot = Matrix3xX::zeros(n);
    let mut omega_parent = Vector3::zeros();
    for i in 0..n {
        let z = kin.joint_axes[i];
        let zdot = omega_parent.cross(&z);
        let col = zdot.cross(&(kin.tip - kin.joint_origins[i])) + z.cross(&(vel.tip_velocity - vel.origin_velocity[i]));
        jdot.set_column(i, &col);
        omega_parent = vel.omega[i];
    }
    jdot
}

/// Per link `j`: `(v_com, w)`, the linear velocity of its centre of mass (m/s) and its angular
/// velocity (rad/s), hand frame, at `q` (rad) moving with `qd` (rad/s).
pub fn link_velocities(finger: &FingerModel, q: &[f64], qd: &[f64]) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let kin = forward_kinematics(finger, q);
    let vel = chain_velocities(&kin, qd);
    (0..finger.dof())
        .map(|j| {
            let w = vel.omega[j];
            let v = vel.origin_velocity[j] + w.cross(&(kin.com_positions[j] - kin.joint_origins[j]));
            (v, w)
        })
        .collect()
}

/// Kinetic energy of the finger's links (J), summed link by link from their velocities.
///
/// Deliberately independent of [`crate::hand::dynamics::mass_matrix`], so that
/// `0.5 qd^T M qd` can be checked against it.
pub fn kinetic_energy(finger: &FingerModel, q: &[f64], qd: &[f64]) -> f64 {
    let kin = forward_kinematics(finger, q);
    link_velocities(finger, q, qd)
        .iter()
        .zip(&finger.links)
        .zip(&kin.link_rotations)
        .map(|(((v, w), link), r)| {
            // The inertia is given in the link frame; rotate the angular velocity into it.
            let w_link = r.transpose() * w;
            0.5 * link.mass * v.norm_squared() + 0.5 * w_link.dot(&(link.inertia * w_link))
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{random_configuration, random_planar_finger, random_spatial_finger, random_urdf_finger};
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

    const H: f64 = 1e-6;

    fn fingers(seed: u64) -> Vec<(FingerModel, ChaCha8Rng)> {
        let mut planar_rng = ChaCha8Rng::seed_from_u64(seed);
        let mut spatial_rng = ChaCha8Rng::seed_from_u64(10_000 + seed);
        let planar = random_planar_finger(&mut planar_rng);
        let spatial = random_spatial_finger(&mut spatial_rng);
        vec![(planar, planar_rng), (spatial, spatial_rng)]
    }

    fn random_velocity(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
        (0..n).map(|_| rng.random_range(-2.0..2.0)).collect()
    }

    fn shifted(q: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
        q.iter().zip(dir).map(|(a, b)| a + h * b).collect()
    }

    #[test]
    fn fk_follows_link_lengths() {
        for seed in 0..5 {
            for (finger, mut rng) in fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let kin = forward_kinematics(&finger, &q);
                for (j, link) in finger.links.iter().enumerate() {
                    assert!((kin.link_vector(j).norm() - link.length).abs() < 1e-15);
                    // The axis is fixed in the link frame too (rotation about itself).
                    let z_link = kin.link_rotations[j] * link.joint_axis;
                    assert!((z_link - kin.joint_axes[j]).norm() < 1e-14);
                }
                assert!((kin.joint_origins[0] - finger.base_position).norm() == 0.0);
            }
        }
    }

    /// The fingers above and one with general joint origins and a tip offset (URDF-like).
    fn all_fingers(seed: u64) -> Vec<(FingerModel, ChaCha8Rng)> {
        let mut v = fingers(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(20_000 + seed);
        v.push((random_urdf_finger(&mut rng), rng));
        v
    }

    #[test]
    fn joint_origins_and_tip_offset_equal_link_lengths_along_x() {
        // The same chain written twice: with link lengths, and (as a URDF would) with zero lengths,
        // each next joint's origin at (length, 0, 0) and the tip as an offset.
        for seed in 0..5 {
            let mut rng = ChaCha8Rng::seed_from_u64(30_000 + seed);
            let finger = random_spatial_finger(&mut rng);
            let mut urdf = finger.clone();
            for j in 0..urdf.links.len() {
                if j > 0 {
                    urdf.links[j].origin = Vector3::new(finger.links[j - 1].length, 0.0, 0.0);
                }
                urdf.links[j].length = 0.0;
            }
            urdf.tip_offset = Vector3::new(finger.links.last().unwrap().length, 0.0, 0.0);
            assert!(finger.is_serial_along_x() && !urdf.is_serial_along_x());
            let q = random_configuration(&mut rng, &finger);
            let (a, b) = (forward_kinematics(&finger, &q), forward_kinematics(&urdf, &q));
            assert!((a.tip - b.tip).norm() < 1e-15, "seed {seed}");
            for j in 0..finger.dof() {
                assert!((a.joint_origins[j] - b.joint_origins[j]).norm() < 1e-15);
                assert!((a.com_positions[j] - b.com_positions[j]).norm() < 1e-15);
            }
            let d = crate::hand::dynamics::mass_matrix(&finger, &q) - crate::hand::dynamics::mass_matrix(&urdf, &q);
            assert!(d.amax() < 1e-15, "seed {seed}: {d}");
        }
    }

    #[test]
    fn tip_jacobian_matches_finite_differences() {
        for seed in 0..8 {
            for (finger, mut rng) in all_fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let jac = tip_jacobian(&finger, &forward_kinematics(&finger, &q));
                for i in 0..finger.dof() {
                    let mut e = vec![0.0; finger.dof()];
                    e[i] = 1.0;
                    let plus = forward_kinematics(&finger, &shifted(&q, &e, H)).tip;
                    let minus = forward_kinematics(&finger, &shifted(&q, &e, -H)).tip;
                    let fd = (plus - minus) / (2.0 * H);
                    let err = (fd - jac.column(i)).norm();
                    assert!(err < 1e-8 * (1.0 + fd.norm()), "seed {seed} col {i}: {err:e}");
                }
            }
        }
    }

    #[test]
    fn tip_jacobian_dot_matches_finite_differences_along_qd() {
        for seed in 0..8 {
            for (finger, mut rng) in all_fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let qd = random_velocity(&mut rng, finger.dof());
                let jdot = tip_jacobian_dot(&finger, &q, &qd);
                let jac_at = |q: &[f64]| tip_jacobian(&finger, &forward_kinematics(&finger, q));
                let fd = (jac_at(&shifted(&q, &qd, H)) - jac_at(&shifted(&q, &qd, -H))) / (2.0 * H);
                let err = (&fd - &jdot).norm();
                assert!(err < 1e-7 * (1.0 + fd.norm()), "seed {seed}: {err:e}");
            }
        }
    }

    #[test]
    fn link_velocities_match_finite_differences() {
        for seed in 0..5 {
            for (finger, mut rng) in fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let qd = random_velocity(&mut rng, finger.dof());
                let vels = link_velocities(&finger, &q, &qd);
                let plus = forward_kinematics(&finger, &shifted(&q, &qd, H));
                let minus = forward_kinematics(&finger, &shifted(&q, &qd, -H));
                for (j, (v, w)) in vels.iter().enumerate() {
                    let fd_v = (plus.com_positions[j] - minus.com_positions[j]) / (2.0 * H);
                    assert!((fd_v - v).norm() < 1e-8 * (1.0 + v.norm()));
                    // The skew part of R+ R-^T is sin(angle) * axis: accurate for tiny angles, where
                    // an acos-based axis-angle loses half the digits.
                    let d = plus.link_rotations[j] * minus.link_rotations[j].transpose();
                    let fd_w =
                        Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]) / (4.0 * H);
                    assert!((fd_w - w).norm() < 1e-8 * (1.0 + w.norm()));
                }
            }
        }
    }

    #[test]
    fn kinetic_energy_of_a_point_tip_velocity() {
        // A single massless-inertia link with a point mass at the tip: KE = m |J qd|^2 / 2.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut finger = random_planar_finger(&mut rng);
        for link in &mut finger.links {
            link.inertia = Matrix3::zeros();
            link.com = Vector3::new(link.length, 0.0, 0.0);
            link.mass = 0.0;
        }
        finger.links[1].mass = 0.02;
        let q = random_configuration(&mut rng, &finger);
        let qd = random_velocity(&mut rng, 2);
        let jac = tip_jacobian(&finger, &forward_kinematics(&finger, &q));
        let v = jac * nalgebra::DVector::from_column_slice(&qd);
        let ke = kinetic_energy(&finger, &q, &qd);
        assert!((ke - 0.5 * 0.02 * v.norm_squared()).abs() < 1e-15);
    }

    #[test]
    fn short_joint_slices_do_not_panic() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let finger = random_spatial_finger(&mut rng);
        let kin = forward_kinematics(&finger, &[0.1]);
        assert_eq!(kin.joint_origins.len(), 3);
        assert_eq!(tip_jacobian_dot(&finger, &[], &[1.0]).ncols(), 3);
    }
}
