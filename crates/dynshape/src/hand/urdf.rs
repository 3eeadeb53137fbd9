//! Hands from URDF files: the kinematic tree of a robot description folded into finger chains.
//!
//! [`UrdfTree::parse`] reads the XML (with `urdf-rs`) into a validated tree: every number finite,
//! every joint's parent and child an existing link, at most one parent per link and no cycle.
//! [`UrdfTree::hand`] then builds a [`HandModel`] from a root link (the hand frame, placed by a
//! given pose) and, per finger, a tip link:
//!
//! - the chain root -> tip is found by walking up from the tip; only `revolute`, `continuous` and
//!   `fixed` joints may lie on it (prismatic, floating, planar and spherical joints are refused, and
//!   so are `<mimic>` joints: a coupling is not a finger joint of its own);
//! - fixed joints are folded: the transforms before the first moving joint into the finger's base
//!   frame, those between two moving joints into the next one's `origin`/`origin_rotation`, those
//!   after the last one (and the fingertip's point offset in the tip link) into `tip_offset`;
//! - every link rigidly attached to a moving link (its fixed descendants, on the chain or off it:
//!   the tip link, visual helper frames) is folded into that moving link's mass, centre of mass and
//!   full inertia tensor (parallel-axis theorem, rotated into the moving link's frame);
//! - links rigidly attached to the root (through fixed joints only) are the palm: fixed, their
//!   inertia plays no part, and they are ignored. Moving joints hanging off the palm that no finger
//!   uses (an unused finger) are ignored too; a moving joint branching off a finger link is refused.
//!
//! Frames (URDF's): joint `j`'s frame is the parent link's frame moved by `<origin xyz rpy>` (rpy:
//! `Rz(yaw) Ry(pitch) Rx(roll)`, rad; xyz, m); the child link's frame is the joint frame turned by
//! `q` about `<axis>` (unit, joint frame). Inertia: `<inertial><origin>` places the centre of mass
//! and the axes of `<inertia>` (kg m^2, about the centre of mass; `ixy = -∫ x y dm`) in the link
//! frame. These match the frame convention of [`crate::hand`] with every link's `length = 0`.
//!
//! Joint limits: a revolute joint's `<limit lower upper>` (rad, lower < upper); a continuous joint
//! gets `[-pi, pi]`, which admits every angle the inverse kinematics returns (wrapped to
//! `(-pi, pi]`). `<limit effort>` (N m) becomes [`LinkModel::effort_limit`]; an effort of 0 (what a
//! missing attribute reads as) or infinity is "not given" (`None`).
//!
//! A link on a finger without `<inertial>` is an error naming it, unless the caller opts into
//! [`MissingInertia::Zero`] (massless, documented in the scenario). Inertias of the links used are
//! checked as every scenario inertia is ([`crate::linalg::inertia_tensor`]: symmetric
//! positive semi-definite, triangle inequality).

use std::collections::BTreeMap;
use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, num};
use crate::hand::collision::{
    CollisionOptions, CollisionPrimitive, FingerCollision, HandCollisionGeometry, LinkCollision, LinkGeometrySource,
    segment_capsule,
};
use crate::hand::{ElbowBranch, FingerModel, HandModel, LinkModel};
use crate::rotation::from_rpy;

/// What to do with a finger link that has no `<inertial>` element.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingInertia {
    /// Refuse the URDF, naming the link (default): a silent zero mass would change `M_H`.
    #[default]
    Error,
    /// Take the link as massless (mass 0, zero inertia): for helper frames written without one.
    Zero,
}

/// The kind of a URDF joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis within position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// No motion: the child is rigidly attached to the parent.
    Fixed,
    /// Translation along the axis (not supported on a finger).
    Prismatic,
    /// Six free degrees of freedom (not supported on a finger).
    Floating,
    /// Planar motion (not supported on a finger).
    Planar,
    /// Ball joint (not supported on a finger).
    Spherical,
}

impl JointKind {
    fn urdf_name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Fixed => "fixed",
            JointKind::Prismatic => "prismatic",
            JointKind::Floating => "floating",
            JointKind::Planar => "planar",
            JointKind::Spherical => "spherical",
        }
    }
}

/// The mass properties of one URDF link, in its own frame.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfInertial {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass in the link frame's axes (the `<inertia>` entries
    /// rotated by `<inertial><origin rpy>`), kg m^2.
    pub inertia: Matrix3<f64>,
}

/// One link of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfLink {
    /// The link's name.
    pub name: String,
    /// Its `<inertial>`; `None` when the file has none.
    pub inertial: Option<UrdfInertial>,
    /// Its `<collision>` elements, in file order.
    pub collisions: Vec<UrdfCollision>,
}

/// The geometry of a URDF `<collision>` element, in its own frame, m.
#[derive(Debug, Clone, PartialEq)]
pub enum UrdfGeometry {
    /// `<box size>` as half edge lengths.
    Box(Vector3<f64>),
    /// `<cylinder radius length>` along the element's z axis.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length along z, m.
        length: f64,
    },
    /// `<capsule radius length>`: a cylinder of `length` along z with hemispherical caps.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of the cylindrical part along z, m.
        length: f64,
    },
    /// `<sphere radius>`.
    Sphere(f64),
    /// `<mesh filename>` (not read: the mesh files are not among the assets).
    Mesh(String),
}

