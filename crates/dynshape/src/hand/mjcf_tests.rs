//! Tests of the MJCF reader: the LEAP hand against MuJoCo's own mass matrix and fingertip
//! positions, orientations written several ways, default classes, the refusals, and an MJCF
//! finger against the same finger written as a URDF.

use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::RngExt;

use super::*;
use crate::hand::ElbowBranch;
use crate::hand::dynamics::mass_matrix;
use crate::hand::kinematics::forward_kinematics;
use crate::hand::urdf::UrdfFingerSpec;
use crate::testing::rng;

const LEAP: &str = include_str!("../../data/hands/leap_hand_right/right_hand.xml");
const LEAP_REFERENCE: &str = include_str!("../../data/hands/leap_hand_right/mujoco_reference.json");

fn spec(root: &str, tips: &[&str]) -> UrdfHandSpec {
    UrdfHandSpec {
        root_link: root.to_string(),
        root_position: Vector3::zeros(),
        root_rotation: Matrix3::identity(),
        fingers: tips
            .iter()
            .map(|t| UrdfFingerSpec {
                name: t.to_string(),
                tip_link: t.to_string(),
                tip_offset: Vector3::zeros(),
                tip_radius: 0.0,
                elbow: ElbowBranch::Positive,
            })
            .collect(),
        missing_inertia: MissingInertia::Error,
    }
}

fn parse(text: &str) -> Result<MjcfTree, Error> {
    MjcfTree::parse(text, "test.xml", "hand.mjcf")
}

fn hand_of(text: &str, root: &str, tips: &[&str]) -> Result<HandModel, Error> {
    parse(text)?.hand(&spec(root, tips), "hand.mjcf")
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The largest relative difference of `ours` against `reference`, entry by entry (exact zeros
/// of the reference must be exact zeros of ours).
fn max_relative(ours: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(ours.len(), reference.len());
    ours.iter()
        .zip(reference)
        .map(|(a, b)| if *b == 0.0 { if *a == 0.0 { 0.0 } else { f64::INFINITY } } else { ((a - b) / b).abs() })
        .fold(0.0, f64::max)
}

#[test]
fn leap_hand_mass_matrix_and_fingertips_equal_mujoco() {
    let reference: serde_json::Value = serde_json::from_str(LEAP_REFERENCE).unwrap();
    let tips = ["if_ds", "mf_ds", "rf_ds", "th_ds"];
    // The reference's frame is MuJoCo's world: the root is the world body.
    let hand = hand_of(LEAP, "world", &tips).unwrap();
    let order: Vec<String> = hand.fingers.iter().flat_map(|f| f.links.iter().map(|l| l.name.clone())).collect();
    let joint_order: Vec<String> =
        reference["joint_order"].as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_string()).collect();
    assert_eq!(order, joint_order);
    let total: f64 = hand.fingers.iter().flat_map(|f| f.links.iter().map(|l| l.mass)).sum();
    // The palm (0.237 kg) is fixed and not part of the fingers.
    assert!((total + 0.237 - reference["total_mass"].as_f64().unwrap()).abs() < 1e-12, "{total}");
    for config in ["qpos_zero", "qpos_mid_range"] {
        let r = &reference["configurations"][config];
        let qpos = numbers(&r["qpos"]);
        let n = qpos.len();
        let mut m = DMatrix::zeros(n, n);
        let mut start = 0;
        let (mut tip_ours, mut tip_ref) = (Vec::new(), Vec::new());
        for (f, tip) in hand.fingers.iter().zip(tips) {
            let q = &qpos[start..start + f.dof()];
            m.view_mut((start, start), (f.dof(), f.dof())).copy_from(&mass_matrix(f, q));
            tip_ours.extend(forward_kinematics(f, q).tip.iter().copied());
            tip_ref.extend(numbers(&r["fingertip_body_origin_world"][tip]));
            start += f.dof();
        }
        let full: Vec<f64> = r["fullM"].as_array().unwrap().iter().flat_map(numbers).collect();
        let ours: Vec<f64> = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| m[(i, j)]).collect();
        let rel_m = max_relative(&ours, &full);
        let rel_tip = max_relative(&tip_ours, &tip_ref);
        eprintln!("{config}: max relative difference M {rel_m:.2e}, fingertips {rel_tip:.2e}");
        assert!(rel_m <= 1e-10, "{config}: M differs from MuJoCo's by {rel_m:e} relative");
        assert!(rel_tip <= 1e-10, "{config}: fingertips differ from MuJoCo's by {rel_tip:e} relative");
    }
}

