//! The object's collision surface: a closed triangle mesh in the object frame.

use nalgebra::Vector3;

use super::distance::{SweptSphere, core_triangle_distance2};
use crate::error::Error;
use crate::object::{MeshSource, ObjectModel, Polyhedron, Shape, TriMesh};

/// Tolerance of "in the contact's plane" for [`super::DistalLinkRule::MayLieOnContactFace`], m: every
/// vertex of an exempt triangle within this distance of the plane (1 nm, as the mesh's inside
/// test), its unit normal within `1e-9` of the contact's.
pub const CONTACT_FACE_TOLERANCE_M: f64 = 1e-9;

/// The object's surface as a closed triangle mesh in the object frame, for collision tests.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectCollision {
    mesh: TriMesh,
    /// Radius of a ball about the object frame's origin holding the surface, m.
    bounding_radius: f64,
}

impl ObjectCollision {
    /// The collision surface of `object`: a mesh as it is, a polyhedron with its faces
    /// triangulated (ear clipping in each face's plane), a planar polygon as the prism of
    /// `planar_thickness_m` (m, centred on the plate's plane z = 0).
    ///
    /// # Errors
    /// A planar object with a thickness that is not positive, or a surface the mesh checks refuse
    /// (field `object.shape`).
    pub fn new(object: &ObjectModel, planar_thickness_m: f64) -> Result<Self, Error> {
        let polyhedron_mesh = |p: &Polyhedron| {
            TriMesh::new(
                p.vertices().to_vec(),
                p.triangulated_faces(),
                MeshSource { field: "object.shape", file: "the polyhedron's faces" },
            )
        };
        let mesh = match &object.shape {
            Shape::Mesh(m) => (**m).clone(),
            Shape::Polyhedron(p) => polyhedron_mesh(p)?,
            Shape::Polygon(p) => {
                if !(planar_thickness_m.is_finite() && planar_thickness_m > 0.0) {
                    return Err(Error::invalid(
                        "object.shape",
                        format!("a planar object is tested as a prism, and its thickness is {planar_thickness_m} m"),
                        "give a positive thickness (m) for the collision tests",
                    ));
                }
                polyhedron_mesh(&Polyhedron::prism(p, planar_thickness_m, "object.shape")?)?
            }
        };
        let bounding_radius = mesh.vertices().iter().map(|v| v.norm()).fold(0.0, f64::max);
        Ok(ObjectCollision { mesh, bounding_radius })
    }

    /// The triangle mesh (object frame).
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// Signed clearance (m) between `volume` (object frame) and the object, or `limit_m` when it
    /// is at least that (the bounding-volume descent stops there; `f64::INFINITY` for the exact
    /// value).
    pub fn clearance(&self, volume: &SweptSphere, limit_m: f64) -> f64 {
        self.clearance_beside(volume, None, limit_m)
    }

    /// [`ObjectCollision::clearance`] without the triangles of the contact face through `plane`
    /// (a point and the unit outward normal, object frame): those in the plane with that normal
    /// ([`CONTACT_FACE_TOLERANCE_M`]). `None`: every triangle.
    pub fn clearance_beside(
        &self,
        volume: &SweptSphere,
        plane: Option<(&Vector3<f64>, &Vector3<f64>)>,
        limit_m: f64,
    ) -> f64 {
        let on_plane = |t: &[Vector3<f64>; 3]| {
            plane.is_some_and(|(p, n)| {
                let tn = (t[1] - t[0]).cross(&(t[2] - t[0]));
                let len = tn.norm();
                len > 0.0
                    && tn.dot(n) >= (1.0 - 1e-9) * len
                    && t.iter().all(|v| (v - p).dot(n).abs() <= CONTACT_FACE_TOLERANCE_M)
            })
        };
        let (c, r) = volume.core.bounding_ball();
        let far = c.norm() - r - self.bounding_radius - volume.radius;
        if far >= limit_m {
            return limit_m;
        }
        let reach = limit_m + volume.radius;
        let (lo, hi) = volume.core.bounds();
        let limit2 = if reach.is_finite() { reach * reach } else { f64::INFINITY };
        let d2 = self.mesh.min_distance2_near(&lo, &hi, limit2, &mut |t| {
            if on_plane(t) { f64::INFINITY } else { core_triangle_distance2(&volume.core, t) }
        });
        if d2 >= limit2 {
            // Farther than the limit from the surface: outside, or deep inside.
            if self.mesh.contains(&volume.core.a_point()) {
                let depth = self.mesh.closest_point(&volume.core.a_point()).distance;
                return -depth - volume.radius;
            }
            return limit_m;
        }
        let d = d2.sqrt();
        if d > 0.0 && self.mesh.contains(&volume.core.a_point()) {
            return -d - volume.radius;
        }
        d - volume.radius
    }
}
