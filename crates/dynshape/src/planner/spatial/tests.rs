//! Tests of the 3-D planner: brute force through the general analysis, re-analysis through the
//! scenario overrides, determinism over thread counts, sampling, and the schema's errors.

use super::search::{contact_candidates, finger_regions, grasp_model};
use super::*;
use crate::collision;
use crate::error::Error;
use crate::scenario::{self, build, load};

/// The reduced trifinger_peg space: one position, two orientations (upright and tilted by 10 deg
/// about x), coarse candidates in narrow cones, so that a brute force through `analyze` is quick.
fn reduced(extra: &[&str]) -> (scenario::LoadedScenario, scenario::BuiltScenario, SpatialPlanSettings) {
    let mut set: Vec<String> = vec![
        "plan.position={ list = [[0.0, 0.0, 0.097]] }".into(),
        "plan.orientation={ kind = \"axis\", axis = [1.0, 0.0, 0.0], range_deg = [0.0, 10.0], step_deg = 10.0 }".into(),
        "plan.contacts={ spacing = 0.008, normal_cone_deg = 30.0, towards = \"nominal_contact\" }".into(),
        "plan.top_k=3".into(),
        // The built-in refines its five reported grasps; these tests plan the discrete search.
        "plan.refine_starts=0".into(),
    ];
    set.extend(extra.iter().map(|s| s.to_string()));
    let loaded = load("trifinger_peg", &set).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let settings = scenario::spatial_plan_settings(&built).unwrap();
    (loaded, built, settings)
}

fn plan_of(built: &scenario::BuiltScenario, settings: &SpatialPlanSettings) -> SpatialPlan {
    let geometry = built.hand_collision_geometry().unwrap();
    plan_spatial(&built.model, settings, &built.analysis_options(), Some(&geometry), crate::progress::SILENT).unwrap()
}

/// A brute force over the reduced space: every pose and every set of distinct contacts from the
/// fingers' regions, analysed in full; the feasible ones within the tolerance and away from
/// singular configurations that `keep` accepts, ranked by c (ties: first found). The best
/// `(c, pose, set)` and how many were kept.
fn brute_force(
    built: &scenario::BuiltScenario,
    settings: &SpatialPlanSettings,
    mut keep: impl FnMut(usize, [u32; 3], &Analysis) -> bool,
) -> (Option<(f64, usize, [u32; 3])>, usize) {
    let model = &built.model;
    let candidates = contact_candidates(&model.object, settings).unwrap();
    let regions = finger_regions(model, settings, &candidates).unwrap();
    // The planner tests collisions in its own stage (`keep` adds them where a test wants them).
    let options = built.analysis_options().without_collisions();
    let subset: Vec<usize> = (0..model.hand.fingers.len()).collect();
    let mut found: Option<(f64, usize, [u32; 3])> = None;
    let mut kept = 0;
    for p in 0..settings.pose_count() {
        let pose = settings.pose(p);
        for &a in &regions[0] {
            for &b in &regions[1] {
                for &c in &regions[2] {
                    if a == b || b == c || a == c {
                        continue;
                    }
                    let cs = [&candidates[a as usize], &candidates[b as usize], &candidates[c as usize]];
                    let an = analyze(&grasp_model(model, &subset, &cs, settings.mu), &pose, &options);
                    // The planner's distance from singular configurations (the analysis' own
                    // limit is looser).
                    let conditioned = an.fingers.as_ref().is_some_and(|fs| {
                        fs.iter().all(|f| {
                            let j = nalgebra::DMatrix::from_fn(3, f.contact_jacobian[0].len(), |r, c| {
                                f.contact_jacobian[r][c]
                            });
                            crate::linalg::inverse_condition(&j).unwrap_or(0.0) >= settings.min_jacobian_ratio
                        })
                    });
                    let thin = crate::analysis::thinnest_friction_margin(&an, settings.min_friction_margin_n);
                    if an.feasible
                        && an.precision_within_tolerance == Some(true)
                        && thin.is_none()
                        && conditioned
                        && keep(p, [a, b, c], &an)
                    {
                        kept += 1;
                        let cn = an.condition_number.unwrap();
                        if found.is_none_or(|(best_c, _, _)| cn > best_c) {
                            found = Some((cn, p, [a, b, c]));
                        }
                    }
                }
            }
        }
    }
    (found, kept)
}

fn assert_best_is(
    plan: &SpatialPlan,
    built: &scenario::BuiltScenario,
    settings: &SpatialPlanSettings,
    found: (f64, usize, [u32; 3]),
) {
    let best = plan.best().expect("the reduced space holds a grasp that meets the criterion");
    let (c, p, set) = found;
    let candidates = contact_candidates(&built.model.object, settings).unwrap();
    assert!((best.condition_number - c).abs() <= 1e-12 * c, "planner {} vs brute force {c}", best.condition_number);
    assert_eq!(best.position, settings.pose_parts(p).0);
    assert_eq!(best.rotation_rpy, settings.pose_parts(p).1.rpy);
    let faces: Vec<usize> = set.iter().map(|&k| candidates[k as usize].surface.face).collect();
    assert_eq!(best.contacts.iter().map(|k| k.face).collect::<Vec<_>>(), faces);
}

#[test]
fn the_best_grasp_equals_a_brute_force_through_the_general_analysis() {
    let (_, built, settings) = reduced(&["plan.collisions=false"]);
    let plan = plan_of(&built, &settings);
    assert!(plan.counts.exhaustive);
    assert!(!plan.counts.collisions_checked);
    assert!(plan.top.iter().all(|g| g.collisions == CollisionVerdict::NotChecked && g.clearance.is_none()));
    let (found, feasible) = brute_force(&built, &settings, |_, _, _| true);
    assert!(feasible >= plan.top.len());
    assert_best_is(&plan, &built, &settings, found.unwrap());
}

/// A grasp as the scenario with the grasp's overrides: its analysis, its collision report through
/// the scenario (`CollisionSettings`, default geometry) at the analysis' joint angles
/// with the accepted penetration `margin_m` (m), and the built scenario.
fn scenario_collisions(
    loaded: &scenario::LoadedScenario,
    overrides: &[String],
    margin_m: f64,
) -> (Analysis, collision::CollisionReport, scenario::BuiltScenario) {
    let mut ov = loaded.overrides.clone();
    ov.extend(overrides.iter().cloned());
    let s = scenario::parse(&loaded.origin, &loaded.text, &ov).unwrap();
    let b = build(&s).unwrap();
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    let q = a.joint_angles.clone().expect("a feasible grasp has joint angles");
    let r = collision::CollisionSettings::new(
        &b.model,
        &b.collision_geometry,
        margin_m,
        collision::DistalLinkRule::default(),
    )
    .unwrap()
    .report(&b.model, &b.pose, &q);
    (a, r, b)
}

