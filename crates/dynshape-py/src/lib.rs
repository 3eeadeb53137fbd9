//! `dynshape._native`: the Rust library inside CPython. Glue only, as the CLI: read a scenario
//! (origin, TOML text, overrides), call the command of `dynshape::pipeline`, and hand the result back
//! as the same JSON text the CLI prints; the Python package (`python/dynshape`) decodes it into numpy
//! arrays and typed results.
//!
//! Long calls (simulate, map, plan) run on a worker thread with the GIL released; the calling thread
//! waits for it, forwards its progress to the Python callback (so the callback always runs on the
//! caller's thread) and polls for signals, so that Ctrl-C cancels the computation
//! ([`dynshape::progress::Cancel`]) and raises `KeyboardInterrupt`.
//!
//! One entry point per command of [`dynshape::pipeline`], which makes every decision (the planner
//! by the scenario's dimension, the work-budget checks, the figures, the JSON); here the arguments
//! become its request and its result the JSON text.

use std::path::PathBuf;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use dynshape::pipeline::{self, CommandError, CommandResult, Hooks, Input, Outcome, RefineRequest, Simulation, Source};
use dynshape::progress::{Cancel, Progress, ProgressUpdate};
use dynshape::report;
use dynshape::scenario::{self, ScenarioError, builtin};
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// How often the waiting thread looks for Ctrl-C and forwards progress, s.
const POLL_PERIOD: Duration = Duration::from_millis(50);

/// The Python `dynshape.ScenarioError` (a `ValueError`) for `e`: its text is the CLI's error text
/// (origin, field, what, fix), and it carries `origin`, `field`, `problem` and `fix`.
fn scenario_error(py: Python<'_>, e: &ScenarioError) -> PyErr {
    let made = py
        .import("dynshape._errors")
        .and_then(|m| m.getattr("ScenarioError"))
        .and_then(|cls| cls.call1((e.to_string(), e.origin(), e.field(), e.message(), e.fix())));
    match made {
        Ok(value) => PyErr::from_value(value),
        Err(import_failed) => import_failed,
    }
}

/// A `ScenarioError` for a library error of the scenario `origin`.
fn invalid(py: Python<'_>, origin: &str, e: dynshape::Error) -> PyErr {
    scenario_error(py, &ScenarioError::from_error(origin, e))
}

/// Run `work` on a worker thread with the GIL released; forward its progress to `callback`
/// (called as `callback(stage, done, total)` on this thread), and cancel it on Ctrl-C or when the
/// callback raises. `Ok(None)` from `work` means it saw the cancellation.
fn run_interruptible<T: Send>(
    py: Python<'_>,
    callback: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(Progress<'_>, &Cancel) -> Option<T> + Send,
) -> PyResult<T> {
    let cancel = Cancel::new();
    let latest: Mutex<Option<(String, u64, u64)>> = Mutex::new(None);
    let take_latest = || latest.lock().map(|mut l| l.take()).unwrap_or(None);
    // Set by the worker when it is done; the waiting thread sleeps on it between polls.
    let finished = (Mutex::new(false), Condvar::new());
    let wait_finished = || {
        let (flag, cv) = &finished;
        match flag.lock() {
            Ok(guard) => cv.wait_timeout_while(guard, POLL_PERIOD, |done| !*done).map(|(g, _)| *g).unwrap_or(true),
            Err(_) => true,
        }
    };
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let progress = |u: ProgressUpdate<'_>| {
                if let Ok(mut l) = latest.lock() {
                    // Updates from several threads arrive out of order: keep the furthest of a
                    // stage; a new stage (the refinement after the search) starts again from 0.
                    if l.as_ref().is_none_or(|(stage, done, _)| stage != u.stage || u.done >= *done) {
                        *l = Some((u.stage.to_string(), u.done, u.total));
                    }
                }
            };
            let out = work(&progress, &cancel);
            let (flag, cv) = &finished;
            if let Ok(mut done) = flag.lock() {
                *done = true;
            }
            cv.notify_all();
            out
        });
        let mut interrupted: Option<PyErr> = None;
        loop {
            let finished = py.detach(wait_finished);
            if let (Some(cb), Some((stage, done, total))) = (callback, take_latest())
                && interrupted.is_none()
                && let Err(e) = cb.call1((stage, done, total))
            {
                interrupted = Some(e);
            }
            if interrupted.is_none()
                && let Err(e) = py.check_signals()
            {
                interrupted = Some(e);
            }
            // `is_finished` also ends the wait when the worker panicked (before setting the flag).
            if finished || interrupted.is_some() || worker.is_finished() {
                break;
            }
        }
        if interrupted.is_some() {
            cancel.cancel();
        }
        let out = py.detach(|| worker.join());
        match (interrupted, out) {
            (Some(e), _) => Err(e),
            (None, Err(_)) => Err(PyRuntimeError::new_err("the computation panicked (a bug: please report it)")),
            (None, Ok(None)) => Err(PyKeyboardInterrupt::new_err("cancelled")),
            (None, Ok(Some(v))) => Ok(v),
        }
    })
}

