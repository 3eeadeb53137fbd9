//! The grasped object: mass, inertia about the centre of mass, and shape (eq. (4)'s `M_O`).
//!
//! Frames: the user describes a shape in a *shape frame* with any origin. The *object frame* has
//! the same axes and its origin at the object's centre of mass (COM, the paper's object frame of
//! Section II), so an [`ObjectModel`] stores the shape translated by minus the COM. By default the
//! COM is the uniform-density centroid; an explicit COM (in the shape frame) overrides it.
//!
//! Planar objects are plates in the object frame's x-y plane (z = 0); spatial objects are
//! polyhedra or closed triangle meshes ([`mesh`], from OBJ and STL files). Grasps place contacts through one surface API, [`SurfacePoint`], for both.

pub mod mesh;
pub mod polygon;
pub mod polyhedron;

use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};

pub use mesh::{MassProperties, MeshFormat, MeshPoint, MeshSource, SurfaceSample, TriMesh};
pub use polygon::{AreaMoments, Polygon, SurfacePoint2, regular_polygon};
pub use polyhedron::{Face, MAX_HULL_POINTS, Polyhedron, SurfacePoint3};

use crate::error::Error;

/// The shape of an object, object frame (origin at the COM), m.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A planar plate outline in the x-y plane.
    Polygon(Polygon),
    /// A closed solid.
    Polyhedron(Polyhedron),
    /// A closed triangle mesh (faces are its triangles); boxed, it is large.
    Mesh(Box<TriMesh>),
}

impl Shape {
    /// Number of faces: edges of a polygon, planar faces of a polyhedron.
    pub fn face_count(&self) -> usize {
        match self {
            Shape::Polygon(p) => p.face_count(),
            Shape::Polyhedron(p) => p.face_count(),
            Shape::Mesh(m) => m.triangle_count(),
        }
    }
}

/// A rigid object: the constant description of the grasped object.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectModel {
    /// Mass, kg.
    pub mass: f64,
    /// Inertia tensor about the COM, object-frame axes, kg m².
    pub inertia: Matrix3<f64>,
    /// Shape in the object frame (origin at the COM), m.
    pub shape: Shape,
}

/// A point fixed on the object's surface (a contact location), object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// Face index: an edge of a planar object, a face of a polyhedron.
    pub face: usize,
    /// Position, object frame, m (z = 0 for planar objects).
    pub point: Vector3<f64>,
    /// Unit outward surface normal of the face, object frame (z = 0 for planar objects).
    pub normal: Vector3<f64>,
}

impl ObjectModel {
    /// A planar object: a plate with outline `polygon` (shape frame, m) and `mass` (kg).
    ///
    /// `com` is the COM in the shape frame (m), default the area centroid. The inertia is that of
    /// a uniform thin plate taken about the COM: `Izz = m ∫(x²+y²) dA / A`, `Ixx = m ∫y² dA / A`,
    /// `Iyy = m ∫x² dA / A`, `Ixy = -m ∫xy dA / A`. A given `inertia_zz` (kg m²) replaces `Izz` and
    /// scales the plate tensor with it, keeping the perpendicular-axis relation `Izz = Ixx + Iyy`.
    ///
    /// `field` is the dotted path of the object description (e.g. `object`); errors name
    /// `{field}.mass`, `{field}.com` or `{field}.inertia_zz`.
    pub fn planar(
        polygon: Polygon,
        mass: f64,
        com: Option<Vector2<f64>>,
        inertia_zz: Option<f64>,
        field: &str,
    ) -> Result<Self, Error> {
        check_mass(mass, field)?;
        let com = match com {
            Some(c) => check_com(c, field)?,
            None => polygon.centroid(),
        };
        let shape = polygon.translated(&-com);
        let rho = mass / shape.area();
        let mo = shape.second_moment_about_origin();
        let mut inertia =
            Matrix3::new(rho * mo.yy, -rho * mo.xy, 0.0, -rho * mo.xy, rho * mo.xx, 0.0, 0.0, 0.0, rho * mo.polar);
        if let Some(izz) = inertia_zz {
            if !(izz.is_finite() && izz > 0.0) {
                return Err(Error::invalid(
                    format!("{field}.inertia_zz"),
                    format!("the moment of inertia must be finite and positive, got {izz} kg m²"),
                    "give a positive value in kg m², or omit it for a uniform plate",
                ));
            }
            inertia *= izz / inertia[(2, 2)];
        }
        Ok(Self { mass, inertia, shape: Shape::Polygon(shape) })
    }

