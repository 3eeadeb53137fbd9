//! One budget for work and memory: every grid, sample count and polygon size is estimated with
//! checked integer arithmetic and compared with this budget *before* anything is allocated, so a
//! mistyped step or count is an input error (exit 2) instead of a crash, a hang or an allocation of
//! hundreds of gigabytes.
//!
//! Units:
//! - *work*: work units, about one nanosecond of one core each. An estimate is a count of items
//!   (grid nodes, integration steps, vertex pairs) times the per-item cost in [`cost`], measured
//!   on the built-in scenarios. Estimates are for refusing orders of magnitude too much work, not
//!   predictions of the run time.
//! - *memory*: bytes held at once by the largest buffers of the computation.
//!
//! The limits are the scenario fields `limits.max_work` and `limits.max_memory_bytes`, and the
//! command-line flags `--max-work` and `--max-memory` of every command that works (analyze,
//! simulate, map, plan). The defaults ([`DEFAULT_MAX_WORK`], [`DEFAULT_MAX_MEMORY_BYTES`]) pass
//! every built-in and the whole `reproduce` run with room to spare.

use crate::error::{Error, num};

/// Default work limit, work units (about 1e3 s of one core): `plan` on the built-ins needs at
/// most 7e8, the default Monte Carlo run of a built-in 5e9, the Fig. 5 map 5e8.
pub const DEFAULT_MAX_WORK: u64 = 1_000_000_000_000;

/// Default memory limit, bytes (4 GiB: the machines this runs on share a few tens of GiB).
pub const DEFAULT_MAX_MEMORY_BYTES: u64 = 4 << 30;

/// Per-item costs of the estimates, work units (about nanoseconds), and per-item sizes, bytes.
pub mod cost {
    /// One (pose, contact pair) candidate of the planner's closed-form kernel (`plan peg`: 4e8
    /// candidates in about 0.4 s).
    pub const PLAN_CANDIDATE: u64 = 1;
    /// One candidate grasp evaluated by the planner's continuous refinement (a full analysis).
    pub const REFINE_EVALUATION: u64 = 100_000;
    /// One node of a map: re-reading the scenario, building and analysing it (about 1 ms).
    pub const MAP_NODE: u64 = 1_000_000;
    /// One fixed integration step of one Monte Carlo run of the nonlinear dynamics (about 80 us
    /// for the hexagon, with the projection onto the contacts).
    pub const SIMULATION_STEP: u64 = 100_000;
    /// One binary digit of the number of sample periods of the linear white-noise prediction
    /// (one doubling of the covariance sum, `accuracy::covariance::periodic_sum`: four products of
    /// matrices of the reduced state, for each of the analysis' and the simulation's linear models).
    pub const PREDICTION_DOUBLING: u64 = 20_000;
    /// The force-closure decision of one contact set of the 3-D planner by a closed form (three
    /// contacts in space, two in a plane).
    pub const EXACT_CLOSURE_SET: u64 = 1_000;
    /// The force-closure decision of one contact set of more than three contacts: a cone program
    /// (about 0.2 ms per set on the Allegro's four fingers).
    pub const CONE_PROGRAM_SET: u64 = 200_000;
    /// One pair of polygon vertices (the simplicity test of a polygon compares every edge pair).
    pub const POLYGON_VERTEX_PAIR: u64 = 10;
    /// Bytes per polygon vertex (the vertex, its edge, normal and the derived tables).
    pub const POLYGON_VERTEX_BYTES: u64 = 128;
    /// Bytes per Monte Carlo run held until the statistics are taken (end state, displacement,
    /// events), per joint of the hand plus a fixed part.
    pub const RUN_BYTES_PER_JOINT: u64 = 64;
    /// The fixed part of [`RUN_BYTES_PER_JOINT`]'s estimate, bytes per run.
    pub const RUN_BYTES: u64 = 512;
    /// Bytes per map node in the result (values, singular vectors, reasons).
    pub const MAP_NODE_BYTES: u64 = 512;
    /// Bytes per contact candidate of the planner and its closure-pair offsets.
    pub const PLAN_CONTACT_BYTES: u64 = 96;
    /// Bytes per node of a grid axis.
    pub const GRID_NODE_BYTES: u64 = 8;
    /// One byte of a mesh file: parsing, welding, the edge table and the BVH (the 1.4 MB YCB sugar
    /// box in about 10 ms).
    pub const MESH_FILE_BYTE: u64 = 20;
    /// Bytes held per byte of a mesh file (vertices, triangles, edges, BVH: a binary STL's 50
    /// bytes per triangle become about 300).
    pub const MESH_BYTES_PER_FILE_BYTE: u64 = 8;
    /// One byte of a URDF file (XML parsing and the kinematic tree).
    pub const URDF_FILE_BYTE: u64 = 50;
    /// Bytes held per byte of a URDF file (the text, urdf-rs's and RustyXML's element trees and
    /// the kinematic tree: a 22 MB file of 100,000 fixed links with inertials peaked at 1.05 GB,
    /// 47 per byte).
    pub const URDF_BYTES_PER_FILE_BYTE: u64 = 64;
    /// One byte of a torque-series file (CSV parsing: about 5 ns).
    pub const SERIES_FILE_BYTE: u64 = 10;
    /// Bytes held per byte of a torque-series file (the text, and per row a vector of its
    /// torques: a 490 MB file peaked at 5.6 GB, about 12 per byte).
    pub const SERIES_BYTES_PER_FILE_BYTE: u64 = 12;
    /// One candidate evaluation of the 3-D planner (placement, inverse kinematics, the
    /// criterion: about 0.5 ms through the general path).
    pub const SPATIAL_EVALUATION: u64 = 500_000;
    /// One perturbed model of `dynshape robustness` or `plan.robust`: the model's copy and one
    /// analysis with its collision tests (about 2 ms on `trifinger_peg`).
    pub const ROBUSTNESS_DRAW: u64 = 2_000_000;
    /// Bytes per draw of a robustness run held until its statistics are taken (the result and
    /// what was drawn), plus [`ROBUSTNESS_DRAW_BYTES_PER_CONTACT`] per contact.
    pub const ROBUSTNESS_DRAW_BYTES: u64 = 512;
    /// The per-contact part of [`ROBUSTNESS_DRAW_BYTES`]' estimate, bytes.
    pub const ROBUSTNESS_DRAW_BYTES_PER_CONTACT: u64 = 32;
    /// Bytes per pose and finger subset of the 3-D planner's search space.
    pub const SPATIAL_POSE_BYTES: u64 = 256;
}

