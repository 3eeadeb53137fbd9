//! Hands from MJCF (MuJoCo XML) files, read into the same kinematic tree as URDF hands.
//!
//! [`MjcfTree::parse`] reads a `<mujoco>` model into a [`UrdfTree`] (one link per body, the world
//! body included as link `world`), so that cutting fingers out ([`MjcfTree::hand`], then
//! [`UrdfTree::hand`]) and the collision geometry ([`UrdfTree::collision_geometry`]) are the URDF
//! path's. What MuJoCo's compiler does and this reader does with it:
//!
//! - `<compiler angle>` (MuJoCo's default `degree`) applies to `euler`, `axisangle` and hinge
//!   `range`; `eulerseq` (default `xyz`: lower case turns about the moving axes, upper case about
//!   the parent's, so `XYZ` is URDF's rpy); `autolimits` (default true: a joint with a `range`
//!   other than `0 0` and `limited="auto"` is limited); `inertiafromgeom` (`auto`, `true`,
//!   `false`); `inertiagrouprange`; `meshdir` only names mesh files in messages.
//! - `<default>` classes nest (a class inherits its parent's attributes); an element takes its
//!   `class`, else the nearest enclosing body's `childclass`, else the root class; its own
//!   attributes win. Joint and geom defaults are used; others are ignored.
//! - A body's frame is its parent's moved by `pos` (m) and turned by one of `quat` (w x y z,
//!   normalised), `axisangle`, `euler`, `xyaxes`, `zaxis`. A body without a joint is welded to its
//!   parent (a fixed joint). A hinge turns the body about `axis` (body frame) through `pos` (body
//!   frame): as a tree, the joint frame is placed at the anchor and, when the anchor is not the
//!   body origin, a massless helper link `body:joint` carries a fixed joint back to the body frame.
//!   Several joints in one body compose in document order, as in MuJoCo's kinematics. Slide, ball
//!   and free joints enter the tree and are refused on a finger; so are a nonzero `armature`
//!   (rotor inertia MuJoCo adds to the mass matrix) and a nonzero `ref` on a finger joint. An
//!   unlimited hinge is continuous (limits `[-pi, pi]`); `actuatorfrcrange` gives the effort limit.
//! - `<inertial pos mass diaginertia|fullinertia>` with an orientation (`quat` etc.; not with
//!   `fullinertia`, whose entries `ixx iyy izz ixy ixz iyz` are the tensor's in the body frame):
//!   inertia `R diag R^T` about the centre of mass. A body without one (or every body with
//!   `inertiafromgeom="true"`) gets MuJoCo's inference from its geoms in the group range: each
//!   primitive (sphere, ellipsoid, box, cylinder, capsule) of `mass`, or `density` (default
//!   1000 kg/m^3) times its volume, solid, combined by the parallel-axis theorem. A mesh geom that
//!   would carry mass there is not read: a finger body whose inertia needs one is refused, naming
//!   it; mesh geoms with no mass (`density="0"`, visual ones) are never needed.
//! - Collision geoms (`contype` or `conaffinity` nonzero; defaults 1) become the tree's collision
//!   elements: box (`size` = half edges), sphere, capsule and cylinder (`size` = radius,
//!   half-length; or `fromto`), an ellipsoid as the sphere of its largest semi-axis
//!   (conservative); meshes (and height fields) as the URDF path's meshes (not read); planes are
//!   skipped.
//! - Refused anywhere in the file: `<tendon>` and `<equality>` elements (couplings between joints
//!   or bodies, which a finger chain cannot express), `<include>`, and `<frame>`, `<replicate>`,
//!   `<attach>`, `<composite>`, `<flexcomp>` inside a body; elements nested deeper than
//!   [`MAX_XML_DEPTH`]; `<compiler coordinate="global">`, a nonzero `boundmass`/`boundinertia`,
//!   `balanceinertia="true"`, `settotalmass`. Contact exclusions, actuators, sensors, sites,
//!   options, assets other than meshes, damping and stiffness play no part in the hand's model.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};

use crate::error::Error;
use crate::hand::HandModel;
use crate::hand::urdf::{
    JointKind, MissingInertia, UrdfCollision, UrdfGeometry, UrdfHandSpec, UrdfInertial, UrdfJoint, UrdfLink, UrdfTree,
    combine_rigid_bodies,
};

/// The deepest element nesting read (the `<mujoco>` element is level 1). Hands nest bodies a few
/// levels deep per finger; the limit keeps a hostile file from exhausting the stack.
pub const MAX_XML_DEPTH: usize = 100;

/// MuJoCo's default geom density, kg/m^3 (water).
const DEFAULT_DENSITY: f64 = 1000.0;

/// An MJCF model read as a kinematic tree, with the MJCF facts a finger's checks need.
#[derive(Debug, Clone, PartialEq)]
pub struct MjcfTree {
    /// The bodies as links, the joints (welds as fixed joints) as joints.
    pub tree: UrdfTree,
    /// Per joint of `tree`: what MJCF said of it.
    joint_info: Vec<JointInfo>,
    /// Per link of `tree`: the mesh geom its inertia would be inferred from, when it has none.
    inertia_from_mesh: Vec<Option<String>>,
}

#[derive(Debug, Clone, PartialEq)]
struct JointInfo {
    /// `hinge`, `slide`, `ball`, `free`, or `weld` (a body without joint, or a helper link's).
    mjcf_type: &'static str,
    /// The body the joint moves.
    body: String,
    /// Rotor inertia, kg m^2.
    armature: f64,
    /// Reference angle, rad.
    reference: f64,
}

/// One XML element: tag, attributes, child elements (indices into the arena).
struct Node {
    tag: String,
    attrs: BTreeMap<String, String>,
    children: Vec<usize>,
}