    /// A spatial object: a solid of shape `polyhedron` (shape frame, m) and `mass` (kg).
    ///
    /// `com` is the COM in the shape frame (m), default the volume centroid. `inertia` is the
    /// tensor about the COM in object-frame axes (kg m²), which must be symmetric positive
    /// definite; by default that of the uniform solid about the COM.
    ///
    /// `field` is the dotted path of the object description; errors name `{field}.mass`,
    /// `{field}.com` or `{field}.inertia`.
    pub fn spatial(
        polyhedron: Polyhedron,
        mass: f64,
        com: Option<Vector3<f64>>,
        inertia: Option<Matrix3<f64>>,
        field: &str,
    ) -> Result<Self, Error> {
        check_mass(mass, field)?;
        let com = match com {
            Some(c) => check_com(c, field)?,
            None => polyhedron.centroid(),
        };
        let shape = polyhedron.translated(&-com);
        let inertia = match inertia {
            Some(i) => check_inertia(&i, &format!("{field}.inertia"))?,
            None => shape.inertia_about(mass, &Vector3::zeros()),
        };
        Ok(Self { mass, inertia, shape: Shape::Polyhedron(shape) })
    }

    /// A spatial object bounded by a closed triangle mesh (shape frame, m) of `mass` (kg).
    ///
    /// `com` is the COM in the shape frame (m), default the volume centroid. `inertia` is the
    /// tensor about the COM in object-frame axes (kg m²), symmetric positive definite; by default
    /// that of the uniform solid about the COM (exact for the faceted solid, products of inertia
    /// included). Errors name `{field}.mass`, `{field}.com` or `{field}.inertia`.
    pub fn from_mesh(
        mesh: TriMesh,
        mass: f64,
        com: Option<Vector3<f64>>,
        inertia: Option<Matrix3<f64>>,
        field: &str,
    ) -> Result<Self, Error> {
        check_mass(mass, field)?;
        let com = match com {
            Some(c) => check_com(c, field)?,
            None => mesh.centroid(),
        };
        let inertia = match inertia {
            Some(i) => check_inertia(&i, &format!("{field}.inertia"))?,
            None => mesh.inertia_about(mass, &com),
        };
        Ok(Self { mass, inertia, shape: Shape::Mesh(Box::new(mesh.translated(&-com))) })
    }

    /// Whether the object is planar (a plate in the x-y plane).
    pub fn is_planar(&self) -> bool {
        matches!(self.shape, Shape::Polygon(_))
    }

    /// Number of faces of the shape.
    pub fn face_count(&self) -> usize {
        self.shape.face_count()
    }

