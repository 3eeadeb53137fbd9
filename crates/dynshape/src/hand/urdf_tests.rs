//! Tests of the URDF loader against the published TriFingerPro and Allegro descriptions: forward
//! kinematics against the TriFingerPro's 217 ground-truth pairs, the folded mass matrix against a
//! composite-rigid-body algorithm run on the unfolded tree, Jacobians against finite differences,
//! and the errors of bad files.

use std::f64::consts::PI;

use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3, Vector6};
use rand::RngExt;

use super::*;
use crate::hand::dynamics::mass_matrix;
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::rotation::{axis_angle, skew};
use crate::testing::rng;

pub(crate) const TRIFINGER: &str = include_str!("../../data/hands/trifingerpro/trifingerpro.urdf");
pub(crate) const ALLEGRO: &str = include_str!("../../data/hands/allegro_right/allegro_hand_description_right.urdf");
const TRIFINGER_DATA: &str = include_str!("../../data/hands/trifingerpro/trifingerpro_kinematics_data.json");

fn finger(name: &str, tip: &str, elbow: ElbowBranch) -> UrdfFingerSpec {
    UrdfFingerSpec {
        name: name.to_string(),
        tip_link: tip.to_string(),
        tip_offset: Vector3::zeros(),
        tip_radius: 0.0,
        elbow,
    }
}

fn hand_spec(root: &str, fingers: Vec<UrdfFingerSpec>) -> UrdfHandSpec {
    UrdfHandSpec {
        root_link: root.to_string(),
        root_position: Vector3::zeros(),
        root_rotation: Matrix3::identity(),
        fingers,
        missing_inertia: MissingInertia::Error,
    }
}

pub(crate) fn trifinger_spec() -> UrdfHandSpec {
    let fingers = ["0", "120", "240"]
        .iter()
        .map(|s| finger(&format!("finger_{s}"), &format!("finger_tip_link_{s}"), ElbowBranch::Negative))
        .collect();
    hand_spec("base_link", fingers)
}

fn allegro_spec() -> UrdfHandSpec {
    let fingers = [3, 7, 11, 15]
        .iter()
        .map(|k| finger(&format!("tip{k}"), &format!("link_{k}_tip"), ElbowBranch::Positive))
        .collect();
    hand_spec("hand_root", fingers)
}

fn load(text: &str, spec: &UrdfHandSpec) -> (UrdfTree, HandModel) {
    let tree = UrdfTree::parse(text, "test.urdf", "hand.urdf").unwrap();
    let hand = tree.hand(spec, "hand.urdf").unwrap();
    (tree, hand)
}

#[test]
fn urdf_rs_reads_both_published_hands_with_their_extra_elements() {
    // The TriFingerPro's <inertia> carries non-standard iyx/izx/izy attributes, the Allegro
    // <transmission> and <dynamics> elements: both must parse, with every count of the MANIFESTs.
    let tri = UrdfTree::parse(TRIFINGER, "trifingerpro.urdf", "hand.urdf").unwrap();
    assert_eq!((tri.links.len(), tri.joints.len()), (23, 22));
    assert_eq!(tri.joints.iter().filter(|j| j.kind == JointKind::Revolute).count(), 9);
    assert!(tri.links.iter().all(|l| l.inertial.is_some()));
    let all = UrdfTree::parse(ALLEGRO, "allegro.urdf", "hand.urdf").unwrap();
    assert_eq!((all.links.len(), all.joints.len()), (22, 21));
    assert_eq!(all.joints.iter().filter(|j| j.kind == JointKind::Revolute).count(), 16);
    // Only the massless root has no <inertial>.
    let without: Vec<&str> = all.links.iter().filter(|l| l.inertial.is_none()).map(|l| l.name.as_str()).collect();
    assert_eq!(without, ["hand_root"]);
    let total: f64 = all.links.iter().filter_map(|l| l.inertial.as_ref()).map(|i| i.mass).sum();
    assert!((total - 0.9549).abs() < 5e-5, "{total}");
}

