//! The solvers against the truth by construction: joint angles drawn within the limits and on the
//! elbow branch put the fingertip on a target, so a solution within the limits on the branch
//! exists, and the solver the analysis and the planner call must return one. Seeded, on every
//! built-in hand's fingers and on random chains of each structure the solvers tell apart.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, RngExt, SeedableRng, rngs::ChaCha8Rng};

use super::*;
use crate::hand::LinkModel;
use crate::space::Restriction;
use crate::testing::{random_link, random_rotation, random_spatial_finger};

/// Draws per finger.
const DRAWS: usize = 300;
/// Targets at a configuration this close to singular are left out (the planner refuses them).
const MIN_CONDITIONING: f64 = 0.02;

/// Joint angles uniform within the limits (clipped to `[-pi, pi]`), the last joint on the
/// elbow branch; `None` when the branch and the last joint's limits do not meet.
fn draw_within_limits(rng: &mut impl Rng, finger: &FingerModel) -> Option<Vec<f64>> {
    let n = finger.dof();
    let mut q = Vec::with_capacity(n);
    for (j, l) in finger.links.iter().enumerate() {
        let (mut lo, mut hi) = (l.limits.0.max(-PI), l.limits.1.min(PI));
        if j + 1 == n {
            match finger.elbow {
                ElbowBranch::Positive => lo = lo.max(0.0),
                ElbowBranch::Negative => hi = hi.min(0.0),
                ElbowBranch::Auto => {}
            }
        }
        if lo >= hi {
            return None;
        }
        q.push(rng.random_range(lo..hi));
    }
    Some(q)
}

/// Which solver a finger goes through, as the analysis and the planner call it.
fn solve(finger: &FingerModel, r: &Restriction, target: &Vector3<f64>) -> Result<IkSolution, Infeasibility> {
    if finger.dof() == r.point_dim() {
        inverse_kinematics(finger, 0, target, None)
    } else {
        nearest_posture(finger, 0, &r.point_basis, target, &rest_posture(finger, None))
    }
}

/// For `DRAWS` targets reached within the limits on the branch, how many the solver returns a
/// solution for that is within the limits, on the branch (square fingers) and on the target;
/// and how many targets were drawn.
fn found_within_limits(rng: &mut impl Rng, finger: &FingerModel, r: &Restriction) -> (usize, usize) {
    let (mut found, mut drawn) = (0, 0);
    let mut attempts = 0;
    while drawn < DRAWS && attempts < 100 * DRAWS {
        attempts += 1;
        let Some(q) = draw_within_limits(rng, finger) else { break };
        let kin = forward_kinematics(finger, &q);
        let jac = r.point_basis.transpose() * tip_jacobian(finger, &kin);
        if crate::linalg::inverse_condition(&jac).unwrap_or(0.0) < MIN_CONDITIONING {
            continue;
        }
        drawn += 1;
        let Ok(sol) = solve(finger, r, &kin.tip) else { continue };
        let tip = forward_kinematics(finger, &sol.q).tip;
        let on_target = (tip - kin.tip).norm() <= IK_ACCEPT_RESIDUAL_M;
        let branch = finger.dof() != r.point_dim() || on_branch(wrap_angle(sol.q[finger.dof() - 1]), finger.elbow);
        if on_target && branch && check_joint_limits(finger, 0, &sol.q).is_ok() {
            found += 1;
        }
    }
    (found, drawn)
}

fn builtin(name: &str) -> crate::scenario::BuiltScenario {
    let loaded = crate::scenario::load(name, &[]).unwrap();
    crate::scenario::build(&loaded.scenario).unwrap()
}

/// Every `(label, found, drawn)` with `found < drawn`, and those with fewer than `DRAWS / 2`
/// targets drawn, as one message (empty when the solver found every target).
fn misses(results: &[(String, usize, usize)]) -> String {
    results
        .iter()
        .filter(|(_, found, drawn)| found < drawn || *drawn < DRAWS / 2)
        .map(|(label, found, drawn)| format!("{label}: {found} of {drawn} found"))
        .collect::<Vec<_>>()
        .join("; ")
}

#[test]
fn every_builtin_finger_finds_a_solution_within_its_limits() {
    let mut results = Vec::new();
    for (k, name) in crate::scenario::builtin::names().into_iter().enumerate() {
        let built = builtin(name);
        let r = &built.model.restriction;
        let mut rng = ChaCha8Rng::seed_from_u64(9100 + k as u64);
        for (i, finger) in built.model.hand.fingers.iter().enumerate() {
            let (found, drawn) = found_within_limits(&mut rng, finger, r);
            results.push((format!("{name} finger {i} ({})", finger.name), found, drawn));
        }
    }
    let missed = misses(&results);
    assert!(missed.is_empty(), "{missed}");
}

