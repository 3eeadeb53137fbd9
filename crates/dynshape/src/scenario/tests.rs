//! Scenario files: built-ins load, bad input is reported with the field and a fix, overrides reach
//! the model, and a resolved scenario written back out reproduces the analysis.

use super::{build, builtin, load, parse};
use crate::analysis::{Analysis, analyze};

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
        let mut s2 = parse("resolved.toml", &text, &[]).expect("re-parses");
        // Where the files are read from is not part of the text: the re-read reads them where the
        // original did.
        s2.assets = b.resolved.assets.clone();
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

/// The errors' text is part of the command line's interface: these are the exact messages of the
/// program before `ScenarioError` became an enum.
#[test]
fn error_texts_are_unchanged() {
    let load_err = |ov: &str| load("hexagon", &[ov.to_string()]).unwrap_err().to_string();
    assert_eq!(
        load_err("grasp.mu"),
        "built-in `hexagon` (override `grasp.mu`): an override must look like `path.to.field=value`\n  fix: add `=value`"
    );
    assert_eq!(
        load_err("grasp..mu=1"),
        "built-in `hexagon` (override `grasp..mu=1`): field `grasp..mu`: empty component in the field path\n  fix: write the path as `a.b.0.c`"
    );
    assert_eq!(
        load_err("hand.fingers.x.base=[0, 0]"),
        "built-in `hexagon` (override `hand.fingers.x.base=[0, 0]`): field `hand.fingers.x`: `x` indexes an array and must be a number\n  fix: use an index such as `0`"
    );
    assert_eq!(
        load_err("hand.fingers.5.base=[0, 0]"),
        "built-in `hexagon` (override `hand.fingers.5.base=[0, 0]`): field `hand.fingers.5`: index 5 is out of range (the array has 2 elements)\n  fix: use an index below 2"
    );
    assert_eq!(
        load_err("grasp.mu.x=1"),
        "built-in `hexagon` (override `grasp.mu.x=1`): field `grasp.mu.x`: this field holds a value, not a table or an array\n  fix: shorten the path to the field itself"
    );
    assert_eq!(
        err_of(hexagon(), &["object.mass=-1"]),
        "test.toml: field `object.mass`: must be positive, got -1 kg\n  fix: give a value > 0 kg"
    );
    assert_eq!(
        err_of(hexagon(), &["disturbance.runs=0"]),
        "test.toml: field `disturbance.runs`: must be at least 1\n  fix: give the number of Monte Carlo runs, e.g. 50"
    );
    assert_eq!(
        load("no_such_scenario", &[]).unwrap_err().to_string(),
        format!(
            "no_such_scenario: no such file, and no built-in scenario of that name\n  fix: give a TOML file path or one of the built-ins: {}",
            builtin::names().join(", ")
        )
    );
}

#[test]
fn errors_are_typed_and_keep_their_sources() {
    use super::{OverrideError, ScenarioError};
    use std::error::Error as _;
    let e = load("hexagon", &["hand.fingers.5.base=[0, 0]".into()]).unwrap_err();
    let ScenarioError::BadOverride { source, .. } = &e else { panic!("{e:?}") };
    assert_eq!(*source, OverrideError::IndexOutOfRange { path: "hand.fingers.5".into(), index: 5, len: 2 });
    assert_eq!((e.field(), e.fix()), ("hand.fingers.5".to_string(), "use an index below 2".to_string()));
    assert_eq!(e.origin(), "built-in `hexagon` (override `hand.fingers.5.base=[0, 0]`)");
    assert!(e.source().is_some_and(|s| s.downcast_ref::<OverrideError>().is_some()));

    let e = parse("test.toml", "name = \"x\"\n[hand\n", &[]).unwrap_err();
    assert!(matches!(e, ScenarioError::MalformedToml { .. }), "{e:?}");
    let inner = e.source().and_then(|s| s.downcast_ref::<toml::de::Error>()).expect("toml source");
    assert!(inner.span().is_some(), "the parser's error keeps its position");
    assert!(e.message().contains("line") && e.field().is_empty());

    let e = parse("test.toml", hexagon(), &["grasp.frction=0.3".into()]).unwrap_err();
    assert!(matches!(e, ScenarioError::Schema { .. }) && e.field() == "grasp.frction", "{e:?}");
    assert!(e.source().is_some_and(|s| s.downcast_ref::<toml::de::Error>().is_some()));

    let s = parse("test.toml", hexagon(), &["object.mass=-1".into()]).unwrap();
    let e = ScenarioError::from_error("test.toml", build(&s).unwrap_err());
    let lib = e.source().and_then(|s| s.downcast_ref::<crate::Error>()).expect("library source");
    assert!(matches!(lib, crate::Error::InvalidField { field, .. } if field == "object.mass"));
    assert_eq!((e.origin(), e.field()), ("test.toml".to_string(), "object.mass".to_string()));

    let dir = std::env::temp_dir().join(format!("dynshape-unreadable-{}.toml", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = load(dir.to_str().unwrap(), &[]).unwrap_err();
    std::fs::remove_dir(&dir).unwrap();
    assert!(matches!(e, ScenarioError::Refused { .. }), "{e:?}");
    assert!(e.message().contains("is a directory"), "{e}");
    assert!(matches!(load("no_such_scenario", &[]), Err(ScenarioError::NotFound { .. })));
}

#[test]
fn slipping_at_rest_is_a_typed_infeasibility_with_the_same_text() {
    let s = load("hexagon", &["grasp.contacts.0.mu=0.05".into()]).expect("loads");
    let b = build(&s.scenario).expect("builds");
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    assert!(!a.feasible);
    let slip = a.reasons.iter().find(|r| r.field == "grasp.contacts.0" && r.message.contains("slips")).expect("slips");
    let margin = a.contacts[0].friction.expect("friction").margin_n;
    assert!(margin < 0.0);
    let e = crate::Infeasibility::SlipsAtRest { contact: 0, excess_n: -margin };
    assert_eq!(
        slip.message,
        format!("contact 0 slips at rest: its force lies outside the friction cone by {:.3} N", -margin)
    );
    assert_eq!((slip.message.clone(), slip.field.clone(), slip.fix.clone()), (e.to_string(), e.field(), e.fix()));
    let json = serde_json::to_value(&e).unwrap();
    assert_eq!(json["kind"], "slips_at_rest");
    let n = crate::Infeasibility::RankDeficientN { singular_values: vec![1.0, 0.0] };
    assert_eq!(serde_json::to_value(&n).unwrap()["kind"], "rank_deficient_n");
    assert_eq!(n.to_string(), "N is rank deficient: the task point is not output controllable");
    assert_eq!((n.field(), n.fix()), ("grasp.contacts".to_string(), "move the contacts or the task point".to_string()));
}

#[test]
fn inertia_tensors_from_three_or_six_values() {
    use super::resolve::inertia_tensor;
    let d = inertia_tensor(&[1e-4, 2e-4, 2.5e-4], "x.inertia").unwrap();
    assert_eq!(d, nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1e-4, 2e-4, 2.5e-4)));
    let f = inertia_tensor(&[2e-4, 2e-4, 3e-4, 1e-5, -2e-5, 3e-5], "x.inertia").unwrap();
    assert_eq!(
        (f[(0, 1)], f[(1, 0)], f[(0, 2)], f[(2, 0)], f[(1, 2)], f[(2, 1)]),
        (1e-5, 1e-5, -2e-5, -2e-5, 3e-5, 3e-5)
    );
    // A thin rod is allowed; a negative moment, a broken triangle inequality, NaN and a wrong count are not.
    assert!(inertia_tensor(&[0.0, 1e-4, 1e-4], "x.inertia").is_ok());
    for bad in [&[-1e-4, 1e-4, 1e-4][..], &[1e-4, 1e-4, 3e-4], &[f64::NAN, 1.0, 1.0], &[1.0, 1.0]] {
        let e = inertia_tensor(bad, "hand.fingers.0.links.1.inertia").unwrap_err().to_string();
        assert!(e.contains("hand.fingers.0.links.1.inertia"), "{e}");
    }
}

