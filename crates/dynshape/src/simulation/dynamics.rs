//! Nonlinear forward dynamics of the whole manipulation system, eq. (7) with the velocity terms:
//! `M_sys [xdd_O; f_I] = tau + d - h_sys - g_sys`, the joint torques `tau` held at the equilibrium
//! `tau_0` and `d` the disturbance.
//!
//! State: the object pose ([`ObjectPose`], hand frame) and its restricted twist `[v; w]` (velocity
//! of the centre of mass, m/s; angular velocity, rad/s; both hand frame). The joints follow from
//! the contacts (eq. (1)), so they are not part of the state: every evaluation places the fingers by
//! inverse kinematics near the previous step's configuration
//! ([`crate::system::configuration::configure_near`]: seeded with its angles to stay on one
//! branch, and keeping each fingertip sphere's contact point fixed in the fingertip, no rolling).
//!
//! Redundant fingers (more joints than contact-force components; beyond the paper): the object
//! pose no longer fixes the joints, so the state also holds all joint angles `q` (rad) and all
//! joint velocities `qd` (rad/s). At every evaluation the redundant fingers are placed from the
//! state's `q` by projecting it onto the contacts (nearest point,
//! [`crate::hand::ik::project_onto_contact`]; square fingers by inverse kinematics seeded with
//! `q`), the self-motion velocity is `sd = Z^T qd`, the generalised eq. (7)
//! ([`crate::system::whole_system`] module doc) gives `(xdd_O, f_I, sdd)` and the joint
//! accelerations are `qdd = J# (W^T xdd_O + Wdot^T xd_O - Jdot qd) + Z sdd`. Integrating `qd`
//! rather than `sd` needs no derivative of the basis `Z` (`d(Z^T qd)/dt = Z^T qdd + Zdot^T qd`):
//! `sdd` is the null-space component of `qdd` and `qd` carries the self-motion in joint space,
//! independent of the basis chosen. The joint angles move with the constrained velocity
//! `J# W^T xd_O + Z sd`.
//!
//! Integration: the classical fourth-order Runge-Kutta tableau, written in the Munthe-Kaas form so
//! that it keeps order four on the rotation group. Stage poses are the step's start pose displaced
//! by `h * sum(a_ij k_j)` through the exponential map ([`ObjectPose::displaced`]); the rotation
//! increments `k` are `dexp^-1(theta) w` (the angular velocity mapped into exponential coordinates
//! around the start pose). In a plane the rotations commute, `dexp^-1` is the identity and this is
//! plain RK4. With redundant fingers `q` and `qd` are plain vectors in the same tableau, and the
//! constraints are restored at the start of every step (the first stage's evaluation): `q` is
//! projected onto the contacts (residual at machine precision, far below 1e-12 m) and `qd` onto
//! `J qd = W^T xd_O` (`qd <- J# W^T xd_O + Z Z^T qd`). The exact flow keeps both constraints (its
//! acceleration satisfies the differentiated constraint), so RK4 leaves them by O(h^5) per step and
//! the projection moves the state by that much: the scheme stays of order four. For hands with
//! square fingers only the joint vectors are empty and the same loop integrates the object alone.

use nalgebra::{DVector, Matrix3, Vector3};
use serde::Serialize;

use super::disturbance::{DisturbanceSignal, whole_steps};
use crate::accuracy::linearization::task_point_and_map;
use crate::error::{Error, Infeasibility};
use crate::grasp::friction::{FrictionState, friction_state};
use crate::hand::kinematics::kinetic_energy;
use crate::rotation::skew;
use crate::system::configuration::{GraspConfiguration, configure, configure_near};
use crate::system::equilibrium::{contact_frames, embed_contact_forces, equilibrium};
use crate::system::whole_system::{
    WholeSystem, contact_forces, solve_accelerations, solve_accelerations_with_self_motion, whole_system,
    whole_system_with_self_motion,
};
use crate::system::{ObjectPose, SystemModel, TaskOutput};

/// Default integration step, s: the default white-noise sample period (one step per draw) and a
/// thousandth of the system's ~10 ms time constants, so RK4's error is far below sampling error.
pub const DEFAULT_STEP_S: f64 = 1e-5;

/// Integration settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimulationOptions {
    /// Fixed Runge-Kutta step, s.
    pub step_s: f64,
    /// Record a sample every this many steps (the first and last state are always recorded);
    /// `0` records only those two.
    pub record_every: usize,
    /// Convention of `N` for the singular vectors a Monte Carlo result is compared with.
    pub convention: crate::accuracy::output_controllability::NConvention,
    /// Whether eq. (7) keeps `h_sys`. Always true outside the energy test, which switches it off
    /// to show that the energy balance detects its absence.
    #[serde(skip)]
    pub(crate) velocity_terms: bool,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        SimulationOptions {
            step_s: DEFAULT_STEP_S,
            record_every: 0,
            convention: Default::default(),
            velocity_terms: true,
        }
    }
}

impl SimulationOptions {
    /// Step `step_s` (s), recording every `record_every` steps (`0`: first and last only).
    pub fn new(step_s: f64, record_every: usize) -> Self {
        SimulationOptions { step_s, record_every, convention: Default::default(), velocity_terms: true }
    }
}

/// The simulated state: object pose and restricted twist.
#[derive(Debug, Clone, PartialEq)]
pub struct SimState {
    /// Object pose, hand frame.
    pub pose: ObjectPose,
    /// Restricted twist `[v; w]`, m/s and rad/s (3 planar, 6 spatial).
    pub twist: DVector<f64>,
    /// Hands with redundant fingers only (empty otherwise): the joint angles per finger, rad. The
    /// redundant fingers' angles are integrated (their self-motion is not fixed by the object
    /// pose); the square fingers' entries are the inverse-kinematics seeds.
    pub joint_angles: Vec<Vec<f64>>,
    /// Hands with redundant fingers only (empty otherwise): all joint velocities `qd`, rad/s,
    /// stacked (n_q). The self-motion velocities are `sd = Z^T qd`; after every step `qd` is
    /// projected onto the contact constraint, `qd = J# W^T xd_O + Z sd`.
    pub joint_velocities: DVector<f64>,
}

