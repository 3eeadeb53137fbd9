use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector2, Vector3};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

use super::*;
use crate::rotation::from_rpy;

const SRC: MeshSource = MeshSource { field: "object.shape.file", file: "test.obj" };
const PEG16: &[u8] = include_bytes!("../../../data/objects/factory_pegs/factory_round_peg_16mm_loose.obj");
const PEG8: &[u8] = include_bytes!("../../../data/objects/factory_pegs/factory_round_peg_8mm_loose.obj");
const SUGAR: &[u8] = include_bytes!("../../../data/objects/ycb/004_sugar_box_textured.obj");

/// A box `[0, a] x [0, b] x [0, c]` moved by `o`: 8 vertices, 12 outward triangles.
fn box_parts(size: Vector3<f64>, o: Vector3<f64>) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let v: Vec<Vector3<f64>> = (0..8)
        .map(|k| {
            o + Vector3::new((k & 1) as f64 * size.x, ((k >> 1) & 1) as f64 * size.y, ((k >> 2) & 1) as f64 * size.z)
        })
        .collect();
    // Quads counter-clockwise from outside: -z, +z, -y, +y, -x, +x.
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    (v, t)
}

/// A regular `n`-gon prism (circumradius `r`, first vertex on +x) from z = 0 to z = h, the caps
/// fanned from their centres.
fn prism_parts(n: usize, r: f64, h: f64) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let mut v = vec![Vector3::zeros(), Vector3::new(0.0, 0.0, h)];
    for k in 0..n {
        let a = 2.0 * PI * k as f64 / n as f64;
        v.push(Vector3::new(r * a.cos(), r * a.sin(), 0.0));
        v.push(Vector3::new(r * a.cos(), r * a.sin(), h));
    }
    let mut t = Vec::new();
    for k in 0..n {
        let (b0, t0) = (2 + 2 * k, 3 + 2 * k);
        let (b1, t1) = (2 + 2 * ((k + 1) % n), 3 + 2 * ((k + 1) % n));
        t.push([0, b1, b0]);
        t.push([1, t0, t1]);
        t.push([b0, b1, t1]);
        t.push([b0, t1, t0]);
    }
    (v, t)
}

fn mesh(parts: (Vec<Vector3<f64>>, Vec<[usize; 3]>)) -> TriMesh {
    TriMesh::new(parts.0, parts.1, SRC).unwrap()
}

