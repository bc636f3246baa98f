//! A campaign's kept expansion, `expansion.json` in its folder: the jobs a spec expanded to
//! and the key of what they were expanded from, so every SLURM task reads the same jobs
//! instead of drawing the random pairs again. It is read as input: a file that does not
//! parse (a job id that is no file name, `../../escaped`; a field missing) is refused, never
//! used or overwritten.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::io::InputError;

/// The jobs `J` of an expansion, with what they were expanded from.
#[derive(Serialize, Deserialize)]
pub struct Kept<J> {
    /// [`key`] of the spec.
    pub key: String,
    /// The jobs, in order.
    pub jobs: Vec<J>,
}

/// What an expansion depends on: the spec's `text` and, for each of its terrains that is a
/// file (`terrain_files`, in order, the others left out), its size and modification time
/// (random pairs are drawn on its maps).
pub fn key<'a>(text: &str, terrain_files: impl Iterator<Item = (usize, &'a Path)>) -> String {
    // The rule random pairs are drawn by (v2: clear of the widest rover's clearance).
    let mut key = format!("random-pairs v2\n{text}");
    for (k, p) in terrain_files {
        if let Ok(m) = std::fs::metadata(p) {
            let t = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
            key.push_str(&format!(
                "\n# terrains[{k}]: {} bytes, modified {t:?}",
                m.len()
            ));
        }
    }
    key
}

/// The expansion kept at `cache`: `None` where there is none to read.
pub fn read<J: DeserializeOwned>(cache: &Path) -> Result<Option<Kept<J>>, InputError> {
    let Ok(text) = crate::io::read_text(cache) else {
        return Ok(None);
    };
    crate::io::parse_json(cache, &text)
        .map(Some)
        .map_err(|e| match e {
            InputError::Line {
                path,
                line,
                expected,
            } => InputError::Line {
                path,
                line,
                expected: format!(
                    "{expected} (not an expansion hfta wrote: remove it to expand the spec again)"
                ),
            },
            e => e,
        })
}

/// Keep `e` at `cache` for the next load. A folder that cannot be written is reported by
/// whatever writes results into it.
pub fn keep<J: Serialize>(cache: &Path, e: &Kept<J>) {
    if let Some(d) = cache.parent() {
        let _ = std::fs::create_dir_all(d).and_then(|_| crate::io::write_json_atomic(cache, e));
    }
}
