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
//! Coordinates (why: they make the pair kernel short). The object's twist is taken at the task
//! point, with its translation resolved along the precision axis `e` and `f` (`e` turned by +90
//! degrees): `x' = (v_t . e, v_t . f, omega) = T x_O` with `T = diag(R, 1) [[1, 0, -t_y], [0, 1,
//! t_x], [0, 0, 1]]`, `t` the task point minus the centre of mass, `R` the rotation whose rows are
//! `e` and `f`. Then `K'_i = K_i T^-1 = J_i^-1 [e | f | z x (c_i - p_task)]` (the grasp block about
//! the task point), `M'_O = T^-T M_O T^-1` (the object's inertia about the task point), and the
//! task-point map `P` of eq. (12) becomes `[I | 0]`: `P B_x = R^T [I | 0] S'^-1 K'^T` with
//! `S' = M'_O + sum_i K'^T_i M_Hi K'_i`. `det T = 1`, so `det S' = det S`.
//!
//! What depends on one finger and one contact point at one pose is computed once
//! ([`FingerPoint`]: `A_i = K'^T_i M_Hi K'_i` and `Q_i = K'^T_i K'_i`, two symmetric 3 x 3
//! matrices); a contact pair then costs `S' = M'_O + A_0 + A_1`, the first two rows `Z` of its
//! adjugate, and the 2 x 2 Gram matrix `Z (Q_0 + Q_1) Z^T = det(S)^2 R (P B_x)(P B_x)^T R^T`: its
//! eigenvalues are the squared singular values of `P B_x` up to the common factor `det(S)^2`
//! (which changes neither `c` nor the singular vectors), and its entries are already in the
//! precision axis' frame, so the direction test reads them directly. Products are summed with
//! fused multiply-adds ([`f64::mul_add`]), one rounding each, on every path alike.

use nalgebra::{Matrix2, Matrix2x4, Matrix3, Vector2};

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
        if !f.is_serial_along_x() || f.tip_radius != 0.0 {
            return Err(Error::invalid(
                format!("{field}.links"),
                "the planner's kernel handles the paper's fingers: links along their x axes, no joint origins, a point tip",
                "describe the finger by link lengths (no URDF origins, no tip offset or radius)",
            ));
        }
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
                ElbowBranch::Auto => {
                    return Err(Error::invalid(
                        format!("{field}.elbow"),
                        "the planar planner's closed form takes one elbow branch, not \"auto\"",
                        "write `elbow = \"positive\"` or `elbow = \"negative\"`",
                    ));
                }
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

/// Evaluate finger `f` on the contact point `c` (hand frame, m) of an object at `frame`: inverse
/// kinematics on the elbow branch, joint limits, and `sigma_min / sigma_max` of the tip Jacobian
/// against `min_ratio`; then `K'`, `A` and `Q` (`finger_matrices`).
#[inline]
pub fn finger_point(f: &PlanarFinger, c: Vector2<f64>, frame: &PoseFrame, min_ratio: f64) -> FingerPoint {
    let g = finger_geometry(f, c.x, c.y, min_ratio * min_ratio);
    if !g.reachable {
        return FingerPoint::failed(FingerStage::Unreachable);
    }
    if !g.tip_off_base {
        return FingerPoint::failed(FingerStage::Singular);
    }
    let [c0, s0, c1, s1] = g.cs;
    let mut q = [0.0; 2];
    if !f.limits_trivial {
        q = [s0.atan2(c0), wrap(s1.atan2(c1))];
        for (k, &(lo, hi)) in f.limits.iter().enumerate() {
            if !(lo..=hi).contains(&q[k]) {
                return FingerPoint::failed(FingerStage::JointLimit);
            }
        }
    }
    if !g.well_conditioned {
        return FingerPoint::failed(FingerStage::Singular);
    }
    let (k, a, q_gram) = finger_matrices(f, frame, g.jinv, c1, s1, c.x, c.y);
    let elbow = Vector2::new(g.elbow[0], g.elbow[1]);
    FingerPoint { stage: FingerStage::Pass, q, cs: g.cs, elbow, a, q_gram, k }
}