#[test]
fn with_collisions_the_best_grasp_equals_a_brute_force_through_analyze_and_the_scenario_collisions() {
    // A wider tolerance, so that the reduced space holds several grasps; its best grasp clears
    // everything by some gap g (its two closest fingers). Demanding a gap just above g
    // (`plan.collision_margin = -(g + 1 um)`) makes that grasp and every closer one collide.
    let wide = ["task.angle_tolerance_deg=30.0", "plan.top_k=50"];
    let (_, built, settings) = reduced(&wide);
    let free = plan_of(&built, &settings);
    assert!(free.counts.collisions_checked && free.top.len() >= 3, "{:?}", free.counts);
    let gap = free.best().and_then(|g| g.clearance.as_ref()).unwrap().min_clearance_m;
    assert!(gap > 0.0);
    let margin = -(gap + 1e-6);
    let demand = format!("plan.collision_margin={margin:?}");
    let (loaded, built, settings) = reduced(&[wide[0], wide[1], &demand]);
    assert_eq!(settings.collision_margin_m, margin);
    let plan = plan_of(&built, &settings);
    assert!(plan.counts.collision_free < plan.counts.collision_tested, "some candidates collide: {:?}", plan.counts);
    assert_eq!(plan.counts.grip_tested, plan.counts.collision_free);
    let candidates = contact_candidates(&built.model.object, &settings).unwrap();
    let names: Vec<String> = built.model.hand.fingers.iter().map(|f| f.name.clone()).collect();
    let mut colliding = 0;
    let (found, kept) = brute_force(&built, &settings, |p, set, an| {
        let (position, orientation) = settings.pose_parts(p);
        let cs: Vec<&search::Candidate> = set.iter().map(|&k| &candidates[k as usize]).collect();
        let (a, r, _) = scenario_collisions(&loaded, &overrides(position, orientation.rpy, &names, &cs), margin);
        assert_eq!(a.condition_number, an.condition_number);
        colliding += usize::from(!r.collision_free);
        r.collision_free
    });
    assert!(colliding > 0 && kept > 0, "{colliding} colliding, {kept} free");
    assert_eq!(kept, plan.top.len());
    // The collisions change the answer: the best grasp without them collides.
    let (unchecked, _) = brute_force(&built, &settings, |_, _, _| true);
    assert_ne!(unchecked.map(|f| (f.1, f.2)), found.map(|f| (f.1, f.2)));
    assert_best_is(&plan, &built, &settings, found.unwrap());
    // No reported grasp collides; its least clearance is the scenario's.
    for g in &plan.top {
        assert_eq!(g.collisions, CollisionVerdict::Free);
        let (_, r, b) = scenario_collisions(&loaded, &g.analyze_overrides, margin);
        assert!(r.collision_free, "{r:?}");
        let least = collision::least_of_report(&b.model, &r, margin).unwrap();
        let mine = g.clearance.as_ref().unwrap();
        assert!((least.min_clearance_m - mine.min_clearance_m).abs() <= 1e-12, "{least:?} vs {mine:?}");
        assert!(!mine.colliding && mine.min_clearance_m >= gap + 1e-6);
    }
}

/// The smallest friction margin over the contacts of an analysed grasp, N.
fn least_friction_margin_n(a: &Analysis) -> f64 {
    a.contacts.iter().map(|c| c.friction.unwrap().margin_n).fold(f64::INFINITY, f64::min)
}

#[test]
fn a_least_friction_margin_is_honoured_and_changes_the_answer_as_a_brute_force_says() {
    // Without a margin asked for, the reduced space's grasps keep margins from a few hundredths
    // of a newton up; asking for the median margin refuses about half of them.
    let wide = ["task.angle_tolerance_deg=30.0", "plan.top_k=200", "plan.collisions=false"];
    let (_, built, settings) = reduced(&[wide[0], wide[1], wide[2], "plan.min_friction_margin_n=0"]);
    assert_eq!(settings.min_friction_margin_n, Some(0.0));
    let free = plan_of(&built, &settings);
    let mut margins: Vec<f64> = free.top.iter().map(|g| least_friction_margin_n(&g.analysis)).collect();
    assert!(margins.len() >= 6, "{} grasps", margins.len());
    margins.sort_by(f64::total_cmp);
    let ask = margins[margins.len() / 2];
    let demand = format!("plan.min_friction_margin_n={ask:?}");
    let (_, built, settings) = reduced(&[wide[0], wide[1], wide[2], &demand]);
    let plan = plan_of(&built, &settings);
    assert!(!plan.top.is_empty() && plan.top.len() < free.top.len(), "{} of {}", plan.top.len(), free.top.len());
    for g in &plan.top {
        assert!(least_friction_margin_n(&g.analysis) >= ask, "{}", least_friction_margin_n(&g.analysis));
    }
    let (found, kept) = brute_force(&built, &settings, |_, _, _| true);
    assert_eq!(kept, plan.top.len());
    assert_best_is(&plan, &built, &settings, found.unwrap());
    // The default asks 1 % of the normal forces (0.06 N at trifinger_peg's 6 N grip).
    let (_, built, settings) = reduced(&[wide[0], wide[1], wide[2]]);
    assert_eq!(settings.min_friction_margin_n, None);
    for g in &plan_of(&built, &settings).top {
        assert!(least_friction_margin_n(&g.analysis) >= 0.06 - 1e-9);
    }
}

#[test]
fn a_least_clearance_is_honoured_by_the_collision_stage() {
    let wide = ["task.angle_tolerance_deg=30.0", "plan.top_k=200"];
    let (_, built, settings) = reduced(&[wide[0], wide[1], "plan.min_clearance_m=0"]);
    assert_eq!(settings.collision_margin_m, 0.0);
    let touching = plan_of(&built, &settings);
    let gaps: Vec<f64> = touching.top.iter().map(|g| g.clearance.as_ref().unwrap().min_clearance_m).collect();
    let ask = 0.005;
    assert!(gaps.iter().any(|&g| g < ask) && gaps.iter().any(|&g| g >= ask), "{gaps:?}");
    let (_, built, settings) = reduced(&[wide[0], wide[1], &format!("plan.min_clearance_m={ask}")]);
    assert_eq!(settings.collision_margin_m, -ask);
    let plan = plan_of(&built, &settings);
    assert_eq!(plan.top.len(), gaps.iter().filter(|&&g| g >= ask).count());
    assert!(plan.top.iter().all(|g| g.clearance.as_ref().unwrap().min_clearance_m >= ask));
    // The default keeps 1 mm.
    let (_, _, settings) = reduced(&[]);
    assert_eq!(settings.collision_margin_m, -crate::analysis::DEFAULT_MIN_CLEARANCE_M);
    // One threshold: collision_margin and min_clearance_m together are refused.
    let both = ["plan.collision_margin=0.001", "plan.min_clearance_m=0.001"];
    let loaded = load("trifinger_peg", &both.map(String::from)).unwrap();
    let e = scenario::spatial_plan_settings(&build(&loaded.scenario).unwrap()).unwrap_err();
    assert!(e.to_string().contains("plan.min_clearance_m"), "{e}");
    for bad in ["plan.min_clearance_m=-0.001", "plan.min_clearance_m=0.5", "plan.min_friction_margin_n=-1"] {
        let loaded = load("trifinger_peg", &[bad.to_string()]).unwrap();
        let e = scenario::spatial_plan_settings(&build(&loaded.scenario).unwrap()).unwrap_err();
        assert!(e.to_string().contains(bad.split('=').next().unwrap()), "{bad}: {e}");
    }
}

