//! The planner's evaluation kernel for a planar hand of two 2-link fingers in a horizontal plane
//! (the paper's Section V; `G = 0`, so `N`'s singular structure is that of `P B_x`, eq. (12)).
//!
//! Everything is in closed form, after eqs. (1)-(7):
//! - inverse kinematics of each finger by the law of cosines (one square root, no trigonometry);
//! - the hand-frame tip Jacobian `J_i` from the geometry (`z x (tip - joint)` per column);
//! - the 2 x 2 finger inertia `M_Hi` of a planar two-link arm;
//! - `K_i = J_i^-1 W_i^T` (2 x 3), with `W_i^T = [I | z x rho_i]` the finger's block of the
//!   transposed grasp matrix, so that `thetadot_i = K_i xdot_O` (eq. (1));
//! - `B_x = (M_O + sum_i K_i^T M_Hi K_i)^-1 K^T`: substituting eq. (6) into eq. (3) and premultiplying
//!   by `K^T` gives `(M_O + K^T M_H K) xdd_O = K^T tau`, the object rows of `M_sys^-1` of eq. (7).
//!
//! What depends on one finger and one contact point at one pose is computed once
//! ([`FingerPoint`]: `A_i = K_i^T M_Hi K_i` and `Q_i = K_i^T K_i`, two symmetric 3 x 3 matrices); a
//! contact pair then costs `S = M_O + A_0 + A_1`, its adjugate, and the 2 x 2 Gram matrix
//! `P adj(S) (Q_0 + Q_1) adj(S) P^T = det(S)^2 (P B_x)(P B_x)^T`, whose eigenvalues are the squared
//! singular values of `P B_x` up to the common factor `det(S)^2` (which changes neither `c` nor the
//! singular vectors).

use nalgebra::{Matrix2x4, Matrix3, Vector2};

use crate::error::Error;
use crate::hand::{ElbowBranch, FingerModel};
use crate::system::SystemModel;

/// Slack on the reach bounds, m (as in [`crate::hand::ik`]).
const REACH_SLACK_M: f64 = 1e-12;

/// Below this `lambda_min / lambda_max` of the Gram matrix (`c > 1e4`), `c` is recomputed by an SVD
/// of the explicit 2 x 4 matrix `P B_x`: the Gram route squares the condition number.
pub const GRAM_FALLBACK_RATIO: f64 = 1e-8;

/// A symmetric 3 x 3 matrix stored as its upper triangle `[s00, s01, s02, s11, s12, s22]`.
pub type Sym3 = [f64; 6];

/// A planar two-link finger with both joint axes along the hand's `+z`, as the kernel needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarFinger {
    /// First joint, hand frame, m.
    pub base: Vector2<f64>,
    /// Direction of the first link at zero joint angles, hand frame (unit).
    pub u: Vector2<f64>,
    /// Link lengths, m.
    pub l0: f64,
    /// Distal link length, m.
    pub l1: f64,
    /// `+1` for the positive elbow branch (second joint angle in `[0, pi]`), `-1` otherwise.
    pub elbow_sign: f64,
    /// `M_H = [[m11_const + m11_cos cos q1 + m11_sin sin q1, ...]]`: constant parts, kg m^2.
    pub m11: f64,
    /// Constant part of `M_H[0][1]`, kg m^2.
    pub m12: f64,
    /// `M_H[1][1]`, kg m^2.
    pub m22: f64,
    /// Coefficient of `cos q1` in `M_H[0][0]` (twice that in `M_H[0][1]`), kg m^2.
    pub cross_cos: f64,
    /// Coefficient of `sin q1` in `M_H[0][0]` (twice that in `M_H[0][1]`), kg m^2.
    pub cross_sin: f64,
    /// Joint limits `(lower, upper)` per joint, rad.
    pub limits: [(f64, f64); 2],
    /// Whether every wrapped angle lies within the limits (`[-pi, pi]` or wider), so no angle
    /// needs computing.
    pub limits_trivial: bool,
}

