//! Property tests of the accuracy analysis on seeded random hands and grasps: eq. (12) against
//! explicit powers of `A`, invariance under moving the whole scene, planar scenes computed through
//! a tilted plane of space, closed-form covariances, and the stiffness models; and the regression
//! of the spatial built-in against the SVD failure of nalgebra issue #1172 (values and a
//! time-unit scan).

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::covariance::{held_disturbance_covariance, white_noise_covariance};
use super::output_controllability::{NConvention, output_controllability};
use crate::analysis::{AnalysisOptions, analysis_data, analyze};
use crate::rotation::{from_rpy, rot_z};
use crate::space::Restriction;
use crate::system::{ObjectPose, StiffnessModel, SystemModel};
use crate::testing::{random_planar_scene, random_rotation, random_spatial_scene, rng};

/// The whole scene moved rigidly by `x -> r x + t`, analysed in the subspace `restriction`.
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

/// Singular values (descending) and hand-frame left singular vectors of a scene.
fn structure(model: &SystemModel, pose: &ObjectPose, options: &AnalysisOptions) -> (Vec<f64>, Vec<Vector3<f64>>) {
    let data = analysis_data(model, pose, options).expect("feasible by construction");
    let oc = &data.controllability;
    let vecs = (0..oc.left_singular_vectors.ncols())
        .map(|k| model.restriction.embed_point(&oc.left_singular_vectors.column(k).into_owned()))
        .collect();
    (oc.singular_values.clone(), vecs)
}

fn same_line(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
    (a - b).norm() < 1e-6 || (a + b).norm() < 1e-6
}

fn assert_same_structure(
    a: &(Vec<f64>, Vec<Vector3<f64>>),
    b: &(Vec<f64>, Vec<Vector3<f64>>),
    r: &Matrix3<f64>,
    what: &str,
) {
    assert_eq!(a.0.len(), b.0.len());
    for (x, y) in a.0.iter().zip(&b.0) {
        assert!((x - y).abs() <= 1e-6 * x.abs().max(1e-300), "{what}: singular values {:?} vs {:?}", a.0, b.0);
    }
    // Vectors are compared only where the singular values are well separated.
    let separated = a.0.windows(2).all(|w| (w[0] - w[1]) > 1e-3 * w[0]);
    if separated {
        for (u, v) in a.1.iter().zip(&b.1) {
            assert!(same_line(&(r * u), v), "{what}: vector {u} rotated is not {v}");
        }
    }
}

#[test]
fn output_controllability_equals_explicit_powers_of_a() {
    let mut g = rng(21);
    for k in 0..3 {
        let (model, pose) = random_planar_scene(&mut g, true);
        let options = AnalysisOptions::default();
        let data = analysis_data(&model, &pose, &options).expect("feasible");
        let lin = &data.linear;
        let nq = model.hand.dof();
        let m = model.restriction.twist_dim();
        // Full state of eq. (9): [dx_O; int df_I; dxdot_O; df_I], A and B of eq. (11).
        let minv = &lin.mass_system_inverse;
        let mut gfull = DMatrix::zeros(nq, nq);
        gfull.columns_mut(0, m).copy_from(&lin.gravity_stiffness);
        let mut a = DMatrix::zeros(2 * nq, 2 * nq);
        a.view_mut((0, nq), (nq, nq)).fill_with_identity();
        a.view_mut((nq, 0), (nq, nq)).copy_from(&(-minv * gfull));
        let mut b = DMatrix::zeros(2 * nq, nq);
        b.view_mut((nq, 0), (nq, nq)).copy_from(minv);
        let mut c = DMatrix::zeros(model.restriction.point_dim(), 2 * nq);
        c.view_mut((0, 0), (c.nrows(), m)).copy_from(&lin.output_map);
        let mut blocks = Vec::new();
        let mut ak_b = b.clone();
        for _ in 0..2 * nq {
            blocks.push(&c * &ak_b);
            ak_b = &a * ak_b;
        }
        let n_explicit = DMatrix::from_fn(c.nrows(), 2 * nq * nq, |i, j| blocks[j / nq][(i, j % nq)]);
        let e = crate::linalg::singular_values(&n_explicit).expect("finite");
        let ours = output_controllability(lin, NConvention::PaperSi);
        for (x, y) in ours.singular_values.iter().zip(&e) {
            assert!((x - y).abs() < 1e-8 * y, "scene {k}: {:?} vs {:?}", ours.singular_values, e);
        }
    }
}

