//! `dynshape`: the command-line tool. Glue only: parse arguments, call the library, print.

// Every stdout write goes through `emit` (a closed pipe is a quiet exit, not the panic of
// `print!`) and every stderr line through `note`.
#![deny(clippy::print_stdout, clippy::print_stderr)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dynshape::analysis::{Analysis, analysis_data, analyze};
use dynshape::figures::from_analysis::map_data;
use dynshape::figures::map_figure;
use dynshape::pipeline::{PlanRequest, RefineRequest, disturbance_scatter, draw_grasp};
use dynshape::planner;
use dynshape::progress::ProgressUpdate;
use dynshape::report::json::with_provenance;
use dynshape::report::{
    self, AnalysisSummary, MapSummary, MonteCarloSummary, PlanSummary, Provenance, ReproduceSummary, SpatialPlanSummary,
};
use dynshape::scenario::{self, ScenarioError, builtin};
use dynshape::simulation::SimulationError;
use dynshape::sweep::{SweepAxis, condition_map};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;

/// Grasp planning by dynamics shaping: how accurately does a grasped object's task point (a peg
/// tip, a tool tip) hold against unknown joint-torque disturbances? SI units throughout (m, kg, s,
/// N, rad).
#[derive(Parser)]
#[command(name = "dynshape", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Analyse one grasp: joint angles and torques, force closure, friction margins, the output
    /// controllability matrix of eq. (12), its singular values and vectors and the condition number c
    /// of eq. (13), and the task-point scatter the linear model predicts.
    Analyze {
        #[command(flatten)]
        input: ScenarioArgs,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
        /// Write the grasp figure (SVG and PNG; for a spatial scenario four views in 3-D and an
        /// interactive HTML view) and the JSON result into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Monte Carlo simulation of the nonlinear dynamics of eq. (7) under joint-torque disturbances:
    /// the scatter of the task point after the horizon, its principal axes, and their agreement
    /// with the linear model's prediction. Writes the grasp and scatter figures with `--out`.
    Simulate {
        #[command(flatten)]
        input: ScenarioArgs,
        /// Number of runs (overrides `disturbance.runs`).
        #[arg(long)]
        runs: Option<usize>,
        /// Seed of the random draws (overrides `disturbance.seed`), in [0, 2^63 - 1] (a scenario
        /// holds integers of TOML's range).
        #[arg(long, value_parser = clap::value_parser!(u64).range(..=TOML_INTEGER_MAX))]
        seed: Option<u64>,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
        /// Write figures (SVG and PNG) and the JSON result into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Write each run's disturbance and trajectory as CSV, with the index runs.json, into this
        /// directory (a run's disturbance file replays it as `disturbance.kind = "series"`).
        #[arg(long, value_name = "DIR")]
        write_runs: Option<PathBuf>,
    },
    /// The map of Fig. 5: the max singular vector and the condition number over a grid of two
    /// scenario fields (by default the contact heights yc1, yc2 of a two-finger planar scenario
    /// over +-1.5 cm in 0.15 cm steps, 21 x 21 nodes).
    Map {
        #[command(flatten)]
        input: ScenarioArgs,
        /// The field on the map's x axis.
        #[arg(long, default_value = "grasp.contacts.0.point.1")]
        x: String,
        /// Range of the x axis, `start:stop:step` in the field's unit.
        #[arg(long, default_value = "-0.015:0.015:0.0015", allow_hyphen_values = true)]
        x_range: String,
        /// The field on the map's y axis.
        #[arg(long, default_value = "grasp.contacts.1.point.1")]
        y: String,
        /// Range of the y axis, `start:stop:step`.
        #[arg(long, default_value = "-0.015:0.015:0.0015", allow_hyphen_values = true)]
        y_range: String,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
        /// Write the map figure (SVG and PNG) and the JSON result into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Regenerate every figure of the paper the project can make (Figs. 3, 4, 5 from the hexagon;
    /// Figs. 7-10 from the planner on the pegs and the L-shape) into DIR, with a report (report.md,
    /// report.json) that sets our numbers beside the paper's.
    Reproduce {
        /// Output directory.
        #[arg(long, value_name = "DIR", default_value = "out/reproduce")]
        out: PathBuf,
    },
    /// Plan a grasp (the paper's Section V): search object poses and contact pairs for the grasp
    /// whose min singular vector lies along the task frame's precision axis and whose condition
    /// number c is the largest; print the best grasps and the candidates left after every stage.
    Plan(PlanArgs),
    /// List the built-in scenarios, or print one as TOML.
    Scenarios {
        /// Print this built-in scenario's TOML (a starting point for your own file).
        #[arg(long, value_name = "NAME")]
        show: Option<String>,
    },
}

/// The scenario a command runs on, and the overrides of its fields.
#[derive(clap::Args)]
struct ScenarioArgs {
    /// A scenario TOML file, or the name of a built-in scenario (see `dynshape scenarios`).
    scenario: String,
    /// Override a scenario field, e.g. `--set grasp.contacts.0.point.1=0.015` or
    /// `--set plan.phi_step=0.07` (array elements by index; the value is read as TOML; a map
    /// applies it at every node). Repeatable.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Largest accepted work estimate, in work units of about a nanosecond of one core (sets
    /// `limits.max_work`; default 1e12). Grids, runs and polygons past it are refused before any
    /// work.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=TOML_INTEGER_MAX))]
    max_work: Option<u64>,
    /// Largest accepted memory estimate, bytes (sets `limits.max_memory_bytes`; default 4 GiB).
    #[arg(long, value_name = "BYTES", value_parser = clap::value_parser!(u64).range(1..=TOML_INTEGER_MAX))]
    max_memory: Option<u64>,
}

/// The largest integer a scenario (TOML) holds, 2^63 - 1.
const TOML_INTEGER_MAX: u64 = i64::MAX as u64;

impl ScenarioArgs {
    /// The overrides: `--set` and the limits' flags.
    fn overrides(&self) -> Vec<String> {
        let mut set = self.set.clone();
        if let Some(n) = self.max_work {
            set.push(format!("limits.max_work={n}"));
        }
        if let Some(n) = self.max_memory {
            set.push(format!("limits.max_memory_bytes={n}"));
        }
        set
    }
}

/// Arguments of `dynshape plan`.
#[derive(clap::Args)]
struct PlanArgs {
    /// The scenario (its `[plan]` section sets the search; built-ins `peg`, `peg_offset`,
    /// `l_shape_x`, `l_shape_y`).
    #[command(flatten)]
    input: ScenarioArgs,
    /// Number of grasps to report (sets `plan.top_k`; without `--refine`, a scenario file's
    /// `plan.refine_starts` above K is lowered to K).
    #[arg(long, value_name = "K")]
    top: Option<usize>,
    /// Print one JSON object on stdout instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// No collision checks, as the paper's search (sets `plan.paper_literal = true`): the best
    /// grasps can then have a finger passing through the object.
    #[arg(long)]
    paper_literal: bool,
    /// No progress bar on stderr.
    #[arg(long)]
    quiet: bool,
    /// Draw the best grasp (as Figs. 7(a)-10(a)) and simulate its disturbance scatter (as Figs.
    /// 7(b)-10(b)) into this directory, with the plan's JSON.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Refine the best grasps by a continuous local search over the pose and the contacts (planar:
    /// along their faces; spatial: sliding on the mesh, the pose within its continuous set), every
    /// feasibility test a constraint (sets `plan.refine_starts`; `--refine` alone refines the best
    /// 3, or `plan.top_k` if fewer; `--refine=N` asks for N, at most `plan.top_k`). The budget per
    /// start is `plan.refine_evaluations`.
    #[arg(long, value_name = "STARTS", num_args = 0..=1, require_equals = true)]
    refine: Option<Option<usize>>,
    /// Spatial scenarios: the search's budget, seconds (`5s`, sets `plan.budget_s`) or candidate
    /// evaluations (`20000`, sets `plan.budget_evaluations`).
    #[arg(long, value_name = "BUDGET")]
    budget: Option<String>,
    /// Spatial scenarios: the file a search stopped early writes its checkpoint to. A Ctrl-C
    /// always writes one (by default `checkpoint.json` in `--out DIR`, else the `--resume` file,
    /// else `dynshape-plan.checkpoint.json` in the current directory); a search stopped by a
    /// `--budget` in seconds writes one only to this file.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Spatial scenarios: continue the search of this checkpoint, written by an interrupted
    /// `dynshape plan` of the same scenario with the same `--set` overrides and flags (any other
    /// is refused, exit status 2); the result equals that of the search never interrupted.
    #[arg(long, value_name = "CHECKPOINT")]
    resume: Option<PathBuf>,
}

/// The `[plan]` override of a `--budget` value: `5s` (seconds) or `20000` (evaluations).
fn budget_override(b: &str) -> Result<String> {
    let bad = || anyhow::anyhow!("--budget {b}: give seconds as `5s` or a number of candidate evaluations as `20000`");
    match b.strip_suffix('s') {
        Some(secs) => {
            let v: f64 = secs.trim().parse().map_err(|_| bad())?;
            Ok(format!("plan.budget_s={v:?}"))
        }
        None => {
            let n: u64 = b.trim().parse().map_err(|_| bad())?;
            Ok(format!("plan.budget_evaluations={n}"))
        }
    }
}

/// Exit status of a run that completed but found the grasp infeasible.
const EXIT_INFEASIBLE: u8 = 3;

/// Exit status of a plan that a Ctrl-C (SIGINT) stopped after writing its partial result and its
/// checkpoint: 128 + SIGINT, what a shell reports for a program the signal stopped (a second
/// Ctrl-C exits at once with the same status, writing nothing more).
const EXIT_INTERRUPTED: u8 = 130;

/// Set by the first Ctrl-C of a spatial plan ([`install_interrupt_handler`]); the search checks
/// it between batches of poses.
static INTERRUPT: dynshape::progress::Cancel = dynshape::progress::Cancel::new();

/// Make Ctrl-C (SIGINT) set [`INTERRUPT`] instead of killing the process; a second Ctrl-C exits at
/// once with [`EXIT_INTERRUPTED`].
fn install_interrupt_handler() -> Result<()> {
    ctrlc::set_handler(|| {
        if INTERRUPT.is_cancelled() {
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
        INTERRUPT.cancel();
    })
    .context("cannot install the Ctrl-C handler")
}

/// Exit status when stdout was closed before the output was written (`dynshape ... | head -1`):
/// 128 + SIGPIPE, the status a shell reports for a program the signal stopped; no message.
const EXIT_STDOUT_CLOSED: u8 = 141;

/// Exit status of an internal error: a result that holds a NaN or an infinity
/// ([`dynshape::report::NonFiniteOutput`], a bug of the library; nothing is written). 70 is
/// `EX_SOFTWARE` of sysexits.h.
const EXIT_INTERNAL_ERROR: u8 = 70;

/// A result with a non-finite number, directly or inside a [`dynshape::report::ReportError`].
fn non_finite_output(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<dynshape::report::NonFiniteOutput>()
            || matches!(c.downcast_ref(), Some(dynshape::report::ReportError::NonFinite(_)))
    })
}

