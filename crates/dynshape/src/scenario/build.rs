//! From a scenario description to the constant models: validation with field names, defaults,
//! and the construction of the hand, object, contacts and task frame.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector2, Vector3};

use super::schema::{ContactSpec, FingerSpec, LinkSpec, Scenario, ShapeSpec, TaskSpec};
use crate::accuracy::output_controllability::NConvention;
use crate::error::{Error, num};
use crate::hand::{FingerModel, HandModel, LinkModel};
use crate::object::mesh::{self, MeshFormat, MeshSource, TriMesh};
use crate::object::polygon::{Polygon, regular_polygon};
use crate::object::polyhedron::Polyhedron;
use crate::object::{ObjectModel, Shape, SurfacePoint};
use crate::rotation::{from_rpy, rot_z};
use crate::space::{Dimension, Restriction};
use crate::system::{ContactModel, ObjectPose, SystemModel, TaskFrame, TaskOutput};

/// How far a contact given as a point may lie from the surface, m.
pub const CONTACT_SURFACE_TOLERANCE: f64 = 1e-6;

/// The models built from a scenario.
#[derive(Debug, Clone)]
pub struct BuiltScenario {
    /// The manipulation system.
    pub model: SystemModel,
    /// The object pose of the scenario.
    pub pose: ObjectPose,
    /// The object's centre of mass in the shape frame, m.
    pub com_in_shape: Vector3<f64>,
    /// The scenario with every derived default (centre of mass, inertia) written in.
    pub resolved: Scenario,
    /// Per contact, the distance (m) from the contact's given `point` to the surface point it was
    /// projected to (0 for contacts given by face).
    pub contact_projection_m: Vec<f64>,
    /// The torque series of `disturbance.series_file`, read and checked by [`build`].
    pub disturbance_series: Option<crate::simulation::disturbance::TorqueSeries>,
}

/// Largest accepted `|gravity|`, m/s^2 (about 100 g): a plausibility bound that also keeps the
/// gravity torques far from overflow.
pub const MAX_GRAVITY_M_S2: f64 = 1e3;

/// Accepted range of `analysis.convention.time_unit_s`, s: block `k` of N (eq. (12)) carries
/// `time_unit^(2k)`, so a unit far from the grasp's time scales overflows or vanishes.
pub const TIME_UNIT_RANGE_S: [f64; 2] = [1e-6, 1e3];

fn finite(v: f64, field: &str) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(field, format!("{v} is not a finite number"), "give a finite number"))
    }
}

fn positive(v: f64, field: &str, unit: &str) -> Result<f64, Error> {
    finite(v, field)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(
            field,
            format!("must be positive, got {} {unit}", num(v)),
            format!("give a value > 0 {unit}"),
        ))
    }
}

/// An inertia tensor written in a scenario (kg m^2, about the body's centre of mass, body frame):
/// 3 values are the principal moments `[ixx, iyy, izz]` along the frame's axes, 6 values
/// `[ixx, iyy, izz, ixy, ixz, iyz]` the tensor's entries (as URDF's `<inertia>` attributes, so
/// `ixy = -∫ x y dm`). The tensor must be symmetric positive semi-definite and its principal moments
/// must satisfy the triangle inequality (each at most the sum of the other two), as every rigid
/// body's do; a thin rod's `[0, I, I]` is allowed.
pub fn inertia_tensor(v: &[f64], field: &str) -> Result<Matrix3<f64>, Error> {
    let t = match *v {
        [ixx, iyy, izz] => Matrix3::from_diagonal(&Vector3::new(ixx, iyy, izz)),
        [ixx, iyy, izz, ixy, ixz, iyz] => Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        _ => {
            return Err(Error::invalid(
                field,
                format!("an inertia needs 3 or 6 values, got {}", v.len()),
                "give [ixx, iyy, izz] (principal moments) or [ixx, iyy, izz, ixy, ixz, iyz], kg m^2",
            ));
        }
    };
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(Error::invalid(field, format!("inertia entry {x} is not finite"), "give finite values in kg m^2"));
    }
    let moments = nalgebra::SymmetricEigen::new(t).eigenvalues;
    let scale = moments.amax();
    let tol = 1e-9 * scale;
    let (lo, sum) = (moments.min(), moments.sum());
    if lo < -tol {
        return Err(Error::invalid(
            field,
            format!("the inertia tensor has a negative principal moment ({lo:e} kg m^2)"),
            "give the tensor about the centre of mass with non-negative principal moments",
        ));
    }
    if let Some(m) = moments.iter().find(|m| **m > sum - **m + tol) {
        return Err(Error::invalid(
            field,
            format!(
                "the principal moments {moments:?} violate the triangle inequality: {m:e} exceeds the sum of the other two"
            ),
            "check the values (a rigid body's moments satisfy I_a <= I_b + I_c), and that products of inertia are tensor entries",
        ));
    }
    Ok(t)
}

fn non_negative(v: f64, field: &str, unit: &str) -> Result<f64, Error> {
    finite(v, field)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(
            field,
            format!("must not be negative, got {} {unit}", num(v)),
            format!("give a value >= 0 {unit}"),
        ))
    }
}

/// Largest accepted friction coefficient (issue 12): rubber on dry surfaces reaches about 2; past
/// 10 the cone is a half-space for every purpose, and absurd values overflow the friction margins.
const MAX_FRICTION_COEFFICIENT: f64 = 10.0;

/// Largest accepted fingertip radius, m (issue 12): no hand has a fingertip a metre wide, and
/// absurd radii overflow the placement's distances.
const MAX_TIP_RADIUS_M: f64 = 1.0;

/// Largest accepted force, N (issue 12): the internal force and the grip force. A robot hand
/// squeezes with at most a few hundred newtons; absurd forces overflow the friction margins
/// (1e300 N printed a margin of -inf).
pub const MAX_FORCE_N: f64 = 1e6;

/// Largest accepted mass, kg (issue 12): an object or a link; a car is 1e3 kg. Bounds the
/// gravity wrench and the inertia matrices so that their products stay finite.
pub const MAX_MASS_KG: f64 = 1e4;

/// Largest accepted density, kg/m^3 (issue 12): osmium, the densest element, is 2.3e4.
pub const MAX_DENSITY_KG_M3: f64 = 1e5;

/// Largest accepted linear density of the hand's links, kg/m (issue 12).
pub const MAX_LINE_DENSITY_KG_M: f64 = 1e4;

/// Largest accepted moment of inertia, kg m^2 (issue 12): a 1e4 kg mass at 1 m.
pub const MAX_INERTIA_KG_M2: f64 = 1e4;

/// Largest accepted length, m (issue 12): a link, a polygon's circumradius, a prism's depth. A
/// hand's links are centimetres long; absurd lengths overflow the Jacobians and the inertias.
pub const MAX_LENGTH_M: f64 = 10.0;

/// Largest accepted joint torque limit (`effort`), N m (issue 12).
pub const MAX_TORQUE_NM: f64 = 1e6;

/// `v` when it is at most `max` (a plausibility bound), else an error naming `field`.
fn at_most(v: f64, max: f64, field: &str, unit: &str) -> Result<f64, Error> {
    if v <= max {
        Ok(v)
    } else {
        let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
        Err(Error::invalid(
            field,
            format!("{:e}{unit} is past the plausible bound {}{unit}", v, num(max)),
            format!("give a value <= {}{unit}", num(max)),
        ))
    }
}

