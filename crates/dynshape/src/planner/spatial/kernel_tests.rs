//! The kernel against the general path (`crate::analysis::analysis_data`) on seeded random
//! feasible candidates of the built-in spatial scenarios, and its pieces against closed forms.

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3};
use rand::RngExt;

use super::*;
use crate::accuracy::output_controllability::output_controllability;
use crate::analysis::{AnalysisData, analysis_data, analyze};
use crate::scenario;
use crate::testing::rng;

fn built(name: &str) -> crate::scenario::BuiltScenario {
    let loaded = scenario::load(name, &[]).unwrap();
    scenario::build(&loaded.scenario).unwrap()
}

/// The kernel's criterion (and `K`) at the general path's configuration of `model` at `pose`, with
/// the general path's data; `None` when the general path finds the candidate infeasible.
fn kernel_and_general(
    model: &SystemModel,
    pose: &ObjectPose,
    options: &AnalysisOptions,
) -> Option<(Criterion, Matrix6<f64>, AnalysisData)> {
    let data = analysis_data(model, pose, options).ok()?;
    let terms = PoseTerms::new(model, pose, options).unwrap();
    let tables: Vec<FingerContactTable> = (0..model.hand.fingers.len())
        .map(|i| {
            FingerContactTable::new(
                model,
                i,
                &data.config.finger_angles[i],
                &data.config.contact_points[i],
                &pose.position,
            )
            .unwrap()
        })
        .collect();
    let refs: Vec<&FingerContactTable> = tables.iter().collect();
    let (k, _, _) = stiffness_and_gram(&terms, &refs).unwrap();
    Some((evaluate(&terms, &refs).unwrap(), k, data))
}

