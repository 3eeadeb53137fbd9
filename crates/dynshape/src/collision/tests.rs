use super::*;
use crate::hand::HandModel;
use crate::hand::collision::{CollisionOptions, CollisionPrimitive, LinkGeometrySource};
use crate::object::{ObjectModel, Polyhedron, Shape, SurfacePoint};
use crate::system::ObjectPose;
use crate::testing::{random_configuration, random_spatial_finger};
use nalgebra::Vector2;
use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

fn random_point(rng: &mut ChaCha8Rng, s: f64) -> Vector3<f64> {
    Vector3::new(rng.random_range(-s..s), rng.random_range(-s..s), rng.random_range(-s..s))
}

fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    crate::rotation::exp_so3(&random_point(rng, 3.0))
}

/// Brute force: the least distance between finely sampled points of two point sets.
fn sampled_min(xs: &[Vector3<f64>], ys: &[Vector3<f64>]) -> f64 {
    xs.iter().flat_map(|x| ys.iter().map(move |y| (x - y).norm())).fold(f64::INFINITY, f64::min)
}

fn sample_segment(a: &Vector3<f64>, b: &Vector3<f64>, n: usize) -> Vec<Vector3<f64>> {
    (0..=n).map(|i| a + (b - a) * (i as f64 / n as f64)).collect()
}

fn sample_triangle(t: &[Vector3<f64>; 3], n: usize) -> Vec<Vector3<f64>> {
    let mut out = Vec::new();
    for i in 0..=n {
        for j in 0..=n - i {
            let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
            out.push(t[0] + (t[1] - t[0]) * u + (t[2] - t[0]) * v);
        }
    }
    out
}

#[test]
fn segment_segment_distance_is_the_sampled_minimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..200 {
        let (a, b, c, d) = (
            random_point(&mut rng, 1.0),
            random_point(&mut rng, 1.0),
            random_point(&mut rng, 1.0),
            random_point(&mut rng, 1.0),
        );
        let exact = segment_segment_distance2(&a, &b, &c, &d).sqrt();
        let n = 400;
        let sampled = sampled_min(&sample_segment(&a, &b, n), &sample_segment(&c, &d, n));
        // The exact minimum is a lower bound of every sample, and a sample lies within half a
        // step (of each segment) of the closest pair.
        let step = ((b - a).norm() + (d - c).norm()) / n as f64;
        assert!(exact <= sampled + 1e-12, "{exact} > {sampled}");
        assert!(sampled - exact <= step, "{sampled} vs {exact}");
    }
    // Closed forms: parallel segments 1 apart, overlapping; crossing segments; collinear apart.
    let v = Vector3::new;
    assert!(
        (segment_segment_distance2(&v(0., 0., 0.), &v(2., 0., 0.), &v(1., 1., 0.), &v(3., 1., 0.)) - 1.0).abs() < 1e-15
    );
    assert_eq!(segment_segment_distance2(&v(-1., 0., 0.), &v(1., 0., 0.), &v(0., -1., 0.), &v(0., 1., 0.)), 0.0);
    assert!(
        (segment_segment_distance2(&v(0., 0., 0.), &v(1., 0., 0.), &v(3., 0., 0.), &v(4., 0., 0.)) - 4.0).abs() < 1e-15
    );
    // Skew lines: x axis and the line x = 0.5, z = 2 along y.
    assert!(
        (segment_segment_distance2(&v(0., 0., 0.), &v(1., 0., 0.), &v(0.5, -1., 2.), &v(0.5, 1., 2.)) - 4.0).abs()
            < 1e-15
    );
}

