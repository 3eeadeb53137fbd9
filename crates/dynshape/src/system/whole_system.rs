//! The dynamics of the whole manipulation system, eq. (7):
//! `M_sys [xdd_O; f_I] = tau + d - h_sys - g_sys`, obtained by substituting the contact forces of
//! eq. (5) and the joint accelerations of eq. (6) into the hand dynamics of eq. (3).
//!
//! # Redundant fingers (beyond the paper)
//!
//! Eq. (6) inverts the finger Jacobian, which needs `n_i = d` joints per finger. With more joints
//! the contact constraint `J qd = W^T xd_O` (eq. (1)) leaves the self-motion of each finger free:
//! with `J#` the right pseudo-inverse (`J J# = I`, range in the row space of `J`) and `Z` the
//! block-diagonal orthonormal basis of the null space of `J` (n_q x n_s, `n_s = sum (n_i - d)`,
//! [`GraspConfiguration::self_motion_basis`]), every joint velocity that keeps the contacts is
//!
//! `qd = J# W^T xd_O + Z sd`, with `sd = Z^T qd` (rad/s),
//!
//! and, differentiating the constraint (`J qdd + Jdot qd = W^T xdd_O + Wdot^T xd_O`), every joint
//! acceleration that keeps them is `qdd = J# (W^T xdd_O + Wdot^T xd_O - Jdot qd) + Z sdd` with
//! `sdd = Z^T qdd` (the null-space component; no derivative of `Z` or `J#` appears because `sdd`
//! is defined as that component). Substituting this and eq. (5) into eq. (3),
//! `M_H qdd + h_H + g_H = tau - J^T f`, gives
//!
//! `M_sys [xdd_O; f_I; sdd] = tau + d - h_sys - g_sys`,
//! `M_sys = [M_H J# W^T + J^T W+ M_O,  J^T E,  M_H Z]`,
//! `h_sys = h_H + M_H J# (Wdot^T xd_O - Jdot qd) + J^T W+ h_O`, `g_sys = g_H + J^T W+ g_O`,
//!
//! with `qd` the full joint velocity above (self-motion included) in `h_H` and `Jdot qd`. `M_sys`
//! is still square: `m + n_I + n_s = m + (d n - m) + (n_q - d n) = n_q`. For square fingers `Z` is
//! empty, `J# = J^-1` and this is eq. (7) exactly (computed with LU solves against `J`, see
//! [`whole_system`]).

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::SystemModel;
use super::configuration::{GraspConfiguration, contact_finger};
use crate::error::Infeasibility;
use crate::hand::dynamics::{bias_torques, gravity_torques, mass_matrix};
use crate::hand::kinematics::tip_jacobian_dot;

/// Smallest accepted reciprocal condition of `M_sys`.
pub const SINGULAR_SYSTEM_RCOND: f64 = 1e-12;

/// The terms of eq. (7) at one configuration and object twist. Joint-space quantities have
/// `n_q` rows (all joints stacked); object-space ones `m` (3 planar, 6 spatial).
#[derive(Debug, Clone)]
pub struct WholeSystem {
    /// Joint velocities `J^-1 W^T xdot_O` (eq. (1)), rad/s.
    pub joint_velocities: DVector<f64>,
    /// Hand inertia `M_H` (n_q x n_q, block diagonal), kg m^2.
    pub mass_hand: DMatrix<f64>,
    /// Hand velocity terms `h_H`, N m.
    pub bias_hand: DVector<f64>,
    /// Hand gravity torques `g_H`, N m.
    pub gravity_hand: DVector<f64>,
    /// Object inertia `M_O` (m x m), restricted, kg and kg m^2.
    pub mass_object: DMatrix<f64>,
    /// Object velocity terms `h_O` (gyroscopic moment), restricted.
    pub bias_object: DVector<f64>,
    /// Object gravity wrench `g_O = [-m g; 0]`, restricted.
    pub gravity_object: DVector<f64>,
    /// `M_sys` (n_q x n_q): columns `[M_H J^-1 W^T + J^T W+ M_O, J^T E]`.
    pub mass_system: DMatrix<f64>,
    /// `h_sys = h_H + M_H J^-1 (Wdot^T xdot_O - Jdot thetadot) + J^T W+ h_O`, N m.
    pub bias_system: DVector<f64>,
    /// `g_sys = g_H + J^T W+ g_O`, N m.
    pub gravity_system: DVector<f64>,
    /// Number of self-motion coordinates `n_s` (the last columns of `M_sys`); 0 for square fingers.
    pub self_motion_dim: usize,
    /// `J# (Wdot^T xd_O - Jdot qd)`, rad/s^2 (n_q): the part of the joint accelerations that the
    /// velocities alone fix, so that `qdd = J# W^T xdd_O + Z sdd + joint_acceleration_bias`
    /// (module doc; `J# = J^-1` for square fingers).
    pub joint_acceleration_bias: DVector<f64>,
    /// `J# W^T` (n_q x m), rad/m and rad/rad: the joint velocities that follow the object twist
    /// without self-motion (eq. (1); `J^-1 W^T` for square fingers).
    pub object_to_joint_velocity: DMatrix<f64>,
}

