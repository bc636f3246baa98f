//! Campaigns: many plans as one job. A spec (TOML) lists terrains with start/goal pairs
//! (explicit, or seeded random traversable ones), rovers, soil-sample counts, candidate counts
//! and iterations; it expands, the same way every time, into jobs with stable ids. Each job is
//! one `hfta plan` whose result is written atomically into the campaign folder ([`job`]), so
//! the jobs can run in any order, on any machine, any number of times: locally with a pool,
//! or as a SLURM job array ([`slurm`]); [`table`] counts and merges what is there. The
//! expansion is kept in the folder ([`expansion`]) and read back as input; a job's id, the
//! name of its result file, cannot leave the folder ([`job_id`]).

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::io::InputError;
use crate::rollout::cost::RankBy;
use crate::terrain::Terrain;
use crate::terrain::maps::Triage;

pub mod expansion;
pub mod job;
pub mod job_id;
pub mod pool;

pub use job_id::JobId;
pub mod slurm;
pub mod table;

/// A terrain of the spec and its pairs.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainEntry {
    /// Shipped terrain name, manifest or DEM (relative to the spec's folder).
    pub terrain: String,
    /// Explicit pairs `[start_x, start_y, goal_x, goal_y]`, local metres.
    #[serde(default)]
    pub pairs: Vec<[f32; 4]>,
    /// This many more pairs, drawn at random (seeded) on traversable cells.
    #[serde(default)]
    pub random_pairs: usize,
}

/// The campaign spec file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Campaign name (default: the spec file's stem).
    #[serde(default)]
    pub name: Option<String>,
    /// Seed of the random pairs and of every plan's perturbations.
    #[serde(default = "one")]
    pub seed: u64,
    /// Terrains and their pairs.
    pub terrains: Vec<TerrainEntry>,
    /// Rover presets or TOML files.
    #[serde(default = "default_rovers")]
    pub rovers: Vec<String>,
    /// Soil samples per candidate (1: nominal soil only), one job per value.
    #[serde(default = "ones")]
    pub soil_samples: Vec<usize>,
    /// Candidates per plan, one job per value.
    #[serde(default = "default_candidates")]
    pub candidates: Vec<usize>,
    /// Refinement iterations (1: one shot), one job per value.
    #[serde(default = "ones")]
    pub iterations: Vec<usize>,
    /// Ranking statistic.
    #[serde(default = "mean")]
    pub rank_by: RankBy,
}

fn one() -> u64 {
    1
}
fn ones() -> Vec<usize> {
    vec![1]
}
fn mean() -> RankBy {
    RankBy::Mean
}
fn default_rovers() -> Vec<String> {
    vec!["rocky8".into()]
}
fn default_candidates() -> Vec<usize> {
    vec![64]
}

/// One plan of the campaign.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Stable id: terrain, pair, rover and settings (the result file's name).
    pub id: JobId,
    /// Terrain as the spec gives it.
    pub terrain: String,
    /// Pair number on that terrain (explicit pairs first).
    pub pair: usize,
    /// Start, local metres.
    pub start: [f32; 2],
    /// Goal, local metres.
    pub goal: [f32; 2],
    /// Rover as the spec gives it.
    pub rover: String,
    /// Soil samples per candidate.
    pub soil_samples: usize,
    /// Candidates (per iteration when refining).
    pub candidates: usize,
    /// Refinement iterations.
    pub iterations: usize,
    /// Perturbation seed.
    pub seed: u64,
    /// Ranking statistic.
    pub rank_by: RankBy,
}

/// A loaded, expanded campaign.
#[derive(Clone, Debug)]
pub struct Campaign {
    /// Name.
    pub name: String,
    /// The spec file.
    pub spec_path: PathBuf,
    /// The folder results go to.
    pub dir: PathBuf,
    /// The jobs, in a fixed order.
    pub jobs: Vec<Job>,
}

/// Most random pairs one terrain may ask for.
pub const MAX_RANDOM_PAIRS: usize = 10_000;

