//! `dynshape robustness`: the grasp re-analysed over models perturbed by the scenario's
//! `[uncertainty]` ([`crate::robustness`]), the distributions of `c`, of the precision angle and
//! of the success probability, the share of perturbed grasps that stay feasible, its figure, its
//! JSON and its summary; and the robust statistic by which `plan.robust` re-ranks a plan's rows.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;
use serde_json::json;

use super::command::{CommandError, CommandResult, Hooks, Input, Outcome, infeasible_notes, load, write_json};
use crate::budget::{Estimate, cost};
use crate::report::json::with_provenance;
use crate::report::{self, Provenance, ReportError};
use crate::robustness::{
    Distributions, DrawResult, Nominal, RobustRanking, RunSettings, Spread, Uncertainty, distributions, draw_result,
};
use crate::scenario::BuiltScenario;
use crate::simulation::disturbance::DisturbanceKind;

/// A request of `dynshape robustness`.
#[derive(Debug, Clone)]
pub struct RobustnessRequest {
    /// The scenario and its overrides.
    pub input: Input,
    /// The number of perturbed models (sets `uncertainty.draws`).
    pub draws: Option<usize>,
    /// The seed of the draws (sets `uncertainty.seed`).
    pub seed: Option<u64>,
    /// Whether the JSON is wanted (it is made anyway when `out` is given).
    pub json: bool,
    /// Write the figure of the distributions and `robustness.json` into this directory.
    pub out: Option<PathBuf>,
}

/// What `dynshape robustness` gives.
#[derive(Debug, Clone, Serialize)]
pub struct Robustness {
    /// The standard deviations drawn from.
    pub uncertainty: Uncertainty,
    /// The seed of the draws.
    pub seed: u64,
    /// The success probability is the held-disturbance prediction's (`disturbance.kind =
    /// "held"`), else the white-noise one's.
    pub success_model: &'static str,
    /// The nominal model's analysis (draw index 0 is the first perturbed one; this one is not
    /// perturbed).
    pub nominal: DrawResult,
    /// The distributions over the feasible draws, and the share of feasible draws.
    pub distributions: Distributions,
    /// Every draw, in draw order.
    pub per_draw: Vec<DrawResult>,
}

/// Re-analyse the request's scenario over `uncertainty.draws` perturbed models (in parallel;
/// `hooks.progress` counts the draws). The nominal grasp's infeasibility is the outcome
/// [`Outcome::Infeasible`] (the draws are still reported); an infeasible draw is counted.
///
/// # Errors
/// The scenario does not load (a bad `[uncertainty]` field is named), the draws are past the
/// work or memory budget, or a file cannot be written.
pub fn robustness(
    request: &RobustnessRequest,
    hooks: Hooks<'_>,
) -> Result<CommandResult<Option<Robustness>>, CommandError> {
    let start = Instant::now();
    let mut extra = Vec::new();
    if let Some(d) = request.draws {
        extra.push(format!("uncertainty.draws={d}"));
    }
    if let Some(s) = request.seed {
        extra.push(format!("uncertainty.seed={s}"));
    }
    let (loaded, built) = load(&request.input, &extra)?;
    let origin = &loaded.origin;
    let spec = &built.resolved.uncertainty;
    check_budget(&built, spec.draws, "uncertainty.draws").map_err(|e| CommandError::invalid(origin, e))?;
    let Some(value) = run_scenario(&built, spec.draws, spec.seed, hooks)? else {
        return Ok(CommandResult::interrupted(None));
    };
    let elapsed_s = start.elapsed().as_secs_f64();
    let figures = match &request.out {
        Some(dir) => robustness_figures(&value, &built.resolved.name, dir)?,
        None => Vec::new(),
    };
    let json = if request.json || request.out.is_some() {
        report::check_finite("robustness", &value).map_err(ReportError::from)?;
        let mut v = with_provenance(&Provenance::new(&loaded, &built), json!({ "robustness": &value }))
            .map_err(ReportError::from)?;
        v["elapsed_s"] = json!(elapsed_s);
        if request.out.is_some() {
            v["figures"] = json!(figures);
        }
        if let Some(dir) = &request.out {
            write_json(dir, "robustness.json", &v)?;
        }
        Some(v)
    } else {
        None
    };
    let mut summary = summary(origin, &value, elapsed_s);
    for f in &figures {
        let _ = writeln!(summary, "wrote {f}");
    }
    let mut notes = Vec::new();
    if value.uncertainty.is_zero() {
        notes.push(format!(
            "{origin}: the scenario gives no [uncertainty] (every standard deviation is 0): every draw is the nominal model"
        ));
    }
    let outcome = if value.nominal.feasible {
        Outcome::Done
    } else {
        let a = super::analyze::analyze_scenario(&built);
        notes.extend(infeasible_notes(origin, &a.reasons));
        Outcome::Infeasible
    };
    Ok(CommandResult { outcome, value: Some(value), json, summary, figures, notes })
}

