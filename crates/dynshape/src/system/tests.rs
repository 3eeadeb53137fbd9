//! Property tests of the whole-system model on seeded random hands and grasps: the kinematic
//! constraint (1) against finite differences, eq. (7) against an independent constrained
//! Lagrange (KKT) derivation, the effective-inertia form of the object acceleration map, and the
//! independence of the physics from the choice of `E` and of the right inverse of `W`.

use nalgebra::{DMatrix, DVector, Vector3};
use rand::RngExt;

use super::configuration::{GraspConfiguration, configure, configure_near, contact_finger};
use super::whole_system::{
    contact_forces, general_whole_system, mass_system_inverse, solve_accelerations,
    solve_accelerations_with_self_motion, whole_system, whole_system_with_self_motion,
};
use super::{ObjectPose, SystemModel};
use crate::error::Infeasibility;
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::testing::{random_planar_scene, random_spatial_scene, rng, with_fingertip_spheres, with_redundant_fingers};

fn scenes(seed: u64, count: usize) -> Vec<(SystemModel, ObjectPose)> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    for k in 0..count {
        let g = k % 2 == 1;
        out.push(random_planar_scene(&mut r, g));
        out.push(random_spatial_scene(&mut r, g));
    }
    out
}

fn random_twist(seed: u64, m: usize) -> DVector<f64> {
    let mut r = rng(seed);
    DVector::from_fn(m, |i, _| if i < m / 2 { r.random_range(-0.2..0.2) } else { r.random_range(-3.0..3.0) })
}

fn displaced(model: &SystemModel, pose: &ObjectPose, twist: &DVector<f64>, h: f64) -> ObjectPose {
    let t6 = model.restriction.embed_twist(&(twist * h));
    pose.displaced(&t6.fixed_rows::<3>(0).into(), &t6.fixed_rows::<3>(3).into())
}

fn contact_points(model: &SystemModel, pose: &ObjectPose) -> DVector<f64> {
    let d = model.restriction.point_dim();
    let mut v = DVector::zeros(d * model.contacts.len());
    for (i, c) in model.contacts.iter().enumerate() {
        v.rows_mut(d * i, d).copy_from(&model.restriction.restrict_point(&pose.transform_point(&c.surface.point)));
    }
    v
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm().max(1e-300)
}

#[test]
fn grasp_matrix_transpose_maps_twist_to_contact_velocities() {
    for (k, (model, pose)) in scenes(11, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let twist = random_twist(100 + k as u64, m);
        let config = configure(&model, &pose, None).expect("reachable by construction");
        let h = 1e-6;
        let fd = (contact_points(&model, &displaced(&model, &pose, &twist, h))
            - contact_points(&model, &displaced(&model, &pose, &twist, -h)))
            / (2.0 * h);
        let wt = config.grasp_matrix.transpose() * &twist;
        assert!((&fd - &wt).norm() < 1e-7 * wt.norm().max(1.0), "scene {k}: W^T xdot != d(contacts)/dt");
    }
}

#[test]
fn joint_velocities_follow_the_object_by_inverse_kinematics() {
    for (k, (model, pose)) in scenes(12, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let twist = random_twist(200 + k as u64, m);
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &twist);
        let h = 1e-6;
        let qp = configure(&model, &displaced(&model, &pose, &twist, h), Some(&config.finger_angles)).expect("near");
        let qm = configure(&model, &displaced(&model, &pose, &twist, -h), Some(&config.finger_angles)).expect("near");
        let fd = (&qp.q - &qm.q) / (2.0 * h);
        assert!(
            (&fd - &ws.joint_velocities).norm() < 1e-6 * fd.norm().max(1.0),
            "scene {k}: eq. (1) violated: {fd} vs {}",
            ws.joint_velocities
        );
    }
}

