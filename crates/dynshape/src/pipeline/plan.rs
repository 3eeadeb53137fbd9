//! `dynshape plan`: the grasp search of the paper's Section V, by the scenario's dimension the
//! planar planner ([`crate::planner`]) or the 3-D one ([`crate::planner::spatial`]), with the
//! flags that set `[plan]` fields, the 3-D search's budget, checkpoint and resumption, the best
//! grasp's figures, the JSON and the summary.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::command::{CommandError, CommandResult, Hooks, Input, Outcome, load_text, write_json};
use crate::planner::planar::Plan;
use crate::planner::spatial::SpatialPlan;
use crate::planner::spatial::checkpoint::SpatialCheckpoint;
use crate::progress::{Cancel, NEVER, Progress, ProgressUpdate};
use crate::report::{self, PlanSummary, PlanView, Provenance};
use crate::scenario::{self, BuiltScenario, LoadedScenario, Scenario, ScenarioError};
use crate::space::Dimension;

/// A request of `dynshape plan`.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// The scenario and its overrides.
    pub input: Input,
    /// The flags that set `[plan]` fields (`--top`, `--paper-literal`, `--refine[=N]`).
    pub flags: PlanFlags,
    /// The 3-D search's budget (sets `plan.budget_s` or `plan.budget_evaluations`); refused for
    /// a planar scenario.
    pub budget: Option<PlanBudget>,
    /// Whether the JSON is wanted (it is made anyway when `out` is given).
    pub json: bool,
    /// Draw the best grasp and its scatter and write `plan.json` into this directory.
    pub out: Option<PathBuf>,
    /// 3-D: the file a search stopped early writes its checkpoint to.
    pub checkpoint: Option<PathBuf>,
    /// 3-D: continue the search of this checkpoint.
    pub resume: Option<PathBuf>,
    /// 3-D: a search the cancellation request stops is reported (the grasps so far, marked
    /// interrupted), with its checkpoint ([`PlanRequest::checkpoint_path`]); otherwise it is
    /// dropped, as every other cancelled command.
    pub keep_interrupted: bool,
}

/// The default checkpoint file of a 3-D search without `checkpoint`, `out` or `resume`, in the
/// current directory.
pub const DEFAULT_CHECKPOINT: &str = "dynshape-plan.checkpoint.json";

impl PlanRequest {
    /// Where a 3-D search stopped early writes its checkpoint: `checkpoint`, else
    /// `checkpoint.json` in `out`, else the `resume` file, else [`DEFAULT_CHECKPOINT`].
    pub fn checkpoint_path(&self) -> PathBuf {
        match (&self.checkpoint, &self.out, &self.resume) {
            (Some(f), _, _) => f.clone(),
            (None, Some(dir), _) => dir.join("checkpoint.json"),
            (None, None, Some(r)) => r.clone(),
            (None, None, None) => PathBuf::from(DEFAULT_CHECKPOINT),
        }
    }
}

/// The budget of a 3-D search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanBudget {
    /// Wall-clock seconds (`plan.budget_s`).
    Seconds(f64),
    /// Candidate evaluations (`plan.budget_evaluations`).
    Evaluations(u64),
}

impl PlanBudget {
    /// `5s` (seconds) or `20000` (evaluations).
    ///
    /// # Errors
    /// Neither form.
    pub fn parse(text: &str) -> Result<Self, CommandError> {
        let bad = || {
            CommandError::Refused(format!(
                "--budget {text}: give seconds as `5s` or a number of candidate evaluations as `20000`"
            ))
        };
        match text.strip_suffix('s') {
            Some(secs) => secs.trim().parse().map(PlanBudget::Seconds).map_err(|_| bad()),
            None => text.trim().parse().map(PlanBudget::Evaluations).map_err(|_| bad()),
        }
    }

    /// The budget as a scenario override.
    pub fn override_text(self) -> String {
        match self {
            PlanBudget::Seconds(v) => format!("plan.budget_s={v:?}"),
            PlanBudget::Evaluations(n) => format!("plan.budget_evaluations={n}"),
        }
    }
}

/// A plan of either planner.
#[derive(Debug, Clone)]
pub enum PlanResult {
    /// The planar planner's plan.
    Planar(Box<Plan>),
    /// The 3-D planner's plan.
    Spatial(Box<SpatialPlan>),
    /// Cancelled (and not kept).
    Interrupted,
}