#[test]
fn trifingerpro_forward_kinematics_matches_the_217_published_pairs() {
    let (_, hand) = load(TRIFINGER, &trifinger_spec());
    let data: serde_json::Value = serde_json::from_str(TRIFINGER_DATA).unwrap();
    let q_all = data["joint_positions"].as_array().unwrap();
    let tips_all = data["tip_positions"].as_array().unwrap();
    assert_eq!((q_all.len(), tips_all.len()), (217, 217));
    for (f, s) in hand.fingers.iter().zip(["0", "120", "240"]) {
        let names: Vec<&str> = f.links.iter().map(|l| l.name.as_str()).collect();
        let expected =
            ["finger_base_to_upper_joint_", "finger_upper_to_middle_joint_", "finger_middle_to_lower_joint_"]
                .map(|n| format!("{n}{s}"));
        assert_eq!(names, expected);
        assert!(f.links.iter().all(|l| l.length == 0.0 && l.effort_limit == Some(1000.0)));
    }
    let mut worst: f64 = 0.0;
    for (q, tips) in q_all.iter().zip(tips_all) {
        let q: Vec<f64> = q.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        for (i, f) in hand.fingers.iter().enumerate() {
            let tip = forward_kinematics(f, &q[3 * i..3 * i + 3]).tip;
            let t = &tips[i];
            let expected = Vector3::new(t[0].as_f64().unwrap(), t[1].as_f64().unwrap(), t[2].as_f64().unwrap());
            worst = worst.max((tip - expected).norm());
        }
    }
    assert!(worst < 1e-12, "worst fingertip error {worst:e} m");
}

/// Poses (rotation, position) of every link of the tree in the root's frame at joint angles
/// `q` (by joint index; fixed joints ignore theirs): forward kinematics on the unfolded tree.
fn tree_poses(tree: &UrdfTree, root: usize, q: &[f64]) -> Vec<Option<(Matrix3<f64>, Vector3<f64>)>> {
    let mut poses = vec![None; tree.links.len()];
    poses[root] = Some((Matrix3::identity(), Vector3::zeros()));
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        let (r, p) = poses[l].unwrap();
        for &j in &tree.child_joints[l] {
            let joint = &tree.joints[j];
            let rj = r * joint.origin_rotation;
            let turn = if joint.kind == JointKind::Fixed { Matrix3::identity() } else { axis_angle(&joint.axis, q[j]) };
            poses[joint.child] = Some((rj * turn, p + r * joint.origin));
            stack.push(joint.child);
        }
    }
    poses
}

/// The joint-space inertia matrix over the moving joints `order` (joint indices) by the
/// composite-rigid-body algorithm on the unfolded tree: 6 x 6 spatial inertias of every link
/// about the root origin, summed over each joint's subtree, `M_ij = S_i^T Ic_i S_j` for `j` on the
/// path to `i`. No folding, no per-finger chain: an independent route to `M_H`.
fn crba(tree: &UrdfTree, root: usize, q: &[f64], order: &[usize]) -> DMatrix<f64> {
    let poses = tree_poses(tree, root, q);
    let spatial = |l: usize| -> Matrix6<f64> {
        let (Some((r, p)), Some(i)) = (poses[l], &tree.links[l].inertial) else {
            return Matrix6::zeros();
        };
        let c = p + r * i.com;
        let cx = skew(&c);
        let rot = r * i.inertia * r.transpose() + cx * cx.transpose() * i.mass;
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rot);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * i.mass));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(cx.transpose() * i.mass));
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * i.mass));
        m
    };
    let subtree = |l: usize| -> Vec<usize> {
        let mut out = vec![];
        let mut stack = vec![l];
        while let Some(k) = stack.pop() {
            out.push(k);
            stack.extend(tree.child_joints[k].iter().map(|&j| tree.joints[j].child));
        }
        out
    };
    let motion = |j: usize| -> Vector6<f64> {
        let joint = &tree.joints[j];
        let (r, p) = poses[joint.child].unwrap();
        // The axis is fixed in both the joint frame and the child frame.
        let z = r * joint.axis.normalize();
        Vector6::new(z.x, z.y, z.z, 0.0, 0.0, 0.0) + {
            let v = p.cross(&z);
            Vector6::new(0.0, 0.0, 0.0, v.x, v.y, v.z)
        }
    };
    let n = order.len();
    let mut m = DMatrix::zeros(n, n);
    for (a, &i) in order.iter().enumerate() {
        let below = subtree(tree.joints[i].child);
        let composite: Matrix6<f64> = below.iter().map(|&l| spatial(l)).sum();
        let si = motion(i);
        for (b, &j) in order.iter().enumerate() {
            // j is an ancestor of i (or i itself) when i's child lies in j's subtree.
            if subtree(tree.joints[j].child).contains(&tree.joints[i].child) {
                let v = (si.transpose() * composite * motion(j))[0];
                m[(a, b)] = v;
                m[(b, a)] = v;
            }
        }
    }
    m
}