#[test]
fn moving_the_whole_scene_moves_the_singular_vectors() {
    let mut g = rng(22);
    let options = AnalysisOptions::default();
    for k in 0..4 {
        let gravity = k % 2 == 1;
        let (model, pose) = random_planar_scene(&mut g, gravity);
        let r = rot_z(0.3 + k as f64);
        let t = Vector3::new(0.01, -0.02, 0.0);
        let (m2, p2) = moved(&model, &pose, &r, &t, Restriction::planar());
        assert_same_structure(&structure(&model, &pose, &options), &structure(&m2, &p2, &options), &r, "planar");

        let (model, pose) = random_spatial_scene(&mut g, gravity);
        let r = random_rotation(&mut g);
        let t = Vector3::new(0.01, -0.02, 0.03);
        let (m2, p2) = moved(&model, &pose, &r, &t, Restriction::spatial());
        let opts = AnalysisOptions { convention: NConvention::TimeScaled { time_unit_s: 0.01 }, ..options.clone() };
        assert_same_structure(&structure(&model, &pose, &opts), &structure(&m2, &p2, &opts), &r, "spatial");
    }
}

#[test]
fn planar_scene_equals_its_copy_in_a_tilted_plane_of_space() {
    let mut g = rng(23);
    for k in 0..4 {
        let (model, pose) = random_planar_scene(&mut g, k % 2 == 1);
        let r = from_rpy(&Vector3::new(0.4 + k as f64, -0.7, 1.1));
        let (m2, p2) = moved(&model, &pose, &r, &Vector3::new(0.0, 0.01, 0.02), Restriction::plane(&r));
        for stiffness in [StiffnessModel::Paper, StiffnessModel::WithInternalForce] {
            let options = AnalysisOptions { stiffness, ..AnalysisOptions::default() };
            assert_same_structure(
                &structure(&model, &pose, &options),
                &structure(&m2, &p2, &options),
                &r,
                "tilted plane",
            );
            let a = analysis_data(&model, &pose, &options).expect("feasible");
            let b = analysis_data(&m2, &p2, &options).expect("feasible");
            assert!((&a.equilibrium.joint_torques - &b.equilibrium.joint_torques).norm() < 1e-9, "torques differ");
            let ca = white_noise_covariance(&a.linear, 0.02, 1e-3, 1e-2);
            let cb = white_noise_covariance(&b.linear, 0.02, 1e-3, 1e-2);
            assert!((&ca - &cb).norm() < 1e-6 * ca.norm(), "covariances differ");
        }
    }
}

#[test]
fn covariances_match_closed_forms_without_stiffness() {
    let mut g = rng(24);
    let (model, pose) = random_planar_scene(&mut g, false);
    let data = analysis_data(&model, &pose, &AnalysisOptions::default()).expect("feasible");
    let lin = &data.linear;
    assert!(lin.stiffness.iter().all(|v| *v == 0.0));
    let pb = &lin.output_map * &lin.input_map;
    let s2 = 0.02;
    let (tf, dt) = (0.01, 0.001);
    // x(t_f) = sum_j [int over period j of (t_f - s) ds] B_x d_j.
    let steps = 10;
    let weight: f64 = (0..steps).map(|j| (dt * (tf - j as f64 * dt - 0.5 * dt)).powi(2)).sum();
    let expected_white = &pb * pb.transpose() * (s2 * weight);
    let white = white_noise_covariance(lin, s2, dt, tf);
    assert!((&white - &expected_white).norm() < 1e-10 * expected_white.norm());
    let expected_held = &pb * pb.transpose() * (s2 * (0.5 * tf * tf).powi(2));
    let held = held_disturbance_covariance(lin, s2, tf);
    assert!((&held - &expected_held).norm() < 1e-10 * expected_held.norm());
}

#[test]
fn one_white_noise_period_over_the_horizon_is_a_held_disturbance() {
    let mut g = rng(25);
    for gravity in [false, true] {
        let (model, pose) = random_spatial_scene(&mut g, gravity);
        let options = AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..AnalysisOptions::default() };
        let data = analysis_data(&model, &pose, &options).expect("feasible");
        let a = white_noise_covariance(&data.linear, 0.02, 0.01, 0.01);
        let b = held_disturbance_covariance(&data.linear, 0.02, 0.01);
        assert!((&a - &b).norm() < 1e-12 * b.norm());
    }
}

