//! One analysis of a grasp: from the model and an object pose to the accuracy measures of
//! Section III, with every intermediate a user wants to see (joint angles, torques, contact forces,
//! friction margins, force closure). An infeasible grasp is a result (`feasible: false` with the
//! reasons), not an error.

use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;

use crate::accuracy::covariance::{held_disturbance_covariance, principal_axes, white_noise_covariance};
use crate::accuracy::linearization::{LinearModel, linearize};
use crate::accuracy::output_controllability::{NConvention, OutputControllability, output_controllability};
use crate::accuracy::precision::{precision_subspace, precision_subspace_angle_deg};
use crate::accuracy::success::{TaskSuccess, task_success};
use crate::collision::{CollisionReport, CollisionSettings, GraspClearance, least_of_report};
use crate::error::Infeasibility;
use crate::grasp::force_closure::{ForceClosure, force_closure};
use crate::grasp::friction::{ContactFrame, FrictionState};
use crate::grasp::internal_forces::InternalForceBasis;
use crate::grasp::metrics::{
    GraspMatrixMetrics, HandObjectManipulability, grasp_matrix_metrics, hand_object_manipulability,
};
use crate::grasp::wrench_space::{DEFAULT_FRICTION_PYRAMID_EDGES, WrenchSpaceMetrics, wrench_space_metrics};
use crate::hand::dynamics::mass_matrix;
use crate::hand::kinematics::tip_jacobian;
use crate::space::{Dimension, Restriction};
use crate::system::configuration::{GraspConfiguration, configure};
use crate::system::equilibrium::{Equilibrium, equilibrium, torque_limit_violations};
use crate::system::whole_system::{WholeSystem, whole_system};
use crate::system::{ObjectPose, StiffnessModel, SystemModel, TaskOutput};

/// Variance per joint of the paper's joint-torque disturbance (Section III-C), N^2 m^2: the
/// default of the analysis, the simulation and a scenario's `disturbance.variance`.
pub const PAPER_DISTURBANCE_VARIANCE_N2M2: f64 = 0.02;
/// The paper's horizon `t_f` (10 ms), s: the default of `disturbance.horizon_s`.
pub const PAPER_HORIZON_S: f64 = 0.01;
/// Default period over which a white-noise draw is held, s. Equal to the default integration step
/// ([`crate::simulation::dynamics::DEFAULT_STEP_S`]): that pairing gives the paper's Fig. 3(b)
/// scale, since the scatter grows with the square root of this period.
pub const DEFAULT_SAMPLE_PERIOD_S: f64 = 1e-5;
/// Default least friction margin a grasp keeps, as a share of the sum of its contacts' normal
/// forces (`analysis.min_friction_margin_n`, `plan.min_friction_margin_n`): 1 %. A chosen value:
/// a margin this thin is lost to a tangential push of 1 % of the grip, where a margin of 1e-4 N
/// (what an unconstrained refinement ends on) is lost to any disturbance at all.
pub const DEFAULT_FRICTION_MARGIN_SHARE: f64 = 0.01;
pub use crate::collision::DEFAULT_MIN_CLEARANCE_M;

/// Settings of an analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnalysisOptions {
    /// Weighting of the blocks of `N`.
    pub convention: NConvention,
    /// Which stiffness terms the linearisation keeps.
    pub stiffness: StiffnessModel,
    /// Disturbance variance per joint for the covariance prediction, N^2 m^2.
    pub variance: f64,
    /// Horizon of the prediction, s.
    pub horizon_s: f64,
    /// Period over which a white-noise draw is held, s.
    pub sample_period_s: f64,
    /// The collision test of the grasp at its joint angles (`analysis.check_collisions`); `None`:
    /// no test.
    #[serde(skip)]
    pub collisions: Option<CollisionSettings>,
    /// The least friction margin `mu f_n - |f_t|` every contact keeps, N, below which the analysis
    /// warns (`analysis.min_friction_margin_n`); `None`: [`DEFAULT_FRICTION_MARGIN_SHARE`] of the
    /// sum of the contacts' normal forces.
    pub min_friction_margin_n: Option<f64>,
    /// With the collision test: the least clearance between bodies, m, below which the analysis
    /// warns (`analysis.min_clearance_m`).
    pub min_clearance_m: f64,
    /// Whether to compute the wrench-space metrics and the manipulability
    /// ([`Analysis::wrench_space_metrics`], [`Analysis::manipulability`]): on for a reported
    /// grasp, off where a command analyses a whole grid (the map).
    #[serde(skip)]
    pub classical_metrics: bool,
}

impl AnalysisOptions {
    /// These settings without the collision test: the planners test their candidates' collisions
    /// themselves, on models of a subset of the hand's fingers.
    pub fn without_collisions(&self) -> AnalysisOptions {
        AnalysisOptions { collisions: None, ..self.clone() }
    }
}

impl Default for AnalysisOptions {
    fn default() -> Self {
        AnalysisOptions {
            convention: NConvention::PaperSi,
            stiffness: StiffnessModel::Paper,
            variance: PAPER_DISTURBANCE_VARIANCE_N2M2,
            horizon_s: PAPER_HORIZON_S,
            sample_period_s: DEFAULT_SAMPLE_PERIOD_S,
            collisions: None,
            min_friction_margin_n: None,
            min_clearance_m: DEFAULT_MIN_CLEARANCE_M,
            classical_metrics: true,
        }
    }
}