#[test]
fn leap_hand_needs_none_of_its_absent_meshes() {
    // Every mesh geom of the file is either visual (no mass, no contact) or a fingertip with an
    // explicit inertial on its body: parsing names the files but reads none.
    let tree = parse(LEAP).unwrap();
    let meshes: Vec<&str> = tree
        .tree
        .links
        .iter()
        .flat_map(|l| l.collisions.iter())
        .filter_map(|c| match &c.geometry {
            UrdfGeometry::Mesh(f) => Some(f.as_str()),
            _ => None,
        })
        .collect();
    // Only the four tip meshes collide; the visual ones (contype = conaffinity = 0) do not.
    assert_eq!(meshes.len(), 4, "{meshes:?}");
    assert!(meshes.iter().all(|m| m.ends_with("tip.obj")), "{meshes:?}");
    assert!(tree.tree.links.iter().all(|l| l.name == "world" || l.inertial.is_some()));
}

fn one_body(attrs: &str, compiler: &str) -> Matrix3<f64> {
    let text = format!(
        "<mujoco><compiler {compiler}/><worldbody><body name=\"b\" {attrs}><inertial pos=\"0 0 0\" mass=\"1\" diaginertia=\"1 1 1\"/></body></worldbody></mujoco>"
    );
    let tree = parse(&text).unwrap();
    let j = tree.tree.parent_joint[tree.tree.link_index("b").unwrap()].unwrap();
    tree.tree.joints[j].origin_rotation
}

#[test]
fn one_rotation_written_as_quat_euler_axisangle_xyaxes_and_zaxis() {
    // 90 deg about z then (moving axes) 90 deg about the new x: the frame's columns are
    // x' = (0, 1, 0), y' = (0, 0, 1), z' = (1, 0, 0).
    let expected = Matrix3::from_columns(&[Vector3::y(), Vector3::z(), Vector3::x()]);
    let ways = [
        ("quat=\"0.5 0.5 0.5 0.5\"", ""),
        ("quat=\"1 1 1 1\"", ""), // normalised as MuJoCo does
        ("euler=\"90 90 0\"", "eulerseq=\"zxy\""),
        ("euler=\"1.5707963267948966 1.5707963267948966 0\"", "angle=\"radian\" eulerseq=\"zxy\""),
        // Fixed axes: the same turns in the other order.
        ("euler=\"90 90 0\"", "eulerseq=\"XZY\""),
        ("axisangle=\"1 1 1 120\"", ""),
        ("axisangle=\"1 1 1 2.0943951023931953\"", "angle=\"radian\""),
        ("xyaxes=\"0 1 0 0 0 1\"", ""),
        ("xyaxes=\"0 2 0 0 1 1\"", ""), // y is orthogonalised against x
    ];
    for (attrs, compiler) in ways {
        let r = one_body(attrs, compiler);
        assert!((r - expected).norm() < 1e-15, "{attrs} {compiler}: {r}");
    }
    // zaxis: the shortest arc from z.
    let r = one_body("zaxis=\"1 0 0\"", "");
    assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-15 && (r * Vector3::y() - Vector3::y()).norm() < 1e-15);
    // Euler "XYZ" (fixed axes) is URDF's rpy.
    let rpy = Vector3::new(0.3, -0.7, 1.1);
    let r = one_body(&format!("euler=\"{} {} {}\"", rpy.x, rpy.y, rpy.z), "angle=\"radian\" eulerseq=\"XYZ\"");
    assert!((r - crate::rotation::from_rpy(&rpy)).norm() < 1e-15);
    // The default sequence "xyz" on moving axes: Rx Ry Rz.
    let r = one_body("euler=\"0.3 -0.7 1.1\"", "angle=\"radian\"");
    let (rx, ry, rz) = (
        crate::rotation::axis_angle(&Vector3::x(), 0.3),
        crate::rotation::axis_angle(&Vector3::y(), -0.7),
        crate::rotation::axis_angle(&Vector3::z(), 1.1),
    );
    assert!((r - rx * ry * rz).norm() < 1e-15);
    // Two orientations at once are refused.
    let e = parse("<mujoco><worldbody><body name=\"b\" quat=\"1 0 0 0\" euler=\"0 0 0\"/></worldbody></mujoco>")
        .unwrap_err()
        .to_string();
    assert!(e.contains("body `b`") && e.contains("more than one orientation"), "{e}");
}

