//! The hand of a scenario: chain-built fingers from their links, or a URDF's or an MJCF
//! model's fingers cut out by their tip links (bodies); the fingers `grasp.fingers` names.

use super::super::schema::{FingerSpec, LinkSpec, Scenario};
use super::checks::*;
use crate::error::Error;
use crate::hand::mjcf::MjcfTree;
use crate::hand::urdf::{UrdfHandSpec, UrdfTree};
use crate::hand::{FingerModel, LinkModel};
use crate::linalg::inertia_tensor;
use crate::rotation::from_rpy;
use crate::space::Dimension;
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

pub(super) fn build_link(l: &LinkSpec, dim: Dimension, density: f64, field: &str) -> Result<LinkModel, Error> {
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

pub(super) fn build_finger(f: &FingerSpec, i: usize, dim: Dimension, density: f64) -> Result<FingerModel, Error> {
    let field = format!("hand.fingers.{i}");
    if f.tip_link.is_some() {
        return Err(Error::invalid(
            format!("{field}.tip_link"),
            "a tip link needs a URDF or MJCF hand",
            "set `hand.urdf` or `hand.mjcf` (and `hand.root_link`), or drop `tip_link`",
        ));
    }
    if f.links.is_empty() {
        return Err(Error::invalid(
            format!("{field}.links"),
            "a finger needs at least one link",
            "add `[[hand.fingers.links]]` tables",
        ));
    }
    if f.links.len() > crate::hand::MAX_FINGER_JOINTS {
        return Err(Error::invalid(
            format!("{field}.links"),
            format!("{} links, past the limit of {} joints per finger", f.links.len(), crate::hand::MAX_FINGER_JOINTS),
            "give a finger at most 16 links (real fingers have two to five)",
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
pub(super) fn given_joint_angles(v: Option<&[f64]>, joints: usize, field: &str) -> Result<Option<Vec<f64>>, Error> {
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

pub(super) fn tip_offset(f: &FingerSpec, dim: Dimension, field: &str) -> Result<Vector3<f64>, Error> {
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

pub(super) fn tip_radius(f: &FingerSpec, field: &str) -> Result<f64, Error> {
    let field = format!("{field}.tip_radius");
    at_most(non_negative(f.tip_radius.unwrap_or(0.0), &field, "m")?, MAX_TIP_RADIUS_M, &field, "m")
}

/// Built-in URDFs parsed so far, by path.
pub(super) static BUILTIN_URDFS: super::super::assets::ParsedBuiltins<crate::hand::urdf::UrdfTree> =
    super::super::assets::ParsedBuiltins::new();

/// Built-in MJCF files parsed so far, by path.
pub(super) static BUILTIN_MJCFS: super::super::assets::ParsedBuiltins<MjcfTree> =
    super::super::assets::ParsedBuiltins::new();

/// A hand file as read: a URDF's tree, or an MJCF model's (with its own finger checks).
pub(super) enum HandFile {
    Urdf(UrdfTree),
    Mjcf(MjcfTree),
}

impl HandFile {
    fn tree(&self) -> &UrdfTree {
        match self {
            HandFile::Urdf(t) => t,
            HandFile::Mjcf(m) => &m.tree,
        }
    }

    fn hand(&self, spec: &UrdfHandSpec, field: &str) -> Result<crate::hand::HandModel, Error> {
        match self {
            HandFile::Urdf(t) => t.hand(spec, field),
            HandFile::Mjcf(m) => m.hand(spec, field),
        }
    }
}

/// The parsed hand file named by `field` (`hand.urdf` or `hand.mjcf`, at `path`) and the hand
/// specification the scenario gives.
pub(super) fn hand_file_and_spec(
    s: &Scenario,
    path: &str,
    field: &str,
) -> Result<(HandFile, crate::hand::urdf::UrdfHandSpec), Error> {
    use crate::hand::urdf::{UrdfFingerSpec, UrdfHandSpec};
    let dim = s.dimension;
    // An MJCF file costs what a URDF of its size does: both are XML trees of the same kind.
    check_file_budget(
        s,
        path,
        field,
        crate::budget::cost::URDF_FILE_BYTE,
        crate::budget::cost::URDF_BYTES_PER_FILE_BYTE,
    )?;
    let mjcf = field == "hand.mjcf";
    let text = || {
        use super::super::assets::{FileKind, read_asset_as, text_of};
        let bytes = read_asset_as(&s.assets, path, field, FileKind::Urdf)?;
        let file = s.assets.display(path);
        let kind = if mjcf { "an MJCF (XML) file" } else { "a URDF (XML) file" };
        let text = text_of(bytes, &file, kind).map_err(|r| Error::invalid(field, r.reason, r.fix))?;
        Ok::<_, Error>((text, file))
    };
    let builtin = matches!(s.assets, super::super::assets::AssetRoot::Builtin);
    let file = if mjcf {
        let parse = || text().and_then(|(t, f)| MjcfTree::parse(&t, &f, field));
        HandFile::Mjcf(if builtin {
            BUILTIN_MJCFS.get_or_parse(path, 0, parse)?
        } else {
            super::super::assets::parse_disk_file(&s.assets, path, 0, parse)?
        })
    } else {
        let parse = || text().and_then(|(t, f)| UrdfTree::parse(&t, &f, field));
        HandFile::Urdf(if builtin {
            BUILTIN_URDFS.get_or_parse(path, 0, parse)?
        } else {
            super::super::assets::parse_disk_file(&s.assets, path, 0, parse)?
        })
    };
    let what = if mjcf { "body" } else { "link" };
    let root_link = s.hand.root_link.clone().ok_or_else(|| {
        Error::invalid(
            "hand.root_link",
            format!("missing: a {} hand needs its root {what}", if mjcf { "MJCF" } else { "URDF" }),
            format!("write `root_link = \"<{what} name>\"`"),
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
                "a finger of a URDF or MJCF hand takes its base and links from the file",
                "drop `base`, `base_rotation` and `links` (give `tip_link`)",
            ));
        }
        let tip_link = f.tip_link.clone().ok_or_else(|| {
            Error::invalid(
                format!("{field}.tip_link"),
                "missing",
                format!("name the {what} that carries the fingertip"),
            )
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
    Ok((file, spec))
}

/// The fingers of a URDF hand (`hand.urdf`) or an MJCF hand (`hand.mjcf`, named by `field`):
/// read the file through the scenario's assets, cut each finger out by its tip link or body
/// ([`crate::hand::urdf`], [`crate::hand::mjcf`]). In a planar scenario every joint axis must be
/// along the hand's z and every joint and fingertip in the z = 0 plane.
pub(super) fn build_file_fingers(
    s: &Scenario,
    path: &str,
    field: &str,
) -> Result<(Vec<FingerModel>, UrdfTree, UrdfHandSpec), Error> {
    let dim = s.dimension;
    let (file, spec) = hand_file_and_spec(s, path, field)?;
    let tree = file.tree();
    let what = if field == "hand.mjcf" { "body" } else { "link" };
    // A tip link the file does not have is the finger's field's fault, not the file's.
    for (i, f) in spec.fingers.iter().enumerate() {
        if tree.link_index(&f.tip_link).is_none() {
            let names: Vec<&str> = tree.links.iter().map(|l| l.name.as_str()).collect();
            return Err(Error::invalid(
                format!("hand.fingers.{i}.tip_link"),
                format!("`{}` is not a {what} of {}", f.tip_link, tree.file),
                format!("name one of the file's {what}s: {}", names.join(", ")),
            ));
        }
    }
    let mut hand = file.hand(&spec, field)?;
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
    let tree = match file {
        HandFile::Urdf(t) => t,
        HandFile::Mjcf(m) => m.tree,
    };
    Ok((hand.fingers, tree, spec))
}

/// The fingers named by `grasp.fingers`, in that order (each once, each a finger of the hand).
pub(super) fn touching_fingers(fingers: Vec<FingerModel>, names: &[String]) -> Result<Vec<FingerModel>, Error> {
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