/// The object's inertia about its centre of mass in the hand frame, and its mass.
fn object_inertia_world(model: &SystemModel, config: &GraspConfiguration) -> (f64, Matrix3<f64>) {
    let r = config.pose.rotation;
    (model.object.mass, r * model.object.inertia * r.transpose())
}

/// Evaluate eq. (7) at `config` with object twist `twist` (restricted coordinates, m/s and rad/s)
/// and no self-motion velocity. For a hand with square fingers this is the paper's arithmetic
/// (LU solves with `J`); with redundant fingers the generalised form of the module doc.
pub fn whole_system(model: &SystemModel, config: &GraspConfiguration, twist: &DVector<f64>) -> WholeSystem {
    if config.self_motion_dim() == 0 {
        square_whole_system(model, config, twist)
    } else {
        let zero = DVector::zeros(config.self_motion_dim());
        general_whole_system(model, config, twist, &zero)
    }
}

/// Eq. (7) generalised to redundant fingers (module doc) at object twist `twist` and self-motion
/// velocity `self_motion_velocity` (`sd`, rad/s, dim n_s). For square fingers (n_s = 0) `twist`
/// alone matters and the result is [`whole_system`]'s.
pub fn whole_system_with_self_motion(
    model: &SystemModel,
    config: &GraspConfiguration,
    twist: &DVector<f64>,
    self_motion_velocity: &DVector<f64>,
) -> WholeSystem {
    if config.self_motion_dim() == 0 {
        square_whole_system(model, config, twist)
    } else {
        general_whole_system(model, config, twist, self_motion_velocity)
    }
}

/// The hand's mass matrix, velocity and gravity torques and `Jdot qd` (restricted, d n), summed
/// finger by finger at joint velocities `qd`; `Jdot` of each finger's contact point.
fn hand_terms(
    model: &SystemModel,
    config: &GraspConfiguration,
    joint_velocities: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>, DVector<f64>, DVector<f64>) {
    let res = &model.restriction;
    let d = res.point_dim();
    let nq = model.hand.dof();
    let mut mass_hand = DMatrix::zeros(nq, nq);
    let mut bias_hand = DVector::zeros(nq);
    let mut gravity_hand = DVector::zeros(nq);
    let mut jdot_qd = DVector::zeros(d * model.contacts.len());
    let mut offset = 0;
    for (i, finger) in model.hand.fingers.iter().enumerate() {
        let n = finger.dof();
        let qi = &config.finger_angles[i];
        let qdi: Vec<f64> = joint_velocities.rows(offset, n).iter().copied().collect();
        mass_hand.view_mut((offset, offset), (n, n)).copy_from(&mass_matrix(finger, qi));
        bias_hand.rows_mut(offset, n).copy_from(&bias_torques(finger, qi, &qdi));
        gravity_hand.rows_mut(offset, n).copy_from(&gravity_torques(finger, qi, &model.gravity));
        let u = config.tip_contact_offsets.get(i).copied().unwrap_or_else(Vector3::zeros);
        let contact = contact_finger(finger, &u);
        let jd = res.point_basis.transpose() * tip_jacobian_dot(&contact, qi, &qdi);
        let qdv = DVector::from_column_slice(&qdi);
        jdot_qd.rows_mut(d * i, d).copy_from(&(jd * qdv));
        offset += n;
    }
    (mass_hand, bias_hand, gravity_hand, jdot_qd)
}

