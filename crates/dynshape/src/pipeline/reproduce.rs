//! Regenerate the paper's figures that the project can make, with a report that sets our numbers
//! beside the paper's: Figs. 3 and 4 (the hexagon grasps, their singular vectors and disturbance
//! scatters), Fig. 5 (the map of max singular vectors over the contact heights) and Figs. 7-10
//! (the planner's best grasps for the pegs and the L-shaped object, and their scatters).

use std::fmt::{self, Display, Formatter};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::command::{CommandResult, Hooks, Outcome};
use super::scatter::{DisturbanceScatter, disturbance_scatter};
use crate::figures::FigureError;
use crate::figures::from_analysis::map_data;
use crate::figures::map_figure;
use crate::planner::planar as planner;
use crate::progress::{Progress, relabel};
use crate::scenario::{self, ScenarioError, builtin};
use crate::simulation::SimulationError;
use crate::simulation::monte_carlo::MonteCarlo;
use crate::sweep::{SweepAxis, condition_map};

/// What can stop a reproduction.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReproduceError {
    /// A built-in scenario did not load (a bug: the built-ins are tested).
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// The simulation could not run.
    #[error("simulation: {0}")]
    Simulation(#[from] SimulationError),
    /// The grasp of a paper configuration is infeasible.
    #[error("the paper configuration {0} is infeasible: {1}")]
    Infeasible(String, crate::error::Infeasibility),
    /// A figure could not be drawn or written.
    #[error("figure: {0}")]
    Figure(#[from] FigureError),
    /// The report holds a NaN or an infinity (a bug: nothing is written; the CLI's exit 70).
    #[error("{0}")]
    NonFinite(#[from] crate::report::NonFiniteOutput),
    /// The report could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// One row of the comparison with the paper.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The paper's figure.
    pub figure: String,
    /// What is compared.
    pub quantity: String,
    /// The paper's value (as stated or read off the figure).
    pub paper: String,
    /// Ours.
    pub ours: String,
    /// Where and why we differ.
    pub note: String,
}

/// One of the paper's hexagon configurations, analysed and simulated.
#[derive(Debug, Clone, Serialize)]
pub struct ConfigurationResult {
    /// The paper's figure.
    pub figure: String,
    /// Contact heights above the centre of mass, m.
    pub yc_m: [f64; 2],
    /// The paper's condition number.
    pub paper_condition_number: f64,
    /// Ours.
    pub condition_number: Option<f64>,
    /// Singular values of N, descending.
    pub singular_values: Vec<f64>,
    /// Max and min singular vectors, hand frame.
    pub max_singular_vector: Vec<f64>,
    /// Min singular vector, hand frame.
    pub min_singular_vector: Vec<f64>,
    /// The Monte Carlo scatter and its comparison with the linear predictions.
    pub monte_carlo: MonteCarlo,
    /// Figures written.
    pub figures: Vec<String>,
}

/// Whether `h` is the mirror image of `g` about the hand's y axis (for an object symmetric about
/// its own y axis): pose `(-x, y, -phi)`, finger 0 on the mirror of `g`'s finger-1 contact and
/// finger 1 on the mirror of its finger-0 contact (object frame), to 1e-9 m and rad.
fn is_mirror_image(g: &planner::GraspSolution, h: &planner::GraspSolution) -> bool {
    let (p, q) = (&g.object_pose, &h.object_pose);
    let mirrored = |a: &[f64], b: &[f64]| (a[0] + b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9;
    (p.x + q.x).abs() < 1e-9
        && (p.y - q.y).abs() < 1e-9
        && (p.phi + q.phi).abs() < 1e-9
        && mirrored(&g.contacts[1].point_object, &h.contacts[0].point_object)
        && mirrored(&g.contacts[0].point_object, &h.contacts[1].point_object)
}

/// One of the paper's planning examples (Figs. 7-10): the planner's best grasp, drawn and
/// simulated.
#[derive(Debug, Clone, Serialize)]
pub struct PlanningResult {
    /// The paper's figure.
    pub figure: String,
    /// The built-in scenario.
    pub scenario: String,
    /// What the paper reports for it.
    pub paper: String,
    /// Candidates left after every stage.
    pub counts: crate::planner::planar::StageCounts,
    /// The best grasp (none if no candidate passed every stage).
    pub best: Option<crate::planner::planar::PlannedGrasp>,
    /// Whether the best grasp is its own mirror image about the hand's y axis: pose `x = 0`,
    /// `phi = 0`, and the two contacts mirror images of each other (Fig. 7's symmetric optimum).
    pub best_is_symmetric: bool,
    /// Whether the best grasp, when not symmetric, has its mirror twin (pose x and phi negated,
    /// contacts mirrored and swapped between the fingers) with equal c in the top K.
    pub mirror_twin_in_top: bool,
    /// Sampled std of the task point along the task frame's x axis (needs precision) and y axis, m.
    pub sampled_std_task_xy_m: Option<[f64; 2]>,
    /// The Monte Carlo scatter of the best grasp.
    pub monte_carlo: Option<MonteCarlo>,
    /// Figures written.
    pub figures: Vec<String>,
}

/// The whole reproduction.
#[derive(Debug, Clone, Serialize)]
pub struct ReproduceReport {
    /// Program name and version.
    pub program: String,
    /// The built-in scenario used, resolved.
    pub scenario: scenario::Scenario,
    /// Figs. 3 and 4.
    pub configurations: Vec<ConfigurationResult>,
    /// Fig. 5: nodes of the map.
    pub map: Vec<crate::sweep::MapNode>,
    /// Fig. 5: the two axes, x then y.
    pub map_axes: Vec<SweepAxis>,
    /// Figs. 7-10: the planner's examples.
    pub planning: Vec<PlanningResult>,
    /// The comparison rows.
    pub comparison: Vec<Comparison>,
    /// Every figure written.
    pub figures: Vec<String>,
}

/// What one of the paper's figures shows, and what the paper reports for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FigureContent {
    /// A grasp of the hexagon (a) and the disturbance scatter of its task point (b) (Figs. 3, 4),
    /// at the paper's contact heights.
    HexagonGrasp {
        /// Contact heights `yc1`, `yc2` above the object's centre of mass, m.
        contact_heights_m: [f64; 2],
        /// The condition number the paper states.
        paper_condition_number: f64,
    },
    /// The map of the max singular vector and `c` over two scenario fields (Fig. 5).
    ConditionMap {
        /// The field on the x axis and its range `start:stop:step`.
        x: (&'static str, &'static str),
        /// The field on the y axis and its range.
        y: (&'static str, &'static str),
        /// The paper's grid.
        paper_grid: &'static str,
    },
    /// The planner's best grasp (a) and its disturbance scatter (b) (Figs. 7-10).
    PlannedGrasp {
        /// What the paper reports of the optimum.
        paper: &'static str,
    },
}

/// One of the paper's figures that the project regenerates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperFigure {
    /// The figure's number in the paper.
    pub number: u8,
    /// The built-in scenario it is computed on.
    pub scenario: &'static str,
    /// What it draws.
    pub content: FigureContent,
}

impl PaperFigure {
    /// `"Fig. <number>"`, as the report names it.
    pub fn id(&self) -> String {
        format!("Fig. {}", self.number)
    }
}

/// Every figure [`reproduce`] makes, in the order of the report.
pub const PAPER_FIGURES: [PaperFigure; 7] = {
    const fn hexagon(number: u8, contact_heights_m: [f64; 2], paper_condition_number: f64) -> PaperFigure {
        PaperFigure {
            number,
            scenario: "hexagon",
            content: FigureContent::HexagonGrasp { contact_heights_m, paper_condition_number },
        }
    }
    const fn planned(number: u8, scenario: &'static str, paper: &'static str) -> PaperFigure {
        PaperFigure { number, scenario, content: FigureContent::PlannedGrasp { paper } }
    }
    [
        hexagon(3, [0.018, 0.023], 2.0),
        hexagon(4, [0.015, -0.010], 1.3),
        PaperFigure {
            number: 5,
            scenario: "hexagon",
            content: FigureContent::ConditionMap {
                x: ("grasp.contacts.0.point.1", "-0.015:0.015:0.0015"),
                y: ("grasp.contacts.1.point.1", "-0.015:0.015:0.0015"),
                paper_grid: "20 x 20 over +-1.5 cm in 0.15 cm steps",
            },
        },
        planned(7, "peg", "symmetric optimum; the scatter along the task x axis is suppressed"),
        planned(8, "peg_offset", "asymmetric optimum; the scatter along the task x axis is suppressed"),
        planned(9, "l_shape_x", "min singular vector along the task x axis; scatter along it suppressed"),
        planned(10, "l_shape_y", "the same object with the other task direction; scatter along task x suppressed"),
    ]
};

fn fmt_vec(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{:.3}", if x.abs() < 5e-4 { 0.0 } else { *x })).collect();
    format!("({})", parts.join(", "))
}

fn paths(p: &crate::figures::FigurePaths) -> Vec<String> {
    vec![p.svg.display().to_string(), p.png.display().to_string()]
}

/// Analyse, simulate and draw one grasp: the scenario `text` with `overrides`, its Monte Carlo
/// scatter, drawn into `out` as `fig<n>a_grasp` and `fig<n>b_scatter` (the scatter's title gains
/// the run count). `figure` names the stage in progress reports and errors.
fn figure_pair(
    figure: &str,
    (origin, text, overrides): (&str, &str, &[String]),
    out: &Path,
    number: u8,
    titles: (&str, &str),
    progress: Progress<'_>,
) -> Result<(scenario::BuiltScenario, DisturbanceScatter, Vec<String>), ReproduceError> {
    let s = scenario::parse(origin, text, overrides)?;
    let b = scenario::build(&s).map_err(|e| ScenarioError::from_error(origin, e))?;
    let stage = format!("{figure} Monte Carlo");
    let ds = disturbance_scatter(&b, &relabel(progress, &stage)).map_err(|e| match e {
        SimulationError::Infeasible(why) => ReproduceError::Infeasible(figure.into(), why),
        e => ReproduceError::Simulation(e),
    })?;
    let title_b = format!("{}, {} runs", titles.1, ds.monte_carlo.completed_runs);
    let stems = (format!("fig{number}a_grasp"), format!("fig{number}b_scatter"));
    let figures = ds.draw(&b.model, out, (&stems.0, &stems.1), (titles.0, &title_b))?;
    Ok((b, ds, figures))
}

/// The built-in scenario `name`: its origin and TOML text.
fn builtin_scenario(name: &str) -> (String, &'static str) {
    (format!("built-in `{name}`"), builtin::get(name).unwrap_or_default())
}

/// `dynshape reproduce`: [`reproduce_report`] into `out`, with its summary. `hooks.progress`
/// names each stage (`Fig. 3 Monte Carlo`, ...).
///
/// # Errors
/// As [`reproduce_report`].
pub fn reproduce(out: &Path, hooks: Hooks<'_>) -> Result<CommandResult<ReproduceReport>, ReproduceError> {
    let start = std::time::Instant::now();
    let report = reproduce_report(out, hooks.progress)?;
    let summary = ReproduceSummary { out, report: &report, elapsed_s: start.elapsed().as_secs_f64() }.to_string();
    let figures = report.figures.clone();
    Ok(CommandResult { outcome: Outcome::Done, value: report, json: None, summary, figures, notes: Vec::new() })
}

/// Run the paper's Section III-C and IV examples ([`PAPER_FIGURES`]) and write figures and
/// reports into `out`.
///
/// # Errors
/// A built-in that does not load or simulate, or a file that cannot be written.
pub fn reproduce_report(out: &Path, progress: Progress<'_>) -> Result<ReproduceReport, ReproduceError> {
    mark_incomplete(out)?;
    let (origin, text) = builtin_scenario("hexagon");
    let base = scenario::parse(&origin, text, &[])?;
    let resolved = scenario::build(&base).map_err(|e| ScenarioError::from_error(&origin, e))?.resolved;
    let mut figures = Vec::new();
    let mut configurations = Vec::new();
    let (mut map, mut map_axes, mut map_paper) = (Vec::new(), Vec::new(), None);
    let mut planning = Vec::new();
    for figure in &PAPER_FIGURES {
        match figure.content {
            FigureContent::HexagonGrasp { contact_heights_m, paper_condition_number } => {
                let c = hexagon_configuration(figure, contact_heights_m, paper_condition_number, out, progress)?;
                figures.extend(c.figures.clone());
                configurations.push(c);
            }
            FigureContent::ConditionMap { x, y, paper_grid } => {
                let (origin, text) = builtin_scenario(figure.scenario);
                let axis = |(field, range): (&str, &str), what: &str| {
                    SweepAxis::parse(field, range, what).map_err(|e| ScenarioError::from_error(&origin, e))
                };
                let (x, y) = (axis(x, "map x axis")?, axis(y, "map y axis")?);
                let stage = format!("{} map", figure.id());
                let nodes = condition_map(&origin, text, &[], &x, &y, &relabel(progress, &stage))?;
                let md = map_data(
                    &nodes,
                    &x,
                    &y,
                    ("yc1 [cm]", "yc2 [cm]"),
                    100.0,
                    &format!("{}: max singular vector over the contact heights", figure.id()),
                );
                figures.extend(paths(&map_figure(&md, out, &format!("fig{}_map", figure.number))?));
                (map, map_axes, map_paper) = (nodes, vec![x, y], Some((figure.id(), paper_grid)));
            }
            FigureContent::PlannedGrasp { paper } => {
                let p = plan_example(figure, paper, out, progress)?;
                figures.extend(p.figures.clone());
                planning.push(p);
            }
        }
    }

    let comparison = compare(&configurations, (&map, &map_axes, map_paper), &planning);
    let report = ReproduceReport {
        program: format!("dynshape {}", env!("CARGO_PKG_VERSION")),
        scenario: resolved,
        configurations,
        map,
        map_axes,
        planning,
        comparison,
        figures,
    };
    write_reports(out, &report)?;
    Ok(report)
}

/// One of the hexagon's configurations (Figs. 3, 4): analysed, simulated and drawn.
fn hexagon_configuration(
    figure: &PaperFigure,
    yc: [f64; 2],
    paper_condition_number: f64,
    out: &Path,
    progress: Progress<'_>,
) -> Result<ConfigurationResult, ReproduceError> {
    let (origin, text) = builtin_scenario(figure.scenario);
    let id = figure.id();
    let ov = vec![format!("grasp.contacts.0.point.1={}", yc[0]), format!("grasp.contacts.1.point.1={}", yc[1])];
    let horizon_s = scenario::parse(&origin, text, &ov)?.disturbance.horizon_s;
    let titles = (
        format!("{id}(a): yc1 = {:.1} cm, yc2 = {:.1} cm", yc[0] * 100.0, yc[1] * 100.0),
        format!("{id}(b): task point after {} ms", horizon_s * 1e3),
    );
    let (b, pair, files) =
        figure_pair(&id, (&origin, text, &ov), out, figure.number, (&titles.0, &titles.1), progress)?;
    let oc = &pair.data.controllability;
    let vec_of = |k: usize| -> Vec<f64> {
        let v = b.model.restriction.embed_point(&oc.left_singular_vectors.column(k).into_owned());
        vec![v.x, v.y]
    };
    Ok(ConfigurationResult {
        figure: id.clone(),
        yc_m: yc,
        paper_condition_number,
        condition_number: oc.condition_number,
        singular_values: oc.singular_values.clone(),
        max_singular_vector: vec_of(0),
        min_singular_vector: vec_of(oc.left_singular_vectors.ncols() - 1),
        monte_carlo: pair.monte_carlo,
        figures: files,
    })
}

/// Plan one built-in example, then draw and simulate its best grasp.
fn plan_example(
    figure: &PaperFigure,
    paper: &str,
    out: &Path,
    progress: Progress<'_>,
) -> Result<PlanningResult, ReproduceError> {
    let name = figure.scenario;
    let id = figure.id();
    let (origin, text) = builtin_scenario(name);
    let s = scenario::parse(&origin, text, &[])?;
    let b = scenario::build(&s).map_err(|e| ScenarioError::from_error(&origin, e))?;
    let settings = scenario::plan_settings(&s, &b.model).map_err(|e| ScenarioError::from_error(&origin, e))?;
    let stage = format!("{id} planning");
    let plan = crate::planner::planar::plan(&b.model, &settings, &b.analysis_options(), &relabel(progress, &stage))
        .map_err(|e| ScenarioError::from_error(&origin, e))?;
    let mut result = PlanningResult {
        figure: id.clone(),
        scenario: name.into(),
        paper: paper.into(),
        counts: plan.counts,
        best: plan.best().cloned(),
        best_is_symmetric: false,
        mirror_twin_in_top: false,
        sampled_std_task_xy_m: None,
        monte_carlo: None,
        figures: Vec::new(),
    };
    let Some(best) = plan.best().map(|g| &g.grasp) else { return Ok(result) };
    result.best_is_symmetric = is_mirror_image(best, best);
    result.mirror_twin_in_top = !result.best_is_symmetric
        && plan.top.iter().map(|g| &g.grasp).any(|g| {
            is_mirror_image(best, g)
                && (g.condition_number - best.condition_number).abs() < 1e-9 * best.condition_number
        });
    let titles = (
        format!("{id}(a): best grasp for `{name}`, angle {:.1} deg", best.angle_deg),
        format!("{id}(b): task point after the disturbance"),
    );
    let (_, pair, files) = figure_pair(
        &id,
        (&origin, text, &best.analyze_overrides),
        out,
        figure.number,
        (&titles.0, &titles.1),
        progress,
    )?;
    let axes = pair.data.config.pose.rotation * b.model.task.rotation;
    if let Some(sc) = &pair.monte_carlo.sampled {
        let along = |u: nalgebra::Vector3<f64>| -> f64 {
            sc.principal_std_m
                .iter()
                .zip(&sc.principal_axes)
                .map(|(s, a)| {
                    let d = a.first().copied().unwrap_or(0.0) * u.x + a.get(1).copied().unwrap_or(0.0) * u.y;
                    s * s * d * d
                })
                .sum::<f64>()
                .sqrt()
        };
        result.sampled_std_task_xy_m = Some([along(axes.column(0).into()), along(axes.column(1).into())]);
    }
    result.monte_carlo = Some(pair.monte_carlo);
    result.figures = files;
    Ok(result)
}

fn compare(
    configs: &[ConfigurationResult],
    (nodes, axes, map_paper): (&[crate::sweep::MapNode], &[SweepAxis], Option<(String, &str)>),
    planning: &[PlanningResult],
) -> Vec<Comparison> {
    let mut rows = Vec::new();
    for c in configs {
        let ours = c.condition_number.map(|v| format!("{v:.3}")).unwrap_or_else(|| "undefined".into());
        rows.push(Comparison {
            figure: c.figure.clone(),
            quantity: "condition number c".into(),
            paper: format!("{:.1}", c.paper_condition_number),
            ours,
            note: "the hexagon's size, the base spacing and the object's position are fitted to the paper's two c values (docs/hexagon-geometry.md)".into(),
        });
        rows.push(Comparison {
            figure: c.figure.clone(),
            quantity: "max / min singular vector (hand frame)".into(),
            paper: "drawn in Fig. 3(a)/4(a); no numbers given".into(),
            ours: format!("{} / {}", fmt_vec(&c.max_singular_vector), fmt_vec(&c.min_singular_vector)),
            note: String::new(),
        });
        if let Some(s) = &c.monte_carlo.sampled {
            rows.push(Comparison {
                figure: c.figure.clone(),
                quantity: "scatter major axis vs max singular vector".into(),
                paper: "the scatter lies along the max singular vector".into(),
                ours: format!("{:.1} deg", s.major_axis_to_max_singular_vector_deg),
                note: format!(
                    "{} runs; sampling error of the axis grows as the spread ratio nears 1",
                    c.monte_carlo.completed_runs
                ),
            });
            let pred = c.monte_carlo.predictions.first();
            rows.push(Comparison {
                figure: c.figure.clone(),
                quantity: "scatter std along its principal axes".into(),
                paper: "Fig. 3(b) spans about +-0.2 mm".into(),
                ours: format!(
                    "sampled {:.3} / {:.3} mm, linear prediction {} mm",
                    s.principal_std_m.first().copied().unwrap_or(0.0) * 1e3,
                    s.principal_std_m.get(1).copied().unwrap_or(0.0) * 1e3,
                    pred.map(|p| format!("{:.3} / {:.3}", p.predicted.principal_std_m[0] * 1e3, p.predicted.principal_std_m[1] * 1e3))
                        .unwrap_or_default()
                ),
                note: format!(
                    "white noise drawn every {} s: the scatter scales with the square root of that period, which the paper does not state",
                    c.monte_carlo.disturbance.sample_period_s
                ),
            });
            rows.push(Comparison {
                figure: c.figure.clone(),
                quantity: "spread ratio (major / minor std) vs c".into(),
                paper: format!("{:.1}", c.paper_condition_number),
                ours: format!(
                    "{} (c = {})",
                    s.spread_ratio.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into()),
                    c.condition_number.map(|v| format!("{v:.2}")).unwrap_or_default()
                ),
                note: "with G = 0 the linear model's spread ratio equals c exactly; the sample's differs by sampling error".into(),
            });
            let slips = c.monte_carlo.friction_events.len();
            rows.push(Comparison {
                figure: c.figure.clone(),
                quantity: "runs in which a contact leaves its friction cone".into(),
                paper: "none (the paper assumes the internal force keeps eq. (8) satisfied)".into(),
                ours: format!("{slips} of {}", c.monte_carlo.completed_runs),
                note: "our simulation keeps the no-slip model and flags the violation of eq. (8)".into(),
            });
        }
    }
    if let (Some((figure, paper)), [x, y]) = (map_paper, axes) {
        let cs: Vec<f64> = nodes.iter().filter_map(|n| n.condition_number.filter(|_| n.feasible)).collect();
        let (lo, hi) = cs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
        let (nx, ny) = (x.values.len(), y.values.len());
        rows.push(Comparison {
            figure,
            quantity: "map grid".into(),
            paper: paper.into(),
            ours: format!("{nx} x {ny} ({} feasible), c from {lo:.2} to {hi:.2}", cs.len()),
            note: format!("+-1.5 cm in 0.15 cm steps is {nx} nodes per axis; we draw all {nx}"),
        });
    }
    for p in planning {
        let Some(b) = p.best.as_ref().map(|g| &g.grasp) else {
            rows.push(Comparison {
                figure: p.figure.clone(),
                quantity: "best grasp".into(),
                paper: p.paper.clone(),
                ours: "no candidate passed every stage".into(),
                note: format!("{} candidates ranked", p.counts.finger_collision_free),
            });
            continue;
        };
        let c = &b.contacts;
        rows.push(Comparison {
            figure: p.figure.clone(),
            quantity: format!("best grasp of `{}`", p.scenario),
            paper: p.paper.clone(),
            ours: format!(
                "c = {:.3}, min vector {:.2} deg from task x; pose ({:.3} m, {:.3} m, {:.3} rad); contacts face {} s = {:.1} mm, face {} s = {:.1} mm{}",
                b.condition_number,
                b.angle_deg,
                b.object_pose.x,
                b.object_pose.y,
                b.object_pose.phi,
                c[0].face,
                c[0].s * 1e3,
                c[1].face,
                c[1].s * 1e3,
                if p.best_is_symmetric {
                    "; a symmetric grasp (its own mirror image)"
                } else if p.mirror_twin_in_top {
                    "; its mirror twin is in the top list with equal c"
                } else {
                    ""
                }
            ),
            note: format!(
                "{} of {} candidates met the direction criterion (collision checks on; the paper gives no c for these figures)",
                p.counts.finger_collision_free, p.counts.candidates
            ),
        });
        if let Some([sx, sy]) = p.sampled_std_task_xy_m {
            rows.push(Comparison {
                figure: p.figure.clone(),
                quantity: "scatter std along task x / task y".into(),
                paper: "suppressed along task x".into(),
                ours: format!("{:.3} / {:.3} mm", sx * 1e3, sy * 1e3),
                note: String::new(),
            });
        }
    }
    rows
}

