//! The built-in scenarios with real hands and real objects: the TriFingerPro holding
//! the Factory 16 mm peg, and the Allegro hand holding the YCB sugar box. They check what a user
//! of these scenarios relies on: the grasp is feasible (reachable, within the joint and effort
//! limits, held at rest by the grip-force optimum), the reported Jacobians and mass matrix are
//! those of the loaded hand, and the whole scene moved rigidly keeps `c`.

use dynshape::analysis::{Analysis, analyze};
use dynshape::scenario::{self, BuiltScenario};
use dynshape::system::ObjectPose;

fn built(name: &str, overrides: &[&str]) -> BuiltScenario {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scenario::load(name, &ov).unwrap_or_else(|e| panic!("{name}: {e}"));
    scenario::build(&loaded.scenario).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn analysis(b: &BuiltScenario) -> Analysis {
    analyze(&b.model, &b.pose, &b.analysis_options())
}

#[test]
fn trifinger_peg_is_feasible_and_meets_the_plane_criterion() {
    let b = built("trifinger_peg", &[]);
    // The peg: 8000 kg/m^3 x 1.0016e-5 m^3 (the Factory MANIFEST).
    assert!((b.model.object.mass - 0.0801).abs() < 2e-4, "{}", b.model.object.mass);
    assert_eq!(b.model.hand.dof(), 9);
    let a = analysis(&b);
    assert!(a.feasible, "{:?}", a.reasons);
    let c = a.condition_number.expect("c");
    assert!(c > 1.5 && c.is_finite(), "c = {c}");
    assert_eq!(a.precision_within_tolerance, Some(true), "angle {:?}", a.precision_subspace_angle_deg);
    let grip = a.grip.as_ref().expect("max-margin grip");
    assert!(grip.holds && grip.best_margin_n > 0.0);
    assert!((grip.normal_forces_n.iter().sum::<f64>() - 6.0).abs() < 1e-6);
    // Each finger touches its contact with its 10 mm sphere: the sphere centre (the tip link's
    // origin) is 10 mm from the contact along the outward normal.
    for (k, c) in a.contacts.iter().enumerate() {
        let angles = &a.joint_angles.as_ref().expect("angles")[k];
        let kin = dynshape::hand::kinematics::forward_kinematics(&b.model.hand.fingers[k], angles);
        let centre: Vec<f64> = (0..3).map(|i| c.position[i] + 0.010 * c.normal[i]).collect();
        let d = ((kin.tip.x - centre[0]).powi(2) + (kin.tip.y - centre[1]).powi(2) + (kin.tip.z - centre[2]).powi(2))
            .sqrt();
        assert!(d < 1e-9, "finger {k}: sphere centre {d:e} m off");
    }
}

#[test]
fn allegro_sugar_box_is_feasible_with_redundant_fingers_within_effort_limits() {
    let b = built("allegro_sugar_box", &[]);
    assert_eq!(b.model.hand.fingers.len(), 4);
    assert!(b.model.hand.fingers.iter().all(|f| f.dof() == 4), "4 joints per finger");
    let a = analysis(&b);
    assert!(a.feasible, "{:?}", a.reasons);
    assert!(a.condition_number.expect("c").is_finite());
    for p in &a.finger_postures {
        assert_eq!(p.method, "nearest_to_rest");
        assert_eq!(p.self_motion_dim, 1);
    }
    // The rest torques are within the URDF's 0.7 N m, and a larger grip exceeds it at the thumb.
    for tau in a.joint_torques.as_ref().expect("torques") {
        assert!(tau.iter().all(|t| t.abs() <= 0.7), "{tau:?}");
    }
    let over = analysis(&built("allegro_sugar_box", &["grasp.grip_force=16"]));
    assert!(!over.feasible);
    assert!(over.reasons.iter().any(|r| r.message.contains("effort limit")), "{:?}", over.reasons);
}

#[test]
fn reported_jacobians_and_mass_matrix_are_those_of_the_loaded_hands() {
    for name in ["trifinger_peg", "allegro_sugar_box"] {
        let b = built(name, &[]);
        let a = analysis(&b);
        let fingers = a.fingers.as_ref().expect("per-finger report");
        let m = a.hand_mass_matrix.as_ref().expect("M_H");
        let mut off = 0;
        for (k, (f, model)) in fingers.iter().zip(&b.model.hand.fingers).enumerate() {
            assert_eq!(f.joint_names.len(), model.dof());
            assert!(
                f.joint_names.iter().all(|n| n.starts_with("finger_") || n.starts_with("joint_")),
                "{:?}",
                f.joint_names
            );
            let q = &a.joint_angles.as_ref().expect("angles")[k];
            let mh = dynshape::hand::dynamics::mass_matrix(model, q);
            for i in 0..model.dof() {
                for j in 0..model.dof() {
                    assert_eq!(m[off + i][off + j], mh[(i, j)], "{name} finger {k}");
                }
            }
            off += model.dof();
        }
    }
}

#[test]
fn moving_the_whole_scene_rigidly_keeps_c() {
    // The hand's root pose and the object pose turned and shifted together: same grasp, same c.
    for name in ["trifinger_peg", "allegro_sugar_box"] {
        let b0 = built(name, &[]);
        let c0 = analysis(&b0).condition_number.expect("c");
        let rpy = [0.3, -0.2, 0.7];
        let shift = nalgebra::Vector3::new(0.05, -0.02, 0.1);
        let r = dynshape::rotation::from_rpy(&nalgebra::Vector3::new(rpy[0], rpy[1], rpy[2]));
        let root = format!(
            "hand.root_pose={{ position = [{}, {}, {}], rotation = [{}, {}, {}] }}",
            shift.x, shift.y, shift.z, rpy[0], rpy[1], rpy[2]
        );
        let g = r * b0.model.gravity;
        let gravity = format!("gravity=[{}, {}, {}]", g.x, g.y, g.z);
        let mut b = built(name, &[&root, &gravity]);
        b.pose = ObjectPose { position: r * b0.pose.position + shift, rotation: r * b0.pose.rotation };
        let a = analysis(&b);
        assert!(a.feasible, "{name}: {:?}", a.reasons);
        let c = a.condition_number.expect("c");
        assert!((c - c0).abs() <= 1e-6 * c0, "{name}: c {c} vs {c0}");
    }
}

#[test]
fn trifinger_peg_simulation_follows_the_linear_model_under_a_small_constant_torque() {
    // One deterministic run of the nonlinear dynamics (URDF hand, sphere contacts fixed in the
    // fingertips, mesh object, gravity) against the linear model's exact response to the same
    // torque: the difference is second order in the amplitude, so it halves with the torque.
    use dynshape::simulation::disturbance::{DisturbanceKind, DisturbanceModel};
    use dynshape::simulation::dynamics::SimulationOptions;
    use dynshape::simulation::monte_carlo::monte_carlo;
    let b = built("trifinger_peg", &[]);
    let direction = [1.0, -0.5, 0.7, 0.3, 0.2, -0.8, -0.4, 0.6, 0.1];
    let run = |amplitude: f64| {
        let spec = DisturbanceModel {
            kind: DisturbanceKind::Constant,
            torque_nm: direction.iter().map(|d| d * amplitude).collect(),
            horizon_s: 0.005,
            ..DisturbanceModel::default()
        };
        let mc = monte_carlo(&b.model, &b.pose, &spec, &SimulationOptions::new(1e-4, 0), &|_| {}).expect("runs");
        let det = mc.deterministic.expect("a deterministic run");
        let nl = det.nonlinear_displacement_m.clone().expect("completed");
        let with_internal = det.linear.last().expect("linear responses").relative_difference.expect("moved");
        (with_internal, nl)
    };
    let (r1, nl1) = run(2e-3);
    let (r2, nl2) = run(1e-3);
    let dx = nl1.iter().map(|v| v * v).sum::<f64>().sqrt();
    eprintln!("trifinger_peg: |dx| {dx:.3e} m, relative difference {r1:.3e} at 2e-3 N m, {r2:.3e} at 1e-3 N m");
    assert!(dx > 1e-7, "the torque moves the peg: {dx:e} m");
    assert!(r1 < 0.02, "nonlinear vs linear: {r1:e}");
    assert!((r2 / r1 - 0.5).abs() < 0.15, "not second order: {r1:e} -> {r2:e}");
    assert!((nl1[0] / nl2[0] - 2.0).abs() < 4.0 * r1 + 1e-9);
}
