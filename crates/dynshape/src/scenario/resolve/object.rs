//! The object of a scenario: a polygon, a polyhedron or a mesh, its mass properties and the
//! mesh's settings.

use super::super::schema::{Scenario, ShapeSpec};
use super::checks::*;
use crate::error::Error;
use crate::linalg::inertia_tensor;
use crate::object::ObjectModel;
use crate::object::mesh::{self, MeshFormat, MeshSource, TriMesh};
use crate::object::polygon::{Polygon, regular_polygon};
use crate::object::polyhedron::Polyhedron;
use crate::space::Dimension;
use nalgebra::{Matrix3, Vector2, Vector3};

/// Built-in meshes parsed so far, by path and scale (see [`super::super::assets::ParsedBuiltins`]).
pub(super) static BUILTIN_MESHES: super::super::assets::ParsedBuiltins<TriMesh> =
    super::super::assets::ParsedBuiltins::new();

pub(super) fn vertices2(v: &[Vec<f64>], field: &str) -> Result<Vec<Vector2<f64>>, Error> {
    v.iter()
        .enumerate()
        .map(|(k, p)| position(p, Dimension::Planar, &format!("{field}.{k}")).map(|p| Vector2::new(p.x, p.y)))
        .collect()
}

pub(super) fn wrong_dim(dim: Dimension, kind: &str) -> Error {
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
pub(super) fn check_vertex_count(s: &Scenario, field: &str, n: usize) -> Result<(), Error> {
    use crate::budget::{Estimate, cost, product};
    let n = n as u64;
    let estimate = Estimate {
        work: product(&[n, n, cost::POLYGON_VERTEX_PAIR]),
        bytes: n.checked_mul(cost::POLYGON_VERTEX_BYTES),
    };
    s.limits.budget().check(field, estimate, "give fewer vertices (a smooth outline needs a few hundred at most)")
}

pub(super) fn build_object(s: &Scenario) -> Result<(ObjectModel, Vector3<f64>), Error> {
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
pub(super) struct MeshSettings {
    /// Metres per file unit.
    pub(super) scale: f64,
    pub(super) sharp_edge_rad: f64,
    pub(super) edge_clearance_m: f64,
    pub(super) contact_tolerance_m: f64,
    pub(super) weld: mesh::Weld,
}

/// The settings of the scenario's mesh shape, `None` for other shapes.
pub(super) fn mesh_settings(s: &Scenario) -> Result<Option<MeshSettings>, Error> {
    let ShapeSpec::Mesh { units, scale, sharp_edge_deg, edge_clearance_m, contact_tolerance_m, weld, .. } =
        &s.object.shape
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
    let weld = match weld.as_deref() {
        None => mesh::Weld::Auto,
        Some(name) => mesh::Weld::from_name(name).ok_or_else(|| {
            Error::invalid(
                format!("{f}.weld"),
                "unknown welding (the setting names how the file's vertices are merged)",
                "use \"auto\" (the file's indexing when it closes the surface, else by position), \"position\" or \"none\"",
            )
        })?,
    };
    Ok(Some(MeshSettings {
        weld,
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
pub(super) fn build_mesh_object(s: &Scenario) -> Result<(ObjectModel, Vector3<f64>), Error> {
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
        use super::super::assets::{FileKind, read_asset_as, text_of};
        let mut bytes = read_asset_as(&s.assets, file, field, FileKind::Mesh)?;
        let shown = s.assets.display(file);
        if format == MeshFormat::Obj {
            bytes = text_of(bytes, &shown, "a Wavefront OBJ text file")
                .map_err(|r| Error::invalid(field, r.reason, r.fix))?
                .into_bytes();
        }
        TriMesh::from_bytes_welded(&bytes, format, settings.scale, settings.weld, MeshSource { field, file: &shown })
    };
    // The parse parameter: the scale's bits and the welding, which both change the mesh.
    let param = settings.scale.to_bits() ^ (settings.weld as u64).rotate_right(2);
    let mut trimesh = match s.assets {
        super::super::assets::AssetRoot::Builtin => BUILTIN_MESHES.get_or_parse(file, param, parse)?,
        super::super::assets::AssetRoot::Dir(_) => {
            super::super::assets::parse_disk_file(&s.assets, file, param, parse)?
        }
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
