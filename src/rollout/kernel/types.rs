//! Structs shared with the GPU kernel. Keep in sync with `shaders/rollout.wgsl`: same field
//! order, f32/u32 only, explicit padding; `tests/wgsl_layout.rs` checks sizes and offsets.

use bytemuck::{Pod, Zeroable};

use crate::control::follower::Gains;
use crate::kernel_math::COMMAND_QUEUE;

/// Rollout status codes (`State::status`).
pub mod status {
    /// Still driving.
    pub const RUNNING: u32 = 0;
    /// Reached the last waypoint.
    pub const REACHED: u32 = 1;
    /// No progress over the stuck window (slip near 100%).
    pub const STUCK: u32 = 2;
    /// A side (or the front or rear) of the rover lost all its load.
    pub const TIP_OVER: u32 = 3;
    /// Lateral demand beyond the soil's shear capacity.
    pub const SLIDE: u32 = 4;
    /// A wheel entered an obstacle or nodata cell.
    pub const OBSTACLE: u32 = 5;
    /// A wheel left the map.
    pub const OFF_MAP: u32 = 6;
    /// Ran out of time.
    pub const TIMEOUT: u32 = 7;
    /// Faster than commanded by half the cruise speed for a whole stuck window (the wheels no
    /// longer hold the rover).
    pub const RUNAWAY: u32 = 8;
}

/// Per-cell soil index that marks an obstacle.
pub const OBSTACLE_CELL: u32 = 0xFFFF_FFFF;

/// Everything the kernel needs that is the same for every rollout of a batch.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct SimParams {
    /// Grid columns.
    pub nx: u32,
    /// Grid rows.
    pub ny: u32,
    /// Soil classes per sample.
    pub n_classes: u32,
    /// Wheels in use (<= 8).
    pub n_wheels: u32,
    /// Grid origin x, m.
    pub origin_x: f32,
    /// Grid origin y, m.
    pub origin_y: f32,
    /// Cell size, m.
    pub cell_m: f32,
    /// Time step, s.
    pub dt: f32,
    /// Rover mass, kg.
    pub mass_kg: f32,
    /// Gravity, m/s^2.
    pub gravity: f32,
    /// CoM height, m.
    pub cg_height_m: f32,
    /// Yaw inertia, kg m^2.
    pub yaw_inertia: f32,
    /// Wheel radius, m.
    pub wheel_radius_m: f32,
    /// Wheel width, m.
    pub wheel_width_m: f32,
    /// Rim speed limit, m/s.
    pub max_speed_mps: f32,
    /// Motor time constant, s.
    pub motor_tau_s: f32,
    /// 0 skid steer, 1 all-wheel steer.
    pub steer_mode: u32,
    /// sum of x_i^2 over the wheels, m^2 (load transfer).
    pub sum_x2: f32,
    /// sum of y_i^2 over the wheels, m^2.
    pub sum_y2: f32,
    /// Steps between stuck checks.
    pub stuck_window_steps: u32,
    /// Least progress along the path per stuck window, m.
    pub stuck_min_progress_m: f32,
    /// 1 / cell size, 1/m.
    pub inv_cell: f32,
    /// Control period in steps (>= 1): cycle n runs at `n * period_steps`
    /// (`crate::control::timing`).
    pub period_steps: f32,
    /// Age of the pose a cycle sees, steps.
    pub sense_latency_steps: f32,
    /// From a cycle to its command reaching the motors, steps.
    pub command_latency_steps: f32,
    /// Padding to the follower's constants' 16-byte boundary.
    pub _pad: [u32; 3],
    /// The follower's constants (the yaw-rate command limit, the rover's, among them; the
    /// physics has no yaw-rate limit of its own). At offset 112, a multiple of 16 as a struct
    /// member of a uniform needs; its 48 bytes end on the wheels' 16-byte boundary.
    pub gains: Gains,
    /// Per wheel: body x, body y, pitch-fit weight, roll-fit weight.
    pub wheels: [[f32; 4]; 8],
}

// WGSL's uniform layout for a struct member: its offset and its span multiples of 16.
const _: () = assert!(
    std::mem::offset_of!(SimParams, gains) % 16 == 0
        && std::mem::size_of::<Gains>().is_multiple_of(16)
);

