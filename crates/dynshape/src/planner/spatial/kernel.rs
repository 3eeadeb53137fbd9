//! The criterion kernel of the spatial planner: from a reachable, force-closed candidate (object
//! pose, one contact per finger, each finger's joint angles from its inverse kinematics) to the
//! condition number `c` of `N` (eqs. (12)-(13)), its singular values and left singular vectors,
//! and the precision test, with no heap allocation.
//!
//! # What it computes
//!
//! The same quantities as the general path ([`crate::analysis::analysis_data`]: configure, eq. (7),
//! linearise, eq. (12)) for a spatial scene with square fingers (3 joints, point or sphere tips)
//! and [`StiffnessModel::Paper`], but in closed form from small per-finger tables:
//!
//! * **Object rows of `M_sys^-1`** (eq. (7)). Eliminating the joint accelerations and the contact
//!   forces from `M_H qdd + J^T f = tau`, `J qdd = W^T xdd` and `M_O xdd = W f` gives
//!   `B_x = M_eff^-1 W J^-T` with the effective inertia `M_eff = M_O + sum_i W_i Lambda_i W_i^T`
//!   and `Lambda_i = J_i^-T M_i J_i^-1` the finger's inertia seen at its contact. `B_x` is the
//!   object block of `M_sys^-1` for every choice of `E` and of the right inverse `W+` (both only
//!   add columns in the span of `J^T E`, which the object rows annihilate). Hence
//!   `Q = B_x B_x^T = M_eff^-1 (sum_i W_i (J_i J_i^T)^-1 W_i^T) M_eff^-1` (6 x 6).
//! * **Stiffness** `K = B_x G`, `G = d g_sys / d x_O` (eqs. (9)-(11)) with
//!   `g_sys = g_H + J^T W+ g_O`. Moving the object by `[dp; dtheta]` moves contact `i` by
//!   `W_i^T dx` and its finger by `dq_i = J_i^-1 W_i^T dx`, and turns `rho_i`. With
//!   `f0 = W+ g_O` and `d(W+) = -W+ dW W+ + (I - W+ W) dW^T (W W^T)^-1` (Moore-Penrose), the
//!   second term is annihilated by `W` and
//!   `W J^-T G = sum_i W_i S_i W_i^T - [0 0; 0 Gamma]`, with the contact-space stiffness
//!   `S_i = J_i^-T (d g_H,i/dq + d(J_i^T f0_i)/dq) J_i^-1` and
//!   `Gamma = sum_i (rho_i f0_i^T - (rho_i . f0_i) I)` (the turning of the lever arms), so
//!   `K = M_eff^-1 W J^-T G` (6 x 6). `S_i` is a table term plus `f0_i`-weighted table terms.
//! * **`N N^T`** (eq. (12)): the blocks are `P (-s K)^k B_x` (`s` the convention's `time_unit^2`,
//!   `n_q` blocks when `K != 0`, one when `K = 0` or for the acceleration convention, as in
//!   [`crate::accuracy::output_controllability`]), so `N N^T = sum_k F_k F_k^T` with
//!   `F_k = P (-s K)^k X` (d x 6, d = 3 for the position output, 6 for the pose output) and the
//!   square root `X = M_eff^-1 L_S` of `Q` (`S_c = sum_i W_i (J_i J_i^T)^-1 W_i^T = L_S L_S^T`,
//!   Cholesky). `X` is invertible, so `F_k = P X A'^k` with the similar step
//!   `A' = X^-1 (-s K) X = -s L_S^-1 K_w X` (`X^-1 = L_S^-1 M_eff`, `K = M_eff^-1 K_w`): one
//!   d x 6 by 6 x 6 product per block instead of two (`V_(k+1) = V_k (-s K)` and `V_k X`), and
//!   neither `K` nor `Q` is formed.
//! * **Singular values and vectors** of `N`: the eigenvalues (square roots) and eigenvectors of the
//!   d x d `N N^T`, by cyclic Jacobi on a fixed-size matrix (not nalgebra's SVD, see
//!   `crate::linalg`). This squares `N`'s condition number (`sigma_min` to about `eps c^2`
//!   relative), so above [`ACCURATE_CONDITION_THRESHOLD`] the singular values and vectors are
//!   recomputed from a square root of `N N^T`: `F = U0^T [F_0, F_1, ...]` with `U0` the Gram
//!   eigenvectors, by one-sided Jacobi on `F`'s rows (`eps c` relative, as the
//!   general path's SVD of `N`).
//! * **Precision test**: the largest principal angle between the precision axis or plane (output
//!   coordinates) and the span of as many smallest left singular vectors
//!   ([`crate::accuracy::precision`]), `atan2(sin_max, cos_min)`, and whether it is within
//!   `task.angle_tolerance_deg`.
//!
//! # Outside the kernel
//!
//! * **Redundant fingers** (more joints than contact components, the Allegro's four-joint
//!   fingers): the closed form above rests on `J_i` being square. With `n_i > 3` joints the
//!   contact leaves each finger a self-motion, which eq. (7) keeps as state (`n_s` coordinates
//!   beside the object's, `crate::system::whole_system`): the linear model of eqs. (9)-(11) is of
//!   dimension `6 + n_s`, its stiffness holds the derivatives along the self-motion too, the
//!   posture the finger takes is the posture rule's (a nonlinear solve per contact, not a
//!   closed-form inverse), and `N`'s blocks are `P (-K)^k B_x` of the larger system. A kernel
//!   would be a new reduction of that `(6 + n_s)`-dimensional system per candidate; there is
//!   none, and such candidates take the general path (their finger tests are shared by the
//!   pose's candidates, and the candidates run in parallel).
//! * **Planar scenes written in 3-D** (a `motion_plane`): the planar planner's pair kernel covers
//!   Section V's scene; the spatial kernel's fixed 6 x 6 arithmetic is that of the full twist
//!   space, and a restricted twist basis changes every block's dimension. Such scenes take the
//!   general path.
//!
//! The internal force at rest does not enter: with [`StiffnessModel::Paper`] `K` holds only
//! `G = d g_sys / d x_O`, and `g_sys` does not contain `f_I`; both internal-force rules give the
//! same `N`.
//!
//! # Split of the work
//!
//! 1. [`FingerContactTable`], once per (pose, finger, contact) with the finger's joint angles:
//!    `rho_i`, the finger's shares `W_i Lambda_i W_i^T` of `M_eff` and `W_i (J_i J_i^T)^-1 W_i^T`
//!    of `S_c` (packed 6 x 6: a candidate only adds them), the gravity term
//!    `J_i^-T (d g_H,i / dq) J_i^-1` and the three curvature terms
//!    `J_i^-T (d J_i[r,:]^T / dq) J_i^-1` (r = x, y, z). The gravity-torque derivative is a
//!    sixth-order central difference in the joint angles (step [`GRAVITY_TORQUE_STEP_RAD`],
//!    relative error about `1e-13`); the Jacobian's derivative is analytic
//!    ([`crate::hand::kinematics::tip_jacobian_dot`] along unit joint velocities).
//! 2. [`PoseTerms`], once per object pose: `M_O` rotated (6 x 6), `g_O`, the task map `P`, the
//!    precision basis and the screen's direction, the convention.
//! 3. [`evaluate`], per candidate: the sums of the tables, two 6 x 6 Cholesky factorisations
//!    (`M_eff`, `S_c`), `X`, with gravity the rest force `f0 = W+ g_O` (a 3 x 3 Schur complement of
//!    `W W^T`), `K_w` and `A'`, the block recursion, a d x d Jacobi eigenproblem and the angle:
//!    fixed-size arrays of rows on the stack (hand-written loops that the compiler unrolls and
//!    vectorises; nalgebra's generic triangular solves, Cholesky and matrix copies were about
//!    45 % of the time before, see the Speed section).
//! 4. [`evaluate_screened`], as the planner calls it: the same up to `N N^T`, then a cheap exact
//!    test on `N N^T` ([`proven_outside_tolerance`]: bounds on the Rayleigh quotient of the
//!    precision plane's normal or axis, with a [`SCREEN_MARGIN`] for rounding) that returns
//!    [`Screened::OutsideTolerance`] for a full-rank candidate that certainly fails the precision
//!    test, without its eigenvectors or its accurate singular values. On `plan trifinger_peg` 1 %
//!    of the candidates pass the precision test, so most stop there; a test checks on thousands of
//!    (candidate, subspace, tolerance) triples that it never rejects one the full kernel accepts.
//!
//! # What the caller precomputes
//!
//! Per (pose, finger, contact), after its staged tests (reachability, inverse kinematics, joint
//! limits, the finger Jacobian's ratio against
//! [`crate::system::configuration::SINGULAR_JACOBIAN_RATIO`], collisions): the joint angles (for
//! a fingertip sphere, with the sphere's centre at `c + r n`, as `configure` places it), then
//! [`FingerContactTable::new`]. Per pose: [`PoseTerms::new`]. Per candidate (force-closed, so `W`
//! has rank 6): [`evaluate`] with the fingers' tables in the model's finger order.
//!
//! # Speed
//!
//! In the planner ([`super::search::evaluate_pose`]) the kernel is not the search's main cost
//! when the candidates of a pose are few (a uniformly sampled search): there the finger tests
//! (inverse kinematics) and the tables (two thirds of them the gravity-torque difference) of each
//! pose dominate. Enumerating, or sampling by pose (`plan.sets_per_sampled_pose`, the default),
//! shares them.
//!
//! `cargo bench -p dynshape --bench plan_spatial_kernel` measures the kernel on trifinger_peg
//! (3 fingers, gravity, 9 blocks of `N`, [`evaluate`] without the screen); its figures are in
//! `docs/performance.md`. About 5.4 kflop per candidate (counted by hand in the bench: the block
//! loop 2.4 kflop, the gravity terms and `A'` 1.5, the Jacobi 0.7, the reductions 0.8): the
//! kernel is bound by latency (the Cholesky pivots, the Jacobi rotations' square roots and
//! divisions), not by the arithmetic. Why fixed-size arrays with hand-written 6 x 6 Cholesky and
//! solves: nalgebra's generic ones on `Matrix6` took 40 % of the time; why `Reduced` is filled in
//! place: returned by value, its copies took 11 %.
//!
//! # Scope and the general path
//!
//! The fast path covers spatial scenes (no planar restriction), square fingers (3 joints) and
//! [`StiffnessModel::Paper`]; [`fast_path_support`] says whether a model qualifies and why not.
//! Otherwise (a redundant finger such as the Allegro's four joints, a planar restriction, the
//! internal-force stiffness) the caller uses [`general_criterion`], the general analysis, which
//! returns the same [`Criterion`] type, and counts those candidates.
//!
//! # Agreement with the general path
//!
//! Without gravity (`K = 0`) the kernel equals the general path to rounding (about `1e-13`
//! relative on `c`, see the tests). With gravity the general path's `G` is a central difference
//! over re-solved inverse kinematics (step [`crate::accuracy::linearization::POSE_STEP`]), whose
//! error (around `1e-8` relative) is far larger than the kernel's; the tests check the kernel's
//! `K` against that difference at its accuracy, and everything after `K` against the general
//! path's own arithmetic fed with the kernel's `K`, to `1e-12`.

