//! The planner against the general analysis path: closed forms, pruning, symmetry, re-analysis.

use nalgebra::{Vector2, Vector3};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

use super::kernel::{FingerStage, PlanarHand, direction_and_eigen, pair_gram, stable_lambda_min};
use super::search::{SearchInput, evaluate_finger, pose_setup};
use super::*;
use crate::analysis::{analysis_data, analyze, line_angle_deg};
use crate::collision::planar::{ObjectOutline, fingers_collide};
use crate::grasp::force_closure::force_closure;
use crate::hand::ik::jacobian_conditioning;
use crate::hand::kinematics::forward_kinematics;
use crate::scenario::{self, BuiltScenario, LoadedScenario};

fn load(name: &str, overrides: &[&str]) -> (LoadedScenario, BuiltScenario) {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = scenario::load(name, &o).unwrap();
    let built = scenario::build(&loaded.scenario).unwrap();
    (loaded, built)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

mod random_hands;

/// Everything the search reads, for the tests.
struct Fixture {
    built: BuiltScenario,
    settings: PlanSettings,
    hand: PlanarHand,
    candidates: Vec<ContactCandidate>,
    pairs: space::ClosurePairs,
    outline: ObjectOutline,
}

impl Fixture {
    fn new(name: &str, overrides: &[&str]) -> Self {
        let (loaded, built) = load(name, overrides);
        let settings = scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
        let hand = PlanarHand::from_model(&built.model).unwrap();
        let candidates = candidates_for(&built.model, &settings);
        let mu = [built.model.contacts[0].mu, built.model.contacts[1].mu];
        let pairs = space::closure_pairs(&candidates, mu);
        let crate::object::Shape::Polygon(poly) = &built.model.object.shape else { panic!("planar") };
        let outline = ObjectOutline::new(poly);
        Fixture { built, settings, hand, candidates, pairs, outline }
    }

    fn input(&self) -> SearchInput<'_> {
        let t = &self.built.model.task;
        let axis: Vector3<f64> = t.rotation.column(t.precision_axis).into();
        SearchInput {
            hand: &self.hand,
            settings: &self.settings,
            candidates: &self.candidates,
            pairs: &self.pairs,
            outline: &self.outline,
            task_point: Vector2::new(t.point.x, t.point.y),
            precision_axis: Vector2::new(axis.x, axis.y),
        }
    }
}

/// Random (pose, a, b) whose fingers both pass every per-finger stage.
fn random_feasible(fx: &Fixture, rng: &mut ChaCha8Rng, count: usize) -> Vec<(usize, usize, usize)> {
    let input = fx.input();
    let n = fx.candidates.len();
    let mut out = Vec::new();
    while out.len() < count {
        let pose = rng.random_range(0..fx.settings.pose_count());
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        let ps = pose_setup(&input, pose);
        let ok = |f, c| evaluate_finger(&input, &ps, f, &fx.candidates[c]).stage == FingerStage::Pass;
        if ok(0, a) && ok(1, b) {
            out.push((pose, a, b));
        }
    }
    out
}

#[test]
fn closed_form_bx_equals_the_object_rows_of_m_sys_inverse() {
    let fx = Fixture::new("peg", &["plan.paper_literal=true"]);
    let input = fx.input();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (pose, a, b) in random_feasible(&fx, &mut rng, 40) {
        let ps = pose_setup(&input, pose);
        let (ca, cb) = (&fx.candidates[a], &fx.candidates[b]);
        let fa = evaluate_finger(&input, &ps, 0, ca);
        let fb = evaluate_finger(&input, &ps, 1, cb);
        let (x, y, phi) = fx.settings.pose(pose);
        let model = with_contacts(&fx.built.model, ca, cb);
        let data = analysis_data(&model, &object_pose(&PlanPose { x, y, phi }), &fx.built.analysis_options()).unwrap();
        let pbx = kernel::explicit_pbx(&ps, &fa, &fb);
        let general = &data.linear.output_map * &data.linear.input_map;
        let err = (general.clone() - nalgebra::DMatrix::from_column_slice(2, 4, pbx.as_slice())).norm();
        assert!(err <= 1e-9 * general.norm(), "pose {pose} ({a}, {b}): P B_x differs by {err:e}\n{general}\n{pbx}");
        // Joint angles too.
        for (i, fp) in [fa, fb].iter().enumerate() {
            for k in 0..2 {
                let q = fp.joint_angles();
                let d = crate::hand::ik::wrap_angle(q[k] - data.config.finger_angles[i][k]).abs();
                assert!(d < 1e-9, "finger {i} joint {k}: {} vs {}", q[k], data.config.finger_angles[i][k]);
            }
        }
    }
}

