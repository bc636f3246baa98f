//! The plant: what a rollout's physics needs that does not depend on the path. The terrain as
//! the kernel's buffers (heights, the soil class of each cell with the obstacle cells marked,
//! the soil table of every soil sample) and the rover's, the follower's and the controller
//! timing's constants. It is built once per plan and shared by every batch of it
//! ([`super::batch::Batch::on`] adds the candidates' paths and jobs); the simulated Pioneer
//! ([`crate::yard::sim`]) steps the same plant with the wheel speeds it is sent.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::control::follower::FollowerSetup;
use crate::terrain::Terrain;

use super::cpu::reference::{self, Inputs, Physics};
use super::kernel::types::{Job, OBSTACLE_CELL, SimParams, State};
use super::kernel::wheel::SoilGpu;
use super::rover::{Rover, Steering};
use super::soil_sample;
use super::spec::{BatchSpec, RolloutError};

/// Standard gravity of the plant's physics and of the terramechanics around it, m/s^2.
pub const GRAVITY_MPS2: f32 = 9.81;

/// Plants built by this process (see [`Plant::built`]).
static BUILT: AtomicU64 = AtomicU64::new(0);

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
    /// The rover it was built for.
    pub rover: Rover,
    /// The settings it was built with.
    pub spec: BatchSpec,
    /// The rover's follower under the spec's law, checked.
    pub follower: FollowerSetup,
    /// The map's extent, world m (`[x0, y0, x1, y1]`): paths must lie inside it.
    pub extent_w: [f32; 4],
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
        let follower = rover.follower_setup(spec.law, spec.dt, path_spacing(rover, spec))?;
        let params = sim_params(t, rover, spec, &follower);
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
        BUILT.fetch_add(1, Ordering::Relaxed);
        Ok(Self {
            params,
            heights,
            cells,
            soils,
            terrain_key,
            rover: rover.clone(),
            spec: *spec,
            follower,
            extent_w: t.height.extent_w(),
        })
    }

    /// This plant with the soil table `rows` in place of its seeded samples: `samples x
    /// classes` soils, sample-major (what [`soil_sample::sample`] draws; the soil filter's
    /// posterior, [`crate::learn::SoilFilter::soil_table`]). The spec's sample count follows,
    /// so a batch on it rolls every candidate out under every sample.
    ///
    /// # Panics
    /// When `rows` is empty or not a whole number of samples of the plant's classes (a
    /// caller's bug, not an input).
    pub fn with_soils(mut self, rows: &[crate::terrain::SoilParams]) -> Self {
        self.set_soils(rows);
        self
    }

    /// [`Self::with_soils`] in place (a plant kept across re-rankings and filter updates, its
    /// terrain buffers neither rebuilt nor copied).
    ///
    /// # Panics
    /// As [`Self::with_soils`].
    pub fn set_soils(&mut self, rows: &[crate::terrain::SoilParams]) {
        let n_cls = self.params.n_classes as usize;
        assert!(
            !rows.is_empty() && rows.len().is_multiple_of(n_cls),
            "a soil table of {} rows for {n_cls} classes",
            rows.len()
        );
        let (r, w) = (self.rover.wheel_radius_m, self.rover.wheel_width_m);
        self.soils = rows
            .iter()
            .map(|s| SoilGpu::from(s).with_wheel(r, w))
            .collect();
        self.spec.soil_samples = rows.len() / n_cls;
    }

    /// How many plants this process has built: a plan builds one, whatever its batches.
    pub fn built() -> u64 {
        BUILT.load(Ordering::Relaxed)
    }

    /// Spacing the paths are resampled to, m.
    pub fn spacing_m(&self) -> f32 {
        path_spacing(&self.rover, &self.spec)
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
            moving: None,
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

/// Batch constants from terrain, rover, settings and the rover's follower at `spec.dt`.
fn sim_params(t: &Terrain, rover: &Rover, spec: &BatchSpec, f: &FollowerSetup) -> SimParams {
    let (g, timing) = (f.gains, f.timing);
    let fit = rover.plane_fit_weights();
    let mut wheels = [[0.0f32; 4]; 8];
    for (k, w) in rover.wheels_b.iter().enumerate() {
        wheels[k] = [w[0], w[1], fit[k][0], fit[k][1]];
    }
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
        gravity: GRAVITY_MPS2,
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
        sense_latency_steps: timing.sense_latency_steps,
        command_latency_steps: timing.command_latency_steps,
        _pad: [0; 3],
        wheels,
    }
}
