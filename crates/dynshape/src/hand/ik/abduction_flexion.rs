//! Closed-form inverse kinematics of the abduction + planar two-link finger.
//!
//! A 3-joint finger whose last two joint axes are parallel (two flexion joints) and whose first
//! axis is not parallel to them (abduction: perpendicular on the TriFinger and the paper's
//! spatial finger, but any angle works) reaches a target in at most four ways: two abduction
//! angles put the target in the plane the flexion joints sweep, and in that plane two elbow
//! postures reach it. The structure is read from the finger's joint axes and origins at zero
//! joint angles, so it covers URDF fingers (joint origins, tip offsets) and the paper's links alike.
//!
//! Product-of-exponentials form at `q = 0` (hand frame): joint `j` turns about the line through
//! `o_j` with direction `a_j`, and the tip is `tip(q) = E0(q0) E1(q1) E2(q2) p`, with
//! `Ej(t) x = o_j + Rot(a_j, t) (x - o_j)` and `p` the tip at `q = 0`. Rotations about the flexion
//! axis `n = a1` (and about `a2 = +-n`) leave the component along `n` unchanged, so
//! `tip(q) = target` splits into
//! - the abduction equation `(Rot(a0, q0) n) . (target - o0) = n . (p - o0)`, of the form
//!   `A cos q0 + B sin q0 = C`;
//! - for each root `q0`, the planar two-link problem for `y = E0(-q0) target` in the plane normal
//!   to `n`: `o1 + Rot(n, q1) (u + Rot(a2, q2) w) = y` across the plane, with `u` the in-plane
//!   vector from axis 1 to axis 2 and `w` the one from axis 2 to the tip.

use nalgebra::Vector3;

use crate::hand::FingerModel;
use crate::hand::kinematics::forward_kinematics;
use crate::rotation::axis_angle;

/// The flexion axes count as parallel when the sine of their angle is at most this. Looser than
/// the planar finger's tolerance: a URDF's axes pass through rotations of its `rpy` origins and
/// carry rounding of about 1e-16, and the Levenberg-Marquardt polish absorbs what a sine of
/// 1e-9 leaves (a residual of about 1e-10 m at finger scale).
const PARALLEL_SINE: f64 = 1e-9;
/// The abduction axis must be at least this far (sine of the angle) from the flexion axis: when
/// they are parallel all three joints move in one plane and the target fixes no abduction angle.
const ABDUCTION_MIN_SINE: f64 = 1e-6;
/// Shortest in-plane link (axis 1 to axis 2, axis 2 to the tip) of the two-link problem, m.
const MIN_PLANAR_LINK_M: f64 = 1e-9;
/// Slack on the closed form's solvability bounds (the cosines of the two equations), relative:
/// targets exactly at full stretch or on the abduction equation's boundary stay solvable.
const BOUND_SLACK: f64 = 1e-12;

/// The constant geometry of an abduction + planar two-link finger at zero joint angles (hand
/// frame). See the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct AbductionFlexion {
    /// Unit abduction axis `a0` and a point on it `o0` (m).
    abduction_axis: Vector3<f64>,
    abduction_origin: Vector3<f64>,
    /// Unit flexion axis `n = a1` and a point on it `o1` (m).
    flexion_axis: Vector3<f64>,
    flexion_origin: Vector3<f64>,
    /// `+1` when joint 2 turns about `n`, `-1` when about `-n`.
    second_flexion_sign: f64,
    /// In-plane vector from axis 1 to axis 2 (m, normal to `n`) and its length `l1`.
    upper: Vector3<f64>,
    upper_length: f64,
    /// In-plane vector from axis 2 to the tip (m, normal to `n`) and its length `l2`.
    lower: Vector3<f64>,
    lower_length: f64,
    /// Angle from `upper` to `lower` about `n` at `q = 0`, rad.
    elbow_offset: f64,
    /// `n . (p - o0)`: the right-hand side of the abduction equation, m.
    height: f64,
}

/// The component of `v` normal to the unit vector `n`.
fn across(v: &Vector3<f64>, n: &Vector3<f64>) -> Vector3<f64> {
    v - n * n.dot(v)
}