/// Independent derivation of eq. (7): the constrained equations of hand and object with the
/// contact forces as Lagrange multipliers,
/// `M_H qdd + h_H + g_H = tau - J^T f`, `M_O xdd + h_O + g_O = W f`,
/// `J qdd + Jdot qd = W^T xdd + Wdot^T xd`, with `Jdot qd` and `Wdot^T xd` taken by finite
/// differences (not the analytic terms of `whole_system`).
fn kkt_accelerations(
    model: &SystemModel,
    pose: &ObjectPose,
    config: &GraspConfiguration,
    twist: &DVector<f64>,
    tau: &DVector<f64>,
) -> (DVector<f64>, DVector<f64>) {
    let ws = whole_system(model, config, twist);
    let (xdd, f, _) = kkt_accelerations_full(model, pose, config, &ws, twist, tau);
    (xdd, f)
}

/// The KKT route for any finger Jacobian (square or not): unknowns `[qdd; xdd; f]`, with the joint
/// velocities `qd` of `ws` (self-motion included). Returns `(xdd, f, qdd)`.
fn kkt_accelerations_full(
    model: &SystemModel,
    pose: &ObjectPose,
    config: &GraspConfiguration,
    ws: &super::whole_system::WholeSystem,
    twist: &DVector<f64>,
    tau: &DVector<f64>,
) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
    let res = &model.restriction;
    let d = res.point_dim();
    let qd = &ws.joint_velocities;
    let nq = model.hand.dof();
    let m = res.twist_dim();
    let nc = d * model.contacts.len();
    let h = 1e-5;
    // Jdot qd by central differences of the Jacobian along qd.
    let mut jdot_qd = DVector::zeros(nc);
    let mut off = 0;
    for (i, finger) in model.hand.fingers.iter().enumerate() {
        let n = finger.dof();
        let q = &config.finger_angles[i];
        let qdi: Vec<f64> = qd.rows(off, n).iter().copied().collect();
        let shift = |s: f64| -> Vec<f64> { q.iter().zip(&qdi).map(|(a, b)| a + s * b).collect() };
        // The Jacobian of the contact point (a fingertip sphere's point fixed in the fingertip).
        let finger = contact_finger(finger, &config.tip_contact_offsets[i]);
        let finger = finger.as_ref();
        let jp = tip_jacobian(finger, &forward_kinematics(finger, &shift(h)));
        let jm = tip_jacobian(finger, &forward_kinematics(finger, &shift(-h)));
        let jd = (jp - jm) / (2.0 * h);
        let v = res.point_basis.transpose() * (jd * DVector::from_column_slice(&qdi));
        jdot_qd.rows_mut(d * i, d).copy_from(&v);
        off += n;
    }
    // Wdot^T xd: second difference of the contact points along the object's motion.
    let wdot_xd = (contact_points(model, &displaced(model, pose, twist, h)) - 2.0 * contact_points(model, pose)
        + contact_points(model, &displaced(model, pose, twist, -h)))
        / (h * h);
    let j = &config.jacobian;
    let w = &config.grasp_matrix;
    let size = nq + m + nc;
    let mut a = DMatrix::zeros(size, size);
    a.view_mut((0, 0), (nq, nq)).copy_from(&ws.mass_hand);
    a.view_mut((0, nq + m), (nq, nc)).copy_from(&j.transpose());
    a.view_mut((nq, nq), (m, m)).copy_from(&ws.mass_object);
    a.view_mut((nq, nq + m), (m, nc)).copy_from(&(-w));
    a.view_mut((nq + m, 0), (nc, nq)).copy_from(j);
    a.view_mut((nq + m, nq), (nc, m)).copy_from(&(-w.transpose()));
    let mut b = DVector::zeros(size);
    b.rows_mut(0, nq).copy_from(&(tau - &ws.bias_hand - &ws.gravity_hand));
    b.rows_mut(nq, m).copy_from(&(-&ws.bias_object - &ws.gravity_object));
    b.rows_mut(nq + m, nc).copy_from(&(wdot_xd - jdot_qd));
    let x = a.lu().solve(&b).expect("KKT system of a non-singular grasp is regular");
    (x.rows(nq, m).into_owned(), x.rows(nq + m, nc).into_owned(), x.rows(0, nq).into_owned())
}

