//! Closed triangle meshes: objects from OBJ and STL files.
//!
//! A [`TriMesh`] is a validated closed, consistently and outwardly oriented triangle surface in
//! metres. Construction ([`TriMesh::new`], [`TriMesh::from_obj_bytes`], [`TriMesh::from_stl_bytes`])
//! checks, in this order, and fails with an [`Error`] that names the file, the element and the fix:
//!
//! 1. every coordinate finite, every triangle's vertex index in range, the mesh within
//!    [`MAX_MESH_COORDINATE_M`] of the origin and at least [`MIN_MESH_SIZE_M`] across (else the
//!    file's unit is wrong);
//! 2. vertices welded as [`Weld`] says (by default): positions closer than [`WELD_REL_TOL`] times the bounding-box diagonal become
//!    one vertex (STL stores every triangle's corners separately; OBJ groups repeat shared ones),
//!    unless the file's own indexing already closes the surface (every edge of two triangles,
//!    traversed in opposite directions): then it is kept, since welding by position could merge
//!    two distinct vertices where the surface touches itself (a pinch) and make a valid mesh
//!    non-manifold;
//! 3. triangles whose corners coincide after welding (two equal indices) are *dropped* and counted
//!    in [`TriMesh::dropped_triangles`]: they have no area and their two edges cancel, so dropping
//!    them cannot open the mesh. A triangle with three distinct corners but (near) zero area, a
//!    sliver, is an *error*: its normal is undefined and dropping it could open the mesh;
//! 4. every edge shared by exactly two triangles (one: the mesh is open; three or more: it is not
//!    manifold), traversed in opposite directions by them (else the orientation is inconsistent);
//! 5. the enclosed (signed) volume positive: a consistently *inward* mesh is an error whose fix is
//!    to flip it (reverse every triangle's vertex order); it is not flipped silently;
//! 6. no two triangles crossing, and every shell (connected part) oriented as its nesting requires:
//!    outward at even depth, inward (a cavity) at odd depth (the `shells` checks).
//!
//! Mass properties (volume, centroid, full inertia tensor) come from the divergence theorem over
//! the signed tetrahedra spanned by each triangle and a reference point; they are exact for the
//! faceted solid. Normals are *faceted*: a surface point's normal is its triangle's (no smoothing
//! across edges), so a contact's friction cone is that of the facet it lies on.
//!
//! Sharp edges: an edge whose dihedral angle (the angle between its two triangles' outward
//! normals) exceeds a threshold, default [`DEFAULT_SHARP_EDGE_DEG`] = 20 degrees, so that the side
//! of a cylinder faceted with 64 or more sides is smooth (5.6 degrees between neighbours) and its
//! rims (90 degrees) are sharp. Contacts keep a clearance from sharp edges, the 3-D analogue of the
//! paper's 5 mm from a polygon's vertices ([`DEFAULT_EDGE_CLEARANCE_M`]).

mod bvh;
mod load;
mod sample;
mod shells;
#[cfg(test)]
mod tests;

use nalgebra::{Matrix3, Vector2, Vector3};

pub use sample::SurfaceSample;

use crate::error::Error;
use bvh::Bvh;

/// Vertices closer than this fraction of the bounding-box diagonal are welded into one.
pub const WELD_REL_TOL: f64 = 1e-9;

/// A triangle whose doubled area is below this fraction of the squared bounding-box diagonal is a
/// sliver (an error).
pub const SLIVER_REL_TOL: f64 = 1e-14;

/// Default dihedral angle above which an edge is sharp, degrees.
pub const DEFAULT_SHARP_EDGE_DEG: f64 = 20.0;

/// Default clearance of contacts from sharp edges, m (the paper's 5 mm from vertices).
pub const DEFAULT_EDGE_CLEARANCE_M: f64 = 0.005;

/// Default largest distance from a contact given as a point to the mesh surface, m. A faceted
/// surface departs from the smooth one it approximates (a cylinder of radius r with n sides by
/// `r (1 - cos(pi/n))`), so a point placed on the smooth design surface must be accepted.
pub const DEFAULT_CONTACT_TOLERANCE_M: f64 = 1e-3;

