//! `dynshape simulate`: the Monte Carlo simulation of eq. (7) under the scenario's joint-torque
//! disturbance, compared with the linear predictions; its figures, its runs as CSV, its JSON and
//! its summary.

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use super::command::{
    CommandError, CommandResult, EXIT_INFEASIBLE, Hooks, Input, Outcome, infeasible_notes, load, write_json,
};
use super::scatter::{DisturbanceScatter, disturbance_scatter_cancellable};
use crate::analysis::Reason;
use crate::report::json::with_provenance;
use crate::report::{self, MonteCarloSummary, Provenance, ReportError};
use crate::simulation::SimulationError;

/// A request of `dynshape simulate`.
#[derive(Debug, Clone)]
pub struct SimulateRequest {
    /// The scenario and its overrides.
    pub input: Input,
    /// The number of runs (sets `disturbance.runs`).
    pub runs: Option<usize>,
    /// The seed of the draws (sets `disturbance.seed`).
    pub seed: Option<u64>,
    /// Whether the JSON of an infeasible grasp is wanted (a simulation always makes its JSON).
    pub json: bool,
    /// Write the grasp and scatter figures and `simulate.json` into this directory.
    pub out: Option<PathBuf>,
    /// Write every run's disturbance and trajectory as CSV, with the index, into this directory.
    pub write_runs: Option<PathBuf>,
}

/// What a simulation gives.
#[derive(Debug, Clone)]
pub enum Simulation {
    /// The scatter of the task point and the grasp's analysis.
    Ran(Box<DisturbanceScatter>),
    /// The grasp cannot be realised (at rest, or its linear prediction diverges): why.
    Infeasible(Vec<Reason>),
    /// Cancelled before the last run.
    Interrupted,
}

/// Simulate the request's scenario. The grasp is analysed first, so that an infeasible grasp gets
/// the outcome [`Outcome::Infeasible`] (with the analysis as its JSON) from every command alike,
/// before any run.
///
/// # Errors
/// The scenario does not load, the runs are past the work budget, the settings are invalid, or a
/// file cannot be written.
pub fn simulate(request: &SimulateRequest, hooks: Hooks<'_>) -> Result<CommandResult<Simulation>, CommandError> {
    let start = Instant::now();
    let mut extra = Vec::new();
    if let Some(r) = request.runs {
        extra.push(format!("disturbance.runs={r}"));
    }
    if let Some(s) = request.seed {
        extra.push(format!("disturbance.seed={s}"));
    }
    let (loaded, built) = load(&request.input, &extra)?;
    let origin = &loaded.origin;
    let provenance = Provenance::new(&loaded, &built);
    let a = crate::analysis::analyze(&built.model, &built.pose, &built.analysis_options());
    if !a.feasible {
        let json = if request.json {
            report::check_finite("analysis", &a).map_err(ReportError::from)?;
            Some(
                with_provenance(&provenance, serde_json::to_value(&a).map_err(ReportError::from)?)
                    .map_err(ReportError::from)?,
            )
        } else {
            None
        };
        let notes = infeasible_notes(origin, &a.reasons);
        return Ok(infeasible(Simulation::Infeasible(a.reasons), json, notes));
    }
    let pair = match disturbance_scatter_cancellable(&built, hooks.progress, hooks.cancel) {
        Ok(Some(pair)) => pair,
        Ok(None) => return Ok(CommandResult::interrupted(Simulation::Interrupted)),
        // A linear prediction that diverges over the horizon: infeasible, as analyze.
        Err(SimulationError::Infeasible(why)) => {
            let reason = Reason::new(why.to_string(), why.field(), why.fix());
            let json = if request.json {
                let reasons = json!([{ "message": reason.message, "field": reason.field, "fix": reason.fix }]);
                Some(
                    with_provenance(&provenance, json!({ "feasible": false, "reasons": reasons }))
                        .map_err(ReportError::from)?,
                )
            } else {
                None
            };
            let note = format!(
                "{origin}: the grasp is infeasible (exit status {EXIT_INFEASIBLE}):\n  field `{}`: {}\n    fix: {}",
                reason.field, reason.message, reason.fix
            );
            return Ok(infeasible(Simulation::Infeasible(vec![reason]), json, vec![note]));
        }
        Err(SimulationError::Invalid(e)) => return Err(CommandError::invalid(origin, e)),
    };
    let mc = &pair.monte_carlo;
    let figures = match &request.out {
        Some(dir) => {
            let name = &built.resolved.name;
            let titles = (format!("{name}: grasp"), format!("{name}: task-point scatter"));
            Some(super::draw::scatter_figures(&pair, &built.model, dir, ("grasp", "scatter"), (&titles.0, &titles.1))?)
        }
        None => None,
    };
    let mut notes = Vec::new();
    let runs_index = match &request.write_runs {
        Some(dir) => {
            use crate::simulation::export::{INDEX_FILE, write_runs};
            let (disturbance, options) = (built.disturbance(), built.simulation_options());
            let index = write_runs(&built.model, &built.pose, &disturbance, &options, 1, dir, hooks.progress)
                .map_err(|e| CommandError::Refused(format!("{origin}: {e}")))?;
            let path = dir.join(INDEX_FILE);
            notes.push(format!("wrote {} runs to {} (index {})", index.runs.len(), dir.display(), path.display()));
            Some(path.display().to_string())
        }
        None => None,
    };
    let elapsed_s = start.elapsed().as_secs_f64();
    let v = report::json::simulation(&provenance, mc, figures.as_deref(), runs_index.as_deref(), elapsed_s)?;
    if let Some(dir) = &request.out {
        write_json(dir, "simulate.json", &v)?;
    }
    let step_s = built.resolved.simulation.step_s;
    let summary =
        MonteCarloSummary { origin, monte_carlo: mc, step_s, figures: figures.as_deref(), elapsed_s }.to_string();
    Ok(CommandResult {
        outcome: Outcome::Done,
        value: Simulation::Ran(Box::new(pair)),
        json: Some(v),
        summary,
        figures: figures.unwrap_or_default(),
        notes,
    })
}

/// The result of a simulation of an infeasible grasp: no summary on stdout, the reasons in the
/// notes.
fn infeasible(value: Simulation, json: Option<serde_json::Value>, notes: Vec<String>) -> CommandResult<Simulation> {
    CommandResult { outcome: Outcome::Infeasible, value, json, summary: String::new(), figures: Vec::new(), notes }
}