#[test]
fn given_joint_angles_place_the_fingers_and_are_checked() {
    // The inverse-kinematics angles of the three-finger prism, given back: the same analysis.
    let s = load("three_finger_prism", &[]).expect("loads");
    let b = build(&s.scenario).expect("builds");
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    let angles = a.joint_angles.clone().expect("feasible");
    let ov: Vec<String> = angles
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let list: Vec<String> = q.iter().map(|v| format!("{v:?}")).collect();
            format!("hand.fingers.{i}.joint_angles=[{}]", list.join(", "))
        })
        .collect();
    let s2 = load("three_finger_prism", &ov).expect("loads");
    let b2 = build(&s2.scenario).expect("builds");
    assert_eq!(b2.model.hand.fingers[0].joint_angles.as_ref(), Some(&angles[0]));
    let a2 = analyze(&b2.model, &b2.pose, &b2.analysis_options());
    assert!(a2.feasible, "{:?}", a2.reasons);
    assert_eq!(a2.joint_angles, a.joint_angles);
    let (c, c2) = (a.condition_number.expect("c"), a2.condition_number.expect("c"));
    assert!((c - c2).abs() < 1e-9 * c, "{c} vs {c2}");
    // Angles that miss the contact: infeasible, naming the finger and the distance.
    let mut bad = ov.clone();
    let mut q = angles[2].clone();
    q[1] += 0.1;
    let list: Vec<String> = q.iter().map(|v| format!("{v:?}")).collect();
    bad[2] = format!("hand.fingers.2.joint_angles=[{}]", list.join(", "));
    let b3 = build(&load("three_finger_prism", &bad).expect("loads").scenario).expect("builds");
    let a3 = analyze(&b3.model, &b3.pose, &b3.analysis_options());
    assert!(!a3.feasible);
    let text = format!("{:?}", a3.infeasibility);
    assert!(text.contains("GivenAnglesOffContact") && text.contains("finger: 2"), "{text}");
    // Bad input: the wrong number of angles, or a non-finite one, names the field.
    let e = err_of(hexagon(), &["hand.fingers.1.joint_angles=[0.1]"]);
    assert!(e.contains("hand.fingers.1.joint_angles") && e.contains("2 joint angles"), "{e}");
    let e = err_of(hexagon(), &["hand.fingers.0.joint_angles=[0.1, nan]"]);
    assert!(e.contains("hand.fingers.0.joint_angles.1"), "{e}");
}

/// URDF hands in scenarios: a hand-written finger and the same finger as a URDF, the
/// paper's hexagon written as a URDF, and the TriFingerPro holding a box under gravity.
mod urdf_hands {
    use nalgebra::Vector3;
    use rand::RngExt;

    use super::{analyze, build, hexagon, parse};
    use crate::hand::dynamics::mass_matrix;
    use crate::hand::kinematics::forward_kinematics;