fn main() -> ExitCode {
    match run() {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Infeasible) => ExitCode::from(EXIT_INFEASIBLE),
        Ok(Outcome::Interrupted) => ExitCode::from(EXIT_INTERRUPTED),
        Err(e) if e.is::<StdoutClosed>() => ExitCode::from(EXIT_STDOUT_CLOSED),
        Err(e) if non_finite_output(&e) => {
            note(&format!("error: {e}"));
            ExitCode::from(EXIT_INTERNAL_ERROR)
        }
        Err(e) => {
            note(&format!("error: {}", error_text(&e)));
            ExitCode::from(2)
        }
    }
}

/// The reader of stdout went away (a closed pipe): the run stops quietly.
#[derive(Debug)]
struct StdoutClosed;

impl std::fmt::Display for StdoutClosed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stdout was closed")
    }
}

impl std::error::Error for StdoutClosed {}

/// Write `text` to stdout. A closed pipe gives [`StdoutClosed`] (a quiet exit), any other failure
/// an error that says so; never the panic of `print!`.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(StdoutClosed.into()),
        Err(e) => Err(anyhow::Error::new(e).context("cannot write to stdout")),
    }
}

/// [`emit`] with a newline.
fn emitln(text: &str) -> Result<()> {
    emit(&format!("{text}\n"))
}