/// Plan a grasp for the request's scenario: a spatial scenario (with or without a
/// `motion_plane`) is the 3-D planner's, a planar one the planar planner's. The flags become
/// overrides, so the resolved scenario of the result records them.
///
/// # Errors
/// The scenario does not load, settings the search cannot run (the field is named), a flag that
/// does not apply to the planner, a checkpoint of another search, or a file cannot be written.
pub fn plan(request: &PlanRequest, hooks: Hooks<'_>) -> Result<CommandResult<PlanResult>, CommandError> {
    let start = Instant::now();
    let input = &request.input;
    let (origin, text) = input.read()?;
    let mut overrides = request.flags.overrides(&origin, &text, &input.overrides)?;
    if let Some(b) = request.budget {
        overrides.push(b.override_text());
    }
    let (loaded, built) = load_text(&origin, &text, &overrides)?;
    if built.resolved.dimension == Dimension::Spatial {
        return plan_spatial(request, (&loaded, &built), hooks, start);
    }
    if request.budget.is_some() {
        return Err(CommandError::Refused(
            "--budget applies to spatial scenarios; the planar planner enumerates its whole grid".into(),
        ));
    }
    if request.resume.is_some() || request.checkpoint.is_some() {
        return Err(CommandError::Refused(format!(
            "{origin}: --resume and --checkpoint apply to spatial scenarios; the planar planner searches its whole grid \
             in well under a second and keeps no checkpoint (a Ctrl-C stops it without a result, exit status 130): \
             run it again without them"
        )));
    }
    let err = |e| CommandError::invalid(&origin, e);
    let settings = scenario::plan_settings(&loaded.scenario, &built.model).map_err(err)?;
    let refine_settings = scenario::refine_settings(&loaded.scenario).map_err(err)?;
    let options = built.analysis_options();
    let objective = plan_objective(&loaded.scenario, &built).map_err(err)?;
    let Some(mut result) = crate::planner::planar::plan_and_refine_cancellable(
        &built.model,
        &settings,
        &refine_settings,
        &options,
        hooks.progress,
        hooks.cancel,
    )
    .map_err(err)?
    else {
        return Ok(CommandResult::interrupted(PlanResult::Interrupted));
    };
    crate::planner::objective::rerank(&mut result.top, objective, |g| &g.grasp.analysis);
    let ranking = scenario::settings::robust_ranking(&loaded.scenario).map_err(err)?;
    let Some(robust) =
        robust_rerank(ranking, (&origin, &text, &overrides), &mut result.top, |g| &g.grasp.analyze_overrides, hooks)?
    else {
        return Ok(CommandResult::interrupted(PlanResult::Interrupted));
    };
    for (k, g) in result.top.iter_mut().enumerate() {
        g.rank = k + 1;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some((best, refined))) = (&request.out, result.best_overall()) {
        let label = if refined { "best refined grasp" } else { "best grasp" };
        let grasp = &best.analyze_overrides;
        figures = super::draw::best_grasp((&origin, &text, &overrides), grasp, (&built.resolved.name, label), dir)?;
    }
    let json = plan_json(request, || {
        let v = report::json::plan(&Provenance::for_plan(&loaded, &built), &result, elapsed, &figures)?;
        with_robust(v, &robust)
    })?;
    let summary =
        PlanSummary { origin: &origin, plan: PlanView::Planar(&result), elapsed_s: elapsed, figures: &figures };
    let summary = summary.to_string() + &robust_summary(&robust);
    let value = PlanResult::Planar(Box::new(result));
    Ok(CommandResult { outcome: Outcome::Done, value, json, summary, figures, notes: Vec::new() })
}

