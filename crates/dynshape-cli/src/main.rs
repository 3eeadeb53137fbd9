//! `dynshape`: the command-line tool. Glue only: map the arguments to a request of
//! `dynshape::pipeline`, draw its progress, print its result, exit with its outcome's status.

// Every stdout write goes through `emit` (a closed pipe is a quiet exit, not the panic of
// `print!`) and every stderr line through `note`.
#![deny(clippy::print_stdout, clippy::print_stderr)]

mod args;

use std::process::ExitCode;

use anyhow::{Context, Result};
use args::{Cli, Command, PlanArgs};
use clap::Parser;
use dynshape::pipeline::{self as pipe, CommandResult, Hooks, Outcome};
use dynshape::planner::part::Part;
use dynshape::progress::{Cancel, ProgressUpdate};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Set by the first Ctrl-C of a plan; the search checks it between poses (3-D: batches of poses).
static INTERRUPT: Cancel = Cancel::new();

/// Exit status when stdout was closed before the output was written (`dynshape ... | head -1`):
/// 128 + SIGPIPE, the status a shell reports for a program the signal stopped; no message.
const EXIT_STDOUT_CLOSED: u8 = 141;

/// Exit status of a result that holds a NaN or an infinity (a bug of the library; nothing is
/// written): `EX_SOFTWARE` of sysexits.h.
const EXIT_INTERNAL_ERROR: u8 = 70;

fn main() -> ExitCode {
    match run() {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Infeasible) => ExitCode::from(pipe::EXIT_INFEASIBLE),
        Ok(Outcome::Interrupted) => ExitCode::from(pipe::EXIT_INTERRUPTED),
        Err(e) if e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) => {
            ExitCode::from(EXIT_STDOUT_CLOSED)
        }
        Err(e) if pipe::is_non_finite(e.as_ref()) => {
            note(&format!("error: {e}"));
            ExitCode::from(EXIT_INTERNAL_ERROR)
        }
        Err(e) => {
            note(&format!("error: {}", pipe::error_text(e.as_ref())));
            ExitCode::from(2)
        }
    }
}

fn run() -> Result<Outcome> {
    let command = Cli::parse().command;
    let (plan, quiet) = match &command {
        Command::Plan(a) => (true, a.quiet),
        _ => (false, false),
    };
    let template = match plan {
        true => "{spinner} {msg} {pos}/{len} {prefix} [{elapsed_precise}] {wide_bar} Ctrl-C: stop, write a checkpoint",
        false => "{msg:>20} [{bar:40}] {pos}/{len} {prefix} ({elapsed}, eta {eta})",
    };
    let bar = ProgressBar::with_draw_target(
        None,
        if quiet { ProgressDrawTarget::hidden() } else { ProgressDrawTarget::stderr() },
    );
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("=> "),
    );
    let progress = |u: ProgressUpdate<'_>| {
        bar.set_message(u.stage.to_string());
        bar.set_prefix(dynshape::progress::unit(u.stage));
        bar.set_length(u.total);
        bar.set_position(u.done);
    };
    // Without a terminal the bar is not drawn: the notes said while a plan runs say the same.
    let say = !quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let hooks = Hooks {
        progress: &progress,
        cancel: &INTERRUPT,
        note: &|s: &str| {
            if say {
                note(s)
            }
        },
    };
    match command {
        Command::Analyze { input, json, out } => {
            let request = pipe::AnalyzeRequest { input: input.input(), json, out };
            print(pipe::analyze(&request)?, json, &bar)
        }
        Command::Simulate { input, runs, seed, json, out, write_runs } => {
            let request = pipe::SimulateRequest { input: input.input(), runs, seed, json, out, write_runs };
            print(pipe::simulate(&request, hooks)?, json, &bar)
        }
        Command::Robustness { input, draws, seed, json, out } => {
            let request = pipe::RobustnessRequest { input: input.input(), draws, seed, json, out };
            print(pipe::robustness(&request, hooks)?, json, &bar)
        }
        Command::Map { input, x, x_range, y, y_range, json, out } => {
            let axis = |field, range, flag: &str| pipe::AxisRequest { field, range, flag: flag.into() };
            let axes = [axis(x, x_range, "--x-range"), axis(y, y_range, "--y-range")];
            let request = pipe::MapRequest { input: input.input(), axes, out };
            print(pipe::map(&request, hooks)?, json, &bar)
        }
        Command::Reproduce { out } => print(pipe::reproduce(&out, hooks)?, false, &bar),
        Command::Plan(args) => {
            let PlanArgs { input, search, json, quiet: _, out, checkpoint, resume, shard } = args;
            let (flags, budget) = search.flags()?;
            if let Some(part) = shard {
                let part = Part::parse(&part)?;
                let out = Some(out.unwrap_or_else(|| ".".into()));
                let request = pipe::ShardRequest { input: input.input(), flags, budget, part, out, json };
                return print(pipe::plan_shard(&request, hooks)?, json, &bar);
            }
            let request = pipe::PlanRequest {
                input: input.input(),
                flags,
                budget,
                json,
                out,
                checkpoint,
                resume,
                keep_interrupted: true,
            };
            // A Ctrl-C (SIGINT) stops the search instead of the process; a second one exits at once.
            ctrlc::set_handler(|| {
                if INTERRUPT.is_cancelled() {
                    std::process::exit(i32::from(pipe::EXIT_INTERRUPTED));
                }
                INTERRUPT.cancel();
            })
            .context("cannot install the Ctrl-C handler")?;
            print(pipe::plan(&request, hooks)?, json, &bar)
        }
        Command::Merge { shards, json, out } => {
            print(pipe::merge(&pipe::MergeRequest { shards, json, out })?, json, &bar)
        }
        Command::PlanBatch { scenarios, meshes, template, set, search, out } => {
            let objects = match (meshes, template) {
                (Some(dir), Some(template)) => pipe::BatchObjects::Meshes { template, dir },
                _ => pipe::BatchObjects::Scenarios(scenarios),
            };
            let (flags, budget) = search.flags()?;
            let request = pipe::BatchRequest { objects, overrides: set, flags, budget, out };
            print(pipe::plan_batch(&request, hooks)?, false, &bar)
        }
        Command::Scenarios { show, export } => {
            let text = pipe::scenarios(show.as_deref(), export.as_deref().map(|e| (&e[0][..], e[1].as_ref())))?;
            emit(&text).map(|()| Outcome::Done)
        }
    }
}

/// Print a command's result: the JSON with `--json`, else the summary, then the notes on stderr.
fn print<T>(done: CommandResult<T>, json: bool, bar: &ProgressBar) -> Result<Outcome> {
    bar.finish_and_clear();
    match (&done.json, json) {
        (Some(v), true) => emit(&format!("{}\n", serde_json::to_string_pretty(v)?))?,
        (_, false) => emit(&done.summary)?,
        (None, true) => {}
    }
    for n in &done.notes {
        note(n);
    }
    Ok(done.outcome)
}

/// Write `text` to stdout. A closed pipe gives its bare `BrokenPipe` error (a quiet exit), any
/// other failure an error that says so; never the panic of `print!`.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(e.into()),
        Err(e) => Err(anyhow::Error::new(e).context("cannot write to stdout")),
    }
}

/// A line on stderr; a closed stderr is ignored (there is nowhere left to say anything).
fn note(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}
