//! Tests of the 3-D task criterion (precision axis or plane), the pose output `[dp; L dtheta]` and
//! the checkable per-finger output: principal angles against closed forms, the criterion against
//! the paper's angle and the plane normals, `P` against finite differences of the task frame, the
//! limit `L -> 0`, rigid motions of the scene, a planar scene carried into a tilted plane, the
//! Monte Carlo spread against the linear prediction, and the reported Jacobians and mass matrices.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::covariance::discretize;
use super::linearization::{LinearModel, restrict_output, task_point_and_map};
use super::output_controllability::{NConvention, output_controllability};
use super::precision::{largest_principal_angle_deg, orthonormalize};
use crate::analysis::{AnalysisOptions, analysis_data, analyze, contact_point_jacobian, line_angle_deg};
use crate::error::Error;
use crate::hand::dynamics::mass_matrix;
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::rotation::{axis_angle, from_rpy, rotation_difference};
use crate::scenario::{self, BuiltScenario};
use crate::simulation::disturbance::{DisturbanceKind, DisturbanceModel, draw};
use crate::simulation::dynamics::{SimulationOptions, simulate, start_at_rest, task_displacement};
use crate::simulation::monte_carlo::monte_carlo;
use crate::space::Restriction;
use crate::system::{ObjectPose, StiffnessModel, SystemModel, TaskOutput};
use crate::testing::{
    random_configuration, random_planar_scene, random_rotation, random_spatial_finger, random_spatial_scene,
    random_urdf_finger, rng,
};

/// A built-in scenario with overrides, loaded and built; `edit` changes the loaded scenario first
/// (an override cannot remove a key such as the prism's explicit `precision_axis`).
fn built_with(
    name: &str,
    overrides: &[&str],
    edit: impl FnOnce(&mut scenario::Scenario),
) -> Result<BuiltScenario, Error> {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut loaded = scenario::load(name, &o).expect("built-in scenario loads");
    edit(&mut loaded.scenario);
    scenario::build(&loaded.scenario)
}

fn prism_with(overrides: &[&str], edit: impl FnOnce(&mut scenario::Scenario)) -> BuiltScenario {
    built_with("three_finger_prism", overrides, edit).expect("builds")
}

fn pose_output(l: f64) -> TaskOutput {
    TaskOutput::Pose { characteristic_length_m: l }
}

/// The whole scene moved rigidly by `x -> r x + t`, analysed in `restriction`.
fn moved(
    model: &SystemModel,
    pose: &ObjectPose,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    restriction: Restriction,
) -> (SystemModel, ObjectPose) {
    let mut m = model.clone();
    for f in m.hand.fingers.iter_mut() {
        f.base_position = r * f.base_position + t;
        f.base_rotation = r * f.base_rotation;
    }
    m.gravity = r * model.gravity;
    m.restriction = restriction;
    (m, ObjectPose { position: r * pose.position + t, rotation: r * pose.rotation })
}

/// `a` equals `b` or `-b` to `tol` (singular vectors are lines).
fn same_up_to_sign(a: &DVector<f64>, b: &DVector<f64>, tol: f64) -> bool {
    (a - b).norm() < tol || (a + b).norm() < tol
}

#[test]
fn principal_angle_of_two_lines_is_their_angle() {
    let mut g = rng(91);
    for k in 0..20 {
        let a = random_rotation(&mut g).column(0).into_owned();
        // Nearly parallel pairs too, where acos of the cosine would lose half the digits.
        let b = if k % 2 == 0 {
            random_rotation(&mut g).column(0).into_owned()
        } else {
            (a + a.cross(&Vector3::x()).normalize() * 1e-9 * k as f64).normalize()
        };
        let q1 = DMatrix::from_column_slice(3, 1, a.as_slice());
        let q2 = DMatrix::from_column_slice(3, 1, (-b).as_slice());
        let ours = largest_principal_angle_deg(&q1, &q2).unwrap();
        let lines = line_angle_deg(&a, &b);
        // Rounding: a few ulps of the unit vectors, 1e-15 rad, whatever the angle.
        assert!((ours - lines).abs() <= 1e-12 * lines + 1e-13, "{ours} vs {lines}");
    }
}

