//! Which part of a sweep a run computes: shard K of N, the contiguous rows
//! `[K·R/N, (K+1)·R/N)` of its R rows (arms × designs), given as `K/N` or
//! taken from a Slurm job array (`super::slurm`), and the name of its
//! results file beside the whole sweep's.

use std::path::{Path, PathBuf};

/// Shard `index` of `count` (0-based) of a sweep's rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// K, 0-based, < `count`.
    pub index: u64,
    /// N, the number of shards.
    pub count: u64,
}

/// A shard that cannot be taken as given: the message says why.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("{0}")]
pub struct ShardError(pub(crate) String);

impl Shard {
    /// Shard 0/1: the whole sweep.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// `K/N` with 0 ≤ K < N.
    pub fn parse(text: &str) -> Result<Shard, ShardError> {
        let bad = || ShardError(format!("--shard must be K/N with 0 ≤ K < N, slurm or slurm/N, got {text}"));
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The rows of `rows` this shard computes.
    pub fn range(&self, rows: u64) -> std::ops::Range<u64> {
        let bound = |k: u64| ((k as u128 * rows as u128) / self.count as u128) as u64;
        bound(self.index)..bound(self.index + 1)
    }

    /// The shard's results file beside the sweep's `path`: `big.arrow` →
    /// `big.shard-0007-of-0032.arrow`.
    pub fn path(&self, path: &Path) -> PathBuf {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let ext = path.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
        path.with_file_name(format!("{stem}.shard-{:04}-of-{:04}{ext}", self.index, self.count))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_given_as_k_of_n() {
        assert_eq!(Shard::parse("3/8"), Ok(Shard { index: 3, count: 8 }));
        assert_eq!(Shard::parse(" 0 / 1 "), Ok(Shard::WHOLE));
        for bad in ["8/8", "1/0", "3", "a/b", "-1/4", ""] {
            assert!(Shard::parse(bad).unwrap_err().to_string().starts_with("--shard must be K/N"), "{bad}");
        }
    }

    #[test]
    fn the_shards_of_a_sweep_cover_its_rows_once_in_order() {
        for (rows, count) in [(10u64, 3u64), (7, 7), (5, 8), (1 << 40, 1000)] {
            let mut next = 0;
            for index in 0..count {
                let r = Shard { index, count }.range(rows);
                assert_eq!(r.start, next, "{rows} rows in {count}: shard {index}");
                assert!(r.end - r.start <= rows.div_ceil(count));
                next = r.end;
            }
            assert_eq!(next, rows);
        }
        assert_eq!(Shard::WHOLE.range(12), 0..12);
    }

    #[test]
    fn a_shard_s_file_is_named_after_the_sweep_s() {
        assert_eq!(
            Shard { index: 7, count: 32 }.path(Path::new("results/big.arrow")),
            PathBuf::from("results/big.shard-0007-of-0032.arrow")
        );
        assert_eq!(Shard { index: 0, count: 2 }.path(Path::new("out")), PathBuf::from("out.shard-0000-of-0002"));
    }
}