#[test]
fn whole_system_equation_matches_constrained_lagrange() {
    for (k, (model, pose)) in scenes(13, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let nq = model.hand.dof();
        let twist = random_twist(300 + k as u64, m);
        let mut r = rng(400 + k as u64);
        let tau = DVector::from_fn(nq, |_, _| r.random_range(-0.5..0.5));
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &twist);
        let (xdd, fi) = solve_accelerations(&ws, m, &tau).expect("regular");
        let f = contact_forces(&ws, &config, &xdd, &fi);
        let (xdd_kkt, f_kkt) = kkt_accelerations(&model, &pose, &config, &twist, &tau);
        assert!((&xdd - &xdd_kkt).norm() < 1e-5 * xdd_kkt.norm().max(1.0), "scene {k}: xdd {xdd} vs {xdd_kkt}");
        assert!((&f - &f_kkt).norm() < 1e-5 * f_kkt.norm().max(1.0), "scene {k}: contact forces differ");
    }
}

#[test]
fn object_acceleration_map_equals_effective_inertia_form() {
    for (k, (model, pose)) in scenes(14, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &DVector::zeros(m));
        let bx = mass_system_inverse(&ws).expect("regular").rows(0, m).into_owned();
        // K = J^-1 W^T maps object twists to joint velocities; (M_O + K^T M_H K)^-1 K^T.
        let kmat = config.jacobian.clone().lu().solve(&config.grasp_matrix.transpose()).expect("regular J");
        let meff = &ws.mass_object + kmat.transpose() * &ws.mass_hand * &kmat;
        let expected = meff.try_inverse().expect("positive definite") * kmat.transpose();
        assert!(rel(&bx, &expected) < 1e-9, "scene {k}: B_x differs from the effective-inertia form");
    }
}

#[test]
fn physics_does_not_depend_on_the_internal_force_basis_or_right_inverse() {
    for (k, (model, pose)) in scenes(15, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let nq = model.hand.dof();
        let twist = random_twist(500 + k as u64, m);
        let mut r = rng(600 + k as u64);
        let tau = DVector::from_fn(nq, |_, _| r.random_range(-0.5..0.5));
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &twist);
        let (xdd, fi) = solve_accelerations(&ws, m, &tau).expect("regular");
        let f = contact_forces(&ws, &config, &xdd, &fi);
        let bx = mass_system_inverse(&ws).expect("regular").rows(0, m).into_owned();

        // Another basis E T (T random, invertible) and a weighted right inverse
        // W# = Q W^T (W Q W^T)^-1 with Q random symmetric positive definite.
        let ni = config.internal.dim();
        let t = DMatrix::from_fn(ni, ni, |i, j| if i == j { 2.0 } else { 0.0 } + r.random_range(-0.5..0.5));
        let nc = config.grasp_matrix.ncols();
        let a = DMatrix::from_fn(nc, nc, |_, _| r.random_range(-1.0..1.0));
        let q = &a * a.transpose() + DMatrix::identity(nc, nc);
        let w = &config.grasp_matrix;
        let mut alt = config.clone();
        alt.internal.basis = &config.internal.basis * t;
        alt.grasp_pinv = &q * w.transpose() * (w * &q * w.transpose()).try_inverse().expect("full rank");
        assert!((w * &alt.grasp_pinv - DMatrix::identity(m, m)).norm() < 1e-10);
        let ws2 = whole_system(&model, &alt, &twist);
        let (xdd2, fi2) = solve_accelerations(&ws2, m, &tau).expect("regular");
        let f2 = contact_forces(&ws2, &alt, &xdd2, &fi2);
        let bx2 = mass_system_inverse(&ws2).expect("regular").rows(0, m).into_owned();
        assert!(rel(&bx2, &bx) < 1e-9, "scene {k}: B_x depends on E or W#");
        assert!((&xdd2 - &xdd).norm() < 1e-9 * xdd.norm().max(1.0), "scene {k}: xdd depends on E or W#");
        assert!((&f2 - &f).norm() < 1e-9 * f.norm().max(1.0), "scene {k}: contact forces depend on E or W#");
    }
}

#[test]
fn internal_force_basis_is_in_the_null_space() {
    for (k, (model, pose)) in scenes(16, 4).into_iter().enumerate() {
        let config = configure(&model, &pose, None).expect("reachable");
        let we = &config.grasp_matrix * &config.internal.basis;
        assert!(we.norm() < 1e-12, "scene {k}: W E != 0");
        let m = model.restriction.twist_dim();
        assert!((&config.grasp_matrix * &config.grasp_pinv - DMatrix::identity(m, m)).norm() < 1e-10);
        assert_eq!(config.internal.dim(), config.grasp_matrix.ncols() - m);
    }
}