#[test]
fn stiffness_models_agree_without_internal_force() {
    let mut g = rng(26);
    for k in 0..4 {
        let (mut model, pose) =
            if k % 2 == 0 { random_planar_scene(&mut g, true) } else { random_spatial_scene(&mut g, true) };
        model.internal_force_n = 0.0;
        let paper = analysis_data(&model, &pose, &AnalysisOptions::default()).expect("feasible");
        let full = analysis_data(
            &model,
            &pose,
            &AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..AnalysisOptions::default() },
        )
        .expect("feasible");
        let (a, b) = (&paper.linear.stiffness, &full.linear.stiffness);
        assert!((a - b).norm() < 1e-5 * a.norm().max(1e-9), "scene {k}: K {a} vs {b}");
        assert!(a.norm() > 0.0, "gravity must give a stiffness");
    }
}

#[test]
fn internal_force_adds_a_geometric_stiffness() {
    let mut g = rng(27);
    let (model, pose) = random_planar_scene(&mut g, false);
    let full = analysis_data(
        &model,
        &pose,
        &AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..AnalysisOptions::default() },
    )
    .expect("feasible");
    let k1 = full.linear.stiffness.clone();
    assert!(k1.norm() > 0.0, "a squeezing grasp has a geometric stiffness");
    // Linear in the internal force: doubling f_I doubles K.
    let mut m2 = model.clone();
    m2.internal_force_n *= 2.0;
    let full2 = analysis_data(
        &m2,
        &pose,
        &AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..AnalysisOptions::default() },
    )
    .expect("feasible");
    assert!((&full2.linear.stiffness - &k1 * 2.0).norm() < 1e-5 * k1.norm());
}

#[test]
fn conventions_coincide_without_stiffness() {
    let mut g = rng(28);
    let (model, pose) = random_planar_scene(&mut g, false);
    let data = analysis_data(&model, &pose, &AnalysisOptions::default()).expect("feasible");
    let a = output_controllability(&data.linear, NConvention::PaperSi);
    let b = output_controllability(&data.linear, NConvention::Acceleration);
    let c = output_controllability(&data.linear, NConvention::TimeScaled { time_unit_s: 0.01 });
    assert!(a.stiffness_is_zero);
    for o in [&b, &c] {
        assert_eq!(a.singular_values, o.singular_values);
        assert_eq!(a.condition_number, o.condition_number);
    }
}

/// The built-in spatial scenario, built.
fn prism(overrides: &[&str]) -> crate::scenario::BuiltScenario {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = crate::scenario::load("three_finger_prism", &o).expect("built-in scenario");
    crate::scenario::build(&loaded.scenario).expect("builds")
}

/// `sqrt` of the eigenvalues of `N N^T` (nalgebra's `symmetric_eigen`, descending): an independent
/// route to the singular values, accurate to `eps * sigma_max`.
fn singular_values_by_gram(n: &DMatrix<f64>) -> Vec<f64> {
    let mut l: Vec<f64> = (n * n.transpose()).symmetric_eigen().eigenvalues.iter().map(|x| x.max(0.0).sqrt()).collect();
    l.sort_by(|x, y| y.total_cmp(x));
    l
}

#[test]
fn three_finger_prism_regression() {
    // nalgebra 0.35's svd(true, false) gives 1139.317, 577.559, 234.830 and c = 4.851659 here
    // (nalgebra issue #1172); N itself is right. Reference values: numpy, nalgebra's
    // svd(false, false) and sqrt(eig(N N^T)) on the same N.
    let built = prism(&[]);
    assert_eq!(built.analysis_options().convention, NConvention::TimeScaled { time_unit_s: 0.01 });
    let a = analyze(&built.model, &built.pose, &built.analysis_options());
    assert!(a.feasible, "{:?}", a.reasons);
    let c = a.condition_number.expect("output controllable");
    assert!((c - 4.850572).abs() < 1e-6, "c = {c}");
    for (s, e) in a.singular_values.iter().zip([1139.0616, 577.4297, 234.8304]) {
        assert!((s - e).abs() < 6e-5, "{:?}", a.singular_values);
    }
    // u_max is the eigenvector of N N^T's largest eigenvalue, as lines.
    let data = analysis_data(&built.model, &built.pose, &built.analysis_options()).expect("feasible");
    let n = &data.controllability.matrix;
    let eig = (n * n.transpose()).symmetric_eigen();
    let top = eig.eigenvalues.imax();
    let u_max = data.controllability.left_singular_vectors.column(0);
    assert!((eig.eigenvectors.column(top).dot(&u_max).abs() - 1.0).abs() < 1e-12);
    // The predicted scatter's major axis follows u_max (0.71 deg with the wrong u_max).
    let p = a.prediction.as_ref().expect("prediction");
    let angle = p.held.major_axis_to_max_singular_vector_deg.expect("angle");
    assert!(angle < 0.05, "major axis to u_max: {angle} deg");

    let flat = prism(&["gravity=[0.0, 0.0, 0.0]"]);
    let a = analyze(&flat.model, &flat.pose, &flat.analysis_options());
    let c = a.condition_number.expect("output controllable");
    assert!((c - 4.850699).abs() < 1e-6, "without gravity: c = {c}");
}