    /// A scenario in a fresh temporary directory holding `files`; returns the parsed scenario.
    fn scenario_with_files(tag: &str, toml: &str, files: &[(&str, &str)]) -> super::super::Scenario {
        let dir = std::env::temp_dir().join(format!("dynshape-urdf-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, text) in files {
            std::fs::write(dir.join(name), text).unwrap();
        }
        parse(&dir.join("scene.toml").to_string_lossy(), toml, &[]).unwrap()
    }

    const SPATIAL_TAIL: &str = r#"
[object]
mass = 0.1
shape = { kind = "box", size = [0.04, 0.04, 0.04] }
pose = { position = [0.0, 0.0, 0.2] }

[grasp]
contacts = [{ face = 0, uv = [0.0, 0.0] }]

[task]
point = [0.0, 0.0, 0.02]
"#;

    #[test]
    fn hand_written_finger_with_origins_and_full_inertia_equals_the_same_urdf() {
        let written = format!(
            r#"dimension = "spatial"
[hand]
[[hand.fingers]]
name = "f"
base = [0.01, 0.02, 0.03]
base_rotation = [0.1, 0.2, 0.3]
elbow = "positive"
tip_offset = [0.03, 0.0, 0.005]
links = [
  {{ length = 0.03, axis = [0, 0, 1], mass = 0.05, com = [0.015, 0.001, 0.0], inertia = [2e-6, 5e-6, 6e-6, 1e-7, -2e-7, 3e-7], name = "j0", effort = 2.0, limits = [-1.0, 1.0] }},
  {{ length = 0.0, origin_xyz = [0.01, 0.005, 0.0], origin_rpy = [0.2, -0.1, 0.4], axis = [0, 1, 0], mass = 0.03, com = [0.02, 0.0, 0.003], inertia = [1e-6, 3e-6, 3.5e-6, -1e-7, 0.0, 2e-7], limits = [-1.5, 1.5] }},
  {{ length = 0.0, origin_xyz = [0.04, 0.0, 0.01], origin_rpy = [0.0, 0.3, 0.0], axis = [1, 0, 0], mass = 0.02, com = [0.01, 0.002, 0.001], inertia = [5e-7, 1e-6, 1.2e-6, 0.0, 1e-8, 0.0], limits = [-2.0, 2.0] }},
]
{SPATIAL_TAIL}"#
        );
        let urdf = r#"<robot name="one">
  <link name="palm"/>
  <link name="a"><inertial><origin xyz="0.015 0.001 0.0"/><mass value="0.05"/><inertia ixx="2e-6" iyy="5e-6" izz="6e-6" ixy="1e-7" ixz="-2e-7" iyz="3e-7"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.02 0.0 0.003"/><mass value="0.03"/><inertia ixx="1e-6" iyy="3e-6" izz="3.5e-6" ixy="-1e-7" ixz="0" iyz="2e-7"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.01 0.002 0.001"/><mass value="0.02"/><inertia ixx="5e-7" iyy="1e-6" izz="1.2e-6" ixy="0" ixz="1e-8" iyz="0"/></inertial></link>
  <link name="nail"><inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j0" type="revolute"><parent link="palm"/><child link="a"/><origin xyz="0.01 0.02 0.03" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="2" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.04 0.005 0" rpy="0.2 -0.1 0.4"/><axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0.04 0 0.01" rpy="0 0.3 0"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" velocity="1"/></joint>
  <joint name="nail_joint" type="fixed"><parent link="c"/><child link="nail"/><origin xyz="0.03 0 0.005"/></joint>
</robot>"#;
        let from_urdf = format!(
            "dimension = \"spatial\"\n[hand]\nurdf = \"one.urdf\"\nroot_link = \"palm\"\n[[hand.fingers]]\nname = \"f\"\ntip_link = \"nail\"\nelbow = \"positive\"\n{SPATIAL_TAIL}"
        );
        let a = build(&parse("written.toml", &written, &[]).unwrap()).unwrap();
        let b = build(&scenario_with_files("one", &from_urdf, &[("one.urdf", urdf)])).unwrap();
        let (fa, fb) = (&a.model.hand.fingers[0], &b.model.hand.fingers[0]);
        assert_eq!(fa.links[0].name, fb.links[0].name);
        assert_eq!(fa.links[0].effort_limit, fb.links[0].effort_limit);
        assert_eq!(
            fa.links.iter().map(|l| l.limits).collect::<Vec<_>>(),
            fb.links.iter().map(|l| l.limits).collect::<Vec<_>>()
        );
        let mut rng = crate::testing::rng(11);
        for _ in 0..20 {
            let q: Vec<f64> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
            let (ka, kb) = (forward_kinematics(fa, &q), forward_kinematics(fb, &q));
            assert!((ka.tip - kb.tip).norm() < 1e-15, "{:e}", (ka.tip - kb.tip).norm());
            for (oa, ob) in ka.com_positions.iter().zip(&kb.com_positions) {
                assert!((oa - ob).norm() < 1e-15);
            }
            let (ma, mb) = (mass_matrix(fa, &q), mass_matrix(fb, &q));
            assert!((&ma - &mb).amax() < 1e-14 * ma.amax(), "{:e}", (&ma - &mb).amax() / ma.amax());
        }
        // Changing one product of inertia of the second link (which turns about two axes) changes
        // M_H: the comparison can fail.
        let changed =
            build(&parse("w2.toml", &written.replace("-1e-7, 0.0, 2e-7", "-1e-7, 0.0, -2e-7"), &[]).unwrap()).unwrap();
        let q = [0.3, -0.4, 0.5];
        let d = (mass_matrix(&changed.model.hand.fingers[0], &q) - mass_matrix(fb, &q)).amax();
        assert!(d > 1e-8 * mass_matrix(fb, &q).amax(), "{d:e}");
    }

    /// The hexagon's two 2-link fingers as URDF text, from the built-in scenario's values.
    fn hexagon_urdf() -> String {
        let s = parse("built-in hexagon", hexagon(), &[]).unwrap();
        let density = s.hand.line_density;
        let mut links = String::from("  <link name=\"palm\"/>\n");
        let mut joints = String::new();
        for f in &s.hand.fingers {
            let n = f.name.clone().unwrap();
            let yaw = f.base_rotation.as_ref().unwrap()[0];
            let (l0, l1) = (f.links[0].length, f.links[1].length);
            for (k, l) in [l0, l1].iter().enumerate() {
                let m = density * l;
                let i = m * l * l / 12.0;
                links += &format!(
                    "  <link name=\"{n}_{k}\"><inertial><origin xyz=\"{} 0 0\"/><mass value=\"{m}\"/><inertia ixx=\"0\" iyy=\"{i}\" izz=\"{i}\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n",
                    0.5 * l
                );
            }
            links += &format!("  <link name=\"{n}_tip\"/>\n");
            joints += &format!(
                "  <joint name=\"{n}_q0\" type=\"continuous\"><parent link=\"palm\"/><child link=\"{n}_0\"/><origin xyz=\"{} {} 0\" rpy=\"0 0 {yaw}\"/><axis xyz=\"0 0 1\"/></joint>\n",
                f.base[0], f.base[1]
            );
            joints += &format!(
                "  <joint name=\"{n}_q1\" type=\"revolute\"><parent link=\"{n}_0\"/><child link=\"{n}_1\"/><origin xyz=\"{l0} 0 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-3.141592653589793\" upper=\"3.141592653589793\" velocity=\"1\"/></joint>\n"
            );
            joints += &format!(
                "  <joint name=\"{n}_tip\" type=\"fixed\"><parent link=\"{n}_1\"/><child link=\"{n}_tip\"/><origin xyz=\"{l1} 0 0\"/></joint>\n"
            );
        }
        format!("<robot name=\"hexagon_hand\">\n{links}{joints}</robot>\n")
    }

    #[test]
    fn hexagon_written_as_a_urdf_gives_the_planar_condition_number() {
        let text = hexagon();
        let start = text.find("[hand]").unwrap();
        let end = text.find("[object]").unwrap();
        // The tip links carry no <inertial>: massless helper frames, by the documented opt-in.
        let hand = "[hand]\nurdf = \"hexagon_hand.urdf\"\nroot_link = \"palm\"\nmissing_inertia = \"zero\"\n\
                    [[hand.fingers]]\nname = \"left\"\ntip_link = \"left_tip\"\nelbow = \"negative\"\n\
                    [[hand.fingers]]\nname = \"right\"\ntip_link = \"right_tip\"\nelbow = \"positive\"\n\n";
        let urdf_text = format!("{}{hand}{}", &text[..start], &text[end..]);
        let urdf = hexagon_urdf();
        let s = scenario_with_files("hexagon", &urdf_text, &[("hexagon_hand.urdf", &urdf)]);
        let b = build(&s).unwrap();
        assert!(b.model.hand.fingers.iter().all(|f| !f.is_serial_along_x()), "the numeric IK path is tested");
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        let reference = build(&parse("built-in hexagon", text, &[]).unwrap()).unwrap();
        let r = analyze(&reference.model, &reference.pose, &reference.analysis_options());
        assert!(a.feasible && r.feasible, "{:?}", a.reasons);
        let (c, c_ref) = (a.condition_number.unwrap(), r.condition_number.unwrap());
        assert!(((c - c_ref) / c_ref).abs() < 1e-9, "c = {c} vs planar {c_ref}");
        assert!((c_ref - 2.0).abs() < 5e-3, "the paper's 2.0: {c_ref}");
        // The numeric IK lands on the same elbow branches as the closed form.
        let (qa, qr) = (a.joint_angles.unwrap(), r.joint_angles.unwrap());
        for (fa, fr) in qa.iter().zip(&qr) {
            for (x, y) in fa.iter().zip(fr) {
                assert!((x - y).abs() < 1e-9, "{qa:?} vs {qr:?}");
            }
        }
    }

    /// A TriFingerPro scenario (built-in URDF) with `hand_extra` in `[hand]` and `finger_extra`
    /// in finger 0, holding nothing in particular (build only).
    fn trifinger_text(hand_extra: &str, finger_extra: &str) -> String {
        let fingers: String = ["0", "120", "240"]
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let extra = if i == 0 { finger_extra } else { "" };
                format!("[[hand.fingers]]\ntip_link = \"finger_tip_link_{k}\"\nelbow = \"negative\"\n{extra}\n")
            })
            .collect();
        format!(
            "dimension = \"spatial\"\n[hand]\nurdf = \"hands/trifingerpro/trifingerpro.urdf\"\nroot_link = \"base_link\"\n{hand_extra}\n{fingers}{}",
            SPATIAL_TAIL.replace(
                "contacts = [{ face = 0, uv = [0.0, 0.0] }]",
                "contacts = [{ face = 0, uv = [0.0, 0.0] }, { face = 1, uv = [0.0, 0.0] }, { face = 2, uv = [0.0, 0.0] }]"
            )
        )
    }

    fn build_error(text: &str) -> String {
        match parse("built-in test", text, &[]) {
            Err(e) => e.to_string(),
            Ok(s) => build(&s).map(|_| ()).unwrap_err().to_string(),
        }
    }

    #[test]
    fn mjcf_hand_fields_are_checked_with_their_field_names() {
        let leap = super::builtin::get("leap_peg").unwrap();
        let s = parse("built-in test", leap, &[]).unwrap();
        let b = build(&s).unwrap();
        // grasp.fingers keeps index, middle and thumb; each a LEAP finger of 4 hinges.
        let names: Vec<&str> = b.model.hand.fingers.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["index", "middle", "thumb"]);
        assert!(b.model.hand.fingers.iter().all(|f| f.dof() == 4));
        let cases = [
            (
                leap.replace("[hand]\n", "[hand]\nurdf = \"hands/trifingerpro/trifingerpro.urdf\"\n"),
                vec!["hand.mjcf", "both `urdf` and `mjcf`"],
            ),
            (leap.replace("\"if_ds\"", "\"if_tip\""), vec!["hand.fingers.0.tip_link", "is not a body of", "if_ds"]),
            (leap.replace("root_link = \"world\"", ""), vec!["hand.root_link", "root body"]),
            (leap.replace("right_hand.xml", "left_hand.xml"), vec!["hand.mjcf", "left_hand.xml"]),
        ];
        for (text, needles) in cases {
            let e = build_error(&text);
            for n in needles {
                assert!(e.contains(n), "`{n}` not in: {e}");
            }
        }
    }

    #[test]
    fn urdf_hand_fields_are_checked_with_their_field_names() {
        assert!(build(&parse("built-in test", &trifinger_text("", ""), &[]).unwrap()).is_ok());
        let cases = [
            (trifinger_text("", "links = [{ length = 0.1 }]"), vec!["hand.fingers.0", "base", "links"]),
            (trifinger_text("", "tip_radius = -0.01"), vec!["hand.fingers.0.tip_radius"]),
            (trifinger_text("", "tip_offset = [0.0, 0.0]"), vec!["hand.fingers.0.tip_offset"]),
            (trifinger_text("root_pose = { position = [0.0, 0.0] }", ""), vec!["hand.root_pose.position"]),
            (
                trifinger_text("", "").replace("finger_tip_link_120", "finger_tip_link_7"),
                vec!["hand.fingers.1.tip_link", "finger_tip_link_7"],
            ),
            (trifinger_text("", "").replace("trifingerpro.urdf", "nope.urdf"), vec!["hand.urdf", "nope.urdf"]),
            (trifinger_text("", "").replace("root_link = \"base_link\"\n", ""), vec!["hand.root_link", "missing"]),
            (
                trifinger_text("", "").replace("urdf = \"hands/trifingerpro/trifingerpro.urdf\"\n", ""),
                vec!["hand.fingers.0.tip_link", "hand.urdf"],
            ),
        ];
        for (text, needles) in cases {
            let e = build_error(&text);
            for n in needles {
                assert!(e.contains(n), "`{n}` not in: {e}");
            }
        }
        // A planar scenario refuses a hand whose joints do not turn about z.
        let planar = hexagon().replace(
            "[hand]\n",
            "[hand]\nurdf = \"hands/trifingerpro/trifingerpro.urdf\"\nroot_link = \"base_link\"\n",
        );
        let e = build_error(&planar);
        assert!(e.contains("hand.fingers.0"), "{e}");
    }

    #[test]
    fn urdf_scenario_round_trips_through_its_resolved_form() {
        let s = parse(
            "built-in test",
            &trifinger_text("root_pose = { position = [0.0, 0.0, 0.01] }", "tip_radius = 0.01"),
            &[],
        )
        .unwrap();
        let b = build(&s).unwrap();
        let text = toml::to_string(&b.resolved).unwrap();
        assert!(!text.contains("base_rotation"), "{text}");
        let b2 = build(&parse("built-in test", &text, &[]).unwrap()).unwrap();
        assert_eq!(b2.resolved, b.resolved);
        assert_eq!(b2.model.hand, b.model.hand);
        assert_eq!(b.model.hand.fingers[0].tip_radius, 0.01);
        assert!((b.model.hand.fingers[0].base_position.z - 0.3).abs() < 1e-12);
    }

    #[test]
    fn trifingerpro_holds_a_box_under_gravity() {
        // A comfortable posture (every joint well inside its limits), the same on the three
        // fingers: their tips are the 0/120/240-degree rotations of one point about the z axis,
        // so in a frame whose x axis points (horizontally) at finger 0's tip, fingers 120 and 240
        // lie at x = -r/2, y = +-(sqrt 3 / 2) r. A box with faces at x = r and y = +-(sqrt 3 / 2) r
        // holds finger 0 on its +x face and the other two on the opposite +-y faces. The pairwise
        // squeeze then loads contact 0 along its normal and contacts 1, 2 at atan(1/sqrt 3) = 30
        // degrees from theirs: mu = 0.8 > tan 30 deg holds them, with the weight.
        let s0 = "dimension = \"spatial\"\ngravity = [0.0, 0.0, -9.81]\n[hand]\nurdf = \"hands/trifingerpro/trifingerpro.urdf\"\nroot_link = \"base_link\"\n";
        let fingers: String = ["0", "120", "240"]
            .iter()
            .map(|k| format!("[[hand.fingers]]\nname = \"finger_{k}\"\ntip_link = \"finger_tip_link_{k}\"\nelbow = \"negative\"\n"))
            .collect();
        let q_rest = [0.3, 0.8, -1.4];
        // Load once without the object to place it from the fingers' FK.
        let probe = format!("{s0}{fingers}{SPATIAL_TAIL}").replace(
            "contacts = [{ face = 0, uv = [0.0, 0.0] }]",
            "contacts = [{ face = 0, uv = [0.0, 0.0] }, { face = 1, uv = [0.0, 0.0] }, { face = 2, uv = [0.0, 0.0] }]",
        );
        let probe = parse("built-in probe", &probe, &[]).unwrap();
        let b = build(&probe).unwrap();
        let tips: Vec<Vector3<f64>> = b.model.hand.fingers.iter().map(|f| forward_kinematics(f, &q_rest).tip).collect();
        let r = tips[0].xy().norm();
        let yaw = tips[0].y.atan2(tips[0].x);
        let (ex, ey) = (Vector3::new(yaw.cos(), yaw.sin(), 0.0), Vector3::new(-yaw.sin(), yaw.cos(), 0.0));
        // 1.5 cm of the +-y faces beyond fingers 120 and 240, away from the edge.
        let margin = 0.015;
        let centre = ex * (0.5 * (0.5 * r - margin)) + Vector3::new(0.0, 0.0, tips[0].z);
        let size = [1.5 * r + margin, 3f64.sqrt() * r, 0.04];
        let local: Vec<[f64; 3]> = tips
            .iter()
            .map(|p| {
                let d = p - centre;
                [d.dot(&ex), d.dot(&ey), d.z]
            })
            .collect();
        assert!((local[0][0] - 0.5 * size[0]).abs() < 1e-12 && local[0][1].abs() < 1e-12, "{local:?}");
        assert!((local[1][1].abs() - 0.5 * size[1]).abs() < 1e-12, "{local:?}");
        assert!((local[2][1].abs() - 0.5 * size[1]).abs() < 1e-12 && local[1][1] * local[2][1] < 0.0, "{local:?}");
        let contacts: Vec<String> =
            local.iter().map(|p| format!("{{ point = [{}, {}, {}] }}", p[0], p[1], p[2])).collect();
        let text = format!(
            "{s0}{fingers}[object]\nmass = 0.05\nshape = {{ kind = \"box\", size = [{}, {}, {}] }}\npose = {{ position = [{}, {}, {}], rotation = [0.0, 0.0, {yaw}] }}\n\
             [grasp]\nmu = 0.8\ncontacts = [{}]\n[task]\npoint = [0.0, 0.0, 0.02]\nprecision_axis = \"z\"\n\
             [analysis]\ncheck_collisions = false\n",
            size[0],
            size[1],
            size[2],
            centre.x,
            centre.y,
            centre.z,
            contacts.join(", ")
        );
        // The box is placed from the fingertips' posture alone: a link may dip 0.2 mm into it
        // (the collision test, on by default in 3-D, would refuse it), which does not matter to
        // the kinematics and the gravity balance tested here.
        let s = parse("built-in trifinger_box", &text, &[]).unwrap();
        let b = build(&s).unwrap();
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        assert!(a.feasible, "{:?} {:?}", a.reasons, a.infeasibility);
        let c = a.condition_number.unwrap();
        assert!(c.is_finite() && c >= 1.0, "{c}");
        // The IK found the posture the box was placed from.
        for q in a.joint_angles.unwrap() {
            for (x, y) in q.iter().zip(q_rest) {
                assert!((x - y).abs() < 1e-6, "{q:?}");
            }
        }
        eprintln!("trifingerpro box: c = {c}, r = {r} m\n--- scenario ---\n{text}--- end ---");
    }
}