/// The elements of `text` in an arena (index 0: the root element), read without recursion.
fn read_xml(text: &str, bad: &dyn Fn(String, &str) -> Error) -> Result<Vec<Node>, Error> {
    let mut parser = xml::Parser::new();
    parser.feed_str(text);
    let mut nodes: Vec<Node> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    for event in parser {
        let event = event.map_err(|e| bad(format!("not well-formed XML ({e})"), "give a well-formed MJCF file"))?;
        match event {
            xml::Event::ElementStart(tag) => {
                if stack.len() >= MAX_XML_DEPTH {
                    return Err(bad(
                        format!("elements are nested more than {MAX_XML_DEPTH} levels deep (at <{}>)", tag.name),
                        "flatten the model: a hand's bodies nest a few levels per finger",
                    ));
                }
                if stack.is_empty() && !nodes.is_empty() {
                    return Err(bad("more than one root element".into(), "give one <mujoco> element"));
                }
                let attrs = tag.attributes.into_iter().map(|((k, _), v)| (k, v)).collect();
                let index = nodes.len();
                nodes.push(Node { tag: tag.name, attrs, children: Vec::new() });
                if let Some(&parent) = stack.last() {
                    nodes[parent].children.push(index);
                }
                stack.push(index);
            }
            xml::Event::ElementEnd(tag) => match stack.pop() {
                Some(open) if nodes[open].tag == tag.name => {}
                Some(open) => {
                    return Err(bad(
                        format!("</{}> closes <{}>", tag.name, nodes[open].tag),
                        "give a well-formed MJCF file",
                    ));
                }
                None => return Err(bad(format!("</{}> closes nothing", tag.name), "give a well-formed MJCF file")),
            },
            _ => {}
        }
    }
    if !stack.is_empty() || nodes.is_empty() {
        return Err(bad("the XML ends inside an element (or is empty)".into(), "give a well-formed MJCF file"));
    }
    if nodes[0].tag != "mujoco" {
        return Err(bad(format!("the root element is <{}>, not <mujoco>", nodes[0].tag), "give an MJCF file"));
    }
    Ok(nodes)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum FromGeom {
    Auto,
    Always,
    Never,
}

struct Compiler {
    degree: bool,
    eulerseq: [u8; 3],
    autolimits: bool,
    from_geom: FromGeom,
    group_range: (f64, f64),
    meshdir: String,
}

/// A rigid transform: `x_parent = rotation x_child + position`.
#[derive(Debug, Clone, Copy)]
struct Frame {
    rotation: Matrix3<f64>,
    position: Vector3<f64>,
}

/// The effective attributes of one element (class defaults overlaid by its own), with the words
/// that name it in messages.
struct Attrs<'a> {
    map: BTreeMap<&'a str, &'a str>,
    what: String,
}

/// Default classes: class name -> element tag -> attribute -> value, inheritance resolved.
type Classes = BTreeMap<String, BTreeMap<String, BTreeMap<String, String>>>;

const ROOT_CLASS: &str = "main";

struct Reader<'a> {
    nodes: &'a [Node],
    classes: Classes,
    compiler: Compiler,
    meshes: BTreeMap<String, String>,
    bad: &'a dyn Fn(String, &str) -> Error,
    links: Vec<UrdfLink>,
    joints: Vec<UrdfJoint>,
    joint_info: Vec<JointInfo>,
    inertia_from_mesh: Vec<Option<String>>,
    unnamed: usize,
}

impl Attrs<'_> {
    fn get(&self, key: &str) -> Option<&str> {
        self.map.get(key).copied()
    }

    /// Whitespace-separated finite numbers, between `min` and `max` of them.
    fn numbers(
        &self,
        key: &str,
        min: usize,
        max: usize,
        bad: &dyn Fn(String, &str) -> Error,
    ) -> Result<Option<Vec<f64>>, Error> {
        let Some(text) = self.get(key) else { return Ok(None) };
        let parsed: Result<Vec<f64>, _> = text.split_whitespace().map(str::parse::<f64>).collect();
        match parsed {
            Ok(v) if v.len() >= min && v.len() <= max && v.iter().all(|x| x.is_finite()) => Ok(Some(v)),
            _ => {
                let count = if min == max { format!("{min}") } else { format!("{min} to {max}") };
                Err(bad(
                    format!("{}: {key}=\"{text}\" is not {count} finite numbers", self.what),
                    &format!("give {key} as {count} numbers separated by spaces"),
                ))
            }
        }
    }

    fn vec3(&self, key: &str, bad: &dyn Fn(String, &str) -> Error) -> Result<Option<Vector3<f64>>, Error> {
        Ok(self.numbers(key, 3, 3, bad)?.map(|v| Vector3::new(v[0], v[1], v[2])))
    }

    fn number(&self, key: &str, bad: &dyn Fn(String, &str) -> Error) -> Result<Option<f64>, Error> {
        Ok(self.numbers(key, 1, 1, bad)?.map(|v| v[0]))
    }

    fn flag(&self, key: &str, bad: &dyn Fn(String, &str) -> Error) -> Result<Option<bool>, Error> {
        match self.get(key) {
            None | Some("auto") => Ok(None),
            Some("true") => Ok(Some(true)),
            Some("false") => Ok(Some(false)),
            Some(v) => Err(bad(format!("{}: {key}=\"{v}\"", self.what), "write true, false or auto")),
        }
    }
}

/// The rotation of the unit quaternion `w x y z` (normalised first, as MuJoCo's compiler does).
fn quat_matrix(q: &[f64]) -> Option<Matrix3<f64>> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n <= 1e-14 {
        return None;
    }
    let (w, x, y, z) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    Some(Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ))
}