#[test]
fn rest_torques_balance_the_internal_force() {
    for (k, (model, pose)) in scenes(17, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &DVector::zeros(m));
        let eq = super::equilibrium::equilibrium(&model, &config, &ws);
        let (xdd, fi) = solve_accelerations(&ws, m, &eq.joint_torques).expect("regular");
        assert!(xdd.norm() < 1e-9, "scene {k}: the object accelerates at rest: {xdd}");
        assert!((&fi - &eq.internal_force).norm() < 1e-9 * eq.internal_force.norm().max(1.0));
        // The contact forces exert exactly the wrench that holds the object against gravity.
        let mut wrench = Vector3::zeros();
        for f in &eq.contact_forces {
            wrench += f;
        }
        assert!(
            (wrench + model.object.mass * model.gravity).norm() < 1e-9,
            "scene {k}: net contact force {wrench} does not balance gravity"
        );
    }
}

/// The planar and spatial scenes of [`scenes`] with redundant fingers (3 joints planar, 4 spatial).
fn redundant_scenes(seed: u64, count: usize) -> Vec<(SystemModel, ObjectPose)> {
    let mut r = rng(seed + 1_000);
    scenes(seed, count).into_iter().map(|(m, p)| (with_redundant_fingers(&mut r, &m, &p), p)).collect()
}

/// The scenes of [`scenes`] with fingertip spheres.
fn sphere_scenes(seed: u64, count: usize) -> Vec<(SystemModel, ObjectPose)> {
    let mut r = rng(seed + 2_000);
    scenes(seed, count).into_iter().map(|(m, p)| (with_fingertip_spheres(&mut r, &m, &p), p)).collect()
}

/// Redundant fingers with fingertip spheres.
fn redundant_sphere_scenes(seed: u64, count: usize) -> Vec<(SystemModel, ObjectPose)> {
    let mut r = rng(seed + 3_000);
    redundant_scenes(seed, count).into_iter().map(|(m, p)| (with_fingertip_spheres(&mut r, &m, &p), p)).collect()
}

fn random_vector(seed: u64, n: usize, scale: f64) -> DVector<f64> {
    let mut r = rng(seed);
    DVector::from_fn(n, |_, _| r.random_range(-scale..scale))
}

#[test]
fn general_form_on_square_fingers_is_eq7() {
    let all = scenes(21, 3).into_iter().chain(sphere_scenes(22, 2));
    for (k, (model, pose)) in all.enumerate() {
        let m = model.restriction.twist_dim();
        let twist = random_twist(700 + k as u64, m);
        let config = configure(&model, &pose, None).expect("reachable");
        assert_eq!(config.self_motion_dim(), 0);
        let paper = whole_system(&model, &config, &twist);
        let general = general_whole_system(&model, &config, &twist, &DVector::zeros(0));
        assert!(rel(&general.mass_system, &paper.mass_system) < 1e-12, "scene {k}: M_sys");
        let v = |x: &DVector<f64>| DMatrix::from_column_slice(x.len(), 1, x.as_slice());
        assert!(rel(&v(&general.bias_system), &v(&paper.bias_system)) < 1e-12, "scene {k}: h_sys");
        assert!((&general.gravity_system - &paper.gravity_system).norm() <= 1e-12 * paper.gravity_system.norm());
        assert!(rel(&v(&general.joint_velocities), &v(&paper.joint_velocities)) < 1e-12, "scene {k}: qd");
    }
}