/// A point of `dim` components (2 planar: z = 0) as a 3-vector.
fn point(v: &[f64], dim: Dimension, field: &str) -> Result<Vector3<f64>, Error> {
    let n = dim.point_dim();
    if v.len() != n {
        return Err(Error::invalid(
            field,
            format!("has {} components, a {} scenario needs {n}", v.len(), dim_name(dim)),
            format!("write {n} numbers in metres"),
        ));
    }
    for (k, x) in v.iter().enumerate() {
        finite(*x, &format!("{field}.{k}"))?;
    }
    Ok(if n == 2 { Vector3::new(v[0], v[1], 0.0) } else { Vector3::new(v[0], v[1], v[2]) })
}

/// A position (m), as [`point`], each coordinate within [`MAX_LENGTH_M`] of the origin: a hand
/// scene is metres across, and a coordinate of 1e10 m would overflow the planner's products.
fn position(v: &[f64], dim: Dimension, field: &str) -> Result<Vector3<f64>, Error> {
    let p = point(v, dim, field)?;
    for (k, x) in v.iter().enumerate() {
        if x.abs() > MAX_LENGTH_M {
            return Err(Error::invalid(
                format!("{field}.{k}"),
                format!("{x:e} m is past the plausible bound of {} m from the origin", num(MAX_LENGTH_M)),
                format!("give a coordinate within +-{} m (the scene's unit is the metre)", num(MAX_LENGTH_M)),
            ));
        }
    }
    Ok(p)
}