/// Signed angle from `a` to `b` about the unit vector `n` (both normal to `n`), rad.
fn angle_about(a: &Vector3<f64>, b: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
    n.dot(&a.cross(b)).atan2(a.dot(b))
}

impl AbductionFlexion {
    /// The structure of `finger`, or `None` when it is not an abduction + planar two-link chain
    /// (not 3 joints, flexion axes not parallel, abduction axis parallel to them, or a planar
    /// link shorter than [`MIN_PLANAR_LINK_M`]).
    pub(super) fn of(finger: &FingerModel) -> Option<Self> {
        if finger.dof() != 3 {
            return None;
        }
        let kin = forward_kinematics(finger, &[0.0; 3]);
        let (a0, a1, a2) = (kin.joint_axes[0], kin.joint_axes[1], kin.joint_axes[2]);
        // forward_kinematics returns unit axes, or zero for a zero axis.
        if [a0, a1, a2].iter().any(|a| (a.norm() - 1.0).abs() > 1e-12) {
            return None;
        }
        let (o0, o1, o2, p) = (kin.joint_origins[0], kin.joint_origins[1], kin.joint_origins[2], kin.tip);
        if a1.cross(&a2).norm() > PARALLEL_SINE || a0.cross(&a1).norm() < ABDUCTION_MIN_SINE {
            return None;
        }
        let n = a1;
        let upper = across(&(o2 - o1), &n);
        let lower = across(&(p - o2), &n);
        let (upper_length, lower_length) = (upper.norm(), lower.norm());
        if !(upper_length >= MIN_PLANAR_LINK_M && lower_length >= MIN_PLANAR_LINK_M) {
            return None;
        }
        Some(AbductionFlexion {
            abduction_axis: a0,
            abduction_origin: o0,
            flexion_axis: n,
            flexion_origin: o1,
            second_flexion_sign: a1.dot(&a2).signum(),
            elbow_offset: angle_about(&upper, &lower, &n),
            upper,
            upper_length,
            lower,
            lower_length,
            height: n.dot(&(p - o0)),
        })
    }

