//! A bounding-volume hierarchy of axis-aligned boxes over a mesh's triangles, for closest-point
//! queries in O(log n) instead of testing every triangle (the sugar box has 16k triangles).

use nalgebra::Vector3;

use super::closest_on_triangle;

/// Triangles per leaf.
const LEAF_SIZE: usize = 4;

#[derive(Debug, Clone, PartialEq)]
struct Node {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Leaf: `order[start..start + count]`; inner node (`count == 0`): children `start`, `start + 1`.
    start: usize,
    count: usize,
}

/// The hierarchy: boxes and the triangle order of the leaves.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Bvh {
    nodes: Vec<Node>,
    order: Vec<usize>,
}

impl Bvh {
    /// Builds the tree by splitting at the median triangle centroid along the longest box axis
    /// (ties broken by triangle index, so the tree is deterministic).
    pub(super) fn build(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> Bvh {
        let centroids: Vec<Vector3<f64>> =
            triangles.iter().map(|t| (vertices[t[0]] + vertices[t[1]] + vertices[t[2]]) / 3.0).collect();
        let mut bvh = Bvh { nodes: Vec::new(), order: (0..triangles.len()).collect() };
        bvh.nodes.push(Node { lo: Vector3::zeros(), hi: Vector3::zeros(), start: 0, count: 0 });
        // Work list of (node, start, end) in `order`.
        let mut work = vec![(0usize, 0usize, triangles.len())];
        while let Some((node, start, end)) = work.pop() {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for &t in &bvh.order[start..end] {
                for &i in &triangles[t] {
                    lo = lo.inf(&vertices[i]);
                    hi = hi.sup(&vertices[i]);
                }
            }
            bvh.nodes[node].lo = lo;
            bvh.nodes[node].hi = hi;
            if end - start <= LEAF_SIZE {
                bvh.nodes[node].start = start;
                bvh.nodes[node].count = end - start;
                continue;
            }
            let axis = (hi - lo).imax();
            bvh.order[start..end]
                .sort_unstable_by(|&a, &b| centroids[a][axis].total_cmp(&centroids[b][axis]).then(a.cmp(&b)));
            let mid = start + (end - start) / 2;
            let left = bvh.nodes.len();
            let blank = Node { lo: Vector3::zeros(), hi: Vector3::zeros(), start: 0, count: 0 };
            bvh.nodes.push(blank.clone());
            bvh.nodes.push(blank);
            bvh.nodes[node].start = left;
            bvh.nodes[node].count = 0;
            work.push((left, start, mid));
            work.push((left + 1, mid, end));
        }
        bvh
    }

    /// Moves every box by `offset` (the mesh was translated).
    pub(super) fn translate(&mut self, offset: &Vector3<f64>) {
        for n in self.nodes.iter_mut() {
            n.lo += offset;
            n.hi += offset;
        }
    }

    /// `(triangle, point, squared distance)` of the closest surface point to `p`, the lowest
    /// triangle index among exact ties, as a scan over every triangle would give: a box is skipped
    /// only when it is strictly farther than the best distance so far.
    pub(super) fn closest(
        &self,
        p: &Vector3<f64>,
        vertices: &[Vector3<f64>],
        triangles: &[[usize; 3]],
    ) -> (usize, Vector3<f64>, f64) {
        let mut best = (usize::MAX, *p, f64::INFINITY);
        let mut stack = vec![0usize];
        while let Some(k) = stack.pop() {
            let node = &self.nodes[k];
            if box_distance2(p, &node.lo, &node.hi) > best.2 {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start..node.start + node.count] {
                    let [a, b, c] = triangles[t].map(|i| vertices[i]);
                    let q = closest_on_triangle(p, &a, &b, &c);
                    let d2 = (p - q).norm_squared();
                    if d2 < best.2 || (d2 == best.2 && t < best.0) {
                        best = (t, q, d2);
                    }
                }
            } else {
                // Visit the nearer child first (pushed last).
                let (l, r) = (node.start, node.start + 1);
                let dl = box_distance2(p, &self.nodes[l].lo, &self.nodes[l].hi);
                let dr = box_distance2(p, &self.nodes[r].lo, &self.nodes[r].hi);
                if dl <= dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        best
    }
}

impl Bvh {
    /// The smallest `triangle_distance2(t)` (m²) over the triangles `t` whose leaf box comes
    /// within `sqrt(limit2)` of the query box `[lo, hi]`, or `limit2` when none is smaller: a box
    /// is skipped when its distance to the query box (a lower bound of any distance from the query
    /// to its triangles, when the query lies inside `[lo, hi]`) is at least the best so far.
    pub(super) fn min_near_box(
        &self,
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        limit2: f64,
        triangle_distance2: &mut dyn FnMut(usize) -> f64,
    ) -> f64 {
        let mut best = limit2;
        let mut stack = vec![0usize];
        while let Some(k) = stack.pop() {
            let node = &self.nodes[k];
            if box_box_distance2(lo, hi, &node.lo, &node.hi) >= best {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start..node.start + node.count] {
                    best = best.min(triangle_distance2(t));
                }
                if best == 0.0 {
                    return 0.0;
                }
            } else {
                let (l, r) = (node.start, node.start + 1);
                let dl = box_box_distance2(lo, hi, &self.nodes[l].lo, &self.nodes[l].hi);
                let dr = box_box_distance2(lo, hi, &self.nodes[r].lo, &self.nodes[r].hi);
                if dl <= dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        best
    }
}

impl Bvh {
    /// Calls `visit(t)` for every triangle `t` in a leaf whose box overlaps `[lo, hi]` (a superset
    /// of the triangles whose own boxes overlap it).
    pub(super) fn for_each_overlapping(&self, lo: &Vector3<f64>, hi: &Vector3<f64>, visit: &mut dyn FnMut(usize)) {
        let mut stack = vec![0usize];
        while let Some(k) = stack.pop() {
            let node = &self.nodes[k];
            if box_box_distance2(lo, hi, &node.lo, &node.hi) > 0.0 {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start..node.start + node.count] {
                    visit(t);
                }
            } else {
                stack.push(node.start + 1);
                stack.push(node.start);
            }
        }
    }
}

/// Squared distance between the boxes `[alo, ahi]` and `[blo, bhi]`, m² (0 when they overlap).
fn box_box_distance2(alo: &Vector3<f64>, ahi: &Vector3<f64>, blo: &Vector3<f64>, bhi: &Vector3<f64>) -> f64 {
    (0..3)
        .map(|k| {
            let d = (blo[k] - ahi[k]).max(0.0).max(alo[k] - bhi[k]);
            d * d
        })
        .sum()
}

/// Squared distance from `p` to the box `[lo, hi]`, m² (0 inside).
fn box_distance2(p: &Vector3<f64>, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
    (0..3)
        .map(|k| {
            let d = (lo[k] - p[k]).max(0.0).max(p[k] - hi[k]);
            d * d
        })
        .sum()
}
