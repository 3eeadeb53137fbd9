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
//!   [`crate::accuracy::output_controllability`]), so
//!   `N N^T = sum_k (V_k X) (V_k X)^T` with `V_0 = P`, `V_(k+1) = V_k (-s K)` (d x 6, d = 3 for
//!   the position output, 6 for the pose output) and the square root `X = M_eff^-1 L` of `Q`
//!   (`S_c = sum_i W_i (J_i J_i^T)^-1 W_i^T = L L^T`, Cholesky), computed once.
//! * **Singular values and vectors** of `N`: the eigenvalues (square roots) and eigenvectors of the
//!   d x d `N N^T`, by cyclic Jacobi on a fixed-size matrix (not nalgebra's SVD, see
//!   `crate::linalg`). This squares `N`'s condition number (`sigma_min` to about `eps c^2`
//!   relative), so above [`ACCURATE_CONDITION_THRESHOLD`] the singular values and vectors are
//!   recomputed from a square root of `N N^T`: `F = U0^T [V_0 X, V_1 X, ...]` with the same `X`
//!   and `U0` the Gram eigenvectors, by one-sided Jacobi on `F`'s rows (`eps c` relative, as the
//!   general path's SVD of `N`).
//! * **Precision test**: the largest principal angle between the precision axis or plane (output
//!   coordinates) and the span of as many smallest left singular vectors
//!   ([`crate::accuracy::precision`]), `atan2(sin_max, cos_min)`, and whether it is within
//!   `task.angle_tolerance_deg`.
//!
//! The internal force at rest does not enter: with [`StiffnessModel::Paper`] `K` holds only
//! `G = d g_sys / d x_O`, and `g_sys` does not contain `f_I`; both internal-force rules give the
//! same `N`.
//!
//! # Split of the work
//!
//! 1. [`FingerContactTable`], once per (pose, finger, contact) with the finger's joint angles:
//!    `rho_i`, `(J_i J_i^T)^-1`, `Lambda_i`, the gravity term `J_i^-T (d g_H,i / dq) J_i^-1` and
//!    the three curvature terms `J_i^-T (d J_i[r,:]^T / dq) J_i^-1` (r = x, y, z). The gravity-torque
//!    derivative is a sixth-order central difference in the joint angles (step
//!    [`GRAVITY_TORQUE_STEP_RAD`], relative error about `1e-13`); the Jacobian's derivative is
//!    analytic ([`crate::hand::kinematics::tip_jacobian_dot`] along unit joint velocities).
//! 2. [`PoseTerms`], once per object pose: `M_O` rotated (6 x 6), `g_O`, the task map `P`, the
//!    precision basis, the convention.
//! 3. [`evaluate`], per candidate: the 6 x 6 sums, three 6 x 6 Cholesky factorisations, `K`, the
//!    block recursion, a d x d Jacobi eigenproblem and the angle: fixed-size matrices on the stack.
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
//! In the planner ([`super::search::evaluate_pose`]) the kernel is no longer the search's cost:
//! on `plan trifinger_peg` (20,000 candidates, 15,852 reaching the criterion) the search takes
//! about 1 s on the shared 2-core machine: 46 % the finger tests (inverse kinematics most of it),
//! 38 % the 8,247 tables (two thirds of that the gravity-torque difference), the kernel itself
//! about 15 % (sampled profile, load average 6.5).
//!
//! `cargo bench -p dynshape --bench plan_spatial_kernel` on trifinger_peg (3 fingers, gravity,
//! 9 blocks of `N`): about 7.8 kflop per candidate (counted in the bench; 8.7 before the square
//! root of `Q` was shared), 2.4e5 candidates per CPU-second on this project's shared 2-core
//! machine at a load average of 10 (2.8e5 measured earlier on a quieter machine, 5.7e5/s for two
//! idle cores); without gravity (one block) 2.6 kflop and 4.7e5 per CPU-second. The fewer flops
//! did not show in the time: the kernel runs at under 3 % of the peak, bound by its small
//! fixed-size matrix code, not by its arithmetic. The block recursion is more than half the flops
//! with gravity.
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

