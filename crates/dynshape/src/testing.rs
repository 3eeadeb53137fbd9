//! Seeded random models for the property tests (finite-difference and cross-algorithm checks).
//!
//! The models are deliberately generic: centres of mass off the link axis and away from
//! mid-length, full (non-diagonal) inertia tensors, rotated bases, so that a test cannot pass by
//! a symmetry that the paper's uniform rods happen to have.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, RngExt};

use crate::hand::HandModel;
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::hand::{ElbowBranch, FingerModel, LinkModel};
use crate::object::ObjectModel;
use crate::rotation::{from_rpy, rot_z};
use crate::space::Restriction;
use crate::system::{ContactModel, ObjectPose, SystemModel, TaskFrame};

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
    LinkModel {
        name: String::new(),
        origin: Vector3::zeros(),
        origin_rotation: nalgebra::Matrix3::identity(),
        joint_axis,
        length,
        mass,
        com,
        inertia: 0.5 * (inertia + inertia.transpose()),
        limits: (-pi, pi),
        effort_limit: None,
    }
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
    let base_position = Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), 0.0);
    let base_rotation = rot_z(rng.random_range(-pi..pi));
    FingerModel::new("random planar", base_position, base_rotation, links, random_elbow(rng))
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
    let base_position =
        Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
    let base_rotation = random_rotation(rng);
    FingerModel::new("random spatial", base_position, base_rotation, links, random_elbow(rng))
}

/// A finger written as a URDF writes one: 4 links of zero length, each joint at a random origin
/// (1-5 cm, random orientation) in its parent's frame, random unit axes in the joint frames, and a
/// tip offset in the last link's frame.
pub(crate) fn random_urdf_finger(rng: &mut impl Rng) -> FingerModel {
    let mut links = Vec::new();
    for _ in 0..4 {
        let axis = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let mut link = random_link(rng, 0.03, axis.normalize());
        link.length = 0.0;
        link.origin =
            Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(0.01..0.05));
        link.origin_rotation = random_rotation(rng);
        links.push(link);
    }
    let base_position =
        Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
    let base_rotation = random_rotation(rng);
    let mut finger = FingerModel::new("random urdf", base_position, base_rotation, links, random_elbow(rng));
    finger.tip_offset =
        Vector3::new(rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02), rng.random_range(0.01..0.03));
    finger
}

/// Ratio of the smallest to the largest singular value of the tip Jacobian at `q`.
pub(crate) fn conditioning(finger: &FingerModel, q: &[f64]) -> f64 {
    let jac = tip_jacobian(finger, &forward_kinematics(finger, q));
    crate::linalg::inverse_condition(&jac).unwrap_or(0.0)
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
                ElbowBranch::Positive | ElbowBranch::Auto => magnitude,
                ElbowBranch::Negative => -magnitude,
            };
        }
        if conditioning(finger, &q) > 0.1 {
            return q;
        }
    }
}

/// Move a finger's base so that its tip sits at `target` at joint angles `q` (so the scene is
/// reachable at a known, well-conditioned configuration).
fn mount_at(finger: &mut FingerModel, q: &[f64], target: &Vector3<f64>) {
    let tip = crate::hand::kinematics::forward_kinematics(finger, q).tip;
    finger.base_position += target - tip;
}