/// A random unit vector.
fn unit(rng: &mut impl Rng) -> Vector3<f64> {
    Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)).normalize()
}

/// An abduction + flexion finger written as a URDF writes one: zero-length links, each joint at a
/// random origin with a random orientation, random abduction and flexion axes (the second flexion
/// axis parallel or antiparallel to the first), a tip offset, and random limits about a random
/// middle. Drawn again until half of 20 random configurations have a tip Jacobian with
/// `sigma_min / sigma_max` above 0.1 (a random geometry can fold the flexion plane onto a line).
pub(super) fn random_urdf_abduction_flexion(rng: &mut impl Rng) -> FingerModel {
    loop {
        let finger = abduction_flexion_draw(rng);
        let good = (0..20)
            .filter(|_| {
                let q: Vec<f64> = (0..3).map(|_| rng.random_range(-PI..PI)).collect();
                crate::testing::conditioning(&finger, &q) > 0.1
            })
            .count();
        if good >= 10 {
            return finger;
        }
    }
}

/// One draw of [`random_urdf_abduction_flexion`].
fn abduction_flexion_draw(rng: &mut impl Rng) -> FingerModel {
    let mut links: Vec<LinkModel> = Vec::new();
    let flexion = unit(rng);
    let axes = [unit(rng), flexion];
    for axis in axes {
        let mut l = random_link(rng, 0.03, axis);
        l.length = 0.0;
        l.origin =
            Vector3::new(rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03), rng.random_range(0.01..0.06));
        l.origin_rotation = random_rotation(rng);
        links.push(l);
    }
    // Joint 2's axis in its frame: the flexion axis of link 1 seen through the joint's rotation.
    let rotation: Matrix3<f64> = random_rotation(rng);
    let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
    let mut l = random_link(rng, 0.03, sign * rotation.transpose() * flexion);
    l.length = 0.0;
    l.origin = Vector3::new(rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03), rng.random_range(0.02..0.06));
    l.origin_rotation = rotation;
    links.push(l);
    for l in &mut links {
        let mid = rng.random_range(-2.0..2.0);
        let half = rng.random_range(0.4..2.0);
        l.limits = (mid - half, mid + half);
    }
    // The elbow branch the last joint's limits reach at least 0.3 rad into (else no target is
    // drawn within the limits on the branch).
    let (lo, hi) = links[2].limits;
    let elbow = match (hi >= 0.3, lo <= -0.3) {
        (true, true) if rng.random::<bool>() => ElbowBranch::Negative,
        (true, _) => ElbowBranch::Positive,
        _ => ElbowBranch::Negative,
    };
    let base =
        Vector3::new(rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05));
    let mut finger = FingerModel::new("random abduction flexion", base, random_rotation(rng), links, elbow);
    finger.tip_offset =
        Vector3::new(rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02), rng.random_range(0.01..0.03));
    finger
}

/// A 3-joint URDF-like chain without parallel axes (the numeric solver's case), random limits.
fn random_general_chain(rng: &mut impl Rng) -> FingerModel {
    let mut finger = crate::testing::random_urdf_finger(rng);
    finger.links.truncate(3);
    for l in &mut finger.links {
        let mid = rng.random_range(-1.5..1.5);
        let half = rng.random_range(0.5..1.5);
        l.limits = (mid - half, mid + half);
    }
    finger
}

#[test]
fn random_abduction_flexion_fingers_find_a_solution_within_their_limits() {
    let r = Restriction::spatial();
    let mut results = Vec::new();
    for seed in 0..12 {
        let mut rng = ChaCha8Rng::seed_from_u64(9200 + seed);
        let finger = random_urdf_abduction_flexion(&mut rng);
        assert!(AbductionFlexion::of(&finger).is_some(), "seed {seed}: the closed form applies");
        let (found, drawn) = found_within_limits(&mut rng, &finger, &r);
        results.push((format!("seed {seed} URDF-like finger"), found, drawn));
        // The paper's spatial finger (links along x, abduction about z) with narrowed limits.
        let mut paper = random_spatial_finger(&mut rng);
        paper.links[0].limits = (-0.4, 1.2);
        paper.links[1].limits = (-0.3, 1.6);
        assert!(AbductionFlexion::of(&paper).is_some());
        let (found, drawn) = found_within_limits(&mut rng, &paper, &r);
        results.push((format!("seed {seed} paper finger"), found, drawn));
    }
    let missed = misses(&results);
    assert!(missed.is_empty(), "{missed}");
}

