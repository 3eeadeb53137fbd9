//! Evidence that the 3-D planner finds good grasps on a planar scene: the peg of the
//! paper's Fig. 7 on its planar hand, written as a 3-D scene restricted to the plane
//! (`examples/peg_planar_as_3d.toml`: joint axes along z, a prism mesh of the outline,
//! `motion_plane`), planned by the 3-D planner on the planar planner's grid, finds the planar
//! planner's optimum, with the counts of the stages that must agree.

use super::*;
use crate::planner::planar::{self as planner, Plan};
use crate::scenario::{self, BuiltScenario, build, load};

/// The example scenario, inside the repository.
const EXAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/peg_planar_as_3d.toml");

fn example(overrides: &[String]) -> BuiltScenario {
    build(&load(EXAMPLE, overrides).unwrap().scenario).unwrap()
}

fn peg(overrides: &[String]) -> (BuiltScenario, planner::PlanSettings) {
    let loaded = load("peg", overrides).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let settings = scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
    (built, settings)
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn the_example_is_the_planar_peg_in_space() {
    let (planar, settings) = peg(&[]);
    let spatial = example(&[]);
    let s = scenario::spatial_plan_settings(&spatial).unwrap();
    // The contact list is the planar planner's grid, in its order (object frames: both origins
    // at the centre of mass), with the same normals.
    let grid = planner::candidates_for(&planar.model, &settings);
    let listed = search::contact_candidates(&spatial.model.object, &s).unwrap();
    assert_eq!(listed.len(), grid.len());
    assert_eq!(listed.len(), 265);
    for (k, (a, b)) in listed.iter().zip(&grid).enumerate() {
        let p = a.surface.point;
        assert!((p - nalgebra::Vector3::new(b.point.x, b.point.y, 0.0)).norm() < 1e-12, "{k}: {p:?} {b:?}");
        let n = a.surface.normal;
        assert!((n - nalgebra::Vector3::new(b.normal.x, b.normal.y, 0.0)).norm() < 1e-12, "{k}: {n:?} {b:?}");
    }
    // The same object (mass, the moment about the plane's normal) and poses.
    let (m2, m3) = (&planar.model.object, &spatial.model.object);
    assert_eq!(m2.mass, m3.mass);
    assert!((m2.inertia[(2, 2)] - m3.inertia[(2, 2)]).abs() < 1e-12 * m2.inertia[(2, 2)]);
    assert_eq!(spatial.model.restriction, crate::space::Restriction::planar());
    assert_eq!(s.pose_count(), settings.pose_count());
    for i in 0..s.pose_count() {
        let (x, y, phi) = settings.pose(i);
        let (p, o) = s.pose_parts(i);
        assert_eq!(p, [x, y, 0.0], "pose {i}");
        let r = o.rotation();
        assert!((r - crate::rotation::rot_z(phi)).amax() < 1e-15, "pose {i}: {:?} vs {phi}", o.rpy);
    }
}

/// The reduced grid of both planners: 3 x 2 centre-of-mass positions, 7 orientations, contacts
/// every 2 mm.
const REDUCED_PLANAR: [&str; 7] = [
    "plan.x=[-0.01, 0.01]",
    "plan.y=[0.06, 0.07]",
    "plan.phi=[-0.105, 0.105]",
    "plan.contact_step=0.002",
    "plan.paper_literal=true",
    "plan.top_k=5",
    "plan.angle_tolerance_deg=5.0",
];

const REDUCED_SPATIAL: [&str; 4] = [
    "plan.position={ box = [[-0.01, 0.01], [0.06, 0.07], [0.0, 0.0]], step = 0.01 }",
    "plan.orientation={ kind = \"axis\", axis = [0.0, 0.0, 1.0], range_deg = [-6.1, 6.1], step_deg = 2.0053522829578814 }",
    "plan.collisions=false",
    "plan.top_k=5",
];

/// The 3-D plan of the example on the planar planner's candidates `grid` (object frame): the
/// example's list kept to the points of `grid`.
fn spatial_plan_on(built: &BuiltScenario, grid: &[planner::ContactCandidate]) -> SpatialPlan {
    let mut s = scenario::spatial_plan_settings(built).unwrap();
    let list = s.contact_list.take().unwrap();
    let kept: Vec<_> = grid
        .iter()
        .map(|g| {
            *list
                .iter()
                .find(|l| (l.point[0] - g.point.x).hypot(l.point[1] - g.point.y) < 1e-12)
                .unwrap_or_else(|| panic!("{g:?} is not listed"))
        })
        .collect();
    s.contact_list = Some(kept);
    plan_example(built, &s)
}

/// The 3-D plan of the example with the settings `s`: with the hand's collision geometry under
/// `plan.collisions`, as `dynshape plan`.
fn plan_example(built: &BuiltScenario, s: &SpatialPlanSettings) -> SpatialPlan {
    let geometry = if s.collisions { Some(built.hand_collision_geometry().unwrap()) } else { None };
    plan_spatial(&built.model, s, &built.analysis_options(), geometry.as_ref(), crate::progress::SILENT).unwrap()
}

/// Whether `cs[i]` ties another of `cs` within 1e-9 relative (the peg and the hand are mirror
/// symmetric: a grasp and its mirror image have the same c, and rounding orders them).
fn tied(cs: &[f64], i: usize) -> bool {
    cs.iter().enumerate().any(|(j, c)| j != i && (c - cs[i]).abs() <= 1e-9 * cs[i])
}

/// Whether the 3-D grasp `s` is the planar grasp `p`: the same pose and contacts (to 1e-12).
fn same_grasp(p: &planner::PlannedGrasp, s: &SpatialPlannedGrasp) -> bool {
    let pose = p.grasp.object_pose;
    let at = s.position == [pose.x, pose.y, 0.0]
        && (s.rotation_rpy[2] - pose.phi).abs() < 1e-12
        && s.rotation_rpy[0] == 0.0
        && s.rotation_rpy[1] == 0.0;
    at && s.fingers == ["left", "right"]
        && s.contacts.iter().zip(&p.grasp.contacts).all(|(a, b)| {
            (a.point_object[0] - b.point_object[0]).hypot(a.point_object[1] - b.point_object[1]) < 1e-12
                && a.point_object[2].abs() < 1e-12
        })
}

/// The 3-D plan's grasps equal the planar plan's: the same c (1e-9 relative) and angle rank by
/// rank; the same pose and contacts where the c is not tied, and otherwise one of the planar
/// grasps it ties (unless its tie reaches past the last reported grasp).
fn assert_same_grasps(planar: &Plan, spatial: &SpatialPlan) {
    assert_eq!(spatial.top.len(), planar.top.len());
    let cs: Vec<f64> = planar.top.iter().map(|g| g.grasp.condition_number).collect();
    let last = cs.len() - 1;
    for (i, (p, s)) in planar.top.iter().zip(&spatial.top).enumerate() {
        let (cp, c3) = (p.grasp.condition_number, s.condition_number);
        assert!((cp - c3).abs() <= 1e-9 * cp, "rank {}: planar c {cp}, 3-D c {c3}", i + 1);
        assert!((p.grasp.angle_deg - s.angle_deg).abs() < 1e-7, "rank {}", i + 1);
        if !tied(&cs, i) {
            assert!(same_grasp(p, s), "rank {}: {:?} vs {:?}", i + 1, p.grasp.analyze_overrides, s.analyze_overrides);
        } else if (cs[last] - cp).abs() > 1e-9 * cp {
            assert!(
                planar.top.iter().any(|q| (q.grasp.condition_number - cp).abs() <= 1e-9 * cp && same_grasp(q, s)),
                "rank {}: {:?} is none of the planar grasps it ties",
                i + 1,
                s.analyze_overrides
            );
        }
    }
}

#[test]
fn the_3d_planner_finds_the_planar_planners_optimum_on_a_reduced_grid() {
    let (planar_built, settings) = peg(&strings(&REDUCED_PLANAR));
    let planar =
        planner::plan(&planar_built.model, &settings, &planar_built.analysis_options(), crate::progress::SILENT)
            .unwrap();
    let grid = planner::candidates_for(&planar_built.model, &settings);
    let spatial = spatial_plan_on(&example(&strings(&REDUCED_SPATIAL)), &grid);
    let (p, s) = (&planar.counts, &spatial.counts);
    // Every stage that both planners count the same way.
    assert_eq!(s.contact_candidates, p.contact_points);
    assert_eq!(s.distinct_sets + s.contact_candidates, p.pairs);
    assert_eq!(s.force_closure_sets, p.pairs_force_closure);
    assert_eq!(s.cone_program_force_closure, 0, "two planar contacts: the exact test decides");
    assert_eq!(s.poses, p.poses);
    assert_eq!(s.space, p.force_closure);
    assert!(s.exhaustive);
    assert_eq!(s.evaluated, p.force_closure);
    assert_eq!(s.non_singular, p.non_singular);
    assert_eq!(s.full_rank, p.non_singular, "no candidate lost between the finger tests and c");
    assert_eq!(s.precision_direction, p.precision_direction);
    assert_eq!(s.criterion_kernel, 0, "a planar restriction takes the general path");
    assert!(p.precision_direction > 0 && !planar.top.is_empty(), "{p:?}");
    assert_same_grasps(&planar, &spatial);
    // The 3-D planner's reported grasps are its general analysis: c equal to the search's.
    for g in &spatial.top {
        assert!((g.condition_number - g.search_condition_number).abs() <= 1e-12 * g.condition_number);
    }
}

#[test]
fn the_scene_turned_into_a_tilted_plane_plans_the_same_grasps() {
    // The whole scene (hand, object poses, plane of motion) turned by `r`: force closure is then
    // decided under the plane seen from the object (`search::object_frame_restriction`), and
    // every grasp is the flat one turned, with the same c.
    use nalgebra::Vector3;
    let rpy = [0.4, -0.7, 1.1];
    let r = crate::rotation::from_rpy(&Vector3::from(rpy));
    let v = |p: Vector3<f64>| {
        let q = r * p;
        format!("[{:?}, {:?}, {:?}]", q.x, q.y, q.z)
    };
    let (planar_built, settings) = peg(&strings(&REDUCED_PLANAR));
    let grid = planner::candidates_for(&planar_built.model, &settings);
    let flat = spatial_plan_on(&example(&strings(&REDUCED_SPATIAL)), &grid);
    let base_rpy = Orientation::of_matrix(&(r * crate::rotation::rot_z(std::f64::consts::FRAC_PI_2))).rpy;
    let positions: Vec<String> =
        [-0.01, 0.0, 0.01].iter().flat_map(|&x| [0.06, 0.07].map(|y| v(Vector3::new(x, y, 0.0)))).collect();
    let mut set = strings(&REDUCED_SPATIAL);
    set.extend([
        format!("motion_plane={rpy:?}"),
        format!("hand.fingers.0.base={}", v(Vector3::new(-0.0152, 0.0, 0.0))),
        format!("hand.fingers.1.base={}", v(Vector3::new(0.0152, 0.0, 0.0))),
        format!("hand.fingers.0.base_rotation={base_rpy:?}"),
        format!("hand.fingers.1.base_rotation={base_rpy:?}"),
        format!("object.pose.position={}", v(Vector3::new(0.0, 0.06, 0.0))),
        format!("object.pose.rotation={rpy:?}"),
        format!("plan.position={{ list = [{}] }}", positions.join(", ")),
        format!(
            "plan.orientation={{ kind = \"axis\", axis = {}, range_deg = [-6.1, 6.1], step_deg = 2.0053522829578814 }}",
            v(Vector3::z())
        ),
    ]);
    let tilted = spatial_plan_on(&example(&set), &grid);
    let (a, b) = (&flat.counts, &tilted.counts);
    assert_eq!(
        (a.force_closure_sets, a.space, a.non_singular, a.precision_direction),
        (b.force_closure_sets, b.space, b.non_singular, b.precision_direction)
    );
    assert_eq!(flat.top.len(), tilted.top.len());
    assert!(!flat.top.is_empty());
    let cs: Vec<f64> = flat.top.iter().map(|g| g.condition_number).collect();
    for (i, (f, t)) in flat.top.iter().zip(&tilted.top).enumerate() {
        assert!((f.condition_number - t.condition_number).abs() <= 1e-9 * f.condition_number, "rank {}", i + 1);
        if tied(&cs, i) {
            continue;
        }
        let turned = r * Vector3::from(f.position);
        assert!((turned - Vector3::from(t.position)).norm() < 1e-12, "rank {}: {turned:?} vs {:?}", i + 1, t.position);
        for (p, q) in f.contacts.iter().zip(&t.contacts) {
            assert!(
                (Vector3::from_column_slice(&p.point_object) - Vector3::from_column_slice(&q.point_object)).norm()
                    < 1e-12
            );
        }
    }
}

/// The reduced grid of both planners with the collision tests on (the example's
/// `plan.distal_link = "may_lie_on_contact_face"`, the planar planner's rule), holding `plan
/// peg`'s optimum pose (x = 0, y = 0.08 m, phi = 0): 3 x 2 centre-of-mass positions, 7
/// orientations, contacts every 2 mm. Every grasp is reported (`top_k` past the survivors), so
/// that the 3-D planner's collision stage, lazy in rank order, tests every survivor of its
/// criterion.
const REDUCED_PLANAR_COLLISIONS: [&str; 6] = [
    "plan.x=[-0.01, 0.01]",
    "plan.y=[0.069, 0.081]",
    "plan.phi=[-0.105, 0.105]",
    "plan.contact_step=0.002",
    "plan.top_k=1000",
    "plan.angle_tolerance_deg=5.0",
];

const REDUCED_SPATIAL_COLLISIONS: [&str; 3] = [
    "plan.position={ box = [[-0.01, 0.01], [0.069, 0.081], [0.0, 0.0]], step = 0.01 }",
    "plan.orientation={ kind = \"axis\", axis = [0.0, 0.0, 1.0], range_deg = [-6.1, 6.1], step_deg = 2.0053522829578814 }",
    "plan.top_k=1000",
];

/// The counts of the two planners with collisions that can be compared. The stages are ordered
/// differently: the planar planner tests the fingers against the object per (pose, finger,
/// contact) before the criterion and the fingers against each other after it, the 3-D planner
/// every collision after the criterion. The candidates before any collision test (non-singular)
/// and those that pass the criterion and every collision test are the same sets.
fn assert_comparable_counts_with_collisions(planar: &Plan, spatial: &SpatialPlan) {
    let (p, s) = (&planar.counts, &spatial.counts);
    assert!(p.collisions_checked && s.collisions_checked);
    assert_eq!(s.poses, p.poses);
    assert_eq!(s.space, p.force_closure);
    assert_eq!(s.non_singular, p.non_singular);
    assert_eq!(s.collision_tested, s.precision_direction, "every survivor of the criterion tested");
    assert_eq!(s.collision_free, p.finger_collision_free);
    assert!(s.collision_free < s.precision_direction, "the collision test refuses some: {s:?}");
    assert!(p.object_collision_free < p.non_singular);
    assert_eq!((s.grip_tested, s.grip_holds, s.reported), (s.collision_free, s.collision_free, s.collision_free));
    assert_eq!(planar.top.len() as u64, p.finger_collision_free);
}

#[test]
fn with_collisions_the_3d_planner_finds_the_planar_planners_grasps_on_a_reduced_grid() {
    let (planar_built, settings) = peg(&strings(&REDUCED_PLANAR_COLLISIONS));
    assert!(!settings.paper_literal);
    let planar =
        planner::plan(&planar_built.model, &settings, &planar_built.analysis_options(), crate::progress::SILENT)
            .unwrap();
    let grid = planner::candidates_for(&planar_built.model, &settings);
    let spatial = spatial_plan_on(&example(&strings(&REDUCED_SPATIAL_COLLISIONS)), &grid);
    assert_comparable_counts_with_collisions(&planar, &spatial);
    assert!(spatial.top.len() >= 5, "{}", spatial.top.len());
    // Every reported grasp, rank by rank.
    assert_same_grasps(&planar, &spatial);
    assert!(spatial.top.iter().all(|g| g.clearance.as_ref().is_some_and(|c| c.min_clearance_m >= 0.0)));
    assert!(spatial.top.iter().any(|g| g.position == [0.0, 0.08, 0.0]));
    // Under the default rule (the last 8 mm of the distal link exempt, whatever the face) the
    // 3-D planner refuses some of the planar planner's grasps: links closer than 60 degrees to
    // their faces.
    let mut set = strings(&REDUCED_SPATIAL_COLLISIONS);
    set.push("plan.distal_link=\"clear_of_object_but_tip\"".into());
    let default = spatial_plan_on(&example(&set), &grid);
    assert_eq!(default.counts.precision_direction, spatial.counts.precision_direction);
    assert!(default.counts.collision_free < spatial.counts.collision_free, "{:?}", default.counts);
}

#[test]
fn with_collisions_the_3d_planner_finds_plan_pegs_optimum_at_its_pose_on_the_full_contact_grid() {
    // The optimum pose of `plan peg` (its Section V grid, collisions on: c = 1.2700 at x = 0,
    // y = 0.08 m, phi = 0, contacts 9.5 mm along face 6 and 50.5 mm along face 1) alone, with the
    // whole contact grid (every 0.5 mm): the same grasps, rank by rank, and the same optimum.
    let (planar_built, settings) =
        peg(&strings(&["plan.x=[0.0, 0.0]", "plan.y=[0.08, 0.08]", "plan.phi=[0.0, 0.0]", "plan.top_k=1000"]));
    let planar =
        planner::plan(&planar_built.model, &settings, &planar_built.analysis_options(), crate::progress::SILENT)
            .unwrap();
    let built = example(&strings(&[
        "plan.position={ list = [[0.0, 0.08, 0.0]] }",
        "plan.orientation={ kind = \"fixed\" }",
        "plan.top_k=1000",
    ]));
    let s = scenario::spatial_plan_settings(&built).unwrap();
    let spatial = plan_example(&built, &s);
    assert_eq!(spatial.counts.contact_candidates, 265);
    assert_comparable_counts_with_collisions(&planar, &spatial);
    assert_same_grasps(&planar, &spatial);
    let best = &spatial.top[0];
    assert!((best.condition_number - 1.270_006_928_298_25).abs() < 1e-9, "{}", best.condition_number);
    let p = &planar.top[0].grasp;
    assert_eq!(p.analyze_overrides[2], "grasp.contacts=[{ face = 6, s = 0.0095 }, { face = 1, s = 0.0505 }]");
    assert!(same_grasp(&planar.top[0], best));
}

#[test]
fn plan_pegs_optimum_reanalysed_in_the_example_is_free_under_the_planar_rule_only() {
    // `plan peg`'s optimum in the example, analysed with `analysis.check_collisions = true`:
    // under the example's rule (`analysis.distal_link = "may_lie_on_contact_face"`) collision
    // free, its least clearance the proximal link's to the bottom corner (0.79 mm); under the
    // default rule infeasible: each distal link reaches its side face at an angle
    // `alpha = |q0 + q1|` from the face (the links along +y at zero angles, the faces along y),
    // so its capsule 2 r behind the tip is `2 r sin(alpha)` from the face, and sinks
    // `r - 2 r sin(alpha)` into it.
    let grasp = [
        "object.pose.position=[0.0, 0.08, 0.0]",
        "grasp.contacts=[{ point = [-0.02, 0.0505, 0.0] }, { point = [0.02, 0.0505, 0.0] }]",
        "analysis.check_collisions=true",
    ];
    let free = crate::pipeline::analyze_scenario(&example(&strings(&grasp)));
    assert!(free.feasible, "{:?}", free.reasons);
    assert!((free.condition_number.unwrap() - 1.270_006_928_298_25).abs() < 1e-9);
    let least = free.collisions.as_ref().unwrap().least.clone().unwrap();
    assert!((0.0007..0.0009).contains(&least.min_clearance_m), "{least:?}");
    let mut set = strings(&grasp);
    set.push("analysis.distal_link=\"clear_of_object_but_tip\"".into());
    let refused = crate::pipeline::analyze_scenario(&example(&set));
    assert!(!refused.feasible);
    let r = 0.004;
    let report = &refused.collisions.as_ref().unwrap().report;
    for (i, q) in refused.joint_angles.as_ref().unwrap().iter().enumerate() {
        let alpha = (q[0] + q[1]).abs();
        let expected = 2.0 * r * alpha.sin() - r;
        assert!(
            (report.object_clearance_m[i] - expected).abs() < 1e-12,
            "{i}: {:?} vs {expected}",
            report.object_clearance_m
        );
        assert!((-0.0022..-0.0020).contains(&expected), "{expected}");
    }
}

#[test]
fn the_distal_link_rule_is_a_3d_field_with_named_values() {
    // The planar planner has its own rule (the one `may_lie_on_contact_face` writes in 3-D): the
    // field is refused there, naming it; an unknown value names the field and the values.
    let loaded = load("peg", &strings(&["plan.distal_link=\"may_lie_on_contact_face\""])).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let e = scenario::plan_settings(&loaded.scenario, &built.model).unwrap_err().to_string();
    assert!(e.contains("plan.distal_link") && e.contains("3-D planner"), "{e}");
    let e = load(EXAMPLE, &strings(&["plan.distal_link=\"sideways\""])).unwrap_err().to_string();
    assert!(e.contains("plan.distal_link") && e.contains("may_lie_on_contact_face"), "{e}");
    // The example's rule reaches the settings; the default is left out of their JSON.
    let s = scenario::spatial_plan_settings(&example(&[])).unwrap();
    assert_eq!(s.distal_link, crate::collision::DistalLinkRule::MayLieOnContactFace);
    let default = example(&strings(&["plan.distal_link=\"clear_of_object_but_tip\""]));
    let d = scenario::spatial_plan_settings(&default).unwrap();
    assert!(d.distal_link.is_default());
    assert!(!serde_json::to_string(&d).unwrap().contains("distal_link"));
    assert!(serde_json::to_string(&s).unwrap().contains("\"distal_link\":\"may_lie_on_contact_face\""));
}
