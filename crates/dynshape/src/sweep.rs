//! Sweeps of an analysis over scenario fields: the map of Fig. 5 (the max singular vector and the
//! condition number over a grid of two parameters, by default the contact heights yc1, yc2).
//!
//! This module sits above [`crate::scenario`], not beside the analysis: an axis is a dotted
//! scenario field, and every node re-parses the scenario text with the axis values as overrides,
//! so that any field (a contact, a link length, the internal force) can be swept through the same
//! validation and defaults as a file.

use serde::Serialize;

use crate::analysis::analyze;
use crate::budget::{Estimate, WorkBudget, cost, product};
use crate::error::{self, Error};
use crate::progress::{Cancel, NEVER, Progress, ProgressUpdate};
use crate::scenario::{ScenarioError, build, parse};

/// One axis of a sweep: a scenario field and the values it takes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepAxis {
    /// Dotted scenario field, e.g. `grasp.contacts.0.point.1`.
    pub field: String,
    /// The values, in the field's unit.
    pub values: Vec<f64>,
}

impl SweepAxis {
    /// An axis from `start:stop:step` (inclusive of `stop` when it falls on the grid, within
    /// 1e-9 of a step).
    pub fn parse(field: &str, range: &str, flag: &str) -> Result<Self, Error> {
        let parts: Vec<&str> = range.split(':').collect();
        let bad =
            || Error::invalid(flag, format!("`{range}` is not `start:stop:step`"), "write e.g. `-0.015:0.015:0.0015`");
        if parts.len() != 3 {
            return Err(bad());
        }
        let num = |s: &str| s.trim().parse::<f64>().map_err(|_| bad());
        let (start, stop, step) = (num(parts[0])?, num(parts[1])?, num(parts[2])?);
        if !(start.is_finite() && stop.is_finite() && step.is_finite()) {
            return Err(bad());
        }
        if step <= 0.0 {
            return Err(Error::invalid(flag, format!("the step {step} must be positive"), "give a step > 0"));
        }
        if stop < start {
            return Err(Error::invalid(flag, format!("stop {stop} lies below start {start}"), "swap them"));
        }
        if step > stop - start && stop > start {
            return Err(Error::invalid(
                flag,
                format!("the step {step} is larger than the range {}", stop - start),
                "use a smaller step",
            ));
        }
        if stop > start && (start + step == start || stop + step == stop) {
            return Err(Error::invalid(
                flag,
                format!(
                    "the step {} is below the resolution of numbers near {}",
                    error::num(step),
                    error::num(start.abs().max(stop.abs()))
                ),
                "use a larger step",
            ));
        }
        // Counted in floating point first, so that nothing saturates.
        let count = ((stop - start) / step + 1e-9).floor() + 1.0;
        if !(count.is_finite() && count <= MAX_AXIS_VALUES as f64) {
            return Err(Error::invalid(
                flag,
                format!("{} values on one axis (at most {MAX_AXIS_VALUES})", error::num(count)),
                "use a coarser step",
            ));
        }
        let n = count as usize;
        Ok(SweepAxis { field: field.to_string(), values: (0..n).map(|k| start + k as f64 * step).collect() })
    }
}

/// Most values of one axis of a map; the product of the two axes is checked against the run's
/// [`WorkBudget`] by [`check_map_budget`].
pub const MAX_AXIS_VALUES: u64 = 1_000_000;

/// Check the map `x` by `y` against `budget` (every node is a full analysis) before it is made.
///
/// # Errors
/// The node count (the product of the axes) is past a limit; the error names both flags.
pub fn check_map_budget(budget: &WorkBudget, x: &SweepAxis, y: &SweepAxis) -> Result<(), Error> {
    let nodes = product(&[x.values.len() as u64, y.values.len() as u64]);
    budget.check(
        "--x-range, --y-range",
        Estimate::items(nodes, cost::MAP_NODE, cost::MAP_NODE_BYTES),
        "use coarser steps or narrower ranges",
    )
}

/// One node of a map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapNode {
    /// Value of the first axis.
    pub x: f64,
    /// Value of the second axis.
    pub y: f64,
    /// Whether the grasp at this node is feasible.
    pub feasible: bool,
    /// Condition number `c` (eq. (13)), if defined.
    pub condition_number: Option<f64>,
    /// Max singular vector, hand frame (empty if not computed).
    pub max_singular_vector: Vec<f64>,
    /// Min singular vector, hand frame (empty if not computed).
    pub min_singular_vector: Vec<f64>,
    /// Why the node is infeasible.
    pub reasons: Vec<String>,
}