/// The file [`reproduce`] keeps in its output directory while it runs: present, the directory
/// holds a mix of this run's files and older ones, and no report.
pub const INCOMPLETE_MARKER: &str = "INCOMPLETE";

/// The reports, written last: their presence (and the marker's absence) says the run finished.
const REPORT_FILES: [&str; 2] = ["report.json", "report.md"];

/// Start a run in `out`: remove an older run's reports and write [`INCOMPLETE_MARKER`], so that an
/// interrupted run never leaves the old report beside new figures.
fn mark_incomplete(out: &Path) -> Result<(), ReproduceError> {
    let io = |path: PathBuf| move |source| ReproduceError::Io { path: path.clone(), source };
    std::fs::create_dir_all(out).map_err(io(out.to_path_buf()))?;
    for name in REPORT_FILES {
        let path = out.join(name);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(path)(e)),
            _ => {}
        }
    }
    let marker = out.join(INCOMPLETE_MARKER);
    let text = format!(
        "dynshape reproduce (process {}) is writing this directory, or was interrupted: the figures here may mix \
         this run's and an older run's; report.json and report.md are written when it finishes, and this file is removed.\n",
        std::process::id()
    );
    crate::output::write(&marker, text).map_err(io(marker.clone()))
}

fn write_reports(out: &Path, report: &ReproduceReport) -> Result<(), ReproduceError> {
    // As every `report::json` writer: serde would write a NaN as `null`.
    crate::report::finite::check_finite("reproduce report", report)?;
    let io = |path: PathBuf| move |source| ReproduceError::Io { path: path.clone(), source };
    std::fs::create_dir_all(out).map_err(io(out.to_path_buf()))?;
    let md_path = out.join(REPORT_FILES[1]);
    crate::output::write(&md_path, markdown(report)).map_err(io(md_path.clone()))?;
    let json_path = out.join(REPORT_FILES[0]);
    let json = serde_json::to_string_pretty(report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    crate::output::write(&json_path, json).map_err(io(json_path.clone()))?;
    let marker = out.join(INCOMPLETE_MARKER);
    std::fs::remove_file(&marker).map_err(io(marker.clone()))
}

fn markdown(r: &ReproduceReport) -> String {
    let mut s = String::new();
    s.push_str(&format!("# Reproduction of the paper's figures\n\nGenerated by {}.\n\n", r.program));
    s.push_str("Scenario: the built-in `hexagon` (its geometry and how it was chosen: docs/hexagon-geometry.md). ");
    let d = &r.scenario.disturbance;
    s.push_str(&format!(
        "Disturbance: {:?}, variance {} N^2 m^2 per joint, horizon {} s, sample period {} s, {} runs, seed {}; integration step {} s.\n\n",
        d.kind, d.variance, d.horizon_s, d.sample_period_s, d.runs, d.seed, r.scenario.simulation.step_s
    ));
    s.push_str("| figure | quantity | paper | ours | note |\n|---|---|---|---|---|\n");
    for c in &r.comparison {
        s.push_str(&format!("| {} | {} | {} | {} | {} |\n", c.figure, c.quantity, c.paper, c.ours, c.note));
    }
    s.push_str("\n## Agreement of the Monte Carlo scatter with the linear predictions\n\n");
    s.push_str("| figure | model | sampled / predicted variance along each predicted axis | its 95 % interval for this sample size | likelihood-ratio statistic (critical) | agrees |\n|---|---|---|---|---|---|\n");
    for c in &r.configurations {
        for p in &c.monte_carlo.predictions {
            let axes: Vec<String> =
                p.axes.iter().map(|a| format!("{:.3}", a.sampled_std_m / a.predicted_std_m)).collect();
            let iv: Vec<String> =
                p.axes.iter().map(|a| format!("[{:.2}, {:.2}]", a.ratio_interval[0], a.ratio_interval[1])).collect();
            s.push_str(&format!(
                "| {} | {:?} | {} | {} | {} ({:.2}) | {} |\n",
                c.figure,
                p.stiffness_model,
                axes.join(", "),
                iv.join(", "),
                p.likelihood_ratio.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into()),
                p.likelihood_ratio_critical,
                p.agrees
            ));
        }
    }
    s.push_str("\n## Figures\n\n");
    for f in &r.figures {
        if f.ends_with(".png") {
            let name = Path::new(f).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            s.push_str(&format!("- [{name}]({name})\n"));
        }
    }
    s
}