/// How the vertices of a mesh file become the mesh's vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Weld {
    /// The file's own indexing where it already closes the surface (every edge of two triangles,
    /// traversed in opposite directions); otherwise welded by position. Welding then never makes a
    /// closed file non-manifold.
    #[default]
    Auto,
    /// Always welded by position (within [`WELD_REL_TOL`] of the size).
    Position,
    /// The file's indexing as it is (an STL reader still merges bit-identical corners).
    None,
}

impl Weld {
    /// The setting named `name` (`"auto"`, `"position"`, `"none"`).
    pub fn from_name(name: &str) -> Option<Weld> {
        match name {
            "auto" => Some(Weld::Auto),
            "position" => Some(Weld::Position),
            "none" => Some(Weld::None),
            _ => None,
        }
    }
}

/// The file format of a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ (text).
    Obj,
    /// STL, binary or ASCII.
    Stl,
}

impl MeshFormat {
    /// The format named by a file name's extension (`.obj`, `.stl`, any case).
    pub fn from_path(path: &str) -> Option<MeshFormat> {
        let ext = path.rsplit_once('.')?.1.to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Some(MeshFormat::Obj),
            "stl" => Some(MeshFormat::Stl),
            _ => None,
        }
    }
}

/// One undirected edge of the mesh with its two triangles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshEdge {
    /// Vertex indices, `vertices[0] < vertices[1]`.
    pub vertices: [usize; 2],
    /// The two triangles that share the edge.
    pub triangles: [usize; 2],
    /// Angle between the two triangles' outward normals, rad, in `[0, pi]` (0: flat). Convex and
    /// concave creases alike.
    pub dihedral_rad: f64,
}

/// The mass properties of a uniform solid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Volume, m³.
    pub volume: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass (the volume centroid), mesh frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, mesh-frame axes, kg m² (products of inertia
    /// included: `I_xy = -∫ x y dm`).
    pub inertia: Matrix3<f64>,
}

/// The point of the mesh surface closest to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshPoint {
    /// Triangle index.
    pub triangle: usize,
    /// The surface point, mesh frame, m.
    pub point: Vector3<f64>,
    /// Unit outward normal of the triangle (faceted).
    pub normal: Vector3<f64>,
    /// Distance from the query point to `point`, m.
    pub distance: f64,
}

/// A closed, outward-oriented triangle mesh, m. See the module documentation for the checks.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    vertices: Vec<Vector3<f64>>,
    triangles: Vec<[usize; 3]>,
    /// Unit outward normal of each triangle.
    normals: Vec<Vector3<f64>>,
    /// Area of each triangle, m².
    areas: Vec<f64>,
    edges: Vec<MeshEdge>,
    /// Indices into `edges` of the edges sharper than `sharp_edge_rad`.
    sharp: Vec<usize>,
    sharp_edge_rad: f64,
    dropped: usize,
    volume: f64,
    centroid: Vector3<f64>,
    /// `∫ (r·r I - r rᵀ) dV` about the centroid, m⁵ (the inertia tensor per unit density).
    unit_inertia: Matrix3<f64>,
    bvh: Bvh,
}

/// Where a mesh came from, for error messages: the scenario field and the file.
#[derive(Debug, Clone, Copy)]
pub struct MeshSource<'a> {
    /// Dotted path of the scenario field that names the mesh (the error's field).
    pub field: &'a str,
    /// The file name (or any label), quoted in the error's reason.
    pub file: &'a str,
}

impl MeshSource<'_> {
    fn err(&self, reason: impl std::fmt::Display, fix: impl Into<String>) -> Error {
        Error::invalid(self.field, format!("mesh `{}`: {reason}", self.file), fix)
    }
}

impl TriMesh {
    /// A mesh from vertex positions (m) and triangles (vertex indices, counter-clockwise seen from
    /// outside), validated as described in the module documentation.
    pub fn new(vertices: Vec<Vector3<f64>>, triangles: Vec<[usize; 3]>, source: MeshSource) -> Result<Self, Error> {
        TriMesh::with_weld(vertices, triangles, Weld::Auto, source)
    }