/// The per (pose, finger, contact) terms of the kernel, in the hand frame. Built once per
/// reachable contact of a finger at a pose, shared by every candidate that uses it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerContactTable {
    /// Contact point minus the object's centre of mass, `rho_i`, m.
    pub rho: Vector3<f64>,
    /// `(J_i J_i^T)^-1`, rad^2/m^2: `J_i^-T J_i^-1`, the finger's share of `B_x B_x^T`.
    pub inverse_jacobian_gram: Matrix3<f64>,
    /// `Lambda_i = J_i^-T M_i J_i^-1`, kg: the finger's inertia seen at its contact point.
    pub contact_inertia: Matrix3<f64>,
    /// `J_i^-T (d g_H,i / dq) J_i^-1`, N/m: gravity stiffness of the finger at its contact.
    pub gravity_contact_stiffness: Matrix3<f64>,
    /// `J_i^-T D_r J_i^-1` for `r = x, y, z`, 1/m, with `D_r[a][k] = d J_i[r][a] / d q_k`: weighted
    /// by the contact force `f0_i[r]` (N) they give the stiffness of `J_i^T f0_i`.
    pub jacobian_curvature: [Matrix3<f64>; 3],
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
        Ok(FingerContactTable {
            rho: eff_kin.tip - object_position,
            inverse_jacobian_gram: j_inv_t * j_inv,
            contact_inertia: j_inv_t * mass * j_inv,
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
        Ok(PoseTerms {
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
/// as zeros) and the flag says whether it would vanish. Exposed for the tests and the benchmark;
/// [`evaluate`] uses [`stiffness_and_gram_root`].
///
/// # Errors
/// [`KernelError::SingularInertia`], [`KernelError::RankDeficientGrasp`].
#[inline]
pub fn stiffness_and_gram(
    pose: &PoseTerms,
    fingers: &[&FingerContactTable],
) -> Result<(Matrix6<f64>, Matrix6<f64>, bool), KernelError> {
    let (k, x, zero) = stiffness_and_gram_root(pose, fingers)?;
    Ok((k, x * x.transpose(), zero))
}

/// As [`stiffness_and_gram`], with a square root `X` of `Q = X X^T` in place of `Q`:
/// `X = M_eff^-1 L` with `S_c = sum_i W_i (J_i J_i^T)^-1 W_i^T = L L^T` (Cholesky), so that the
/// block loop and the accurate singular values reuse this one factor.
///
/// # Errors
/// [`KernelError::SingularInertia`], [`KernelError::RankDeficientGrasp`] (also when `S_c` has no
/// Cholesky factor: `W` not of full rank).
#[inline]
pub fn stiffness_and_gram_root(
    pose: &PoseTerms,
    fingers: &[&FingerContactTable],
) -> Result<(Matrix6<f64>, Matrix6<f64>, bool), KernelError> {
    let mut m_eff = pose.object_inertia;
    let mut s_c = Matrix6::zeros();
    for t in fingers {
        m_eff += sandwich(&t.rho, &t.contact_inertia);
        s_c += sandwich(&t.rho, &t.inverse_jacobian_gram);
    }
    let chol = Cholesky::new(m_eff).ok_or(KernelError::SingularInertia)?;
    // Q = M_eff^-1 S_c M_eff^-1 = X X^T with X = M_eff^-1 L, S_c = L L^T.
    let l = Cholesky::new(s_c).ok_or(KernelError::RankDeficientGrasp)?.l();
    let q = chol.solve(&l);
    if pose.gravity_is_zero {
        return Ok((Matrix6::zeros(), q, true));
    }
    if pose.first_block_only {
        // One block of N: K is not needed (nor computed); with gravity it is not zero.
        return Ok((Matrix6::zeros(), q, false));
    }
    // f0 = W+ g_O = W^T (W W^T)^-1 g_O; W_i W_i^T = [I, [rho]x^T; [rho]x, |rho|^2 I - rho rho^T].
    let mut wwt = Matrix6::zeros();
    for t in fingers {
        let r = crate::rotation::skew(&t.rho);
        let mut block = wwt.fixed_view_mut::<3, 3>(0, 0);
        block += Matrix3::identity();
        let mut block = wwt.fixed_view_mut::<3, 3>(3, 0);
        block += r;
        let mut block = wwt.fixed_view_mut::<3, 3>(0, 3);
        block -= r;
        let mut block = wwt.fixed_view_mut::<3, 3>(3, 3);
        block += Matrix3::identity() * t.rho.norm_squared() - t.rho * t.rho.transpose();
    }
    let y = Cholesky::new(wwt).ok_or(KernelError::RankDeficientGrasp)?.solve(&pose.gravity_wrench);
    let yf = Vector3::new(y[0], y[1], y[2]);
    let yw = Vector3::new(y[3], y[4], y[5]);
    let mut kw = Matrix6::zeros();
    let mut gamma = Matrix3::zeros();
    for t in fingers {
        // W_i^T y = y_f - rho x y_w.
        let f0 = yf - t.rho.cross(&yw);
        let s = t.gravity_contact_stiffness
            + t.jacobian_curvature[0] * f0.x
            + t.jacobian_curvature[1] * f0.y
            + t.jacobian_curvature[2] * f0.z;
        kw += sandwich(&t.rho, &s);
        gamma += t.rho * f0.transpose() - Matrix3::identity() * t.rho.dot(&f0);
    }
    let mut lower = kw.fixed_view_mut::<3, 3>(3, 3);
    lower -= gamma;
    let k = chol.solve(&kw);
    let zero = k.iter().all(|v| *v == 0.0);
    Ok((k, q, zero))
}

/// Cyclic Jacobi eigen-decomposition of the symmetric `a`: eigenvalues (unsorted) and
/// eigenvectors as columns. Converged when every off-diagonal entry is below `eps` times the
/// geometric mean of its diagonal pair (high relative accuracy).
#[inline]
fn jacobi_eigen<const D: usize>(mut a: SMatrix<f64, D, D>) -> (SVector<f64, D>, SMatrix<f64, D, D>) {
    let mut v = SMatrix::<f64, D, D>::identity();
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..D {
            for q in p + 1..D {
                let apq = a[(p, q)];
                let (app, aqq) = (a[(p, p)], a[(q, q)]);
                if apq.abs() <= f64::EPSILON * (app.abs() * aqq.abs()).sqrt() || apq == 0.0 {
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
                for k in 0..D {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..D {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                for k in 0..D {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    (SVector::<f64, D>::from_fn(|i, _| a[(i, i)]), v)
}

/// Singular values (descending) and left singular vectors of `N` from `N N^T`, and the precision
/// angle, for output dimension `D`.
#[inline]
fn finish<const D: usize>(
    pose: &PoseTerms,
    k: &Matrix6<f64>,
    root: &Matrix6<f64>,
    stiffness_is_zero: bool,
    nq: usize,
) -> Criterion {
    let p: SMatrix<f64, D, 6> = pose.task_map.fixed_rows::<D>(0).into_owned();
    let blocks = if pose.first_block_only || stiffness_is_zero { 1 } else { nq };
    let a = -(k * pose.block_scale);
    let mut v = p;
    let mut gram = SMatrix::<f64, D, D>::zeros();
    for b in 0..blocks {
        // V_k Q V_k^T = (V_k X)(V_k X)^T: one product with the root, the upper triangle.
        let f = v * root;
        for i in 0..D {
            for j in i..D {
                let mut dot = 0.0;
                for c in 0..6 {
                    dot += f[(i, c)] * f[(j, c)];
                }
                gram[(i, j)] += dot;
            }
        }
        if b + 1 < blocks {
            v *= a;
        }
    }
    for i in 0..D {
        for j in 0..i {
            gram[(i, j)] = gram[(j, i)];
        }
    }
    let (mut lambda, mut vecs) = jacobi_eigen(gram);
    let (lmax, lmin) = lambda.iter().fold((f64::MIN, f64::MAX), |(a, b), &l| (a.max(l), b.min(l)));
    // The Gram route is accurate to about eps c^2 relative on sigma_min: beyond
    // ACCURATE_CONDITION_THRESHOLD redo the singular values from a square root of N N^T.
    if !(lmin > 0.0 && lmax < lmin * ACCURATE_CONDITION_THRESHOLD * ACCURATE_CONDITION_THRESHOLD)
        && let Some((l2, v2)) = accurate_singular_structure::<D>(&p, &a, root, blocks, &vecs)
    {
        lambda = l2;
        vecs = v2;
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
        for r in 1..D {
            if vecs[(r, o)].abs() > vecs[(best, o)].abs() + 1e-12 {
                best = r;
            }
        }
        let sign = if vecs[(best, o)] < 0.0 { -1.0 } else { 1.0 };
        for r in 0..D {
            left[(r, c)] = sign * vecs[(r, o)];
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
        stiffness_is_zero,
    }
}

/// Condition number of `N` above which [`evaluate`] recomputes the singular values from a square
/// root of `N N^T` (one-sided Jacobi, relative accuracy about `eps c`) instead of the Gram
/// eigenvalues alone (about `eps c^2`).
pub const ACCURATE_CONDITION_THRESHOLD: f64 = 30.0;

/// Largest number of blocks of `N` (`n_q` for [`MAX_FINGERS`] square fingers).
const MAX_BLOCKS: usize = SQUARE_FINGER_JOINTS * MAX_FINGERS;

/// The squared singular values (unsorted) and left singular vectors of `N`, from
/// `F = U0^T [V_0 L, V_1 L, ...]` (`L` = `root`, `Q = L L^T`, so `F F^T = U0^T N N^T U0`; `U0`
/// the Gram eigenvectors, which leave `F`'s rows nearly orthogonal) by one-sided Jacobi on its
/// rows.
#[inline(never)]
fn accurate_singular_structure<const D: usize>(
    p: &SMatrix<f64, D, 6>,
    a: &Matrix6<f64>,
    root: &Matrix6<f64>,
    blocks: usize,
    u0: &SMatrix<f64, D, D>,
) -> Option<(SVector<f64, D>, SMatrix<f64, D, D>)> {
    let l = root;
    let blocks = blocks.min(MAX_BLOCKS);
    let mut f = SMatrix::<f64, D, { 6 * MAX_BLOCKS }>::zeros();
    let mut g = u0.transpose() * p;
    for b in 0..blocks {
        let fb = g * l;
        f.fixed_view_mut::<D, 6>(0, 6 * b).copy_from(&fb);
        if b + 1 < blocks {
            g *= a;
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
                    alpha += f[(i, c)] * f[(i, c)];
                    beta += f[(j, c)] * f[(j, c)];
                    gamma += f[(i, c)] * f[(j, c)];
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
                    let (x, y) = (f[(i, c)], f[(j, c)]);
                    f[(i, c)] = cs * x - sn * y;
                    f[(j, c)] = sn * x + cs * y;
                }
                for r in 0..D {
                    let (x, y) = (u[(r, i)], u[(r, j)]);
                    u[(r, i)] = cs * x - sn * y;
                    u[(r, j)] = sn * x + cs * y;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let lambda = SVector::<f64, D>::from_fn(|i, _| (0..n).map(|c| f[(i, c)] * f[(i, c)]).sum::<f64>());
    Some((lambda, u))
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

/// The criterion of one candidate: `fingers[i]` is finger `i`'s table at its contact (every finger
/// of the model, in order), all at the pose of `pose`.
///
/// # Errors
/// [`KernelError::FingerCount`] for an empty or too long list, [`KernelError::SingularInertia`],
/// [`KernelError::RankDeficientGrasp`] (with gravity: the contacts cannot hold every wrench).
#[inline]
pub fn evaluate(pose: &PoseTerms, fingers: &[&FingerContactTable]) -> Result<Criterion, KernelError> {
    let nf = fingers.len();
    if nf == 0 || nf > MAX_FINGERS {
        return Err(KernelError::FingerCount(nf));
    }
    let (k, q, zero) = stiffness_and_gram_root(pose, fingers)?;
    let nq = SQUARE_FINGER_JOINTS * nf;
    Ok(match pose.output_dim {
        6 => finish::<6>(pose, &k, &q, zero, nq),
        _ => finish::<3>(pose, &k, &q, zero, nq),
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
