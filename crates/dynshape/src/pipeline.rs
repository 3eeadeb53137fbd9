//! The analyse-simulate-draw step shared by `dynshape simulate`, `dynshape plan --out` and the
//! reproduction of the paper's figures: a grasp's analysis and the Monte Carlo scatter of its task
//! point under the scenario's joint-torque disturbance (Section III-C), and, with the `figures`
//! feature, the grasp scene and the scatter drawn side by side (as Figs. 3, 4 and 7-10).

use crate::analysis::{AnalysisData, analysis_data};
use crate::progress::{Cancel, NEVER, Progress};
use crate::scenario::{BuiltScenario, Scenario, ScenarioError};
use crate::simulation::SimulationError;
use crate::simulation::monte_carlo::{MonteCarlo, monte_carlo_cancellable};

/// Thickness of the prism a planar object is tested as for collisions, m: the links of a planar
/// hand lie in the object's plane, where the clearances do not depend on it (only a depth inside
/// is capped at half of it).
pub const PLANAR_COLLISION_THICKNESS_M: f64 = 1.0;

/// `analyze` of a built scenario at its pose with its analysis options; under
/// `analysis.check_collisions = true` also the collision tests of the grasp at the analysed joint
/// angles (the hand's geometry from the scenario: [`BuiltScenario::hand_collision_geometry`]), in
/// [`crate::analysis::Analysis::collisions`], and a penetration beyond `analysis.collision_margin`
/// (m) makes the grasp infeasible, with the reason. A grasp that cannot be placed has no
/// collision tests (its reasons say why).
///
/// # Errors
/// A bad `analysis.collision_margin`, or the URDF's collision geometry cannot be read.
pub fn analyze_scenario(built: &BuiltScenario) -> Result<crate::analysis::Analysis, crate::Error> {
    use crate::planner::spatial::collision::{collision_margin_m, scenario_grasp_collisions};
    let spec = &built.resolved.analysis;
    let margin = collision_margin_m(spec.collision_margin, "analysis.collision_margin")?;
    let mut a = crate::analysis::analyze(&built.model, &built.pose, &built.analysis_options());
    if spec.check_collisions != Some(true) {
        return Ok(a);
    }
    let Some(q) = a.joint_angles.clone() else { return Ok(a) };
    let report = scenario_grasp_collisions(
        &built.resolved,
        built,
        &q,
        &crate::hand::collision::CollisionOptions::default(),
        PLANAR_COLLISION_THICKNESS_M,
        margin,
        spec.distal_link.unwrap_or_default(),
    )?;
    let least = crate::planner::spatial::grasp_collisions::least_of_report(&built.model, &report, margin);
    if let Some(l) = least.as_ref().filter(|l| l.colliding) {
        a.feasible = false;
        a.reasons.push(crate::analysis::Reason::new(
            if l.min_clearance_m < 0.0 {
                format!(
                    "{} and {} penetrate by {:.3} mm, more than the accepted {:.3} mm",
                    l.between[0],
                    l.between[1],
                    -l.min_clearance_m * 1e3,
                    margin * 1e3
                )
            } else {
                format!(
                    "{} and {} are {:.3} mm apart, less than the gap of {:.3} mm that analysis.collision_margin demands",
                    l.between[0],
                    l.between[1],
                    l.min_clearance_m * 1e3,
                    -margin * 1e3
                )
            },
            "grasp.contacts",
            "move the contacts or the object (object.pose), or accept the penetration with analysis.collision_margin (m)",
        ));
    }
    a.collisions = Some(crate::analysis::CollisionCheck { report, least });
    Ok(a)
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

/// A grasp's analysis and the disturbance scatter of its task point.
#[derive(Debug, Clone)]
pub struct DisturbanceScatter {
    /// The analysis at the scenario's pose, with the scenario's analysis options.
    pub data: AnalysisData,
    /// The Monte Carlo scatter under the scenario's disturbance, compared with the linear
    /// predictions.
    pub monte_carlo: MonteCarlo,
}

/// Simulate the scenario's disturbance on its grasp (`disturbance.runs` runs of eq. (7) from
/// rest at `object.pose`), then analyse the grasp with the scenario's analysis options (the data
/// the figures draw). `progress` counts the runs (stage `"Monte Carlo"`).
///
/// The simulation comes first so that bad disturbance settings are reported before any other work,
/// as `dynshape simulate` always has.
///
/// # Errors
/// Invalid disturbance or integration settings, or a grasp that cannot be realised at the pose.
pub fn disturbance_scatter(
    built: &BuiltScenario,
    progress: Progress<'_>,
) -> Result<DisturbanceScatter, SimulationError> {
    let Some(scatter) = disturbance_scatter_cancellable(built, progress, &NEVER)? else {
        unreachable!("the request NEVER is never made")
    };
    Ok(scatter)
}

/// [`disturbance_scatter`] that stops early when `cancel` is set (between Monte Carlo runs):
/// `Ok(None)` then.
///
/// # Errors
/// As [`disturbance_scatter`].
pub fn disturbance_scatter_cancellable(
    built: &BuiltScenario,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<DisturbanceScatter>, SimulationError> {
    check_simulation_budget(built)?;
    let (model, pose) = (&built.model, &built.pose);
    let Some(monte_carlo) =
        monte_carlo_cancellable(model, pose, &built.disturbance(), &built.simulation_options(), progress, cancel)?
    else {
        return Ok(None);
    };
    let data = analysis_data(&built.model, &built.pose, &built.analysis_options())?;
    Ok(Some(DisturbanceScatter { data, monte_carlo }))
}

/// Check the Monte Carlo run of `built` (runs x integration steps) against the scenario's
/// [`crate::budget::WorkBudget`] before anything is allocated. Settings the simulation itself
/// refuses (a horizon that is not a whole number of steps) are left to it, with its message.
///
/// # Errors
/// The estimate is past a limit; the error names `disturbance.runs`.
pub fn check_simulation_budget(built: &BuiltScenario) -> Result<(), crate::Error> {
    use crate::budget::{Estimate, cost, product};
    let d = &built.resolved.disturbance;
    let Ok(steps) = crate::simulation::disturbance::whole_steps(d.horizon_s, built.resolved.simulation.step_s, "")
    else {
        return Ok(());
    };
    let runs = if d.kind.is_deterministic() { 1 } else { d.runs as u64 };
    let joints = built.model.hand.dof() as u64;
    let run_bytes = cost::RUN_BYTES + cost::RUN_BYTES_PER_JOINT * joints;
    let estimate =
        Estimate { work: product(&[runs, steps as u64, cost::SIMULATION_STEP]), bytes: runs.checked_mul(run_bytes) };
    built.resolved.limits.budget().check(
        "disturbance.runs",
        estimate,
        "give fewer runs (`--runs`, disturbance.runs), a shorter disturbance.horizon_s or a longer simulation.step_s",
    )
}

#[cfg(feature = "figures")]
impl DisturbanceScatter {
    /// Draw the grasp scene and the scatter of the grasp of `model` (the model this scatter was
    /// computed on) into `out` as `<stems.0>.{svg,png}` and `<stems.1>.{svg,png}`, titled
    /// `titles`; returns the four files written (SVG, PNG of the grasp, then of the scatter).
    ///
    /// # Errors
    /// The directory or a file cannot be written.
    ///
    /// A spatial model gets the 3-D figures instead: the four-view grasp figure
    /// (`<stems.0>.{svg,png}`), the scatter on the predicted covariance's principal planes
    /// (`<stems.1>.{svg,png}`) and the interactive view `<stems.0>.html`, in that order. Planar
    /// models get exactly the planar figures (the paper's Figs. 3, 4, 7-10).
    pub fn draw(
        &self,
        model: &crate::system::SystemModel,
        out: &std::path::Path,
        stems: (&str, &str),
        titles: (&str, &str),
    ) -> Result<Vec<String>, crate::figures::FigureError> {
        if model.restriction.dimension == crate::space::Dimension::Spatial {
            return self.draw_spatial(model, out, stems, titles);
        }
        use crate::figures::from_analysis::{grasp_scene, scatter_data};
        use crate::figures::{grasp_figure, scatter_figure};
        let grasp = grasp_figure(&grasp_scene(model, &self.data, titles.0), out, stems.0)?;
        let scatter = scatter_figure(&scatter_data(model, &self.data, &self.monte_carlo, titles.1), out, stems.1)?;
        Ok([grasp.svg, grasp.png, scatter.svg, scatter.png].iter().map(|p| p.display().to_string()).collect())
    }

    /// The 3-D figures of a spatial model (see [`DisturbanceScatter::draw`]).
    fn draw_spatial(
        &self,
        model: &crate::system::SystemModel,
        out: &std::path::Path,
        stems: (&str, &str),
        titles: (&str, &str),
    ) -> Result<Vec<String>, crate::figures::FigureError> {
        use crate::figures::from_analysis::scatter3_data;
        let mut files = draw_grasp(model, &self.data, out, stems.0, titles.0)?;
        let html = files.pop();
        if let Some(data) = scatter3_data(model, &self.monte_carlo, titles.1) {
            let scatter = crate::figures::scatter3d_figure(&data, out, stems.1)?;
            files.extend([scatter.svg, scatter.png].iter().map(|p| p.display().to_string()));
        }
        files.extend(html);
        Ok(files)
    }
}

/// Draw the grasp of an analysis (`dynshape analyze --out`) into `out`, titled `title`: for a
/// spatial model the four-view 3-D figure `<stem>.{svg,png}` and the interactive view
/// `<stem>.html`; for a planar one the planar grasp figure `<stem>.{svg,png}` (as Fig. 3(a)).
/// Returns the files written, in that order.
///
/// # Errors
/// The directory or a file cannot be written.
#[cfg(feature = "figures")]
pub fn draw_grasp(
    model: &crate::system::SystemModel,
    data: &AnalysisData,
    out: &std::path::Path,
    stem: &str,
    title: &str,
) -> Result<Vec<String>, crate::figures::FigureError> {
    use crate::figures::from_analysis::{grasp_scene, spatial_scene};
    let show = |p: &std::path::Path| p.display().to_string();
    if model.restriction.dimension == crate::space::Dimension::Spatial {
        let scene = spatial_scene(model, data, title);
        let grasp = crate::figures::spatial_grasp_figure(&scene, out, stem)?;
        let html = crate::figures::html::html_view(&scene, out, stem)?;
        Ok(vec![show(&grasp.svg), show(&grasp.png), show(&html)])
    } else {
        let grasp = crate::figures::grasp_figure(&grasp_scene(model, data, title), out, stem)?;
        Ok(vec![show(&grasp.svg), show(&grasp.png)])
    }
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
pub struct PlanRequest {
    /// `plan.top_k`, when given.
    pub top: Option<usize>,
    /// `plan.paper_literal = true` (no collision checks), when set.
    pub paper_literal: bool,
    /// The refinement asked for, if any.
    pub refine: Option<RefineRequest>,
}

impl PlanRequest {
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
    use crate::scenario;

    #[test]
    fn a_top_below_the_scenario_files_refine_starts_lowers_them_but_never_a_users_number() {
        let (origin, text) = scenario::read("trifinger_peg").unwrap();
        let starts = |top: Option<usize>, set: &[&str]| {
            let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
            let all = PlanRequest { top, ..Default::default() }.overrides(&origin, &text, &set).unwrap();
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
    use crate::simulation::monte_carlo::monte_carlo;

    #[test]
    fn the_scatter_is_the_monte_carlo_of_the_scenario_and_its_analysis() {
        let o: Vec<String> =
            ["disturbance.runs=3", "disturbance.horizon_s=0.0005"].iter().map(|s| s.to_string()).collect();
        let loaded = scenario::load("hexagon", &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let seen = std::sync::atomic::AtomicU64::new(0);
        let ds = disturbance_scatter(&built, &|u| {
            assert_eq!(u.total, 3);
            seen.fetch_max(u.done, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(seen.into_inner(), 3);
        // The same computation by hand gives the same bits.
        let mc = monte_carlo(
            &built.model,
            &built.pose,
            &built.disturbance(),
            &built.simulation_options(),
            crate::progress::SILENT,
        )
        .unwrap();
        assert_eq!(serde_json::to_string(&ds.monte_carlo).unwrap(), serde_json::to_string(&mc).unwrap());
        let data = analysis_data(&built.model, &built.pose, &built.analysis_options()).unwrap();
        assert_eq!(ds.data.controllability.condition_number, data.controllability.condition_number);
        assert_eq!(ds.monte_carlo.completed_runs, 3);
    }

    #[cfg(feature = "figures")]
    #[test]
    fn a_spatial_scenario_gets_the_three_dimensional_figures() {
        let o: Vec<String> =
            ["disturbance.runs=40", "disturbance.horizon_s=0.002"].iter().map(|s| s.to_string()).collect();
        let loaded = scenario::load("three_finger_prism", &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let ds = disturbance_scatter(&built, crate::progress::SILENT).unwrap();
        let dir = std::env::temp_dir().join(format!("dynshape-pipeline-spatial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let files = ds.draw(&built.model, &dir, ("grasp", "scatter"), ("prism grasp", "prism scatter")).unwrap();
        let names: Vec<String> =
            files.iter().map(|f| std::path::Path::new(f).file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(names, ["grasp.svg", "grasp.png", "scatter.svg", "scatter.png", "grasp.html"]);
        let size = |f: &str| {
            let img = image::open(dir.join(f)).unwrap();
            (img.width(), img.height())
        };
        assert_eq!(size("grasp.png"), crate::figures::SPATIAL_FIGURE_SIZE_PX);
        assert_eq!(size("scatter.png"), crate::figures::SCATTER3_FIGURE_SIZE_PX);
        for f in &files {
            assert!(std::fs::metadata(f).unwrap().len() > 1000, "{f}");
        }
        let svg = std::fs::read_to_string(dir.join("scatter.svg")).unwrap();
        assert!(svg.contains("principal plane (e1, e2)") && svg.contains("principal plane (e2, e3)"));
        // DYNSHAPE_KEEP_FIGURES keeps the files to look at.
        if std::env::var_os("DYNSHAPE_KEEP_FIGURES").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn an_unreachable_grasp_is_an_error_not_a_panic() {
        let loaded = scenario::load("hexagon", &["object.pose.position=[0.0, 0.5]".to_string()]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let e = disturbance_scatter(&built, crate::progress::SILENT).unwrap_err();
        assert!(matches!(e, SimulationError::Infeasible(_)), "{e}");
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
        // `--refine=3` with two grasps kept was silently lowered to 2 before; now it is an error
        // that names the field and the fix.
        for (n, top_k) in [(3, 2), (5, 4), (1, 0)] {
            let e = refine_settings_with(RefineRequest::Starts(n), top_k).unwrap_err().to_string();
            assert!(e.contains("plan.refine_starts") && e.contains("plan.top_k"), "{e}");
        }
    }
}