/// Re-rank `rows` (in the objective's order) by `plan.robust`'s statistic
/// ([`super::robustness::row_robustness`]): a stable sort, largest quantile of `c` first. Returns
/// the statistics in the new order (empty without `plan.robust`), `None` when cancelled.
fn robust_rerank<T: Clone>(
    ranking: Option<crate::robustness::RobustRanking>,
    source: (&str, &str, &[String]),
    rows: &mut Vec<T>,
    overrides_of: impl Fn(&T) -> &Vec<String>,
    hooks: Hooks<'_>,
) -> Result<Option<Vec<super::robustness::RowRobustness>>, CommandError> {
    let Some(ranking) = ranking else { return Ok(Some(Vec::new())) };
    let overrides: Vec<&[String]> = rows.iter().map(|g| overrides_of(g).as_slice()).collect();
    let Some(stats) = super::robustness::row_robustness(source, &overrides, &ranking, hooks)? else {
        return Ok(None);
    };
    let order = super::robustness::robust_order(&stats);
    *rows = order.iter().map(|&k| rows[k].clone()).collect();
    Ok(Some(order.iter().map(|&k| stats[k].clone()).collect()))
}

/// The plan's JSON with each row's robust statistic (`top.K.robust`) under `plan.robust`.
fn with_robust(
    mut v: serde_json::Value,
    robust: &[super::robustness::RowRobustness],
) -> Result<serde_json::Value, report::ReportError> {
    if let Some(top) = v.get_mut("top").and_then(|t| t.as_array_mut()) {
        for (row, stat) in top.iter_mut().zip(robust) {
            row["robust"] = serde_json::to_value(stat)?;
        }
    }
    Ok(v)
}

/// The summary's lines of `plan.robust`: the rows' statistics in rank order.
fn robust_summary(robust: &[super::robustness::RowRobustness]) -> String {
    let Some(first) = robust.first() else { return String::new() };
    let mut s = format!(
        "ranked by plan.robust: the {} % quantile of c over {} perturbed models (seed {}; an infeasible draw counts as c = 0)\n",
        first.quantile * 100.0,
        first.draws,
        first.seed
    );
    for (k, r) in robust.iter().enumerate() {
        s.push_str(&format!(
            "  rank {}: robust c = {:.4}, {:.1} % of the draws feasible\n",
            k + 1,
            r.condition_number_quantile,
            100.0 * r.feasible_fraction
        ));
    }
    s
}

/// The scenario's `plan.objective` ([`crate::planner::objective`]).
fn plan_objective(
    scenario: &Scenario,
    built: &BuiltScenario,
) -> Result<crate::planner::objective::Objective, crate::Error> {
    let held = built.disturbance().kind == crate::simulation::disturbance::DisturbanceKind::Held;
    crate::planner::objective::objective(
        scenario.plan.as_ref().and_then(|p| p.objective.as_deref()),
        built.model.task.clearance_m,
        held,
    )
}

/// The plan's JSON when asked for or written, written into `out` as `plan.json`.
fn plan_json(
    request: &PlanRequest,
    make: impl FnOnce() -> Result<serde_json::Value, report::ReportError>,
) -> Result<Option<serde_json::Value>, CommandError> {
    if !(request.json || request.out.is_some()) {
        return Ok(None);
    }
    let v = make()?;
    if let Some(dir) = &request.out {
        write_json(dir, "plan.json", &v)?;
    }
    Ok(Some(v))
}

