//! The checks of a mesh's shells (its connected surfaces) that the edge checks cannot make: no
//! two triangles crossing each other, and every shell oriented as its nesting requires, so that
//! the divergence theorem's volume is the solid's. A shell inside an even number of others bounds
//! material (it winds outward); inside an odd number it bounds a cavity (it winds inward). A
//! shell nested in another with the same orientation would count its volume twice.

use nalgebra::Vector3;

use super::bvh::Bvh;
use super::{MeshEdge, MeshSource};
use crate::error::Error;

/// Errors for a shell nested with the wrong orientation (see the module documentation).
/// `original` maps a triangle to its index in the file (for the messages).
pub(super) fn check_shells(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    edges: &[MeshEdge],
    original: &[usize],
    source: MeshSource,
) -> Result<(), Error> {
    let shells = shells_of(triangles.len(), edges);
    if shells.len() < 2 {
        return Ok(());
    }
    let info: Vec<ShellInfo> = shells.iter().map(|ts| ShellInfo::of(vertices, triangles, ts)).collect();
    for (s, shell) in info.iter().enumerate() {
        let depth = info
            .iter()
            .enumerate()
            .filter(|&(r, other)| {
                r != s
                    && (0..3).all(|k| shell.lo[k] >= other.lo[k] && shell.hi[k] <= other.hi[k])
                    && winding_number(vertices, triangles, &shells[r], &shell.probe).abs() > 0.5
            })
            .count();
        let first = original[shells[s][0]];
        let count = shells[s].len();
        match (depth % 2 == 0, shell.volume > 0.0) {
            (true, true) | (false, false) => {}
            (false, true) => {
                return Err(source.err(
                    format!(
                        "shell {s} ({count} triangles, triangle {first} in file order among them) lies inside another shell and winds outward: its volume would count twice"
                    ),
                    "remove the inner shell (a nested copy), or, if it bounds a cavity, flip it (reverse its triangles' vertex order) in a mesh tool",
                ));
            }
            (true, false) => {
                return Err(source.err(
                    format!(
                        "shell {s} ({count} triangles, triangle {first} in file order among them) winds inward (clockwise seen from outside) but lies inside no other shell: it bounds no cavity"
                    ),
                    "flip the shell (reverse its triangles' vertex order) in a mesh tool",
                ));
            }
        }
    }
    Ok(())
}

/// Errors for two triangles that share no vertex and cross each other (the surface intersects
/// itself, e.g. two overlapping solids exported as one mesh). Crossings within `1e-9 diag` (m) of
/// a triangle's plane or edges are not counted, so surfaces that only touch pass.
pub(super) fn check_self_intersection(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    normals: &[Vector3<f64>],
    bvh: &Bvh,
    original: &[usize],
    diag: f64,
    source: MeshSource,
) -> Result<(), Error> {
    let tol = 1e-9 * diag;
    for (t, tri) in triangles.iter().enumerate() {
        let corners = tri.map(|i| vertices[i]);
        let lo = corners[0].inf(&corners[1]).inf(&corners[2]).add_scalar(-tol);
        let hi = corners[0].sup(&corners[1]).sup(&corners[2]).add_scalar(tol);
        let mut crossing: Option<(usize, Vector3<f64>)> = None;
        bvh.for_each_overlapping(&lo, &hi, &mut |u| {
            if u <= t || crossing.is_some() || triangles[u].iter().any(|i| tri.contains(i)) {
                return;
            }
            let other = triangles[u].map(|i| vertices[i]);
            if let Some(x) = triangles_cross(&corners, &normals[t], &other, &normals[u], tol) {
                crossing = Some((u, x));
            }
        });
        if let Some((u, x)) = crossing {
            return Err(source.err(
                format!(
                    "the surface intersects itself: triangles {} and {} (in file order) cross near [{:.6}, {:.6}, {:.6}] m",
                    original[t], original[u], x.x, x.y, x.z
                ),
                "repair the mesh (a mesh tool's 'remove self-intersections', or a boolean union of overlapping parts)",
            ));
        }
    }
    Ok(())
}