#[test]
fn principal_angle_of_two_planes_is_the_dihedral_angle_whatever_the_bases() {
    let mut g = rng(92);
    for alpha in [1e-7, 0.01, 0.3, 1.0, 1.5, std::f64::consts::FRAC_PI_2] {
        // span(e1, e2) and span(e1, cos(a) e2 + sin(a) e3): principal angles 0 and alpha.
        let p1 = DMatrix::from_column_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let p2 = DMatrix::from_column_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, alpha.cos(), alpha.sin()]);
        let direct = largest_principal_angle_deg(&p1, &p2).unwrap();
        assert!((direct - alpha.to_degrees()).abs() < 1e-12 * alpha.to_degrees() + 1e-13, "{direct}");
        // Other orthonormal bases of the same planes (a 2x2 rotation of the columns), the whole
        // space rotated, and the planes embedded in 6 coordinates: the same angle.
        let mix = |b: f64| DMatrix::from_row_slice(2, 2, &[b.cos(), -b.sin(), b.sin(), b.cos()]);
        let r = random_rotation(&mut g);
        let r = DMatrix::from_fn(3, 3, |i, j| r[(i, j)]);
        let mut e1 = DMatrix::zeros(6, 2);
        let mut e2 = DMatrix::zeros(6, 2);
        e1.view_mut((2, 0), (3, 2)).copy_from(&(&r * &p1 * mix(0.7)));
        e2.view_mut((2, 0), (3, 2)).copy_from(&(&r * &p2 * mix(-2.1)));
        let turned = largest_principal_angle_deg(&e1, &e2).unwrap();
        assert!((turned - direct).abs() < 1e-12 * direct + 1e-12, "{turned} vs {direct}");
    }
    // A subspace against itself: exactly zero is not required, but round-off only.
    let q = orthonormalize(&DMatrix::from_column_slice(4, 2, &[1.0, 2.0, 3.0, 4.0, -1.0, 0.5, 2.0, 0.0])).unwrap();
    assert!(largest_principal_angle_deg(&q, &q).unwrap() < 1e-12);
    assert!(largest_principal_angle_deg(&q, &q.columns(0, 1).into_owned()).is_err(), "k differs");
}

#[test]
fn axis_criterion_is_the_papers_angle() {
    let mut g = rng(93);
    for k in 0..6 {
        let (model, pose) =
            if k % 2 == 0 { random_planar_scene(&mut g, k % 3 == 0) } else { random_spatial_scene(&mut g, true) };
        let options =
            AnalysisOptions { convention: NConvention::TimeScaled { time_unit_s: 0.01 }, ..Default::default() };
        let a = analyze(&model, &pose, &options);
        let paper = a.min_vector_to_precision_axis_deg.expect("an angle");
        let ours = a.precision_subspace_angle_deg.expect("an angle");
        assert!((ours - paper).abs() < 1e-10, "scene {k}: {ours} vs {paper}");
        assert_eq!(a.precision_within_tolerance, Some(paper <= 5.0));
        assert_eq!(a.angle_tolerance_deg, 5.0);
        assert_eq!(a.precision_subspace.len(), 1);
    }
}

#[test]
fn plane_criterion_is_the_angle_between_the_normals() {
    // In 3-D, the span of the two smallest singular vectors is the plane normal to u_max, and the
    // largest principal angle between two planes is the angle between their normals.
    for (plane, normal_axis) in [("xy", 2), ("yz", 0), ("xz", 1), ("zx", 1)] {
        let b = prism_with(&[], |s| {
            s.task.precision_axis = None;
            s.task.precision_plane = Some(plane.to_string());
        });
        assert_eq!(b.model.task.precision_axes().len(), 2);
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        assert!(a.feasible, "{:?}", a.reasons);
        let umax = Vector3::from_column_slice(&a.max_singular_vector);
        let normal: Vector3<f64> = (b.pose.rotation * b.model.task.rotation).column(normal_axis).into();
        let expected = line_angle_deg(&umax, &normal);
        let ours = a.precision_subspace_angle_deg.expect("an angle");
        assert!((ours - expected).abs() < 1e-9, "{plane}: {ours} vs {expected}");
        assert_eq!(a.precision_within_tolerance, Some(ours <= 5.0));
        assert!(a.min_vector_to_precision_axis_deg.is_none());
        // The subspace reported is the two task axes in the hand frame, orthonormal.
        let s: Vec<Vector3<f64>> = a.precision_subspace.iter().map(|v| Vector3::from_column_slice(v)).collect();
        assert!(
            (s[0].dot(&s[1])).abs() < 1e-12
                && (s[0].cross(&s[1]).normalize() - normal).norm().min((s[0].cross(&s[1]).normalize() + normal).norm())
                    < 1e-12
        );
    }
    let b = prism_with(&["task.angle_tolerance_deg=60.0"], |_| {});
    assert_eq!(analyze(&b.model, &b.pose, &b.analysis_options()).angle_tolerance_deg, 60.0);
}

