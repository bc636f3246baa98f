//! Running one campaign job: the plan it names, on the CPU lanes (the same figures on every
//! machine of a cluster), and its result file, written atomically (temporary file, rename)
//! so a killed job leaves either its whole result or none. This module owns the result file.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{Campaign, Job};
use std::sync::{Arc, Mutex};

use crate::pipeline::PlanRequest;
use crate::refine::{self, RefineParams};
use crate::rollout::backend::Backend;
use crate::rollout::{Plant, Rover};
use crate::terrain::Terrain;

/// How a job ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Planned and ranked.
    Done,
    /// An error (no path, every candidate failed, a bad terrain); `error` says which.
    Failed,
}

/// What a job found: the chosen candidate's figures and the head of the ranking.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Found {
    /// Chosen candidate.
    pub chosen: String,
    /// Its outcome (reached, tipped, ...).
    pub outcome: String,
    /// Its ranking key (HFTA cost, mean or CVaR per the spec).
    pub cost: f32,
    /// Mean HFTA cost over soil samples.
    pub cost_mean: f32,
    /// CVaR 0.9 of the cost.
    pub cost_cvar90: f32,
    /// Share of soil samples that failed.
    pub p_fail: f32,
    /// Wheel energy, J (nominal soil).
    pub energy_j: f32,
    /// Path error, m*s.
    pub path_error_ms: f32,
    /// Simulated time, s.
    pub time_s: f32,
    /// Candidates ranked.
    pub ranked: usize,
    /// Candidates that failed in every soil sample.
    pub failed_candidates: usize,
    /// The first five of the ranking, best first.
    pub top: Vec<String>,
}

/// A job's result file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JobResult {
    /// The job as expanded (a result for a changed job is stale and reruns).
    pub job: Job,
    /// How it ended.
    pub status: Status,
    /// The error of a failed job.
    pub error: Option<String>,
    /// The figures of a done job.
    pub found: Option<Found>,
    /// Wall time, s (not part of the merged table: it differs run to run).
    pub wall_s: f64,
}

impl Found {
    /// `self` if every figure is finite, else the error a failed job records: a result file
    /// holds finite numbers only (JSON has no NaN: it was written as `null`, the result then
    /// did not read back, and the job stayed pending forever).
    pub fn finite(self) -> Result<Self, String> {
        for (name, v) in [
            ("cost", self.cost),
            ("cost_mean", self.cost_mean),
            ("cost_cvar90", self.cost_cvar90),
            ("p_fail", self.p_fail),
            ("energy_j", self.energy_j),
            ("path_error_ms", self.path_error_ms),
            ("time_s", self.time_s),
        ] {
            if !v.is_finite() {
                return Err(format!(
                    "the chosen candidate's {name} is {v}: no figure to record"
                ));
            }
        }
        Ok(self)
    }
}

impl JobResult {
    /// Read a result file; `None` if it is missing, unreadable or half-written.
    pub fn read(path: &Path) -> Option<Self> {
        let text = std::fs::read_to_string(path).ok()?;
        serde_json::from_str(&text).ok()
    }
}

fn request(job: &Job, rover: Rover) -> PlanRequest {
    PlanRequest::new(job.start, job.goal)
        .candidates(job.candidates)
        .seed(job.seed)
        .soil_samples(job.soil_samples)
        .rover(rover)
        .rank_by(job.rank_by)
}

/// One terrain of [`Terrains`] and the plants built on it.
struct Kept {
    spec: String,
    terrain: Arc<Terrain>,
    plants: Vec<Arc<Plant>>,
}

/// The terrains the last jobs planned on, with their plants, shared by a process's workers:
/// jobs come terrain by terrain, so a large DEM is read once per run of its jobs, not once per
/// job, and the jobs of one rover and one set of batch settings on it share one plant.
#[derive(Default)]
pub struct Terrains {
    recent: Mutex<Vec<Kept>>,
}

impl Terrains {
    /// Terrains kept.
    const KEEP: usize = 2;
    /// Plants kept per terrain (rovers x soil-sample counts of a spec).
    const PLANTS: usize = 8;