impl PlanarFinger {
    /// The kernel's view of finger `index` of a planar model; errors (naming the field) for a
    /// finger it does not handle.
    pub fn from_model(f: &FingerModel, index: usize) -> Result<Self, Error> {
        let field = format!("hand.fingers.{index}");
        let [a, b] = f.links.as_slice() else {
            return Err(Error::invalid(
                format!("{field}.links"),
                format!("the planner's kernel handles fingers of two links, this one has {}", f.links.len()),
                "give the finger two links, or analyse single grasps with `dynshape analyze`",
            ));
        };
        let axes_z = [a, b].iter().all(|l| (l.joint_axis - nalgebra::Vector3::z()).norm() <= 1e-12);
        let r = f.base_rotation;
        let rot_about_z = (r[(2, 2)] - 1.0).abs() <= 1e-12;
        if !axes_z || !rot_about_z || f.base_position.z.abs() > 1e-12 {
            return Err(Error::invalid(
                format!("{field}.links"),
                "the planner's kernel handles fingers in the hand's x-y plane with joint axes along +z",
                "use `axis = [0, 0, 1]` (the planar default) and a base in the x-y plane",
            ));
        }
        let (l0, l1) = (a.length, b.length);
        let lc1_sq = a.com.x * a.com.x + a.com.y * a.com.y;
        let lc2_sq = b.com.x * b.com.x + b.com.y * b.com.y;
        let (i0, i1) = (a.inertia[(2, 2)], b.inertia[(2, 2)]);
        let pi = std::f64::consts::PI;
        let limits = [a.limits, b.limits];
        Ok(PlanarFinger {
            base: Vector2::new(f.base_position.x, f.base_position.y),
            u: Vector2::new(r[(0, 0)], r[(1, 0)]),
            l0,
            l1,
            elbow_sign: match f.elbow {
                ElbowBranch::Positive => 1.0,
                ElbowBranch::Negative => -1.0,
            },
            m11: a.mass * lc1_sq + i0 + b.mass * (l0 * l0 + lc2_sq) + i1,
            m12: b.mass * lc2_sq + i1,
            m22: b.mass * lc2_sq + i1,
            cross_cos: 2.0 * b.mass * l0 * b.com.x,
            cross_sin: -2.0 * b.mass * l0 * b.com.y,
            limits,
            limits_trivial: limits.iter().all(|&(lo, hi)| lo <= -pi && hi >= pi),
        })
    }
}

/// Why one finger cannot take one contact point at one pose: the per-finger feasibility stages in
/// the order they are tested. [`FingerStage::Pass`] is the largest, so a pair's first failing
/// stage is the smaller of its two fingers' stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum FingerStage {
    /// Out of reach of the finger.
    Unreachable = 0,
    /// Inverse kinematics failed (never with the closed form once reachable; kept for the counts).
    IkFailed = 1,
    /// A joint outside its limits.
    JointLimit = 2,
    /// Jacobian `sigma_min / sigma_max` below the threshold.
    Singular = 3,
    /// A link of the finger collides with the object.
    ObjectCollision = 4,
    /// Every per-finger test passed.
    Pass = 5,
}

/// Number of [`FingerStage`] values.
pub const FINGER_STAGES: usize = 6;

/// One finger on one contact point at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerPoint {
    /// First failing stage, or [`FingerStage::Pass`] (the collision stage is set by the caller).
    pub stage: FingerStage,
    /// Joint angles, rad, when the joint limits needed them (zero otherwise: see
    /// [`FingerPoint::joint_angles`]).
    pub q: [f64; 2],
    /// `[cos q0, sin q0, cos q1, sin q1]`.
    pub cs: [f64; 4],
    /// Elbow (second joint) position, hand frame, m.
    pub elbow: Vector2<f64>,
    /// `K^T M_H K`, kg (entries in kg, kg m, kg m^2).
    pub a: Sym3,
    /// `K^T K`, rad^2 per (m or rad)^2.
    pub q_gram: Sym3,
    /// `K = J^-1 W^T` (2 x 3), rad per m or rad.
    pub k: [[f64; 3]; 2],
}

