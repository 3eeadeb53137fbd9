//! `dynshape`: the command-line tool. Glue only: parse arguments, call the library, print.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dynshape::analysis::analysis_data;
use dynshape::analysis::{Analysis, analyze};
use dynshape::figures::from_analysis::{grasp_scene, map_data, scatter_data};
use dynshape::figures::{grasp_figure, map_figure, scatter_figure};
use dynshape::planner;
use dynshape::scenario::{self, ScenarioError, builtin};
use dynshape::simulation::monte_carlo::monte_carlo;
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
        /// Seed of the random draws (overrides `disturbance.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
        /// Write figures (SVG and PNG) and the JSON result into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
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
}

/// Arguments of `dynshape plan`.
#[derive(clap::Args)]
struct PlanArgs {
    /// The scenario (its `[plan]` section sets the search; built-ins `peg`, `peg_offset`,
    /// `l_shape_x`, `l_shape_y`).
    #[command(flatten)]
    input: ScenarioArgs,
    /// Number of grasps to report (sets `plan.top_k`).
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
    /// Refine the best grid grasps by a continuous local search over the pose and the contacts
    /// along their faces (sets `plan.refine_starts`; `--refine` alone refines the best 3, or
    /// `plan.top_k` if fewer). The budget per start is `plan.refine_evaluations`.
    #[arg(long, value_name = "STARTS", num_args = 0..=1, require_equals = true, default_missing_value = "3")]
    refine: Option<usize>,
}

/// Exit status of a run that completed but found the grasp infeasible.
const EXIT_INFEASIBLE: u8 = 3;