impl SimState {
    /// Whether the state carries the joints (a hand with redundant fingers).
    fn has_joints(&self) -> bool {
        !self.joint_angles.is_empty()
    }
}

/// Where a simulation starts: the grasp at rest and the torques that hold it.
#[derive(Debug, Clone)]
pub struct Start {
    /// The state at rest.
    pub state: SimState,
    /// Equilibrium joint torques `tau_0 = J^T E f_I0 + g_sys` (eq. (7) at rest), N m, all joints.
    pub joint_torques: DVector<f64>,
    /// Nominal internal-force magnitudes `f_I0`, N.
    pub internal_force: DVector<f64>,
    /// Joint angles per finger at rest, rad: the first inverse-kinematics seeds.
    pub seeds: Vec<Vec<f64>>,
    /// The configuration at rest: the first reference of [`configure_near`] (its angles are
    /// `seeds`; it also holds the fingertip spheres' contact points).
    pub configuration: GraspConfiguration,
}

/// The grasp of `model` held at rest at `pose`, with the torques of eq. (7) at zero velocity.
pub fn start_at_rest(model: &SystemModel, pose: &ObjectPose) -> Result<Start, Infeasibility> {
    let config = configure(model, pose, None)?;
    let zero = DVector::zeros(model.restriction.twist_dim());
    let ws = whole_system(model, &config, &zero);
    let eq = equilibrium(model, &config, &ws);
    let redundant = config.self_motion_dim() > 0;
    let (joint_angles, joint_velocities) = if redundant {
        (config.finger_angles.clone(), DVector::zeros(model.hand.dof()))
    } else {
        (Vec::new(), DVector::zeros(0))
    };
    Ok(Start {
        state: SimState { pose: *pose, twist: zero, joint_angles, joint_velocities },
        joint_torques: eq.joint_torques,
        internal_force: eq.internal_force,
        seeds: config.finger_angles.clone(),
        configuration: config,
    })
}

/// How a contact violates eq. (8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactEventKind {
    /// The contact force left the friction cone with the finger still pushing: the fingertip would
    /// slide (the model's no-slip assumption no longer holds).
    Slip,
    /// The normal force became negative: the finger would pull on the object and lift off.
    Separation,
}

/// The onset of a friction violation at one contact. The simulation keeps the no-slip model and
/// goes on; the event says from when on its results no longer describe the real grasp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContactEvent {
    /// Time of the first step at which the violation was seen, s.
    pub time_s: f64,
    /// Contact (finger) index.
    pub contact: usize,
    /// Slip or separation.
    pub kind: ContactEventKind,
    /// Normal force at that time, N (negative for a separation).
    pub normal_force_n: f64,
    /// Friction margin `mu f_n - |f_t|` at that time, N (negative).
    pub margin_n: f64,
}

/// One recorded state of a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub time_s: f64,
    /// Task point, hand frame, m.
    pub task_point_m: [f64; 3],
    /// Object centre of mass, hand frame, m.
    pub object_position_m: [f64; 3],
    /// Object orientation, row-major 3x3.
    pub object_rotation: [f64; 9],
    /// Restricted object twist, m/s and rad/s.
    pub twist: Vec<f64>,
    /// Internal-force magnitudes `f_I` (eq. (7)), N, in the basis `E` of the configuration.
    pub internal_force_n: Vec<f64>,
    /// Force of each finger on the object (eq. (5)), hand frame, N.
    pub contact_forces_n: Vec<[f64; 3]>,
    /// Friction state of each contact (eq. (8)).
    pub friction: Vec<FrictionState>,
    /// Kinetic energy of the hand's links and the object, J.
    pub kinetic_energy_j: f64,
    /// Work done on the hand by the joint torques `tau_0 + d` since the start, J.
    pub joint_work_j: f64,
    /// The simulated joint angles per finger, rad: the configuration the step evaluated (placed
    /// near the previous step's, with each fingertip sphere's contact point fixed in the
    /// fingertip; for redundant fingers after the projection onto the contacts).
    pub joint_angles_rad: Vec<Vec<f64>>,
    /// Hands with redundant fingers only (absent otherwise): all joint velocities after the
    /// projection onto the contact constraint, rad/s (n_q, fingers in order).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joint_velocities_rad_s: Vec<f64>,
    /// Hands with redundant fingers only (absent otherwise): the self-motion velocities
    /// `sd = Z^T qd`, rad/s (n_s), in the basis `Z` of the configuration.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub self_motion_velocity_rad_s: Vec<f64>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RunEnd {
    /// The horizon was reached.
    Completed {
        /// End time, s.
        time_s: f64,
    },
    /// The motion reached a configuration the model cannot describe (a contact out of reach, a
    /// singular finger or grasp, non-finite accelerations). The last sample is the last valid state.
    Stopped {
        /// Time of the last valid state, s.
        time_s: f64,
        /// Why.
        reason: Infeasibility,
    },
}

/// A simulated run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trajectory {
    /// Integration step, s.
    pub step_s: f64,
    /// Recorded states, in time order; the first is the start, the last the final valid state.
    pub samples: Vec<Sample>,
    /// Onsets of friction violations, in time order.
    pub events: Vec<ContactEvent>,
    /// Completed or stopped, and why.
    pub end: RunEnd,
}

impl Trajectory {
    /// The last recorded (valid) state.
    pub fn last(&self) -> Option<&Sample> {
        self.samples.last()
    }

    /// Whether the horizon was reached.
    pub fn completed(&self) -> bool {
        matches!(self.end, RunEnd::Completed { .. })
    }
}