/// Most jobs one spec may expand to.
pub const MAX_JOBS: usize = 1_000_000;

fn slug(s: &str) -> String {
    let stem = Path::new(s)
        .file_stem()
        .map_or(s.to_string(), |x| x.to_string_lossy().to_string());
    stem.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
}

fn resolve(spec_dir: &Path, s: &str) -> String {
    let p = spec_dir.join(s);
    if Path::new(s).is_relative() && p.exists() {
        p.display().to_string()
    } else {
        s.to_string()
    }
}

/// `n` pairs on traversable cells of `maps`' triage that a plan with `pp` accepts as start
/// and goal (clear of every not-traversable cell by its clearance: [`crate::plan::check_free`]
/// on the plan's own cost grid), inside a 10% margin, at least 40% of the map's smaller side
/// apart; seeded, so the same spec draws the same pairs.
pub fn random_pairs(
    t: &Terrain,
    maps: &crate::terrain::maps::Maps,
    pp: &crate::plan::PlanParams,
    n: usize,
    seed: u64,
) -> Vec<[f32; 4]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let [x0, y0, x1, y1] = t.height.extent_w();
    let (mx, my) = (0.1 * (x1 - x0), 0.1 * (y1 - y0));
    let min_d = 0.4 * (x1 - x0).min(y1 - y0);
    let grid = crate::plan::prepare(maps, pp).grid;
    let triage = &maps.triage;
    let ok = |p: [f32; 2]| {
        triage.cell_of(p).is_some_and(|(i, j)| {
            *triage.at(i, j) == Triage::Traversable
                && crate::plan::check_free(&grid, triage.idx(i, j), "start", p, pp).is_ok()
        })
    };
    let mut out = Vec::new();
    for _ in 0..n.saturating_mul(10_000) {
        if out.len() == n {
            break;
        }
        let mut p = || {
            [
                rng.random_range(x0 + mx..x1 - mx),
                rng.random_range(y0 + my..y1 - my),
            ]
        };
        let (a, b) = (p(), p());
        if ok(a) && ok(b) && crate::path::dist(a, b) >= min_d {
            out.push([a[0], a[1], b[0], b[1]]);
        }
    }
    out
}