impl FingerPoint {
    fn failed(stage: FingerStage) -> Self {
        FingerPoint {
            stage,
            q: [0.0; 2],
            cs: [0.0; 4],
            elbow: Vector2::zeros(),
            a: [0.0; 6],
            q_gram: [0.0; 6],
            k: [[0.0; 3]; 2],
        }
    }
}

/// Evaluate finger `f` on the contact point `c` (hand frame, m) of an object whose centre of mass
/// is at `com` (hand frame, m): inverse kinematics on the elbow branch, joint limits, and
/// `sigma_min / sigma_max` of the tip Jacobian against `min_ratio`; then `A` and `Q`.
#[inline]
pub fn finger_point(f: &PlanarFinger, c: Vector2<f64>, com: Vector2<f64>, min_ratio: f64) -> FingerPoint {
    let d = c - f.base;
    let w = Vector2::new(-f.u.y, f.u.x);
    let (x, y) = (f.u.dot(&d), w.dot(&d));
    let r2 = x * x + y * y;
    let (lo, hi) = ((f.l0 - f.l1).abs() - REACH_SLACK_M, f.l0 + f.l1 + REACH_SLACK_M);
    // NaN inputs fail here too.
    if !(r2 <= hi * hi && r2 >= lo.max(0.0) * lo.max(0.0)) {
        return FingerPoint::failed(FingerStage::Unreachable);
    }
    if r2 <= 1e-30 {
        // Fully folded with equal links: the first joint's column of J vanishes.
        return FingerPoint::failed(FingerStage::Singular);
    }
    let c1 = ((r2 - f.l0 * f.l0 - f.l1 * f.l1) / (2.0 * f.l0 * f.l1)).clamp(-1.0, 1.0);
    let s1 = f.elbow_sign * (1.0 - c1 * c1).max(0.0).sqrt();
    // Tip in the first link's frame: (l0 + l1 c1, l1 s1) = R(-q0) (x, y).
    let (va, vb) = (f.l0 + f.l1 * c1, f.l1 * s1);
    let inv_r2 = 1.0 / r2;
    let c0 = (va * x + vb * y) * inv_r2;
    let s0 = (va * y - vb * x) * inv_r2;
    let e_local = Vector2::new(f.l0 * c0, f.l0 * s0);
    let elbow = f.base + f.u * e_local.x + w * e_local.y;
    let mut q = [0.0; 2];
    if !f.limits_trivial {
        q = [s0.atan2(c0), wrap(s1.atan2(c1))];
        for (k, &(lo, hi)) in f.limits.iter().enumerate() {
            if !(lo..=hi).contains(&q[k]) {
                return FingerPoint::failed(FingerStage::JointLimit);
            }
        }
    }
    // Hand-frame Jacobian columns z x (tip - joint).
    let r0 = d;
    let r1 = c - elbow;
    let (j00, j10, j01, j11) = (-r0.y, r0.x, -r1.y, r1.x);
    let det = j00 * j11 - j01 * j10;
    let t = j00 * j00 + j10 * j10 + j01 * j01 + j11 * j11;
    let sq = (t * t - 4.0 * det * det).max(0.0).sqrt();
    let lmax = 0.5 * (t + sq);
    let lmin = if t + sq > 0.0 { 2.0 * det * det / (t + sq) } else { 0.0 };
    // sigma_min / sigma_max >= min_ratio  <=>  lambda_min >= min_ratio^2 lambda_max.
    if !(lmin >= min_ratio * min_ratio * lmax && det != 0.0) {
        return FingerPoint::failed(FingerStage::Singular);
    }
    let inv_det = 1.0 / det;
    let (i00, i01, i10, i11) = (j11 * inv_det, -j01 * inv_det, -j10 * inv_det, j00 * inv_det);
    let rho = c - com;
    // W_i^T = [[1, 0, -rho_y], [0, 1, rho_x]]; K = J^-1 W_i^T.
    let k = [[i00, i01, -i00 * rho.y + i01 * rho.x], [i10, i11, -i10 * rho.y + i11 * rho.x]];
    let m11 = f.m11 + f.cross_cos * c1 + f.cross_sin * s1;
    let m12 = f.m12 + 0.5 * (f.cross_cos * c1 + f.cross_sin * s1);
    let m22 = f.m22;
    // M K, column by column.
    let mk = |j: usize| (m11 * k[0][j] + m12 * k[1][j], m12 * k[0][j] + m22 * k[1][j]);
    let (mk0, mk1, mk2) = (mk(0), mk(1), mk(2));
    let dot_m = |i: usize, m: (f64, f64)| k[0][i] * m.0 + k[1][i] * m.1;
    let a = [dot_m(0, mk0), dot_m(0, mk1), dot_m(0, mk2), dot_m(1, mk1), dot_m(1, mk2), dot_m(2, mk2)];
    let dot = |i: usize, j: usize| k[0][i] * k[0][j] + k[1][i] * k[1][j];
    let q_gram = [dot(0, 0), dot(0, 1), dot(0, 2), dot(1, 1), dot(1, 2), dot(2, 2)];
    FingerPoint { stage: FingerStage::Pass, q, cs: [c0, s0, c1, s1], elbow, a, q_gram, k }
}