/// A candidate near the scenario's nominal grasp: the pose shifted by up to 2 mm and turned by up
/// to 0.05 rad, each contact moved by up to 1 mm in the object frame (seeded).
fn perturbed(model: &SystemModel, pose: &ObjectPose, rng: &mut impl rand::Rng) -> (SystemModel, ObjectPose) {
    let mut m = model.clone();
    let mut sym = |s: f64| s * (2.0 * rng.random::<f64>() - 1.0);
    for c in &mut m.contacts {
        c.surface.point += Vector3::new(sym(1e-3), sym(1e-3), sym(1e-3));
    }
    let dp = Vector3::new(sym(2e-3), sym(2e-3), sym(2e-3));
    let dtheta = Vector3::new(sym(0.05), sym(0.05), sym(0.05));
    (m, pose.displaced(&dp, &dtheta))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// Largest relative differences of `c` and of the singular values (relative to `sigma_max`), and
/// the largest difference of the precision angle (degrees).
fn differences(k: &Criterion, g: &Criterion) -> (f64, f64, f64) {
    assert_eq!(k.output_dim, g.output_dim);
    let dc = rel(k.condition_number.unwrap(), g.condition_number.unwrap());
    let smax = g.singular_values[0];
    let ds = k.singular_values().iter().zip(g.singular_values()).map(|(a, b)| (a - b).abs() / smax).fold(0.0, f64::max);
    let da = (k.precision_angle_deg.unwrap() - g.precision_angle_deg.unwrap()).abs();
    (dc, ds, da)
}

/// The model variants of the agreement tests: as built, without gravity, with the pose output,
/// and with the acceleration convention.
fn variants(model: &SystemModel, options: &AnalysisOptions) -> Vec<(&'static str, SystemModel, AnalysisOptions)> {
    let mut no_gravity = model.clone();
    no_gravity.gravity = Vector3::zeros();
    let mut pose_out = model.clone();
    pose_out.task.output = TaskOutput::Pose { characteristic_length_m: 0.03 };
    let mut pose_out_ng = pose_out.clone();
    pose_out_ng.gravity = Vector3::zeros();
    let accel = AnalysisOptions { convention: NConvention::Acceleration, ..options.clone() };
    let si = AnalysisOptions { convention: NConvention::PaperSi, ..options.clone() };
    vec![
        ("as built", model.clone(), options.clone()),
        ("no gravity", no_gravity, options.clone()),
        ("pose output", pose_out, options.clone()),
        ("pose output, no gravity", pose_out_ng, options.clone()),
        ("acceleration convention", model.clone(), accel),
        ("paper SI convention", model.clone(), si),
    ]
}

/// Agreement over `count` feasible candidates per variant. Without `K` (no gravity, acceleration
/// convention) the kernel equals the general path to 1e-12 on `c` and the singular values. With
/// `K` the general path's `G` is a finite difference (step 1e-6 over re-solved IK): the kernel's
/// `K` must match it to its accuracy, and the general path's arithmetic fed with the kernel's `K`
/// must equal the kernel to 1e-12.
fn check_agreement(name: &str, seed: u64, count: usize) {
    let b = built(name);
    let options = b.analysis_options();
    for (label, model, opts) in variants(&b.model, &options) {
        let mut rng = rng(seed);
        let (mut n, mut tries) = (0, 0);
        let (mut max_dc, mut max_ds, mut max_da, mut max_dk, mut max_hybrid) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        while n < count {
            tries += 1;
            assert!(tries < 20 * count, "{name} {label}: too few feasible candidates ({n} of {tries})");
            let (m, pose) = if n == 0 { (model.clone(), b.pose) } else { perturbed(&model, &b.pose, &mut rng) };
            let Some((kc, k, data)) = kernel_and_general(&m, &pose, &opts) else { continue };
            let g = criterion_of(&m, &pose, &data.controllability);
            if g.condition_number.is_none() {
                continue;
            }
            n += 1;
            assert_eq!(kc.stiffness_is_zero, g.stiffness_is_zero, "{name} {label}");
            let (dc, ds, da) = differences(&kc, &g);
            max_dc = max_dc.max(dc);
            max_ds = max_ds.max(ds);
            max_da = max_da.max(da);
            if kc.stiffness_is_zero || opts.convention == NConvention::Acceleration {
                assert!(dc < 1e-12 && ds < 1e-12, "{name} {label}: dc {dc:e} ds {ds:e}");
                assert!(da < 1e-7, "{name} {label}: angle difference {da:e} deg");
            } else {
                // K against the general path's finite difference.
                let kg = &data.linear.stiffness;
                let kk = DMatrix::from_fn(6, 6, |r, c| k[(r, c)]);
                let dk = (&kk - kg).norm() / kg.norm();
                max_dk = max_dk.max(dk);
                assert!(dk < 1e-5, "{name} {label}: K differs by {dk:e}");
                // The general path's N and Jacobi SVD with the kernel's K.
                let mut lin = data.linear.clone();
                lin.stiffness = kk;
                let hybrid = criterion_of(&m, &pose, &output_controllability(&lin, opts.convention));
                let (hc, hs, ha) = differences(&kc, &hybrid);
                max_hybrid = max_hybrid.max(hc.max(hs));
                // Both paths round to about eps c relative on sigma_min (module doc).
                let c = g.condition_number.unwrap();
                let tol = 1e-12f64.max(16.0 * f64::EPSILON * c);
                assert!(hc < tol && hs < 1e-12, "{name} {label}: against the hybrid dc {hc:e} ds {hs:e} (c = {c:e})");
                assert!(ha < 1e-7, "{name} {label}: angle against the hybrid {ha:e} deg");
                // And the general path itself, at the accuracy of its G.
                assert!(dc < 1e-5f64.max(tol) && ds < 1e-5, "{name} {label}: dc {dc:e} ds {ds:e}");
            }
            assert_eq!(
                kc.within_tolerance, g.within_tolerance,
                "{name} {label}: angle {:?} vs {:?}",
                kc.precision_angle_deg, g.precision_angle_deg
            );
        }
        eprintln!(
            "{name} {label}: {n} candidates ({tries} tried): max rel c {max_dc:.2e}, sigma {max_ds:.2e}, angle {max_da:.2e} deg; \
             K vs finite difference {max_dk:.2e}; kernel vs general arithmetic with kernel K {max_hybrid:.2e}"
        );
    }
}

#[test]
fn trifinger_peg_agrees_with_the_general_path() {
    check_agreement("trifinger_peg", 101, 12);
}

#[test]
fn three_finger_prism_agrees_with_the_general_path() {
    check_agreement("three_finger_prism", 202, 12);
}

/// The kernel's `K` against a fourth-order central difference of `g_sys` over re-solved inverse
/// kinematics (a larger step than the general path's, so rounding matters less): `K = B_x G`.
#[test]
fn stiffness_matches_a_fourth_order_difference_of_g_sys() {
    use crate::system::configuration::configure_near;
    use crate::system::whole_system::whole_system;
    let b = built("trifinger_peg");
    let options = b.analysis_options();
    let (_, k, data) = kernel_and_general(&b.model, &b.pose, &options).unwrap();
    let zero = nalgebra::DVector::zeros(6);
    let h = 1e-4;
    let mut g = DMatrix::zeros(9, 6);
    for j in 0..6 {
        let at = |s: f64| {
            let mut dp = Vector3::zeros();
            let mut dth = Vector3::zeros();
            if j < 3 {
                dp[j] = s * h;
            } else {
                dth[j - 3] = s * h;
            }
            let c = configure_near(&b.model, &b.pose.displaced(&dp, &dth), &data.config, None).unwrap();
            whole_system(&b.model, &c, &zero).gravity_system
        };
        let col = (8.0 * (at(1.0) - at(-1.0)) - (at(2.0) - at(-2.0))) / (12.0 * h);
        g.set_column(j, &col);
    }
    let kg = &data.linear.input_map * g;
    let kk = DMatrix::from_fn(6, 6, |r, c| k[(r, c)]);
    let d = (&kk - &kg).norm() / kg.norm();
    let d_general = (&data.linear.stiffness - &kg).norm() / kg.norm();
    eprintln!("K: kernel vs 4th-order difference {d:.2e}; general path's (2nd order, step 1e-6) {d_general:.2e}");
    assert!(d < 1e-7, "{d:e}");
}

#[test]
fn redundant_and_planar_models_are_outside_the_fast_path_and_the_fallback_is_the_analysis() {
    for name in ["allegro_sugar_box", "hexagon", "peg"] {
        let b = built(name);
        let options = b.analysis_options();
        assert!(matches!(fast_path_support(&b.model, &options), Err(KernelError::Unsupported(_))), "{name}");
        assert!(PoseTerms::new(&b.model, &b.pose, &options).is_err(), "{name}");
        let g = general_criterion(&b.model, &b.pose, &options).unwrap();
        let a = analyze(&b.model, &b.pose, &options);
        assert_eq!(g.condition_number, a.condition_number, "{name}");
        assert_eq!(g.singular_values(), &a.singular_values[..], "{name}");
        assert_eq!(g.precision_angle_deg, a.precision_subspace_angle_deg, "{name}");
        assert_eq!(Some(g.within_tolerance), a.precision_within_tolerance, "{name}");
    }
    let b = built("allegro_sugar_box");
    let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).unwrap();
    let t = FingerContactTable::new(
        &b.model,
        0,
        &data.config.finger_angles[0],
        &data.config.contact_points[0],
        &b.pose.position,
    );
    assert!(matches!(t, Err(KernelError::Unsupported(_))));
}

