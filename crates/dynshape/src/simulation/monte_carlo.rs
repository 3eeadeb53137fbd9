//! Monte Carlo runs of the nonlinear simulation and their comparison with the linear model
//! (the paper's Section III-C experiment: 50 runs of white-noise joint-torque disturbances over
//! `t_f = 10 ms`, and the scatter of the task point).
//!
//! Every run starts from the grasp at rest ([`start_at_rest`]), draws its own disturbance
//! ([`draw`]) and is integrated over the horizon; its final task-point displacement is one sample.
//! The samples' mean, covariance and principal axes are set against the singular structure of `N`
//! (eqs. (12)-(13)) and against the covariance the linear model predicts for the same disturbance
//! model, period and horizon ([`crate::accuracy::covariance`]), for both stiffness models.
//!
//! Agreement with a prediction `Sigma_0` accounts for the run count `N`. For Gaussian samples with
//! covariance `Sigma_0`:
//! - along each principal direction `u` of `Sigma_0` (variance `lambda`), the sample variance
//!   `s^2 = u^T S u` satisfies `(N - 1) s^2 / lambda ~ chi^2(N - 1)`: the ratio `s^2 / lambda` is
//!   reported with its central 95 % interval under the prediction;
//! - the whole matrix is tested with the likelihood-ratio statistic for `Sigma = Sigma_0`
//!   (Anderson, *An Introduction to Multivariate Statistical Analysis*, Sec. 10.8),
//!   `L = (N - 1) [tr(Sigma_0^-1 S) - ln det(Sigma_0^-1 S) - d]`, asymptotically
//!   `chi^2(d (d + 1) / 2)`, against its 95 % point;
//! - the mean with `N mean^T Sigma_0^-1 mean ~ chi^2(d)`.
//!
//! Chi-square quantiles use the Wilson-Hilferty cube-root approximation, within about 1 % of the
//! exact values for the degrees of freedom met here (3 or more).
//!
//! A deterministic disturbance (a constant torque or a series, [`DisturbanceKind::is_deterministic`])
//! gives one run, and instead of a covariance the result compares that run's final task-point
//! displacement with the linear model's response to the same torque ([`linear_response`]:
//! `ddx = -K dx + B_x d`, integrated exactly over each piece of the zero-order hold):
//! [`MonteCarlo::deterministic`].
//!
//! Runs are computed in parallel (rayon) and collected in run order; each run's random stream
//! depends only on `(seed, run)`, so the result is bit-identical for any thread count.

use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use super::SimulationError;
use super::disturbance::{DisturbanceKind, DisturbanceModel, PAPER_RUNS, draw};
use super::dynamics::{ContactEvent, RunEnd, SimulationOptions, simulate, start_at_rest, task_displacement};
use crate::accuracy::covariance::{discretize, held_disturbance_covariance, principal_axes, white_noise_covariance};
use crate::accuracy::linearization::{LinearModel, linearize, task_point_and_map};
use crate::analysis::{AnalysisOptions, analysis_data};
use crate::error::{Error, Infeasibility};
use crate::progress::{Cancel, NEVER, Progress, ProgressUpdate};
use crate::system::{ObjectPose, StiffnessModel, SystemModel};

/// Two-sided confidence of the reported intervals and tests.
pub const CONFIDENCE: f64 = 0.95;
/// Standard normal quantile at `1 - (1 - CONFIDENCE) / 2` = 0.975.
const Z_TWO_SIDED: f64 = 1.959_963_984_540_054;
/// Standard normal quantile at `CONFIDENCE` = 0.95 (one-sided tests).
const Z_ONE_SIDED: f64 = 1.644_853_626_951_472_2;

/// Wilson-Hilferty approximation of the chi-square quantile with `k` degrees of freedom at the
/// standard normal quantile `z`: `k (1 - 2/(9k) + z sqrt(2/(9k)))^3`.
pub fn chi_square_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).max(0.0).powi(3)
}

/// A scatter of task-point displacements, in the restriction's point coordinates (planar: hand
/// `x, y`; spatial: hand `x, y, z`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scatter {
    /// Mean displacement, m (zero for a prediction).
    pub mean_m: Vec<f64>,
    /// Covariance (row-major d x d), m^2; sample covariance with `N - 1` in the denominator.
    pub covariance_m2: Vec<Vec<f64>>,
    /// Principal standard deviations, descending, m.
    pub principal_std_m: Vec<f64>,
    /// Principal axes (unit, largest component positive), in the order of the deviations.
    pub principal_axes: Vec<Vec<f64>>,
    /// Angle between the major axis and the max singular vector of `N`, as lines, degrees.
    pub major_axis_to_max_singular_vector_deg: f64,
    /// Major over minor standard deviation (to compare with `c` of eq. (13)); `None` when the
    /// minor one vanishes.
    pub spread_ratio: Option<f64>,
}

/// Sampled against predicted variance along one principal direction of the prediction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisAgreement {
    /// The direction (unit).
    pub axis: Vec<f64>,
    /// Predicted standard deviation along it, m.
    pub predicted_std_m: f64,
    /// Sampled standard deviation along it, m.
    pub sampled_std_m: f64,
    /// Sampled over predicted variance.
    pub variance_ratio: f64,
    /// Central 95 % interval of that ratio if the prediction were exact, at this run count.
    pub ratio_interval: [f64; 2],
    /// Whether the ratio lies in the interval.
    pub within: bool,
}

