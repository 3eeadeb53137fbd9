//! Deterministic sampling of candidate contact points on a mesh surface, for a 3-D planner.
//!
//! Candidates lie on a barycentric grid on every triangle, fine enough that every surface point is
//! within `spacing / 4` of a candidate; they are visited in triangle order and accepted greedily when
//! they keep the clearance from sharp edges and are at least `spacing` from every sample accepted
//! before (a Poisson-disk set). Hence: no two samples closer than `spacing` (Euclidean), and every
//! surface point whose sharp-edge clearance is at least `clearance + spacing / 4` lies within
//! `spacing + spacing / 4` of a sample (its nearest candidate was accepted or rejected for a sample
//! within `spacing` of it).

use std::collections::HashMap;

use nalgebra::Vector3;

use super::TriMesh;
use crate::error::Error;

/// Largest number of candidate points [`TriMesh::sample_surface`] generates before giving up.
pub const MAX_SAMPLE_CANDIDATES: usize = 20_000_000;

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
    let divisions: Vec<usize> = mesh
        .triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.vertices()[i]);
            let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
            (longest / step).ceil().max(1.0) as usize
        })
        .collect();
    let total: f64 = divisions.iter().map(|&n| ((n + 1) * (n + 2) / 2) as f64).sum();
    if total > MAX_SAMPLE_CANDIDATES as f64 {
        return Err(Error::invalid(
            "spacing_m",
            format!("{spacing_m} m would need {total:.3e} candidate points (more than {MAX_SAMPLE_CANDIDATES})"),
            "give a larger spacing",
        ));
    }
    let cell = |p: &Vector3<f64>| (p / spacing_m).map(|c| c.floor() as i64);
    let mut grid: HashMap<Vector3<i64>, Vec<usize>> = HashMap::new();
    let mut samples: Vec<SurfaceSample> = Vec::new();
    let spacing2 = spacing_m * spacing_m;
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let [a, b, c] = tri.map(|i| mesh.vertices()[i]);
        let n = divisions[t];
        for i in 0..=n {
            for j in 0..=(n - i) {
                let p = a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64);
                let key = cell(&p);
                let crowded = (-1..=1).any(|dx| {
                    (-1..=1).any(|dy| {
                        (-1..=1).any(|dz| {
                            grid.get(&(key + Vector3::new(dx, dy, dz))).is_some_and(|list| {
                                list.iter().any(|&s| (samples[s].point - p).norm_squared() < spacing2)
                            })
                        })
                    })
                });
                if crowded {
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
