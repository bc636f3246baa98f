//! The drive loop's side of the one follower: the path as the rollouts hold it (f32, evenly
//! spaced), the last achieved waypoint, and at each cycle the path error (eq. 1), the carrot
//! (eq. 5 or 6), the body command and the stop rule of [`crate::control::follower`].

use crate::control::follower::{self, Gains};
use crate::pose::{Pose2, wrap_angle};

/// What the follower made of one sensed pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracked {
    /// Path error (eq. 1), m.
    pub err_m: f64,
    /// Direction from the rover to the nearest path point, rad.
    pub err_dir_rad: f64,
    /// Heading error to the carrot, rad.
    pub phi_rad: f64,
    /// Carrot radius used, m.
    pub carrot_r_m: f64,
    /// Body speed command, m/s (0 once arrived).
    pub v_cmd_mps: f64,
    /// Yaw-rate command, rad/s (0 once arrived).
    pub w_cmd_rps: f64,
    /// Arrived at the goal (the stop rule).
    pub arrived: bool,
}

/// A path being followed.
#[derive(Clone, Debug)]
pub struct PathTracker {
    gains: Gains,
    path: Vec<[f32; 2]>,
    ds_m: f32,
    wp: u32,
}

impl PathTracker {
    /// Follow `path` (two points or more, evenly spaced at the follower's spacing) with `gains`.
    pub fn new(gains: Gains, path: &[[f64; 2]]) -> Self {
        let path: Vec<[f32; 2]> = path.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
        let ds_m = crate::path::length(&path) / (path.len().max(2) - 1) as f32;
        Self {
            gains,
            path,
            ds_m,
            wp: 0,
        }
    }

    /// The follower's constants.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// One sensing at `pose` moving at `speed_mps` (for the adaptive radius).
    pub fn sense(&mut self, pose: Pose2, speed_mps: f64) -> Tracked {
        let g = &self.gains;
        let q = [pose.x_m as f32, pose.y_m as f32];
        let r = follower::radius(g, speed_mps as f32);
        let fol = follower::follow(g, &self.path, self.ds_m, &mut self.wp, q, r);
        let goal = self.path[self.path.len() - 1];
        let (v, w, dgoal) =
            follower::body_command(g, [q[0], q[1], pose.yaw_rad as f32], fol.carrot, goal);
        let c = fol.carrot;
        let phi = wrap_angle((c[1] as f64 - pose.y_m).atan2(c[0] as f64 - pose.x_m) - pose.yaw_rad);
        let arrived = follower::arrived(g, &self.path, self.wp, q, r, dgoal);
        let (v, w) = if arrived {
            (0.0, 0.0)
        } else {
            (v as f64, w as f64)
        };
        Tracked {
            err_m: fol.path_err_m as f64,
            err_dir_rad: self.error_direction(q),
            phi_rad: phi,
            carrot_r_m: r as f64,
            v_cmd_mps: v,
            w_cmd_rps: w,
            arrived,
        }
    }

    /// Direction from `p` to the nearest point of the achieved segment, rad.
    fn error_direction(&self, p: [f32; 2]) -> f64 {
        let k = self.wp as usize;
        let (a, b) = (self.path[k], self.path[(k + 1).min(self.path.len() - 1)]);
        let (_, t) = follower::seg_dist(p, a, b);
        let t = t.clamp(0.0, 1.0);
        let q = [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
        ((q[1] - p[1]) as f64).atan2((q[0] - p[0]) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::follower::Law;
    use crate::rollout::Rover;

    #[test]
    fn a_rover_on_a_straight_path_cruises_then_stops_at_the_goal() {
        let rover = Rover::p3at();
        let f = &rover.follower;
        let g = Gains::new(
            f,
            Law::Carrot,
            rover.max_yaw_rate_dps.to_radians(),
            f.spacing_m(),
        );
        let path: Vec<[f64; 2]> = (0..=40).map(|i| [i as f64 * 0.09, 1.0]).collect();
        let mut t = PathTracker::new(g, &path);
        // On the path, facing along it: full cruise, no turn, no error.
        let s = t.sense(
            Pose2 {
                x_m: 0.5,
                y_m: 1.0,
                yaw_rad: 0.0,
            },
            0.3,
        );
        assert!((s.v_cmd_mps - f.cruise_speed_mps as f64).abs() < 1e-6 && s.w_cmd_rps == 0.0);
        assert!(s.err_m < 1e-6 && !s.arrived);
        // 5 cm to the left of the path: the error, its direction (down, -pi/2) and a right turn.
        let s = t.sense(
            Pose2 {
                x_m: 0.6,
                y_m: 1.05,
                yaw_rad: 0.0,
            },
            0.3,
        );
        assert!((s.err_m - 0.05).abs() < 1e-5, "{}", s.err_m);
        assert!((s.err_dir_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-4);
        assert!(s.w_cmd_rps < 0.0 && s.phi_rad < 0.0);
        // Walk to the end: arrived within the goal tolerance, commands zero.
        let mut last = s;
        for k in 7..=40 {
            last = t.sense(
                Pose2 {
                    x_m: k as f64 * 0.09,
                    y_m: 1.0,
                    yaw_rad: 0.0,
                },
                0.3,
            );
        }
        assert!(last.arrived && last.v_cmd_mps == 0.0 && last.w_cmd_rps == 0.0);
    }
}