#[test]
fn the_fast_path_takes_the_square_spatial_built_ins_and_rejects_the_internal_force_stiffness() {
    for name in ["trifinger_peg", "three_finger_prism"] {
        let b = built(name);
        let options = b.analysis_options();
        assert_eq!(fast_path_support(&b.model, &options), Ok(()), "{name}");
        let o = AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..options };
        assert!(fast_path_support(&b.model, &o).is_err());
    }
}

#[test]
fn jacobi_eigen_decomposes_random_symmetric_matrices() {
    let mut r = rng(7);
    for _ in 0..200 {
        let a = SMatrix::<f64, 6, 6>::from_fn(|_, _| r.random::<f64>() - 0.5);
        // A Gram matrix with a spread of scales, like N N^T.
        let scale = SMatrix::<f64, 6, 6>::from_diagonal(&nalgebra::Vector6::from_fn(|i, _| 10f64.powi(-(i as i32))));
        let s = a * scale * scale * a.transpose();
        let (l, v) = jacobi_eigen(s);
        let orth = (v.transpose() * v - SMatrix::<f64, 6, 6>::identity()).norm();
        assert!(orth < 1e-14, "{orth:e}");
        let rec = (v * SMatrix::<f64, 6, 6>::from_diagonal(&l) * v.transpose() - s).norm() / s.norm();
        assert!(rec < 1e-14, "{rec:e}");
        assert!(l.iter().all(|x| *x > 0.0));
    }
}