/// The readable summary of a reproduction (`dynshape reproduce`): the comparison rows and where
/// the reports are.
#[derive(Debug, Clone, Copy)]
pub struct ReproduceSummary<'a> {
    /// The output directory.
    pub out: &'a std::path::Path,
    /// The reproduction.
    pub report: &'a ReproduceReport,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
}

impl Display for ReproduceSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let out = self.out;
        writeln!(
            f,
            "dynshape {} — reproduction of the paper's figures in {}",
            crate::report::PROGRAM.version,
            out.display()
        )?;
        for c in &self.report.comparison {
            writeln!(f, "  {:<7} {:<48} paper: {:<40} ours: {}", c.figure, c.quantity, c.paper, c.ours)?;
        }
        writeln!(f, "  report: {}, {}", out.join("report.md").display(), out.join("report.json").display())?;
        writeln!(f, "  elapsed: {:.1} s", self.elapsed_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figure_table_names_built_ins_and_each_figure_once() {
        let numbers: Vec<u8> = PAPER_FIGURES.iter().map(|f| f.number).collect();
        assert_eq!(numbers, [3, 4, 5, 7, 8, 9, 10], "the report's order");
        for f in &PAPER_FIGURES {
            assert!(builtin::get(f.scenario).is_some(), "{} uses the unknown built-in {}", f.id(), f.scenario);
            match f.content {
                FigureContent::HexagonGrasp { contact_heights_m, paper_condition_number } => {
                    assert_eq!(f.scenario, "hexagon");
                    assert!(contact_heights_m.iter().all(|y| y.abs() <= 0.03) && paper_condition_number >= 1.0);
                }
                FigureContent::ConditionMap { x, y, .. } => {
                    for (field, range) in [x, y] {
                        let axis = SweepAxis::parse(field, range, "test").unwrap();
                        assert_eq!(axis.values.len(), 21, "+-1.5 cm in 0.15 cm steps");
                    }
                }
                FigureContent::PlannedGrasp { .. } => {
                    let s = scenario::load(f.scenario, &[]).unwrap().scenario;
                    assert!(s.plan.is_some(), "{} plans on a scenario without a [plan] section", f.id());
                }
            }
        }
        let maps = PAPER_FIGURES.iter().filter(|f| matches!(f.content, FigureContent::ConditionMap { .. })).count();
        assert_eq!(maps, 1);
        assert_eq!(PAPER_FIGURES[6].id(), "Fig. 10");
    }

    #[test]
    fn mirror_images_are_recognised_and_tilted_grasps_are_not_their_own() {
        let o: Vec<String> =
            ["plan.contact_step=0.001", "plan.phi_step=0.07", "plan.top_k=30"].iter().map(|s| s.to_string()).collect();
        let loaded = scenario::load("peg", &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let settings = crate::scenario::plan_settings(&loaded.scenario, &built.model).unwrap();
        let plan = planner::plan(&built.model, &settings, &built.analysis_options(), crate::progress::SILENT).unwrap();
        let top: Vec<&planner::GraspSolution> = plan.top.iter().map(|g| &g.grasp).collect();
        let (mut symmetric, mut twins) = (0, 0);
        for g in &top {
            let tilted = g.object_pose.x != 0.0 || g.object_pose.phi != 0.0;
            if tilted {
                assert!(!is_mirror_image(g, g), "a tilted grasp is not its own mirror image");
            }
            if is_mirror_image(g, g) {
                symmetric += 1;
            }
            // The peg is mirror symmetric: a grasp's mirror image, when in the list, has its c.
            for h in &top {
                if !std::ptr::eq(*g, *h) && is_mirror_image(g, h) {
                    assert!((g.condition_number - h.condition_number).abs() < 1e-9 * g.condition_number);
                    assert!(is_mirror_image(h, g), "the relation is symmetric");
                    twins += 1;
                }
            }
        }
        assert!(
            symmetric > 0 && twins > 0,
            "the peg's top list should hold symmetric grasps and mirror twins: {symmetric}, {twins}"
        );
    }

    #[test]
    fn a_new_run_removes_the_old_reports_and_is_marked_incomplete_until_the_end() {
        let dir = std::env::temp_dir().join(format!("dynshape-reproduce-marker-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for name in REPORT_FILES {
            std::fs::write(dir.join(name), "an older run's report").unwrap();
        }
        std::fs::write(dir.join("fig3_grasp.svg"), "an older run's figure").unwrap();
        mark_incomplete(&dir).unwrap();
        // Interrupted here: no report, the marker says why, the old figure is still there.
        for name in REPORT_FILES {
            assert!(!dir.join(name).exists(), "{name} of the older run survived the start of a new one");
        }
        let marker = std::fs::read_to_string(dir.join(INCOMPLETE_MARKER)).unwrap();
        assert!(marker.contains("interrupted") && marker.contains("report.json"), "{marker}");
        assert!(dir.join("fig3_grasp.svg").exists());
        // A second start (the first was interrupted) works on the marked directory as well.
        mark_incomplete(&dir).unwrap();
        assert!(dir.join(INCOMPLETE_MARKER).exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_report_with_a_nan_is_an_error_and_writes_nothing() {
        let dir = std::env::temp_dir().join(format!("dynshape-reproduce-nan-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut scenario = scenario::load("hexagon", &[]).expect("built-in").scenario;
        scenario.gravity = Some(vec![f64::NAN, -9.81]);
        let report = ReproduceReport {
            program: "test".into(),
            scenario,
            configurations: vec![],
            map: vec![],
            map_axes: vec![],
            planning: vec![],
            comparison: vec![],
            figures: vec![],
        };
        match write_reports(&dir, &report) {
            Err(ReproduceError::NonFinite(e)) => assert!(e.path.contains("gravity"), "{e}"),
            other => panic!("expected the finiteness error, got {other:?}"),
        }
        for name in REPORT_FILES {
            assert!(!dir.join(name).exists(), "{name} was written");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