/// A line on stderr; a closed stderr is ignored (there is nowhere left to say anything).
fn note(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// The error and its causes, `outer: inner: ...`, up to the first [`ScenarioError`]: its text
/// already holds what its sources say (origin, field, message and fix). A cause whose text the
/// message already ends with (an error that prints its source, as `cannot create DIR: <os error>`)
/// is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for (k, cause) in e.chain().enumerate() {
        let said = cause.to_string();
        if k > 0 {
            if text.ends_with(&said) {
                continue;
            }
            text.push_str(": ");
        }
        text.push_str(&said);
        if cause.is::<ScenarioError>() {
            break;
        }
    }
    text
}

/// How a successful run ended.
enum Outcome {
    /// Everything asked for was done.
    Done,
    /// The report was written, but the grasp it describes cannot be realised.
    Infeasible,
    /// A Ctrl-C stopped the search; the partial result and its checkpoint were written.
    Interrupted,
}

fn run() -> Result<Outcome> {
    let cli = Cli::parse();
    match cli.command {
        Command::Analyze { input, json, out } => analyze_cmd(&input.scenario, &input.overrides(), json, out.as_deref()),
        Command::Simulate { input, runs, seed, json, out, write_runs } => {
            simulate_cmd(&input.scenario, runs, seed, input.overrides(), json, out.as_deref(), write_runs.as_deref())
        }
        Command::Map { input, x, x_range, y, y_range, json, out } => {
            map_cmd(&input.scenario, (&x, &x_range), (&y, &y_range), &input.overrides(), json, out.as_deref())
        }
        Command::Reproduce { out } => reproduce_cmd(&out),
        Command::Plan(args) => plan_cmd(&args),
        Command::Scenarios { show } => scenarios_cmd(show.as_deref()).map(|()| Outcome::Done),
    }
}