impl FingerPoint {
    /// The joint angles, rad, each in `(-pi, pi]` (as [`crate::hand::ik::inverse_kinematics`]).
    pub fn joint_angles(&self) -> [f64; 2] {
        [self.cs[1].atan2(self.cs[0]), wrap(self.cs[3].atan2(self.cs[2]))]
    }
}

/// `a` wrapped to `(-pi, pi]`.
#[inline]
fn wrap(a: f64) -> f64 {
    if a <= -std::f64::consts::PI { a + 2.0 * std::f64::consts::PI } else { a }
}

/// What is constant over the contact pairs at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    /// `M_O = diag(m, m, I_zz)` (planar, rotation invariant), kg, kg m^2.
    pub mass_object: [f64; 3],
    /// Task point minus the centre of mass, hand frame, m: `P = [[1, 0, -t_y], [0, 1, t_x]]`.
    pub task_offset: Vector2<f64>,
    /// The precision axis, hand frame (unit).
    pub precision_axis: Vector2<f64>,
    /// `cos(2 tolerance)`: the direction test's threshold.
    pub cos_two_tol: f64,
}

/// The Gram matrix `g` seen from the precision axis `e`: `(d - a, b)` with `a = e^T G e`,
/// `d = f^T G f = trace - a`, `b = e^T G f` (`f` = `e` turned by 90 degrees). The one place the
/// direction tests below take these from, so their operations (and bits) stay the same.
#[inline(always)]
fn axis_frame(frame: &PoseFrame, g: [f64; 3]) -> (f64, f64) {
    let [g00, g01, g11] = g;
    let (ex, ey) = (frame.precision_axis.x, frame.precision_axis.y);
    let ge0 = g00 * ex + g01 * ey;
    let ge1 = g01 * ex + g11 * ey;
    let a = ex * ge0 + ey * ge1;
    let b = -ey * ge0 + ex * ge1;
    (g00 + g11 - 2.0 * a, b)
}

/// The direction test alone, without a square root: with `u = d - a`, `v = 2b` (see
/// [`direction_and_eigen`]) and `k = cos(2 tol)`, `u >= k sqrt(u^2 + v^2)` is, for `k >= 0`,
/// `u >= 0 and u^2 (1 - k^2) >= k^2 v^2`, and for `k < 0`, `u >= 0 or u^2 (1 - k^2) <= k^2 v^2`.
#[inline(always)]
pub fn direction_passes(frame: &PoseFrame, g: [f64; 3]) -> bool {
    let (u, b) = axis_frame(frame, g);
    let v = 2.0 * b;
    let k = frame.cos_two_tol;
    let lhs = u * u * (1.0 - k * k);
    let rhs = k * k * v * v;
    if k >= 0.0 { u >= 0.0 && lhs >= rhs } else { u >= 0.0 || lhs <= rhs }
}