#[test]
fn kernel_condition_number_and_vectors_equal_the_general_analysis() {
    for name in ["peg", "l_shape_y"] {
        let fx = Fixture::new(name, &["plan.paper_literal=true"]);
        let input = fx.input();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (pose, a, b) in random_feasible(&fx, &mut rng, 60) {
            let ps = pose_setup(&input, pose);
            let (ca, cb) = (&fx.candidates[a], &fx.candidates[b]);
            let fa = evaluate_finger(&input, &ps, 0, ca);
            let fb = evaluate_finger(&input, &ps, 1, cb);
            let g = pair_gram(&ps, &fa.a, &fa.q_gram, &fb.a, &fb.q_gram);
            let (passes, lmax, _) = direction_and_eigen(&ps, g);
            for tol in [1.0f64, 5.0, 30.0, 44.0, 46.0, 60.0, 89.0] {
                let frame = ps.with_tolerance(tol);
                let angle = kernel::direction_angle_deg(g);
                if (angle - tol).abs() > 1e-9 {
                    assert_eq!(kernel::direction_passes(&frame, g), angle <= tol, "tol {tol}, angle {angle}");
                    assert_eq!(direction_and_eigen(&frame, g).0, angle <= tol);
                }
            }
            let _ = passes;
            let c = (lmax / stable_lambda_min(g, lmax)).sqrt();
            let (x, y, phi) = fx.settings.pose(pose);
            let an = analyze(
                &with_contacts(&fx.built.model, ca, cb),
                &object_pose(&PlanPose { x, y, phi }),
                &fx.built.analysis_options(),
            );
            let cg = an.condition_number.unwrap();
            assert!(rel(c, cg) < 1e-9, "{name} pose {pose} ({a}, {b}): c {c} vs {cg}");
            let angle = kernel::direction_angle_deg(g);
            let ag = an.min_vector_to_precision_axis_deg.unwrap();
            assert!((angle - ag).abs() < 1e-6, "{name}: angle {angle} vs {ag}");
            // The min vector itself, as a line: the kernel's from the Gram matrix.
            // (g is in the precision axis' frame: turn the angle back to the hand frame.)
            let th = 0.5 * (2.0 * g[1]).atan2(g[0] - g[2]) + std::f64::consts::FRAC_PI_2 + ps.axis.y.atan2(ps.axis.x);
            let vmin = Vector3::new(th.cos(), th.sin(), 0.0);
            let vg = Vector3::new(an.min_singular_vector[0], an.min_singular_vector[1], 0.0);
            assert!(line_angle_deg(&vmin, &vg) < 1e-6, "{name}: min vector {vmin:?} vs {vg:?}");
        }
    }
}

/// Each finger's base, elbow and tip in the object frame, by the general forward kinematics at
/// the joint angles `q`.
fn finger_chains(m: &SystemModel, op: &ObjectPose, q: &[Vec<f64>]) -> [[Vector2<f64>; 3]; 2] {
    let to_obj = |p: &Vector3<f64>| {
        let l = op.rotation.transpose() * (p - op.position);
        Vector2::new(l.x, l.y)
    };
    std::array::from_fn(|i| {
        let k = forward_kinematics(&m.hand.fingers[i], &q[i]);
        [to_obj(&k.joint_origins[0]), to_obj(&k.joint_origins[1]), to_obj(&k.tip)]
    })
}