#[test]
fn principal_angle_equals_the_library_for_axes_and_planes() {
    use crate::accuracy::precision::{largest_principal_angle_deg, orthonormalize};
    let mut r = rng(8);
    for trial in 0..200 {
        let k = 1 + trial % 2;
        let d = if trial % 4 < 2 { 3 } else { 6 };
        let u = orthonormalize(&DMatrix::from_fn(d, d, |_, _| r.random::<f64>() - 0.5)).unwrap();
        let b = orthonormalize(&DMatrix::from_fn(d, k, |_, _| r.random::<f64>() - 0.5)).unwrap();
        let mut left = Matrix6::zeros();
        for c in 0..d {
            for row in 0..d {
                left[(row, c)] = u[(row, c)];
            }
        }
        let mut basis = SMatrix::<f64, 6, 2>::zeros();
        for c in 0..k {
            for row in 0..d {
                basis[(row, c)] = b[(row, c)];
            }
        }
        let pose = PoseTerms {
            object_inertia: Matrix6::identity(),
            gravity_wrench: nalgebra::Vector6::zeros(),
            task_map: Matrix6::identity(),
            output_dim: d,
            precision_basis: basis,
            precision_dim: k,
            block_scale: 1.0,
            first_block_only: true,
            gravity_is_zero: true,
            angle_tolerance_deg: 5.0,
            screen: false,
            screen_direction: Vector3::zeros(),
            screen_cos2: 1.0,
            screen_sin2: 0.0,
        };
        let ours = if d == 3 { precision_angle::<3>(&pose, &left) } else { precision_angle::<6>(&pose, &left) };
        let lib = largest_principal_angle_deg(&b, &u.columns(d - k, k).into_owned()).unwrap();
        assert!((ours - lib).abs() < 1e-9, "d {d} k {k}: {ours} vs {lib}");
    }
}

#[test]
fn sandwich_is_w_x_w_transpose() {
    let mut r = rng(9);
    let rho = Vector3::new(r.random::<f64>(), r.random::<f64>(), r.random::<f64>());
    let x = Matrix3::from_fn(|_, _| r.random::<f64>() - 0.5);
    let w = crate::grasp::grasp_matrix::spatial_grasp_matrix(&[rho]);
    let xd = DMatrix::from_fn(3, 3, |i, j| x[(i, j)]);
    let expected = &w * xd * w.transpose();
    let got = sandwich(&rho, &x);
    let d = (DMatrix::from_fn(6, 6, |i, j| got[(i, j)]) - expected).norm();
    assert!(d < 1e-14, "{d:e}");
}

#[test]
fn add_sandwich_equals_sandwich_for_unsymmetric_matrices() {
    let mut r = rng(11);
    for _ in 0..100 {
        let rho = Vector3::new(r.random::<f64>() - 0.5, r.random::<f64>() - 0.5, r.random::<f64>() - 0.5);
        let x = Matrix3::from_fn(|_, _| r.random::<f64>() - 0.5);
        let expected = sandwich(&rho, &x);
        let mut rows = [[0.0; 6]; 6];
        rows[2][4] = 1.0;
        add_sandwich(&mut rows, &rho, &x);
        rows[2][4] -= 1.0;
        let got = Matrix6::from_fn(|i, j| rows[i][j]);
        let d = (got - expected).norm() / expected.norm();
        assert!(d < 1e-15, "{d:e}");
    }
}