// Index loops over the fixed-size arrays of rows: they read as the matrix algebra they are, and
// the compiler unrolls them (constant bounds) without bounds checks.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Cholesky, Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use crate::accuracy::output_controllability::NConvention;
use crate::accuracy::precision::precision_subspace;
use crate::analysis::AnalysisOptions;
use crate::hand::dynamics::{gravity_torques, mass_matrix};
use crate::hand::kinematics::{forward_kinematics, tip_jacobian, tip_jacobian_dot};
use crate::space::Dimension;
use crate::system::configuration::contact_finger;
use crate::system::{ObjectPose, StiffnessModel, SystemModel, TaskOutput};

/// Joint-angle step of the sixth-order central difference of the gravity torques, rad.
pub const GRAVITY_TORQUE_STEP_RAD: f64 = 1e-3;

/// Joints of a finger the fast path handles: one per contact-force component in space.
pub const SQUARE_FINGER_JOINTS: usize = 3;

/// Why a candidate or a model is not evaluated by the fast kernel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KernelError {
    /// The model is outside the fast path (use [`general_criterion`]).
    #[error("the fast criterion kernel does not cover this model: {0}")]
    Unsupported(&'static str),
    /// A finger's contact Jacobian cannot be inverted at the candidate.
    #[error("finger {finger}: contact Jacobian not invertible")]
    SingularJacobian {
        /// Finger index.
        finger: usize,
    },
    /// `W W^T` is singular: the contacts cannot resist every wrench (e.g. two contacts in space).
    #[error("grasp matrix rank deficient")]
    RankDeficientGrasp,
    /// `M_eff` is not positive definite (never for positive masses; a non-finite table).
    #[error("effective inertia not positive definite")]
    SingularInertia,
    /// Fewer than one or more than [`MAX_FINGERS`] fingers, or a finger count that differs from
    /// the model's.
    #[error("{0} fingers: the kernel takes 1 to {MAX_FINGERS}, one per model contact")]
    FingerCount(usize),
}

/// Largest number of fingers a candidate may have.
pub const MAX_FINGERS: usize = 5;

/// Whether the fast kernel covers `model` under `options`: `Ok(())`, or the reason (then use
/// [`general_criterion`]).
///
/// # Errors
/// [`KernelError::Unsupported`] naming the first unsupported feature.
pub fn fast_path_support(model: &SystemModel, options: &AnalysisOptions) -> Result<(), KernelError> {
    if model.restriction.dimension != Dimension::Spatial
        || model.restriction.twist_basis != crate::space::Restriction::spatial().twist_basis
    {
        return Err(KernelError::Unsupported("planar restriction (use the planar planner or the general path)"));
    }
    if options.stiffness != StiffnessModel::Paper {
        return Err(KernelError::Unsupported("stiffness model with_internal_force"));
    }
    if model.hand.fingers.iter().any(|f| f.dof() != SQUARE_FINGER_JOINTS) {
        return Err(KernelError::Unsupported("a finger without exactly 3 joints (redundant finger)"));
    }
    let nf = model.hand.fingers.len();
    if nf == 0 || nf > MAX_FINGERS {
        return Err(KernelError::FingerCount(nf));
    }
    if let TaskOutput::Pose { characteristic_length_m } = model.task.output
        && !(characteristic_length_m.is_finite() && characteristic_length_m > 0.0)
    {
        return Err(KernelError::Unsupported("pose output with a non-positive characteristic length"));
    }
    Ok(())
}

/// A symmetric matrix stored as its packed lower triangle, row by row: entry `(i, j)`, `j <= i`,
/// at [`packed`]`(i, j)`; 21 numbers for a 6 x 6.
pub type PackedSym6 = [f64; 21];

/// Index of entry `(i, j)`, `j <= i`, in a packed lower triangle.
#[inline(always)]
const fn packed(i: usize, j: usize) -> usize {
    i * (i + 1) / 2 + j
}

/// A 6 x 6 matrix as rows (the kernel's fixed-size arithmetic: the compiler unrolls and
/// vectorises the row operations, which nalgebra's generic column-major views kept it from).
type Rows6 = [[f64; 6]; 6];

/// The per (pose, finger, contact) terms of the kernel, in the hand frame. Built once per
/// reachable contact of a finger at a pose, shared by every candidate that uses it. The two
/// wrench-space sums of eq. (7) are stored already mapped through `W_i` (the map depends only on
/// `rho_i`, fixed in the table), so that a candidate only adds them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerContactTable {
    /// Contact point minus the object's centre of mass, `rho_i`, m.
    pub rho: Vector3<f64>,
    /// `W_i Lambda_i W_i^T` (packed, 6 x 6), with `Lambda_i = J_i^-T M_i J_i^-1` (kg) the
    /// finger's inertia seen at its contact point: its share of `M_eff`; kg, kg m, kg m^2.
    pub wrench_inertia: PackedSym6,
    /// `W_i (J_i J_i^T)^-1 W_i^T` (packed, 6 x 6), `(J_i J_i^T)^-1 = J_i^-T J_i^-1` in
    /// rad^2/m^2 (and times m, m^2 in the moment rows): the finger's share of `S_c`.
    pub wrench_compliance: PackedSym6,
    /// `J_i^-T (d g_H,i / dq) J_i^-1`, N/m: gravity stiffness of the finger at its contact.
    pub gravity_contact_stiffness: Matrix3<f64>,
    /// `J_i^-T D_r J_i^-1` for `r = x, y, z`, 1/m, with `D_r[a][k] = d J_i[r][a] / d q_k`: weighted
    /// by the contact force `f0_i[r]` (N) they give the stiffness of `J_i^T f0_i`.
    pub jacobian_curvature: [Matrix3<f64>; 3],
}