/// Eq. (7) solved at one state.
struct Evaluation {
    config: GraspConfiguration,
    system: WholeSystem,
    acceleration: DVector<f64>,
    internal_force: DVector<f64>,
    /// `sd = Z^T qd`, rad/s (empty for square fingers).
    self_motion_velocity: DVector<f64>,
    /// `qdd`, rad/s^2 (empty for square fingers).
    joint_acceleration: DVector<f64>,
}

/// Solve eq. (7) at `(pose, twist)` under the total joint torque `tau` (N m).
fn evaluate(
    model: &SystemModel,
    pose: &ObjectPose,
    twist: &DVector<f64>,
    reference: &GraspConfiguration,
    tau: &DVector<f64>,
    velocity_terms: bool,
) -> Result<Evaluation, Infeasibility> {
    let config = configure_near(model, pose, reference, None)?;
    let mut system = whole_system(model, &config, twist);
    if !velocity_terms {
        system.bias_system.fill(0.0);
    }
    let m = model.restriction.twist_dim();
    let (acceleration, internal_force) = solve_accelerations(&system, m, tau)?;
    // An LU solve of a nearly singular M_sys returns huge or non-finite values instead of failing.
    if acceleration.iter().chain(internal_force.iter()).any(|v| !v.is_finite()) {
        return Err(Infeasibility::SingularSystem { rcond: 0.0 });
    }
    let empty = DVector::zeros(0);
    Ok(Evaluation {
        config,
        system,
        acceleration,
        internal_force,
        self_motion_velocity: empty.clone(),
        joint_acceleration: empty,
    })
}

/// The generalised eq. (7) (redundant fingers, [`crate::system::whole_system`] module doc) at
/// `(pose, twist, q, qd)` under the total joint torque `tau` (N m). The fingers are placed from
/// `q` (per finger, rad): the redundant ones projected onto the contacts (nearest point,
/// [`crate::hand::ik::project_onto_contact`]), the square ones by inverse kinematics seeded with
/// `q`. The self-motion velocity is `sd = Z^T qd`, and the joint accelerations are
/// `qdd = J# (W^T xdd_O + Wdot^T xd_O - Jdot qd) + Z sdd`.
fn evaluate_with_joints(
    model: &SystemModel,
    state: (&ObjectPose, &DVector<f64>, &[Vec<f64>], &DVector<f64>),
    reference: &GraspConfiguration,
    tau: &DVector<f64>,
    velocity_terms: bool,
) -> Result<Evaluation, Infeasibility> {
    let (pose, twist, q, qd) = state;
    let mut seeded = reference.clone();
    seeded.finger_angles = q.to_vec();
    let config = configure_near(model, pose, &seeded, None)?;
    let z = config.self_motion_basis();
    let sd = z.transpose() * qd;
    let mut system = whole_system_with_self_motion(model, &config, twist, &sd);
    if !velocity_terms {
        system.bias_system.fill(0.0);
        system.joint_acceleration_bias.fill(0.0);
    }
    let m = model.restriction.twist_dim();
    let (acceleration, internal_force, sdd) = solve_accelerations_with_self_motion(&system, m, tau)?;
    let joint_acceleration =
        &system.object_to_joint_velocity * &acceleration + &z * &sdd + &system.joint_acceleration_bias;
    if acceleration.iter().chain(internal_force.iter()).chain(joint_acceleration.iter()).any(|v| !v.is_finite()) {
        return Err(Infeasibility::SingularSystem { rcond: 0.0 });
    }
    Ok(Evaluation { config, system, acceleration, internal_force, self_motion_velocity: sd, joint_acceleration })
}

/// `dexp^-1(theta)` on SO(3) for rotations `R = exp([theta]x) R_0` in the hand frame: the
/// exponential-coordinate rate is `thetadot = dexp^-1(theta) w`,
/// `dexp^-1 = I - [theta]/2 + (1 - (t/2) cot(t/2)) / t^2 [theta]^2`, `t = |theta|`.
fn dexp_inv(theta: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = theta.norm_squared();
    let t = t2.sqrt();
    // The closed form cancels catastrophically for small angles; the series is exact to 1e-16 there.
    let c = if t < 1e-3 { 1.0 / 12.0 + t2 / 720.0 } else { (1.0 - 0.5 * t / (0.5 * t).tan()) / t2 };
    let s = skew(theta);
    Matrix3::identity() - 0.5 * s + c * s * s
}

/// Kinetic energy (J) of the hand's links (joint velocities `qd` from eq. (1)) and of the object,
/// `0.5 xdot^T M_O xdot`.
pub fn system_kinetic_energy(
    model: &SystemModel,
    config: &GraspConfiguration,
    system: &WholeSystem,
    twist: &DVector<f64>,
) -> f64 {
    let mut offset = 0;
    let mut hand = 0.0;
    for (i, finger) in model.hand.fingers.iter().enumerate() {
        let n = finger.dof();
        let qd: Vec<f64> = system.joint_velocities.rows(offset, n).iter().copied().collect();
        hand += kinetic_energy(finger, &config.finger_angles[i], &qd);
        offset += n;
    }
    hand + 0.5 * twist.dot(&(&system.mass_object * twist))
}

fn vec3_array(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn row_major(r: &Matrix3<f64>) -> [f64; 9] {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = r[(i, j)];
        }
    }
    out
}

/// A recorded sample from an evaluation at `state`.
fn sample(model: &SystemModel, time_s: f64, state: &SimState, ev: &Evaluation, work: f64) -> Sample {
    let (task, _) = task_point_and_map(model, &ev.config);
    let f = contact_forces(&ev.system, &ev.config, &ev.acceleration, &ev.internal_force);
    let forces = embed_contact_forces(model, &f);
    let frames = contact_frames(model, &ev.config);
    let friction = frames.iter().zip(&forces).map(|(c, f)| friction_state(c, f)).collect();
    Sample {
        time_s,
        task_point_m: vec3_array(&task),
        object_position_m: vec3_array(&state.pose.position),
        object_rotation: row_major(&state.pose.rotation),
        twist: state.twist.iter().copied().collect(),
        internal_force_n: ev.internal_force.iter().copied().collect(),
        contact_forces_n: forces.iter().map(vec3_array).collect(),
        friction,
        kinetic_energy_j: system_kinetic_energy(model, &ev.config, &ev.system, &state.twist),
        joint_work_j: work,
        joint_angles_rad: ev.config.finger_angles.clone(),
        joint_velocities_rad_s: if state.has_joints() {
            ev.system.joint_velocities.iter().copied().collect()
        } else {
            Vec::new()
        },
        self_motion_velocity_rad_s: ev.self_motion_velocity.iter().copied().collect(),
    }
}