/// The object's restricted inertia, velocity and gravity terms and `Wdot^T xd` at `twist` (the
/// centripetal acceleration `omega x (omega x rho_i)` of each contact point).
fn object_terms(
    model: &SystemModel,
    config: &GraspConfiguration,
    twist: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>, DVector<f64>, DVector<f64>) {
    let res = &model.restriction;
    let d = res.point_dim();
    let t = res.twist_matrix();
    let (mass, inertia) = object_inertia_world(model, config);
    let mut mo6 = DMatrix::<f64>::zeros(6, 6);
    mo6.view_mut((0, 0), (3, 3)).fill_diagonal(mass);
    mo6.view_mut((3, 3), (3, 3)).copy_from(&inertia);
    let mass_object = t.transpose() * &mo6 * &t;
    let twist6 = &t * twist;
    let omega = Vector3::new(twist6[3], twist6[4], twist6[5]);
    let mut h6 = DVector::<f64>::zeros(6);
    h6.rows_mut(3, 3).copy_from(&omega.cross(&(inertia * omega)));
    let bias_object = t.transpose() * h6;
    let mut g6 = DVector::<f64>::zeros(6);
    g6.rows_mut(0, 3).copy_from(&(-mass * model.gravity));
    let gravity_object = t.transpose() * g6;
    let mut wdot_xd = DVector::zeros(d * model.contacts.len());
    for (i, rho) in config.rho.iter().enumerate() {
        let a = omega.cross(&omega.cross(rho));
        wdot_xd.rows_mut(d * i, d).copy_from(&(res.point_basis.transpose() * a));
    }
    (mass_object, bias_object, gravity_object, wdot_xd)
}

/// The generalised eq. (7) of the module doc, for any hand (square fingers included: then `Z` is
/// empty and `J# = J^-1` up to rounding, which the tests check against eq. (7)).
pub(crate) fn general_whole_system(
    model: &SystemModel,
    config: &GraspConfiguration,
    twist: &DVector<f64>,
    self_motion_velocity: &DVector<f64>,
) -> WholeSystem {
    let nq = model.hand.dof();
    let j = &config.jacobian;
    let w = &config.grasp_matrix;
    // A non-finite J (never produced by `configure`) gives a zero pseudo-inverse and hence a
    // singular M_sys, reported by `mass_system_inverse`.
    let jpinv = crate::linalg::pseudo_inverse(j, 1e-12).unwrap_or_else(|_| DMatrix::zeros(nq, j.nrows()));
    let z = config.self_motion_basis();
    let ns = z.ncols();
    let sd = if self_motion_velocity.len() == ns { self_motion_velocity.clone() } else { DVector::zeros(ns) };
    let jpinv_wt = &jpinv * w.transpose();
    let joint_velocities = &jpinv_wt * twist + &z * &sd;
    let (mass_hand, bias_hand, gravity_hand, jdot_qd) = hand_terms(model, config, &joint_velocities);
    let (mass_object, bias_object, gravity_object, wdot_xd) = object_terms(model, config, twist);
    let jt = j.transpose();
    let jt_wp = &jt * &config.grasp_pinv;
    let m = w.nrows();
    let ni = config.internal.dim();
    let mut mass_system = DMatrix::zeros(nq, m + ni + ns);
    mass_system.columns_mut(0, m).copy_from(&(&mass_hand * &jpinv_wt + &jt_wp * &mass_object));
    mass_system.columns_mut(m, ni).copy_from(&(&jt * &config.internal.basis));
    mass_system.columns_mut(m + ni, ns).copy_from(&(&mass_hand * &z));
    let accel_term = &jpinv * (wdot_xd - jdot_qd);
    let bias_system = &bias_hand + &mass_hand * &accel_term + &jt_wp * &bias_object;
    let gravity_system = &gravity_hand + &jt_wp * &gravity_object;
    WholeSystem {
        joint_velocities,
        mass_hand,
        bias_hand,
        gravity_hand,
        mass_object,
        bias_object,
        gravity_object,
        mass_system,
        bias_system,
        gravity_system,
        self_motion_dim: ns,
        joint_acceleration_bias: accel_term,
        object_to_joint_velocity: jpinv_wt,
    }
}