/// A contact in a report.
#[derive(Debug, Clone, Serialize)]
pub struct ContactReport {
    /// Position, hand frame, m.
    pub position: Vec<f64>,
    /// Outward surface normal, hand frame.
    pub normal: Vec<f64>,
    /// Friction coefficient.
    pub mu: f64,
    /// Force of the finger on the object at rest, hand frame, N.
    pub force_n: Option<Vec<f64>>,
    /// Friction state at rest (eq. (8)).
    pub friction: Option<FrictionState>,
}

/// A predicted task-point scatter.
#[derive(Debug, Clone, Serialize)]
pub struct ScatterPrediction {
    /// Covariance of the task-point displacement (row-major d x d), m^2.
    pub covariance_m2: Vec<Vec<f64>>,
    /// Principal standard deviations, descending, m.
    pub principal_std_m: Vec<f64>,
    /// Major axis of the scatter, hand frame.
    pub major_axis: Vec<f64>,
    /// Angle between the major axis and the max singular vector (as lines, in the output
    /// coordinates: with the pose output both are 6- or 3-vectors), degrees.
    pub major_axis_to_max_singular_vector_deg: Option<f64>,
    /// Pose output only: the rotational part (`L dtheta`, hand frame, 3 in space, 1 in a plane) of
    /// the major axis, whose translational part is `major_axis`.
    pub major_axis_rotation: Option<Vec<f64>>,
    /// The probability that the task point's error in the precision axis or plane stays within
    /// `task.clearance_m`, and the clearance for `task.target_probability`
    /// ([`crate::accuracy::success`]); `None` when the precision subspace has no component in the
    /// analysed motion.
    pub success: Option<TaskSuccess>,
}

/// A left singular vector of `N` (eq. (12)) split into its parts. For the position output (the
/// paper) it is the translational part alone; for the pose output `[dp; L dtheta]` both parts
/// together are a unit vector.
#[derive(Debug, Clone, Serialize)]
pub struct SingularVectorReport {
    /// The singular value (units of the convention).
    pub singular_value: f64,
    /// Translational part: task-point displacement direction, hand frame (2 components in a
    /// planar scene of the hand's x-y plane, else 3).
    pub translation: Vec<f64>,
    /// Rotational part (pose output only): the `L dtheta` components, hand frame, 3 in space, 1 in
    /// a plane (along the plane's normal).
    pub rotation: Option<Vec<f64>>,
}

/// One finger at the analysed grasp, for comparison with other tools (Pinocchio, Drake, MuJoCo).
#[derive(Debug, Clone, Serialize)]
pub struct FingerReport {
    /// The finger's name.
    pub name: String,
    /// Its joints' names, base outwards.
    pub joint_names: Vec<String>,
    /// Joint angles, rad, in that order.
    pub joint_angles: Vec<f64>,
    /// Contact Jacobian `J_i` (3 x n_joints, m/rad, hand frame, full 3-D even in a planar scene),
    /// row-major: `v_contact = J_i qdot` for the contact point fixed in the fingertip (the
    /// fingertip Jacobian for a point tip, see [`contact_point_jacobian`]).
    pub contact_jacobian: Vec<Vec<f64>>,
    /// The finger's block of the hand's mass matrix `M_H` (eq. (3)), kg m^2, rows.
    pub mass_matrix: Vec<Vec<f64>>,
}

/// The covariance predictions of the linear model.
#[derive(Debug, Clone, Serialize)]
pub struct Prediction {
    /// Disturbance variance per joint, N^2 m^2.
    pub variance: f64,
    /// Horizon, s.
    pub horizon_s: f64,
    /// White-noise sample period, s.
    pub sample_period_s: f64,
    /// White noise drawn every sample period.
    pub white_noise: ScatterPrediction,
    /// One draw held over the horizon.
    pub held: ScatterPrediction,
}

/// One reason a grasp is infeasible.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reason {
    /// What is wrong.
    pub message: String,
    /// The scenario field to change.
    pub field: String,
    /// What would fix it.
    pub fix: String,
}

impl Reason {
    /// A reason: what is wrong, the scenario field to change, the fix.
    pub fn new(message: impl Into<String>, field: impl Into<String>, fix: impl Into<String>) -> Self {
        Reason { message: message.into(), field: field.into(), fix: fix.into() }
    }
}

impl From<&Infeasibility> for Reason {
    fn from(e: &Infeasibility) -> Self {
        Reason::new(e.to_string(), e.field(), e.fix())
    }
}