fn vec3(v: &[f64], field: &str) -> Result<Vector3<f64>, Error> {
    if v.len() != 3 {
        return Err(Error::invalid(field, format!("has {} components, needs 3", v.len()), "write 3 numbers"));
    }
    for (k, x) in v.iter().enumerate() {
        finite(*x, &format!("{field}.{k}"))?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn dim_name(dim: Dimension) -> &'static str {
    match dim {
        Dimension::Planar => "planar",
        Dimension::Spatial => "spatial",
    }
}

/// A rotation: planar `[angle]` about z, spatial roll-pitch-yaw.
fn rotation(v: &[f64], dim: Dimension, field: &str) -> Result<Matrix3<f64>, Error> {
    match dim {
        Dimension::Planar => {
            if v.len() != 1 {
                return Err(Error::invalid(
                    field,
                    format!("has {} components, a planar rotation is one angle", v.len()),
                    "write `[angle]` in rad",
                ));
            }
            Ok(rot_z(finite(v[0], field)?))
        }
        Dimension::Spatial => Ok(from_rpy(&vec3(v, field).map_err(|_| {
            Error::invalid(field, "a spatial rotation needs roll, pitch and yaw", "write `[roll, pitch, yaw]` in rad")
        })?)),
    }
}

fn zero_rotation(dim: Dimension) -> Vec<f64> {
    vec![0.0; if dim == Dimension::Planar { 1 } else { 3 }]
}

impl Scenario {
    /// Fill in every default that does not need the geometry (the centre of mass and inertia of
    /// the object are filled in by [`build`]).
    pub fn resolve(&mut self) {
        let dim = self.dimension;
        let n = dim.point_dim();
        self.gravity.get_or_insert_with(|| vec![0.0; n]);
        let density = self.hand.line_density;
        for (i, f) in self.hand.fingers.iter_mut().enumerate() {
            f.name.get_or_insert_with(|| format!("finger{i}"));
            if f.tip_link.is_none() {
                f.base_rotation.get_or_insert_with(|| zero_rotation(dim));
            }
            for l in f.links.iter_mut() {
                if dim == Dimension::Planar {
                    l.axis.get_or_insert_with(|| vec![0.0, 0.0, 1.0]);
                }
                let mass = *l.mass.get_or_insert(density * l.length);
                l.com.get_or_insert_with(|| vec![0.5 * l.length, 0.0, 0.0]);
                let i_rod = mass * l.length * l.length / 12.0;
                l.inertia.get_or_insert_with(|| vec![0.0, i_rod, i_rod]);
                l.limits.get_or_insert_with(|| vec![-PI, PI]);
            }
        }
        self.object.pose.rotation.get_or_insert_with(|| zero_rotation(dim));
        let mu = self.grasp.mu;
        for c in self.grasp.contacts.iter_mut() {
            c.mu.get_or_insert(mu);
        }
        self.task.rotation.get_or_insert_with(|| zero_rotation(dim));
        if self.task.precision_plane.is_none() {
            self.task.precision_axis.get_or_insert_with(|| "x".to_string());
        }
        if let ShapeSpec::Mesh { units, scale, sharp_edge_deg, edge_clearance_m, contact_tolerance_m, .. } =
            &mut self.object.shape
        {
            if scale.is_none() {
                units.get_or_insert_with(|| "m".to_string());
            }
            sharp_edge_deg.get_or_insert(mesh::DEFAULT_SHARP_EDGE_DEG);
            edge_clearance_m.get_or_insert(mesh::DEFAULT_EDGE_CLEARANCE_M);
            contact_tolerance_m.get_or_insert(mesh::DEFAULT_CONTACT_TOLERANCE_M);
        }
    }
}

fn build_link(l: &LinkSpec, dim: Dimension, density: f64, field: &str) -> Result<LinkModel, Error> {
    let length = finite(l.length, &format!("{field}.length"))?;
    // A link with its own joint origin may put its offsets there (URDF style) and have no length.
    let has_origin = l.origin_xyz.is_some() || l.origin_rpy.is_some();
    if length < 0.0 || (length == 0.0 && !has_origin) {
        return Err(Error::invalid(
            format!("{field}.length"),
            format!(
                "a link must have a positive length, got {length} m (a zero-length link has no fingertip and a singular Jacobian)"
            ),
            "give the link's length in metres, > 0",
        ));
    }
    let length = at_most(length, MAX_LENGTH_M, &format!("{field}.length"), "m")?;
    let axis = match &l.axis {
        Some(a) => vec3(a, &format!("{field}.axis"))?,
        None if dim == Dimension::Planar => Vector3::z(),
        None => {
            return Err(Error::invalid(
                format!("{field}.axis"),
                "missing: a spatial link needs its joint axis",
                "write `axis = [x, y, z]` in the parent link's frame",
            ));
        }
    };
    if axis.norm() < 1e-12 {
        return Err(Error::invalid(
            format!("{field}.axis"),
            "the joint axis is the zero vector",
            "give a non-zero direction",
        ));
    }
    let axis = axis.normalize();
    if dim == Dimension::Planar && (axis.x.abs() > 1e-12 || axis.y.abs() > 1e-12) {
        return Err(Error::invalid(
            format!("{field}.axis"),
            "in a planar scenario every joint turns about z",
            "use `axis = [0, 0, 1]` or drop the field",
        ));
    }
    let mass_field = format!("{field}.mass");
    let mass =
        at_most(non_negative(l.mass.unwrap_or(density * length), &mass_field, "kg")?, MAX_MASS_KG, &mass_field, "kg")?;
    let com = match &l.com {
        Some(c) => vec3(c, &format!("{field}.com"))?,
        None => Vector3::new(0.5 * length, 0.0, 0.0),
    };
    let i_rod = mass * length * length / 12.0;
    let inertia = match &l.inertia {
        Some(i) if i.len() == 3 => {
            let v = vec3(i, &format!("{field}.inertia"))?;
            for k in 0..3 {
                let f = format!("{field}.inertia.{k}");
                at_most(non_negative(v[k], &f, "kg m^2")?, MAX_INERTIA_KG_M2, &f, "kg m^2")?;
            }
            Matrix3::from_diagonal(&v)
        }
        Some(i) => inertia_tensor(i, &format!("{field}.inertia"))?,
        None => Matrix3::from_diagonal(&Vector3::new(0.0, i_rod, i_rod)),
    };
    let origin = match &l.origin_xyz {
        Some(v) => vec3(v, &format!("{field}.origin_xyz"))?,
        None => Vector3::zeros(),
    };
    let origin_rpy = match &l.origin_rpy {
        Some(v) => vec3(v, &format!("{field}.origin_rpy"))?,
        None => Vector3::zeros(),
    };
    if dim == Dimension::Planar && (origin.z != 0.0 || origin_rpy.x != 0.0 || origin_rpy.y != 0.0) {
        return Err(Error::invalid(
            field,
            "in a planar scenario a joint origin stays in the plane: origin_xyz's z and origin_rpy's roll and pitch must be 0",
            "write `origin_xyz = [x, y, 0]` and `origin_rpy = [0, 0, yaw]`",
        ));
    }
    let effort_limit = match l.effort {
        Some(e) => {
            let f = format!("{field}.effort");
            Some(at_most(positive(e, &f, "N m")?, MAX_TORQUE_NM, &f, "N m")?)
        }
        None => None,
    };
    let limits = match &l.limits {
        Some(v) if v.len() == 2 => {
            let lo = finite(v[0], &format!("{field}.limits.0"))?;
            let hi = finite(v[1], &format!("{field}.limits.1"))?;
            if lo >= hi {
                return Err(Error::invalid(
                    format!("{field}.limits"),
                    format!("lower limit {lo} rad is not below upper limit {hi} rad"),
                    "write `[lower, upper]` with lower < upper",
                ));
            }
            (lo, hi)
        }
        Some(_) => {
            return Err(Error::invalid(
                format!("{field}.limits"),
                "needs two numbers",
                "write `[lower, upper]` in rad",
            ));
        }
        None => (-PI, PI),
    };
    Ok(LinkModel {
        name: l.name.clone().unwrap_or_default(),
        origin,
        // Only a given rotation is computed: the paper's links keep the exact identity.
        origin_rotation: if l.origin_rpy.is_some() { from_rpy(&origin_rpy) } else { Matrix3::identity() },
        joint_axis: axis,
        length,
        mass,
        com,
        inertia,
        limits,
        effort_limit,
    })
}

fn build_finger(f: &FingerSpec, i: usize, dim: Dimension, density: f64) -> Result<FingerModel, Error> {
    let field = format!("hand.fingers.{i}");
    if f.tip_link.is_some() {
        return Err(Error::invalid(
            format!("{field}.tip_link"),
            "a tip link needs a URDF hand",
            "set `hand.urdf` (and `hand.root_link`), or drop `tip_link`",
        ));
    }
    if f.links.is_empty() {
        return Err(Error::invalid(
            format!("{field}.links"),
            "a finger needs at least one link",
            "add `[[hand.fingers.links]]` tables",
        ));
    }
    let base_position = position(&f.base, dim, &format!("{field}.base"))?;
    let base_rotation =
        rotation(f.base_rotation.as_deref().unwrap_or(&zero_rotation(dim)), dim, &format!("{field}.base_rotation"))?;
    let links = f
        .links
        .iter()
        .enumerate()
        .map(|(k, l)| build_link(l, dim, density, &format!("{field}.links.{k}")))
        .collect::<Result<Vec<_>, _>>()?;
    let name = f.name.clone().unwrap_or_else(|| format!("finger{i}"));
    let mut finger = FingerModel::new(name, base_position, base_rotation, links, f.elbow);
    finger.joint_angles =
        given_joint_angles(f.joint_angles.as_deref(), finger.dof(), &format!("{field}.joint_angles"))?;
    finger.tip_offset = tip_offset(f, dim, &field)?;
    finger.tip_radius = tip_radius(f, &field)?;
    Ok(finger)
}

/// Given joint angles (rad): one finite value per joint.
fn given_joint_angles(v: Option<&[f64]>, joints: usize, field: &str) -> Result<Option<Vec<f64>>, Error> {
    let Some(v) = v else { return Ok(None) };
    if v.len() != joints {
        return Err(Error::invalid(
            field,
            format!("{} angles for a finger with {joints} joints", v.len()),
            format!("give {joints} joint angles (rad), one per link, or remove the field"),
        ));
    }
    for (k, a) in v.iter().enumerate() {
        finite(*a, &format!("{field}.{k}"))?;
    }
    Ok(Some(v.to_vec()))
}

fn tip_offset(f: &FingerSpec, dim: Dimension, field: &str) -> Result<Vector3<f64>, Error> {
    let Some(v) = &f.tip_offset else {
        return Ok(Vector3::zeros());
    };
    let offset = vec3(v, &format!("{field}.tip_offset"))?;
    if dim == Dimension::Planar && f.tip_link.is_none() && offset.z != 0.0 {
        return Err(Error::invalid(
            format!("{field}.tip_offset"),
            "in a planar scenario the fingertip stays in the plane",
            "write `tip_offset = [x, y, 0]`",
        ));
    }
    Ok(offset)
}

fn tip_radius(f: &FingerSpec, field: &str) -> Result<f64, Error> {
    let field = format!("{field}.tip_radius");
    at_most(non_negative(f.tip_radius.unwrap_or(0.0), &field, "m")?, MAX_TIP_RADIUS_M, &field, "m")
}

/// The work and memory of parsing the file `path` (named by `field`), estimated from its size
/// before it is read (issue 12): a mesh's triangles and vertices, its BVH and a URDF's links and
/// joints grow with the file.
fn check_file_budget(
    s: &Scenario,
    path: &str,
    field: &str,
    work_per_byte: u64,
    bytes_per_byte: u64,
) -> Result<(), Error> {
    let Some(len) = super::assets::asset_len(&s.assets, path) else { return Ok(()) };
    let estimate = crate::budget::Estimate::items(Some(len), work_per_byte, bytes_per_byte);
    s.limits.budget().check(field, estimate, "give a smaller file (a coarser mesh)")
}

/// Built-in meshes parsed so far, by path and scale (see [`super::assets::ParsedBuiltins`]).
static BUILTIN_MESHES: super::assets::ParsedBuiltins<TriMesh> = super::assets::ParsedBuiltins::new();

/// Built-in URDFs parsed so far, by path.
static BUILTIN_URDFS: super::assets::ParsedBuiltins<crate::hand::urdf::UrdfTree> = super::assets::ParsedBuiltins::new();

/// The parsed URDF of `hand.urdf` (at `path`) and the hand specification the scenario gives.
fn urdf_tree_and_spec(
    s: &Scenario,
    path: &str,
) -> Result<(crate::hand::urdf::UrdfTree, crate::hand::urdf::UrdfHandSpec), Error> {
    use crate::hand::urdf::{UrdfFingerSpec, UrdfHandSpec, UrdfTree};
    let dim = s.dimension;
    check_file_budget(
        s,
        path,
        "hand.urdf",
        crate::budget::cost::URDF_FILE_BYTE,
        crate::budget::cost::URDF_BYTES_PER_FILE_BYTE,
    )?;
    let parse = || {
        let bytes = super::assets::read_asset(&s.assets, path, "hand.urdf")?;
        let file = s.assets.display(path);
        let text = String::from_utf8(bytes)
            .map_err(|_| Error::invalid("hand.urdf", format!("{file} is not UTF-8 text"), "give a URDF (XML) file"))?;
        UrdfTree::parse(&text, &file, "hand.urdf")
    };
    let tree = match s.assets {
        super::assets::AssetRoot::Builtin => BUILTIN_URDFS.get_or_parse(path, 0, parse)?,
        super::assets::AssetRoot::Dir(_) => parse()?,
    };
    let root_link = s.hand.root_link.clone().ok_or_else(|| {
        Error::invalid(
            "hand.root_link",
            "missing: a URDF hand needs its root link",
            "write `root_link = \"<link name>\"`",
        )
    })?;
    let (root_position, root_rotation) = match &s.hand.root_pose {
        Some(p) => (
            vec3(&p.position, "hand.root_pose.position")?,
            rotation(p.rotation.as_deref().unwrap_or(&[0.0; 3]), Dimension::Spatial, "hand.root_pose.rotation")?,
        ),
        None => (Vector3::zeros(), Matrix3::identity()),
    };
    let mut fingers = Vec::with_capacity(s.hand.fingers.len());
    for (i, f) in s.hand.fingers.iter().enumerate() {
        let field = format!("hand.fingers.{i}");
        if !f.links.is_empty() || !f.base.is_empty() || f.base_rotation.is_some() {
            return Err(Error::invalid(
                &field,
                "a finger of a URDF hand takes its base and links from the file",
                "drop `base`, `base_rotation` and `links` (give `tip_link`)",
            ));
        }
        let tip_link = f.tip_link.clone().ok_or_else(|| {
            Error::invalid(format!("{field}.tip_link"), "missing", "name the URDF link that carries the fingertip")
        })?;
        fingers.push(UrdfFingerSpec {
            name: f.name.clone().unwrap_or_else(|| format!("finger{i}")),
            tip_link,
            tip_offset: tip_offset(f, dim, &field)?,
            tip_radius: tip_radius(f, &field)?,
            elbow: f.elbow,
        });
    }
    let spec = UrdfHandSpec {
        root_link,
        root_position,
        root_rotation,
        fingers,
        missing_inertia: s.hand.missing_inertia.unwrap_or_default(),
    };
    Ok((tree, spec))
}

/// The collision geometry of the scenario's hand `hand` (built from `s` by [`build`]): a URDF
/// hand's `<collision>` elements ([`crate::hand::urdf::UrdfTree::collision_geometry`]), or
/// capsules along the links of a chain-built hand.
///
/// # Errors
/// The URDF cannot be read (as in [`build`]).
pub fn hand_collision_geometry(
    s: &Scenario,
    hand: &crate::hand::HandModel,
    options: &crate::hand::collision::CollisionOptions,
) -> Result<crate::hand::collision::HandCollisionGeometry, Error> {
    match &s.hand.urdf {
        Some(path) => {
            let (tree, spec) = urdf_tree_and_spec(s, path)?;
            Ok(tree.collision_geometry(&spec, hand, options))
        }
        None => Ok(crate::hand::collision::HandCollisionGeometry::segment_capsules(hand, options)),
    }
}

/// The fingers of a URDF hand (`hand.urdf`): read the file through the scenario's assets, cut
/// each finger out by its tip link ([`crate::hand::urdf`]). In a planar scenario every joint
/// axis must be along the hand's z and every joint and fingertip in the z = 0 plane.
fn build_urdf_fingers(s: &Scenario, path: &str) -> Result<Vec<FingerModel>, Error> {
    let dim = s.dimension;
    let (tree, spec) = urdf_tree_and_spec(s, path)?;
    let mut hand = tree.hand(&spec, "hand.urdf")?;
    for (i, (finger, f)) in hand.fingers.iter_mut().zip(&s.hand.fingers).enumerate() {
        finger.joint_angles =
            given_joint_angles(f.joint_angles.as_deref(), finger.dof(), &format!("hand.fingers.{i}.joint_angles"))?;
    }
    if dim == Dimension::Planar {
        for (i, f) in hand.fingers.iter().enumerate() {
            let kin = crate::hand::kinematics::forward_kinematics(f, &vec![0.0; f.dof()]);
            let off_axis = kin.joint_axes.iter().any(|a| a.x.abs() > 1e-12 || a.y.abs() > 1e-12);
            let off_plane = kin.joint_origins.iter().chain([&kin.tip]).any(|p| p.z.abs() > 1e-12);
            if off_axis || off_plane {
                return Err(Error::invalid(
                    format!("hand.fingers.{i}"),
                    format!(
                        "{}: in a planar scenario the finger's joint axes must be along z and its joints and tip in the z = 0 plane of the hand frame",
                        tree.file
                    ),
                    "use a spatial scenario, or a root_pose that puts the finger's plane of motion on z = 0",
                ));
            }
        }
    }
    Ok(hand.fingers)
}

fn vertices2(v: &[Vec<f64>], field: &str) -> Result<Vec<Vector2<f64>>, Error> {
    v.iter()
        .enumerate()
        .map(|(k, p)| position(p, Dimension::Planar, &format!("{field}.{k}")).map(|p| Vector2::new(p.x, p.y)))
        .collect()
}

fn wrong_dim(dim: Dimension, kind: &str) -> Error {
    Error::invalid(
        "object.shape.kind",
        format!("`{kind}` does not fit a {} scenario", dim_name(dim)),
        match dim {
            Dimension::Planar => "use `polygon` or `regular_polygon`, or set `dimension = \"spatial\"`",
            Dimension::Spatial => "use `box`, `prism`, `convex_polyhedron` or `mesh`, or set `dimension = \"planar\"`",
        },
    )
}

/// Build the object; returns it and its centre of mass in the shape frame.
/// Check a polygon or point set of `n` vertices against the scenario's budget before it is made:
/// the simplicity and hull tests compare every pair of vertices.
fn check_vertex_count(s: &Scenario, field: &str, n: usize) -> Result<(), Error> {
    use crate::budget::{Estimate, cost, product};
    let n = n as u64;
    let estimate = Estimate {
        work: product(&[n, n, cost::POLYGON_VERTEX_PAIR]),
        bytes: n.checked_mul(cost::POLYGON_VERTEX_BYTES),
    };
    s.limits.budget().check(field, estimate, "give fewer vertices (a smooth outline needs a few hundred at most)")
}

/// The linear prediction of the white-noise scatter sums one term per sample period over the
/// horizon, by doubling (one step per binary digit of the count): check that the count is
/// representable (a huge horizon or a tiny period would otherwise saturate it) and its cost
/// against the scenario's budget.
fn check_prediction_periods(s: &Scenario) -> Result<(), Error> {
    use crate::budget::{Estimate, cost};
    let d = &s.disturbance;
    if !(d.horizon_s.is_finite() && d.sample_period_s.is_finite() && d.sample_period_s > 0.0) {
        // Refused with its own message by the disturbance model's validation.
        return Ok(());
    }
    let periods = crate::budget::count_of((d.horizon_s / d.sample_period_s).round());
    let doublings = periods.map(|n| u64::from(u64::BITS - n.leading_zeros()));
    s.limits.budget().check(
        "disturbance.horizon_s",
        Estimate::items(doublings, cost::PREDICTION_DOUBLING, 0),
        &format!(
            "give a shorter disturbance.horizon_s (now {} s) or a longer disturbance.sample_period_s (now {} s)",
            num(d.horizon_s),
            num(d.sample_period_s)
        ),
    )
}

fn build_object(s: &Scenario) -> Result<(ObjectModel, Vector3<f64>), Error> {
    let dim = s.dimension;
    let o = &s.object;
    match &o.shape {
        ShapeSpec::Polygon { vertices }
        | ShapeSpec::Prism { vertices, .. }
        | ShapeSpec::ConvexPolyhedron { vertices } => {
            check_vertex_count(s, "object.shape.vertices", vertices.len())?;
        }
        ShapeSpec::RegularPolygon { sides, .. } => check_vertex_count(s, "object.shape.sides", *sides)?,
        ShapeSpec::Box { .. } | ShapeSpec::Mesh { .. } => {}
    }
    if matches!(o.shape, ShapeSpec::Mesh { .. }) && dim == Dimension::Spatial {
        return build_mesh_object(s);
    }
    if o.density.is_some() {
        return Err(Error::invalid(
            "object.density",
            "a density is only taken by `mesh` objects",
            "give the object's `mass` in kg instead",
        ));
    }
    let mass = match o.mass {
        Some(m) => at_most(positive(m, "object.mass", "kg")?, MAX_MASS_KG, "object.mass", "kg")?,
        None => {
            return Err(Error::invalid("object.mass", "missing", "give the object's mass in kg, e.g. `mass = 0.066`"));
        }
    };
    let field = "object.shape";
    match (&o.shape, dim) {
        (ShapeSpec::Polygon { .. } | ShapeSpec::RegularPolygon { .. }, Dimension::Planar) => {
            let polygon = match &o.shape {
                ShapeSpec::Polygon { vertices } => {
                    Polygon::new(vertices2(vertices, &format!("{field}.vertices"))?, &format!("{field}.vertices"))?
                }
                ShapeSpec::RegularPolygon { sides, circumradius, first_vertex_angle } => {
                    if *sides < 3 {
                        return Err(Error::invalid(
                            format!("{field}.sides"),
                            format!("a polygon needs at least 3 sides, got {sides}"),
                            "give sides >= 3",
                        ));
                    }
                    let f = format!("{field}.circumradius");
                    at_most(positive(*circumradius, &f, "m")?, MAX_LENGTH_M, &f, "m")?;
                    Polygon::new(
                        regular_polygon(
                            *sides,
                            *circumradius,
                            finite(*first_vertex_angle, &format!("{field}.first_vertex_angle"))?,
                        ),
                        field,
                    )?
                }
                _ => unreachable!("matched above"),
            };
            let com = match &o.com {
                Some(c) => {
                    let p = position(c, dim, "object.com")?;
                    Some(Vector2::new(p.x, p.y))
                }
                None => None,
            };
            let izz = match &o.inertia {
                Some(v) if v.len() == 1 => Some(at_most(
                    positive(v[0], "object.inertia.0", "kg m^2")?,
                    MAX_INERTIA_KG_M2,
                    "object.inertia.0",
                    "kg m^2",
                )?),
                Some(_) => {
                    return Err(Error::invalid(
                        "object.inertia",
                        "a planar object takes one moment of inertia",
                        "write `inertia = [izz]` in kg m^2",
                    ));
                }
                None => None,
            };
            let com_shape = com.unwrap_or_else(|| polygon.centroid());
            let obj = ObjectModel::planar(polygon, mass, com, izz, "object")?;
            Ok((obj, Vector3::new(com_shape.x, com_shape.y, 0.0)))
        }
        (ShapeSpec::Box { .. } | ShapeSpec::Prism { .. } | ShapeSpec::ConvexPolyhedron { .. }, Dimension::Spatial) => {
            let poly = match &o.shape {
                ShapeSpec::Box { size } => {
                    Polyhedron::cuboid(&vec3(size, &format!("{field}.size"))?, &format!("{field}.size"))?
                }
                ShapeSpec::Prism { vertices, depth } => {
                    let polygon =
                        Polygon::new(vertices2(vertices, &format!("{field}.vertices"))?, &format!("{field}.vertices"))?;
                    Polyhedron::prism(
                        &polygon,
                        {
                            let f = format!("{field}.depth");
                            at_most(positive(*depth, &f, "m")?, MAX_LENGTH_M, &f, "m")?
                        },
                        field,
                    )?
                }
                ShapeSpec::ConvexPolyhedron { vertices } => {
                    let pts = vertices
                        .iter()
                        .enumerate()
                        .map(|(k, p)| vec3(p, &format!("{field}.vertices.{k}")))
                        .collect::<Result<Vec<_>, _>>()?;
                    Polyhedron::convex_hull(&pts, &format!("{field}.vertices"))?
                }
                _ => unreachable!("matched above"),
            };
            let com = match &o.com {
                Some(c) => Some(point(c, dim, "object.com")?),
                None => None,
            };
            let inertia = match &o.inertia {
                Some(v) => {
                    let d = vec3(v, "object.inertia")?;
                    for k in 0..3 {
                        let f = format!("object.inertia.{k}");
                        at_most(positive(d[k], &f, "kg m^2")?, MAX_INERTIA_KG_M2, &f, "kg m^2")?;
                    }
                    Some(Matrix3::from_diagonal(&d))
                }
                None => None,
            };
            let com_shape = com.unwrap_or_else(|| poly.centroid());
            let obj = ObjectModel::spatial(poly, mass, com, inertia, "object")?;
            Ok((obj, com_shape))
        }
        (ShapeSpec::Polygon { .. }, _) => Err(wrong_dim(dim, "polygon")),
        (ShapeSpec::RegularPolygon { .. }, _) => Err(wrong_dim(dim, "regular_polygon")),
        (ShapeSpec::Box { .. }, _) => Err(wrong_dim(dim, "box")),
        (ShapeSpec::Prism { .. }, _) => Err(wrong_dim(dim, "prism")),
        (ShapeSpec::ConvexPolyhedron { .. }, _) => Err(wrong_dim(dim, "convex_polyhedron")),
        (ShapeSpec::Mesh { .. }, _) => Err(wrong_dim(dim, "mesh")),
    }
}

/// The validated settings of a `mesh` shape (defaults filled in).
struct MeshSettings {
    /// Metres per file unit.
    scale: f64,
    sharp_edge_rad: f64,
    edge_clearance_m: f64,
    contact_tolerance_m: f64,
}

/// The settings of the scenario's mesh shape, `None` for other shapes.
fn mesh_settings(s: &Scenario) -> Result<Option<MeshSettings>, Error> {
    let ShapeSpec::Mesh { units, scale, sharp_edge_deg, edge_clearance_m, contact_tolerance_m, .. } = &s.object.shape
    else {
        return Ok(None);
    };
    let f = "object.shape";
    let scale = match (units.as_deref(), scale) {
        (Some(_), Some(_)) => {
            return Err(Error::invalid(
                format!("{f}.scale"),
                "gives both `units` and `scale`",
                "keep one: `units = \"mm\"` or `scale = 0.001`",
            ));
        }
        (None, Some(k)) => positive(*k, &format!("{f}.scale"), "m per file unit")?,
        (None | Some("m"), None) => 1.0,
        (Some("cm"), None) => 0.01,
        (Some("mm"), None) => 0.001,
        (Some(other), None) => {
            return Err(Error::invalid(
                format!("{f}.units"),
                format!("unknown length unit `{other}`"),
                "use \"m\", \"cm\" or \"mm\", or give `scale` (metres per file unit)",
            ));
        }
    };
    let deg = finite(sharp_edge_deg.unwrap_or(mesh::DEFAULT_SHARP_EDGE_DEG), &format!("{f}.sharp_edge_deg"))?;
    if !(deg > 0.0 && deg < 180.0) {
        return Err(Error::invalid(
            format!("{f}.sharp_edge_deg"),
            format!("must lie in (0, 180) degrees, got {deg}"),
            "give the dihedral angle above which an edge is sharp, e.g. 20",
        ));
    }
    Ok(Some(MeshSettings {
        scale,
        sharp_edge_rad: deg.to_radians(),
        edge_clearance_m: non_negative(
            edge_clearance_m.unwrap_or(mesh::DEFAULT_EDGE_CLEARANCE_M),
            &format!("{f}.edge_clearance_m"),
            "m",
        )?,
        contact_tolerance_m: non_negative(
            contact_tolerance_m.unwrap_or(mesh::DEFAULT_CONTACT_TOLERANCE_M),
            &format!("{f}.contact_tolerance_m"),
            "m",
        )?,
    }))
}

/// The smallest distance from a sharp edge that a contact on the scenario's mesh object keeps
/// (`object.shape.edge_clearance_m`, m); `None` for other shapes.
pub fn mesh_edge_clearance_m(s: &Scenario) -> Result<Option<f64>, Error> {
    Ok(mesh_settings(s)?.map(|m| m.edge_clearance_m))
}

/// A `mesh` object: the file read through the scenario's asset root, mass from `mass` or
/// `density`, centre of mass and inertia from the closed mesh unless given.
fn build_mesh_object(s: &Scenario) -> Result<(ObjectModel, Vector3<f64>), Error> {
    let o = &s.object;
    let ShapeSpec::Mesh { file, .. } = &o.shape else { unreachable!("called for meshes") };
    let Some(settings) = mesh_settings(s)? else { unreachable!("a mesh shape") };
    let field = "object.shape.file";
    let Some(format) = MeshFormat::from_path(file) else {
        return Err(Error::invalid(
            field,
            format!("`{file}` is neither an .obj nor an .stl file"),
            "give a Wavefront OBJ (.obj) or STL (.stl) file",
        ));
    };
    check_file_budget(
        s,
        file,
        field,
        crate::budget::cost::MESH_FILE_BYTE,
        crate::budget::cost::MESH_BYTES_PER_FILE_BYTE,
    )?;
    let parse = || {
        let bytes = super::assets::read_asset(&s.assets, file, field)?;
        let shown = s.assets.display(file);
        TriMesh::from_bytes(&bytes, format, settings.scale, MeshSource { field, file: &shown })
    };
    let mut trimesh = match s.assets {
        super::assets::AssetRoot::Builtin => BUILTIN_MESHES.get_or_parse(file, settings.scale.to_bits(), parse)?,
        super::assets::AssetRoot::Dir(_) => parse()?,
    };
    trimesh.set_sharp_edge_angle(settings.sharp_edge_rad);
    let mass = match (o.mass, o.density) {
        (Some(m), None) => at_most(positive(m, "object.mass", "kg")?, MAX_MASS_KG, "object.mass", "kg")?,
        (None, Some(rho)) => {
            let rho =
                at_most(positive(rho, "object.density", "kg/m^3")?, MAX_DENSITY_KG_M3, "object.density", "kg/m^3")?;
            at_most(rho * trimesh.volume(), MAX_MASS_KG, "object.density", "kg (the mesh's mass)")?
        }
        (Some(_), Some(_)) => {
            return Err(Error::invalid("object.density", "gives both `mass` and `density`", "keep one of them"));
        }
        (None, None) => {
            return Err(Error::invalid(
                "object.mass",
                "missing: a mesh object needs its `mass` (kg) or `density` (kg/m^3)",
                "write e.g. `mass = 0.08` or `density = 8000`",
            ));
        }
    };
    let com = match &o.com {
        Some(c) => Some(point(c, Dimension::Spatial, "object.com")?),
        None => None,
    };
    let inertia = match &o.inertia {
        Some(v) => Some(inertia_tensor(v, "object.inertia")?),
        None => None,
    };
    let com_shape = com.unwrap_or_else(|| trimesh.centroid());
    let obj = ObjectModel::from_mesh(trimesh, mass, com, inertia, "object")?;
    Ok((obj, com_shape))
}

/// The contacts `list` (entries as `grasp.contacts`, errors naming `{prefix}.{k}`) of scenario
/// `s` on `object` (object frame, centre of mass `com` in the shape frame): the surface points,
/// each checked as `grasp.contacts` are (on the surface, clear of the mesh's sharp edges). For
/// `plan.contacts.list`.
pub(crate) fn resolve_contact_list(
    list: &[ContactSpec],
    prefix: &str,
    s: &Scenario,
    object: &ObjectModel,
    com: &Vector3<f64>,
) -> Result<Vec<SurfacePoint>, Error> {
    list.iter()
        .enumerate()
        .map(|(k, c)| build_contact(c, &format!("{prefix}.{k}"), s, object, com).map(|(m, _)| m.surface))
        .collect()
}

fn build_contact(
    c: &ContactSpec,
    field: &str,
    s: &Scenario,
    object: &ObjectModel,
    com: &Vector3<f64>,
) -> Result<(ContactModel, f64), Error> {
    let field = field.to_string();
    let dim = s.dimension;
    let settings = mesh_settings(s)?;
    let tolerance = settings.as_ref().map_or(CONTACT_SURFACE_TOLERANCE, |m| m.contact_tolerance_m);
    let mut projection_m = 0.0;
    let surface: SurfacePoint = match (&c.point, c.face) {
        (Some(p), None) => {
            let p = position(p, dim, &format!("{field}.point"))? - com;
            let sp = object.surface_point_near(&p, tolerance, &format!("{field}.point"))?;
            projection_m = (sp.point - p).norm();
            sp
        }
        (None, Some(face)) => match (dim, c.s, &c.uv) {
            (Dimension::Planar, Some(sv), None) => {
                object.surface_point_on_face(face, &[finite(sv, &format!("{field}.s"))?], &field)?
            }
            (Dimension::Spatial, None, Some(uv)) if uv.len() == 2 => object.surface_point_on_face(
                face,
                &[finite(uv[0], &format!("{field}.uv.0"))?, finite(uv[1], &format!("{field}.uv.1"))?],
                &field,
            )?,
            (Dimension::Planar, _, _) => {
                return Err(Error::invalid(
                    &field,
                    "a planar contact on a face needs `s` (m from the face's start vertex) and no `uv`",
                    "write `face = k, s = 0.01`",
                ));
            }
            (Dimension::Spatial, _, _) => {
                return Err(Error::invalid(
                    &field,
                    "a spatial contact on a face needs `uv = [u, v]` (m from the face centroid) and no `s`",
                    "write `face = k, uv = [0.0, 0.01]`",
                ));
            }
        },
        (Some(_), Some(_)) => return Err(Error::invalid(&field, "gives both `point` and `face`", "keep one of them")),
        (None, None) => {
            return Err(Error::invalid(
                &field,
                "says neither where (`point`) nor on which face (`face`)",
                "add `point = [...]` or `face = k` with `s`/`uv`",
            ));
        }
    };
    if let (Some(m), Shape::Mesh(_)) = (&settings, &object.shape) {
        let clearance = object.vertex_clearance(&surface);
        if clearance < m.edge_clearance_m {
            let q = surface.point + com;
            return Err(Error::invalid(
                &field,
                format!(
                    "the contact at [{:.6}, {:.6}, {:.6}] m (shape frame) is {clearance:.6} m from a sharp edge of the mesh (dihedral angle above {:.1} deg), closer than object.shape.edge_clearance_m = {} m",
                    q.x,
                    q.y,
                    q.z,
                    m.sharp_edge_rad.to_degrees(),
                    m.edge_clearance_m
                ),
                "move the contact farther from the edge, or lower `object.shape.edge_clearance_m`",
            ));
        }
    }
    let mu_field = if c.mu.is_some() { format!("{field}.mu") } else { "grasp.mu".to_string() };
    let mu =
        at_most(non_negative(c.mu.unwrap_or(s.grasp.mu), &mu_field, "")?, MAX_FRICTION_COEFFICIENT, &mu_field, "")?;
    Ok((ContactModel { surface, mu }, projection_m))
}

/// The fingers named by `grasp.fingers`, in that order (each once, each a finger of the hand).
fn touching_fingers(fingers: Vec<FingerModel>, names: &[String]) -> Result<Vec<FingerModel>, Error> {
    let known = || fingers.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", ");
    if names.is_empty() {
        return Err(Error::invalid(
            "grasp.fingers",
            "names no finger",
            format!("name the touching fingers among {}", known()),
        ));
    }
    let mut out = Vec::with_capacity(names.len());
    for (k, name) in names.iter().enumerate() {
        if names[..k].contains(name) {
            return Err(Error::invalid(
                format!("grasp.fingers.{k}"),
                format!("finger `{name}` is named twice"),
                "name each touching finger once",
            ));
        }
        match fingers.iter().find(|f| &f.name == name) {
            Some(f) => out.push(f.clone()),
            None => {
                return Err(Error::invalid(
                    format!("grasp.fingers.{k}"),
                    format!("the hand has no finger `{name}`"),
                    format!("use one of {}", known()),
                ));
            }
        }
    }
    Ok(out)
}