/// One `<collision>` element of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfCollision {
    /// `<origin xyz>`: the element's frame in the link frame, m.
    pub origin: Vector3<f64>,
    /// `<origin rpy>` as a rotation.
    pub rotation: Matrix3<f64>,
    /// The geometry.
    pub geometry: UrdfGeometry,
}

/// One joint of the tree (links by index into [`UrdfTree::links`]).
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    /// The joint's name.
    pub name: String,
    /// Its type.
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// `<origin xyz>`: the joint frame's position in the parent link frame, m.
    pub origin: Vector3<f64>,
    /// `<origin rpy>` as a rotation: the joint frame's orientation in the parent link frame.
    pub origin_rotation: Matrix3<f64>,
    /// `<axis xyz>` as a unit vector (joint frame; URDF's default `1 0 0`; zero for a fixed joint
    /// written with a zero axis).
    pub axis: Vector3<f64>,
    /// `<limit lower upper>`, rad (m for prismatic).
    pub limits: (f64, f64),
    /// `<limit effort>`, N m; `None` when 0, missing or infinite.
    pub effort: Option<f64>,
    /// The joint named by `<mimic joint>`, if any.
    pub mimic: Option<String>,
}

/// A parsed, validated URDF kinematic tree.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfTree {
    /// How the file is named in messages.
    pub file: String,
    /// The links, in file order.
    pub links: Vec<UrdfLink>,
    /// The joints, in file order.
    pub joints: Vec<UrdfJoint>,
    /// Per link: the joint whose child it is (`None` for a tree root).
    pub parent_joint: Vec<Option<usize>>,
    /// Per link: the joints whose parent it is, in file order.
    pub child_joints: Vec<Vec<usize>>,
}

/// One finger to cut out of a URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfFingerSpec {
    /// A name for reports.
    pub name: String,
    /// The link that carries the fingertip.
    pub tip_link: String,
    /// The fingertip point in the tip link's frame, m (the sphere centre for a round tip).
    pub tip_offset: Vector3<f64>,
    /// Fingertip sphere radius, m (0: a point tip).
    pub tip_radius: f64,
    /// Inverse-kinematics branch (the sign of the last joint's angle).
    pub elbow: ElbowBranch,
}

/// How to make a hand of a URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfHandSpec {
    /// The link whose frame is placed at `root_position`/`root_rotation` in the hand frame.
    pub root_link: String,
    /// Position of the root link's frame in the hand frame, m.
    pub root_position: Vector3<f64>,
    /// Orientation of the root link's frame in the hand frame.
    pub root_rotation: Matrix3<f64>,
    /// The fingers, in contact order.
    pub fingers: Vec<UrdfFingerSpec>,
    /// What a finger link without `<inertial>` means.
    pub missing_inertia: MissingInertia,
}

/// A rigid transform `(rotation, translation)`: `x_parent = R x_child + p`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    rotation: Matrix3<f64>,
    position: Vector3<f64>,
}

impl Pose {
    fn identity() -> Self {
        Pose { rotation: Matrix3::identity(), position: Vector3::zeros() }
    }

    /// `self * other`: `other` expressed in `self`'s child frame.
    fn then(&self, rotation: &Matrix3<f64>, position: &Vector3<f64>) -> Self {
        Pose { rotation: self.rotation * rotation, position: self.position + self.rotation * position }
    }
}

/// The deepest nesting of XML elements a URDF may have (a URDF needs about 5: `<robot>`, `<link>`,
/// `<collision>`, `<geometry>`, `<mesh>`). Checked before the file is parsed, by a scan that does
/// not recurse.
pub const MAX_URDF_XML_DEPTH: usize = 64;

/// The deepest nesting of elements in XML text, by a linear, non-recursive scan of its tags
/// (comments, processing instructions, CDATA sections and declarations skipped; quoted attribute
/// values may hold `>`). Malformed text gives some depth; the parser then reports the error.
pub fn xml_depth(text: &str) -> usize {
    let b = text.as_bytes();
    let (mut i, mut depth, mut deepest) = (0, 0usize, 0usize);
    let skip_to = |from: usize, end: &[u8]| {
        b[from..].windows(end.len()).position(|w| w == end).map_or(b.len(), |p| from + p + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = skip_to(i + 2, b">");
        } else {
            let closing = rest.get(1) == Some(&b'/');
            // The end of the tag, past quoted attribute values.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'>') => break,
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    _ => {}
                }
                j += 1;
            }
            let self_closing = j > i + 1 && b[j - 1] == b'/' && quote.is_none();
            if closing {
                depth = depth.saturating_sub(1);
            } else if !self_closing {
                depth += 1;
                deepest = deepest.max(depth);
            }
            i = j + 1;
        }
    }
    deepest
}

/// A library's error message without the file content it may quote: cut before the first
/// bracket or quote, at most [`crate::error::EXCERPT_CHARS`] characters.
fn library_message(message: &str) -> String {
    let cut = message.find(['[', '"', '\'', '`', '(', '\n']).unwrap_or(message.len());
    let kept: String = message[..cut].chars().filter(|c| c.is_ascii_graphic() || *c == ' ').take(60).collect();
    let kept = kept.trim_end_matches([' ', ':', ',']).to_string();
    if kept.is_empty() { "the parser's error quotes the file".to_string() } else { kept }
}