#[test]
fn every_reported_grasp_reanalysed_through_its_overrides_is_feasible_with_the_same_c() {
    let (loaded, built, settings) = reduced(&[]);
    let plan = plan_of(&built, &settings);
    assert!(!plan.top.is_empty());
    let mut previous = f64::INFINITY;
    for g in &plan.top {
        assert!(g.condition_number <= previous, "ranked by c");
        previous = g.condition_number;
        let mut ov = loaded.overrides.clone();
        ov.extend(g.analyze_overrides.iter().cloned());
        let s = scenario::parse(&loaded.origin, &loaded.text, &ov).unwrap();
        let b = build(&s).unwrap();
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        assert!(a.feasible, "{:?}", a.reasons);
        assert_eq!(a.precision_within_tolerance, Some(true));
        let c = a.condition_number.unwrap();
        assert!((c - g.condition_number).abs() <= 1e-12 * c, "{c} vs {}", g.condition_number);
        assert!((a.precision_subspace_angle_deg.unwrap() - g.angle_deg).abs() <= 1e-9);
        assert_eq!(g.analysis.condition_number, Some(c));
    }
}

#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    let (_, built, settings) = reduced(&["plan.budget_evaluations=150"]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let p = pool.install(|| plan_of(&built, &settings));
        serde_json::to_string(&(&p.top, &p.counts)).unwrap()
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn the_default_sampled_search_of_the_built_in_does_not_depend_on_the_thread_count() {
    // The built-in's own space (34,749 poses x 30,300 force-closure sets), sampled by pose as by
    // default: the candidates of a pose are split over the threads, and the plan is the same.
    let loaded =
        load("trifinger_peg", &["plan.budget_evaluations=2500".into(), "plan.refine_starts=0".into()]).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let settings = scenario::spatial_plan_settings(&built).unwrap();
    // A budget this small draws 25 sets at each of 100 poses.
    let m = crate::planner::spatial::space::default_sets_per_sampled_pose(2500);
    assert_eq!((m, settings.sets_per_sampled_pose), (25, Some(m)));
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| plan_of(&built, &settings))
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.counts.evaluated, 2500);
    assert_eq!(a.counts.poses_visited, 2500u64.div_ceil(m));
    assert!(a.counts.criterion_kernel > 0 && a.best().is_some());
    assert_eq!(
        serde_json::to_string(&(&a.top, &a.counts)).unwrap(),
        serde_json::to_string(&(&b.top, &b.counts)).unwrap()
    );
}

#[test]
fn a_small_default_budget_samples_fewer_sets_at_a_hundred_poses_and_still_finds_grasps() {
    use crate::planner::spatial::space::{DEFAULT_SETS_PER_SAMPLED_POSE, default_sets_per_sampled_pose};
    assert_eq!(default_sets_per_sampled_pose(1_000_000), DEFAULT_SETS_PER_SAMPLED_POSE);
    assert_eq!(default_sets_per_sampled_pose(100_000), DEFAULT_SETS_PER_SAMPLED_POSE);
    assert_eq!(default_sets_per_sampled_pose(2000), 20);
    assert_eq!(default_sets_per_sampled_pose(50), 1);
    // With 1000 sets a pose, `--budget 2000` would look at two poses of trifinger_peg, and
    // neither holds a grasp along the precision plane; at 100 poses of 20 sets some do.
    let set = |o: &[&str]| o.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    for (overrides, finds) in [
        (set(&["plan.budget_evaluations=2000", "plan.refine_starts=0"]), true),
        (set(&["plan.budget_evaluations=2000", "plan.refine_starts=0", "plan.sets_per_sampled_pose=1000"]), false),
    ] {
        let built = build(&load("trifinger_peg", &overrides).unwrap().scenario).unwrap();
        let plan = plan_of(&built, &scenario::spatial_plan_settings(&built).unwrap());
        assert_eq!(plan.counts.poses_visited, if finds { 100 } else { 2 });
        assert_eq!(plan.best().is_some(), finds, "{overrides:?}");
    }
}

#[test]
fn a_sampled_search_is_seeded_and_finds_only_grasps_of_the_whole_space() {
    let (_, built, settings) = reduced(&[]);
    let all = plan_of(&built, &settings);
    let budget = all.counts.space / 3;
    let (_, built, sampled) = reduced(&[&format!("plan.budget_evaluations={budget}"), "plan.seed=5"]);
    let a = plan_of(&built, &sampled);
    assert!(!a.counts.exhaustive);
    assert_eq!(a.counts.evaluated, budget);
    let b = plan_of(&built, &sampled);
    assert_eq!(serde_json::to_string(&a.top).unwrap(), serde_json::to_string(&b.top).unwrap());
    // A sampled grasp is one of the exhaustive search's survivors, so it cannot beat its best.
    for g in &a.top {
        assert!(g.condition_number <= all.best().unwrap().condition_number);
    }
    let (_, built, other) = reduced(&[&format!("plan.budget_evaluations={budget}"), "plan.seed=6"]);
    assert_eq!(plan_of(&built, &other).counts.evaluated, budget);
}