/// The packed lower triangle of the symmetric `m` (its lower entries).
fn pack(m: &Matrix6<f64>) -> PackedSym6 {
    let mut p = [0.0; 21];
    for i in 0..6 {
        for j in 0..=i {
            p[packed(i, j)] = m[(i, j)];
        }
    }
    p
}

/// The symmetric 6 x 6 matrix of a packed lower triangle.
pub fn unpack(p: &PackedSym6) -> Matrix6<f64> {
    Matrix6::from_fn(|i, j| if j <= i { p[packed(i, j)] } else { p[packed(j, i)] })
}

/// Sixth-order central difference of `f` (vector of length `n`) along joint `k` at `q`.
fn central_difference6(f: &dyn Fn(&[f64]) -> nalgebra::DVector<f64>, q: &[f64], k: usize, h: f64) -> Vec<f64> {
    let at = |s: f64| {
        let mut x = q.to_vec();
        x[k] += s * h;
        f(&x)
    };
    let (p1, m1, p2, m2, p3, m3) = (at(1.0), at(-1.0), at(2.0), at(-2.0), at(3.0), at(-3.0));
    (0..p1.len()).map(|r| (45.0 * (p1[r] - m1[r]) - 9.0 * (p2[r] - m2[r]) + (p3[r] - m3[r])) / (60.0 * h)).collect()
}

impl FingerContactTable {
    /// The table of finger `finger` of `model` with joint angles `joint_angles` (rad, from its
    /// inverse kinematics at the candidate) touching the object, whose centre of mass is at
    /// `object_position` (m, hand frame), at `contact_point` (m, hand frame). For a fingertip
    /// sphere the contact point is taken fixed in the fingertip at these angles, as
    /// [`crate::system::configuration::configure`] does (the sphere's centre, the finger's tip
    /// point, is `contact + r n`).
    ///
    /// # Errors
    /// [`KernelError::Unsupported`] for a finger without 3 joints, [`KernelError::SingularJacobian`]
    /// when its contact Jacobian has no inverse.
    pub fn new(
        model: &SystemModel,
        finger: usize,
        joint_angles: &[f64],
        contact_point: &Vector3<f64>,
        object_position: &Vector3<f64>,
    ) -> Result<Self, KernelError> {
        let f = model.hand.fingers.get(finger).ok_or(KernelError::FingerCount(finger + 1))?;
        if f.dof() != SQUARE_FINGER_JOINTS || joint_angles.len() != SQUARE_FINGER_JOINTS {
            return Err(KernelError::Unsupported("a finger without exactly 3 joints (redundant finger)"));
        }
        let kin = forward_kinematics(f, joint_angles);
        let u = if f.tip_radius > 0.0 {
            let last = kin.link_rotations.last().copied().unwrap_or(f.base_rotation);
            last.transpose() * (contact_point - kin.tip)
        } else {
            Vector3::zeros()
        };
        let eff = contact_finger(f, &u);
        let eff_kin = forward_kinematics(&eff, joint_angles);
        let jac = tip_jacobian(&eff, &eff_kin);
        let j = Matrix3::from_fn(|r, c| jac[(r, c)]);
        let j_inv = j
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .ok_or(KernelError::SingularJacobian { finger })?;
        let mh = mass_matrix(f, joint_angles);
        let mass = Matrix3::from_fn(|r, c| mh[(r, c)]);
        let gravity = model.gravity;
        let g_of = |q: &[f64]| gravity_torques(f, q, &gravity);
        let mut dg = Matrix3::zeros();
        if gravity != Vector3::zeros() {
            for k in 0..3 {
                let col = central_difference6(&g_of, joint_angles, k, GRAVITY_TORQUE_STEP_RAD);
                for (r, v) in col.iter().enumerate() {
                    dg[(r, k)] = *v;
                }
            }
        }
        // dJ/dq_k: Jdot along the unit joint velocity e_k (analytic).
        let mut dj = [Matrix3::zeros(); 3];
        for (k, djk) in dj.iter_mut().enumerate() {
            let mut e = [0.0; 3];
            e[k] = 1.0;
            let m = tip_jacobian_dot(&eff, joint_angles, &e);
            *djk = Matrix3::from_fn(|r, c| m[(r, c)]);
        }
        let j_inv_t = j_inv.transpose();
        let mut curvature = [Matrix3::zeros(); 3];
        for (r, cur) in curvature.iter_mut().enumerate() {
            // D_r[a][k] = dJ[r][a]/dq_k: d(J^T f)/dq = sum_r f_r D_r.
            let d_r = Matrix3::from_fn(|a, k| dj[k][(r, a)]);
            *cur = j_inv_t * d_r * j_inv;
        }
        let rho = eff_kin.tip - object_position;
        Ok(FingerContactTable {
            rho,
            wrench_inertia: pack(&sandwich(&rho, &(j_inv_t * mass * j_inv))),
            wrench_compliance: pack(&sandwich(&rho, &(j_inv_t * j_inv))),
            gravity_contact_stiffness: j_inv_t * dg * j_inv,
            jacobian_curvature: curvature,
        })
    }
}

/// The per-pose terms of the kernel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseTerms {
    /// Object inertia `diag(m I, R I_O R^T)` about the centre of mass, hand frame, kg and kg m^2.
    pub object_inertia: Matrix6<f64>,
    /// Object gravity wrench `g_O = [-m g; 0]`, N.
    pub gravity_wrench: Vector6<f64>,
    /// Task map `P` (eq. (10)): its first `output_dim` rows, `[I, -[rho_T]x]` then for the pose
    /// output `[0, L I]`; m per m and m per rad.
    pub task_map: Matrix6<f64>,
    /// Rows of `P`: 3 (position output) or 6 (pose output).
    pub output_dim: usize,
    /// Orthonormal basis of the precision subspace in output coordinates (first `precision_dim`
    /// columns, first `output_dim` rows).
    pub precision_basis: SMatrix<f64, 6, 2>,
    /// 1 (axis) or 2 (plane).
    pub precision_dim: usize,
    /// `time_unit_s^2` of the time-scaled convention, 1 otherwise, s^2.
    pub block_scale: f64,
    /// Only the first block of `N` (the acceleration convention).
    pub first_block_only: bool,
    /// Whether gravity vanishes (then `K = 0` exactly and `N = P B_x`).
    pub gravity_is_zero: bool,
    /// `task.angle_tolerance_deg`, degrees.
    pub angle_tolerance_deg: f64,
    /// Whether [`evaluate_screened`] may reject a candidate from `N N^T` alone (the position
    /// output and a tolerance below 90 degrees).
    pub screen: bool,
    /// The precision plane's unit normal, or the unit precision axis, in output coordinates (the
    /// screen's direction `n`).
    pub screen_direction: Vector3<f64>,
    /// `cos^2` of the tolerance.
    pub screen_cos2: f64,
    /// `sin^2` of the tolerance.
    pub screen_sin2: f64,
}