/// The analysis settings of a map's node: the scenario's, without the wrench-space metrics and
/// the manipulability (a map reports `c` and the singular vectors only).
fn grid_options(b: &crate::scenario::BuiltScenario) -> crate::analysis::AnalysisOptions {
    crate::analysis::AnalysisOptions { classical_metrics: false, ..b.analysis_options() }
}

/// The map of Fig. 5: the analysis at every node of the grid `x` by `y` (row-major: `y` outer).
/// `overrides` apply to every node before the axis values. `progress` is called after each node
/// (stage `"map"`, counting nodes).
pub fn condition_map(
    origin: &str,
    text: &str,
    overrides: &[String],
    x: &SweepAxis,
    y: &SweepAxis,
    progress: Progress<'_>,
) -> Result<Vec<MapNode>, ScenarioError> {
    let Some(nodes) = condition_map_cancellable(origin, text, overrides, x, y, progress, &NEVER)? else {
        unreachable!("the request NEVER is never made")
    };
    Ok(nodes)
}

/// [`condition_map`] that stops before the next node once `cancel` is set, and then returns
/// `Ok(None)`.
///
/// # Errors
/// As [`condition_map`].
pub fn condition_map_cancellable(
    origin: &str,
    text: &str,
    overrides: &[String],
    x: &SweepAxis,
    y: &SweepAxis,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<Vec<MapNode>>, ScenarioError> {
    let total = x.values.len() * y.values.len();
    // Every node reads the same hand and mesh files: parse each once for the whole map.
    let _files = crate::scenario::assets::SweepFiles::begin();
    let mut nodes = Vec::with_capacity(total);
    for &yv in &y.values {
        for &xv in &x.values {
            if cancel.is_cancelled() {
                return Ok(None);
            }
            let mut ov = overrides.to_vec();
            ov.push(format!("{}={xv:e}", x.field));
            ov.push(format!("{}={yv:e}", y.field));
            let scenario = parse(origin, text, &ov)?;
            let node = match build(&scenario) {
                Ok(b) => {
                    let a = analyze(&b.model, &b.pose, &grid_options(&b));
                    MapNode {
                        x: xv,
                        y: yv,
                        feasible: a.feasible,
                        condition_number: a.condition_number,
                        max_singular_vector: a.max_singular_vector,
                        min_singular_vector: a.min_singular_vector,
                        reasons: a.reasons.into_iter().map(|r| r.message).collect(),
                    }
                }
                // A node whose values leave the model's domain (a contact off the surface, say) is
                // an infeasible node, not a failed map.
                Err(e) => MapNode {
                    x: xv,
                    y: yv,
                    feasible: false,
                    condition_number: None,
                    max_singular_vector: Vec::new(),
                    min_singular_vector: Vec::new(),
                    reasons: vec![e.to_string()],
                },
            };
            nodes.push(node);
            progress(ProgressUpdate { stage: "map", done: nodes.len() as u64, total: total as u64 });
        }
    }
    Ok(Some(nodes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::builtin;

    #[test]
    fn axis_parsing_counts_inclusive_nodes() {
        let a = SweepAxis::parse("f", "-0.015:0.015:0.0015", "--x-range").expect("valid");
        assert_eq!(a.values.len(), 21);
        assert!((a.values[20] - 0.015).abs() < 1e-15);
        assert!(SweepAxis::parse("f", "0:1:0", "--x-range").is_err());
        assert!(SweepAxis::parse("f", "0:1:2", "--x-range").is_err());
        assert!(SweepAxis::parse("f", "1:0:0.1", "--x-range").is_err());
        assert!(SweepAxis::parse("f", "a:b", "--x-range").is_err());
    }

    #[test]
    fn map_nodes_equal_single_analyses() {
        let text = builtin::get("hexagon").expect("built-in");
        let x = SweepAxis::parse("grasp.contacts.0.point.1", "-0.01:0.01:0.01", "x").expect("valid");
        let y = SweepAxis::parse("grasp.contacts.1.point.1", "0.0:0.01:0.01", "y").expect("valid");
        let nodes = condition_map("hexagon", text, &[], &x, &y, &|_| {}).expect("map");
        assert_eq!(nodes.len(), 6);
        let n = &nodes[4]; // y = 0.01, x = 0.0
        let ov = vec!["grasp.contacts.0.point.1=0.0".to_string(), "grasp.contacts.1.point.1=0.01".to_string()];
        let b = build(&parse("hexagon", text, &ov).expect("parses")).expect("builds");
        let a = analyze(&b.model, &b.pose, &b.analysis_options());
        assert_eq!(n.condition_number, a.condition_number);
        assert_eq!(n.max_singular_vector, a.max_singular_vector);
    }
}