/// A two-link finger reaching for one point, before any test is applied: [`finger_geometry`].
#[derive(Debug, Clone, Copy)]
struct FingerGeometry {
    /// Within reach (with `REACH_SLACK_M`); NaN inputs are not.
    reachable: bool,
    /// The tip is not on the first joint (`r^2 > 1e-30`; there the first Jacobian column vanishes).
    tip_off_base: bool,
    /// Tip Jacobian `sigma_min / sigma_max >= min_ratio` and invertible.
    well_conditioned: bool,
    /// `[cos q0, sin q0, cos q1, sin q1]`.
    cs: [f64; 4],
    /// Elbow (second joint), hand frame, m.
    elbow: [f64; 2],
    /// The tip Jacobian's inverse `[[i00, i01], [i10, i11]]`, rad per m.
    jinv: [f64; 4],
}

/// Inverse kinematics of `f` for the tip at `(cx, cy)` (hand frame, m) on its elbow branch by the
/// law of cosines (one square root, no trigonometry), and the tip Jacobian's conditioning and
/// inverse (its columns are `z x (tip - joint)`), computed without branches whatever the tests'
/// outcome. Shared by [`finger_point`] and [`finger_table`], so the scalar and vectorised paths
/// agree to the bit.
#[inline(always)]
fn finger_geometry(f: &PlanarFinger, cx: f64, cy: f64, min_ratio_sq: f64) -> FingerGeometry {
    let w = Vector2::new(-f.u.y, f.u.x);
    let (lo, hi) = ((f.l0 - f.l1).abs() - REACH_SLACK_M, f.l0 + f.l1 + REACH_SLACK_M);
    let (dx, dy) = (cx - f.base.x, cy - f.base.y);
    let x = f.u.x * dx + f.u.y * dy;
    let y = w.x * dx + w.y * dy;
    let r2 = x * x + y * y;
    let reachable = r2 <= hi * hi && r2 >= lo.max(0.0) * lo.max(0.0);
    let c1 = ((r2 - f.l0 * f.l0 - f.l1 * f.l1) / (2.0 * f.l0 * f.l1)).clamp(-1.0, 1.0);
    let s1 = f.elbow_sign * (1.0 - c1 * c1).max(0.0).sqrt();
    // Tip in the first link's frame: (l0 + l1 c1, l1 s1) = R(-q0) (x, y).
    let (va, vb) = (f.l0 + f.l1 * c1, f.l1 * s1);
    let inv_r2 = 1.0 / r2;
    let c0 = (va * x + vb * y) * inv_r2;
    let s0 = (va * y - vb * x) * inv_r2;
    let (elx, ely) = (f.l0 * c0, f.l0 * s0);
    let elbow = [f.base.x + f.u.x * elx + w.x * ely, f.base.y + f.u.y * elx + w.y * ely];
    let (j00, j10) = (-dy, dx);
    let (j01, j11) = (-(cy - elbow[1]), cx - elbow[0]);
    let det = j00 * j11 - j01 * j10;
    let t = j00 * j00 + j10 * j10 + j01 * j01 + j11 * j11;
    let sq = (t * t - 4.0 * det * det).max(0.0).sqrt();
    let lmax = 0.5 * (t + sq);
    let lmin = if t + sq > 0.0 { 2.0 * det * det / (t + sq) } else { 0.0 };
    // sigma_min / sigma_max >= min_ratio  <=>  lambda_min >= min_ratio^2 lambda_max.
    let well_conditioned = (lmin >= min_ratio_sq * lmax) & (det != 0.0);
    let inv_det = 1.0 / det;
    FingerGeometry {
        reachable,
        tip_off_base: r2 > 1e-30,
        well_conditioned,
        cs: [c0, s0, c1, s1],
        elbow,
        jinv: [j11 * inv_det, -j01 * inv_det, -j10 * inv_det, j00 * inv_det],
    }
}

