//! From a scenario's sections to the settings types of the layers below: the analysis
//! ([`crate::analysis::AnalysisOptions`]), the simulation ([`crate::simulation::dynamics::SimulationOptions`], [`DisturbanceModel`]) and the
//! planner ([`PlanSettings`], [`RefineSettings`]).
//!
//! The layers check the physical meaning of their own settings and name the fields of their own
//! types (`variance`, `contact_step`); this module turns those names into the scenario's field
//! paths (`disturbance.variance`, `plan.contact_step`) and checks what only makes sense in a
//! scenario file (one field bounded by another, grids given as range and step). The defaults live
//! in the layers (e.g. [`crate::planner::planar::space::paper`]); the schema refers to them.

use super::assets::{AssetRoot, FileKind, read_asset_as, text_of};
use super::schema::{DisturbanceSpec, GraspSpec, InternalForceRuleName, PlanSpec, Scenario};
use crate::budget::{self, Estimate, WorkBudget, cost};
use crate::error::Error;
use crate::grasp::grip::InternalForceRule;
use crate::object::ObjectModel;
use crate::planner::planar::space::{PlanSettings, contact_candidate_count, grid_nodes};
use crate::planner::refine::RefineSettings;
use crate::robustness::{MAX_DRAWS, RobustRanking};
use crate::simulation::DisturbanceModel;
use crate::simulation::disturbance::{DisturbanceKind, TorqueSeries};
use crate::system::SystemModel;

/// Largest accepted force, N: the internal force and the grip force. A robot hand
/// squeezes with at most a few hundred newtons; absurd forces overflow the friction margins
/// (1e300 N printed a margin of -inf).
pub const MAX_FORCE_N: f64 = 1e6;

/// `e` with its field renamed by `path` (a layer's field name to a scenario field path).
fn renamed(e: Error, path: impl Fn(&str) -> String) -> Error {
    match e {
        Error::InvalidField { field, reason, fix } => Error::InvalidField { field: path(&field), reason, fix },
        Error::Geometry { field, reason } => Error::Geometry { field: path(&field), reason },
    }
}

/// A field of [`DisturbanceModel`] as its path in the scenario.
fn disturbance_field(field: &str) -> String {
    format!("disturbance.{field}")
}

/// A field of [`PlanSettings`] or [`RefineSettings`] as its path in the scenario.
fn plan_field(field: &str) -> String {
    match field {
        "max_evaluations" => "plan.refine_evaluations".into(),
        "starts" => "plan.refine_starts".into(),
        other => format!("plan.{other}"),
    }
}

/// The simulation's disturbance model of a `[disturbance]` section (not yet validated).
pub fn disturbance_model(spec: &DisturbanceSpec) -> DisturbanceModel {
    DisturbanceModel {
        kind: spec.kind,
        variance: spec.variance,
        horizon_s: spec.horizon_s,
        sample_period_s: spec.sample_period_s,
        runs: spec.runs,
        seed: spec.seed,
        torque_nm: spec.torque.clone().unwrap_or_default(),
        series: None,
    }
}

/// The internal-force rule of a `[grasp]` section; errors name the scenario field.
pub fn internal_force_rule(spec: &GraspSpec) -> Result<InternalForceRule, Error> {
    match (spec.internal_force_rule, spec.grip_force) {
        (InternalForceRuleName::PairwiseSqueeze, None) => Ok(InternalForceRule::PairwiseSqueeze),
        (InternalForceRuleName::PairwiseSqueeze, Some(g)) => Err(Error::invalid(
            "grasp.grip_force",
            format!("a grip force ({g} N) is only used by internal_force_rule = \"max_margin\""),
            "set grasp.internal_force_rule = \"max_margin\", or remove grasp.grip_force",
        )),
        (InternalForceRuleName::MaxMargin, None) => Err(Error::invalid(
            "grasp.grip_force",
            "internal_force_rule = \"max_margin\" needs the grip force (the sum of the contacts' normal forces)",
            "give grasp.grip_force in N, e.g. 20",
        )),
        (InternalForceRuleName::MaxMargin, Some(g)) if g > MAX_FORCE_N && g.is_finite() => Err(Error::invalid(
            "grasp.grip_force",
            format!("{g:e} N is past the plausible bound {:e} N", MAX_FORCE_N),
            format!("give a value <= {:e} N", MAX_FORCE_N),
        )),
        (InternalForceRuleName::MaxMargin, Some(g)) if g.is_finite() && g > 0.0 => {
            Ok(InternalForceRule::MaxMargin { grip_force_n: g })
        }
        (InternalForceRuleName::MaxMargin, Some(g)) => Err(Error::invalid(
            "grasp.grip_force",
            format!("must be a positive number of N, got {g}"),
            "give a grip force > 0 N, e.g. 20",
        )),
    }
}

