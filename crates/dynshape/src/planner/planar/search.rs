//! The parallel search over object poses: per pose, every finger on every contact candidate once
//! ([`kernel::finger_point`]), then every force-closure pair whose two fingers passed, with
//! [`kernel::pair_gram`]. Only the counters and the top K are kept.

use std::sync::atomic::{AtomicU64, Ordering as AtomicOrdering};

use nalgebra::Vector2;
use rayon::prelude::*;

use super::kernel::{
    BLOCK, FINGER_STAGES, FingerPoint, FingerStage, FingerTable, GRAM_FALLBACK_RATIO, GramOut, MAX_LANES, PairBlock,
    PlanarHand, PoseFrame, Sym3, condition_by_svd, direction_and_eigen, explicit_pbx, finger_point, object_plus,
    pair_gram_from, stable_lambda_min,
};
use super::space::{ClosurePairs, ContactCandidate, PlanSettings};
use crate::collision::planar::{ObjectOutline, fingers_collide};
use crate::planner::isa::Isa;
use crate::planner::top_k::{Ranked, TopK};
use crate::progress::{Cancel, Progress, ProgressUpdate};

/// Everything the search reads, constant over the poses.
pub(crate) struct SearchInput<'a> {
    pub hand: &'a PlanarHand,
    pub settings: &'a PlanSettings,
    pub candidates: &'a [ContactCandidate],
    pub pairs: &'a ClosurePairs,
    pub outline: &'a ObjectOutline,
    /// Task point minus the centre of mass, object frame, m.
    pub task_point: Vector2<f64>,
    /// Precision axis, object frame.
    pub precision_axis: Vector2<f64>,
}

/// Raw counters of one search: candidates that fell out at each stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCounts {
    /// Candidates (force-closure pairs x poses) failing per finger stage (index = stage).
    pub finger_fail: [u64; FINGER_STAGES],
    /// Candidates whose min singular vector is off the precision axis.
    pub direction_fail: u64,
    /// Candidates with the fingers colliding with each other.
    pub finger_collision_fail: u64,
    /// Candidates that passed everything.
    pub ranked: u64,
}

impl RawCounts {
    /// Add the counts `o` (of other poses).
    pub fn add(&mut self, o: &RawCounts) {
        for k in 0..FINGER_STAGES {
            self.finger_fail[k] += o.finger_fail[k];
        }
        self.direction_fail += o.direction_fail;
        self.finger_collision_fail += o.finger_collision_fail;
        self.ranked += o.ranked;
    }
}

/// The frame of pose `pose` of the grid.
pub(crate) fn pose_setup(input: &SearchInput<'_>, pose: usize) -> PoseFrame {
    let (x, y, phi) = input.settings.pose(pose);
    PoseFrame::new(
        input.hand,
        Vector2::new(x, y),
        phi,
        input.task_point,
        input.precision_axis,
        input.settings.angle_tolerance_deg,
    )
}

/// Finger `f` on candidate `cand` at the pose, with the object-collision stage applied.
pub(crate) fn evaluate_finger(
    input: &SearchInput<'_>,
    ps: &PoseFrame,
    f: usize,
    cand: &ContactCandidate,
) -> FingerPoint {
    let finger = &input.hand.fingers[f];
    let c = ps.com + ps.rot * cand.point;
    let mut fp = finger_point(finger, c, ps, input.settings.min_jacobian_ratio);
    if fp.stage == FingerStage::Pass && !input.settings.paper_literal {
        let inv = ps.rot.transpose();
        let base = inv * (finger.base - ps.com);
        let elbow = inv * (fp.elbow - ps.com);
        if input.outline.finger_collides(base, elbow, cand.point, cand.face, cand.normal, input.settings.link_radius) {
            fp.stage = FingerStage::ObjectCollision;
        }
    }
    fp
}

/// Per-thread buffers and results.
struct Worker {
    counts: RawCounts,
    top: TopK,
    /// Contact candidates, object frame, structure of arrays.
    px: Vec<f64>,
    py: Vec<f64>,
    tables: [FingerTable; 2],
    /// cum[j][k]: finger-1 candidates before j at stage k.
    cum: Vec<[u32; FINGER_STAGES]>,
    /// Compacted finger-1 data of the candidates that passed: A (6), Q (6), elbow (object frame),
    /// candidate index.
    a1: [Vec<f64>; 6],
    q1: [Vec<f64>; 6],
    elbow1: Vec<Vector2<f64>>,
    index1: Vec<u32>,
    gram: GramOut,
    isa: Isa,
}