/// Everything one analysis reports.
#[derive(Debug, Clone, Serialize)]
pub struct Analysis {
    /// Whether the grasp can be realised: reachable, non-singular, force closure, inside the
    /// friction cones.
    pub feasible: bool,
    /// Why not: what, which scenario field, and the fix.
    pub reasons: Vec<Reason>,
    /// What holds but on the edge (a friction margin or a clearance below the analysis' minimum):
    /// what, which scenario field, and the fix.
    pub warnings: Vec<Reason>,
    /// The blocking infeasibility, structured, if the analysis had to stop early.
    pub infeasibility: Option<Infeasibility>,
    /// Planar or spatial.
    pub dimension: Dimension,
    /// The object's mass, kg: as given, or computed from its density and volume.
    pub object_mass_kg: f64,
    /// Object pose: centre of mass, m, and rotation (planar: `[phi]` rad; spatial: row-major 3x3).
    pub object_position: Vec<f64>,
    /// Object orientation.
    pub object_rotation: Vec<f64>,
    /// Joint angles per finger, rad.
    pub joint_angles: Option<Vec<Vec<f64>>>,
    /// Joint torques per finger that hold the internal force at rest, N m.
    pub joint_torques: Option<Vec<Vec<f64>>>,
    /// The contacts.
    pub contacts: Vec<ContactReport>,
    /// Force closure of the contacts.
    pub force_closure: ForceClosure,
    /// Convention of the internal-force basis `E`.
    pub internal_force_basis: Option<InternalForceBasis>,
    /// Internal-force magnitudes `f_I0` in that basis, N.
    pub internal_force: Option<Vec<f64>>,
    /// The task point, hand frame, m.
    pub task_point: Vec<f64>,
    /// The task frame's precision axis, hand frame (with a precision plane, the plane's first
    /// axis; the whole plane is `precision_subspace`).
    pub precision_axis: Vec<f64>,
    /// Condition number `c` of eq. (13); `None` if `N` is rank deficient.
    pub condition_number: Option<f64>,
    /// Singular values of `N`, descending (units of the convention).
    pub singular_values: Vec<f64>,
    /// Left singular vector of the largest singular value, hand frame (unit).
    pub max_singular_vector: Vec<f64>,
    /// Left singular vector of the smallest singular value, hand frame (unit).
    pub min_singular_vector: Vec<f64>,
    /// Angle between the min singular vector and the precision axis, as lines, degrees (the
    /// paper's planner criterion); `None` with a precision plane (see
    /// `precision_subspace_angle_deg`). With the pose output it is measured in the output
    /// coordinates (the precision axis has no rotational part).
    pub min_vector_to_precision_axis_deg: Option<f64>,
    /// Convention of `N`.
    pub n_convention: NConvention,
    /// Whether `K = 0` (then every convention gives the same `N`).
    pub stiffness_is_zero: Option<bool>,
    /// Stiffness model of the linearisation.
    pub stiffness_model: StiffnessModel,
    /// Covariance predictions of the linear model.
    pub prediction: Option<Prediction>,
    /// What the output of the linear model measures (position, or pose with its characteristic
    /// length). With the pose output `max_singular_vector`, `min_singular_vector` and the
    /// predictions' `major_axis` are the translational parts (not unit) and the covariances are
    /// of `[dp; L dtheta]` (m^2).
    pub task_output: crate::system::TaskOutput,
    /// Pose output only: rotational part (`L dtheta`, hand frame) of the max singular vector.
    pub max_singular_vector_rotation: Option<Vec<f64>>,
    /// Pose output only: rotational part (`L dtheta`, hand frame) of the min singular vector.
    pub min_singular_vector_rotation: Option<Vec<f64>>,
    /// Every left singular vector of `N`, in the order of `singular_values`, split into its parts.
    pub singular_vectors: Vec<SingularVectorReport>,
    /// Unit hand-frame directions spanning the precision subspace: the precision axis, or the two
    /// axes of the precision plane.
    pub precision_subspace: Vec<Vec<f64>>,
    /// The criterion: largest principal angle between the precision subspace and the span of as
    /// many smallest left singular vectors of `N`, degrees (for an axis and the position output,
    /// `min_vector_to_precision_axis_deg`).
    pub precision_subspace_angle_deg: Option<f64>,
    /// The tolerance on that angle, degrees (`task.angle_tolerance_deg`).
    pub angle_tolerance_deg: f64,
    /// Whether the angle is within the tolerance.
    pub precision_within_tolerance: Option<bool>,
    /// Per finger: names, joint angles, contact Jacobian and mass-matrix block (checkable output).
    pub fingers: Option<Vec<FingerReport>>,
    /// The hand's whole mass matrix `M_H` (n_q x n_q, kg m^2, block diagonal in the fingers' joint
    /// order), rows.
    pub hand_mass_matrix: Option<Vec<Vec<f64>>>,
    /// Per finger: how its posture was chosen and the joint angles (empty when the fingers could
    /// not be placed).
    pub finger_postures: Vec<FingerPosture>,
    /// Under `grasp.internal_force_rule = "max_margin"`: the optimum of the grip-force program
    /// ([`crate::grasp::grip`]). Not written when absent (the paper's rule).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grip: Option<GripReport>,
    /// Classical grasp-matrix metrics beside `c` ([`crate::grasp::metrics`]): the smallest
    /// singular value and the isotropy of `W` with its moment rows divided by the largest
    /// contact distance. `None` when they cannot be formed.
    pub grasp_matrix_metrics: Option<GraspMatrixMetrics>,
    /// Wrench-space metrics beside `c` ([`crate::grasp::wrench_space`]): the Ferrari-Canny
    /// epsilon of the L1 and L-infinity spaces and the L1 space's volume, friction pyramids of
    /// [`DEFAULT_FRICTION_PYRAMID_EDGES`] edges (2 in a plane), unit normal forces, moments
    /// divided by the same length as `grasp_matrix_metrics`. `None` when they cannot be formed or
    /// were not asked for ([`AnalysisOptions::classical_metrics`]).
    pub wrench_space_metrics: Option<WrenchSpaceMetrics>,
    /// The manipulability of the hand-object system, `sqrt(det(H H^T))`
    /// ([`crate::grasp::metrics::hand_object_manipulability`]); `None` when the fingers could not
    /// be placed, `W` lacks full row rank or it was not asked for.
    pub manipulability: Option<HandObjectManipulability>,
    /// With [`AnalysisOptions::collisions`]: the collision tests of the grasp at its joint angles.
    /// Not written when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collisions: Option<CollisionCheck>,
}