    /// The surface point at `coords` on face `face`.
    ///
    /// Planar: `coords = [s]`, m along the edge from its start vertex, in `[0, length]`. Spatial:
    /// `coords = [u, v]`, m along the face's tangent axes from the face centroid, inside the face
    /// polygon; for a mesh, the face is a triangle and `(u, v)` are along
    /// [`TriMesh::triangle_frame`]'s axes from the triangle's centroid. Errors (naming `field`, the contact's dotted path) if the face does not exist, the
    /// number of coordinates is wrong, or the point is off the face.
    pub fn surface_point_on_face(&self, face: usize, coords: &[f64], field: &str) -> Result<SurfacePoint, Error> {
        let count = self.face_count();
        if face >= count {
            return Err(Error::invalid(
                field,
                format!("face {face} does not exist: the object has {count} faces"),
                format!("use a face index from 0 to {}", count.saturating_sub(1)),
            ));
        }
        if let Some(c) = coords.iter().find(|c| !c.is_finite()) {
            return Err(Error::invalid(
                field,
                format!("face coordinate {c} is not finite"),
                "give finite coordinates in metres",
            ));
        }
        match &self.shape {
            Shape::Polygon(p) => {
                let [s] = coords else {
                    return Err(Error::invalid(
                        field,
                        format!("a planar contact takes one face coordinate [s], got {}", coords.len()),
                        "give s, metres along the face from its start vertex",
                    ));
                };
                let len = p.face_length(face).unwrap_or(0.0);
                match (p.point_on_face(face, *s), p.outward_normal(face)) {
                    (Some(q), Some(n)) => Ok(SurfacePoint {
                        face,
                        point: Vector3::new(q.x, q.y, 0.0),
                        normal: Vector3::new(n.x, n.y, 0.0),
                    }),
                    _ => Err(Error::invalid(
                        field,
                        format!("s = {s} m is off face {face}, whose length is {len} m"),
                        format!("give s in [0, {len}] m"),
                    )),
                }
            }
            Shape::Polyhedron(p) => {
                let [u, v] = coords else {
                    return Err(Error::invalid(
                        field,
                        format!("a spatial contact takes two face coordinates [u, v], got {}", coords.len()),
                        "give u and v, metres along the face axes from the face centroid",
                    ));
                };
                match (p.point_on_face(face, &Vector2::new(*u, *v)), p.outward_normal(face)) {
                    (Some(point), Some(normal)) => Ok(SurfacePoint { face, point, normal }),
                    _ => Err(Error::invalid(
                        field,
                        format!("(u, v) = ({u}, {v}) m is off face {face}"),
                        "give a point inside the face polygon (u, v from the face centroid)",
                    )),
                }
            }
            Shape::Mesh(m) => {
                let [u, v] = coords else {
                    return Err(Error::invalid(
                        field,
                        format!("a spatial contact takes two face coordinates [u, v], got {}", coords.len()),
                        "give u and v, metres along the triangle's axes from its centroid",
                    ));
                };
                match (m.point_on_triangle(face, &Vector2::new(*u, *v)), m.normal(face)) {
                    (Some(point), Some(normal)) => Ok(SurfacePoint { face, point, normal }),
                    _ => Err(Error::invalid(
                        field,
                        format!("(u, v) = ({u}, {v}) m is off triangle {face}"),
                        "give a point inside the triangle (u, v from its centroid), or give the contact as a `point`",
                    )),
                }
            }
        }
    }

    /// The surface point nearest `point` (object frame, m), which must lie within `tolerance_m`
    /// (m) of the surface.
    ///
    /// A planar object's surface is its outline in z = 0, so `point.z` counts in the distance.
    /// On an edge or vertex shared by faces, a face whose interior holds the point wins, then the
    /// lowest face index. Errors, naming `field`, when the point is farther than the tolerance.
    pub fn surface_point_near(
        &self,
        point: &Vector3<f64>,
        tolerance_m: f64,
        field: &str,
    ) -> Result<SurfacePoint, Error> {
        if !point.iter().all(|c| c.is_finite()) {
            return Err(Error::invalid(
                field,
                "contact coordinates must be finite",
                "give finite coordinates in metres",
            ));
        }
        if !(tolerance_m.is_finite() && tolerance_m >= 0.0) {
            return Err(Error::invalid(
                field,
                format!("surface tolerance must be finite and non-negative, got {tolerance_m} m"),
                "give a tolerance in metres",
            ));
        }
        let (sp, distance) = match &self.shape {
            Shape::Polygon(p) => {
                let c = p.closest_surface_point(&point.xy());
                let n = p.outward_normal(c.face).unwrap_or_else(Vector2::zeros);
                (
                    SurfacePoint {
                        face: c.face,
                        point: Vector3::new(c.point.x, c.point.y, 0.0),
                        normal: Vector3::new(n.x, n.y, 0.0),
                    },
                    c.distance.hypot(point.z),
                )
            }
            Shape::Polyhedron(p) => {
                let c = p.closest_surface_point(point);
                let n = p.outward_normal(c.face).unwrap_or_else(Vector3::zeros);
                (SurfacePoint { face: c.face, point: c.point, normal: n }, c.distance)
            }
            Shape::Mesh(m) => {
                let c = m.closest_point(point);
                (SurfacePoint { face: c.triangle, point: c.point, normal: c.normal }, c.distance)
            }
        };
        if distance > tolerance_m {
            return Err(Error::invalid(
                field,
                format!(
                    "contact off the object's surface by {distance:.6} m (tolerance {tolerance_m} m); nearest surface point [{:.6}, {:.6}, {:.6}] m on face {}",
                    sp.point.x, sp.point.y, sp.point.z, sp.face
                ),
                "move the contact onto the surface (object frame, origin at the centre of mass)",
            ));
        }
        Ok(sp)
    }

