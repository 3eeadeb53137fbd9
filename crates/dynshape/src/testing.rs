//! Seeded random models for the property tests (finite-difference and cross-algorithm checks).
//!
//! The models are deliberately generic: centres of mass off the link axis and away from
//! mid-length, full (non-diagonal) inertia tensors, rotated bases, so that a test cannot pass by
//! a symmetry that the paper's uniform rods happen to have.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, RngExt};

use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::hand::{ElbowBranch, FingerModel, LinkModel};
use crate::rotation::{from_rpy, rot_z};

/// A random rotation (roll-pitch-yaw drawn uniformly; not Haar-uniform, which is not needed).
pub(crate) fn random_rotation(rng: &mut impl Rng) -> Matrix3<f64> {
    let pi = std::f64::consts::PI;
    from_rpy(&Vector3::new(rng.random_range(-pi..pi), rng.random_range(-pi..pi), rng.random_range(-pi..pi)))
}

/// A link of the given length and joint axis with random mass (5-60 g), a centre of mass off
/// mid-length and off the x axis, and a full symmetric positive-definite inertia tensor whose
/// principal moments satisfy the triangle inequality (a physical rigid body).
pub(crate) fn random_link(rng: &mut impl Rng, length: f64, joint_axis: Vector3<f64>) -> LinkModel {
    let mass = rng.random_range(0.005..0.06);
    let along = if rng.random::<bool>() { rng.random_range(0.2..0.4) } else { rng.random_range(0.6..0.8) };
    let com =
        Vector3::new(along * length, rng.random_range(-0.15..0.15) * length, rng.random_range(-0.15..0.15) * length);
    let scale = mass * length * length / 12.0;
    let principal =
        Vector3::new(rng.random_range(0.6..1.0), rng.random_range(0.6..1.0), rng.random_range(0.6..1.0)) * scale;
    let r = random_rotation(rng);
    let inertia = r * Matrix3::from_diagonal(&principal) * r.transpose();
    let pi = std::f64::consts::PI;
    LinkModel { joint_axis, length, mass, com, inertia: 0.5 * (inertia + inertia.transpose()), limits: (-pi, pi) }
}

fn random_elbow(rng: &mut impl Rng) -> ElbowBranch {
    if rng.random::<bool>() { ElbowBranch::Positive } else { ElbowBranch::Negative }
}

/// A 2-link finger moving in a plane parallel to the hand's x-y plane: both joint axes along z,
/// link lengths 2-8 cm, base in the x-y plane with a random rotation about z.
pub(crate) fn random_planar_finger(rng: &mut impl Rng) -> FingerModel {
    let pi = std::f64::consts::PI;
    let links = (0..2)
        .map(|_| {
            let length = rng.random_range(0.02..0.08);
            random_link(rng, length, Vector3::z())
        })
        .collect();
    FingerModel {
        name: "random planar".into(),
        base_position: Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), 0.0),
        base_rotation: rot_z(rng.random_range(-pi..pi)),
        links,
        elbow: random_elbow(rng),
    }
}

/// A 3-link spatial finger: an abduction joint about the base z axis driving a short link
/// (0.5-1.5 cm), then two parallel flexion joints about the link y axes (links 2-8 cm), with a
/// random base position and a random 3-D base rotation.
pub(crate) fn random_spatial_finger(rng: &mut impl Rng) -> FingerModel {
    let l0 = rng.random_range(0.005..0.015);
    let l1 = rng.random_range(0.02..0.08);
    let l2 = rng.random_range(0.02..0.08);
    let links = vec![
        random_link(rng, l0, Vector3::z()),
        random_link(rng, l1, Vector3::y()),
        random_link(rng, l2, Vector3::y()),
    ];
    FingerModel {
        name: "random spatial".into(),
        base_position: Vector3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        ),
        base_rotation: random_rotation(rng),
        links,
        elbow: random_elbow(rng),
    }
}

/// Ratio of the smallest to the largest singular value of the tip Jacobian at `q`.
pub(crate) fn conditioning(finger: &FingerModel, q: &[f64]) -> f64 {
    let jac = tip_jacobian(finger, &forward_kinematics(finger, q));
    let sv = jac.singular_values();
    let max = sv.max();
    if max > 0.0 { sv.min() / max } else { 0.0 }
}

/// Random joint angles (rad) in `(-pi, pi)` with the last joint on the finger's elbow branch, at
/// least 0.3 rad from straight and from folded, and a tip Jacobian with `sigma_min / sigma_max`
/// above 0.1 (rejection sampling), so finite differences and inverse kinematics are well posed.
pub(crate) fn random_configuration(rng: &mut impl Rng, finger: &FingerModel) -> Vec<f64> {
    let pi = std::f64::consts::PI;
    let n = finger.dof();
    loop {
        let mut q: Vec<f64> = (0..n).map(|_| rng.random_range(-pi..pi)).collect();
        if let Some(last) = q.last_mut() {
            let magnitude = rng.random_range(0.3..pi - 0.3);
            *last = match finger.elbow {
                ElbowBranch::Positive => magnitude,
                ElbowBranch::Negative => -magnitude,
            };
        }
        if conditioning(finger, &q) > 0.1 {
            return q;
        }
    }
}