/// Tell the user on stderr why the grasp is infeasible: what, which field, and the fix.
fn report_infeasible(origin: &str, a: &Analysis) {
    note(&format!(
        "{origin}: the grasp is infeasible (reported with `feasible: false`, exit status {EXIT_INFEASIBLE}):"
    ));
    for r in &a.reasons {
        note(&format!("  field `{}`: {}\n    fix: {}", r.field, r.message, r.fix));
    }
}

fn scenarios_cmd(show: Option<&str>) -> Result<()> {
    match show {
        Some(name) => {
            let text = builtin::get(name).with_context(|| {
                format!("no built-in scenario `{name}`; the built-ins are: {}", builtin::names().join(", "))
            })?;
            emit(text)?;
        }
        None => {
            for name in builtin::names() {
                let s = scenario::load(name, &[]).map_err(anyhow::Error::new)?;
                emitln(&format!("{name:<22} {}", s.scenario.description))?;
            }
        }
    }
    Ok(())
}

fn load_built(source: &str, set: &[String]) -> Result<(scenario::LoadedScenario, scenario::BuiltScenario)> {
    let loaded = scenario::load(source, set).map_err(anyhow::Error::new)?;
    let built = scenario::build(&loaded.scenario)
        .map_err(|e| anyhow::Error::new(ScenarioError::from_error(&loaded.origin, e)))?;
    Ok((loaded, built))
}

fn analyze_cmd(source: &str, set: &[String], as_json: bool, out: Option<&Path>) -> Result<Outcome> {
    let start = Instant::now();
    let (loaded, built) = load_built(source, set)?;
    let options = built.analysis_options();
    let a = dynshape::pipeline::analyze_scenario(&built)
        .map_err(|e| anyhow::Error::new(ScenarioError::from_error(&loaded.origin, e)))?;
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let Some(dir) = out {
        // Only a feasible grasp has a configuration to draw; an infeasible one is reported below.
        if let Ok(data) = analysis_data(&built.model, &built.pose, &options) {
            let title = format!("{}: grasp", built.resolved.name);
            figures = draw_grasp(&built.model, &data, dir, "grasp", &title)?;
        }
    }
    if as_json || out.is_some() {
        let written = out.map(|_| figures.as_slice());
        let v = report::json::analysis(&Provenance::new(&loaded, &built), &a, elapsed, written)?;
        if let Some(dir) = out {
            write_json(dir, "analysis.json", &v)?;
        }
        if as_json {
            emitln(&serde_json::to_string_pretty(&v)?)?;
        }
    }
    if !as_json {
        let mut text = AnalysisSummary { origin: &loaded.origin, analysis: &a, elapsed_s: elapsed }.to_string();
        for f in &figures {
            text.push_str(&format!("wrote {f}\n"));
        }
        emit(&text)?;
    }
    if a.feasible {
        Ok(Outcome::Done)
    } else {
        report_infeasible(&loaded.origin, &a);
        Ok(Outcome::Infeasible)
    }
}