/// `M_O + A_0`, finger 0's part of `S` with the object's (constant over finger 1's contacts).
#[inline(always)]
pub fn object_plus(frame: &PoseFrame, a0: &Sym3) -> Sym3 {
    let m = &frame.mass_object;
    [m[0] + a0[0], a0[1], a0[2], m[1] + a0[3], a0[4], m[2] + a0[5]]
}

/// The Gram matrix `det(S)^2 (P B_x)(P B_x)^T` of a pair, upper triangle `[g00, g01, g11]`.
#[inline(always)]
pub fn pair_gram(frame: &PoseFrame, a0: &Sym3, q0: &Sym3, a1: &Sym3, q1: &Sym3) -> [f64; 3] {
    pair_gram_from(frame, &object_plus(frame, a0), q0, a1, q1)
}

/// [`pair_gram`] from `sa = M_O + A_0` ([`object_plus`]), bit-identical.
#[inline(always)]
pub fn pair_gram_from(frame: &PoseFrame, sa: &Sym3, q0: &Sym3, a1: &Sym3, q1: &Sym3) -> [f64; 3] {
    let s00 = sa[0] + a1[0];
    let s01 = sa[1] + a1[1];
    let s02 = sa[2] + a1[2];
    let s11 = sa[3] + a1[3];
    let s12 = sa[4] + a1[4];
    let s22 = sa[5] + a1[5];
    // adj(S) (symmetric).
    let c00 = s11 * s22 - s12 * s12;
    let c01 = s02 * s12 - s01 * s22;
    let c02 = s01 * s12 - s02 * s11;
    let c11 = s00 * s22 - s02 * s02;
    let c12 = s01 * s02 - s00 * s12;
    let c22 = s00 * s11 - s01 * s01;
    let (tx, ty) = (frame.task_offset.x, frame.task_offset.y);
    // Z = P adj(S) (2 x 3).
    let z00 = c00 - ty * c02;
    let z01 = c01 - ty * c12;
    let z02 = c02 - ty * c22;
    let z10 = c01 + tx * c02;
    let z11 = c11 + tx * c12;
    let z12 = c12 + tx * c22;
    let q00 = q0[0] + q1[0];
    let q01 = q0[1] + q1[1];
    let q02 = q0[2] + q1[2];
    let q11 = q0[3] + q1[3];
    let q12 = q0[4] + q1[4];
    let q22 = q0[5] + q1[5];
    // Q Z^T, columns w0 (for row z0) and w1.
    let w00 = q00 * z00 + q01 * z01 + q02 * z02;
    let w01 = q01 * z00 + q11 * z01 + q12 * z02;
    let w02 = q02 * z00 + q12 * z01 + q22 * z02;
    let w10 = q00 * z10 + q01 * z11 + q02 * z12;
    let w11 = q01 * z10 + q11 * z11 + q12 * z12;
    let w12 = q02 * z10 + q12 * z11 + q22 * z12;
    let g00 = z00 * w00 + z01 * w01 + z02 * w02;
    let g01 = z00 * w10 + z01 * w11 + z02 * w12;
    let g11 = z10 * w10 + z11 * w11 + z12 * w12;
    [g00, g01, g11]
}