/// Per-contact friction status, to report only the onset of each violation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    Inside,
    Violated(ContactEventKind),
}

/// Append an event for each contact whose friction state at `time_s` (s) newly became violated,
/// and remember every contact's state for the next step.
fn record_friction_onsets(s: &Sample, time_s: f64, statuses: &mut [Status], events: &mut Vec<ContactEvent>) {
    for (i, f) in s.friction.iter().enumerate() {
        let st = status(f);
        if let Status::Violated(kind) = st
            && statuses[i] != st
        {
            events.push(ContactEvent {
                time_s,
                contact: i,
                kind,
                normal_force_n: f.normal_force_n,
                margin_n: f.margin_n,
            });
        }
        statuses[i] = st;
    }
}

fn status(f: &FrictionState) -> Status {
    if f.normal_force_n < 0.0 {
        Status::Violated(ContactEventKind::Separation)
    } else if !f.inside {
        Status::Violated(ContactEventKind::Slip)
    } else {
        Status::Inside
    }
}

/// Runge-Kutta stage derivative: `(pdot, thetadot, xddot, work rate)` of the object and, for a
/// hand with redundant fingers, `(qd, qdd)` of all joints (empty otherwise).
struct Rate {
    position: Vector3<f64>,
    rotation: Vector3<f64>,
    acceleration: DVector<f64>,
    power: f64,
    /// The constrained joint velocity `J# W^T xd_O + Z Z^T qd`, equal to `qd` on the constraint:
    /// the angles move along the contact to first order at every stage.
    joint_velocity: DVector<f64>,
    joint_acceleration: DVector<f64>,
}

/// Integrate eq. (7) from `start` over `horizon_s` (a whole number of steps) with the joint
/// torques `start.joint_torques + d(t)`.
///
/// Friction violations (eq. (8)) are checked at every step and reported as [`ContactEvent`]s; the
/// integration continues. A configuration that cannot be evaluated ends the run
/// ([`RunEnd::Stopped`]); this function only fails on bad settings.
pub fn simulate(
    model: &SystemModel,
    start: &Start,
    disturbance: &DisturbanceSignal,
    horizon_s: f64,
    options: &SimulationOptions,
) -> Result<Trajectory, Error> {
    let h = options.step_s;
    let steps = whole_steps(horizon_s, h, "horizon_s")?;
    let nq = model.hand.dof();
    if start.joint_torques.len() != nq || disturbance.draws.iter().any(|d| d.len() != nq) {
        return Err(Error::invalid(
            "disturbance",
            format!("joint torques and disturbances need {nq} entries (one per joint)"),
            "draw the disturbance for this hand",
        ));
    }
    let res = &model.restriction;
    let m = res.twist_dim();
    if start.state.twist.len() != m {
        return Err(Error::invalid("twist", format!("needs {m} components"), "give a restricted twist"));
    }
    if start.state.has_joints() {
        let nf = model.hand.fingers.len();
        let angles_ok = start.state.joint_angles.len() == nf
            && start.state.joint_angles.iter().zip(&model.hand.fingers).all(|(q, f)| q.len() == f.dof());
        if !angles_ok || start.state.joint_velocities.len() != nq {
            return Err(Error::invalid(
                "start.state.joint_angles",
                format!("needs joint angles for {nf} fingers and {nq} joint velocities"),
                "start from `start_at_rest` for this hand",
            ));
        }
    }
    Ok(integrate(model, start, disturbance, steps, options))
}

/// `q + a` finger by finger (`a` stacked, rad).
fn displaced_angles(q: &[Vec<f64>], a: &DVector<f64>) -> Vec<Vec<f64>> {
    let mut offset = 0;
    q.iter()
        .map(|qi| {
            let out = qi.iter().enumerate().map(|(k, v)| v + a[offset + k]).collect();
            offset += qi.len();
            out
        })
        .collect()
}