/// The names of the built-in scenarios.
#[pyfunction]
fn builtins() -> Vec<String> {
    builtin::names().iter().map(|n| n.to_string()).collect()
}

/// `(origin, text)` of a built-in scenario or a scenario file, as the CLI reads `source`.
#[pyfunction]
fn read_source(py: Python<'_>, source: &str, builtin_only: bool) -> PyResult<(String, String)> {
    if builtin_only && builtin::get(source).is_none() {
        return Err(scenario_error(py, &ScenarioError::NotFound { origin: source.to_string() }));
    }
    scenario::read(source).map_err(|e| scenario_error(py, &e))
}

/// The scenario `(origin, text)` with `overrides` and every default filled in, as JSON text;
/// raises `ScenarioError` for malformed TOML, a bad override or a field outside the schema.
#[pyfunction]
fn resolve(py: Python<'_>, origin: &str, text: &str, overrides: Vec<String>) -> PyResult<String> {
    let scenario = scenario::parse(origin, text, &overrides).map_err(|e| scenario_error(py, &e))?;
    serde_json::to_string(&scenario).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Build the scenario `(origin, text)` with `overrides` as a command would (the files it names
/// read, every value checked), with the GIL released and Ctrl-C honoured; raises
/// `ScenarioError` naming the field.
#[pyfunction]
fn check(py: Python<'_>, origin: &str, text: &str, overrides: Vec<String>) -> PyResult<()> {
    let built = run_interruptible(py, None, |_, _| Some(pipeline::load_text(origin, text, &overrides).map(|_| ())))?;
    built.map_err(|e| scenario_error(py, &e))
}

/// TOML text of a scenario given as JSON text (a Python dict, `json.dumps`d).
#[pyfunction]
fn json_to_toml(py: Python<'_>, origin: &str, json: &str) -> PyResult<String> {
    let not_a_table = |why: String| {
        let e =
            dynshape::Error::invalid("(scenario)", why, "give a dict of the scenario's tables, as to_dict() returns");
        invalid(py, origin, e)
    };
    let value: toml::Value = serde_json::from_str(json).map_err(|e| not_a_table(e.to_string()))?;
    let toml::Value::Table(table) = value else {
        return Err(not_a_table("a scenario is a table (a dict), not a single value".into()));
    };
    toml::to_string(&table).map_err(|e| not_a_table(e.to_string()))
}

/// The Python exception of a command's error: `ScenarioError` for a bad scenario, field or
/// request, `OSError` for a file that cannot be written, `ValueError` for a request the command
/// refuses (a `budget` for a planar scenario), `RuntimeError` for anything else.
fn command_error(py: Python<'_>, e: CommandError) -> PyErr {
    match e {
        CommandError::Scenario(e) => scenario_error(py, &e),
        CommandError::Figure(e) => PyOSError::new_err(format!("cannot write the figures: {e}")),
        e @ CommandError::Io { .. } => PyOSError::new_err(pipeline::error_text(&e)),
        e @ CommandError::Refused(_) => PyValueError::new_err(pipeline::error_text(&e)),
        e => PyRuntimeError::new_err(pipeline::error_text(&e)),
    }
}

/// The scenario `(origin, text)` with `overrides`, as a command's input.
fn input(origin: &str, text: &str, overrides: Vec<String>) -> Input {
    Input { source: Source::Text { origin: origin.into(), text: text.into() }, overrides }
}

/// Run `command` with the GIL released ([`run_interruptible`]): its JSON text, or `None` for an
/// infeasible outcome without JSON.
fn run_command<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    command: impl FnOnce(Hooks<'_>) -> Result<CommandResult<T>, CommandError> + Send,
) -> PyResult<CommandResult<T>> {
    run_interruptible(py, progress, |p, cancel| match command(Hooks { progress: p, cancel, note: &|_: &str| {} }) {
        Ok(done) if done.outcome == Outcome::Interrupted => None,
        other => Some(other),
    })?
    .map_err(|e| command_error(py, e))
}

/// The JSON text of a command's result.
fn json_of<T>(done: &CommandResult<T>) -> PyResult<String> {
    let v = done.json.as_ref().ok_or_else(|| PyRuntimeError::new_err("the command made no JSON (a bug)"))?;
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(format!("cannot write the result as JSON: {e}")))
}

/// `dynshape analyze --json [--out out]`: the JSON text.
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, out=None))]
fn analyze(py: Python<'_>, origin: &str, text: &str, overrides: Vec<String>, out: Option<&str>) -> PyResult<String> {
    let request =
        pipeline::AnalyzeRequest { input: input(origin, text, overrides), json: true, out: out.map(PathBuf::from) };
    json_of(&run_command(py, None, |_| pipeline::analyze(&request))?)
}

