//! The command line's arguments: every command, flag and its help text.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use dynshape::pipeline::{CommandError, Input, PlanBudget, PlanFlags, RefineRequest, Source, map};

/// Grasp planning by dynamics shaping: how accurately does a grasped object's task point (a peg
/// tip, a tool tip) hold against unknown joint-torque disturbances? SI units throughout (m, kg, s,
/// N, rad).
#[derive(Parser)]
#[command(name = "dynshape", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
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
    /// Robustness to model error: the grasp re-analysed over models perturbed by the scenario's
    /// `[uncertainty]`; the quantiles of c, of the angle to the precision axis or plane and of
    /// the success probability, and the share of perturbed grasps that stay feasible.
    Robustness {
        #[command(flatten)]
        input: ScenarioArgs,
        /// Number of perturbed models (overrides `uncertainty.draws`).
        #[arg(long)]
        draws: Option<usize>,
        /// Seed of the draws (overrides `uncertainty.seed`), in [0, 2^63 - 1].
        #[arg(long, value_parser = clap::value_parser!(u64).range(..=TOML_INTEGER_MAX))]
        seed: Option<u64>,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
        /// Write the figure of the distributions (SVG and PNG) and the JSON result into this
        /// directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// The map of Fig. 5: the max singular vector and the condition number over a grid of two
    /// scenario fields (by default the contact heights yc1, yc2 of a two-finger planar scenario
    /// over +-1.5 cm in 0.15 cm steps, 21 x 21 nodes).
    Map {
        #[command(flatten)]
        input: ScenarioArgs,
        /// The field on the map's x axis (planar default: the first contact's height; a 3-D
        /// scenario needs one).
        #[arg(long)]
        x: Option<String>,
        /// Range of the x axis, `start:stop:step` in the field's unit.
        #[arg(long, default_value = map::DEFAULT_RANGE, allow_hyphen_values = true)]
        x_range: String,
        /// The field on the map's y axis (planar default: the second contact's height).
        #[arg(long)]
        y: Option<String>,
        /// Range of the y axis, `start:stop:step`.
        #[arg(long, default_value = map::DEFAULT_RANGE, allow_hyphen_values = true)]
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
    /// Merge the shard files of one search (`dynshape plan SCENARIO --shard I/N`, I = 0..N-1, any
    /// order) into the plan of the unsharded search: the same grasps, counts and refinement.
    /// Shards of another scenario, settings or version, a shard given twice or a missing one are
    /// refused (exit status 2).
    Merge {
        /// The shard files.
        #[arg(required = true, value_name = "SHARD")]
        shards: Vec<PathBuf>,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
        /// Draw the best grasp and write the plan's JSON into this directory, as `plan --out`.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Plan one hand for many objects: the scenarios given, or every mesh of `--meshes DIR` in the
    /// scenario file `--template`; each plan written as it finishes (OUT/<object>.json and a line
    /// of OUT/results.jsonl), a failing object recorded with its message; run again to resume.
    PlanBatch {
        /// Scenario files or built-in names (without `--meshes`).
        #[arg(value_name = "SCENARIO", required_unless_present = "meshes")]
        scenarios: Vec<String>,
        /// A folder of meshes (.obj, .stl), each replacing `object.shape.file` of `--template`.
        #[arg(long, value_name = "DIR", requires = "template", conflicts_with = "scenarios")]
        meshes: Option<PathBuf>,
        /// The template scenario file of `--meshes`.
        #[arg(long, value_name = "FILE")]
        template: Option<String>,
        /// Override a field of every object's scenario (repeatable).
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        search: SearchArgs,
        /// The output directory.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// List the built-in scenarios, print one as TOML, or export one with its data files.
    Scenarios {
        /// Print this built-in scenario's TOML (a starting point for your own file).
        #[arg(long, value_name = "NAME", conflicts_with = "export")]
        show: Option<String>,
        /// Write built-in NAME into DIR (NAME.toml, its data files and their licences).
        #[arg(long, num_args = 2, value_names = ["NAME", "DIR"])]
        export: Option<Vec<String>>,
    },
}

/// The scenario a command runs on, and the overrides of its fields.
#[derive(clap::Args)]
pub struct ScenarioArgs {
    /// A scenario TOML file, or the name of a built-in scenario (see `dynshape scenarios`).
    pub scenario: String,
    /// Override a scenario field, e.g. `--set grasp.contacts.0.point.1=0.015` or
    /// `--set plan.phi_step=0.07` (array elements by index; the value is read as TOML; a map
    /// applies it at every node). Repeatable.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub set: Vec<String>,
    /// Largest accepted work estimate, in work units of about a nanosecond of one core (sets
    /// `limits.max_work`; default 1e12). Grids, runs and polygons past it are refused before any
    /// work.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=TOML_INTEGER_MAX))]
    pub max_work: Option<u64>,
    /// Largest accepted memory estimate, bytes (sets `limits.max_memory_bytes`; default 4 GiB).
    #[arg(long, value_name = "BYTES", value_parser = clap::value_parser!(u64).range(1..=TOML_INTEGER_MAX))]
    pub max_memory: Option<u64>,
}

/// The largest integer a scenario (TOML) holds, 2^63 - 1.
const TOML_INTEGER_MAX: u64 = i64::MAX as u64;

impl ScenarioArgs {
    /// The scenario and its overrides: `--set` and the limits' flags.
    pub fn input(&self) -> Input {
        let mut set = self.set.clone();
        if let Some(n) = self.max_work {
            set.push(format!("limits.max_work={n}"));
        }
        if let Some(n) = self.max_memory {
            set.push(format!("limits.max_memory_bytes={n}"));
        }
        Input { source: Source::Named(self.scenario.clone()), overrides: set }
    }
}

/// Arguments of `dynshape plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// The scenario (its `[plan]` section sets the search; built-ins `peg`, `peg_offset`,
    /// `l_shape_x`, `l_shape_y`).
    #[command(flatten)]
    pub input: ScenarioArgs,
    #[command(flatten)]
    pub search: SearchArgs,
    /// Print one JSON object on stdout instead of the readable summary.
    #[arg(long)]
    pub json: bool,
    /// No progress bar on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Draw the best grasp (as Figs. 7(a)-10(a)) and simulate its disturbance scatter (as Figs.
    /// 7(b)-10(b)) into this directory, with the plan's JSON.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Spatial scenarios: the file a search stopped early writes its checkpoint to. A Ctrl-C
    /// always writes one (by default `checkpoint.json` in `--out DIR`, else the `--resume` file,
    /// else `dynshape-plan.checkpoint.json` in the current directory); a search stopped by a
    /// `--budget` in seconds writes one only to this file.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Spatial scenarios: continue the search of this checkpoint, written by an interrupted
    /// `dynshape plan` of the same scenario with the same `--set` overrides and flags (any other
    /// is refused, exit status 2); the result equals that of the search never interrupted.
    #[arg(long, value_name = "CHECKPOINT")]
    pub resume: Option<PathBuf>,
    /// Search only shard I of N (0-based) of the space and write `shard-I-of-N.json` into `--out
    /// DIR` (default: the current directory), for `dynshape merge`.
    #[arg(long, value_name = "I/N", conflicts_with_all = ["resume", "checkpoint"])]
    pub shard: Option<String>,
}

/// The flags of a search, shared by `plan` and `plan-batch`.
#[derive(clap::Args)]
pub struct SearchArgs {
    /// Number of grasps to report (sets `plan.top_k`; without `--refine`, a scenario file's
    /// `plan.refine_starts` above K is lowered to K).
    #[arg(long, value_name = "K")]
    pub top: Option<usize>,
    /// No collision checks, as the paper's search (sets `plan.paper_literal = true`): the best
    /// grasps can then have a finger passing through the object.
    #[arg(long)]
    pub paper_literal: bool,
    /// Refine the best grasps by a continuous local search over the pose and the contacts (planar:
    /// along their faces; spatial: sliding on the mesh, the pose within its continuous set), every
    /// feasibility test a constraint (sets `plan.refine_starts`; `--refine` alone refines the best
    /// 3, or `plan.top_k` if fewer; `--refine=N` asks for N, at most `plan.top_k`). The budget per
    /// start is `plan.refine_evaluations`.
    #[arg(long, value_name = "STARTS", num_args = 0..=1, require_equals = true)]
    pub refine: Option<Option<usize>>,
    /// Spatial scenarios: the search's budget, seconds (`5s`, sets `plan.budget_s`) or candidate
    /// evaluations (`20000`, sets `plan.budget_evaluations`).
    #[arg(long, value_name = "BUDGET")]
    pub budget: Option<String>,
}

impl SearchArgs {
    /// The flags as the pipeline takes them, and the budget (refused, naming `--budget`, when it
    /// is neither seconds nor a count).
    pub fn flags(self) -> Result<(PlanFlags, Option<PlanBudget>), CommandError> {
        let refine = self.refine.map(|starts| starts.map_or(RefineRequest::Default, RefineRequest::Starts));
        let budget = self.budget.as_deref().map(PlanBudget::parse).transpose()?;
        Ok((PlanFlags { top: self.top, paper_literal: self.paper_literal, refine }, budget))
    }
}