/// Check the work and memory of `draws` analyses of `built`'s grasp (setting `field`) against
/// the scenario's limits.
fn check_budget(built: &BuiltScenario, draws: usize, field: &str) -> Result<(), crate::Error> {
    let contacts = built.model.contacts.len() as u64;
    let bytes = cost::ROBUSTNESS_DRAW_BYTES + contacts * cost::ROBUSTNESS_DRAW_BYTES_PER_CONTACT;
    built.resolved.limits.budget().check(
        field,
        Estimate::items(Some(draws as u64), cost::ROBUSTNESS_DRAW, bytes),
        &format!("give fewer draws (now {draws})"),
    )
}

/// The nominal analysis and `draws` perturbed ones of `built` (its `[uncertainty]`) from `seed`;
/// `None` when `hooks.cancel` stopped the run.
///
/// # Errors
/// None yet; a [`CommandError`] for the callers' sake.
pub fn run_scenario(
    built: &BuiltScenario,
    draws: usize,
    seed: u64,
    hooks: Hooks<'_>,
) -> Result<Option<Robustness>, CommandError> {
    // The draws report c, the precision angle and the success probability: no classical metrics
    // (a hull enumeration per analysis).
    let options = crate::analysis::AnalysisOptions { classical_metrics: false, ..built.analysis_options() };
    let a = crate::analysis::analyze(&built.model, &built.pose, &options);
    let held = built.disturbance().kind == DisturbanceKind::Held;
    let nominal_perturbation = crate::robustness::Perturbation {
        object_mass_kg: built.model.object.mass,
        object_inertia_factor: 1.0,
        object_com_shift_m: vec![0.0; built.model.restriction.dimension.point_dim()],
        mu: built.model.contacts.iter().map(|c| c.mu).collect(),
        contact_shift_m: vec![0.0; built.model.contacts.len()],
    };
    let nominal_result = draw_result(0, &a, held, nominal_perturbation);
    let nominal =
        Nominal { model: &built.model, pose: &built.pose, options: &options, joint_angles: a.joint_angles.as_deref() };
    let settings = RunSettings { uncertainty: &built.uncertainty, seed, draws, held };
    let Some(per_draw) = crate::robustness::run(&nominal, &settings, hooks.progress, hooks.cancel) else {
        return Ok(None);
    };
    let distributions = distributions(&per_draw, built.model.task.clearance_m.is_some());
    Ok(Some(Robustness {
        uncertainty: built.uncertainty,
        seed,
        success_model: if held { "held" } else { "white_noise" },
        nominal: nominal_result,
        distributions,
        per_draw,
    }))
}

/// The robust statistic of one plan row (`plan.robust`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowRobustness {
    /// The quantile of `c` over the draws, an infeasible draw counting as 0.
    pub condition_number_quantile: f64,
    /// The quantile's level.
    pub quantile: f64,
    /// The draws.
    pub draws: usize,
    /// The seed of the draws.
    pub seed: u64,
    /// The share of feasible draws.
    pub feasible_fraction: f64,
}

/// The robust statistic of every row of a plan: the scenario `(origin, text)` with `overrides`
/// and each row's `analyze_overrides`, re-analysed over `ranking.draws` perturbed models.
/// `None` when `hooks.cancel` stopped it.
///
/// # Errors
/// A row's scenario does not load, or the draws are past the budget (`plan.robust.draws`).
pub fn row_robustness(
    (origin, text, overrides): (&str, &str, &[String]),
    rows: &[&[String]],
    ranking: &RobustRanking,
    hooks: Hooks<'_>,
) -> Result<Option<Vec<RowRobustness>>, CommandError> {
    let mut out = Vec::with_capacity(rows.len());
    for (k, row) in rows.iter().enumerate() {
        let all: Vec<String> = overrides.iter().chain(row.iter()).cloned().collect();
        let (_, built) = super::command::load_text(origin, text, &all)?;
        let total = ranking.draws.saturating_mul(rows.len());
        check_budget(&built, total, "plan.robust.draws").map_err(|e| CommandError::invalid(origin, e))?;
        let progress = |u: crate::progress::ProgressUpdate<'_>| {
            (hooks.progress)(crate::progress::ProgressUpdate {
                stage: "robust ranking",
                done: (k * ranking.draws) as u64 + u.done,
                total: total as u64,
            })
        };
        let Some(r) = run_scenario(&built, ranking.draws, ranking.seed, Hooks { progress: &progress, ..hooks })? else {
            return Ok(None);
        };
        out.push(RowRobustness {
            condition_number_quantile: crate::robustness::robust_condition_number(&r.per_draw, ranking.quantile),
            quantile: ranking.quantile,
            draws: ranking.draws,
            seed: ranking.seed,
            feasible_fraction: r.distributions.feasible_fraction,
        });
    }
    Ok(Some(out))
}