/// Eq. (7) for square fingers, with LU solves against `J` (the paper's arithmetic).
fn square_whole_system(model: &SystemModel, config: &GraspConfiguration, twist: &DVector<f64>) -> WholeSystem {
    let nq = model.hand.dof();
    let j = &config.jacobian;
    let w = &config.grasp_matrix;
    let jlu = j.clone().lu();
    let contact_velocity = w.transpose() * twist;
    let joint_velocities = jlu.solve(&contact_velocity).unwrap_or_else(|| DVector::zeros(nq));
    let (mass_hand, bias_hand, gravity_hand, jdot_qd) = hand_terms(model, config, &joint_velocities);
    let (mass_object, bias_object, gravity_object, wdot_xd) = object_terms(model, config, twist);

    let jt = j.transpose();
    let jinv_wt = jlu.solve(&w.transpose()).unwrap_or_else(|| DMatrix::zeros(nq, w.nrows()));
    let jt_wp = &jt * &config.grasp_pinv;
    let m = w.nrows();
    let ni = config.internal.dim();
    let mut mass_system = DMatrix::zeros(nq, m + ni);
    mass_system.columns_mut(0, m).copy_from(&(&mass_hand * &jinv_wt + &jt_wp * &mass_object));
    mass_system.columns_mut(m, ni).copy_from(&(&jt * &config.internal.basis));
    let accel_term = jlu.solve(&(wdot_xd - jdot_qd)).unwrap_or_else(|| DVector::zeros(nq));
    let bias_system = &bias_hand + &mass_hand * &accel_term + &jt_wp * &bias_object;
    let gravity_system = &gravity_hand + &jt_wp * &gravity_object;
    WholeSystem {
        joint_velocities,
        mass_hand,
        bias_hand,
        gravity_hand,
        mass_object,
        bias_object,
        gravity_object,
        mass_system,
        bias_system,
        gravity_system,
        self_motion_dim: 0,
        joint_acceleration_bias: accel_term,
        object_to_joint_velocity: jinv_wt,
    }
}

/// The inverse of `M_sys`, or the reason it has none.
pub fn mass_system_inverse(ws: &WholeSystem) -> Result<DMatrix<f64>, Infeasibility> {
    let m = &ws.mass_system;
    if m.nrows() != m.ncols() {
        return Err(Infeasibility::SingularSystem { rcond: 0.0 });
    }
    // A non-finite M_sys counts as singular (rcond 0).
    let rcond = crate::linalg::inverse_condition(m).unwrap_or(0.0);
    if rcond <= SINGULAR_SYSTEM_RCOND {
        return Err(Infeasibility::SingularSystem { rcond });
    }
    m.clone().try_inverse().ok_or(Infeasibility::SingularSystem { rcond })
}

/// Solve eq. (7) for the object acceleration (m/s^2, rad/s^2, restricted) and the internal-force
/// magnitudes (N) under joint torques `tau` (N m, disturbance included). With redundant fingers
/// the self-motion accelerations are dropped (see [`solve_accelerations_with_self_motion`]).
pub fn solve_accelerations(
    ws: &WholeSystem,
    m: usize,
    tau: &DVector<f64>,
) -> Result<(DVector<f64>, DVector<f64>), Infeasibility> {
    let (xdd, fi, _) = solve_accelerations_with_self_motion(ws, m, tau)?;
    Ok((xdd, fi))
}

/// `(xdd_O, f_I, sdd)`: object acceleration (m/s^2, rad/s^2), internal-force magnitudes (N),
/// self-motion accelerations (rad/s^2).
pub type StateAccelerations = (DVector<f64>, DVector<f64>, DVector<f64>);

/// Solve the generalised eq. (7) for `[xdd_O; f_I; sdd]`: object acceleration (m/s^2, rad/s^2),
/// internal-force magnitudes (N) and self-motion accelerations (rad/s^2, dim n_s).
pub fn solve_accelerations_with_self_motion(
    ws: &WholeSystem,
    m: usize,
    tau: &DVector<f64>,
) -> Result<StateAccelerations, Infeasibility> {
    let rhs = tau - &ws.bias_system - &ws.gravity_system;
    let sol = ws.mass_system.clone().lu().solve(&rhs).ok_or(Infeasibility::SingularSystem { rcond: 0.0 })?;
    let n = sol.len();
    let ns = ws.self_motion_dim.min(n.saturating_sub(m));
    let ni = n.saturating_sub(m + ns);
    Ok((sol.rows(0, m).into_owned(), sol.rows(m, ni).into_owned(), sol.rows(m + ni, ns).into_owned()))
}

/// Contact forces of eq. (5), restricted coordinates (d n), N: `W+ (M_O xdd + h_O + g_O) + E f_I`.
pub fn contact_forces(
    ws: &WholeSystem,
    config: &GraspConfiguration,
    object_acceleration: &DVector<f64>,
    internal_force: &DVector<f64>,
) -> DVector<f64> {
    let wrench = &ws.mass_object * object_acceleration + &ws.bias_object + &ws.gravity_object;
    &config.grasp_pinv * wrench + &config.internal.basis * internal_force
}