fn crba_matches_folded_mass_matrix(text: &str, spec: &UrdfHandSpec, seed: u64) {
    let (tree, hand) = load(text, spec);
    let root = tree.link_index(&spec.root_link).unwrap();
    let order: Vec<usize> = hand
        .fingers
        .iter()
        .flat_map(|f| f.links.iter().map(|l| tree.joints.iter().position(|j| j.name == l.name).unwrap()))
        .collect();
    let mut rng = rng(seed);
    for _ in 0..10 {
        let mut q = vec![0.0; tree.joints.len()];
        let mut folded = DMatrix::zeros(order.len(), order.len());
        let mut k = 0;
        for f in &hand.fingers {
            let qf: Vec<f64> = f.links.iter().map(|l| rng.random_range(l.limits.0..l.limits.1)).collect();
            for (a, v) in qf.iter().enumerate() {
                q[order[k + a]] = *v;
            }
            let mf = mass_matrix(f, &qf);
            folded.view_mut((k, k), (f.dof(), f.dof())).copy_from(&mf);
            k += f.dof();
        }
        let reference = crba(&tree, root, &q, &order);
        let err = (&folded - &reference).amax() / reference.amax();
        assert!(err < 1e-12, "relative mass-matrix difference {err:e}");
        assert!(reference.amax() > 1e-6, "a vacuous comparison");
    }
}

#[test]
fn trifingerpro_mass_matrix_matches_crba_on_the_unfolded_tree() {
    crba_matches_folded_mass_matrix(TRIFINGER, &trifinger_spec(), 1);
}

#[test]
fn allegro_mass_matrix_matches_crba_on_the_unfolded_tree() {
    crba_matches_folded_mass_matrix(ALLEGRO, &allegro_spec(), 2);
}

#[test]
fn crba_route_is_sensitive_to_a_misplaced_inertia() {
    // The check above must be able to fail: moving one folded centre of mass by 1 mm changes M_H
    // far beyond its tolerance.
    let (tree, mut hand) = load(TRIFINGER, &trifinger_spec());
    let root = tree.link_index("base_link").unwrap();
    hand.fingers[0].links[2].com.x += 1e-3;
    let f = &hand.fingers[0];
    let order: Vec<usize> =
        f.links.iter().map(|l| tree.joints.iter().position(|j| j.name == l.name).unwrap()).collect();
    let qf = [0.2, 0.7, -1.4];
    let mut q = vec![0.0; tree.joints.len()];
    for (a, v) in qf.iter().enumerate() {
        q[order[a]] = *v;
    }
    let err = (mass_matrix(f, &qf) - crba(&tree, root, &q, &order)).amax();
    assert!(err > 1e-8, "{err:e}");
}

#[test]
fn loaded_finger_jacobians_match_finite_differences() {
    const H: f64 = 1e-6;
    let mut rng = rng(3);
    for (text, spec) in [(TRIFINGER, trifinger_spec()), (ALLEGRO, allegro_spec())] {
        let (_, hand) = load(text, &spec);
        for f in &hand.fingers {
            for _ in 0..5 {
                let q: Vec<f64> = f.links.iter().map(|l| rng.random_range(l.limits.0..l.limits.1)).collect();
                let jac = tip_jacobian(f, &forward_kinematics(f, &q));
                for i in 0..f.dof() {
                    let at = |h: f64| {
                        let mut qh = q.clone();
                        qh[i] += h;
                        forward_kinematics(f, &qh).tip
                    };
                    let fd = (at(H) - at(-H)) / (2.0 * H);
                    let err = (fd - jac.column(i)).norm();
                    assert!(err < 1e-9, "{} column {i}: {err:e}", f.name);
                }
            }
        }
    }
}