/// The rotation by `angle` (rad) about the unit `axis`.
fn axis_rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    crate::rotation::axis_angle(axis, angle)
}

/// The rotation that turns `(0, 0, 1)` into the direction `z` by the shortest arc.
fn z_to(z: &Vector3<f64>) -> Option<Matrix3<f64>> {
    let n = z.norm();
    if n <= 1e-14 {
        return None;
    }
    let z = z / n;
    let cross = Vector3::z().cross(&z);
    let s = cross.norm();
    if s < 1e-14 {
        return Some(if z.z > 0.0 {
            Matrix3::identity()
        } else {
            Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
        });
    }
    Some(axis_rotation(&(cross / s), s.atan2(z.z)))
}

impl Compiler {
    fn angle(&self, a: f64) -> f64 {
        if self.degree { a * PI / 180.0 } else { a }
    }
}

impl<'a> Reader<'a> {
    /// The element's effective attributes as owned strings (class defaults, then its own).
    fn effective(&self, node: usize, context_class: &str, what: String) -> Result<OwnedAttrs, Error> {
        let n = &self.nodes[node];
        let class = n.attrs.get("class").map(String::as_str).unwrap_or(context_class);
        let Some(defaults) = self.classes.get(class) else {
            return Err((self.bad)(
                format!("{what}: class `{class}` is not defined"),
                "define it in <default class=\"...\"> or fix the name",
            ));
        };
        let mut map = defaults.get(&n.tag).cloned().unwrap_or_default();
        for (k, v) in &n.attrs {
            map.insert(k.clone(), v.clone());
        }
        Ok(OwnedAttrs { map })
    }

    /// The orientation given by one of `quat`, `axisangle`, `euler`, `xyaxes`, `zaxis` (identity
    /// when none).
    fn orientation(&self, a: &Attrs) -> Result<Matrix3<f64>, Error> {
        let bad = self.bad;
        let given: Vec<&str> =
            ["quat", "axisangle", "euler", "xyaxes", "zaxis"].into_iter().filter(|k| a.get(k).is_some()).collect();
        if given.len() > 1 {
            return Err(bad(
                format!("{}: more than one orientation ({})", a.what, given.join(", ")),
                "give one of quat, axisangle, euler, xyaxes, zaxis",
            ));
        }
        let degenerate = |what: &str| bad(format!("{}: {what} is degenerate", a.what), "give a non-zero orientation");
        if let Some(q) = a.numbers("quat", 4, 4, bad)? {
            return quat_matrix(&q).ok_or_else(|| degenerate("quat"));
        }
        if let Some(v) = a.numbers("axisangle", 4, 4, bad)? {
            let axis = Vector3::new(v[0], v[1], v[2]);
            let n = axis.norm();
            if n <= 1e-14 {
                return Err(degenerate("axisangle's axis"));
            }
            return Ok(axis_rotation(&(axis / n), self.compiler.angle(v[3])));
        }
        if let Some(e) = a.vec3("euler", bad)? {
            let mut r = Matrix3::identity();
            for (k, &c) in self.compiler.eulerseq.iter().enumerate() {
                let axis = match c.to_ascii_lowercase() {
                    b'x' => Vector3::x(),
                    b'y' => Vector3::y(),
                    _ => Vector3::z(),
                };
                let turn = axis_rotation(&axis, self.compiler.angle(e[k]));
                // Lower case: about the moving (already turned) axes; upper case: the parent's.
                r = if c.is_ascii_lowercase() { r * turn } else { turn * r };
            }
            return Ok(r);
        }
        if let Some(v) = a.numbers("xyaxes", 6, 6, bad)? {
            let x = Vector3::new(v[0], v[1], v[2]);
            let y = Vector3::new(v[3], v[4], v[5]);
            let xn = x.norm();
            if xn <= 1e-14 {
                return Err(degenerate("xyaxes"));
            }
            let x = x / xn;
            let y = y - x * x.dot(&y);
            let yn = y.norm();
            if yn <= 1e-14 {
                return Err(degenerate("xyaxes"));
            }
            let y = y / yn;
            return Ok(Matrix3::from_columns(&[x, y, x.cross(&y)]));
        }
        if let Some(z) = a.vec3("zaxis", bad)? {
            return z_to(&z).ok_or_else(|| degenerate("zaxis"));
        }
        Ok(Matrix3::identity())
    }

    fn push_link(
        &mut self,
        name: String,
        inertial: Option<UrdfInertial>,
        collisions: Vec<UrdfCollision>,
    ) -> Result<usize, Error> {
        if self.links.iter().any(|l| l.name == name) {
            return Err((self.bad)(format!("body `{name}` is defined twice"), "give every body a unique name"));
        }
        self.links.push(UrdfLink { name, inertial, collisions });
        self.inertia_from_mesh.push(None);
        Ok(self.links.len() - 1)
    }

    #[allow(clippy::too_many_arguments)]
    fn push_joint(
        &mut self,
        name: String,
        kind: JointKind,
        parent: usize,
        child: usize,
        at: Frame,
        axis: Vector3<f64>,
        limits: (f64, f64),
        effort: Option<f64>,
        info: JointInfo,
    ) -> Result<(), Error> {
        if self.joints.iter().any(|j| j.name == name) {
            return Err((self.bad)(format!("joint `{name}` is defined twice"), "give every joint a unique name"));
        }
        self.joints.push(UrdfJoint {
            name,
            kind,
            parent,
            child,
            origin: at.position,
            origin_rotation: at.rotation,
            axis,
            limits,
            effort,
            mimic: None,
        });
        self.joint_info.push(info);
        Ok(())
    }

