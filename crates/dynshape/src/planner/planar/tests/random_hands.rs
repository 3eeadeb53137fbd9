//! The planner's closed-form kernel against the general analysis on seeded random hands: link
//! lengths of 2-8 cm, masses of 5-60 g, centres of mass off mid-length and off the link axis,
//! random inertias, rotated bases, random polygons and task frames (`crate::testing`). The other
//! kernel tests use the built-in uniform rods, whose centre of mass lies on the link axis: there
//! the `sin q1` term of the finger inertia (`PlanarFinger::cross_sin`) vanishes, so only these
//! hands check it.

use nalgebra::{Vector2, Vector3};
use rand::RngExt;

use super::*;
use crate::analysis::AnalysisOptions;
use crate::hand::FingerModel;
use crate::planner::planar::kernel::{
    FingerPoint, GRAM_FALLBACK_RATIO, PlanarFinger, PoseFrame, condition_by_svd, direction_angle_deg, direction_passes,
    explicit_pbx, finger_point,
};
use crate::testing::{random_link, random_planar_scene, rng};

/// Relative agreement the kernel must reach with the general analysis. Both are exact in
/// exact arithmetic; the residue is rounding (the Gram route loses about `eps c^2` in
/// `lambda_min`, hence the scenes with `c` above `MAX_C` are left out of the `c` comparison).
const TOLERANCE: f64 = 1e-10;
/// Scenes with a larger `c` than this are compared on `P B_x` and the joint angles only.
const MAX_C: f64 = 300.0;
/// Number of random scenes.
const SCENES: u64 = 300;

/// The kernel's `c` of a pair, as the search computes it (Gram route, SVD fallback).
fn kernel_condition(frame: &PoseFrame, p0: &FingerPoint, p1: &FingerPoint) -> (f64, [f64; 3]) {
    let g = pair_gram(frame, &p0.a, &p0.q_gram, &p1.a, &p1.q_gram);
    let (_, lmax, _) = direction_and_eigen(frame, g);
    let lmin = stable_lambda_min(g, lmax);
    let c = if lmin > GRAM_FALLBACK_RATIO * lmax {
        (lmax / lmin).sqrt()
    } else {
        condition_by_svd(&explicit_pbx(frame, p0, p1)).unwrap_or(f64::INFINITY)
    };
    (c, g)
}

/// The kernel's view of a finger whose links' centres of mass were moved onto the link axis:
/// what a kernel that ignored the lateral offset would compute.
fn with_com_on_axis(f: &FingerModel, index: usize) -> PlanarFinger {
    let mut f = f.clone();
    for l in f.links.iter_mut() {
        l.com.y = 0.0;
    }
    PlanarFinger::from_model(&f, index).unwrap()
}

/// One random scene evaluated by the kernel: the pose frame and each finger on its contact.
struct KernelScene {
    frame: PoseFrame,
    points: [FingerPoint; 2],
    /// The same with the centres of mass moved onto the link axes.
    points_on_axis: [FingerPoint; 2],
}

fn kernel_scene(model: &SystemModel, pose: &ObjectPose, tolerance_deg: f64) -> KernelScene {
    let hand = PlanarHand::from_model(model).expect("random planar fingers are what the kernel handles");
    let phi = pose.rotation[(1, 0)].atan2(pose.rotation[(0, 0)]);
    let t = &model.task;
    let axis: Vector3<f64> = t.rotation.column(t.precision_axis).into();
    let frame =
        PoseFrame::new(&hand, pose.position.xy(), phi, t.point.xy(), Vector2::new(axis.x, axis.y), tolerance_deg);
    let contact = |i: usize| pose.transform_point(&model.contacts[i].surface.point).xy();
    // The random configurations have sigma_min / sigma_max > 0.1: far from the threshold.
    let points = std::array::from_fn(|i| finger_point(&hand.fingers[i], contact(i), &frame, 1e-6));
    let points_on_axis =
        std::array::from_fn(|i| finger_point(&with_com_on_axis(&model.hand.fingers[i], i), contact(i), &frame, 1e-6));
    KernelScene { frame, points, points_on_axis }
}