/// Every candidate of the grid through the general path: force closure, `analysis_data`, the
/// conditioning of each finger, the collision rules on the general joint angles, the criterion.
/// Returns the number ranked and the ranked list, best first, with the planner's tie order.
fn brute_force(fx: &Fixture) -> (u64, Vec<crate::planner::top_k::Ranked>) {
    let model = &fx.built.model;
    let options = fx.built.analysis_options();
    let s = &fx.settings;
    let n = fx.candidates.len();
    let mut all = Vec::new();
    let mut ranked = 0;
    for pose in 0..s.pose_count() {
        let (x, y, phi) = s.pose(pose);
        let op = object_pose(&PlanPose { x, y, phi });
        for a in 0..n {
            for b in 0..n {
                let m = with_contacts(model, &fx.candidates[a], &fx.candidates[b]);
                let frames = crate::analysis::contact_frames_at(&m, &op);
                let fc = force_closure(&frames, &op.position, &m.restriction);
                if !(fc.force_closure && fc.margin > space::FORCE_CLOSURE_MARGIN_RAD) {
                    continue;
                }
                let Ok(data) = analysis_data(&m, &op, &options) else { continue };
                let q = &data.config.finger_angles;
                if (0..2).any(|i| jacobian_conditioning(&m.hand.fingers[i], &q[i]) < s.min_jacobian_ratio) {
                    continue;
                }
                let [f0, f1] = finger_chains(&m, &op, q);
                if !s.paper_literal {
                    let cs = [&fx.candidates[a], &fx.candidates[b]];
                    let hit = [&f0, &f1]
                        .iter()
                        .zip(cs)
                        .any(|(f, c)| fx.outline.finger_collides(f[0], f[1], c.point, c.face, c.normal, s.link_radius));
                    if hit {
                        continue;
                    }
                }
                let oc = &data.controllability;
                let Some(c) = oc.condition_number else { continue };
                let vmin = m.restriction.embed_point(&oc.left_singular_vectors.column(1).into_owned());
                let axis: Vector3<f64> = (op.rotation * m.task.rotation).column(m.task.precision_axis).into();
                if line_angle_deg(&vmin, &axis) > s.angle_tolerance_deg {
                    continue;
                }
                if !s.paper_literal && fingers_collide(&f0, &f1, s.link_radius) {
                    continue;
                }
                ranked += 1;
                all.push(crate::planner::top_k::Ranked { c, pose: pose as u32, a: a as u32, b: b as u32 });
            }
        }
    }
    all.sort_by(|x, y| x.rank_cmp(y));
    (ranked, all)
}

/// A reduced grid of the peg small enough for the brute force through the general analysis.
const REDUCED_PEG_GRID: [&str; 6] = [
    "plan.x=[-0.01, 0.01]",
    "plan.y=[0.06, 0.08]",
    "plan.phi=[-0.105, 0.105]",
    "plan.contact_step=0.004",
    "plan.angle_tolerance_deg=60.0",
    "plan.top_k=15",
];