/// [`plan`] of a spatial scenario: the 3-D planner. The cancellation request stops the search
/// between two batches of poses; kept ([`PlanRequest::keep_interrupted`]), the grasps found so
/// far are reported as usual (marked interrupted) and a checkpoint is written before anything
/// else, so that a second Ctrl-C while the figures are drawn loses nothing of the search.
fn plan_spatial(
    request: &PlanRequest,
    (loaded, built): (&LoadedScenario, &BuiltScenario),
    hooks: Hooks<'_>,
    start: Instant,
) -> Result<CommandResult<PlanResult>, CommandError> {
    let origin = &loaded.origin;
    let checkpoint_path = request.checkpoint_path();
    // Every refusal of a checkpoint names its file, the field and the fix.
    let resume = match &request.resume {
        Some(path) => {
            use crate::scenario::assets::{FileKind, read_file, text_of};
            let refused = |r: crate::scenario::assets::FileRefusal| {
                CommandError::Refused(format!(
                    "cannot read the checkpoint {}: {}; fix: {}",
                    path.display(),
                    r.reason,
                    r.fix
                ))
            };
            let bytes = read_file(path, FileKind::Checkpoint).map_err(refused)?;
            let text = text_of(bytes, &format!("`{}`", path.display()), "a checkpoint file (JSON)").map_err(refused)?;
            let ck = SpatialCheckpoint::from_json(&text)
                .map_err(|e| CommandError::Refused(format!("checkpoint {}: {e}", path.display())))?;
            Some((path, ck))
        }
        None => None,
    };
    // Said once, when the search runs: where a Ctrl-C writes the checkpoint.
    let said = std::sync::Once::new();
    let progress = |u: ProgressUpdate<'_>| {
        (hooks.progress)(u);
        if request.keep_interrupted {
            said.call_once(|| {
                (hooks.note)(&format!(
                    "planning {} poses; Ctrl-C (SIGINT) stops after the current batch and writes the grasps found so far and a checkpoint to {}",
                    u.total,
                    checkpoint_path.display()
                ));
            });
        }
    };
    let objective = plan_objective(&loaded.scenario, built).map_err(|e| CommandError::invalid(origin, e))?;
    let result = plan_spatial_scenario_with(built, &progress, hooks.cancel, resume.as_ref().map(|(_, ck)| ck))
        .map_err(|e| match &resume {
            Some((path, _)) if is_checkpoint_error(&e) => {
                CommandError::Refused(format!("checkpoint {}: {e}", path.display()))
            }
            _ => CommandError::invalid(origin, e),
        })?;
    if result.interrupted && !request.keep_interrupted {
        return Ok(CommandResult::interrupted(PlanResult::Interrupted));
    }
    let mut notes = Vec::new();
    if let Some((path, ck)) = &resume {
        let g = &ck.search.progress;
        notes.push(format!(
            "resumed from {} ({} of {} batches, {} of {} poses done before)",
            path.display(),
            g.batches_done,
            g.batches,
            g.poses_done,
            g.poses
        ));
    }
    let stopped_early = result.interrupted || (result.stopped_by_time && request.checkpoint.is_some());
    if stopped_early
        && let Some(ck) = spatial_checkpoint(built, &result).map_err(|e| CommandError::invalid(origin, e))?
    {
        write_checkpoint(&checkpoint_path, &ck)?;
    }
    let mut result = result;
    crate::planner::objective::rerank(&mut result.top, objective, |g| &g.analysis);
    let ranking = scenario::settings::robust_ranking(&loaded.scenario).map_err(|e| CommandError::invalid(origin, e))?;
    let source = (origin.as_str(), loaded.text.as_str(), loaded.overrides.as_slice());
    let Some(robust) = robust_rerank(ranking, source, &mut result.top, |g| &g.analyze_overrides, hooks)? else {
        return Ok(CommandResult::interrupted(PlanResult::Interrupted));
    };
    for (k, g) in result.top.iter_mut().enumerate() {
        g.rank = k + 1;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some((best, refined))) = (&request.out, result.best_overall()) {
        let label = if refined { "best refined grasp" } else { "best grasp" };
        let source = (origin.as_str(), loaded.text.as_str(), loaded.overrides.as_slice());
        figures = super::draw::best_grasp(source, &best.analyze_overrides, (&built.resolved.name, label), dir)?;
    }
    let json = plan_json(request, || {
        let v = report::json::spatial_plan(&Provenance::for_plan(loaded, built), &result, elapsed, &figures)?;
        with_robust(v, &robust)
    })?;
    let summary = PlanSummary { origin, plan: PlanView::Spatial(&result), elapsed_s: elapsed, figures: &figures };
    let summary = summary.to_string() + &robust_summary(&robust);
    if stopped_early {
        let g = &result.progress;
        notes.push(format!(
            "{origin}: {} after {} of {} batches ({} of {} poses, {} of {} candidates); checkpoint written to {}; \
             run the same command with `--resume {}` to continue",
            if result.interrupted { "interrupted" } else { "stopped by the time budget" },
            g.batches_done,
            g.batches,
            g.poses_done,
            g.poses,
            g.candidates_done,
            g.candidates,
            checkpoint_path.display(),
            checkpoint_path.display()
        ));
    }
    let outcome = if result.interrupted { Outcome::Interrupted } else { Outcome::Done };
    Ok(CommandResult { outcome, value: PlanResult::Spatial(Box::new(result)), json, summary, figures, notes })
}