#[test]
fn a_search_sampled_pose_by_pose_draws_its_sets_at_few_poses_and_is_seeded() {
    // `plan.sets_per_sampled_pose`: `ceil(budget / n)` poses, `n` distinct sets at each (the last
    // the remainder), the same result for a seed whatever the thread count, and only grasps of
    // the whole space.
    let (_, built, settings) = reduced(&[]);
    let all = plan_of(&built, &settings);
    let per_pose = all.counts.space / all.counts.poses;
    let (n, budget) = (per_pose / 4, all.counts.space / 3);
    let set = [format!("plan.budget_evaluations={budget}"), format!("plan.sets_per_sampled_pose={n}")];
    let (_, built, sampled) = reduced(&[&set[0], &set[1]]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| plan_of(&built, &sampled))
    };
    let (a, b) = (run(1), run(2));
    assert!(!a.counts.exhaustive);
    assert_eq!(a.counts.evaluated, budget);
    // Every pose of the reduced space is drawn (n is a quarter of a pose's sets, the budget a
    // third of the space), so more sets go to each.
    let m = n.max(budget.div_ceil(all.counts.poses));
    assert_eq!(a.counts.poses_visited, budget.div_ceil(m));
    assert_eq!(
        serde_json::to_string(&(&a.top, &a.counts)).unwrap(),
        serde_json::to_string(&(&b.top, &b.counts)).unwrap()
    );
    for g in &a.top {
        assert!(g.condition_number <= all.best().unwrap().condition_number);
    }
    // Fewer poses than the space holds: n sets at each of ceil(budget / n).
    let small = [format!("plan.budget_evaluations={}", 2 * n + 1), format!("plan.sets_per_sampled_pose={n}")];
    let four =
        "plan.position={ list = [[0.0, 0.0, 0.097], [0.002, 0.0, 0.097], [0.0, 0.002, 0.097], [0.002, 0.002, 0.097]] }";
    let (_, built, few) = reduced(&[four, &small[0], &small[1]]);
    assert!(n >= 1 && few.pose_count() == 8);
    let c = plan_of(&built, &few);
    assert_eq!((c.counts.evaluated, c.counts.poses_visited), (2 * n + 1, 3));
    let (_, built, mut uniform) = reduced(&[four, &small[0]]);
    uniform.sets_per_sampled_pose = None;
    assert!(plan_of(&built, &uniform).counts.poses_visited > 3, "uniform sampling spreads over the poses");
    // By default the sample is clustered by pose too (this budget is small: 100 poses' worth).
    let (_, _, default) = reduced(&[four, &small[0]]);
    let expected = crate::planner::spatial::space::default_sets_per_sampled_pose(2 * n + 1);
    assert_eq!(default.sets_per_sampled_pose, Some(expected));
    // Zero sets is refused, naming the field.
    let loaded = load("trifinger_peg", &["plan.sets_per_sampled_pose=0".to_string()]).unwrap();
    let e = scenario::spatial_plan_settings(&build(&loaded.scenario).unwrap()).unwrap_err().to_string();
    assert!(e.contains("plan.sets_per_sampled_pose"), "{e}");
}

#[test]
fn the_finger_table_places_fingers_as_the_analysis_does() {
    // A candidate that passes every finger test is placed by `configure` with the same angles.
    let (_, built, settings) = reduced(&[]);
    let plan = plan_of(&built, &settings);
    let g = plan.best().unwrap();
    let angles = g.analysis.joint_angles.as_ref().unwrap();
    for (i, f) in g.fingers.iter().enumerate() {
        let k = built.model.hand.fingers.iter().position(|m| &m.name == f).unwrap();
        let finger = &built.model.hand.fingers[k];
        crate::hand::ik::check_joint_limits(finger, k, &angles[i]).unwrap();
    }
    assert!(plan.counts.finger_table_entries > 0);
    assert!(plan.counts.reachable >= plan.counts.inverse_kinematics);
    assert!(plan.counts.inverse_kinematics >= plan.counts.joint_limits);
    assert!(plan.counts.joint_limits >= plan.counts.non_singular);
    assert!(plan.counts.non_singular >= plan.counts.full_rank);
    assert!(plan.counts.full_rank >= plan.counts.precision_direction);
    assert!(plan.counts.collisions_checked);
    assert!(plan.counts.collision_tested <= plan.counts.precision_direction);
    assert!(plan.counts.collision_tested >= plan.counts.collision_free);
    assert_eq!(plan.counts.collision_free, plan.counts.grip_tested);
    assert!(plan.counts.grip_tested >= plan.counts.grip_holds);
    assert_eq!(plan.counts.grip_holds, plan.counts.reported);
    // The trifinger_peg grasps clear everything (the fingers' meshed links as 10 mm capsules).
    assert!(plan.top.iter().all(|g| g.collisions == CollisionVerdict::Free));
    assert!(plan.top.iter().all(|g| g.clearance.as_ref().is_some_and(|c| c.min_clearance_m > 0.0)));
}

#[test]
fn the_cheap_force_closure_test_only_rejects_sets_that_are_not_force_closure() {
    use crate::grasp::force_closure::force_closure;
    use crate::grasp::friction::ContactFrame;
    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut rejected = 0;
    for _ in 0..300 {
        let frames: Vec<ContactFrame> = (0..3)
            .map(|_| {
                let n = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5)
                    .normalize();
                ContactFrame { position: 0.01 * n, normal: n, mu: 0.5 }
            })
            .collect();
        let inward: Vec<Vector3<f64>> = frames.iter().map(|f| -f.normal).collect();
        if search::surely_not_force_closure(&inward, 0.5) {
            rejected += 1;
            let r = crate::space::Restriction::spatial();
            assert!(!force_closure(&frames, &Vector3::zeros(), &r).force_closure);
        }
    }
    assert!(rejected > 30, "{rejected}");
}

/// The cone program's margin below which its verdict is its solver's rounding: Clarabel's default
/// tolerances are 1e-8, and a set whose true margin is 0 comes back with `t*` about 1e-9 (below
/// `SOCP_MARGIN_TOLERANCE`, 1e-7).
const SOCP_NOISE: f64 = 1e-7;

/// Random three-contact sets in space on a sphere and on a box (positions, normals and friction
/// drawn from a seed): wherever the cheap tests decide, they agree with the cone program; and
/// the decided share is large.
#[test]
fn the_cheap_force_closure_tests_agree_with_the_cone_program() {
    use crate::grasp::force_closure::{THREE_CONTACT_BAND, force_closure, three_contact_margin};
    use crate::grasp::friction::ContactFrame;
    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
    use search::ClosureDecision;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let r = crate::space::Restriction::spatial();
    let (mut rejects, mut accepts, mut open, mut closure, mut noise) = (0, 0, 0, 0, 0);
    for k in 0..400 {
        let mu = rng.random_range(0.1..1.2);
        let frames: Vec<ContactFrame> = (0..3)
            .map(|_| {
                let v = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
                if k % 2 == 0 {
                    // On a sphere of radius 30 mm.
                    let n = v.normalize();
                    ContactFrame { position: 0.03 * n, normal: n, mu }
                } else {
                    // On a 50 x 90 x 170 mm box: the face of the largest scaled component.
                    let half = Vector3::new(0.025, 0.045, 0.085);
                    let s = v.component_div(&half);
                    let a = s.iamax();
                    let mut n = Vector3::zeros();
                    n[a] = s[a].signum();
                    let mut p = 2.0 * v.component_mul(&half);
                    p[a] = n[a] * half[a];
                    ContactFrame { position: p, normal: n, mu }
                }
            })
            .collect();
        let verdict = force_closure(&frames, &Vector3::zeros(), &r);
        let socp = verdict.force_closure;
        closure += usize::from(socp);
        let decision = search::decide_force_closure(&frames, &r);
        match decision {
            ClosureDecision::NecessaryRejects => rejects += 1,
            ClosureDecision::SufficientAccepts => accepts += 1,
            ClosureDecision::ConeProgram(v) => {
                open += 1;
                assert_eq!(v, socp);
            }
        }
        if decision.force_closure() != socp {
            // Only where the cone program's margin is its own rounding (a set on the boundary,
            // true margin 0, e.g. a cone that meets the contacts' plane only at the apex).
            assert!(
                verdict.margin.abs() < SOCP_NOISE,
                "cheap {decision:?} vs {verdict:?} (margin {:?}) for {frames:?}",
                three_contact_margin(&frames)
            );
            noise += 1;
        }
        // The margin's sign is the verdict, also without the band.
        if let Some(m) = three_contact_margin(&frames)
            && m.abs() > THREE_CONTACT_BAND
            && verdict.margin.abs() >= SOCP_NOISE
        {
            assert_eq!(m > 0.0, socp, "margin {m} for {frames:?}");
        }
    }
    // Both verdicts occur often, and the cone program runs on few sets.
    assert!(closure > 40 && closure < 360, "closure {closure}");
    assert!(rejects > 40 && accepts > 40, "rejects {rejects} accepts {accepts}");
    assert!(open <= 40, "open {open}");
    assert!(noise <= 20, "noise {noise}");
}

