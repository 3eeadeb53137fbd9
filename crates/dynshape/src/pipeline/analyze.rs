//! `dynshape analyze`: one grasp's analysis (eqs. (12), (13)), with the collision tests when the
//! scenario asks for them, its figure, its JSON and its summary.

use std::path::PathBuf;
use std::time::Instant;

use super::command::{CommandError, CommandResult, Input, Outcome, infeasible_notes, load, write_json};
use crate::analysis::Analysis;
use crate::report::{self, AnalysisSummary, Provenance};
use crate::scenario::BuiltScenario;

/// A request of `dynshape analyze`.
#[derive(Debug, Clone)]
pub struct AnalyzeRequest {
    /// The scenario and its overrides.
    pub input: Input,
    /// Whether the JSON is wanted (it is made anyway when `out` is given).
    pub json: bool,
    /// Write the grasp figure and `analysis.json` into this directory.
    pub out: Option<PathBuf>,
}

/// Analyse the grasp of the request's scenario ([`analyze_scenario`]); draw it into `out` when it
/// can be placed, from the analysis' own configuration. An infeasible grasp is a result ([`Outcome::Infeasible`]), its reasons in the
/// notes.
///
/// # Errors
/// The scenario does not load, a bad `analysis.collision_margin`, or a file cannot be written.
pub fn analyze(request: &AnalyzeRequest) -> Result<CommandResult<Analysis>, CommandError> {
    let start = Instant::now();
    let (loaded, built) = load(&request.input, &[])?;
    let (a, data) = crate::analysis::analyze_with_data(&built.model, &built.pose, &built.analysis_options());
    let elapsed = start.elapsed().as_secs_f64();
    let figures = match (&request.out, &data) {
        (Some(dir), Some(data)) => super::draw::analysis_figures(&built, data, dir)?,
        _ => Vec::new(),
    };
    let json = if request.json || request.out.is_some() {
        let written = request.out.as_ref().map(|_| figures.as_slice());
        let v = report::json::analysis(&Provenance::new(&loaded, &built), &a, elapsed, written)?;
        if let Some(dir) = &request.out {
            write_json(dir, "analysis.json", &v)?;
        }
        Some(v)
    } else {
        None
    };
    let mut summary = AnalysisSummary { origin: &loaded.origin, analysis: &a, elapsed_s: elapsed }.to_string();
    for f in &figures {
        summary.push_str(&format!("wrote {f}\n"));
    }
    let (outcome, notes) = if a.feasible {
        (Outcome::Done, Vec::new())
    } else {
        (Outcome::Infeasible, infeasible_notes(&loaded.origin, &a.reasons))
    };
    Ok(CommandResult { outcome, value: a, json, summary, figures, notes })
}

/// `analyze` of a built scenario at its pose with its analysis options, the collision tests of
/// `analysis.check_collisions` among them ([`crate::analysis::analyze`]).
///
/// The scenario's settings were checked when it was built, so this cannot fail.
pub fn analyze_scenario(built: &BuiltScenario) -> Analysis {
    crate::analysis::analyze(&built.model, &built.pose, &built.analysis_options())
}