/// The order of rows by their robust statistic, largest first, ties by the given order.
pub fn robust_order(stats: &[RowRobustness]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..stats.len()).collect();
    order.sort_by(|a, b| stats[*b].condition_number_quantile.total_cmp(&stats[*a].condition_number_quantile));
    order
}

/// `a, b, c` of a spread's quantiles, or `none` when it is empty.
fn quantile_text(s: &Spread, scale: f64, digits: usize) -> String {
    if s.count == 0 {
        return "none feasible".into();
    }
    let q: Vec<String> = s.quantiles.iter().map(|v| format!("{:.*}", digits, v * scale)).collect();
    format!("{} (mean {:.*})", q.join(" / "), digits, s.mean.unwrap_or(0.0) * scale)
}

/// The readable summary of a robustness run.
fn summary(origin: &str, r: &Robustness, elapsed_s: f64) -> String {
    let d = &r.distributions;
    let mut s = String::new();
    let _ = writeln!(s, "{origin}: robustness over {} perturbed models (seed {})", d.draws, r.seed);
    let u = &r.uncertainty;
    let _ = writeln!(
        s,
        "  standard deviations: object mass {} kg, centre of mass {:?} m, inertia {} %, mu {}, contact position {} m, joint offsets {} rad, link masses {} %",
        u.object_mass_kg,
        u.object_com_m,
        u.object_inertia_rel * 100.0,
        u.mu,
        u.contact_position_m,
        u.joint_offset_rad,
        u.link_mass_rel * 100.0
    );
    let nominal_c = r.nominal.condition_number.map_or("none".to_string(), |c| format!("{c:.4}"));
    let _ = writeln!(
        s,
        "  nominal: {}, c = {nominal_c}, precision angle {}",
        if r.nominal.feasible { "feasible" } else { "INFEASIBLE" },
        r.nominal.precision_angle_deg.map_or("none".to_string(), |a| format!("{a:.2} deg"))
    );
    let _ = writeln!(s, "  feasible: {} of {} draws ({:.1} %)", d.feasible, d.draws, 100.0 * d.feasible_fraction);
    let _ = writeln!(s, "  quantiles 5 / 25 / 50 / 75 / 95 % over the feasible draws:");
    let _ = writeln!(s, "    c:                    {}", quantile_text(&d.condition_number, 1.0, 4));
    let _ = writeln!(s, "    precision angle, deg: {}", quantile_text(&d.precision_angle_deg, 1.0, 2));
    if let Some(p) = &d.success_probability {
        let _ = writeln!(s, "    success probability ({}), %: {}", r.success_model, quantile_text(p, 100.0, 2));
    }
    for (field, n) in &d.infeasible_reasons {
        let _ = writeln!(s, "  infeasible draws naming `{field}`: {n}");
    }
    let _ = writeln!(s, "  elapsed: {elapsed_s:.2} s");
    s
}

/// The figure of a robustness run (`dynshape robustness --out`): histograms of `c`, of the
/// precision angle and (with a clearance) of the success probability over the feasible draws,
/// the nominal values marked, as `<out>/robustness.{svg,png}`. Returns the files written.
///
/// # Errors
/// The directory or a file cannot be written, or a build without figures.
fn robustness_figures(r: &Robustness, name: &str, out: &std::path::Path) -> Result<Vec<String>, CommandError> {
    #[cfg(feature = "figures")]
    {
        use crate::figures::{HistogramPanel, RobustnessData, robustness_figure};
        let feasible: Vec<&crate::robustness::DrawResult> = r.per_draw.iter().filter(|d| d.feasible).collect();
        let mut panels = vec![
            HistogramPanel {
                label: "condition number c".into(),
                values: feasible.iter().filter_map(|d| d.condition_number).collect(),
                nominal: r.nominal.condition_number,
            },
            HistogramPanel {
                label: "angle to the precision axis or plane [deg]".into(),
                values: feasible.iter().filter_map(|d| d.precision_angle_deg).collect(),
                nominal: r.nominal.precision_angle_deg,
            },
        ];
        if r.distributions.success_probability.is_some() {
            panels.push(HistogramPanel {
                label: format!("success probability ({})", r.success_model.replace('_', " ")),
                values: feasible.iter().filter_map(|d| d.success_probability).collect(),
                nominal: r.nominal.success_probability,
            });
        }
        let d = &r.distributions;
        let notes = vec![
            format!("{} draws, seed {}", d.draws, r.seed),
            format!("{} feasible ({:.1} %)", d.feasible, 100.0 * d.feasible_fraction),
            "histograms: feasible draws".into(),
        ];
        let data = RobustnessData { title: format!("{name}: robustness to model error"), panels, notes };
        let paths = robustness_figure(&data, out, "robustness")?;
        Ok([paths.svg, paths.png].iter().map(|p| p.display().to_string()).collect())
    }
    #[cfg(not(feature = "figures"))]
    return Err(super::draw::no_figures((r, name, out)));
}
