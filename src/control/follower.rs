//! The path follower: one law for the rollouts (scalar twin, SIMD lanes, and the WGSL kernel
//! that mirrors it) and for the yard's drive loop. Carrot following (thesis eq. 5) and adaptive
//! carrot following (eq. 6, radius `alpha |v|`), the speed schedule (slow for heading error and
//! near the goal) and the stop rule at the goal live here, with one parameter struct that a
//! rover file sets once; the controller's timing (loop rate, command and sensing latency) is
//! [`crate::control::timing`]'s.
//!
//! Everything is `f32` so that the yard computes exactly what the rollouts computed.

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

use crate::control::timing::Timing;
use crate::kernel_math::NEAR_WINDOW;
use crate::kernel_math::approx::atan2_approx;

/// The follower's law: how the carrot radius is chosen. One type for the rollouts' batch, the
/// plan file and the drive.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Law {
    /// Fixed-radius carrot following (thesis eq. 5).
    #[default]
    Carrot,
    /// Adaptive carrot following, radius alpha |v| clamped (eq. 6).
    Adaptive,
}

impl Law {
    /// Short name, as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Carrot => "carrot",
            Self::Adaptive => "adaptive",
        }
    }
}

pub use crate::control::setting::SettingError;

/// The slowest and fastest control loops the follower accepts, Hz: below 0.5 Hz a command
/// holds for seconds; above 100 Hz no pose source of the yard keeps up.
pub const RATE_RANGE_HZ: (f32, f32) = (0.5, 100.0);

/// The smallest and largest carrot radii the follower accepts, m: the path is resampled at a
/// fifth of the radius, so 2 cm puts waypoints 4 mm apart (a 10 km route would be 2.5 million
/// of them); beyond 100 m a carrot cuts every corner of a field route.
pub const CARROT_RANGE_M: (f32, f32) = (0.02, 100.0);

/// The slowest and fastest cruise speeds the follower accepts, m/s (f64, the command line's
/// precision; compared at f32): below 1 cm/s the time budget of a 10 m path (4 L / v + 30 s)
/// passes an hour, and 1e-9 m/s gave 3.6e10 s; above 10 m/s no yard rover drives.
pub const CRUISE_RANGE_MPS: (f64, f64) = (0.01, 10.0);

/// The follower's settings (a rover file's `[follower]` table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FollowerConfig {
    /// Carrot radius r of fixed carrot following (eq. 5), m. Larger cuts corners more but
    /// steers more calmly.
    pub carrot_radius_m: f32,
    /// Adaptive carrot (eq. 6): r = alpha |v|, s.
    pub adaptive_alpha_s: f32,
    /// Adaptive radius clamp, m.
    pub carrot_min_m: f32,
    /// Adaptive radius clamp, m.
    pub carrot_max_m: f32,
    /// Yaw-rate command per radian of heading error, 1/s.
    pub heading_gain: f32,
    /// Heading error at which the speed command reaches zero (turn in place), degrees.
    pub slow_angle_deg: f32,
    /// Top speed the follower asks for on a straight (either law), m/s.
    pub cruise_speed_mps: f32,
    /// Distance to the last waypoint that counts as arrived, m.
    pub goal_tol_m: f32,
    /// Control-loop rate, Hz: each command holds for one period (the yard's camera loop).
    pub rate_hz: f32,
    /// From a command's issue to the motors, s.
    pub command_latency_s: f32,
    /// Age of the pose the controller sees, s.
    pub sensing_latency_s: f32,
}

impl FollowerConfig {
    /// Spacing the follower's path is resampled to, m: a fifth of the carrot radius.
    pub fn spacing_m(&self) -> f32 {
        self.carrot_radius_m / 5.0
    }

    /// Total loop latency (sensing plus command), s: from the pose a cycle sees to its command
    /// reaching the motors.
    pub fn latency_s(&self) -> f32 {
        self.command_latency_s + self.sensing_latency_s
    }