/// Write the checkpoint `ck` to `path` (compact: one survivor is about 60 bytes so, 150
/// pretty-printed), creating its directory.
fn write_checkpoint(path: &Path, ck: &SpatialCheckpoint) -> Result<(), CommandError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| CommandError::io(format!("cannot create the directory {}", dir.display()), e))?;
    }
    let text = serde_json::to_string(ck).map_err(report::ReportError::from)?;
    crate::output::write(path, text)
        .map_err(|e| CommandError::io(format!("cannot write the checkpoint {}", path.display()), e))
}

/// Whether a library error is about the checkpoint (its field is under `checkpoint`).
fn is_checkpoint_error(e: &crate::Error) -> bool {
    matches!(e, crate::Error::InvalidField { field, .. } if field.starts_with("checkpoint"))
}

/// `dynshape plan` of a spatial scenario: the 3-D planner
/// ([`crate::planner::spatial::plan_spatial`]) with the scenario's `[plan]` settings, its
/// analysis options and, under `plan.collisions` (default), the hand's collision geometry
/// ([`BuiltScenario::hand_collision_geometry`]). `progress` counts the poses (stage
/// `"planning"`).
///
/// # Errors
/// A spatial scenario without `[plan]`, settings the search cannot run (the field is named), or
/// a URDF whose collision geometry cannot be read.
pub fn plan_spatial_scenario(
    built: &BuiltScenario,
    progress: Progress<'_>,
) -> Result<crate::planner::spatial::SpatialPlan, crate::Error> {
    plan_spatial_scenario_with(built, progress, &NEVER, None)
}

/// [`plan_spatial_scenario`] that `cancel` stops between two batches of poses (the plan is then
/// marked `interrupted`, holds the grasps found so far, and [`spatial_checkpoint`] makes its
/// checkpoint), continuing the search of `resume` when given: a checkpoint of this scenario
/// (resolved: every default and override) written by this program version
/// ([`crate::planner::spatial::plan_spatial_with`] for why the result equals the search never
/// stopped).
///
/// # Errors
/// As [`plan_spatial_scenario`], and a checkpoint of another program version, scenario or
/// settings (the first field that differs is named, under `checkpoint.`).
pub fn plan_spatial_scenario_with(
    built: &BuiltScenario,
    progress: Progress<'_>,
    cancel: &Cancel,
    resume: Option<&crate::planner::spatial::checkpoint::SpatialCheckpoint>,
) -> Result<crate::planner::spatial::SpatialPlan, crate::Error> {
    let settings = crate::scenario::spatial_plan_settings(built)?;
    let state = match resume {
        Some(ck) => Some(ck.state_for(&resolved_text(built)?, crate::report::PROGRAM.version)?),
        None => None,
    };
    let geometry = if settings.collisions { Some(built.hand_collision_geometry()?) } else { None };
    crate::planner::spatial::plan_spatial_with(
        &built.model,
        &settings,
        &built.analysis_options(),
        geometry.as_ref(),
        progress,
        crate::planner::spatial::SearchControl { cancel, resume: state },
    )
}

/// The resolved scenario as compact JSON text: what identifies a search in its checkpoint.
fn resolved_text(built: &BuiltScenario) -> Result<String, crate::Error> {
    serde_json::to_string(&built.resolved).map_err(|e| {
        crate::Error::invalid("scenario", format!("cannot be written as JSON: {e}"), "report this as a bug")
    })
}

/// The checkpoint of `plan`, a plan of `built` that stopped before its last batch (interrupted,
/// or by `plan.budget_s`); `None` for a complete search.
///
/// # Errors
/// As [`plan_spatial_scenario_with`] (a scenario that cannot be written as JSON: not possible for
/// one read from TOML).
pub fn spatial_checkpoint(
    built: &BuiltScenario,
    plan: &crate::planner::spatial::SpatialPlan,
) -> Result<Option<crate::planner::spatial::checkpoint::SpatialCheckpoint>, crate::Error> {
    let Some(state) = &plan.resume_state else { return Ok(None) };
    Ok(Some(crate::planner::spatial::checkpoint::SpatialCheckpoint::new(
        &built.resolved.name,
        resolved_text(built)?,
        crate::report::PROGRAM.version,
        state.clone(),
    )))
}