/// The triangles of each connected shell (joined through shared edges), each list in triangle
/// order, shells in the order of their first triangle.
fn shells_of(n: usize, edges: &[MeshEdge]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for e in edges {
        let (a, b) = (root(&mut parent, e.triangles[0]), root(&mut parent, e.triangles[1]));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut shell_of_root = vec![usize::MAX; n];
    let mut shells: Vec<Vec<usize>> = Vec::new();
    for t in 0..n {
        let r = root(&mut parent, t);
        if shell_of_root[r] == usize::MAX {
            shell_of_root[r] = shells.len();
            shells.push(Vec::new());
        }
        shells[shell_of_root[r]].push(t);
    }
    shells
}

/// A shell's signed volume (m³), bounds (m) and a probe point on it: the centroid of its largest
/// triangle (not a vertex, which touching shells may share).
struct ShellInfo {
    volume: f64,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    probe: Vector3<f64>,
}

impl ShellInfo {
    fn of(vertices: &[Vector3<f64>], triangles: &[[usize; 3]], shell: &[usize]) -> ShellInfo {
        let o = vertices[triangles[shell[0]][0]];
        let mut volume = 0.0;
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        let mut largest = (f64::NEG_INFINITY, o);
        for &t in shell {
            let [a, b, c] = triangles[t].map(|i| vertices[i]);
            volume += (a - o).dot(&(b - o).cross(&(c - o))) / 6.0;
            lo = lo.inf(&a).inf(&b).inf(&c);
            hi = hi.sup(&a).sup(&b).sup(&c);
            let area = (b - a).cross(&(c - a)).norm();
            if area > largest.0 {
                largest = (area, (a + b + c) / 3.0);
            }
        }
        ShellInfo { volume, lo, hi, probe: largest.1 }
    }
}

/// The winding number of a shell about `p`: the solid angle its triangles subtend at `p` over
/// 4 pi (Van Oosterom and Strackee's formula): +-1 inside (the sign its orientation's), 0 outside.
fn winding_number(vertices: &[Vector3<f64>], triangles: &[[usize; 3]], shell: &[usize], p: &Vector3<f64>) -> f64 {
    let mut solid_angle = 0.0;
    for &t in shell {
        let [a, b, c] = triangles[t].map(|i| vertices[i] - p);
        let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
        let num = a.dot(&b.cross(&c));
        let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
        solid_angle += 2.0 * num.atan2(den);
    }
    solid_angle / (4.0 * std::f64::consts::PI)
}

/// A point where triangles `a` and `b` (unit normals `na`, `nb`) cross, if they do by more than
/// `tol` (m): two triangles in general position cross exactly when an edge of one passes through
/// the other.
fn triangles_cross(
    a: &[Vector3<f64>; 3],
    na: &Vector3<f64>,
    b: &[Vector3<f64>; 3],
    nb: &Vector3<f64>,
    tol: f64,
) -> Option<Vector3<f64>> {
    (0..3)
        .find_map(|k| segment_through(&a[k], &a[(k + 1) % 3], b, nb, tol))
        .or_else(|| (0..3).find_map(|k| segment_through(&b[k], &b[(k + 1) % 3], a, na, tol)))
}

/// The point where the segment `[p, q]` passes through triangle `t` (unit normal `n`), its ends
/// more than `tol` (m) on either side of the plane and the point more than `tol` inside every edge.
fn segment_through(
    p: &Vector3<f64>,
    q: &Vector3<f64>,
    t: &[Vector3<f64>; 3],
    n: &Vector3<f64>,
    tol: f64,
) -> Option<Vector3<f64>> {
    let (dp, dq) = (n.dot(&(p - t[0])), n.dot(&(q - t[0])));
    if !((dp > tol && dq < -tol) || (dp < -tol && dq > tol)) {
        return None;
    }
    let x = p + (q - p) * (dp / (dp - dq));
    let inside = (0..3).all(|k| {
        let (s, e) = (t[k], t[(k + 1) % 3]);
        n.cross(&(e - s)).normalize().dot(&(x - s)) > tol
    });
    inside.then_some(x)
}