fn main() -> ExitCode {
    match run() {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Infeasible) => ExitCode::from(EXIT_INFEASIBLE),
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes, `outer: inner: ...`, up to the first [`ScenarioError`]: its text
/// already holds what its sources say (origin, field, message and fix).
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for (k, cause) in e.chain().enumerate() {
        if k > 0 {
            text.push_str(": ");
        }
        text.push_str(&cause.to_string());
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
}

fn run() -> Result<Outcome> {
    let cli = Cli::parse();
    match cli.command {
        Command::Analyze { input: ScenarioArgs { scenario, set }, json } => analyze_cmd(&scenario, &set, json),
        Command::Simulate { input: ScenarioArgs { scenario, set }, runs, seed, json, out } => {
            simulate_cmd(&scenario, runs, seed, set, json, out.as_deref())
        }
        Command::Map { input: ScenarioArgs { scenario, set }, x, x_range, y, y_range, json, out } => {
            map_cmd(&scenario, (&x, &x_range), (&y, &y_range), &set, json, out.as_deref())
        }
        Command::Reproduce { out } => reproduce_cmd(&out),
        Command::Plan(args) => plan_cmd(&args),
        Command::Scenarios { show } => scenarios_cmd(show.as_deref()).map(|()| Outcome::Done),
    }
}

/// Tell the user on stderr why the grasp is infeasible: what, which field, and the fix.
fn report_infeasible(origin: &str, a: &Analysis) {
    eprintln!("{origin}: the grasp is infeasible (reported with `feasible: false`, exit status {EXIT_INFEASIBLE}):");
    for r in &a.reasons {
        eprintln!("  field `{}`: {}\n    fix: {}", r.field, r.message, r.fix);
    }
}

fn scenarios_cmd(show: Option<&str>) -> Result<()> {
    match show {
        Some(name) => {
            let text = builtin::get(name).with_context(|| {
                format!("no built-in scenario `{name}`; the built-ins are: {}", builtin::names().join(", "))
            })?;
            print!("{text}");
        }
        None => {
            for name in builtin::names() {
                let s = scenario::load(name, &[]).map_err(anyhow::Error::new)?;
                println!("{name:<22} {}", s.scenario.description);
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

fn analyze_cmd(source: &str, set: &[String], as_json: bool) -> Result<Outcome> {
    let start = Instant::now();
    let (loaded, built) = load_built(source, set)?;
    let options = built.analysis_options();
    let a = analyze(&built.model, &built.pose, &options);
    let elapsed = start.elapsed().as_secs_f64();
    if as_json {
        let mut v = serde_json::to_value(&a)?;
        if let Some(obj) = v.as_object_mut() {
            obj.insert("program".into(), json!({ "name": "dynshape", "version": env!("CARGO_PKG_VERSION") }));
            obj.insert("scenario_origin".into(), json!(loaded.origin));
            obj.insert("overrides".into(), json!(loaded.overrides));
            obj.insert("scenario".into(), serde_json::to_value(&built.resolved)?);
            obj.insert("elapsed_s".into(), json!(elapsed));
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_summary(&loaded.origin, &a, elapsed);
    }
    if a.feasible {
        Ok(Outcome::Done)
    } else {
        report_infeasible(&loaded.origin, &a);
        Ok(Outcome::Infeasible)
    }
}

fn plan_cmd(args: &PlanArgs) -> Result<Outcome> {
    let PlanArgs {
        input: ScenarioArgs { scenario: source, set },
        top,
        json: as_json,
        paper_literal,
        quiet,
        out,
        refine,
    } = args;
    let (top, as_json, paper_literal, quiet, refine, out) =
        (*top, *as_json, *paper_literal, *quiet, *refine, out.as_deref());
    let start = Instant::now();
    // The flags are overrides of the `[plan]` section, so the resolved scenario records them.
    let mut overrides = set.to_vec();
    if let Some(k) = top {
        overrides.push(format!("plan.top_k={k}"));
    }
    if paper_literal {
        overrides.push("plan.paper_literal=true".into());
    }
    if let Some(n) = refine {
        overrides.push(format!("plan.refine_starts={n}"));
    }
    let (mut loaded, built) = load_built(source, &overrides)?;
    // `--refine` alone asks for 3 starts, never more than the grasps kept.
    if refine == Some(3) {
        if let Some(p) = loaded.scenario.plan.as_mut() {
            p.refine_starts = p.refine_starts.min(p.top_k);
        }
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
    let progress = |done: u64, _total: u64| bar.set_position(done);
    let result =
        planner::plan_and_refine(&built.model, &settings, &refine_settings, &built.analysis_options(), Some(&progress))
            .map_err(err)?;
    bar.finish_and_clear();
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some(best)) = (out, result.best()) {
        let mut ov = overrides.clone();
        ov.extend(best.grasp.analyze_overrides.iter().cloned());
        let name = &built.resolved.name;
        let titles = (format!("{name}: best grasp"), format!("{name}: task point after the disturbance"));
        let pair = dynshape::reproduce::grasp_and_scatter(
            &loaded.origin,
            &loaded.text,
            &ov,
            dir,
            ("best_grasp", "best_scatter"),
            (&titles.0, &titles.1),
            "best grasp",
            &|_, _, _| {},
        )?;
        figures = pair.figures;
    }
    if as_json || out.is_some() {
        let mut resolved = built.resolved.clone();
        resolved.plan = Some(loaded.scenario.plan.clone().unwrap_or_default());
        let v = json!({
            "program": { "name": "dynshape", "version": env!("CARGO_PKG_VERSION") },
            "scenario_origin": loaded.origin,
            "overrides": loaded.overrides,
            "scenario": resolved,
            "best": result.best(),
            "top": result.top,
            "refined": result.refined,
            "counts": result.counts,
            "settings": result.settings,
            "timings": result.timings,
            "elapsed_s": elapsed,
            "figures": figures,
        });
        if let Some(dir) = out {
            write_json(dir, "plan.json", &v)?;
        }
        if as_json {
            println!("{}", serde_json::to_string_pretty(&v)?);
        }
    }
    if !as_json {
        print_plan(&loaded.origin, &result, elapsed);
        if !figures.is_empty() {
            println!("  figures: {}", figures.join(", "));
        }
    }
    Ok(Outcome::Done)
}

fn print_plan(origin: &str, p: &planner::Plan, elapsed: f64) {
    let c = &p.counts;
    println!("dynshape {} — grasp plan for {origin}", env!("CARGO_PKG_VERSION"));
    println!(
        "  search: {} poses x {} contact points ({} ordered pairs, {} force closure); collisions {}",
        c.poses,
        c.contact_points,
        c.pairs,
        c.pairs_force_closure,
        if c.collisions_checked { "checked" } else { "not checked (paper-literal)" }
    );
    println!("  candidates surviving each stage:");
    let rows: [(&str, u64); 10] = [
        ("all (poses x pairs)", c.candidates),
        ("1 force closure", c.force_closure),
        ("2 reachable", c.reachable),
        ("3 inverse kinematics", c.inverse_kinematics),
        ("4 joint limits", c.joint_limits),
        ("5 away from singularity", c.non_singular),
        ("6 no finger through object", c.object_collision_free),
        ("7 min vector along precision axis", c.precision_direction),
        ("8 fingers clear of each other", c.finger_collision_free),
        ("ranked by c", c.finger_collision_free),
    ];
    for (name, n) in rows {
        println!("    {name:<36} {n:>12}");
    }
    match p.best() {
        None => println!("  no grasp passes every stage: see the counts above for where the candidates fell out"),
        Some(_) => {
            println!("  rank        c  angle/deg   x/mm   y/mm  phi/rad  contact 0 (face, s/mm)  contact 1");
            for g in &p.top {
                println!(
                    "  {:>4} {:>8.4} {:>10.3} {}{}",
                    g.rank,
                    g.grasp.condition_number,
                    g.grasp.angle_deg,
                    pose_and_contacts(&g.grasp, 1),
                    if g.grasp.analysis.feasible { "" } else { "  [analysis: infeasible]" }
                );
            }
            if let Some(b) = p.best() {
                println!(
                    "  best grasp, analysed: `dynshape analyze <scenario> --set '{}'`",
                    b.grasp.analyze_overrides.join("' --set '")
                );
                print_summary("the best grasp", &b.grasp.analysis, elapsed);
            }
            if let Some(r) = &p.refined {
                print_refined(r);
            }
        }
    }
}

/// The `x/mm y/mm phi/rad (face, s/mm) (face, s/mm)` columns of a grasp row: `d` decimals of a
/// millimetre, `d + 2` of a radian.
fn pose_and_contacts(g: &planner::GraspSolution, d: usize) -> String {
    let (p, c) = (&g.object_pose, &g.contacts);
    let (pd, w, gap) = (d + 2, 4 + d, " ".repeat(14 - d));
    format!(
        "{:>6.d$} {:>6.d$} {:>8.pd$}  ({}, {:>w$.d$}){gap}({}, {:>w$.d$})",
        p.x * 1e3,
        p.y * 1e3,
        p.phi,
        c[0].face,
        c[0].s * 1e3,
        c[1].face,
        c[1].s * 1e3
    )
}

fn print_refined(r: &planner::refine::Refinement) {
    println!(
        "  beyond the grid: {} starts refined (pattern search, at most {} evaluations each) in {:.3} s",
        r.grasps.len(),
        r.settings.max_evaluations,
        r.time_s
    );
    println!(
        "  start   grid c  refined c  gain/%  angle/deg   x/mm   y/mm  phi/rad  contact 0 (face, s/mm)  contact 1  evals"
    );
    for g in &r.grasps {
        println!(
            "  {:>5} {:>8.4} {:>10.4} {:>7.3} {:>10.3} {} {:>6}{}{}",
            g.start_rank,
            g.grid_condition_number,
            g.grasp.condition_number,
            100.0 * g.improvement,
            g.grasp.angle_deg,
            pose_and_contacts(&g.grasp, 2),
            g.evaluations,
            if g.converged { "" } else { "  [budget spent]" },
            if g.verified { "" } else { "  [analysis disagrees]" }
        );
    }
    if let Some(b) = r.best_grasp() {
        println!(
            "  best refined grasp, analysed: `dynshape analyze <scenario> --set '{}'`",
            b.grasp.analyze_overrides.join("' --set '")
        );
    }
}

fn fmt_vec(v: &[f64], scale: f64, prec: usize) -> String {
    // Values that round to zero print as 0, not -0.
    let tiny = 0.5 * 10f64.powi(-(prec as i32));
    let parts: Vec<String> =
        v.iter().map(|x| x * scale).map(|x| format!("{:.*}", prec, if x.abs() < tiny { 0.0 } else { x })).collect();
    format!("[{}]", parts.join(", "))
}

fn print_summary(origin: &str, a: &Analysis, elapsed: f64) {
    println!("dynshape {} — analysis of {origin} ({:?})", env!("CARGO_PKG_VERSION"), a.dimension);
    println!("  feasible:            {}", a.feasible);
    for r in &a.reasons {
        println!("    - {} (field `{}`)", r.message, r.field);
    }
    println!(
        "  force closure:       {} ({}, margin {:.4})",
        a.force_closure.force_closure, a.force_closure.method, a.force_closure.margin
    );
    println!("  object position:     {} m", fmt_vec(&a.object_position, 1.0, 4));
    println!("  task point:          {} m", fmt_vec(&a.task_point, 1.0, 4));
    if let Some(q) = &a.joint_angles {
        for (i, qi) in q.iter().enumerate() {
            let deg: Vec<f64> = qi.iter().map(|x| x.to_degrees()).collect();
            println!("  finger {i} angles:     {} rad  ({} deg)", fmt_vec(qi, 1.0, 4), fmt_vec(&deg, 1.0, 1));
        }
    }
    if let Some(t) = &a.joint_torques {
        for (i, ti) in t.iter().enumerate() {
            println!("  finger {i} torques:    {} N m", fmt_vec(ti, 1.0, 4));
        }
    }
    for (i, c) in a.contacts.iter().enumerate() {
        let fr = c
            .friction
            .as_ref()
            .map(|f| {
                format!(
                    "f_n {:.3} N, |f_t| {:.3} N, margin {:.3} N",
                    f.normal_force_n, f.tangential_force_n, f.margin_n
                )
            })
            .unwrap_or_default();
        println!("  contact {i}:           at {} m, {fr}", fmt_vec(&c.position, 1.0, 4));
    }
    match a.condition_number {
        Some(c) => println!("  condition number c:  {c:.4}   (eq. (13), N convention {:?})", a.n_convention),
        None => println!("  condition number c:  undefined (N is rank deficient)"),
    }
    if !a.singular_values.is_empty() {
        println!("  singular values:     {}", fmt_vec(&a.singular_values, 1.0, 6));
        println!("  max singular vector: {}", fmt_vec(&a.max_singular_vector, 1.0, 4));
        println!("  min singular vector: {}", fmt_vec(&a.min_singular_vector, 1.0, 4));
    }
    if let Some(ang) = a.min_vector_to_precision_axis_deg {
        println!("  min vector vs precision axis: {ang:.2} deg");
    }
    if let Some(p) = &a.prediction {
        println!(
            "  predicted scatter after {} ms (variance {} N^2 m^2): white noise held {} ms: std {} mm; one held draw: std {} mm",
            p.horizon_s * 1e3,
            p.variance,
            p.sample_period_s * 1e3,
            fmt_vec(&p.white_noise.principal_std_m, 1e3, 4),
            fmt_vec(&p.held.principal_std_m, 1e3, 3)
        );
    }
    println!("  elapsed:             {elapsed:.3} s");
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

/// Program, origin, overrides and resolved scenario: what every JSON result records.
fn provenance(loaded: &scenario::LoadedScenario, built: &scenario::BuiltScenario) -> Result<serde_json::Value> {
    Ok(json!({
        "program": { "name": "dynshape", "version": env!("CARGO_PKG_VERSION") },
        "scenario_origin": loaded.origin,
        "overrides": loaded.overrides,
        "scenario": serde_json::to_value(&built.resolved)?,
    }))
}

fn write_json(dir: &Path, name: &str, v: &serde_json::Value) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(v)?)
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
) -> Result<Outcome> {
    let start = Instant::now();
    if let Some(r) = runs {
        set.push(format!("disturbance.runs={r}"));
    }
    if let Some(s) = seed {
        set.push(format!("disturbance.seed={s}"));
    }
    let (loaded, built) = load_built(source, &set)?;
    let spec = &built.disturbance();
    let bar = progress_bar(spec.runs, "runs");
    let mc = monte_carlo(&built.model, &built.pose, spec, &built.simulation_options(), &|k| bar.set_position(k as u64))
        .map_err(|e| anyhow::anyhow!("{}: {e}", loaded.origin))?;
    bar.finish_and_clear();
    let mut v = provenance(&loaded, &built)?;
    v["monte_carlo"] = serde_json::to_value(&mc)?;
    if let Some(dir) = out {
        let data = analysis_data(&built.model, &built.pose, &built.analysis_options())
            .map_err(|e| anyhow::anyhow!("{}: {e}", loaded.origin))?;
        let name = &built.resolved.name;
        let g = grasp_figure(&grasp_scene(&built.model, &data, &format!("{name}: grasp")), dir, "grasp")?;
        let s = scatter_figure(
            &scatter_data(&built.model, &data, &mc, &format!("{name}: task-point scatter")),
            dir,
            "scatter",
        )?;
        v["figures"] = json!([g.svg, g.png, s.svg, s.png]);
    }
    v["elapsed_s"] = json!(start.elapsed().as_secs_f64());
    if let Some(dir) = out {
        write_json(dir, "simulate.json", &v)?;
    }
    if as_json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "dynshape {} — Monte Carlo of {} ({} runs, seed {})",
            env!("CARGO_PKG_VERSION"),
            loaded.origin,
            spec.runs,
            spec.seed
        );
        println!(
            "  disturbance: {:?}, variance {} N^2 m^2, horizon {} s, sample period {} s; step {} s",
            spec.kind, spec.variance, spec.horizon_s, spec.sample_period_s, built.resolved.simulation.step_s
        );
        println!(
            "  completed runs: {}, stopped: {}, with friction events: {}",
            mc.completed_runs,
            mc.failed_runs.len(),
            mc.friction_events.len()
        );
        if let Some(s) = &mc.sampled {
            println!("  sampled std along principal axes: {} mm", fmt_vec(&s.principal_std_m, 1e3, 4));
            println!("  major axis vs max singular vector: {:.2} deg", s.major_axis_to_max_singular_vector_deg);
            if let Some(r) = s.spread_ratio {
                println!(
                    "  spread ratio: {r:.3} (c = {})",
                    mc.condition_number.map(|c| format!("{c:.3}")).unwrap_or_default()
                );
            }
        }
        for p in &mc.predictions {
            println!(
                "  linear prediction ({:?}): std {} mm, agrees within sampling error: {}",
                p.stiffness_model,
                fmt_vec(&p.predicted.principal_std_m, 1e3, 4),
                p.agrees
            );
        }
        if let Some(f) = v.get("figures") {
            println!("  figures: {f}");
        }
        println!("  elapsed: {:.2} s", start.elapsed().as_secs_f64());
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
    let bar = progress_bar(xa.values.len() * ya.values.len(), "nodes");
    let nodes = condition_map(&loaded.origin, &loaded.text, set, &xa, &ya, &|k| bar.set_position(k as u64))
        .map_err(anyhow::Error::new)?;
    bar.finish_and_clear();
    let mut v = provenance(&loaded, &built)?;
    v["x_axis"] = serde_json::to_value(&xa)?;
    v["y_axis"] = serde_json::to_value(&ya)?;
    v["nodes"] = serde_json::to_value(&nodes)?;
    if let Some(dir) = out {
        let md = map_data(
            &nodes,
            &xa,
            &ya,
            (&format!("{} [m]", xa.field), &format!("{} [m]", ya.field)),
            1.0,
            &format!("{}: max singular vector and c", built.resolved.name),
        );
        let p = map_figure(&md, dir, "map")?;
        v["figures"] = json!([p.svg, p.png]);
    }
    v["elapsed_s"] = json!(start.elapsed().as_secs_f64());
    if let Some(dir) = out {
        write_json(dir, "map.json", &v)?;
    }
    if as_json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let feasible: Vec<f64> = nodes.iter().filter(|n| n.feasible).filter_map(|n| n.condition_number).collect();
        let (lo, hi) = feasible.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
        println!("dynshape {} — map of {}", env!("CARGO_PKG_VERSION"), loaded.origin);
        println!("  x: {} ({} values), y: {} ({} values)", xa.field, xa.values.len(), ya.field, ya.values.len());
        println!("  feasible nodes: {} of {}; c from {lo:.3} to {hi:.3}", feasible.len(), nodes.len());
        if let Some(f) = v.get("figures") {
            println!("  figures: {f}");
        }
        println!("  elapsed: {:.2} s", start.elapsed().as_secs_f64());
    }
    Ok(Outcome::Done)
}

fn reproduce_cmd(out: &Path) -> Result<Outcome> {
    let start = Instant::now();
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{msg:>20} [{bar:40}] {pos}/{len} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let report = dynshape::reproduce::reproduce(out, &|stage, done, total| {
        bar.set_message(stage.to_string());
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!("dynshape {} — reproduction of the paper's figures in {}", env!("CARGO_PKG_VERSION"), out.display());
    for c in &report.comparison {
        println!("  {:<7} {:<48} paper: {:<40} ours: {}", c.figure, c.quantity, c.paper, c.ours);
    }
    println!("  report: {}, {}", out.join("report.md").display(), out.join("report.json").display());
    println!("  elapsed: {:.1} s", start.elapsed().as_secs_f64());
    Ok(Outcome::Done)
}