/// The collision tests of an analysed grasp (signed clearances, m).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CollisionCheck {
    /// Every test (fingers in contact order, verdicts at the margin).
    pub report: CollisionReport,
    /// The least clearance and its two bodies (`None` when no pair of bodies has geometry).
    pub least: Option<GraspClearance>,
}

/// How one finger's posture was chosen (it changes `c`: a redundant finger can reach its contact
/// in a continuum of postures).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FingerPosture {
    /// Finger name.
    pub finger: String,
    /// Joint names, in the order of the angles.
    pub joint_names: Vec<String>,
    /// Joint angles at the nominal grasp, rad.
    pub joint_angles_rad: Vec<f64>,
    /// `"inverse_kinematics"` (square finger), `"given"` (the scenario's `joint_angles`) or
    /// `"nearest_to_rest"` (redundant finger, the posture rule).
    pub method: String,
    /// Self-motion dimension: joints minus contact-force components (0 for a square finger).
    pub self_motion_dim: usize,
    /// The posture rule, for redundant fingers.
    pub posture_rule: Option<String>,
    /// The rest posture of the rule, rad, for redundant fingers.
    pub rest_posture_rad: Option<Vec<f64>>,
    /// Radius of the fingertip sphere, m (0: a point fingertip).
    pub tip_radius_m: f64,
}

/// The optimum of the grip-force program in a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GripReport {
    /// Grip force: the sum of the contacts' normal forces, N.
    pub grip_force_n: f64,
    /// The smallest friction margin `mu f_n - |f_t|` over the contacts, maximised over the internal
    /// forces, N; negative: no internal force with this grip force holds the object.
    pub best_margin_n: f64,
    /// The contact with the smallest margin.
    pub worst_contact: usize,
    /// Each contact's margin in its (restricted) friction cone, N.
    pub margins_n: Vec<f64>,
    /// Each contact's normal force, N.
    pub normal_forces_n: Vec<f64>,
    /// Whether the optimum holds the object at rest (`best_margin_n >= 0`).
    pub holds: bool,
}

/// The intermediate results, for callers (simulation, planner, tests) that need the matrices.
#[derive(Debug, Clone)]
pub struct AnalysisData {
    /// Fingers on the contacts.
    pub config: GraspConfiguration,
    /// Eq. (7) at rest.
    pub system: WholeSystem,
    /// The grasp at rest.
    pub equilibrium: Equilibrium,
    /// The linear model.
    pub linear: LinearModel,
    /// Eq. (12)-(13).
    pub controllability: OutputControllability,
}

/// Components of a hand-frame vector to report: 2 in a planar analysis of the x-y plane, 3 otherwise.
fn report_vec(r: &Restriction, v: &Vector3<f64>) -> Vec<f64> {
    if r.dimension == Dimension::Planar && r.point_basis == Restriction::planar().point_basis {
        vec![v.x, v.y]
    } else {
        vec![v.x, v.y, v.z]
    }
}

/// Angle between two directions as lines (sign ignored), degrees.
pub fn line_angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    // atan2 of |a x b| and |a . b| stays accurate for nearly parallel lines, where acos of the
    // cosine loses half the digits.
    a.cross(b).norm().atan2(a.dot(b).abs()).to_degrees()
}

/// The contact frames of `model` at `pose` (no inverse kinematics needed).
pub fn contact_frames_at(model: &SystemModel, pose: &ObjectPose) -> Vec<ContactFrame> {
    model
        .contacts
        .iter()
        .map(|c| ContactFrame {
            position: pose.transform_point(&c.surface.point),
            normal: pose.rotation * c.surface.normal,
            mu: c.mu,
        })
        .collect()
}

/// An output-coordinate vector (a column of `P`'s rows) split into its translational part
/// (hand frame) and, for the pose output, its rotational part (`L dtheta` components: hand frame
/// in space, the plane normal's component in a plane).
fn split_output(model: &SystemModel, v: &DVector<f64>) -> (Vector3<f64>, Option<Vec<f64>>) {
    let d = model.restriction.point_dim();
    let translation = model.restriction.embed_point(&v.rows(0, d).into_owned());
    let rotation = match model.task.output {
        TaskOutput::Position => None,
        TaskOutput::Pose { .. } => {
            let w = v.rows(d, v.len() - d);
            Some(match model.restriction.dimension {
                Dimension::Planar => w.iter().copied().collect(),
                Dimension::Spatial => {
                    let basis = crate::accuracy::linearization::rotation_basis(model);
                    (basis * w).iter().copied().collect()
                }
            })
        }
    };
    (translation, rotation)
}