#[test]
fn random_general_chains_find_a_solution_within_their_limits() {
    let r = Restriction::spatial();
    let mut results = Vec::new();
    for seed in 0..6 {
        let mut rng = ChaCha8Rng::seed_from_u64(9300 + seed);
        let finger = random_general_chain(&mut rng);
        assert!(AbductionFlexion::of(&finger).is_none() && planar_normal(&finger).is_none());
        let (found, drawn) = found_within_limits(&mut rng, &finger, &r);
        results.push((format!("seed {seed}"), found, drawn));
    }
    let missed = misses(&results);
    assert!(missed.is_empty(), "{missed}");
}

/// Trifinger_peg with contacts at which finger 0's first numeric solution turns its base joint
/// to 2.63 rad, outside its limits [-0.33, 1.0], while (0.41125, 0.78399, -1.96659) rad reaches
/// the same sphere centre within every limit on the same (negative) elbow branch.
#[test]
fn trifinger_contact_reached_within_the_limits_is_not_refused() {
    let set = ["grasp.contacts=[{ face = 480, uv = [-0.00890909090909091, 5.282846020404032e-05] }, \
                { face = 536, uv = [-0.025984848484848486, -6.867700755819796e-05] }, \
                { face = 440, uv = [-0.025984848484848486, -6.867674905001009e-05] }]"
        .to_string()];
    let loaded = crate::scenario::load("trifinger_peg", &set).unwrap();
    let built = crate::scenario::build(&loaded.scenario).unwrap();
    let finger = &built.model.hand.fingers[0];
    let contact = &built.model.contacts[0];
    let pose = &built.pose;
    let centre =
        pose.transform_point(&contact.surface.point) + finger.tip_radius * (pose.rotation * contact.surface.normal);
    let sol = inverse_kinematics(finger, 0, &centre, None).expect("reachable");
    check_joint_limits(finger, 0, &sol.q).expect("within the limits");
    let expected = [0.41125, 0.78399, -1.96659];
    for (a, b) in sol.q.iter().zip(expected) {
        assert!((a - b).abs() < 1e-4, "{:?}", sol.q);
    }
    assert!(sol.residual_m < 1e-15);
    let analysis = crate::pipeline::analyze_scenario(&built);
    assert!(
        analysis.reasons.iter().all(|r| !r.field.starts_with("hand.fingers")),
        "no finger is refused: {:?}",
        analysis.reasons
    );
    assert!(analysis.joint_angles.is_some());
}

/// Where Levenberg-Marquardt from the default seeds ends within the limits, the closed form
/// places the finger there too ([`SOLUTION_RULE`]'s first choice): a finger's posture, hence
/// `c`, does not depend on which solver its structure selects. The paper's fingers of
/// three_finger_prism have both abduction roots within their limits at most targets; the
/// TriFinger's at none.
#[test]
fn the_closed_form_agrees_with_the_numeric_solver_within_the_limits() {
    let mut disagreements = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(9900);
    for name in ["trifinger_peg", "three_finger_prism"] {
        let built = builtin(name);
        for (i, finger) in built.model.hand.fingers.iter().enumerate() {
            assert!(AbductionFlexion::of(finger).is_some(), "{name} finger {i}");
            let mut compared = 0;
            for _ in 0..DRAWS {
                let Some(q) = draw_within_limits(&mut rng, finger) else { break };
                let target = forward_kinematics(finger, &q).tip;
                let (tried, first) = from_default_seeds(finger, &target, &default_seeds(finger));
                let Some(numeric) = first.map(|b| &tried[b]) else { continue };
                if !accepted_within_limits(finger, numeric) {
                    continue;
                }
                compared += 1;
                let closed = inverse_kinematics(finger, i, &target, None).expect("reachable");
                let gap = closed.q.iter().zip(&numeric.q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                if gap.is_nan() || gap > 1e-9 {
                    disagreements.push(format!("{name} finger {i}: {:?} vs {:?}", closed.q, numeric.q));
                }
            }
            assert!(compared >= DRAWS / 2, "{name} finger {i}: {compared} compared");
        }
    }
    assert!(disagreements.is_empty(), "{}", disagreements.join("; "));
}
