use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

use super::*;
use crate::rotation::from_rpy;

fn contact(position: Vector3<f64>, normal: Vector3<f64>, mu: f64) -> ContactFrame {
    ContactFrame { position, normal: normal.normalize(), mu }
}

fn metrics(contacts: &[ContactFrame], r: &Restriction, edges: usize) -> WrenchSpaceMetrics {
    wrench_space_metrics(contacts, &Vector3::zeros(), &Matrix3::identity(), r, edges).expect("metrics")
}

/// The `d`-subsets of `0..n`, each once.
fn for_each_subset(n: usize, d: usize, f: &mut dyn FnMut(&[usize])) {
    fn rec(n: usize, d: usize, start: usize, cur: &mut Vec<usize>, f: &mut dyn FnMut(&[usize])) {
        if cur.len() == d {
            f(cur);
            return;
        }
        for k in start..n {
            cur.push(k);
            rec(n, d, k + 1, cur, f);
            cur.pop();
        }
    }
    rec(n, d, 0, &mut Vec::new(), f);
}

/// The unit normal of the rows of `m` ((d - 1) x d) by cofactors, or `None` when they are
/// dependent.
fn cofactor_normal(m: &DMatrix<f64>) -> Option<DVector<f64>> {
    let d = m.ncols();
    let scale = m.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1e-300);
    let u = DVector::from_fn(d, |c, _| {
        let minor = m.clone().remove_column(c);
        let sign = if c % 2 == 0 { 1.0 } else { -1.0 };
        sign * minor.determinant()
    });
    (u.norm() > 1e-9 * scale.powi(d as i32 - 1)).then(|| u.normalize())
}

/// Brute force: every hyperplane through `d` of the points that has all of them on one side is a
/// facet's; epsilon is the least signed distance of the origin to them (0 if not positive).
fn brute_epsilon_hull(points: &[DVector<f64>]) -> f64 {
    let d = points[0].len();
    let mut best = f64::INFINITY;
    for_each_subset(points.len(), d, &mut |s| {
        let m = DMatrix::from_fn(d - 1, d, |r, c| points[s[r + 1]][c] - points[s[0]][c]);
        let Some(u) = cofactor_normal(&m) else { return };
        let h = u.dot(&points[s[0]]);
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, x), p| {
            let v = u.dot(p);
            (l.min(v), x.max(v))
        });
        if hi <= h + 1e-9 {
            best = best.min(h);
        } else if lo >= h - 1e-9 {
            best = best.min(-h);
        }
    });
    if best.is_finite() && best > 1e-9 { best } else { 0.0 }
}

/// Every sum of one point of `{0} U P_i` per contact.
fn minkowski_points(p: &PrimitiveWrenches) -> Vec<DVector<f64>> {
    let d = p.wrenches.iter().flatten().next().unwrap().len();
    let mut sums = vec![DVector::zeros(d)];
    for set in p.wrenches.iter().filter(|s| !s.is_empty()) {
        let mut next = Vec::new();
        for s in &sums {
            next.push(s.clone());
            for w in set {
                next.push(s + w);
            }
        }
        sums = next;
    }
    sums
}

/// Brute force of the L-infinity epsilon in space: the least support over the normals of every
/// `d - 1` of the pyramids' edge directions (a superset of the facet normals of the Minkowski sum).
fn brute_epsilon_linf_edges(p: &PrimitiveWrenches) -> f64 {
    let d = p.wrenches.iter().flatten().next().unwrap().len();
    let mut dirs = Vec::new();
    for s in p.wrenches.iter().filter(|s| !s.is_empty()) {
        for j in 0..s.len() {
            dirs.push(&s[(j + 1) % s.len()] - &s[j]);
            dirs.push(s[j].clone());
        }
    }
    let support =
        |u: &DVector<f64>| -> f64 { p.wrenches.iter().map(|s| s.iter().map(|w| u.dot(w)).fold(0.0, f64::max)).sum() };
    let mut best = f64::INFINITY;
    for_each_subset(dirs.len(), d - 1, &mut |s| {
        let m = DMatrix::from_fn(d - 1, d, |r, c| dirs[s[r]][c]);
        if let Some(u) = cofactor_normal(&m) {
            best = best.min(support(&u)).min(support(&-u));
        }
    });
    if best.is_finite() && best > 1e-9 { best } else { 0.0 }
}

fn antipodal(a: f64, mu: f64) -> Vec<ContactFrame> {
    vec![contact(Vector3::new(-a, 0.0, 0.0), -Vector3::x(), mu), contact(Vector3::new(a, 0.0, 0.0), Vector3::x(), mu)]
}