/// Expand the spec into its jobs: terrain by terrain (loaded to draw its random pairs on its
/// triage), pair by pair, then rovers, soil samples, candidates and iterations.
fn expand(spec_path: &Path, spec: &Spec) -> Result<Vec<Job>, InputError> {
    let field = |f: &str, msg: String| InputError::field(spec_path, f, msg);
    let spec_dir = spec_path.parent().unwrap_or(Path::new("."));
    let mut jobs = Vec::new();
    for (k, e) in spec.terrains.iter().enumerate() {
        // A pair with NaN or inf could not be written into its result file (JSON has no NaN)
        // and stayed pending forever.
        if let Some((pi, p)) = e
            .pairs
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
        {
            return Err(field(
                &format!("terrains[{k}].pairs[{pi}]"),
                format!(
                    "four finite numbers [start_x, start_y, goal_x, goal_y] in local metres, got {p:?}"
                ),
            ));
        }
        // The terrain's own error (its file, its field) said as the spec's entry that names it.
        let t = Terrain::load(&resolve(spec_dir, &e.terrain))
            .map_err(|err| field(&format!("terrains[{k}].terrain"), err.to_string()))?;
        let mut pairs = e.pairs.clone();
        if e.random_pairs > MAX_RANDOM_PAIRS {
            return Err(field(
                &format!("terrains[{k}].random_pairs"),
                format!("at most {MAX_RANDOM_PAIRS}, got {}", e.random_pairs),
            ));
        }
        if e.random_pairs > 0 {
            let maps = crate::terrain::maps::compute(&t, &Default::default(), t.triage)
                .map_err(|m| field(&format!("terrains[{k}]"), m.to_string()))?;
            // Clear for the widest of the spec's rovers, as its plans will ask.
            let pp = spec
                .rovers
                .iter()
                .filter_map(|r| crate::rollout::Rover::load(&resolve(spec_dir, r)).ok())
                .map(|r| {
                    crate::pipeline::PlanRequest::new([0.0; 2], [0.0; 2])
                        .rover(r)
                        .plan_params()
                })
                .max_by(|a, b| a.clearance_m.total_cmp(&b.clearance_m))
                .unwrap_or_default();
            let drawn = random_pairs(&t, &maps, &pp, e.random_pairs, spec.seed ^ (k as u64) << 32);
            if drawn.len() < e.random_pairs {
                return Err(field(
                    &format!("terrains[{k}].random_pairs"),
                    format!(
                        "only {} traversable pairs found on {}",
                        drawn.len(),
                        e.terrain
                    ),
                ));
            }
            pairs.extend(drawn);
        }
        if pairs.is_empty() {
            return Err(field(
                &format!("terrains[{k}]"),
                "give pairs or random_pairs".into(),
            ));
        }
        for (pi, p) in pairs.iter().enumerate() {
            for r in &spec.rovers {
                for &s in &spec.soil_samples {
                    for &c in &spec.candidates {
                        for &it in &spec.iterations {
                            let id = JobId::new(format!(
                                "{}-p{pi:02}-{}-s{s}-c{c}-i{it}",
                                slug(&e.terrain),
                                slug(r)
                            ))
                            .map_err(|b| field(&format!("terrains[{k}].terrain"), b.to_string()))?;
                            jobs.push(Job {
                                id,
                                terrain: e.terrain.clone(),
                                pair: pi,
                                start: [p[0], p[1]],
                                goal: [p[2], p[3]],
                                rover: r.clone(),
                                soil_samples: s,
                                candidates: c,
                                iterations: it,
                                seed: spec.seed,
                                rank_by: spec.rank_by,
                            });
                        }
                    }
                }
            }
            if jobs.len() > MAX_JOBS {
                return Err(field(
                    "terrains",
                    format!("expands to more than {MAX_JOBS} jobs"),
                ));
            }
        }
    }
    let mut ids: Vec<&JobId> = jobs.iter().map(|j| &j.id).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(field(
            "terrains",
            format!(
                "two jobs share the id `{}` (a terrain or rover listed twice?)",
                w[0]
            ),
        ));
    }
    Ok(jobs)
}

impl Campaign {
    /// Load the spec and expand it; `dir` overrides the folder (default: the spec's path
    /// without its extension).
    pub fn load(spec_path: &Path, dir: Option<&Path>) -> Result<Self, InputError> {
        let text = crate::io::read_text(spec_path)?;
        let spec: Spec = crate::io::parse_toml(spec_path, &text)?;
        let field = |f: &str, msg: String| InputError::field(spec_path, f, msg);
        if spec.terrains.is_empty() {
            return Err(field("terrains", "at least one [[terrains]] entry".into()));
        }
        for (name, v, lo, hi) in [
            ("soil_samples", &spec.soil_samples, 1, 64),
            (
                "candidates",
                &spec.candidates,
                2,
                crate::plan::MAX_CANDIDATES,
            ),
            ("iterations", &spec.iterations, 1, 64),
        ] {
            if v.is_empty() || v.iter().any(|&x| x < lo || x > hi) {
                return Err(field(
                    name,
                    format!("a list of integers in {lo}..={hi}, got {v:?}"),
                ));
            }
        }
        if spec.rovers.is_empty() {
            return Err(field("rovers", "at least one rover".into()));
        }
        let spec_dir = spec_path.parent().unwrap_or(Path::new("."));
        for (k, r) in spec.rovers.iter().enumerate() {
            crate::rollout::Rover::load(&resolve(spec_dir, r))
                .map_err(|e| field(&format!("rovers[{k}]"), e.to_string()))?;
        }
        let dir = dir.map_or_else(|| spec_path.with_extension(""), Path::to_path_buf);
        let files: Vec<(usize, PathBuf)> = (spec.terrains.iter().enumerate())
            .map(|(k, e)| (k, crate::terrain::resolve(&resolve(spec_dir, &e.terrain))))
            .collect();
        let key = expansion::key(&text, files.iter().map(|(k, p)| (*k, p.as_path())));
        let cache = dir.join("expansion.json");
        let jobs = match expansion::read::<Job>(&cache)? {
            Some(e) if e.key == key => e.jobs,
            _ => {
                let e = expansion::Kept {
                    key,
                    jobs: expand(spec_path, &spec)?,
                };
                expansion::keep(&cache, &e);
                e.jobs
            }
        };
        let name = spec
            .name
            .clone()
            .unwrap_or_else(|| slug(&spec_path.display().to_string()));
        Ok(Self {
            name,
            spec_path: spec_path.to_path_buf(),
            dir,
            jobs,
        })
    }

