//! The scenario's numbers checked with their field named: finite, signed, bounded, points,
//! positions, rotations, and a file's size against the work budget.

use super::super::schema::Scenario;
use crate::error::{Error, num};
use crate::rotation::{from_rpy, rot_z};
use crate::space::Dimension;
use nalgebra::{Matrix3, Vector3};

pub(super) fn finite(v: f64, field: &str) -> Result<f64, Error> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::invalid(field, format!("{v} is not a finite number"), "give a finite number"))
    }
}

pub(super) fn positive(v: f64, field: &str, unit: &str) -> Result<f64, Error> {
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

pub(super) fn non_negative(v: f64, field: &str, unit: &str) -> Result<f64, Error> {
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

/// Largest accepted friction coefficient: rubber on dry surfaces reaches about 2; past
/// 10 the cone is a half-space for every purpose, and absurd values overflow the friction margins.
pub const MAX_FRICTION_COEFFICIENT: f64 = 10.0;

/// Largest accepted fingertip radius, m: no hand has a fingertip a metre wide, and
/// absurd radii overflow the placement's distances.
pub(super) const MAX_TIP_RADIUS_M: f64 = 1.0;

/// Largest accepted mass, kg: an object or a link; a car is 1e3 kg. Bounds the
/// gravity wrench and the inertia matrices so that their products stay finite.
pub const MAX_MASS_KG: f64 = 1e4;

/// Largest accepted density, kg/m^3: osmium, the densest element, is 2.3e4.
pub const MAX_DENSITY_KG_M3: f64 = 1e5;

/// Largest accepted linear density of the hand's links, kg/m.
pub const MAX_LINE_DENSITY_KG_M: f64 = 1e4;

/// Largest accepted moment of inertia, kg m^2: a 1e4 kg mass at 1 m.
pub const MAX_INERTIA_KG_M2: f64 = 1e4;

/// Largest accepted length, m: a link, a polygon's circumradius, a prism's depth. A
/// hand's links are centimetres long; absurd lengths overflow the Jacobians and the inertias.
pub const MAX_LENGTH_M: f64 = 10.0;

/// Largest accepted joint torque limit (`effort`), N m.
pub const MAX_TORQUE_NM: f64 = 1e6;

/// `v` when it is at most `max` (a plausibility bound), else an error naming `field`.
pub(super) fn at_most(v: f64, max: f64, field: &str, unit: &str) -> Result<f64, Error> {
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
pub(super) fn point(v: &[f64], dim: Dimension, field: &str) -> Result<Vector3<f64>, Error> {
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
pub(super) fn position(v: &[f64], dim: Dimension, field: &str) -> Result<Vector3<f64>, Error> {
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

pub(super) fn vec3(v: &[f64], field: &str) -> Result<Vector3<f64>, Error> {
    if v.len() != 3 {
        return Err(Error::invalid(field, format!("has {} components, needs 3", v.len()), "write 3 numbers"));
    }
    for (k, x) in v.iter().enumerate() {
        finite(*x, &format!("{field}.{k}"))?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

pub(super) fn dim_name(dim: Dimension) -> &'static str {
    match dim {
        Dimension::Planar => "planar",
        Dimension::Spatial => "spatial",
    }
}

/// A rotation: planar `[angle]` about z, spatial roll-pitch-yaw.
pub(super) fn rotation(v: &[f64], dim: Dimension, field: &str) -> Result<Matrix3<f64>, Error> {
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

pub(super) fn zero_rotation(dim: Dimension) -> Vec<f64> {
    vec![0.0; if dim == Dimension::Planar { 1 } else { 3 }]
}

/// The work and memory of parsing the file `path` (named by `field`), estimated from its size
/// before it is read: a mesh's triangles and vertices, its BVH and a URDF's links and
/// joints grow with the file.
pub(super) fn check_file_budget(
    s: &Scenario,
    path: &str,
    field: &str,
    work_per_byte: u64,
    bytes_per_byte: u64,
) -> Result<(), Error> {
    let Some(len) = super::super::assets::asset_len(&s.assets, path) else { return Ok(()) };
    let estimate = crate::budget::Estimate::items(Some(len), work_per_byte, bytes_per_byte);
    let smaller = match field {
        "object.shape.file" => "give a smaller file (a coarser mesh)",
        "disturbance.series_file" => "give a smaller file (a shorter series, or fewer lines within the horizon)",
        _ => "give a smaller file",
    };
    s.limits.budget().check(field, estimate, smaller)
}
