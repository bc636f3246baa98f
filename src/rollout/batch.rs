//! A batch: one plant and the candidates' paths laid out as the kernel's jobs.

use std::sync::Arc;

use crate::path::{self, NamedPath};
use crate::terrain::Terrain;

use super::cpu;
use super::kernel::types::Job;
use super::moving_start::MovingStart;
use super::plant::Plant;
use super::result::RolloutResult;
use super::rover::Rover;
use super::spec::{BatchSpec, MAX_ROLLOUTS, RolloutError};

/// Everything a backend needs, laid out as the kernel's buffers: the plant (shared by every
/// batch of a plan) and the jobs.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Terrain buffers and constants, with the rover and settings they were built for.
    pub plant: Arc<Plant>,
    /// Points of all paths.
    pub points: Vec<[f32; 2]>,
    /// One job per candidate x soil sample, candidate-major.
    pub jobs: Vec<Job>,
    /// Candidates.
    pub n_candidates: usize,
    /// Soil samples per candidate.
    pub n_samples: usize,
    /// Where every rollout starts under way (the rest of a drive); `None`: at rest.
    pub moving: Option<MovingStart>,
}

impl Batch {
    /// A batch of one-off `paths` on a plant of its own (tests, examples, `hfta rank`): a
    /// plan builds its [`Plant`] once and calls [`Batch::on`] for every batch.
    pub fn new(
        t: &Terrain,
        rover: &Rover,
        paths: &[NamedPath],
        spec: &BatchSpec,
    ) -> Result<Self, RolloutError> {
        Self::on(&Arc::new(Plant::new(t, rover, spec)?), paths)
    }

    /// Every path x every soil sample of `plant`. Paths are validated (at least two distinct,
    /// finite, on-map points) and resampled evenly; each job's step budget is the rover's
    /// [`Rover::time_budget_s`] for its path.
    pub fn on(plant: &Arc<Plant>, paths: &[NamedPath]) -> Result<Self, RolloutError> {
        let spec = &plant.spec;
        let n_jobs = paths.len().saturating_mul(spec.soil_samples);
        if n_jobs > MAX_ROLLOUTS {
            return Err(RolloutError::Setting {
                field: "candidates x soil samples",
                expected: format!(
                    "at most {MAX_ROLLOUTS} rollouts in one batch, got {} x {} = {n_jobs}",
                    paths.len(),
                    spec.soil_samples
                ),
            });
        }
        for p in paths {
            p.validate(Some(plant.extent_w))?;
        }
        let spacing = plant.spacing_m();
        let mut points = Vec::new();
        let mut jobs = Vec::with_capacity(n_jobs);
        for p in paths {
            let r = path::resample_checked(&p.name, &p.points, spacing)?;
            let len = path::length(&r);
            let ds = len / (r.len() - 1) as f32;
            let budget_s = plant.rover.time_budget_s(len);
            let start = points.len() as u32;
            points.extend_from_slice(&r);
            for k in 0..spec.soil_samples {
                jobs.push(Job {
                    path_start: start,
                    path_len: r.len() as u32,
                    soil_sample: k as u32,
                    max_steps: (budget_s / spec.dt).ceil() as u32,
                    ds_m: ds,
                    _pad: [0.0; 3],
                });
            }
        }
        Ok(Self {
            plant: plant.clone(),
            points,
            jobs,
            n_candidates: paths.len(),
            n_samples: spec.soil_samples,
            moving: None,
        })
    }

    /// Append `other`'s candidates after this batch's (a refinement's next iteration); both
    /// must share one plant.
    pub fn append(&mut self, other: Batch) {
        assert!(
            Arc::ptr_eq(&self.plant, &other.plant),
            "appended batches share one plant"
        );
        assert_eq!(self.moving, other.moving, "appended batches start alike");
        let offset = self.points.len() as u32;
        self.points.extend_from_slice(&other.points);
        self.jobs.extend(other.jobs.into_iter().map(|j| Job {
            path_start: j.path_start + offset,
            ..j
        }));
        self.n_candidates += other.n_candidates;
    }

    /// The CPU kernel's view.
    pub fn inputs(&self) -> cpu::Inputs<'_> {
        cpu::Inputs {
            moving: self.moving.as_ref(),
            ..self.plant.inputs(&self.points, &self.jobs)
        }
    }

    /// Path points of candidate `c` as resampled for the rollouts.
    pub fn path_points(&self, c: usize) -> &[[f32; 2]] {
        let j = &self.jobs[c * self.n_samples];
        &self.points[j.path_start as usize..(j.path_start + j.path_len) as usize]
    }

    /// Run on the CPU.
    pub fn run_cpu(&self) -> Vec<RolloutResult> {
        self.run_cpu_with_progress(&mut |_, _| {})
    }

    /// Run on the CPU, calling `progress(done, total)` now and then.
    pub fn run_cpu_with_progress(
        &self,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Vec<RolloutResult> {
        cpu::run_batch(&self.inputs(), progress)
            .iter()
            .map(RolloutResult::from)
            .collect()
    }

    /// Rerun one job on the CPU recording every step (for plots).
    pub fn trace(&self, job: usize) -> (RolloutResult, Vec<cpu::TracePoint>) {
        let mut tr = Vec::new();
        let s = cpu::run_job(&self.inputs(), &self.jobs[job], Some(&mut tr));
        (RolloutResult::from(&s), tr)
    }

    /// Wheel-steps simulated by a finished batch.
    pub fn wheel_steps(&self, results: &[RolloutResult]) -> u64 {
        results.iter().map(|r| r.steps as u64).sum::<u64>() * self.plant.params.n_wheels as u64
    }
}