/// `K' = J^-1 [e | f | z x (c - p_task)]` (2 x 3, the finger's block in the task coordinates of
/// the module doc), `A = K'^T M_H K'` and `Q = K'^T K'`, from the inverse tip Jacobian
/// `jinv = [[i00, i01], [i10, i11]]`, the elbow angle's cosine and sine, and the contact `(cx,
/// cy)` (hand frame, m). Shared by [`finger_point`] and [`finger_table`], so the two agree to the
/// bit.
#[inline(always)]
fn finger_matrices(
    f: &PlanarFinger,
    frame: &PoseFrame,
    jinv: [f64; 4],
    c1: f64,
    s1: f64,
    cx: f64,
    cy: f64,
) -> ([[f64; 3]; 2], Sym3, Sym3) {
    let [i00, i01, i10, i11] = jinv;
    let (ex, ey) = (frame.axis.x, frame.axis.y);
    let (rx, ry) = (cx - frame.task_point.x, cy - frame.task_point.y);
    // A row (a, b) of J^-1 times the columns e = (ex, ey), f = (-ey, ex), z x r = (-ry, rx).
    let row = |a: f64, b: f64| [a.mul_add(ex, b * ey), b.mul_add(ex, -(a * ey)), b.mul_add(rx, -(a * ry))];
    let k = [row(i00, i01), row(i10, i11)];
    let m11 = f.m11 + f.cross_cos * c1 + f.cross_sin * s1;
    let m12 = f.m12 + 0.5 * (f.cross_cos * c1 + f.cross_sin * s1);
    let m22 = f.m22;
    // M K', column by column.
    let mk = |j: usize| (m11.mul_add(k[0][j], m12 * k[1][j]), m12.mul_add(k[0][j], m22 * k[1][j]));
    let (mk0, mk1, mk2) = (mk(0), mk(1), mk(2));
    let dot_m = |i: usize, m: (f64, f64)| k[0][i].mul_add(m.0, k[1][i] * m.1);
    let a = [dot_m(0, mk0), dot_m(0, mk1), dot_m(0, mk2), dot_m(1, mk1), dot_m(1, mk2), dot_m(2, mk2)];
    let dot = |i: usize, j: usize| k[0][i].mul_add(k[0][j], k[1][i] * k[1][j]);
    let q = [dot(0, 0), dot(0, 1), dot(0, 2), dot(1, 1), dot(1, 2), dot(2, 2)];
    (k, a, q)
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

/// One object pose, and what is constant over the contact pairs at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseFrame {
    /// Object centre of mass, hand frame, m.
    pub com: Vector2<f64>,
    /// Object orientation (object frame to hand frame).
    pub rot: Matrix2<f64>,
    /// Task point, hand frame, m.
    pub task_point: Vector2<f64>,
    /// The precision axis `e`, hand frame (unit); `f` is `e` turned by +90 degrees.
    pub axis: Vector2<f64>,
    /// `M'_O`: the object's inertia in the task coordinates `(v_t . e, v_t . f, omega)` (kg, kg m,
    /// kg m^2), the constant part of `S'`.
    pub mass_object: Sym3,
    /// `cos(2 tolerance)`: the direction test's threshold `k`.
    pub cos_two_tol: f64,
    /// `1 - k^2` and `4 k^2`, the direction test's constants ([`direction_passes`]).
    pub direction_weights: (f64, f64),
}