/// The first `<link>` or `<joint>` of a URDF that urdf-rs cannot read on its own (its library
/// messages name no element): `("the 3rd <joint> element (`j2`)", the library's reason)`.
fn unreadable_element(root: &xml::Element) -> Option<(String, String)> {
    for tag in ["link", "joint"] {
        for (k, element) in root.get_children(tag, None).enumerate() {
            let alone = format!("<robot name=\"probe\">{element}</robot>");
            if let Err(e) = urdf_rs::read_from_string(&alone) {
                let name =
                    element.get_attribute("name", None).map(quoted_name).unwrap_or_else(|| "no name".to_string());
                return Some((format!("<{tag}> element {} ({name})", k + 1), library_message(&e.to_string())));
            }
        }
    }
    None
}

/// A name from the file for a message: backquoted, printable ASCII only, at most 60 characters.
fn quoted_name(name: &str) -> String {
    let kept: String = name.chars().filter(|c| c.is_ascii_graphic()).take(60).collect();
    format!("`{kept}`")
}

/// The most joints (fixed ones included) between a URDF hand's root link and a finger's tip link.
pub const MAX_URDF_FINGER_CHAIN: usize = 256;

/// The largest URDF `<origin xyz>` coordinate accepted, m, in size (the bound of every position
/// in a scenario).
pub const MAX_URDF_LENGTH_M: f64 = 10.0;
/// The largest URDF `<origin rpy>` angle accepted, rad, in size.
pub const MAX_URDF_ANGLE_RAD: f64 = 1e3;
/// The largest URDF link `<mass>` accepted, kg (the bound of every mass in a scenario).
pub const MAX_URDF_MASS_KG: f64 = 1e4;
/// The largest URDF `<inertia>` entry accepted, kg m^2, in size.
pub const MAX_URDF_INERTIA_KG_M2: f64 = 1e4;

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl UrdfTree {
    /// Parses URDF text; `file` names it in messages and `field` is the scenario field that named
    /// it (e.g. `hand.urdf`).
    ///
    /// # Errors
    /// Malformed XML or URDF, a non-finite number, a duplicate link or joint name, a joint naming
    /// an unknown link, a link with two parents, a cycle, a moving joint with a zero axis: each an
    /// [`Error::InvalidField`] naming `field`, the file and the element.
    pub fn parse(text: &str, file: &str, field: &str) -> Result<UrdfTree, Error> {
        let bad = |reason: String, fix: &str| Error::invalid(field, format!("{file}: {reason}"), fix);
        let check_origin = |xyz: &[f64; 3], rpy: &[f64; 3], what: &str| -> Result<(), Error> {
            if let Some(v) = xyz.iter().find(|v| v.abs() > MAX_URDF_LENGTH_M) {
                return Err(bad(
                    format!("{what} xyz {} m is past {} m in size", num(*v), num(MAX_URDF_LENGTH_M)),
                    "give positions in m, within 10 m",
                ));
            }
            if let Some(v) = rpy.iter().find(|v| v.abs() > MAX_URDF_ANGLE_RAD) {
                return Err(bad(
                    format!("{what} rpy {} rad is past {} rad in size", num(*v), num(MAX_URDF_ANGLE_RAD)),
                    "give angles in rad",
                ));
            }
            Ok(())
        };
        // The XML parsers recurse once per nested element: a deep file would overflow the stack.
        let depth = xml_depth(text);
        if depth > MAX_URDF_XML_DEPTH {
            return Err(bad(
                format!("its XML elements nest {depth} deep, past the limit {MAX_URDF_XML_DEPTH}"),
                "give a URDF file (a robot's links and joints nest a few elements deep)",
            ));
        }
        let xml_root = || {
            text.parse::<xml::Element>().map_err(|e| {
                bad(
                    format!("not well-formed XML ({})", library_message(&e.to_string())),
                    "give a well-formed URDF file",
                )
            })
        };
        let robot = match urdf_rs::read_from_string(text) {
            Ok(robot) => robot,
            Err(e) => {
                let root = xml_root()?;
                let (reason, fix) = match unreadable_element(&root) {
                    Some((what, message)) => (
                        format!("{what} is not a readable URDF element ({message})"),
                        "give the element the attributes and children the URDF specification requires (e.g. an <origin xyz=\"0 0 0\"/> with three numbers)",
                    ),
                    None => (
                        format!("not a readable URDF ({})", library_message(&e.to_string())),
                        "give a well-formed URDF file (XML, <robot name=\"...\"> root)",
                    ),
                };
                return Err(bad(reason, fix));
            }
        };
        // urdf-rs fills a missing <inertial> with zeros; which links really have one is read from
        // the XML itself, so that a missing one is never a silent zero mass.
        let xml_root = xml_root()?;
        let with_inertial: std::collections::BTreeSet<String> = xml_root
            .get_children("link", None)
            .filter(|l| l.get_child("inertial", None).is_some())
            .filter_map(|l| l.get_attribute("name", None).map(str::to_string))
            .collect();

        let mut index = BTreeMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            if index.insert(l.name.clone(), links.len()).is_some() {
                return Err(bad(format!("link `{}` is defined twice", l.name), "give every link a unique name"));
            }
            let inertial = if with_inertial.contains(&l.name) {
                let i = &l.inertial;
                let t = &i.inertia;
                let numbers = [i.mass.value, t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz];
                if !numbers.iter().all(|x| x.is_finite()) || !finite3(&i.origin.xyz) || !finite3(&i.origin.rpy) {
                    return Err(bad(
                        format!("link `{}`: <inertial> has a non-finite number", l.name),
                        "give finite mass (kg), origin (m, rad) and inertia (kg m^2)",
                    ));
                }
                if i.mass.value < 0.0 {
                    return Err(bad(
                        format!("link `{}`: negative mass {} kg", l.name, i.mass.value),
                        "give a mass >= 0 kg",
                    ));
                }
                if i.mass.value > MAX_URDF_MASS_KG {
                    return Err(bad(
                        format!(
                            "link `{}`: <inertial><mass> {} kg is past {} kg (a plausibility bound)",
                            l.name,
                            num(i.mass.value),
                            num(MAX_URDF_MASS_KG)
                        ),
                        "give the link's mass in kg",
                    ));
                }
                if let Some(v) =
                    [t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz].iter().find(|v| v.abs() > MAX_URDF_INERTIA_KG_M2)
                {
                    return Err(bad(
                        format!(
                            "link `{}`: <inertial><inertia> entry {} kg m^2 is past {} kg m^2 in size (a plausibility bound)",
                            l.name,
                            num(*v),
                            num(MAX_URDF_INERTIA_KG_M2)
                        ),
                        "give the link's inertia in kg m^2",
                    ));
                }
                check_origin(&i.origin.xyz, &i.origin.rpy, &format!("link `{}`: <inertial><origin>", l.name))?;
                let r = from_rpy(&Vector3::from(*i.origin.rpy));
                let tensor = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
                Some(UrdfInertial {
                    mass: i.mass.value,
                    com: Vector3::from(*i.origin.xyz),
                    inertia: r * tensor * r.transpose(),
                })
            } else {
                None
            };
            let collisions =
                l.collision.iter().map(|c| urdf_collision(c, &l.name, &bad)).collect::<Result<Vec<_>, Error>>()?;
            links.push(UrdfLink { name: l.name.clone(), inertial, collisions });
        }

        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut joint_names = BTreeMap::new();
        let mut parent_joint = vec![None; links.len()];
        let mut child_joints = vec![Vec::new(); links.len()];
        for j in &robot.joints {
            let name = &j.name;
            if joint_names.insert(name.clone(), joints.len()).is_some() {
                return Err(bad(format!("joint `{name}` is defined twice"), "give every joint a unique name"));
            }
            let link = |l: &str, role: &str| {
                index.get(l).copied().ok_or_else(|| {
                    bad(
                        format!("joint `{name}` names {role} link `{l}`, which is not defined"),
                        "add the link or fix the name",
                    )
                })
            };
            let parent = link(&j.parent.link, "parent")?;
            let child = link(&j.child.link, "child")?;
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Floating => JointKind::Floating,
                urdf_rs::JointType::Planar => JointKind::Planar,
                urdf_rs::JointType::Spherical => JointKind::Spherical,
            };
            let (xyz, rpy, axis) = (*j.origin.xyz, *j.origin.rpy, *j.axis.xyz);
            if !finite3(&xyz) || !finite3(&rpy) || !finite3(&axis) {
                return Err(bad(
                    format!("joint `{name}`: <origin> or <axis> has a non-finite number"),
                    "give finite xyz (m), rpy (rad) and axis values",
                ));
            }
            let lim = &j.limit;
            if lim.lower.is_nan() || lim.upper.is_nan() || lim.effort.is_nan() {
                return Err(bad(
                    format!("joint `{name}`: <limit> has a NaN"),
                    "give numbers for lower, upper and effort",
                ));
            }
            if lim.effort < 0.0 {
                return Err(bad(
                    format!("joint `{name}`: negative effort limit {} N m", lim.effort),
                    "give effort >= 0",
                ));
            }
            check_origin(&xyz, &rpy, &format!("joint `{name}`: <origin>"))?;
            let moving = matches!(kind, JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic);
            // Normalised without squaring the given numbers (1e155 would overflow, 1e-170 underflow).
            let axis = Vector3::from(axis);
            let largest = axis.amax();
            if moving && largest == 0.0 {
                return Err(bad(format!("joint `{name}` has a zero <axis>"), "give a non-zero axis, e.g. `0 0 1`"));
            }
            let axis = if largest > 0.0 { (axis / largest).normalize() } else { axis };
            if child == parent {
                return Err(bad(
                    format!("joint `{name}` connects link `{}` to itself", j.child.link),
                    "fix parent or child",
                ));
            }
            if let Some(other) = parent_joint[child] {
                let other: &UrdfJoint = &joints[other];
                return Err(bad(
                    format!("link `{}` is the child of two joints, `{}` and `{name}`", j.child.link, other.name),
                    "a URDF is a tree: give every link at most one parent joint",
                ));
            }
            parent_joint[child] = Some(joints.len());
            child_joints[parent].push(joints.len());
            joints.push(UrdfJoint {
                name: name.clone(),
                kind,
                parent,
                child,
                origin: Vector3::from(xyz),
                origin_rotation: from_rpy(&Vector3::from(rpy)),
                axis,
                limits: (lim.lower, lim.upper),
                effort: (lim.effort > 0.0 && lim.effort.is_finite()).then_some(lim.effort),
                mimic: j.mimic.as_ref().map(|m| m.joint.clone()),
            });
        }
        let tree = UrdfTree { file: file.to_string(), links, joints, parent_joint, child_joints };
        // A cycle: walking up from some link never reaches a link without a parent.
        // Each link is walked over once: a walk stops at a link already known to reach a root
        // (linear in the links, where walking from every link would be quadratic on a long chain).
        let mut reaches_root = vec![false; tree.links.len()];
        let mut on_walk = vec![usize::MAX; tree.links.len()];
        for start in 0..tree.links.len() {
            let mut link = start;
            let mut cycle = false;
            let mut walked = Vec::new();
            while !reaches_root[link] {
                if on_walk[link] == start {
                    cycle = true;
                    break;
                }
                on_walk[link] = start;
                walked.push(link);
                match tree.parent_joint[link] {
                    Some(j) => link = tree.joints[j].parent,
                    None => break,
                }
            }
            if !cycle {
                for l in walked {
                    reaches_root[l] = true;
                }
            }
            if cycle {
                return Err(bad(
                    format!("the joints form a cycle through link `{}`", tree.links[start].name),
                    "a URDF is a tree: remove the joint that closes the loop",
                ));
            }
        }
        Ok(tree)
    }

    /// The index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// The joints from `root` down to `tip` (root side first), or `None` when `tip` does not
    /// descend from `root`.
    pub fn chain(&self, root: usize, tip: usize) -> Option<Vec<usize>> {
        let mut joints = Vec::new();
        let mut link = tip;
        while link != root {
            let j = self.parent_joint[link]?;
            joints.push(j);
            link = self.joints[j].parent;
        }
        joints.reverse();
        Some(joints)
    }

    /// The hand described by `spec`. `field` is the scenario field that named the file, for
    /// messages.
    ///
    /// # Errors
    /// An unknown root or tip link, a tip link that does not descend from the root, a chain without
    /// a moving joint or with an unsupported or mimic joint, two fingers sharing a moving joint, a
    /// moving joint branching off a finger link, a finger link without `<inertial>` (unless
    /// [`MissingInertia::Zero`]), an inertia that is not a rigid body's, a revolute joint without
    /// proper limits: each an [`Error::InvalidField`] naming `field`, the file and the element.
    pub fn hand(&self, spec: &UrdfHandSpec, field: &str) -> Result<HandModel, Error> {
        let bad = |reason: String, fix: &str| Error::invalid(field, format!("{}: {reason}", self.file), fix);
        let link_named = |name: &str, what: &str| {
            self.link_index(name).ok_or_else(|| {
                let names: Vec<&str> = self.links.iter().map(|l| l.name.as_str()).collect();
                bad(format!("{what} `{name}` is not a link of the file"), &format!("use one of: {}", names.join(", ")))
            })
        };
        let root = link_named(&spec.root_link, "root link")?;
        let root_pose = Pose { rotation: spec.root_rotation, position: spec.root_position };
        let mut owner: BTreeMap<usize, &str> = BTreeMap::new();
        let mut fingers = Vec::with_capacity(spec.fingers.len());
        for f in &spec.fingers {
            let tip = link_named(&f.tip_link, &format!("finger `{}`: tip link", f.name))?;
            let chain = self.chain(root, tip).ok_or_else(|| {
                bad(
                    format!(
                        "finger `{}`: tip link `{}` does not hang below root link `{}`",
                        f.name, f.tip_link, spec.root_link
                    ),
                    "choose a tip link in the subtree of the root link (or another root link)",
                )
            })?;
            let moving_count = chain.iter().filter(|&&j| self.joints[j].kind != JointKind::Fixed).count();
            if moving_count > crate::hand::MAX_FINGER_JOINTS {
                return Err(bad(
                    format!(
                        "finger `{}`: {moving_count} moving joints from root link `{}` to tip link `{}`, past the limit {}",
                        f.name,
                        spec.root_link,
                        f.tip_link,
                        crate::hand::MAX_FINGER_JOINTS
                    ),
                    "choose a tip link nearer the root (a finger has a few joints)",
                ));
            }
            if chain.len() > MAX_URDF_FINGER_CHAIN {
                return Err(bad(
                    format!(
                        "finger `{}`: {} joints (fixed ones included) from root link `{}` to tip link `{}`, past the limit {MAX_URDF_FINGER_CHAIN}",
                        f.name,
                        chain.len(),
                        spec.root_link,
                        f.tip_link
                    ),
                    "fold the fixed joints of the finger into fewer links",
                ));
            }
            let mut moving = Vec::new();
            for &j in &chain {
                let joint = &self.joints[j];
                match joint.kind {
                    JointKind::Fixed => {}
                    JointKind::Revolute | JointKind::Continuous => {
                        if let Some(m) = &joint.mimic {
                            return Err(bad(
                                format!(
                                    "finger `{}`: joint `{}` mimics joint `{m}`; coupled (mimic) joints are not supported",
                                    f.name, joint.name
                                ),
                                "remove the <mimic> element (the joint becomes independent) or choose another tip link",
                            ));
                        }
                        if let Some(other) = owner.insert(j, &f.name) {
                            return Err(bad(
                                format!("fingers `{other}` and `{}` share the moving joint `{}`", f.name, joint.name),
                                "give each finger its own chain of moving joints (fingers may share fixed palm links only)",
                            ));
                        }
                        moving.push(j);
                    }
                    other => {
                        return Err(bad(
                            format!(
                                "finger `{}`: joint `{}` is {}; a finger's joints must be revolute, continuous or fixed",
                                f.name,
                                joint.name,
                                other.urdf_name()
                            ),
                            "make the joint fixed or revolute in the URDF, or choose another tip link",
                        ));
                    }
                }
            }
            if moving.is_empty() {
                return Err(bad(
                    format!(
                        "finger `{}`: no revolute or continuous joint between `{}` and `{}`",
                        f.name, spec.root_link, f.tip_link
                    ),
                    "choose a tip link below the finger's joints",
                ));
            }
            fingers.push(self.finger(f, &chain, &moving, &root_pose, spec.missing_inertia, &bad)?);
        }
        Ok(HandModel { fingers })
    }

    fn finger(
        &self,
        f: &UrdfFingerSpec,
        chain: &[usize],
        moving: &[usize],
        root_pose: &Pose,
        missing: MissingInertia,
        bad: &dyn Fn(String, &str) -> Error,
    ) -> Result<FingerModel, Error> {
        // The transform accumulated since the last moving link's frame (the root's at first).
        let mut acc = Pose::identity();
        let mut base = None;
        let mut links = Vec::with_capacity(moving.len());
        for &j in chain {
            let joint = &self.joints[j];
            acc = acc.then(&joint.origin_rotation, &joint.origin);
            if joint.kind == JointKind::Fixed {
                continue;
            }
            let (origin, origin_rotation) = if base.is_none() {
                // Everything up to the first joint frame is the finger's base frame.
                base = Some(root_pose.then(&acc.rotation, &acc.position));
                (Vector3::zeros(), Matrix3::identity())
            } else {
                (acc.position, acc.rotation)
            };
            acc = Pose::identity();
            let limits = match joint.kind {
                JointKind::Continuous => (-PI, PI),
                _ => {
                    let (lo, hi) = joint.limits;
                    if lo >= hi || !lo.is_finite() || !hi.is_finite() {
                        return Err(bad(
                            format!("revolute joint `{}` has limits [{lo}, {hi}] rad", joint.name),
                            "give <limit lower=\"...\" upper=\"...\"> with lower < upper (rad), or make it continuous",
                        ));
                    }
                    (lo, hi)
                }
            };
            let (mass, com, inertia) = self.rigid_body(joint.child, chain, missing, bad)?;
            links.push(LinkModel {
                name: joint.name.clone(),
                origin,
                origin_rotation,
                joint_axis: joint.axis.normalize(),
                length: 0.0,
                mass,
                com,
                inertia,
                limits,
                effort_limit: joint.effort,
            });
        }
        let base = base.unwrap_or(*root_pose);
        let mut finger = FingerModel::new(f.name.clone(), base.position, base.rotation, links, f.elbow);
        finger.tip_offset = acc.position + acc.rotation * f.tip_offset;
        finger.tip_radius = f.tip_radius;
        Ok(finger)
    }

    /// Mass (kg), centre of mass (m) and inertia about it (kg m^2), in link `link`'s frame, of the
    /// link and every link rigidly attached below it (fixed joints). A moving joint below it must
    /// be the next one of `chain`.
    fn rigid_body(
        &self,
        link: usize,
        chain: &[usize],
        missing: MissingInertia,
        bad: &dyn Fn(String, &str) -> Error,
    ) -> Result<(f64, Vector3<f64>, Matrix3<f64>), Error> {
        // Members with their poses in `link`'s frame, depth first.
        let mut members = Vec::new();
        let mut stack = vec![(link, Pose::identity())];
        while let Some((l, pose)) = stack.pop() {
            members.push((l, pose));
            for &j in self.child_joints[l].iter().rev() {
                let joint = &self.joints[j];
                if joint.kind == JointKind::Fixed {
                    stack.push((joint.child, pose.then(&joint.origin_rotation, &joint.origin)));
                } else if !chain.contains(&j) {
                    return Err(bad(
                        format!(
                            "moving joint `{}` branches off finger link `{}`; branching fingers are not supported",
                            joint.name, self.links[l].name
                        ),
                        "make the joint fixed in the URDF, or choose the branch's end as the tip link",
                    ));
                }
            }
        }
        let mut parts = Vec::with_capacity(members.len());
        for (l, pose) in members {
            let name = &self.links[l].name;
            let Some(i) = &self.links[l].inertial else {
                match missing {
                    MissingInertia::Error => {
                        return Err(bad(
                            format!("link `{name}` moves with a finger but has no <inertial>"),
                            "add <inertial> (mass, origin, inertia) to the link, or set `hand.missing_inertia = \"zero\"` to take it as massless",
                        ));
                    }
                    MissingInertia::Zero => continue,
                }
            };
            let t = &i.inertia;
            crate::linalg::inertia_tensor(&[t[(0, 0)], t[(1, 1)], t[(2, 2)], t[(0, 1)], t[(0, 2)], t[(1, 2)]], "")
                .map_err(|e| {
                    let reason = match e {
                        Error::InvalidField { reason, .. } | Error::Geometry { reason, .. } => reason,
                    };
                    bad(format!("link `{name}`: <inertia> is not a rigid body's: {reason}"), "fix the link's <inertia>")
                })?;
            parts.push((i.mass, pose.position + pose.rotation * i.com, pose.rotation * t * pose.rotation.transpose()));
        }
        Ok(combine_rigid_bodies(&parts))
    }
}

