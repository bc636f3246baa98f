//! Rollouts: every candidate path driven by a rover with the yard's slip-compensating carrot
//! follower over the terrain's soil (the SWS-1 model, `docs/model.md`), on the CPU (SIMD
//! lanes) or the GPU (wgpu), then ranked by the thesis's HFTA cost.

pub mod backend;
pub mod cost;
pub mod cpu;
pub mod gpu;
pub mod kernel;
pub mod plant;
pub mod rover;
pub mod shard;
pub mod soil_sample;

use serde::{Deserialize, Serialize};

use crate::path::{self, NamedPath, PathError};
use crate::terrain::Terrain;
use kernel::types::{Job, State, status};
pub use plant::Plant;
use plant::path_spacing;
pub use rover::{Rover, Steering};

/// How a rollout ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Reached the last waypoint.
    Reached,
    /// Stopped making progress (slip near 100%).
    Stuck,
    /// Lost all load on one side, the front or the rear.
    TipOver,
    /// Lateral demand beyond the soil's capacity.
    Slide,
    /// Drove into an obstacle or nodata cell.
    Obstacle,
    /// Left the map.
    OffMap,
    /// Ran out of time.
    Timeout,
}

impl Outcome {
    /// From a kernel status code.
    pub fn from_code(c: u32) -> Self {
        match c {
            status::REACHED => Self::Reached,
            status::STUCK => Self::Stuck,
            status::TIP_OVER => Self::TipOver,
            status::SLIDE => Self::Slide,
            status::OBSTACLE => Self::Obstacle,
            status::OFF_MAP => Self::OffMap,
            _ => Self::Timeout,
        }
    }
    /// Whether the rollout failed.
    pub fn failed(self) -> bool {
        self != Self::Reached
    }
    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Reached => "reached",
            Self::Stuck => "stuck",
            Self::TipOver => "tip-over",
            Self::Slide => "slide",
            Self::Obstacle => "obstacle",
            Self::OffMap => "off-map",
            Self::Timeout => "timeout",
        }
    }
}

/// The result of one rollout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RolloutResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Simulated time, s.
    pub time_s: f32,
    /// Wheel energy (eq. 3), J.
    pub energy_j: f32,
    /// Path error (eq. 1-2), m s.
    pub path_error_ms: f32,
    /// Time-mean wheel slip ratio.
    pub mean_slip: f32,
    /// Distance lost to slip, m.
    pub slip_dist_m: f32,
    /// Distance travelled, m.
    pub dist_m: f32,
    /// Steps simulated.
    pub steps: u32,
    /// Peak wheel power, W.
    pub peak_power_w: f32,
}

impl From<&State> for RolloutResult {
    fn from(s: &State) -> Self {
        Self {
            outcome: Outcome::from_code(s.status),
            time_s: s.t,
            energy_j: s.energy_j,
            path_error_ms: s.path_error_ms,
            mean_slip: if s.t > 0.0 { s.slip_time / s.t } else { 0.0 },
            slip_dist_m: s.slip_dist_m,
            dist_m: s.dist_m,
            steps: s.step,
            peak_power_w: s.peak_power_w,
        }
    }
}

/// Bad rollout input.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// A path is malformed or off the map.
    #[error(transparent)]
    Path(#[from] PathError),
    /// A setting is out of range.
    #[error("{field}: {expected}")]
    Setting {
        /// The setting.
        field: &'static str,
        /// What was expected.
        expected: String,
    },
    /// The GPU backend failed.
    #[error("GPU backend: {0}")]
    Gpu(String),
}

/// The most rollouts one batch may hold (candidates x soil samples): each keeps a 208-byte
/// state and a result, so a batch at the limit needs about 300 MB.
pub const MAX_ROLLOUTS: usize = 1 << 20;

/// Batch settings.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct BatchSpec {
    /// Time step, s.
    pub dt: f32,
    /// Soil samples per candidate (1 = nominal soil only).
    pub soil_samples: usize,
    /// Seed of the soil samples.
    pub soil_seed: u64,
    /// Spacing the paths are resampled to, m (0: a fifth of the carrot radius).
    pub spacing_m: f32,
    /// Adaptive carrot (eq. 6) instead of fixed carrot.
    pub adaptive: bool,
}

impl Default for BatchSpec {
    fn default() -> Self {
        Self {
            // The dt study's choice (`hfta bench --dt-study`, README "Time step"): 0.06 s also
            // passes on hfta-512, but there the 9 Hz loop with 0.5 s of latency needs more
            // commands in flight than the kernels queue, and the energy bias over bumps grows.
            dt: 0.05,
            soil_samples: 1,
            soil_seed: 7,
            spacing_m: 0.0,
            adaptive: false,
        }
    }
}

/// Everything a backend needs, laid out as the kernel's buffers: the plant and the jobs.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Terrain buffers and constants.
    pub plant: Plant,
    /// Points of all paths.
    pub points: Vec<[f32; 2]>,
    /// One job per candidate x soil sample, candidate-major.
    pub jobs: Vec<Job>,
    /// Candidates.
    pub n_candidates: usize,
    /// Soil samples per candidate.
    pub n_samples: usize,
}

impl Batch {
    /// Build a batch: every path x every soil sample. Paths are validated (at least two
    /// distinct, finite, on-map points) and resampled evenly.
    pub fn new(
        t: &Terrain,
        rover: &Rover,
        paths: &[NamedPath],
        spec: &BatchSpec,
    ) -> Result<Self, RolloutError> {
        let plant = Plant::new(t, rover, spec)?;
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
        let extent = t.height.extent_w();
        for p in paths {
            p.validate(Some(extent))?;
        }
        let spacing = path_spacing(rover, spec);
        let mut points = Vec::new();
        let mut jobs = Vec::with_capacity(paths.len() * spec.soil_samples);
        for p in paths {
            let r = path::resample(&p.points, spacing);
            let len = path::length(&r);
            let ds = len / (r.len() - 1) as f32;
            let budget_s = 4.0 * len / rover.follower.cruise_speed_mps + 30.0;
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
            plant,
            points,
            jobs,
            n_candidates: paths.len(),
            n_samples: spec.soil_samples,
        })
    }

    /// The CPU kernel's view.
    pub fn inputs(&self) -> cpu::Inputs<'_> {
        self.plant.inputs(&self.points, &self.jobs)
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