#[test]
fn three_finger_prism_time_unit_scan_is_smooth() {
    // 200 time units from 1e-3 to 1e-1 s, log-spaced (ratio r = 100^(1/199), h = ln r). The
    // wrong SVD (nalgebra's) jumps at 0.0100-0.0123, 0.022 and 0.028 s by up to 2e-4 in c.
    let built = prism(&[]);
    let data = analysis_data(&built.model, &built.pose, &built.analysis_options()).expect("feasible");
    let nq = data.linear.input_map.ncols();
    let points = 200;
    let h = 100f64.ln() / (points - 1) as f64;
    let time_unit = |i: usize| 1e-3 * (h * i as f64).exp();
    // Block k of N carries time_unit^(2k), so dN/d(ln t) = N W with W = diag(2k) over the
    // columns, and for a simple singular value d(ln sigma_i)/d(ln t) = v_i^T W v_i, which lies in
    // [0, 2 k_max]. Hence f = ln c has f' = v_max^T W v_max - v_min^T W v_min.
    let weights: Vec<f64> = (0..nq * nq).map(|j| 2.0 * (j / nq) as f64).collect();
    let k_max = (nq - 1) as f64;
    let mut samples = Vec::with_capacity(points);
    for i in 0..points {
        let t = time_unit(i);
        let oc = output_controllability(&data.linear, NConvention::TimeScaled { time_unit_s: t });
        assert_eq!(oc.matrix.ncols(), nq * nq);
        let svd = crate::linalg::svd(&oc.matrix).expect("finite N");
        assert_eq!(svd.singular_values, oc.singular_values);
        // Against the independent route at every point (nalgebra's wrong SVD is off by 2.6e-4 relative).
        let by_gram = singular_values_by_gram(&oc.matrix);
        let smax = oc.singular_values[0];
        for (s, g) in oc.singular_values.iter().zip(&by_gram) {
            assert!((s - g).abs() <= 1e-12 * smax, "t = {t}: {:?} vs {by_gram:?}", oc.singular_values);
        }
        let d = svd.v.ncols();
        let slope = |col: usize| -> f64 { weights.iter().zip(svd.v.column(col).iter()).map(|(w, v)| w * v * v).sum() };
        let c = oc.condition_number.expect("output controllable");
        samples.push((t, c.ln(), slope(0) - slope(d - 1)));
    }
    for w in samples.windows(2) {
        let ((t0, f0, d0), (t1, f1, d1)) = (w[0], w[1]);
        let jump = f1 - f0;
        // Rigorous: |f'| <= 2 k_max everywhere.
        assert!(jump.abs() <= 2.0 * k_max * h, "{t0}..{t1}: ln c jumps by {jump}");
        // Mean value theorem: jump = h f'(xi) between the neighbours, so within h [min, max] of
        // the endpoint slopes when f' is monotone over the step; the slack, half the slope change
        // over the step, covers a turning f' (smooth f' changes by O(h) per step) and is far
        // below the wrong SVD's jumps (2e-4 where |f'| h is 2e-6).
        let slack = 0.5 * h * (d1 - d0).abs() + 1e-12;
        let (lo, hi) = (h * d0.min(d1) - slack, h * d0.max(d1) + slack);
        assert!((lo..=hi).contains(&jump), "{t0}..{t1}: ln c changes by {jump:e}, slopes give [{lo:e}, {hi:e}]");
    }
    // The scan is the analysis of the scenario with the time unit overridden (the buggy units).
    for t in [0.011, 0.022, 0.028] {
        let o = format!("analysis.convention={{ kind = \"time_scaled\", time_unit_s = {t} }}");
        let b = prism(&[o.as_str()]);
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        let direct = output_controllability(&data.linear, NConvention::TimeScaled { time_unit_s: t });
        assert_eq!(a.condition_number, direct.condition_number, "t = {t}");
        assert_eq!(a.singular_values, direct.singular_values, "t = {t}");
    }
}