impl Worker {
    fn new(k: usize, candidates: &[ContactCandidate], isa: Isa) -> Self {
        let n = candidates.len();
        let v = || vec![0.0; n + MAX_LANES];
        Worker {
            counts: RawCounts::default(),
            top: TopK::new(k),
            px: candidates.iter().map(|c| c.point.x).collect(),
            py: candidates.iter().map(|c| c.point.y).collect(),
            tables: [FingerTable::default(), FingerTable::default()],
            cum: vec![[0; FINGER_STAGES]; n + 1],
            a1: [v(), v(), v(), v(), v(), v()],
            q1: [v(), v(), v(), v(), v(), v()],
            elbow1: vec![Vector2::zeros(); n],
            index1: vec![0; n],
            gram: GramOut::new(),
            isa,
        }
    }

    /// Both fingers on every candidate: the vectorised kernel, then the object collisions of the
    /// fingers that passed.
    fn finger_tables(&mut self, input: &SearchInput<'_>, ps: &PoseFrame) {
        let inv = ps.rot.transpose();
        for f in 0..2 {
            let finger = &input.hand.fingers[f];
            let t = &mut self.tables[f];
            self.isa.finger_table(finger, &self.px, &self.py, ps, input.settings.min_jacobian_ratio, t);
            if input.settings.paper_literal {
                continue;
            }
            let base = inv * (finger.base - ps.com);
            for (j, cand) in input.candidates.iter().enumerate() {
                if t.stage[j] != FingerStage::Pass as u8 {
                    continue;
                }
                let elbow = inv * (Vector2::new(t.elbow[0][j], t.elbow[1][j]) - ps.com);
                if input.outline.finger_collides(
                    base,
                    elbow,
                    cand.point,
                    cand.face,
                    cand.normal,
                    input.settings.link_radius,
                ) {
                    t.stage[j] = FingerStage::ObjectCollision as u8;
                }
            }
        }
    }