/// The Runge-Kutta loop of [`simulate`] over `steps` steps (module doc). With the joints in the
/// state (redundant fingers) `q` and `qd` run through the same tableau and the first stage's
/// projection onto the contacts becomes the state; without them the joint vectors stay empty and
/// the object's state alone is integrated.
fn integrate(
    model: &SystemModel,
    start: &Start,
    disturbance: &DisturbanceSignal,
    steps: usize,
    options: &SimulationOptions,
) -> Trajectory {
    let h = options.step_s;
    let nq = model.hand.dof();
    let res = &model.restriction;
    let m = res.twist_dim();
    let joints = start.state.has_joints();
    let nj = if joints { nq } else { 0 };
    let every = options.record_every;
    let mut samples = Vec::new();
    let mut events = Vec::new();
    let mut statuses: Vec<Status> = vec![Status::Inside; model.contacts.len()];
    let mut state = start.state.clone();
    let mut reference = start.configuration.clone();
    let mut work = 0.0;
    let zero_d = DVector::zeros(nq);

    // The rate of the state at a stage, and the evaluation behind it.
    let rate = |pose: &ObjectPose,
                twist: &DVector<f64>,
                q: &[Vec<f64>],
                qd: &DVector<f64>,
                theta: &Vector3<f64>,
                reference: &GraspConfiguration,
                tau: &DVector<f64>|
     -> Result<(Rate, Evaluation), Infeasibility> {
        let ev = if joints {
            evaluate_with_joints(model, (pose, twist, q, qd), reference, tau, options.velocity_terms)?
        } else {
            evaluate(model, pose, twist, reference, tau, options.velocity_terms)?
        };
        let t6 = res.embed_twist(twist);
        let v: Vector3<f64> = t6.fixed_rows::<3>(0).into();
        let w: Vector3<f64> = t6.fixed_rows::<3>(3).into();
        let r = Rate {
            position: v,
            rotation: dexp_inv(theta) * w,
            acceleration: ev.acceleration.clone(),
            power: tau.dot(&ev.system.joint_velocities),
            joint_velocity: if joints { ev.system.joint_velocities.clone() } else { DVector::zeros(0) },
            joint_acceleration: ev.joint_acceleration.clone(),
        };
        Ok((r, ev))
    };

    let mut n = 0;
    let end = loop {
        let t = n as f64 * h;
        let tau = &start.joint_torques + disturbance.at_step(n).unwrap_or(&zero_d);
        let zero3 = Vector3::zeros();
        // Stage 1 at the step's start: also the state's recorded sample and its friction check.
        // With the joints in the state, its configuration is the projection of the integrated
        // angles onto the contacts and its joint velocities the projection of `qd` onto the
        // contact constraint: both become the state, which is then recorded.
        let (k1, ev1) = match rate(
            &state.pose,
            &state.twist,
            &state.joint_angles,
            &state.joint_velocities,
            &zero3,
            &reference,
            &tau,
        ) {
            Ok(x) => x,
            Err(reason) => break RunEnd::Stopped { time_s: t, reason },
        };
        if joints {
            state.joint_angles.clone_from(&ev1.config.finger_angles);
            state.joint_velocities.clone_from(&ev1.system.joint_velocities);
        }
        reference.clone_from(&ev1.config);
        let s = sample(model, t, &state, &ev1, work);
        record_friction_onsets(&s, t, &mut statuses, &mut events);
        let last = n == steps;
        let recorded = n == 0 || last || (every > 0 && n % every == 0);
        if last {
            samples.push(s);
            break RunEnd::Completed { time_s: t };
        }

        // Stages 2-4 of the classical tableau (a21 = a32 = 1/2, a43 = 1).
        let mut ks = vec![k1];
        let mut failed = None;
        for a in [0.5, 0.5, 1.0] {
            let prev = &ks[ks.len() - 1];
            let theta = prev.rotation * (a * h);
            let pose = state.pose.displaced(&(prev.position * (a * h)), &theta);
            let twist = &state.twist + &prev.acceleration * (a * h);
            let q = displaced_angles(&state.joint_angles, &(&prev.joint_velocity * (a * h)));
            let qd = &state.joint_velocities + &prev.joint_acceleration * (a * h);
            match rate(&pose, &twist, &q, &qd, &theta, &reference, &tau) {
                Ok((k, _)) => ks.push(k),
                Err(reason) => {
                    failed = Some(reason);
                    break;
                }
            }
        }
        // The sample of this step's start is recorded when due, and always when the step fails:
        // it is then the last valid state.
        if recorded || failed.is_some() {
            samples.push(s);
        }
        if let Some(reason) = failed {
            break RunEnd::Stopped { time_s: t, reason };
        }
        let wts = [1.0, 2.0, 2.0, 1.0];
        let mut dp = Vector3::zeros();
        let mut dth = Vector3::zeros();
        let mut dv = DVector::zeros(m);
        let mut dq = DVector::zeros(nj);
        let mut dqd = DVector::zeros(nj);
        let mut dw = 0.0;
        for (k, wt) in ks.iter().zip(wts) {
            dp += k.position * wt;
            dth += k.rotation * wt;
            dv += &k.acceleration * wt;
            dq += &k.joint_velocity * wt;
            dqd += &k.joint_acceleration * wt;
            dw += k.power * wt;
        }
        let c = h / 6.0;
        state.pose = state.pose.displaced(&(dp * c), &(dth * c));
        state.twist += dv * c;
        if joints {
            state.joint_angles = displaced_angles(&state.joint_angles, &(dq * c));
            state.joint_velocities += dqd * c;
        }
        work += dw * c;
        n += 1;
    };
    Trajectory { step_s: h, samples, events, end }
}