/// How many grid grasps `--refine` asks the planner to refine when no number is given.
pub const DEFAULT_REFINE_STARTS: usize = 3;

/// A request to refine the best grid grasps (`dynshape plan --refine[=N]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefineRequest {
    /// No number given: the best [`DEFAULT_REFINE_STARTS`], or every grasp kept if `plan.top_k`
    /// is smaller.
    Default,
    /// Exactly this many starts. More than `plan.top_k` is an error of `plan.refine_starts` when
    /// the refinement settings are validated: a number the user gave is never silently lowered.
    Starts(usize),
}

impl RefineRequest {
    /// The `plan.refine_starts` this request sets on `scenario` (its `[plan]` section after
    /// every other override; the defaults when it has none).
    pub fn starts(self, scenario: &Scenario) -> usize {
        match self {
            RefineRequest::Default => DEFAULT_REFINE_STARTS.min(scenario.plan.clone().unwrap_or_default().top_k),
            RefineRequest::Starts(n) => n,
        }
    }

    /// The request as a scenario override, `plan.refine_starts=<n>`, so that the resolved
    /// scenario of the result records it.
    pub fn override_for(self, scenario: &Scenario) -> String {
        format!("plan.refine_starts={}", self.starts(scenario))
    }
}

/// The flags of `dynshape plan` that set fields of the `[plan]` section (`--top`,
/// `--paper-literal`, `--refine[=N]`), shared by every front end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlanFlags {
    /// `plan.top_k`, when given.
    pub top: Option<usize>,
    /// `plan.paper_literal = true` (no collision checks), when set.
    pub paper_literal: bool,
    /// The refinement asked for, if any.
    pub refine: Option<RefineRequest>,
}