    /// [`TriMesh::new`] with the vertex welding chosen by `weld`.
    pub fn with_weld(
        vertices: Vec<Vector3<f64>>,
        triangles: Vec<[usize; 3]>,
        weld: Weld,
        source: MeshSource,
    ) -> Result<Self, Error> {
        if let Some((k, v)) = vertices.iter().enumerate().find(|(_, v)| !v.iter().all(|c| c.is_finite())) {
            return Err(source.err(
                format!("vertex {k} has a non-finite coordinate [{}, {}, {}]", v.x, v.y, v.z),
                "give finite coordinates (repair or re-export the mesh)",
            ));
        }
        if triangles.is_empty() {
            return Err(source.err("the mesh has no triangles", "give a file with triangle (or polygon) faces"));
        }
        let n = vertices.len();
        if let Some((t, tri)) = triangles.iter().enumerate().find(|(_, t)| t.iter().any(|&i| i >= n)) {
            return Err(source.err(
                format!("triangle {t} refers to vertex {tri:?}, but the mesh has {n} vertices"),
                "use vertex indices below the number of vertices",
            ));
        }
        let (lo, hi) = bounds(&vertices);
        let diag = (hi - lo).norm();
        if diag <= 0.0 {
            return Err(source.err("every vertex is at the same point", "give a solid with a non-zero size"));
        }
        check_extent(&lo, &hi, source)?;
        // Weld (unless the file's indexing is closed already, or as `weld` says), then drop
        // collapsed triangles and compact the vertices in order of first use.
        let keep_indexing = match weld {
            Weld::Auto => closed_as_indexed(&triangles),
            Weld::Position => false,
            Weld::None => true,
        };
        let rep = if keep_indexing { (0..n).collect() } else { weld_by_position(&vertices, &lo, WELD_REL_TOL * diag) };
        let mut new_index = vec![usize::MAX; n];
        let mut kept_vertices = Vec::new();
        let mut kept = Vec::with_capacity(triangles.len());
        let mut original = Vec::with_capacity(triangles.len());
        let mut dropped = 0;
        for (t, tri) in triangles.iter().enumerate() {
            let w = tri.map(|i| rep[i]);
            if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
                dropped += 1;
                continue;
            }
            let c = w.map(|i| {
                if new_index[i] == usize::MAX {
                    new_index[i] = kept_vertices.len();
                    kept_vertices.push(vertices[i]);
                }
                new_index[i]
            });
            kept.push(c);
            original.push(t);
        }
        if kept.is_empty() {
            return Err(source.err(
                format!("all {} triangles are degenerate (corners coincide)", triangles.len()),
                "give a mesh of a solid",
            ));
        }
        let vertices = kept_vertices;
        let triangles = kept;
        let mut normals = Vec::with_capacity(triangles.len());
        let mut areas = Vec::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|i| vertices[i]);
            let cross = (b - a).cross(&(c - a));
            let doubled = cross.norm();
            if doubled <= SLIVER_REL_TOL * diag * diag {
                return Err(source.err(
                    format!(
                        "triangle {} (in file order) has (near) zero area {:.3e} m² with distinct corners [{:.6}, {:.6}, {:.6}], [{:.6}, {:.6}, {:.6}], [{:.6}, {:.6}, {:.6}] m",
                        original[t],
                        0.5 * doubled,
                        a.x,
                        a.y,
                        a.z,
                        b.x,
                        b.y,
                        b.z,
                        c.x,
                        c.y,
                        c.z
                    ),
                    "remove the sliver triangle or repair the mesh (e.g. merge close vertices) in a mesh tool",
                ));
            }
            normals.push(cross / doubled);
            areas.push(0.5 * doubled);
        }
        let edges = edges_of(&vertices, &triangles, &normals, &original, weld, source)?;
        let (volume, centroid, unit_inertia) = moments(&vertices, &triangles, &(0.5 * (lo + hi)));
        // `volume` is finite: every coordinate is.
        if volume <= SLIVER_REL_TOL * diag * diag * diag {
            return Err(if volume < 0.0 {
                source.err(
                    format!(
                        "the triangles wind inward (clockwise seen from outside): the enclosed volume is {volume:.6e} m³"
                    ),
                    "flip the mesh (reverse every triangle's vertex order, i.e. flip the normals) in a mesh tool",
                )
            } else {
                source.err(format!("the mesh encloses no volume ({volume:.3e} m³)"), "give the mesh of a solid")
            });
        }
        let bvh = Bvh::build(&vertices, &triangles);
        shells::check_shells(&vertices, &triangles, &edges, &original, source)?;
        shells::check_self_intersection(&vertices, &triangles, &normals, &bvh, &original, diag, source)?;
        let mut mesh = TriMesh {
            vertices,
            triangles,
            normals,
            areas,
            edges,
            sharp: Vec::new(),
            sharp_edge_rad: 0.0,
            dropped,
            volume,
            centroid,
            unit_inertia,
            bvh,
        };
        mesh.set_sharp_edge_angle(DEFAULT_SHARP_EDGE_DEG.to_radians());
        Ok(mesh)
    }

    /// A mesh from the bytes of an OBJ file: every object and group merged into one mesh,
    /// polygons triangulated (fan), materials, texture coordinates, normals, points and lines
    /// ignored. Coordinates are multiplied by `scale` to give metres (1 for a file in m, 0.001 for
    /// mm). Errors name `source` and, for a bad vertex line, its line number.
    pub fn from_obj_bytes(bytes: &[u8], scale: f64, source: MeshSource) -> Result<Self, Error> {
        TriMesh::from_bytes_welded(bytes, MeshFormat::Obj, scale, Weld::Auto, source)
    }

    /// A mesh from the bytes of an STL file (binary or ASCII), corners welded (see
    /// [`WELD_REL_TOL`]), coordinates multiplied by `scale` to give metres. The facet normals
    /// stored in the file are ignored: the orientation is the vertex order.
    pub fn from_stl_bytes(bytes: &[u8], scale: f64, source: MeshSource) -> Result<Self, Error> {
        TriMesh::from_bytes_welded(bytes, MeshFormat::Stl, scale, Weld::Auto, source)
    }

    /// A mesh from file bytes in `format`.
    pub fn from_bytes(bytes: &[u8], format: MeshFormat, scale: f64, source: MeshSource) -> Result<Self, Error> {
        TriMesh::from_bytes_welded(bytes, format, scale, Weld::Auto, source)
    }

    /// A mesh from file bytes in `format`, its vertices welded as `weld` says.
    pub fn from_bytes_welded(
        bytes: &[u8],
        format: MeshFormat,
        scale: f64,
        weld: Weld,
        source: MeshSource,
    ) -> Result<Self, Error> {
        check_scale(scale, source)?;
        let (vertices, triangles) = match format {
            MeshFormat::Obj => load::obj(bytes, source)?,
            MeshFormat::Stl => load::stl(bytes, source)?,
        };
        TriMesh::with_weld(vertices.into_iter().map(|v| v * scale).collect(), triangles, weld, source)
    }

    /// Vertex positions, m (welded, in order of first use by a triangle).
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    /// Triangles: vertex indices, counter-clockwise seen from outside.
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Unit outward normal of triangle `t`.
    pub fn normal(&self, t: usize) -> Option<Vector3<f64>> {
        self.normals.get(t).copied()
    }

    /// Area of triangle `t`, m².
    pub fn area(&self, t: usize) -> Option<f64> {
        self.areas.get(t).copied()
    }

    /// Total surface area, m².
    pub fn surface_area(&self) -> f64 {
        self.areas.iter().sum()
    }

    /// The edges, each with its two triangles and dihedral angle.
    pub fn edges(&self) -> &[MeshEdge] {
        &self.edges
    }

    /// Number of collapsed triangles dropped at construction.
    pub fn dropped_triangles(&self) -> usize {
        self.dropped
    }

    /// Enclosed volume, m³.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// Volume centroid (centre of mass at uniform density), mesh frame, m.
    pub fn centroid(&self) -> Vector3<f64> {
        self.centroid
    }

    /// Mass properties of the uniform solid of `density` (kg/m³): mass `density * volume`, centre
    /// of mass at the centroid, inertia tensor about it.
    pub fn mass_properties(&self, density: f64) -> MassProperties {
        MassProperties {
            volume: self.volume,
            mass: density * self.volume,
            com: self.centroid,
            inertia: self.unit_inertia * density,
        }
    }

    /// Inertia tensor of the uniform solid of `mass` (kg) about `point` (mesh frame, m), kg m²
    /// (parallel-axis theorem from the centroid).
    pub fn inertia_about(&self, mass: f64, point: &Vector3<f64>) -> Matrix3<f64> {
        let d = self.centroid - point;
        self.unit_inertia * (mass / self.volume) + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
    }

    /// Axis-aligned bounding box `(lower, upper)`, m.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        bounds(&self.vertices)
    }

    /// The mesh moved by `offset` (m); sharp-edge threshold kept.
    pub fn translated(&self, offset: &Vector3<f64>) -> TriMesh {
        let mut m = self.clone();
        for v in m.vertices.iter_mut() {
            *v += offset;
        }
        m.centroid += offset;
        m.bvh.translate(offset);
        m
    }

    /// The mesh rotated by `rotation` then moved by `offset`: `v -> R v + t` (for invariance tests
    /// and for placing a mesh in another frame).
    pub fn transformed(&self, rotation: &Matrix3<f64>, offset: &Vector3<f64>) -> TriMesh {
        let mut m = self.clone();
        for v in m.vertices.iter_mut() {
            *v = rotation * *v + offset;
        }
        for n in m.normals.iter_mut() {
            *n = rotation * *n;
        }
        m.centroid = rotation * m.centroid + offset;
        m.unit_inertia = rotation * m.unit_inertia * rotation.transpose();
        m.bvh = Bvh::build(&m.vertices, &m.triangles);
        m
    }

    /// The dihedral angle above which an edge is sharp, rad.
    pub fn sharp_edge_angle(&self) -> f64 {
        self.sharp_edge_rad
    }

    /// Sets the dihedral angle (rad) above which an edge is sharp (default
    /// [`DEFAULT_SHARP_EDGE_DEG`]).
    pub fn set_sharp_edge_angle(&mut self, angle_rad: f64) {
        self.sharp_edge_rad = angle_rad;
        self.sharp = (0..self.edges.len()).filter(|&e| self.edges[e].dihedral_rad > angle_rad).collect();
    }

    /// The sharp edges as segments `[start, end]`, m.
    pub fn sharp_edges(&self) -> Vec<[Vector3<f64>; 2]> {
        self.sharp.iter().map(|&e| self.edges[e].vertices.map(|i| self.vertices[i])).collect()
    }

    /// Distance (m) from `p` to the nearest sharp edge; infinite if the mesh has none (a smooth
    /// closed surface has none only if it is finely faceted everywhere).
    pub fn sharp_edge_clearance(&self, p: &Vector3<f64>) -> f64 {
        self.sharp
            .iter()
            .map(|&e| {
                let [a, b] = self.edges[e].vertices.map(|i| self.vertices[i]);
                point_segment_distance(p, &a, &b)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The surface point closest to `p` (mesh frame, m), with its triangle's outward normal. On an
    /// edge or vertex shared by triangles with equal distances, the lowest triangle index wins
    /// (the result equals a brute-force search over every triangle).
    pub fn closest_point(&self, p: &Vector3<f64>) -> MeshPoint {
        let (t, q, d2) = self.bvh.closest(p, &self.vertices, &self.triangles);
        MeshPoint { triangle: t, point: q, normal: self.normals[t], distance: d2.sqrt() }
    }

    /// [`TriMesh::closest_point`] by testing every triangle (a reference for tests; O(n)).
    pub fn closest_point_brute_force(&self, p: &Vector3<f64>) -> MeshPoint {
        let mut best = (0, *p, f64::INFINITY);
        for (t, tri) in self.triangles.iter().enumerate() {
            let q = closest_on_triangle(p, &self.vertices[tri[0]], &self.vertices[tri[1]], &self.vertices[tri[2]]);
            let d2 = (p - q).norm_squared();
            if d2 < best.2 {
                best = (t, q, d2);
            }
        }
        MeshPoint { triangle: best.0, point: best.1, normal: self.normals[best.0], distance: best.2.sqrt() }
    }

    /// The smallest `triangle_distance2(corners)` (m²) over the triangles near the query box
    /// `[lo, hi]` (mesh frame, m), or `limit2` (m²) when none is smaller: a bounding-volume
    /// descent for any query held in that box (a segment, a rectangle), where
    /// `triangle_distance2` is the squared distance from the query to a triangle.
    pub fn min_distance2_near(
        &self,
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        limit2: f64,
        triangle_distance2: &mut dyn FnMut(&[Vector3<f64>; 3]) -> f64,
    ) -> f64 {
        let (vertices, triangles) = (&self.vertices, &self.triangles);
        self.bvh.min_near_box(lo, hi, limit2, &mut |t| triangle_distance2(&triangles[t].map(|i| vertices[i])))
    }

    /// Whether `p` (mesh frame, m) lies inside the closed mesh or on its surface (within 1 nm, as
    /// [`crate::object::Polyhedron::contains`]). When the closest surface point lies inside its triangle the side follows from that
    /// triangle's normal (exact: the segment to a nearest point cannot cross the surface); on an
    /// edge or a vertex, from the winding number (the solid angle the surface subtends at `p`).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        let (lo, hi) = self.bounds();
        if (0..3).any(|k| p[k] < lo[k] - 1e-9 || p[k] > hi[k] + 1e-9) {
            return false;
        }
        let c = self.closest_point(p);
        if c.distance <= 1e-9 {
            return true;
        }
        let [a, b, t] = self.triangles[c.triangle].map(|i| self.vertices[i]);
        let n = (b - a).cross(&(t - a));
        let w = [
            (b - c.point).cross(&(t - c.point)),
            (t - c.point).cross(&(a - c.point)),
            (a - c.point).cross(&(b - c.point)),
        ];
        let interior = w.iter().all(|wi| wi.dot(&n) > 1e-9 * n.norm_squared());
        if interior {
            return (p - c.point).dot(&c.normal) < 0.0;
        }
        let mut solid_angle = 0.0;
        for tri in &self.triangles {
            let [a, b, t] = tri.map(|i| self.vertices[i] - p);
            let (la, lb, lc) = (a.norm(), b.norm(), t.norm());
            let num = a.dot(&b.cross(&t));
            let den = la * lb * lc + a.dot(&b) * lc + a.dot(&t) * lb + b.dot(&t) * la;
            solid_angle += 2.0 * num.atan2(den);
        }
        solid_angle / (4.0 * std::f64::consts::PI) > 0.5
    }

    /// In-plane frame of triangle `t` for face coordinates: origin at its centroid, `u` along its
    /// first edge, `v = normal × u` (so `u × v` is the outward normal).
    pub fn triangle_frame(&self, t: usize) -> Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        let tri = self.triangles.get(t)?;
        let [a, b, c] = tri.map(|i| self.vertices[i]);
        let u = (b - a).normalize();
        let v = self.normals[t].cross(&u);
        Some(((a + b + c) / 3.0, u, v))
    }

    /// The point at face coordinates `uv` (m along the triangle frame's axes from its centroid,
    /// see [`TriMesh::triangle_frame`]) if it lies in triangle `t` (within 1e-9 of its size).
    pub fn point_on_triangle(&self, t: usize, uv: &Vector2<f64>) -> Option<Vector3<f64>> {
        let (o, u, v) = self.triangle_frame(t)?;
        let p = o + u * uv.x + v * uv.y;
        let [a, b, c] = self.triangles[t].map(|i| self.vertices[i]);
        let n = self.normals[t];
        let size = (b - a).norm().max((c - a).norm());
        let inside =
            [(a, b), (b, c), (c, a)].iter().all(|(s, e)| n.cross(&(e - s)).normalize().dot(&(p - s)) >= -1e-9 * size);
        inside.then_some(p)
    }

    /// Candidate contact points on the surface, deterministic: no two closer than `spacing_m` (m,
    /// straight-line), each at least `clearance_m` (m) from every sharp edge, and every surface
    /// point at least `clearance_m + spacing_m / 4` from the sharp edges within `1.25 spacing_m`
    /// of a sample. Candidates on a barycentric grid of step `spacing_m / 4` on each triangle are
    /// accepted greedily in triangle order (a Poisson-disk set). Errors for a non-positive
    /// spacing, a negative clearance, or more than 2e7 candidates.
    pub fn sample_surface(&self, spacing_m: f64, clearance_m: f64) -> Result<Vec<SurfaceSample>, Error> {
        sample::sample_surface(self, spacing_m, clearance_m)
    }
}

