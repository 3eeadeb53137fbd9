//! The order of the reported grasps (`plan.objective`): the paper's condition number `c`
//! (eq. (13)), the default, or the task success probability ([`crate::accuracy::success`]).
//!
//! The kernels rank by `c` and compute no covariance, so the success-probability objective acts
//! on the reported rows: the search keeps its top K by `c`, each row is analysed (as every
//! reported grasp is), and the rows are re-ranked by the probability their analysis predicts,
//! ties (and rows without a probability, last) by the order of `c`.

use crate::analysis::Analysis;
use crate::error::Error;

/// What ranks the reported grasps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// Largest `c` first (the paper).
    ConditionNumber,
    /// Largest predicted probability of staying within `task.clearance_m` first; `held`: the
    /// held-disturbance prediction, else the white-noise one.
    SuccessProbability {
        /// Use the held-disturbance prediction.
        held: bool,
    },
}

/// The objective of `plan.objective` (`None`: the default), given the task's clearance (m) and
/// whether the scenario's disturbance is the held one.
///
/// # Errors
/// An unknown name, or the success probability without `task.clearance_m`.
pub fn objective(name: Option<&str>, clearance_m: Option<f64>, held: bool) -> Result<Objective, Error> {
    match name.unwrap_or("condition_number") {
        "condition_number" => Ok(Objective::ConditionNumber),
        "success_probability" if clearance_m.is_some() => Ok(Objective::SuccessProbability { held }),
        "success_probability" => Err(Error::invalid(
            "task.clearance_m",
            "plan.objective = \"success_probability\" ranks by the probability of staying within the task's clearance, and the task gives none",
            "give task.clearance_m in metres (a hole's radial clearance), or drop plan.objective",
        )),
        other => Err(Error::invalid(
            "plan.objective",
            format!("`{other}` is not an objective"),
            "use \"condition_number\" (the paper, default) or \"success_probability\"",
        )),
    }
}

/// The predicted success probability of an analysed grasp under `objective`; `None` for the
/// condition-number objective or when the analysis has none.
pub fn success_probability(analysis: &Analysis, objective: Objective) -> Option<f64> {
    let Objective::SuccessProbability { held } = objective else { return None };
    let p = analysis.prediction.as_ref()?;
    let scatter = if held { &p.held } else { &p.white_noise };
    scatter.success.as_ref()?.probability
}

/// Re-rank `rows` (given in the order of `c`) by `objective`: a stable sort by the predicted
/// probability, largest first, rows without one last. Nothing changes under the
/// condition-number objective.
pub fn rerank<T>(rows: &mut [T], objective: Objective, analysis: impl Fn(&T) -> &Analysis) {
    if objective == Objective::ConditionNumber {
        return;
    }
    rows.sort_by(|a, b| {
        let (pa, pb) = (success_probability(analysis(a), objective), success_probability(analysis(b), objective));
        match (pa, pb) {
            (Some(x), Some(y)) => y.total_cmp(&x),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => std::cmp::Ordering::Equal,
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_their_errors() {
        assert_eq!(objective(None, None, false).unwrap(), Objective::ConditionNumber);
        assert_eq!(
            objective(Some("success_probability"), Some(1e-4), true).unwrap(),
            Objective::SuccessProbability { held: true }
        );
        let e = objective(Some("success_probability"), None, false).unwrap_err().to_string();
        assert!(e.contains("task.clearance_m"), "{e}");
        let e = objective(Some("c"), None, false).unwrap_err().to_string();
        assert!(e.contains("plan.objective"), "{e}");
    }
}
