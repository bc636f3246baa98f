//! The plant: what a rollout's physics needs that does not depend on the path. The terrain as
//! the kernel's buffers (heights, the soil class of each cell with the obstacle cells marked,
//! the soil table of every soil sample) and the rover's, the follower's and the controller
//! timing's constants. A [`super::Batch`] adds the candidates' paths and jobs; the simulated
//! Pioneer ([`crate::yard::sim`]) steps the same plant with the wheel speeds it is sent.

use crate::control::follower::{Gains, Timing};
use crate::terrain::Terrain;

use super::cpu::reference::{self, Inputs, Physics};
use super::kernel::types::{Job, OBSTACLE_CELL, SimParams, State};
use super::kernel::wheel::SoilGpu;
use super::soil_sample;
use super::{BatchSpec, RolloutError, Rover, Steering};

/// Terrain buffers and constants, laid out as the kernel reads them.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Constants.
    pub params: SimParams,
    /// Heights, row-major.
    pub heights: Vec<f32>,
    /// Soil class per cell, or [`OBSTACLE_CELL`].
    pub cells: Vec<u32>,
    /// Soil table `sample * n_classes + class`.
    pub soils: Vec<SoilGpu>,
    /// Identity of the terrain buffers (a hash of heights and cells), so a backend uploads a
    /// terrain once per plan.
    pub terrain_key: u64,
}

impl Plant {
    /// The plant of `rover` on `t` with the settings of `spec` (time step, soil samples and
    /// their seed, the follower's law and spacing).
    pub fn new(t: &Terrain, rover: &Rover, spec: &BatchSpec) -> Result<Self, RolloutError> {
        // Below 1 ms a rollout of a few hundred seconds is millions of steps.
        if !(spec.dt >= 1e-3 && spec.dt <= 0.1) {
            return Err(RolloutError::Setting {
                field: "dt",
                expected: format!("0.001 <= dt <= 0.1 s, got {}", spec.dt),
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
            terrain_key,
        })
    }

    /// The CPU kernel's view of this plant with `points` and `jobs`.
    pub fn inputs<'a>(&'a self, points: &'a [[f32; 2]], jobs: &'a [Job]) -> Inputs<'a> {
        Inputs {
            params: &self.params,
            heights: &self.heights,
            cells: &self.cells,
            soils: &self.soils,
            points,
            jobs,
        }
    }

    /// Advance a skid-steered rover one step driven by side rim speeds, m/s, on soil sample
    /// `soil_sample` ([`reference::plant_step`]); `None` once it stopped (`s.status` says why).
    pub fn step_sides(
        &self,
        soil_sample: u32,
        s: &mut State,
        left_mps: f32,
        right_mps: f32,
    ) -> Option<Physics> {
        reference::plant_step(&self.inputs(&[], &[]), soil_sample, s, left_mps, right_mps)
    }
}

/// Spacing the paths are resampled to: the setting, or the follower's (a fifth of the carrot
/// radius).
pub(crate) fn path_spacing(rover: &Rover, spec: &BatchSpec) -> f32 {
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
        gains: g,
        stuck_window_steps: ((5.0 / spec.dt).round() as u32).max(1),
        stuck_min_progress_m: 0.05,
        inv_cell: 1.0 / t.height.cell_m,
        period_steps: timing.period_steps,
        latency_steps: timing.latency_steps,
        wheels,
    }
}