#[test]
fn folding_keeps_every_finger_mass_and_the_tip_sphere_data() {
    // Every TriFingerPro link with mass moves with a finger (the palm links are massless frames),
    // so the folded fingers carry the file's whole mass; the Allegro's fingers carry all but the
    // palm's.
    let (tree, hand) = load(TRIFINGER, &trifinger_spec());
    let file_mass: f64 = tree.links.iter().filter_map(|l| l.inertial.as_ref()).map(|i| i.mass).sum();
    let folded: f64 = hand.fingers.iter().flat_map(|f| &f.links).map(|l| l.mass).sum();
    assert!((file_mass - folded).abs() < 1e-14, "{file_mass} {folded}");
    assert!((folded - 1.8102).abs() < 1e-4);
    let (tree, hand) = load(ALLEGRO, &allegro_spec());
    let palm = tree.links[tree.link_index("palm_link").unwrap()].inertial.as_ref().unwrap().mass;
    let file_mass: f64 = tree.links.iter().filter_map(|l| l.inertial.as_ref()).map(|i| i.mass).sum();
    let folded: f64 = hand.fingers.iter().flat_map(|f| &f.links).map(|l| l.mass).sum();
    assert!((file_mass - palm - folded).abs() < 1e-14);
    assert!(hand.fingers.iter().all(|f| f.dof() == 4));
    // The thumb's fixed tip offset is 0.0423 m along the distal link's z (MANIFEST).
    assert!((hand.fingers[3].tip_offset - Vector3::new(0.0, 0.0, 0.0423)).norm() < 1e-15);
}

#[test]
fn root_pose_moves_the_whole_hand_rigidly() {
    let mut spec = trifinger_spec();
    let (_, hand) = load(TRIFINGER, &spec);
    spec.root_position = Vector3::new(0.1, -0.2, 0.3);
    spec.root_rotation = crate::rotation::from_rpy(&Vector3::new(0.3, -0.2, 1.1));
    let (_, moved) = load(TRIFINGER, &spec);
    let q = [0.3, 0.6, -1.2];
    for (a, b) in hand.fingers.iter().zip(&moved.fingers) {
        let expected = spec.root_position + spec.root_rotation * forward_kinematics(a, &q).tip;
        assert!((forward_kinematics(b, &q).tip - expected).norm() < 1e-15);
        // The mass matrix is invariant under a rigid motion of the base.
        assert!((mass_matrix(a, &q) - mass_matrix(b, &q)).amax() < 1e-15);
    }
}

#[test]
fn tip_offset_is_in_the_tip_link_frame() {
    let mut spec = trifinger_spec();
    spec.fingers[1].tip_offset = Vector3::new(0.0, 0.0, -0.01);
    spec.fingers[1].tip_radius = 0.01;
    let (tree, hand) = load(TRIFINGER, &spec);
    let root = tree.link_index("base_link").unwrap();
    let q_f = [0.1, 0.9, -1.7];
    let mut q = vec![0.0; tree.joints.len()];
    for (l, v) in hand.fingers[1].links.iter().zip(q_f) {
        q[tree.joints.iter().position(|j| j.name == l.name).unwrap()] = v;
    }
    let (r, p) = tree_poses(&tree, root, &q)[tree.link_index("finger_tip_link_120").unwrap()].unwrap();
    let expected = p + r * Vector3::new(0.0, 0.0, -0.01);
    assert!((forward_kinematics(&hand.fingers[1], &q_f).tip - expected).norm() < 1e-15);
    assert_eq!(hand.fingers[1].tip_radius, 0.01);
}

/// A small two-joint chain; `joint2`, `link2` and `extra` are substituted by the tests.
fn small_urdf(joint2: &str, link2: &str, extra: &str) -> String {
    format!(
        r#"<robot name="small">
  <link name="palm"/>
  <link name="a"><inertial><origin xyz="0.02 0 0"/><mass value="0.1"/><inertia ixx="1e-5" iyy="2e-5" izz="2e-5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  {link2}
  <link name="tip"><inertial><mass value="0.01"/><inertia ixx="1e-7" iyy="1e-7" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="a"/><origin xyz="0 0 0.05" rpy="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="0.5" velocity="1"/></joint>
  {joint2}
  <joint name="j3" type="fixed"><parent link="b"/><child link="tip"/><origin xyz="0.04 0 0"/></joint>
  {extra}
</robot>"#
    )
}

const LINK_B: &str = r#"<link name="b"><inertial><origin xyz="0.02 0 0" rpy="0.1 0.2 0.3"/><mass value="0.05"/><inertia ixx="1e-6" iyy="3e-6" izz="3e-6" ixy="1e-7" ixz="0" iyz="0"/></inertial></link>"#;
const JOINT_2: &str = r#"<joint name="j2" type="continuous"><parent link="a"/><child link="b"/><origin xyz="0.04 0 0"/><axis xyz="0 1 0"/></joint>"#;

fn small_spec(tip: &str) -> UrdfHandSpec {
    hand_spec("palm", vec![finger("f", tip, ElbowBranch::Positive)])
}