#[test]
fn cholesky6_factors_spd_matrices_and_refuses_indefinite_ones() {
    let mut r = rng(12);
    for trial in 0..200 {
        let a = Matrix6::from_fn(|_, _| r.random::<f64>() - 0.5);
        let scale = Matrix6::from_diagonal(&nalgebra::Vector6::from_fn(|i, _| 10f64.powi(-((i % 3) as i32))));
        let s0 = scale * a * a.transpose() * scale + Matrix6::identity() * 1e-3;
        let mut s = (s0 + s0.transpose()) * 0.5;
        if trial % 10 == 9 {
            s[(5, 5)] = -1.0;
            assert!(cholesky6(&pack(&s)).is_none());
            continue;
        }
        let (l, inv) = cholesky6(&pack(&s)).unwrap();
        let lm = Matrix6::from_fn(|i, j| l[i][j]);
        assert!((0..6).all(|i| (i + 1..6).all(|j| l[i][j] == 0.0)), "lower triangular");
        assert!((0..6).all(|i| (inv[i] * l[i][i] - 1.0).abs() < 1e-15));
        let d = (lm * lm.transpose() - s).norm() / s.norm();
        assert!(d < 1e-15, "{d:e}");
        assert_eq!(unpack(&pack(&s)), s);
    }
    assert!(cholesky6(&[f64::NAN; 21]).is_none());
}

/// `evaluate` works with the root `X` and the block step `A' = X^-1 (-s K) X`: the Gram matrix of
/// its blocks equals `sum_k P A^k Q (A^k)^T P^T` formed from `K` and `Q` directly.
#[test]
fn the_block_step_in_root_coordinates_gives_the_direct_gram_matrix() {
    let b = built("trifinger_peg");
    let options = b.analysis_options();
    let mut r = rng(13);
    for n in 0..8 {
        let (m, pose) = if n == 0 { (b.model.clone(), b.pose) } else { perturbed(&b.model, &b.pose, &mut r) };
        let Some((kc, k, data)) = kernel_and_general(&m, &pose, &options) else { continue };
        let terms = PoseTerms::new(&m, &pose, &options).unwrap();
        let q = {
            let tables: Vec<FingerContactTable> = (0..3)
                .map(|i| {
                    FingerContactTable::new(
                        &m,
                        i,
                        &data.config.finger_angles[i],
                        &data.config.contact_points[i],
                        &pose.position,
                    )
                    .unwrap()
                })
                .collect();
            let refs: Vec<&FingerContactTable> = tables.iter().collect();
            stiffness_and_gram(&terms, &refs).unwrap().1
        };
        let p = terms.task_map.fixed_rows::<3>(0).into_owned();
        let a = -(k * terms.block_scale);
        let mut v = p;
        let mut gram = nalgebra::Matrix3::zeros();
        for _ in 0..9 {
            gram += v * q * v.transpose();
            v *= a;
        }
        let e = gram.symmetric_eigenvalues();
        let (lmax, lmin) = (e.max(), e.min());
        let c = (lmax / lmin).sqrt();
        let d = (c - kc.condition_number.unwrap()).abs() / c;
        assert!(d < 1e-12, "{d:e}");
    }
}

