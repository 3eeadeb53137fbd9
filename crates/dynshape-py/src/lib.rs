//! `dynshape._native`: the Rust library inside CPython. Glue only, as the CLI: read a scenario
//! (origin, TOML text, overrides), call the library, and hand the result back as the same JSON text
//! the CLI prints (`report::json`); the Python package (`python/dynshape`) decodes it into numpy
//! arrays and typed results.
//!
//! Long calls (simulate, map, plan) run on a worker thread with the GIL released; the calling thread
//! waits for it, forwards its progress to the Python callback (so the callback always runs on the
//! caller's thread) and polls for signals, so that Ctrl-C cancels the computation
//! ([`dynshape::progress::Cancel`]) and raises `KeyboardInterrupt`.
//!
//! One entry point per front-end command; a new planner (the 3-D one) is one more `#[pyfunction]`
//! here calling [`run_interruptible`], and one method in `python/dynshape/__init__.py`.

use std::path::Path;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use dynshape::analysis::{analysis_data, analyze as analyze_grasp};
use dynshape::figures::from_analysis::map_data;
use dynshape::figures::map_figure;
use dynshape::pipeline::{
    PlanRequest, RefineRequest, disturbance_scatter, disturbance_scatter_cancellable, draw_grasp,
};
use dynshape::planner;
use dynshape::progress::{Cancel, Progress, ProgressUpdate};
use dynshape::report::{self, Provenance};
use dynshape::scenario::{self, BuiltScenario, LoadedScenario, ScenarioError, builtin};
use dynshape::simulation::SimulationError;
use dynshape::sweep::{SweepAxis, condition_map_cancellable};
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError};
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

/// The scenario `(origin, text)` with `overrides`, read and built as the CLI reads a file.
fn load_built(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: &[String],
) -> PyResult<(LoadedScenario, BuiltScenario)> {
    let scenario = scenario::parse(origin, text, overrides).map_err(|e| scenario_error(py, &e))?;
    let built = scenario::build(&scenario).map_err(|e| invalid(py, origin, e))?;
    let loaded =
        LoadedScenario { origin: origin.to_string(), scenario, overrides: overrides.to_vec(), text: text.to_string() };
    Ok((loaded, built))
}

fn json_text(v: &serde_json::Value) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(format!("cannot write the result as JSON: {e}")))
}

fn figure_error(e: impl std::fmt::Display) -> PyErr {
    PyOSError::new_err(format!("cannot write the figures: {e}"))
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
                    // Updates from several threads arrive out of order: keep the furthest.
                    if l.as_ref().is_none_or(|(_, done, _)| u.done >= *done) {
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

/// `dynshape analyze --json [--out out]`: the JSON text, and whether the grasp is feasible.
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, out=None))]
fn analyze(py: Python<'_>, origin: &str, text: &str, overrides: Vec<String>, out: Option<&str>) -> PyResult<String> {
    let start = Instant::now();
    let (loaded, built) = load_built(py, origin, text, &overrides)?;
    let options = built.analysis_options();
    let a = py.detach(|| analyze_grasp(&built.model, &built.pose, &options));
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let Some(dir) = out {
        // Only a feasible grasp has a configuration to draw.
        if let Ok(data) = analysis_data(&built.model, &built.pose, &options) {
            let title = format!("{}: grasp", built.resolved.name);
            figures = draw_grasp(&built.model, &data, Path::new(dir), "grasp", &title).map_err(figure_error)?;
        }
    }
    let written = out.map(|_| figures.as_slice());
    let v = report::json::analysis(&Provenance::new(&loaded, &built), &a, elapsed, written)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(dir) = out {
        write_json(Path::new(dir), "analysis.json", &v)?;
    }
    json_text(&v)
}

fn write_json(dir: &Path, name: &str, v: &serde_json::Value) -> PyResult<()> {
    let path = dir.join(name);
    let text = serde_json::to_string_pretty(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&path, text))
        .map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", path.display())))
}