/// A linear prediction and how the samples agree with it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PredictionCheck {
    /// Which stiffness the linear model holds.
    pub stiffness_model: StiffnessModel,
    /// The predicted scatter (mean zero).
    pub predicted: Scatter,
    /// Per principal direction of the prediction.
    pub axes: Vec<AxisAgreement>,
    /// Likelihood-ratio statistic for `Sigma = Sigma_0`; `None` when it is undefined (fewer runs
    /// than dimensions, or a singular prediction).
    pub likelihood_ratio: Option<f64>,
    /// Its degrees of freedom, `d (d + 1) / 2`.
    pub likelihood_ratio_dof: usize,
    /// Its 95 % point.
    pub likelihood_ratio_critical: f64,
    /// `N mean^T Sigma_0^-1 mean`; `None` for a singular prediction.
    pub mean_statistic: Option<f64>,
    /// Its 95 % point (`chi^2(d)`).
    pub mean_critical: f64,
    /// Both statistics below their 95 % points.
    pub agrees: bool,
    /// With `task.clearance_m`: the predicted success probability against the fraction of runs
    /// within the clearance. Not written without a clearance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success: Option<SuccessCheck>,
}

/// The predicted probability that the task point's error stays within the clearance, against
/// the runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SuccessCheck {
    /// The clearance (`task.clearance_m`), m: radial in a precision plane, the half-width along
    /// a precision axis.
    pub clearance_m: f64,
    /// The probability the linear prediction gives ([`crate::accuracy::success`]).
    pub predicted_probability: f64,
    /// Completed runs whose error in the precision subspace is within the clearance.
    pub runs_within: usize,
    /// Completed runs.
    pub runs: usize,
    /// `runs_within / runs`.
    pub fraction: f64,
    /// The Wilson score interval of the fraction at 95 % confidence.
    pub wilson_interval: [f64; 2],
    /// Whether the predicted probability lies in the interval.
    pub agrees: bool,
}

/// The Wilson score interval of a binomial proportion, `successes` of `n` (Wilson 1927):
/// `(p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)`, `z` the standard normal
/// quantile of the two-sided confidence. `[0, 1]` for `n = 0`.
pub fn wilson_interval(successes: usize, n: usize, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (nf, p) = (n as f64, successes as f64 / n as f64);
    let z2 = z * z;
    let centre = p + z2 / (2.0 * nf);
    let half = z * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    let d = 1.0 + z2 / nf;
    [((centre - half) / d).max(0.0), ((centre + half) / d).min(1.0)]
}

/// The predicted success probability for the output covariance `pred` (m^2) and the precision
/// subspace `basis` (orthonormal, output coordinates) at `clearance_m` (m), against the
/// `displacements` (output coordinates, m) of the runs, with the 95 % Wilson interval.
pub fn success_check(
    pred: &DMatrix<f64>,
    basis: &DMatrix<f64>,
    displacements: &[DVector<f64>],
    clearance_m: f64,
) -> SuccessCheck {
    let cov_k = crate::accuracy::success::precision_covariance(pred, basis);
    let predicted_probability = crate::accuracy::success::within_probability(&cov_k, clearance_m);
    let runs = displacements.len();
    let runs_within =
        displacements.iter().filter(|d| crate::accuracy::success::precision_error(d, basis) <= clearance_m).count();
    let wilson = wilson_interval(runs_within, runs, Z_TWO_SIDED);
    SuccessCheck {
        clearance_m,
        predicted_probability,
        runs_within,
        runs,
        fraction: if runs > 0 { runs_within as f64 / runs as f64 } else { 0.0 },
        wilson_interval: wilson,
        agrees: runs > 0 && predicted_probability >= wilson[0] && predicted_probability <= wilson[1],
    }
}

/// A run that ended before the horizon.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailedRun {
    /// Run index.
    pub run: usize,
    /// Time of the last valid state, s.
    pub time_s: f64,
    /// Why it stopped.
    pub reason: Infeasibility,
}

/// The friction events of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunEvents {
    /// Run index.
    pub run: usize,
    /// Onsets of slip or separation.
    pub events: Vec<ContactEvent>,
}

/// The result of a Monte Carlo experiment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonteCarlo {
    /// The disturbance model, horizon, run count and seed used.
    pub disturbance: DisturbanceModel,
    /// Integration step, s.
    pub step_s: f64,
    /// Runs that reached the horizon (the samples).
    pub completed_runs: usize,
    /// Runs that did not, with the reason; not among the samples.
    pub failed_runs: Vec<FailedRun>,
    /// Runs during which a contact left its friction cone (eq. (8)); they remain among the samples.
    pub friction_events: Vec<RunEvents>,
    /// Task point at rest, hand frame, m.
    pub start_task_point_m: [f64; 3],
    /// Final output displacement of each completed run, in run order, m: the task point's
    /// (restricted), then with the pose output `L dtheta` (see
    /// [`super::dynamics::task_displacement`]).
    pub displacements_m: Vec<Vec<f64>>,
    /// Condition number `c` of eq. (13) (the paper's `N`).
    pub condition_number: Option<f64>,
    /// Max singular vector of `N`, output coordinates (restricted point coordinates, then the
    /// `L dtheta` rows for the pose output).
    pub max_singular_vector: Vec<f64>,
    /// The sampled scatter; `None` with fewer than two completed runs.
    pub sampled: Option<Scatter>,
    /// The linear predictions (paper's stiffness, then with the internal-force stiffness) and the
    /// samples' agreement with each. Empty for a deterministic disturbance.
    pub predictions: Vec<PredictionCheck>,
    /// For a deterministic disturbance: the run's final displacement against the linear model's
    /// response to the same torque. Not written for a random disturbance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deterministic: Option<DeterministicCheck>,
}

/// Smallest final task-point displacement of a deterministic run (m) against which the linear
/// model's difference is reported as a relative one: a picometre, far below any physical
/// resolution and far above the integrator's rounding at rest (about 1e-19 m on the built-ins
/// under a zero torque), so a run that does not move gets no meaningless 0/0 ratio.
pub const MIN_RELATIVE_DISPLACEMENT_M: f64 = 1e-12;

