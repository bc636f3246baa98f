//! Rollouts: every candidate path driven by a rover with the yard's slip-compensating carrot
//! follower over the terrain's soil (the SWS-1 model, `docs/model.md`), on the CPU (SIMD
//! lanes) or the GPU (wgpu), then ranked by the thesis's HFTA cost.

pub mod backend;
pub mod cost;
pub mod cpu;
pub mod gpu;
pub mod rover;
pub mod soil_sample;
pub mod types;
pub mod wheel;

use serde::{Deserialize, Serialize};

use crate::control::follower::{Gains, Timing};
use crate::path::{self, NamedPath, PathError};
use crate::terrain::Terrain;
pub use rover::{Rover, Steering};
use types::{Job, OBSTACLE_CELL, SimParams, State, status};
use wheel::SoilGpu;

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
            dt: 0.02,
            soil_samples: 1,
            soil_seed: 7,
            spacing_m: 0.0,
            adaptive: false,
        }
    }
}

/// Everything a backend needs, laid out as the kernel's buffers.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Constants.
    pub params: SimParams,
    /// Heights, row-major.
    pub heights: Vec<f32>,
    /// Soil class per cell, or [`OBSTACLE_CELL`].
    pub cells: Vec<u32>,
    /// Soil table `sample * n_classes + class`.
    pub soils: Vec<SoilGpu>,
    /// Points of all paths.
    pub points: Vec<[f32; 2]>,
    /// One job per candidate x soil sample, candidate-major.
    pub jobs: Vec<Job>,
    /// Candidates.
    pub n_candidates: usize,
    /// Soil samples per candidate.
    pub n_samples: usize,
    /// Identity of the terrain buffers (a hash of heights and cells), so a backend uploads a
    /// terrain once per plan.
    pub terrain_key: u64,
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
        if !(spec.dt > 0.0 && spec.dt <= 0.1) {
            return Err(RolloutError::Setting {
                field: "dt",
                expected: format!("0 < dt <= 0.1 s, got {}", spec.dt),
            });
        }
        if spec.soil_samples == 0 || spec.soil_samples > 4096 {
            return Err(RolloutError::Setting {
                field: "soil samples",
                expected: "1 to 4096".into(),
            });
        }
        let timing = Timing::new(&rover.follower, spec.dt)
            .map_err(|(field, expected)| RolloutError::Setting { field, expected })?;
        if spec.adaptive && !(rover.follower.adaptive_alpha_s > 0.0) {
            return Err(RolloutError::Setting {
                field: "follower.adaptive_alpha_s",
                expected: format!(
                    "a positive alpha for the adaptive carrot (rover {}), got {}",
                    rover.name, rover.follower.adaptive_alpha_s
                ),
            });
        }
        let extent = t.height.extent_w();
        for p in paths {
            p.validate(Some(extent))?;
        }
        let params = sim_params(t, rover, spec, timing);
        let heights: Vec<f32> = t
            .height
            .data
            .iter()
            .map(|h| if h.is_finite() { *h } else { 0.0 })
            .collect();
        let cells: Vec<u32> = t
            .soil
            .data
            .iter()
            .zip(&t.obstacle.data)
            .map(|(&c, &o)| if o { OBSTACLE_CELL } else { c as u32 })
            .collect();
        let soils: Vec<SoilGpu> = soil_sample::sample(&t.soils, spec.soil_samples, spec.soil_seed)
            .into_iter()
            .map(|s| s.with_wheel(rover.wheel_radius_m, rover.wheel_width_m))
            .collect();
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
        let terrain_key = {
            use std::hash::Hasher;
            let mut h = std::hash::DefaultHasher::new();
            h.write(bytemuck::cast_slice(&heights));
            h.write(bytemuck::cast_slice(&cells));
            h.write_u32(t.height.nx as u32);
            h.finish()
        };
        Ok(Self {
            params,
            heights,
            cells,
            soils,
            points,
            jobs,
            n_candidates: paths.len(),
            n_samples: spec.soil_samples,
            terrain_key,
        })
    }

    /// The CPU kernel's view.
    pub fn inputs(&self) -> cpu::Inputs<'_> {
        cpu::Inputs {
            params: &self.params,
            heights: &self.heights,
            cells: &self.cells,
            soils: &self.soils,
            points: &self.points,
            jobs: &self.jobs,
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
        results.iter().map(|r| r.steps as u64).sum::<u64>() * self.params.n_wheels as u64
    }
}

/// Spacing the paths are resampled to: the setting, or the follower's (a fifth of the carrot
/// radius).
fn path_spacing(rover: &Rover, spec: &BatchSpec) -> f32 {
    if spec.spacing_m > 0.0 {
        spec.spacing_m
    } else {
        rover.follower.spacing_m()
    }
}

/// The follower's constants for a batch: the rover's follower with the batch's law.
fn gains(rover: &Rover, spec: &BatchSpec) -> Gains {
    Gains::new(
        &rover.follower,
        spec.adaptive,
        rover.max_yaw_rate_dps.to_radians(),
        path_spacing(rover, spec),
    )
}

/// Batch constants from terrain, rover, settings and the controller's timing at `spec.dt`.
fn sim_params(t: &Terrain, rover: &Rover, spec: &BatchSpec, timing: Timing) -> SimParams {
    let fit = rover.plane_fit_weights();
    let mut wheels = [[0.0f32; 4]; 8];
    for (k, w) in rover.wheels_b.iter().enumerate() {
        wheels[k] = [w[0], w[1], fit[k][0], fit[k][1]];
    }
    let g = gains(rover, spec);
    SimParams {
        nx: t.height.nx as u32,
        ny: t.height.ny as u32,
        n_classes: t.soils.len() as u32,
        n_wheels: rover.wheels_b.len() as u32,
        origin_x: t.height.origin_w[0],
        origin_y: t.height.origin_w[1],
        cell_m: t.height.cell_m,
        dt: spec.dt,
        mass_kg: rover.mass_kg,
        gravity: 9.81,
        cg_height_m: rover.cg_height_m,
        yaw_inertia: rover.yaw_inertia_kgm2,
        wheel_radius_m: rover.wheel_radius_m,
        wheel_width_m: rover.wheel_width_m,
        max_speed_mps: rover.max_speed_mps,
        max_yaw_rate: rover.max_yaw_rate_dps.to_radians(),
        motor_tau_s: rover.motor_tau_s,
        steer_mode: match rover.steering {
            Steering::Skid => 0,
            Steering::AllWheel => 1,
        },
        sum_x2: rover
            .wheels_b
            .iter()
            .map(|w| w[0] * w[0])
            .sum::<f32>()
            .max(1e-6),
        sum_y2: rover
            .wheels_b
            .iter()
            .map(|w| w[1] * w[1])
            .sum::<f32>()
            .max(1e-6),
        carrot_radius_m: g.carrot_radius_m,
        adaptive_alpha_s: g.adaptive_alpha_s,
        carrot_min_m: g.carrot_min_m,
        carrot_max_m: g.carrot_max_m,
        heading_gain: g.heading_gain,
        slow_angle_rad: g.slow_angle_rad,
        cruise_speed_mps: g.cruise_speed_mps,
        goal_tol_m: g.goal_tol_m,
        search_window: g.search_window,
        stuck_window_steps: ((5.0 / spec.dt).round() as u32).max(1),
        stuck_min_progress_m: 0.05,
        inv_cell: 1.0 / t.height.cell_m,
        period_steps: timing.period_steps,
        latency_steps: timing.latency_steps,
        _pad_timing: [0; 2],
        wheels,
    }
}