/// `dynshape simulate --json [--out out] [--write-runs write_runs]`: the JSON text; `None` when
/// the grasp is infeasible, with the reasons as the second element.
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, out=None, progress=None, write_runs=None))]
#[allow(clippy::too_many_arguments)]
fn simulate(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
    write_runs: Option<&str>,
) -> PyResult<(Option<String>, Option<String>)> {
    let input = input(origin, text, overrides);
    let request = pipeline::SimulateRequest {
        input,
        runs: None,
        seed: None,
        json: false,
        out: out.map(PathBuf::from),
        write_runs: write_runs.map(PathBuf::from),
    };
    let done = run_command(py, progress, |hooks| pipeline::simulate(&request, hooks))?;
    match &done.value {
        Simulation::Infeasible(reasons) => {
            let why: Vec<&str> = reasons.iter().map(|r| r.message.as_str()).collect();
            Ok((None, Some(why.join("; "))))
        }
        _ => Ok((Some(json_of(&done)?), None)),
    }
}

/// `dynshape robustness --json [--draws draws] [--seed seed] [--out out]`: the JSON text (also
/// when the nominal grasp is infeasible: its draws are reported).
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, draws=None, seed=None, out=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn robustness(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    draws: Option<usize>,
    seed: Option<u64>,
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let request = pipeline::RobustnessRequest {
        input: input(origin, text, overrides),
        draws,
        seed,
        json: true,
        out: out.map(PathBuf::from),
    };
    json_of(&run_command(py, progress, |hooks| pipeline::robustness(&request, hooks))?)
}

/// `dynshape map --json [--out out]`: the map of two scenario fields `x`, `y` over `x_range`,
/// `y_range` (`start:stop:step`, the fields' units).
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, x, x_range, y, y_range, out=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn condition_map(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    x: &str,
    x_range: &str,
    y: &str,
    y_range: &str,
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let axis = |field: &str, range: &str, flag: &str| pipeline::AxisRequest {
        field: Some(field.into()),
        range: range.into(),
        flag: flag.into(),
    };
    let axes = [axis(x, x_range, "x_range"), axis(y, y_range, "y_range")];
    let request = pipeline::MapRequest { input: input(origin, text, overrides), axes, out: out.map(PathBuf::from) };
    json_of(&run_command(py, progress, |hooks| pipeline::map(&request, hooks))?)
}

/// `dynshape plan --json [--top K] [--paper-literal] [--refine[=N]] [--budget B] [--out out]`,
/// with `refine = (asked, starts)`: `(false, _)` no refinement flag, `(true, None)` `--refine`,
/// `(true, Some(n))` `--refine=n`; `budget` as `--budget` takes it (`5s` or `20000`). A Ctrl-C
/// stops the search and raises `KeyboardInterrupt` (nothing is written).
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, top=None, paper_literal=false, refine=(false, None), budget=None, out=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn plan(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    top: Option<usize>,
    paper_literal: bool,
    refine: (bool, Option<usize>),
    budget: Option<&str>,
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let refine = refine.0.then(|| refine.1.map_or(RefineRequest::Default, RefineRequest::Starts));
    let budget = budget.map(pipeline::PlanBudget::parse).transpose().map_err(|e| command_error(py, e))?;
    let request = pipeline::PlanRequest {
        input: input(origin, text, overrides),
        flags: pipeline::PlanFlags { top, paper_literal, refine },
        budget,
        json: true,
        out: out.map(PathBuf::from),
        checkpoint: None,
        resume: None,
        keep_interrupted: false,
    };
    json_of(&run_command(py, progress, |hooks| pipeline::plan(&request, hooks))?)
}