/// Every mesh coordinate lies within this distance of the origin, m: the bound of every position
/// in a scenario (a hand's workspace is under a metre). Past it, file units are wrong.
pub const MAX_MESH_COORDINATE_M: f64 = 10.0;

/// The smallest accepted mesh size (bounding-box diagonal), m: no fingertip grasps an object a
/// tenth of a millimetre across; smaller, the file's units are wrong.
pub const MIN_MESH_SIZE_M: f64 = 1e-4;

/// The bounds of the mesh after the scale to metres, for files in the wrong unit (a file in
/// micrometres read as metres, a scale of 1e-100) before any later check misreads them as slivers,
/// infinite masses or degenerate triangles.
fn check_extent(lo: &Vector3<f64>, hi: &Vector3<f64>, source: MeshSource) -> Result<(), Error> {
    let far = lo.amax().max(hi.amax());
    let fix = "give the file's length unit: object.shape.units = \"m\", \"cm\" or \"mm\", or object.shape.scale = metres per file unit";
    if far > MAX_MESH_COORDINATE_M {
        return Err(source.err(
            format!(
                "a vertex lies {far:.3e} m from the origin (in metres, after the unit scale), past the bound of {} m",
                MAX_MESH_COORDINATE_M
            ),
            fix,
        ));
    }
    let size = (hi - lo).norm();
    if size < MIN_MESH_SIZE_M {
        return Err(source.err(
            format!("the mesh is {size:.3e} m across (in metres, after the unit scale), under the least size of {MIN_MESH_SIZE_M} m"),
            fix,
        ));
    }
    Ok(())
}