impl PlanFlags {
    /// `overrides` followed by the request's own, so that the resolved scenario of the result
    /// records them: `plan.top_k`, `plan.paper_literal`, then `plan.refine_starts` (which, for
    /// [`RefineRequest::Default`], depends on `plan.top_k` after every other override of the
    /// scenario `text` read from `origin`; without a refinement request, a `top` below the
    /// scenario file's `refine_starts` lowers it to `top`).
    ///
    /// # Errors
    /// The scenario with the overrides cannot be read (only when a refinement or `top` is asked
    /// for; the caller reads it anyway).
    pub fn overrides(&self, origin: &str, text: &str, overrides: &[String]) -> Result<Vec<String>, ScenarioError> {
        let mut all = overrides.to_vec();
        if let Some(k) = self.top {
            all.push(format!("plan.top_k={k}"));
        }
        if self.paper_literal {
            all.push("plan.paper_literal=true".into());
        }
        if let Some(request) = self.refine {
            let before = crate::scenario::parse(origin, text, &all)?;
            all.push(request.override_for(&before));
        } else if let Some(k) = self.top {
            // A `--top K` below the scenario file's own `refine_starts` (trifinger_peg refines its
            // 5 reported grasps) refines the K reported; a `refine_starts` the user set with
            // `--set` is never lowered (more starts than K stays an error naming it).
            let user_set = overrides.iter().any(|o| o.trim_start().starts_with("plan.refine_starts"));
            let before = crate::scenario::parse(origin, text, &all)?;
            let starts = before.plan.as_ref().map_or(0, |p| p.refine_starts);
            if !user_set && starts > k {
                all.push(format!("plan.refine_starts={k}"));
            }
        }
        Ok(all)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_top_below_the_scenario_files_refine_starts_lowers_them_but_never_a_users_number() {
        let (origin, text) = scenario::read("trifinger_peg").unwrap();
        let starts = |top: Option<usize>, set: &[&str]| {
            let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
            let all = PlanFlags { top, ..Default::default() }.overrides(&origin, &text, &set).unwrap();
            let scenario = scenario::parse(&origin, &text, &all).unwrap();
            (scenario.plan.unwrap().refine_starts, all)
        };
        let file = starts(None, &[]).0;
        assert!(file > 2, "trifinger_peg refines {file} grasps");
        assert_eq!(starts(Some(2), &[]).0, 2);
        assert_eq!(starts(Some(file + 3), &[]).0, file);
        // A number given on the command line stays, and is refused later if above K.
        let (n, all) = starts(Some(2), &["plan.refine_starts=4"]);
        assert_eq!((n, all.last().map(String::as_str)), (4, Some("plan.top_k=2")));
    }

    fn refine_settings_with(request: RefineRequest, top_k: usize) -> Result<usize, crate::error::Error> {
        let mut o = vec![format!("plan.top_k={top_k}")];
        let first = scenario::load("peg", &o).unwrap();
        o.push(request.override_for(&first.scenario));
        let loaded = scenario::load("peg", &o).unwrap();
        crate::scenario::refine_settings(&loaded.scenario).map(|r| r.starts)
    }

    #[test]
    fn refine_alone_asks_for_three_starts_or_every_grasp_kept() {
        assert_eq!(refine_settings_with(RefineRequest::Default, 10).unwrap(), 3);
        assert_eq!(refine_settings_with(RefineRequest::Default, 3).unwrap(), 3);
        assert_eq!(refine_settings_with(RefineRequest::Default, 2).unwrap(), 2);
        assert_eq!(refine_settings_with(RefineRequest::Default, 1).unwrap(), 1);
    }

    #[test]
    fn an_explicit_number_of_starts_is_kept_or_rejected_never_lowered() {
        assert_eq!(refine_settings_with(RefineRequest::Starts(3), 10).unwrap(), 3);
        assert_eq!(refine_settings_with(RefineRequest::Starts(2), 2).unwrap(), 2);
        // `--refine=3` with two grasps kept is an error that names the field and the fix, never
        // lowered to 2.
        for (n, top_k) in [(3, 2), (5, 4), (1, 0)] {
            let e = refine_settings_with(RefineRequest::Starts(n), top_k).unwrap_err().to_string();
            assert!(e.contains("plan.refine_starts") && e.contains("plan.top_k"), "{e}");
        }
    }

    fn request(name: &str) -> PlanRequest {
        PlanRequest {
            input: Input { source: super::super::command::Source::Named(name.into()), overrides: Vec::new() },
            flags: PlanFlags::default(),
            budget: None,
            json: false,
            out: None,
            checkpoint: None,
            resume: None,
            keep_interrupted: false,
        }
    }

    fn planar_rows(overrides: &[&str]) -> Result<Plan, CommandError> {
        let input = Input {
            source: super::super::command::Source::Named("peg".into()),
            overrides: overrides.iter().map(|s| s.to_string()).collect(),
        };
        match plan(&PlanRequest { input, ..request("peg") }, Hooks::SILENT)?.value {
            PlanResult::Planar(p) => Ok(*p),
            _ => panic!("a planar plan"),
        }
    }

    #[test]
    fn the_success_probability_objective_reranks_the_rows_of_c() {
        use crate::planner::objective::{Objective, success_probability};
        use crate::planner::planar::PlannedGrasp;
        let by_c = planar_rows(&["task.target_probability=0.5"]).unwrap();
        assert!(by_c.top.len() >= 3);
        // The clearance the best grasp by c holds with probability 1/2: the rows spread about it.
        let median = |g: &PlannedGrasp| {
            g.grasp.analysis.prediction.as_ref().unwrap().white_noise.success.as_ref().unwrap().clearance_for_target_m
        };
        let r = median(&by_c.top[0]);
        let clearance = format!("task.clearance_m={r:e}");
        let ranked = planar_rows(&[&clearance, "plan.objective=\"success_probability\""]).unwrap();
        let objective = Objective::SuccessProbability { held: false };
        let p: Vec<f64> =
            ranked.top.iter().map(|g| success_probability(&g.grasp.analysis, objective).unwrap()).collect();
        assert!(p.windows(2).all(|w| w[0] >= w[1]), "{p:?}");
        assert!(ranked.top.iter().enumerate().all(|(k, g)| g.rank == k + 1));
        // The same rows as by c, in another order here.
        let key = |g: &PlannedGrasp| g.grasp.analyze_overrides.clone();
        let mut a: Vec<_> = by_c.top.iter().map(key).collect();
        let mut b: Vec<_> = ranked.top.iter().map(key).collect();
        assert_ne!(a, b, "the order by probability differs from the order by c on peg");
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // Without a clearance the objective is refused, naming the field.
        let e = planar_rows(&["plan.objective=\"success_probability\""]).err().unwrap();
        assert!(format!("{e}").contains("task.clearance_m"), "{e}");
    }

    #[test]
    fn plan_robust_orders_the_rows_by_the_quantile_of_c_over_the_draws() {
        let run = |overrides: &[&str]| {
            let input = Input {
                source: super::super::command::Source::Named("peg".into()),
                overrides: overrides.iter().map(|s| s.to_string()).collect(),
            };
            let done = plan(&PlanRequest { input, json: true, ..request("peg") }, Hooks::SILENT).unwrap();
            let PlanResult::Planar(p) = done.value else { panic!("a planar plan") };
            (*p, done.json.unwrap(), done.summary)
        };
        let robust = "plan.robust={ draws = 6, quantile = 0.5 }";
        let (by_c, _, _) = run(&["plan.top_k=4"]);
        let (ranked, json, summary) = run(&["plan.top_k=4", robust]);
        assert!(summary.contains("ranked by plan.robust"), "{summary}");
        let stats: Vec<f64> = json["top"]
            .as_array()
            .unwrap()
            .iter()
            .map(|row| row["robust"]["condition_number_quantile"].as_f64().unwrap())
            .collect();
        assert_eq!(stats.len(), 4);
        assert!(stats.windows(2).all(|w| w[0] >= w[1]), "{stats:?}");
        // Each row's statistic is the median of c over its own draws (a robustness run of the row).
        let (origin, text) = scenario::read("peg").unwrap();
        for (g, stat) in ranked.top.iter().zip(&stats) {
            let mut o = vec!["plan.top_k=4".to_string(), robust.to_string()];
            o.extend(g.grasp.analyze_overrides.iter().cloned());
            let (_, built) = load_text(&origin, &text, &o).unwrap();
            let r = super::super::robustness::run_scenario(&built, 6, built.resolved.uncertainty.seed, Hooks::SILENT)
                .unwrap()
                .unwrap();
            assert_eq!(crate::robustness::robust_condition_number(&r.per_draw, 0.5), *stat);
        }
        // The same rows as by c.
        let key = |g: &crate::planner::planar::PlannedGrasp| g.grasp.analyze_overrides.clone();
        let mut a: Vec<_> = by_c.top.iter().map(key).collect();
        let mut b: Vec<_> = ranked.top.iter().map(key).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        assert!(ranked.top.iter().enumerate().all(|(k, g)| g.rank == k + 1));
        let input = Input {
            source: super::super::command::Source::Named("peg".into()),
            overrides: vec!["plan.robust={ quantile = 1.5 }".into()],
        };
        let e = plan(&PlanRequest { input, ..request("peg") }, Hooks::SILENT).err().unwrap().to_string();
        assert!(e.contains("plan.robust.quantile"), "{e}");
    }

    #[test]
    fn the_flags_of_the_three_dimensional_search_are_refused_for_a_planar_scenario() {
        let refused = |r: PlanRequest| match plan(&r, Hooks::SILENT) {
            Err(CommandError::Refused(m)) => m,
            other => panic!("refused, not {:?}", other.map(|d| d.outcome)),
        };
        let budget = refused(PlanRequest { budget: Some(PlanBudget::Evaluations(10)), ..request("peg") });
        assert!(budget.starts_with("--budget applies to spatial scenarios"), "{budget}");
        let resume = refused(PlanRequest { resume: Some("ck.json".into()), ..request("peg") });
        assert!(resume.contains("--resume and --checkpoint apply to spatial scenarios"), "{resume}");
        assert!(PlanBudget::parse("5x").is_err());
        assert_eq!(PlanBudget::parse("5s").unwrap().override_text(), "plan.budget_s=5.0");
        assert_eq!(PlanBudget::parse("20000").unwrap().override_text(), "plan.budget_evaluations=20000");
    }

    #[test]
    fn a_cancelled_plan_returns_nothing_unless_kept() {
        let cancel = Cancel::new();
        cancel.cancel();
        let hooks = Hooks { cancel: &cancel, ..Hooks::SILENT };
        let done = plan(&request("peg"), hooks).unwrap();
        assert_eq!(done.outcome, Outcome::Interrupted);
        assert!(matches!(done.value, PlanResult::Interrupted) && done.json.is_none() && done.summary.is_empty());
    }
}
