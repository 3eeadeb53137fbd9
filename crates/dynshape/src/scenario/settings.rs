//! From a scenario's sections to the settings types of the layers below: the analysis
//! ([`AnalysisOptions`]), the simulation ([`SimulationOptions`], [`DisturbanceModel`]) and the
//! planner ([`PlanSettings`], [`RefineSettings`]).
//!
//! The layers check the physical meaning of their own settings and name the fields of their own
//! types (`variance`, `contact_step`); this module turns those names into the scenario's field
//! paths (`disturbance.variance`, `plan.contact_step`) and checks what only makes sense in a
//! scenario file (one field bounded by another, grids given as range and step). The defaults live
//! in the layers (e.g. [`crate::planner::search_space::paper`]); the schema refers to them.

use super::build::BuiltScenario;
use super::schema::{DisturbanceSpec, PlanSpec, Scenario};
use crate::analysis::AnalysisOptions;
use crate::error::Error;
use crate::object::ObjectModel;
use crate::planner::refine::RefineSettings;
use crate::planner::search_space::{PlanSettings, grid_nodes};
use crate::simulation::DisturbanceModel;
use crate::simulation::dynamics::SimulationOptions;
use crate::system::SystemModel;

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
    }
}

/// Validate a `[disturbance]` section; errors name the scenario field.
pub fn validated_disturbance(spec: &DisturbanceSpec) -> Result<DisturbanceModel, Error> {
    let model = disturbance_model(spec);
    model.validate().map_err(|e| renamed(e, disturbance_field))?;
    Ok(model)
}

/// The validated planner settings of a `[plan]` section for `object`; errors name the scenario
/// field (e.g. `plan.x_step`).
pub fn plan_settings_of(spec: &PlanSpec, object: &ObjectModel) -> Result<PlanSettings, Error> {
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
    plan_settings_of(&scenario.plan.clone().unwrap_or_default(), &model.object)
}

/// The validated refinement settings of `scenario` (the defaults when it has no `[plan]` section).
pub fn refine_settings(scenario: &Scenario) -> Result<RefineSettings, Error> {
    refine_settings_of(&scenario.plan.clone().unwrap_or_default())
}

impl BuiltScenario {
    /// The analysis settings of the scenario.
    pub fn analysis_options(&self) -> AnalysisOptions {
        let s = &self.resolved;
        AnalysisOptions {
            convention: s.analysis.convention,
            stiffness: s.analysis.stiffness,
            variance: s.disturbance.variance,
            horizon_s: s.disturbance.horizon_s,
            sample_period_s: s.disturbance.sample_period_s,
        }
    }

    /// The simulation settings of the scenario.
    pub fn simulation_options(&self) -> SimulationOptions {
        SimulationOptions {
            convention: self.resolved.analysis.convention,
            ..SimulationOptions::new(self.resolved.simulation.step_s, 0)
        }
    }

    /// The disturbance model of the scenario (validated by [`super::build()`]).
    pub fn disturbance(&self) -> DisturbanceModel {
        disturbance_model(&self.resolved.disturbance)
    }

    /// The validated planner settings of the scenario (see [`plan_settings`]).
    pub fn plan_settings(&self) -> Result<PlanSettings, Error> {
        plan_settings(&self.resolved, &self.model)
    }

    /// The validated refinement settings of the scenario (see [`refine_settings`]).
    pub fn refine_settings(&self) -> Result<RefineSettings, Error> {
        refine_settings(&self.resolved)
    }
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
}