/// The closed form's margin is invariant under a rigid motion of the contacts and under a
/// permutation of them (it depends on the geometry only).
#[test]
fn the_three_contact_margin_is_invariant_under_motion_and_order() {
    use crate::grasp::force_closure::three_contact_margin;
    use crate::grasp::friction::ContactFrame;
    use crate::rotation::from_rpy;
    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut checked = 0;
    for _ in 0..100 {
        let frames: Vec<ContactFrame> = (0..3)
            .map(|_| {
                let n = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5)
                    .normalize();
                ContactFrame { position: 0.03 * n, normal: n, mu: 0.6 }
            })
            .collect();
        let rot = from_rpy(&Vector3::new(rng.random::<f64>() * 6.0, rng.random::<f64>() * 3.0, rng.random::<f64>()));
        let shift = Vector3::new(0.1, -0.2, 0.05);
        let moved: Vec<ContactFrame> = frames
            .iter()
            .map(|c| ContactFrame { position: rot * c.position + shift, normal: rot * c.normal, mu: c.mu })
            .collect();
        let permuted = vec![frames[2].clone(), frames[0].clone(), frames[1].clone()];
        let (Some(a), Some(b), Some(c)) =
            (three_contact_margin(&frames), three_contact_margin(&moved), three_contact_margin(&permuted))
        else {
            continue;
        };
        assert!((a - b).abs() < 1e-9, "{a} {b}");
        assert!((a - c).abs() < 1e-9, "{a} {c}");
        checked += 1;
    }
    assert!(checked > 90, "{checked}");
}

#[test]
fn a_finger_subset_is_analysed_through_grasp_fingers() {
    let loaded = load(
        "allegro_sugar_box",
        &[
            "grasp.fingers=[\"index\", \"middle\", \"thumb\"]".into(),
            "grasp.contacts=[{ point = [0.013373, 0.0183, 0.088] }, { point = [0.014219, -0.0167, 0.088] }, { point = [-0.029268, -0.0167, 0.088] }]".into(),
        ],
    )
    .unwrap();
    let b = build(&loaded.scenario).unwrap();
    assert_eq!(b.model.hand.fingers.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), ["index", "middle", "thumb"]);
    assert_eq!(b.model.contacts.len(), 3);
    let bad = load("allegro_sugar_box", &["grasp.fingers=[\"index\", \"pinky\", \"thumb\", \"ring\"]".into()]).unwrap();
    assert!(matches!(build(&bad.scenario), Err(Error::InvalidField { field, .. }) if field == "grasp.fingers.1"));
}