#[test]
fn an_overflowing_time_unit_is_a_reason_not_a_panic_or_nan() {
    // Block 8 of the prism's N carries time_unit^16: 1e40 s overflows it to infinity.
    let built = prism(&[]);
    let options =
        AnalysisOptions { convention: NConvention::TimeScaled { time_unit_s: 1e40 }, ..built.analysis_options() };
    let data = analysis_data(&built.model, &built.pose, &options).expect("feasible");
    let oc = output_controllability(&data.linear, options.convention);
    assert!(matches!(oc.decomposition_error, Some(crate::linalg::LinalgError::NonFinite { .. })));
    assert!(oc.singular_values.is_empty() && oc.condition_number.is_none());
    let a = analyze(&built.model, &built.pose, &options);
    assert!(!a.feasible);
    assert!(a.reasons.iter().any(|r| r.message.starts_with("N cannot be decomposed")), "{:?}", a.reasons);
    assert!(a.singular_values.is_empty() && a.max_singular_vector.is_empty());
}

/// Random scenes with redundant fingers (3 joints planar, 4 spatial), gravity on the odd ones.
fn redundant_scenes(seed: u64, count: usize) -> Vec<(SystemModel, ObjectPose)> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    for k in 0..count {
        let g = k % 2 == 1;
        for (m, p) in [random_planar_scene(&mut r, g), random_spatial_scene(&mut r, g)] {
            out.push((crate::testing::with_redundant_fingers(&mut r, &m, &p), p));
        }
    }
    out
}

#[test]
fn redundant_linear_model_has_the_self_motion_state() {
    for (k, (model, pose)) in redundant_scenes(61, 2).into_iter().enumerate() {
        let m = model.restriction.twist_dim();
        let data = analysis_data(&model, &pose, &AnalysisOptions::default()).expect("feasible");
        let ns = data.config.self_motion_dim();
        assert!(ns > 0);
        let lin = &data.linear;
        assert_eq!((lin.input_map.nrows(), lin.input_map.ncols()), (m + ns, model.hand.dof()));
        assert_eq!((lin.stiffness.nrows(), lin.stiffness.ncols()), (m + ns, m + ns));
        // The task point moves with the object only.
        assert!(lin.output_map.columns(m, ns).iter().all(|v| *v == 0.0), "scene {k}");
        if model.gravity.norm() == 0.0 {
            assert!(lin.stiffness.iter().all(|v| *v == 0.0), "scene {k}: K = 0 without gravity");
            let pb = lin.output_map.columns(0, m) * lin.input_map.rows(0, m);
            assert!((&data.controllability.matrix - pb).norm() == 0.0, "scene {k}: N = P B_x");
        } else {
            // G over s, by an independent route: the contacts stay, so W+ g_O is constant and
            // d g_sys / ds = (d g_H / dq + d J^T / dq (W+ g_O)) Z, by differences in raw joint angles.
            let z = data.config.self_motion_basis();
            let wg = &data.config.grasp_pinv * &data.system.gravity_object;
            let g_at = |dq: &nalgebra::DVector<f64>| -> nalgebra::DVector<f64> {
                let mut off = 0;
                let mut g = nalgebra::DVector::zeros(model.hand.dof());
                let d = model.restriction.point_dim();
                for (i, f) in model.hand.fingers.iter().enumerate() {
                    let n = f.dof();
                    let q: Vec<f64> = (0..n).map(|j| data.config.finger_angles[i][j] + dq[off + j]).collect();
                    let gh = crate::hand::dynamics::gravity_torques(f, &q, &model.gravity);
                    let jac = model.restriction.point_basis.transpose()
                        * crate::hand::kinematics::tip_jacobian(f, &crate::hand::kinematics::forward_kinematics(f, &q));
                    let jt_f = jac.transpose() * wg.rows(d * i, d);
                    g.rows_mut(off, n).copy_from(&(gh + jt_f));
                    off += n;
                }
                g
            };
            let h = 1e-6;
            for c in 0..ns {
                let dz = z.column(c).into_owned();
                let fd = (g_at(&(&dz * h)) - g_at(&(&dz * -h))) / (2.0 * h);
                let got = lin.gravity_stiffness.column(m + c);
                assert!((&fd - got).norm() < 1e-6 * fd.norm().max(1e-3), "scene {k} column {c}: {fd} vs {got}");
            }
        }
        assert!(data.controllability.condition_number.is_some_and(|c| c.is_finite()), "scene {k}");
    }
}