#[test]
fn segment_triangle_and_triangle_triangle_distances_are_the_sampled_minimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for k in 0..120 {
        let t = [random_point(&mut rng, 1.0), random_point(&mut rng, 1.0), random_point(&mut rng, 1.0)];
        let (a, b) = (random_point(&mut rng, 1.5), random_point(&mut rng, 1.5));
        let n = 60;
        let ts = sample_triangle(&t, n);
        let diam = (t[1] - t[0]).norm().max((t[2] - t[0]).norm()).max((t[2] - t[1]).norm());
        let exact = segment_triangle_distance2(&a, &b, &t).sqrt();
        let sampled = sampled_min(&sample_segment(&a, &b, 4 * n), &ts);
        assert!(exact <= sampled + 1e-12, "{k}: {exact} > {sampled}");
        assert!(
            sampled - exact <= 2.0 * diam / n as f64 + (b - a).norm() / (4 * n) as f64,
            "{k}: {sampled} vs {exact}"
        );
        let s = [random_point(&mut rng, 1.2), random_point(&mut rng, 1.2), random_point(&mut rng, 1.2)];
        let exact = triangle_triangle_distance2(&s, &t).sqrt();
        let sampled = sampled_min(&sample_triangle(&s, n), &ts);
        let diam_s = (s[1] - s[0]).norm().max((s[2] - s[0]).norm()).max((s[2] - s[1]).norm());
        assert!(exact <= sampled + 1e-12, "{k}: {exact} > {sampled}");
        assert!(sampled - exact <= 2.0 * (diam + diam_s) / n as f64, "{k}: {sampled} vs {exact}");
    }
    // A segment through a triangle's interior, and one above it.
    let v = Vector3::new;
    let t = [v(0., 0., 0.), v(1., 0., 0.), v(0., 1., 0.)];
    assert_eq!(segment_triangle_distance2(&v(0.2, 0.2, -1.), &v(0.2, 0.2, 1.), &t), 0.0);
    assert!((segment_triangle_distance2(&v(0.2, 0.2, 0.5), &v(0.3, 0.1, 0.5), &t) - 0.25).abs() < 1e-15);
    // Parallel triangles 0.3 apart.
    let s = t.map(|p| p + v(0.1, 0.1, 0.3));
    assert!((triangle_triangle_distance2(&s, &t).sqrt() - 0.3).abs() < 1e-15);
}

#[test]
fn swept_sphere_clearances_follow_closed_forms() {
    let v = Vector3::new;
    let cap = |a, b, r| SweptSphere::of_primitive(&CollisionPrimitive::Capsule { a, b, radius: r });
    // Two parallel capsules 0.1 apart (axes), radii 0.02 and 0.03.
    let c = swept_clearance(&cap(v(0., 0., 0.), v(1., 0., 0.), 0.02), &cap(v(0.5, 0.1, 0.), v(2., 0.1, 0.), 0.03));
    assert!((c - 0.05).abs() < 1e-15);
    // A box 0.02 x 0.04 x 0.10 (half 0.01, 0.02, 0.05) along z at the origin against a sphere on
    // each face axis: the inscribed rounded box touches every face.
    let boxed = SweptSphere::of_primitive(&CollisionPrimitive::Box {
        center: Vector3::zeros(),
        rotation: Matrix3::identity(),
        half_extents: v(0.01, 0.02, 0.05),
    });
    let ball = |p| SweptSphere { core: Core::Point(p), radius: 0.005 };
    for (p, gap) in
        [(v(0.1, 0., 0.), 0.085), (v(0., 0.1, 0.), 0.075), (v(0., 0., 0.1), 0.045), (v(0., 0., -0.2), 0.145)]
    {
        assert!((swept_clearance(&boxed, &ball(p)) - gap).abs() < 1e-15, "{p:?}");
    }
}

fn cube_object(size: f64) -> ObjectModel {
    let p = Polyhedron::cuboid(&Vector3::repeat(size), "test").unwrap();
    ObjectModel { mass: 1.0, inertia: Matrix3::identity(), shape: Shape::Polyhedron(p) }
}

#[test]
fn object_clearance_outside_touching_and_inside() {
    let o = ObjectCollision::new(&cube_object(0.1), 0.0).unwrap();
    let v = Vector3::new;
    let ball = |p, r| SweptSphere { core: Core::Point(p), radius: r };
    let cap = |a, b, r| SweptSphere { core: Core::Segment(a, b), radius: r };
    let inf = f64::INFINITY;
    assert!((o.clearance(&ball(v(0.08, 0., 0.), 0.01), inf) - 0.02).abs() < 1e-15);
    // Off a corner: distance to (0.05, 0.05, 0.05).
    let p = v(0.1, 0.1, 0.1);
    assert!((o.clearance(&ball(p, 0.0), inf) - (p - v(0.05, 0.05, 0.05)).norm()).abs() < 1e-15);
    // Inside, 0.02 from the nearest face: -(0.02 + r).
    assert!((o.clearance(&ball(v(0.03, 0.01, 0.), 0.004), inf) + 0.024).abs() < 1e-15);
    // A segment through the cube: -r; a segment wholly inside: -(depth + r).
    assert_eq!(o.clearance(&cap(v(-0.2, 0., 0.), v(0.2, 0., 0.), 0.004), inf), -0.004);
    assert!((o.clearance(&cap(v(-0.01, 0., 0.), v(0.01, 0., 0.), 0.004), inf) + 0.044).abs() < 1e-15);
    // The limit caps far values only.
    assert_eq!(o.clearance(&ball(v(1., 0., 0.), 0.01), 0.1), 0.1);
    assert!((o.clearance(&ball(v(0.08, 0., 0.), 0.01), 0.1) - 0.02).abs() < 1e-15);
}