/// `dynshape plan --shard index/count`, with the arguments of [`plan`]: the shard file's JSON
/// text (as the CLI writes `shard-I-of-N.json`; its timings are this run's), searched with the
/// GIL released; a Ctrl-C stops the search and raises `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, index, count, top=None, paper_literal=false, refine=(false, None), budget=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn plan_shard(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    index: u64,
    count: u64,
    top: Option<usize>,
    paper_literal: bool,
    refine: (bool, Option<usize>),
    budget: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let part = dynshape::planner::part::Part::new(index, count).map_err(|e| invalid(py, origin, e))?;
    let refine = refine.0.then(|| refine.1.map_or(RefineRequest::Default, RefineRequest::Starts));
    let budget = budget.map(pipeline::PlanBudget::parse).transpose().map_err(|e| command_error(py, e))?;
    let request = pipeline::ShardRequest {
        input: input(origin, text, overrides),
        flags: pipeline::PlanFlags { top, paper_literal, refine },
        budget,
        part,
        out: None,
        json: false,
    };
    let done = run_command(py, progress, |hooks| pipeline::plan_shard(&request, hooks))?;
    let file = done.value.ok_or_else(|| PyKeyboardInterrupt::new_err("cancelled"))?;
    file.to_json().map_err(|e| command_error(py, e))
}

/// `dynshape merge SHARD... --json` of shard files given as their JSON texts (any order): the
/// plan's JSON text, as [`plan`] returns it; the merge (with its stage 4 and refinement) runs with
/// the GIL released. A shard of another search, a shard given twice or a missing one raises
/// `ValueError` naming it (`shard k`, its position in `shards`).
#[pyfunction]
fn merge_shards(py: Python<'_>, shards: Vec<String>) -> PyResult<String> {
    let done = run_interruptible(py, None, |_, _| {
        let read = shards
            .iter()
            .enumerate()
            .map(|(k, text)| {
                let name = format!("shard {k}");
                pipeline::ShardFile::from_json(&name, text).map(|file| (name, file))
            })
            .collect::<Result<Vec<_>, CommandError>>();
        Some(read.and_then(|files| pipeline::merge_shards(&files, true, None)))
    })?;
    json_of(&done.map_err(|e| command_error(py, e))?)
}

/// Rows of `m`, as JSON.
fn rows(m: &nalgebra::DMatrix<f64>) -> serde_json::Value {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect::<Vec<f64>>()).collect::<Vec<_>>().into()
}