#[test]
fn bad_spatial_plan_fields_are_named() {
    let field = |set: &[&str]| {
        let loaded = load("trifinger_peg", &set.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
        let built = build(&loaded.scenario).unwrap();
        match scenario::spatial_plan_settings(&built) {
            Err(Error::InvalidField { field, .. }) => field,
            other => panic!("expected an invalid field, got {other:?}"),
        }
    };
    assert_eq!(field(&["plan.position.step=0.0"]), "plan.position.step");
    assert_eq!(field(&["plan.orientation.kind=\"spiral\""]), "plan.orientation.kind");
    assert_eq!(field(&["plan.orientation={ kind = \"fixed\", cone_deg = 3.0 }"]), "plan.orientation.cone_deg");
    assert_eq!(field(&["plan.contacts.spacing=-1.0"]), "plan.contacts.spacing");
    assert_eq!(field(&["plan.fingers=[\"finger_0\", \"thumb\"]"]), "plan.fingers.1");
    assert_eq!(field(&["plan.finger_subsets=4"]), "plan.finger_subsets");
    assert_eq!(field(&["plan.budget_s=0.0"]), "plan.budget_s");
    assert_eq!(field(&["plan.budget_evaluations=0"]), "plan.budget_evaluations");
    assert_eq!(field(&["plan.x_step=0.02"]), "plan.x");
    assert_eq!(field(&["plan.top_k=0"]), "plan.top_k");
    // The planar planner refuses the spatial fields.
    let loaded = load("peg", &["plan.seed=3".into()]).unwrap();
    let built = build(&loaded.scenario).unwrap();
    assert!(matches!(built.plan_settings(), Err(Error::InvalidField { field, .. }) if field == "plan.seed"));
}

/// The search's inputs for `settings` (as `plan_spatial` builds them).
struct Inputs {
    candidates: Vec<search::Candidate>,
    subsets: Vec<search::SubsetSets>,
    reach: Vec<f64>,
}

fn inputs(model: &crate::system::SystemModel, settings: &SpatialPlanSettings) -> Inputs {
    let candidates = contact_candidates(&model.object, settings).unwrap();
    let regions = finger_regions(model, settings, &candidates).unwrap();
    let subsets = settings
        .finger_subsets
        .iter()
        .map(|f| search::subset_sets(model, f, &regions, &candidates, settings.mu).unwrap())
        .collect();
    let reach = model.hand.fingers.iter().map(search::reach_m).collect();
    Inputs { candidates, subsets, reach }
}

#[test]
fn the_fast_kernel_and_the_general_path_give_the_same_survivors_and_counts() {
    // Every pose of the reduced space evaluated twice: through the kernel, and with the kernel
    // off (every candidate through the general analysis). Same survivors, same stage counts; c
    // within the general path's finite-difference accuracy.
    let (_, built, settings) = reduced(&[]);
    let options = built.analysis_options();
    let inp = inputs(&built.model, &settings);
    let input = |fast_kernel| search::SearchInput {
        model: &built.model,
        settings: &settings,
        options: &options,
        candidates: &inp.candidates,
        subsets: &inp.subsets,
        reach: &inp.reach,
        fast_kernel,
        isa: crate::planner::Isa::baseline(),
    };
    let (fast, general) = (input(true), input(false));
    let every = vec![None; inp.subsets.len()];
    let (mut survivors, mut kernel_count, mut max_rel) = (0, 0, 0.0f64);
    for p in 0..settings.pose_count() {
        let (a, ca) = search::evaluate_pose(&fast, p, &every);
        let (b, cb) = search::evaluate_pose(&general, p, &every);
        assert_eq!(ca.criterion_general, 0, "trifinger_peg is inside the kernel's scope");
        assert_eq!(cb.criterion_kernel, 0);
        assert_eq!(ca.criterion_kernel, cb.criterion_general);
        assert_eq!(cb.kernel_tables, 0);
        assert!(ca.kernel_tables <= ca.finger_entries);
        let strip = |c: &search::PoseCounts| search::PoseCounts {
            criterion_kernel: 0,
            criterion_general: 0,
            kernel_tables: 0,
            ..*c
        };
        assert_eq!(strip(&ca), strip(&cb), "pose {p}");
        assert_eq!(a.len(), b.len(), "pose {p}");
        for (x, y) in a.iter().zip(&b) {
            assert_eq!((x.pose, x.subset, x.set), (y.pose, y.subset, y.set));
            let rel = (x.condition_number - y.condition_number).abs() / y.condition_number;
            max_rel = max_rel.max(rel);
            assert!((x.angle_deg - y.angle_deg).abs() < 1e-6, "{} vs {}", x.angle_deg, y.angle_deg);
        }
        survivors += a.len();
        kernel_count += ca.criterion_kernel;
    }
    assert!(survivors > 0 && kernel_count > 0);
    assert!(max_rel < super::RERANK_TOLERANCE, "kernel vs general c: {max_rel:e}");
}

#[test]
fn the_pose_cache_sizes_are_those_the_memory_statement_gives() {
    // The module documentation states 32 bytes per (finger, candidate) cell and 648 per table.
    assert_eq!(search::FINGER_CELL_BYTES, 32);
    assert_eq!(search::FINGER_TABLE_BYTES, 648);
}

#[test]
fn the_plan_counts_the_criterion_paths_and_reports_the_general_c() {
    let (_, built, settings) = reduced(&[]);
    let plan = plan_of(&built, &settings);
    let c = &plan.counts;
    assert_eq!(c.criterion_kernel + c.criterion_general, c.non_singular);
    assert!(c.criterion_kernel > 0);
    assert_eq!(c.criterion_general, 0);
    assert!(c.kernel_tables > 0 && c.kernel_tables <= c.finger_table_entries);
    for g in &plan.top {
        assert_eq!(Some(g.condition_number), g.analysis.condition_number);
        assert_eq!(Some(g.angle_deg), g.analysis.precision_subspace_angle_deg);
        assert!((g.search_condition_number - g.condition_number).abs() < super::RERANK_TOLERANCE * g.condition_number);
    }
    // The internal-force stiffness is outside the kernel: every criterion through the general path.
    let (_, built, settings) = reduced(&["analysis.stiffness=\"with_internal_force\""]);
    let plan = plan_of(&built, &settings);
    assert_eq!(plan.counts.criterion_kernel, 0);
    assert_eq!(plan.counts.criterion_general, plan.counts.non_singular);
}

/// On the built-in spaces every contact set's force closure, decided by the cheap tests where
/// they decide, equals the cone program's verdict.
#[test]
fn the_cheap_force_closure_tests_agree_with_the_cone_program_on_the_built_ins() {
    use crate::grasp::force_closure::{force_closure, three_contact_margin};
    use crate::grasp::friction::ContactFrame;
    // Every 70th set of trifinger_peg (4,108 of its 287,496: one cone program each, all of them
    // would take a quarter of an hour in a debug build), every 7th of allegro_sugar_box (its 20502
    // cone programs take a minute in a debug build).
    for (name, stride) in [("trifinger_peg", 70), ("allegro_sugar_box", 7)] {
        let loaded = load(name, &[]).unwrap();
        let built = build(&loaded.scenario).unwrap();
        let settings = scenario::spatial_plan_settings(&built).unwrap();
        let model = &built.model;
        let candidates = contact_candidates(&model.object, &settings).unwrap();
        let regions = finger_regions(model, &settings, &candidates).unwrap();
        for fingers in &settings.finger_subsets {
            let sub = search::subset_sets(model, fingers, &regions, &candidates, settings.mu).unwrap();
            let mut noise = 0;
            for i in (0..sub.sets).step_by(stride) {
                let idx = sub.decode(i);
                if idx.iter().enumerate().any(|(k, a)| idx[..k].contains(a)) {
                    continue;
                }
                let frames: Vec<ContactFrame> = idx
                    .iter()
                    .map(|&k| {
                        let c = &candidates[k as usize].surface;
                        ContactFrame { position: c.point, normal: c.normal, mu: settings.mu }
                    })
                    .collect();
                let socp = force_closure(&frames, &nalgebra::Vector3::zeros(), &model.restriction);
                let cheap = sub.closed.binary_search(&i).is_ok();
                if cheap != socp.force_closure {
                    assert!(
                        socp.margin.abs() < SOCP_NOISE,
                        "{name} set {i}: cheap {cheap}, margin {:?}; {socp:?}",
                        three_contact_margin(&frames)
                    );
                    noise += 1;
                }
            }
            // With SOCP_MARGIN_TOLERANCE at 1e-9, trifinger_peg had 12 such sets (t* = 1.0e-9 to
            // 1.4e-9, each with a cone that misses the contacts' plane); at 1e-7 none is left.
            assert_eq!(noise, 0, "{name} {fingers:?}");
        }
    }
}

#[test]
fn within_m_limits_each_finger_to_a_patch_about_its_nominal_contact() {
    let (_, built, open) = reduced(&[]);
    let model = &built.model;
    let candidates = contact_candidates(&model.object, &open).unwrap();
    let all = finger_regions(model, &open, &candidates).unwrap();
    let (_, _, limited) = reduced(&["plan.contacts.within_m=0.012"]);
    assert_eq!(limited.contact_within_m, Some(vec![0.012; 3]));
    let near = finger_regions(model, &limited, &candidates).unwrap();
    let mut dropped = 0;
    for (i, (a, b)) in all.iter().zip(&near).enumerate() {
        let nominal = model.contacts[i].surface.point;
        // Exactly the candidates of the unlimited region within the radius.
        let expected: Vec<u32> =
            a.iter().copied().filter(|&k| (candidates[k as usize].surface.point - nominal).norm() <= 0.012).collect();
        assert_eq!(b, &expected);
        assert!(!b.is_empty());
        dropped += a.len() - b.len();
    }
    assert!(dropped > 0, "the radius drops candidates");
    // An empty region names the field; so do a wrong number of radii and a bad radius.
    let (_, built_tiny, tiny) = reduced(&["plan.contacts.within_m=1e-5"]);
    let err = plan_spatial(&built_tiny.model, &tiny, &built_tiny.analysis_options(), None, crate::progress::SILENT);
    assert!(matches!(err, Err(Error::InvalidField { field, .. }) if field == "plan.contacts.within_m"));
    for (set, field) in [
        ("plan.contacts.within_m=[0.01, 0.02]", "plan.contacts.within_m"),
        ("plan.contacts.within_m=[0.01, -0.02, 0.01]", "plan.contacts.within_m.1"),
    ] {
        let mut s: Vec<String> =
            vec!["plan.contacts={ spacing = 0.008, normal_cone_deg = 30.0, towards = \"nominal_contact\" }".into()];
        s.push(set.into());
        let loaded = load("trifinger_peg", &s).unwrap();
        let b = build(&loaded.scenario).unwrap();
        assert!(
            matches!(scenario::spatial_plan_settings(&b), Err(Error::InvalidField { field: f, .. }) if f == field),
            "{set}"
        );
    }
}

/// The reduced space at nine positions: 18 poses, three batches of [`POSE_BATCH`].
fn batched(extra: &[&str]) -> (scenario::LoadedScenario, scenario::BuiltScenario, SpatialPlanSettings) {
    let mut set = vec![
        "plan.position={ list = [[0.0, 0.0, 0.097], [0.002, 0.0, 0.097], [-0.002, 0.0, 0.097], [0.0, 0.002, 0.097], \
         [0.0, -0.002, 0.097], [0.002, 0.002, 0.097], [-0.002, -0.002, 0.097], [0.0, 0.0, 0.095], [0.0, 0.0, 0.099]] }",
    ];
    set.extend_from_slice(extra);
    reduced(&set)
}

/// Candidates in the space of `settings`, from a search cancelled before its first batch.
fn spatial_space(built: &scenario::BuiltScenario, settings: &SpatialPlanSettings) -> u64 {
    let cancel = crate::progress::Cancel::new();
    cancel.cancel();
    let geometry = built.hand_collision_geometry().unwrap();
    let control = SearchControl { cancel: &cancel, resume: None };
    let p = plan_spatial_with(
        &built.model,
        settings,
        &built.analysis_options(),
        Some(&geometry),
        crate::progress::SILENT,
        control,
    );
    p.unwrap().counts.space
}

/// `plan_spatial_with` from `resume`, the cancellation set once the progress says `stop_after`
/// poses are done (the last pose of a batch, so the search stops after that batch).
fn plan_stopped(
    built: &scenario::BuiltScenario,
    settings: &SpatialPlanSettings,
    resume: Option<&SearchState>,
    stop_after: Option<u64>,
) -> Result<SpatialPlan, Error> {
    let cancel = crate::progress::Cancel::new();
    let progress = |u: crate::progress::ProgressUpdate<'_>| {
        if stop_after.is_some_and(|n| u.done >= n) {
            cancel.cancel();
        }
    };
    let geometry = built.hand_collision_geometry().unwrap();
    let control = SearchControl { cancel: &cancel, resume };
    plan_spatial_with(&built.model, settings, &built.analysis_options(), Some(&geometry), &progress, control)
}