#[test]
fn redundant_grasp_c_is_invariant_under_moving_the_whole_scene() {
    for (k, (model, pose)) in redundant_scenes(62, 2).into_iter().enumerate() {
        if model.restriction.point_dim() == 2 {
            continue;
        }
        let opts = AnalysisOptions::default();
        let a = analyze(&model, &pose, &opts);
        let mut r = rng(700 + k as u64);
        let rot = random_rotation(&mut r);
        let t = Vector3::new(0.1, -0.2, 0.05);
        let (m2, p2) = moved(&model, &pose, &rot, &t, Restriction::spatial());
        let b = analyze(&m2, &p2, &opts);
        let (ca, cb) = (a.condition_number.expect("c"), b.condition_number.expect("c"));
        assert!((ca - cb).abs() < 1e-6 * ca, "scene {k}: c {ca} vs {cb}");
        let (qa, qb) = (a.joint_angles.expect("q"), b.joint_angles.expect("q"));
        for (x, y) in qa.iter().flatten().zip(qb.iter().flatten()) {
            assert!((x - y).abs() < 1e-8, "scene {k}: posture changed");
        }
    }
}

/// The per-period recurrence `S_{k+1} = Phi S_k PhiT + Q` the doubling of
/// [`super::covariance::periodic_sum`] replaces.
fn periodic_sum_by_steps(phi: &DMatrix<f64>, q: &DMatrix<f64>, periods: u64) -> DMatrix<f64> {
    let mut s = DMatrix::zeros(phi.nrows(), phi.nrows());
    for _ in 0..periods {
        s = phi * s * phi.transpose() + q;
    }
    s
}

#[test]
fn the_doubled_periodic_sum_equals_the_per_period_recurrence_on_every_builtin() {
    use super::covariance::{discretize, periodic_sum};
    use crate::scenario::{build, builtin, load};
    for name in builtin::names() {
        let s = load(name, &[]).expect("loads");
        let b = build(&s.scenario).expect("builds");
        let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).expect("feasible");
        let (phi, gamma) = discretize(&data.linear, s.scenario.disturbance.sample_period_s);
        let q = &gamma * gamma.transpose();
        // Powers of two, their neighbours and odd counts: every branch of the binary digits.
        for periods in [1, 2, 3, 7, 8, 10, 100, 255, 256, 1000, 1023, 4097] {
            let fast = periodic_sum(&phi, &q, periods);
            let slow = periodic_sum_by_steps(&phi, &q, periods);
            let err = (&fast - &slow).norm() / slow.norm();
            assert!(err < 1e-12, "{name}, {periods} periods: relative difference {err:e}");
        }
    }
}

#[test]
fn a_long_white_noise_horizon_matches_its_closed_form_without_stiffness() {
    // 10 s of 10 us periods: 10^6 updates by the recurrence, 20 doublings by `periodic_sum`.
    // Without stiffness x(t_f) = sum_j [int over period j of (t_f - s) ds] B_x d_j, as in
    // `covariances_match_closed_forms_without_stiffness` (same scene) but over 10^6 periods.
    let mut g = rng(24);
    let (model, pose) = random_planar_scene(&mut g, false);
    let data = analysis_data(&model, &pose, &AnalysisOptions::default()).expect("feasible");
    let lin = &data.linear;
    assert!(lin.stiffness.iter().all(|v| *v == 0.0));
    let pb = &lin.output_map * &lin.input_map;
    let (s2, tf, dt) = (0.02, 10.0, 1e-5);
    let steps = super::covariance::prediction_periods(dt, tf);
    assert_eq!(steps, 1_000_000);
    let weight: f64 = (0..steps).map(|j| (dt * (tf - j as f64 * dt - 0.5 * dt)).powi(2)).sum();
    let expected = &pb * pb.transpose() * (s2 * weight);
    let white = white_noise_covariance(lin, s2, dt, tf);
    let err = (&white - &expected).norm() / expected.norm();
    assert!(err < 1e-9, "relative difference {err:e}");
    assert_eq!(super::covariance::prediction_periods(1e-3, 1e-4), 1, "at least one period");
    assert_eq!(super::covariance::prediction_periods(1e-300, 1e300), u64::MAX, "saturates");
}