impl PoseFrame {
    /// The object of `hand` with its centre of mass at `com` (hand frame, m) turned by `phi`
    /// (rad); `task_point` (task point minus centre of mass, m) and `precision_axis` (unit) in the
    /// object frame; the direction test's tolerance in degrees.
    pub fn new(
        hand: &PlanarHand,
        com: Vector2<f64>,
        phi: f64,
        task_point: Vector2<f64>,
        precision_axis: Vector2<f64>,
        tolerance_deg: f64,
    ) -> Self {
        let (s, c) = phi.sin_cos();
        let rot = Matrix2::new(c, -s, s, c);
        let t = rot * task_point;
        let e = rot * precision_axis;
        let f = Vector2::new(-e.y, e.x);
        let m = hand.object_mass;
        // v_com = v_t + omega (t_y, -t_x): the parallel-axis coupling, resolved along e and f.
        let n = Vector2::new(t.y, -t.x);
        let (ne, nf) = (n.dot(&e), n.dot(&f));
        PoseFrame {
            com,
            rot,
            task_point: com + t,
            axis: e,
            mass_object: [m, 0.0, m * ne, m, m * nf, hand.object_izz + m * t.norm_squared()],
            cos_two_tol: 0.0,
            direction_weights: (0.0, 0.0),
        }
        .with_tolerance(tolerance_deg)
    }

    /// The same pose with the direction test's tolerance set to `tolerance_deg`.
    pub fn with_tolerance(self, tolerance_deg: f64) -> Self {
        let k = (2.0 * tolerance_deg.to_radians()).cos();
        PoseFrame { cos_two_tol: k, direction_weights: (1.0 - k * k, 4.0 * k * k), ..self }
    }
}

/// The Gram matrix `g` (precision-axis frame, see the module doc) as `(d - a, b)`, with
/// `a = e^T G e = g00`, `d = f^T G f = g11`, `b = e^T G f = g01`: the one place the direction
/// tests below take these from, so their operations (and bits) stay the same.
#[inline(always)]
fn axis_frame(g: [f64; 3]) -> (f64, f64) {
    (g[2] - g[0], g[1])
}

/// The direction test alone, without a square root: with `u = d - a`, `v = 2b` (see
/// [`direction_and_eigen`]) and `k = cos(2 tol)`, `u >= k sqrt(u^2 + v^2)` is, for `k >= 0`,
/// `u >= 0 and u^2 (1 - k^2) >= k^2 v^2`, and for `k < 0`, `u >= 0 or u^2 (1 - k^2) <= k^2 v^2`.
#[inline(always)]
pub fn direction_passes(frame: &PoseFrame, g: [f64; 3]) -> bool {
    if frame.cos_two_tol >= 0.0 {
        direction_passes_as::<true>(frame, g)
    } else {
        direction_passes_as::<false>(frame, g)
    }
}

/// [`direction_passes`] for a tolerance known to be at most 45 degrees (`ACUTE`, `k >= 0`) or
/// above it, so a vectorised caller decides the branch once per block.
#[inline(always)]
pub fn direction_passes_as<const ACUTE: bool>(frame: &PoseFrame, g: [f64; 3]) -> bool {
    let (u, b) = axis_frame(g);
    let (wu, wv) = frame.direction_weights;
    let lhs = u * u * wu;
    let rhs = b * b * wv;
    // `&` and `|`, not `&&` and `||`: no branch, so the lane loops stay vectorised.
    if ACUTE { (u >= 0.0) & (lhs >= rhs) } else { (u >= 0.0) | (lhs <= rhs) }
}

/// `M'_O + A_0`, finger 0's part of `S'` with the object's (constant over finger 1's contacts).
#[inline(always)]
pub fn object_plus(frame: &PoseFrame, a0: &Sym3) -> Sym3 {
    std::array::from_fn(|k| frame.mass_object[k] + a0[k])
}

/// The Gram matrix `det(S)^2 R (P B_x)(P B_x)^T R^T` of a pair, precision-axis frame, upper
/// triangle `[g00, g01, g11]`.
#[inline(always)]
pub fn pair_gram(frame: &PoseFrame, a0: &Sym3, q0: &Sym3, a1: &Sym3, q1: &Sym3) -> [f64; 3] {
    pair_gram_from(&object_plus(frame, a0), q0, a1, q1)
}