/// The field of an [`Error::InvalidField`].
fn field_of(e: &Error) -> &str {
    match e {
        Error::InvalidField { field, .. } => field,
        other => panic!("not an invalid field: {other}"),
    }
}

#[test]
fn bad_task_settings_are_errors_naming_the_field() {
    let plane = |s: &mut scenario::Scenario| {
        s.task.precision_axis = None;
        s.task.precision_plane = Some("xy".into());
    };
    let cases: Vec<(&str, Vec<&str>, bool, &str)> = vec![
        ("three_finger_prism", vec!["task.precision_plane=\"xy\""], false, "task.precision_plane"),
        ("hexagon", vec!["task.precision_plane=\"xy\""], true, "task.precision_plane"),
        ("three_finger_prism", vec!["task.precision_plane=\"xx\""], true, "task.precision_plane"),
        ("three_finger_prism", vec!["task.precision_plane=\"xyz\""], true, "task.precision_plane"),
        ("three_finger_prism", vec!["task.precision_plane=\"ab\""], true, "task.precision_plane"),
        ("hexagon", vec!["task.precision_axis=\"z\""], false, "task.precision_axis"),
        ("hexagon", vec!["task.output=\"pose\""], false, "task.characteristic_length_m"),
        ("hexagon", vec!["task.characteristic_length_m=0.05"], false, "task.characteristic_length_m"),
        (
            "hexagon",
            vec!["task.output=\"pose\"", "task.characteristic_length_m=-1.0"],
            false,
            "task.characteristic_length_m",
        ),
        (
            "hexagon",
            vec!["task.output=\"pose\"", "task.characteristic_length_m=nan"],
            false,
            "task.characteristic_length_m",
        ),
        ("hexagon", vec!["task.output=\"orientation\""], false, "task.output"),
        ("hexagon", vec!["task.angle_tolerance_deg=0.0"], false, "task.angle_tolerance_deg"),
        ("hexagon", vec!["task.angle_tolerance_deg=91.0"], false, "task.angle_tolerance_deg"),
        ("hexagon", vec!["task.angle_tolerance_deg=nan"], false, "task.angle_tolerance_deg"),
    ];
    for (name, overrides, as_plane, field) in cases {
        let r = if as_plane {
            built_with(name, &overrides, |s| {
                let p = s.task.precision_plane.take();
                plane(s);
                if p.is_some() {
                    s.task.precision_plane = p;
                }
            })
        } else {
            built_with(name, &overrides, |_| {})
        };
        let e = r.err().unwrap_or_else(|| panic!("{name} {overrides:?} must be an error"));
        assert_eq!(field_of(&e), field, "{name} {overrides:?}: {e}");
    }
}

/// The task point (hand frame) and task-frame rotation of `model` at `pose`.
fn task_frame_at(model: &SystemModel, pose: &ObjectPose) -> (Vector3<f64>, Matrix3<f64>) {
    (pose.transform_point(&model.task.point), pose.rotation * model.task.rotation)
}

#[test]
fn pose_map_is_the_derivative_of_the_task_frame() {
    let mut g = rng(94);
    for k in 0..4 {
        let (mut model, pose) =
            if k % 2 == 0 { random_planar_scene(&mut g, false) } else { random_spatial_scene(&mut g, false) };
        model.task.output = pose_output(0.04);
        let data = analysis_data(&model, &pose, &AnalysisOptions::default()).expect("feasible");
        let (point, p) = task_point_and_map(&model, &data.config);
        let m = model.restriction.twist_dim();
        assert_eq!(p.shape(), (m, m), "3 rows in a plane, 6 in space");
        let (p0, r0) = task_frame_at(&model, &pose);
        assert!((point - p0).norm() < 1e-15);
        let h = 1e-6;
        for c in 0..m {
            let mut e = DVector::zeros(m);
            e[c] = h;
            let t = model.restriction.embed_twist(&e);
            let y = |s: f64| {
                let q = pose.displaced(&(t.fixed_rows::<3>(0) * s), &(t.fixed_rows::<3>(3) * s));
                let (pt, rt) = task_frame_at(&model, &q);
                restrict_output(&model, &(pt - p0), &rotation_difference(&rt, &r0))
            };
            let fd = (y(1.0) - y(-1.0)) / (2.0 * h);
            assert!((&fd - p.column(c)).norm() < 1e-8, "scene {k} column {c}: {fd} vs {}", p.column(c));
        }
    }
}