/// The matrices behind `dynshape analyze` at the scenario's grasp, as the library computes them
/// ([`dynshape::analysis::analysis_data`]), as JSON text: the linear model of eqs. (9)-(11) in its
/// reduced state `[dx_O; dxdot_O]` (`A`, `B`, `C`, and `P`, `B_x`, `K`, `G`), `N` of eq. (12)
/// without its zero blocks and its convention, eq. (7)'s `M_H`, `M_O`, `M_sys`, the restricted
/// contact Jacobian `J`, the grasp matrix `W` and the internal-force basis `E`, the joint angles
/// stacked and the object pose. `None` (with the reason) when the grasp cannot be placed.
#[pyfunction]
fn matrices(py: Python<'_>, origin: &str, text: &str, overrides: Vec<String>) -> PyResult<(Option<String>, String)> {
    let done = run_interruptible(py, None, |_, _| {
        Some(pipeline::load_text(origin, text, &overrides).map(|(_, built)| {
            let data = dynshape::analysis::analysis_data(&built.model, &built.pose, &built.analysis_options());
            (built, data)
        }))
    })?;
    let (built, data) = done.map_err(|e| scenario_error(py, &e))?;
    let data = match data {
        Ok(d) => d,
        Err(why) => return Ok((None, why.to_string())),
    };
    let lin = &data.linear;
    // The reduced state [dx; dxdot] (n_x = rows of B_x): A = [[0, I], [-K, 0]], B = [0; B_x], C = [P, 0].
    let nx = lin.input_map.nrows();
    let nq = lin.input_map.ncols();
    let mut a = nalgebra::DMatrix::zeros(2 * nx, 2 * nx);
    a.view_mut((0, nx), (nx, nx)).fill_with_identity();
    a.view_mut((nx, 0), (nx, nx)).copy_from(&(-&lin.stiffness));
    let mut b = nalgebra::DMatrix::zeros(2 * nx, nq);
    b.view_mut((nx, 0), (nx, nq)).copy_from(&lin.input_map);
    let mut c = nalgebra::DMatrix::zeros(lin.output_map.nrows(), 2 * nx);
    c.view_mut((0, 0), (lin.output_map.nrows(), nx)).copy_from(&lin.output_map);
    let n = &data.controllability;
    let cfg = &data.config;
    let v = serde_json::json!({
        "output_controllability": rows(&n.matrix),
        "blocks": n.matrix.ncols().checked_div(nq).unwrap_or(0),
        "convention": n.convention,
        "stiffness_is_zero": n.stiffness_is_zero,
        "stiffness_model": lin.stiffness_model,
        "singular_values": n.singular_values,
        "a": rows(&a),
        "b": rows(&b),
        "c": rows(&c),
        "output_map": rows(&lin.output_map),
        "input_map": rows(&lin.input_map),
        "stiffness": rows(&lin.stiffness),
        "gravity_stiffness": rows(&lin.gravity_stiffness),
        "mass_system_inverse": rows(&lin.mass_system_inverse),
        "mass_system": rows(&data.system.mass_system),
        "hand_mass_matrix": rows(&data.system.mass_hand),
        "object_mass_matrix": rows(&data.system.mass_object),
        "jacobian": rows(&cfg.jacobian),
        "grasp_matrix": rows(&cfg.grasp_matrix),
        "internal_force_basis": rows(&cfg.internal.basis),
        "internal_force_basis_kind": cfg.internal.kind,
        "internal_force": data.equilibrium.internal_force.iter().copied().collect::<Vec<f64>>(),
        "joint_torques": data.equilibrium.joint_torques.iter().copied().collect::<Vec<f64>>(),
        "q": cfg.q.iter().copied().collect::<Vec<f64>>(),
        "joint_names": built.model.hand.fingers.iter().flat_map(|f| f.links.iter().map(|l| l.name.clone())).collect::<Vec<_>>(),
        "object_position": cfg.pose.position.iter().copied().collect::<Vec<f64>>(),
        "object_rotation": (0..3).map(|i| (0..3).map(|j| cfg.pose.rotation[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string(&v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((Some(text), String::new()))
}

/// Test hook of the interruption machinery: sleeps `seconds` in steps of 10 ms on the worker
/// thread, reporting each step as progress, and returns the steps done (raises `KeyboardInterrupt`
/// when interrupted).
#[pyfunction]
fn _sleep_steps(py: Python<'_>, seconds: f64, progress: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
    let steps = (seconds / 0.01).ceil().max(0.0) as u64;
    run_interruptible(py, progress, |p, cancel| {
        for k in 0..steps {
            if cancel.is_cancelled() {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
            p(ProgressUpdate { stage: "sleep", done: k + 1, total: steps });
        }
        Some(steps)
    })
}

/// `dynshape scenarios --export NAME DIR`: the built-in scenario `name` written into `dir` with
/// its data files and their licences; returns `(scenario file, every file written)`.
#[pyfunction]
fn export_builtin(py: Python<'_>, name: &str, dir: &str) -> PyResult<(String, Vec<String>)> {
    let done = pipeline::export_scenario(name, std::path::Path::new(dir)).map_err(|e| command_error(py, e))?;
    let text = |p: &std::path::Path| p.display().to_string();
    Ok((text(&done.scenario), done.files.iter().map(|p| text(p)).collect()))
}

/// The version of the Rust library.
#[pyfunction]
fn version() -> &'static str {
    report::PROGRAM.version
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(builtins, m)?)?;
    m.add_function(wrap_pyfunction!(read_source, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(json_to_toml, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(condition_map, m)?)?;
    m.add_function(wrap_pyfunction!(robustness, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(plan_shard, m)?)?;
    m.add_function(wrap_pyfunction!(merge_shards, m)?)?;
    m.add_function(wrap_pyfunction!(matrices, m)?)?;
    m.add_function(wrap_pyfunction!(_sleep_steps, m)?)?;
    m.add_function(wrap_pyfunction!(export_builtin, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