const CLASSES: &str = r#"<mujoco>
  <compiler angle="radian"/>
  <default>
    <joint axis="0 1 0" range="-1 1"/>
    <default class="finger">
      <joint range="-0.5 2"/>
      <default class="tipjoint">
        <joint axis="1 0 0"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="palm">
      <body name="a" childclass="finger">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="ja"/>
        <body name="b" pos="0.05 0 0">
          <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
          <joint name="jb" class="tipjoint"/>
          <body name="c" pos="0.05 0 0" childclass="main">
            <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
            <joint name="jc"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"#;

#[test]
fn default_classes_nest_and_childclass_is_inherited() {
    let hand = hand_of(CLASSES, "palm", &["c"]).unwrap();
    let links = &hand.fingers[0].links;
    // ja: childclass "finger": its range, the root class's axis.
    assert_eq!((links[0].joint_axis, links[0].limits), (Vector3::y(), (-0.5, 2.0)));
    // jb: class "tipjoint" inherits "finger"'s range and overrides the axis.
    assert_eq!((links[1].joint_axis, links[1].limits), (Vector3::x(), (-0.5, 2.0)));
    // jc: its body's childclass "main" is the root class.
    assert_eq!((links[2].joint_axis, links[2].limits), (Vector3::y(), (-1.0, 1.0)));
    let e = hand_of(&CLASSES.replace("name=\"jb\" class=\"tipjoint\"", "name=\"jb\" class=\"nope\""), "palm", &["c"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint `jb`") && e.contains("class `nope`"), "{e}");
}

#[test]
fn degrees_are_the_default_angle_unit_and_ranges_follow_it() {
    let text = CLASSES.replace("<compiler angle=\"radian\"/>", "");
    let hand = hand_of(&text, "palm", &["c"]).unwrap();
    let deg = PI / 180.0;
    assert!((hand.fingers[0].links[0].limits.1 - 2.0 * deg).abs() < 1e-15);
    // No range and autolimits: an unlimited (continuous) hinge.
    let text = CLASSES.replace("<joint axis=\"0 1 0\" range=\"-1 1\"/>", "<joint axis=\"0 1 0\"/>");
    let hand = hand_of(&text, "palm", &["c"]).unwrap();
    assert_eq!(hand.fingers[0].links[2].limits, (-PI, PI));
}

/// A body with a hinge whose anchor is off the body origin turns about that anchor.
#[test]
fn a_joint_turns_its_body_about_the_joint_position() {
    let text = r#"<mujoco><compiler angle="radian"/><worldbody>
      <body name="b" pos="0.1 0.2 0.3" quat="0.9 0.1 -0.3 0.2">
        <inertial pos="0.01 0 0" mass="0.2" diaginertia="1e-4 2e-4 3e-4"/>
        <joint name="j" pos="0.02 -0.01 0.03" axis="0 1 1" range="-2 2"/>
      </body></worldbody></mujoco>"#;
    let hand = hand_of(text, "world", &["b"]).unwrap();
    let f = &hand.fingers[0];
    let r0 = super::quat_matrix(&[0.9, 0.1, -0.3, 0.2]).unwrap();
    let (p0, anchor) = (Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.02, -0.01, 0.03));
    for q in [0.0, 0.7, -1.3] {
        let turn = crate::rotation::axis_angle(&Vector3::new(0.0, 1.0, 1.0).normalize(), q);
        // MuJoCo's kinematics: the anchor stays, the body origin swings about it.
        let expected = p0 + r0 * (anchor - turn * anchor);
        let tip = forward_kinematics(f, &[q]).tip;
        assert!((tip - expected).norm() < 1e-15, "q {q}: {tip} vs {expected}");
    }
}

#[test]
fn a_body_without_inertial_takes_its_geoms_mass_properties() {
    let text = r#"<mujoco><worldbody><body name="b">
        <joint name="j" range="-90 90"/>
        <geom type="box" size="0.01 0.02 0.03" pos="0.05 0 0" density="2000"/>
        <geom type="sphere" size="0.01" pos="0 0 0.1" mass="0.3"/>
        <geom type="mesh" mesh="skin" density="0"/>
      </body></worldbody></mujoco>"#;
    let link = &hand_of(text, "world", &["b"]).unwrap().fingers[0].links[0];
    let box_mass = 2000.0 * 0.02 * 0.04 * 0.06;
    assert!((link.mass - (box_mass + 0.3)).abs() < 1e-15);
    let com = (Vector3::new(0.05, 0.0, 0.0) * box_mass + Vector3::new(0.0, 0.0, 0.1) * 0.3) / link.mass;
    assert!((link.com - com).norm() < 1e-15);
    // Izz: the box's m (a^2 + b^2) / 3 (half edges) plus the sphere's 2/5 m r^2, moved.
    let izz = box_mass * (0.01f64.powi(2) + 0.02f64.powi(2)) / 3.0
        + 0.4 * 0.3 * 0.01f64.powi(2)
        + box_mass * (0.05 - com.x).powi(2)
        + 0.3 * com.x.powi(2);
    assert!((link.inertia[(2, 2)] - izz).abs() < 1e-15 * izz.max(1.0) + 1e-18, "{}", link.inertia);
}

#[test]
fn out_of_scope_models_are_refused_naming_the_element() {
    let finger = |joint: &str, body_extra: &str| {
        format!(
            r#"<mujoco><worldbody><body name="palm"><body name="b">{body_extra}
                <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>{joint}
            </body></body></worldbody>
            <tendon><fixed name="couple"><joint joint="j" coef="1"/></fixed></tendon>
            <equality><joint name="same" joint1="j" joint2="k"/></equality></mujoco>"#
        )
    };
    let cases: Vec<(String, Vec<&str>)> = vec![
        (finger("<joint name=\"j\"/>", ""), vec!["<tendon> <fixed> `couple`", "tendons are not supported"]),
        (
            finger("<joint name=\"j\"/>", "")
                .replace("<tendon><fixed name=\"couple\"><joint joint=\"j\" coef=\"1\"/></fixed></tendon>", ""),
            vec!["<equality> <joint> `same`", "equality constraints"],
        ),
        (
            finger("<joint name=\"s\" type=\"slide\" range=\"0 0.1\"/>", "")
                .replace("<tendon>", "<!--")
                .replace("</equality>", "-->"),
            vec!["body `b` has slide joint `s`"],
        ),
        (
            finger("<joint name=\"j\" type=\"ball\"/>", "").replace("<tendon>", "<!--").replace("</equality>", "-->"),
            vec!["body `b` has ball joint `j`"],
        ),
        (
            finger("<joint name=\"j\" armature=\"0.01\"/>", "")
                .replace("<tendon>", "<!--")
                .replace("</equality>", "-->"),
            vec!["joint `j` has armature 0.01"],
        ),
        (
            finger("<joint name=\"j\"/><frame pos=\"0 0 1\"/>", "")
                .replace("<tendon>", "<!--")
                .replace("</equality>", "-->"),
            vec!["body `b`: <frame> is not supported"],
        ),
    ];
    for (text, words) in cases {
        let e = hand_of(&text, "palm", &["b"]).unwrap_err().to_string();
        for w in words {
            assert!(e.contains(w) && e.contains("test.xml") && e.contains("hand.mjcf"), "{w}: {e}");
        }
    }
    // No inertial and no geom with mass.
    let text = r#"<mujoco><worldbody><body name="palm"><body name="b"><joint name="j"/>
        <geom type="box" size="0.01 0.01 0.01" density="0"/></body></body></worldbody></mujoco>"#;
    let e = hand_of(text, "palm", &["b"]).unwrap_err().to_string();
    assert!(e.contains("body `b`") && e.contains("no <inertial> and no geom with mass"), "{e}");
    // An inertia that would come from a mesh, which is not read.
    let text = r#"<mujoco><asset><mesh name="shell" file="shell.stl"/></asset><worldbody><body name="palm">
        <body name="b"><joint name="j"/><geom name="skin" type="mesh" mesh="shell"/></body></body></worldbody></mujoco>"#;
    let e = hand_of(text, "palm", &["b"]).unwrap_err().to_string();
    assert!(e.contains("body `b`") && e.contains("mesh geom `skin`"), "{e}");
    // ... but a palm body with such an inertia is fine: it does not move.
    let ok = text.replace("<body name=\"palm\">", "<body name=\"palm\"><geom type=\"mesh\" mesh=\"shell\"/>");
    assert!(parse(&ok).is_ok());
    // Deep nesting: an error, not a stack overflow.
    let deep = format!(
        "<mujoco><worldbody>{}{}</worldbody></mujoco>",
        "<body>".repeat(10 * MAX_XML_DEPTH),
        "</body>".repeat(10 * MAX_XML_DEPTH)
    );
    let e = parse(&deep).unwrap_err().to_string();
    assert!(e.contains("nested more than") && e.contains("<body>"), "{e}");
    for bad in ["<mujoco><worldbody></mujoco>", "<robot/>", "", "<mujoco><include file=\"x.xml\"/></mujoco>"] {
        assert!(parse(bad).is_err(), "{bad}");
    }
}

const URDF_FINGER: &str = r#"<robot name="one">
  <link name="palm"/>
  <link name="l1"><inertial><origin xyz="0.01 0.002 0.02"/><mass value="0.05"/>
    <inertia ixx="1e-5" ixy="1e-7" ixz="-2e-7" iyy="2e-5" iyz="3e-7" izz="1.5e-5"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.02 0 -0.003" rpy="0.2 -0.4 0.9"/><mass value="0.03"/>
    <inertia ixx="4e-6" ixy="0" ixz="0" iyy="5e-6" iyz="0" izz="3e-6"/></inertial></link>
  <link name="nail"><inertial><origin xyz="0 0 0"/><mass value="0.01"/>
    <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/>
    <origin xyz="0 0.01 0.02" rpy="0.3 -0.2 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1.5" effort="0" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0" rpy="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="2" effort="0" velocity="1"/></joint>
  <joint name="jt" type="fixed"><parent link="l2"/><child link="nail"/><origin xyz="0.04 0 0.001"/></joint>
</robot>"#;

const MJCF_FINGER: &str = r#"<mujoco><compiler angle="radian" eulerseq="XYZ"/><worldbody>
  <body name="palm">
    <body name="l1" pos="0 0.01 0.02" euler="0.3 -0.2 0.1">
      <joint name="j1" axis="0 0 1" range="-1 1.5"/>
      <inertial pos="0.01 0.002 0.02" mass="0.05" fullinertia="1e-5 2e-5 1.5e-5 1e-7 -2e-7 3e-7"/>
      <body name="l2" pos="0.05 0 0" euler="0 0 0.2">
        <joint name="j2" axis="0 1 0" range="-0.5 2"/>
        <inertial pos="0.02 0 -0.003" euler="0.2 -0.4 0.9" mass="0.03" diaginertia="4e-6 5e-6 3e-6"/>
        <body name="nail" pos="0.04 0 0.001">
          <inertial pos="0 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
        </body>
      </body>
    </body>
  </body></worldbody></mujoco>"#;

#[test]
fn an_mjcf_finger_equals_the_same_urdf_finger() {
    let urdf = UrdfTree::parse(URDF_FINGER, "one.urdf", "hand.urdf").unwrap();
    let a = urdf.hand(&spec("palm", &["nail"]), "hand.urdf").unwrap();
    let b = hand_of(MJCF_FINGER, "palm", &["nail"]).unwrap();
    let (fa, fb) = (&a.fingers[0], &b.fingers[0]);
    assert_eq!(fa.dof(), fb.dof());
    for (la, lb) in fa.links.iter().zip(&fb.links) {
        assert_eq!(la.name, lb.name);
        assert_eq!(la.limits, lb.limits);
        assert!((la.mass - lb.mass).abs() < 1e-15);
        assert!((la.com - lb.com).norm() < 1e-15);
        assert!((la.inertia - lb.inertia).norm() < 1e-18, "{} vs {}", la.inertia, lb.inertia);
    }
    let mut r = rng(7);
    for _ in 0..5 {
        let q: Vec<f64> = fa.links.iter().map(|l| r.random_range(l.limits.0..l.limits.1)).collect();
        let (ka, kb) = (forward_kinematics(fa, &q), forward_kinematics(fb, &q));
        assert!((ka.tip - kb.tip).norm() < 1e-15);
        assert!((mass_matrix(fa, &q) - mass_matrix(fb, &q)).norm() < 1e-18);
    }
}