#[test]
fn override_paths_are_bounded_and_deep_toml_is_an_error_not_a_crash() {
    use super::{MAX_OVERRIDE_PATH_COMPONENTS, OverrideError, ScenarioError};
    // At the limit the path is applied (and fails as an unknown field); one more is refused.
    let at_limit = vec!["a"; MAX_OVERRIDE_PATH_COMPONENTS].join(".");
    let e = load("hexagon", &[format!("{at_limit}=1")]).unwrap_err();
    assert!(matches!(e, ScenarioError::Schema { .. }), "{e:?}");
    for components in [MAX_OVERRIDE_PATH_COMPONENTS + 1, 60_000] {
        let path = vec!["a"; components].join(".");
        let e = load("hexagon", &[format!("{path}=1")]).unwrap_err();
        let ScenarioError::BadOverride { source, .. } = &e else { panic!("{e:?}") };
        assert_eq!(*source, OverrideError::PathTooLong { components, limit: MAX_OVERRIDE_PATH_COMPONENTS });
        let text = e.to_string();
        assert!(text.contains("`--set` paths are limited to 64") && text.len() < 600, "{text}");
    }
    // Nesting in a file or in an override's value: the TOML parser's own depth limit answers.
    let deep = format!("a = {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
    let e = parse("deep.toml", &deep, &[]).unwrap_err();
    assert!(matches!(e, ScenarioError::MalformedToml { .. }), "{e:?}");
    let e = parse("test.toml", hexagon(), &[format!("a={}{}", "[".repeat(100_000), "]".repeat(100_000))]);
    assert!(e.is_err(), "a 100000-deep value is kept as a string and then refused by the schema");
}

#[test]
fn the_analysis_applies_the_scenarios_collision_settings() {
    // trifinger_peg's fingers are 11.16 mm apart: a demanded gap of 20 mm makes the grasp collide
    // through `analysis::analyze` itself, with the settings the built scenario resolved.
    let over = |ov: &[&str]| {
        let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
        let b = build(&load("trifinger_peg", &ov).unwrap().scenario).unwrap();
        analyze(&b.model, &b.pose, &b.analysis_options())
    };
    let checked = over(&["analysis.check_collisions=true", "analysis.collision_margin=-0.02"]);
    assert!(!checked.feasible);
    let least = checked.collisions.as_ref().and_then(|c| c.least.as_ref()).expect("a least clearance");
    assert_eq!(least.between, ["finger_120".to_string(), "finger_240".to_string()]);
    assert!(least.colliding && (least.min_clearance_m - 0.01116).abs() < 1e-4, "{least:?}");
    assert!(checked.reasons.iter().any(|r| r.message.contains("finger_120 and finger_240")), "{:?}", checked.reasons);
    // A spatial scenario tests collisions by default: the same verdict without asking.
    let by_default = over(&["analysis.collision_margin=-0.02"]);
    assert!(!by_default.feasible && by_default.collisions.is_some(), "{:?}", by_default.reasons);
    // The same grasp without the demanded gap, or without the check, is feasible.
    let clear = over(&[]);
    assert!(clear.feasible && clear.collisions.is_some() && clear.warnings.is_empty(), "{:?}", clear.warnings);
    let unchecked = over(&["analysis.check_collisions=false", "analysis.collision_margin=-0.02"]);
    assert!(unchecked.feasible && unchecked.collisions.is_none());
    // A planar scenario (the paper's links lie on the object's faces) tests none by default.
    let b = build(&load("peg", &[]).unwrap().scenario).unwrap();
    assert!(analyze(&b.model, &b.pose, &b.analysis_options()).collisions.is_none());
    // A margin out of range is refused when the scenario is built, naming the field.
    let e = err_of(hexagon(), &["analysis.collision_margin=0.5"]);
    assert!(e.contains("analysis.collision_margin"), "{e}");
}

#[test]
fn the_analysis_warns_of_a_thin_friction_margin_or_clearance_naming_the_setting() {
    let over = |ov: &[&str]| {
        let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
        let b = build(&load("trifinger_peg", &ov).unwrap().scenario).unwrap();
        analyze(&b.model, &b.pose, &b.analysis_options())
    };
    let nominal = over(&[]);
    let margins: Vec<f64> = nominal.contacts.iter().map(|c| c.friction.unwrap().margin_n).collect();
    let least = margins.iter().copied().fold(f64::INFINITY, f64::min);
    let worst = margins.iter().position(|&m| m == least).unwrap();
    assert!(nominal.feasible && nominal.warnings.is_empty(), "{:?}", nominal.warnings);
    // Asking for more than the thinnest contact keeps warns, names the contact and the setting,
    // and leaves the grasp feasible.
    let ask = format!("analysis.min_friction_margin_n={:?}", least * 1.01);
    let thin = over(&[&ask]);
    assert!(thin.feasible);
    assert_eq!(thin.warnings.len(), 1, "{:?}", thin.warnings);
    assert_eq!(thin.warnings[0].field, "analysis.min_friction_margin_n");
    assert!(thin.warnings[0].message.contains(&format!("contact {worst} ")), "{}", thin.warnings[0].message);
    assert!(over(&[&format!("analysis.min_friction_margin_n={:?}", least * 0.99)]).warnings.is_empty());
    // The fingers are 11.16 mm apart: asking for 12 mm warns, naming both.
    let near = over(&["analysis.min_clearance_m=0.012"]);
    assert!(near.feasible && near.warnings.len() == 1, "{:?}", near.warnings);
    assert_eq!(near.warnings[0].field, "analysis.min_clearance_m");
    assert!(near.warnings[0].message.contains("finger_120 and finger_240"), "{}", near.warnings[0].message);
    for bad in ["analysis.min_clearance_m=-0.001", "analysis.min_friction_margin_n=1e300"] {
        let e = match build(&load("trifinger_peg", &[bad.to_string()]).unwrap().scenario) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{bad} was accepted"),
        };
        assert!(e.contains(bad.split('=').next().unwrap()), "{bad}: {e}");
    }
}