#[test]
fn fingertip_spheres_touch_at_their_surface_and_keep_the_contact_point() {
    for (k, (model, pose)) in sphere_scenes(23, 3).into_iter().chain(redundant_sphere_scenes(24, 2)).enumerate() {
        let config = configure(&model, &pose, None).expect("reachable");
        for (i, finger) in model.hand.fingers.iter().enumerate() {
            let c = config.contact_points[i];
            let centre = c + finger.tip_radius * config.normals[i];
            assert!((config.finger_kinematics[i].tip - centre).norm() < 1e-12, "scene {k} finger {i}: centre");
            assert!((config.tip_contact_offsets[i].norm() - finger.tip_radius).abs() < 1e-12);
        }
        // At a displaced pose the same fingertip point (u) lies on the displaced contact: it is the
        // tip of the contact finger, which configure_near places there; the centre is then no
        // longer at c + r n in general (the sphere turns with the finger, no rolling).
        let m = model.restriction.twist_dim();
        let twist = random_twist(800 + k as u64, m);
        let moved = displaced(&model, &pose, &twist, 1e-3);
        let near = configure_near(&model, &moved, &config, None).expect("near");
        for (i, finger) in model.hand.fingers.iter().enumerate() {
            let cf = contact_finger(finger, &config.tip_contact_offsets[i]);
            let p = forward_kinematics(&cf, &near.finger_angles[i]).tip;
            assert!(
                (p - near.contact_points[i]).norm() < 1e-12,
                "scene {k} finger {i}: contact point left the contact"
            );
            assert_eq!(near.tip_contact_offsets[i], config.tip_contact_offsets[i]);
        }
    }
}

#[test]
fn joint_velocities_follow_the_object_and_the_self_motion() {
    let all = redundant_scenes(25, 3).into_iter().chain(redundant_sphere_scenes(26, 2)).chain(sphere_scenes(27, 2));
    for (k, (model, pose)) in all.enumerate() {
        let m = model.restriction.twist_dim();
        let twist = random_twist(900 + k as u64, m);
        let config = configure(&model, &pose, None).expect("reachable");
        let ns = config.self_motion_dim();
        let sd = random_vector(950 + k as u64, ns, 2.0);
        let ws = whole_system_with_self_motion(&model, &config, &twist, &sd);
        // J qd = W^T xd and Z^T qd = sd.
        let jqd = &config.jacobian * &ws.joint_velocities;
        assert!((&jqd - config.grasp_matrix.transpose() * &twist).norm() < 1e-12 * jqd.norm().max(1.0));
        let z = config.self_motion_basis();
        assert!((z.transpose() * &ws.joint_velocities - &sd).norm() < 1e-12 * sd.norm().max(1.0));
        assert!((&config.jacobian * &z).norm() < 1e-12, "scene {k}: J Z != 0");
        let h = 1e-6;
        let qp = configure_near(&model, &displaced(&model, &pose, &twist, h), &config, Some(&(&sd * h))).expect("near");
        let qm =
            configure_near(&model, &displaced(&model, &pose, &twist, -h), &config, Some(&(&sd * -h))).expect("near");
        let fd = (&qp.q - &qm.q) / (2.0 * h);
        assert!(
            (&fd - &ws.joint_velocities).norm() < 1e-6 * fd.norm().max(1.0),
            "scene {k}: qd = J# W^T xd + Z sd violated: {fd} vs {}",
            ws.joint_velocities
        );
    }
}

#[test]
fn generalised_eq7_matches_constrained_lagrange() {
    let all = redundant_scenes(28, 4).into_iter().chain(redundant_sphere_scenes(29, 2)).chain(sphere_scenes(30, 2));
    for (k, (model, pose)) in all.enumerate() {
        let m = model.restriction.twist_dim();
        let nq = model.hand.dof();
        let twist = random_twist(1000 + k as u64, m);
        let tau = random_vector(1100 + k as u64, nq, 0.5);
        let config = configure(&model, &pose, None).expect("reachable");
        let ns = config.self_motion_dim();
        let sd = random_vector(1200 + k as u64, ns, 2.0);
        let ws = whole_system_with_self_motion(&model, &config, &twist, &sd);
        assert_eq!(ws.mass_system.nrows(), ws.mass_system.ncols(), "M_sys is square");
        let (xdd, fi, sdd) = solve_accelerations_with_self_motion(&ws, m, &tau).expect("regular");
        assert_eq!(sdd.len(), ns);
        let f = contact_forces(&ws, &config, &xdd, &fi);
        let (xdd_kkt, f_kkt, qdd_kkt) = kkt_accelerations_full(&model, &pose, &config, &ws, &twist, &tau);
        assert!((&xdd - &xdd_kkt).norm() < 1e-5 * xdd_kkt.norm().max(1.0), "scene {k}: xdd {xdd} vs {xdd_kkt}");
        assert!((&f - &f_kkt).norm() < 1e-5 * f_kkt.norm().max(1.0), "scene {k}: contact forces differ");
        let sdd_kkt = config.self_motion_basis().transpose() * &qdd_kkt;
        assert!((&sdd - &sdd_kkt).norm() < 1e-5 * sdd_kkt.norm().max(1.0), "scene {k}: sdd {sdd} vs {sdd_kkt}");
        // The joint accelerations the simulation integrates,
        // qdd = J# W^T xdd + Z sdd + J# (Wdot^T xd - Jdot qd), are the KKT route's qdd.
        let qdd = &ws.object_to_joint_velocity * &xdd + config.self_motion_basis() * &sdd + &ws.joint_acceleration_bias;
        assert!((&qdd - &qdd_kkt).norm() < 1e-5 * qdd_kkt.norm().max(1.0), "scene {k}: qdd {qdd} vs {qdd_kkt}");
    }
}