impl UrdfTree {
    /// `link` and every link rigidly attached below it (through fixed joints only), with their
    /// poses in `link`'s frame, depth first.
    fn rigid_members(&self, link: usize) -> Vec<(usize, Pose)> {
        let mut members = Vec::new();
        let mut stack = vec![(link, Pose::identity())];
        while let Some((l, pose)) = stack.pop() {
            members.push((l, pose));
            for &j in self.child_joints[l].iter().rev() {
                let joint = &self.joints[j];
                if joint.kind == JointKind::Fixed {
                    stack.push((joint.child, pose.then(&joint.origin_rotation, &joint.origin)));
                }
            }
        }
        members
    }

    /// The collision geometry of `hand`, the hand [`UrdfTree::hand`] built from `spec`:
    ///
    /// - finger link `j` (a moving joint's child link) gets the `<collision>` primitives of that
    ///   link and of every link rigidly attached to it (the tip link, helper frames), in its frame:
    ///   boxes and spheres as they are, capsules as capsules, a cylinder as the capsule of its
    ///   radius along its axis (conservative: it reaches one radius beyond each end face);
    /// - a `<collision><mesh>` among them adds a capsule along the link's segment of radius
    ///   [`CollisionOptions::mesh_radius_for`] (the mesh files are not read);
    /// - a link without any collision element gets a capsule along its segment of radius
    ///   `options.link_radius_m`;
    /// - a primitive that lies inside the fingertip sphere (the URDF's own tip sphere, say) is
    ///   dropped: the fingertip sphere stands for it;
    /// - the palm: the primitives of the root link and of the links fixed to it, in the hand frame
    ///   (its meshes are not approximated: a palm of meshes has no geometry).
    pub fn collision_geometry(
        &self,
        spec: &UrdfHandSpec,
        hand: &HandModel,
        options: &CollisionOptions,
    ) -> HandCollisionGeometry {
        let root = self.link_index(&spec.root_link);
        let root_pose = Pose { rotation: spec.root_rotation, position: spec.root_position };
        let mut fingers = Vec::with_capacity(hand.fingers.len());
        for finger in &hand.fingers {
            // By name: `hand` may hold a subset of the spec's fingers in another order
            // (`grasp.fingers`).
            let tip_link = spec.fingers.iter().find(|f| f.name == finger.name).map(|f| f.tip_link.as_str());
            let chain = match (root, tip_link.and_then(|t| self.link_index(t))) {
                (Some(r), Some(t)) => self.chain(r, t).unwrap_or_default(),
                _ => Vec::new(),
            };
            let moving: Vec<usize> =
                chain.iter().copied().filter(|&j| self.joints[j].kind != JointKind::Fixed).collect();
            let tip = crate::hand::collision::tip_sphere(finger);
            let mut links = Vec::with_capacity(finger.dof());
            for j in 0..finger.dof() {
                let mut primitives = Vec::new();
                let mut meshes = false;
                if let Some(&joint) = moving.get(j) {
                    for (l, pose) in self.rigid_members(self.joints[joint].child) {
                        for c in &self.links[l].collisions {
                            let at = pose.then(&c.rotation, &c.origin);
                            let p = match &c.geometry {
                                UrdfGeometry::Box(half) => CollisionPrimitive::Box {
                                    center: at.position,
                                    rotation: at.rotation,
                                    half_extents: *half,
                                },
                                UrdfGeometry::Sphere(radius) => {
                                    CollisionPrimitive::Sphere { center: at.position, radius: *radius }
                                }
                                UrdfGeometry::Cylinder { radius, length }
                                | UrdfGeometry::Capsule { radius, length } => {
                                    let half = at.rotation * Vector3::new(0.0, 0.0, 0.5 * length);
                                    CollisionPrimitive::Capsule {
                                        a: at.position - half,
                                        b: at.position + half,
                                        radius: *radius,
                                    }
                                }
                                UrdfGeometry::Mesh(_) => {
                                    meshes = true;
                                    continue;
                                }
                            };
                            let redundant = j + 1 == finger.dof()
                                && tip.as_ref().is_some_and(|t| crate::hand::collision::inside_sphere(&p, t));
                            if !redundant {
                                primitives.push(p);
                            }
                        }
                    }
                }
                let source = if meshes {
                    primitives.push(segment_capsule(finger, j, options.mesh_radius_for(finger)));
                    LinkGeometrySource::MeshAsSegmentCapsule
                } else if primitives.is_empty() {
                    primitives.push(segment_capsule(finger, j, options.link_radius_m));
                    LinkGeometrySource::SegmentCapsule
                } else {
                    LinkGeometrySource::UrdfPrimitives
                };
                links.push(LinkCollision { primitives, source });
            }
            fingers.push(FingerCollision { links, tip_sphere: tip });
        }
        let mut palm = Vec::new();
        if let Some(r) = root {
            for (l, pose) in self.rigid_members(r) {
                let to_hand = root_pose.then(&pose.rotation, &pose.position);
                for c in &self.links[l].collisions {
                    let at = to_hand.then(&c.rotation, &c.origin);
                    match &c.geometry {
                        UrdfGeometry::Box(half) => palm.push(CollisionPrimitive::Box {
                            center: at.position,
                            rotation: at.rotation,
                            half_extents: *half,
                        }),
                        UrdfGeometry::Sphere(radius) => {
                            palm.push(CollisionPrimitive::Sphere { center: at.position, radius: *radius })
                        }
                        UrdfGeometry::Cylinder { radius, length } | UrdfGeometry::Capsule { radius, length } => {
                            let half = at.rotation * Vector3::new(0.0, 0.0, 0.5 * length);
                            palm.push(CollisionPrimitive::Capsule {
                                a: at.position - half,
                                b: at.position + half,
                                radius: *radius,
                            })
                        }
                        UrdfGeometry::Mesh(_) => {}
                    }
                }
            }
        }
        HandCollisionGeometry { fingers, palm }
    }
}