#[test]
fn elbow_auto_takes_the_same_posture_whatever_the_sign_of_the_last_axis() {
    let over = |ov: &[&str]| {
        let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
        let b = build(&load("three_finger_prism", &ov).unwrap().scenario).unwrap();
        analyze(&b.model, &b.pose, &b.analysis_options())
    };
    let q = |a: &Analysis| a.joint_angles.clone().expect("placed")[0].clone();
    let nominal = over(&["hand.fingers.0.links.2.limits=[-3.1, 0.05]"]);
    let q0 = q(&nominal);
    assert!(nominal.feasible && q0[2] < -0.1, "{q0:?}");
    // The same finger as "auto": the other branch is outside the limits, so the same posture.
    let auto = over(&["hand.fingers.0.links.2.limits=[-3.1, 0.05]", "hand.fingers.0.elbow=\"auto\""]);
    assert!(q(&auto).iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-12), "{:?} vs {q0:?}", q(&auto));
    // The last axis reversed (as some URDFs have it), its limits mirrored: "auto" takes the same
    // physical posture, the last angle negated, with the same c and contact forces.
    let reversed = ["hand.fingers.0.links.2.axis=[0.0, -1.0, 0.0]", "hand.fingers.0.links.2.limits=[-0.05, 3.1]"];
    let flipped = over(&[reversed[0], reversed[1], "hand.fingers.0.elbow=\"auto\""]);
    let qf = q(&flipped);
    assert!(flipped.feasible, "{:?}", flipped.reasons);
    assert!(
        (qf[0] - q0[0]).abs() < 1e-9 && (qf[1] - q0[1]).abs() < 1e-9 && (qf[2] + q0[2]).abs() < 1e-9,
        "{qf:?} vs {q0:?}"
    );
    let (c0, cf) = (nominal.condition_number.unwrap(), flipped.condition_number.unwrap());
    assert!((c0 - cf).abs() <= 1e-9 * c0, "{c0} vs {cf}");
    for (a, b) in nominal.contacts.iter().zip(&flipped.contacts) {
        let (fa, fb) = (a.force_n.as_ref().unwrap(), b.force_n.as_ref().unwrap());
        assert!(fa.iter().zip(fb).all(|(x, y)| (x - y).abs() < 1e-9), "{fa:?} vs {fb:?}");
    }
    // Kept as "negative", the reversed finger takes the other posture, outside its limits.
    let negative = over(&[reversed[0], reversed[1]]);
    assert!(!negative.feasible || q(&negative) != qf, "{:?}", negative.joint_angles);
    // The planar planner's closed form takes one branch: "auto" is refused, naming the field.
    let loaded = load("peg", &["hand.fingers.0.elbow=\"auto\"".to_string()]).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let settings = crate::scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
    let e = crate::planner::planar::plan(&built.model, &settings, &built.analysis_options(), crate::progress::SILENT)
        .map(|_| ())
        .unwrap_err();
    assert!(e.to_string().contains("hand.fingers.0.elbow"), "{e}");
}

