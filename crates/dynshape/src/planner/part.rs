//! A deterministic part of a search (a shard): the `index`-th of `count` contiguous, nearly equal
//! ranges of the search's fixed units (the planar planner's poses, the 3-D planner's batches of
//! poses). The parts of one search are disjoint and cover it whatever `count`, so that the sums of
//! their counts and the merge of their ranked candidates equal the whole search's.

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// The `index`-th (0-based) of `count` parts of a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    /// 0-based, below `count`.
    pub index: u64,
    /// At least 1.
    pub count: u64,
}

/// Largest number of parts of a search.
pub const MAX_PARTS: u64 = 1_000_000;

impl Part {
    /// Part `index` of `count`.
    ///
    /// # Errors
    /// `count` outside [1, [`MAX_PARTS`]] or `index >= count` (the field `shard` is named).
    pub fn new(index: u64, count: u64) -> Result<Self, Error> {
        if !(1..=MAX_PARTS).contains(&count) || index >= count {
            return Err(Error::invalid(
                "shard",
                format!("shard {index}/{count}: the index must lie in [0, N - 1] and N in [1, {MAX_PARTS}]"),
                "give `I/N` with 0 <= I < N, e.g. `--shard 0/4` to `--shard 3/4`",
            ));
        }
        Ok(Part { index, count })
    }

    /// `I/N` (`0/4`).
    ///
    /// # Errors
    /// Not of that form, or as [`Part::new`].
    pub fn parse(text: &str) -> Result<Self, Error> {
        let bad = || {
            Error::invalid(
                "shard",
                format!("`{text}` is not of the form I/N"),
                "give the 0-based shard index and the number of shards, e.g. `--shard 0/4`",
            )
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (i, n) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        Part::new(i, n)
    }

    /// The part's range of `0..len` (contiguous; part `k` starts at `floor(k len / count)`).
    pub fn range(&self, len: usize) -> std::ops::Range<usize> {
        let at = |k: u64| ((u128::from(k) * len as u128) / u128::from(self.count)) as usize;
        at(self.index)..at(self.index + 1)
    }
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Whether the ranges `ranges` (each `[start, end)`) are disjoint and cover `0..len`; the first
/// gap or overlap otherwise, as text.
pub fn check_cover(ranges: &[[u64; 2]], len: u64) -> Result<(), String> {
    let mut sorted: Vec<[u64; 2]> = ranges.to_vec();
    sorted.sort_unstable();
    let mut at = 0u64;
    for [lo, hi] in sorted {
        if lo > hi || hi > len {
            return Err(format!("the range [{lo}, {hi}) is not within [0, {len})"));
        }
        if lo < at {
            return Err(format!("the ranges overlap at {lo}"));
        }
        if lo > at {
            return Err(format!("[{at}, {lo}) is in no part"));
        }
        at = hi;
    }
    if at < len {
        return Err(format!("[{at}, {len}) is in no part"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parts_are_disjoint_and_cover_the_search_for_any_count() {
        for len in [0usize, 1, 5, 8, 17, 100] {
            for count in 1..=12u64 {
                let ranges: Vec<[u64; 2]> = (0..count)
                    .map(|i| Part::new(i, count).unwrap().range(len))
                    .map(|r| [r.start as u64, r.end as u64])
                    .collect();
                assert!(check_cover(&ranges, len as u64).is_ok(), "{len} {count}");
                let sizes: Vec<u64> = ranges.iter().map(|[a, b]| b - a).collect();
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1, "nearly equal: {sizes:?}");
            }
        }
        assert!(check_cover(&[[0, 3], [4, 5]], 5).unwrap_err().contains("[3, 4) is in no part"));
        assert!(check_cover(&[[0, 3], [2, 5]], 5).unwrap_err().contains("overlap"));
        assert!(check_cover(&[[0, 3]], 5).unwrap_err().contains("[3, 5)"));
    }

    #[test]
    fn a_part_is_read_from_i_slash_n_and_refused_otherwise() {
        assert_eq!(Part::parse("2/7").unwrap(), Part { index: 2, count: 7 });
        assert_eq!(Part::parse("2/7").unwrap().to_string(), "2/7");
        for bad in ["7/7", "1/0", "a/3", "3", "-1/3", "1/2/3"] {
            let e = Part::parse(bad).unwrap_err().to_string();
            assert!(e.contains("shard"), "{bad}: {e}");
        }
    }
}