/// `N` of `model` at `pose` for the output currently set.
fn n_of(model: &SystemModel, pose: &ObjectPose, options: &AnalysisOptions) -> (LinearModel, DMatrix<f64>, Vec<f64>) {
    let data = analysis_data(model, pose, options).expect("feasible");
    let oc = output_controllability(&data.linear, options.convention);
    (data.linear, oc.matrix, oc.singular_values)
}

#[test]
fn pose_output_tends_to_the_position_output_as_the_length_vanishes() {
    // N_pose = [N_pos; L R] with R the rotation rows of N per unit L, so N_pose^T N_pose =
    // N_pos^T N_pos + L^2 R^T R: by Weyl's inequality the d largest squared singular values lie
    // in [sigma_i^2, sigma_i^2 + L^2 |R|^2], and the other m - d singular values are at most
    // L |R|. Hence sigma_1 / sigma_d -> c of the position output, while the pose output's own c
    // grows like 1/L.
    let mut g = rng(95);
    let (planar, planar_pose) = random_planar_scene(&mut g, true);
    let prism = prism_with(&[], |_| {});
    let cases = [
        (planar, planar_pose, AnalysisOptions::default()),
        (prism.model.clone(), prism.pose, prism.analysis_options()),
    ];
    for (k, (model, pose, options)) in cases.iter().enumerate() {
        let (_, n_pos, s_pos) = n_of(model, pose, options);
        let d = model.restriction.point_dim();
        let c_pos = s_pos[0] / s_pos[d - 1];
        let mut previous_gap = f64::INFINITY;
        for l in [1e-2, 1e-4, 1e-6] {
            let mut m = model.clone();
            m.task.output = pose_output(l);
            let (_, n_pose, s_pose) = n_of(&m, pose, options);
            let top = n_pose.rows(0, d).into_owned();
            assert!((&top - &n_pos).norm() <= 1e-14 * n_pos.norm(), "scene {k}: position rows changed");
            let r_norm = crate::linalg::singular_values(&(n_pose.rows(d, n_pose.nrows() - d) / l)).unwrap()[0];
            let slack = 1e-12 * s_pos[0] * s_pos[0];
            for i in 0..d {
                let grow = s_pose[i] * s_pose[i] - s_pos[i] * s_pos[i];
                assert!(grow >= -slack && grow <= l * l * r_norm * r_norm + slack, "scene {k}, L {l}: sigma_{i}");
            }
            for s in &s_pose[d..] {
                assert!(*s <= l * r_norm * (1.0 + 1e-12), "scene {k}, L {l}: {s} > L |R|");
            }
            let gap = (s_pose[0] / s_pose[d - 1] - c_pos).abs();
            assert!(gap <= previous_gap, "scene {k}: the position block's c must converge");
            previous_gap = gap;
            if l == 1e-6 {
                assert!(gap < 1e-6 * c_pos, "scene {k}: {gap}");
            }
        }
    }
}

