//! The contacts of a scenario on the object's surface: given by face or by point (projected
//! onto the surface, within a tolerance), each with its friction coefficient.

use super::super::schema::{ContactSpec, Scenario};
use super::checks::*;
use super::object::*;
use crate::error::Error;
use crate::object::{ObjectModel, Shape, SurfacePoint};
use crate::space::Dimension;
use crate::system::ContactModel;
use nalgebra::Vector3;

/// How far a contact given as a point may lie from the surface, m.
pub const CONTACT_SURFACE_TOLERANCE: f64 = 1e-6;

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

/// The error of a contact point `p` (object frame, m) farther than `tolerance_m` from the surface,
/// with the nearest surface point in the shape frame (the frame the user wrote the point in,
/// `com` its centre of mass), so that pasting it back puts the contact on the surface; `None`
/// when the nearest point cannot be found (the object's own error stands).
fn off_surface_in_shape_frame(
    object: &ObjectModel,
    p: &Vector3<f64>,
    com: &Vector3<f64>,
    tolerance_m: f64,
    dim: Dimension,
    field: &str,
) -> Option<Error> {
    let near = object.surface_point_near(p, f64::MAX, field).ok()?;
    let distance = (near.point - p).norm();
    let q = near.point + com;
    let shown = match dim {
        Dimension::Planar => format!("[{:.9}, {:.9}]", q.x, q.y),
        Dimension::Spatial => format!("[{:.9}, {:.9}, {:.9}]", q.x, q.y, q.z),
    };
    Some(Error::invalid(
        field,
        format!(
            "contact off the object's surface by {distance:.6} m (tolerance {tolerance_m} m); the nearest surface point is {shown} m in the shape frame (the frame of the object's vertices, as this field), on face {}",
            near.face
        ),
        format!("move the contact onto the surface, e.g. {field} = {shown}"),
    ))
}

pub(super) fn build_contact(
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
            let point_field = format!("{field}.point");
            let p = position(p, dim, &point_field)? - com;
            let sp = object
                .surface_point_near(&p, tolerance, &point_field)
                .map_err(|e| off_surface_in_shape_frame(object, &p, com, tolerance, dim, &point_field).unwrap_or(e))?;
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
