//! Sharding one rollout batch: shard `i` of `n` rolls out a contiguous block of the paths
//! (every soil sample of each; sample `k` perturbs the soil the same way for every path, so a
//! path's rollouts do not depend on which others share its batch) and writes their raw results;
//! [`merge`] checks the shards belong together and reassembles the results in path order, so
//! ranking them gives exactly the unsharded ranking. This module owns the shard file.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::cost::{CostWeights, RankBy};
use super::{BatchSpec, RolloutResult};

/// `I/N`: shard `I` (0-based) of `N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardId {
    /// This shard, 0-based.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for ShardId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected I/N with 0 <= I < N, e.g. 0/4");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl ShardId {
    /// The paths of this shard out of `n_paths`: contiguous, sizes differing by at most one.
    pub fn paths(&self, n_paths: usize) -> Range<usize> {
        let at = |k: usize| k * n_paths / self.count;
        at(self.index)..at(self.index + 1)
    }
}

/// One shard's results. Its file carries a digest of everything in it, the shard's place
/// and its block of rollouts together, checked when read: a shard whose results were
/// replaced by another shard's of the same count no longer reads as that shard.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(into = "ShardFile", try_from = "ShardFile")]
pub struct RankShard {
    /// Which shard.
    pub shard: ShardId,
    /// Terrain name.
    pub terrain: String,
    /// Rover name.
    pub rover: String,
    /// The batch settings (the same for every shard).
    pub spec: BatchSpec,
    /// Cost weights.
    pub weights: CostWeights,
    /// Ranking statistic.
    pub rank_by: RankBy,
    /// Backend that ran it.
    pub backend: String,
    /// Names of all the batch's paths, in order.
    pub names: Vec<String>,
    /// Index of this shard's first path.
    pub first_path: usize,
    /// Its rollouts: `soil_samples` per path, path-major.
    pub results: Vec<RolloutResult>,
}

/// A shard as its file holds it: [`RankShard`]'s fields and their digest.
#[derive(Serialize, Deserialize)]
struct ShardFile {
    shard: ShardId,
    terrain: String,
    rover: String,
    spec: BatchSpec,
    weights: CostWeights,
    rank_by: RankBy,
    backend: String,
    names: Vec<String>,
    first_path: usize,
    results: Vec<RolloutResult>,
    /// [`digest`] of the fields above.
    digest: String,
}

impl RankShard {
    /// The digest of the shard: 64-bit FNV-1a of its fields' JSON, in hex. Not a defence
    /// against forgery; it catches a file whose parts come from different shards.
    pub fn digest(&self) -> String {
        let fields = (
            self.shard,
            &self.terrain,
            &self.rover,
            self.spec,
            self.weights,
            self.rank_by,
            &self.backend,
            &self.names,
            self.first_path,
            &self.results,
        );
        let bytes = serde_json::to_vec(&fields).expect("a shard serialises to JSON");
        let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
        });
        format!("{h:016x}")
    }
}

impl From<RankShard> for ShardFile {
    fn from(s: RankShard) -> Self {
        let digest = s.digest();
        Self {
            shard: s.shard,
            terrain: s.terrain,
            rover: s.rover,
            spec: s.spec,
            weights: s.weights,
            rank_by: s.rank_by,
            backend: s.backend,
            names: s.names,
            first_path: s.first_path,
            results: s.results,
            digest,
        }
    }
}

impl TryFrom<ShardFile> for RankShard {
    type Error = String;
    fn try_from(f: ShardFile) -> Result<Self, String> {
        let s = Self {
            shard: f.shard,
            terrain: f.terrain,
            rover: f.rover,
            spec: f.spec,
            weights: f.weights,
            rank_by: f.rank_by,
            backend: f.backend,
            names: f.names,
            first_path: f.first_path,
            results: f.results,
        };
        let want = s.digest();
        if f.digest != want {
            return Err(format!(
                "shard {}/{}: its digest is {}, its contents give {want}: results from another \
                 shard, or an edited file (run `hfta rank --shard {}/{}` again)",
                s.shard.index, s.shard.count, f.digest, s.shard.index, s.shard.count
            ));
        }
        Ok(s)
    }
}

