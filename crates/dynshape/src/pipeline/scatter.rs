//! A grasp's disturbance scatter, shared by `dynshape simulate`, the best grasp of `dynshape plan
//! --out` and the reproduction of the paper's figures: the Monte Carlo scatter of its task point
//! under the scenario's joint-torque disturbance (Section III-C) and the grasp's analysis, the
//! data the figures draw (as Figs. 3, 4 and 7-10).

use crate::analysis::{AnalysisData, analysis_data};
use crate::progress::{Cancel, NEVER, Progress};
use crate::scenario::BuiltScenario;
use crate::simulation::SimulationError;
use crate::simulation::monte_carlo::{MonteCarlo, monte_carlo_cancellable};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;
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

    #[test]
    fn an_unreachable_grasp_is_an_error_not_a_panic() {
        let loaded = scenario::load("hexagon", &["object.pose.position=[0.0, 0.5]".to_string()]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let e = disturbance_scatter(&built, crate::progress::SILENT).unwrap_err();
        assert!(matches!(e, SimulationError::Infeasible(_)), "{e}");
    }
}