/// The linear model's response to a given disturbance, against the nonlinear run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearResponse {
    /// Which stiffness the linear model holds.
    pub stiffness_model: StiffnessModel,
    /// Final task-point displacement predicted, restricted point coordinates, m.
    pub displacement_m: Vec<f64>,
    /// `|nonlinear - linear|`, m.
    pub difference_m: f64,
    /// `|nonlinear - linear| / |nonlinear|`; `None` when the run did not move (its displacement
    /// below [`MIN_RELATIVE_DISPLACEMENT_M`]) or did not complete.
    pub relative_difference: Option<f64>,
}

/// A deterministic run against the linear model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeterministicCheck {
    /// Final task-point displacement of the nonlinear run, m; `None` when it did not complete.
    pub nonlinear_displacement_m: Option<Vec<f64>>,
    /// The linear responses, paper's stiffness then with the internal-force stiffness.
    pub linear: Vec<LinearResponse>,
}

/// The linear model's final task-point displacement (m, restricted point coordinates) under the
/// piecewise-constant `signal` on the grid `step_s` (s) over `horizon_steps` steps:
/// `[dx; dxdot] <- Phi [dx; dxdot] + Gamma d_k` with the exact zero-order-hold discretisation
/// ([`crate::accuracy::covariance::discretize`]) of each draw's period, then free motion for the
/// steps after the last draw.
pub fn linear_response(
    lin: &LinearModel,
    signal: &super::disturbance::DisturbanceSignal,
    step_s: f64,
    horizon_steps: usize,
) -> DVector<f64> {
    let m = lin.stiffness.nrows();
    let p = signal.period_steps.max(1);
    let (phi, gamma) = discretize(lin, step_s * p as f64);
    let mut z = DVector::zeros(2 * m);
    let mut steps = 0;
    for d in &signal.draws {
        if steps + p > horizon_steps {
            break;
        }
        z = &phi * z + &gamma * d;
        steps += p;
    }
    if steps < horizon_steps {
        let (phi_rest, _) = discretize(lin, step_s * (horizon_steps - steps) as f64);
        z = phi_rest * z;
    }
    &lin.output_map * z.rows(0, m)
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

/// Angle between two directions as lines, degrees (0 for a zero vector).
fn line_angle(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    let n = a.norm() * b.norm();
    if n > 0.0 { (a.dot(b) / n).abs().min(1.0).acos().to_degrees() } else { 0.0 }
}

fn scatter(mean: &DVector<f64>, cov: &DMatrix<f64>, max_vector: &DVector<f64>) -> Scatter {
    let (stds, axes) = principal_axes(cov);
    let major = axes.column(0).into_owned();
    let minor = stds.last().copied().unwrap_or(0.0);
    Scatter {
        mean_m: mean.iter().copied().collect(),
        covariance_m2: rows(cov),
        principal_std_m: stds.clone(),
        principal_axes: (0..axes.ncols()).map(|k| axes.column(k).iter().copied().collect()).collect(),
        major_axis_to_max_singular_vector_deg: line_angle(&major, max_vector),
        spread_ratio: if minor > 0.0 { Some(stds[0] / minor) } else { None },
    }
}

/// Sample mean and covariance (`N - 1` denominator) of the columns of `x` (d x N), `N >= 2`.
fn mean_and_covariance(x: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let n = x.ncols();
    let mean = x.column_mean();
    let mut cov = DMatrix::zeros(x.nrows(), x.nrows());
    for k in 0..n {
        let e = x.column(k) - &mean;
        cov += &e * e.transpose();
    }
    (mean, cov / (n as f64 - 1.0).max(1.0))
}

/// Compare the sample `(mean, cov)` of `n` runs with the predicted covariance `pred`.
fn check(
    stiffness_model: StiffnessModel,
    pred: &DMatrix<f64>,
    sample: Option<(&DVector<f64>, &DMatrix<f64>)>,
    n: usize,
    max_vector: &DVector<f64>,
) -> PredictionCheck {
    let d = pred.nrows();
    let dof = d * (d + 1) / 2;
    let nf = n as f64;
    let predicted = scatter(&DVector::zeros(d), pred, max_vector);
    let (stds, axes) = principal_axes(pred);
    let k = (nf - 1.0).max(1.0);
    let interval = [chi_square_quantile(k, -Z_TWO_SIDED) / k, chi_square_quantile(k, Z_TWO_SIDED) / k];
    let mut out = PredictionCheck {
        stiffness_model,
        predicted,
        axes: Vec::new(),
        likelihood_ratio: None,
        likelihood_ratio_dof: dof,
        likelihood_ratio_critical: chi_square_quantile(dof as f64, Z_ONE_SIDED),
        mean_statistic: None,
        mean_critical: chi_square_quantile(d as f64, Z_ONE_SIDED),
        agrees: false,
        success: None,
    };
    let Some((mean, cov)) = sample else { return out };
    for (c, std) in stds.iter().enumerate() {
        let u = axes.column(c).into_owned();
        let s2 = u.dot(&(cov * &u)).max(0.0);
        let lambda = std * std;
        let ratio = if lambda > 0.0 { s2 / lambda } else { f64::INFINITY };
        out.axes.push(AxisAgreement {
            axis: u.iter().copied().collect(),
            predicted_std_m: *std,
            sampled_std_m: s2.sqrt(),
            variance_ratio: if ratio.is_finite() { ratio } else { f64::MAX },
            ratio_interval: interval,
            within: ratio >= interval[0] && ratio <= interval[1],
        });
    }
    if let Some(chol) = pred.clone().cholesky() {
        let inv = chol.inverse();
        out.mean_statistic = Some(nf * mean.dot(&(&inv * mean)));
        let a = &inv * cov;
        let det = a.determinant();
        if det > 0.0 && n > d {
            out.likelihood_ratio = Some((nf - 1.0) * (a.trace() - det.ln() - d as f64));
        }
    }
    out.agrees = matches!((out.likelihood_ratio, out.mean_statistic), (Some(l), Some(m))
        if l <= out.likelihood_ratio_critical && m <= out.mean_critical);
    out
}

/// The covariance the linear model `lin` predicts for `spec` (m^2, restricted point coordinates).
pub fn predicted_covariance(lin: &LinearModel, spec: &DisturbanceModel) -> DMatrix<f64> {
    match spec.kind {
        DisturbanceKind::WhiteNoise => white_noise_covariance(lin, spec.variance, spec.sample_period_s, spec.horizon_s),
        DisturbanceKind::Held => held_disturbance_covariance(lin, spec.variance, spec.horizon_s),
        // A given torque has no covariance.
        DisturbanceKind::Constant | DisturbanceKind::Series => {
            let d = lin.output_map.nrows();
            DMatrix::zeros(d, d)
        }
    }
}

/// Run `spec.runs` simulations of the grasp of `model` at `pose` under the disturbance `spec`
/// (variance N^2 m^2, horizon and sample period s, seed) with the integration settings `options`
/// (its `record_every` is ignored: only the final states are kept), and compare the task point's
/// scatter with the linear predictions.
///
/// `progress` is called (from any thread) each time a run finishes, with stage `"Monte Carlo"`
/// and `done` the number of runs finished so far.
///
/// # Errors
/// Invalid settings ([`SimulationError::Invalid`]), or a grasp that cannot be realised or
/// linearised at `pose` ([`SimulationError::Infeasible`]). Runs that become infeasible on the way
/// are reported in [`MonteCarlo::failed_runs`], not as errors.
pub fn monte_carlo(
    model: &SystemModel,
    pose: &ObjectPose,
    spec: &DisturbanceModel,
    options: &SimulationOptions,
    progress: Progress<'_>,
) -> Result<MonteCarlo, SimulationError> {
    let Some(mc) = monte_carlo_cancellable(model, pose, spec, options, progress, &NEVER)? else {
        unreachable!("the request NEVER is never made")
    };
    Ok(mc)
}

/// [`monte_carlo`] that skips the runs left once `cancel` is set and then returns `Ok(None)`
/// (no statistics of an incomplete sample).
///
/// # Errors
/// As [`monte_carlo`].
pub fn monte_carlo_cancellable(
    model: &SystemModel,
    pose: &ObjectPose,
    spec: &DisturbanceModel,
    options: &SimulationOptions,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Result<Option<MonteCarlo>, SimulationError> {
    if spec.runs == 0 {
        return Err(Error::invalid("runs", "must be at least 1", format!("e.g. {PAPER_RUNS} (the paper)")).into());
    }
    let nq = model.hand.dof();
    // Validate the disturbance settings once, before any work.
    draw(spec, nq, options.step_s, 0)?;
    let analysis_options = AnalysisOptions {
        stiffness: StiffnessModel::Paper,
        convention: options.convention,
        variance: spec.variance,
        horizon_s: spec.horizon_s,
        sample_period_s: spec.sample_period_s,
        ..AnalysisOptions::default()
    };
    let data = analysis_data(model, pose, &analysis_options)?;
    let with_internal =
        linearize(model, &data.config, &data.system, &data.equilibrium, StiffnessModel::WithInternalForce)?;
    // The linear predictions first: one that overflows (a linearised grasp that diverges over the
    // horizon) is reported before any run, never written as NaN.
    let predicted: Vec<DMatrix<f64>> = if spec.kind.is_deterministic() {
        Vec::new()
    } else {
        [&data.linear, &with_internal].iter().map(|lin| predicted_covariance(lin, spec)).collect()
    };
    if predicted.iter().any(|c| !c.iter().all(|v| v.is_finite())) {
        return Err(Infeasibility::PredictionOverflow { horizon_s: spec.horizon_s }.into());
    }
    let start = start_at_rest(model, pose)?;
    let (task0, _) = task_point_and_map(model, &data.config);
    let start_point = [task0.x, task0.y, task0.z];
    let run_options = SimulationOptions { record_every: 0, ..*options };

    let finished = AtomicUsize::new(0);
    let run_count = if spec.kind.is_deterministic() { 1 } else { spec.runs };
    let runs: Vec<Option<Result<super::dynamics::Trajectory, Error>>> = (0..run_count)
        .into_par_iter()
        .map(|r| {
            if cancel.is_cancelled() {
                return None;
            }
            let out = draw(spec, nq, options.step_s, r)
                .and_then(|d| simulate(model, &start, &d, spec.horizon_s, &run_options));
            let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
            progress(ProgressUpdate { stage: "Monte Carlo", done: done as u64, total: run_count as u64 });
            Some(out)
        })
        .collect();
    let Some(runs) = runs.into_iter().collect::<Option<Vec<_>>>() else {
        return Ok(None);
    };

    let mut failed_runs = Vec::new();
    let mut friction_events = Vec::new();
    let mut displacements = Vec::new();
    for (r, run) in runs.into_iter().enumerate() {
        let tr = run?;
        if !tr.events.is_empty() {
            friction_events.push(RunEvents { run: r, events: tr.events.clone() });
        }
        match &tr.end {
            RunEnd::Completed { .. } => {
                if let Some(d) = task_displacement(model, &tr, &start_point) {
                    displacements.push(d);
                }
            }
            RunEnd::Stopped { time_s, reason } => {
                failed_runs.push(FailedRun { run: r, time_s: *time_s, reason: reason.clone() })
            }
        }
    }

    let oc = &data.controllability;
    let max_vector: DVector<f64> = oc.left_singular_vectors.column(0).into_owned();
    let n = displacements.len();
    let sample = if n >= 2 {
        let x = DMatrix::from_columns(&displacements);
        Some(mean_and_covariance(&x))
    } else {
        None
    };
    let sampled = sample.as_ref().map(|(m, c)| scatter(m, c, &max_vector));
    let linear_models = [(StiffnessModel::Paper, &data.linear), (StiffnessModel::WithInternalForce, &with_internal)];
    let (predictions, deterministic) = if spec.kind.is_deterministic() {
        let signal = draw(spec, nq, options.step_s, 0)?;
        let horizon_steps = super::disturbance::whole_steps(spec.horizon_s, options.step_s, "horizon_s")?;
        let nonlinear = displacements.first();
        let linear = linear_models
            .iter()
            .map(|(s, lin)| {
                let lr = linear_response(lin, &signal, options.step_s, horizon_steps);
                let diff = nonlinear.map_or(f64::INFINITY, |nl| (nl - &lr).norm());
                let scale = nonlinear.map_or(0.0, |nl| nl.norm());
                LinearResponse {
                    stiffness_model: *s,
                    displacement_m: lr.iter().copied().collect(),
                    difference_m: if diff.is_finite() { diff } else { f64::MAX },
                    relative_difference: (scale >= MIN_RELATIVE_DISPLACEMENT_M && diff.is_finite())
                        .then(|| diff / scale),
                }
            })
            .collect();
        let nonlinear_displacement_m = nonlinear.map(|d| d.iter().copied().collect());
        (Vec::new(), Some(DeterministicCheck { nonlinear_displacement_m, linear }))
    } else {
        let (_, basis) = crate::accuracy::precision::precision_subspace(model, &pose.rotation);
        let predictions = linear_models
            .iter()
            .zip(&predicted)
            .map(|((s, _), cov)| {
                let mut c = check(*s, cov, sample.as_ref().map(|(m, c)| (m, c)), n, &max_vector);
                if let (Some(b), Some(r)) = (&basis, model.task.clearance_m) {
                    c.success = Some(success_check(cov, b, &displacements, r));
                }
                c
            })
            .collect();
        (predictions, None)
    };
    Ok(Some(MonteCarlo {
        disturbance: spec.clone(),
        step_s: options.step_s,
        completed_runs: n,
        failed_runs,
        friction_events,
        start_task_point_m: start_point,
        displacements_m: displacements.iter().map(|d| d.iter().copied().collect()).collect(),
        condition_number: oc.condition_number,
        max_singular_vector: max_vector.iter().copied().collect(),
        sampled,
        predictions,
        deterministic,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accuracy::covariance::discretize;
    use crate::scenario;

    fn hexagon() -> (SystemModel, ObjectPose) {
        let loaded = scenario::load("hexagon", &[]).expect("built-in hexagon");
        let built = scenario::build(&loaded.scenario).expect("hexagon builds");
        (built.model, built.pose)
    }

    /// The paper's disturbance scaled down so the motion stays in the linear range.
    fn small(kind: DisturbanceKind, runs: usize, sample_period_s: f64) -> DisturbanceModel {
        DisturbanceModel {
            kind,
            variance: 0.02e-6,
            horizon_s: 0.01,
            sample_period_s,
            runs,
            seed: 11,
            ..DisturbanceModel::default()
        }
    }

    /// The linear model's response to one run's draws: `[dx; dxdot] <- Phi [dx; dxdot] + Gamma d_k`.
    fn linear_response(
        lin: &LinearModel,
        signal: &super::super::disturbance::DisturbanceSignal,
        h: f64,
    ) -> DVector<f64> {
        let m = lin.stiffness.nrows();
        let (phi, gamma) = discretize(lin, h * signal.period_steps as f64);
        let mut z = DVector::zeros(2 * m);
        for d in &signal.draws {
            z = &phi * z + &gamma * d;
        }
        &lin.output_map * z.rows(0, m)
    }

    #[test]
    fn runs_follow_the_linear_model_in_the_small_motion_limit() {
        // Same draws through the nonlinear simulation and the linear model: no sampling error, so
        // this checks the linearisation (and the simulation) run by run.
        let (model, pose) = hexagon();
        let data = analysis_data(&model, &pose, &AnalysisOptions::default()).unwrap();
        let lin_k = linearize(&model, &data.config, &data.system, &data.equilibrium, StiffnessModel::WithInternalForce)
            .unwrap();
        let start = start_at_rest(&model, &pose).unwrap();
        let (p0, _) = task_point_and_map(&model, &data.config);
        let h = 1e-4;
        for (kind, period) in [(DisturbanceKind::Held, 1e-3), (DisturbanceKind::WhiteNoise, 1e-3)] {
            let spec = small(kind, 4, period);
            let (mut worst_k, mut worst_paper) = (0.0f64, 0.0f64);
            for r in 0..spec.runs {
                let signal = draw(&spec, model.hand.dof(), h, r).unwrap();
                let tr = simulate(&model, &start, &signal, spec.horizon_s, &SimulationOptions::new(h, 0)).unwrap();
                let nl = task_displacement(&model, &tr, &[p0.x, p0.y, p0.z]).unwrap();
                let lk = linear_response(&lin_k, &signal, h);
                let lp = linear_response(&data.linear, &signal, h);
                worst_k = worst_k.max((&nl - &lk).norm() / nl.norm());
                worst_paper = worst_paper.max((&nl - &lp).norm() / nl.norm());
            }
            eprintln!(
                "{kind:?}: worst relative difference, with internal-force stiffness {worst_k:.2e}, paper {worst_paper:.2e}"
            );
            assert!(worst_k < 2e-3, "{kind:?}: nonlinear vs linear (with internal force) {worst_k:e}");
            // The paper's model leaves out a stiffness that acts within the horizon.
            assert!(worst_paper > 10.0 * worst_k);
        }
    }

    #[test]
    fn spatial_runs_follow_the_linear_model_in_the_small_motion_limit() {
        // The spatial built-in under gravity: 3-D rotations in the integrator, G from finite
        // differences and the internal-force stiffness, checked run by run without sampling error.
        let loaded = scenario::load("three_finger_prism", &[]).expect("built-in");
        let built = scenario::build(&loaded.scenario).expect("builds");
        let (model, pose) = (built.model, built.pose);
        let options = AnalysisOptions { stiffness: StiffnessModel::WithInternalForce, ..AnalysisOptions::default() };
        let data = analysis_data(&model, &pose, &options).unwrap();
        let start = start_at_rest(&model, &pose).unwrap();
        let (p0, _) = task_point_and_map(&model, &data.config);
        let h = 1e-4;
        let spec = small(DisturbanceKind::WhiteNoise, 3, 1e-3);
        for r in 0..spec.runs {
            let signal = draw(&spec, model.hand.dof(), h, r).unwrap();
            let tr = simulate(&model, &start, &signal, spec.horizon_s, &SimulationOptions::new(h, 0)).unwrap();
            let nl = task_displacement(&model, &tr, &[p0.x, p0.y, p0.z]).unwrap();
            let lin = linear_response(&data.linear, &signal, h);
            let rel = (&nl - &lin).norm() / nl.norm();
            assert!(rel < 2e-3, "run {r}: nonlinear vs linear {rel:e}");
        }
    }

    #[test]
    fn a_zero_constant_torque_reports_no_relative_difference() {
        let (model, pose) = hexagon();
        let spec = DisturbanceModel {
            kind: DisturbanceKind::Constant,
            torque_nm: vec![0.0; 4],
            horizon_s: 0.01,
            ..DisturbanceModel::default()
        };
        let mc = monte_carlo(&model, &pose, &spec, &SimulationOptions::new(1e-4, 0), &|_| {}).unwrap();
        let det = mc.deterministic.unwrap();
        for l in &det.linear {
            assert!(l.difference_m < 1e-15, "{l:?}");
            assert_eq!(l.relative_difference, None, "{l:?}");
        }
    }

    #[test]
    fn a_small_constant_torque_follows_the_linear_response() {
        // One deterministic run against the linear model's exact response to the same torque. The
        // difference is the model's nonlinearity, of second order in the amplitude: the relative
        // difference must halve when the torque halves (which also shows it is not an offset, a
        // wrong sign or a wrong gain, which would not scale), and be small at this amplitude.
        let (model, pose) = hexagon();
        let opts = SimulationOptions::new(1e-4, 0);
        let direction = [1.0, -0.5, 0.7, 0.3];
        let relative = |amplitude: f64| {
            let spec = DisturbanceModel {
                kind: DisturbanceKind::Constant,
                torque_nm: direction.iter().map(|d| d * amplitude).collect(),
                horizon_s: 0.01,
                ..DisturbanceModel::default()
            };
            let mc = monte_carlo(&model, &pose, &spec, &opts, &|_| {}).unwrap();
            assert_eq!((mc.completed_runs, mc.predictions.len()), (1, 0));
            let det = mc.deterministic.unwrap();
            assert_eq!(det.linear[1].stiffness_model, StiffnessModel::WithInternalForce);
            let nl = det.nonlinear_displacement_m.unwrap();
            (det.linear[1].relative_difference.unwrap(), det.linear[0].relative_difference.unwrap(), nl)
        };
        let (r1, paper1, nl1) = relative(2e-4);
        let (r2, _, nl2) = relative(1e-4);
        eprintln!(
            "relative difference (with internal force) {r1:.3e} at 2e-4 N m, {r2:.3e} at 1e-4 N m; paper {paper1:.3e}; |dx| {:.3e} m",
            nl1.iter().map(|v| v * v).sum::<f64>().sqrt()
        );
        assert!((r2 / r1 - 0.5).abs() < 0.1, "not second order: {r1:e} -> {r2:e}");
        // Its size: the nonlinear terms (J, E and W turning with the pose) are of relative order
        // |dx| / L, L the grasp's length scale (the hexagon's 1-2 cm): below |dx| / 1 cm.
        let dx = nl1.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(r1 < dx / 0.01, "{r1:e} vs {:e}", dx / 0.01);
        // The response itself is linear to that order.
        let ratio = nl1[0] / nl2[0];
        assert!((ratio - 2.0).abs() < 2.0 * r1 + 1e-9, "{ratio}");
    }

    #[test]
    fn sample_covariance_agrees_with_the_prediction_within_sampling_error() {
        let (model, pose) = hexagon();
        let opts = SimulationOptions::new(1e-4, 0);
        for (kind, period) in [(DisturbanceKind::WhiteNoise, 1e-3), (DisturbanceKind::Held, 1e-3)] {
            let spec = small(kind, 120, period);
            let mc = monte_carlo(&model, &pose, &spec, &opts, &|_| {}).unwrap();
            assert_eq!(mc.completed_runs, 120);
            assert!(mc.failed_runs.is_empty() && mc.friction_events.is_empty());
            let with_k = &mc.predictions[1];
            assert_eq!(with_k.stiffness_model, StiffnessModel::WithInternalForce);
            let paper = &mc.predictions[0];
            eprintln!(
                "{kind:?}: variance ratios (sampled/predicted) with internal force {:?}, paper {:?}; LR {:?} / {:.2}",
                with_k.axes.iter().map(|a| a.variance_ratio).collect::<Vec<_>>(),
                paper.axes.iter().map(|a| a.variance_ratio).collect::<Vec<_>>(),
                with_k.likelihood_ratio,
                with_k.likelihood_ratio_critical
            );
            assert!(with_k.agrees, "{with_k:?}");
            assert!(with_k.axes.iter().all(|a| a.within), "{:?}", with_k.axes);
        }
    }

    /// The hexagon with every finger replaced by a random redundant one (3 joints, planar).
    fn redundant_hexagon() -> (SystemModel, ObjectPose) {
        let (model, pose) = hexagon();
        let mut r = crate::testing::rng(5);
        (crate::testing::with_redundant_fingers(&mut r, &model, &pose), pose)
    }

    #[test]
    fn redundant_runs_follow_the_linear_model_in_the_small_motion_limit() {
        // Same draws through the nonlinear simulation (joint angles and self-motion in the state)
        // and the linear model with state (x_O, s): no sampling error, run by run.
        let (model, pose) = redundant_hexagon();
        let data = analysis_data(&model, &pose, &AnalysisOptions::default()).unwrap();
        assert!(data.config.self_motion_dim() > 0);
        let lin_k = linearize(&model, &data.config, &data.system, &data.equilibrium, StiffnessModel::WithInternalForce)
            .unwrap();
        let start = start_at_rest(&model, &pose).unwrap();
        let (p0, _) = task_point_and_map(&model, &data.config);
        let h = 1e-4;
        let spec = small(DisturbanceKind::WhiteNoise, 4, 1e-3);
        let mut worst = 0.0f64;
        for r in 0..spec.runs {
            let signal = draw(&spec, model.hand.dof(), h, r).unwrap();
            let tr = simulate(&model, &start, &signal, spec.horizon_s, &SimulationOptions::new(h, 0)).unwrap();
            assert!(tr.completed(), "{:?}", tr.end);
            let nl = task_displacement(&model, &tr, &[p0.x, p0.y, p0.z]).unwrap();
            let lk = linear_response(&lin_k, &signal, h);
            worst = worst.max((&nl - &lk).norm() / nl.norm());
        }
        eprintln!("redundant: worst relative difference to the linear model {worst:.2e}");
        assert!(worst < 2e-3, "nonlinear vs linear (with internal force) {worst:e}");
    }

    #[test]
    fn redundant_sample_covariance_agrees_with_the_prediction_within_sampling_error() {
        let (model, pose) = redundant_hexagon();
        let opts = SimulationOptions::new(1e-4, 0);
        // Seed 12: with `small`'s seed 11 the 120 draws are a sampling outlier for this scene: the
        // linear model's own responses to them (no simulation) fail the likelihood-ratio test
        // too (10.1 > 7.78), while seeds 12 and 13 and 3000 runs of seed 11 pass it.
        let spec = DisturbanceModel { seed: 12, ..small(DisturbanceKind::WhiteNoise, 120, 1e-3) };
        let mc = monte_carlo(&model, &pose, &spec, &opts, &|_| {}).unwrap();
        assert_eq!(mc.completed_runs, 120, "{:?}", mc.failed_runs);
        let with_k = &mc.predictions[1];
        assert_eq!(with_k.stiffness_model, StiffnessModel::WithInternalForce);
        eprintln!(
            "redundant: variance ratios (sampled/predicted) {:?}; LR {:?} / {:.2}",
            with_k.axes.iter().map(|a| a.variance_ratio).collect::<Vec<_>>(),
            with_k.likelihood_ratio,
            with_k.likelihood_ratio_critical
        );
        assert!(with_k.agrees, "{with_k:?}");
        assert!(with_k.axes.iter().all(|a| a.within), "{:?}", with_k.axes);
    }

    #[test]
    fn same_seed_gives_bit_identical_results_on_any_thread_count() {
        let (model, pose) = hexagon();
        let spec = DisturbanceModel { runs: 6, horizon_s: 0.002, sample_period_s: 1e-4, ..DisturbanceModel::default() };
        let opts = SimulationOptions::new(1e-4, 0);
        let run_on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let calls = AtomicUsize::new(0);
            let most = AtomicUsize::new(0);
            let mc = pool
                .install(|| {
                    monte_carlo(&model, &pose, &spec, &opts, &|u| {
                        assert_eq!((u.stage, u.total), ("Monte Carlo", spec.runs as u64));
                        calls.fetch_add(1, Ordering::Relaxed);
                        most.fetch_max(u.done as usize, Ordering::Relaxed);
                    })
                })
                .unwrap();
            assert_eq!(calls.load(Ordering::Relaxed), spec.runs);
            assert_eq!(most.load(Ordering::Relaxed), spec.runs);
            serde_json::to_string(&mc).unwrap()
        };
        let one = run_on(1);
        assert_eq!(one, run_on(3));
        assert_eq!(one, run_on(1));
        assert!(one.contains("\"seed\":1") && !one.contains("NaN") && !one.contains("null,\"predictions\""));
    }

    #[test]
    fn a_cancelled_simulation_skips_the_runs_left_and_returns_no_statistics() {
        let (model, pose) = hexagon();
        let spec =
            DisturbanceModel { runs: 40, horizon_s: 0.002, sample_period_s: 1e-4, ..DisturbanceModel::default() };
        let opts = SimulationOptions::new(1e-4, 0);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let cancel = Cancel::new();
        let most = AtomicUsize::new(0);
        let mc = pool.install(|| {
            monte_carlo_cancellable(
                &model,
                &pose,
                &spec,
                &opts,
                &|u| {
                    most.fetch_max(u.done as usize, Ordering::Relaxed);
                    cancel.cancel();
                },
                &cancel,
            )
        });
        assert!(mc.unwrap().is_none());
        // The two workers finish the runs they hold, then skip the rest.
        assert!((1..=2).contains(&most.into_inner()));
        // Never cancelled: the result of `monte_carlo`, bit for bit.
        let spec = DisturbanceModel { runs: 4, ..spec };
        let a = monte_carlo_cancellable(&model, &pose, &spec, &opts, &|_| {}, &Cancel::new()).unwrap().unwrap();
        let b = monte_carlo(&model, &pose, &spec, &opts, &|_| {}).unwrap();
        assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
    }

    #[test]
    fn bad_settings_are_errors_not_panics() {
        let (model, pose) = hexagon();
        let opts = SimulationOptions::new(1e-4, 0);
        let mut spec = DisturbanceModel { runs: 0, ..DisturbanceModel::default() };
        assert!(matches!(monte_carlo(&model, &pose, &spec, &opts, &|_| {}), Err(SimulationError::Invalid(_))));
        spec.runs = 2;
        spec.sample_period_s = 1.5e-4;
        assert!(matches!(monte_carlo(&model, &pose, &spec, &opts, &|_| {}), Err(SimulationError::Invalid(_))));
        let far = ObjectPose { position: pose.position + nalgebra::Vector3::new(0.0, 0.2, 0.0), ..pose };
        spec.sample_period_s = 1e-4;
        assert!(matches!(monte_carlo(&model, &far, &spec, &opts, &|_| {}), Err(SimulationError::Infeasible(_))));
    }

    /// The runs of built-in `name` at its disturbance with `runs` runs and variance `variance`,
    /// checked against the predicted success probability (internal-force stiffness, the model
    /// the runs follow) at the clearances the prediction gives 10 %, 50 % and 90 %.
    fn success_at_three_clearances(name: &str, runs: usize, variance: f64) {
        use crate::accuracy::success::{clearance_for_probability, precision_covariance};
        let loaded = scenario::load(name, &[]).expect("built-in");
        let built = scenario::build(&loaded.scenario).expect("builds");
        let spec = DisturbanceModel { runs, variance, ..built.disturbance() };
        let mc = monte_carlo(&built.model, &built.pose, &spec, &built.simulation_options(), &|_| {}).unwrap();
        assert_eq!(mc.completed_runs, runs, "{:?}", mc.failed_runs);
        let pred = &mc.predictions[1];
        assert_eq!(pred.stiffness_model, StiffnessModel::WithInternalForce);
        let d = pred.predicted.covariance_m2.len();
        let cov = DMatrix::from_fn(d, d, |i, j| pred.predicted.covariance_m2[i][j]);
        let (_, basis) = crate::accuracy::precision::precision_subspace(&built.model, &built.pose.rotation);
        let basis = basis.expect("a precision subspace in the motion");
        let cov_k = precision_covariance(&cov, &basis);
        eprintln!(
            "{name}: variance ratios {:?} (interval {:?}), agrees {}, mean {:?}, period {}",
            pred.axes.iter().map(|a| a.variance_ratio).collect::<Vec<_>>(),
            pred.axes.first().map(|a| a.ratio_interval),
            pred.agrees,
            mc.sampled.as_ref().map(|s| s.mean_m.clone()),
            spec.sample_period_s
        );
        let samples: Vec<DVector<f64>> = mc.displacements_m.iter().map(|v| DVector::from_vec(v.clone())).collect();
        for p in [0.1, 0.5, 0.9] {
            let r = clearance_for_probability(&cov_k, p);
            let s = success_check(&cov, &basis, &samples, r);
            eprintln!(
                "{name}: clearance {:.4e} m: predicted {:.4}, runs {}/{} = {:.3}, Wilson 95 % [{:.3}, {:.3}]",
                r,
                s.predicted_probability,
                s.runs_within,
                s.runs,
                s.fraction,
                s.wilson_interval[0],
                s.wilson_interval[1]
            );
            assert!((s.predicted_probability - p).abs() < 1e-9);
            assert!(s.agrees, "{name} at {p}: {s:?}");
        }
    }

    #[test]
    fn hexagon_success_probability_lies_in_the_monte_carlo_interval() {
        // Precision axis: the interval probability (erf).
        success_at_three_clearances("hexagon", 800, 0.02e-6);
    }

    #[test]
    fn trifinger_peg_success_probability_lies_in_the_monte_carlo_interval() {
        // Precision plane: the disc probability.
        success_at_three_clearances("trifinger_peg", 200, 0.02e-6);
    }

    #[test]
    fn wilson_interval_matches_its_closed_form() {
        // 0 of n: [0, z^2 / (n + z^2)]; n of n: [n / (n + z^2), 1].
        let z = Z_TWO_SIDED;
        let w = wilson_interval(0, 50, z);
        assert!(w[0].abs() < 1e-15 && (w[1] - z * z / (50.0 + z * z)).abs() < 1e-15, "{w:?}");
        let w = wilson_interval(50, 50, z);
        assert!((w[0] - 50.0 / (50.0 + z * z)).abs() < 1e-15 && w[1] == 1.0, "{w:?}");
        // 50 of 100: symmetric about 1/2, half-width z sqrt(1/400 + z^2/40000) / (1 + z^2/100).
        let w = wilson_interval(50, 100, z);
        let half = z * (0.25f64 / 100.0 + z * z / 40000.0).sqrt() / (1.0 + z * z / 100.0);
        assert!((w[0] - (0.5 - half)).abs() < 1e-15 && (w[1] - (0.5 + half)).abs() < 1e-15);
    }

    #[test]
    fn wilson_hilferty_is_close_to_tabulated_quantiles() {
        // chi^2 tables: 49 dof at 2.5 % and 97.5 %, 3 dof at 95 %.
        assert!((chi_square_quantile(49.0, -Z_TWO_SIDED) / 31.555 - 1.0).abs() < 0.005);
        assert!((chi_square_quantile(49.0, Z_TWO_SIDED) / 70.222 - 1.0).abs() < 0.005);
        assert!((chi_square_quantile(3.0, Z_ONE_SIDED) / 7.815 - 1.0).abs() < 0.01);
    }
}
