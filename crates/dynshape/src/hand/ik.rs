//! Inverse kinematics of a finger onto its contact point.
//!
//! A 2-joint finger with parallel axes (perpendicular to its links) moves in a plane and has the
//! closed-form two-link solution; its two postures are told apart by [`FingerModel::elbow`], the
//! sign of the last joint angle. A 3-joint finger made of an abduction joint and two parallel
//! flexion joints (the TriFinger's, the paper's spatial finger) has a closed form too (module
//! `abduction_flexion`): up to four solutions, of which those on the elbow branch are kept. Any
//! other finger is solved numerically by Levenberg-Marquardt on the fingertip position from a
//! grid of seeds, with the last joint kept on the elbow branch; when the first solution found
//! lies outside the joint limits, every seed runs, and each seed with its base joint turned by
//! pi. Where several solutions lie on the branch, the finger takes the one [`SOLUTION_RULE`]
//! names. Targets are in the hand frame (m); angles are returned wrapped to
//! `(-pi, pi]`, unless a joint's limits hold the angle only outside that interval.

use nalgebra::{DMatrix, DVector, Matrix3xX, Vector3};

use crate::error::Infeasibility;
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::hand::{ElbowBranch, FingerModel};

use std::f64::consts::PI;

mod abduction_flexion;
#[cfg(test)]
mod exhaustive_tests;

use abduction_flexion::AbductionFlexion;

/// Distance a target may lie off a planar finger's plane of motion, m.
pub const OFF_PLANE_TOLERANCE_M: f64 = 1e-9;
/// Residual at which the numeric solver stops, m.
pub const IK_TARGET_RESIDUAL_M: f64 = 1e-12;
/// Residual at which Levenberg-Marquardt stops improving, m (near machine precision at finger scale).
const IK_POLISH_RESIDUAL_M: f64 = 1e-16;
/// Largest residual the numeric solver still accepts as a solution, m.
pub const IK_ACCEPT_RESIDUAL_M: f64 = 1e-9;
/// Axes count as parallel (or as perpendicular to a link) within this sine/cosine.
const AXIS_TOLERANCE: f64 = 1e-12;
/// Slack on the reach bounds for targets exactly at full stretch or full fold, m.
const REACH_SLACK_M: f64 = 1e-12;
/// Levenberg-Marquardt iterations per seed.
const MAX_ITERATIONS: usize = 200;
/// Levenberg-Marquardt kept within the limits stops when this many iterations in a row each
/// leave more than [`STALL_RATIO`] of the residual while it is above [`IK_ACCEPT_RESIDUAL_M`]:
/// converging iterations shrink the residual by orders of magnitude, a start pinned at a limit
/// far from the target barely moves it.
const STALL_ITERATIONS: usize = 8;
/// See [`STALL_ITERATIONS`].
const STALL_RATIO: f64 = 0.95;

/// Joint angles that put the fingertip on a target.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint angles, rad, dim dof, each in `(-pi, pi]` (or the turn of it within the joint's
    /// limits where those lie outside that interval).
    pub q: Vec<f64>,
    /// Distance between the fingertip at `q` and the target, m.
    pub residual_m: f64,
}

/// `a` wrapped to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// How a finger is placed when several joint-angle solutions on its elbow branch reach the
/// target (the abduction + flexion finger has up to two, a general chain more).
pub const SOLUTION_RULE: &str = "among the solutions on the elbow branch: the one Levenberg-Marquardt reaches from its fixed \
     seeds (ordered from the middle of the limits outwards) when it lies within every joint limit; else one within every \
     joint limit, the nearest to the middle of the limits (least |q - q_mid|^2, rad^2; 0 for an unlimited side); when none \
     is within the limits, the one least outside them (sum of the excesses, rad)";

/// Joint angles (rad) that put the fingertip of `finger` (index `finger_index`, for reports) on
/// `target` (m, hand frame), on the finger's elbow branch.
///
/// Planar 2-joint fingers use the closed form and ignore `seed`. Without a seed, abduction +
/// flexion fingers use their closed form (Levenberg-Marquardt from the fixed seeds only to pick
/// between two solutions within the limits), other fingers Levenberg-Marquardt from a fixed grid
/// of seeds, and the finger takes the solution [`SOLUTION_RULE`] names. The caller checks the
/// limits: a result outside them means that no solution on the branch (closed form) or none
/// that the seeds reach (numeric) is within them. With a seed (rad, dim dof; continuation from a
/// nearby configuration), Levenberg-Marquardt from that seed alone.
///
/// # Errors
/// [`Infeasibility::OffPlane`] for a planar finger's target more than
/// [`OFF_PLANE_TOLERANCE_M`] off its plane; [`Infeasibility::Unreachable`] when the target is out
/// of reach; [`Infeasibility::IkNotConverged`] when no solution on the branch reaches the target
/// to [`IK_ACCEPT_RESIDUAL_M`].
pub fn inverse_kinematics(
    finger: &FingerModel,
    finger_index: usize,
    target: &Vector3<f64>,
    seed: Option<&[f64]>,
) -> Result<IkSolution, Infeasibility> {
    if let Some((normal, sign)) = planar_normal(finger) {
        return planar_ik(finger, finger_index, target, &normal, sign);
    }
    if seed.is_none()
        && let Some(chain) = AbductionFlexion::of(finger)
    {
        check_reach(finger, finger_index, target)?;
        let solutions: Vec<IkSolution> = chain
            .solutions(target)
            .into_iter()
            .filter(|q| on_branch(q[2], finger.elbow))
            .map(|q| polish(finger, target, q.to_vec()))
            .collect();
        let inside = solutions.iter().filter(|s| accepted_within_limits(finger, s)).count();
        if inside >= 2 {
            // Both abduction roots within the limits (wide limits, as the paper's finger has):
            // the rule's first choice is the numeric solver's, so that a finger is placed alike
            // whichever solver its structure selects.
            let (mut tried, first) = from_default_seeds(finger, target, &default_seeds(finger));
            if let Some(b) = first
                && accepted_within_limits(finger, &tried[b])
            {
                return Ok(tried.swap_remove(b));
            }
        }
        if let Some(sol) = choose_solution(finger, solutions) {
            return Ok(sol);
        }
        // Nothing on the branch within rounding of the closed form's bounds: the numeric solver
        // decides (and reports the residual it reaches).
    }
    numeric_ik(finger, finger_index, target, seed)
}

/// Whether a last joint angle `q` (rad, in `(-pi, pi]`) lies on the elbow branch ([`project`]'s
/// intervals: 0 lies on both).
fn on_branch(q: f64, elbow: ElbowBranch) -> bool {
    match elbow {
        ElbowBranch::Positive => q >= 0.0,
        ElbowBranch::Negative => q <= 0.0,
        ElbowBranch::Auto => true,
    }
}

/// Levenberg-Marquardt from a closed-form solution `q` (rad) down to machine precision, kept
/// only when it lowers the residual (m).
fn polish(finger: &FingerModel, target: &Vector3<f64>, q: Vec<f64>) -> IkSolution {
    let residual_m = (forward_kinematics(finger, &q).tip - target).norm();
    let exact = IkSolution { q, residual_m };
    if residual_m <= IK_POLISH_RESIDUAL_M {
        return exact;
    }
    let polished = levenberg_marquardt(finger, target, &exact.q);
    if polished.residual_m < exact.residual_m { polished } else { exact }
}