    /// The controller's timing at rollout step `dt` ([`Timing::new`]).
    pub fn timing(&self, dt: f32) -> Result<Timing, SettingError> {
        Timing::new(
            self.rate_hz,
            self.sensing_latency_s,
            self.command_latency_s,
            dt,
        )
    }

    /// Check ranges (the control rate within [`RATE_RANGE_HZ`] among them); errors name the
    /// setting. The one check of these settings, for the rollouts and the drive alike.
    pub fn check(&self) -> Result<(), SettingError> {
        let pos = |v: f32, f: &'static str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SettingError::new(f, format!("a positive number, got {v}")))
            }
        };
        let non_neg = |v: f32, f: &'static str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(SettingError::new(f, format!("a number >= 0, got {v}")))
            }
        };
        let (c_lo, c_hi) = CARROT_RANGE_M;
        for (v, f) in [
            (self.carrot_radius_m, "follower.carrot_radius_m"),
            (self.carrot_min_m, "follower.carrot_min_m"),
            (self.carrot_max_m, "follower.carrot_max_m"),
        ] {
            if !(v >= c_lo && v <= c_hi) {
                return Err(SettingError::new(
                    f,
                    format!("a carrot radius of {c_lo} to {c_hi} m, got {v}"),
                ));
            }
        }
        pos(self.heading_gain, "follower.heading_gain")?;
        pos(self.slow_angle_deg, "follower.slow_angle_deg")?;
        let (v_lo, v_hi) = (CRUISE_RANGE_MPS.0 as f32, CRUISE_RANGE_MPS.1 as f32);
        if !(self.cruise_speed_mps >= v_lo && self.cruise_speed_mps <= v_hi) {
            return Err(SettingError::new(
                "follower.cruise_speed_mps",
                format!(
                    "a cruise speed of {v_lo} to {v_hi} m/s, got {}",
                    self.cruise_speed_mps
                ),
            ));
        }
        pos(self.goal_tol_m, "follower.goal_tol_m")?;
        pos(self.rate_hz, "follower.rate_hz")?;
        non_neg(self.adaptive_alpha_s, "follower.adaptive_alpha_s")?;
        non_neg(self.command_latency_s, "follower.command_latency_s")?;
        non_neg(self.sensing_latency_s, "follower.sensing_latency_s")?;
        let (lo, hi) = RATE_RANGE_HZ;
        if !(self.rate_hz >= lo && self.rate_hz <= hi) {
            return Err(SettingError::new(
                "follower.rate_hz",
                format!("a control rate of {lo} to {hi} Hz, got {}", self.rate_hz),
            ));
        }
        if self.carrot_min_m > self.carrot_max_m {
            return Err(SettingError::new(
                "follower.carrot_min_m",
                format!(
                    "at most carrot_max_m ({}), got {}",
                    self.carrot_max_m, self.carrot_min_m
                ),
            ));
        }
        Ok(())
    }
}

/// The follower's constants as the kernels use them (radians, the law picked). Plain data
/// nested in the kernel's parameter block (`SimParams::gains`, `struct Gains` in
/// `shaders/rollout.wgsl`, checked field by field by `tests/wgsl_layout.rs`): f32/u32 only,
/// padded to 48 bytes, since a struct inside a uniform takes a multiple of 16.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Gains {
    /// Fixed carrot radius, m.
    pub carrot_radius_m: f32,
    /// Adaptive alpha, s (0: fixed carrot).
    pub adaptive_alpha_s: f32,
    /// Adaptive clamp, m.
    pub carrot_min_m: f32,
    /// Adaptive clamp, m.
    pub carrot_max_m: f32,
    /// Yaw-rate command per radian of heading error, 1/s.
    pub heading_gain: f32,
    /// Heading error of zero speed, rad.
    pub slow_angle_rad: f32,
    /// Top speed, m/s.
    pub cruise_speed_mps: f32,
    /// Arrival tolerance, m.
    pub goal_tol_m: f32,
    /// Yaw-rate command limit, rad/s (the rover's).
    pub max_yaw_rate_rps: f32,
    /// Segments searched ahead of the last achieved waypoint for the carrot.
    pub search_window: u32,
    /// Padding to 48 bytes (WGSL: a struct member of a uniform struct spans a multiple of 16).
    pub _pad: [u32; 2],
}