/// `dynshape simulate --json [--out out]`: the JSON text; `None` when the grasp cannot be
/// realised at the starting pose, with the reason as the second element.
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, out=None, progress=None))]
fn simulate(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Option<String>, Option<String>)> {
    let start = Instant::now();
    let (loaded, built) = load_built(py, origin, text, &overrides)?;
    let result =
        run_interruptible(py, progress, |p, cancel| match disturbance_scatter_cancellable(&built, p, cancel) {
            Ok(None) => None,
            Ok(Some(pair)) => Some(Ok(pair)),
            Err(e) => Some(Err(e)),
        })?;
    let pair = match result {
        Ok(pair) => pair,
        Err(SimulationError::Infeasible(why)) => return Ok((None, Some(why.to_string()))),
        Err(SimulationError::Invalid(e)) => return Err(invalid(py, &loaded.origin, e)),
        Err(e) => return Err(PyRuntimeError::new_err(format!("{}: {e}", loaded.origin))),
    };
    let figures = match out {
        Some(dir) => {
            let name = &built.resolved.name;
            let titles = (format!("{name}: grasp"), format!("{name}: task-point scatter"));
            let files = pair.draw(&built.model, Path::new(dir), ("grasp", "scatter"), (&titles.0, &titles.1));
            Some(files.map_err(figure_error)?)
        }
        None => None,
    };
    let elapsed = start.elapsed().as_secs_f64();
    let provenance = Provenance::new(&loaded, &built);
    let v = report::json::simulation(&provenance, &pair.monte_carlo, figures.as_deref(), None, elapsed)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(dir) = out {
        write_json(Path::new(dir), "simulate.json", &v)?;
    }
    Ok((Some(json_text(&v)?), None))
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
    let start = Instant::now();
    let (loaded, built) = load_built(py, origin, text, &overrides)?;
    let xa = SweepAxis::parse(x, x_range, "x_range").map_err(|e| invalid(py, origin, e))?;
    let ya = SweepAxis::parse(y, y_range, "y_range").map_err(|e| invalid(py, origin, e))?;
    let nodes = run_interruptible(py, progress, |p, cancel| {
        condition_map_cancellable(&loaded.origin, &loaded.text, &overrides, &xa, &ya, p, cancel).transpose()
    })?
    .map_err(|e| scenario_error(py, &e))?;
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
            let p = map_figure(&md, Path::new(dir), "map").map_err(figure_error)?;
            Some(vec![p.svg.display().to_string(), p.png.display().to_string()])
        }
        None => None,
    };
    let provenance = Provenance::new(&loaded, &built);
    let v = report::json::map(&provenance, [&xa, &ya], &nodes, figures.as_deref(), start.elapsed().as_secs_f64())
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(dir) = out {
        write_json(Path::new(dir), "map.json", &v)?;
    }
    json_text(&v)
}

/// `dynshape plan --json [--top K] [--paper-literal] [--refine[=N]] [--out out]`, with
/// `refine = (asked, starts)`: `(false, _)` no refinement, `(true, None)` `--refine`, `(true, Some(n))`
/// `--refine=n`.
#[pyfunction]
#[pyo3(signature = (origin, text, overrides, top=None, paper_literal=false, refine=(false, None), out=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn plan(
    py: Python<'_>,
    origin: &str,
    text: &str,
    overrides: Vec<String>,
    top: Option<usize>,
    paper_literal: bool,
    refine: (bool, Option<usize>),
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let start = Instant::now();
    let refine = refine.0.then(|| refine.1.map_or(RefineRequest::Default, RefineRequest::Starts));
    let request = PlanRequest { top, paper_literal, refine };
    let overrides = request.overrides(origin, text, &overrides).map_err(|e| scenario_error(py, &e))?;
    let (loaded, built) = load_built(py, origin, text, &overrides)?;
    // By the scenario's dimension, as the CLI: a spatial scenario (with or without a
    // `motion_plane`) is the 3-D planner's.
    if built.resolved.dimension == dynshape::space::Dimension::Spatial {
        return plan_spatial(py, (origin, text, &overrides), (&loaded, &built), out, progress, start);
    }
    let settings = scenario::plan_settings(&loaded.scenario, &built.model).map_err(|e| invalid(py, origin, e))?;
    let refine_settings = scenario::refine_settings(&loaded.scenario).map_err(|e| invalid(py, origin, e))?;
    let options = built.analysis_options();
    let result = run_interruptible(py, progress, |p, cancel| {
        planner::plan_and_refine_cancellable(&built.model, &settings, &refine_settings, &options, p, cancel).transpose()
    })?
    .map_err(|e| invalid(py, origin, e))?;
    let elapsed = start.elapsed().as_secs_f64();
    let mut figures = Vec::new();
    if let (Some(dir), Some(best)) = (out, result.best()) {
        figures = draw_best_grasp(
            py,
            (origin, text, &overrides),
            &best.grasp.analyze_overrides,
            (&built.resolved.name, "best grasp"),
            dir,
        )?;
    }
    let v = report::json::plan(&Provenance::for_plan(&loaded, &built), &result, elapsed, &figures)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(dir) = out {
        write_json(Path::new(dir), "plan.json", &v)?;
    }
    json_text(&v)
}