#[test]
fn mesh_contains_agrees_with_the_polyhedron() {
    let cube = Polyhedron::cuboid(&Vector3::new(0.1, 0.06, 0.04), "t").unwrap();
    let o = ObjectCollision::new(
        &ObjectModel { mass: 1.0, inertia: Matrix3::identity(), shape: Shape::Polyhedron(cube.clone()) },
        0.0,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..500 {
        let p = random_point(&mut rng, 0.07);
        // Points on edges and corners (the winding-number branch) included by rounding some.
        let p = if rng.random_range(0.0..1.0) < 0.2 { p.map(|c| (c / 0.01).round() * 0.01) } else { p };
        assert_eq!(o.mesh().contains(&p), cube.contains(&p), "{p:?}");
    }
}

/// A random chain-built hand of two spatial fingers and its collision model.
fn random_hand(seed: u64, radius: f64) -> (HandModel, HandCollisionModel) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let hand = HandModel { fingers: vec![random_spatial_finger(&mut rng), random_spatial_finger(&mut rng)] };
    let g = HandCollisionGeometry::segment_capsules(
        &hand,
        &CollisionOptions { link_radius_m: radius, mesh_link_radius_m: None },
    );
    let m = HandCollisionModel::new(&hand, &g).unwrap();
    (hand, m)
}

#[test]
fn clearances_are_invariant_under_a_rigid_motion_of_the_scene() {
    let object = ObjectCollision::new(&cube_object(0.08), 0.0).unwrap();
    for seed in 0..6 {
        let (hand, model) = random_hand(100 + seed, 0.005);
        let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
        let q: Vec<Vec<f64>> = hand.fingers.iter().map(|f| random_configuration(&mut rng, f)).collect();
        let pose = ObjectPose { position: random_point(&mut rng, 0.1), rotation: random_rotation(&mut rng) };
        let before = model.report(&q, &object, &pose, 0.0);
        // Move everything (finger bases and the object) by one rigid motion.
        let (r, t) = (random_rotation(&mut rng), random_point(&mut rng, 0.5));
        let mut moved = hand.clone();
        for f in &mut moved.fingers {
            f.base_position = r * f.base_position + t;
            f.base_rotation = r * f.base_rotation;
        }
        let g = HandCollisionGeometry::segment_capsules(
            &moved,
            &CollisionOptions { link_radius_m: 0.005, mesh_link_radius_m: None },
        );
        let moved_model = HandCollisionModel::new(&moved, &g).unwrap();
        let moved_pose = ObjectPose { position: r * pose.position + t, rotation: r * pose.rotation };
        let after = moved_model.report(&q, &object, &moved_pose, 0.0);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 || (a.is_infinite() && a == b);
        for (a, b) in before.object_clearance_m.iter().zip(&after.object_clearance_m) {
            assert!(close(*a, *b), "{a} vs {b}");
        }
        for (a, b) in before.finger_pairs.iter().zip(&after.finger_pairs) {
            assert!(close(a.2, b.2), "{a:?} vs {b:?}");
        }
        for (a, b) in before.self_clearance_m.iter().zip(&after.self_clearance_m) {
            assert!(close(*a, *b));
        }
    }
}

