//! The search space of the 3-D planner: object poses (positions x orientations), finger subsets
//! and contact candidates on the mesh ([`SpatialPlanSettings`]; a scenario's `[plan]` section is
//! converted to it in `scenario/`).

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;

use crate::planner::refine::RefineSettings;
use crate::rotation::{axis_angle, from_rpy};
use crate::system::ObjectPose;

/// Default budget of candidate evaluations (`plan.budget_evaluations`).
pub const DEFAULT_BUDGET_EVALUATIONS: u64 = 20_000;
/// Default contact sets drawn at each sampled pose (`plan.sets_per_sampled_pose`): a tuned
/// constant, not derived. The candidates of one pose share its finger tests and kernel tables,
/// so a sample clustered by pose runs near the enumeration's speed; on `trifinger_peg` (30,300
/// force-closure sets a pose) this many a pose, at many more poses in the same time, gave a
/// better best `c` than a uniform sample (docs/performance.md).
pub const DEFAULT_SETS_PER_SAMPLED_POSE: u64 = 1000;
/// Fewest poses a sampled search draws by default, budget permitting: a small budget
/// (`budget_evaluations` below `MIN_SAMPLED_POSES * DEFAULT_SETS_PER_SAMPLED_POSE`) draws fewer
/// sets at each pose rather than fewer poses, so that it still looks at a spread of poses (two
/// poses of `trifinger_peg` may hold no grasp along its precision plane). A tuned constant.
pub const MIN_SAMPLED_POSES: u64 = 100;

/// The contact sets drawn at each sampled pose when `plan.sets_per_sampled_pose` is not given,
/// for a budget of `budget_evaluations`: [`DEFAULT_SETS_PER_SAMPLED_POSE`], or fewer (at least
/// 1) so that [`MIN_SAMPLED_POSES`] poses are drawn.
pub fn default_sets_per_sampled_pose(budget_evaluations: u64) -> u64 {
    (budget_evaluations / MIN_SAMPLED_POSES).clamp(1, DEFAULT_SETS_PER_SAMPLED_POSE)
}
/// Default seed of the sampling (`plan.seed`).
pub const DEFAULT_SEED: u64 = 1;
/// Default guard on the size of the space (`plan.max_candidates`).
pub const DEFAULT_MAX_CANDIDATES: u64 = 1_000_000_000_000;
/// Default half-angle of each finger's normal cone (`plan.contacts.normal_cone_deg`), degrees.
pub const DEFAULT_NORMAL_CONE_DEG: f64 = 90.0;
/// Largest number of contact sets per finger subset: force closure is decided for each, once.
pub const MAX_CONTACT_SETS: u64 = 2_000_000;
/// Largest number of object poses.
pub const MAX_POSES: usize = 1_000_000;

/// One object orientation of the search: roll, pitch, yaw (rad, as `object.pose.rotation`); the
/// rotation the search uses is `from_rpy(rpy)`, bit for bit the one `analyze` builds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Orientation {
    /// Roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
}

impl Orientation {
    /// The orientation nearest `r` with exact roll-pitch-yaw angles.
    pub fn of_matrix(r: &Matrix3<f64>) -> Self {
        let (roll, pitch, yaw) = Rotation3::from_matrix_unchecked(*r).euler_angles();
        Orientation { rpy: [roll, pitch, yaw] }
    }

    /// The rotation matrix (object frame to hand frame).
    pub fn rotation(&self) -> Matrix3<f64> {
        from_rpy(&Vector3::from(self.rpy))
    }
}

/// The axis of a finger's normal cone (`plan.contacts.towards`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ConeAxis {
    /// From the nominal centre of mass towards the finger's base.
    Base,
    /// The outward normal at the finger's nominal contact.
    NominalContact,
}

/// One explicit contact candidate (`plan.contacts.list`), resolved onto the mesh: the triangle
/// and the surface point in the object frame (origin at the centre of mass), m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ListedContact {
    /// Mesh triangle.
    pub face: usize,
    /// The surface point, object frame, m.
    pub point: [f64; 3],
}