/// Validate a `[disturbance]` section whose files are read from the current directory; errors
/// name the scenario field. See [`validated_disturbance_of`].
pub fn validated_disturbance(spec: &DisturbanceSpec) -> Result<DisturbanceModel, Error> {
    validated_disturbance_of(spec, &AssetRoot::default(), None)
}

/// Validate a `[disturbance]` section, reading `series_file` from `assets`, and (when
/// `n_joints` is given) check that the torque vector or the series has one entry per joint of the
/// hand. Errors name the scenario field; a series' errors also name the file, line and column.
pub fn validated_disturbance_of(
    spec: &DisturbanceSpec,
    assets: &AssetRoot,
    n_joints: impl Into<Option<usize>>,
) -> Result<DisturbanceModel, Error> {
    let mut model = disturbance_model(spec);
    if let Some(path) = &spec.series_file {
        let field = "disturbance.series_file";
        let bytes = read_asset_as(assets, path, field, FileKind::Series)?;
        let text = text_of(bytes, &format!("`{}`", assets.display(path)), "a CSV text file")
            .map_err(|r| Error::invalid(field, r.reason, r.fix))?;
        let series =
            TorqueSeries::parse_csv(&text, &assets.display(path)).map_err(|e| renamed(e, disturbance_field))?;
        model.series = Some(series);
    }
    model.validate().map_err(|e| renamed(e, disturbance_field))?;
    if let Some(n) = n_joints.into() {
        let (count, field) = match model.kind {
            DisturbanceKind::Constant => (model.torque_nm.len(), "disturbance.torque"),
            DisturbanceKind::Series => (model.series.as_ref().map_or(0, |s| s.joints), "disturbance.series_file"),
            DisturbanceKind::WhiteNoise | DisturbanceKind::Held => (n, ""),
        };
        if count != n {
            return Err(Error::invalid(
                field,
                format!("{count} joint torques, but the hand has {n} joints"),
                "give one torque per joint, all fingers stacked in finger order",
            ));
        }
    }
    Ok(model)
}

/// The validated planner settings of a `[plan]` section for `object`; errors name the scenario
/// field (e.g. `plan.x_step`).
pub fn plan_settings_of(spec: &PlanSpec, object: &ObjectModel) -> Result<PlanSettings, Error> {
    plan_settings_within(spec, object, &WorkBudget::default())
}

/// [`plan_settings_of`] under `budget`: the pose grid (the product of its axes) and the contact
/// candidates (the planner evaluates every pose with every ordered candidate pair) are counted
/// and checked before the search allocates them.
pub fn plan_settings_within(spec: &PlanSpec, object: &ObjectModel, budget: &WorkBudget) -> Result<PlanSettings, Error> {
    let settings = plan_grid(spec, object)?;
    let axes = [settings.xs.len(), settings.ys.len(), settings.phis.len()].map(|n| n as u64);
    let poses = budget::product(&axes);
    let fix_poses = "give larger steps (plan.x_step, plan.y_step, plan.phi_step) or narrower ranges";
    budget.check("plan.x_step, plan.y_step, plan.phi_step", Estimate { work: poses, bytes: Some(0) }, fix_poses)?;
    let contacts = contact_candidate_count(object, &settings);
    budget.check(
        "plan.contact_step",
        Estimate {
            work: contacts.and_then(|n| budget::product(&[n, n])).and_then(|p| poses?.checked_mul(p)),
            bytes: contacts.and_then(|n| n.checked_mul(cost::PLAN_CONTACT_BYTES)),
        },
        "give a larger plan.contact_step, fewer plan.faces or a coarser pose grid",
    )?;
    Ok(settings)
}