#[test]
fn pruned_planner_equals_brute_force_on_a_reduced_grid() {
    // Without and with collisions, then with a joint limit that cuts some candidates (the finger
    // tables' scalar path).
    let limit = "hand.fingers.0.links.0.limits=[-0.6, 0.6]";
    for (literal, limits) in [(true, false), (false, false), (false, true)] {
        let lit = format!("plan.paper_literal={literal}");
        let mut o: Vec<&str> = REDUCED_PEG_GRID.iter().copied().chain([lit.as_str()]).collect();
        if limits {
            o.push(limit);
        }
        let fx = Fixture::new("peg", &o);
        let p = plan(&fx.built.model, &fx.settings, &fx.built.analysis_options(), crate::progress::SILENT).unwrap();
        if limits {
            let c = &p.counts;
            assert!(c.joint_limits < c.inverse_kinematics && c.joint_limits > 0, "the limit should cut some: {c:?}");
        }
        let (ranked, all) = brute_force(&fx);
        assert!(ranked > 20, "the reduced grid should rank some candidates, got {ranked}");
        assert_eq!(p.counts.finger_collision_free, ranked, "ranked candidates (paper_literal = {literal})");
        assert_eq!(p.top.len(), 15);
        // The same sequence of c, and every planned grasp among the brute force's with its c
        // (mirror twins have equal c up to rounding, so their order may differ).
        for (PlannedGrasp { rank, grasp: g }, r) in p.top.iter().zip(&all) {
            assert!(rel(g.condition_number, r.c) < 1e-9, "{} vs {}", g.condition_number, r.c);
            let found = all.iter().any(|r| {
                let (x, y, phi) = fx.settings.pose(r.pose as usize);
                let (ca, cb) = (&fx.candidates[r.a as usize], &fx.candidates[r.b as usize]);
                (g.object_pose.x, g.object_pose.y, g.object_pose.phi) == (x, y, phi)
                    && (g.contacts[0].face, g.contacts[0].s, g.contacts[1].face, g.contacts[1].s)
                        == (ca.face, ca.s, cb.face, cb.s)
                    && rel(g.condition_number, r.c) < 1e-9
            });
            assert!(found, "rank {rank} is not a brute-force candidate");
        }
    }
}

/// The mirror image (about the hand's y axis) of a peg grasp: pose `(-x, y, -phi)`, finger 0 on
/// the mirror of finger 1's contact and vice versa (the hand is mirror symmetric).
fn mirror_c(fx: &Fixture, g: &GraspSolution) -> f64 {
    let find = |p: &[f64]| {
        fx.candidates
            .iter()
            .find(|c| (c.point.x + p[0]).abs() < 1e-12 && (c.point.y - p[1]).abs() < 1e-12)
            .copied()
            .unwrap()
    };
    let (ma, mb) = (find(&g.contacts[1].point_object), find(&g.contacts[0].point_object));
    let pose = PlanPose { x: -g.object_pose.x, y: g.object_pose.y, phi: -g.object_pose.phi };
    let an = analyze(&with_contacts(&fx.built.model, &ma, &mb), &object_pose(&pose), &fx.built.analysis_options());
    assert!(an.feasible, "{:?}", an.reasons);
    an.condition_number.unwrap()
}

#[test]
fn symmetric_peg_has_mirror_twin_optima_and_the_moved_cone_breaks_them() {
    let fast = ["plan.contact_step=0.001", "plan.phi_step=0.07"];
    let fx = Fixture::new("peg", &fast);
    let p = plan(&fx.built.model, &fx.settings, &fx.built.analysis_options(), crate::progress::SILENT).unwrap();
    let best = &p.best().unwrap().grasp;
    for PlannedGrasp { rank, grasp: g } in &p.top {
        let c = mirror_c(&fx, g);
        assert!(rel(c, g.condition_number) < 1e-9, "mirror twin of rank {rank}: {c} vs {}", g.condition_number);
    }
    // The mirror image of the optimum is optimal too: its c equals the best.
    assert!(rel(mirror_c(&fx, best), best.condition_number) < 1e-9);

    // The peg with its cone moved right: the optimum's mirror image is not an optimum (the object
    // has no mirror symmetry, so its "mirror" is another grasp with another c).
    let fo = Fixture::new("peg_offset", &fast);
    let po = plan(&fo.built.model, &fo.settings, &fo.built.analysis_options(), crate::progress::SILENT).unwrap();
    let b = &po.best().unwrap().grasp;
    let symmetric_pose = b.object_pose.x == 0.0 && b.object_pose.phi == 0.0;
    let mirrored_contacts = (b.contacts[0].point_object[0] + b.contacts[1].point_object[0]).abs() < 1e-9
        && (b.contacts[0].point_object[1] - b.contacts[1].point_object[1]).abs() < 1e-9;
    assert!(!(symmetric_pose && mirrored_contacts), "the moved cone should break the symmetry: {:?}", b.object_pose);
    assert!(rel(b.condition_number, best.condition_number) > 1e-3);
}