/// A random planar manipulation system (random star-shaped polygon, mass, inertia, pose, two
/// contacts on different faces, random fingers mounted to reach them, random task point and
/// gravity) with the object pose.
pub(crate) fn random_planar_scene(rng: &mut impl Rng, with_gravity: bool) -> (SystemModel, ObjectPose) {
    use crate::object::polygon::Polygon;
    use nalgebra::Vector2;
    let pi = std::f64::consts::PI;
    let n = rng.random_range(4..8usize);
    let r0 = rng.random_range(0.02..0.04);
    let vertices: Vec<Vector2<f64>> = (0..n)
        .map(|k| {
            let a = 2.0 * pi * (k as f64 + rng.random_range(-0.2..0.2)) / n as f64;
            let r = r0 * rng.random_range(0.8..1.2);
            Vector2::new(r * a.cos(), r * a.sin())
        })
        .collect();
    let polygon = Polygon::new(vertices, "test").expect("star-shaped polygons are simple");
    let object = ObjectModel::planar(polygon, rng.random_range(0.03..0.1), None, None, "test").expect("valid object");
    let pose = ObjectPose {
        position: Vector3::new(rng.random_range(-0.02..0.02), rng.random_range(0.04..0.08), 0.0),
        rotation: rot_z(rng.random_range(-pi..pi)),
    };
    let f0 = rng.random_range(0..n);
    let f1 = (f0 + rng.random_range(1..n)) % n;
    let mut contacts = Vec::new();
    let mut fingers = Vec::new();
    for face in [f0, f1] {
        let len = match &object.shape {
            crate::object::Shape::Polygon(p) => p.face_length(face).unwrap_or(0.0),
            crate::object::Shape::Polyhedron(_) | crate::object::Shape::Mesh(_) => 0.0,
        };
        let surface = object.surface_point_on_face(face, &[len * rng.random_range(0.2..0.8)], "test").expect("on face");
        let mut finger = random_planar_finger(rng);
        let q = random_configuration(rng, &finger);
        mount_at(&mut finger, &q, &pose.transform_point(&surface.point));
        fingers.push(finger);
        contacts.push(ContactModel { surface, mu: rng.random_range(0.3..1.0) });
    }
    let gravity = if with_gravity {
        let a = rng.random_range(-pi..pi);
        Vector3::new(a.cos(), a.sin(), 0.0) * 9.81
    } else {
        Vector3::zeros()
    };
    let model = SystemModel {
        hand: HandModel { fingers },
        object,
        contacts,
        task: TaskFrame::with_axis(
            Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), 0.0),
            rot_z(rng.random_range(-pi..pi)),
            0,
        ),
        restriction: Restriction::planar(),
        gravity,
        internal_force_n: rng.random_range(1.0..10.0),
        internal_force_rule: Default::default(),
    };
    (model, pose)
}

/// A random spatial manipulation system: a box of random size and pose, three contacts on three
/// different faces, random 3-joint fingers mounted to reach them, gravity along a random direction.
pub(crate) fn random_spatial_scene(rng: &mut impl Rng, with_gravity: bool) -> (SystemModel, ObjectPose) {
    use crate::object::polyhedron::Polyhedron;
    let size = Vector3::new(rng.random_range(0.03..0.06), rng.random_range(0.03..0.06), rng.random_range(0.03..0.06));
    let object = ObjectModel::spatial(
        Polyhedron::cuboid(&size, "test").expect("box"),
        rng.random_range(0.03..0.1),
        None,
        None,
        "test",
    )
    .expect("valid object");
    let pose = ObjectPose {
        position: Vector3::new(
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
            rng.random_range(0.05..0.08),
        ),
        rotation: random_rotation(rng),
    };
    // Faces 0..3 are the side walls (-y, +x, +y, -x), 4 and 5 the bottom and top.
    let faces = [[0usize, 1, 3], [1, 2, 3], [0, 2, 4], [1, 3, 5]][rng.random_range(0..4usize)];
    let mut contacts = Vec::new();
    let mut fingers = Vec::new();
    for face in faces {
        let uv = [rng.random_range(-0.008..0.008), rng.random_range(-0.008..0.008)];
        let surface = object.surface_point_on_face(face, &uv, "test").expect("on face");
        let mut finger = random_spatial_finger(rng);
        let q = random_configuration(rng, &finger);
        mount_at(&mut finger, &q, &pose.transform_point(&surface.point));
        fingers.push(finger);
        contacts.push(ContactModel { surface, mu: rng.random_range(0.3..1.0) });
    }
    let gravity = if with_gravity { random_rotation(rng) * Vector3::new(0.0, 0.0, -9.81) } else { Vector3::zeros() };
    let model = SystemModel {
        hand: HandModel { fingers },
        object,
        contacts,
        task: TaskFrame::with_axis(
            Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05)),
            random_rotation(rng),
            0,
        ),
        restriction: Restriction::spatial(),
        gravity,
        internal_force_n: rng.random_range(1.0..10.0),
        internal_force_rule: Default::default(),
    };
    (model, pose)
}

/// A seeded generator for the property tests.
pub(crate) fn rng(seed: u64) -> rand::rngs::ChaCha8Rng {
    use rand::SeedableRng;
    rand::rngs::ChaCha8Rng::seed_from_u64(seed)
}

