//! Tests of the continuous refinement of the 3-D planner: random starts never lose `c` and never
//! end infeasible (every test re-run through the scenario), determinism over thread counts, and
//! convergence to a continuous optimum known by brute force.

use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

use super::*;
use crate::collision;
use crate::planner::spatial::search::decide_force_closure;
use crate::planner::spatial::{SpatialPlan, plan_spatial};
use crate::scenario::{self, build, load};

/// A reduced trifinger_peg space: two heights, the peg turned about x by 0 or 10 deg, coarse
/// candidates in narrow cones; `extra` overrides on top.
fn reduced(extra: &[&str]) -> (scenario::LoadedScenario, scenario::BuiltScenario, SpatialPlanSettings) {
    let mut set: Vec<String> = vec![
        "plan.position={ box = [[0.0, 0.0], [0.0, 0.0], [0.095, 0.1]], step = 0.005 }".into(),
        "plan.orientation={ kind = \"axis\", axis = [1.0, 0.0, 0.0], range_deg = [0.0, 10.0], step_deg = 10.0 }".into(),
        "plan.contacts={ spacing = 0.008, normal_cone_deg = 30.0, towards = \"nominal_contact\" }".into(),
        "plan.top_k=3".into(),
        // The built-in refines its five reported grasps; `extra` asks for a refinement here.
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

/// Refine `starts` with `settings` (collisions checked), at most `budget` trial points each.
fn refine_these(
    built: &scenario::BuiltScenario,
    settings: &SpatialPlanSettings,
    starts: &[SpatialPlannedGrasp],
    budget: usize,
    freedom: Freedom,
) -> SpatialRefinement {
    let mut s = settings.clone();
    s.refine = RefineSettings { starts: starts.len(), max_evaluations: budget };
    let geometry = built.hand_collision_geometry().unwrap();
    let stage = PlanCollisions::new(&built.model, &geometry, s.collision_margin_m, s.distal_link).unwrap();
    refine_spatial_with(
        &built.model,
        &s,
        &built.analysis_options(),
        Some(&stage),
        starts,
        freedom,
        crate::progress::SILENT,
    )
}

/// Every test of the search on the refined grasp `g`, re-run from its `analyze` overrides through
/// the scenario: the analysis (feasible, within tolerance, the same c), force closure, the finger
/// tests, the collisions, the edge clearance, the finger regions and the bounds of the space.
fn check_refined(
    loaded: &scenario::LoadedScenario,
    settings: &SpatialPlanSettings,
    start: &SpatialPlannedGrasp,
    g: &SpatialRefinedGrasp,
) {
    let what = format!("start {} (c {})", g.start_rank, g.start_condition_number);
    assert_eq!(g.start_condition_number, start.condition_number, "{what}");
    assert!(g.condition_number >= start.condition_number, "{what}: {} < start", g.condition_number);
    assert_eq!(g.condition_number, g.grasp.condition_number);
    assert!(g.counts.tried as usize <= settings.refine.max_evaluations, "{what}");
    assert!(g.counts.accepted <= g.counts.collision_free && g.counts.collision_free <= g.counts.force_closure);
    assert!(g.counts.force_closure <= g.counts.improving && g.counts.improving <= g.counts.precision_direction);
    assert_eq!(g.grasp.fingers, start.fingers, "{what}: the subset is kept");
    let mut ov = loaded.overrides.clone();
    ov.extend(g.grasp.analyze_overrides.iter().cloned());
    let s = scenario::parse(&loaded.origin, &loaded.text, &ov).unwrap();
    let b = build(&s).unwrap();
    let a = crate::analysis::analyze(&b.model, &b.pose, &b.analysis_options());
    assert!(a.feasible, "{what}: {:?}", a.reasons);
    assert_eq!(a.precision_within_tolerance, Some(true), "{what}");
    let c = a.condition_number.unwrap();
    assert!((c - g.condition_number).abs() <= 1e-9 * c, "{what}: analyze {c} vs {}", g.condition_number);
    assert!(a.force_closure.force_closure, "{what}");
    // The collisions through the scenario's own geometry, at the analysis' joint angles.
    let q = a.joint_angles.clone().unwrap();
    let r = collision::CollisionSettings::new(
        &b.model,
        &b.collision_geometry,
        settings.collision_margin_m,
        settings.distal_link,
    )
    .unwrap()
    .report(&b.model, &b.pose, &q);
    assert!(r.collision_free, "{what}: {r:?}");
    // The contacts: on the surface as analyze builds them, clear of the sharp edges, in their
    // fingers' regions, force closure by the search's own test; each finger passes its tests.
    let model = &b.model;
    let frames: Vec<_> = model
        .contacts
        .iter()
        .map(|c| crate::grasp::friction::ContactFrame {
            position: c.surface.point,
            normal: c.surface.normal,
            mu: settings.mu,
        })
        .collect();
    assert!(decide_force_closure(&frames, &model.restriction).force_closure(), "{what}");
    let full = &loaded_model(loaded);
    for (k, (pc, cm)) in g.grasp.contacts.iter().zip(&model.contacts).enumerate() {
        let cand =
            Candidate { surface: cm.surface, uv: pc.uv, edge_clearance_m: model.object.vertex_clearance(&cm.surface) };
        assert_eq!(cand.surface.point.as_slice(), pc.point_object.as_slice(), "{what}: contact {k}");
        assert!(cand.edge_clearance_m >= settings.edge_clearance_m, "{what}: contact {k} near an edge");
        let f = full.hand.fingers.iter().position(|f| f.name == pc.finger).unwrap();
        assert!(FingerRegion::new(full, settings, f).contains(&cand), "{what}: contact {k} off its region");
        let (stage, _) =
            finger_placement(full, f, reach_m(&full.hand.fingers[f]), &cand, &b.pose, settings.min_jacobian_ratio);
        assert_eq!(stage, FingerStage::Pass, "{what}: finger {k}");
    }
    // The pose within the space's continuous set.
    if let PositionFreedom::Box { lower, upper, .. } = &settings.position_freedom {
        for k in 0..3 {
            assert!((lower[k]..=upper[k]).contains(&g.grasp.position[k]), "{what}: {:?}", g.grasp.position);
        }
    }
}

/// The scenario's full model (every finger, the nominal contacts): what the planner runs on.
fn loaded_model(loaded: &scenario::LoadedScenario) -> crate::system::SystemModel {
    build(&loaded.scenario).unwrap().model
}

#[test]
fn refinement_from_random_starts_never_loses_c_and_never_ends_infeasible() {
    // A wide tolerance, so that the reduced space holds many grasps to start from.
    let (loaded, built, settings) = reduced(&["task.angle_tolerance_deg=30.0", "plan.top_k=40"]);
    let plan = plan_of(&built, &settings);
    assert!(plan.top.len() >= 10, "{:?}", plan.counts);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut picks: Vec<usize> = Vec::new();
    while picks.len() < 5 {
        let i = rng.random_range(0..plan.top.len());
        if !picks.contains(&i) {
            picks.push(i);
        }
    }
    let starts: Vec<SpatialPlannedGrasp> = picks.iter().map(|&i| plan.top[i].clone()).collect();
    let r = refine_these(&built, &settings, &starts, 300, Freedom::default());
    assert_eq!(r.grasps.len(), starts.len());
    let mut gained = 0;
    for (g, start) in r.grasps.iter().zip(&starts) {
        assert_eq!(g.start_rank, start.rank);
        assert_eq!(g.variables.len(), 2 + 6, "z, the angle and two per contact: {:?}", g.variables);
        check_refined(&loaded, &settings, start, g);
        gained += usize::from(g.condition_number > start.condition_number);
    }
    // The grid's spacing leaves room: most starts improve.
    assert!(gained >= 3, "{gained} of {} starts improved", starts.len());
    let best = r.best_grasp().unwrap();
    assert!(r.grasps.iter().all(|g| g.condition_number <= best.condition_number));
}

#[test]
fn the_refined_grasps_of_a_plan_reanalyse_through_their_overrides() {
    let (loaded, built, settings) = reduced(&["plan.refine_starts=2", "plan.refine_evaluations=400"]);
    assert_eq!(settings.refine, RefineSettings { starts: 2, max_evaluations: 400 });
    let plan = crate::pipeline::plan_spatial_scenario(&built, crate::progress::SILENT).unwrap();
    let r = plan.refined.as_ref().expect("asked for");
    assert_eq!(r.grasps.len(), 2.min(plan.top.len()));
    // A plan reports its refined grasps by refined c, largest first, the best at index 0.
    assert!(r.grasps.windows(2).all(|w| w[0].condition_number >= w[1].condition_number));
    assert_eq!(r.best, Some(0));
    for g in &r.grasps {
        let start = plan.top.iter().find(|s| s.rank == g.start_rank).expect("every refined grasp names its start");
        check_refined(&loaded, &settings, start, g);
    }
    // Through `scenario::load`, as `dynshape analyze trifinger_peg --set ...` reads them.
    let best = r.best_grasp().unwrap();
    let mut ov = loaded.overrides.clone();
    ov.extend(best.grasp.analyze_overrides.iter().cloned());
    let b = build(&load("trifinger_peg", &ov).unwrap().scenario).unwrap();
    let a = crate::analysis::analyze(&b.model, &b.pose, &b.analysis_options());
    assert!(a.feasible, "{:?}", a.reasons);
    let c = a.condition_number.unwrap();
    assert!((c - best.condition_number).abs() <= 1e-9 * c, "{c} vs {}", best.condition_number);
    // The JSON holds the refinement only when asked for.
    let text = serde_json::to_string(&plan).unwrap();
    assert!(text.contains("\"refined\"") && text.contains("\"refine\""));
    let (_, built, settings) = reduced(&[]);
    let plain = plan_of(&built, &settings);
    assert!(plain.refined.is_none());
    let text = serde_json::to_string(&plain).unwrap();
    assert!(!text.contains("\"refined\"") && !text.contains("\"refine\""));
}

#[test]
fn the_refinement_is_deterministic_and_does_not_depend_on_the_thread_count() {
    let (_, built, settings) = reduced(&[]);
    let plan = plan_of(&built, &settings);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let r = pool.install(|| refine_these(&built, &settings, &plan.top, 150, Freedom::default()));
        serde_json::to_string(&(&r.grasps, r.best)).unwrap()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(1));
    // A budget is spent exactly, never exceeded.
    let r = refine_these(&built, &settings, &plan.top[..1], 7, Freedom::default());
    assert_eq!(r.grasps[0].counts.tried, 7);
    assert!(!r.grasps[0].converged);
}

#[test]
fn the_refinement_fields_are_validated_and_named() {
    let field = |set: &[&str]| {
        let loaded = load("trifinger_peg", &set.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap();
        let built = build(&loaded.scenario).unwrap();
        match scenario::spatial_plan_settings(&built) {
            Err(crate::error::Error::InvalidField { field, .. }) => field,
            other => panic!("expected an invalid field, got {other:?}"),
        }
    };
    assert_eq!(field(&["plan.refine_starts=6"]), "plan.refine_starts");
    assert_eq!(field(&["plan.refine_starts=1", "plan.refine_evaluations=0"]), "plan.refine_evaluations");
    assert_eq!(field(&["plan.refine_starts=1", "plan.refine_evaluations=2000000"]), "plan.refine_evaluations");
}

/// The peg held at three facet centres 120 deg apart, fixed on the object, with the refinement
/// free to move the object laterally: the start grasp at `position` (analysed, feasible).
fn symmetric_start(
    built: &scenario::BuiltScenario,
    settings: &SpatialPlanSettings,
    position: [f64; 3],
) -> SpatialPlannedGrasp {
    let model = &built.model;
    let fingers = [0, 1, 2];
    let cands: Vec<Candidate> = model
        .contacts
        .iter()
        .map(|c| super::on_face(&model.object, c.surface.face, &c.surface.point).unwrap())
        .collect();
    let cs: Vec<&Candidate> = cands.iter().collect();
    let orientation = settings.orientations[0];
    let a = analyze_grasp(model, settings.mu, &fingers, &cs, position, orientation, &built.analysis_options());
    assert!(grasp_holds(&a, None), "{position:?}: {:?}", a.reasons);
    let (c, angle) = (a.condition_number.unwrap(), a.precision_subspace_angle_deg.unwrap());
    let mut g = planned_grasp(
        model,
        &fingers,
        &cs,
        (position, orientation),
        (c, angle),
        (CollisionVerdict::NotChecked, None),
        a,
    );
    g.rank = 1;
    g
}

#[test]
fn with_one_free_coordinate_the_refinement_converges_to_the_brute_force_optimum() {
    // The peg held at three facet centres 120 deg apart (the hand and the peg's 144 facets are
    // symmetric under a turn of 120 deg about the vertical; the lateral centre is a stationary
    // point of c, a saddle: c grows away from it), the contacts fixed on the object, the object
    // free to move vertically only. The optimum of c(z) over the box is known by a brute force
    // through the full analysis every 0.25 mm; the refinement from three starts reaches it.
    let az = [31.25f64, -88.75, 151.25];
    let contacts: Vec<String> = az
        .iter()
        .map(|a| {
            let (s, c) = a.to_radians().sin_cos();
            format!("{{ point = [{:?}, {:?}, 0.008] }}", 0.008 * c, 0.008 * s)
        })
        .collect();
    let contacts = format!("grasp.contacts=[{}]", contacts.join(", "));
    let (_, built, settings) = reduced(&[
        &contacts,
        "plan.position={ box = [[0.0, 0.0], [0.0, 0.0], [0.092, 0.102]], step = 0.002 }",
        "plan.orientation={ kind = \"fixed\" }",
    ]);
    let (lo, hi) = (0.092, 0.102);
    let mut scan = Vec::new();
    for k in 0..=40 {
        let z = lo + (hi - lo) * k as f64 / 40.0;
        scan.push((z, symmetric_start(&built, &settings, [0.0, 0.0, z]).condition_number));
    }
    let (z_best, c_best) = scan.iter().copied().fold((0.0, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    let starts: Vec<SpatialPlannedGrasp> =
        [lo, 0.5 * (lo + hi), hi].iter().map(|&z| symmetric_start(&built, &settings, [0.0, 0.0, z])).collect();
    let r = refine_these(&built, &settings, &starts, 2000, Freedom { pose: true, contacts: false });
    for (g, s) in r.grasps.iter().zip(&starts) {
        assert_eq!(g.variables, ["position.z"]);
        assert!(g.converged, "{:?}", g.counts);
        let z = g.grasp.position[2];
        assert!(
            (z - z_best).abs() <= 0.25e-3,
            "from {} to {z}, the brute force's best at {z_best}: {scan:?}",
            s.position[2]
        );
        assert!(
            g.condition_number >= c_best * (1.0 - 1e-12),
            "{} below the brute force's {c_best}",
            g.condition_number
        );
        assert!(g.condition_number >= s.condition_number);
    }
}