/// One rollout: a path slice of the batch's point buffer and a soil sample.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Job {
    /// First point in the batch's path buffer.
    pub path_start: u32,
    /// Number of points (>= 2).
    pub path_len: u32,
    /// Soil sample index.
    pub soil_sample: u32,
    /// Step budget (timeout).
    pub max_steps: u32,
    /// Spacing of this path's (evenly resampled) points, m.
    pub ds_m: f32,
    /// Padding.
    pub _pad: [f32; 3],
}

/// The state of one rollout, kept between step chunks and returned as its result.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct State {
    /// World x, m.
    pub x: f32,
    /// World y, m.
    pub y: f32,
    /// Heading, rad.
    pub yaw: f32,
    /// Body forward speed along the slope, m/s.
    pub v: f32,
    /// Body lateral drift speed, m/s.
    pub v_y: f32,
    /// Yaw rate, rad/s.
    pub omega: f32,
    /// Simulated time, s.
    pub t: f32,
    /// Wheel energy, J (eq. 3).
    pub energy_j: f32,
    /// Path error integral, m s (eq. 1-2).
    pub path_error_ms: f32,
    /// Integral of the mean wheel slip ratio, s.
    pub slip_time: f32,
    /// Distance lost to slip (world minus wheel odometry, eq. 4 accumulated), m.
    pub slip_dist_m: f32,
    /// Distance travelled, m.
    pub dist_m: f32,
    /// Lateral slip of the last step (warm start).
    pub beta: f32,
    /// Body acceleration of the last step, m/s^2.
    pub accel: f32,
    /// Progress along the path at the last stuck check, m.
    pub checkpoint_m: f32,
    /// Largest wheel power seen, W.
    pub peak_power_w: f32,
    /// Last achieved segment.
    pub wp: u32,
    /// Steps taken.
    pub step: u32,
    /// Status code (see [`status`]).
    pub status: u32,
    /// Sensings so far (commands issued).
    pub n_sensed: u32,
    /// Wheel rim speeds (motor states), m/s.
    pub u: [f32; 8],
    /// Commands that reached the motors (their cycles, counted).
    pub n_applied: u32,
    /// Path error at the last sensing (eq. 1), m.
    pub err_m: f32,
    /// Progress along the path at the last sensing, m.
    pub progress_m: f32,
    /// Body speed command in effect, m/s.
    pub v_cmd: f32,
    /// Yaw-rate command in effect, rad/s.
    pub omega_cmd: f32,
    /// Steps since the last stuck check that ran faster than commanded by half the cruise
    /// speed (a runaway when it is every one of them).
    pub overspeed_steps: u32,
    /// 1 once a cycle found the rover arrived (the cycle `n_sensed - 1`; the rollout ends at
    /// its instant).
    pub arriving: u32,
    /// Padding.
    pub _pad: u32,
    /// Speed commands issued but not yet in effect, ring of [`COMMAND_QUEUE`] by `n % 8`.
    pub queue_v: [f32; COMMAND_QUEUE],
    /// Their yaw-rate commands.
    pub queue_omega: [f32; COMMAND_QUEUE],
}

/// What the kernel leaves of a finished rollout, the only part of its [`State`] the host reads
/// back from the device (36 bytes against the state's 208): how it ended and its totals.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Totals {
    /// Status code (see [`status`]).
    pub status: u32,
    /// Simulated time, s.
    pub t: f32,
    /// Wheel energy, J (eq. 3).
    pub energy_j: f32,
    /// Path error integral, m s (eq. 1-2).
    pub path_error_ms: f32,
    /// Integral of the mean wheel slip ratio, s.
    pub slip_time: f32,
    /// Distance lost to slip, m.
    pub slip_dist_m: f32,
    /// Distance travelled, m.
    pub dist_m: f32,
    /// Steps taken.
    pub step: u32,
    /// Largest wheel power seen, W.
    pub peak_power_w: f32,
}

// The sizes the GPU module's read-back figures quote.
const _: () = assert!(size_of::<State>() == 208 && size_of::<Totals>() == 36);