#[test]
fn moving_the_whole_scene_keeps_the_pose_output_c_and_rotates_both_parts() {
    let mut g = rng(96);
    let options = AnalysisOptions { convention: NConvention::TimeScaled { time_unit_s: 0.01 }, ..Default::default() };
    for k in 0..3 {
        let (mut model, pose) = random_spatial_scene(&mut g, true);
        model.task.output = pose_output(0.05);
        let r = random_rotation(&mut g);
        let (m2, p2) = moved(&model, &pose, &r, &Vector3::new(0.01, -0.02, 0.03), Restriction::spatial());
        let a = analyze(&model, &pose, &options);
        let b = analyze(&m2, &p2, &options);
        let (ca, cb) = (a.condition_number.unwrap(), b.condition_number.unwrap());
        assert!((ca - cb).abs() < 1e-7 * ca, "scene {k}: c {ca} vs {cb}");
        assert_eq!(a.singular_vectors.len(), 6);
        for (u, v) in a.singular_vectors.iter().zip(&b.singular_vectors) {
            assert!((u.singular_value - v.singular_value).abs() < 1e-7 * a.singular_values[0]);
            let stack = |t: &[f64], w: &[f64]| DVector::from_iterator(6, t.iter().chain(w).copied());
            let ru = stack(
                (r * Vector3::from_column_slice(&u.translation)).as_slice(),
                (r * Vector3::from_column_slice(u.rotation.as_ref().unwrap())).as_slice(),
            );
            let vv = stack(&v.translation, v.rotation.as_ref().unwrap());
            assert!(same_up_to_sign(&ru, &vv, 1e-5), "scene {k}: {ru} vs {vv}");
        }
    }
}

#[test]
fn planar_pose_output_equals_its_copy_in_a_tilted_plane_of_space() {
    let mut g = rng(97);
    for k in 0..3 {
        let (mut model, pose) = random_planar_scene(&mut g, k != 0);
        model.task.output = pose_output(0.03);
        let r = from_rpy(&Vector3::new(0.4 + k as f64, -0.7, 1.1));
        let (m2, p2) = moved(&model, &pose, &r, &Vector3::new(0.0, 0.01, 0.02), Restriction::plane(&r));
        let options = AnalysisOptions::default();
        let (la, na, sa) = n_of(&model, &pose, &options);
        let (lb, _, sb) = n_of(&m2, &p2, &options);
        assert_eq!(na.nrows(), 3, "[dx, dy, L dphi]");
        for (x, y) in sa.iter().zip(&sb) {
            assert!((x - y).abs() < 1e-8 * sa[0], "scene {k}: {sa:?} vs {sb:?}");
        }
        // In the plane's own coordinates the two maps are the same, rotation row included.
        assert!((&la.output_map - &lb.output_map).norm() < 1e-12, "scene {k}: P differs");
        let a = analyze(&model, &pose, &options);
        let b = analyze(&m2, &p2, &options);
        for (u, v) in a.singular_vectors.iter().zip(&b.singular_vectors) {
            let tu = r * Vector3::new(u.translation[0], u.translation[1], 0.0);
            let uu = DVector::from_vec(vec![tu.x, tu.y, tu.z, u.rotation.as_ref().unwrap()[0]]);
            let vv = DVector::from_iterator(4, v.translation.iter().chain(v.rotation.as_ref().unwrap()).copied());
            assert!(same_up_to_sign(&uu, &vv, 1e-6), "scene {k}: {uu} vs {vv}");
        }
    }
}

/// The linear model's response to one run's draws (see `simulation::monte_carlo`'s tests).
fn linear_response(
    lin: &LinearModel,
    signal: &crate::simulation::disturbance::DisturbanceSignal,
    h: f64,
) -> DVector<f64> {
    let m = lin.stiffness.nrows();
    let (phi, gamma) = discretize(lin, h * signal.period_steps as f64);
    let mut z = DVector::zeros(2 * m);
    for d in &signal.draws {
        z = &phi * z + &gamma * d;
    }
    &lin.output_map * z.rows(0, m)
}

