//! Coulomb friction at a point contact: the friction constraint of eq. (8),
//! `|f_t,i| <= mu_i f_n,i`, `f_n,i >= 0`, and the friction cone it describes.
//!
//! Contact forces are the forces exerted *by the finger on the object*, hand frame, N. The contact
//! normal is the object's unit *outward* surface normal, so a pushing finger has `f_n = -n . f > 0`
//! and the cone's axis is `-n`.
//!
//! A planar analysis keeps only in-plane forces. The friction cone it uses is the spatial cone
//! intersected with the plane of motion ([`restricted_cone`]): for a normal in the plane that is the
//! 2-D cone of half-angle `atan(mu)` around the in-plane `-n`; a normal tilted out of the plane
//! narrows it (and empties it once the tilt exceeds `pi/2 - atan(mu)`).

use nalgebra::{DVector, Vector3};
use serde::Serialize;

use crate::space::Restriction;

/// A frictional point contact on the object.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactFrame {
    /// Contact point, hand frame, m.
    pub position: Vector3<f64>,
    /// Unit outward normal of the object surface at the contact, hand frame.
    pub normal: Vector3<f64>,
    /// Coulomb friction coefficient (dimensionless, `>= 0`).
    pub mu: f64,
}

/// Where a contact force lies with respect to the friction cone of eq. (8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrictionState {
    /// Normal force `f_n = -n . f`, N; positive when the finger pushes on the object.
    pub normal_force_n: f64,
    /// Magnitude of the tangential force `|f_t|`, N.
    pub tangential_force_n: f64,
    /// Friction margin `mu f_n - |f_t|`, N; non-negative inside the cone.
    pub margin_n: f64,
    /// `atan(mu)` minus the angle between `f` and `-n`, rad; negative outside the cone. A zero
    /// force is taken to lie on the axis (angle 0).
    pub angle_to_cone_rad: f64,
    /// Whether eq. (8) holds: `|f_t| <= mu f_n` and `f_n >= 0`.
    pub inside: bool,
}

/// The friction state of the contact force `force` (N, hand frame, exerted by the finger on the
/// object) at `contact`, eq. (8). The normal is normalised here, so a non-unit normal only sets the
/// direction.
pub fn friction_state(contact: &ContactFrame, force: &Vector3<f64>) -> FrictionState {
    let n = unit_or_zero(&contact.normal);
    let f_n = -n.dot(force);
    let f_t = (force + n * f_n).norm();
    let margin = contact.mu * f_n - f_t;
    let angle = f_t.atan2(f_n);
    FrictionState {
        normal_force_n: f_n,
        tangential_force_n: f_t,
        margin_n: margin,
        angle_to_cone_rad: contact.mu.atan() - angle,
        inside: f_n >= 0.0 && margin >= 0.0,
    }
}

/// The friction cone of a contact restricted to the analysis subspace, in the restriction's point
/// coordinates (d = `restriction.point_dim()`).
#[derive(Debug, Clone, PartialEq)]
pub struct RestrictedCone {
    /// Unit axis (d): the in-subspace direction of `-n`, into the object.
    pub axis: DVector<f64>,
    /// Half-angle of the restricted cone, rad, in `[0, atan(mu)]`.
    pub half_angle: f64,
}

impl RestrictedCone {
    /// The friction coefficient of the restricted cone, `tan(half_angle)`.
    pub fn mu(&self) -> f64 {
        self.half_angle.tan()
    }
}

/// The spatial friction cone of `contact` intersected with the analysis subspace. With `n_p` the
/// projection of the unit normal onto the subspace, an in-subspace force `f` satisfies eq. (8) iff
/// the angle between `f` and `-n_p` is at most `acos(cos(atan(mu)) / |n_p|)`. Spatially, and for a
/// normal in the plane, `|n_p| = 1` and the cone is the full one. `None` when the intersection holds
/// no pushing direction (normal too far out of the plane, or degenerate input).
pub fn restricted_cone(contact: &ContactFrame, restriction: &Restriction) -> Option<RestrictedCone> {
    let n = unit_or_zero(&contact.normal);
    let np = restriction.restrict_point(&n);
    let len = np.norm();
    let alpha = contact.mu.atan();
    if !(len.is_finite() && alpha.is_finite() && alpha >= 0.0 && len > 1e-12) {
        return None;
    }
    let cos_eff = alpha.cos() / len.min(1.0);
    if cos_eff > 1.0 + 1e-12 {
        return None;
    }
    Some(RestrictedCone { axis: -np / len, half_angle: cos_eff.min(1.0).acos() })
}