impl From<&State> for Totals {
    /// The twin of the WGSL `totals_of`.
    fn from(s: &State) -> Self {
        Self {
            status: s.status,
            t: s.t,
            energy_j: s.energy_j,
            path_error_ms: s.path_error_ms,
            slip_time: s.slip_time,
            slip_dist_m: s.slip_dist_m,
            dist_m: s.dist_m,
            step: s.step,
            peak_power_w: s.peak_power_w,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::{OBSTACLE_CELL, status};
    use crate::kernel_math::{COMMAND_QUEUE, NEAR_WINDOW};
    use crate::rollout::cpu::reference as twin;

    /// `const NAME: TYPE = VALUE;` lines of the kernel, by name.
    fn wgsl_constants() -> HashMap<String, String> {
        let src = include_str!("../../../shaders/rollout.wgsl");
        src.lines()
            .filter_map(|l| {
                let rest = l.trim().strip_prefix("const ")?;
                let (name, rest) = rest.split_once(':')?;
                let (_, value) = rest.split_once('=')?;
                Some((
                    name.trim().to_string(),
                    value.trim().trim_end_matches(';').to_string(),
                ))
            })
            .collect()
    }

    fn as_u32(v: &str) -> u32 {
        let v = v.trim_end_matches('u');
        match v.strip_prefix("0x") {
            Some(h) => u32::from_str_radix(h, 16).unwrap(),
            None => v.parse().unwrap(),
        }
    }

    #[test]
    fn every_constant_the_wgsl_mirrors_equals_the_rust_one() {
        let w = wgsl_constants();
        let get = |name: &str| {
            w.get(name)
                .unwrap_or_else(|| panic!("shaders/rollout.wgsl has no const {name}"))
                .as_str()
        };
        let ints: [(&str, u32); 15] = [
            ("RUNNING", status::RUNNING),
            ("REACHED", status::REACHED),
            ("STUCK", status::STUCK),
            ("TIP_OVER", status::TIP_OVER),
            ("SLIDE", status::SLIDE),
            ("OBSTACLE", status::OBSTACLE),
            ("OFF_MAP", status::OFF_MAP),
            ("TIMEOUT", status::TIMEOUT),
            ("RUNAWAY", status::RUNAWAY),
            ("OBSTACLE_CELL", OBSTACLE_CELL),
            ("OFF_MAP_CELL", twin::OFF_MAP_CELL),
            ("NEWTON_ITERS", twin::NEWTON_ITERS as u32),
            ("NEAR_WINDOW", NEAR_WINDOW),
            ("COMMAND_QUEUE", COMMAND_QUEUE as u32),
            ("WORKGROUP", crate::rollout::gpu::WORKGROUP),
        ];
        for (name, v) in ints {
            assert_eq!(as_u32(get(name)), v, "{name}");
        }
        use crate::kernel_math::approx as ap;
        let floats: [(&str, f32); 17] = [
            ("LATERAL_MIN_N", twin::LATERAL_MIN_N),
            ("SPEED_TOL_MPS", twin::SPEED_TOL_MPS),
            ("BETA_TOL", twin::BETA_TOL),
            ("YAW_TOL_RPS", twin::YAW_TOL_RPS),
            ("ACCEL_TAU_S", twin::ACCEL_TAU_S),
            ("V_EPS", twin::V_EPS),
            ("SERIES_BELOW", crate::rollout::kernel::wheel::SERIES_BELOW),
            ("LOG2_E", std::f32::consts::LOG2_E),
            ("PI", std::f32::consts::PI),
            ("TAU", std::f32::consts::TAU),
            ("LN2_HI", ap::LN2_HI),
            ("LN2_LO", ap::LN2_LO),
            ("SQRT_2", std::f32::consts::SQRT_2),
            ("FRAC_2_PI", std::f32::consts::FRAC_2_PI),
            ("PIO2_1", ap::PIO2_1),
            ("PIO2_2", ap::PIO2_2),
            ("PIO2_3", ap::PIO2_3),
        ];
        for (name, v) in floats {
            let x: f32 = get(name).parse().unwrap();
            assert_eq!(x, v, "{name}: WGSL {x}, Rust {v}");
        }
    }
}