/// A work and memory estimate of one computation. `None` in a field means the count overflowed
/// `u64`, which is past any limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// Work units (see the module documentation).
    pub work: Option<u64>,
    /// Bytes.
    pub bytes: Option<u64>,
}

impl Estimate {
    /// `count` items of `work_per_item` units and `bytes_per_item` bytes each, checked.
    pub fn items(count: Option<u64>, work_per_item: u64, bytes_per_item: u64) -> Self {
        Estimate {
            work: count.and_then(|n| n.checked_mul(work_per_item)),
            bytes: count.and_then(|n| n.checked_mul(bytes_per_item)),
        }
    }
}

/// The product of counts, `None` on overflow.
pub fn product(counts: &[u64]) -> Option<u64> {
    counts.iter().try_fold(1u64, |acc, &n| acc.checked_mul(n))
}

/// A count given as a float (a range over a step): `None` when it is not finite or does not fit
/// in a `u64`, so that no `as` cast saturates.
pub fn count_of(value: f64) -> Option<u64> {
    // 2^64 is exact in f64; every float below it converts exactly after `floor`.
    (0.0..18_446_744_073_709_551_616.0).contains(&value).then(|| value.floor() as u64)
}

/// The limits of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorkBudget {
    /// Largest accepted work estimate, work units.
    pub max_work: u64,
    /// Largest accepted memory estimate, bytes.
    pub max_memory_bytes: u64,
}

impl Default for WorkBudget {
    fn default() -> Self {
        WorkBudget { max_work: DEFAULT_MAX_WORK, max_memory_bytes: DEFAULT_MAX_MEMORY_BYTES }
    }
}

impl WorkBudget {
    /// Check `estimate` for the computation set by `field`; past a limit the error says the
    /// estimate, the limit, how to raise it, and `fix` (how to ask for less).
    pub fn check(&self, field: &str, estimate: Estimate, fix: &str) -> Result<(), Error> {
        let over = |est: Option<u64>, limit: u64| est.is_none_or(|e| e > limit);
        let shown = |est: Option<u64>| est.map_or_else(|| "more than 1.8e19".to_string(), |e| num(e as f64));
        if over(estimate.work, self.max_work) {
            return Err(Error::invalid(
                field,
                format!(
                    "the work estimate is {} work units (about nanoseconds of one core), past the limit {}",
                    shown(estimate.work),
                    num(self.max_work as f64)
                ),
                format!("{fix}, or raise the limit with `--max-work N` (or `limits.max_work` in the scenario)"),
            ));
        }
        if over(estimate.bytes, self.max_memory_bytes) {
            return Err(Error::invalid(
                field,
                format!(
                    "the memory estimate is {} bytes, past the limit {} bytes",
                    shown(estimate.bytes),
                    num(self.max_memory_bytes as f64)
                ),
                format!("{fix}, or raise the limit with `--max-memory BYTES` (or `limits.max_memory_bytes`)"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overflowing_counts_are_refused_not_wrapped() {
        let b = WorkBudget::default();
        let huge = Estimate::items(product(&[u64::MAX, 2]), 1, 1);
        assert_eq!(huge.work, None);
        let e = b.check("f.g", huge, "ask for less").unwrap_err().to_string();
        assert!(e.contains("`f.g`") && e.contains("--max-work"), "{e}");
        // Just below and just above the limit.
        let at = Estimate { work: Some(DEFAULT_MAX_WORK), bytes: Some(DEFAULT_MAX_MEMORY_BYTES) };
        assert!(b.check("f", at, "x").is_ok());
        let past = Estimate { work: Some(DEFAULT_MAX_WORK), bytes: Some(DEFAULT_MAX_MEMORY_BYTES + 1) };
        assert!(b.check("f", past, "x").unwrap_err().to_string().contains("--max-memory"));
    }

    #[test]
    fn float_counts_never_saturate() {
        assert_eq!(count_of(1e300), None);
        assert_eq!(count_of(f64::NAN), None);
        assert_eq!(count_of(-1.0), None);
        assert_eq!(count_of(18_446_744_073_709_551_616.0), None);
        assert_eq!(count_of(12.7), Some(12));
        assert_eq!(product(&[3, 4, 5]), Some(60));
        assert_eq!(product(&[1 << 32, 1 << 32]), None);
    }
}