/// A redundant 4-link spatial finger (as the Allegro's): an abduction joint about the base z axis
/// driving a short link (0.5-1.5 cm), then three parallel flexion joints about the link y axes
/// (links 2-6 cm), random base position and 3-D rotation. Its 3-D contact leaves one self-motion.
pub(crate) fn random_redundant_finger(rng: &mut impl Rng) -> FingerModel {
    let l0 = rng.random_range(0.005..0.015);
    let mut links = vec![random_link(rng, l0, Vector3::z())];
    for _ in 0..3 {
        let l = rng.random_range(0.02..0.06);
        links.push(random_link(rng, l, Vector3::y()));
    }
    let base_position =
        Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
    FingerModel::new("random redundant", base_position, random_rotation(rng), links, random_elbow(rng))
}

/// A redundant 3-link planar finger: three joints about z, links 2-6 cm (one self-motion in a plane).
pub(crate) fn random_planar_redundant_finger(rng: &mut impl Rng) -> FingerModel {
    let pi = std::f64::consts::PI;
    let links = (0..3)
        .map(|_| {
            let length = rng.random_range(0.02..0.06);
            random_link(rng, length, Vector3::z())
        })
        .collect();
    let base_position = Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), 0.0);
    FingerModel::new(
        "random planar redundant",
        base_position,
        rot_z(rng.random_range(-pi..pi)),
        links,
        random_elbow(rng),
    )
}

/// As [`random_configuration`], with the conditioning of the tip Jacobian restricted to the
/// analysis' point basis (a planar finger with three joints has a rank-2 3-D Jacobian).
pub(crate) fn random_restricted_configuration(rng: &mut impl Rng, finger: &FingerModel, r: &Restriction) -> Vec<f64> {
    let pi = std::f64::consts::PI;
    let n = finger.dof();
    loop {
        let mut q: Vec<f64> = (0..n).map(|_| rng.random_range(-pi..pi)).collect();
        if let Some(last) = q.last_mut() {
            let magnitude = rng.random_range(0.3..pi - 0.3);
            *last = match finger.elbow {
                ElbowBranch::Positive | ElbowBranch::Auto => magnitude,
                ElbowBranch::Negative => -magnitude,
            };
        }
        let jac = r.point_basis.transpose() * tip_jacobian(finger, &forward_kinematics(finger, &q));
        if crate::linalg::inverse_condition(&jac).unwrap_or(0.0) > 0.1 {
            return q;
        }
    }
}

/// `(model, pose)` with every finger replaced by a redundant one (planar: 3 joints, spatial: 4)
/// mounted to reach its contact at a random well-conditioned posture `q`, with joint limits
/// `q_k - a_k .. q_k + b_k` (`a_k, b_k` in 0.4-1.0 rad), so that the rest posture (mid-limits) lies
/// near `q` and the posture rule lands on a well-conditioned posture.
pub(crate) fn with_redundant_fingers(rng: &mut impl Rng, model: &SystemModel, pose: &ObjectPose) -> SystemModel {
    let mut out = model.clone();
    let planar = model.restriction.point_dim() == 2;
    for (finger, contact) in out.hand.fingers.iter_mut().zip(&model.contacts) {
        let mut f = if planar { random_planar_redundant_finger(rng) } else { random_redundant_finger(rng) };
        let q = random_restricted_configuration(rng, &f, &model.restriction);
        for (link, a) in f.links.iter_mut().zip(&q) {
            link.limits = (a - rng.random_range(0.4..1.0), a + rng.random_range(0.4..1.0));
        }
        mount_at(&mut f, &q, &pose.transform_point(&contact.surface.point));
        *finger = f;
    }
    out
}

/// `(model, pose)` with a fingertip sphere (radius 4-10 mm) on every finger, each finger's base moved
/// by `r n` so that the sphere's centre sits at `c + r n` at the finger's current posture.
pub(crate) fn with_fingertip_spheres(rng: &mut impl Rng, model: &SystemModel, pose: &ObjectPose) -> SystemModel {
    let mut out = model.clone();
    for (finger, contact) in out.hand.fingers.iter_mut().zip(&model.contacts) {
        let r = rng.random_range(0.004..0.010);
        finger.tip_radius = r;
        finger.base_position += r * (pose.rotation * contact.surface.normal);
    }
    out
}
