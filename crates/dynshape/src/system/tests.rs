//! Property tests of the whole-system model on seeded random hands and grasps: the kinematic
//! constraint (1) against finite differences, eq. (7) against an independent constrained
//! Lagrange (KKT) derivation, the effective-inertia form of the object acceleration map, and the
//! independence of the physics from the choice of `E` and of the right inverse of `W`.

use nalgebra::{DMatrix, DVector, Vector3};
use rand::RngExt;

use super::configuration::{GraspConfiguration, configure};
use super::whole_system::{contact_forces, mass_system_inverse, solve_accelerations, whole_system};
use super::{ObjectPose, SystemModel};
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::testing::{random_planar_scene, random_spatial_scene, rng};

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
    let res = &model.restriction;
    let d = res.point_dim();
    let ws = whole_system(model, config, twist);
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
    (x.rows(nq, m).into_owned(), x.rows(nq + m, nc).into_owned())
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