/// The direction test and the ranking key of a Gram matrix `g`: `(passes, lambda_max, lambda_min)`.
/// Passes when the eigenvector of the smaller eigenvalue lies within the tolerance of the
/// precision axis `e`, as lines: with `a = e^T G e`, `d = f^T G f`, `b = e^T G f` (`f` = `e`
/// turned by 90 degrees), that eigenvector makes the angle `atan2(-2b, d - a) / 2` with `e`.
#[inline(always)]
pub fn direction_and_eigen(frame: &PoseFrame, g: [f64; 3]) -> (bool, f64, f64) {
    let trace = g[0] + g[2];
    let (u, b) = axis_frame(frame, g);
    let v = 2.0 * b;
    let disc = (u * u + v * v).sqrt();
    let passes = u >= frame.cos_two_tol * disc;
    let lmax = 0.5 * (trace + disc);
    let lmin = 0.5 * (trace - disc);
    (passes, lmax, lmin)
}

/// Angle between the min singular vector of a pair's `P B_x` and the precision axis, as lines,
/// degrees, from its Gram matrix.
pub fn direction_angle_deg(frame: &PoseFrame, g: [f64; 3]) -> f64 {
    let (u, b) = axis_frame(frame, g);
    (0.5 * (-2.0 * b).atan2(u)).abs().to_degrees()
}

/// `lambda_min` of a Gram matrix without cancellation: `det(G) / lambda_max`.
#[inline]
pub fn stable_lambda_min(g: [f64; 3], lmax: f64) -> f64 {
    if lmax > 0.0 { (g[0] * g[2] - g[1] * g[1]) / lmax } else { 0.0 }
}

/// The explicit 2 x 4 matrix `P B_x` of a pair (columns: finger 0's joints, then finger 1's), for
/// the SVD fallback and the tests.
pub fn explicit_pbx(frame: &PoseFrame, p0: &FingerPoint, p1: &FingerPoint) -> Matrix2x4<f64> {
    let m = &frame.mass_object;
    let (a0, a1) = (&p0.a, &p1.a);
    let s = Matrix3::new(
        m[0] + a0[0] + a1[0],
        a0[1] + a1[1],
        a0[2] + a1[2],
        a0[1] + a1[1],
        m[1] + a0[3] + a1[3],
        a0[4] + a1[4],
        a0[2] + a1[2],
        a0[4] + a1[4],
        m[2] + a0[5] + a1[5],
    );
    let mut kt = nalgebra::Matrix3x4::zeros();
    for (col, p) in [(0, p0), (2, p1)] {
        for i in 0..2 {
            for j in 0..3 {
                kt[(j, col + i)] = p.k[i][j];
            }
        }
    }
    let bx = s.cholesky().map(|c| c.solve(&kt)).unwrap_or_else(nalgebra::Matrix3x4::zeros);
    let (tx, ty) = (frame.task_offset.x, frame.task_offset.y);
    let p = nalgebra::Matrix2x3::new(1.0, 0.0, -ty, 0.0, 1.0, tx);
    p * bx
}

/// `c` of `P B_x` by an SVD (`None` when `sigma_min` vanishes), for ill-conditioned pairs.
pub fn condition_by_svd(pbx: &Matrix2x4<f64>) -> Option<f64> {
    let sv = pbx.svd(false, false).singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    (smin > 1e-14 * smax && smin > 0.0).then(|| smax / smin)
}

/// The kernel's whole-system constants, checked against what it handles.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarHand {
    /// The two fingers, in contact order.
    pub fingers: [PlanarFinger; 2],
    /// Object mass, kg.
    pub object_mass: f64,
    /// Object moment of inertia about the centre of mass, kg m^2.
    pub object_izz: f64,
}