#[test]
fn kernel_equals_the_general_analysis_on_random_hands_with_off_axis_centres_of_mass() {
    let options = AnalysisOptions::default();
    let mut g = rng(8);
    let (mut compared, mut worst_c, mut worst_on_axis) = (0, 0.0f64, 0.0f64);
    for scene in 0..SCENES {
        let (model, pose) = random_planar_scene(&mut g, false);
        let tolerance_deg = g.random_range(1.0..89.0);
        let ks = kernel_scene(&model, &pose, tolerance_deg);
        for (i, p) in ks.points.iter().enumerate() {
            assert_eq!(p.stage, FingerStage::Pass, "scene {scene} finger {i}");
        }
        let data = analysis_data(&model, &pose, &options).unwrap_or_else(|e| panic!("scene {scene}: {e}"));

        // Joint angles: the closed-form inverse kinematics on the elbow branch.
        for (i, p) in ks.points.iter().enumerate() {
            let general = &data.config.finger_angles[i];
            for (k, (q, qg)) in p.joint_angles().iter().zip(general).enumerate() {
                let d = crate::hand::ik::wrap_angle(q - qg).abs();
                assert!(d < 1e-10, "scene {scene} finger {i} joint {k}: {q} vs {qg}");
            }
            assert_eq!(general.len(), 2);
        }

        // P B_x, entry by entry (independent of any decomposition).
        let pbx = explicit_pbx(&ks.frame, &ks.points[0], &ks.points[1]);
        let general = &data.linear.output_map * &data.linear.input_map;
        let err = (&general - nalgebra::DMatrix::from_column_slice(2, 4, pbx.as_slice())).norm();
        assert!(err <= TOLERANCE * general.norm(), "scene {scene}: P B_x differs by {err:e}\n{general}\n{pbx}");

        // c, the direction test and the min singular vector against `analyze`.
        let an = analyze(&model, &pose, &options);
        let cg = an.condition_number.unwrap_or_else(|| panic!("scene {scene}: N rank deficient"));
        if cg > MAX_C {
            continue;
        }
        compared += 1;
        let (c, gram) = kernel_condition(&ks.frame, &ks.points[0], &ks.points[1]);
        worst_c = worst_c.max(rel(c, cg));
        assert!(rel(c, cg) < TOLERANCE, "scene {scene}: c {c} vs {cg}");
        let angle = direction_angle_deg(gram);
        let ag = an.min_vector_to_precision_axis_deg.unwrap();
        // The angle of a line from a 2 x 2 eigenproblem: its error is eps / (1 - 1/c^2) in rad.
        assert!((angle - ag).abs() < 1e-8, "scene {scene}: angle {angle} vs {ag}");
        if (angle - tolerance_deg).abs() > 1e-8 {
            assert_eq!(direction_passes(&ks.frame, gram), angle <= tolerance_deg, "scene {scene}");
            assert_eq!(direction_and_eigen(&ks.frame, gram).0, angle <= tolerance_deg, "scene {scene}");
        }
        let th = 0.5 * (2.0 * gram[1]).atan2(gram[0] - gram[2])
            + std::f64::consts::FRAC_PI_2
            + ks.frame.axis.y.atan2(ks.frame.axis.x);
        let vmin = Vector3::new(th.cos(), th.sin(), 0.0);
        let vg = Vector3::new(an.min_singular_vector[0], an.min_singular_vector[1], 0.0);
        assert!(line_angle_deg(&vmin, &vg) < 1e-8, "scene {scene}: min vector {vmin:?} vs {vg:?}");

        // The same kernel with the centres of mass moved onto the link axes.
        let (c_on_axis, _) = kernel_condition(&ks.frame, &ks.points_on_axis[0], &ks.points_on_axis[1]);
        worst_on_axis = worst_on_axis.max(rel(c_on_axis, cg));
    }
    eprintln!(
        "{compared} of {SCENES} scenes compared on c: worst relative error {worst_c:e}; \
         with the centres of mass moved onto the link axes {worst_on_axis:e}"
    );
    assert!(compared >= SCENES * 2 / 3, "only {compared} of {SCENES} scenes had c <= {MAX_C}");
    // What makes the comparison meaningful: a kernel that ignored the lateral centre-of-mass
    // offset (1-15 % of the link length here) would miss the general c by far more than the
    // tolerance on some of these hands, so the assertions above would fail for it.
    assert!(
        worst_on_axis > 1e3 * TOLERANCE.max(worst_c),
        "a kernel ignoring the offset misses c by at most {worst_on_axis:e}: the scenes do not test it"
    );
}

#[test]
fn pruned_planner_equals_brute_force_with_random_links_on_the_peg() {
    // The peg's search on a reduced grid, with each finger's links replaced by random ones:
    // lengths within 10 % of the built-in 6.5 and 3.5 cm (so the grid stays reachable), random
    // masses, inertias and centres of mass off the link axis. Planner and brute force (the
    // general analysis on every candidate) must rank the same candidates with the same c.
    let mut g = rng(81);
    for literal in [true, false] {
        let lit = format!("plan.paper_literal={literal}");
        let o: Vec<&str> = REDUCED_PEG_GRID.iter().copied().chain([lit.as_str()]).collect();
        let mut fx = Fixture::new("peg", &o);
        for f in fx.built.model.hand.fingers.iter_mut() {
            for l in f.links.iter_mut() {
                let limits = l.limits;
                let length = l.length * g.random_range(0.9..1.1);
                *l = random_link(&mut g, length, Vector3::z());
                l.limits = limits;
            }
        }
        fx.hand = PlanarHand::from_model(&fx.built.model).unwrap();
        let off_axis =
            fx.built.model.hand.fingers.iter().flat_map(|f| &f.links).all(|l| l.com.y.abs() > 1e-6 * l.length);
        assert!(off_axis, "the random links should have their centres of mass off the link axis");
        let p = plan(&fx.built.model, &fx.settings, &fx.built.analysis_options(), crate::progress::SILENT).unwrap();
        let (ranked, all) = brute_force(&fx);
        assert!(ranked > 20, "the reduced grid should rank some candidates, got {ranked}");
        assert_eq!(p.counts.finger_collision_free, ranked, "ranked candidates (paper_literal = {literal})");
        for (PlannedGrasp { rank, grasp: gr }, r) in p.top.iter().zip(&all) {
            assert!(rel(gr.condition_number, r.c) < 1e-9, "rank {rank}: {} vs {}", gr.condition_number, r.c);
            let an = &gr.analysis;
            assert!(an.feasible || !an.reasons.is_empty());
            let cg = an.condition_number.unwrap();
            assert!(rel(gr.condition_number, cg) < 1e-9, "rank {rank}: re-analysis {cg}");
        }
    }
}