impl PoseTerms {
    /// The terms of `model` with the object at `pose`, under `options`.
    ///
    /// # Errors
    /// What [`fast_path_support`] reports, or [`KernelError::Unsupported`] when the precision
    /// subspace has no orthonormal basis.
    pub fn new(model: &SystemModel, pose: &ObjectPose, options: &AnalysisOptions) -> Result<Self, KernelError> {
        fast_path_support(model, options)?;
        let r = pose.rotation;
        let inertia = r * model.object.inertia * r.transpose();
        let mut object_inertia = Matrix6::zeros();
        object_inertia.fixed_view_mut::<3, 3>(0, 0).fill_diagonal(model.object.mass);
        object_inertia.fixed_view_mut::<3, 3>(3, 3).copy_from(&inertia);
        let mut gravity_wrench = Vector6::zeros();
        gravity_wrench.fixed_rows_mut::<3>(0).copy_from(&(-model.object.mass * model.gravity));
        let rho_t = r * model.task.point;
        let mut task_map = Matrix6::zeros();
        task_map.fixed_view_mut::<3, 3>(0, 0).fill_with_identity();
        task_map.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-crate::rotation::skew(&rho_t)));
        let output_dim = match model.task.output {
            TaskOutput::Position => 3,
            TaskOutput::Pose { characteristic_length_m } => {
                task_map.fixed_view_mut::<3, 3>(3, 3).fill_diagonal(characteristic_length_m);
                6
            }
        };
        let (_, basis) = precision_subspace(model, &r);
        let basis = basis.ok_or(KernelError::Unsupported("precision directions without an orthonormal basis"))?;
        if basis.nrows() != output_dim || basis.ncols() == 0 || basis.ncols() > 2 {
            return Err(KernelError::Unsupported("precision subspace of unexpected shape"));
        }
        let mut precision_basis = SMatrix::<f64, 6, 2>::zeros();
        for c in 0..basis.ncols() {
            for row in 0..output_dim {
                precision_basis[(row, c)] = basis[(row, c)];
            }
        }
        let (block_scale, first_block_only) = match options.convention {
            NConvention::PaperSi => (1.0, false),
            NConvention::TimeScaled { time_unit_s } => (time_unit_s * time_unit_s, false),
            NConvention::Acceleration => (1.0, true),
        };
        let tolerance_rad = model.task.angle_tolerance_deg.to_radians();
        let b0 = Vector3::new(precision_basis[(0, 0)], precision_basis[(1, 0)], precision_basis[(2, 0)]);
        let b1 = Vector3::new(precision_basis[(0, 1)], precision_basis[(1, 1)], precision_basis[(2, 1)]);
        let direction = if basis.ncols() == 2 { b0.cross(&b1) } else { b0 };
        let screen = output_dim == 3
            && (0.0..std::f64::consts::FRAC_PI_2).contains(&tolerance_rad)
            && (direction.norm() - 1.0).abs() < 1e-9;
        Ok(PoseTerms {
            screen,
            screen_direction: direction,
            screen_cos2: tolerance_rad.cos().powi(2),
            screen_sin2: tolerance_rad.sin().powi(2),
            object_inertia,
            gravity_wrench,
            task_map,
            output_dim,
            precision_basis,
            precision_dim: basis.ncols(),
            block_scale,
            first_block_only,
            gravity_is_zero: model.gravity.norm() == 0.0,
            angle_tolerance_deg: model.task.angle_tolerance_deg,
        })
    }
}

/// The kernel's result for one candidate (no heap: `Copy`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Criterion {
    /// `c = sigma_max / sigma_min` (eq. (13)), `None` when `sigma_min <= 1e-14 sigma_max` (not
    /// output controllable), as [`crate::accuracy::output_controllability`] decides.
    pub condition_number: Option<f64>,
    /// Singular values of `N`, descending; the first `output_dim` are meaningful (units of the
    /// convention).
    pub singular_values: [f64; 6],
    /// Left singular vectors of `N` as columns, in the order of `singular_values` (first
    /// `output_dim` rows and columns), each with its largest-magnitude component positive.
    pub left_singular_vectors: Matrix6<f64>,
    /// Rows of `N`: 3 (position output) or 6 (pose output).
    pub output_dim: usize,
    /// Largest principal angle between the precision subspace and the span of as many smallest
    /// left singular vectors, degrees (`precision_subspace_angle_deg` of the analysis).
    pub precision_angle_deg: Option<f64>,
    /// Whether that angle is within `task.angle_tolerance_deg`.
    pub within_tolerance: bool,
    /// Whether `K = 0` (one block of `N`).
    pub stiffness_is_zero: bool,
}

impl Criterion {
    /// The singular values (descending), `output_dim` of them.
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values[..self.output_dim]
    }
}

/// `W_i X W_i^T` (6 x 6) for `W_i = [I; [rho]x]`: `[X, X [rho]x^T; [rho]x X, [rho]x X [rho]x^T]`.
#[inline(always)]
fn sandwich(rho: &Vector3<f64>, x: &Matrix3<f64>) -> Matrix6<f64> {
    // [rho]x X: the cross product of rho with each column of X.
    let rx = Matrix3::from_columns(&[
        rho.cross(&x.column(0).into_owned()),
        rho.cross(&x.column(1).into_owned()),
        rho.cross(&x.column(2).into_owned()),
    ]);
    // X [rho]x^T = -(X [rho]x) = ([rho]x X^T)^T.
    let xt = x.transpose();
    let xr = Matrix3::from_columns(&[
        rho.cross(&xt.column(0).into_owned()),
        rho.cross(&xt.column(1).into_owned()),
        rho.cross(&xt.column(2).into_owned()),
    ])
    .transpose();
    // [rho]x X [rho]x^T = [rho]x (X [rho]x^T).
    let rxr = Matrix3::from_columns(&[
        rho.cross(&xr.column(0).into_owned()),
        rho.cross(&xr.column(1).into_owned()),
        rho.cross(&xr.column(2).into_owned()),
    ]);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(x);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&xr);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&rx);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&rxr);
    out
}

/// The stiffness `K` (6 x 6, 1/s^2) and `Q = B_x B_x^T` (6 x 6) of a candidate, and whether `K`
/// is exactly zero (no gravity). Under the acceleration convention `K` is not computed (returned
/// as zeros) and the flag says whether it would vanish. For the tests and the benchmark:
/// [`evaluate`] never forms `K` or `Q` (it works with `X` and `A'`, see [`Reduced`]).
///
/// # Errors
/// [`KernelError::FingerCount`], [`KernelError::SingularInertia`],
/// [`KernelError::RankDeficientGrasp`].
pub fn stiffness_and_gram(
    pose: &PoseTerms,
    fingers: &[&FingerContactTable],
) -> Result<(Matrix6<f64>, Matrix6<f64>, bool), KernelError> {
    let (k, x, zero) = stiffness_and_gram_root(pose, fingers)?;
    Ok((k, x * x.transpose(), zero))
}

/// As [`stiffness_and_gram`], with the square root `X` of `Q = X X^T` that [`evaluate`] uses in
/// place of `Q`: `X = M_eff^-1 L_S` with `S_c = sum_i W_i (J_i J_i^T)^-1 W_i^T = L_S L_S^T`
/// (Cholesky).
///
/// # Errors
/// As [`stiffness_and_gram`] (also [`KernelError::RankDeficientGrasp`] when `S_c` has no
/// Cholesky factor: `W` not of full rank).
pub fn stiffness_and_gram_root(
    pose: &PoseTerms,
    fingers: &[&FingerContactTable],
) -> Result<(Matrix6<f64>, Matrix6<f64>, bool), KernelError> {
    let mut r = Reduced::ZERO;
    reduce_candidate(pose, fingers, &mut r)?;
    let x = Matrix6::from_fn(|i, j| r.x[i][j]);
    let k = if r.one_block {
        Matrix6::zeros()
    } else {
        // K = M_eff^-1 K_w = L_M^-T L_M^-1 K_w.
        let l = Matrix6::from_fn(|i, j| r.lm.0[i][j]);
        let kw = Matrix6::from_fn(|i, j| r.kw[i][j]);
        let inner = l.solve_lower_triangular(&kw).ok_or(KernelError::SingularInertia)?;
        l.transpose().solve_upper_triangular(&inner).ok_or(KernelError::SingularInertia)?
    };
    Ok((k, x, r.stiffness_is_zero))
}

/// Cholesky factor `L` (rows, lower triangle; zeros above) of a packed symmetric positive
/// definite 6 x 6 matrix, and the reciprocals of its diagonal; `None` when a pivot is not
/// positive (or not finite).
#[cfg(test)]
fn cholesky6(a: &PackedSym6) -> Option<(Rows6, [f64; 6])> {
    let (mut l, mut inv) = ([[0.0; 6]; 6], [0.0; 6]);
    cholesky6_into(a, &mut l, &mut inv).then_some((l, inv))
}