#[test]
fn every_top_grasp_passes_dynshape_analyze() {
    for name in ["peg", "l_shape_x"] {
        let fast = ["plan.contact_step=0.001", "plan.phi_step=0.07"];
        let (loaded, built) = load(name, &fast);
        let settings = crate::scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
        let p = plan(&built.model, &settings, &built.analysis_options(), crate::progress::SILENT).unwrap();
        assert!(!p.top.is_empty() && !settings.paper_literal);
        let crate::object::Shape::Polygon(polygon) = &built.model.object.shape else { panic!("planar") };
        let outline = ObjectOutline::new(polygon);
        for PlannedGrasp { rank, grasp: g } in &p.top {
            // Through the scenario file, as `dynshape analyze <scenario> --set ...` does.
            let mut o: Vec<&str> = fast.to_vec();
            o.extend(g.analyze_overrides.iter().map(String::as_str));
            let (_, b) = load(name, &o);
            let an = analyze(&b.model, &b.pose, &b.analysis_options());
            assert!(an.feasible, "{name} rank {rank}: {:?}", an.reasons);
            let c = an.condition_number.unwrap();
            assert!(rel(c, g.condition_number) < 1e-9, "{name} rank {rank}: {c} vs {}", g.condition_number);
            assert!(an.min_vector_to_precision_axis_deg.unwrap() <= settings.angle_tolerance_deg + 1e-9);
            assert!(g.analysis.feasible);
            let ratio =
                |i: usize| jacobian_conditioning(&b.model.hand.fingers[i], &an.joint_angles.as_ref().unwrap()[i]);
            assert!(ratio(0) >= settings.min_jacobian_ratio && ratio(1) >= settings.min_jacobian_ratio);
            // The collision rules, on the general kinematics' joints.
            let chains = finger_chains(&b.model, &b.pose, an.joint_angles.as_ref().unwrap());
            for (f, c) in chains.iter().zip(&g.contacts) {
                let normal = polygon.outward_normal(c.face).unwrap();
                let point = Vector2::new(c.point_object[0], c.point_object[1]);
                assert!((f[2] - point).norm() < 1e-9, "{name} rank {rank}: tip off its contact");
                let hit = outline.finger_collides(f[0], f[1], point, c.face, normal, settings.link_radius);
                assert!(!hit, "{name} rank {rank}: a finger passes through the object");
            }
            assert!(!fingers_collide(&chains[0], &chains[1], settings.link_radius), "{name} rank {rank}");
        }
    }
}

#[test]
fn bad_input_is_an_error_naming_the_field_or_an_empty_result() {
    let try_settings = |o: &[&str]| {
        let (loaded, built) = load("peg", o);
        scenario::plan_settings(&loaded.scenario, &built.model)
    };
    for (o, field) in [
        ("plan.faces=[]", "plan.faces"),
        ("plan.faces=[9]", "plan.faces"),
        ("plan.x_step=0.0", "plan.x_step"),
        ("plan.phi_step=7.0", "plan.phi_step"),
        ("plan.y=[0.1, 0.05]", "plan.y"),
        ("plan.angle_tolerance_deg=0.0", "plan.angle_tolerance_deg"),
        ("plan.top_k=0", "plan.top_k"),
        ("plan.min_jacobian_ratio=1.5", "plan.min_jacobian_ratio"),
    ] {
        let e = try_settings(&[o]).unwrap_err();
        assert!(e.to_string().contains(field), "{o}: {e}");
    }
    // Unknown fields are refused by the schema.
    assert!(scenario::load("peg", &["plan.stepp=1".into()]).is_err());
    // A tolerance no grasp meets, or a range out of reach: an empty result with the counts.
    for o in [&["plan.faces=[0]"][..], &["plan.y=[0.5, 0.6]"][..]] {
        let (loaded, built) = load("peg", o);
        let s = crate::scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
        let p = plan(&built.model, &s, &built.analysis_options(), crate::progress::SILENT).unwrap();
        assert!(p.top.is_empty() && p.best().is_none());
        assert_eq!(p.counts.finger_collision_free, 0);
        assert!(p.counts.candidates > 0);
    }
}