/// [`pair_gram`] from `sa = M'_O + A_0` ([`object_plus`]), bit-identical.
#[inline(always)]
pub fn pair_gram_from(sa: &Sym3, q0: &Sym3, a1: &Sym3, q1: &Sym3) -> [f64; 3] {
    let [s00, s01, s02, s11, s12, s22]: Sym3 = std::array::from_fn(|k| sa[k] + a1[k]);
    // Z: the first two rows of adj(S') (symmetric), z0 = (c00, c01, c02), z1 = (c01, c11, c12).
    let c00 = s11.mul_add(s22, -(s12 * s12));
    let c01 = s02.mul_add(s12, -(s01 * s22));
    let c02 = s01.mul_add(s12, -(s02 * s11));
    let c11 = s00.mul_add(s22, -(s02 * s02));
    let c12 = s01.mul_add(s02, -(s00 * s12));
    let [q00, q01, q02, q11, q12, q22]: Sym3 = std::array::from_fn(|k| q0[k] + q1[k]);
    let dot = |a: [f64; 3], b: [f64; 3]| a[2].mul_add(b[2], a[1].mul_add(b[1], a[0] * b[0]));
    let (z0, z1) = ([c00, c01, c02], [c01, c11, c12]);
    let (qr0, qr1, qr2) = ([q00, q01, q02], [q01, q11, q12], [q02, q12, q22]);
    // Q Z^T, one column per row of Z.
    let w0 = [dot(qr0, z0), dot(qr1, z0), dot(qr2, z0)];
    let w1 = [dot(qr0, z1), dot(qr1, z1), dot(qr2, z1)];
    [dot(z0, w0), dot(z0, w1), dot(z1, w1)]
}

/// The direction test and the ranking key of a Gram matrix `g`: `(passes, lambda_max, lambda_min)`.
/// Passes when the eigenvector of the smaller eigenvalue lies within the tolerance of the
/// precision axis `e`, as lines: with `a = e^T G e`, `d = f^T G f`, `b = e^T G f` (the entries of
/// `g`, which is in the precision axis' frame), that eigenvector makes the angle
/// `atan2(-2b, d - a) / 2` with `e`.
#[inline(always)]
pub fn direction_and_eigen(frame: &PoseFrame, g: [f64; 3]) -> (bool, f64, f64) {
    let trace = g[0] + g[2];
    let (u, b) = axis_frame(g);
    let v = 2.0 * b;
    let disc = (u * u + v * v).sqrt();
    let passes = u >= frame.cos_two_tol * disc;
    let lmax = 0.5 * (trace + disc);
    let lmin = 0.5 * (trace - disc);
    (passes, lmax, lmin)
}

/// Angle between the min singular vector of a pair's `P B_x` and the precision axis, as lines,
/// degrees, from its Gram matrix.
pub fn direction_angle_deg(g: [f64; 3]) -> f64 {
    let (u, b) = axis_frame(g);
    (0.5 * (-2.0 * b).atan2(u)).abs().to_degrees()
}

/// `lambda_min` of a Gram matrix without cancellation: `det(G) / lambda_max`.
#[inline]
pub fn stable_lambda_min(g: [f64; 3], lmax: f64) -> f64 {
    if lmax > 0.0 { (g[0] * g[2] - g[1] * g[1]) / lmax } else { 0.0 }
}

/// The explicit 2 x 4 matrix `P B_x` of a pair (hand frame; columns: finger 0's joints, then
/// finger 1's), for the SVD fallback and the tests.
pub fn explicit_pbx(frame: &PoseFrame, p0: &FingerPoint, p1: &FingerPoint) -> Matrix2x4<f64> {
    let m = &frame.mass_object;
    let (a0, a1) = (&p0.a, &p1.a);
    let e = |k: usize| m[k] + a0[k] + a1[k];
    let s = Matrix3::new(e(0), e(1), e(2), e(1), e(3), e(4), e(2), e(4), e(5));
    let mut kt = nalgebra::Matrix3x4::zeros();
    for (col, p) in [(0, p0), (2, p1)] {
        for i in 0..2 {
            for j in 0..3 {
                kt[(j, col + i)] = p.k[i][j];
            }
        }
    }
    let bx = s.cholesky().map(|c| c.solve(&kt)).unwrap_or_else(nalgebra::Matrix3x4::zeros);
    // The task-point rows along e and f, back to the hand frame: R^T [I | 0].
    let (ax, f) = (frame.axis, Vector2::new(-frame.axis.y, frame.axis.x));
    let rt = nalgebra::Matrix2x3::new(ax.x, f.x, 0.0, ax.y, f.y, 0.0);
    rt * bx
}