    /// The geoms of a body (or the world): collision elements, and the mass parts for an inferred
    /// inertia (`Err(geom)` when a mesh geom would carry mass).
    #[allow(clippy::type_complexity)]
    fn geoms(
        &self,
        body: usize,
        body_name: &str,
        class: &str,
    ) -> Result<(Vec<UrdfCollision>, Result<Vec<(f64, Vector3<f64>, Matrix3<f64>)>, String>), Error> {
        let bad = self.bad;
        let mut collisions = Vec::new();
        let mut parts = Ok(Vec::new());
        for (k, &g) in self.nodes[body].children.iter().enumerate() {
            if self.nodes[g].tag != "geom" {
                continue;
            }
            let gname = self.nodes[g].attrs.get("name").cloned().unwrap_or_else(|| format!("#{k}"));
            let owned = self.effective(g, class, format!("body `{body_name}`: geom `{gname}`"))?;
            let a = owned.attrs(format!("body `{body_name}`: geom `{gname}`"));
            let kind = a.get("type").unwrap_or("sphere");
            let size = a.numbers("size", 1, 3, bad)?.unwrap_or_default();
            let s = |i: usize| size.get(i).copied().unwrap_or(0.0);
            if size.iter().any(|x| *x < 0.0) {
                return Err(bad(format!("{}: negative size", a.what), "give sizes >= 0 (m)"));
            }
            let fromto = a.numbers("fromto", 6, 6, bad)?;
            let (position, rotation, half_length) = match &fromto {
                Some(v) if matches!(kind, "capsule" | "cylinder" | "box" | "ellipsoid") => {
                    let (p, q) = (Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
                    let rotation = z_to(&(q - p))
                        .ok_or_else(|| bad(format!("{}: fromto has equal ends", a.what), "give distinct ends"))?;
                    (0.5 * (p + q), rotation, 0.5 * (q - p).norm())
                }
                Some(_) => {
                    return Err(bad(
                        format!("{}: fromto on a {kind} geom", a.what),
                        "use fromto only on capsule, cylinder, box or ellipsoid geoms",
                    ));
                }
                None => {
                    let position = a.vec3("pos", bad)?.unwrap_or_else(Vector3::zeros);
                    let axis_size = if matches!(kind, "capsule" | "cylinder") { s(1) } else { s(2) };
                    (position, self.orientation(&a)?, axis_size)
                }
            };
            // Semi-axes (ellipsoid, box) or radius and half-length (capsule, cylinder).
            let (r, h) = (s(0), half_length);
            let semi = match kind {
                "box" | "ellipsoid" => Vector3::new(s(0), s(1), h),
                _ => Vector3::new(r, r, h),
            };
            let contype = a.number("contype", bad)?.unwrap_or(1.0);
            let conaffinity = a.number("conaffinity", bad)?.unwrap_or(1.0);
            let geometry = match kind {
                "box" => Some(UrdfGeometry::Box(semi)),
                "sphere" => Some(UrdfGeometry::Sphere(r)),
                "capsule" => Some(UrdfGeometry::Capsule { radius: r, length: 2.0 * h }),
                "cylinder" => Some(UrdfGeometry::Cylinder { radius: r, length: 2.0 * h }),
                "ellipsoid" => Some(UrdfGeometry::Sphere(semi.max())),
                "mesh" | "hfield" | "sdf" => {
                    let mesh = a.get("mesh").unwrap_or("");
                    let file = self.meshes.get(mesh).cloned().unwrap_or_else(|| mesh.to_string());
                    Some(UrdfGeometry::Mesh(format!("{}{file}", self.compiler.meshdir)))
                }
                "plane" => None,
                other => {
                    return Err(bad(
                        format!("{}: unknown geom type `{other}`", a.what),
                        "use plane, sphere, capsule, ellipsoid, cylinder, box, mesh, hfield or sdf",
                    ));
                }
            };
            if (contype != 0.0 || conaffinity != 0.0)
                && let Some(geometry) = geometry
            {
                collisions.push(UrdfCollision { origin: position, rotation, geometry });
            }
            // Mass for the inertia MuJoCo infers from geoms.
            let group = a.number("group", bad)?.unwrap_or(0.0);
            let (lo, hi) = self.compiler.group_range;
            if group < lo || group > hi {
                continue;
            }
            let mass = a.number("mass", bad)?;
            let density = a.number("density", bad)?.unwrap_or(DEFAULT_DENSITY);
            if mass.is_some_and(|m| m < 0.0) || density < 0.0 {
                return Err(bad(
                    format!("{}: negative mass or density", a.what),
                    "give mass (kg) and density (kg/m^3) >= 0",
                ));
            }
            let volume_and_unit_inertia = match kind {
                "sphere" => Some((4.0 / 3.0 * PI * r.powi(3), Vector3::repeat(0.4 * r * r))),
                "ellipsoid" => {
                    let (a2, b2, c2) = (semi.x * semi.x, semi.y * semi.y, semi.z * semi.z);
                    Some((4.0 / 3.0 * PI * semi.x * semi.y * semi.z, Vector3::new(b2 + c2, a2 + c2, a2 + b2) / 5.0))
                }
                "box" => {
                    let (a2, b2, c2) = (semi.x * semi.x, semi.y * semi.y, semi.z * semi.z);
                    Some((8.0 * semi.x * semi.y * semi.z, Vector3::new(b2 + c2, a2 + c2, a2 + b2) / 3.0))
                }
                "cylinder" => {
                    let hh = 2.0 * h;
                    let lateral = (3.0 * r * r + hh * hh) / 12.0;
                    Some((PI * r * r * hh, Vector3::new(lateral, lateral, 0.5 * r * r)))
                }
                "capsule" => {
                    // MuJoCo's split: a cylinder and two hemispheres (their centres of mass 3r/8
                    // beyond the cylinder's end faces), per unit mass.
                    let hh = 2.0 * h;
                    let volume = PI * (r * r * hh + 4.0 / 3.0 * r.powi(3));
                    if volume > 0.0 {
                        let sphere = 4.0 * r / (4.0 * r + 3.0 * hh);
                        let cylinder = 1.0 - sphere;
                        let lateral = cylinder * (3.0 * r * r + hh * hh) / 12.0
                            + sphere * 0.4 * r * r
                            + sphere * hh * (3.0 * r + 2.0 * hh) / 8.0;
                        let axial = cylinder * 0.5 * r * r + sphere * 0.4 * r * r;
                        Some((volume, Vector3::new(lateral, lateral, axial)))
                    } else {
                        Some((0.0, Vector3::zeros()))
                    }
                }
                "plane" => continue,
                _ => None,
            };
            match volume_and_unit_inertia {
                Some((volume, unit)) => {
                    let m = mass.unwrap_or(density * volume);
                    if let Ok(p) = &mut parts {
                        p.push((m, position, rotation * Matrix3::from_diagonal(&(unit * m)) * rotation.transpose()));
                    }
                }
                None => {
                    let carries_mass = match mass {
                        Some(m) => m > 0.0,
                        None => density > 0.0,
                    };
                    if carries_mass && parts.is_ok() {
                        parts = Err(gname.clone());
                    }
                }
            }
        }
        Ok((collisions, parts))
    }

    /// Reads body `node` (child of link `parent`) and its subtree.
    fn body(&mut self, node: usize, parent: usize, class: &str) -> Result<(), Error> {
        let bad = self.bad;
        let n = &self.nodes[node];
        let name = match n.attrs.get("name") {
            Some(v) => v.clone(),
            None => {
                self.unnamed += 1;
                format!("body#{}", self.unnamed)
            }
        };
        let class = n.attrs.get("childclass").cloned().unwrap_or_else(|| class.to_string());
        if !self.classes.contains_key(&class) {
            return Err(bad(
                format!("body `{name}`: childclass `{class}` is not defined"),
                "define it in <default class=\"...\"> or fix the name",
            ));
        }
        let own = Attrs {
            map: n.attrs.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(),
            what: format!("body `{name}`"),
        };
        let frame =
            Frame { rotation: self.orientation(&own)?, position: own.vec3("pos", bad)?.unwrap_or_else(Vector3::zeros) };
        let mut inertial = None;
        let mut joints = Vec::new();
        for &c in &n.children {
            match self.nodes[c].tag.as_str() {
                "inertial" => {
                    if inertial.is_some() {
                        return Err(bad(format!("body `{name}` has two <inertial> elements"), "give at most one"));
                    }
                    inertial = Some(self.inertial(c, &name)?);
                }
                "joint" | "freejoint" => joints.push(c),
                tag @ ("frame" | "replicate" | "attach" | "composite" | "flexcomp" | "include") => {
                    return Err(bad(
                        format!("body `{name}`: <{tag}> is not supported"),
                        "write the bodies it stands for out in the file (MuJoCo's saved XML does)",
                    ));
                }
                _ => {}
            }
        }
        let (collisions, parts) = self.geoms(node, &name, &class)?;
        let from_geom = match self.compiler.from_geom {
            FromGeom::Always => true,
            FromGeom::Auto => inertial.is_none(),
            FromGeom::Never => false,
        };
        let mut mesh_note = None;
        if from_geom {
            match parts {
                Ok(parts) if !parts.is_empty() && parts.iter().any(|p| p.0 > 0.0) => {
                    let (mass, com, inertia) = combine_rigid_bodies(&parts);
                    inertial = Some(UrdfInertial { mass, com, inertia });
                }
                Ok(_) => inertial = None,
                Err(geom) => {
                    inertial = None;
                    mesh_note = Some(geom);
                }
            }
        }

        // The body and its joints as links and joints of the tree.
        let mut at = frame;
        let mut prev = parent;
        let mut body_link = None;
        let count = joints.len();
        for (k, &j) in joints.iter().enumerate() {
            let jname = self.nodes[j].attrs.get("name").cloned().unwrap_or_else(|| format!("{name}:joint{k}"));
            let what = format!("body `{name}`: joint `{jname}`");
            let owned = self.effective(j, &class, what.clone())?;
            let a = owned.attrs(what);
            let kind_name = if self.nodes[j].tag == "freejoint" { "free" } else { a.get("type").unwrap_or("hinge") };
            let pos = a.vec3("pos", bad)?.unwrap_or_else(Vector3::zeros);
            let axis = a.vec3("axis", bad)?.unwrap_or_else(Vector3::z);
            let (kind, mjcf_type) = match kind_name {
                "hinge" => (JointKind::Revolute, "hinge"),
                "slide" => (JointKind::Prismatic, "slide"),
                "ball" => (JointKind::Spherical, "ball"),
                "free" => (JointKind::Floating, "free"),
                other => {
                    return Err(bad(
                        format!("{}: unknown joint type `{other}`", a.what),
                        "use hinge, slide, ball or free",
                    ));
                }
            };
            if matches!(kind, JointKind::Revolute | JointKind::Prismatic) && axis.norm() <= 1e-14 {
                return Err(bad(format!("{}: zero axis", a.what), "give a non-zero axis, e.g. \"0 0 1\""));
            }
            let range = a.numbers("range", 2, 2, bad)?.unwrap_or_else(|| vec![0.0, 0.0]);
            let limited = match a.flag("limited", bad)? {
                Some(l) => l,
                None => self.compiler.autolimits && !(range[0] == 0.0 && range[1] == 0.0),
            };
            let angular = kind == JointKind::Revolute;
            let unit = |v: f64| if angular { self.compiler.angle(v) } else { v };
            let (kind, limits) = if limited {
                let (lo, hi) = (unit(range[0]), unit(range[1]));
                if lo >= hi {
                    return Err(bad(
                        format!("{}: limited with range [{lo}, {hi}] (rad or m)", a.what),
                        "give range=\"lower upper\" with lower < upper, or limited=\"false\"",
                    ));
                }
                (kind, (lo, hi))
            } else if angular {
                (JointKind::Continuous, (-PI, PI))
            } else {
                (kind, (f64::NEG_INFINITY, f64::INFINITY))
            };
            let effort = match (a.numbers("actuatorfrcrange", 2, 2, bad)?, a.flag("actuatorfrclimited", bad)?) {
                (Some(r), Some(true) | None) if r[0] < r[1] => Some(r[0].abs().max(r[1].abs())).filter(|e| *e > 0.0),
                _ => None,
            };
            let info = JointInfo {
                mjcf_type,
                body: name.clone(),
                armature: a.number("armature", bad)?.unwrap_or(0.0),
                reference: unit(a.number("ref", bad)?.unwrap_or(0.0)),
            };
            let last = k + 1 == count;
            let child = if last && pos == Vector3::zeros() {
                let link = self.push_link(name.clone(), inertial.take(), collisions.clone())?;
                body_link = Some(link);
                link
            } else {
                self.push_link(format!("{name}:{jname}"), Some(massless()), Vec::new())?
            };
            let origin = Frame { rotation: at.rotation, position: at.position + at.rotation * pos };
            let axis = if kind == JointKind::Floating || kind == JointKind::Spherical { Vector3::z() } else { axis };
            self.push_joint(jname, kind, prev, child, origin, axis, limits, effort, info)?;
            at = Frame { rotation: Matrix3::identity(), position: -pos };
            prev = child;
        }
        let link = match body_link {
            Some(l) => l,
            None => {
                let link = self.push_link(name.clone(), inertial.take(), collisions)?;
                let info = JointInfo { mjcf_type: "weld", body: name.clone(), armature: 0.0, reference: 0.0 };
                self.push_joint(
                    format!("{name}:weld"),
                    JointKind::Fixed,
                    prev,
                    link,
                    at,
                    Vector3::z(),
                    (0.0, 0.0),
                    None,
                    info,
                )?;
                link
            }
        };
        self.inertia_from_mesh[link] = mesh_note;
        for &c in &self.nodes[node].children {
            if self.nodes[c].tag == "body" {
                // Depth is bounded by the XML reader's MAX_XML_DEPTH.
                self.body(c, link, &class)?;
            }
        }
        Ok(())
    }

    fn inertial(&self, node: usize, body: &str) -> Result<UrdfInertial, Error> {
        let bad = self.bad;
        let n = &self.nodes[node];
        let a = Attrs {
            map: n.attrs.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(),
            what: format!("body `{body}`: <inertial>"),
        };
        let com = a
            .vec3("pos", bad)?
            .ok_or_else(|| bad(format!("{}: no pos", a.what), "give pos=\"x y z\" (m), the centre of mass"))?;
        let mass = a.number("mass", bad)?.ok_or_else(|| bad(format!("{}: no mass", a.what), "give mass (kg)"))?;
        if mass < 0.0 {
            return Err(bad(format!("{}: negative mass {mass} kg", a.what), "give a mass >= 0 kg"));
        }
        let inertia = match (a.vec3("diaginertia", bad)?, a.numbers("fullinertia", 6, 6, bad)?) {
            (Some(d), None) => {
                if d.iter().any(|x| *x < 0.0) {
                    return Err(bad(
                        format!("{}: negative diaginertia", a.what),
                        "give principal moments >= 0 (kg m^2)",
                    ));
                }
                let r = self.orientation(&a)?;
                r * Matrix3::from_diagonal(&d) * r.transpose()
            }
            (None, Some(f)) => {
                if ["quat", "axisangle", "euler", "xyaxes", "zaxis"].iter().any(|k| a.get(k).is_some()) {
                    return Err(bad(
                        format!("{}: fullinertia with an orientation", a.what),
                        "give fullinertia in the body frame without quat/euler/..., or diaginertia with one",
                    ));
                }
                Matrix3::new(f[0], f[3], f[4], f[3], f[1], f[5], f[4], f[5], f[2])
            }
            (Some(_), Some(_)) => {
                return Err(bad(format!("{}: both diaginertia and fullinertia", a.what), "give one of them"));
            }
            (None, None) => {
                return Err(bad(
                    format!("{}: no diaginertia or fullinertia", a.what),
                    "give diaginertia=\"ixx iyy izz\" (kg m^2)",
                ));
            }
        };
        Ok(UrdfInertial { mass, com, inertia })
    }
}

/// A class's or element's attributes, owned.
struct OwnedAttrs {
    map: BTreeMap<String, String>,
}

impl OwnedAttrs {
    fn attrs(&self, what: String) -> Attrs<'_> {
        Attrs { map: self.map.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(), what }
    }
}