/// Shards that do not make one batch.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    /// A shard file is unreadable or not a shard.
    #[error(transparent)]
    Input(#[from] crate::io::InputError),
    /// Shards disagree or some are missing.
    #[error("{path}: {msg}")]
    Mismatch {
        /// The shard at fault.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

impl RankShard {
    /// Read a shard file.
    pub fn read(path: &Path) -> Result<Self, crate::io::InputError> {
        crate::io::parse_json(path, &crate::io::read_text(path)?)
    }
}

/// The reassembled batch: every path's results in order, and the settings they share.
#[derive(Debug)]
pub struct Merged {
    /// The shards' common settings (the first shard, results emptied).
    pub header: RankShard,
    /// All rollouts, path-major.
    pub results: Vec<RolloutResult>,
}

/// Check that `shards` (any order) are all `N` shards of one batch, then reassemble.
pub fn merge(mut shards: Vec<(PathBuf, RankShard)>) -> Result<Merged, ShardError> {
    let mismatch = |p: &Path, msg: String| ShardError::Mismatch {
        path: p.to_path_buf(),
        msg,
    };
    let Some((p0, first)) = shards.first().cloned() else {
        return Err(mismatch(Path::new("(none)"), "no shards given".into()));
    };
    let n = first.shard.count;
    shards.sort_by_key(|(_, s)| s.shard.index);
    for (k, (p, s)) in shards.iter().enumerate() {
        let same = s.terrain == first.terrain
            && s.rover == first.rover
            && s.names == first.names
            && s.shard.count == n
            && serde_json::to_value(s.spec).ok() == serde_json::to_value(first.spec).ok()
            && serde_json::to_value(s.weights).ok() == serde_json::to_value(first.weights).ok()
            && s.rank_by == first.rank_by;
        if !same {
            return Err(mismatch(
                p,
                format!(
                    "not the batch of {} (terrain, rover, paths or settings differ)",
                    p0.display()
                ),
            ));
        }
        if s.shard.index < k {
            return Err(mismatch(
                p,
                format!("shard {}/{n} is given twice", s.shard.index),
            ));
        }
        if s.shard.index > k {
            return Err(mismatch(p, format!("shard {k}/{n} is missing")));
        }
        let want = s.shard.paths(s.names.len());
        if s.first_path != want.start || s.results.len() != want.len() * s.spec.soil_samples {
            return Err(mismatch(
                p,
                format!(
                    "holds {} rollouts from path {}, expected {} from path {}",
                    s.results.len(),
                    s.first_path,
                    want.len() * s.spec.soil_samples,
                    want.start
                ),
            ));
        }
    }
    if shards.len() != n {
        let (p, _) = shards.last().expect("non-empty");
        return Err(mismatch(p, format!("{} of {n} shards given", shards.len())));
    }
    let mut results = Vec::new();
    for (_, s) in &mut shards {
        results.append(&mut s.results);
    }
    let mut header = first;
    header.results.clear();
    Ok(Merged { header, results })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_paths_once_in_order() {
        for n_paths in [1usize, 7, 512, 4096] {
            for count in [1usize, 3, 4, 9] {
                let mut next = 0;
                for index in 0..count {
                    let r = ShardId { index, count }.paths(n_paths);
                    assert_eq!(r.start, next);
                    assert!(r.len() + 1 >= n_paths / count && r.len() <= n_paths / count + 1);
                    next = r.end;
                }
                assert_eq!(next, n_paths);
            }
        }
    }

    #[test]
    fn shard_ids_parse_and_refuse_nonsense() {
        assert_eq!(
            "2/4".parse::<ShardId>().unwrap(),
            ShardId { index: 2, count: 4 }
        );
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2"] {
            assert!(bad.parse::<ShardId>().is_err(), "{bad}");
        }
    }
}