fn plan_cmd(args: &PlanArgs) -> Result<Outcome> {
    let PlanArgs { input, top, json: as_json, paper_literal, quiet, out, refine, budget, checkpoint, resume } = args;
    let (top, as_json, paper_literal, quiet, refine, out) =
        (*top, *as_json, *paper_literal, *quiet, *refine, out.as_deref());
    let start = Instant::now();
    let source = &input.scenario;
    // The flags are overrides of the `[plan]` section, so the resolved scenario records them.
    let refine = refine.map(|starts| starts.map_or(RefineRequest::Default, RefineRequest::Starts));
    let request = PlanRequest { top, paper_literal, refine };
    let (origin, text) = scenario::read(source).map_err(anyhow::Error::new)?;
    let mut overrides = request.overrides(&origin, &text, &input.overrides()).map_err(anyhow::Error::new)?;
    if let Some(b) = budget {
        overrides.push(budget_override(b)?);
    }
    let (loaded, built) = load_built(source, &overrides)?;
    // By the scenario's dimension: a spatial scenario with a `motion_plane` (a planar scene in
    // 3-D) is the 3-D planner's too.
    if built.resolved.dimension == dynshape::space::Dimension::Spatial {
        let files = CheckpointFiles { resume: resume.as_deref(), checkpoint: checkpoint.as_deref() };
        return spatial_plan_cmd(&loaded, &built, &overrides, (as_json, quiet, out), files, start);
    }
    if budget.is_some() {
        anyhow::bail!("--budget applies to spatial scenarios; the planar planner enumerates its whole grid");
    }
    if resume.is_some() || checkpoint.is_some() {
        anyhow::bail!(
            "{}: --resume and --checkpoint apply to spatial scenarios; the planar planner searches its whole grid \
             in well under a second (`plan peg`: 0.08 s) and keeps no checkpoint (a Ctrl-C stops it without a \
             result, exit status 130): run it again without them",
            loaded.origin
        );
    }
    let err = |e| anyhow::Error::new(ScenarioError::from_error(&loaded.origin, e));
    let settings = scenario::plan_settings(&loaded.scenario, &built.model).map_err(err)?;
    let refine_settings = scenario::refine_settings(&loaded.scenario).map_err(err)?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::with_draw_target(Some(settings.pose_count() as u64), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{spinner} planning {pos}/{len} poses [{elapsed_precise}] {wide_bar}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    let progress = |u: ProgressUpdate<'_>| bar.set_position(u.done);
    let result =
        planner::plan_and_refine(&built.model, &settings, &refine_settings, &built.analysis_options(), &progress)
            .map_err(err)?;
    bar.finish_and_clear();
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some(best)) = (out, result.best()) {
        // The best grasp as the scenario with the grasp's overrides, simulated and drawn.
        let mut ov = overrides.clone();
        ov.extend(best.grasp.analyze_overrides.iter().cloned());
        let s = scenario::parse(&loaded.origin, &loaded.text, &ov)?;
        let b = scenario::build(&s).map_err(err)?;
        let pair = disturbance_scatter(&b, dynshape::progress::SILENT)?;
        let name = &built.resolved.name;
        let titles = (
            format!("{name}: best grasp"),
            format!("{name}: task point after the disturbance, {} runs", pair.monte_carlo.completed_runs),
        );
        figures = pair.draw(&b.model, dir, ("best_grasp", "best_scatter"), (&titles.0, &titles.1))?;
    }
    emit_plan(
        (as_json, out),
        || report::json::plan(&Provenance::for_plan(&loaded, &built), &result, elapsed, &figures),
        || PlanSummary { origin: &loaded.origin, plan: &result, elapsed_s: elapsed, figures: &figures }.to_string(),
    )?;
    Ok(Outcome::Done)
}

/// The output of both plan commands: with `--out`, `plan.json` in that directory; with `--json`,
/// the JSON on stdout, else the readable summary.
fn emit_plan(
    (as_json, out): (bool, Option<&Path>),
    json: impl FnOnce() -> std::result::Result<serde_json::Value, report::ReportError>,
    summary: impl FnOnce() -> String,
) -> Result<()> {
    if as_json || out.is_some() {
        let v = json()?;
        if let Some(dir) = out {
            write_json(dir, "plan.json", &v)?;
        }
        if as_json {
            emitln(&serde_json::to_string_pretty(&v)?)?;
        }
    }
    if !as_json {
        emit(&summary())?;
    }
    Ok(())
}

/// The checkpoint files of a spatial plan: the one to resume from, and where to write one.
struct CheckpointFiles<'a> {
    resume: Option<&'a Path>,
    checkpoint: Option<&'a Path>,
}

/// The default checkpoint file without `--checkpoint`, `--out` or `--resume`, in the current
/// directory.
const DEFAULT_CHECKPOINT: &str = "dynshape-plan.checkpoint.json";