#[test]
fn an_off_surface_contact_names_the_nearest_point_in_the_frame_it_was_written_in() {
    // The peg's shape-frame origin is not its centre of mass, so a nearest point given in the
    // object frame would not put the contact back on the surface.
    let loaded = load("trifinger_peg", &[]).unwrap();
    let built = build(&loaded.scenario).unwrap();
    assert!(built.com_in_shape.norm() > 1e-3, "the test needs a centre of mass off the origin");
    let on = &built.model.contacts[0].surface;
    let off = on.point + on.normal * 2e-3 + built.com_in_shape;
    let set = |p: &nalgebra::Vector3<f64>| format!("grasp.contacts.0={{ point = [{}, {}, {}] }}", p.x, p.y, p.z);
    let msg = match build(&load("trifinger_peg", &[set(&off)]).unwrap().scenario) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a contact 2 mm off the surface was accepted"),
    };
    assert!(msg.contains("grasp.contacts.0.point") && msg.contains("shape frame"), "{msg}");
    let suggested: Vec<f64> = msg
        .split("e.g. grasp.contacts.0.point = [")
        .nth(1)
        .and_then(|rest| rest.split(']').next())
        .unwrap_or_else(|| panic!("no suggested point in: {msg}"))
        .split(", ")
        .map(|v| v.parse().unwrap())
        .collect();
    let pasted = nalgebra::Vector3::new(suggested[0], suggested[1], suggested[2]);
    let back = build(&load("trifinger_peg", &[set(&pasted)]).unwrap().scenario).expect("the suggested point builds");
    assert!((back.model.contacts[0].surface.point - on.point).norm() < 1e-6);
}