impl PlanarHand {
    /// The kernel's view of `model`; errors (naming the field) for a model it does not handle:
    /// not planar, not two 2-link fingers with `+z` axes, or gravity in the plane.
    pub fn from_model(model: &SystemModel) -> Result<Self, Error> {
        if model.restriction.dimension != crate::space::Dimension::Planar
            || model.restriction.point_basis != crate::space::Restriction::planar().point_basis
        {
            return Err(Error::invalid(
                "dimension",
                "the planner handles planar scenarios in the hand's x-y plane",
                "set `dimension = \"planar\"`",
            ));
        }
        if model.gravity.norm() != 0.0 {
            return Err(Error::invalid(
                "gravity",
                "the planner's kernel assumes a horizontal plane (G = 0, as in the paper's Section V)",
                "set `gravity = [0.0, 0.0]`",
            ));
        }
        let [f0, f1] = model.hand.fingers.as_slice() else {
            return Err(Error::invalid(
                "hand.fingers",
                format!("the planner handles two-fingered hands, this one has {}", model.hand.fingers.len()),
                "give two fingers",
            ));
        };
        if !model.object.is_planar() {
            return Err(Error::invalid("object.shape", "the planner needs a planar polygon", "use a polygon shape"));
        }
        Ok(PlanarHand {
            fingers: [PlanarFinger::from_model(f0, 0)?, PlanarFinger::from_model(f1, 1)?],
            object_mass: model.object.mass,
            object_izz: model.object.inertia[(2, 2)],
        })
    }
}

/// One finger on every contact candidate at one pose, as structure of arrays (index = candidate).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FingerTable {
    /// First failing stage as `FingerStage as u8` (the collision stage is set by the caller).
    pub stage: Vec<u8>,
    /// `K^T M_H K`, entry `k` of [`Sym3`] in `a[k]`.
    pub a: [Vec<f64>; 6],
    /// `K^T K`, entry `k` in `q[k]`.
    pub q: [Vec<f64>; 6],
    /// Elbow position, hand frame, m.
    pub elbow: [Vec<f64>; 2],
}

impl FingerTable {
    fn resize(&mut self, n: usize) {
        self.stage.resize(n, 0);
        for v in self.a.iter_mut().chain(self.q.iter_mut()).chain(self.elbow.iter_mut()) {
            v.resize(n, 0.0);
        }
    }
}