/// The output displacement of the last state of `trajectory` from the start, in the output
/// coordinates of `P` ([`crate::accuracy::linearization::task_point_and_map`]): the task point's
/// displacement from `start_point` (hand frame, m), restricted; with the pose output followed by
/// `L` times the rotation vector of `R_task(t) R_task(0)^T` (rad, hand frame), restricted, m.
pub fn task_displacement(model: &SystemModel, trajectory: &Trajectory, start_point: &[f64; 3]) -> Option<DVector<f64>> {
    let s = trajectory.last()?;
    let d = Vector3::new(
        s.task_point_m[0] - start_point[0],
        s.task_point_m[1] - start_point[1],
        s.task_point_m[2] - start_point[2],
    );
    match model.task.output {
        TaskOutput::Position => Some(model.restriction.restrict_point(&d)),
        TaskOutput::Pose { .. } => {
            // The task frame is fixed on the object: R_task(t) R_task(0)^T = R_O(t) R_O(0)^T, whose
            // rotation vector (hand frame, rad) is the orientation error; the first sample is the
            // start state.
            let first = trajectory.samples.first()?;
            let r_end = Matrix3::from_row_slice(&s.object_rotation);
            let r_start = Matrix3::from_row_slice(&first.object_rotation);
            let dtheta = crate::rotation::rotation_difference(&r_end, &r_start);
            Some(crate::accuracy::linearization::restrict_output(model, &d, &dtheta))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;

    fn rotation_of(s: &Sample) -> Matrix3<f64> {
        Matrix3::from_row_slice(&s.object_rotation)
    }

    pub(crate) fn hexagon() -> (SystemModel, ObjectPose) {
        let loaded = scenario::load("hexagon", &[]).expect("built-in hexagon");
        let built = scenario::build(&loaded.scenario).expect("hexagon builds");
        (built.model, built.pose)
    }

    #[test]
    fn at_rest_without_disturbance() {
        let (model, pose) = hexagon();
        let start = start_at_rest(&model, &pose).unwrap();
        let opts = SimulationOptions::new(1e-4, 10);
        let tr = simulate(&model, &start, &DisturbanceSignal::none(), 0.01, &opts).unwrap();
        assert!(tr.completed(), "{:?}", tr.end);
        assert!(tr.events.is_empty(), "{:?}", tr.events);
        let first = &tr.samples[0];
        for s in &tr.samples {
            let moved: f64 = (0..3).map(|k| (s.task_point_m[k] - first.task_point_m[k]).abs()).sum();
            assert!(moved < 1e-13, "t = {} moved {moved:e}", s.time_s);
            for (f, f0) in s.internal_force_n.iter().zip(start.internal_force.iter()) {
                assert!((f - f0).abs() < 1e-9 * f0.abs().max(1.0), "f_I {f} vs {f0}");
            }
            assert!((rotation_of(s) - pose.rotation).norm() < 1e-13);
        }
        assert_eq!(tr.samples.len(), 11);
    }

    /// A torque pattern that swings the hexagon by several millimetres and tens of degrees/s.
    fn large_push(model: &SystemModel) -> DVector<f64> {
        DVector::from_fn(model.hand.dof(), |i, _| [0.25, -0.15, 0.2, 0.1][i % 4])
    }

    fn energy_mismatch(velocity_terms: bool) -> (f64, f64, f64) {
        let (model, pose) = hexagon();
        let start = start_at_rest(&model, &pose).unwrap();
        let mut opts = SimulationOptions::new(5e-5, 0);
        opts.velocity_terms = velocity_terms;
        let horizon = 0.02;
        let d = DisturbanceSignal::constant(large_push(&model), 400);
        let tr = simulate(&model, &start, &d, horizon, &opts).unwrap();
        assert!(tr.completed(), "{:?}", tr.end);
        let (s0, s1) = (&tr.samples[0], tr.last().unwrap());
        let moved = (0..2).map(|k| (s1.task_point_m[k] - s0.task_point_m[k]).powi(2)).sum::<f64>().sqrt();
        (s1.kinetic_energy_j - s0.kinetic_energy_j, s1.joint_work_j, moved)
    }

    /// The hexagon with 5 mm fingertip spheres, each finger's base moved by `r n` so that the
    /// sphere touches the contact at the paper's posture.
    fn hexagon_with_spheres() -> (SystemModel, ObjectPose) {
        let (mut model, pose) = hexagon();
        for (f, c) in model.hand.fingers.iter_mut().zip(&model.contacts) {
            f.tip_radius = 0.005;
            f.base_position += 0.005 * (pose.rotation * c.surface.normal);
        }
        (model, pose)
    }

    #[test]
    fn energy_balance_with_fingertip_spheres() {
        // The contact point is fixed in the fingertip sphere: the contact Jacobian, its derivative
        // and the kept point u must be those of that body point, or the energy balance fails.
        let (model, pose) = hexagon_with_spheres();
        let start = start_at_rest(&model, &pose).unwrap();
        let tr = simulate(
            &model,
            &start,
            &DisturbanceSignal::constant(large_push(&model), 400),
            0.02,
            &SimulationOptions::new(5e-5, 0),
        )
        .unwrap();
        assert!(tr.completed(), "{:?}", tr.end);
        let (s0, s1) = (&tr.samples[0], tr.last().unwrap());
        let moved = (0..2).map(|k| (s1.task_point_m[k] - s0.task_point_m[k]).powi(2)).sum::<f64>().sqrt();
        assert!(moved > 3e-3, "large motion wanted, moved {moved} m");
        let (ke, work) = (s1.kinetic_energy_j - s0.kinetic_energy_j, s1.joint_work_j);
        let rel = ((ke - work) / work).abs();
        assert!(rel < 1e-7, "KE {ke} J vs work {work} J: rel {rel:e}");
    }

    /// The hexagon with every finger replaced by a random redundant one (3 joints, planar).
    fn redundant_hexagon(seed: u64) -> (SystemModel, ObjectPose) {
        let mut r = crate::testing::rng(seed);
        let (model, pose) = hexagon();
        (crate::testing::with_redundant_fingers(&mut r, &model, &pose), pose)
    }

    /// A random spatial scene under gravity with redundant fingers (4 joints).
    fn redundant_spatial(seed: u64) -> (SystemModel, ObjectPose) {
        let mut r = crate::testing::rng(seed);
        let (model, pose) = crate::testing::random_spatial_scene(&mut r, true);
        (crate::testing::with_redundant_fingers(&mut r, &model, &pose), pose)
    }

    /// Largest distance (m) between each finger's contact point at the recorded joint angles and
    /// its contact on the object, and largest `|J qd - W^T xd_O|` (m/s), over the samples.
    fn constraint_residuals(model: &SystemModel, tr: &Trajectory, start: &Start) -> (f64, f64) {
        let (mut position, mut velocity) = (0.0f64, 0.0f64);
        let mut reference = start.configuration.clone();
        for s in &tr.samples {
            let pose =
                ObjectPose { position: Vector3::from_column_slice(&s.object_position_m), rotation: rotation_of(s) };
            reference.finger_angles.clone_from(&s.joint_angles_rad);
            for (i, finger) in model.hand.fingers.iter().enumerate() {
                let u = start.configuration.tip_contact_offsets[i];
                let contact = crate::system::configuration::contact_finger(finger, &u);
                let tip = crate::hand::kinematics::forward_kinematics(&contact, &s.joint_angles_rad[i]).tip;
                position = position.max((tip - pose.transform_point(&model.contacts[i].surface.point)).norm());
            }
            // J and W at the recorded angles: configure_near from exactly these angles (on the
            // contact already, so the projection leaves them).
            let config = configure_near(model, &pose, &reference, None).unwrap();
            let qd = DVector::from_vec(s.joint_velocities_rad_s.clone());
            let twist = DVector::from_vec(s.twist.clone());
            let v = &config.jacobian * qd - config.grasp_matrix.transpose() * twist;
            velocity = velocity.max(v.amax());
        }
        (position, velocity)
    }

    #[test]
    fn redundant_grasp_stays_at_rest_without_disturbance() {
        for (model, pose) in [redundant_hexagon(5), redundant_spatial(8)] {
            let start = start_at_rest(&model, &pose).unwrap();
            assert!(start.configuration.self_motion_dim() > 0);
            let tr =
                simulate(&model, &start, &DisturbanceSignal::none(), 0.01, &SimulationOptions::new(1e-4, 10)).unwrap();
            assert!(tr.completed(), "{:?}", tr.end);
            // A random scene may slip at rest already (reported at t = 0); nothing changes later.
            assert!(tr.events.iter().all(|e| e.time_s == 0.0), "{:?}", tr.events);
            let first = &tr.samples[0];
            for s in &tr.samples {
                let moved: f64 = (0..3).map(|k| (s.task_point_m[k] - first.task_point_m[k]).abs()).sum();
                assert!(moved < 1e-12, "t = {} moved {moved:e}", s.time_s);
                let sd = s.self_motion_velocity_rad_s.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                assert!(sd < 1e-9, "t = {}: self-motion velocity {sd:e} rad/s", s.time_s);
                for (q, q0) in s.joint_angles_rad.iter().flatten().zip(start.seeds.iter().flatten()) {
                    assert!((q - q0).abs() < 1e-10, "joint moved: {q} vs {q0}");
                }
            }
            assert_eq!(tr.samples.len(), 11);
        }
    }

    #[test]
    fn redundant_energy_balance_and_constraints() {
        // Planar (no gravity): the torques' work is all kinetic energy. The joint angles and the
        // self-motion are in the state; a wrong qdd (a missing velocity term) breaks the balance.
        let (model, pose) = redundant_hexagon(5);
        let start = start_at_rest(&model, &pose).unwrap();
        let push = large_push(&model) * 0.3;
        let tr =
            simulate(&model, &start, &DisturbanceSignal::constant(push, 300), 0.015, &SimulationOptions::new(5e-5, 40))
                .unwrap();
        assert!(tr.completed(), "{:?}", tr.end);
        let (s0, s1) = (&tr.samples[0], tr.last().unwrap());
        let moved = (0..2).map(|k| (s1.task_point_m[k] - s0.task_point_m[k]).powi(2)).sum::<f64>().sqrt();
        let sd = s1.self_motion_velocity_rad_s.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let (ke, work) = (s1.kinetic_energy_j - s0.kinetic_energy_j, s1.joint_work_j);
        let rel = ((ke - work) / work).abs();
        let (position, velocity) = constraint_residuals(&model, &tr, &start);
        eprintln!(
            "redundant energy: moved {moved:.3e} m, |sd| {sd:.3e} rad/s, rel error {rel:.3e}; residuals {position:.2e} m, {velocity:.2e} m/s"
        );
        assert!(moved > 5e-4, "large motion wanted, moved {moved} m");
        assert!(sd > 1e-2, "the self-motion should be excited, |sd| = {sd} rad/s");
        assert!(rel < 1e-6, "KE {ke} J vs work {work} J: rel {rel:e}");
        assert!(position < 1e-12, "contact residual {position:e} m");
        assert!(velocity < 1e-12, "velocity constraint residual {velocity:e} m/s");

        // Without the velocity terms the same run violates the balance: the test can fail.
        let mut opts = SimulationOptions::new(5e-5, 0);
        opts.velocity_terms = false;
        let push = large_push(&model) * 0.3;
        let tr = simulate(&model, &start, &DisturbanceSignal::constant(push, 300), 0.015, &opts).unwrap();
        let s1 = tr.last().unwrap();
        let rel_dropped =
            ((s1.kinetic_energy_j - tr.samples[0].kinetic_energy_j - s1.joint_work_j) / s1.joint_work_j).abs();
        assert!(rel_dropped > 1e3 * rel, "without velocity terms: rel {rel_dropped:e}");
    }

    #[test]
    fn redundant_spatial_energy_balance_under_gravity() {
        // Gravity does work too: KE change = work of tau + d + work of gravity on links and object
        // (minus the potential energy change, from the recorded poses and angles).
        let (model, pose) = redundant_spatial(8);
        let start = start_at_rest(&model, &pose).unwrap();
        let push = DVector::from_fn(model.hand.dof(), |i, _| [0.02, -0.015, 0.01, 0.012][i % 4]);
        let tr =
            simulate(&model, &start, &DisturbanceSignal::constant(push, 200), 0.01, &SimulationOptions::new(5e-5, 0))
                .unwrap();
        assert!(tr.completed(), "{:?}", tr.end);
        let (s0, s1) = (&tr.samples[0], tr.last().unwrap());
        let potential = |s: &Sample| -> f64 {
            let p = Vector3::from_column_slice(&s.object_position_m);
            let mut u = -model.object.mass * model.gravity.dot(&p);
            for (f, q) in model.hand.fingers.iter().zip(&s.joint_angles_rad) {
                u += crate::hand::dynamics::potential_energy(f, q, &model.gravity);
            }
            u
        };
        let de = s1.kinetic_energy_j - s0.kinetic_energy_j + potential(s1) - potential(s0);
        let work = s1.joint_work_j;
        let rel = ((de - work) / work).abs();
        let (position, velocity) = constraint_residuals(&model, &tr, &start);
        eprintln!("redundant spatial energy: rel error {rel:.3e}; residuals {position:.2e} m, {velocity:.2e} m/s");
        assert!(rel < 1e-6, "energy {de} J vs work {work} J: rel {rel:e}");
        assert!(position < 1e-12 && velocity < 1e-12, "residuals {position:e} m, {velocity:e} m/s");
    }

    #[test]
    fn redundant_fourth_order_convergence() {
        // The projection onto the contacts at every step must not cost the scheme its order.
        let (model, pose) = redundant_hexagon(5);
        let start = start_at_rest(&model, &pose).unwrap();
        let horizon = 0.01;
        let run = |h: f64| {
            let d = DisturbanceSignal::constant(large_push(&model) * 0.3, whole_steps(horizon, h, "h").unwrap());
            let tr = simulate(&model, &start, &d, horizon, &SimulationOptions::new(h, 0)).unwrap();
            assert!(tr.completed(), "{:?}", tr.end);
            let s = tr.last().unwrap().clone();
            (DVector::from_column_slice(&s.object_position_m), DVector::from_vec(s.joint_angles_rad.concat()))
        };
        let (p_ref, q_ref) = run(2.5e-5);
        let (p1, q1) = run(1e-3);
        let (p2, q2) = run(5e-4);
        let ratio = (&p1 - &p_ref).norm() / (&p2 - &p_ref).norm();
        let ratio_q = (&q1 - &q_ref).norm() / (&q2 - &q_ref).norm();
        eprintln!("redundant convergence: ratios {ratio:.2} (position), {ratio_q:.2} (joint angles)");
        assert!((12.0..20.0).contains(&ratio), "position error ratio {ratio}");
        assert!((12.0..20.0).contains(&ratio_q), "joint-angle error ratio {ratio_q}");
    }

    #[test]
    fn energy_balance_needs_the_velocity_terms() {
        // No gravity and no dissipation: the joint torques' work is all kinetic energy (the rigid,
        // non-sliding contacts do no net work on hand plus object).
        let (ke, work, moved) = energy_mismatch(true);
        assert!(moved > 3e-3, "large motion wanted, moved {moved} m");
        let rel = ((ke - work) / work).abs();
        assert!(rel < 1e-7, "KE {ke} J vs work {work} J: rel {rel:e}");
        let (ke, work, _) = energy_mismatch(false);
        let rel_dropped = ((ke - work) / work).abs();
        eprintln!("energy: moved {moved:.3e} m, rel error {rel:.3e}; without h_sys {rel_dropped:.3e}");
        assert!(rel_dropped > 1e-3, "without h_sys the balance should fail: rel {rel_dropped:e}");
    }

    #[test]
    fn fourth_order_convergence() {
        let (model, pose) = hexagon();
        let start = start_at_rest(&model, &pose).unwrap();
        let horizon = 0.02;
        let run = |h: f64| {
            let d = DisturbanceSignal::constant(large_push(&model), whole_steps(horizon, h, "h").unwrap());
            let tr = simulate(&model, &start, &d, horizon, &SimulationOptions::new(h, 0)).unwrap();
            let s = tr.last().unwrap().clone();
            (DVector::from_column_slice(&s.object_position_m), s.twist)
        };
        let (p_ref, v_ref) = run(2.5e-5);
        let (p1, v1) = run(1e-3);
        let (p2, v2) = run(5e-4);
        let e1 = (&p1 - &p_ref).norm();
        let e2 = (&p2 - &p_ref).norm();
        let ratio = e1 / e2;
        assert!((12.0..20.0).contains(&ratio), "position error ratio {ratio} ({e1:e} / {e2:e})");
        eprintln!("convergence: errors {e1:.3e} m, {e2:.3e} m, ratio {ratio:.2}");
        let ratio_v = (DVector::from_vec(v1) - DVector::from_vec(v_ref.clone())).norm()
            / (DVector::from_vec(v2) - DVector::from_vec(v_ref)).norm();
        assert!((12.0..20.0).contains(&ratio_v), "velocity error ratio {ratio_v}");
    }

    #[test]
    fn dexp_inverse_inverts_the_left_jacobian() {
        // Finite difference of exp along theta against w: exp(theta + dexp^-1(theta) w h) ~ exp(w h) exp(theta).
        for theta in [Vector3::new(0.3, -0.2, 0.5), Vector3::new(1e-4, 2e-4, -1e-4)] {
            let w = Vector3::new(0.7, 0.1, -0.4);
            let h = 1e-6;
            let lhs = crate::rotation::exp_so3(&(theta + dexp_inv(&theta) * w * h));
            let rhs = crate::rotation::exp_so3(&(w * h)) * crate::rotation::exp_so3(&theta);
            assert!((lhs - rhs).norm() < 1e-11, "{:e}", (lhs - rhs).norm());
        }
    }

    #[test]
    fn a_grasp_driven_out_of_reach_stops_with_a_reason() {
        let (model, pose) = hexagon();
        let start = start_at_rest(&model, &pose).unwrap();
        let push = DVector::from_fn(model.hand.dof(), |i, _| [3.0, 3.0, 3.0, 3.0][i % 4]);
        let tr =
            simulate(&model, &start, &DisturbanceSignal::constant(push, 2000), 0.2, &SimulationOptions::new(1e-4, 0))
                .unwrap();
        eprintln!("stopped: {:?}", tr.end);
        assert!(!tr.completed(), "expected the grasp to fail under 3 N m");
        let last = tr.last().unwrap();
        assert!(last.task_point_m.iter().all(|v| v.is_finite()));
        assert!(matches!(tr.end, RunEnd::Stopped { .. }));
    }

    #[test]
    fn friction_violations_are_reported() {
        let (mut model, pose) = hexagon();
        // Little squeeze: a modest push already exceeds the friction cones.
        model.internal_force_n = 0.2;
        let start = start_at_rest(&model, &pose).unwrap();
        let tr = simulate(
            &model,
            &start,
            &DisturbanceSignal::constant(large_push(&model), 100),
            0.01,
            &SimulationOptions::new(1e-4, 0),
        )
        .unwrap();
        eprintln!("events: {:?}", tr.events);
        assert!(!tr.events.is_empty());
        assert!(tr.events.iter().all(|e| e.margin_n < 0.0 && e.contact < 2));
    }
}