/// The result without the timings: the grasps and every count.
fn result_key(p: &SpatialPlan) -> String {
    serde_json::to_string(&(&p.top, &p.counts, p.stopped_by_time, p.interrupted, &p.progress)).unwrap()
}

/// A state through its JSON text, as a checkpoint file carries it.
fn through_json(s: &SearchState) -> SearchState {
    serde_json::from_str(&serde_json::to_string(s).unwrap()).unwrap()
}

#[test]
fn an_interrupted_search_resumed_equals_the_search_never_interrupted_whatever_the_thread_count() {
    let (_, built, settings) = batched(&[]);
    let full = plan_of(&built, &settings);
    assert_eq!((full.progress.batches, full.progress.poses), (3, 18));
    assert!(!full.interrupted && full.resume_state.is_none() && full.best().is_some());
    let per_pose = full.counts.force_closure_sets;
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            // Stopped after the first batch: the counts are those of its 8 poses, the grasps the
            // best among them.
            let a = plan_stopped(&built, &settings, None, Some(8)).unwrap();
            assert!(a.interrupted && !a.stopped_by_time);
            let g = a.progress;
            assert_eq!((g.batches_done, g.batches, g.poses_done, g.poses), (1, 3, 8, 18));
            assert_eq!((a.counts.poses_visited, a.counts.evaluated), (8, 8 * per_pose));
            assert_eq!((g.candidates_done, g.candidates), (8 * per_pose, full.counts.space));
            assert!(a.counts.precision_direction <= full.counts.precision_direction);
            assert!(a.top.iter().all(|t| t.analysis.feasible));
            if let (Some(x), Some(y)) = (a.best(), full.best()) {
                assert!(x.condition_number <= y.condition_number);
            }
            let state = through_json(a.resume_state.as_ref().unwrap());
            assert_eq!(&state, a.resume_state.as_ref().unwrap(), "the state survives its JSON text bit for bit");
            assert_eq!(state.survivors.len() as u64, a.counts.precision_direction);
            // Stopped again after one more batch, then run to the end.
            let b = plan_stopped(&built, &settings, Some(&state), Some(16)).unwrap();
            assert!(b.interrupted);
            assert_eq!((b.progress.batches_done, b.progress.poses_done), (2, 16));
            let c =
                plan_stopped(&built, &settings, Some(&through_json(b.resume_state.as_ref().unwrap())), None).unwrap();
            assert!(c.resume_state.is_none());
            assert_eq!(result_key(&c), result_key(&full), "{threads} thread(s)");
        });
    }
}

