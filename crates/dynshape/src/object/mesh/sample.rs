//! Deterministic sampling of candidate contact points on a mesh surface, for a 3-D planner.
//!
//! Candidates lie on a barycentric grid on every triangle, fine enough that every surface point is
//! within `spacing / 4` of a candidate; they are visited in triangle order and accepted greedily when
//! they keep the clearance from sharp edges and are at least `spacing` from every sample accepted
//! before (a Poisson-disk set). Hence: no two samples closer than `spacing` (Euclidean), and every
//! surface point whose sharp-edge clearance is at least `clearance + spacing / 4` lies within
//! `spacing + spacing / 4` of a sample (its nearest candidate was accepted or rejected for a sample
//! within `spacing` of it).

use nalgebra::Vector3;
use rustc_hash::FxHashMap;

use super::TriMesh;
use crate::error::Error;

/// Largest number of candidate points [`TriMesh::sample_surface`] generates before giving up.
pub const MAX_SAMPLE_CANDIDATES: usize = 20_000_000;

/// The 27 cells around a cell (offsets in cell units), its own first.
const NEIGHBOUR_CELLS: [Vector3<i64>; 27] = {
    let mut out = [Vector3::new(0, 0, 0); 27];
    let mut k = 1;
    let mut d = 0;
    while d < 27 {
        let (x, y, z) = ((d % 3) as i64 - 1, ((d / 3) % 3) as i64 - 1, (d / 9) as i64 - 1);
        if !(x == 0 && y == 0 && z == 0) {
            out[k] = Vector3::new(x, y, z);
            k += 1;
        }
        d += 1;
    }
    out
};

/// A sampled contact point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// Triangle index.
    pub triangle: usize,
    /// Position on the surface, mesh frame, m.
    pub point: Vector3<f64>,
    /// Unit outward normal (the triangle's).
    pub normal: Vector3<f64>,
    /// Distance to the nearest sharp edge, m (infinite if there is none).
    pub edge_clearance: f64,
}

/// See the module documentation. `spacing_m` > 0 and `clearance_m` >= 0, m.
pub(super) fn sample_surface(mesh: &TriMesh, spacing_m: f64, clearance_m: f64) -> Result<Vec<SurfaceSample>, Error> {
    if !(spacing_m.is_finite() && spacing_m > 0.0) {
        return Err(Error::invalid(
            "spacing_m",
            format!("the sample spacing must be finite and positive, got {spacing_m} m"),
            "give a spacing in metres, e.g. 0.002",
        ));
    }
    if !(clearance_m.is_finite() && clearance_m >= 0.0) {
        return Err(Error::invalid(
            "clearance_m",
            format!("the edge clearance must be finite and non-negative, got {clearance_m} m"),
            "give a clearance in metres, e.g. 0.005",
        ));
    }
    let step = spacing_m / 4.0;
    // Subdivisions of each triangle: every sub-triangle's edges are at most `step` long, so every
    // point of the triangle is within `step` of a grid node.
    // Counted in f64 first: a spacing of 1e-300 m gives divisions past usize, whose count
    // `(n + 1)(n + 2) / 2` would wrap and slip under the cap.
    let divisions_f: Vec<f64> = mesh
        .triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices()[i]);
            let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
            (longest / step).ceil().max(1.0)
        })
        .collect();
    let total: f64 = divisions_f.iter().map(|&n| (n + 1.0) * (n + 2.0) / 2.0).sum();
    if total.is_nan() || total > MAX_SAMPLE_CANDIDATES as f64 {
        return Err(Error::invalid(
            "spacing_m",
            format!(
                "{} m would need {total:.3e} candidate points (more than {MAX_SAMPLE_CANDIDATES})",
                crate::error::num(spacing_m)
            ),
            "give a larger spacing",
        ));
    }
    // Each below the cap, so exact as integers.
    let divisions: Vec<usize> = divisions_f.iter().map(|&n| n as usize).collect();
    let edges_near = EdgeGrid::new(&mesh.sharp_edges(), clearance_m);
    let cell = |p: &Vector3<f64>| (p / spacing_m).map(|c| c.floor() as i64);
    let mut grid: FxHashMap<Vector3<i64>, Vec<usize>> = FxHashMap::default();
    let mut samples: Vec<SurfaceSample> = Vec::new();
    let spacing2 = spacing_m * spacing_m;
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let [a, b, c] = tri.map(|i| mesh.vertices()[i]);
        let n = divisions[t];
        for i in 0..=n {
            for j in 0..=(n - i) {
                let p = a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64);
                let key = cell(&p);
                let near = |offset: &Vector3<i64>| {
                    grid.get(&(key + offset))
                        .is_some_and(|list| list.iter().any(|&s| (samples[s].point - p).norm_squared() < spacing2))
                };
                // The point's own cell first: most candidates (a grid a quarter of the spacing
                // fine) fall beside a sample there, and the test stops at the first one.
                let crowded = NEIGHBOUR_CELLS.iter().any(near);
                if crowded || edges_near.as_ref().is_some_and(|g| g.any_closer_than(&p, clearance_m)) {
                    continue;
                }
                let edge_clearance = mesh.sharp_edge_clearance(&p);
                if edge_clearance < clearance_m {
                    continue;
                }
                grid.entry(key).or_default().push(samples.len());
                samples.push(SurfaceSample { triangle: t, point: p, normal: mesh.normals[t], edge_clearance });
            }
        }
    }
    Ok(samples)
}