/// The follower a rover drives with under one law: built once by `Rover::follower_setup`, for
/// the rollouts and the drive alike.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FollowerSetup {
    /// The law.
    pub law: Law,
    /// The kernels' constants (alpha 0 for the fixed carrot).
    pub gains: Gains,
    /// The control loop's timing in rollout steps.
    pub timing: Timing,
}

impl Gains {
    /// The constants of `cfg` under `law`, for a rover whose yaw-rate command tops out at
    /// `max_yaw_rate_rps`, on a path resampled at `spacing_m`. Callers outside this module go
    /// through `Rover::follower_setup`, which checks the settings first.
    pub fn new(cfg: &FollowerConfig, law: Law, max_yaw_rate_rps: f32, spacing_m: f32) -> Self {
        let reach = cfg.carrot_radius_m.max(cfg.carrot_max_m);
        Self {
            carrot_radius_m: cfg.carrot_radius_m,
            adaptive_alpha_s: match law {
                Law::Carrot => 0.0,
                Law::Adaptive => cfg.adaptive_alpha_s,
            },
            carrot_min_m: cfg.carrot_min_m,
            carrot_max_m: cfg.carrot_max_m,
            heading_gain: cfg.heading_gain,
            slow_angle_rad: cfg.slow_angle_deg.to_radians(),
            cruise_speed_mps: cfg.cruise_speed_mps,
            goal_tol_m: cfg.goal_tol_m,
            max_yaw_rate_rps,
            search_window: ((2.5 * reach / spacing_m).ceil() as u32 + 2).min(64),
            _pad: [0; 2],
        }
    }
}

/// Wrap an angle to [-pi, pi).
#[inline(always)]
pub fn wrap_angle(a: f32) -> f32 {
    let two_pi = std::f32::consts::TAU;
    a - two_pi * ((a + std::f32::consts::PI) / two_pi).floor()
}