    /// Every joint-angle solution (rad, each wrapped to `(-pi, pi]`) that puts the tip on
    /// `target` (m, hand frame): up to two abduction roots times two elbow postures, in that
    /// order (abduction root `phi + delta` first, then the elbow with the larger relative angle).
    /// Empty when the target is out of the chain's reach.
    pub(super) fn solutions(&self, target: &Vector3<f64>) -> Vec<[f64; 3]> {
        let (a0, n) = (&self.abduction_axis, &self.flexion_axis);
        let d = target - self.abduction_origin;
        let (an, ad) = (a0.dot(n), a0.dot(&d));
        // (Rot(a0, q0) n) . d = an ad + cos q0 (n . d - an ad) + sin q0 ((a0 x n) . d).
        let a = n.dot(&d) - an * ad;
        let b = a0.cross(n).dot(&d);
        let c = self.height - an * ad;
        let rho = a.hypot(b);
        if rho.is_nan() || rho <= 0.0 {
            // The target on the abduction axis (every q0 alike) or not finite.
            return Vec::new();
        }
        let ratio = c / rho;
        if ratio.abs() > 1.0 + BOUND_SLACK {
            return Vec::new();
        }
        let phi = b.atan2(a);
        let delta = ratio.clamp(-1.0, 1.0).acos();
        let roots: &[f64] = if delta == 0.0 { &[phi] } else { &[phi + delta, phi - delta] };
        let (l1, l2) = (self.upper_length, self.lower_length);
        let mut out = Vec::with_capacity(4);
        for &q0 in roots {
            let y = self.abduction_origin + axis_angle(a0, -q0) * d;
            let e = across(&(y - self.flexion_origin), n);
            let r = e.norm();
            let cos_rel = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
            if cos_rel.is_nan() || cos_rel.abs() > 1.0 + BOUND_SLACK {
                continue;
            }
            let rel = cos_rel.clamp(-1.0, 1.0).acos();
            let elbows: &[f64] = if rel == 0.0 { &[0.0] } else { &[rel, -rel] };
            for &beta in elbows {
                // Joint 2 turns `lower` by s q2 about n: the angle from `upper` becomes
                // elbow_offset + s q2 = beta.
                let turn = beta - self.elbow_offset;
                let q2 = self.second_flexion_sign * turn;
                let v = self.upper + axis_angle(n, turn) * self.lower;
                let q1 = angle_about(&v, &e, n);
                out.push([super::wrap_angle(q0), super::wrap_angle(q1), super::wrap_angle(q2)]);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::ik::exhaustive_tests::random_urdf_abduction_flexion;
    use crate::hand::ik::wrap_angle;
    use crate::hand::kinematics::tip_jacobian;
    use crate::testing::{random_configuration, random_spatial_finger};
    use nalgebra::{Matrix3, Matrix3xX};
    use rand::{SeedableRng, rngs::ChaCha8Rng};
    use std::f64::consts::PI;

    /// The paper's spatial fingers, URDF-like random ones and the TriFinger's.
    fn fingers(rng: &mut ChaCha8Rng) -> Vec<FingerModel> {
        let mut out = vec![random_spatial_finger(rng), random_urdf_abduction_flexion(rng)];
        let loaded = crate::scenario::load("trifinger_peg", &[]).unwrap();
        out.extend(crate::scenario::build(&loaded.scenario).unwrap().model.hand.fingers);
        out
    }

    fn angles_close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| wrap_angle(x - y).abs() < tol)
    }

    #[test]
    fn every_solution_reaches_the_target_and_the_drawn_angles_are_among_them() {
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(9400 + seed);
            for finger in fingers(&mut rng) {
                let chain = AbductionFlexion::of(&finger).expect("abduction + flexion");
                let q = random_configuration(&mut rng, &finger);
                let target = forward_kinematics(&finger, &q).tip;
                let solutions = chain.solutions(&target);
                assert!(!solutions.is_empty() && solutions.len() <= 4);
                for s in &solutions {
                    let tip = forward_kinematics(&finger, s).tip;
                    assert!((tip - target).norm() < 1e-12, "seed {seed}: {s:?} misses by {:e}", (tip - target).norm());
                    assert!(s.iter().all(|a| *a > -PI && *a <= PI));
                }
                assert!(solutions.iter().any(|s| angles_close(s, &q, 1e-8)), "seed {seed}: {q:?} not in {solutions:?}");
                // Generic targets have the two abduction roots and two elbows each, all distinct.
                if solutions.len() == 4 {
                    for (i, a) in solutions.iter().enumerate() {
                        for b in &solutions[..i] {
                            assert!(!angles_close(a, b, 1e-6), "seed {seed}: {a:?} twice");
                        }
                    }
                }
            }
        }
    }

    /// The closed form against a brute-force search: Levenberg-Marquardt from a 5 x 5 x 5 grid of
    /// seeds over the whole torus of joint angles, on both elbow branches, collects the distinct
    /// solutions (residual below 1e-10 m); the closed form must list exactly those.
    #[test]
    fn the_solutions_are_those_an_exhaustive_search_finds() {
        use crate::hand::ElbowBranch;
        let grid: Vec<f64> = (0..5).map(|k| -PI + (k as f64 + 0.5) * 2.0 * PI / 5.0).collect();
        for seed in 0..4 {
            let mut rng = ChaCha8Rng::seed_from_u64(9800 + seed);
            for finger in fingers(&mut rng) {
                let chain = AbductionFlexion::of(&finger).unwrap();
                let q = random_configuration(&mut rng, &finger);
                let target = forward_kinematics(&finger, &q).tip;
                let closed = chain.solutions(&target);
                let mut found: Vec<Vec<f64>> = Vec::new();
                for elbow in [ElbowBranch::Positive, ElbowBranch::Negative] {
                    let branch = FingerModel { elbow, ..finger.clone() };
                    for a in &grid {
                        for b in &grid {
                            for c in &grid {
                                let sol = super::super::levenberg_marquardt(&branch, &target, &[*a, *b, *c]);
                                if sol.residual_m < 1e-10 && !found.iter().any(|f| angles_close(f, &sol.q, 1e-6)) {
                                    found.push(sol.q);
                                }
                            }
                        }
                    }
                }
                for f in &found {
                    assert!(closed.iter().any(|c| angles_close(c, f, 1e-6)), "seed {seed}: {f:?} not in {closed:?}");
                }
                for c in &closed {
                    assert!(found.iter().any(|f| angles_close(c, f, 1e-6)), "seed {seed}: search missed {c:?}");
                }
            }
        }
    }