/// [`cholesky6`] into `l` (whose upper triangle must be zero) and `inv`, in place (returning the
/// factor by value cost a copy of it per candidate); `false` when a pivot is not positive (or
/// not finite).
#[inline(always)]
fn cholesky6_into(a: &PackedSym6, l: &mut Rows6, inv: &mut [f64; 6]) -> bool {
    for j in 0..6 {
        let mut d = a[packed(j, j)];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let ljj = d.sqrt();
        l[j][j] = ljj;
        inv[j] = 1.0 / ljj;
        for i in j + 1..6 {
            let mut v = a[packed(i, j)];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v * inv[j];
        }
    }
    true
}

/// What a candidate reduces to before its singular structure: the square root `X` of `Q`
/// (eq. (7)) and the block step `A' = X^-1 (-s K) X` of eq. (12), so that the blocks of
/// `N` (times `X`) are `P X A'^k`.
struct Reduced {
    /// `X = M_eff^-1 L_S` (`S_c = L_S L_S^T`): `Q = B_x B_x^T = X X^T`, rows.
    x: Rows6,
    /// `A' = -s L_S^-1 K_w X` (`K = M_eff^-1 K_w`, so `A' = X^-1 (-s K) X`), rows; zeros when `K`
    /// is not needed (one block).
    a: Rows6,
    /// Whether `K = 0` exactly (no gravity).
    stiffness_is_zero: bool,
    /// Whether `N` has only its first block (no gravity, or the acceleration convention).
    one_block: bool,
    /// `K_w = W J^-T G` (rows; zeros when not computed), 1/s^2 times the inertia's units.
    kw: Rows6,
    /// Cholesky factor of `M_eff` (rows) and the reciprocals of its diagonal.
    lm: (Rows6, [f64; 6]),
}

impl Reduced {
    /// All zeros: [`reduce`] fills it in place (about 1.2 kB: returned by value, its copies were
    /// a tenth of the kernel's time).
    const ZERO: Reduced = Reduced {
        x: [[0.0; 6]; 6],
        a: [[0.0; 6]; 6],
        stiffness_is_zero: false,
        one_block: false,
        kw: [[0.0; 6]; 6],
        lm: ([[0.0; 6]; 6], [0.0; 6]),
    };
}

/// The reduction of a candidate (see [`Reduced`]): the sums over the fingers, two 6 x 6
/// Cholesky factorisations, the root `X`, and with gravity the rest force `f0 = W+ g_O` (by a
/// 3 x 3 Schur complement of `W W^T`), `K_w` and `A'`. Fixed-size arrays on the stack.
#[inline(always)]
fn reduce(pose: &PoseTerms, fingers: &[&FingerContactTable], r: &mut Reduced) -> Result<(), KernelError> {
    let mut m = [0.0; 21];
    for i in 0..6 {
        for j in 0..=i {
            m[packed(i, j)] = pose.object_inertia[(i, j)];
        }
    }
    let mut s = [0.0; 21];
    for t in fingers {
        for e in 0..21 {
            m[e] += t.wrench_inertia[e];
            s[e] += t.wrench_compliance[e];
        }
    }
    let (lm, lm_inv) = (&mut r.lm.0, &mut r.lm.1);
    if !cholesky6_into(&m, lm, lm_inv) {
        return Err(KernelError::SingularInertia);
    }
    let (mut ls, mut ls_inv) = ([[0.0; 6]; 6], [0.0; 6]);
    if !cholesky6_into(&s, &mut ls, &mut ls_inv) {
        return Err(KernelError::RankDeficientGrasp);
    }
    // X = L_M^-T (L_M^-1 L_S): the inner product is lower triangular (column j from row j).
    let mut y = [[0.0; 6]; 6];
    for j in 0..6 {
        for i in j..6 {
            let mut v = ls[i][j];
            for k in j..i {
                v -= lm[i][k] * y[k][j];
            }
            y[i][j] = v * lm_inv[i];
        }
    }
    let x = &mut r.x;
    for i in (0..6).rev() {
        let mut row = y[i];
        for k in i + 1..6 {
            let l = lm[k][i];
            for c in 0..6 {
                row[c] -= l * x[k][c];
            }
        }
        for v in &mut row {
            *v *= lm_inv[i];
        }
        x[i] = row;
    }
    if pose.gravity_is_zero || pose.first_block_only {
        // One block of N: K is not needed (nor computed); with gravity it is not zero. `a` and
        // `kw` stay zero.
        r.stiffness_is_zero = pose.gravity_is_zero;
        r.one_block = true;
        return Ok(());
    }
    stiffness_wrench(pose, fingers, &mut r.kw)?;
    let stiffness_is_zero = r.kw.iter().all(|row| row.iter().all(|v| *v == 0.0));
    // A' = L_S^-1 (-s K_w X), by forward substitution on the rows.
    let (kw, x, a) = (&r.kw, &r.x, &mut r.a);
    let ms = -pose.block_scale;
    for i in 0..6 {
        let mut row = [0.0; 6];
        for k in 0..6 {
            let w = kw[i][k] * ms;
            for c in 0..6 {
                row[c] += w * x[k][c];
            }
        }
        for k in 0..i {
            let l = ls[i][k];
            for c in 0..6 {
                row[c] -= l * a[k][c];
            }
        }
        for v in &mut row {
            *v *= ls_inv[i];
        }
        a[i] = row;
    }
    r.stiffness_is_zero = stiffness_is_zero;
    r.one_block = stiffness_is_zero;
    Ok(())
}

/// `K_w = W J^-T G = sum_i W_i S_i W_i^T - [0 0; 0 Gamma]` (module doc), rows, from the rest
/// force `f0 = W+ g_O = W^T (W W^T)^-1 g_O`.
///
/// `W W^T = [n I, -[sigma]x; [sigma]x, T]` (`sigma = sum_i rho_i`, `T = sum_i (|rho_i|^2 I -
/// rho_i rho_i^T)`): with `y = (y_f, y_w)`, the force rows give `y_f = (g_f + sigma x y_w) / n`
/// and the moment rows the Schur complement `H y_w = g_w - rho_bar x g_f`, `H = sum_i (|d_i|^2 I
/// - d_i d_i^T)` with `d_i = rho_i - rho_bar` about the contacts' centroid `rho_bar`
/// (computed from the centred `d_i`, which keeps `H` accurate when the contacts are far from the
/// centre of mass). Then `f0_i = W_i^T y = y_f - rho_i x y_w`.
/// Added into `kw`, which must be zero on entry.
#[inline(always)]
fn stiffness_wrench(pose: &PoseTerms, fingers: &[&FingerContactTable], kw: &mut Rows6) -> Result<(), KernelError> {
    let n = fingers.len() as f64;
    let mut centroid = Vector3::zeros();
    for t in fingers {
        centroid += t.rho;
    }
    centroid /= n;
    let mut h = Matrix3::zeros();
    for t in fingers {
        let d = t.rho - centroid;
        h += Matrix3::identity() * d.norm_squared() - d * d.transpose();
    }
    let gf = Vector3::new(pose.gravity_wrench[0], pose.gravity_wrench[1], pose.gravity_wrench[2]);
    let gw = Vector3::new(pose.gravity_wrench[3], pose.gravity_wrench[4], pose.gravity_wrench[5]);
    let yw = Cholesky::new(h).ok_or(KernelError::RankDeficientGrasp)?.solve(&(gw - centroid.cross(&gf)));
    let yf = gf / n + centroid.cross(&yw);
    let mut gamma = Matrix3::zeros();
    for t in fingers {
        // W_i^T y = y_f - rho x y_w.
        let f0 = yf - t.rho.cross(&yw);
        let s = t.gravity_contact_stiffness
            + t.jacobian_curvature[0] * f0.x
            + t.jacobian_curvature[1] * f0.y
            + t.jacobian_curvature[2] * f0.z;
        add_sandwich(kw, &t.rho, &s);
        gamma += t.rho * f0.transpose() - Matrix3::identity() * t.rho.dot(&f0);
    }
    for i in 0..3 {
        for j in 0..3 {
            kw[3 + i][3 + j] -= gamma[(i, j)];
        }
    }
    Ok(())
}