/// `c` of `P B_x` by an SVD (`None` when `sigma_min <= 1e-14 sigma_max`, or for a non-finite
/// matrix), for ill-conditioned pairs: the crate's Jacobi SVD ([`crate::linalg::svd`]), the same
/// algorithm and bits as the general analysis.
pub fn condition_by_svd(pbx: &Matrix2x4<f64>) -> Option<f64> {
    let a = nalgebra::DMatrix::from_column_slice(2, 4, pbx.as_slice());
    crate::linalg::svd(&a).ok()?.condition_number(1e-14)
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

/// [`finger_point`] for every contact `(px[j], py[j])` (object frame, m) of an object at `frame`,
/// written into `out`: the same operations in the same order (so bit-identical results), as a
/// branch-free loop the compiler vectorises. A finger with joint limits narrower than `[-pi, pi]`
/// takes the scalar path. Always inlined: [`super::isa::Isa::finger_table`] compiles it once per
/// instruction set. (`px` and `py` are separate slice arguments: passed as a tuple they lose the
/// compiler's no-alias guarantee and the loop is not vectorised, 3x slower.)
#[inline(always)]
pub(crate) fn finger_table(
    f: &PlanarFinger,
    px: &[f64],
    py: &[f64],
    frame: &PoseFrame,
    min_ratio: f64,
    out: &mut FingerTable,
) {
    let n = px.len().min(py.len());
    out.resize(n);
    let com = frame.com;
    let (cr, sr) = (frame.rot[(0, 0)], frame.rot[(1, 0)]);
    if !f.limits_trivial {
        for j in 0..n {
            let c = Vector2::new(com.x + (cr * px[j] - sr * py[j]), com.y + (sr * px[j] + cr * py[j]));
            let p = finger_point(f, c, frame, min_ratio);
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
    let ratio2 = min_ratio * min_ratio;
    for j in 0..n {
        // Contact in the hand frame, as `com + R p` (Vector2 arithmetic in finger_point's order).
        let cx = com.x + (cr * px[j] - sr * py[j]);
        let cy = com.y + (sr * px[j] + cr * py[j]);
        let g = finger_geometry(f, cx, cy, ratio2);
        stage[j] = if !g.reachable {
            FingerStage::Unreachable as u8
        } else if !(g.well_conditioned & g.tip_off_base) {
            FingerStage::Singular as u8
        } else {
            FingerStage::Pass as u8
        };
        let [elbow_x, elbow_y] = g.elbow;
        let (c1, s1, jinv) = (g.cs[2], g.cs[3], g.jinv);
        let (_, a, q) = finger_matrices(f, frame, jinv, c1, s1, cx, cy);
        a0[j] = a[0];
        a1[j] = a[1];
        a2[j] = a[2];
        a3[j] = a[3];
        a4[j] = a[4];
        a5[j] = a[5];
        q0[j] = q[0];
        q1[j] = q[1];
        q2[j] = q[2];
        q3[j] = q[3];
        q4[j] = q[4];
        q5[j] = q[5];
        ex[j] = elbow_x;
        ey[j] = elbow_y;
    }
}
/// Finger-1 points per block of [`gram_block`].
pub(crate) const BLOCK: usize = 256;

/// The widest chunk of [`gram_block`] (AVX-512: 8 `f64`); the compacted finger-1 data carry
/// `MAX_LANES - 1` zeros of padding.
pub(crate) const MAX_LANES: usize = 8;

/// Finger 0's point and a block of compacted finger-1 points: [`gram_block`]'s input.
#[derive(Clone, Copy)]
pub(crate) struct PairBlock<'a> {
    /// `M'_O + A_0` ([`object_plus`]).
    pub sa: Sym3,
    /// `Q_0`.
    pub qa: Sym3,
    /// Compacted finger-1 `A` and `Q`, entry `k` of [`Sym3`] in `a1[k]` (zero padded).
    pub a1: &'a [Vec<f64>; 6],
    /// See `a1`.
    pub q1: &'a [Vec<f64>; 6],
    /// First compacted finger-1 point of the block.
    pub start: usize,
    /// Points in the block, at most `BLOCK`.
    pub len: usize,
}

/// [`gram_block`]'s output: bit `j % 64` of `pass[j / 64]` says whether pair `j` of the block
/// passed the direction test.
pub(crate) struct GramOut {
    pub pass: [u64; BLOCK / 64],
}

impl GramOut {
    pub(crate) fn new() -> Self {
        GramOut { pass: [0; BLOCK / 64] }
    }
}

/// The Gram matrices and direction tests of finger 0's point with the block's finger-1 points;
/// returns how many pass the direction test.
///
/// Why fixed chunks of `L` lanes: the runs of force-closure partners are short (about 30 on the
/// peg), so a plain loop spent a large share of its time in the compiler's scalar remainder loop.
/// Here every run is rounded up to whole chunks, each chunk a branch-free lane loop the compiler
/// vectorises without a remainder; the lanes past `len` read the next compacted entries or the
/// zero padding that [`super::search`]'s worker writes after the compacted data (so they stay in bounds)
/// and are discarded. Every lane performs [`pair_gram_from`]'s and [`direction_passes_as`]'
/// operations in their order, so the results are bit-identical to the scalar kernel's. Always inlined: [`Isa::gram_block`]
/// compiles it once per instruction set.
#[inline(always)]
pub(crate) fn gram_block<const L: usize>(frame: &PoseFrame, block: &PairBlock<'_>, out: &mut GramOut) -> usize {
    if frame.cos_two_tol >= 0.0 {
        gram_chunks::<L, true>(frame, block, out)
    } else {
        gram_chunks::<L, false>(frame, block, out)
    }
}

/// [`gram_block`] with the direction test's branch decided ([`direction_passes_as`]).
#[inline(always)]
fn gram_chunks<const L: usize, const ACUTE: bool>(
    frame: &PoseFrame,
    block: &PairBlock<'_>,
    out: &mut GramOut,
) -> usize {
    // By value: read through `block`, they would be reloaded after every store to `out`.
    let PairBlock { sa, qa, a1, q1, start, len } = *block;
    let chunks = len.div_ceil(L);
    let padded = chunks * L;
    let b: [&[f64]; 6] = std::array::from_fn(|k| &a1[k][start..start + padded]);
    let r: [&[f64]; 6] = std::array::from_fn(|k| &q1[k][start..start + padded]);
    out.pass = [0; BLOCK / 64];
    for c in 0..chunks {
        let o = c * L;
        let lanes = |v: &[f64]| -> [f64; L] { v[o..o + L].try_into().expect("in bounds") };
        let ab: [[f64; L]; 6] = std::array::from_fn(|k| lanes(b[k]));
        let qb: [[f64; L]; 6] = std::array::from_fn(|k| lanes(r[k]));
        let mut ok = [false; L];
        for l in 0..L {
            let gm = pair_gram_from(&sa, &qa, &std::array::from_fn(|k| ab[k][l]), &std::array::from_fn(|k| qb[k][l]));
            ok[l] = direction_passes_as::<ACUTE>(frame, gm);
        }
        let mut mask = 0u64;
        for (l, &p) in ok.iter().enumerate() {
            mask |= u64::from(p) << l;
        }
        // L divides 64, so a chunk's bits never straddle two words.
        out.pass[o / 64] |= mask << (o % 64);
    }
    // Lanes past `len` (padding or the next run's entries) never pass.
    if len % 64 != 0 {
        out.pass[len / 64] &= (1u64 << (len % 64)) - 1;
    }
    out.pass.iter().map(|w| w.count_ones() as usize).sum()
}