    /// Central differences of the fingertip, m/rad.
    fn numeric_jacobian(finger: &FingerModel, q: &[f64]) -> Matrix3xX<f64> {
        let h = 1e-6;
        let mut jac = Matrix3xX::zeros(q.len());
        for k in 0..q.len() {
            let (mut plus, mut minus) = (q.to_vec(), q.to_vec());
            plus[k] += h;
            minus[k] -= h;
            let d = (forward_kinematics(finger, &plus).tip - forward_kinematics(finger, &minus).tip) / (2.0 * h);
            jac.set_column(k, &d);
        }
        jac
    }

    #[test]
    fn the_jacobian_at_the_solutions_matches_finite_differences_and_inverts_them() {
        for seed in 0..10 {
            let mut rng = ChaCha8Rng::seed_from_u64(9500 + seed);
            for finger in fingers(&mut rng) {
                let chain = AbductionFlexion::of(&finger).unwrap();
                let q = random_configuration(&mut rng, &finger);
                let target = forward_kinematics(&finger, &q).tip;
                let sol = chain.solutions(&target).into_iter().find(|s| angles_close(s, &q, 1e-8)).unwrap();
                let jac = tip_jacobian(&finger, &forward_kinematics(&finger, &sol));
                let scale = jac.amax();
                assert!((&jac - numeric_jacobian(&finger, &sol)).amax() < 1e-8 * scale, "seed {seed}");
                // The closed form is differentiable along the target: d q / d target = J^-1.
                let j3 = Matrix3::from_column_slice(jac.as_slice());
                let inverse = j3.try_inverse().unwrap();
                let h = 1e-7;
                for k in 0..3 {
                    let mut dx = Vector3::zeros();
                    dx[k] = h;
                    let near = |t: Vector3<f64>| {
                        chain
                            .solutions(&t)
                            .into_iter()
                            .find(|s| angles_close(s, &sol, 1e-3))
                            .expect("same solution nearby")
                    };
                    let (plus, minus) = (near(target + dx), near(target - dx));
                    let dq: Vec<f64> = plus.iter().zip(&minus).map(|(a, b)| wrap_angle(a - b) / (2.0 * h)).collect();
                    let expected = inverse.column(k);
                    for (a, b) in dq.iter().zip(expected.iter()) {
                        assert!((a - b).abs() < 1e-5 * inverse.amax(), "seed {seed}: {dq:?} vs {expected}");
                    }
                }
            }
        }
    }

    #[test]
    fn other_structures_are_not_taken_for_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(9600);
        let mut finger = random_spatial_finger(&mut rng);
        // Abduction parallel to the flexion: every joint in one plane.
        finger.links[0].joint_axis = Vector3::y();
        assert!(AbductionFlexion::of(&finger).is_none());
        // Flexion axes 1e-6 rad apart.
        let mut skew = random_spatial_finger(&mut rng);
        skew.links[2].joint_axis = Vector3::new(0.0, 1.0, 1e-6).normalize();
        assert!(AbductionFlexion::of(&skew).is_none());
        // Two joints, four joints, and a last link of zero length (the tip on the last axis).
        let mut short = random_spatial_finger(&mut rng);
        short.links.truncate(2);
        assert!(AbductionFlexion::of(&short).is_none());
        assert!(AbductionFlexion::of(&crate::testing::random_urdf_finger(&mut rng)).is_none());
        let mut stub = random_spatial_finger(&mut rng);
        stub.links[2].length = 0.0;
        assert!(AbductionFlexion::of(&stub).is_none());
    }

    #[test]
    fn targets_out_of_reach_have_no_solution() {
        let mut rng = ChaCha8Rng::seed_from_u64(9700);
        let finger = random_spatial_finger(&mut rng);
        let chain = AbductionFlexion::of(&finger).unwrap();
        let reach: f64 = finger.links.iter().map(|l| l.length).sum();
        let far = finger.base_position + finger.base_rotation * Vector3::new(1.5 * reach, 0.0, 0.0);
        assert!(chain.solutions(&far).is_empty());
        assert!(chain.solutions(&Vector3::new(f64::NAN, 0.0, 0.0)).is_empty());
    }
}
