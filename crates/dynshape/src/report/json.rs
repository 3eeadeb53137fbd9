//! The JSON results of the front ends (`dynshape analyze/simulate/map/plan --json`, and the Python
//! package's `to_dict()`): the provenance's fields and the result's own, in one object. Both front
//! ends call these, so their JSON is the same by construction.

use serde_json::{Value, json};

use super::finite::{NonFiniteOutput, check_finite};
use super::provenance::Provenance;
use crate::analysis::Analysis;
use crate::planner::planar::Plan;
use crate::simulation::monte_carlo::MonteCarlo;
use crate::sweep::{MapNode, SweepAxis};

/// Why a JSON result could not be assembled.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The result holds a NaN or an infinity (a bug; the CLI's exit status 70).
    #[error(transparent)]
    NonFinite(#[from] NonFiniteOutput),
    /// `serde_json` refused a value.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// The provenance's fields with `fields` (a JSON object) added.
///
/// # Errors
/// A value that cannot be represented in JSON (not possible for the library's results).
pub fn with_provenance(provenance: &Provenance, fields: Value) -> Result<Value, serde_json::Error> {
    let mut object = provenance.to_json()?;
    if let Value::Object(extra) = fields {
        object.extend(extra);
    }
    Ok(Value::Object(object))
}

/// `dynshape analyze --json`: the analysis's fields, the provenance's, `elapsed_s` (wall-clock
/// time, s) and, when figures were asked for, `figures` (the files written).
///
/// # Errors
/// As [`with_provenance`]; [`ReportError::NonFinite`] when the analysis holds a NaN or an
/// infinity (checked before the conversion, which would write it as `null`). The same holds
/// for every result below; the provenance (the scenario as given) is not checked.
pub fn analysis(
    provenance: &Provenance,
    analysis: &Analysis,
    elapsed_s: f64,
    figures: Option<&[String]>,
) -> Result<Value, ReportError> {
    check_finite("analysis", analysis)?;
    let mut v = serde_json::to_value(analysis)?;
    if let Some(obj) = v.as_object_mut() {
        obj.extend(provenance.to_json()?);
        obj.insert("elapsed_s".into(), json!(elapsed_s));
        if let Some(f) = figures {
            obj.insert("figures".into(), json!(f));
        }
    }
    Ok(v)
}

/// `dynshape simulate --json`: the provenance, `monte_carlo`, `figures` and `runs_index` when
/// written, and `elapsed_s` (s).
///
/// # Errors
/// As [`with_provenance`].
pub fn simulation(
    provenance: &Provenance,
    monte_carlo: &MonteCarlo,
    figures: Option<&[String]>,
    runs_index: Option<&str>,
    elapsed_s: f64,
) -> Result<Value, ReportError> {
    check_finite("simulation", monte_carlo)?;
    let mut v = with_provenance(provenance, json!({ "monte_carlo": monte_carlo }))?;
    if let Some(f) = figures {
        v["figures"] = json!(f);
    }
    if let Some(p) = runs_index {
        v["runs_index"] = json!(p);
    }
    v["elapsed_s"] = json!(elapsed_s);
    Ok(v)
}

/// `dynshape map --json`: the provenance, the two axes, the nodes (row-major, `y` outer),
/// `figures` when written, and `elapsed_s` (s).
///
/// # Errors
/// As [`with_provenance`].
pub fn map(
    provenance: &Provenance,
    axes: [&SweepAxis; 2],
    nodes: &[MapNode],
    figures: Option<&[String]>,
    elapsed_s: f64,
) -> Result<Value, ReportError> {
    check_finite("map", nodes)?;
    let mut v = with_provenance(provenance, json!({ "x_axis": axes[0], "y_axis": axes[1], "nodes": nodes }))?;
    if let Some(f) = figures {
        v["figures"] = json!(f);
    }
    v["elapsed_s"] = json!(elapsed_s);
    Ok(v)
}

/// `dynshape plan --json` of a spatial scenario (the 3-D planner,
/// [`crate::planner::spatial::plan_spatial`]): the provenance
/// ([`Provenance::for_plan`]), the best grasp of the search (`best`; `best_is_refined`: whether
/// the refinement's best beats it, the grasp `--out` draws), the top grasps, the stage counts,
/// whether the time budget stopped the search, the settings, the timings, `elapsed_s` (s) and
/// the figures written (empty when none); when a cancellation (Ctrl-C) stopped the search,
/// `interrupted`: how far it came ([`crate::planner::spatial::SearchProgress`]: batches,
/// poses and candidates done out of how many), the grasps and counts being those of the
/// batches done; with `plan.refine_starts > 0`, `refined`: the continuous refinement
/// ([`crate::planner::spatial::refine`]).
///
/// # Errors
/// As [`analysis`].
pub fn spatial_plan(
    provenance: &Provenance,
    plan: &crate::planner::spatial::SpatialPlan,
    elapsed_s: f64,
    figures: &[String],
) -> Result<Value, ReportError> {
    check_finite("spatial plan", plan)?;
    let mut v = with_provenance(
        provenance,
        json!({
            "best": plan.best(),
            "best_is_refined": plan.best_overall().is_some_and(|(_, refined)| refined),
            "top": plan.top,
            "counts": plan.counts,
            "stopped_by_time": plan.stopped_by_time,
            "settings": plan.settings,
            "timings": plan.timings,
            "elapsed_s": elapsed_s,
            "figures": figures,
        }),
    )?;
    // Only when interrupted, or asked for, so that a complete plan without refinement keeps
    // the JSON it always had.
    if plan.interrupted {
        v["interrupted"] = json!(plan.progress);
    }
    if let Some(r) = &plan.refined {
        v["refined"] = json!(r);
    }
    Ok(v)
}

/// `dynshape plan --json`: the provenance ([`Provenance::for_plan`]), the best grid grasp
/// (`best`; `best_is_refined`: whether the refinement's best beats it, the grasp `--out` draws),
/// the top grasps, the refinement, the stage counts, the settings, the timings, `elapsed_s` (s) and the
/// figures written (empty when none).
///
/// # Errors
/// As [`with_provenance`].
pub fn plan(provenance: &Provenance, plan: &Plan, elapsed_s: f64, figures: &[String]) -> Result<Value, ReportError> {
    check_finite("plan", plan)?;
    Ok(with_provenance(
        provenance,
        json!({
            "best": plan.best(),
            "best_is_refined": plan.best_overall().is_some_and(|(_, refined)| refined),
            "top": plan.top,
            "refined": plan.refined,
            "counts": plan.counts,
            "settings": plan.settings,
            "timings": plan.timings,
            "elapsed_s": elapsed_s,
            "figures": figures,
        }),
    )?)
}