/// Largest number of (cell, edge) entries [`EdgeGrid::new`] builds; past it the sampler tests
/// every sharp edge per candidate, as without the grid.
const MAX_EDGE_GRID_ENTRIES: usize = 4_000_000;

/// The sharp edges bucketed in cubic cells `radius` wide: each edge is listed in every cell that
/// its bounding box grown by `radius` meets, so every edge closer than `radius` to a point is
/// listed in the point's cell. It answers "is an edge closer than the clearance?" from a few
/// edges, where a candidate near an edge (rejected, so never crowded out by a sample) otherwise
/// measured its distance to every sharp edge of the mesh.
struct EdgeGrid {
    radius: f64,
    segments: Vec<[Vector3<f64>; 2]>,
    cells: FxHashMap<Vector3<i64>, Vec<u32>>,
}

impl EdgeGrid {
    /// `None` for a clearance of 0 (nothing is closer than 0), no sharp edge, or a grid past
    /// [`MAX_EDGE_GRID_ENTRIES`].
    fn new(segments: &[[Vector3<f64>; 2]], radius: f64) -> Option<Self> {
        if radius.is_nan() || radius <= 0.0 || segments.is_empty() || segments.len() > u32::MAX as usize {
            return None;
        }
        let cell = |p: &Vector3<f64>| (p / radius).map(|c| c.floor() as i64);
        let mut cells: FxHashMap<Vector3<i64>, Vec<u32>> = FxHashMap::default();
        let mut entries = 0usize;
        for (k, [a, b]) in segments.iter().enumerate() {
            // A little more than the radius: rounding cannot put a point within it outside.
            let grow = Vector3::repeat(radius * 1.001);
            let (lo, hi) = (cell(&(a.inf(b) - grow)), cell(&(a.sup(b) + grow)));
            let span = hi - lo + Vector3::repeat(1);
            entries = entries
                .saturating_add((span.x as usize).saturating_mul(span.y as usize).saturating_mul(span.z as usize));
            if entries > MAX_EDGE_GRID_ENTRIES {
                return None;
            }
            for x in lo.x..=hi.x {
                for y in lo.y..=hi.y {
                    for z in lo.z..=hi.z {
                        cells.entry(Vector3::new(x, y, z)).or_default().push(k as u32);
                    }
                }
            }
        }
        Some(EdgeGrid { radius, segments: segments.to_vec(), cells })
    }

    /// Whether a sharp edge is closer than `clearance` (<= the grid's radius) to `p`: the same
    /// predicate as `TriMesh::sharp_edge_clearance(p) < clearance`.
    fn any_closer_than(&self, p: &Vector3<f64>, clearance: f64) -> bool {
        debug_assert!(clearance <= self.radius);
        let key = (p / self.radius).map(|c| c.floor() as i64);
        self.cells.get(&key).is_some_and(|list| {
            list.iter().any(|&k| {
                let [a, b] = &self.segments[k as usize];
                super::point_segment_distance(p, a, b) < clearance
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

    use super::*;

    #[test]
    fn the_edge_grid_answers_as_the_distance_to_every_sharp_edge() {
        // A hexagonal prism (sharp rims and vertical edges) and points on and around it.
        let (r, h) = (0.02, 0.05);
        let mut v: Vec<Vector3<f64>> = Vec::new();
        for z in [0.0, h] {
            for k in 0..6 {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                v.push(Vector3::new(r * a.cos(), r * a.sin(), z));
            }
        }
        let mut t = Vec::new();
        for k in 0..6 {
            let (a, b) = (k, (k + 1) % 6);
            t.push([a, b, b + 6]);
            t.push([a, b + 6, a + 6]);
        }
        for k in 1..5 {
            t.push([0, k + 1, k]);
            t.push([6, 6 + k, 6 + k + 1]);
        }
        let mesh = TriMesh::new(v, t, super::super::MeshSource { field: "f", file: "prism" }).unwrap();
        let edges = mesh.sharp_edges();
        assert!(edges.len() >= 18, "{}", edges.len());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for clearance in [1e-4, 0.003, 0.01] {
            let grid = EdgeGrid::new(&edges, clearance).expect("a grid");
            let (mut near, mut far) = (0, 0);
            for k in 0..20_000 {
                let mut unit = || rng.random_range(-1.0..1.0);
                let p = if k % 2 == 0 {
                    // Around a random point of a random sharp edge, within twice the clearance.
                    let [a, b] = edges[k / 2 % edges.len()];
                    let s = 0.5 + 0.5 * unit();
                    a + (b - a) * s + Vector3::new(unit(), unit(), unit()) * (2.0 * clearance)
                } else {
                    Vector3::new(0.03 * unit(), 0.03 * unit(), 0.025 + 0.035 * unit())
                };
                let expected = mesh.sharp_edge_clearance(&p) < clearance;
                assert_eq!(grid.any_closer_than(&p, clearance), expected, "{p:?} at {clearance} m");
                if expected { near += 1 } else { far += 1 }
            }
            assert!(near > 50 && far > 50, "both answers are exercised: {near} near, {far} far");
        }
        assert!(EdgeGrid::new(&edges, 0.0).is_none(), "no edge is closer than 0");
    }
}
