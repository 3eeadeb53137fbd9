//! Scenario files: built-ins load, bad input is reported with the field and a fix, overrides reach
//! the model, and a resolved scenario written back out reproduces the analysis.

use super::{build, builtin, load, parse};
use crate::analysis::analyze;

fn err_of(text: &str, overrides: &[&str]) -> String {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match parse("test.toml", text, &ov) {
        Err(e) => e.to_string(),
        Ok(s) => match build(&s) {
            Err(e) => super::ScenarioError::from_error("test.toml", e).to_string(),
            Ok(_) => panic!("expected an error"),
        },
    }
}

fn hexagon() -> &'static str {
    builtin::get("hexagon").expect("built-in")
}

#[test]
fn every_builtin_loads_builds_and_analyses() {
    for name in builtin::names() {
        let s = load(name, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        let b = build(&s.scenario).unwrap_or_else(|e| panic!("{name}: {e}"));
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        assert!(a.feasible, "{name}: {:?}", a.reasons);
        assert!(a.condition_number.is_some_and(|c| c.is_finite() && c >= 1.0));
    }
}

#[test]
fn resolved_scenario_round_trips_to_the_same_analysis() {
    for name in builtin::names() {
        let s = load(name, &[]).expect("loads");
        let b = build(&s.scenario).expect("builds");
        let text = toml::to_string(&b.resolved).expect("serialises");
        let s2 = parse("resolved.toml", &text, &[]).expect("re-parses");
        let b2 = build(&s2).expect("re-builds");
        assert_eq!(b2.resolved, b.resolved, "{name}: resolving twice changes the scenario");
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        let a2 = analyze(&b2.model, &b2.pose, &b2.analysis_options());
        assert_eq!(a.condition_number, a2.condition_number, "{name}");
        assert_eq!(a.singular_values, a2.singular_values, "{name}");
    }
}

#[test]
fn overrides_reach_the_model() {
    let ov = vec!["grasp.contacts.0.point.1=0.015".to_string(), "grasp.internal_force=5".to_string()];
    let s = load("hexagon", &ov).expect("loads");
    assert_eq!(s.scenario.grasp.internal_force, 5.0);
    let b = build(&s.scenario).expect("builds");
    assert!((b.model.contacts[0].surface.point.y - (0.015 - b.com_in_shape.y)).abs() < 1e-12);
    // A new table is created on the way when needed.
    let s = load("hexagon", &["analysis.stiffness=\"with_internal_force\"".to_string()]).expect("loads");
    assert_eq!(s.scenario.analysis.stiffness, crate::system::StiffnessModel::WithInternalForce);
}

#[test]
fn malformed_toml_names_the_file_and_position() {
    let e = err_of("name = \"x\"\n[hand\n", &[]);
    assert!(e.contains("test.toml") && e.contains("malformed TOML") && e.contains("line"), "{e}");
}

#[test]
fn missing_and_negative_masses_are_named() {
    let t = hexagon().replace("mass = 0.066", "");
    let e = err_of(&t, &[]);
    assert!(e.contains("object.mass") && e.contains("missing"), "{e}");
    let e = err_of(hexagon(), &["object.mass=-1"]);
    assert!(e.contains("object.mass") && e.contains("positive"), "{e}");
    let e = err_of(hexagon(), &["hand.fingers.0.links.1.mass=-0.1"]);
    assert!(e.contains("hand.fingers.0.links.1.mass"), "{e}");
}

#[test]
fn zero_length_link_is_named() {
    let e = err_of(hexagon(), &["hand.fingers.1.links.0.length=0"]);
    assert!(e.contains("hand.fingers.1.links.0.length") && e.contains("positive length"), "{e}");
}

#[test]
fn contact_off_the_surface_is_named() {
    let e = err_of(hexagon(), &["grasp.contacts.1.point.0=0.03"]);
    assert!(e.contains("grasp.contacts.1.point") && e.contains("off the object's surface"), "{e}");
}

#[test]
fn unknown_fields_and_wrong_types_are_named() {
    let e = err_of(hexagon(), &["grasp.frction=0.3"]);
    assert!(e.contains("frction") && e.contains("grasp"), "{e}");
    let e = err_of(hexagon(), &["grasp.internal_force=\"ten\""]);
    assert!(e.contains("grasp.internal_force"), "{e}");
    let e = err_of(hexagon(), &["hand.fingers.5.base=[0, 0]"]);
    assert!(e.contains("hand.fingers.5") && e.contains("out of range"), "{e}");
    let e = err_of(hexagon(), &["object.pose.position=[0, 0.05, 0]"]);
    assert!(e.contains("object.pose.position") && e.contains("planar"), "{e}");
}

#[test]
fn infeasible_grasps_are_reported_results() {
    let analyse = |ov: &[&str]| {
        let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
        let s = load("hexagon", &ov).expect("loads");
        let b = build(&s.scenario).expect("builds");
        analyze(&b.model, &b.pose, &b.analysis_options())
    };
    // Out of reach.
    let a = analyse(&["object.pose.position=[0.0, 0.2]"]);
    assert!(
        !a.feasible && a.reasons.iter().any(|r| r.message.contains("out of reach") && r.field == "grasp.contacts.0"),
        "{:?}",
        a.reasons
    );
    // A fully stretched finger is singular (or exactly at the edge of its reach): mount finger 0
    // straight below its contact at the sum of its link lengths.
    let s = load("hexagon", &[]).expect("loads");
    let mut b = build(&s.scenario).expect("builds");
    let c0 = b.pose.transform_point(&b.model.contacts[0].surface.point);
    let reach: f64 = b.model.hand.fingers[0].links.iter().map(|l| l.length).sum();
    b.model.hand.fingers[0].base_position = c0 - nalgebra::Vector3::new(0.0, reach, 0.0);
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    assert!(!a.feasible && a.infeasibility.is_some(), "{:?}", a.reasons);
    // Without friction two fingers cannot hold the hexagon off-axis.
    let a = analyse(&["grasp.mu=0.0"]);
    assert!(!a.feasible && !a.force_closure.force_closure, "{:?}", a.reasons);
    let json = serde_json::to_string(&a).expect("serialises");
    assert!(!json.contains("NaN"));
}

/// The built-in hexagon's geometry was chosen (docs/hexagon-geometry.md) so that it reproduces the
/// paper's c = 2.0 and c = 1.3; this guards that choice against later changes of the model.
#[test]
fn builtin_hexagon_reproduces_the_papers_condition_numbers() {
    for (yc1, yc2, paper) in [(0.018, 0.023, 2.0), (0.015, -0.010, 1.3)] {
        let ov = vec![format!("grasp.contacts.0.point.1={yc1}"), format!("grasp.contacts.1.point.1={yc2}")];
        let s = load("hexagon", &ov).expect("loads");
        let b = build(&s.scenario).expect("builds");
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        let c = a.condition_number.expect("defined");
        assert!((c - paper).abs() < 0.01, "c = {c} at ({yc1}, {yc2}), paper {paper}");
    }
}

/// The planning examples use the paper's two-fingered hand of Section III-C ("other conditions are
/// the same"): their `[hand]` must stay the hexagon's fitted hand.
#[test]
fn planning_builtins_use_the_hexagons_hand() {
    let get = |name: &str| load(name, &[]).expect("loads").scenario;
    let hexagon = get("hexagon");
    for name in ["peg", "peg_offset", "l_shape_x", "l_shape_y"] {
        let s = get(name);
        assert_eq!(s.hand, hexagon.hand, "{name}: [hand] differs from hexagon.toml");
        assert_eq!(s.disturbance, hexagon.disturbance, "{name}: [disturbance] differs from hexagon.toml");
    }
}