/// Joint angle `a` (rad, in `(-pi, pi]`) moved by a multiple of 2 pi into `[lower, upper]` when
/// `a` lies outside and a turn of it lies inside; else `a`.
fn into_limits(a: f64, (lower, upper): (f64, f64)) -> f64 {
    let turns = if a < lower {
        ((lower - a) / (2.0 * PI)).ceil()
    } else if a > upper {
        -((a - upper) / (2.0 * PI)).ceil()
    } else {
        return a;
    };
    let moved = a + turns * 2.0 * PI;
    if turns.is_finite() && (lower..=upper).contains(&moved) { moved } else { a }
}

/// Whether `sol` reaches its target to [`IK_ACCEPT_RESIDUAL_M`] with every joint within its
/// limits (an angle a turn of which lies within them counts, as [`choose_solution`] turns it).
fn accepted_within_limits(finger: &FingerModel, sol: &IkSolution) -> bool {
    within(sol.residual_m, IK_ACCEPT_RESIDUAL_M)
        && sol.q.iter().zip(&finger.links).all(|(&a, l)| (l.limits.0..=l.limits.1).contains(&into_limits(a, l.limits)))
}

/// Levenberg-Marquardt from `seeds` in order until one reaches [`IK_TARGET_RESIDUAL_M`]: every
/// result, and the index of the first of the smallest residual (`None` without seeds).
fn from_default_seeds(
    finger: &FingerModel,
    target: &Vector3<f64>,
    seeds: &[Vec<f64>],
) -> (Vec<IkSolution>, Option<usize>) {
    let mut solutions: Vec<IkSolution> = Vec::with_capacity(seeds.len());
    let mut first: Option<usize> = None;
    for s in seeds {
        let sol = levenberg_marquardt(finger, target, s);
        if first.is_none_or(|b| sol.residual_m < solutions[b].residual_m) {
            first = Some(solutions.len());
        }
        let done = sol.residual_m <= IK_TARGET_RESIDUAL_M;
        solutions.push(sol);
        if done {
            break;
        }
    }
    (solutions, first)
}

/// The solution [`SOLUTION_RULE`] names among `solutions` (each on the elbow branch) that reach
/// the target to [`IK_ACCEPT_RESIDUAL_M`]; `None` when none does. Ties go to the first.
fn choose_solution(finger: &FingerModel, solutions: impl IntoIterator<Item = IkSolution>) -> Option<IkSolution> {
    let mid = rest_posture(finger, None);
    let excess = |q: &[f64]| -> f64 {
        q.iter().zip(&finger.links).map(|(a, l)| (l.limits.0 - a).max(a - l.limits.1).max(0.0)).sum()
    };
    let distance = |q: &[f64]| -> f64 { q.iter().zip(&mid).map(|(a, m)| (a - m) * (a - m)).sum() };
    let mut best: Option<(f64, f64, IkSolution)> = None;
    for mut sol in solutions {
        if !within(sol.residual_m, IK_ACCEPT_RESIDUAL_M) {
            continue;
        }
        for (a, l) in sol.q.iter_mut().zip(&finger.links) {
            *a = into_limits(*a, l.limits);
        }
        let key = (excess(&sol.q), distance(&sol.q));
        if key.0.is_nan() || key.1.is_nan() {
            continue;
        }
        if best.as_ref().is_none_or(|(e, d, _)| key.0 < *e || (key.0 == *e && key.1 < *d)) {
            best = Some((key.0, key.1, sol));
        }
    }
    best.map(|(_, _, sol)| sol)
}

/// For a 2-joint finger whose axes are parallel and perpendicular to the links: the unit normal
/// of its plane of motion (the first axis, hand frame) and `+1` or `-1` for whether the second
/// axis points the same way.
fn planar_normal(finger: &FingerModel) -> Option<(Vector3<f64>, f64)> {
    let [l0, l1] = finger.links.as_slice() else {
        return None;
    };
    // The closed form assumes links along their x axes from joint to joint to the tip.
    if !finger.is_serial_along_x() {
        return None;
    }
    let (a0n, a1n) = (l0.joint_axis.norm(), l1.joint_axis.norm());
    if a0n == 0.0 || a1n == 0.0 {
        return None;
    }
    let (a0, a1) = (l0.joint_axis / a0n, l1.joint_axis / a1n);
    // Both axes are given in frames that differ by a rotation about the first axis, so parallel
    // components mean parallel axes at every configuration.
    let parallel = a0.cross(&a1).norm() <= AXIS_TOLERANCE;
    let perpendicular = a0.x.abs() <= AXIS_TOLERANCE;
    (parallel && perpendicular).then(|| (finger.base_rotation * a0, a0.dot(&a1).signum()))
}

/// Closed-form two-link solution in the plane through the first joint with normal `normal`.
fn planar_ik(
    finger: &FingerModel,
    finger_index: usize,
    target: &Vector3<f64>,
    normal: &Vector3<f64>,
    sign: f64,
) -> Result<IkSolution, Infeasibility> {
    let (l0, l1) = (finger.links[0].length, finger.links[1].length);
    let d = target - finger.base_position;
    let offset = normal.dot(&d);
    if offset.abs() > OFF_PLANE_TOLERANCE_M {
        return Err(Infeasibility::OffPlane { finger: finger_index, offset_m: offset.abs() });
    }
    // In-plane frame: u is link 0's x axis at q0 = 0, w = normal x u, so that a joint angle is
    // a rotation from u towards w.
    let u = finger.base_rotation * Vector3::x();
    let w = normal.cross(&u);
    let (x, y) = (u.dot(&d), w.dot(&d));
    let r = x.hypot(y);
    let (min_reach, max_reach) = ((l0 - l1).abs(), l0 + l1);
    if r > max_reach + REACH_SLACK_M || r < min_reach - REACH_SLACK_M {
        return Err(Infeasibility::Unreachable {
            finger: finger_index,
            distance_m: r,
            min_reach_m: min_reach,
            max_reach_m: max_reach,
        });
    }
    let cos_rel = ((r * r - l0 * l0 - l1 * l1) / (2.0 * l0 * l1)).clamp(-1.0, 1.0);
    // The angle between the links, measured about the normal; joint 1 turns about sign * normal.
    let q1 = match finger.elbow {
        ElbowBranch::Positive => cos_rel.acos(),
        ElbowBranch::Negative => -cos_rel.acos(),
        ElbowBranch::Auto => {
            // Both postures, and the rule's choice between them.
            let both = [ElbowBranch::Positive, ElbowBranch::Negative]
                .map(|elbow| planar_ik(&FingerModel { elbow, ..finger.clone() }, finger_index, target, normal, sign));
            let [first, second] = both;
            return match (first, second) {
                (Ok(a), Ok(b)) => Ok(choose_solution(finger, [a.clone(), b]).unwrap_or(a)),
                (Ok(a), Err(_)) | (Err(_), Ok(a)) => Ok(a),
                (Err(e), Err(_)) => Err(e),
            };
        }
    };
    let rel = sign * q1;
    let q0 = y.atan2(x) - (l1 * rel.sin()).atan2(l0 + l1 * rel.cos());
    let q = vec![wrap_angle(q0), wrap_angle(q1)];
    let residual_m = (forward_kinematics(finger, &q).tip - target).norm();
    Ok(IkSolution { q, residual_m })
}