    /// Distance (m) from `sp` to the nearest vertex of its face: along the edge for a planar
    /// object, straight in the face plane for a polyhedron. The planner keeps contacts a minimum
    /// clearance (the paper: 5 mm) from vertices. Returns 0 if `sp.face` names no face, so such a
    /// point never passes a clearance test.
    ///
    /// A mesh's facet vertices are not corners of the object: for a mesh this is the distance
    /// (straight, m) to the nearest *sharp* edge ([`TriMesh::sharp_edge_clearance`]), infinite if
    /// the mesh has none.
    pub fn vertex_clearance(&self, sp: &SurfacePoint) -> f64 {
        let nearest = match &self.shape {
            Shape::Polygon(p) => p.face_ends(sp.face).map(|(a, b)| {
                let q = sp.point.xy();
                (q - a).norm().min((q - b).norm())
            }),
            Shape::Polyhedron(p) => p
                .face_vertices(sp.face)
                .map(|vs| vs.iter().map(|v| (sp.point - v).norm()).fold(f64::INFINITY, f64::min)),
            Shape::Mesh(m) => (sp.face < m.triangle_count()).then(|| m.sharp_edge_clearance(&sp.point)),
        };
        nearest.unwrap_or(0.0)
    }
}

/// A given centre of mass (shape frame, m) must be finite.
fn check_com<D: nalgebra::Dim, S: nalgebra::RawStorage<f64, D>>(
    c: nalgebra::Matrix<f64, D, nalgebra::U1, S>,
    field: &str,
) -> Result<nalgebra::Matrix<f64, D, nalgebra::U1, S>, Error> {
    if c.iter().all(|x| x.is_finite()) {
        Ok(c)
    } else {
        Err(Error::invalid(
            format!("{field}.com"),
            "the centre of mass must be finite",
            "give finite coordinates in metres, or omit it to use the centroid",
        ))
    }
}

/// Errors unless `mass` (kg) is finite and positive.
fn check_mass(mass: f64, field: &str) -> Result<(), Error> {
    if mass.is_finite() && mass > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            format!("{field}.mass"),
            format!("the mass must be finite and positive, got {mass} kg"),
            "give the object's mass in kilograms",
        ))
    }
}