#[test]
fn redundant_object_acceleration_map_equals_operational_space_form() {
    // An independent route: with the operational-space inertia L = (J M_H^-1 J^T)^-1 of the
    // contacts, f = L (J M_H^-1 tau - W^T xdd) and (M_O + W L W^T) xdd = W L J M_H^-1 tau (no
    // velocity or gravity), valid for any full-row-rank J.
    let all = redundant_scenes(31, 3).into_iter().chain(redundant_sphere_scenes(32, 2)).chain(scenes(33, 2));
    for (k, (model, pose)) in all.enumerate() {
        let m = model.restriction.twist_dim();
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &DVector::zeros(m));
        let bx = mass_system_inverse(&ws).expect("regular").rows(0, m).into_owned();
        let mh_inv = ws.mass_hand.clone().try_inverse().expect("M_H positive definite");
        let j = &config.jacobian;
        let w = &config.grasp_matrix;
        let l = (j * &mh_inv * j.transpose()).try_inverse().expect("full row rank");
        let meff = &ws.mass_object + w * &l * w.transpose();
        let expected = meff.try_inverse().expect("positive definite") * w * &l * j * &mh_inv;
        assert!(rel(&bx, &expected) < 1e-9, "scene {k}: B_x differs from the operational-space form");
    }
}

#[test]
fn rest_torques_hold_a_redundant_grasp() {
    for (k, (model, pose)) in redundant_scenes(34, 4).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let config = configure(&model, &pose, None).expect("reachable");
        let ws = whole_system(&model, &config, &DVector::zeros(m));
        let eq = super::equilibrium::equilibrium(&model, &config, &ws);
        let (xdd, fi, sdd) = solve_accelerations_with_self_motion(&ws, m, &eq.joint_torques).expect("regular");
        assert!(xdd.norm() < 1e-9, "scene {k}: the object accelerates at rest: {xdd}");
        assert!(sdd.norm() < 1e-9, "scene {k}: the fingers self-move at rest: {sdd}");
        assert!((&fi - &eq.internal_force).norm() < 1e-9 * eq.internal_force.norm().max(1.0));
    }
}