#[test]
fn the_object_clearance_equals_a_brute_force_over_every_triangle() {
    // The bounding-volume descent prunes nothing it should not: compare with a scan over every
    // triangle of the sugar-box-sized cube (12 triangles) and of a finer mesh.
    let o = ObjectCollision::new(&cube_object(0.1), 0.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mesh = o.mesh();
    for _ in 0..300 {
        let a = random_point(&mut rng, 0.15);
        let b = a + random_point(&mut rng, 0.05);
        let vol = SweptSphere { core: Core::Segment(a, b), radius: 0.0 };
        let brute = mesh
            .triangles()
            .iter()
            .map(|t| core_triangle_distance2(&vol.core, &t.map(|i| mesh.vertices()[i])))
            .fold(f64::INFINITY, f64::min)
            .sqrt();
        let c = o.clearance(&vol, f64::INFINITY);
        if c >= 0.0 {
            assert_eq!(c, brute);
        } else {
            assert!(brute == 0.0 || mesh.contains(&a));
        }
    }
}

#[test]
fn a_finger_through_the_object_and_crossing_fingers_are_detected() {
    let v = Vector3::new;
    // Two straight two-link fingers along x (links 0.05 m), radius 4 mm, point tips.
    let finger = |name: &str, base: Vector3<f64>, rot: Matrix3<f64>| {
        crate::hand::FingerModel::new(
            name,
            base,
            rot,
            (0..2).map(|_| crate::hand::LinkModel::uniform_rod(0.05, 1.0, Vector3::z(), (-3.0, 3.0))).collect(),
            crate::hand::ElbowBranch::Positive,
        )
    };
    let hand = HandModel {
        fingers: vec![
            finger("a", v(-0.14, 0., 0.), Matrix3::identity()),
            finger("b", v(0.14, 0., 0.), Matrix3::from_diagonal(&v(-1., -1., 1.))),
        ],
    };
    let g = HandCollisionGeometry::segment_capsules(&hand, &CollisionOptions::default());
    let m = HandCollisionModel::new(&hand, &g).unwrap();
    let object = ObjectCollision::new(&cube_object(0.08), 0.0).unwrap();
    let pose = ObjectPose { position: Vector3::zeros(), rotation: Matrix3::identity() };
    // Straight fingers: tips at x = -0.04 and 0.04, on the cube's faces: free (the tip exemption).
    let r = m.report(&[vec![0.0, 0.0], vec![0.0, 0.0]], &object, &pose, 1e-9);
    assert!(r.collision_free, "{r:?}");
    // Finger a's distal capsule ends 2 r = 8 mm short of its tip for the object test: 4 mm clear.
    assert!((r.object_clearance_m[0] - 0.004).abs() < 1e-12, "{:?}", r.object_clearance_m);
    // The object moved 3 cm towards finger a: its distal link passes through the cube.
    let shifted = ObjectPose { position: v(-0.03, 0., 0.), rotation: Matrix3::identity() };
    let r = m.report(&[vec![0.0, 0.0], vec![0.0, 0.0]], &object, &shifted, 1e-9);
    assert!(r.object[0] && !r.collision_free, "{r:?}");
    // Far from the object, finger b bent so that its distal link crosses finger a's.
    let away = ObjectPose { position: v(0., 0., 1.), rotation: Matrix3::identity() };
    let r = m.report(&[vec![0.0, 0.0], vec![0.0, 0.0]], &object, &away, 1e-9);
    assert!(r.fingers.is_empty());
    // A second finger alongside finger a, 5 mm away: the capsules (8 mm thick) overlap by 3 mm.
    let twin =
        HandModel { fingers: vec![hand.fingers[0].clone(), finger("c", v(-0.14, 0.005, 0.), Matrix3::identity())] };
    let g = HandCollisionGeometry::segment_capsules(&twin, &CollisionOptions::default());
    let m = HandCollisionModel::new(&twin, &g).unwrap();
    let r = m.report(&[vec![0.0, 0.0], vec![0.0, 0.0]], &object, &away, 1e-9);
    assert_eq!(r.fingers, vec![(0, 1)]);
    assert!((r.finger_pairs[0].2 - (0.005 - 0.008)).abs() < 1e-15);
    // A finger folded back onto itself: its first and last links (not adjacent) cross.
    let three = HandModel {
        fingers: vec![crate::hand::FingerModel::new(
            "f",
            Vector3::zeros(),
            Matrix3::identity(),
            (0..3).map(|_| crate::hand::LinkModel::uniform_rod(0.05, 1.0, Vector3::z(), (-3.2, 3.2))).collect(),
            crate::hand::ElbowBranch::Positive,
        )],
    };
    let g = HandCollisionGeometry::segment_capsules(&three, &CollisionOptions::default());
    let m = HandCollisionModel::new(&three, &g).unwrap();
    assert!(m.self_clearance(0, &[0.0, 0.0, 0.0]) > 0.0);
    // Turned by 120 degrees twice: an equilateral triangle, the last link ends at the base.
    let t = 2.0 * std::f64::consts::FRAC_PI_3;
    assert!((m.self_clearance(0, &[0.0, t, t]) + 0.008).abs() < 1e-12);
}

#[test]
fn the_planar_planner_and_the_spatial_tests_agree_on_a_planar_scene() {
    // The planar planner's rules on a square (planner/collision.rs) against the prism of the
    // square: a two-link finger in the plane, contact on the right face.
    use crate::collision::planar::ObjectOutline;
    let v2 = Vector2::new;
    let square =
        crate::object::Polygon::new(vec![v2(-0.04, -0.04), v2(0.04, -0.04), v2(0.04, 0.04), v2(-0.04, 0.04)], "sq")
            .unwrap();
    let outline = ObjectOutline::new(&square);
    let object = ObjectCollision::new(
        &ObjectModel { mass: 1.0, inertia: Matrix3::identity(), shape: Shape::Polygon(square) },
        0.02,
    )
    .unwrap();
    let radius = 0.004;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut cases = 0;
    for _ in 0..2000 {
        // Contact on the right face away from its corners, the elbow outside that face within
        // 53 degrees of its normal (where the fingertip exemptions of the two rules coincide).
        let tip = v2(0.04, rng.random_range(-0.03..0.03));
        let elbow = v2(rng.random_range(0.04..0.12), rng.random_range(-0.12..0.12));
        let base = v2(rng.random_range(-0.15..0.15), rng.random_range(-0.15..0.15));
        let d = elbow - tip;
        if d.x < 0.6 * d.norm() || d.norm() < 3.0 * radius {
            continue;
        }
        cases += 1;
        let planar = outline.finger_collides(base, elbow, tip, 1, v2(1.0, 0.0), radius);
        let to3 = |p: Vector2<f64>| Vector3::new(p.x, p.y, 0.0);
        // The spatial rule: proximal capsule whole, distal capsule less its last 2 r.
        let proximal = SweptSphere { core: Core::Segment(to3(base), to3(elbow)), radius };
        let len = d.norm();
        let cut = to3(elbow + (tip - elbow) * ((len - 2.0 * radius) / len));
        let distal = SweptSphere { core: Core::Segment(to3(elbow), cut), radius };
        let c = object.clearance(&proximal, f64::INFINITY).min(object.clearance(&distal, f64::INFINITY));
        // The planar rule counts touching (distance = radius) as a collision, the spatial one
        // only a negative clearance; random draws do not land on the boundary.
        assert_eq!(planar, c < 0.0, "base {base:?} elbow {elbow:?} tip {tip:?}: clearance {c}");
    }
    assert!(cases > 300, "{cases}");
}

/// A built-in scenario's analysed grasp: its collision model, object surface, pose and the
/// joint angles of the analysis.
fn builtin_grasp(name: &str) -> (HandCollisionModel, ObjectCollision, ObjectPose, Vec<Vec<f64>>) {
    let loaded = crate::scenario::load(name, &[]).unwrap();
    let built = crate::scenario::build(&loaded.scenario).unwrap();
    let a = crate::analysis::analyze(&built.model, &built.pose, &built.analysis_options());
    let q = a.joint_angles.expect("the built-in grasp is reachable");
    let m = HandCollisionModel::new(&built.model.hand, &built.collision_geometry).unwrap();
    let o = ObjectCollision::new(&built.model.object, 0.0).unwrap();
    (m, o, built.pose, q)
}

#[test]
fn the_trifinger_peg_grasp_is_collision_free_and_a_moved_peg_is_not() {
    let (m, o, pose, q) = builtin_grasp("trifinger_peg");
    // TriFinger's collision elements are meshes (not among the assets): capsules along the links
    // of the fingertip's 10 mm radius; no palm geometry.
    assert!(m.sources().iter().flatten().all(|s| *s == LinkGeometrySource::MeshAsSegmentCapsule));
    assert!(m.geometry().palm.is_empty());
    let r = m.report(&q, &o, &pose, 1e-6);
    eprintln!("trifinger_peg: {r:?}");
    assert!(r.collision_free, "{r:?}");
    // The peg moved 3 cm towards finger 0's fingertip (horizontally): that finger's lower link
    // now passes through it, the others stay clear.
    let placed = m.place(0, &q[0]);
    let Some(Core::Point(tip)) = placed.links.last().and_then(|l| l.last()).map(|v| v.core) else {
        panic!("the last piece of the last link is the fingertip sphere")
    };
    let mut towards = tip - pose.position;
    towards.z = 0.0;
    let moved = ObjectPose { position: pose.position + towards.normalize() * 0.03, rotation: pose.rotation };
    let r = m.report(&q, &o, &moved, 1e-6);
    assert!(r.object[0] && !r.object[1] && !r.object[2], "{r:?}");
}

#[test]
fn the_allegro_sugar_box_grasp_is_collision_free_and_a_shifted_box_is_not() {
    let (m, o, pose, q) = builtin_grasp("allegro_sugar_box");
    // Allegro's collision elements are boxes (links, palm) and the tip spheres, which the
    // fingertip spheres replace.
    assert!(m.sources().iter().flatten().all(|s| *s == LinkGeometrySource::UrdfPrimitives));
    assert_eq!(m.geometry().palm.len(), 1);
    let r = m.report(&q, &o, &pose, 1e-6);
    eprintln!("allegro_sugar_box: {r:?}");
    // The analysis's collision settings give the same report.
    let loaded = crate::scenario::load("allegro_sugar_box", &[]).unwrap();
    let built = crate::scenario::build(&loaded.scenario).unwrap();
    let whole = CollisionSettings::new(&built.model, &built.collision_geometry, 1e-6, DistalLinkRule::default())
        .unwrap()
        .report(&built.model, &built.pose, &q);
    assert_eq!(whole, r);
    // Fingers clear of the box, of each other and of the palm.
    assert!(r.object.iter().all(|&b| !b) && r.fingers.is_empty(), "{r:?}");
    assert!(r.palm_clearance_m.iter().all(|&c| c > 0.0) && r.self_clearance_m.iter().all(|&c| c > 0.0), "{r:?}");
    // The palm's collision box (40.8 mm deep, reaching 11.1 mm in front of the palm frame) met
    // the box's back end by 0.4 mm (the scanned end bulges) when the scenario placed it 12 mm in
    // front of the palm; at 15 mm it clears it by about 2.6 mm.
    assert!(!r.palm && (0.002..0.003).contains(&r.palm_object_clearance_m), "{r:?}");
    // The box pushed 3 cm towards the palm: the palm meets it.
    let pushed = ObjectPose { position: pose.position - Vector3::new(0.03, 0.0, 0.0), rotation: pose.rotation };
    let r = m.report(&q, &o, &pushed, 1e-6);
    assert!(r.palm && r.palm_object_clearance_m < 0.0, "{r:?}");
}

/// Object tests per second on the sugar box (16k triangles) at random Allegro finger postures
/// near the grasp: `cargo test -p dynshape --release --lib object_tests_per_second -- --ignored
/// --nocapture`. A measurement, not an assertion.
#[test]
#[ignore]
fn object_tests_per_second() {
    let (m, o, pose, q) = builtin_grasp("allegro_sugar_box");
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let n = 20_000;
    let postures: Vec<(usize, Vec<f64>)> = (0..n)
        .map(|k| {
            let i = k % q.len();
            (i, q[i].iter().map(|a| a + rng.random_range(-0.3..0.3)).collect())
        })
        .collect();
    let start = std::time::Instant::now();
    let mut colliding = 0;
    for (i, qi) in &postures {
        if m.finger_object_clearance(*i, qi, &o, &pose) < 0.0 {
            colliding += 1;
        }
    }
    let s = start.elapsed().as_secs_f64();
    eprintln!("{n} finger-object tests in {s:.3} s: {:.0} per second ({colliding} colliding)", n as f64 / s);
}

#[test]
fn a_finger_subset_gets_each_finger_s_own_geometry() {
    // `grasp.fingers` leaves the ring finger out: the thumb, third in the model, keeps the thumb's
    // geometry (the URDF's fingers are matched by name, not by position).
    let geometry = |set: &[String]| {
        let loaded = crate::scenario::load("allegro_sugar_box", set).unwrap();
        let built = crate::scenario::build(&loaded.scenario).unwrap();
        let g = built.hand_collision_geometry().unwrap();
        let names: Vec<String> = built.model.hand.fingers.iter().map(|f| f.name.clone()).collect();
        (names, g)
    };
    let (all_names, all) = geometry(&[]);
    let (names, subset) = geometry(&[
        "grasp.fingers=[\"index\", \"middle\", \"thumb\"]".into(),
        "grasp.contacts=[{ point = [0.013373, 0.0183, 0.088] }, { point = [0.014219, -0.0167, 0.088] }, { point = [-0.029268, -0.0167, 0.088] }]".into(),
    ]);
    assert_eq!(names, ["index", "middle", "thumb"]);
    for (k, name) in names.iter().enumerate() {
        let i = all_names.iter().position(|n| n == name).unwrap();
        assert_eq!(subset.fingers[k], all.fingers[i], "{name}");
    }
    let thumb = all_names.iter().position(|n| n == "thumb").unwrap();
    let third = all_names.iter().position(|n| n != "index" && n != "middle" && n != "thumb").unwrap();
    assert_ne!(all.fingers[thumb], all.fingers[third], "the test tells the fingers apart");
    assert_eq!(subset.palm, all.palm);
}

/// A placed finger of a proximal capsule (`base` to `elbow`; none without `base`) and a distal
/// capsule (`elbow` to `tip`), object frame = hand frame, for the object tests of both
/// [`DistalLinkRule`]s: `against_object` the default rule's pieces (the distal capsule less its
/// last 2 r).
fn placed_links(base: Option<Vector3<f64>>, elbow: Vector3<f64>, tip: Vector3<f64>, radius: f64) -> PlacedFinger {
    let proximal: Vec<SweptSphere> =
        base.map(|b| SweptSphere { core: Core::Segment(b, elbow), radius }).into_iter().collect();
    let distal = SweptSphere { core: Core::Segment(elbow, tip), radius };
    let len = (tip - elbow).norm();
    let exempt = 2.0 * radius;
    let trimmed: Vec<SweptSphere> = (len > exempt)
        .then(|| SweptSphere { core: Core::Segment(elbow, elbow + (tip - elbow) * ((len - exempt) / len)), radius })
        .into_iter()
        .collect();
    PlacedFinger {
        links: vec![proximal.clone(), vec![distal]],
        against_object: vec![proximal.clone(), trimmed],
        on_contact_face: Some(OnContactFace { whole: vec![proximal, vec![]], tip_capsules: vec![distal] }),
    }
}

#[test]
fn the_contact_face_rule_is_the_planar_planners_rule_for_every_link_direction() {
    // The planar planner's rules on an L-shaped outline (planner/collision.rs: the distal link
    // may lie on its contact's face, keeps > r from every other edge, the elbow strictly outside
    // the face's line) against the prism of the outline under `MayLieOnContactFace`: the same
    // verdict for every elbow direction, grazing ones included (where the default rule, which
    // exempts only the last 2 r, refuses links lying on the face).
    use crate::collision::planar::ObjectOutline;
    let v2 = Vector2::new;
    let l = crate::object::Polygon::new(
        vec![v2(-0.04, -0.04), v2(0.04, -0.04), v2(0.04, 0.0), v2(0.0, 0.0), v2(0.0, 0.04), v2(-0.04, 0.04)],
        "l",
    )
    .unwrap();
    let outline = ObjectOutline::new(&l);
    let object = ObjectCollision::new(
        &ObjectModel { mass: 1.0, inertia: Matrix3::identity(), shape: Shape::Polygon(l.clone()) },
        0.02,
    )
    .unwrap();
    let pose = ObjectPose { position: Vector3::zeros(), rotation: Matrix3::identity() };
    let radius = 0.004;
    let to3 = |p: Vector2<f64>| Vector3::new(p.x, p.y, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut cases, mut free, mut grazing_free, mut default_refuses) = (0, 0, 0, 0);
    for _ in 0..6000 {
        let face = rng.random_range(0..l.face_count());
        let (a, b) = l.face_ends(face).unwrap();
        // Outward normal of a counter-clockwise outline's edge.
        let normal = v2((b - a).y, -(b - a).x).normalize();
        let tip = a + (b - a) * rng.random_range(0.05..0.95);
        let elbow = v2(rng.random_range(-0.12..0.12), rng.random_range(-0.12..0.12));
        let base = v2(rng.random_range(-0.15..0.15), rng.random_range(-0.15..0.15));
        if (elbow - tip).norm() < 3.0 * radius {
            continue;
        }
        cases += 1;
        let planar = outline.finger_collides(base, elbow, tip, face, normal, radius);
        let placed = placed_links(Some(to3(base)), to3(elbow), to3(tip), radius);
        let contact = SurfacePoint { face, point: to3(tip), normal: to3(normal) };
        let c = placed_object_clearance_at(&placed, Some(&contact), &object, &pose, f64::INFINITY);
        // Random draws do not land on the boundary (touching: planar collision, spatial not).
        assert_eq!(planar, c < 0.0, "face {face} base {base:?} elbow {elbow:?} tip {tip:?}: clearance {c}");
        if !planar {
            free += 1;
            let d = (elbow - tip).normalize();
            if d.dot(&normal) < 0.5 {
                grazing_free += 1;
            }
            if placed_object_clearance(&placed, &object, &pose, f64::INFINITY) < 0.0 {
                default_refuses += 1;
            }
        }
    }
    assert!(
        cases > 5000 && free > 100 && grazing_free > 20 && default_refuses > 10,
        "{cases} {free} {grazing_free} {default_refuses}"
    );
}

#[test]
fn a_distal_link_accepted_on_its_contact_face_keeps_its_core_outside_the_object() {
    // The soundness argument of `MayLieOnContactFace` on the peg's prism (non-convex: the
    // shoulders and the cone): random segments from anywhere to a random point of a random
    // triangle; every one the rule accepts has its core outside the mesh (sampled), and the rule
    // accepts some that the default rule refuses.
    let built = crate::scenario::build(
        &crate::scenario::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/peg_planar_as_3d.toml"), &[])
            .unwrap()
            .scenario,
    )
    .unwrap();
    let object = ObjectCollision::new(&built.model.object, 0.0).unwrap();
    let mesh = object.mesh().clone();
    let pose = ObjectPose { position: Vector3::zeros(), rotation: Matrix3::identity() };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut accepted, mut only_on_face) = (0, 0);
    for _ in 0..3000 {
        let t = rng.random_range(0..mesh.triangles().len());
        let [a, b, c] = mesh.triangles()[t].map(|i| mesh.vertices()[i]);
        let (u, v) = (rng.random_range(0.05..0.9), rng.random_range(0.05..0.9));
        let (u, v) = if u + v > 0.95 { (0.95 - v, 0.95 - u) } else { (u, v) };
        let tip = a + (b - a) * u + (c - a) * v;
        let normal = mesh.normal(t).unwrap();
        let elbow = tip + random_point(&mut rng, 0.04);
        // A positive radius: a core of radius 0 that meets the surface has clearance 0 (touching).
        let radius = [0.001, 0.002, 0.004][rng.random_range(0..3)];
        let placed = placed_links(None, elbow, tip, radius);
        let contact = SurfacePoint { face: t, point: tip, normal };
        let clearance = placed_object_clearance_at(&placed, Some(&contact), &object, &pose, f64::INFINITY);
        if clearance < 0.0 {
            continue;
        }
        accepted += 1;
        for p in sample_segment(&elbow, &tip, 400).iter().take(400) {
            assert!(!mesh.contains(p), "{p:?} of {elbow:?} -> {tip:?} (triangle {t}) inside, clearance {clearance}");
        }
        if placed_object_clearance(&placed, &object, &pose, f64::INFINITY) < 0.0 {
            only_on_face += 1;
        }
    }
    assert!(accepted > 300 && only_on_face > 20, "{accepted} {only_on_face}");
}