/// The screen of `evaluate_screened` against the full kernel on thousands of (candidate,
/// precision subspace, tolerance) triples, the tolerances placed around each candidate's own
/// angle: it never rejects a candidate the full kernel accepts (and otherwise returns the full
/// kernel's criterion bit for bit), and it does reject many. Every instruction set this CPU runs
/// (`planner/isa.rs`) gives the same results, bit for bit.
#[test]
fn the_screen_never_rejects_a_candidate_the_full_kernel_accepts_on_every_instruction_set() {
    use crate::system::configuration::configure;
    let b = built("trifinger_peg");
    let options = b.analysis_options();
    let mut r = rng(14);
    let mut sets: Vec<(PoseTerms, Vec<FingerContactTable>)> = Vec::new();
    let mut tries = 0;
    while sets.len() < 24 {
        tries += 1;
        assert!(tries < 5000, "too few placements ({} of {tries})", sets.len());
        let mut sym = |s: f64| s * (2.0 * r.random::<f64>() - 1.0);
        let dp = Vector3::new(sym(4e-3), sym(4e-3), sym(4e-3));
        let dtheta = Vector3::new(sym(0.15), sym(0.15), sym(0.15));
        let pose = b.pose.displaced(&dp, &dtheta);
        let Ok(config) = configure(&b.model, &pose, None) else { continue };
        let Ok(terms) = PoseTerms::new(&b.model, &pose, &options) else { continue };
        let tables: Result<Vec<_>, _> = (0..3)
            .map(|i| {
                FingerContactTable::new(
                    &b.model,
                    i,
                    &config.finger_angles[i],
                    &config.contact_points[i],
                    &pose.position,
                )
            })
            .collect();
        if let Ok(t) = tables {
            sets.push((terms, t));
        }
    }
    assert!(sets[0].0.screen, "the built-in's plane is screened");
    let paths: Vec<crate::planner::Isa> = crate::planner::isa_paths_this_cpu_runs()
        .into_iter()
        .filter(|&p| p != crate::planner::Isa::baseline())
        .collect();
    let (mut checked, mut rejected, mut accepted) = (0usize, 0usize, 0usize);
    for (si, (terms, own)) in sets.iter().enumerate() {
        // The set's own fingers, and fingers taken from other sets (other lever arms and
        // postures: valid inputs of the algebra with a wider spread of N).
        let mut candidates = vec![[&own[0], &own[1], &own[2]]];
        for _ in 0..3 {
            let pick = |r: &mut rand::rngs::ChaCha8Rng, f: usize| &sets[r.random_range(0..sets.len())].1[f];
            candidates.push([&own[0], pick(&mut r, 1), pick(&mut r, 2)]);
        }
        for refs in &candidates {
            for variant in 0..3 {
                let mut t = *terms;
                if variant > 0 {
                    // A precision axis (random unit vector) instead of the plane.
                    let a = Vector3::new(r.random::<f64>() - 0.5, r.random::<f64>() - 0.5, r.random::<f64>() - 0.5)
                        .normalize();
                    t.precision_dim = 1;
                    t.precision_basis = SMatrix::<f64, 6, 2>::zeros();
                    for k in 0..3 {
                        t.precision_basis[(k, 0)] = a[k];
                    }
                    t.screen_direction = a;
                }
                let Ok(base) = evaluate(&t, refs) else { continue };
                let Some(theta) = base.precision_angle_deg else { continue };
                let mut tolerances =
                    vec![theta, theta * (1.0 + 1e-9), theta * (1.0 - 1e-9), theta + 1e-6, theta - 1e-6];
                for d in [1e-3, 1e-2, 0.1, 0.5, 1.0, 3.0, 10.0] {
                    tolerances.push(theta + d);
                    tolerances.push(theta - d);
                }
                tolerances.push(r.random::<f64>() * 90.0);
                for tol in tolerances {
                    if !(tol > 0.0 && tol < 89.99) {
                        continue;
                    }
                    t.angle_tolerance_deg = tol;
                    t.screen_cos2 = tol.to_radians().cos().powi(2);
                    t.screen_sin2 = tol.to_radians().sin().powi(2);
                    let full = evaluate(&t, refs).unwrap();
                    checked += 1;
                    // Every instruction set this CPU runs gives the baseline's results (no fused
                    // multiply-adds in the kernel; IEEE operations round the same at any width).
                    for isa in &paths {
                        assert_eq!(isa.spatial_evaluate(&t, refs).unwrap(), full, "{}", isa.name());
                        assert_eq!(
                            isa.spatial_evaluate_screened(&t, refs).unwrap(),
                            evaluate_screened(&t, refs).unwrap(),
                            "{}",
                            isa.name()
                        );
                    }
                    match evaluate_screened(&t, refs).unwrap() {
                        Screened::OutsideTolerance => {
                            rejected += 1;
                            assert!(
                                !full.within_tolerance && full.condition_number.is_some_and(f64::is_finite),
                                "set {si} variant {variant}: rejected at tolerance {tol} deg, full angle {:?}, c {:?}",
                                full.precision_angle_deg,
                                full.condition_number
                            );
                        }
                        Screened::Evaluated(c) => {
                            accepted += usize::from(c.within_tolerance);
                            assert_eq!(c, full);
                        }
                    }
                }
            }
        }
    }
    eprintln!("screen: {checked} checked, {rejected} rejected, {accepted} within the tolerance");
    assert!(checked > 3000 && rejected > 200 && accepted > checked / 5, "{checked} {rejected} {accepted}");
}