/// Angle between two output-coordinate directions as lines, degrees.
fn output_line_angle_deg(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    // |a x b| generalised: sqrt(|a|^2 |b|^2 - (a.b)^2) is inaccurate near 0, so use the
    // rejection of a from b, as `line_angle_deg` does in 3-D.
    let (na, nb) = (a.norm(), b.norm());
    if na == 0.0 || nb == 0.0 {
        return 0.0;
    }
    let (ua, ub) = (a / na, b / nb);
    let c = ua.dot(&ub);
    (&ua - &ub * c).norm().atan2(c.abs()).to_degrees()
}

fn scatter(
    model: &SystemModel,
    cov: &DMatrix<f64>,
    max_vec: Option<&DVector<f64>>,
    precision_basis: Option<&DMatrix<f64>>,
) -> ScatterPrediction {
    let (stds, axes) = principal_axes(cov);
    let major_out = axes.column(0).into_owned();
    let (major, major_axis_rotation) = split_output(model, &major_out);
    let angle = match model.task.output {
        // The paper's output: the angle in 3-D between the embedded lines, as before.
        TaskOutput::Position => max_vec.map(|v| {
            let d = model.restriction.point_dim();
            line_angle_deg(&major, &model.restriction.embed_point(&v.rows(0, d).into_owned()))
        }),
        TaskOutput::Pose { .. } => max_vec.map(|v| output_line_angle_deg(&major_out, v)),
    };
    ScatterPrediction {
        covariance_m2: (0..cov.nrows()).map(|i| cov.row(i).iter().copied().collect()).collect(),
        principal_std_m: stds,
        major_axis: report_vec(&model.restriction, &major),
        major_axis_to_max_singular_vector_deg: angle,
        major_axis_rotation,
        success: precision_basis.map(|b| task_success(cov, b, model.task.clearance_m, model.task.target_probability)),
    }
}

/// Jacobian (3 x dof, m/rad, hand frame) of the point of the last link that is at `contact` (hand
/// frame, m) now: `v = J qdot`. For a point fingertip (`tip_radius = 0`) it is the fingertip
/// Jacobian itself; for a fingertip sphere the contact is a point fixed in the fingertip away from
/// the tip point (the sphere's centre), so column `j` gains `z_j x (contact - tip)`, the velocity
/// that the last link's rotation about joint `j` gives it.
pub fn contact_point_jacobian(
    finger: &crate::hand::FingerModel,
    kin: &crate::hand::kinematics::FingerKinematics,
    contact: &Vector3<f64>,
) -> DMatrix<f64> {
    let jac = tip_jacobian(finger, kin);
    let mut out = DMatrix::from_fn(3, jac.ncols(), |r, c| jac[(r, c)]);
    if finger.tip_radius != 0.0 {
        let arm = contact - kin.tip;
        for (j, z) in kin.joint_axes.iter().enumerate().take(out.ncols()) {
            let extra = z.cross(&arm);
            for r in 0..3 {
                out[(r, j)] += extra[r];
            }
        }
    }
    out
}

/// The checkable output per finger at `config`: names, angles, the fingertip Jacobian and the
/// finger's mass-matrix block; and the whole block-diagonal `M_H`.
fn finger_reports(model: &SystemModel, config: &GraspConfiguration) -> (Vec<FingerReport>, Vec<Vec<f64>>) {
    let rows =
        |m: &DMatrix<f64>| -> Vec<Vec<f64>> { (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect() };
    let nq = model.hand.dof();
    let mut hand = DMatrix::zeros(nq, nq);
    let mut off = 0;
    let mut reports = Vec::with_capacity(model.hand.fingers.len());
    for (i, finger) in model.hand.fingers.iter().enumerate() {
        let q = &config.finger_angles[i];
        let jac = contact_point_jacobian(finger, &config.finger_kinematics[i], &config.contact_points[i]);
        let m = mass_matrix(finger, q);
        hand.view_mut((off, off), (m.nrows(), m.ncols())).copy_from(&m);
        off += m.nrows();
        reports.push(FingerReport {
            name: finger.name.clone(),
            joint_names: finger.links.iter().map(|l| l.name.clone()).collect(),
            joint_angles: q.clone(),
            contact_jacobian: rows(&jac),
            mass_matrix: rows(&m),
        });
    }
    (reports, rows(&hand))
}

/// Run the whole pipeline up to the accuracy measures; `Err` when a step cannot be done.
pub fn analysis_data(
    model: &SystemModel,
    pose: &ObjectPose,
    options: &AnalysisOptions,
) -> Result<AnalysisData, Infeasibility> {
    let config = configure(model, pose, None)?;
    let zero = DVector::zeros(model.restriction.twist_dim());
    let system = whole_system(model, &config, &zero);
    let eq = equilibrium(model, &config, &system);
    let linear = linearize(model, &config, &system, &eq, options.stiffness)?;
    let controllability = output_controllability(&linear, options.convention);
    Ok(AnalysisData { config, system, equilibrium: eq, linear, controllability })
}

/// Analyse the grasp of `model` with the object at `pose`; with [`AnalysisOptions::collisions`]
/// also the collision tests of the grasp at the analysed joint angles, in
/// [`Analysis::collisions`], where a penetration beyond the accepted margin makes the grasp
/// infeasible, with the reason. A grasp that cannot be placed has no collision tests (its
/// reasons say why).
pub fn analyze(model: &SystemModel, pose: &ObjectPose, options: &AnalysisOptions) -> Analysis {
    analyze_with_data(model, pose, options).0
}

/// [`analyze`], and the intermediate results behind it when the grasp could be placed (for a
/// caller that also draws or simulates the grasp without computing it again).
pub fn analyze_with_data(
    model: &SystemModel,
    pose: &ObjectPose,
    options: &AnalysisOptions,
) -> (Analysis, Option<AnalysisData>) {
    let (mut a, data) = analyze_accuracy(model, pose, options);
    if let Some(thin) = thinnest_friction_margin(&a, options.min_friction_margin_n) {
        a.warnings.push(thin.warning("analysis.min_friction_margin_n"));
    }
    if let (Some(settings), Some(q)) = (&options.collisions, &a.joint_angles) {
        let report = settings.report(model, pose, q);
        let least = least_of_report(model, &report, settings.margin_m);
        match least.as_ref() {
            Some(l) if l.colliding => {
                a.feasible = false;
                a.reasons.push(collision_reason(l, settings.margin_m));
            }
            Some(l) if l.min_clearance_m < options.min_clearance_m => {
                a.warnings.push(clearance_warning(l, options.min_clearance_m, "analysis.min_clearance_m"));
            }
            _ => {}
        }
        a.collisions = Some(CollisionCheck { report, least });
    }
    (a, data)
}

/// The thinnest friction margin of an analysed grasp and the least it should keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThinFrictionMargin {
    /// The contact (in grasp order).
    pub contact: usize,
    /// Its friction margin `mu f_n - |f_t|`, N.
    pub margin_n: f64,
    /// The least margin asked for, N.
    pub required_n: f64,
}