#[test]
fn pose_output_monte_carlo_on_the_prism_follows_the_linear_model() {
    // The paper's disturbance scaled down to the linear range; L = 0.05 m makes the rotation rows
    // as large as the translation rows.
    let b = prism_with(&["task.output=\"pose\"", "task.characteristic_length_m=0.05"], |_| {});
    let (model, pose) = (&b.model, &b.pose);
    assert_eq!(model.task.output, pose_output(0.05));
    let spec = DisturbanceModel {
        kind: DisturbanceKind::WhiteNoise,
        variance: 0.02e-6,
        horizon_s: 0.01,
        sample_period_s: 1e-3,
        runs: 80,
        seed: 12,
    };
    let h = 1e-4;
    // Run by run, without sampling error: the nonlinear output (rotation vector of
    // R_task(t) R_task(0)^T times L included) against the linear response.
    let options = AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..b.analysis_options() };
    let data = analysis_data(model, pose, &options).unwrap();
    let start = start_at_rest(model, pose).unwrap();
    let (p0, _) = task_point_and_map(model, &data.config);
    for r in 0..2 {
        let signal = draw(&spec, model.hand.dof(), h, r).unwrap();
        let tr = simulate(model, &start, &signal, spec.horizon_s, &SimulationOptions::new(h, 0)).unwrap();
        let nl = task_displacement(model, &tr, &[p0.x, p0.y, p0.z]).unwrap();
        assert_eq!(nl.len(), 6);
        let lin = linear_response(&data.linear, &signal, h);
        let rel = (&nl - &lin).norm() / nl.norm();
        assert!(rel < 2e-3, "run {r}: nonlinear vs linear {rel:e}");
        assert!(nl.rows(3, 3).norm() > 0.1 * nl.rows(0, 3).norm(), "the rotation rows must carry signal");
    }
    let mut sim = SimulationOptions::new(h, 0);
    sim.convention = b.analysis_options().convention;
    let mc = monte_carlo(model, pose, &spec, &sim, &|_| {}).unwrap();
    assert_eq!(mc.completed_runs, spec.runs);
    assert!(mc.displacements_m.iter().all(|d| d.len() == 6));
    let with_k = &mc.predictions[1];
    assert_eq!(with_k.stiffness_model, StiffnessModel::WithInternalForce);
    assert_eq!(with_k.likelihood_ratio_dof, 21);
    eprintln!(
        "pose output: variance ratios {:?}, LR {:?} / {:.2}, mean {:?} / {:.2}",
        with_k.axes.iter().map(|a| a.variance_ratio).collect::<Vec<_>>(),
        with_k.likelihood_ratio,
        with_k.likelihood_ratio_critical,
        with_k.mean_statistic,
        with_k.mean_critical
    );
    assert!(with_k.agrees, "{with_k:?}");
    assert!(with_k.axes.iter().all(|a| a.within), "{:?}", with_k.axes);
}

#[test]
fn reported_jacobians_and_mass_matrices_are_checkable() {
    for name in ["hexagon", "three_finger_prism"] {
        let b = built_with(name, &[], |_| {}).unwrap();
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).unwrap();
        let fingers = a.fingers.as_ref().expect("per-finger output");
        let m_h = a.hand_mass_matrix.as_ref().expect("M_H");
        let nq = b.model.hand.dof();
        assert_eq!(m_h.len(), nq);
        let mut off = 0;
        for (i, (fr, finger)) in fingers.iter().zip(&b.model.hand.fingers).enumerate() {
            let n = finger.dof();
            assert_eq!(fr.name, finger.name);
            let names: Vec<&str> = finger.links.iter().map(|l| l.name.as_str()).collect();
            assert_eq!(fr.joint_names, names);
            assert_eq!(fr.joint_names[0], format!("{}_joint0", finger.name), "{name}: the paper's fingers' names");
            assert_eq!(fr.joint_angles, data.config.finger_angles[i]);
            assert_eq!(fr.contact_jacobian.len(), 3, "{name}: 3 rows even in a plane");
            // Central differences of the forward kinematics (error ~ h^2 |d^3 p / dq^3|).
            let q = &fr.joint_angles;
            let h = 1e-6;
            for j in 0..n {
                let tip = |s: f64| {
                    let mut qq = q.clone();
                    qq[j] += s * h;
                    forward_kinematics(finger, &qq).tip
                };
                let fd = (tip(1.0) - tip(-1.0)) / (2.0 * h);
                for row in 0..3 {
                    assert!((fr.contact_jacobian[row][j] - fd[row]).abs() < 1e-8, "{name} finger {i} J[{row}][{j}]");
                }
            }
            // The restricted rows the analysis used are this Jacobian projected.
            let jac = DMatrix::from_fn(3, n, |r, c| fr.contact_jacobian[r][c]);
            let d = b.model.restriction.point_dim();
            let used = data.config.jacobian.view((d * i, off), (d, n)).into_owned();
            assert!((b.model.restriction.point_matrix().transpose() * jac - used).norm() < 1e-15);
            let m = mass_matrix(finger, q);
            // This finger's rows of M_H: its block, zero elsewhere (block diagonal).
            for r in off..off + n {
                for c in 0..nq {
                    let inside = (off..off + n).contains(&c);
                    let expected = if inside { m[(r - off, c - off)] } else { 0.0 };
                    assert_eq!(m_h[r][c], expected, "{name}: M_H[{r}][{c}]");
                    if inside {
                        assert_eq!(fr.mass_matrix[r - off][c - off], expected);
                    }
                }
            }
            off += n;
        }
        // The JSON carries them (row-major arrays).
        let v = serde_json::to_value(&a).unwrap();
        assert_eq!(v["fingers"][0]["contact_jacobian"].as_array().map(Vec::len), Some(3));
        assert_eq!(v["hand_mass_matrix"].as_array().map(Vec::len), Some(nq));
    }
}