#[test]
fn two_antipodal_planar_contacts_match_the_closed_forms() {
    // Contacts at (-a, 0) and (a, 0), outward normals -x and +x, L = a. The primitive wrenches
    // (fx, fy, tau / L) are w1,2 = (1, +-mu, -+mu) and w3,4 = (-1, -+mu, -+mu).
    // L1: the tetrahedron w1..w4, centred on the origin; the maps (x, y, z) -> (-x, -y, z) and
    // (x, -y, -z) permute its vertices transitively, so its four faces are equidistant. The face
    // w1 w2 w3 has normal (w2 - w1) x (w3 - w1) ~ (mu, -1, -1), at distance
    // w1 . n / |n| = mu / sqrt(2 + mu^2). Its volume is |det(w2 - w1, w3 - w1, w4 - w1)| / 6
    // = 16 mu^2 / 6 = 8 mu^2 / 3.
    // L-infinity: conv{0, w1, w2} + conv{0, w3, w4} has the vertices w1..w4 and
    // (0, +-2 mu, 0), (0, 0, +-2 mu). The face through w1, w2, (0, 2 mu, 0), (0, 0, 2 mu) has the
    // normal (2 mu, 1, 1) and support 2 mu: distance 2 mu / sqrt(2 + 4 mu^2); the face through
    // w1, (0, 2 mu, 0), (0, 0, -2 mu) has the normal (0, 1, -1) and distance sqrt(2) mu, farther;
    // the symmetries carry these onto the rest, so eps_inf = 2 mu / sqrt(2 + 4 mu^2).
    for (a, mu) in [(0.03, 0.5), (0.01, 0.3), (0.2, 1.2)] {
        let m = metrics(&antipodal(a, mu), &Restriction::planar(), 8);
        assert_eq!(m.friction_pyramid_edges, 2);
        assert_eq!(m.primitive_wrenches, 4);
        assert!((m.torque_length_m - a).abs() < 1e-15);
        let e1 = mu / (2.0 + mu * mu).sqrt();
        let einf = 2.0 * mu / (2.0 + 4.0 * mu * mu).sqrt();
        assert!((m.epsilon_l1 - e1).abs() < 1e-9, "{} vs {e1}", m.epsilon_l1);
        assert!((m.epsilon_linf - einf).abs() < 1e-9, "{} vs {einf}", m.epsilon_linf);
        assert!((m.volume_l1 - 8.0 * mu * mu / 3.0).abs() < 1e-9, "{}", m.volume_l1);
        // And the brute forces agree.
        let p =
            primitive_wrenches(&antipodal(a, mu), &Vector3::zeros(), &Matrix3::identity(), &Restriction::planar(), 8)
                .unwrap();
        let points: Vec<DVector<f64>> = p.wrenches.iter().flatten().cloned().collect();
        assert!((brute_epsilon_hull(&points) - e1).abs() < 1e-9);
        assert!((brute_epsilon_hull(&minkowski_points(&p)) - einf).abs() < 1e-9);
    }
}

#[test]
fn three_planar_contacts_at_120_degrees_match_the_closed_form() {
    // Contacts on a circle of radius a at theta_i = 0, 120, 240 degrees, outward normals n_i
    // radial, L = a. With the tangent t_i = n_i turned by -90 degrees, f = -n_i +- mu t_i and
    // (rho x f)_z / L = -+mu: the wrenches lie on two triangles, z = -mu (at the angles
    // theta_i + pi + beta) and z = +mu (at theta_i + pi - beta), circumradius r = sqrt(1 + mu^2),
    // beta = atan(mu). The hull's facets are the two triangles (distance mu) and six side
    // triangles, which the symmetries (turns by 120 degrees; y -> -y with z -> -z) carry onto
    // each other. In a frame about the bisector of two bottom vertices, B0,1 = (r/2, -+r sqrt3/2,
    // -mu) and the top vertex between them T = (r c', r s', mu), c' = cos(pi/3 - 2 beta): the
    // normal (1, 0, q) with q = r (1/2 - c') / (2 mu) gives the distance
    // d = r (1 + 2 c') / 4 / sqrt(1 + q^2). So eps_1 = min(mu, d).
    for (a, mu, side) in [(0.02, 0.5, false), (0.05, 1.0, true)] {
        let contacts: Vec<ContactFrame> = (0..3)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / 3.0;
                let n = Vector3::new(t.cos(), t.sin(), 0.0);
                contact(n * a, n, mu)
            })
            .collect();
        let m = metrics(&contacts, &Restriction::planar(), 8);
        let r = (1.0f64 + mu * mu).sqrt();
        let beta = mu.atan();
        let c = (std::f64::consts::FRAC_PI_3 - 2.0 * beta).cos();
        let q = r * (0.5 - c) / (2.0 * mu);
        let d = r * (1.0 + 2.0 * c) / 4.0 / (1.0 + q * q).sqrt();
        assert_eq!(d < mu, side);
        let expected = mu.min(d);
        assert!((m.epsilon_l1 - expected).abs() < 1e-9, "{} vs {expected}", m.epsilon_l1);
        let p =
            primitive_wrenches(&contacts, &Vector3::zeros(), &Matrix3::identity(), &Restriction::planar(), 8).unwrap();
        assert!((brute_epsilon_hull(&minkowski_points(&p)) - m.epsilon_linf).abs() < 1e-9);
        assert!(m.epsilon_linf >= m.epsilon_l1);
    }
}