fn check_scale(scale: f64, source: MeshSource) -> Result<(), Error> {
    if scale.is_finite() && scale > 0.0 {
        Ok(())
    } else {
        Err(source.err(
            format!("the scale to metres must be finite and positive, got {scale}"),
            "give units = \"m\", \"cm\" or \"mm\" (or a positive scale)",
        ))
    }
}

/// Component-wise bounds of a non-empty point set.
fn bounds(points: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// Whether `triangles`, as indexed (those with a repeated corner left out), form a closed surface
/// with a consistent orientation: every directed edge used once and its reverse once.
fn closed_as_indexed(triangles: &[[usize; 3]]) -> bool {
    let mut directed: rustc_hash::FxHashMap<(usize, usize), u32> = rustc_hash::FxHashMap::default();
    for t in triangles {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            continue;
        }
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    !directed.is_empty() && directed.iter().all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
}

/// Representative index of every vertex: the first vertex within `tol` (max-norm) of it
/// (`lo`: the lower bound of the points). A grid of
/// cells of size `tol` is hashed; each vertex looks in the 27 cells around it, so every pair within
/// `tol` is found. Representatives are chosen in index order, which makes the result deterministic.
fn weld_by_position(vertices: &[Vector3<f64>], lo: &Vector3<f64>, tol: f64) -> Vec<usize> {
    use std::collections::HashMap;
    // Cells counted from the lower bound: the mesh spans `diag / tol` = 1e9 cells, so every cell
    // index is exact and distinct (counted from the origin, coordinates far from it would
    // saturate the integer cast and put every vertex in one cell).
    let cell = |v: &Vector3<f64>| ((v - lo) / tol).map(|c| c.floor() as i64);
    let mut grid: HashMap<Vector3<i64>, Vec<usize>> = HashMap::new();
    let mut rep = vec![0; vertices.len()];
    for (i, v) in vertices.iter().enumerate() {
        let c = cell(v);
        let mut found = None;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = grid.get(&(c + Vector3::new(dx, dy, dz))) {
                        for &j in list {
                            if (vertices[j] - v).amax() <= tol && found.is_none_or(|f| j < f) {
                                found = Some(j);
                                if j == 0 {
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
        }
        match found {
            Some(j) => rep[i] = j,
            None => {
                rep[i] = i;
                grid.entry(c).or_default().push(i);
            }
        }
    }
    rep
}

/// Edges with their two triangles; errors for open, non-manifold and inconsistently oriented meshes.
/// `original` maps a triangle to its index in the file (for the messages).
fn edges_of(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    normals: &[Vector3<f64>],
    original: &[usize],
    weld: Weld,
    source: MeshSource,
) -> Result<Vec<MeshEdge>, Error> {
    // (low, high, triangle, forward: the triangle traverses low -> high).
    let mut half: Vec<(usize, usize, usize, bool)> = Vec::with_capacity(3 * triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            half.push((a.min(b), a.max(b), t, a < b));
        }
    }
    half.sort_unstable();
    let at = |i: usize| vertices[i];
    let describe = |a: usize, b: usize| {
        let (p, q) = (at(a), at(b));
        format!("between vertices [{:.6}, {:.6}, {:.6}] and [{:.6}, {:.6}, {:.6}] m", p.x, p.y, p.z, q.x, q.y, q.z)
    };
    let mut edges = Vec::with_capacity(half.len() / 2);
    let mut open = Vec::new();
    let mut i = 0;
    while i < half.len() {
        let mut j = i + 1;
        while j < half.len() && half[j].0 == half[i].0 && half[j].1 == half[i].1 {
            j += 1;
        }
        let (a, b) = (half[i].0, half[i].1);
        match j - i {
            1 => open.push((a, b, half[i].2)),
            2 => {
                let (t0, t1) = (half[i].2, half[i + 1].2);
                if half[i].3 == half[i + 1].3 {
                    return Err(source.err(
                        format!(
                            "inconsistent orientation: triangles {} and {} (in file order) traverse their shared edge {} in the same direction",
                            original[t0],
                            original[t1],
                            describe(a, b)
                        ),
                        "orient every triangle counter-clockwise seen from outside (a mesh tool's 'make normals consistent')",
                    ));
                }
                let (n0, n1) = (normals[t0], normals[t1]);
                edges.push(MeshEdge {
                    vertices: [a, b],
                    triangles: [t0, t1],
                    dihedral_rad: n0.cross(&n1).norm().atan2(n0.dot(&n1)),
                });
            }
            k => {
                let ts: Vec<usize> = half[i..j].iter().map(|h| original[h.2]).collect();
                let fix = match weld {
                    Weld::None => {
                        "give a 2-manifold surface: every edge shared by exactly two triangles (where two parts of the surface touch, give each its own vertices in the file)"
                    }
                    Weld::Auto | Weld::Position => {
                        "give a 2-manifold surface: every edge shared by exactly two triangles; if the file's own indexing is manifold (two parts of the surface touch at distinct vertices that welding by position merges), set object.shape.weld = \"none\""
                    }
                };
                return Err(source.err(
                    format!("non-manifold edge {} is shared by {k} triangles {ts:?} (in file order)", describe(a, b)),
                    fix,
                ));
            }
        }
        i = j;
    }
    if let Some(&(a, b, t)) = open.first() {
        return Err(source.err(
            format!(
                "the mesh is open: {} edges belong to one triangle only, e.g. the edge {} of triangle {} (in file order)",
                open.len(),
                describe(a, b),
                original[t]
            ),
            match weld {
                Weld::None => "close the holes in a mesh tool, or weld the vertices by position (object.shape.weld = \"auto\"): the file may repeat shared vertices",
                Weld::Auto | Weld::Position => "close the holes (every edge must be shared by exactly two triangles) in a mesh tool",
            },
        ));
    }
    Ok(edges)
}

/// Volume (m³), centroid (m) and `∫ (r·r I - r rᵀ) dV` about the centroid (m⁵) of the solid bounded
/// by `triangles`, by the divergence theorem: the solid is the signed sum of the tetrahedra
/// `(o, a, b, c)` for every triangle, `o` a reference point (near the mesh, to limit cancellation).
/// For one tetrahedron with `J = det[a, b, c]` (corners relative to `o`): volume `J / 6`, first
/// moment `J / 24 (a + b + c)`, second moment `∫ r rᵀ dV = J / 120 (a aᵀ + b bᵀ + c cᵀ + s sᵀ)`,
/// `s = a + b + c` (the exact quadrature of a quadratic over a tetrahedron).
fn moments(vertices: &[Vector3<f64>], triangles: &[[usize; 3]], o: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let mut volume = 0.0;
    let mut first = Vector3::zeros();
    let mut second = Matrix3::zeros();
    for tri in triangles {
        let [a, b, c] = tri.map(|i| vertices[i] - o);
        let j = a.dot(&b.cross(&c));
        let s = a + b + c;
        volume += j / 6.0;
        first += s * (j / 24.0);
        second += (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose()) * (j / 120.0);
    }
    let rel = first / volume;
    let about_centroid = second - rel * rel.transpose() * volume;
    let inertia = Matrix3::identity() * about_centroid.trace() - about_centroid;
    (volume, o + rel, (inertia + inertia.transpose()) * 0.5)
}

/// Distance from `p` to the segment `[a, b]`, m.
pub(crate) fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm()
}

/// The point of triangle `(a, b, c)` closest to `p`: the Voronoi-region test of the triangle's
/// vertices, edges and face in barycentric terms.
pub(crate) fn closest_on_triangle(
    p: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Vector3<f64> {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}