    fn pose(&mut self, input: &SearchInput<'_>, pose: usize) {
        let ps = pose_setup(input, pose);
        let n = input.candidates.len();
        self.finger_tables(input, &ps);
        let inv = ps.rot.transpose();
        let mut acc = [0u32; FINGER_STAGES];
        let pass = FingerStage::Pass as usize;
        let mut m = 0;
        {
            let t1 = &self.tables[1];
            for j in 0..n {
                self.cum[j] = acc;
                let st = usize::from(t1.stage[j]);
                // Not `acc[st] += 1`: a store at a run-time index into `acc` would stall the
                // next copy on store forwarding; these compares keep `acc` in registers.
                for (k, v) in acc.iter_mut().enumerate() {
                    *v += u32::from(st == k);
                }
                // Compaction without a branch: every candidate is written at slot m, and kept
                // by moving m on.
                for k in 0..6 {
                    self.a1[k][m] = t1.a[k][j];
                    self.q1[k][m] = t1.q[k][j];
                }
                self.elbow1[m] = inv * (Vector2::new(t1.elbow[0][j], t1.elbow[1][j]) - ps.com);
                self.index1[m] = j as u32;
                m += usize::from(st == pass);
            }
        }
        self.cum[n] = acc;
        // gram_block reads whole chunks: zero padding keeps a run's last chunk in bounds.
        for v in self.a1.iter_mut().chain(self.q1.iter_mut()) {
            v[m..m + MAX_LANES - 1].fill(0.0);
        }
        let bases = [inv * (input.hand.fingers[0].base - ps.com), inv * (input.hand.fingers[1].base - ps.com)];
        for a in 0..n {
            let k0 = usize::from(self.tables[0].stage[a]);
            let runs = &input.pairs.runs[input.pairs.offsets[a]..input.pairs.offsets[a + 1]];
            for &(lo, hi) in runs {
                let (lo, hi) = (lo as usize, hi as usize);
                let mut rest = (hi - lo) as u64;
                for k in 0..k0 {
                    let nk = u64::from(self.cum[hi][k] - self.cum[lo][k]);
                    self.counts.finger_fail[k] += nk;
                    rest -= nk;
                }
                if k0 < pass {
                    self.counts.finger_fail[k0] += rest;
                    continue;
                }
                let (clo, chi) = (self.cum[lo][pass] as usize, self.cum[hi][pass] as usize);
                self.pairs(input, &ps, pose, a, &bases, clo, chi);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn pairs(
        &mut self,
        input: &SearchInput<'_>,
        ps: &PoseFrame,
        pose: usize,
        a: usize,
        bases: &[Vector2<f64>; 2],
        clo: usize,
        chi: usize,
    ) {
        let t0 = &self.tables[0];
        let aa: Sym3 = std::array::from_fn(|k| t0.a[k][a]);
        let sa = object_plus(ps, &aa);
        let qa: Sym3 = std::array::from_fn(|k| t0.q[k][a]);
        let elbow0 = Vector2::new(t0.elbow[0][a], t0.elbow[1][a]);
        let collisions = !input.settings.paper_literal;
        let radius = input.settings.link_radius;
        let f0 = [bases[0], ps.rot.transpose() * (elbow0 - ps.com), input.candidates[a].point];
        let mut start = clo;
        while start < chi {
            let len = (chi - start).min(BLOCK);
            let block = PairBlock { sa, qa, a1: &self.a1, q1: &self.q1, start, len };
            let passed = self.isa.gram_block(ps, &block, &mut self.gram);
            // Most blocks hold no candidate along the precision axis: skip the scan.
            self.counts.direction_fail += (len - passed) as u64;
            if passed == 0 {
                start += len;
                continue;
            }
            let words = self.gram.pass;
            for (w, &word) in words.iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let cj = start + w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let b = self.index1[cj] as usize;
                    if collisions {
                        let f1 = [bases[1], self.elbow1[cj], input.candidates[b].point];
                        if fingers_collide(&f0, &f1, radius) {
                            self.counts.finger_collision_fail += 1;
                            continue;
                        }
                    }
                    self.counts.ranked += 1;
                    // The lane's Gram matrix again, by the same operations (so the same bits).
                    let (ab, qb) = (std::array::from_fn(|k| self.a1[k][cj]), std::array::from_fn(|k| self.q1[k][cj]));
                    let g = pair_gram_from(&sa, &qa, &ab, &qb);
                    let (_, lmax, _) = direction_and_eigen(ps, g);
                    let lmin = stable_lambda_min(g, lmax);
                    let threshold = self.top.threshold();
                    // c >= threshold  <=>  lmax >= threshold^2 lmin (no division on the common path); the
                    // slack keeps exact ties for `offer`, whose order is total.
                    if threshold > 0.0 && lmax < threshold * threshold * lmin * (1.0 - 1e-12) {
                        continue;
                    }
                    let c = if lmin > GRAM_FALLBACK_RATIO * lmax {
                        (lmax / lmin).sqrt()
                    } else {
                        let fa = evaluate_finger(input, ps, 0, &input.candidates[a]);
                        let fb = evaluate_finger(input, ps, 1, &input.candidates[b]);
                        condition_by_svd(&explicit_pbx(ps, &fa, &fb)).unwrap_or(f64::INFINITY)
                    };
                    self.top.offer(Ranked { c, pose: pose as u32, a: a as u32, b: b as u32 });
                }
            }
            start += len;
        }
    }
}

/// Run the search over every pose; `progress` (stage `"planning"`) after each pose. Once `cancel`
/// is set the poses left are skipped (the caller then discards the incomplete result).
pub(crate) fn search(
    input: &SearchInput<'_>,
    isa: Isa,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> (RawCounts, Vec<Ranked>) {
    search_poses(input, isa, progress, cancel, 0..input.settings.pose_count())
}

/// [`search`] of the poses `poses` only (a part of the grid): the sums of the counts of parts
/// that cover the grid, and the best `top_k` of their merged lists, are the whole search's.
pub(crate) fn search_poses(
    input: &SearchInput<'_>,
    isa: Isa,
    progress: Progress<'_>,
    cancel: &Cancel,
    poses: std::ops::Range<usize>,
) -> (RawCounts, Vec<Ranked>) {
    let total = poses.len();
    let done = AtomicU64::new(0);
    let k = input.settings.top_k;
    let (counts, top) = poses
        .into_par_iter()
        .fold(
            || Worker::new(k, input.candidates, isa),
            |mut w, pose| {
                if cancel.is_cancelled() {
                    return w;
                }
                w.pose(input, pose);
                let d = done.fetch_add(1, AtomicOrdering::Relaxed) + 1;
                progress(ProgressUpdate { stage: "planning", done: d, total: total as u64 });
                w
            },
        )
        .map(|w| (w.counts, w.top))
        .reduce(
            || (RawCounts::default(), TopK::new(k)),
            |(mut c1, mut t1), (c2, t2)| {
                c1.add(&c2);
                t1.merge(t2);
                (c1, t1)
            },
        );
    (counts, top.into_vec())
}