/// A `<collision>` element read and checked: finite origin, finite positive sizes.
fn urdf_collision(
    c: &urdf_rs::Collision,
    link: &str,
    bad: &dyn Fn(String, &str) -> Error,
) -> Result<UrdfCollision, Error> {
    let (xyz, rpy) = (*c.origin.xyz, *c.origin.rpy);
    if !finite3(&xyz) || !finite3(&rpy) {
        return Err(bad(
            format!("link `{link}`: <collision><origin> has a non-finite number"),
            "give finite xyz (m) and rpy (rad)",
        ));
    }
    if xyz.iter().any(|v| v.abs() > MAX_URDF_LENGTH_M) || rpy.iter().any(|v| v.abs() > MAX_URDF_ANGLE_RAD) {
        return Err(bad(
            format!(
                "link `{link}`: <collision><origin> is past {} m (xyz) or {} rad (rpy) in size",
                num(MAX_URDF_LENGTH_M),
                num(MAX_URDF_ANGLE_RAD)
            ),
            "give xyz in m, within 10 m, and rpy in rad",
        ));
    }
    let size = |v: f64, what: &str| {
        if v.is_finite() && (0.0..=MAX_URDF_LENGTH_M).contains(&v) {
            Ok(v)
        } else {
            Err(bad(
                format!("link `{link}`: <collision> {what} is {}", num(v)),
                "give a finite size >= 0 m and at most 10 m",
            ))
        }
    };
    let geometry = match &c.geometry {
        urdf_rs::Geometry::Box { size: s } => UrdfGeometry::Box(
            Vector3::new(size(s[0], "box size")?, size(s[1], "box size")?, size(s[2], "box size")?) * 0.5,
        ),
        urdf_rs::Geometry::Cylinder { radius, length } => UrdfGeometry::Cylinder {
            radius: size(*radius, "cylinder radius")?,
            length: size(*length, "cylinder length")?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => {
            UrdfGeometry::Capsule { radius: size(*radius, "capsule radius")?, length: size(*length, "capsule length")? }
        }
        urdf_rs::Geometry::Sphere { radius } => UrdfGeometry::Sphere(size(*radius, "sphere radius")?),
        urdf_rs::Geometry::Mesh { filename, .. } => UrdfGeometry::Mesh(filename.clone()),
    };
    Ok(UrdfCollision { origin: Vector3::from(xyz), rotation: from_rpy(&Vector3::from(rpy)), geometry })
}

/// Mass (kg), centre of mass (m) and inertia about it (kg m^2) of rigidly joined parts, each given
/// as `(mass, centre of mass, inertia about its centre of mass)` in one common frame: the
/// parallel-axis theorem `I = sum_k I_k + m_k (|d_k|^2 1 - d_k d_k^T)`, `d_k` from the common
/// centre of mass to part `k`'s. A massless whole has its centre of mass at the frame origin.
pub fn combine_rigid_bodies(parts: &[(f64, Vector3<f64>, Matrix3<f64>)]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = if mass > 0.0 {
        parts.iter().fold(Vector3::zeros(), |acc, (m, c, _)| acc + c * *m) / mass
    } else {
        Vector3::zeros()
    };
    let mut inertia = Matrix3::zeros();
    for (m, c, i) in parts {
        let d = c - com;
        inertia += i + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * *m;
    }
    (mass, com, 0.5 * (inertia + inertia.transpose()))
}

#[cfg(test)]
#[path = "urdf_tests.rs"]
pub(crate) mod tests;