fn massless() -> UrdfInertial {
    UrdfInertial { mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros() }
}

/// Resolves the `<default>` tree under `node` into `classes`, `inherited` being the parent's.
fn read_defaults(
    nodes: &[Node],
    node: usize,
    inherited: &BTreeMap<String, BTreeMap<String, String>>,
    top: bool,
    classes: &mut Classes,
    bad: &dyn Fn(String, &str) -> Error,
) -> Result<(), Error> {
    let n = &nodes[node];
    let name = match n.attrs.get("class") {
        Some(c) => c.clone(),
        None if top => ROOT_CLASS.to_string(),
        None => return Err(bad("a nested <default> has no class".into(), "give it class=\"...\"")),
    };
    let mut own = inherited.clone();
    for &c in &n.children {
        let child = &nodes[c];
        if child.tag != "default" {
            let tag = own.entry(child.tag.clone()).or_default();
            for (k, v) in &child.attrs {
                tag.insert(k.clone(), v.clone());
            }
        }
    }
    if classes.insert(name.clone(), own.clone()).is_some() {
        return Err(bad(format!("default class `{name}` is defined twice"), "give every class a unique name"));
    }
    for &c in &n.children {
        if nodes[c].tag == "default" {
            read_defaults(nodes, c, &own, false, classes, bad)?;
        }
    }
    Ok(())
}