#[test]
fn a_sampled_search_stopped_at_once_and_resumed_equals_the_search_never_stopped() {
    let (_, built, settings) = batched(&[]);
    let space = spatial_space(&built, &settings);
    let budget = space / 4;
    // One set a pose while the poses last: the sample spreads over more than one batch.
    let (_, built, settings) =
        batched(&[&format!("plan.budget_evaluations={budget}"), "plan.seed=3", "plan.sets_per_sampled_pose=1"]);
    let full = plan_of(&built, &settings);
    assert!(!full.counts.exhaustive && full.progress.batches >= 2, "{:?}", full.progress);
    assert_eq!(full.counts.evaluated, budget);
    // Cancelled before the first batch: nothing done, nothing found.
    let cancel = crate::progress::Cancel::new();
    cancel.cancel();
    let geometry = built.hand_collision_geometry().unwrap();
    let control = SearchControl { cancel: &cancel, resume: None };
    let none = plan_spatial_with(
        &built.model,
        &settings,
        &built.analysis_options(),
        Some(&geometry),
        crate::progress::SILENT,
        control,
    )
    .unwrap();
    assert!(none.interrupted && none.top.is_empty());
    assert_eq!((none.progress.batches_done, none.counts.evaluated, none.progress.candidates), (0, 0, budget));
    let half = plan_stopped(&built, &settings, none.resume_state.as_ref(), Some(8)).unwrap();
    assert_eq!(half.progress.batches_done, 1);
    let rest = plan_stopped(&built, &settings, half.resume_state.as_ref(), None).unwrap();
    assert_eq!(result_key(&rest), result_key(&full));
}

#[test]
fn a_state_of_another_search_is_refused_naming_the_checkpoint() {
    let (_, built, settings) = batched(&[]);
    let a = plan_stopped(&built, &settings, None, Some(8)).unwrap();
    let state = a.resume_state.unwrap();
    let refused = |s: &SearchState| plan_stopped(&built, &settings, Some(s), None).unwrap_err().to_string();
    let mut other = state.clone();
    other.space += 1;
    assert!(refused(&other).contains("checkpoint.search"));
    let mut other = state.clone();
    other.progress.batches_done = 2;
    assert!(refused(&other).contains("inconsistent progress"));
    let mut other = state.clone();
    other.survivors.push(SurvivorRecord(0, 0, u64::MAX, 1f64.to_bits(), 0f64.to_bits()));
    assert!(refused(&other).contains("survivor"));
    // Another space: the coarser candidates of the reduced space at two poses.
    let (_, built2, settings2) = reduced(&[]);
    let e = plan_stopped(&built2, &settings2, Some(&state), None).unwrap_err().to_string();
    assert!(e.contains("checkpoint.search") && e.contains("fix"), "{e}");
}

#[test]
fn the_pipeline_refuses_the_checkpoint_of_other_settings_naming_the_field() {
    use crate::planner::spatial::checkpoint::SpatialCheckpoint;
    let (_, built, _) = batched(&[]);
    let cancel = crate::progress::Cancel::new();
    cancel.cancel();
    let stopped = crate::pipeline::plan_spatial_scenario_with(&built, crate::progress::SILENT, &cancel, None).unwrap();
    let ck = crate::pipeline::spatial_checkpoint(&built, &stopped).unwrap().expect("a stopped search has a checkpoint");
    let ck = SpatialCheckpoint::from_json(&serde_json::to_string(&ck).unwrap()).unwrap();
    let resumed = crate::pipeline::plan_spatial_scenario_with(
        &built,
        crate::progress::SILENT,
        &crate::progress::NEVER,
        Some(&ck),
    )
    .unwrap();
    assert_eq!(
        result_key(&resumed),
        result_key(&crate::pipeline::plan_spatial_scenario(&built, crate::progress::SILENT).unwrap())
    );
    assert!(crate::pipeline::spatial_checkpoint(&built, &resumed).unwrap().is_none());
    let (_, other, _) = batched(&["plan.seed=2"]);
    let e = crate::pipeline::plan_spatial_scenario_with(
        &other,
        crate::progress::SILENT,
        &crate::progress::NEVER,
        Some(&ck),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("checkpoint.resolved_scenario.plan.seed") && e.contains("was 1, is 2"), "{e}");
}

#[test]
fn the_per_finger_stage_counts_are_those_of_every_finger_not_the_first_failing_one() {
    // A candidate passes a finger stage when all its fingers do: the counts equal a recount over
    // every (pose, force-closure set) with each finger's own verdict, the candidate's the worst.
    // A wide space, so that candidates fail at different stages on different fingers.
    let (_, built, settings) = reduced(&[
        "plan.position={ box = [[-0.12, 0.12], [-0.12, 0.12], [0.03, 0.27]], step = 0.12 }",
        "plan.contacts={ spacing = 0.012, normal_cone_deg = 90.0 }",
        "plan.orientation={ kind = \"fixed\" }",
        "plan.collisions=false",
    ]);
    let plan = plan_of(&built, &settings);
    assert!(plan.counts.exhaustive);
    let inp = inputs(&built.model, &settings);
    let mut pass = [0u64; search::FINGER_STAGES];
    let mut mixed = 0u64;
    for p in 0..settings.pose_count() {
        let pose = settings.pose(p);
        for sub in &inp.subsets {
            for &set in &sub.closed {
                let idx = sub.decode(set);
                let stages: Vec<search::FingerStage> = sub
                    .fingers
                    .iter()
                    .zip(&idx)
                    .map(|(&f, &k)| {
                        search::finger_stage(
                            &built.model,
                            f,
                            inp.reach[f],
                            &inp.candidates[k as usize],
                            &pose,
                            settings.min_jacobian_ratio,
                        )
                    })
                    .collect();
                let worst = *stages.iter().min().unwrap();
                // The first failing finger's verdict differs from the worst.
                let first = stages.iter().copied().find(|s| *s != search::FingerStage::Pass).unwrap_or(worst);
                mixed += u64::from(first != worst);
                for (k, slot) in pass.iter_mut().enumerate() {
                    if worst as usize > k {
                        *slot += 1;
                    }
                }
            }
        }
    }
    let c = &plan.counts;
    assert_eq!([c.reachable, c.inverse_kinematics, c.joint_limits, c.non_singular], pass);
    assert!(mixed > 0, "the space has candidates whose first failing finger is not the worst");
    assert!(pass[0] > pass[3] && pass[3] > 0, "{pass:?}");
}

#[test]
fn the_best_overall_grasp_is_the_refined_one_when_it_beats_the_grid() {
    // What `--out` draws: the refinement's best when it improved on the grid's best.
    let (_, built, settings) = reduced(&["plan.refine_starts=1", "plan.refine_evaluations=300"]);
    let plan = plan_of(&built, &settings);
    let grid = plan.best().unwrap().condition_number;
    let refined = plan.refined.as_ref().and_then(|r| r.best_grasp()).unwrap();
    assert!(refined.condition_number > grid, "the refinement improves the reduced space's best");
    let (g, is_refined) = plan.best_overall().unwrap();
    assert!(is_refined);
    assert_eq!(g.condition_number, refined.condition_number);
    // Without a refinement, the grid's best.
    let (_, built, settings) = reduced(&[]);
    let plan = plan_of(&built, &settings);
    let (g, is_refined) = plan.best_overall().unwrap();
    assert!(!is_refined && g.condition_number == plan.best().unwrap().condition_number);
}