/// Distance from `q` to segment `a`-`b` and the projection parameter `t` (unclamped).
#[inline(always)]
pub fn seg_dist(q: [f32; 2], a: [f32; 2], b: [f32; 2]) -> (f32, f32) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = (dx * dx + dy * dy).max(1e-12);
    let t = ((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2;
    let tc = t.clamp(0.0, 1.0);
    let (px, py) = (a[0] + dx * tc - q[0], a[1] + dy * tc - q[1]);
    ((px * px + py * py).sqrt(), t)
}

/// The follower's view of the path at one sensing.
#[derive(Clone, Copy, Debug)]
pub struct Follow {
    /// Carrot point (eq. 5), world m.
    pub carrot: [f32; 2],
    /// Perpendicular distance to the path near the last achieved waypoint (eq. 1), m.
    pub path_err_m: f32,
    /// Progress along the path, m.
    pub progress_m: f32,
}

/// The carrot radius: fixed (eq. 5), or adaptive r = alpha |v| clamped (eq. 6).
#[inline(always)]
pub fn radius(g: &Gains, speed_mps: f32) -> f32 {
    if g.adaptive_alpha_s > 0.0 {
        (g.adaptive_alpha_s * speed_mps.abs()).clamp(g.carrot_min_m, g.carrot_max_m)
    } else {
        g.carrot_radius_m
    }
}

/// Carrot following from position `q` on `path` (evenly spaced at `ds_m`): advance the last
/// achieved waypoint `wp` (never backwards), measure the path error (eq. 1) against the segments
/// beside it, and find the first forward intersection of the carrot circle with the path
/// (eq. 5); within the radius of the goal the carrot is the goal.
#[inline(always)]
pub fn follow(
    g: &Gains,
    path: &[[f32; 2]],
    ds_m: f32,
    wp: &mut u32,
    q: [f32; 2],
    radius: f32,
) -> Follow {
    let nseg = path.len() as u32 - 1;
    let pt = |k: u32| path[k as usize];
    // Last achieved waypoint: the nearest of the next few segments, never backwards (a rover
    // covers far less than a segment between two sensings).
    let near = (*wp + NEAR_WINDOW).min(nseg - 1);
    let mut best = f32::INFINITY;
    let mut best_k = *wp;
    // The searched segments' distances, reused below (the WGSL recomputes them; same values).
    let first = *wp;
    let mut seen = [(0.0f32, 0.0f32); NEAR_WINDOW as usize + 1];
    for k in first..=near {
        let r = seg_dist(q, pt(k), pt(k + 1));
        seen[(k - first) as usize] = r;
        if r.0 < best - 1e-4 {
            best = r.0;
            best_k = k;
        }
    }
    *wp = best_k;
    // The carrot's search window, from the waypoint just achieved (as the goal test below).
    let last = (*wp + g.search_window).min(nseg - 1);
    // Path error (eq. 1) against the segments around the achieved waypoint.
    let k0 = if *wp > 0 { *wp - 1 } else { 0 };
    let k1 = (*wp + 1).min(nseg - 1);
    let mut err = f32::INFINITY;
    for k in k0..=k1 {
        let d = if k >= first && k <= near {
            seen[(k - first) as usize].0
        } else {
            seg_dist(q, pt(k), pt(k + 1)).0
        };
        err = err.min(d);
    }
    let t_wp = seen[(*wp - first) as usize].1;
    let progress = (*wp as f32 + t_wp.clamp(0.0, 1.0)) * ds_m;
    // Carrot: first segment ahead whose far end leaves the circle.
    let goal = pt(nseg);
    let mut carrot = pt((*wp + 1).min(nseg));
    let mut found = false;
    let r2 = radius * radius;
    let mut k = *wp;
    while k <= last && !found {
        let a = pt(k);
        let b = pt(k + 1);
        let (fx, fy) = (a[0] - q[0], a[1] - q[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let aa = dx * dx + dy * dy;
        let bb = 2.0 * (fx * dx + fy * dy);
        let cc = fx * fx + fy * fy - r2;
        let disc = bb * bb - 4.0 * aa * cc;
        if disc >= 0.0 && aa > 1e-12 {
            let t = (-bb + disc.sqrt()) / (2.0 * aa);
            if (0.0..=1.0).contains(&t) {
                carrot = [a[0] + dx * t, a[1] + dy * t];
                found = true;
            }
        }
        k += 1;
    }
    let (gx, gy) = (goal[0] - q[0], goal[1] - q[1]);
    if !found && *wp + g.search_window >= nseg && gx * gx + gy * gy <= r2 {
        carrot = goal;
    }
    Follow {
        carrot,
        path_err_m: err,
        progress_m: progress,
    }
}

/// Body commands toward the `carrot` from `pose` (x, y, yaw): yaw rate proportional to the
/// heading error phi (clamped to the rover's limit), speed slowed linearly by |phi| (zero at
/// the slow angle) and near the goal (to 30% within 3 goal tolerances). Returns (v_cmd m/s,
/// omega_cmd rad/s, distance to the goal m).
#[inline(always)]
pub fn body_command(
    g: &Gains,
    pose: [f32; 3],
    carrot: [f32; 2],
    goal: [f32; 2],
) -> (f32, f32, f32) {
    let herr = wrap_angle(atan2_approx(carrot[1] - pose[1], carrot[0] - pose[0]) - pose[2]);
    let omega_cmd = (g.heading_gain * herr).clamp(-g.max_yaw_rate_rps, g.max_yaw_rate_rps);
    let (gx, gy) = (goal[0] - pose[0], goal[1] - pose[1]);
    let dgoal = (gx * gx + gy * gy).sqrt();
    let v_cmd = g.cruise_speed_mps
        * (1.0 - herr.abs() / g.slow_angle_rad).clamp(0.0, 1.0)
        * (dgoal / (3.0 * g.goal_tol_m)).clamp(0.3, 1.0);
    (v_cmd, omega_cmd, dgoal)
}

/// The stop rule: arrived when the last achieved waypoint `wp` is on the last segment of
/// `path` (so a loop that ends where it starts is driven round) and either the goal is within
/// `goal_tol_m` (`dgoal_m` from `q`) or the rover at `q` has passed it: beyond the goal along
/// the last segment, within the carrot radius `radius_m` of that segment's line. Without the
/// second, a rover that runs past the goal outside the tolerance (downhill, sliding) turns
/// back to a carrot behind it and can run off the map.
#[inline(always)]
pub fn arrived(
    g: &Gains,
    path: &[[f32; 2]],
    wp: u32,
    q: [f32; 2],
    radius_m: f32,
    dgoal_m: f32,
) -> bool {
    let n = path.len() as u32;
    if wp + 2 < n {
        return false;
    }
    let (a, b) = (path[n as usize - 2], path[n as usize - 1]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (px, py) = (q[0] - b[0], q[1] - b[1]);
    // Along and across the last segment from the goal, both times the segment's length.
    let along = px * dx + py * dy;
    let across = px * dy - py * dx;
    let passed = along >= 0.0 && across * across <= radius_m * radius_m * (dx * dx + dy * dy);
    dgoal_m < g.goal_tol_m || passed
}

/// Side wheel speeds (left, right) of a skid-steered rover with half-track `half_track_m` for
/// body commands `v`, `omega`, each clamped to `max_mps`: the yard's command of what the
/// rollouts' `wheel_commands` gives the wheels.
pub fn side_speeds(v: f32, omega: f32, half_track_m: f32, max_mps: f32) -> (f32, f32) {
    (
        (v - omega * half_track_m).clamp(-max_mps, max_mps),
        (v + omega * half_track_m).clamp(-max_mps, max_mps),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> FollowerConfig {
        FollowerConfig {
            carrot_radius_m: 0.5,
            adaptive_alpha_s: 2.0,
            carrot_min_m: 0.2,
            carrot_max_m: 0.8,
            heading_gain: 2.0,
            slow_angle_deg: 90.0,
            cruise_speed_mps: 0.3,
            goal_tol_m: 0.1,
            rate_hz: 10.0,
            command_latency_s: 0.1,
            sensing_latency_s: 0.1,
        }
    }

    fn line(n: usize, ds: f32) -> Vec<[f32; 2]> {
        (0..n).map(|i| [i as f32 * ds, 0.0]).collect()
    }

    #[test]
    fn the_carrot_lies_on_the_circle_ahead_and_the_error_is_the_offset() {
        let g = Gains::new(&cfg(), Law::Carrot, 3.0, 0.1);
        let path = line(51, 0.1);
        let mut wp = 0;
        // 0.3 m to the side of the x axis at x = 1.0: the circle of 0.5 m meets the axis at
        // x = 1 + sqrt(0.5^2 - 0.3^2) = 1.4.
        // The achieved waypoint moves at most NEAR_WINDOW segments per sensing, then stays.
        follow(&g, &path, 0.1, &mut wp, [1.0, 0.3], 0.5);
        assert_eq!(wp, NEAR_WINDOW);
        for _ in 0..3 {
            follow(&g, &path, 0.1, &mut wp, [1.0, 0.3], 0.5);
        }
        assert_eq!(wp, 9);
        let f = follow(&g, &path, 0.1, &mut wp, [1.0, 0.3], 0.5);
        assert_eq!(wp, 9);
        assert!(
            (f.carrot[0] - 1.4).abs() < 1e-5 && f.carrot[1].abs() < 1e-6,
            "{:?}",
            f.carrot
        );
        assert!((f.path_err_m - 0.3).abs() < 1e-6, "{}", f.path_err_m);
        assert!((f.progress_m - 1.0).abs() < 1e-5, "{}", f.progress_m);
        // Near the end the carrot is the goal.
        let mut wp = 48;
        let f = follow(&g, &path, 0.1, &mut wp, [4.8, 0.0], 0.5);
        assert_eq!(f.carrot, [5.0, 0.0]);
    }

    #[test]
    fn adaptive_radius_follows_speed_within_its_clamp() {
        let g = Gains::new(&cfg(), Law::Adaptive, 3.0, 0.1);
        assert!((radius(&g, 0.25) - 0.5).abs() < 1e-6);
        assert_eq!(radius(&g, 0.01), 0.2);
        assert_eq!(radius(&g, -1.0), 0.8);
        let fixed = Gains::new(&cfg(), Law::Carrot, 3.0, 0.1);
        assert_eq!(radius(&fixed, 0.3), 0.5);
    }

    #[test]
    fn the_speed_schedule_slows_for_heading_error_and_near_the_goal() {
        let g = Gains::new(&cfg(), Law::Carrot, 1.0, 0.1);
        // Straight ahead, far from the goal: cruise, no turn.
        let (v, w, d) = body_command(&g, [0.0, 0.0, 0.0], [1.0, 0.0], [10.0, 0.0]);
        assert_eq!((v, w, d), (0.3, 0.0, 10.0));
        // 45 deg off: half the speed at a 90 deg slow angle, yaw rate 2 * pi/4 clamped to 1.
        let (v, w, _) = body_command(&g, [0.0, 0.0, 0.0], [1.0, 1.0], [10.0, 0.0]);
        assert!((v - 0.15).abs() < 1e-5 && w == 1.0, "{v} {w}");
        // 0.15 m from the goal: 0.15 / 0.3 of cruise; never below 30%.
        let (v, _, _) = body_command(&g, [0.0, 0.0, 0.0], [0.15, 0.0], [0.15, 0.0]);
        assert!((v - 0.15).abs() < 1e-5, "{v}");
        let (v, _, _) = body_command(&g, [0.0, 0.0, 0.0], [0.01, 0.0], [0.01, 0.0]);
        assert!((v - 0.09).abs() < 1e-5, "{v}");
    }

    #[test]
    fn arrival_needs_the_last_segment_and_the_tolerance_or_the_goal_passed() {
        let g = Gains::new(&cfg(), Law::Carrot, 1.0, 0.1);
        let path = line(11, 0.1);
        let d = |q: [f32; 2]| ((q[0] - 1.0).powi(2) + q[1].powi(2)).sqrt();
        let at = |wp: u32, q: [f32; 2]| arrived(&g, &path, wp, q, 0.5, d(q));
        assert!(at(9, [0.96, 0.0]));
        // Short of the goal beyond the tolerance: not yet.
        assert!(!at(9, [0.85, 0.0]));
        assert!(!at(9, [0.95, 0.3]));
        // Past the goal, 0.3 m to the side (beyond the tolerance, within the 0.5 m carrot).
        assert!(at(9, [1.05, 0.3]));
        assert!(at(9, [1.6, -0.45]));
        // Past it but wide of the carrot radius: the follower still steers back.
        assert!(!at(9, [1.05, 0.6]));
        // A loop back to the start: at the goal but not yet on the last segment.
        assert!(!at(2, [1.0, 0.0]));
        let lap: Vec<[f32; 2]> = (0..=20)
            .map(|k| {
                let a = k as f32 * std::f32::consts::TAU / 20.0;
                [a.cos(), a.sin()]
            })
            .collect();
        let goal = lap[20];
        assert!(!arrived(&g, &lap, 0, lap[0], 0.5, 0.0));
        assert!(arrived(&g, &lap, 19, goal, 0.5, 0.0));
    }

    #[test]
    fn side_speeds_match_the_skid_steer_wheels() {
        let (l, r) = side_speeds(0.3, 1.0, 0.2, 0.7);
        assert!((l - 0.1).abs() < 1e-6 && (r - 0.5).abs() < 1e-6);
        let (l, r) = side_speeds(0.6, 2.0, 0.2, 0.7);
        assert!((l - 0.2).abs() < 1e-6 && r == 0.7, "{l} {r}");
    }
}