impl MjcfTree {
    /// Parses MJCF text; `file` names it in messages and `field` is the scenario field that named
    /// it (e.g. `hand.mjcf`).
    ///
    /// # Errors
    /// Malformed XML, nesting deeper than [`MAX_XML_DEPTH`], an unsupported element (see the
    /// module documentation), a number that is not finite, a degenerate orientation, an undefined
    /// class, a duplicate body or joint name, an `<inertial>` without pos, mass or inertia: each
    /// an [`Error::InvalidField`] naming `field`, the file and the element.
    pub fn parse(text: &str, file: &str, field: &str) -> Result<MjcfTree, Error> {
        let bad = |reason: String, fix: &str| Error::invalid(field, format!("{file}: {reason}"), fix);
        let nodes = read_xml(text, &bad)?;
        let top: Vec<usize> = nodes[0].children.clone();
        let mut compiler = Compiler {
            degree: true,
            eulerseq: *b"xyz",
            autolimits: true,
            from_geom: FromGeom::Auto,
            group_range: (0.0, 5.0),
            meshdir: String::new(),
        };
        let mut classes: Classes = BTreeMap::new();
        let mut meshes = BTreeMap::new();
        let mut defaults_seen = false;
        for &t in &top {
            let n = &nodes[t];
            match n.tag.as_str() {
                "compiler" => {
                    let a = Attrs {
                        map: n.attrs.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(),
                        what: "<compiler>".into(),
                    };
                    match a.get("angle") {
                        None => {}
                        Some("degree") => compiler.degree = true,
                        Some("radian") => compiler.degree = false,
                        Some(v) => return Err(bad(format!("<compiler angle=\"{v}\">"), "write degree or radian")),
                    }
                    if let Some(seq) = a.get("eulerseq") {
                        let b = seq.as_bytes();
                        if b.len() != 3 || !b.iter().all(|c| b"xyzXYZ".contains(c)) {
                            return Err(bad(
                                format!("<compiler eulerseq=\"{seq}\">"),
                                "give three of x, y, z (moving axes) or X, Y, Z (fixed axes)",
                            ));
                        }
                        compiler.eulerseq = [b[0], b[1], b[2]];
                    }
                    if let Some(l) = a.flag("autolimits", &bad)? {
                        compiler.autolimits = l;
                    }
                    compiler.from_geom = match a.get("inertiafromgeom") {
                        None | Some("auto") => compiler.from_geom,
                        Some("true") => FromGeom::Always,
                        Some("false") => FromGeom::Never,
                        Some(v) => {
                            return Err(bad(
                                format!("<compiler inertiafromgeom=\"{v}\">"),
                                "write true, false or auto",
                            ));
                        }
                    };
                    if let Some(r) = a.numbers("inertiagrouprange", 2, 2, &bad)? {
                        compiler.group_range = (r[0], r[1]);
                    }
                    if let Some(d) = a.get("meshdir") {
                        compiler.meshdir =
                            if d.is_empty() || d.ends_with('/') { d.to_string() } else { format!("{d}/") };
                    }
                    let unsupported = [
                        ("coordinate", a.get("coordinate").is_some_and(|v| v != "local")),
                        ("boundmass", a.number("boundmass", &bad)?.is_some_and(|v| v != 0.0)),
                        ("boundinertia", a.number("boundinertia", &bad)?.is_some_and(|v| v != 0.0)),
                        ("balanceinertia", a.get("balanceinertia") == Some("true")),
                        ("settotalmass", a.number("settotalmass", &bad)?.is_some_and(|v| v > 0.0)),
                    ];
                    if let Some((k, _)) = unsupported.iter().find(|(_, set)| *set) {
                        return Err(bad(
                            format!("<compiler {k}> changes the bodies' masses or frames and is not supported"),
                            "remove the attribute (give the inertias and local frames explicitly)",
                        ));
                    }
                }
                "default" => {
                    if defaults_seen {
                        return Err(bad("two top-level <default> elements".into(), "merge them into one"));
                    }
                    defaults_seen = true;
                    read_defaults(&nodes, t, &BTreeMap::new(), true, &mut classes, &bad)?;
                }
                "asset" => {
                    for &c in &n.children {
                        let m = &nodes[c];
                        if m.tag == "mesh"
                            && let Some(file) = m.attrs.get("file")
                        {
                            // MuJoCo names an unnamed mesh after its file name without extension.
                            let name = m.attrs.get("name").cloned().unwrap_or_else(|| {
                                let base = file.rsplit('/').next().unwrap_or(file);
                                base.rsplit_once('.').map(|(s, _)| s.to_string()).unwrap_or_else(|| base.to_string())
                            });
                            meshes.insert(name, file.clone());
                        }
                    }
                }
                tag @ ("tendon" | "equality") => {
                    if let Some(&c) = n.children.first() {
                        let e = &nodes[c];
                        let label = e.attrs.get("name").map(|s| format!(" `{s}`")).unwrap_or_default();
                        return Err(bad(
                            format!(
                                "<{tag}> <{}>{label}: {} are not supported (a finger is a chain of independent hinges)",
                                e.tag,
                                if tag == "tendon" { "tendons" } else { "equality constraints" }
                            ),
                            "remove the coupling from the file (the joints become independent)",
                        ));
                    }
                }
                "include" => {
                    return Err(bad(
                        format!(
                            "<include file=\"{}\"> is not supported",
                            n.attrs.get("file").map(String::as_str).unwrap_or("")
                        ),
                        "paste the included file's content in place",
                    ));
                }
                _ => {}
            }
        }
        classes.entry(ROOT_CLASS.to_string()).or_default();
        let mut reader = Reader {
            nodes: &nodes,
            classes,
            compiler,
            meshes,
            bad: &bad,
            links: Vec::new(),
            joints: Vec::new(),
            joint_info: Vec::new(),
            inertia_from_mesh: Vec::new(),
            unnamed: 0,
        };
        // The world body: link 0, with the static geoms (a palm that is part of the world).
        let worlds: Vec<usize> = top.iter().copied().filter(|&t| nodes[t].tag == "worldbody").collect();
        let mut world_collisions = Vec::new();
        for &w in &worlds {
            world_collisions.extend(reader.geoms(w, "world", ROOT_CLASS)?.0);
        }
        reader.push_link("world".into(), None, world_collisions)?;
        for &w in &worlds {
            for &c in &nodes[w].children {
                match nodes[c].tag.as_str() {
                    "body" => reader.body(c, 0, ROOT_CLASS)?,
                    tag @ ("frame" | "replicate" | "attach" | "composite" | "flexcomp" | "include") => {
                        return Err(bad(
                            format!("<worldbody>: <{tag}> is not supported"),
                            "write the bodies it stands for out in the file (MuJoCo's saved XML does)",
                        ));
                    }
                    _ => {}
                }
            }
        }
        let Reader { links, joints, joint_info, inertia_from_mesh, .. } = reader;
        let mut parent_joint = vec![None; links.len()];
        let mut child_joints = vec![Vec::new(); links.len()];
        for (k, j) in joints.iter().enumerate() {
            parent_joint[j.child] = Some(k);
            child_joints[j.parent].push(k);
        }
        let tree = UrdfTree { file: file.to_string(), links, joints, parent_joint, child_joints };
        Ok(MjcfTree { tree, joint_info, inertia_from_mesh })
    }