/// Random grasps: contacts near a sphere (or circle) with normals near the outward radial.
fn random_grasp(rng: &mut ChaCha8Rng, n: usize, planar: bool) -> Vec<ContactFrame> {
    (0..n)
        .map(|_| {
            let mut dir = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            if planar {
                dir.z = 0.0;
            }
            let dir = dir.normalize();
            let radius = 0.02 + 0.03 * rng.random::<f64>();
            let mut tilt =
                Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            if planar {
                tilt.z = 0.0;
            }
            contact(dir * radius, dir + tilt * 0.6, 0.4 + 0.6 * rng.random::<f64>())
        })
        .collect()
}

#[test]
fn planar_epsilons_match_the_brute_force_on_random_grasps() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut closed = 0;
    for case in 0..40 {
        let n = 2 + case % 3;
        let contacts = random_grasp(&mut rng, n, true);
        let r = Restriction::planar();
        let m = metrics(&contacts, &r, 8);
        let p = primitive_wrenches(&contacts, &Vector3::zeros(), &Matrix3::identity(), &r, 8).unwrap();
        let points: Vec<DVector<f64>> = p.wrenches.iter().flatten().cloned().collect();
        let b1 = brute_epsilon_hull(&points);
        let binf = brute_epsilon_hull(&minkowski_points(&p));
        assert!((m.epsilon_l1 - b1).abs() < 1e-6, "case {case}: {} vs {b1}", m.epsilon_l1);
        assert!((m.epsilon_linf - binf).abs() < 1e-6, "case {case}: {} vs {binf}", m.epsilon_linf);
        assert!(m.epsilon_linf >= m.epsilon_l1 - 1e-12);
        assert!((m.volume_l1 - hull_volume(&points, 3)).abs() < 1e-9 * (1.0 + m.volume_l1));
        closed += usize::from(b1 > 0.0);
    }
    assert!(closed >= 10, "only {closed} force-closure cases");
}

#[test]
fn spatial_epsilons_match_the_brute_force_on_random_grasps() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut closed = 0;
    for case in 0..6 {
        let contacts = random_grasp(&mut rng, 3, false);
        let r = Restriction::spatial();
        let com = Vector3::new(0.001, -0.002, 0.0015);
        let rot = from_rpy(&Vector3::new(0.3 * case as f64, -0.2, 0.5));
        for edges in [4, 6] {
            let m = wrench_space_metrics(&contacts, &com, &rot, &r, edges).unwrap();
            let p = primitive_wrenches(&contacts, &com, &rot, &r, edges).unwrap();
            let points: Vec<DVector<f64>> = p.wrenches.iter().flatten().cloned().collect();
            if edges == 6 {
                let b1 = brute_epsilon_hull(&points);
                assert!((m.epsilon_l1 - b1).abs() < 1e-6, "case {case}: {} vs {b1}", m.epsilon_l1);
                let v = hull_volume(&points, 6);
                assert!((m.volume_l1 - v).abs() < 1e-9 * (1.0 + v), "{} vs {v}", m.volume_l1);
                closed += usize::from(b1 > 0.0);
            } else {
                let binf = brute_epsilon_linf_edges(&p);
                assert!((m.epsilon_linf - binf).abs() < 1e-6, "case {case}: {} vs {binf}", m.epsilon_linf);
            }
            assert!(m.epsilon_linf >= m.epsilon_l1 - 1e-12);
        }
    }
    assert!(closed >= 2, "only {closed} force-closure cases");
}