/// Validate a (resolved) scenario and build its models.
pub fn build(s: &Scenario) -> Result<BuiltScenario, Error> {
    let dim = s.dimension;
    let restriction = match (dim, &s.motion_plane) {
        (Dimension::Planar, None) => Restriction::planar(),
        (Dimension::Spatial, None) => Restriction::spatial(),
        (Dimension::Spatial, Some(rpy)) => Restriction::plane(&rotation(rpy, Dimension::Spatial, "motion_plane")?),
        (Dimension::Planar, Some(_)) => {
            return Err(Error::invalid(
                "motion_plane",
                "applies to spatial scenarios: a planar scenario already moves in the x-y plane",
                "drop it, or set `dimension = \"spatial\"`",
            ));
        }
    };
    let gravity = point(s.gravity.as_deref().unwrap_or(&[0.0, 0.0, 0.0][..dim.point_dim()]), dim, "gravity")?;
    // The largest component when the norm itself overflows.
    let magnitude = if gravity.norm().is_finite() { gravity.norm() } else { gravity.amax() };
    if magnitude > MAX_GRAVITY_M_S2 {
        return Err(Error::invalid(
            "gravity",
            format!(
                "|gravity| = {} m/s^2 is past {} m/s^2 (about 100 g): no hand holds an object there, and the torques overflow",
                num(magnitude),
                num(MAX_GRAVITY_M_S2)
            ),
            "give the gravitational acceleration in m/s^2, e.g. [0.0, 0.0, -9.81]",
        ));
    }
    let density = at_most(
        non_negative(s.hand.line_density, "hand.line_density", "kg/m")?,
        MAX_LINE_DENSITY_KG_M,
        "hand.line_density",
        "kg/m",
    )?;
    if s.hand.fingers.is_empty() {
        return Err(Error::invalid("hand.fingers", "the hand has no fingers", "add `[[hand.fingers]]` tables"));
    }
    let fingers = match &s.hand.urdf {
        Some(path) => build_urdf_fingers(s, path)?,
        None => s
            .hand
            .fingers
            .iter()
            .enumerate()
            .map(|(i, f)| build_finger(f, i, dim, density))
            .collect::<Result<Vec<_>, _>>()?,
    };
    if s.hand.urdf.is_none() && (s.hand.root_link.is_some() || s.hand.root_pose.is_some()) {
        return Err(Error::invalid(
            "hand.root_link",
            "`root_link` and `root_pose` place a URDF hand, and there is no `hand.urdf`",
            "add `urdf = \"<file>\"` or drop them",
        ));
    }
    let fingers = match &s.grasp.fingers {
        Some(names) => touching_fingers(fingers, names)?,
        None => fingers,
    };
    check_prediction_periods(s)?;
    let (object, com) = build_object(s)?;
    if s.grasp.contacts.len() != fingers.len() {
        return Err(Error::invalid(
            "grasp.contacts",
            format!("{} contacts for {} fingers", s.grasp.contacts.len(), fingers.len()),
            "give exactly one contact per finger, in finger order",
        ));
    }
    let (contacts, contact_projection_m): (Vec<ContactModel>, Vec<f64>) = s
        .grasp
        .contacts
        .iter()
        .enumerate()
        .map(|(k, c)| build_contact(c, &format!("grasp.contacts.{k}"), s, &object, &com))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    let internal_force_n = at_most(
        non_negative(s.grasp.internal_force, "grasp.internal_force", "N")?,
        MAX_FORCE_N,
        "grasp.internal_force",
        "N",
    )?;
    let internal_force_rule = super::settings::internal_force_rule(&s.grasp)?;
    let task_point = position(&s.task.point, dim, "task.point")? - com;
    let task_rotation = rotation(s.task.rotation.as_deref().unwrap_or(&zero_rotation(dim)), dim, "task.rotation")?;
    let task = build_task(&s.task, dim, task_point, task_rotation)?;
    let pose = ObjectPose {
        position: position(&s.object.pose.position, dim, "object.pose.position")?,
        rotation: rotation(
            s.object.pose.rotation.as_deref().unwrap_or(&zero_rotation(dim)),
            dim,
            "object.pose.rotation",
        )?,
    };
    let n_joints: usize = fingers.iter().map(|f| f.dof()).sum();
    let disturbance = super::settings::validated_disturbance_of(&s.disturbance, &s.assets, n_joints)?;
    positive(s.simulation.step_s, "simulation.step_s", "s")?;
    let periods = s.disturbance.sample_period_s / s.simulation.step_s;
    if (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) || periods < 1.0 - 1e-9 {
        return Err(Error::invalid(
            "disturbance.sample_period_s",
            format!(
                "the sample period {} s is not a whole multiple of the integration step simulation.step_s = {} s",
                s.disturbance.sample_period_s, s.simulation.step_s
            ),
            "make the sample period a multiple of the step",
        ));
    }
    if let NConvention::TimeScaled { time_unit_s } = s.analysis.convention {
        positive(time_unit_s, "analysis.convention.time_unit_s", "s")?;
        let [lo, hi] = TIME_UNIT_RANGE_S;
        if !(lo..=hi).contains(&time_unit_s) {
            return Err(Error::invalid(
                "analysis.convention.time_unit_s",
                format!(
                    "{} s lies outside [{}, {}] s: block k of N carries time_unit^(2k), which then overflows or vanishes",
                    num(time_unit_s),
                    num(lo),
                    num(hi)
                ),
                "give the time scale of the grasp's motion, e.g. 0.01 s",
            ));
        }
    }

    let mut resolved = s.clone();
    resolved.resolve();
    let n = dim.point_dim();
    resolved.object.com = Some(com.as_slice()[..n].to_vec());
    let off_diagonal = object.inertia[(0, 1)].abs() + object.inertia[(0, 2)].abs() + object.inertia[(1, 2)].abs();
    let i = &object.inertia;
    resolved.object.inertia = match dim {
        Dimension::Planar => Some(vec![object.inertia[(2, 2)]]),
        // A mesh object's full tensor, `[ixx, iyy, izz, ixy, ixz, iyz]` (tensor entries).
        Dimension::Spatial if matches!(object.shape, Shape::Mesh(_)) => {
            Some(vec![i[(0, 0)], i[(1, 1)], i[(2, 2)], i[(0, 1)], i[(0, 2)], i[(1, 2)]])
        }
        // Only principal moments along the shape axes can be written back; a tensor with products
        // of inertia stays implied by the shape (uniform density).
        Dimension::Spatial if off_diagonal <= 1e-12 * object.inertia.norm() => {
            Some((0..3).map(|k| object.inertia[(k, k)]).collect())
        }
        Dimension::Spatial => s.object.inertia.clone(),
    };
    let model = SystemModel {
        hand: HandModel { fingers },
        object,
        contacts,
        task,
        restriction,
        gravity,
        internal_force_n,
        internal_force_rule,
    };
    Ok(BuiltScenario {
        model,
        pose,
        com_in_shape: com,
        resolved,
        contact_projection_m,
        disturbance_series: disturbance.series,
    })
}