    /// The hand described by `spec` (links are bodies: `root_link` and each `tip_link` name
    /// bodies). `field` is the scenario field that named the file, for messages.
    ///
    /// # Errors
    /// What [`UrdfTree::hand`] refuses, and, on a finger: a slide, ball or free joint; a joint with
    /// a nonzero `armature` or `ref`; a body whose inertia would come from a mesh geom; a body
    /// without `<inertial>` and without a geom with mass (unless [`MissingInertia::Zero`]).
    pub fn hand(&self, spec: &UrdfHandSpec, field: &str) -> Result<HandModel, Error> {
        let t = &self.tree;
        let bad = |reason: String, fix: &str| Error::invalid(field, format!("{}: {reason}", t.file), fix);
        if let Some(root) = t.link_index(&spec.root_link) {
            for f in &spec.fingers {
                let Some(chain) = t.link_index(&f.tip_link).and_then(|tip| t.chain(root, tip)) else { continue };
                for &j in &chain {
                    let info = &self.joint_info[j];
                    let joint = &t.joints[j];
                    if matches!(info.mjcf_type, "slide" | "ball" | "free") {
                        return Err(bad(
                            format!(
                                "finger `{}`: body `{}` has {} joint `{}`; a finger's joints must be hinges",
                                f.name, info.body, info.mjcf_type, joint.name
                            ),
                            "make the joint a hinge (or remove it to weld the body), or choose another tip body",
                        ));
                    }
                    if info.armature != 0.0 || info.reference != 0.0 {
                        return Err(bad(
                            format!(
                                "finger `{}`: joint `{}` has armature {} kg m^2 and ref {} rad; rotor inertia and reference angles are not part of the hand's model",
                                f.name, joint.name, info.armature, info.reference
                            ),
                            "set armature=\"0\" and ref=\"0\" on the joint (and its class)",
                        ));
                    }
                    if joint.kind == JointKind::Fixed {
                        continue;
                    }
                    // The bodies moving with this joint: its child and everything welded to it.
                    let mut stack = vec![joint.child];
                    while let Some(l) = stack.pop() {
                        let link = &t.links[l];
                        if link.inertial.is_none() {
                            if let Some(geom) = &self.inertia_from_mesh[l] {
                                return Err(bad(
                                    format!(
                                        "finger `{}`: body `{}` has no <inertial>, and its inertia would be inferred from mesh geom `{geom}`, which is not read",
                                        f.name, link.name
                                    ),
                                    "add <inertial pos mass diaginertia> to the body (MuJoCo's compiled body_mass, body_ipos, body_iquat, body_inertia)",
                                ));
                            }
                            if spec.missing_inertia == MissingInertia::Error {
                                return Err(bad(
                                    format!(
                                        "finger `{}`: body `{}` moves with the finger but has no <inertial> and no geom with mass",
                                        f.name, link.name
                                    ),
                                    "add <inertial pos mass diaginertia> to the body, or set `hand.missing_inertia = \"zero\"` to take it as massless",
                                ));
                            }
                        }
                        stack.extend(
                            t.child_joints[l]
                                .iter()
                                .filter(|&&c| t.joints[c].kind == JointKind::Fixed)
                                .map(|&c| t.joints[c].child),
                        );
                    }
                }
            }
        }
        t.hand(spec, field)
    }
}

#[cfg(test)]
#[path = "mjcf_tests.rs"]
mod tests;