#[test]
fn turning_the_whole_scene_leaves_the_metrics_unchanged() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (n, planar) in [(3, false), (4, false), (3, true)] {
        let contacts = random_grasp(&mut rng, n, planar);
        let com = Vector3::new(0.002, 0.001, if planar { 0.0 } else { -0.001 });
        let rot0 = from_rpy(&Vector3::new(0.1, 0.2, -0.3));
        let (r0, q) = if planar {
            (Restriction::planar(), from_rpy(&Vector3::new(0.7, -1.1, 2.3)))
        } else {
            (Restriction::spatial(), from_rpy(&Vector3::new(-0.4, 0.9, 1.7)))
        };
        let r1 = if planar { Restriction::plane(&q) } else { Restriction::spatial() };
        let turned: Vec<ContactFrame> = contacts
            .iter()
            .map(|c| ContactFrame { position: q * c.position, normal: q * c.normal, mu: c.mu })
            .collect();
        let a = wrench_space_metrics(&contacts, &com, &rot0, &r0, 8).unwrap();
        let b = wrench_space_metrics(&turned, &(q * com), &(q * rot0), &r1, 8).unwrap();
        for (x, y) in [(a.epsilon_l1, b.epsilon_l1), (a.epsilon_linf, b.epsilon_linf), (a.volume_l1, b.volume_l1)] {
            assert!((x - y).abs() < 1e-9 * (1.0 + x.abs()), "{x} vs {y}");
        }
    }
}

#[test]
fn no_force_closure_gives_zero() {
    // Frictionless antipodal contacts cannot resist a sideways force.
    let m = metrics(&antipodal(0.03, 0.0), &Restriction::planar(), 8);
    assert_eq!((m.epsilon_l1, m.epsilon_linf, m.volume_l1), (0.0, 0.0, 0.0));
    // Two fingers pushing from the same side: every primitive wrench has fx = 1, a flat space.
    let same = [
        contact(Vector3::new(-0.03, 0.01, 0.0), -Vector3::x(), 0.5),
        contact(Vector3::new(-0.03, -0.01, 0.0), -Vector3::x(), 0.5),
    ];
    let m = metrics(&same, &Restriction::planar(), 8);
    assert_eq!((m.epsilon_l1, m.epsilon_linf, m.volume_l1), (0.0, 0.0, 0.0));
    // Two contacts in space: no grip about the line through them.
    let two = [
        contact(Vector3::new(-0.03, 0.0, 0.0), -Vector3::x(), 0.8),
        contact(Vector3::new(0.03, 0.0, 0.0), Vector3::x(), 0.8),
    ];
    let m = metrics(&two, &Restriction::spatial(), 8);
    assert_eq!((m.epsilon_l1, m.epsilon_linf), (0.0, 0.0));
    assert_eq!(m.primitive_wrenches, 16);
}

#[test]
fn hull_volumes_of_known_polytopes() {
    // The unit 4-cube (many coplanar points), the 6-D cross-polytope (2^6 / 6!), a 5-D simplex
    // with points inside it.
    let cube: Vec<DVector<f64>> = (0..16).map(|b: usize| DVector::from_fn(4, |i, _| ((b >> i) & 1) as f64)).collect();
    assert!((hull_volume(&cube, 4) - 1.0).abs() < 1e-12);
    let cross: Vec<DVector<f64>> = (0..12)
        .map(|k| {
            let mut v = DVector::zeros(6);
            v[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
            v
        })
        .collect();
    assert!((hull_volume(&cross, 6) - 64.0 / 720.0).abs() < 1e-12);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let simplex: Vec<DVector<f64>> = (0..6).map(|_| DVector::from_fn(5, |_, _| rng.random::<f64>())).collect();
    let edges = DMatrix::from_fn(5, 5, |r, c| simplex[r + 1][c] - simplex[0][c]);
    let expected = edges.determinant().abs() / 120.0;
    let mut with_inside = simplex.clone();
    for _ in 0..4 {
        let w: Vec<f64> = (0..6).map(|_| rng.random::<f64>()).collect();
        let sum: f64 = w.iter().sum();
        with_inside.push(simplex.iter().zip(&w).fold(DVector::zeros(5), |a, (p, wi)| a + p * (wi / sum)));
    }
    assert!((hull_volume(&with_inside, 5) - expected).abs() < 1e-12, "{}", hull_volume(&with_inside, 5));
    // A flat set has no volume.
    let flat: Vec<DVector<f64>> = cube.iter().map(|p| DVector::from_vec(vec![p[0], p[1], p[2], 0.5])).collect();
    assert_eq!(hull_volume(&flat, 4), 0.0);
}