/// A plan's best grasp (the scenario with the grasp's `analyze_overrides` after `overrides`),
/// simulated and drawn into `dir` (`best_grasp`, `best_scatter`; in 3-D for a spatial scenario):
/// the figures written.
fn draw_best_grasp(
    py: Python<'_>,
    (origin, text, overrides): (&str, &str, &[String]),
    grasp_overrides: &[String],
    (name, label): (&str, &str),
    dir: &str,
) -> PyResult<Vec<String>> {
    let mut ov = overrides.to_vec();
    ov.extend(grasp_overrides.iter().cloned());
    let (_, b) = load_built(py, origin, text, &ov)?;
    let pair = py
        .detach(|| disturbance_scatter(&b, dynshape::progress::SILENT))
        .map_err(|e| PyRuntimeError::new_err(format!("{origin}: the best grasp: {e}")))?;
    let titles = (
        format!("{name}: {label}"),
        format!("{name}: task point after the disturbance, {} runs", pair.monte_carlo.completed_runs),
    );
    pair.draw(&b.model, Path::new(dir), ("best_grasp", "best_scatter"), (&titles.0, &titles.1)).map_err(figure_error)
}

/// [`plan`] of a spatial scenario: the 3-D planner (`dynshape plan` of `trifinger_peg`), its JSON
/// as the CLI's. A Ctrl-C stops the search and raises `KeyboardInterrupt` (the CLI writes a
/// checkpoint instead; here nothing is written).
fn plan_spatial(
    py: Python<'_>,
    (origin, text, overrides): (&str, &str, &[String]),
    (loaded, built): (&LoadedScenario, &BuiltScenario),
    out: Option<&str>,
    progress: Option<&Bound<'_, PyAny>>,
    start: Instant,
) -> PyResult<String> {
    let result = run_interruptible(py, progress, |p, cancel| {
        match dynshape::pipeline::plan_spatial_scenario_with(built, p, cancel, None) {
            Ok(plan) if plan.interrupted => None,
            other => Some(other),
        }
    })?
    .map_err(|e| invalid(py, origin, e))?;
    let mut figures = Vec::new();
    // The best refined grasp when the refinement beat the grid, as the CLI's `--out`.
    if let (Some(dir), Some((best, refined))) = (out, result.best_overall()) {
        let label = if refined { "best refined grasp" } else { "best grasp" };
        figures = draw_best_grasp(
            py,
            (origin, text, overrides),
            &best.analyze_overrides,
            (&built.resolved.name, label),
            dir,
        )?;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let v = report::json::spatial_plan(&Provenance::for_plan(loaded, built), &result, elapsed, &figures)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    if let Some(dir) = out {
        write_json(Path::new(dir), "plan.json", &v)?;
    }
    json_text(&v)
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
    m.add_function(wrap_pyfunction!(json_to_toml, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(condition_map, m)?)?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(_sleep_steps, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