fn plan_grid(spec: &PlanSpec, object: &ObjectModel) -> Result<PlanSettings, Error> {
    let spatial_only = [
        ("position", spec.position.is_some()),
        ("orientation", spec.orientation.is_some()),
        ("fingers", spec.fingers.is_some()),
        ("finger_subsets", spec.finger_subsets.is_some()),
        ("contacts", spec.contacts.is_some()),
        ("budget_s", spec.budget_s.is_some()),
        ("budget_evaluations", spec.budget_evaluations.is_some()),
        ("seed", spec.seed.is_some()),
        ("max_candidates", spec.max_candidates.is_some()),
        ("collisions", spec.collisions.is_some()),
        ("collision_margin", spec.collision_margin.is_some()),
        ("min_clearance_m", spec.min_clearance_m.is_some()),
        ("min_friction_margin_n", spec.min_friction_margin_n.is_some()),
        ("distal_link", spec.distal_link.is_some()),
        ("sets_per_sampled_pose", spec.sets_per_sampled_pose.is_some()),
    ];
    if let Some((name, _)) = spatial_only.iter().find(|(_, set)| *set) {
        return Err(Error::invalid(
            format!("plan.{name}"),
            "is a field of the 3-D planner (spatial scenarios); the planar planner searches x, y, phi and the faces",
            "drop it, or use `dimension = \"spatial\"`",
        ));
    }
    let xs = grid_nodes(&spec.x, spec.x_step, "plan.x", "plan.x_step", "m")?;
    let ys = grid_nodes(&spec.y, spec.y_step, "plan.y", "plan.y_step", "m")?;
    let phis = grid_nodes(&spec.phi, spec.phi_step, "plan.phi", "plan.phi_step", "rad")?;
    PlanSettings {
        xs,
        ys,
        phis,
        contact_step: spec.contact_step,
        vertex_clearance: spec.vertex_clearance,
        faces: spec.faces.clone().unwrap_or_else(|| (0..object.face_count()).collect()),
        angle_tolerance_deg: spec.angle_tolerance_deg,
        top_k: spec.top_k,
        link_radius: spec.link_radius,
        paper_literal: spec.paper_literal,
        min_jacobian_ratio: spec.min_jacobian_ratio,
    }
    .validated(object)
    .map_err(|e| renamed(e, plan_field))
}

/// The validated refinement settings of a `[plan]` section; errors name the scenario field.
pub fn refine_settings_of(spec: &PlanSpec) -> Result<RefineSettings, Error> {
    // The planner refines every grid grasp when asked for more; in a scenario more starts than
    // kept grasps is a contradiction worth reporting.
    if spec.refine_starts > spec.top_k {
        return Err(Error::invalid(
            "plan.refine_starts",
            format!("{} starts, but only plan.top_k = {} grid grasps are kept", spec.refine_starts, spec.top_k),
            "give at most plan.top_k starts, or raise plan.top_k",
        ));
    }
    RefineSettings::new(spec.refine_starts, spec.refine_evaluations).map_err(|e| renamed(e, plan_field))
}

/// The validated planner settings of `scenario` (the defaults when it has no `[plan]` section) for
/// the object of `model`.
pub fn plan_settings(scenario: &Scenario, model: &SystemModel) -> Result<PlanSettings, Error> {
    plan_settings_within(&scenario.plan.clone().unwrap_or_default(), &model.object, &scenario.limits.budget())
}

/// The validated refinement settings of `scenario` (the defaults when it has no `[plan]` section).
pub fn refine_settings(scenario: &Scenario) -> Result<RefineSettings, Error> {
    let spec = scenario.plan.clone().unwrap_or_default();
    let settings = refine_settings_of(&spec)?;
    let evaluations = budget::product(&[spec.refine_starts as u64, spec.refine_evaluations as u64]);
    scenario.limits.budget().check(
        "plan.refine_evaluations",
        Estimate::items(evaluations, cost::REFINE_EVALUATION, 0),
        "give fewer plan.refine_evaluations or plan.refine_starts",
    )?;
    Ok(settings)
}