    /// A spec's terrain or rover file name as a path from here (relative names are the spec
    /// folder's; jobs keep them as the spec gives them, so a result stays the job's wherever
    /// the spec is opened from).
    pub fn resolve(&self, name: &str) -> String {
        resolve(self.spec_path.parent().unwrap_or(Path::new(".")), name)
    }

    /// Where job `j`'s result goes: inside the folder's `jobs/`, since a [`JobId`] holds no
    /// path separator or dot.
    pub fn result_path(&self, j: &Job) -> PathBuf {
        self.dir.join("jobs").join(format!("{}.json", j.id))
    }

    /// The jobs of array task `index` when each task runs `chunk` jobs.
    pub fn chunk(&self, index: usize, chunk: usize) -> &[Job] {
        let lo = index.saturating_mul(chunk).min(self.jobs.len());
        let hi = lo.saturating_add(chunk).min(self.jobs.len());
        &self.jobs[lo..hi]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(dir: &Path, text: &str) -> PathBuf {
        let p = dir.join("c.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn a_spec_expands_to_stable_ids_and_the_same_pairs_every_time() {
        let d = tempfile::tempdir().unwrap();
        let p = spec(
            d.path(),
            "seed = 3\nrovers = ['rocky8', 'p3at']\nsoil_samples = [1, 4]\n\
             [[terrains]]\nterrain = 'hemisphere'\npairs = [[12, 6, 32, 6]]\nrandom_pairs = 2\n",
        );
        let a = Campaign::load(&p, None).unwrap();
        assert_eq!(a.jobs.len(), 3 * 2 * 2);
        assert_eq!(a.jobs[0].id.as_str(), "hemisphere-p00-rocky8-s1-c64-i1");
        assert_eq!(a.dir, d.path().join("c"));
        // The second load reads the expansion the first kept; a changed spec expands anew.
        assert!(a.dir.join("expansion.json").exists());
        let b = Campaign::load(&p, None).unwrap();
        assert_eq!(a.jobs, b.jobs);
        std::fs::write(
            &p,
            std::fs::read_to_string(&p)
                .unwrap()
                .replace("seed = 3", "seed = 4"),
        )
        .unwrap();
        let c = Campaign::load(&p, None).unwrap();
        assert_eq!(
            c.jobs[..4],
            a.jobs[..4]
                .iter()
                .map(|j| Job {
                    seed: 4,
                    ..j.clone()
                })
                .collect::<Vec<_>>()[..]
        );
        assert_ne!(
            c.jobs[4].start, a.jobs[4].start,
            "new seed, new random pairs"
        );
        // The random pairs sit on traversable cells, far enough apart.
        let t = Terrain::load("hemisphere").unwrap();
        let m = crate::terrain::maps::compute(&t, &Default::default(), t.triage).unwrap();
        for j in &a.jobs[4..] {
            for p in [j.start, j.goal] {
                let (i, k) = m.triage.cell_of(p).unwrap();
                assert_eq!(*m.triage.at(i, k), Triage::Traversable);
            }
            assert!(crate::path::dist(j.start, j.goal) > 8.0);
        }
        assert_eq!(a.chunk(2, 5).len(), 2);
        assert!(a.chunk(3, 5).is_empty());
    }

    /// Random pairs are starts and goals the rover's own plan accepts: planned with the
    /// P3-AT (0.49 m clearance) on the Mars yard's boulders, none is refused as too close to
    /// a not-traversable cell, where pairs drawn on traversable cells alone are.
    #[test]
    fn random_pairs_are_clear_of_obstacles_for_the_rover() {
        use crate::pipeline::{self, PipelineError, PlanRequest};
        use crate::plan::PlanError;
        let t = Terrain::load("mars-yard").unwrap();
        let maps = crate::terrain::maps::compute(&t, &Default::default(), t.triage).unwrap();
        let rover = crate::rollout::Rover::p3at();
        let pp = PlanRequest::new([0.0; 2], [0.0; 2])
            .rover(rover.clone())
            .plan_params();
        let refused = |pairs: &[[f32; 4]]| {
            pairs
                .iter()
                .filter(|p| {
                    let req = PlanRequest::new([p[0], p[1]], [p[2], p[3]])
                        .candidates(2)
                        .rover(rover.clone());
                    let mut cpu = crate::rollout::backend::Backend::Cpu;
                    matches!(
                        pipeline::plan(&t, &req, &mut cpu, &mut |_, _, _| {}),
                        Err(PipelineError::Plan(PlanError::Blocked { .. }))
                    )
                })
                .count()
        };
        let clear = random_pairs(&t, &maps, &pp, 40, 11);
        assert_eq!(clear.len(), 40);
        assert_eq!(refused(&clear), 0);
        // Without the clearance (the rule before): the same draw lands some pairs too close.
        let bare = crate::plan::PlanParams {
            clearance_m: 0.0,
            ..pp
        };
        let loose = random_pairs(&t, &maps, &bare, 40, 11);
        assert!(
            refused(&loose) > 0,
            "the test's draw needs pairs near the boulders"
        );
    }

    /// Jobs keep a terrain file's name as the spec gives it and resolve it against the spec's
    /// folder when run, so a result is the same job's whether the spec was opened by a
    /// relative or an absolute path (a SLURM task opens it by its absolute path).
    #[test]
    fn jobs_keep_terrain_files_as_the_spec_names_them() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(
            d.path().join("flat.toml"),
            "name = 'flat'\ncell_m = 0.1\n[height.flat]\nsize_m = [6.0, 6.0]\n[soil]\ndefault = 'clay'\n",
        )
        .unwrap();
        let p = spec(
            d.path(),
            "[[terrains]]\nterrain = 'flat.toml'\npairs = [[1, 1, 5, 5]]\n",
        );
        let c = Campaign::load(&p, None).unwrap();
        assert_eq!(c.jobs[0].terrain, "flat.toml");
        assert_eq!(
            c.resolve(&c.jobs[0].terrain),
            d.path().join("flat.toml").display().to_string()
        );
        assert_eq!(c.resolve("hemisphere"), "hemisphere");
    }

    #[test]
    fn bad_specs_name_the_field() {
        let d = tempfile::tempdir().unwrap();
        for (text, want) in [
            (
                "[[terrains]]\nterrain = 'hemisphere'\n",
                "pairs or random_pairs",
            ),
            (
                "candidates = [1]\n[[terrains]]\nterrain = 'hemisphere'\npairs = [[1,1,2,2]]\n",
                "candidates",
            ),
            ("terrains = []\n", "terrains"),
            ("bogus = 1\nterrains = []\n", "bogus"),
            (
                "rovers = ['nope']\n[[terrains]]\nterrain = 'hemisphere'\npairs = [[1,1,2,2]]\n",
                "nope",
            ),
            (
                "[[terrains]]\nterrain = 'hemisphere'\npairs = [[1,1,2,2]]\n[[terrains]]\nterrain = 'hemisphere'\npairs = [[1,1,2,2]]\n",
                "share the id",
            ),
        ] {
            let e = Campaign::load(&spec(d.path(), text), None)
                .unwrap_err()
                .to_string();
            assert!(e.contains(want) && e.contains("c.toml"), "{text}: {e}");
        }
    }
}
