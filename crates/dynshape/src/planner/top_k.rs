//! The bounded list of the best grasps: memory O(K) whatever the grid size.
//!
//! Order (deterministic, whatever the number of threads): larger condition number first; equal
//! condition numbers by smaller pose index (x slowest, then y, then phi), then smaller contact
//! index of finger 0, then of finger 1 (contact indices count along the allowed faces in
//! ascending face order, from each face's start vertex).

use std::cmp::Ordering;

/// One ranked candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranked {
    /// Condition number `c` of eq. (13).
    pub c: f64,
    /// Pose index on the grid.
    pub pose: u32,
    /// Contact index of finger 0.
    pub a: u32,
    /// Contact index of finger 1.
    pub b: u32,
}

impl Ranked {
    /// `Less` when `self` ranks before `other`.
    pub fn rank_cmp(&self, other: &Ranked) -> Ordering {
        other
            .c
            .total_cmp(&self.c)
            .then(self.pose.cmp(&other.pose))
            .then(self.a.cmp(&other.a))
            .then(self.b.cmp(&other.b))
    }
}

/// The best `k` candidates seen so far, best first.
#[derive(Debug, Clone)]
pub struct TopK {
    k: usize,
    entries: Vec<Ranked>,
}

impl TopK {
    /// An empty list keeping `k` entries.
    pub fn new(k: usize) -> Self {
        TopK { k, entries: Vec::with_capacity(k + 1) }
    }

    /// A candidate with `c` below this cannot enter (`-inf` until the list is full).
    pub fn threshold(&self) -> f64 {
        if self.entries.len() < self.k {
            f64::NEG_INFINITY
        } else {
            self.entries.last().map_or(f64::NEG_INFINITY, |e| e.c)
        }
    }

    /// Offer a candidate.
    pub fn offer(&mut self, r: Ranked) {
        if self.k == 0 {
            return;
        }
        if self.entries.len() == self.k {
            match self.entries.last() {
                Some(last) if r.rank_cmp(last) == Ordering::Less => {
                    self.entries.pop();
                }
                _ => return,
            }
        }
        let pos = self.entries.partition_point(|e| e.rank_cmp(&r) == Ordering::Less);
        self.entries.insert(pos, r);
    }

    /// Merge another list into this one.
    pub fn merge(&mut self, other: TopK) {
        for r in other.entries {
            self.offer(r);
        }
    }

    /// The entries, best first.
    pub fn into_vec(self) -> Vec<Ranked> {
        self.entries
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_best_in_order_whatever_the_offer_order() {
        let all: Vec<Ranked> =
            (0..50u32).map(|i| Ranked { c: f64::from((i * 7) % 13), pose: i % 5, a: i, b: 50 - i }).collect();
        let mut expected = all.clone();
        expected.sort_by(|x, y| x.rank_cmp(y));
        expected.truncate(6);
        let mut t = TopK::new(6);
        for r in &all {
            t.offer(*r);
        }
        assert_eq!(t.clone().into_vec(), expected);
        let (mut t1, mut t2) = (TopK::new(6), TopK::new(6));
        for r in all.iter().rev() {
            if r.a % 2 == 0 { t1.offer(*r) } else { t2.offer(*r) }
        }
        t1.merge(t2);
        assert_eq!(t1.into_vec(), expected);
    }
}
