//! `dynshape`: the command-line tool. Glue only: parse arguments, call the library, print.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use dynshape::analysis::{Analysis, analyze};
use dynshape::scenario::{self, ScenarioError, builtin};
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
        /// A scenario TOML file, or the name of a built-in scenario (see `dynshape scenarios`).
        scenario: String,
        /// Override a scenario field, e.g. `--set grasp.contacts.0.point.1=0.015`
        /// (array elements by index; the value is read as TOML). Repeatable.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Print one JSON object on stdout instead of the readable summary.
        #[arg(long)]
        json: bool,
    },
    /// List the built-in scenarios, or print one as TOML.
    Scenarios {
        /// Print this built-in scenario's TOML (a starting point for your own file).
        #[arg(long, value_name = "NAME")]
        show: Option<String>,
    },
}

/// Exit status of a run that completed but found the grasp infeasible.
const EXIT_INFEASIBLE: u8 = 3;

fn main() -> ExitCode {
    match run() {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Infeasible) => ExitCode::from(EXIT_INFEASIBLE),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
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
        Command::Analyze { scenario, set, json } => analyze_cmd(&scenario, &set, json),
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