#[test]
fn unsupported_models_are_refused_with_the_field() {
    let (_, built) = load("peg", &["gravity=[0.0, -9.81]"]);
    let s = crate::scenario::settings::plan_settings_of(&Default::default(), &built.model.object).unwrap();
    let e = plan(&built.model, &s, &built.analysis_options(), crate::progress::SILENT).unwrap_err();
    assert!(e.to_string().contains("gravity"), "{e}");
    let (_, built) = load("three_finger_prism", &[]);
    assert!(PlanarHand::from_model(&built.model).is_err());
}

#[test]
fn vectorised_finger_table_equals_the_scalar_kernel() {
    for name in ["peg", "l_shape_x"] {
        let fx = Fixture::new(name, &["plan.paper_literal=true"]);
        let input = fx.input();
        let px: Vec<f64> = fx.candidates.iter().map(|c| c.point.x).collect();
        let py: Vec<f64> = fx.candidates.iter().map(|c| c.point.y).collect();
        let mut table = kernel::FingerTable::default();
        for pose in (0..fx.settings.pose_count()).step_by(97) {
            let ps = pose_setup(&input, pose);
            for f in 0..2 {
                kernel::finger_table(&fx.hand.fingers[f], &px, &py, &ps, fx.settings.min_jacobian_ratio, &mut table);
                for (j, cand) in fx.candidates.iter().enumerate() {
                    let p = evaluate_finger(&input, &ps, f, cand);
                    assert_eq!(table.stage[j], p.stage as u8, "{name} pose {pose} finger {f} candidate {j}");
                    if p.stage == FingerStage::Pass {
                        for k in 0..6 {
                            assert_eq!(table.a[k][j], p.a[k]);
                            assert_eq!(table.q[k][j], p.q_gram[k]);
                        }
                        assert_eq!((table.elbow[0][j], table.elbow[1][j]), (p.elbow.x, p.elbow.y));
                    }
                }
            }
        }
    }
}

/// Each instruction-set path this CPU runs against the baseline (the build target's, SSE2 on
/// x86-64) on the peg, with and without collision checks: the same counts and the same top list
/// to the bit. A path the CPU lacks is said so, not compared.
#[test]
fn every_available_isa_path_matches_the_baseline_bit_for_bit() {
    let wider: Vec<crate::planner::isa::Isa> = crate::planner::isa::Path::ALL[1..]
        .iter()
        .filter_map(|&p| {
            let found = crate::planner::isa::Isa::checked(p);
            if found.is_none() {
                eprintln!(
                    "{} path not available on this CPU (lacks {}): not compared",
                    p.name(),
                    p.missing_features().join(", ")
                );
            }
            found
        })
        .collect();
    for literal in [true, false] {
        let lit = format!("plan.paper_literal={literal}");
        let fx = Fixture::new(
            "peg",
            &["plan.contact_step=0.002", "plan.phi_step=0.14", "plan.angle_tolerance_deg=30.0", "plan.top_k=40", &lit],
        );
        let input = fx.input();
        let (c_base, t_base) = search::search(
            &input,
            crate::planner::isa::Isa::baseline(),
            crate::progress::SILENT,
            &crate::progress::NEVER,
        );
        assert!(c_base.ranked > 40, "the grid should rank candidates: {c_base:?}");
        assert_eq!(t_base.len(), 40);
        for &path in &wider {
            assert_ne!(path, crate::planner::isa::Isa::baseline());
            let (c_wide, t_wide) = search::search(&input, path, crate::progress::SILENT, &crate::progress::NEVER);
            assert_eq!(c_wide, c_base, "{} counts", path.name());
            assert_eq!(t_wide.len(), t_base.len());
            for (w, b) in t_wide.iter().zip(&t_base) {
                assert_eq!((w.c.to_bits(), w.pose, w.a, w.b), (b.c.to_bits(), b.pose, b.a, b.b), "{}", path.name());
            }
            eprintln!("{} path compared with baseline (paper_literal = {literal}): bit-identical", path.name());
        }
    }
}