/// The validated search space and settings of the 3-D planner.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpatialPlanSettings {
    /// Centre-of-mass positions, hand frame, m.
    pub positions: Vec<[f64; 3]>,
    /// Orientations.
    pub orientations: Vec<Orientation>,
    /// The finger subsets searched, as indices into the model's fingers (hand order).
    pub finger_subsets: Vec<Vec<usize>>,
    /// The model's finger names (for the subsets' indices).
    pub finger_names: Vec<String>,
    /// Spacing of the contact candidates, m (`None`: the explicit `contact_list`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_spacing_m: Option<f64>,
    /// The explicit contact candidates (`plan.contacts.list`), in the list's order, instead of a
    /// spacing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_list: Option<Vec<ListedContact>>,
    /// Clearance of the candidates from sharp edges, m.
    pub edge_clearance_m: f64,
    /// Half-angle of each finger's normal cone, degrees.
    pub normal_cone_deg: f64,
    /// The axis of each finger's normal cone.
    pub towards: ConeAxis,
    /// Per finger (hand order), the largest distance of its candidates from its nominal contact
    /// (`grasp.contacts`, object frame), m; `None`: no limit (`plan.contacts.within_m`).
    pub contact_within_m: Option<Vec<f64>>,
    /// Friction coefficient of every contact (`grasp.mu`).
    pub mu: f64,
    /// Grasps reported.
    pub top_k: usize,
    /// Smallest accepted `sigma_min / sigma_max` of each finger's contact Jacobian.
    pub min_jacobian_ratio: f64,
    /// The criterion's tolerance (`task.angle_tolerance_deg`), degrees.
    pub angle_tolerance_deg: f64,
    /// Wall-clock budget, s.
    pub budget_s: Option<f64>,
    /// Budget of candidate evaluations.
    pub budget_evaluations: u64,
    /// Seed of the sampling.
    pub seed: u64,
    /// Contact sets drawn at each sampled pose (`plan.sets_per_sampled_pose`, default
    /// [`default_sets_per_sampled_pose`]); `None` (settings built in code only): every candidate
    /// of the space equally likely. Not in the JSON when `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sets_per_sampled_pose: Option<u64>,
    /// Guard on the size of the space.
    pub max_candidates: u64,
    /// The nominal pose's position (`object.pose.position`), m: the normal cones point from it.
    pub nominal_position: [f64; 3],
    /// The nominal orientation (`object.pose.rotation`).
    pub nominal_orientation: Orientation,
    /// Whether the collision stage runs (`plan.collisions`).
    pub collisions: bool,
    /// Penetration accepted by the collision stage, m: `plan.collision_margin`, or minus
    /// `plan.min_clearance_m` (a negative margin demands that much gap).
    pub collision_margin_m: f64,
    /// The least friction margin every contact of a reported grasp keeps, N
    /// (`plan.min_friction_margin_n`); `None`: [`crate::analysis::DEFAULT_FRICTION_MARGIN_SHARE`]
    /// of the grasp's normal forces.
    pub min_friction_margin_n: Option<f64>,
    /// What the last links may touch on the object (`plan.distal_link`); not in the JSON when
    /// the default.
    #[serde(skip_serializing_if = "crate::collision::DistalLinkRule::is_default")]
    pub distal_link: crate::collision::DistalLinkRule,
    /// The continuous refinement of the best grasps ([`super::refine`], `plan.refine_starts`,
    /// `plan.refine_evaluations`); not in the JSON when off (the resolved scenario records it).
    #[serde(skip_serializing_if = "RefineSettings::is_off")]
    pub refine: RefineSettings,
    /// The positions as a continuous set for the refinement (not in the JSON: the resolved
    /// scenario's `plan.position` says it).
    #[serde(skip)]
    pub position_freedom: PositionFreedom,
    /// The orientations as a continuous set for the refinement (not in the JSON).
    #[serde(skip)]
    pub orientation_freedom: OrientationFreedom,
    /// Per orientation (same order as `orientations`), its coordinates in `orientation_freedom`:
    /// `[a, 0, 0]` for an axis (rad), `[w1, w2, spin]` for a cone (rad); zeros when fixed.
    #[serde(skip)]
    pub orientation_coordinates: Vec<[f64; 3]>,
    /// The scenario's work budget (`limits`, [`crate::budget`]): the force-closure decisions of
    /// the contact sets are checked against it once the finger regions are known (a set of more
    /// than three contacts takes a cone program). Not in the JSON (the resolved scenario records
    /// the limits).
    #[serde(skip)]
    pub work_budget: crate::budget::WorkBudget,
}