    fn get(&self, spec: &str) -> Result<Arc<Terrain>, String> {
        let hit = |r: &[Kept]| r.iter().find(|k| k.spec == spec).map(|k| k.terrain.clone());
        if let Some(t) = self.recent.lock().ok().and_then(|r| hit(&r)) {
            return Ok(t);
        }
        let t = Arc::new(Terrain::load(spec).map_err(|e| e.to_string())?);
        if let Ok(mut r) = self.recent.lock()
            && hit(&r).is_none()
        {
            if r.len() >= Self::KEEP {
                r.remove(0);
            }
            r.push(Kept {
                spec: spec.to_string(),
                terrain: t.clone(),
                plants: Vec::new(),
            });
        }
        Ok(t)
    }

    /// The plant of `req` on terrain `spec` (loaded by [`Terrains::get`]), built once.
    fn plant(&self, spec: &str, t: &Terrain, req: &PlanRequest) -> Result<Arc<Plant>, String> {
        let fits = |p: &Arc<Plant>| p.rover == req.rover && p.spec == req.batch;
        let find = |r: &[Kept]| {
            r.iter()
                .find(|k| k.spec == spec)
                .and_then(|k| k.plants.iter().find(|p| fits(p)).cloned())
        };
        if let Some(p) = self.recent.lock().ok().and_then(|r| find(&r)) {
            return Ok(p);
        }
        let p = Arc::new(Plant::new(t, &req.rover, &req.batch).map_err(|e| e.to_string())?);
        if let Ok(mut r) = self.recent.lock()
            && let Some(k) = r.iter_mut().find(|k| k.spec == spec)
            && !k.plants.iter().any(fits)
        {
            if k.plants.len() >= Self::PLANTS {
                k.plants.remove(0);
            }
            k.plants.push(p.clone());
        }
        Ok(p)
    }
}

/// Plan `job` on the CPU; `Err` carries the message of a failed job.
fn plan(c: &Campaign, job: &Job, terrains: &Terrains) -> Result<Found, String> {
    let spec = c.resolve(&job.terrain);
    let t = terrains.get(&spec)?;
    let rover = Rover::load(&c.resolve(&job.rover)).map_err(|e| e.to_string())?;
    let req = request(job, rover);
    let plant = terrains.plant(&spec, &t, &req)?;
    let rp = RefineParams {
        iterations: job.iterations,
        population: job.candidates,
        elites: RefineParams::default_elites(job.candidates),
        seed: job.seed,
        ..Default::default()
    };
    let mut backend = Backend::Cpu;
    let (out, _) = refine::plan_on(&t, Some(plant), &req, &rp, &mut backend, &mut |_, _, _| {})
        .map_err(|e| e.to_string())?;
    let best = out.chosen().map_err(|e| e.to_string())?;
    Ok(Found {
        chosen: best.name.clone(),
        outcome: best.outcome.name().to_string(),
        cost: best.cost(job.rank_by),
        cost_mean: best.cost_mean,
        cost_cvar90: best.cost_cvar90,
        p_fail: best.p_fail,
        energy_j: best.energy_j,
        path_error_ms: best.path_error_ms,
        time_s: best.time_s,
        ranked: out.scores.len(),
        failed_candidates: out.scores.iter().filter(|s| s.p_fail >= 1.0).count(),
        top: out.scores.iter().take(5).map(|s| s.name.clone()).collect(),
    })
}

/// Run `job` and write its result into the campaign folder; `terrains` keeps what the last
/// jobs loaded.
pub fn run(c: &Campaign, job: &Job, terrains: &Terrains) -> std::io::Result<JobResult> {
    let t0 = Instant::now();
    let (status, error, found) = match plan(c, job, terrains).and_then(Found::finite) {
        Ok(f) => (Status::Done, None, Some(f)),
        Err(e) => (Status::Failed, Some(e), None),
    };
    let r = JobResult {
        job: job.clone(),
        status,
        error,
        found,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    let path = c.result_path(job);
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    crate::io::write_json_atomic(&path, &r)?;
    Ok(r)
}

/// Whether `job` still has to run: no result, a result for a different job (the spec
/// changed), or a failure when `retry_failed`.
pub fn pending(c: &Campaign, job: &Job, retry_failed: bool) -> bool {
    match JobResult::read(&c.result_path(job)) {
        None => true,
        Some(r) if r.job != *job => true,
        Some(r) => retry_failed && r.status == Status::Failed,
    }
}