#[test]
fn a_cancelled_plan_skips_the_poses_left_and_returns_no_plan() {
    let fast = ["plan.contact_step=0.002", "plan.phi_step=0.07"];
    let fx = Fixture::new("peg", &fast);
    let (loaded, _) = load("peg", &fast);
    let refine = scenario::refine_settings(&loaded.scenario).unwrap();
    let options = fx.built.analysis_options();
    let total = fx.settings.pose_count() as u64;
    assert!(total > 50, "{total} poses");
    // Cancelled at the first pose finished: the workers finish the pose they hold and skip the rest.
    let cancel = crate::progress::Cancel::new();
    let seen = std::sync::atomic::AtomicU64::new(0);
    let progress = |u: crate::progress::ProgressUpdate<'_>| {
        seen.fetch_max(u.done, std::sync::atomic::Ordering::Relaxed);
        cancel.cancel();
    };
    let p = crate::planner::planar::plan_and_refine_cancellable(
        &fx.built.model,
        &fx.settings,
        &refine,
        &options,
        &progress,
        &cancel,
    );
    assert!(p.unwrap().is_none());
    let done = seen.into_inner();
    assert!((1..=rayon::current_num_threads() as u64).contains(&done), "{done} of {total} poses ran");
    // Not cancelled: the same plan as `plan_and_refine`, bit for bit.
    let never = crate::progress::Cancel::new();
    let a = crate::planner::planar::plan_and_refine_cancellable(
        &fx.built.model,
        &fx.settings,
        &refine,
        &options,
        crate::progress::SILENT,
        &never,
    )
    .unwrap()
    .unwrap();
    let b = crate::planner::planar::plan_and_refine(
        &fx.built.model,
        &fx.settings,
        &refine,
        &options,
        crate::progress::SILENT,
    )
    .unwrap();
    assert_eq!(serde_json::to_string(&a.top).unwrap(), serde_json::to_string(&b.top).unwrap());
    assert_eq!(a.counts.finger_collision_free, b.counts.finger_collision_free);
}

#[test]
fn the_best_overall_grasp_is_the_refined_one_when_it_beats_the_grid() {
    // What `--out` draws: the refinement's best when it improved on the grid's best.
    let fast = ["plan.contact_step=0.002", "plan.phi_step=0.07", "plan.refine_starts=2", "plan.refine_evaluations=300"];
    let fx = Fixture::new("peg", &fast);
    let (loaded, _) = load("peg", &fast);
    let refine = scenario::refine_settings(&loaded.scenario).unwrap();
    let options = fx.built.analysis_options();
    let plan = crate::planner::planar::plan_and_refine(
        &fx.built.model,
        &fx.settings,
        &refine,
        &options,
        crate::progress::SILENT,
    )
    .unwrap();
    let grid = plan.best().unwrap().grasp.condition_number;
    let refined = plan.refined.as_ref().and_then(|r| r.best_grasp()).unwrap();
    assert!(refined.grasp.condition_number > grid, "the refinement improves the grid's best");
    let (g, is_refined) = plan.best_overall().unwrap();
    assert!(is_refined && g.condition_number == refined.grasp.condition_number);
    // Without a refinement, the grid's best.
    let mut unrefined = plan.clone();
    unrefined.refined = None;
    let (g, is_refined) = unrefined.best_overall().unwrap();
    assert!(!is_refined && g.condition_number == grid);
}