impl ThinFrictionMargin {
    /// A warning (or, for a planner, a reason) naming the setting `field`.
    pub fn warning(&self, field: &str) -> Reason {
        Reason::new(
            format!(
                "contact {} keeps a friction margin of {:.3e} N, less than the {:.3e} N asked for: a small tangential push makes it slip",
                self.contact, self.margin_n, self.required_n
            ),
            field,
            "raise grasp.grip_force or grasp.mu, move the contacts (grasp.contacts), or lower the margin asked for (N)",
        )
    }
}

/// Largest accepted least friction margin, N: a plausibility bound (the grip forces of hands
/// are at most a few hundred newtons).
pub const MAX_FRICTION_MARGIN_N: f64 = 1e4;

/// The validated least friction margin of field `field`, N: absent (the default share of the
/// normal forces) or finite in `[0, MAX_FRICTION_MARGIN_N]`.
///
/// # Errors
/// A margin out of range, naming `field`.
pub fn min_friction_margin_n(margin: Option<f64>, field: &str) -> Result<Option<f64>, crate::error::Error> {
    match margin {
        Some(m) if !(m.is_finite() && (0.0..=MAX_FRICTION_MARGIN_N).contains(&m)) => Err(crate::error::Error::invalid(
            field,
            format!("must lie in [0, {MAX_FRICTION_MARGIN_N}] N, got {m}"),
            "give the least friction margin mu f_n - |f_t| each contact keeps, in N (e.g. 0.05; 0 keeps none), or drop it for 1 % of the normal forces",
        )),
        m => Ok(m),
    }
}

/// The least friction margin `min_margin_n` (N) asks of `analysis`'s grasp: the value, or by
/// default [`DEFAULT_FRICTION_MARGIN_SHARE`] of the sum of its contacts' normal forces.
pub fn required_friction_margin_n(analysis: &Analysis, min_margin_n: Option<f64>) -> f64 {
    min_margin_n.unwrap_or_else(|| {
        let total: f64 = analysis.contacts.iter().filter_map(|c| c.friction).map(|f| f.normal_force_n.max(0.0)).sum();
        DEFAULT_FRICTION_MARGIN_SHARE * total
    })
}