/// Keeps the last joint on the elbow branch and every angle in `(-pi, pi]`.
fn project(q: &mut [f64], elbow: ElbowBranch) {
    for a in q.iter_mut() {
        *a = wrap_angle(*a);
    }
    if let Some(last) = q.last_mut() {
        *last = match elbow {
            ElbowBranch::Positive => last.clamp(0.0, PI),
            ElbowBranch::Negative => last.clamp(-PI, 0.0),
            ElbowBranch::Auto => *last,
        };
    }
}

/// Fixed seeds on the elbow branch: the joint-limit midpoints, then a few spread postures.
fn default_seeds(finger: &FingerModel) -> Vec<Vec<f64>> {
    let n = finger.dof();
    let bends: &[f64] = match finger.elbow {
        ElbowBranch::Positive => &[1.0],
        ElbowBranch::Negative => &[-1.0],
        ElbowBranch::Auto => &[1.0, -1.0],
    };
    let mid: Vec<f64> = finger
        .links
        .iter()
        .map(|l| {
            let m = 0.5 * (l.limits.0 + l.limits.1);
            if m.is_finite() { m } else { 0.0 }
        })
        .collect();
    // A grid over every joint but the last (offsets from mid-range), ordered from the middle
    // outwards, and two bends of the last joint: numeric IK of a 3-joint finger has several
    // basins, and a miss from a few seeds would wrongly report a reachable contact.
    const OFFSETS: [f64; 4] = [0.0, 1.5, -1.5, 3.0];
    let proximal = n.saturating_sub(1);
    let mut combos: Vec<Vec<f64>> = vec![Vec::new()];
    for _ in 0..proximal {
        combos = combos.into_iter().flat_map(|c| OFFSETS.iter().map(move |o| [c.clone(), vec![*o]].concat())).collect();
    }
    combos.sort_by(|a, b| {
        let sa: f64 = a.iter().map(|x| x.abs()).sum();
        let sb: f64 = b.iter().map(|x| x.abs()).sum();
        sa.total_cmp(&sb)
    });
    let mut seeds = Vec::new();
    for last in [0.8, 2.0] {
        for bend in bends {
            for c in &combos {
                if n == 0 {
                    continue;
                }
                let mut s: Vec<f64> = mid.clone();
                for (k, o) in c.iter().enumerate() {
                    s[k] += o;
                }
                s[n - 1] = bend * last;
                project(&mut s, finger.elbow);
                seeds.push(s);
            }
        }
    }
    seeds
}

/// The set Levenberg-Marquardt keeps its iterates in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Keep {
    /// Angles wrapped to `(-pi, pi]`, the last joint on the elbow branch ([`project`]).
    Branch,
    /// Every joint within its limits (angles not wrapped).
    Limits,
}

impl Keep {
    fn apply(self, finger: &FingerModel, q: &mut [f64]) {
        match self {
            Keep::Branch => project(q, finger.elbow),
            Keep::Limits => clamp_into_limits(finger, q),
        }
    }
}

/// Every angle of `q` (rad) clamped into its joint's limits.
fn clamp_into_limits(finger: &FingerModel, q: &mut [f64]) {
    for (a, l) in q.iter_mut().zip(&finger.links) {
        *a = a.clamp(l.limits.0, l.limits.1);
    }
}

/// Levenberg-Marquardt from one seed, the iterates kept on the elbow branch: returns the best
/// configuration found and its residual.
fn levenberg_marquardt(finger: &FingerModel, target: &Vector3<f64>, seed: &[f64]) -> IkSolution {
    levenberg_marquardt_in(finger, target, seed, Keep::Branch)
}