/// `out += W_i S W_i^T` for `W_i = [I; [rho]x]` (as [`sandwich`], on rows): `[S, S [rho]x^T;
/// [rho]x S, [rho]x S [rho]x^T]`.
#[inline(always)]
fn add_sandwich(out: &mut Rows6, rho: &Vector3<f64>, s: &Matrix3<f64>) {
    let (x, y, z) = (rho.x, rho.y, rho.z);
    let row = |i: usize| [s[(i, 0)], s[(i, 1)], s[(i, 2)]];
    let (s0, s1, s2) = (row(0), row(1), row(2));
    // T = [rho]x S, row by row ([rho]x = [[0, -z, y], [z, 0, -x], [-y, x, 0]]).
    let mut t = [[0.0; 3]; 3];
    for c in 0..3 {
        t[0][c] = y * s2[c] - z * s1[c];
        t[1][c] = z * s0[c] - x * s2[c];
        t[2][c] = x * s1[c] - y * s0[c];
    }
    for i in 0..3 {
        for c in 0..3 {
            // S[i][c], (S [rho]x^T)[i][c] = T'[c][i] with T' = [rho]x S^T.
            out[i][c] += s[(i, c)];
            out[3 + i][c] += t[i][c];
        }
        // [rho]x S [rho]x^T row i: T[i] [rho]x^T, entry j = T[i] . ([rho]x row j).
        out[3 + i][3] += y * t[i][2] - z * t[i][1];
        out[3 + i][4] += z * t[i][0] - x * t[i][2];
        out[3 + i][5] += x * t[i][1] - y * t[i][0];
    }
    // S [rho]x^T = ([rho]x S^T)^T: its column c is [rho]x times row c of S.
    for c in 0..3 {
        let r = [s[(c, 0)], s[(c, 1)], s[(c, 2)]];
        out[c][3] += y * r[2] - z * r[1];
        out[c][4] += z * r[0] - x * r[2];
        out[c][5] += x * r[1] - y * r[0];
    }
}

/// Cyclic Jacobi eigen-decomposition of the symmetric `a` (rows): eigenvalues (unsorted) and
/// eigenvectors as columns (rows of the returned array are the vectors' components). Converged
/// when every off-diagonal entry is below `eps` times the geometric mean of its diagonal pair
/// (high relative accuracy); the test is on squares, without a square root.
#[inline(always)]
fn jacobi_eigen_rows<const D: usize>(mut a: [[f64; D]; D]) -> ([f64; D], [[f64; D]; D]) {
    let mut v = [[0.0; D]; D];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    const EPS2: f64 = f64::EPSILON * f64::EPSILON;
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..D {
            for q in p + 1..D {
                let apq = a[p][q];
                let (app, aqq) = (a[p][p], a[q][q]);
                if apq == 0.0 || apq * apq <= EPS2 * (app * aqq).abs() {
                    continue;
                }
                rotated = true;
                let theta = (aqq - app) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
                };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (rp, rq) = (a[p], a[q]);
                for k in 0..D {
                    a[p][k] = c * rp[k] - s * rq[k];
                    a[q][k] = s * rp[k] + c * rq[k];
                }
                for row in v.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let mut lambda = [0.0; D];
    for (i, l) in lambda.iter_mut().enumerate() {
        *l = a[i][i];
    }
    (lambda, v)
}

/// [`jacobi_eigen_rows`] on nalgebra matrices (the tests).
#[cfg(test)]
fn jacobi_eigen<const D: usize>(a: SMatrix<f64, D, D>) -> (SVector<f64, D>, SMatrix<f64, D, D>) {
    let mut rows = [[0.0; D]; D];
    for (i, row) in rows.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[(i, j)];
        }
    }
    let (l, v) = jacobi_eigen_rows(rows);
    (SVector::<f64, D>::from_fn(|i, _| l[i]), SMatrix::<f64, D, D>::from_fn(|i, j| v[i][j]))
}

/// `f <- f A` for a `D x 6` `f` and a 6 x 6 `A` (rows).
#[inline(always)]
fn times_rows<const D: usize>(f: &mut [[f64; 6]; D], a: &Rows6) {
    for row in f.iter_mut() {
        let mut out = [0.0; 6];
        for (k, ak) in a.iter().enumerate() {
            let w = row[k];
            for c in 0..6 {
                out[c] += w * ak[c];
            }
        }
        *row = out;
    }
}

/// `N N^T` (`D x D`, rows) of a candidate, and `F_0 = P X` and the number of blocks (for
/// [`singular_structure`]). The blocks of `N` times the root are `F_k = P X A'^k`
/// ([`Reduced`]): one `D x 6` by 6 x 6 product per block, and `N N^T = sum_k F_k F_k^T`.
#[inline(always)]
fn gram_matrix<const D: usize>(pose: &PoseTerms, r: &Reduced, nq: usize) -> ([[f64; D]; D], [[f64; 6]; D], usize) {
    let blocks = if r.one_block { 1 } else { nq };
    // F_0 = P X (P's zeros skipped: the position output's P has 3 non-zeros a row).
    let mut f = [[0.0; 6]; D];
    for (i, row) in f.iter_mut().enumerate() {
        for k in 0..6 {
            let p = pose.task_map[(i, k)];
            if p != 0.0 {
                for c in 0..6 {
                    row[c] += p * r.x[k][c];
                }
            }
        }
    }
    let f0 = f;
    let mut gram = [[0.0; D]; D];
    for b in 0..blocks {
        for i in 0..D {
            for j in i..D {
                let mut dot = 0.0;
                for c in 0..6 {
                    dot += f[i][c] * f[j][c];
                }
                gram[i][j] += dot;
            }
        }
        if b + 1 < blocks {
            times_rows(&mut f, &r.a);
        }
    }
    for i in 0..D {
        for j in 0..i {
            gram[i][j] = gram[j][i];
        }
    }
    (gram, f0, blocks)
}

/// Relative margin of [`proven_outside_tolerance`]'s comparisons: far above the rounding of the
/// Gram matrix's entries (about `1e-15` relative to its trace) and of the full path's angle.
pub const SCREEN_MARGIN: f64 = 1e-6;