/// The index of a task-frame axis name.
fn axis_index(name: char) -> Option<usize> {
    match name {
        'x' => Some(0),
        'y' => Some(1),
        'z' => Some(2),
        _ => None,
    }
}

/// The `[task]` criterion and output: a precision axis or plane (mutually exclusive), the angle
/// tolerance (degrees) and the output (position, or pose with its characteristic length in m).
fn build_task(t: &TaskSpec, dim: Dimension, point: Vector3<f64>, rotation: Matrix3<f64>) -> Result<TaskFrame, Error> {
    let mut task = TaskFrame::with_axis(point, rotation, 0);
    match (&t.precision_axis, &t.precision_plane) {
        (Some(_), Some(_)) => {
            return Err(Error::invalid(
                "task.precision_plane",
                "both task.precision_axis and task.precision_plane are given; a task needs precision along one axis or in one plane",
                "remove one of the two (an override cannot remove a key: write the scenario out with `dynshape scenarios --show <name>` and edit the copy)",
            ));
        }
        (_, Some(plane)) => {
            if dim == Dimension::Planar {
                return Err(Error::invalid(
                    "task.precision_plane",
                    "a planar scenario's task point moves in its plane only, so a precision plane would be the whole plane and no criterion",
                    "use task.precision_axis = \"x\" or \"y\" in a planar scenario",
                ));
            }
            let axes: Vec<Option<usize>> = plane.chars().map(axis_index).collect();
            match axes.as_slice() {
                [Some(a), Some(b)] if a != b => {
                    task.precision_plane = Some([*a.min(b), *a.max(b)]);
                    task.precision_axis = *a.min(b);
                }
                _ => {
                    return Err(Error::invalid(
                        "task.precision_plane",
                        format!("`{plane}` does not name two different axes of the task frame"),
                        "use \"xy\", \"yz\" or \"xz\" (the plane normal to the insertion axis)",
                    ));
                }
            }
        }
        (axis, None) => {
            let name = axis.as_deref().unwrap_or("x");
            task.precision_axis = match (name, dim) {
                ("x", _) => 0,
                ("y", _) => 1,
                ("z", Dimension::Spatial) => 2,
                (other, _) => {
                    return Err(Error::invalid(
                        "task.precision_axis",
                        format!("`{other}` is not an axis of the task frame here"),
                        match dim {
                            Dimension::Planar => "use \"x\" or \"y\"",
                            Dimension::Spatial => "use \"x\", \"y\" or \"z\"",
                        },
                    ));
                }
            };
        }
    }
    if let Some(tol) = t.angle_tolerance_deg {
        finite(tol, "task.angle_tolerance_deg")?;
        if !(tol > 0.0 && tol <= 90.0) {
            return Err(Error::invalid(
                "task.angle_tolerance_deg",
                format!("must lie in (0, 90] degrees, got {tol}"),
                "give an angle in degrees, e.g. 5 (the paper's planner)",
            ));
        }
        task.angle_tolerance_deg = tol;
    }
    task.output = match (t.output.as_deref().unwrap_or("position"), t.characteristic_length_m) {
        ("position", None) => TaskOutput::Position,
        ("position", Some(_)) => {
            return Err(Error::invalid(
                "task.characteristic_length_m",
                "a characteristic length only weighs the rotation of the pose output, and the output is the position",
                "set task.output = \"pose\" or remove task.characteristic_length_m",
            ));
        }
        ("pose", Some(l)) => {
            TaskOutput::Pose { characteristic_length_m: positive(l, "task.characteristic_length_m", "m")? }
        }
        ("pose", None) => {
            return Err(Error::invalid(
                "task.characteristic_length_m",
                "the pose output needs a characteristic length L that turns the rotation into a length (L dtheta)",
                "give task.characteristic_length_m in metres, e.g. the object's size",
            ));
        }
        (other, _) => {
            return Err(Error::invalid(
                "task.output",
                format!("`{other}` is not an output"),
                "use \"position\" (the paper) or \"pose\"",
            ));
        }
    };
    Ok(task)
}
