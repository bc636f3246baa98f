//! The measurement model of the soil filter: a window of the drive replayed on the rollouts'
//! plant, from the window's first observed pose, the wheels turning at the rim speeds the robot
//! reported (interpolated between reports), so what the replay predicts of the body's motion
//! and wheel energy depends on the soil alone (SWS-1's wheel-soil balance, `docs/model.md`).

use bytemuck::Zeroable;

use super::observation::{Sample, body_rates};
use crate::pose::Pose2;
use crate::rollout::cpu::reference::{side_speeds, under_way};
use crate::rollout::kernel::types::{OBSTACLE_CELL, State, status};
use crate::rollout::{MovingStart, Plant};

/// What a replay predicts at the window's samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Replayed {
    /// The pose at each sample's time (the first is the observed start).
    pub poses: Vec<Pose2>,
    /// Wheel energy over the window (eq. 3), J.
    pub energy_j: f64,
    /// The replayed rover stopped (tipped, slid, off the map) before the window's end.
    pub stopped: bool,
}

/// Replay `window` (at least two samples, in time order) on `plant` under its soil sample
/// `soil_sample`. The plant's step is the replay's; steps are laid on the samples' times so the
/// replayed time is the window's within half a step.
pub fn replay(plant: &Plant, soil_sample: u32, window: &[Sample]) -> Replayed {
    let p0 = window[0].pose;
    // Under way at the window's start: its first two poses' rates, the rims as reported.
    let (v0, w0) = body_rates(&window[0], &window[1]);
    let start = MovingStart {
        yaw_rad: p0.yaw_rad as f32,
        speed_mps: v0 as f32,
        yaw_rate_rps: w0 as f32,
        rims_mps: window[0].wheels_mps.map(|w| w as f32),
    };
    let at_rest = State {
        x: p0.x_m as f32,
        y: p0.y_m as f32,
        ..State::zeroed()
    };
    let mut s = under_way(&start, &plant.params, at_rest);
    let dt = plant.params.dt as f64;
    let mut poses = vec![p0];
    let mut energy_j = 0.0;
    let mut steps_done = 0i64;
    let mut stopped = false;
    for k in 1..window.len() {
        let (a, b) = (&window[k - 1], &window[k]);
        let target = ((b.t_s - window[0].t_s) / dt).round() as i64;
        let n = (target - steps_done).max(0);
        for j in 0..n {
            // Rim speeds at the step's middle, the reports interpolated.
            let f = (j as f64 + 0.5) / n as f64;
            let w = [
                a.wheels_mps[0] + f * (b.wheels_mps[0] - a.wheels_mps[0]),
                a.wheels_mps[1] + f * (b.wheels_mps[1] - a.wheels_mps[1]),
            ];
            // The rims are at the reported speeds: with u at its command the motors' lag
            // leaves it there.
            s.u = side_speeds(&plant.params, w[0] as f32, w[1] as f32);
            if s.status != status::RUNNING {
                stopped = true;
                continue;
            }
            match plant.step_sides(soil_sample, &mut s, w[0] as f32, w[1] as f32) {
                Some(ph) => energy_j += ph.power_w as f64 * dt,
                None => stopped = true,
            }
        }
        steps_done += n;
        poses.push(Pose2 {
            x_m: s.x as f64,
            y_m: s.y as f64,
            yaw_rad: s.yaw as f64,
        });
    }
    Replayed {
        poses,
        energy_j,
        stopped,
    }
}

/// The soil classes under the wheels over `window` (from the observed poses and the plant's
/// cells) and the share of wheel-samples on each, largest first; obstacle and off-map cells
/// are not counted.
pub fn classes_under(plant: &Plant, window: &[Sample]) -> Vec<(u32, f64)> {
    let p = &plant.params;
    let mut counts = vec![0usize; p.n_classes as usize];
    let mut total = 0usize;
    for smp in window {
        for i in 0..p.n_wheels as usize {
            let [x, y] = smp
                .pose
                .apply([p.wheels[i][0] as f64, p.wheels[i][1] as f64]);
            let fx = ((x - p.origin_x as f64) / p.cell_m as f64).floor();
            let fy = ((y - p.origin_y as f64) / p.cell_m as f64).floor();
            if fx < 0.0 || fy < 0.0 || fx >= p.nx as f64 || fy >= p.ny as f64 {
                continue;
            }
            let c = plant.cells[fy as usize * p.nx as usize + fx as usize];
            if c != OBSTACLE_CELL && (c as usize) < counts.len() {
                counts[c as usize] += 1;
                total += 1;
            }
        }
    }
    let mut out: Vec<(u32, f64)> = counts
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| (c as u32, *n as f64 / total as f64))
        .collect();
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    out
}