/// Levenberg-Marquardt from one seed with the iterates kept in `keep`.
fn levenberg_marquardt_in(finger: &FingerModel, target: &Vector3<f64>, seed: &[f64], keep: Keep) -> IkSolution {
    let n = finger.dof();
    let mut q: Vec<f64> = (0..n).map(|j| seed.get(j).copied().unwrap_or(0.0)).collect();
    keep.apply(finger, &mut q);
    let mut kin = forward_kinematics(finger, &q);
    let mut err = target - kin.tip;
    // Damping in m^2 (the units of J J^T), started at a fraction of the link lengths squared.
    let scale: f64 = segment_lengths(finger).iter().map(|l| l * l).sum();
    let mut lambda = 1e-3 * scale.max(f64::MIN_POSITIVE);
    let mut stalled = 0;
    for _ in 0..MAX_ITERATIONS {
        // Polish past the target residual: finite differences over the object pose (the
        // linearisation's G) divide IK errors by a micrometre step.
        if err.norm() <= IK_POLISH_RESIDUAL_M {
            break;
        }
        let jac = tip_jacobian(finger, &kin);
        let jjt = &jac * jac.transpose();
        let mut improved = false;
        for _ in 0..30 {
            let damped = jjt + nalgebra::Matrix3::identity() * lambda;
            let Some(chol) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = jac.transpose() * chol.solve(&err);
            let mut candidate: Vec<f64> = q.iter().zip(step.iter()).map(|(a, s)| a + s).collect();
            keep.apply(finger, &mut candidate);
            let cand_kin = forward_kinematics(finger, &candidate);
            let cand_err = target - cand_kin.tip;
            if cand_err.norm() < err.norm() {
                stalled = if cand_err.norm() > STALL_RATIO * err.norm() { stalled + 1 } else { 0 };
                q = candidate;
                kin = cand_kin;
                err = cand_err;
                lambda = (lambda * 0.1).max(1e-12 * scale);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        // Kept in the limits, a target outside the limited workspace pins joints at their
        // limits and the residual creeps down towards a nonzero minimum; the search over a grid
        // of starts (contact_starts_within_limits) would spend every iteration on it.
        if !improved || (keep == Keep::Limits && stalled >= STALL_ITERATIONS && err.norm() > IK_ACCEPT_RESIDUAL_M) {
            break;
        }
    }
    IkSolution { q, residual_m: err.norm() }
}

/// The fixed distances along the chain base -> joint 0 -> joint 1 -> ... -> fingertip, m: each
/// link's `(length, 0, 0)` plus the next joint's origin (or the tip offset), which no joint angle
/// changes; the first joint's origin adds its distance from the base. For the paper's links (no
/// origins, no tip offset) these are the link lengths, to the bit.
fn segment_lengths(finger: &FingerModel) -> Vec<f64> {
    let n = finger.dof();
    let mut segments = Vec::with_capacity(n + 1);
    if let Some(first) = finger.links.first()
        && first.origin != Vector3::zeros()
    {
        segments.push(first.origin.norm());
    }
    for (j, link) in finger.links.iter().enumerate() {
        let next = finger.links.get(j + 1).map_or(finger.tip_offset, |l| l.origin);
        segments.push(if next == Vector3::zeros() {
            link.length.abs()
        } else {
            (Vector3::new(link.length, 0.0, 0.0) + next).norm()
        });
    }
    segments
}

/// [`Infeasibility::Unreachable`] when `target` (m) lies beyond the sum of the finger's fixed
/// segment lengths from its base.
fn check_reach(finger: &FingerModel, finger_index: usize, target: &Vector3<f64>) -> Result<(), Infeasibility> {
    let distance = (target - finger.base_position).norm();
    let lengths = segment_lengths(finger).into_iter();
    let max_reach: f64 = lengths.clone().sum();
    let longest = lengths.fold(0.0, f64::max);
    // A necessary bound for any chain: the longest link cannot be folded back further than the
    // others reach.
    let min_reach = (2.0 * longest - max_reach).max(0.0);
    if distance > max_reach + REACH_SLACK_M {
        return Err(Infeasibility::Unreachable {
            finger: finger_index,
            distance_m: distance,
            min_reach_m: min_reach,
            max_reach_m: max_reach,
        });
    }
    Ok(())
}

/// `seeds` with the base joint turned by pi (wrapped to `(-pi, pi]`): where an abduction joint
/// leads the chain, its other root reaches the same target, and Levenberg-Marquardt from the
/// default seeds alone may never reach that basin.
fn base_turned(seeds: &[Vec<f64>]) -> Vec<Vec<f64>> {
    seeds
        .iter()
        .map(|s| {
            let mut f = s.clone();
            if let Some(first) = f.first_mut() {
                *first = wrap_angle(*first + PI);
            }
            f
        })
        .collect()
}

/// Numeric inverse kinematics: Levenberg-Marquardt from `seed` alone; without one, from the
/// [`default_seeds`] in order until one reaches [`IK_TARGET_RESIDUAL_M`], and that solution (or
/// the closest) when it is within the joint limits. Otherwise the remaining default seeds and
/// every default seed with its base joint turned ([`base_turned`]) run too, and [`SOLUTION_RULE`] chooses among every converged result: the search
/// over every branch costs only where the first solution is refused.
fn numeric_ik(
    finger: &FingerModel,
    finger_index: usize,
    target: &Vector3<f64>,
    seed: Option<&[f64]>,
) -> Result<IkSolution, Infeasibility> {
    check_reach(finger, finger_index, target)?;
    let not_converged = |residual_m: f64| Infeasibility::IkNotConverged { finger: finger_index, residual_m };
    if let Some(seed) = seed {
        let sol = levenberg_marquardt(finger, target, seed);
        return if within(sol.residual_m, IK_ACCEPT_RESIDUAL_M) { Ok(sol) } else { Err(not_converged(sol.residual_m)) };
    }
    let seeds = default_seeds(finger);
    let (mut solutions, first) = from_default_seeds(finger, target, &seeds);
    if let Some(b) = first
        && within(solutions[b].residual_m, IK_ACCEPT_RESIDUAL_M)
        && check_joint_limits(finger, finger_index, &solutions[b].q).is_ok()
    {
        return Ok(solutions.swap_remove(b));
    }
    let tried = solutions.len();
    let rest = seeds[tried..].iter().cloned().chain(base_turned(&seeds));
    solutions.extend(rest.map(|s| levenberg_marquardt(finger, target, &s)));
    let closest = solutions.iter().map(|s| s.residual_m).fold(f64::INFINITY, f64::min);
    choose_solution(finger, solutions).ok_or_else(|| {
        not_converged(if closest.is_finite() { closest } else { (target - finger.base_position).norm() })
    })
}

/// Contact residual at which the posture rule and the projection onto a contact stop, m.
pub const POSTURE_RESIDUAL_M: f64 = 1e-12;
/// Stationarity at which the posture rule stops: the length of the component of `q_rest - q`
/// along the self-motion (the null space of the contact Jacobian), rad. Zero at the nearest
/// posture (first-order optimality of `min |q - q_rest|^2` subject to the contact).
pub const POSTURE_STATIONARITY_RAD: f64 = 1e-9;
/// Outer iterations of the posture rule.
const POSTURE_MAX_ITERATIONS: usize = 2000;
/// Newton iterations of one projection onto the contact.
const PROJECTION_MAX_ITERATIONS: usize = 60;
/// Largest joint step of one Newton iteration of the projection, rad (keeps far starts from
/// jumping across branches).
const PROJECTION_MAX_STEP_RAD: f64 = 0.5;
/// Singular values of the contact Jacobian below this fraction of the largest count as zero in
/// its pseudo-inverse (the configuration is rejected long before, see `SINGULAR_JACOBIAN_RATIO`).
const PSEUDO_INVERSE_TOL: f64 = 1e-12;

/// How a redundant finger's posture is chosen among the joint angles that put its contact point
/// on the contact, reported by the analysis.
pub const POSTURE_RULE: &str = "nearest to the rest posture: minimise |q - q_rest|^2 (rad^2) subject to the contact point on \
     the contact, joints clamped at their limits (a joint that reaches a limit stays there); q_rest = the given joint \
     angles, else the middle of the joint limits (0 for an unlimited side)";

/// Whether `x <= tol`, false for NaN.
pub(crate) fn within(x: f64, tol: f64) -> bool {
    x <= tol
}

/// The rest posture of `finger` (rad): its given joint angles, else the middle of each joint's
/// limits (0 where a limit is infinite).
pub fn rest_posture(finger: &FingerModel, given: Option<&[f64]>) -> Vec<f64> {
    match given {
        Some(q) => q.to_vec(),
        None => finger
            .links
            .iter()
            .map(|l| {
                let m = 0.5 * (l.limits.0 + l.limits.1);
                if m.is_finite() { m } else { 0.0 }
            })
            .collect(),
    }
}

/// The contact Jacobian restricted to `basis` (d x dof, m/rad) and the restricted contact error
/// `basis^T (target - tip)` (m) at `q`.
fn restricted_error_and_jacobian(
    finger: &FingerModel,
    basis: &Matrix3xX<f64>,
    target: &Vector3<f64>,
    q: &[f64],
) -> (DVector<f64>, DMatrix<f64>, f64) {
    let kin = forward_kinematics(finger, q);
    let full = target - kin.tip;
    let e = basis.transpose() * full;
    let j = basis.transpose() * tip_jacobian(finger, &kin);
    (
        DVector::from_column_slice(e.as_slice()),
        DMatrix::from_column_slice(j.nrows(), j.ncols(), j.as_slice()),
        full.norm(),
    )
}

/// The columns of `j` whose joints are free.
fn free_columns(j: &DMatrix<f64>, free: &[bool]) -> DMatrix<f64> {
    let cols: Vec<usize> = (0..j.ncols()).filter(|&k| free[k]).collect();
    DMatrix::from_fn(j.nrows(), cols.len(), |r, c| j[(r, cols[c])])
}

/// Newton's method with minimum-norm steps (Gauss-Newton on the underdetermined contact equations)
/// moving only the free joints: the projection of `q` onto `{q : tip(q) = target}` (to first order
/// the nearest point, since every step lies in the row space of the Jacobian). Iterates until the
/// residual stops decreasing (machine precision: finite differences over the pose divide it by a
/// micrometre). Returns the 3-D residual, m (infinite when the Jacobian is not finite).
pub fn project_onto_contact(
    finger: &FingerModel,
    basis: &Matrix3xX<f64>,
    target: &Vector3<f64>,
    q: &mut [f64],
    free: &[bool],
) -> f64 {
    let (mut e, mut j, mut residual) = restricted_error_and_jacobian(finger, basis, target, q);
    for _ in 0..PROJECTION_MAX_ITERATIONS {
        if residual == 0.0 {
            break;
        }
        let jf = free_columns(&j, free);
        let Ok(pinv) = crate::linalg::pseudo_inverse(&jf, PSEUDO_INVERSE_TOL) else {
            return f64::INFINITY;
        };
        let mut step = pinv * &e;
        let norm = step.amax();
        if norm > PROJECTION_MAX_STEP_RAD {
            step *= PROJECTION_MAX_STEP_RAD / norm;
        }
        let mut candidate = q.to_vec();
        let mut k = 0;
        for (a, &f) in candidate.iter_mut().zip(free) {
            if f {
                *a += step[k];
                k += 1;
            }
        }
        let (ce, cj, cr) = restricted_error_and_jacobian(finger, basis, target, &candidate);
        if cr.partial_cmp(&residual) != Some(std::cmp::Ordering::Less) {
            break;
        }
        q.copy_from_slice(&candidate);
        (e, j, residual) = (ce, cj, cr);
    }
    residual
}

/// The posture rule for a finger with more joints than its contact has force components: among
/// the joint angles that put the contact point of `finger` (its tip point) on `target` (m, hand
/// frame; restricted to the span of `basis`, the 3 x d point basis of the restriction), the one
/// nearest to `rest` (rad) within the joint limits ([`POSTURE_RULE`]).
///
/// Method: from `rest` (clamped into the limits), alternate a projection onto the contact
/// ([`project_onto_contact`]) and a step towards `rest` within the self-motion,
/// `q <- q + Z Z^T (q_rest - q)` (Z an orthonormal basis of the null space of the free joints'
/// Jacobian), halving the step when it does not bring `q` nearer to `rest` after the projection.
/// A joint that leaves its limits is clamped there and removed from the free joints. Converged
/// when the residual is at most [`POSTURE_RESIDUAL_M`] and the self-motion component of
/// `q_rest - q` at most [`POSTURE_STATIONARITY_RAD`]: a local minimum of the distance to rest.
/// Angles are not wrapped (the distance to rest is measured on the real line).
///
/// When that descent from `rest` ends outside the limits or fails, it is run again from each
/// distinct contact configuration within the limits that Levenberg-Marquardt kept in the limits
/// reaches from a grid of seeds inside them (joint `k` at 1/4, 1/2 and 3/4 of its range; where
/// none descends within the limits, a finer grid at 0.1 to 0.9 of it), and the result nearest to
/// `rest` is taken; where every descent runs into a limit, the contact configuration nearest to
/// `rest` itself: a target reached within the limits is not refused because the descent from
/// `rest` met the limits on the far side of the self-motion.
///
/// # Errors
/// [`Infeasibility::PostureNotConverged`] when no start reaches the contact to
/// [`IK_ACCEPT_RESIDUAL_M`] or the iteration does not become stationary;
/// [`Infeasibility::Unreachable`] for a target beyond the sum of the link lengths (serial fingers).
pub fn nearest_posture(
    finger: &FingerModel,
    finger_index: usize,
    basis: &Matrix3xX<f64>,
    target: &Vector3<f64>,
    rest: &[f64],
) -> Result<IkSolution, Infeasibility> {
    let first = posture_from_rest(finger, finger_index, basis, target, rest);
    match &first {
        Ok(sol) if check_joint_limits(finger, finger_index, &sol.q).is_ok() => return first,
        Err(Infeasibility::Unreachable { .. }) => return first,
        _ => {}
    }
    let distance = |q: &[f64]| q.iter().zip(rest).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
    let mut best: Option<(f64, IkSolution)> = None;
    // A start itself, where every descent towards rest from the starts runs into a joint limit:
    // the nearest to rest of them (a contact reached within the limits is never refused).
    let mut nearest_start: Option<(f64, IkSolution)> = None;
    // The coarse grid of starts first; the finer one only where it finds nothing within the
    // limits (a 4-joint finger's basins can all lie between the coarse grid's points).
    for fractions in [&COARSE_START_FRACTIONS[..], &FINE_START_FRACTIONS[..]] {
        for start in contact_starts_within_limits(finger, target, fractions) {
            let all = vec![true; finger.dof()];
            let mut q = start;
            let residual = project_onto_contact(finger, basis, target, &mut q, &all);
            if within(residual, IK_ACCEPT_RESIDUAL_M) && check_joint_limits(finger, finger_index, &q).is_ok() {
                let d = distance(&q);
                if nearest_start.as_ref().is_none_or(|(b, _)| d < *b) {
                    nearest_start = Some((d, IkSolution { q: q.clone(), residual_m: residual }));
                }
            }
            let Ok(sol) = descend_to_rest(finger, finger_index, basis, target, rest, q, residual) else { continue };
            if check_joint_limits(finger, finger_index, &sol.q).is_err() {
                continue;
            }
            let d = distance(&sol.q);
            if best.as_ref().is_none_or(|(b, _)| d < *b) {
                best = Some((d, sol));
            }
        }
        if best.is_some() {
            break;
        }
    }
    best.or(nearest_start).map_or(first, |(_, sol)| Ok(sol))
}

/// Where in each joint's range [`contact_starts_within_limits`] seeds first: 3^n starts.
const COARSE_START_FRACTIONS: [f64; 3] = [0.5, 0.25, 0.75];
/// Its second, finer grid, tried only when the first finds no posture within the limits: 5^n
/// starts (625 for a 4-joint finger).
const FINE_START_FRACTIONS: [f64; 5] = [0.5, 0.1, 0.3, 0.7, 0.9];

/// Distinct configurations within the limits that put the fingertip on `target` (m, to
/// [`IK_ACCEPT_RESIDUAL_M`]): Levenberg-Marquardt kept in the limits from every point of the grid
/// at the `fractions` of each joint's range (of `[-pi, pi]` where a side is unlimited), in grid
/// order; results within 1e-6 rad of an earlier one are left out.
fn contact_starts_within_limits(finger: &FingerModel, target: &Vector3<f64>, fractions: &[f64]) -> Vec<Vec<f64>> {
    let ranges: Vec<(f64, f64)> = finger
        .links
        .iter()
        .map(|l| {
            let lo = if l.limits.0.is_finite() { l.limits.0 } else { -PI };
            let hi = if l.limits.1.is_finite() { l.limits.1 } else { PI };
            (lo, hi.max(lo))
        })
        .collect();
    let mut grid: Vec<Vec<f64>> = vec![Vec::new()];
    for &(lo, hi) in &ranges {
        grid = grid
            .into_iter()
            .flat_map(|g| fractions.iter().map(move |f| [g.clone(), vec![lo + f * (hi - lo)]].concat()))
            .collect();
    }
    let mut starts: Vec<Vec<f64>> = Vec::new();
    for seed in &grid {
        let sol = levenberg_marquardt_in(finger, target, seed, Keep::Limits);
        if !within(sol.residual_m, IK_ACCEPT_RESIDUAL_M) {
            continue;
        }
        let distinct = starts.iter().all(|s| s.iter().zip(&sol.q).any(|(a, b)| (a - b).abs() > 1e-6));
        if distinct {
            starts.push(sol.q);
        }
    }
    starts
}

/// The posture rule's descent from `rest` (clamped into the limits), or from the best numeric
/// solution when the projection from `rest` stalls ([`nearest_posture`]).
fn posture_from_rest(
    finger: &FingerModel,
    finger_index: usize,
    basis: &Matrix3xX<f64>,
    target: &Vector3<f64>,
    rest: &[f64],
) -> Result<IkSolution, Infeasibility> {
    let n = finger.dof();
    let clamp = |q: &mut [f64]| clamp_into_limits(finger, q);
    let mut q: Vec<f64> = (0..n).map(|k| rest.get(k).copied().unwrap_or(0.0)).collect();
    clamp(&mut q);
    let free = vec![true; n];
    let mut residual = project_onto_contact(finger, basis, target, &mut q, &free);
    if !within(residual, IK_ACCEPT_RESIDUAL_M) {
        // Far from rest the projection can stall; start from the best numeric solution instead.
        if finger.is_serial_along_x() {
            let reach: f64 = finger.links.iter().map(|l| l.length.abs()).sum();
            let distance = (target - finger.base_position).norm();
            if distance > reach + REACH_SLACK_M {
                return Err(Infeasibility::Unreachable {
                    finger: finger_index,
                    distance_m: distance,
                    min_reach_m: 0.0,
                    max_reach_m: reach,
                });
            }
        }
        let best = default_seeds(finger)
            .iter()
            .map(|s| levenberg_marquardt(finger, target, s))
            .min_by(|a, b| a.residual_m.total_cmp(&b.residual_m));
        if let Some(sol) = best {
            q = sol.q;
            clamp(&mut q);
            residual = project_onto_contact(finger, basis, target, &mut q, &free);
        }
    }
    descend_to_rest(finger, finger_index, basis, target, rest, q, residual)
}

/// From `q` (rad) on the contact to `residual` (m), the posture rule's alternation of steps
/// towards `rest` within the self-motion and projections onto the contact ([`nearest_posture`]).
fn descend_to_rest(
    finger: &FingerModel,
    finger_index: usize,
    basis: &Matrix3xX<f64>,
    target: &Vector3<f64>,
    rest: &[f64],
    mut q: Vec<f64>,
    mut residual: f64,
) -> Result<IkSolution, Infeasibility> {
    let n = finger.dof();
    let clamp = |q: &mut [f64]| clamp_into_limits(finger, q);
    let mut free = vec![true; n];
    let distance = |q: &[f64]| q.iter().zip(rest).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    // None until the first self-motion step measures it (a reported number must be finite).
    let mut stationarity = None;
    let mut alpha = 1.0;
    for _ in 0..POSTURE_MAX_ITERATIONS {
        if !within(residual, IK_ACCEPT_RESIDUAL_M) {
            break;
        }
        let (_, j, _) = restricted_error_and_jacobian(finger, basis, target, &q);
        let jf = free_columns(&j, &free);
        let Ok(z) = crate::linalg::null_space(&jf, PSEUDO_INVERSE_TOL) else { break };
        let pull: DVector<f64> = DVector::from_iterator(
            jf.ncols(),
            (0..n).filter(|&k| free[k]).map(|k| rest.get(k).copied().unwrap_or(0.0) - q[k]),
        );
        let along = z.transpose() * &pull;
        let along_norm = along.norm();
        stationarity = along_norm.is_finite().then_some(along_norm);
        if residual <= POSTURE_RESIDUAL_M && along_norm <= POSTURE_STATIONARITY_RAD {
            return Ok(IkSolution { q, residual_m: residual });
        }
        let step = &z * along;
        let before = distance(&q);
        let mut accepted = false;
        while alpha > 1e-6 {
            let mut candidate = q.clone();
            let mut k = 0;
            for (a, &f) in candidate.iter_mut().zip(&free) {
                if f {
                    *a += alpha * step[k];
                    k += 1;
                }
            }
            let r = project_onto_contact(finger, basis, target, &mut candidate, &free);
            // A joint that left its limits is clamped and fixed (the active set grows).
            let outside: Vec<usize> = (0..n)
                .filter(|&k| free[k] && !(finger.links[k].limits.0..=finger.links[k].limits.1).contains(&candidate[k]))
                .collect();
            if !outside.is_empty() {
                clamp(&mut candidate);
                for k in outside {
                    free[k] = false;
                }
                if free.iter().filter(|f| **f).count() < basis.ncols() {
                    let (joint, angle) = (0..n).map(|k| (k, candidate[k])).find(|&(k, _)| !free[k]).unwrap_or((0, 0.0));
                    let l = &finger.links[joint];
                    return Err(Infeasibility::JointLimit {
                        finger: finger_index,
                        joint,
                        angle_rad: angle,
                        lower_rad: l.limits.0,
                        upper_rad: l.limits.1,
                    });
                }
                let r = project_onto_contact(finger, basis, target, &mut candidate, &free);
                q = candidate;
                residual = r;
                accepted = true;
                break;
            }
            // Near the optimum the change of the distance is below its rounding: small steps are
            // taken as they come (the iteration then converges like a fixed point).
            let small = alpha * step.amax() <= 1e-6;
            if r <= IK_ACCEPT_RESIDUAL_M && (small || distance(&candidate) <= before) {
                q = candidate;
                residual = r;
                accepted = true;
                alpha = (alpha * 2.0).min(1.0);
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    // Where the distance to rest is nearly flat along the self-motion the alternation above
    // converges only linearly, with a rate near 1: Newton's method on the optimality conditions
    // finishes from where it stopped.
    if within(residual, IK_ACCEPT_RESIDUAL_M)
        && let Some(sol) = newton_to_stationary(finger, basis, target, rest, q, &free)
    {
        return Ok(sol);
    }
    Err(Infeasibility::PostureNotConverged {
        finger: finger_index,
        residual_m: residual,
        stationarity_rad: stationarity,
    })
}

/// Newton iterations of [`newton_to_stationary`].
const NEWTON_MAX_ITERATIONS: usize = 30;
/// Joint step of the finite differences of `J^T lambda` in [`newton_to_stationary`], rad.
const NEWTON_HESSIAN_STEP_RAD: f64 = 1e-6;

/// Newton's method on the first-order conditions of `min |q - q_rest|^2 / 2` subject to the
/// contact, over the free joints: `(q - q_rest) + J^T lambda = 0` with `lambda` the least-squares
/// multipliers, and `basis^T (tip(q) - target) = 0`. The Hessian of `lambda^T tip` is taken by
/// central differences of `J^T lambda`; after each step `q` is projected back onto the contact.
/// `Some` when it ends within the free joints' limits on the contact to [`POSTURE_RESIDUAL_M`],
/// stationary to [`POSTURE_STATIONARITY_RAD`].
fn newton_to_stationary(
    finger: &FingerModel,
    basis: &Matrix3xX<f64>,
    target: &Vector3<f64>,
    rest: &[f64],
    mut q: Vec<f64>,
    free: &[bool],
) -> Option<IkSolution> {
    let n = finger.dof();
    let cols: Vec<usize> = (0..n).filter(|&k| free[k]).collect();
    let (m, d) = (cols.len(), basis.ncols());
    let rest_of = |k: usize| rest.get(k).copied().unwrap_or(0.0);
    for _ in 0..NEWTON_MAX_ITERATIONS {
        let (e, j, residual) = restricted_error_and_jacobian(finger, basis, target, &q);
        let jf = free_columns(&j, free);
        let offset = DVector::from_iterator(m, cols.iter().map(|&k| q[k] - rest_of(k)));
        let z = crate::linalg::null_space(&jf, PSEUDO_INVERSE_TOL).ok()?;
        let stationarity = (z.transpose() * &offset).norm();
        if residual <= POSTURE_RESIDUAL_M && stationarity <= POSTURE_STATIONARITY_RAD {
            let inside = cols.iter().all(|&k| (finger.links[k].limits.0..=finger.links[k].limits.1).contains(&q[k]));
            return inside.then_some(IkSolution { q, residual_m: residual });
        }
        let pinv = crate::linalg::pseudo_inverse(&jf.transpose(), PSEUDO_INVERSE_TOL).ok()?;
        let lambda = -(pinv * &offset);
        let gradient_of = |qq: &[f64]| -> DVector<f64> {
            let (_, jj, _) = restricted_error_and_jacobian(finger, basis, target, qq);
            free_columns(&jj, free).transpose() * &lambda
        };
        let mut kkt = DMatrix::zeros(m + d, m + d);
        for (c, &k) in cols.iter().enumerate() {
            let (mut plus, mut minus) = (q.clone(), q.clone());
            plus[k] += NEWTON_HESSIAN_STEP_RAD;
            minus[k] -= NEWTON_HESSIAN_STEP_RAD;
            let column = (gradient_of(&plus) - gradient_of(&minus)) / (2.0 * NEWTON_HESSIAN_STEP_RAD);
            for r in 0..m {
                kkt[(r, c)] = column[r];
            }
            kkt[(c, c)] += 1.0;
        }
        for r in 0..m {
            for c in r + 1..m {
                let s = 0.5 * (kkt[(r, c)] + kkt[(c, r)]);
                kkt[(r, c)] = s;
                kkt[(c, r)] = s;
            }
        }
        kkt.view_mut((0, m), (m, d)).copy_from(&jf.transpose());
        kkt.view_mut((m, 0), (d, m)).copy_from(&jf);
        let mut rhs = DVector::zeros(m + d);
        rhs.rows_mut(0, m).copy_from(&-(&offset + jf.transpose() * &lambda));
        rhs.rows_mut(m, d).copy_from(&e);
        let step = kkt.lu().solve(&rhs)?;
        if !step.iter().all(|x| x.is_finite()) {
            return None;
        }
        for (c, &k) in cols.iter().enumerate() {
            q[k] += step[c].clamp(-PROJECTION_MAX_STEP_RAD, PROJECTION_MAX_STEP_RAD);
        }
        let r = project_onto_contact(finger, basis, target, &mut q, free);
        if !within(r, IK_ACCEPT_RESIDUAL_M) {
            return None;
        }
    }
    None
}

/// Checks every joint angle `q` (rad, dim dof) against its limits.
///
/// # Errors
/// [`Infeasibility::JointLimit`] for the first joint outside `[lower, upper]` (NaN angles too).
pub fn check_joint_limits(finger: &FingerModel, finger_index: usize, q: &[f64]) -> Result<(), Infeasibility> {
    for (joint, (link, &angle)) in finger.links.iter().zip(q).enumerate() {
        let (lower, upper) = link.limits;
        if !(lower..=upper).contains(&angle) {
            return Err(Infeasibility::JointLimit {
                finger: finger_index,
                joint,
                angle_rad: angle,
                lower_rad: lower,
                upper_rad: upper,
            });
        }
    }
    Ok(())
}

/// `sigma_min / sigma_max` of the fingertip Jacobian at `q` (rad): 1 is isotropic, 0 singular
/// (also for a non-finite Jacobian). For a planar finger the 3 x 2 Jacobian has two singular
/// values, both in the plane.
pub fn jacobian_conditioning(finger: &FingerModel, q: &[f64]) -> f64 {
    let jac = tip_jacobian(finger, &forward_kinematics(finger, q));
    crate::linalg::inverse_condition(&jac).unwrap_or(0.0)
}

/// Checks that the fingertip Jacobian at `q` (rad) is well conditioned.
///
/// # Errors
/// [`Infeasibility::SingularJacobian`] when [`jacobian_conditioning`] is below `min_ratio`.
pub fn check_conditioning(
    finger: &FingerModel,
    finger_index: usize,
    q: &[f64],
    min_ratio: f64,
) -> Result<(), Infeasibility> {
    let ratio = jacobian_conditioning(finger, q);
    if ratio < min_ratio || ratio.is_nan() {
        Err(Infeasibility::SingularJacobian { finger: finger_index, ratio })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::{axis_angle, from_rpy};
    use crate::testing::{random_configuration, random_planar_finger, random_rotation, random_spatial_finger};
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

    fn angle_distance(a: f64, b: f64) -> f64 {
        wrap_angle(a - b).abs()
    }

    fn assert_angles(q: &[f64], expected: &[f64], tol: f64) {
        for (a, b) in q.iter().zip(expected) {
            assert!(angle_distance(*a, *b) < tol, "{q:?} vs {expected:?}");
            assert!(*a > -PI && *a <= PI);
        }
    }

    fn with_elbow(finger: &FingerModel, elbow: ElbowBranch) -> FingerModel {
        FingerModel { elbow, ..finger.clone() }
    }

    fn planar_variants(rng: &mut ChaCha8Rng) -> Vec<FingerModel> {
        let base = random_planar_finger(rng);
        // The same finger in a tilted plane, and with other (still parallel) axis choices.
        let tilted = FingerModel { base_rotation: random_rotation(rng), ..base.clone() };
        let mut flipped = tilted.clone();
        flipped.links[1].joint_axis = -Vector3::z();
        let mut about_y = tilted.clone();
        about_y.links[0].joint_axis = Vector3::y();
        about_y.links[1].joint_axis = Vector3::y();
        let mut oblique = tilted.clone();
        let a = Vector3::new(0.0, 0.6, -0.8);
        oblique.links[0].joint_axis = a;
        oblique.links[1].joint_axis = a;
        vec![base, tilted, flipped, about_y, oblique]
    }

    #[test]
    fn wrap_angle_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_angle(0.3) - 0.3).abs() < 1e-16);
    }

    #[test]
    fn planar_ik_inverts_fk_on_both_branches() {
        for seed in 0..10 {
            let mut rng = ChaCha8Rng::seed_from_u64(300 + seed);
            for finger in planar_variants(&mut rng) {
                assert!(planar_normal(&finger).is_some());
                for elbow in [ElbowBranch::Positive, ElbowBranch::Negative] {
                    let f = with_elbow(&finger, elbow);
                    let q = random_configuration(&mut rng, &f);
                    let target = forward_kinematics(&f, &q).tip;
                    let sol = inverse_kinematics(&f, 0, &target, None).expect("reachable");
                    assert_angles(&sol.q, &q, 1e-9);
                    let tip = forward_kinematics(&f, &sol.q).tip;
                    assert!((tip - target).norm() < 1e-14, "seed {seed}");
                    assert!(sol.residual_m < 1e-14);
                }
            }
        }
    }

    #[test]
    fn planar_ik_hits_random_targets_in_the_plane() {
        for seed in 0..10 {
            let mut rng = ChaCha8Rng::seed_from_u64(400 + seed);
            for finger in planar_variants(&mut rng) {
                let (l0, l1) = (finger.links[0].length, finger.links[1].length);
                let (normal, _) = planar_normal(&finger).expect("planar");
                let u = finger.base_rotation * Vector3::x();
                let r = rng.random_range((l0 - l1).abs() + 1e-4..l0 + l1 - 1e-4);
                let phi = rng.random_range(-PI..PI);
                let target = finger.base_position + axis_angle(&normal, phi) * u * r;
                for elbow in [ElbowBranch::Positive, ElbowBranch::Negative] {
                    let f = with_elbow(&finger, elbow);
                    let sol = inverse_kinematics(&f, 0, &target, None).expect("reachable");
                    let tip = forward_kinematics(&f, &sol.q).tip;
                    assert!((tip - target).norm() < 1e-14);
                    match elbow {
                        ElbowBranch::Positive => assert!(sol.q[1] >= 0.0),
                        ElbowBranch::Negative => assert!(sol.q[1] <= 0.0),
                        ElbowBranch::Auto => unreachable!("the test takes both branches"),
                    }
                }
            }
        }
    }

    #[test]
    fn planar_ik_reports_unreachable_and_off_plane() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for finger in planar_variants(&mut rng) {
            let (l0, l1) = (finger.links[0].length, finger.links[1].length);
            let (normal, _) = planar_normal(&finger).expect("planar");
            let u = finger.base_rotation * Vector3::x();
            let far = finger.base_position + u * (l0 + l1 + 1e-6);
            match inverse_kinematics(&finger, 2, &far, None) {
                Err(Infeasibility::Unreachable { finger: 2, distance_m, min_reach_m, max_reach_m }) => {
                    assert!((distance_m - (l0 + l1 + 1e-6)).abs() < 1e-12);
                    assert!((min_reach_m - (l0 - l1).abs()).abs() < 1e-15);
                    assert!((max_reach_m - (l0 + l1)).abs() < 1e-15);
                }
                other => panic!("expected Unreachable, got {other:?}"),
            }
            let near = finger.base_position + u * 0.5 * ((l0 - l1).abs());
            assert!(matches!(inverse_kinematics(&finger, 2, &near, None), Err(Infeasibility::Unreachable { .. })));
            let reachable = finger.base_position + u * 0.5 * (l0 + l1 + (l0 - l1).abs());
            let off = reachable + normal * 1e-6;
            match inverse_kinematics(&finger, 1, &off, None) {
                Err(Infeasibility::OffPlane { finger: 1, offset_m }) => assert!((offset_m - 1e-6).abs() < 1e-12),
                other => panic!("expected OffPlane, got {other:?}"),
            }
            // Within the tolerance the target is accepted.
            assert!(inverse_kinematics(&finger, 1, &(reachable + normal * 1e-10), None).is_ok());
        }
    }

    #[test]
    fn planar_ik_at_full_stretch() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let finger = random_planar_finger(&mut rng);
        let target = forward_kinematics(&finger, &[0.4, 0.0]).tip;
        let sol = inverse_kinematics(&finger, 0, &target, None).expect("reachable");
        assert!((forward_kinematics(&finger, &sol.q).tip - target).norm() < 1e-9);
    }

    #[test]
    fn numeric_ik_agrees_with_closed_form_on_planar_fingers() {
        for seed in 0..6 {
            let mut rng = ChaCha8Rng::seed_from_u64(500 + seed);
            for finger in planar_variants(&mut rng) {
                let q = random_configuration(&mut rng, &finger);
                let target = forward_kinematics(&finger, &q).tip;
                let sol = numeric_ik(&finger, 0, &target, None).expect("converges");
                assert!(sol.residual_m <= IK_TARGET_RESIDUAL_M);
                // Two links have only the two elbow postures, and the branch is enforced.
                assert_angles(&sol.q, &q, 1e-8);
            }
        }
    }

    #[test]
    fn spatial_ik_inverts_fk_on_both_branches() {
        for seed in 0..10 {
            let mut rng = ChaCha8Rng::seed_from_u64(600 + seed);
            let finger = random_spatial_finger(&mut rng);
            for elbow in [ElbowBranch::Positive, ElbowBranch::Negative] {
                let f = with_elbow(&finger, elbow);
                let q = random_configuration(&mut rng, &f);
                let target = forward_kinematics(&f, &q).tip;
                // Abduction by q0 + pi with flexion mirrored reaches the same point, so the
                // angles are only unique near a seed.
                let seed_q: Vec<f64> = q.iter().map(|a| a + rng.random_range(-0.1..0.1)).collect();
                let sol = inverse_kinematics(&f, 0, &target, Some(&seed_q)).expect("converges");
                assert!(sol.residual_m <= IK_TARGET_RESIDUAL_M, "seed {seed}");
                assert_angles(&sol.q, &q, 1e-8);
                let tip = forward_kinematics(&f, &sol.q).tip;
                assert!((tip - target).norm() <= IK_TARGET_RESIDUAL_M);
            }
        }
    }

    #[test]
    fn spatial_ik_from_default_seeds_hits_target_on_branch() {
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(700 + seed);
            let finger = random_spatial_finger(&mut rng);
            for elbow in [ElbowBranch::Positive, ElbowBranch::Negative] {
                let f = with_elbow(&finger, elbow);
                let q = random_configuration(&mut rng, &f);
                let target = forward_kinematics(&f, &q).tip;
                let sol = inverse_kinematics(&f, 0, &target, None).expect("converges");
                let tip = forward_kinematics(&f, &sol.q).tip;
                assert!((tip - target).norm() <= IK_TARGET_RESIDUAL_M, "seed {seed}");
                match elbow {
                    ElbowBranch::Positive => assert!(sol.q[2] >= 0.0),
                    ElbowBranch::Negative => assert!(sol.q[2] <= 0.0),
                    ElbowBranch::Auto => unreachable!("the test takes both branches"),
                }
            }
        }
    }

    #[test]
    fn spatial_ik_reports_unreachable() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let finger = random_spatial_finger(&mut rng);
        let reach: f64 = finger.links.iter().map(|l| l.length).sum();
        let dir = from_rpy(&Vector3::new(0.3, 0.2, 0.1)) * Vector3::x();
        let target = finger.base_position + dir * (reach * 1.01);
        match inverse_kinematics(&finger, 4, &target, None) {
            Err(Infeasibility::Unreachable { finger: 4, max_reach_m, .. }) => {
                assert!((max_reach_m - reach).abs() < 1e-15)
            }
            other => panic!("expected Unreachable, got {other:?}"),
        }
    }

    #[test]
    fn spatial_ik_reports_non_convergence_inside_the_reach_ball() {
        // Inside the sum of lengths but closer than the flexion chain can fold: no solution.
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let mut finger = random_spatial_finger(&mut rng);
        finger.links[1].length = 0.08;
        finger.links[2].length = 0.02;
        let target = finger.base_position + finger.base_rotation * Vector3::new(0.0, 0.0, 0.001);
        match inverse_kinematics(&finger, 3, &target, None) {
            Err(Infeasibility::IkNotConverged { finger: 3, residual_m }) => assert!(residual_m > IK_ACCEPT_RESIDUAL_M),
            other => panic!("expected IkNotConverged, got {other:?}"),
        }
    }

    #[test]
    fn joint_limits_are_checked() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut finger = random_spatial_finger(&mut rng);
        finger.links[1].limits = (-0.5, 1.0);
        assert!(check_joint_limits(&finger, 0, &[0.0, 1.0, 0.2]).is_ok());
        match check_joint_limits(&finger, 6, &[0.0, 1.2, 0.2]) {
            Err(Infeasibility::JointLimit { finger: 6, joint: 1, angle_rad, lower_rad, upper_rad }) => {
                assert_eq!((angle_rad, lower_rad, upper_rad), (1.2, -0.5, 1.0));
            }
            other => panic!("expected JointLimit, got {other:?}"),
        }
        assert!(check_joint_limits(&finger, 0, &[0.0, f64::NAN, 0.2]).is_err());
    }

    #[test]
    fn conditioning_detects_a_stretched_finger() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let finger = random_planar_finger(&mut rng);
        assert!(jacobian_conditioning(&finger, &[0.3, 0.0]) < 1e-12);
        assert!(matches!(
            check_conditioning(&finger, 0, &[0.3, 0.0], 1e-3),
            Err(Infeasibility::SingularJacobian { finger: 0, .. })
        ));
        assert!(check_conditioning(&finger, 0, &[0.3, 1.5], 1e-3).is_ok());
    }
}