/// Unit edge directions of the friction cone of `contact` (force on the object, hand frame), for
/// drawing. Planar: the two edges of the restricted 2-D cone in the plane of motion. Spatial: eight
/// generators evenly spaced around the cone's rim. Empty when the restricted cone is empty.
pub fn friction_cone_edges(contact: &ContactFrame, restriction: &Restriction) -> Vec<Vector3<f64>> {
    let Some(cone) = restricted_cone(contact, restriction) else {
        return Vec::new();
    };
    let axis = restriction.embed_point(&cone.axis);
    let (s, c) = cone.half_angle.sin_cos();
    if restriction.point_dim() == 2 {
        // In-plane tangent: the axis turned by +90 degrees in the plane's coordinates.
        let t = restriction.embed_point(&DVector::from_column_slice(&[-cone.axis[1], cone.axis[0]]));
        vec![axis * c + t * s, axis * c - t * s]
    } else {
        let u = axis.cross(&least_aligned_axis(&axis)).normalize();
        let v = axis.cross(&u);
        (0..8)
            .map(|k| {
                let th = std::f64::consts::TAU * (k as f64) / 8.0;
                axis * c + (u * th.cos() + v * th.sin()) * s
            })
            .collect()
    }
}

/// The unit vector along `v`, or zero when `v` is zero or not finite.
pub(crate) fn unit_or_zero(v: &Vector3<f64>) -> Vector3<f64> {
    let len = v.norm();
    if len > 0.0 && len.is_finite() { v / len } else { Vector3::zeros() }
}

/// The coordinate axis least aligned with `v` (never parallel to a non-zero `v`).
pub(crate) fn least_aligned_axis(v: &Vector3<f64>) -> Vector3<f64> {
    let a = v.abs();
    if a.x <= a.y && a.x <= a.z {
        Vector3::x()
    } else if a.y <= a.z {
        Vector3::y()
    } else {
        Vector3::z()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    fn contact(mu: f64) -> ContactFrame {
        ContactFrame { position: Vector3::new(0.02, 0.0, 0.0), normal: Vector3::new(1.0, 0.0, 0.0), mu }
    }

    #[test]
    fn pushing_along_minus_normal_is_inside() {
        let c = contact(0.5);
        let s = friction_state(&c, &Vector3::new(-3.0, 0.0, 0.0));
        assert!(s.inside);
        assert!((s.normal_force_n - 3.0).abs() < 1e-15);
        assert!(s.tangential_force_n.abs() < 1e-15);
        assert!((s.margin_n - 1.5).abs() < 1e-15);
        assert!((s.angle_to_cone_rad - 0.5f64.atan()).abs() < 1e-15);
    }

    #[test]
    fn pulling_is_outside() {
        let s = friction_state(&contact(0.5), &Vector3::new(2.0, 0.0, 0.0));
        assert!(!s.inside);
        assert!(s.normal_force_n < 0.0);
        assert!(s.angle_to_cone_rad < 0.0);
    }

    #[test]
    fn too_much_tangential_force_is_outside() {
        let c = contact(0.5);
        let inside = friction_state(&c, &Vector3::new(-2.0, 0.9, 0.0));
        let outside = friction_state(&c, &Vector3::new(-2.0, 0.0, 1.1));
        assert!(inside.inside && inside.margin_n > 0.0 && inside.angle_to_cone_rad > 0.0);
        assert!(!outside.inside && outside.margin_n < 0.0 && outside.angle_to_cone_rad < 0.0);
        assert!((outside.margin_n - (1.0 - 1.1)).abs() < 1e-15);
    }

    #[test]
    fn cone_edges_lie_on_the_cone() {
        let r = from_rpy(&Vector3::new(0.3, -0.8, 1.4));
        let c = ContactFrame {
            position: r * Vector3::new(0.02, 0.01, 0.0),
            normal: r * Vector3::new(0.6, 0.8, 0.0),
            mu: 0.4,
        };
        for (restr, count) in [(Restriction::plane(&r), 2), (Restriction::spatial(), 8)] {
            let edges = friction_cone_edges(&c, &restr);
            assert_eq!(edges.len(), count);
            for e in &edges {
                assert!((e.norm() - 1.0).abs() < 1e-12);
                let s = friction_state(&c, e);
                assert!(s.margin_n.abs() < 1e-12, "margin {}", s.margin_n);
                assert!(s.normal_force_n > 0.0);
                // Planar edges stay in the plane.
                if let Some(pn) = restr.plane_normal() {
                    assert!(pn.dot(e).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn tilted_normal_narrows_the_planar_cone() {
        let mu: f64 = 0.5;
        let tilt: f64 = 0.2;
        let c = ContactFrame { position: Vector3::zeros(), normal: Vector3::new(tilt.cos(), 0.0, tilt.sin()), mu };
        let cone = restricted_cone(&c, &Restriction::planar()).unwrap();
        assert!(cone.half_angle < mu.atan());
        // The restricted cone's edges satisfy the spatial friction constraint with equality.
        for e in friction_cone_edges(&c, &Restriction::planar()) {
            assert!(friction_state(&c, &e).margin_n.abs() < 1e-12);
        }
        // Tilted beyond pi/2 - atan(mu): no in-plane force satisfies eq. (8).
        let steep = ContactFrame { normal: Vector3::new(0.3, 0.0, 1.0), ..c };
        assert!(restricted_cone(&steep, &Restriction::planar()).is_none());
        assert!(friction_cone_edges(&steep, &Restriction::planar()).is_empty());
    }
}