fn obj_text(v: &[Vector3<f64>], t: &[[usize; 3]]) -> String {
    let mut s = String::from("mtllib missing.mtl\no solid\n");
    for p in v {
        s += &format!("v {:e} {:e} {:e}\n", p.x, p.y, p.z);
    }
    for f in t {
        s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    s
}

fn stl_binary(v: &[Vector3<f64>], t: &[[usize; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend((t.len() as u32).to_le_bytes());
    for f in t {
        b.extend([0f32; 3].iter().flat_map(|x| x.to_le_bytes()));
        for &i in f {
            b.extend(v[i].iter().flat_map(|x| (*x as f32).to_le_bytes()));
        }
        b.extend([0u8; 2]);
    }
    b
}

fn stl_ascii(v: &[Vector3<f64>], t: &[[usize; 3]]) -> String {
    let mut s = String::from("solid test\n");
    for f in t {
        s += "  facet normal 0 0 0\n    outer loop\n";
        for &i in f {
            s += &format!("      vertex {} {} {}\n", v[i].x as f32, v[i].y as f32, v[i].z as f32);
        }
        s += "    endloop\n  endfacet\n";
    }
    s + "endsolid test\n"
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn box_mass_properties_are_exact() {
    let (a, b, c) = (0.03, 0.05, 0.02);
    let o = Vector3::new(0.1, -0.2, 0.05);
    let m = mesh(box_parts(Vector3::new(a, b, c), o));
    let rho = 2700.0;
    let p = m.mass_properties(rho);
    let mass = rho * a * b * c;
    assert!(rel(p.volume, a * b * c) < 1e-13);
    assert!(rel(p.mass, mass) < 1e-13);
    assert!((p.com - (o + Vector3::new(a, b, c) / 2.0)).norm() < 1e-15);
    let exact = Matrix3::from_diagonal(&Vector3::new(b * b + c * c, a * a + c * c, a * a + b * b)) * (mass / 12.0);
    assert!((p.inertia - exact).amax() < 1e-12 * exact.amax(), "{} vs {exact}", p.inertia);
    // Parallel axis about a corner: I + m (|d|² I - d dᵀ).
    let d = Vector3::new(a, b, c) / 2.0;
    let corner = m.inertia_about(mass, &o);
    let expect = exact + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass;
    assert!((corner - expect).amax() < 1e-12 * expect.amax());
    assert!(rel(m.surface_area(), 2.0 * (a * b + b * c + a * c)) < 1e-13);
    assert_eq!(m.triangle_count(), 12);
    assert_eq!(m.edges().len(), 18);
}

#[test]
fn prism_is_exact_and_converges_to_the_cylinder_at_second_order() {
    let (r, h, rho) = (0.008, 0.05, 8000.0);
    let mut errors = Vec::new();
    for n in [16usize, 32, 64, 128, 256] {
        let m = mesh(prism_parts(n, r, h));
        let p = m.mass_properties(rho);
        let wedge = 2.0 * PI / n as f64;
        // Exact regular prism: area n/2 r² sin(2 pi/n); polar moment per unit area r² (2 + cos(2 pi/n)) / 6.
        let volume = 0.5 * n as f64 * r * r * wedge.sin() * h;
        assert!(rel(p.volume, volume) < 1e-12, "n = {n}");
        let mass = rho * volume;
        let izz = mass * r * r * (2.0 + wedge.cos()) / 6.0;
        let ixx = 0.5 * izz + mass * h * h / 12.0;
        assert!(
            rel(p.inertia[(2, 2)], izz) < 1e-12
                && rel(p.inertia[(0, 0)], ixx) < 1e-12
                && rel(p.inertia[(1, 1)], ixx) < 1e-12
        );
        assert!(p.inertia[(0, 1)].abs() < 1e-12 * izz && p.inertia[(0, 2)].abs() < 1e-12 * izz);
        assert!((p.com - Vector3::new(0.0, 0.0, h / 2.0)).norm() < 1e-15);
        // Against the cylinder: volume pi r² h, Izz = m r²/2 (mass of the cylinder).
        let cyl_volume = PI * r * r * h;
        let cyl_izz = rho * cyl_volume * r * r / 2.0;
        errors.push((n, rel(p.volume, cyl_volume), rel(p.inertia[(2, 2)], cyl_izz)));
    }
    for w in errors.windows(2) {
        let (n, ev, ei) = w[0];
        let (_, ev2, ei2) = w[1];
        // Halving the facet angle divides the error by 4 (O(1/n²)): volume error ~ (2 pi²/3)/n².
        assert!((ev / ev2 - 4.0).abs() < 0.1, "volume order at n = {n}: {}", ev / ev2);
        assert!((ei / ei2 - 4.0).abs() < 0.1, "inertia order at n = {n}: {}", ei / ei2);
        // Leading terms: volume (2 pi²/3)/n², Izz (with the cylinder's own mass) (4 pi²/3)/n².
        if n >= 64 {
            assert!(rel(ev * (n * n) as f64, 2.0 * PI * PI / 3.0) < 0.01, "n = {n}");
            assert!(rel(ei * (n * n) as f64, 4.0 * PI * PI / 3.0) < 0.01, "n = {n}");
        }
    }
}

#[test]
fn rigid_motion_rotates_the_tensor() {
    let parts = prism_parts(7, 0.02, 0.1);
    let base = mesh(parts.clone());
    let rot = from_rpy(&Vector3::new(0.3, -0.7, 1.1));
    let t = Vector3::new(0.5, -0.25, 0.125);
    // Built from the moved vertices, an independent computation.
    let moved = mesh((parts.0.iter().map(|v| rot * v + t).collect(), parts.1));
    let (p, q) = (base.mass_properties(1000.0), moved.mass_properties(1000.0));
    assert!(rel(q.volume, p.volume) < 1e-12);
    assert!((q.com - (rot * p.com + t)).norm() < 1e-14);
    let expect = rot * p.inertia * rot.transpose();
    assert!((q.inertia - expect).amax() < 1e-11 * expect.amax());
    // Products of inertia are non-zero here (the test would not see a dropped product).
    assert!(q.inertia[(0, 1)].abs() > 1e-3 * q.inertia.amax());
    let tr = base.transformed(&rot, &t).mass_properties(1000.0);
    assert!((tr.inertia - q.inertia).amax() < 1e-11 * expect.amax() && (tr.com - q.com).norm() < 1e-14);
}

#[test]
fn file_formats_agree() {
    let parts = prism_parts(12, 0.02, 0.03);
    let direct = mesh(parts.clone());
    let obj = TriMesh::from_obj_bytes(obj_text(&parts.0, &parts.1).as_bytes(), 1.0, SRC).unwrap();
    assert_eq!(obj.triangle_count(), 48);
    assert!(rel(obj.volume(), direct.volume()) < 1e-12);
    // Two groups with their own copies of the shared vertices, in mm: merged and welded.
    let half = parts.1.len() / 2;
    let mm: Vec<Vector3<f64>> = parts.0.iter().map(|v| v * 1000.0).collect();
    let mut two = obj_text(&mm, &parts.1[..half]);
    two += "g second\n";
    let n = mm.len();
    for p in &mm {
        two += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for f in &parts.1[half..] {
        two += &format!("f {} {} {}\n", f[0] + n + 1, f[1] + n + 1, f[2] + n + 1);
    }
    let grouped = TriMesh::from_obj_bytes(two.as_bytes(), 1e-3, SRC).unwrap();
    assert_eq!(grouped.vertices().len(), direct.vertices().len());
    assert!(rel(grouped.volume(), direct.volume()) < 1e-12);
    // STL stores f32 corners: agreement to f32 precision.
    for bytes in [stl_binary(&parts.0, &parts.1), stl_ascii(&parts.0, &parts.1).into_bytes()] {
        let s = TriMesh::from_stl_bytes(&bytes, 1.0, SRC).unwrap();
        assert_eq!(s.triangle_count(), 48);
        assert_eq!(s.vertices().len(), direct.vertices().len());
        assert!(rel(s.volume(), direct.volume()) < 1e-6);
        let (a, b) = (s.mass_properties(1.0).inertia, direct.mass_properties(1.0).inertia);
        assert!((a - b).amax() < 1e-6 * b.amax());
    }
    // A quad face is fan-triangulated.
    let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
                f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
    let cube = TriMesh::from_obj_bytes(quad.as_bytes(), 0.01, SRC).unwrap();
    assert!(rel(cube.volume(), 1e-6) < 1e-12);
    assert_eq!(MeshFormat::from_path("a/b.OBJ"), Some(MeshFormat::Obj));
    assert_eq!(MeshFormat::from_path("b.stl"), Some(MeshFormat::Stl));
    assert_eq!(MeshFormat::from_path("b.ply"), None);
}

#[test]
fn welding_and_collapsed_triangles() {
    let (mut v, mut t) = box_parts(Vector3::new(0.02, 0.03, 0.04), Vector3::zeros());
    // Unshare every corner with a perturbation far below the weld tolerance.
    let mut split = Vec::new();
    for (k, tri) in t.iter_mut().enumerate() {
        for i in tri.iter_mut() {
            split.push(v[*i] + Vector3::new(1e-13, -1e-13, 0.0) * ((k % 3) as f64));
            *i = split.len() - 1;
        }
    }
    // A collapsed triangle (two equal corners) is dropped.
    t.push([0, 0, 5]);
    v = split;
    let m = TriMesh::new(v, t, SRC).unwrap();
    assert_eq!(m.vertices().len(), 8);
    assert_eq!(m.dropped_triangles(), 1);
    assert!(rel(m.volume(), 0.02 * 0.03 * 0.04) < 1e-9);
}

fn err(r: Result<TriMesh, Error>) -> String {
    let e = r.unwrap_err();
    assert!(matches!(e, Error::InvalidField { ref field, .. } if field == "object.shape.file"), "{e}");
    let s = e.to_string();
    assert!(s.contains("test.obj"), "{s}");
    s
}

#[test]
fn bad_meshes_are_errors_naming_the_element() {
    let (v, t) = box_parts(Vector3::new(0.02, 0.03, 0.04), Vector3::zeros());
    let open = err(TriMesh::new(v.clone(), t[1..].to_vec(), SRC));
    assert!(open.contains("open") && open.contains("3 edges"), "{open}");
    let mut dup = t.clone();
    dup.push(t[0]);
    let s = err(TriMesh::new(v.clone(), dup, SRC));
    assert!(s.contains("non-manifold") && s.contains("3 triangles"), "{s}");
    let mut flipped_one = t.clone();
    flipped_one[3].swap(1, 2);
    let s = err(TriMesh::new(v.clone(), flipped_one, SRC));
    assert!(s.contains("inconsistent orientation") && s.contains("triangles 2 and 3"), "{s}");
    let inward: Vec<[usize; 3]> = t.iter().map(|f| [f[0], f[2], f[1]]).collect();
    let s = err(TriMesh::new(v.clone(), inward, SRC));
    assert!(s.contains("inward") && s.contains("flip"), "{s}");
    let mut nan = v.clone();
    nan[5].y = f64::NAN;
    assert!(err(TriMesh::new(nan, t.clone(), SRC)).contains("vertex 5"));
    assert!(err(TriMesh::new(v.clone(), vec![], SRC)).contains("no triangles"));
    assert!(err(TriMesh::new(v.clone(), vec![[0, 1, 8]], SRC)).contains("triangle 0 refers"));
    // A sliver: a collinear corner added on an edge and a triangle over it.
    let mut vs = v.clone();
    vs.push((v[0] + v[1]) / 2.0);
    let mut ts = t.clone();
    ts.push([0, 8, 1]);
    assert!(err(TriMesh::new(vs, ts, SRC)).contains("zero area"));
    // OBJ: line numbers.
    let text = obj_text(&v, &t);
    let nan_line = text.replacen("v 0e0 0e0 0e0", "v 0 nan 0", 1);
    let s = err(TriMesh::from_obj_bytes(nan_line.as_bytes(), 1.0, SRC));
    assert!(s.contains("line 3") && s.contains("vertex 0"), "{s}");
    let bad_face = format!("{text}f 1 2 99\n");
    let s = err(TriMesh::from_obj_bytes(bad_face.as_bytes(), 1.0, SRC));
    assert!(s.contains(&format!("line {}", text.lines().count() + 1)) && s.contains("`99`"), "{s}");
    assert!(err(TriMesh::from_obj_bytes(b"v 0 0 0\nv 1 0 0\n", 1.0, SRC)).contains("no triangles"));
    assert!(err(TriMesh::from_obj_bytes(&[0xff, 0xfe, 0x00], 1.0, SRC)).contains("not UTF-8"));
    assert!(err(TriMesh::from_obj_bytes(text.as_bytes(), 0.0, SRC)).contains("scale"));
    assert!(err(TriMesh::from_stl_bytes(b"solid x\n facet normal 0 0 0\n", 1.0, SRC)).contains("STL"));
    assert!(err(TriMesh::from_stl_bytes(&[1, 2, 3], 1.0, SRC)).contains("STL"));
    let mut open_stl = stl_binary(&v, &t[1..]);
    open_stl[80] = 11;
    assert!(err(TriMesh::from_stl_bytes(&open_stl, 1.0, SRC)).contains("open"));
}

#[test]
fn published_meshes_volumes() {
    let src = MeshSource { field: "f", file: "peg" };
    let peg = TriMesh::from_obj_bytes(PEG16, 1.0, src).unwrap();
    assert_eq!(peg.triangle_count(), 1152);
    // MANIFEST.md: 1.0016e-5 m³, length 0.05 m, axis +z from the bottom face's centre.
    assert!(rel(peg.volume(), 1.0016e-5) < 1e-4, "{}", peg.volume());
    let (lo, hi) = peg.bounds();
    assert!((hi.z - lo.z - 0.05).abs() < 1e-9 && lo.z.abs() < 1e-9);
    assert!(peg.centroid().xy().norm() < 1e-6 && (peg.centroid().z - 0.025).abs() < 1e-3);
    let peg8 = TriMesh::from_obj_bytes(PEG8, 1.0, src).unwrap();
    assert!(rel(peg8.volume(), 2.498e-6) < 1e-3, "{}", peg8.volume());
    let sugar = TriMesh::from_obj_bytes(SUGAR, 1.0, src).unwrap();
    assert_eq!(sugar.triangle_count(), 16384);
    assert_eq!(sugar.vertices().len(), 8194);
    assert!((sugar.volume() * 1e6 - 637.9).abs() < 0.05, "{} cm³", sugar.volume() * 1e6);
    // 0.514 kg: the principal moments are near Drake's SDF values, which are those of an
    // approximating box (0.0867 x 0.1703 x 0.0391 m), not of this mesh: a sanity check only
    // (measured: 0.000406, 0.001359, 0.001623 kg m², 4-11 % below).
    eprintln!(
        "volumes: peg 16 mm {:.6e} m³, peg 8 mm {:.6e} m³, sugar box {:.4} cm³",
        peg.volume(),
        peg8.volume(),
        sugar.volume() * 1e6
    );
    let p = sugar.mass_properties(0.514 / sugar.volume());
    let mut eig = nalgebra::SymmetricEigen::new(p.inertia).eigenvalues.as_slice().to_vec();
    eig.sort_by(f64::total_cmp);
    for (got, sdf) in eig.iter().zip([0.000455, 0.001418, 0.001699]) {
        assert!(rel(*got, sdf) < 0.15, "{eig:?}");
    }
}

#[test]
fn closest_point_matches_brute_force_and_geometry() {
    let m = mesh(box_parts(Vector3::new(0.02, 0.03, 0.04), Vector3::zeros()));
    let q = m.closest_point(&Vector3::new(0.005, 0.01, 0.043));
    assert!((q.distance - 0.003).abs() < 1e-15 && (q.normal - Vector3::z()).norm() < 1e-15);
    assert!((q.point - Vector3::new(0.005, 0.01, 0.04)).norm() < 1e-15);
    let inside = m.closest_point(&Vector3::new(0.019, 0.01, 0.02));
    assert!((inside.distance - 0.001).abs() < 1e-15 && (inside.normal - Vector3::x()).norm() < 1e-15);
    let corner = m.closest_point(&Vector3::new(0.03, 0.04, 0.05));
    assert!((corner.distance - (3e-4f64).sqrt()).abs() < 1e-15);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let src = MeshSource { field: "f", file: "sugar" };
    let sugar = TriMesh::from_obj_bytes(SUGAR, 1.0, src).unwrap();
    let peg = TriMesh::from_obj_bytes(PEG16, 1.0, src).unwrap();
    for target in [&sugar, &peg] {
        let (lo, hi) = target.bounds();
        for _ in 0..200 {
            let f = Vector3::new(rng.random_range(-0.2..1.2), rng.random_range(-0.2..1.2), rng.random_range(-0.2..1.2));
            let p = lo + (hi - lo).component_mul(&f);
            let (a, b) = (target.closest_point(&p), target.closest_point_brute_force(&p));
            assert_eq!(a, b);
        }
    }
}

#[test]
fn sharp_edges_of_a_faceted_cylinder() {
    let (r, h) = (0.008, 0.05);
    let m = mesh(prism_parts(64, r, h));
    // 64 rim edges on each cap are at 90 degrees; the side (5.6 degrees) and the fans (0) are smooth.
    assert_eq!(m.sharp_edges().len(), 128);
    let side = m.edges().iter().filter(|e| (e.dihedral_rad.to_degrees() - 5.625).abs() < 1e-9).count();
    assert_eq!(side, 64);
    // A point on the side at height z is min(z, h - z) from the rims.
    let p = Vector3::new(r, 0.0, 0.012);
    assert!((m.sharp_edge_clearance(&p) - 0.012).abs() < 1e-15);
    let mut m2 = m.clone();
    m2.set_sharp_edge_angle(1f64.to_radians());
    assert_eq!(m2.sharp_edges().len(), 192);
    assert!((m2.sharp_edge_clearance(&p) - 0.0).abs() < 1e-15);
}

#[test]
fn point_on_triangle_round_trip() {
    let m = mesh(prism_parts(9, 0.02, 0.03));
    for t in 0..m.triangle_count() {
        let (o, u, v) = m.triangle_frame(t).unwrap();
        assert!((u.cross(&v) - m.normal(t).unwrap()).norm() < 1e-12);
        let p = m.point_on_triangle(t, &Vector2::new(0.0, 0.0)).unwrap();
        assert!((p - o).norm() < 1e-15);
        let q = m.closest_point(&(p + m.normal(t).unwrap() * 1e-4));
        assert_eq!(q.triangle, t);
        assert!(m.point_on_triangle(t, &Vector2::new(1.0, 0.0)).is_none());
    }
}

/// Area-weighted uniform random surface points.
fn random_surface_points(m: &TriMesh, count: usize, rng: &mut ChaCha8Rng) -> Vec<Vector3<f64>> {
    let total = m.surface_area();
    let mut cumulative = Vec::new();
    let mut acc = 0.0;
    for t in 0..m.triangle_count() {
        acc += m.area(t).unwrap() / total;
        cumulative.push(acc);
    }
    (0..count)
        .map(|_| {
            let x: f64 = rng.random_range(0.0..1.0);
            let t = cumulative.partition_point(|&c| c < x).min(m.triangle_count() - 1);
            let [a, b, c] = m.triangles()[t].map(|i| m.vertices()[i]);
            let (mut s, mut w): (f64, f64) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
            if s + w > 1.0 {
                (s, w) = (1.0 - s, 1.0 - w);
            }
            a + (b - a) * s + (c - a) * w
        })
        .collect()
}

#[test]
fn sampling_spacing_coverage_and_clearance() {
    let src = MeshSource { field: "f", file: "peg" };
    let peg = TriMesh::from_obj_bytes(PEG16, 1.0, src).unwrap();
    let (spacing, clearance) = (0.002, 0.005);
    let samples = peg.sample_surface(spacing, clearance).unwrap();
    assert!(samples.len() > 50, "{}", samples.len());
    assert_eq!(samples, peg.sample_surface(spacing, clearance).unwrap());
    let mut min_pair = f64::INFINITY;
    for (i, a) in samples.iter().enumerate() {
        assert!(a.edge_clearance >= clearance && (peg.sharp_edge_clearance(&a.point) - a.edge_clearance).abs() == 0.0);
        assert!(peg.closest_point(&a.point).distance < 1e-12);
        for b in &samples[i + 1..] {
            min_pair = min_pair.min((a.point - b.point).norm());
        }
    }
    assert!(min_pair >= spacing, "closest pair {min_pair} m");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut worst: f64 = 0.0;
    let mut tested = 0;
    for p in random_surface_points(&peg, 4000, &mut rng) {
        if peg.sharp_edge_clearance(&p) < clearance + spacing / 4.0 {
            continue;
        }
        tested += 1;
        let nearest = samples.iter().map(|s| (s.point - p).norm()).fold(f64::INFINITY, f64::min);
        worst = worst.max(nearest);
    }
    assert!(tested > 500, "{tested}");
    assert!(worst <= 1.25 * spacing, "a surface point {worst} m from the nearest sample");
    eprintln!(
        "peg: {} samples at spacing {spacing} m: closest pair {min_pair:.6} m, farthest surface point {worst:.6} m ({tested} tested)",
        samples.len()
    );
    assert!(peg.sample_surface(0.0, 0.005).is_err());
    assert!(peg.sample_surface(0.001, f64::NAN).is_err());
    assert!(peg.sample_surface(1e-7, 0.0).is_err());
}

#[test]
fn closest_point_timing_on_the_sugar_box() {
    let sugar = TriMesh::from_obj_bytes(SUGAR, 1.0, MeshSource { field: "f", file: "sugar" }).unwrap();
    let (lo, hi) = sugar.bounds();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let points: Vec<Vector3<f64>> = (0..1000)
        .map(|_| {
            lo + (hi - lo).component_mul(&Vector3::new(
                rng.random_range(0.0..1.0),
                rng.random_range(0.0..1.0),
                rng.random_range(0.0..1.0),
            ))
        })
        .collect();
    let start = std::time::Instant::now();
    let total: f64 = points.iter().map(|p| sugar.closest_point(p).distance).sum();
    let elapsed = start.elapsed();
    eprintln!("1000 closest-point queries on the sugar box (16384 triangles): {elapsed:?}");
    assert!(total.is_finite() && total > 0.0);
    let start = std::time::Instant::now();
    let samples = sugar.sample_surface(0.005, DEFAULT_EDGE_CLEARANCE_M).unwrap();
    eprintln!(
        "sugar box: {} sharp edges (> 20 deg), {} samples at 5 mm spacing and 5 mm clearance in {:?}",
        sugar.sharp_edges().len(),
        samples.len(),
        start.elapsed()
    );
    assert!(!samples.is_empty());
    for (i, a) in samples.iter().enumerate() {
        assert!(a.edge_clearance >= DEFAULT_EDGE_CLEARANCE_M);
        assert!(samples[i + 1..].iter().all(|b| (a.point - b.point).norm() >= 0.005));
    }
}

/// A spatial test scenario (not a built-in): the three 3-joint fingers of `three_finger_prism`
/// holding the Factory 16 mm peg upright, contacts on its side at mid-length, 120 degrees apart.
const PEG_SCENARIO: &str = r#"
name = "three_fingers_peg16_test"
dimension = "spatial"
gravity = [0.0, 0.0, -9.81]

[hand]
line_density = 1.0

[[hand.fingers]]
name = "f30"
base = [0.04330127018922193, 0.025, 0.0]
base_rotation = [0.0, -1.5707963267948966, 0.5235987755982988]
elbow = "negative"
links = [
  { length = 0.01, axis = [0.0, 0.0, 1.0] },
  { length = 0.065, axis = [0.0, 1.0, 0.0] },
  { length = 0.035, axis = [0.0, 1.0, 0.0] },
]

[[hand.fingers]]
name = "f150"
base = [-0.04330127018922193, 0.025, 0.0]
base_rotation = [0.0, -1.5707963267948966, 2.6179938779914944]
elbow = "negative"
links = [
  { length = 0.01, axis = [0.0, 0.0, 1.0] },
  { length = 0.065, axis = [0.0, 1.0, 0.0] },
  { length = 0.035, axis = [0.0, 1.0, 0.0] },
]

[[hand.fingers]]
name = "f270"
base = [0.0, -0.05, 0.0]
base_rotation = [0.0, -1.5707963267948966, 4.71238898038469]
elbow = "negative"
links = [
  { length = 0.01, axis = [0.0, 0.0, 1.0] },
  { length = 0.065, axis = [0.0, 1.0, 0.0] },
  { length = 0.035, axis = [0.0, 1.0, 0.0] },
]

[object]
density = 8000.0
shape = { kind = "mesh", file = "objects/factory_pegs/factory_round_peg_16mm_loose.obj" }
pose = { position = [0.0, 0.0, 0.07] }

[grasp]
internal_force = 5.0
mu = 0.5
contacts = [
  { point = [0.006928203230275509, 0.004, 0.025] },
  { point = [-0.006928203230275509, 0.004, 0.025] },
  { point = [0.0, -0.008, 0.025] },
]

[task]
point = [0.0, 0.0, 0.0]
precision_axis = "x"

[analysis]
convention = { kind = "time_scaled", time_unit_s = 0.01 }
"#;

fn peg_scenario(overrides: &[&str]) -> Result<crate::scenario::BuiltScenario, String> {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let mut s = crate::scenario::parse("peg_test.toml", PEG_SCENARIO, &ov).map_err(|e| e.to_string())?;
    s.assets = crate::scenario::assets::AssetRoot::Builtin;
    crate::scenario::build(&s).map_err(|e| e.to_string())
}

#[test]
fn peg_scenario_builds_and_analyses() {
    use crate::analysis::analyze;
    let b = peg_scenario(&[]).unwrap();
    let o = &b.model.object;
    let crate::object::Shape::Mesh(m) = &o.shape else { panic!("a mesh") };
    // 8000 kg/m³ x 1.0016e-5 m³ = 0.0801 kg (MANIFEST.md); the object frame is at the centroid.
    assert!(rel(o.mass, 0.0801) < 1e-3, "{}", o.mass);
    assert!(m.centroid().norm() < 1e-15);
    assert!((b.com_in_shape - TriMesh::from_obj_bytes(PEG16, 1.0, SRC).unwrap().centroid()).norm() < 1e-15);
    for (k, c) in b.model.contacts.iter().enumerate() {
        // Projected from the design radius 8 mm onto the facets (radius 7.99 mm): a few micrometres.
        assert!(b.contact_projection_m[k] > 0.0 && b.contact_projection_m[k] < 2e-5, "{:?}", b.contact_projection_m);
        let radial = Vector3::new(c.surface.point.x, c.surface.point.y, 0.0).normalize();
        assert!(c.surface.normal.dot(&radial) > 0.99, "contact {k}: normal {}", c.surface.normal);
    }
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    assert!(a.feasible, "{:?}", a.reasons);
    let c = a.condition_number.unwrap();
    assert!(c.is_finite() && c >= 1.0, "{c}");
    eprintln!("three fingers on the 16 mm peg: c = {c}");
    // The resolved scenario (mass from density, full inertia tensor written back) rebuilds the
    // same model.
    let text = toml::to_string(&b.resolved).unwrap();
    let mut s2 = crate::scenario::parse("resolved.toml", &text, &[]).unwrap();
    s2.assets = crate::scenario::assets::AssetRoot::Builtin;
    let b2 = crate::scenario::build(&s2).unwrap();
    assert_eq!(b2.resolved, b.resolved);
    assert_eq!(b2.model.object.inertia, b.model.object.inertia);
    assert_eq!(b.resolved.object.inertia.as_ref().map(Vec::len), Some(6));
    let a2 = analyze(&b2.model, &b2.pose, &b2.analysis_options());
    assert_eq!(a2.condition_number, a.condition_number);
}

#[test]
fn peg_scenario_options_and_errors() {
    let by_density = peg_scenario(&[]).unwrap();
    let text = PEG_SCENARIO.replace("density = 8000.0", "mass = 0.0801");
    let mut s = crate::scenario::parse("t.toml", &text, &[]).unwrap();
    s.assets = crate::scenario::assets::AssetRoot::Builtin;
    let m = crate::scenario::build(&s).unwrap();
    let ratio = m.model.object.mass / by_density.model.object.mass;
    assert!(rel(ratio, 0.0801 / (8000.0 * 1.0016e-5)) < 1e-3);
    let scaled = by_density.model.object.inertia * ratio;
    assert!((m.model.object.inertia - scaled).amax() < 1e-12 * scaled.amax());
    // Units: the file read as centimetres is 100 times smaller (volume 1e-6 times); the contacts
    // scaled with it (the 5 mm edge clearance then does not fit: off).
    let s = 0.01;
    let cm = peg_scenario(&[
        "object.shape.units=\"cm\"",
        "object.shape.edge_clearance_m=0",
        &format!("grasp.contacts.0.point=[{}, {}, {}]", 0.006928203230275509 * s, 0.004 * s, 0.025 * s),
        &format!("grasp.contacts.1.point=[{}, {}, {}]", -0.006928203230275509 * s, 0.004 * s, 0.025 * s),
        &format!("grasp.contacts.2.point=[0.0, {}, {}]", -0.008 * s, 0.025 * s),
    ])
    .unwrap();
    assert!(rel(cm.model.object.mass, by_density.model.object.mass * 1e-6) < 1e-9);
    assert!(rel(cm.model.object.inertia[(2, 2)], by_density.model.object.inertia[(2, 2)] * 1e-10) < 1e-9);
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["grasp.contacts.0.point=[0.0069282, 0.004, 0.003]"],
            &["grasp.contacts.0", "sharp edge", "edge_clearance_m"],
        ),
        (
            &["grasp.contacts.0.point=[0.0069282, 0.004, 0.02]", "object.shape.contact_tolerance_m=1e-7"],
            &["grasp.contacts.0.point", "off the object's surface"],
        ),
        (&["object.shape.units=\"in\""], &["object.shape.units", "unknown length unit"]),
        (&["object.shape.units=\"mm\"", "object.shape.scale=0.001"], &["object.shape.scale", "both"]),
        (&["object.shape.scale=-1"], &["object.shape.scale"]),
        (&["object.shape.sharp_edge_deg=0"], &["object.shape.sharp_edge_deg"]),
        (&["object.shape.file=\"peg.ply\""], &["object.shape.file", ".stl"]),
        (&["object.shape.file=\"nope.obj\""], &["object.shape.file", "nope.obj"]),
        (&["object.mass=0.08"], &["object.density", "both"]),
        (&["object.density=-1"], &["object.density"]),
        (&["object.inertia=[1e-6, 1e-6, 3e-6]"], &["object.inertia", "triangle inequality"]),
        (&["dimension=\"planar\""], &[]),
    ];
    for (ov, needles) in cases {
        let e = peg_scenario(ov).map(|_| ()).unwrap_err();
        for n in *needles {
            assert!(e.contains(n), "{ov:?}: `{n}` not in: {e}");
        }
    }
    // A density on a box is refused.
    let three = crate::scenario::builtin::get("three_finger_prism").unwrap();
    let s = crate::scenario::parse("t.toml", three, &["object.density=1000".to_string()]).unwrap();
    let e = crate::scenario::build(&s).unwrap_err().to_string();
    assert!(e.contains("object.density") && e.contains("mesh"), "{e}");
    // A face contact on a triangle: the centroid of the triangle nearest the first contact.
    let b = peg_scenario(&[]).unwrap();
    let t = b.model.contacts[0].surface.face;
    let face = peg_scenario(&[&format!("grasp.contacts.0={{ face = {t}, uv = [0.0, 0.0] }}")]).unwrap();
    let crate::object::Shape::Mesh(m) = &b.model.object.shape else { panic!("mesh") };
    assert!((face.model.contacts[0].surface.point - m.triangle_frame(t).unwrap().0).norm() < 1e-15);
    assert_eq!(face.model.contacts[0].surface.normal, m.normal(t).unwrap());
    assert_eq!(face.contact_projection_m[0], 0.0);
}

/// The same solid as a polyhedron and as a mesh gives the same model and the same analysis: the
/// prism of `three_finger_prism`, its faces fanned into triangles.
#[test]
fn mesh_of_a_polyhedron_analyses_like_the_polyhedron() {
    use crate::analysis::analyze;
    let loaded = crate::scenario::load("three_finger_prism", &[]).unwrap();
    let b = crate::scenario::build(&loaded.scenario).unwrap();
    let crate::object::Shape::Polyhedron(p) = &b.model.object.shape else { panic!("a prism") };
    let vertices: Vec<Vector3<f64>> = p.vertices().iter().map(|v| v + b.com_in_shape).collect();
    let triangles: Vec<[usize; 3]> = p
        .faces()
        .iter()
        .flat_map(|f| (1..f.vertices.len() - 1).map(|k| [f.vertices[0], f.vertices[k], f.vertices[k + 1]]))
        .collect();
    let m = TriMesh::new(vertices, triangles, SRC).unwrap();
    assert!((m.centroid() - b.com_in_shape).norm() < 1e-15);
    let object = crate::object::ObjectModel::from_mesh(m, b.model.object.mass, None, None, "object").unwrap();
    assert!((object.inertia - b.model.object.inertia).amax() < 1e-12 * b.model.object.inertia.amax());
    let mut model = b.model.clone();
    for c in model.contacts.iter_mut() {
        let sp = object.surface_point_near(&c.surface.point, 1e-12, "c").unwrap();
        assert!((sp.point - c.surface.point).norm() < 1e-15 && (sp.normal - c.surface.normal).norm() < 1e-12);
        c.surface = sp;
    }
    model.object = object;
    let opts = b.analysis_options();
    let (a, am) = (analyze(&b.model, &b.pose, &opts), analyze(&model, &b.pose, &opts));
    assert!(am.feasible, "{:?}", am.reasons);
    let (c, cm) = (a.condition_number.unwrap(), am.condition_number.unwrap());
    assert!(rel(cm, c) < 1e-9, "{cm} vs {c}");
    for (s, sm) in a.singular_values.iter().zip(&am.singular_values) {
        assert!(rel(*sm, *s) < 1e-9);
    }
}

/// A scenario file on disk naming a binary STL in millimetres next to it (the format, the unit and
/// the scenario-directory asset root): the same peg as the OBJ in metres, to f32 precision.
#[test]
fn stl_in_millimetres_next_to_the_scenario_file() {
    let dir = std::env::temp_dir().join(format!("dynshape-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let peg = TriMesh::from_obj_bytes(PEG16, 1.0, SRC).unwrap();
    let mm: Vec<Vector3<f64>> = peg.vertices().iter().map(|v| v * 1000.0).collect();
    std::fs::write(dir.join("peg.stl"), stl_binary(&mm, peg.triangles())).unwrap();
    let text = PEG_SCENARIO.replace(
        "file = \"objects/factory_pegs/factory_round_peg_16mm_loose.obj\"",
        "file = \"peg.stl\", units = \"mm\"",
    );
    let path = dir.join("peg.toml");
    std::fs::write(&path, text).unwrap();
    // The mesh file is read when the scenario is built.
    let built = crate::scenario::load(path.to_str().unwrap(), &[]).map(|l| crate::scenario::build(&l.scenario));
    std::fs::remove_dir_all(&dir).unwrap();
    let b = built.unwrap().unwrap();
    let reference = peg_scenario(&[]).unwrap();
    let crate::object::Shape::Mesh(m) = &b.model.object.shape else { panic!("mesh") };
    assert_eq!(m.triangle_count(), 1152);
    assert_eq!(m.vertices().len(), peg.vertices().len());
    assert!(rel(b.model.object.mass, reference.model.object.mass) < 1e-6);
    let (i, r) = (b.model.object.inertia, reference.model.object.inertia);
    assert!((i - r).amax() < 1e-6 * r.amax());
    assert!((b.com_in_shape - reference.com_in_shape).norm() < 1e-9);
}

/// Random topology and random file bytes: an error or a valid mesh, never a panic or a NaN.
#[test]
fn random_input_never_panics() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (v, _) = box_parts(Vector3::new(0.02, 0.03, 0.04), Vector3::zeros());
    for _ in 0..300 {
        let n = rng.random_range(1..30);
        let t: Vec<[usize; 3]> = (0..n).map(|_| [0, 0, 0].map(|_: usize| rng.random_range(0..9))).collect();
        if let Ok(m) = TriMesh::new(v.clone(), t, SRC) {
            let p = m.mass_properties(1000.0);
            assert!(p.volume > 0.0 && p.inertia.iter().all(|x| x.is_finite()));
        }
    }
    let words = ["v", "f", "vt", "vn", "g", "o", "1", "-1", "2/3", "0.5", "nan", "1e400", "#", "//", "usemtl", "x"];
    for _ in 0..300 {
        let text: String = (0..rng.random_range(1..40))
            .map(|_| {
                let k = rng.random_range(0..words.len());
                if rng.random_range(0..5) == 0 { format!("{}\n", words[k]) } else { format!("{} ", words[k]) }
            })
            .collect();
        let _ = TriMesh::from_obj_bytes(text.as_bytes(), 1.0, SRC);
        let bytes: Vec<u8> = (0..rng.random_range(0..300)).map(|_| rng.random_range(0..=255u8)).collect();
        let _ = TriMesh::from_stl_bytes(&bytes, 1.0, SRC);
        let mut header = vec![0u8; 80];
        header.extend(u32::MAX.to_le_bytes());
        header.extend(&bytes);
        let _ = TriMesh::from_stl_bytes(&header, 1.0, SRC);
    }
}

#[test]
fn a_surface_closed_as_indexed_is_not_welded_into_a_pinch() {
    // Two tetrahedra touching along an edge, each with its own copies of the edge's two vertices:
    // closed as the file indexes it. Welding by position would make that edge one of four
    // triangles (non-manifold); the file's indexing is kept instead.
    let tet = |o: Vector3<f64>, s: f64| -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let v = vec![o, o + Vector3::new(s, 0.0, 0.0), o + Vector3::new(0.0, s, 0.0), o + Vector3::new(0.0, 0.0, s)];
        (v, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    };
    let (mut v, mut t) = tet(Vector3::zeros(), 0.01);
    // The second one shares the first's edge 0-1 (x axis), reflected below it.
    let w = vec![
        Vector3::zeros(),
        Vector3::new(0.01, 0.0, 0.0),
        Vector3::new(0.0, -0.01, 0.0),
        Vector3::new(0.0, 0.0, -0.01),
    ];
    let base = v.len();
    v.extend(w);
    // Reflection in y and z keeps the orientation (two reflections), so the same index order.
    t.extend([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]].map(|tri| tri.map(|i| i + base)));
    let m = TriMesh::new(v, t, SRC).unwrap();
    assert_eq!(m.vertices().len(), 8);
    assert!(rel(m.volume(), 2.0 * 0.01f64.powi(3) / 6.0) < 1e-12, "{}", m.volume());
}

#[test]
fn welding_can_be_chosen_and_position_welding_names_the_setting() {
    // The pinch of two tetrahedra touching along an edge (as above): kept by "auto" and "none",
    // made non-manifold by "position", whose error points at `weld = "none"`.
    let (mut v, mut t) = (
        vec![
            Vector3::zeros(),
            Vector3::new(0.01, 0.0, 0.0),
            Vector3::new(0.0, 0.01, 0.0),
            Vector3::new(0.0, 0.0, 0.01),
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    v.extend([
        Vector3::zeros(),
        Vector3::new(0.01, 0.0, 0.0),
        Vector3::new(0.0, -0.01, 0.0),
        Vector3::new(0.0, 0.0, -0.01),
    ]);
    t.extend([[4, 6, 5], [4, 5, 7], [4, 7, 6], [5, 6, 7]]);
    assert_eq!(TriMesh::with_weld(v.clone(), t.clone(), Weld::None, SRC).unwrap().vertices().len(), 8);
    let s = err(TriMesh::with_weld(v.clone(), t.clone(), Weld::Position, SRC));
    assert!(s.contains("non-manifold") && s.contains("weld = \"none\""), "{s}");
    // A box whose faces repeat their corners (an OBJ of six separate quads): "none" keeps it open
    // and says to weld; "auto" welds it closed.
    let (bv, bt) = box_parts(Vector3::new(0.02, 0.03, 0.04), Vector3::zeros());
    let mut sv = Vec::new();
    let mut st = Vec::new();
    for tri in &bt {
        st.push([0, 1, 2].map(|k| sv.len() + k));
        sv.extend(tri.map(|i| bv[i]));
    }
    let s = err(TriMesh::with_weld(sv.clone(), st.clone(), Weld::None, SRC));
    assert!(s.contains("open") && s.contains("weld = \"auto\""), "{s}");
    assert_eq!(TriMesh::with_weld(sv, st, Weld::Auto, SRC).unwrap().vertices().len(), 8);
    assert_eq!(Weld::from_name("none"), Some(Weld::None));
    assert_eq!(Weld::from_name("welded"), None);
}

#[test]
fn a_mesh_in_the_wrong_unit_names_the_unit_setting() {
    let (v, t) = box_parts(Vector3::new(20.0, 30.0, 40.0), Vector3::zeros());
    let text = obj_text(&v, &t);
    for scale in [1e-100, 1e-9] {
        let s = err(TriMesh::from_obj_bytes(text.as_bytes(), scale, SRC));
        assert!(s.contains("across") && s.contains("object.shape.units"), "{scale}: {s}");
    }
    for scale in [1e150, 1.0] {
        let s = err(TriMesh::from_obj_bytes(text.as_bytes(), scale, SRC));
        assert!(s.contains("from the origin") && s.contains("object.shape.units"), "{scale}: {s}");
    }
    assert!(TriMesh::from_obj_bytes(text.as_bytes(), 1e-3, SRC).is_ok());
    let mut far = v.clone();
    far[7].x = 1e308;
    let s = err(TriMesh::new(far, t.clone(), SRC));
    assert!(s.contains("from the origin"), "{s}");
}

#[test]
fn welding_far_from_the_origin_stays_linear() {
    // Grid cells counted from the mesh's own corner: a mesh 1e11 m away is refused at once (past
    // the scene's bound), and the welding itself stays exact there.
    let (v, t) = box_parts(Vector3::new(0.02, 0.03, 0.04), Vector3::repeat(1e11));
    assert!(err(TriMesh::new(v.clone(), t, SRC)).contains("from the origin"));
    let lo = v.iter().fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
    let mut doubled = v.clone();
    doubled.extend(v.iter().map(|p| p + Vector3::repeat(1e-12)));
    let rep = super::weld_by_position(&doubled, &lo, 1e-6);
    assert_eq!(rep, (0..8).chain(0..8).collect::<Vec<_>>());
}

#[test]
fn nested_shells_and_self_intersections_are_refused_cavities_accepted() {
    let outer = box_parts(Vector3::repeat(0.04), Vector3::zeros());
    let inner = box_parts(Vector3::repeat(0.02), Vector3::repeat(0.01));
    let join = |a: &(Vec<Vector3<f64>>, Vec<[usize; 3]>), b: &(Vec<Vector3<f64>>, Vec<[usize; 3]>), flip: bool| {
        let mut v = a.0.clone();
        let mut t = a.1.clone();
        let base = v.len();
        v.extend(b.0.iter().copied());
        t.extend(b.1.iter().map(|f| if flip { [f[0] + base, f[2] + base, f[1] + base] } else { f.map(|i| i + base) }));
        (v, t)
    };
    // A half-size copy nested inside, winding outward: its volume would count twice.
    let (v, t) = join(&outer, &inner, false);
    let s = err(TriMesh::new(v, t, SRC));
    assert!(s.contains("inside another shell") && s.contains("count twice"), "{s}");
    // The same copy flipped bounds a cavity: the volume is the difference.
    let (v, t) = join(&outer, &inner, true);
    let m = TriMesh::new(v, t, SRC).unwrap();
    assert!(rel(m.volume(), 0.04f64.powi(3) - 0.02f64.powi(3)) < 1e-12, "{}", m.volume());
    // An inward shell beside a larger outward one (the total volume positive) bounds nothing.
    let beside = box_parts(Vector3::repeat(0.01), Vector3::new(0.1, 0.0, 0.0));
    let (v, t) = join(&outer, &beside, true);
    let s = err(TriMesh::new(v, t, SRC));
    assert!(s.contains("winds inward") && s.contains("inside no other"), "{s}");
    // Two disjoint outward solids are one object of two parts.
    let (v, t) = join(&outer, &beside, false);
    assert!(rel(TriMesh::new(v, t, SRC).unwrap().volume(), 0.04f64.powi(3) + 0.01f64.powi(3)) < 1e-12);
    // Two overlapping boxes written as one mesh cross each other.
    let overlapping = box_parts(Vector3::repeat(0.04), Vector3::new(0.02, 0.01, 0.015));
    let (v, t) = join(&outer, &overlapping, false);
    let s = err(TriMesh::new(v, t, SRC));
    assert!(s.contains("intersects itself") && s.contains("cross near"), "{s}");
}