/// The thinnest contact of a feasible `analysis` when its friction margin is below what
/// `min_margin_n` asks ([`required_friction_margin_n`]); `None` when every margin keeps it, or
/// when the grasp has no contact forces (an infeasible grasp says why in its reasons).
pub fn thinnest_friction_margin(analysis: &Analysis, min_margin_n: Option<f64>) -> Option<ThinFrictionMargin> {
    if !analysis.feasible {
        return None;
    }
    let required_n = required_friction_margin_n(analysis, min_margin_n);
    let (contact, margin_n) = analysis
        .contacts
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.friction.map(|f| (k, f.margin_n)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    (margin_n < required_n).then_some(ThinFrictionMargin { contact, margin_n, required_n })
}

/// The warning (or, for a planner, the reason) for a least clearance `least` below the asked
/// `min_clearance_m` (m) of the setting `field`.
pub fn clearance_warning(least: &GraspClearance, min_clearance_m: f64, field: &str) -> Reason {
    let [a, b] = &least.between;
    Reason::new(
        format!(
            "{a} and {b} are {:.3} mm apart, less than the {:.3} mm asked for",
            least.min_clearance_m * 1e3,
            min_clearance_m * 1e3
        ),
        field,
        "move the contacts (grasp.contacts) or the object (object.pose), or lower the clearance asked for (m)",
    )
}

/// The reason a grasp whose least clearance is `least` collides at the margin `margin_m` (m).
fn collision_reason(least: &GraspClearance, margin_m: f64) -> Reason {
    let [a, b] = &least.between;
    Reason::new(
        if least.min_clearance_m < 0.0 {
            format!(
                "{a} and {b} penetrate by {:.3} mm, more than the accepted {:.3} mm",
                -least.min_clearance_m * 1e3,
                margin_m * 1e3
            )
        } else {
            format!(
                "{a} and {b} are {:.3} mm apart, less than the gap of {:.3} mm that analysis.collision_margin demands",
                least.min_clearance_m * 1e3,
                -margin_m * 1e3
            )
        },
        "grasp.contacts",
        "move the contacts or the object (object.pose), or accept the penetration with analysis.collision_margin (m)",
    )
}

/// The analysis of Section III without the collision tests.
fn analyze_accuracy(
    model: &SystemModel,
    pose: &ObjectPose,
    options: &AnalysisOptions,
) -> (Analysis, Option<AnalysisData>) {
    let r = &model.restriction;
    let frames = contact_frames_at(model, pose);
    let fc = force_closure(&frames, &pose.position, r);
    let task_point = pose.transform_point(&model.task.point);
    let precision_axis: Vector3<f64> = (pose.rotation * model.task.rotation).column(model.task.precision_axis).into();
    let (precision_dirs, precision_basis) = precision_subspace(model, &pose.rotation);
    let mut reasons = Vec::new();
    if !fc.force_closure {
        let e = Infeasibility::NotForceClosure {
            reason: fc
                .reason
                .clone()
                .unwrap_or_else(|| "no internal force lies strictly inside every friction cone".into()),
        };
        reasons.push(Reason::from(&e));
    }
    let rot = match r.dimension {
        Dimension::Planar => vec![pose.rotation[(1, 0)].atan2(pose.rotation[(0, 0)])],
        Dimension::Spatial => pose.rotation.transpose().as_slice().to_vec(),
    };
    let mut out = Analysis {
        feasible: false,
        reasons: Vec::new(),
        warnings: Vec::new(),
        infeasibility: None,
        dimension: r.dimension,
        object_mass_kg: model.object.mass,
        object_position: report_vec(r, &pose.position),
        object_rotation: rot,
        joint_angles: None,
        joint_torques: None,
        contacts: frames
            .iter()
            .map(|c| ContactReport {
                position: report_vec(r, &c.position),
                normal: report_vec(r, &c.normal),
                mu: c.mu,
                force_n: None,
                friction: None,
            })
            .collect(),
        force_closure: fc,
        internal_force_basis: None,
        internal_force: None,
        task_point: report_vec(r, &task_point),
        precision_axis: report_vec(r, &precision_axis),
        condition_number: None,
        singular_values: Vec::new(),
        max_singular_vector: Vec::new(),
        min_singular_vector: Vec::new(),
        min_vector_to_precision_axis_deg: None,
        n_convention: options.convention,
        stiffness_is_zero: None,
        stiffness_model: options.stiffness,
        prediction: None,
        task_output: model.task.output,
        max_singular_vector_rotation: None,
        min_singular_vector_rotation: None,
        singular_vectors: Vec::new(),
        precision_subspace: precision_dirs.iter().map(|a| report_vec(r, a)).collect(),
        precision_subspace_angle_deg: None,
        angle_tolerance_deg: model.task.angle_tolerance_deg,
        precision_within_tolerance: None,
        fingers: None,
        hand_mass_matrix: None,
        finger_postures: Vec::new(),
        grip: None,
        grasp_matrix_metrics: grasp_matrix_metrics(
            &frames.iter().map(|c| c.position - pose.position).collect::<Vec<_>>(),
            r,
        ),
        wrench_space_metrics: if options.classical_metrics {
            wrench_space_metrics(&frames, &pose.position, &pose.rotation, r, DEFAULT_FRICTION_PYRAMID_EDGES)
        } else {
            None
        },
        manipulability: None,
        collisions: None,
    };
    let data = match analysis_data(model, pose, options) {
        Ok(d) => d,
        Err(e) => {
            reasons.push(Reason::from(&e));
            out.infeasibility = Some(e);
            out.reasons = reasons;
            return (out, None);
        }
    };
    let eq = &data.equilibrium;
    let per_finger = |v: &DVector<f64>| -> Vec<Vec<f64>> {
        let mut off = 0;
        model
            .hand
            .fingers
            .iter()
            .map(|f| {
                let s = v.rows(off, f.dof()).iter().copied().collect();
                off += f.dof();
                s
            })
            .collect()
    };
    out.joint_angles = Some(data.config.finger_angles.clone());
    if options.classical_metrics {
        let jacobians: Vec<DMatrix<f64>> = model
            .hand
            .fingers
            .iter()
            .enumerate()
            .map(|(i, f)| contact_point_jacobian(f, &data.config.finger_kinematics[i], &data.config.contact_points[i]))
            .collect();
        let rho: Vec<Vector3<f64>> = data.config.contact_points.iter().map(|c| c - pose.position).collect();
        out.manipulability = hand_object_manipulability(&rho, r, &jacobians);
    }
    out.finger_postures = model
        .hand
        .fingers
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let ns = data.config.self_motion_bases.get(i).map_or(0, |z| z.ncols());
            let method = if f.joint_angles.is_some() {
                "given"
            } else if ns > 0 {
                "nearest_to_rest"
            } else {
                "inverse_kinematics"
            };
            FingerPosture {
                finger: f.name.clone(),
                joint_names: f.links.iter().map(|l| l.name.clone()).collect(),
                joint_angles_rad: data.config.finger_angles[i].clone(),
                method: method.into(),
                self_motion_dim: ns,
                posture_rule: (ns > 0).then(|| crate::hand::ik::POSTURE_RULE.to_string()),
                rest_posture_rad: data.config.rest_postures.get(i).cloned().flatten(),
                tip_radius_m: f.tip_radius,
            }
        })
        .collect();
    out.joint_torques = Some(per_finger(&eq.joint_torques));
    for (k, c) in out.contacts.iter_mut().enumerate() {
        c.force_n = Some(report_vec(r, &eq.contact_forces[k]));
        c.friction = Some(eq.friction[k]);
    }
    if let Some(e) = &eq.rule_infeasibility {
        reasons.push(Reason::from(e));
    }
    reasons.extend(torque_limit_violations(model, eq).iter().map(Reason::from));
    out.grip = eq.grip.as_ref().map(|g| GripReport {
        grip_force_n: g.grip_force_n,
        best_margin_n: g.best_margin_n,
        worst_contact: g.worst_contact,
        margins_n: g.margins_n.clone(),
        normal_forces_n: g.normal_forces_n.clone(),
        holds: g.holds(),
    });
    for (k, f) in eq.friction.iter().enumerate() {
        if !f.inside {
            reasons.push(Reason::from(&Infeasibility::SlipsAtRest { contact: k, excess_n: -f.margin_n }));
        }
    }
    out.internal_force_basis = Some(data.config.internal.kind);
    out.internal_force = Some(eq.internal_force.iter().copied().collect());
    let (fingers, hand_mass) = finger_reports(model, &data.config);
    out.fingers = Some(fingers);
    out.hand_mass_matrix = Some(hand_mass);
    let oc = &data.controllability;
    let columns: Vec<DVector<f64>> =
        (0..oc.left_singular_vectors.ncols()).map(|k| oc.left_singular_vectors.column(k).into_owned()).collect();
    let split: Vec<(Vector3<f64>, Option<Vec<f64>>)> = columns.iter().map(|u| split_output(model, u)).collect();
    let vecs: Vec<Vector3<f64>> = split.iter().map(|(t, _)| *t).collect();
    out.singular_vectors = split
        .iter()
        .zip(&oc.singular_values)
        .map(|((t, w), s)| SingularVectorReport {
            singular_value: *s,
            translation: report_vec(r, t),
            rotation: w.clone(),
        })
        .collect();
    out.condition_number = oc.condition_number;
    if let Some(e) = &oc.decomposition_error {
        reasons.push(Reason::from(&Infeasibility::UndecomposableN { reason: e.to_string() }));
    } else if oc.condition_number.is_none() {
        reasons.push(Reason::from(&Infeasibility::RankDeficientN { singular_values: oc.singular_values.clone() }));
    }
    out.singular_values = oc.singular_values.clone();
    out.stiffness_is_zero = Some(oc.stiffness_is_zero);
    if let (Some(vmax), Some(vmin)) = (vecs.first(), vecs.last()) {
        out.max_singular_vector = report_vec(r, vmax);
        out.min_singular_vector = report_vec(r, vmin);
        out.max_singular_vector_rotation = split.first().and_then(|(_, w)| w.clone());
        out.min_singular_vector_rotation = split.last().and_then(|(_, w)| w.clone());
        out.min_vector_to_precision_axis_deg = match (model.task.output, model.task.precision_plane) {
            // A plane's criterion is `precision_subspace_angle_deg` alone.
            (_, Some(_)) => None,
            // The paper's measure, unchanged.
            (TaskOutput::Position, None) => Some(line_angle_deg(vmin, &precision_axis)),
            // In the output coordinates: the k = 1 principal angle.
            (TaskOutput::Pose { .. }, None) => {
                precision_basis.as_ref().and_then(|b| precision_subspace_angle_deg(b, &oc.left_singular_vectors))
            }
        };
    }
    if let Some(basis) = &precision_basis {
        out.precision_subspace_angle_deg = precision_subspace_angle_deg(basis, &oc.left_singular_vectors);
        out.precision_within_tolerance = out.precision_subspace_angle_deg.map(|a| a <= model.task.angle_tolerance_deg);
    }
    let white = white_noise_covariance(&data.linear, options.variance, options.sample_period_s, options.horizon_s);
    let held = held_disturbance_covariance(&data.linear, options.variance, options.horizon_s);
    if !(white.iter().chain(held.iter()).all(|v| v.is_finite())) {
        // An overflowing prediction is a reported outcome, never a null in the output.
        reasons.push(Reason::from(&Infeasibility::PredictionOverflow { horizon_s: options.horizon_s }));
        out.feasible = false;
        out.reasons = reasons;
        return (out, Some(data));
    }
    out.prediction = Some(Prediction {
        variance: options.variance,
        horizon_s: options.horizon_s,
        sample_period_s: options.sample_period_s,
        white_noise: scatter(model, &white, columns.first(), precision_basis.as_ref()),
        held: scatter(model, &held, columns.first(), precision_basis.as_ref()),
    });
    out.feasible = reasons.is_empty();
    out.reasons = reasons;
    (out, Some(data))
}