#[test]
fn a_distal_link_in_the_contact_plane_or_near_another_face_collides() {
    // A cube of 8 cm, contact at the centre of its +x face, a distal capsule of 4 mm: started
    // 1 um outside the face's plane, 3 cm away along y (lying on the face): accepted by the
    // contact-face rule with the clearance of the nearest other face (+y, 1 cm from its start),
    // refused by the default rule (it sinks 4 mm into the face); started in the plane: -radius;
    // reaching a contact 6 mm (2 mm) from the +y face, from outside: clearance 6 mm (2 mm) less
    // the radius.
    let object = ObjectCollision::new(&cube_object(0.08), 0.0).unwrap();
    let pose = ObjectPose { position: Vector3::zeros(), rotation: Matrix3::identity() };
    let v = Vector3::new;
    let r = 0.004;
    let contact = SurfacePoint { face: 0, point: v(0.04, 0.0, 0.0), normal: Vector3::x() };
    let on_face = placed_links(None, v(0.04 + 1e-6, 0.03, 0.0), contact.point, r);
    let c = placed_object_clearance_at(&on_face, Some(&contact), &object, &pose, f64::INFINITY);
    assert!((c - (0.01 - r)).abs() < 1e-9, "{c}");
    assert!(placed_object_clearance(&on_face, &object, &pose, f64::INFINITY) < -0.0039);
    // Without the contact, the default rule.
    assert_eq!(
        placed_object_clearance_at(&on_face, None, &object, &pose, f64::INFINITY),
        placed_object_clearance(&on_face, &object, &pose, f64::INFINITY)
    );
    let in_plane = placed_links(None, v(0.04, 0.03, 0.0), contact.point, r);
    assert_eq!(placed_object_clearance_at(&in_plane, Some(&contact), &object, &pose, f64::INFINITY), -r);
    for (y, gap) in [(0.034, 0.006), (0.038, 0.002)] {
        let near_edge = SurfacePoint { face: 0, point: v(0.04, y, 0.0), normal: Vector3::x() };
        let reaching = placed_links(None, v(0.05, 0.0, 0.0), near_edge.point, r);
        let c = placed_object_clearance_at(&reaching, Some(&near_edge), &object, &pose, f64::INFINITY);
        assert!((c - (gap - r)).abs() < 1e-12, "{y}: {c}");
    }
}