/// The object positions of a search as a continuous set (the refinement's bounds).
#[derive(Debug, Clone, PartialEq, Default)]
pub enum PositionFreedom {
    /// A list of positions (or the nominal one): the refinement keeps each grasp's position.
    #[default]
    Fixed,
    /// A box: each coordinate within `[lower, upper]` (the extent of the grid's nodes, m), with
    /// the grid's `step` (m) as the refinement's first step; an axis with one node stays fixed.
    Box {
        /// Smallest node per axis, m.
        lower: [f64; 3],
        /// Largest node per axis, m.
        upper: [f64; 3],
        /// The grid's step, m.
        step: f64,
    },
}

/// The object orientations of a search as a continuous set (the refinement's bounds).
#[derive(Debug, Clone, PartialEq, Default)]
pub enum OrientationFreedom {
    /// `kind = "fixed"` (or none): the refinement keeps the orientation.
    #[default]
    Fixed,
    /// `kind = "axis"`: `Rot(axis, a) R0`, `a` within `range_rad`; first step `step_rad`.
    Axis {
        /// Unit axis, hand frame.
        axis: [f64; 3],
        /// The nominal rotation `R0` (object to hand frame).
        nominal: Matrix3<f64>,
        /// `[lower, upper]`, rad.
        range_rad: [f64; 2],
        /// First step, rad (0 when the range is one angle).
        step_rad: f64,
    },
    /// `kind = "cone"`: `Rot(w) R0 Rot(axis, spin)` with the tilt's rotation vector
    /// `w = w1 e1 + w2 e2` (hand frame, normal to the nominal axis direction), `|w| <= cone_rad`,
    /// `spin` within `spin_rad`; first step `step_rad` (the grid's resolution, or the mean spacing
    /// of the seeded samples).
    Cone {
        /// The object's axis, shape frame (unit).
        axis: [f64; 3],
        /// The nominal rotation `R0`.
        nominal: Matrix3<f64>,
        /// The two tilt directions `e1`, `e2`, hand frame (unit, normal to `R0 axis`).
        tilt_axes: [[f64; 3]; 2],
        /// Half-angle of the cone, rad.
        cone_rad: f64,
        /// `[lower, upper]` spin, rad.
        spin_rad: [f64; 2],
        /// First step, rad.
        step_rad: f64,
    },
}

impl OrientationFreedom {
    /// The rotation (object to hand frame) at coordinates `x` (see
    /// [`SpatialPlanSettings::orientation_coordinates`]); `None` when fixed.
    pub fn rotation(&self, x: &[f64; 3]) -> Option<Matrix3<f64>> {
        match self {
            OrientationFreedom::Fixed => None,
            OrientationFreedom::Axis { axis, nominal, .. } => Some(axis_angle(&Vector3::from(*axis), x[0]) * nominal),
            OrientationFreedom::Cone { axis, nominal, tilt_axes, .. } => {
                let w = Vector3::from(tilt_axes[0]) * x[0] + Vector3::from(tilt_axes[1]) * x[1];
                let tilt = if w.norm() > 0.0 { axis_angle(&w, w.norm()) } else { Matrix3::identity() };
                Some(tilt * nominal * axis_angle(&Vector3::from(*axis), x[2]))
            }
        }
    }
}

impl SpatialPlanSettings {
    /// Object poses: positions (outer) x orientations (inner).
    pub fn pose_count(&self) -> usize {
        self.positions.len() * self.orientations.len()
    }

    /// Pose `i` (positions outer, orientations inner).
    pub fn pose(&self, i: usize) -> ObjectPose {
        let n = self.orientations.len();
        ObjectPose { position: Vector3::from(self.positions[i / n]), rotation: self.orientations[i % n].rotation() }
    }

    /// The position and orientation of pose `i`.
    pub fn pose_parts(&self, i: usize) -> ([f64; 3], Orientation) {
        let n = self.orientations.len();
        (self.positions[i / n], self.orientations[i % n])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientations_round_trip_through_roll_pitch_yaw() {
        // Including the gimbal lock of the Allegro's nominal pitch of -90 degrees.
        for rpy in
            [[0.3, -0.2, 1.1], [0.0, -std::f64::consts::FRAC_PI_2, 0.0], [0.2, std::f64::consts::FRAC_PI_2, -0.4]]
        {
            let r = from_rpy(&Vector3::from(rpy));
            let o = Orientation::of_matrix(&r);
            assert!((o.rotation() - r).amax() < 1e-12, "{rpy:?}: {:?}", o.rpy);
        }
    }
}