/// `dynshape plan` on a spatial scenario: the 3-D planner. A Ctrl-C stops the search between two
/// batches of poses: the grasps found so far are reported as usual (marked interrupted), a
/// checkpoint is written, and the exit status is [`EXIT_INTERRUPTED`].
fn spatial_plan_cmd(
    loaded: &scenario::LoadedScenario,
    built: &scenario::BuiltScenario,
    overrides: &[String],
    (as_json, quiet, out): (bool, bool, Option<&Path>),
    files: CheckpointFiles<'_>,
    start: Instant,
) -> Result<Outcome> {
    use dynshape::planner::spatial::checkpoint::SpatialCheckpoint;
    let err = |e| anyhow::Error::new(ScenarioError::from_error(&loaded.origin, e));
    let checkpoint_path: PathBuf = match (files.checkpoint, out, files.resume) {
        (Some(f), _, _) => f.to_path_buf(),
        (None, Some(dir), _) => dir.join("checkpoint.json"),
        (None, None, Some(r)) => r.to_path_buf(),
        (None, None, None) => PathBuf::from(DEFAULT_CHECKPOINT),
    };
    // Every refusal of a checkpoint names its file, the field and the fix (exit status 2).
    let resume = match files.resume {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read the checkpoint {}", path.display()))?;
            let ck = SpatialCheckpoint::from_json(&text)
                .map_err(|e| anyhow::anyhow!("checkpoint {}: {e}", path.display()))?;
            Some((path, ck))
        }
        None => None,
    };
    install_interrupt_handler()?;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} planning {pos}/{len} poses [{elapsed_precise}] {wide_bar} Ctrl-C: stop, write a checkpoint",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    // Without a terminal the bar is not drawn: one line says the same, once the search runs.
    let said = std::sync::Once::new();
    let say = !quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let progress = |u: ProgressUpdate<'_>| {
        bar.set_length(u.total);
        bar.set_position(u.done);
        if say {
            said.call_once(|| {
                note(&format!(
                    "planning {} poses; Ctrl-C (SIGINT) stops after the current batch and writes the grasps found so far and a checkpoint to {}",
                    u.total,
                    checkpoint_path.display()
                ));
            });
        }
    };
    let result =
        dynshape::pipeline::plan_spatial_scenario_with(built, &progress, &INTERRUPT, resume.as_ref().map(|(_, ck)| ck))
            .map_err(|e| match &resume {
                Some((path, _)) if is_checkpoint_error(&e) => anyhow::anyhow!("checkpoint {}: {e}", path.display()),
                _ => err(e),
            })?;
    bar.finish_and_clear();
    if let Some((path, ck)) = &resume {
        let g = &ck.search.progress;
        note(&format!(
            "resumed from {} ({} of {} batches, {} of {} poses done before)",
            path.display(),
            g.batches_done,
            g.batches,
            g.poses_done,
            g.poses
        ));
    }
    // The checkpoint before the plan's own output, so that a second Ctrl-C while the figures are
    // drawn loses nothing of the search.
    let stopped_early = result.interrupted || (result.stopped_by_time && files.checkpoint.is_some());
    if stopped_early && let Some(ck) = dynshape::pipeline::spatial_checkpoint(built, &result).map_err(err)? {
        // Compact: one survivor is about 60 bytes so, 150 pretty-printed.
        if let Some(dir) = checkpoint_path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("cannot create the directory {}", dir.display()))?;
        }
        dynshape::output::write(&checkpoint_path, serde_json::to_string(&ck)?)
            .with_context(|| format!("cannot write the checkpoint {}", checkpoint_path.display()))?;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some((best, refined))) = (out, result.best_overall()) {
        // The best grasp (refined, when the refinement beat the grid) as the scenario with the
        // grasp's overrides, simulated and drawn in 3-D.
        let mut ov = overrides.to_vec();
        ov.extend(best.analyze_overrides.iter().cloned());
        let s = scenario::parse(&loaded.origin, &loaded.text, &ov)?;
        let b = scenario::build(&s).map_err(err)?;
        let pair = disturbance_scatter(&b, dynshape::progress::SILENT)?;
        let name = &built.resolved.name;
        let titles = (
            format!("{name}: best {}grasp", if refined { "refined " } else { "" }),
            format!("{name}: task point after the disturbance, {} runs", pair.monte_carlo.completed_runs),
        );
        figures = pair.draw(&b.model, dir, ("best_grasp", "best_scatter"), (&titles.0, &titles.1))?;
    }
    emit_plan(
        (as_json, out),
        || report::json::spatial_plan(&Provenance::for_plan(loaded, built), &result, elapsed, &figures),
        || {
            SpatialPlanSummary { origin: &loaded.origin, plan: &result, elapsed_s: elapsed, figures: &figures }
                .to_string()
        },
    )?;
    if stopped_early {
        let g = &result.progress;
        note(&format!(
            "{}: {} after {} of {} batches ({} of {} poses, {} of {} candidates); checkpoint written to {}; \
             run the same command with `--resume {}` to continue",
            loaded.origin,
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
    Ok(if result.interrupted { Outcome::Interrupted } else { Outcome::Done })
}

/// Whether a library error is about the checkpoint (its field is under `checkpoint`).
fn is_checkpoint_error(e: &dynshape::Error) -> bool {
    matches!(e, dynshape::Error::InvalidField { field, .. } if field.starts_with("checkpoint"))
}

/// A progress bar on stderr (hidden when stderr is not a terminal, so logs stay clean).
fn progress_bar(total: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg:>14} [{bar:40}] {pos}/{len} ({elapsed}, eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

fn write_json(dir: &Path, name: &str, v: &serde_json::Value) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    let path = dir.join(name);
    dynshape::output::write(&path, serde_json::to_string_pretty(v)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

fn simulate_cmd(
    source: &str,
    runs: Option<usize>,
    seed: Option<u64>,
    mut set: Vec<String>,
    as_json: bool,
    out: Option<&Path>,
    write_runs: Option<&Path>,
) -> Result<Outcome> {
    let start = Instant::now();
    if let Some(r) = runs {
        set.push(format!("disturbance.runs={r}"));
    }
    if let Some(s) = seed {
        set.push(format!("disturbance.seed={s}"));
    }
    let (loaded, built) = load_built(source, &set)?;
    // The same grasp gets the same exit status from every command: an infeasible grasp is a
    // reported outcome (exit 3), found before any run.
    let a = analyze(&built.model, &built.pose, &built.analysis_options());
    if !a.feasible {
        if as_json {
            dynshape::report::check_finite("analysis", &a)?;
            let v = with_provenance(&Provenance::new(&loaded, &built), serde_json::to_value(&a)?)?;
            emitln(&serde_json::to_string_pretty(&v)?)?;
        }
        report_infeasible(&loaded.origin, &a);
        return Ok(Outcome::Infeasible);
    }
    dynshape::pipeline::check_simulation_budget(&built)
        .map_err(|e| anyhow::Error::new(ScenarioError::from_error(&loaded.origin, e)))?;
    let bar = progress_bar(built.resolved.disturbance.runs, "runs");
    let pair = match disturbance_scatter(&built, &|u| bar.set_position(u.done)) {
        Ok(pair) => pair,
        // Infeasible (e.g. a linear prediction that diverges over the horizon): exit 3, as analyze.
        Err(SimulationError::Infeasible(why)) => {
            bar.finish_and_clear();
            if as_json {
                let reasons = json!([{ "message": why.to_string(), "field": why.field(), "fix": why.fix() }]);
                let v = with_provenance(
                    &Provenance::new(&loaded, &built),
                    json!({ "feasible": false, "reasons": reasons }),
                )?;
                emitln(&serde_json::to_string_pretty(&v)?)?;
            }
            note(&format!(
                "{}: the grasp is infeasible (exit status {EXIT_INFEASIBLE}):\n  field `{}`: {why}\n    fix: {}",
                loaded.origin,
                why.field(),
                why.fix()
            ));
            return Ok(Outcome::Infeasible);
        }
        Err(e) => return Err(anyhow::anyhow!("{}: {e}", loaded.origin)),
    };
    bar.finish_and_clear();
    let mc = &pair.monte_carlo;
    let figures = match out {
        Some(dir) => {
            let name = &built.resolved.name;
            let titles = (format!("{name}: grasp"), format!("{name}: task-point scatter"));
            Some(pair.draw(&built.model, dir, ("grasp", "scatter"), (&titles.0, &titles.1))?)
        }
        None => None,
    };
    let runs_index = match write_runs {
        Some(dir) => {
            let bar = progress_bar(mc.completed_runs + mc.failed_runs.len(), "runs written");
            let index = dynshape::simulation::export::write_runs(
                &built.model,
                &built.pose,
                &built.disturbance(),
                &built.simulation_options(),
                1,
                dir,
                &|u| bar.set_position(u.done),
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", loaded.origin))?;
            bar.finish_and_clear();
            let path = dir.join(dynshape::simulation::export::INDEX_FILE);
            note(&format!("wrote {} runs to {} (index {})", index.runs.len(), dir.display(), path.display()));
            Some(path.display().to_string())
        }
        None => None,
    };
    let provenance = Provenance::new(&loaded, &built);
    let elapsed = start.elapsed().as_secs_f64();
    let v = report::json::simulation(&provenance, mc, figures.as_deref(), runs_index.as_deref(), elapsed)?;
    if let Some(dir) = out {
        write_json(dir, "simulate.json", &v)?;
    }
    if as_json {
        emitln(&serde_json::to_string_pretty(&v)?)?;
    } else {
        let step_s = built.resolved.simulation.step_s;
        let elapsed_s = start.elapsed().as_secs_f64();
        let origin = &loaded.origin;
        emit(
            &MonteCarloSummary { origin, monte_carlo: mc, step_s, figures: figures.as_deref(), elapsed_s }.to_string(),
        )?;
    }
    Ok(Outcome::Done)
}

fn map_cmd(
    source: &str,
    x: (&str, &str),
    y: (&str, &str),
    set: &[String],
    as_json: bool,
    out: Option<&Path>,
) -> Result<Outcome> {
    let start = Instant::now();
    let (loaded, built) = load_built(source, set)?;
    let to_err = |e| anyhow::Error::new(ScenarioError::from_error(&loaded.origin, e));
    let xa = SweepAxis::parse(x.0, x.1, "--x-range").map_err(to_err)?;
    let ya = SweepAxis::parse(y.0, y.1, "--y-range").map_err(to_err)?;
    dynshape::sweep::check_map_budget(&built.resolved.limits.budget(), &xa, &ya).map_err(to_err)?;
    let bar = progress_bar(xa.values.len() * ya.values.len(), "nodes");
    let nodes = condition_map(&loaded.origin, &loaded.text, set, &xa, &ya, &|u| bar.set_position(u.done))
        .map_err(anyhow::Error::new)?;
    bar.finish_and_clear();
    let figures = match out {
        Some(dir) => {
            let md = map_data(
                &nodes,
                &xa,
                &ya,
                (&format!("{} [m]", xa.field), &format!("{} [m]", ya.field)),
                1.0,
                &format!("{}: max singular vector and c", built.resolved.name),
            );
            let p = map_figure(&md, dir, "map")?;
            Some(vec![p.svg.display().to_string(), p.png.display().to_string()])
        }
        None => None,
    };
    let provenance = Provenance::new(&loaded, &built);
    let v = report::json::map(&provenance, [&xa, &ya], &nodes, figures.as_deref(), start.elapsed().as_secs_f64())?;
    if let Some(dir) = out {
        write_json(dir, "map.json", &v)?;
    }
    if as_json {
        emitln(&serde_json::to_string_pretty(&v)?)?;
    } else {
        let summary = MapSummary {
            origin: &loaded.origin,
            axes: [&xa, &ya],
            nodes: &nodes,
            figures: figures.as_deref(),
            elapsed_s: start.elapsed().as_secs_f64(),
        };
        emit(&summary.to_string())?;
    }
    // Infeasible nodes are part of a map (reported in it); a map with no feasible node at all is
    // an infeasible outcome, as `analyze` of an infeasible grasp (exit 3).
    if nodes.iter().any(|n| n.feasible) {
        Ok(Outcome::Done)
    } else {
        note(&format!(
            "{}: no node of the map is feasible (exit status {EXIT_INFEASIBLE}); the first node's reason: {}",
            loaded.origin,
            nodes.first().and_then(|n| n.reasons.first()).map_or("(none given)", String::as_str)
        ));
        Ok(Outcome::Infeasible)
    }
}

fn reproduce_cmd(out: &Path) -> Result<Outcome> {
    let start = Instant::now();
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg:>20} [{bar:40}] {pos}/{len} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let report = dynshape::reproduce::reproduce(out, &|u| {
        bar.set_message(u.stage.to_string());
        bar.set_length(u.total);
        bar.set_position(u.done);
    })?;
    bar.finish_and_clear();
    emit(&ReproduceSummary { out, report: &report, elapsed_s: start.elapsed().as_secs_f64() }.to_string())?;
    Ok(Outcome::Done)
}