/// Whether the Gram matrix `G = N N^T` of the position output (`D = 3`) proves, without its
/// eigenvectors, that the precision test fails and that `N` has full rank (so the full path
/// would return a finite `c` and an angle beyond the tolerance). Exact bounds, with
/// [`SCREEN_MARGIN`] for rounding (`a = n^T G n`, `n` unit, `G = sum_i lambda_i u_i u_i^T`,
/// `lambda_1 >= lambda_2 >= lambda_3 >= 0`):
///
/// * precision plane with normal `n`: the angle is that between `n` and `u_1`, `theta`. From
///   `a = sum_i lambda_i (n . u_i)^2 >= lambda_1 cos^2 theta`, `cos^2 theta <= a / lambda_1 <=
///   a / l` for any lower bound `l` of `lambda_1`: here the Rayleigh quotient of the column of
///   `G` with the largest diagonal entry (one power step). Fails when `a < cos^2(tol) l`.
/// * precision axis `n`: the angle is that between `n` and `u_3`. From `a <= lambda_3 cos^2
///   theta + lambda_1 sin^2 theta`, `sin^2 theta >= (a - lambda_3) / (lambda_1 - lambda_3) >=
///   (a - m) / (u - m)` with the upper bounds `m` of `lambda_3` (the smallest diagonal entry) and
///   `u` of `lambda_1` (the Frobenius norm), when `a > m`. Fails when that exceeds `sin^2(tol)`.
/// * full rank: `lambda_3 >= det G / (lambda_1 lambda_2) >= 4 det G / tr(G)^2`, so `det G > 1e-10
///   tr(G)^3` gives `sigma_min / sigma_max > 2e-5`, far above the rank threshold `1e-14` (and
///   above the rounding of `det G`, about `1e-15 tr(G)^3`).
#[inline(always)]
fn proven_outside_tolerance<const D: usize>(pose: &PoseTerms, g: &[[f64; D]; D]) -> bool {
    if D != 3 || !pose.screen {
        return false;
    }
    let n = [pose.screen_direction.x, pose.screen_direction.y, pose.screen_direction.z];
    let at = |i: usize, j: usize| g[i][j];
    let gn = [
        at(0, 0) * n[0] + at(0, 1) * n[1] + at(0, 2) * n[2],
        at(1, 0) * n[0] + at(1, 1) * n[1] + at(1, 2) * n[2],
        at(2, 0) * n[0] + at(2, 1) * n[1] + at(2, 2) * n[2],
    ];
    let a = n[0] * gn[0] + n[1] * gn[1] + n[2] * gn[2];
    let fails = if pose.precision_dim == 2 {
        let mut k = 0;
        for i in 1..3 {
            if at(i, i) > at(k, k) {
                k = i;
            }
        }
        let v = [at(0, k), at(1, k), at(2, k)];
        let gv = [
            at(0, 0) * v[0] + at(0, 1) * v[1] + at(0, 2) * v[2],
            at(1, 0) * v[0] + at(1, 1) * v[1] + at(1, 2) * v[2],
            at(2, 0) * v[0] + at(2, 1) * v[1] + at(2, 2) * v[2],
        ];
        let lower = (v[0] * gv[0] + v[1] * gv[1] + v[2] * gv[2]) / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        a < pose.screen_cos2 * lower * (1.0 - SCREEN_MARGIN)
    } else {
        let m = at(0, 0).min(at(1, 1)).min(at(2, 2));
        let mut fro2 = 0.0;
        for row in g {
            for v in row {
                fro2 += v * v;
            }
        }
        let u = fro2.sqrt();
        a > m && (a - m) > pose.screen_sin2 * (u - m) * (1.0 + SCREEN_MARGIN)
    };
    if !fails {
        return false;
    }
    let tr = at(0, 0) + at(1, 1) + at(2, 2);
    let det = at(0, 0) * (at(1, 1) * at(2, 2) - at(1, 2) * at(2, 1))
        - at(0, 1) * (at(1, 0) * at(2, 2) - at(1, 2) * at(2, 0))
        + at(0, 2) * (at(1, 0) * at(2, 1) - at(1, 1) * at(2, 0));
    tr > 0.0 && tr.is_finite() && det > 1e-10 * tr * tr * tr
}

/// Singular values (descending) and left singular vectors of `N` from `N N^T` (`gram`), and the
/// precision angle, for output dimension `D`.
#[inline(always)]
fn singular_structure<const D: usize>(
    pose: &PoseTerms,
    r: &Reduced,
    gram: [[f64; D]; D],
    f0: &[[f64; 6]; D],
    blocks: usize,
) -> Criterion {
    let (mut lambda, mut vecs) = jacobi_eigen_rows(gram);
    let (lmax, lmin) = lambda.iter().fold((f64::MIN, f64::MAX), |(a, b), &l| (a.max(l), b.min(l)));
    // The Gram route is accurate to about eps c^2 relative on sigma_min: beyond
    // ACCURATE_CONDITION_THRESHOLD redo the singular values from a square root of N N^T.
    if !(lmin > 0.0 && lmax < lmin * ACCURATE_CONDITION_THRESHOLD * ACCURATE_CONDITION_THRESHOLD) {
        (lambda, vecs) = accurate_singular_structure::<D>(f0, &r.a, blocks, &vecs);
    }
    // Sort descending (insertion sort on indices; D <= 6).
    let mut order = [0usize; 6];
    for (i, o) in order.iter_mut().enumerate().take(D) {
        *o = i;
    }
    for i in 1..D {
        let mut j = i;
        while j > 0 && lambda[order[j - 1]] < lambda[order[j]] {
            order.swap(j - 1, j);
            j -= 1;
        }
    }
    let mut singular_values = [0.0; 6];
    let mut left = Matrix6::zeros();
    for (c, &o) in order.iter().enumerate().take(D) {
        singular_values[c] = lambda[o].max(0.0).sqrt();
        // Canonical sign: largest-magnitude component positive (the first, on ties), as
        // `canonical_sign`.
        let mut best = 0;
        for rr in 1..D {
            if vecs[rr][o].abs() > vecs[best][o].abs() + 1e-12 {
                best = rr;
            }
        }
        let sign = if vecs[best][o] < 0.0 { -1.0 } else { 1.0 };
        for rr in 0..D {
            left[(rr, c)] = sign * vecs[rr][o];
        }
    }
    let smax = singular_values[0];
    let smin = singular_values[D - 1];
    let finite = singular_values[..D].iter().all(|s| s.is_finite());
    let condition_number = (finite && smin > 1e-14 * smax && smin > 0.0).then(|| smax / smin);
    let precision_angle_deg = finite.then(|| precision_angle::<D>(pose, &left));
    Criterion {
        condition_number,
        singular_values,
        left_singular_vectors: left,
        output_dim: D,
        within_tolerance: precision_angle_deg.is_some_and(|a| a <= pose.angle_tolerance_deg),
        precision_angle_deg,
        stiffness_is_zero: r.stiffness_is_zero,
    }
}

/// Condition number of `N` above which [`evaluate`] recomputes the singular values from a square
/// root of `N N^T` (one-sided Jacobi, relative accuracy about `eps c`) instead of the Gram
/// eigenvalues alone (about `eps c^2`).
pub const ACCURATE_CONDITION_THRESHOLD: f64 = 30.0;

/// Largest number of blocks of `N` (`n_q` for [`MAX_FINGERS`] square fingers).
const MAX_BLOCKS: usize = SQUARE_FINGER_JOINTS * MAX_FINGERS;