/// Checks a user inertia tensor (kg m²): finite, symmetric (relative 1e-9) and positive definite.
/// Returns it exactly symmetrised.
fn check_inertia(i: &Matrix3<f64>, field: &str) -> Result<Matrix3<f64>, Error> {
    if !i.iter().all(|x| x.is_finite()) {
        return Err(Error::invalid(field, "inertia entries must be finite", "give a finite 3x3 tensor in kg m²"));
    }
    let scale = i.amax();
    if (i - i.transpose()).amax() > 1e-9 * scale {
        return Err(Error::invalid(
            field,
            "the inertia tensor is not symmetric",
            "give a symmetric tensor (I_xy = I_yx, ...) about the centre of mass",
        ));
    }
    let sym = (i + i.transpose()) / 2.0;
    let min_eig = SymmetricEigen::new(sym).eigenvalues.min();
    if !(min_eig.is_finite() && min_eig > 0.0) {
        return Err(Error::invalid(
            field,
            format!("the inertia tensor is not positive definite: smallest principal moment {min_eig:e} kg m²"),
            "give a positive definite tensor about the centre of mass, or omit it for a uniform solid",
        ));
    }
    Ok(sym)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    const A: f64 = 0.025; // hexagon circumradius, m

    fn hexagon_object() -> ObjectModel {
        let hex = Polygon::new(regular_polygon(6, A, FRAC_PI_2), "object.shape.vertices").unwrap();
        ObjectModel::planar(hex, 0.066, None, None, "object").unwrap()
    }

    fn l_object() -> ObjectModel {
        let pts = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 3.0), (0.0, 3.0)];
        let l = Polygon::new(pts.iter().map(|&(x, y)| Vector2::new(x, y) * 0.01).collect(), "l").unwrap();
        let prism = Polyhedron::prism(&l, 0.01, "object.shape").unwrap();
        ObjectModel::spatial(prism, 0.0324, None, None, "object").unwrap()
    }

    #[test]
    fn planar_hexagon_inertia() {
        let o = hexagon_object();
        // Izz = m (5 sqrt3 / 8 a^4) / (3 sqrt3 / 2 a^2) = 5 m a^2 / 12.
        let izz = 5.0 * 0.066 * A * A / 12.0;
        assert!((o.inertia[(2, 2)] - izz).abs() < 1e-12 * izz);
        assert!((o.inertia[(0, 0)] + o.inertia[(1, 1)] - izz).abs() < 1e-12 * izz);
        assert_eq!(o.face_count(), 6);
        assert!(o.is_planar());
        let given = ObjectModel::planar(
            Polygon::new(regular_polygon(6, A, FRAC_PI_2), "v").unwrap(),
            0.066,
            None,
            Some(2e-5),
            "object",
        )
        .unwrap();
        assert!((given.inertia[(2, 2)] - 2e-5).abs() < 1e-18);
    }

    #[test]
    fn explicit_com_moves_the_shape() {
        let rect = Polygon::new(
            vec![Vector2::new(0.0, 0.0), Vector2::new(0.04, 0.0), Vector2::new(0.04, 0.02), Vector2::new(0.0, 0.02)],
            "v",
        )
        .unwrap();
        let centred = ObjectModel::planar(rect.clone(), 0.1, None, None, "o").unwrap();
        let Shape::Polygon(p) = &centred.shape else { panic!("planar") };
        assert!(p.centroid().norm() < 1e-17);
        let off = ObjectModel::planar(rect, 0.1, Some(Vector2::new(0.01, 0.01)), None, "o").unwrap();
        let Shape::Polygon(p) = &off.shape else { panic!("planar") };
        assert!((p.centroid() - Vector2::new(0.01, 0.0)).norm() < 1e-17);
        // Parallel axis: about the given COM the plate is 0.1 * 0.01² heavier in Izz.
        let diff = off.inertia[(2, 2)] - centred.inertia[(2, 2)];
        assert!((diff - 0.1 * 1e-4).abs() < 1e-15);
    }

    #[test]
    fn bad_mass_and_inertia_are_errors() {
        let hex = || Polygon::new(regular_polygon(6, A, 0.0), "v").unwrap();
        for m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = ObjectModel::planar(hex(), m, None, None, "object").unwrap_err();
            assert!(matches!(e, Error::InvalidField { ref field, .. } if field == "object.mass"));
        }
        assert!(ObjectModel::planar(hex(), 0.1, None, Some(0.0), "object").is_err());
        assert!(ObjectModel::planar(hex(), 0.1, None, Some(-1e-5), "object").is_err());
        let cube = || Polyhedron::cuboid(&Vector3::repeat(0.02), "c").unwrap();
        let asym = Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0) * 1e-5;
        let indefinite = Matrix3::from_diagonal(&Vector3::new(1e-5, 1e-5, -1e-6));
        for bad in [asym, indefinite, Matrix3::zeros()] {
            let e = ObjectModel::spatial(cube(), 0.1, None, Some(bad), "object").unwrap_err();
            assert!(matches!(e, Error::InvalidField { ref field, .. } if field == "object.inertia"));
        }
        let good = Matrix3::from_diagonal(&Vector3::new(1e-5, 2e-5, 2.5e-5));
        let o = ObjectModel::spatial(cube(), 0.1, None, Some(good), "object").unwrap();
        assert_eq!(o.inertia, good);
    }

    #[test]
    fn spatial_default_is_uniform_about_com() {
        let o = l_object();
        let Shape::Polyhedron(p) = &o.shape else { panic!("spatial") };
        assert!(p.centroid().norm() < 1e-15);
        assert!((o.inertia - p.inertia_about_centroid(o.mass)).norm() < 1e-15);
        assert!(!o.is_planar());
    }

    #[test]
    fn planar_round_trip() {
        let o = hexagon_object();
        for k in 0..o.face_count() {
            let sp = o.surface_point_on_face(k, &[0.4 * A], "grasp.contacts.0").unwrap();
            assert!(sp.point.z == 0.0 && (sp.normal.norm() - 1.0).abs() < 1e-15);
            let off = sp.point + sp.normal * 2e-4 + Vector3::new(0.0, 0.0, 1e-4);
            let near = o.surface_point_near(&off, 1e-3, "grasp.contacts.0").unwrap();
            assert_eq!(near.face, k);
            assert!((near.point - sp.point).norm() < 1e-15);
            // Hexagon edges are a long: 0.4 a from the start, 0.4 a from the nearer vertex.
            assert!((o.vertex_clearance(&sp) - 0.4 * A).abs() < 1e-15);
        }
    }

    #[test]
    fn spatial_round_trip() {
        let o = l_object();
        for k in 0..o.face_count() {
            let Ok(sp) = o.surface_point_on_face(k, &[0.001, 0.002], "c") else {
                continue;
            };
            let near = o.surface_point_near(&(sp.point + sp.normal * 1e-4), 1e-3, "c").unwrap();
            assert_eq!(near.face, k);
            assert!((near.point - sp.point).norm() < 1e-15);
            assert!(o.vertex_clearance(&sp) > 0.0);
        }
        // A point on the edge shared by faces 0 (-y) and 1 (+x) picks a face deterministically.
        let Shape::Polyhedron(p) = &o.shape else { panic!("spatial") };
        let corner = p.vertices()[1];
        let near = o.surface_point_near(&corner, 1e-6, "c").unwrap();
        assert_eq!(near.face, 0);
        assert_eq!(o.vertex_clearance(&near), 0.0);
    }

    #[test]
    fn off_surface_and_bad_faces_are_errors() {
        let o = hexagon_object();
        let e = o.surface_point_near(&Vector3::new(0.0, 0.0, 0.0), 1e-3, "grasp.contacts.1").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("grasp.contacts.1"), "{msg}");
        assert!(msg.contains("off the object's surface by"), "{msg}");
        assert!(o.surface_point_on_face(6, &[0.001], "c").is_err());
        assert!(o.surface_point_on_face(usize::MAX, &[0.001], "c").is_err());
        assert!(o.surface_point_on_face(0, &[A * 1.01], "c").is_err());
        assert!(o.surface_point_on_face(0, &[-0.001], "c").is_err());
        assert!(o.surface_point_on_face(0, &[0.001, 0.0], "c").is_err());
        assert!(o.surface_point_on_face(0, &[f64::NAN], "c").is_err());
        assert!(o.surface_point_near(&Vector3::new(f64::NAN, 0.0, 0.0), 1e-3, "c").is_err());
        let bad = SurfacePoint { face: 17, point: Vector3::zeros(), normal: Vector3::x() };
        assert_eq!(o.vertex_clearance(&bad), 0.0);
        let s = l_object();
        assert!(s.surface_point_on_face(8, &[0.0, 0.0], "c").is_err());
        assert!(s.surface_point_on_face(0, &[1.0, 0.0], "c").is_err());
        assert!(s.surface_point_on_face(0, &[0.0], "c").is_err());
        let e = s.surface_point_near(&Vector3::new(0.1, 0.0, 0.0), 1e-3, "c").unwrap_err();
        assert!(e.to_string().contains("off the object's surface by"));
    }
}
