//! The resolved problem a scenario builds into: the system model, the object pose, the hand's
//! collision geometry, and each layer's settings read from the scenario's sections.

use nalgebra::Vector3;

use super::schema::Scenario;
use super::settings::{disturbance_model, plan_settings, refine_settings};
use crate::analysis::AnalysisOptions;
use crate::collision::CollisionSettings;
use crate::error::Error;
use crate::hand::collision::HandCollisionGeometry;
use crate::planner::planar::space::PlanSettings;
use crate::planner::refine::RefineSettings;
use crate::simulation::DisturbanceModel;
use crate::simulation::dynamics::SimulationOptions;
use crate::system::{ObjectPose, SystemModel};

/// The models built from a scenario.
#[derive(Debug, Clone)]
pub struct BuiltScenario {
    /// The manipulation system.
    pub model: SystemModel,
    /// The object pose of the scenario.
    pub pose: ObjectPose,
    /// The object's centre of mass in the shape frame, m.
    pub com_in_shape: Vector3<f64>,
    /// The scenario with every derived default (centre of mass, inertia) written in.
    pub resolved: Scenario,
    /// Per contact, the distance (m) from the contact's given `point` to the surface point it was
    /// projected to (0 for contacts given by face).
    pub contact_projection_m: Vec<f64>,
    /// The torque series of `disturbance.series_file`, read and checked by [`build`].
    pub disturbance_series: Option<crate::simulation::disturbance::TorqueSeries>,
    /// The collision geometry of the hand (`model.hand`'s fingers): a URDF hand's `<collision>`
    /// elements ([`crate::hand::urdf::UrdfTree::collision_geometry`]), or capsules along the
    /// links of a chain-built hand, with the default capsule radii.
    pub collision_geometry: HandCollisionGeometry,
    /// Under `analysis.check_collisions = true`: the analysis's collision test.
    pub analysis_collisions: Option<CollisionSettings>,
    /// The validated standard deviations of `[uncertainty]`.
    pub uncertainty: crate::robustness::Uncertainty,
}

impl BuiltScenario {
    /// The collision geometry of the scenario's hand with the default capsule radii
    /// ([`BuiltScenario::collision_geometry`], read by [`super::build()`]): URDF primitives,
    /// meshed links as capsules, chain-built links as capsules of the planar planner's link
    /// radius.
    ///
    /// # Errors
    /// None: the geometry was read when the scenario was built.
    pub fn hand_collision_geometry(&self) -> Result<crate::hand::collision::HandCollisionGeometry, Error> {
        Ok(self.collision_geometry.clone())
    }

    /// The analysis settings of the scenario.
    pub fn analysis_options(&self) -> AnalysisOptions {
        let s = &self.resolved;
        AnalysisOptions {
            convention: s.analysis.convention,
            stiffness: s.analysis.stiffness,
            variance: s.disturbance.variance,
            horizon_s: s.disturbance.horizon_s,
            sample_period_s: s.disturbance.sample_period_s,
            collisions: self.analysis_collisions.clone(),
            min_friction_margin_n: s.analysis.min_friction_margin_n,
            min_clearance_m: s.analysis.min_clearance_m.unwrap_or(crate::analysis::DEFAULT_MIN_CLEARANCE_M),
            classical_metrics: true,
        }
    }

    /// The simulation settings of the scenario.
    pub fn simulation_options(&self) -> SimulationOptions {
        SimulationOptions {
            convention: self.resolved.analysis.convention,
            ..SimulationOptions::new(self.resolved.simulation.step_s, 0)
        }
    }

    /// The disturbance model of the scenario (validated by [`super::build()`], which also read
    /// its torque series).
    pub fn disturbance(&self) -> DisturbanceModel {
        DisturbanceModel { series: self.disturbance_series.clone(), ..disturbance_model(&self.resolved.disturbance) }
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