#[test]
fn contact_point_jacobian_of_a_fingertip_sphere_is_the_derivative_of_a_point_fixed_in_it() {
    let mut g = rng(98);
    for k in 0..6 {
        let mut finger = if k % 2 == 0 { random_spatial_finger(&mut g) } else { random_urdf_finger(&mut g) };
        finger.tip_radius = 0.008;
        let q = random_configuration(&mut g, &finger);
        let kin = forward_kinematics(&finger, &q);
        let last = *kin.link_rotations.last().unwrap();
        // A contact on the sphere: the tip point minus the radius along some direction.
        let contact = kin.tip - random_rotation(&mut g).column(0) * finger.tip_radius;
        let fixed = last.transpose() * (contact - kin.tip);
        let jac = contact_point_jacobian(&finger, &kin, &contact);
        let h = 1e-6;
        for j in 0..finger.dof() {
            let point = |s: f64| {
                let mut qq = q.clone();
                qq[j] += s * h;
                let kk = forward_kinematics(&finger, &qq);
                kk.tip + kk.link_rotations.last().unwrap() * fixed
            };
            let fd = (point(1.0) - point(-1.0)) / (2.0 * h);
            assert!((jac.column(j) - fd).norm() < 1e-8, "finger {k} joint {j}");
        }
        // Without a radius it is the fingertip Jacobian, bit for bit.
        finger.tip_radius = 0.0;
        let tip = tip_jacobian(&finger, &kin);
        let point_tip = contact_point_jacobian(&finger, &kin, &contact);
        assert!(point_tip.iter().zip(tip.iter()).all(|(a, b)| a == b));
    }
}

#[test]
fn the_pose_output_rotation_vector_is_the_rotation_of_the_task_frame() {
    // The measured orientation error is the rotation vector of R_task(t) R_task(0)^T: a known
    // rotation of the object about a known axis comes back as that axis times the angle times L.
    let b = prism_with(&["task.output=\"pose\"", "task.characteristic_length_m=0.1"], |_| {});
    let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
    let turned = axis_angle(&axis, 0.02) * b.pose.rotation;
    let (p0, r0) = task_frame_at(&b.model, &b.pose);
    let (p1, r1) = task_frame_at(&b.model, &ObjectPose { position: b.pose.position, rotation: turned });
    let y = restrict_output(&b.model, &(p1 - p0), &rotation_difference(&r1, &r0));
    assert!((y.rows(3, 3) - axis * 0.02 * 0.1).norm() < 1e-15);
}

#[test]
fn the_text_summary_prints_the_plane_criterion_the_pose_parts_and_the_jacobians() {
    let b = prism_with(&["task.output=\"pose\"", "task.characteristic_length_m=0.05"], |s| {
        s.task.precision_axis = None;
        s.task.precision_plane = Some("xy".into());
    });
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    let text = crate::report::AnalysisSummary { origin: "test", analysis: &a, elapsed_s: 0.0 }.to_string();
    let angle = a.precision_subspace_angle_deg.expect("an angle");
    assert!(text.contains(&format!("precision plane vs 2 smallest singular vectors: {angle:.2} deg")), "{text}");
    assert!(text.contains("pose [dp; L dtheta], L = 0.05 m"), "{text}");
    assert_eq!(text.matches("rotational part (L dtheta)").count(), 2, "{text}");
    for f in &b.model.hand.fingers {
        assert!(text.contains(&format!("{} contact Jacobian", f.name)), "{text}");
    }
    // With the pose output both parts of each singular vector together are unit.
    for v in &a.singular_vectors {
        let n2: f64 = v.translation.iter().chain(v.rotation.as_ref().unwrap()).map(|x| x * x).sum();
        assert!((n2 - 1.0).abs() < 1e-12);
    }
}