fn small_error(text: &str, spec: &UrdfHandSpec) -> String {
    match UrdfTree::parse(text, "small.urdf", "hand.urdf") {
        Err(e) => e.to_string(),
        Ok(tree) => tree.hand(spec, "hand.urdf").unwrap_err().to_string(),
    }
}

#[test]
fn small_chain_loads_with_continuous_limits_and_effort() {
    let text = small_urdf(JOINT_2, LINK_B, "");
    let (_, hand) = load(&text, &small_spec("tip"));
    let f = &hand.fingers[0];
    assert_eq!(f.links[0].limits, (-1.0, 1.0));
    assert_eq!(f.links[0].effort_limit, Some(0.5));
    assert_eq!(f.links[1].limits, (-PI, PI));
    assert_eq!(f.links[1].effort_limit, None);
    // The tip link's 10 g is folded into link b at 4 cm.
    assert!((f.links[1].mass - 0.06).abs() < 1e-15);
    let com = (Vector3::new(0.02, 0.0, 0.0) * 0.05 + Vector3::new(0.04, 0.0, 0.0) * 0.01) / 0.06;
    assert!((f.links[1].com - com).norm() < 1e-15);
    assert_eq!(f.tip_offset, Vector3::new(0.04, 0.0, 0.0));
    assert_eq!(f.base_position, Vector3::new(0.0, 0.0, 0.05));
}