/// The squared singular values (unsorted) and left singular vectors of `N`, from
/// `F = U0^T [F_0, F_0 A', F_0 A'^2, ...]` (`F_0 = P X`, so `F F^T = U0^T N N^T U0`; `U0` the
/// Gram eigenvectors, which leave `F`'s rows nearly orthogonal) by one-sided Jacobi on its rows.
#[inline(never)]
fn accurate_singular_structure<const D: usize>(
    f0: &[[f64; 6]; D],
    a: &Rows6,
    blocks: usize,
    u0: &[[f64; D]; D],
) -> ([f64; D], [[f64; D]; D]) {
    let blocks = blocks.min(MAX_BLOCKS);
    let mut f = [[0.0; 6 * MAX_BLOCKS]; D];
    // g = U0^T F_0.
    let mut g = [[0.0; 6]; D];
    for (i, gi) in g.iter_mut().enumerate() {
        for (k, fk) in f0.iter().enumerate() {
            let w = u0[k][i];
            for c in 0..6 {
                gi[c] += w * fk[c];
            }
        }
    }
    for b in 0..blocks {
        for i in 0..D {
            f[i][6 * b..6 * b + 6].copy_from_slice(&g[i]);
        }
        if b + 1 < blocks {
            times_rows(&mut g, a);
        }
    }
    let n = 6 * blocks;
    let mut u = *u0;
    for _sweep in 0..40 {
        let mut rotated = false;
        for i in 0..D {
            for j in i + 1..D {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for c in 0..n {
                    alpha += f[i][c] * f[i][c];
                    beta += f[j][c] * f[j][c];
                    gamma += f[i][c] * f[j][c];
                }
                if gamma == 0.0 || gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = if zeta.abs() > 1e150 {
                    0.5 / zeta
                } else {
                    zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt())
                };
                let cs = 1.0 / (1.0 + t * t).sqrt();
                let sn = cs * t;
                for c in 0..n {
                    let (x, y) = (f[i][c], f[j][c]);
                    f[i][c] = cs * x - sn * y;
                    f[j][c] = sn * x + cs * y;
                }
                for row in u.iter_mut() {
                    let (x, y) = (row[i], row[j]);
                    row[i] = cs * x - sn * y;
                    row[j] = sn * x + cs * y;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let mut lambda = [0.0; D];
    for (i, l) in lambda.iter_mut().enumerate() {
        *l = f[i][..n].iter().map(|v| v * v).sum::<f64>();
    }
    (lambda, u)
}

/// Largest principal angle (degrees) between the precision basis and the last `k` columns of
/// `left` (as [`crate::accuracy::precision::largest_principal_angle_deg`]: `atan2` of the largest
/// sine and the smallest cosine).
#[inline]
fn precision_angle<const D: usize>(pose: &PoseTerms, left: &Matrix6<f64>) -> f64 {
    let col = |m: &Matrix6<f64>, c: usize| SVector::<f64, D>::from_fn(|r, _| m[(r, c)]);
    let b0 = SVector::<f64, D>::from_fn(|r, _| pose.precision_basis[(r, 0)]);
    if pose.precision_dim == 1 {
        let u = col(left, D - 1);
        let c = b0.dot(&u);
        let sin = (b0 - u * c).norm();
        return sin.atan2(c.abs()).to_degrees();
    }
    let b1 = SVector::<f64, D>::from_fn(|r, _| pose.precision_basis[(r, 1)]);
    let u0 = col(left, D - 2);
    let u1 = col(left, D - 1);
    // Cosines: singular values of the 2 x 2 Q1^T Q2; the smallest is |det| / sigma_max.
    let m = nalgebra::Matrix2::new(b0.dot(&u0), b0.dot(&u1), b1.dot(&u0), b1.dot(&u1));
    let (_, s_min_c) = singular_values_2x2(&m);
    // Sines: the largest singular value of (I - Q2 Q2^T) Q1 (D x 2) from its 2 x 2 Gram matrix.
    let r0 = b0 - u0 * u0.dot(&b0) - u1 * u1.dot(&b0);
    let r1 = b1 - u0 * u0.dot(&b1) - u1 * u1.dot(&b1);
    let (g00, g01, g11) = (r0.dot(&r0), r0.dot(&r1), r1.dot(&r1));
    let half_tr = 0.5 * (g00 + g11);
    let disc = (0.25 * (g00 - g11) * (g00 - g11) + g01 * g01).sqrt();
    let sin_max = (half_tr + disc).max(0.0).sqrt();
    sin_max.atan2(s_min_c).to_degrees()
}

/// Singular values `(max, min)` of a 2 x 2 matrix, closed form: `sigma_max sigma_min = |det|` and
/// `sigma_max^2 + sigma_min^2 = |M|_F^2`.
#[inline]
fn singular_values_2x2(m: &nalgebra::Matrix2<f64>) -> (f64, f64) {
    let fro2 = m.norm_squared();
    let det = (m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)]).abs();
    let disc = (fro2 * fro2 - 4.0 * det * det).max(0.0).sqrt();
    let smax = (0.5 * (fro2 + disc)).sqrt();
    let smin = if smax > 0.0 { det / smax } else { 0.0 };
    (smax, smin)
}

/// The checks and the reduction shared by [`evaluate`], [`evaluate_screened`] and
/// [`stiffness_and_gram_root`]: `r` filled by
/// [`reduce`], and the joint count `n_q` (the blocks of `N`).
#[inline(always)]
fn reduce_candidate(pose: &PoseTerms, fingers: &[&FingerContactTable], r: &mut Reduced) -> Result<usize, KernelError> {
    let nf = fingers.len();
    if nf == 0 || nf > MAX_FINGERS {
        return Err(KernelError::FingerCount(nf));
    }
    reduce(pose, fingers, r)?;
    Ok(SQUARE_FINGER_JOINTS * nf)
}

/// The criterion of one candidate: `fingers[i]` is finger `i`'s table at its contact (every finger
/// of the model, in order), all at the pose of `pose`.
///
/// # Errors
/// [`KernelError::FingerCount`] for an empty or too long list, [`KernelError::SingularInertia`],
/// [`KernelError::RankDeficientGrasp`] (with gravity: the contacts cannot hold every wrench).
// Always inlined: [`crate::planner::Isa::spatial_evaluate`] compiles it once per instruction set.
#[inline(always)]
pub fn evaluate(pose: &PoseTerms, fingers: &[&FingerContactTable]) -> Result<Criterion, KernelError> {
    let mut r = Reduced::ZERO;
    let nq = reduce_candidate(pose, fingers, &mut r)?;
    Ok(match pose.output_dim {
        6 => {
            let (gram, f0, blocks) = gram_matrix::<6>(pose, &r, nq);
            singular_structure::<6>(pose, &r, gram, &f0, blocks)
        }
        _ => {
            let (gram, f0, blocks) = gram_matrix::<3>(pose, &r, nq);
            singular_structure::<3>(pose, &r, gram, &f0, blocks)
        }
    })
}

/// What [`evaluate_screened`] found.
// Returned by value once per candidate: boxing the criterion would allocate.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Screened {
    /// The full criterion, as [`evaluate`].
    Evaluated(Criterion),
    /// `N N^T` proves that `N` has full rank (a finite `c`) and that the precision angle exceeds
    /// the tolerance ([`proven_outside_tolerance`]): [`evaluate`] would return a finite `c` with
    /// `within_tolerance == false`. Its eigenvectors (and the accurate singular values) were not
    /// computed.
    OutsideTolerance,
}

/// As [`evaluate`], but a candidate whose `N N^T` already proves the precision test fails is
/// returned as [`Screened::OutsideTolerance`] without its singular structure (the planner only
/// ranks the candidates within the tolerance, and counts the others as full rank).
///
/// # Errors
/// As [`evaluate`].
// Always inlined, as `evaluate`.
#[inline(always)]
pub fn evaluate_screened(pose: &PoseTerms, fingers: &[&FingerContactTable]) -> Result<Screened, KernelError> {
    let mut r = Reduced::ZERO;
    let nq = reduce_candidate(pose, fingers, &mut r)?;
    Ok(match pose.output_dim {
        6 => {
            let (gram, f0, blocks) = gram_matrix::<6>(pose, &r, nq);
            Screened::Evaluated(singular_structure::<6>(pose, &r, gram, &f0, blocks))
        }
        _ => {
            let (gram, f0, blocks) = gram_matrix::<3>(pose, &r, nq);
            if proven_outside_tolerance::<3>(pose, &gram) {
                Screened::OutsideTolerance
            } else {
                Screened::Evaluated(singular_structure::<3>(pose, &r, gram, &f0, blocks))
            }
        }
    })
}

/// The same [`Criterion`] from the general path ([`crate::analysis::analysis_data`]), for any
/// model (the fallback outside [`fast_path_support`], and the tests' reference). `model` holds the
/// candidate's contacts; the fingers are placed by [`crate::system::configuration::configure`].
///
/// # Errors
/// The general path's infeasibility.
pub fn general_criterion(
    model: &SystemModel,
    pose: &ObjectPose,
    options: &AnalysisOptions,
) -> Result<Criterion, crate::error::Infeasibility> {
    let data = crate::analysis::analysis_data(model, pose, options)?;
    Ok(criterion_of(model, pose, &data.controllability))
}

/// The [`Criterion`] of an output controllability of the general path at `pose`.
pub fn criterion_of(
    model: &SystemModel,
    pose: &ObjectPose,
    oc: &crate::accuracy::output_controllability::OutputControllability,
) -> Criterion {
    let d = oc.left_singular_vectors.nrows().min(6);
    let mut singular_values = [0.0; 6];
    for (s, v) in singular_values.iter_mut().zip(&oc.singular_values) {
        *s = *v;
    }
    let mut left = Matrix6::zeros();
    for c in 0..oc.left_singular_vectors.ncols().min(6) {
        for r in 0..d {
            left[(r, c)] = oc.left_singular_vectors[(r, c)];
        }
    }
    let (_, basis) = precision_subspace(model, &pose.rotation);
    let angle = basis
        .as_ref()
        .and_then(|b| crate::accuracy::precision::precision_subspace_angle_deg(b, &oc.left_singular_vectors));
    Criterion {
        condition_number: oc.condition_number,
        singular_values,
        left_singular_vectors: left,
        output_dim: d,
        precision_angle_deg: angle,
        within_tolerance: angle.is_some_and(|a| a <= model.task.angle_tolerance_deg),
        stiffness_is_zero: oc.stiffness_is_zero,
    }
}

#[cfg(test)]
#[path = "kernel_tests.rs"]
mod tests;