#[test]
fn redundant_posture_is_the_nearest_to_rest_on_the_contact() {
    use crate::hand::ik::{nearest_posture, project_onto_contact, rest_posture};
    for (k, (model, pose)) in redundant_scenes(35, 3).into_iter().enumerate() {
        let config = configure(&model, &pose, None).expect("reachable");
        let basis = &model.restriction.point_basis;
        for (i, finger) in model.hand.fingers.iter().enumerate() {
            let q = &config.finger_angles[i];
            let rest = config.rest_postures[i].clone().expect("redundant");
            assert_eq!(rest, rest_posture(finger, None));
            assert!((forward_kinematics(finger, q).tip - config.contact_points[i]).norm() <= 1e-12);
            let dist = |q: &[f64]| q.iter().zip(&rest).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            let z = &config.self_motion_bases[i];
            // First-order optimality, and no nearer posture along the self-motion nearby.
            let pull = DVector::from_iterator(q.len(), q.iter().zip(&rest).map(|(a, b)| b - a));
            assert!((z.transpose() * pull).norm() < 1e-8, "scene {k} finger {i}: not stationary");
            for step in [1e-3, -1e-3, 3e-2, -3e-2] {
                let mut other: Vec<f64> = q.iter().zip(z.column(0).iter()).map(|(a, b)| a + step * b).collect();
                let r =
                    project_onto_contact(finger, basis, &config.contact_points[i], &mut other, &vec![true; q.len()]);
                assert!(r < 1e-12);
                assert!(dist(&other) >= dist(q) - 1e-12, "scene {k} finger {i}: a nearer posture at step {step}");
            }
            // The rule is idempotent: with the found posture as rest it returns it.
            let again = nearest_posture(finger, i, basis, &config.contact_points[i], q).expect("converges");
            assert!(dist_between(&again.q, q) < 1e-9, "scene {k} finger {i}");
        }
    }
}

fn dist_between(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

#[test]
fn posture_rule_clamps_a_joint_at_its_limit() {
    use crate::hand::ik::nearest_posture;
    for (k, (model, pose)) in redundant_scenes(36, 2).into_iter().enumerate() {
        let config = configure(&model, &pose, None).expect("reachable");
        let rest = config.rest_postures[0].clone().expect("redundant");
        let q = config.finger_angles[0].clone();
        let last = q.len() - 1;
        // The last joint's upper limit just below the free optimum (same rest posture): the rule
        // stops the joint at the limit and still touches the contact.
        let mut finger = model.hand.fingers[0].clone();
        let bound = q[last] - 0.02;
        finger.links[last].limits.1 = bound;
        let basis = &model.restriction.point_basis;
        match nearest_posture(&finger, 0, basis, &config.contact_points[0], &rest) {
            Ok(sol) => {
                assert!(
                    (sol.q[last] - bound).abs() < 1e-12,
                    "scene {k}: joint not at its limit: {} vs {bound}",
                    sol.q[last]
                );
                assert!((forward_kinematics(&finger, &sol.q).tip - config.contact_points[0]).norm() <= 1e-12);
            }
            Err(e) => assert!(matches!(e, Infeasibility::JointLimit { .. }), "scene {k}: {e}"),
        }
    }
}

#[test]
fn given_joint_angles_are_used_and_checked() {
    let all = scenes(37, 2).into_iter().chain(redundant_scenes(38, 2)).chain(redundant_sphere_scenes(39, 1));
    for (k, (model, pose)) in all.enumerate() {
        let config = configure(&model, &pose, None).expect("reachable");
        let mut given = model.clone();
        for (f, q) in given.hand.fingers.iter_mut().zip(&config.finger_angles) {
            f.joint_angles = Some(q.clone());
        }
        let c = configure(&given, &pose, None).expect("the IK solution is a valid given posture");
        assert_eq!(c.finger_angles, config.finger_angles, "scene {k}");
        for (i, rest) in c.rest_postures.iter().enumerate() {
            if let Some(rest) = rest {
                assert_eq!(rest, &config.finger_angles[i], "scene {k}: the given angles are the rest posture");
            }
        }
        // Off the contact by about a millimetre: an infeasibility naming the finger and the distance.
        let mut off = given.clone();
        let q0 = off.hand.fingers[1].joint_angles.as_mut().expect("set");
        q0[0] += 0.05;
        match configure(&off, &pose, None) {
            Err(Infeasibility::GivenAnglesOffContact { finger: 1, distance_m }) => {
                assert!(distance_m > 1e-4 && distance_m < 0.05, "scene {k}: {distance_m}")
            }
            other => panic!("scene {k}: expected GivenAnglesOffContact, got {other:?}"),
        }
    }
}

#[test]
fn too_few_joints_stay_infeasible() {
    let (mut model, pose) = scenes(40, 1).remove(1);
    model.hand.fingers[0].links.pop();
    assert!(matches!(
        configure(&model, &pose, None),
        Err(Infeasibility::NonSquareJacobian { finger: 0, joints: 2, force_dim: 3 })
    ));
}