#[test]
fn the_mass_computed_from_a_density_is_reported() {
    // trifinger_peg gives the peg's density (8000 kg/m^3), not its mass.
    let loaded = load("trifinger_peg", &[]).unwrap();
    assert!(loaded.scenario.object.density.is_some());
    let built = build(&loaded.scenario).unwrap();
    let crate::object::Shape::Mesh(mesh) = &built.model.object.shape else { panic!("a mesh object") };
    let expected = 8000.0 * mesh.volume();
    let a = analyze(&built.model, &built.pose, &built.analysis_options());
    assert!((a.object_mass_kg - expected).abs() < 1e-12 * expected, "{} vs {expected}", a.object_mass_kg);
    let json = serde_json::to_value(&a).unwrap();
    assert_eq!(json["object_mass_kg"].as_f64(), Some(a.object_mass_kg));
}

#[test]
fn a_urdf_finger_names_its_own_fields_in_errors() {
    // A tip link the file lacks is the finger's `tip_link`, not the file.
    let over = |o: &str| build(&load("trifinger_peg", &[o.to_string()]).unwrap().scenario);
    let e = match over("hand.fingers.1.tip_link=\"no_such_link\"") {
        Err(e) => e.to_string(),
        Ok(_) => panic!("an unknown tip link was accepted"),
    };
    assert!(e.contains("hand.fingers.1.tip_link") && e.contains("no_such_link"), "{e}");
    // An unreachable contact on a URDF hand: its fix names the remedy such a hand accepts.
    let loaded = load("trifinger_peg", &["object.pose.position.0=1.0".to_string()]).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let a = analyze(&built.model, &built.pose, &built.analysis_options());
    assert!(!a.feasible);
    let r = a.reasons.iter().find(|r| r.field.starts_with("grasp.contacts")).expect("an unreachable contact");
    assert!(r.fix.contains("hand.root_pose"), "{r:?}");
    // A joint limit on a URDF hand names a field such a hand has (the contact), and the file's
    // limits in the fix.
    let loaded = load("trifinger_peg", &["object.pose.position.2=0.5".to_string()]).unwrap();
    let built = build(&loaded.scenario).unwrap();
    let a = analyze(&built.model, &built.pose, &built.analysis_options());
    let r = a.reasons.iter().find(|r| r.message.contains("outside its limits")).expect("a joint limit");
    assert!(r.field.starts_with("grasp.contacts."), "{r:?}");
    assert!(r.fix.contains("<limit>"), "{r:?}");
}