/// [`finger_point`] for every contact `(px[j], py[j])` (object frame, m) of an object at `com`
/// with rotation `[[cos, -sin], [sin, cos]]` (`rot = (cos, sin)`), written into `out`: the same
/// operations in the same order (so bit-identical results), as a branch-free loop the compiler
/// vectorises. A finger with joint limits narrower than `[-pi, pi]` takes the scalar path.
pub fn finger_table(
    f: &PlanarFinger,
    px: &[f64],
    py: &[f64],
    com: Vector2<f64>,
    rot: (f64, f64),
    min_ratio: f64,
    out: &mut FingerTable,
) {
    let n = px.len().min(py.len());
    out.resize(n);
    let (cr, sr) = rot;
    if !f.limits_trivial {
        for j in 0..n {
            let c = Vector2::new(com.x + (cr * px[j] - sr * py[j]), com.y + (sr * px[j] + cr * py[j]));
            let p = finger_point(f, c, com, min_ratio);
            out.stage[j] = p.stage as u8;
            for k in 0..6 {
                out.a[k][j] = p.a[k];
                out.q[k][j] = p.q_gram[k];
            }
            out.elbow[0][j] = p.elbow.x;
            out.elbow[1][j] = p.elbow.y;
        }
        return;
    }
    let (px, py) = (&px[..n], &py[..n]);
    let stage = &mut out.stage[..n];
    let [a0, a1, a2, a3, a4, a5] = &mut out.a;
    let (a0, a1, a2, a3, a4, a5) = (&mut a0[..n], &mut a1[..n], &mut a2[..n], &mut a3[..n], &mut a4[..n], &mut a5[..n]);
    let [q0, q1, q2, q3, q4, q5] = &mut out.q;
    let (q0, q1, q2, q3, q4, q5) = (&mut q0[..n], &mut q1[..n], &mut q2[..n], &mut q3[..n], &mut q4[..n], &mut q5[..n]);
    let [ex, ey] = &mut out.elbow;
    let (ex, ey) = (&mut ex[..n], &mut ey[..n]);
    let w = Vector2::new(-f.u.y, f.u.x);
    let (lo, hi) = ((f.l0 - f.l1).abs() - REACH_SLACK_M, f.l0 + f.l1 + REACH_SLACK_M);
    let lo2 = lo.max(0.0) * lo.max(0.0);
    let hi2 = hi * hi;
    let ratio2 = min_ratio * min_ratio;
    for j in 0..n {
        // Contact in the hand frame, as `com + R p` (Vector2 arithmetic in finger_point's order).
        let cx = com.x + (cr * px[j] - sr * py[j]);
        let cy = com.y + (sr * px[j] + cr * py[j]);
        let dx = cx - f.base.x;
        let dy = cy - f.base.y;
        let x = f.u.x * dx + f.u.y * dy;
        let y = w.x * dx + w.y * dy;
        let r2 = x * x + y * y;
        let reach_ok = r2 <= hi2 && r2 >= lo2;
        let c1 = ((r2 - f.l0 * f.l0 - f.l1 * f.l1) / (2.0 * f.l0 * f.l1)).clamp(-1.0, 1.0);
        let s1 = f.elbow_sign * (1.0 - c1 * c1).max(0.0).sqrt();
        let (va, vb) = (f.l0 + f.l1 * c1, f.l1 * s1);
        let inv_r2 = 1.0 / r2;
        let c0 = (va * x + vb * y) * inv_r2;
        let s0 = (va * y - vb * x) * inv_r2;
        let (elx, ely) = (f.l0 * c0, f.l0 * s0);
        let elbow_x = f.base.x + f.u.x * elx + w.x * ely;
        let elbow_y = f.base.y + f.u.y * elx + w.y * ely;
        let (j00, j10) = (-dy, dx);
        let (j01, j11) = (-(cy - elbow_y), cx - elbow_x);
        let det = j00 * j11 - j01 * j10;
        let t = j00 * j00 + j10 * j10 + j01 * j01 + j11 * j11;
        let sq = (t * t - 4.0 * det * det).max(0.0).sqrt();
        let lmax = 0.5 * (t + sq);
        let lmin = if t + sq > 0.0 { 2.0 * det * det / (t + sq) } else { 0.0 };
        let sing_ok = lmin >= ratio2 * lmax && det != 0.0 && r2 > 1e-30;
        stage[j] = if !reach_ok {
            FingerStage::Unreachable as u8
        } else if !sing_ok {
            FingerStage::Singular as u8
        } else {
            FingerStage::Pass as u8
        };
        let inv_det = 1.0 / det;
        let (i00, i01, i10, i11) = (j11 * inv_det, -j01 * inv_det, -j10 * inv_det, j00 * inv_det);
        let (rx, ry) = (cx - com.x, cy - com.y);
        let k = [[i00, i01, -i00 * ry + i01 * rx], [i10, i11, -i10 * ry + i11 * rx]];
        let m11 = f.m11 + f.cross_cos * c1 + f.cross_sin * s1;
        let m12 = f.m12 + 0.5 * (f.cross_cos * c1 + f.cross_sin * s1);
        let m22 = f.m22;
        let mk = |c: usize| (m11 * k[0][c] + m12 * k[1][c], m12 * k[0][c] + m22 * k[1][c]);
        let (mk0, mk1, mk2) = (mk(0), mk(1), mk(2));
        let dot_m = |i: usize, m: (f64, f64)| k[0][i] * m.0 + k[1][i] * m.1;
        let dot = |i: usize, c: usize| k[0][i] * k[0][c] + k[1][i] * k[1][c];
        a0[j] = dot_m(0, mk0);
        a1[j] = dot_m(0, mk1);
        a2[j] = dot_m(0, mk2);
        a3[j] = dot_m(1, mk1);
        a4[j] = dot_m(1, mk2);
        a5[j] = dot_m(2, mk2);
        q0[j] = dot(0, 0);
        q1[j] = dot(0, 1);
        q2[j] = dot(0, 2);
        q3[j] = dot(1, 1);
        q4[j] = dot(1, 2);
        q5[j] = dot(2, 2);
        ex[j] = elbow_x;
        ey[j] = elbow_y;
    }
}