/// The validated `plan.robust` of a scenario: `None` when absent; its draws default to
/// `uncertainty.draws`, its quantile to [`crate::robustness::DEFAULT_RANK_QUANTILE`], its seed
/// is `uncertainty.seed`. Errors name `plan.robust.draws` or `plan.robust.quantile`.
pub fn robust_ranking(scenario: &Scenario) -> Result<Option<RobustRanking>, Error> {
    let Some(spec) = scenario.plan.as_ref().and_then(|p| p.robust.as_ref()) else { return Ok(None) };
    let draws = spec.draws.unwrap_or(scenario.uncertainty.draws);
    if draws == 0 || draws > MAX_DRAWS {
        return Err(Error::invalid(
            "plan.robust.draws",
            format!("{draws} draws: the number lies in [1, {MAX_DRAWS}]"),
            "give the perturbed models per reported grasp, e.g. 50",
        ));
    }
    let quantile = spec.quantile.unwrap_or(crate::robustness::DEFAULT_RANK_QUANTILE);
    if !(0.0..=1.0).contains(&quantile) {
        return Err(Error::invalid(
            "plan.robust.quantile",
            format!("must lie in [0, 1], got {quantile}"),
            "give the quantile of c that ranks, e.g. 0.1 (the c that 90 % of the draws exceed)",
        ));
    }
    Ok(Some(RobustRanking { draws, quantile, seed: scenario.uncertainty.seed }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{build, load};

    fn field_of(r: Result<impl std::fmt::Debug, Error>) -> String {
        match r {
            Err(Error::InvalidField { field, .. }) => field,
            other => panic!("expected an invalid field, got {other:?}"),
        }
    }

    #[test]
    fn layer_errors_come_back_with_the_scenario_field() {
        let loaded = load("peg", &[]).unwrap();
        let built = build(&loaded.scenario).unwrap();
        let object = &built.model.object;
        let base = loaded.scenario.plan.clone().unwrap_or_default();
        let plan = |f: &dyn Fn(&mut PlanSpec)| {
            let mut p = base.clone();
            f(&mut p);
            p
        };
        for (spec, field) in [
            (plan(&|p| p.x_step = 0.0), "plan.x_step"),
            (plan(&|p| p.contact_step = -1.0), "plan.contact_step"),
            (plan(&|p| p.vertex_clearance = f64::NAN), "plan.vertex_clearance"),
            (plan(&|p| p.faces = Some(vec![])), "plan.faces"),
            (plan(&|p| p.faces = Some(vec![99])), "plan.faces"),
            (plan(&|p| p.angle_tolerance_deg = 91.0), "plan.angle_tolerance_deg"),
            (plan(&|p| p.top_k = 0), "plan.top_k"),
            (plan(&|p| p.link_radius = -0.001), "plan.link_radius"),
            (plan(&|p| p.min_jacobian_ratio = 1.0), "plan.min_jacobian_ratio"),
        ] {
            assert_eq!(field_of(plan_settings_of(&spec, object)), field);
        }
        assert_eq!(field_of(refine_settings_of(&plan(&|p| p.refine_evaluations = 0))), "plan.refine_evaluations");
        assert_eq!(field_of(refine_settings_of(&plan(&|p| p.refine_starts = p.top_k + 1))), "plan.refine_starts");
        let mut d = loaded.scenario.disturbance.clone();
        d.variance = -1.0;
        assert_eq!(field_of(validated_disturbance(&d)), "disturbance.variance");
        d.variance = 0.02;
        d.runs = 0;
        assert_eq!(field_of(validated_disturbance(&d)), "disturbance.runs");
    }

    #[test]
    fn settings_carry_the_scenario_values() {
        let loaded = load("peg", &["plan.faces=[3, 1, 1]".into(), "plan.refine_starts=2".into()]).unwrap();
        let built = build(&loaded.scenario).unwrap();
        let s = built.plan_settings().unwrap();
        assert_eq!(s.faces, vec![1, 3], "faces sorted, repeats dropped");
        let spec = loaded.scenario.plan.clone().unwrap();
        assert_eq!((s.top_k, s.contact_step, s.paper_literal), (spec.top_k, spec.contact_step, spec.paper_literal));
        assert_eq!(built.refine_settings().unwrap(), RefineSettings { starts: 2, max_evaluations: 5000 });
        let d = built.disturbance();
        let spec = &loaded.scenario.disturbance;
        assert_eq!((d.kind, d.variance, d.runs, d.seed), (spec.kind, spec.variance, spec.runs, spec.seed));
        // The defaults of the schema are the layers' defaults.
        assert_eq!(disturbance_model(&DisturbanceSpec::default()), DisturbanceModel::default());
    }

    fn analyzed(name: &str, overrides: &[&str]) -> (crate::analysis::Analysis, crate::analysis::AnalysisData) {
        let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let built = build(&load(name, &ov).unwrap().scenario).unwrap();
        let opts = built.analysis_options();
        let a = crate::analysis::analyze(&built.model, &built.pose, &opts);
        let d = crate::analysis::analysis_data(&built.model, &built.pose, &opts).unwrap();
        (a, d)
    }

    #[test]
    fn internal_force_rule_fields_are_checked() {
        for (ov, field) in [
            (vec!["grasp.grip_force=20"], "grasp.grip_force"),
            (vec!["grasp.internal_force_rule=\"max_margin\""], "grasp.grip_force"),
            (vec!["grasp.internal_force_rule=\"max_margin\"", "grasp.grip_force=-1"], "grasp.grip_force"),
            (vec!["grasp.internal_force_rule=\"max_margin\"", "grasp.grip_force=0"], "grasp.grip_force"),
        ] {
            let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
            assert_eq!(field_of(build(&load("hexagon", &ov).unwrap().scenario).map(|_| ())), field);
        }
        assert!(load("hexagon", &["grasp.internal_force_rule=\"most\"".into()]).is_err());
    }

    #[test]
    fn two_planar_contacts_max_margin_at_the_pairwise_grip_is_the_paper() {
        // With two planar contacts n_I = 1, so the grip force fixes f_I: at the pairwise squeeze's
        // own total normal force the max-margin rule must give the paper's equilibrium and c.
        let (paper, pd) = analyzed("hexagon", &[]);
        let grip: f64 = paper.contacts.iter().map(|c| c.friction.unwrap().normal_force_n).sum();
        let g = format!("grasp.grip_force={grip:.17e}");
        let (mm, md) = analyzed("hexagon", &["grasp.internal_force_rule=\"max_margin\"", &g]);
        assert!(mm.feasible, "{:?}", mm.reasons);
        let report = mm.grip.as_ref().unwrap();
        assert!(report.holds && (report.grip_force_n - grip).abs() < 1e-12);
        let (fp, fm) = (&pd.equilibrium.internal_force, &md.equilibrium.internal_force);
        assert!((fp - fm).amax() < 1e-7 * fp.amax(), "{fp} vs {fm}");
        let (cp, cm) = (paper.condition_number.unwrap(), mm.condition_number.unwrap());
        assert!((cp - cm).abs() < 1e-6 * cp, "c {cp} vs {cm}");
        assert!(paper.grip.is_none());
    }

    #[test]
    fn max_margin_is_at_least_the_pairwise_margin_in_space() {
        // The pairwise squeeze is one internal force with its own grip force, so the optimum at
        // that grip force can only be better (by the solver's tolerance).
        let (paper, _) = analyzed("three_finger_prism", &[]);
        let fr: Vec<_> = paper.contacts.iter().map(|c| c.friction.unwrap()).collect();
        let grip: f64 = fr.iter().map(|f| f.normal_force_n).sum();
        let worst = fr.iter().map(|f| f.margin_n).fold(f64::INFINITY, f64::min);
        let g = format!("grasp.grip_force={grip}");
        let (mm, md) = analyzed("three_finger_prism", &["grasp.internal_force_rule=\"max_margin\"", &g]);
        let report = mm.grip.as_ref().unwrap();
        eprintln!("pairwise smallest margin {worst:.6} N, max margin {:.6} N (grip {grip:.4} N)", report.best_margin_n);
        assert!(report.best_margin_n >= worst - 1e-7, "{} < {worst}", report.best_margin_n);
        assert!(mm.feasible, "{:?}", mm.reasons);
        // The reported contact margins are the friction states of the forces that hold the torques.
        for (c, m) in mm.contacts.iter().zip(&report.margins_n) {
            assert!((c.friction.unwrap().margin_n - m).abs() < 1e-9);
        }
        let tau = &md.equilibrium.joint_torques;
        assert!(tau.iter().all(|t| t.is_finite()));
    }

    #[test]
    fn too_little_friction_for_any_internal_force_is_reported() {
        let (mm, _) = analyzed(
            "three_finger_prism",
            &["grasp.internal_force_rule=\"max_margin\"", "grasp.grip_force=20", "grasp.mu=0.01"],
        );
        assert!(!mm.feasible);
        let r = mm.reasons.iter().find(|r| r.field == "grasp.grip_force").expect("a grip reason");
        assert!(r.message.contains("20 N") && r.message.contains("margin"), "{}", r.message);
        assert!(!mm.grip.as_ref().unwrap().holds);
        let json = serde_json::to_string(&mm).unwrap();
        assert!(!json.contains("NaN") && json.contains("\"best_margin_n\""));
    }

    #[test]
    fn a_series_file_is_read_next_to_the_scenario_and_checked() {
        let dir = std::env::temp_dir().join(format!("dynshape-series-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = load("hexagon", &[]).unwrap().text;
        let origin = dir.join("hexagon.toml");
        let origin = origin.to_str().unwrap();
        let series = |csv: &str| {
            std::fs::write(dir.join("d.csv"), csv).unwrap();
            let ov = ["disturbance.kind=\"series\"".to_string(), "disturbance.series_file=\"d.csv\"".to_string()];
            crate::scenario::parse(origin, &text, &ov).map(|s| build(&s))
        };
        let built = series("time_s,a,b,c,d\n0,0.001,0,0,0\n0.005,0,0.002,0,0\n").unwrap().unwrap();
        let d = built.disturbance();
        assert_eq!(d.kind, DisturbanceKind::Series);
        let s = d.series.as_ref().unwrap();
        assert_eq!((s.rows, s.joints), (2, 4));
        assert!(s.source.ends_with("d.csv"));
        // The scenario's errors name the field, the file, the line and the column.
        let e = series("time_s,a,b,c,d\n0,0.001,0,0,0\n0.005,0,zero,0,0\n").unwrap().unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("disturbance.series_file")
                && msg.contains("d.csv")
                && msg.contains("line 3")
                && msg.contains("column 3"),
            "{msg}"
        );
        // One column per joint of the hand.
        let e = series("time_s,a,b\n0,0.001,0\n").unwrap().unwrap_err();
        assert!(e.to_string().contains("4 joints"), "{e}");
        // A constant torque of the wrong length.
        let ov = ["disturbance.kind=\"constant\"".to_string(), "disturbance.torque=[0.001, 0.0]".to_string()];
        let e = build(&crate::scenario::parse(origin, &text, &ov).unwrap()).unwrap_err();
        assert_eq!(field_of(Err::<(), _>(e)), "disturbance.torque");
        let ov = ["disturbance.kind=\"constant\"".to_string(), "disturbance.torque=[0.001, 0.0, 0.0, 0.0]".to_string()];
        let built = build(&crate::scenario::parse(origin, &text, &ov).unwrap()).unwrap();
        assert_eq!(built.disturbance().torque_nm, vec![0.001, 0.0, 0.0, 0.0]);
        // A missing file names the field and the file.
        std::fs::remove_file(dir.join("d.csv")).unwrap();
        let ov = ["disturbance.kind=\"series\"".to_string(), "disturbance.series_file=\"d.csv\"".to_string()];
        let e = build(&crate::scenario::parse(origin, &text, &ov).unwrap()).unwrap_err().to_string();
        assert!(e.contains("disturbance.series_file") && e.contains("d.csv"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