#[test]
fn missing_inertia_is_an_error_naming_the_link_unless_opted_out() {
    let text = small_urdf(JOINT_2, r#"<link name="b"/>"#, "");
    let e = small_error(&text, &small_spec("tip"));
    assert!(e.contains("small.urdf") && e.contains("`b`") && e.contains("<inertial>"), "{e}");
    let mut spec = small_spec("tip");
    spec.missing_inertia = MissingInertia::Zero;
    let (_, hand) = load(&text, &spec);
    assert!((hand.fingers[0].links[1].mass - 0.01).abs() < 1e-15);
}

#[test]
fn bad_urdfs_are_errors_naming_the_file_and_the_element() {
    let with = |joint2: &str, link2: &str, extra: &str| small_urdf(joint2, link2, extra);
    let cases: Vec<(String, UrdfHandSpec, &[&str])> = vec![
        (
            with(
                r#"<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1"/><mimic joint="j1"/></joint>"#,
                LINK_B,
                "",
            ),
            small_spec("tip"),
            &["`j2`", "mimic"],
        ),
        (with(JOINT_2, LINK_B, ""), small_spec("nail"), &["`nail`", "not a link"]),
        (with(JOINT_2, LINK_B, ""), hand_spec("wrist", vec![finger("f", "tip", ElbowBranch::Positive)]), &["`wrist`"]),
        (with(JOINT_2, LINK_B, ""), hand_spec("b", vec![finger("f", "a", ElbowBranch::Positive)]), &["`a`", "below"]),
        (
            with(
                r#"<joint name="j2" type="continuous"><parent link="a"/><child link="b"/><origin xyz="nan 0 0"/><axis xyz="0 1 0"/></joint>"#,
                LINK_B,
                "",
            ),
            small_spec("tip"),
            &["`j2`", "non-finite"],
        ),
        (
            with(JOINT_2, &LINK_B.replace(r#"value="0.05""#, r#"value="inf""#), ""),
            small_spec("tip"),
            &["`b`", "non-finite"],
        ),
        (with(JOINT_2, LINK_B, "").replace("</robot>", "<link"), small_spec("tip"), &["XML"]),
        (
            with(JOINT_2, LINK_B, ""),
            hand_spec("palm", vec![finger("f", "tip", ElbowBranch::Positive), finger("g", "b", ElbowBranch::Positive)]),
            &["`f`", "`g`", "share", "`j1`"],
        ),
        (
            with(
                r#"<joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1"/></joint>"#,
                LINK_B,
                "",
            ),
            small_spec("tip"),
            &["`j2`", "prismatic"],
        ),
        (with(JOINT_2, &LINK_B.replace(r#"ixx="1e-6""#, r#"ixx="1e-5""#), ""), small_spec("tip"), &["`b`", "triangle"]),
        (
            with(
                JOINT_2,
                LINK_B,
                r#"<link name="side"/><joint name="js" type="revolute"><parent link="a"/><child link="side"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" velocity="1"/></joint>"#,
            ),
            small_spec("tip"),
            &["`js`", "branches"],
        ),
        (
            with(
                r#"<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/></joint>"#,
                LINK_B,
                "",
            ),
            small_spec("tip"),
            &["`j2`", "limits"],
        ),
        (
            with(JOINT_2, LINK_B, r#"<joint name="jx" type="fixed"><parent link="tip"/><child link="ghost"/></joint>"#),
            small_spec("tip"),
            &["`jx`", "`ghost`"],
        ),
        // urdf-rs's own messages name no element: the element is found and named.
        (
            with(
                r#"<joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1"/></joint>"#,
                LINK_B,
                "",
            ),
            small_spec("tip"),
            &["<joint> element 2 (`j2`)", "not a readable URDF element"],
        ),
        (
            with(JOINT_2, &LINK_B.replace(r#"value="0.05""#, r#"value="heavy""#), ""),
            small_spec("tip"),
            &["<link> element", "(`b`)"],
        ),
    ];
    for (text, spec, needles) in cases {
        let e = small_error(&text, &spec);
        assert!(e.contains("small.urdf") && e.contains("hand.urdf"), "{e}");
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }
}

/// A URDF of one finger: `base` and `n` revolute joints, each child link with `mass` kg; the
/// first joint's `<origin xyz>` and `<axis xyz>` as given.
fn chain_urdf(n: usize, mass: &str, origin: &str, axis: &str) -> String {
    let inertial = format!(
        "<inertial><mass value=\"{mass}\"/><inertia ixx=\"1e-4\" iyy=\"1e-4\" izz=\"1e-4\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial>"
    );
    let mut s = String::from("<robot name=\"r\"><link name=\"base\"/>");
    for k in 0..n {
        let parent = if k == 0 { "base".to_string() } else { format!("l{}", k - 1) };
        let (o, a) = if k == 0 { (origin, axis) } else { ("0 0 0.01", "0 0 1") };
        s += &format!(
            "<link name=\"l{k}\">{inertial}</link><joint name=\"j{k}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"l{k}\"/><origin xyz=\"{o}\"/><axis xyz=\"{a}\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>"
        );
    }
    s + "</robot>"
}

fn parse_error(text: &str) -> String {
    UrdfTree::parse(text, "f.urdf", "hand.urdf").unwrap_err().to_string()
}

#[test]
fn deeply_nested_xml_is_refused_before_parsing() {
    let n = 20_000;
    let text = format!("<robot name=\"r\">{}{}</robot>", "<a>".repeat(n), "</a>".repeat(n));
    let e = parse_error(&text);
    assert!(e.contains("hand.urdf") && e.contains("f.urdf") && e.contains("20001 deep"), "{e}");
    assert_eq!(xml_depth(TRIFINGER), xml_depth(TRIFINGER).min(MAX_URDF_XML_DEPTH));
    assert!(xml_depth(ALLEGRO) <= 8);
    assert_eq!(xml_depth("<a x='>'><!-- <b> --><c/><![CDATA[<d>]]></a>"), 1);
}

#[test]
fn urdf_numbers_are_bounded_naming_the_element() {
    assert!(UrdfTree::parse(&chain_urdf(3, "0.1", "0 0 0", "0 0 1"), "f.urdf", "hand.urdf").is_ok());
    let e = parse_error(&chain_urdf(3, "1e300", "0 0 0", "0 0 1"));
    assert!(e.contains("link `l0`: <inertial><mass> 1e300 kg"), "{e}");
    let e = parse_error(&chain_urdf(3, "0.1", "0 1e155 0", "0 0 1"));
    assert!(e.contains("joint `j0`: <origin> xyz 1e155 m"), "{e}");
    // A huge or tiny axis is a direction: normalised without overflow or underflow.
    for axis in ["0 1e160 0", "0 1e-170 0"] {
        let tree = UrdfTree::parse(&chain_urdf(3, "0.1", "0 0 0", axis), "f.urdf", "hand.urdf").unwrap();
        assert!((tree.joints[0].axis - Vector3::y()).norm() < 1e-15, "{axis}");
    }
}

#[test]
fn a_finger_has_at_most_the_joint_limit() {
    let spec = hand_spec("base", vec![finger("f", "l19", ElbowBranch::Positive)]);
    let tree = UrdfTree::parse(&chain_urdf(20, "0.1", "0 0 0", "0 0 1"), "f.urdf", "hand.urdf").unwrap();
    let e = tree.hand(&spec, "hand.urdf").unwrap_err().to_string();
    assert!(e.contains("finger `f`: 20 moving joints") && e.contains("past the limit 16"), "{e}");
}
