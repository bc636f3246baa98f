//! The simulated Pioneer's motion commands, as ARCOS runs them on the robot (AriaCoda
//! `ArCommands.h`; MobileSim/AMRISim `EmulatePioneer`): wheel or body velocities, and the
//! position moves MOVE (a distance), HEAD (an absolute heading in the odometry frame) and DHEAD
//! (a heading change), each run to its end by the robot at its speed limits, and STOP.

use crate::pose::{Pose2, wrap_angle};
use crate::rollout::Rover;

/// Deceleration a position move plans with, m/s^2 and rad/s^2.
const MOVE_DECEL_MPS2: f64 = 0.3;
const TURN_DECEL_RPS2: f64 = 1.5;
/// A move is done within these of its end.
const MOVE_TOL_M: f64 = 0.005;
const TURN_TOL_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// A motion command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    /// Left and right wheel speeds, m/s (VEL2, VEL and RVEL, ROTATE).
    Wheels(f32, f32),
    /// Drive `dist_m` straight ahead (negative: back), MOVE.
    Move {
        /// Distance, m.
        dist_m: f64,
        /// Odometry x, y where it started (set when it takes effect).
        from: Option<[f64; 2]>,
    },
    /// Turn to `yaw_rad` in the odometry frame (HEAD; DHEAD once it takes effect).
    Heading {
        /// Target heading, rad.
        yaw_rad: f64,
    },
    /// Turn by `delta_rad` from the heading when it takes effect (DHEAD).
    DeltaHeading {
        /// Change, rad.
        delta_rad: f64,
    },
}

impl Motion {
    /// The command as it takes effect with the odometry at `odom` (x, y m, heading rad).
    pub fn started(self, odom: Pose2) -> Self {
        match self {
            Motion::Move { dist_m, from: None } => Motion::Move {
                dist_m,
                from: Some([odom.x_m, odom.y_m]),
            },
            Motion::DeltaHeading { delta_rad } => Motion::Heading {
                yaw_rad: wrap_angle(odom.yaw_rad + delta_rad),
            },
            m => m,
        }
    }

    /// Side wheel speeds for this step (left, right, m/s) with the odometry at `odom`, and the
    /// motion still in force (a finished move becomes a stop).
    pub fn sides(self, odom: Pose2, rover: &Rover, track_m: f64) -> (Self, (f32, f32)) {
        let stop = (Motion::Wheels(0.0, 0.0), (0.0, 0.0));
        match self {
            Motion::Wheels(l, r) => (self, (l, r)),
            Motion::Move { dist_m, from } => {
                let from = from.unwrap_or([odom.x_m, odom.y_m]);
                let done = (odom.x_m - from[0]).hypot(odom.y_m - from[1]);
                let left = dist_m.abs() - done;
                if left <= MOVE_TOL_M {
                    return stop;
                }
                let v = (2.0 * MOVE_DECEL_MPS2 * left)
                    .sqrt()
                    .min(rover.follower.cruise_speed_mps as f64)
                    .max(0.02)
                    * dist_m.signum();
                (self, (v as f32, v as f32))
            }
            Motion::Heading { yaw_rad } => {
                let err = wrap_angle(yaw_rad - odom.yaw_rad);
                if err.abs() <= TURN_TOL_RAD {
                    return stop;
                }
                let w = (2.0 * TURN_DECEL_RPS2 * err.abs())
                    .sqrt()
                    .min((rover.max_yaw_rate_dps as f64).to_radians())
                    .max(0.05)
                    * err.signum();
                let u = (w * track_m / 2.0) as f32;
                (self, (-u, u))
            }
            // Replaced by `started` when it takes effect.
            Motion::DeltaHeading { .. } => stop,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrate a motion on an ideal differential drive (no slip) from `odom0` until it stops.
    fn run(m: Motion, odom0: Pose2) -> Pose2 {
        let rover = Rover::p3at();
        let track = 2.0 * rover.half_track_m() as f64;
        let mut o = odom0;
        let (mut m, dt) = (m.started(o), 0.02);
        for _ in 0..5000 {
            let (next, (l, r)) = m.sides(o, &rover, track);
            let (v, w) = (0.5 * (l + r) as f64, (r - l) as f64 / track);
            o = Pose2 {
                x_m: o.x_m + v * o.yaw_rad.cos() * dt,
                y_m: o.y_m + v * o.yaw_rad.sin() * dt,
                yaw_rad: wrap_angle(o.yaw_rad + w * dt),
            };
            m = next;
            if m == Motion::Wheels(0.0, 0.0) {
                return o;
            }
        }
        panic!("the move never ended: {m:?} at {o:?}");
    }

    #[test]
    fn move_head_and_dhead_end_where_asked() {
        let o = run(
            Motion::Move {
                dist_m: 1.0,
                from: None,
            },
            Pose2::from_array([2.0, 1.0, std::f64::consts::FRAC_PI_2]),
        );
        assert!(
            (o.x_m - 2.0).abs() < 1e-6 && (o.y_m - 2.0).abs() < 0.01,
            "{o:?}"
        );
        let o = run(
            Motion::Move {
                dist_m: -0.5,
                from: None,
            },
            Pose2::from_array([0.0, 0.0, 0.0]),
        );
        assert!((o.x_m + 0.5).abs() < 0.01, "backwards: {o:?}");
        let o = run(
            Motion::Heading { yaw_rad: -2.5 },
            Pose2::from_array([0.0, 0.0, 2.5]),
        );
        assert!(
            wrap_angle(o.yaw_rad + 2.5).abs() < 0.01,
            "the short way round: {o:?}"
        );
        let o = run(
            Motion::DeltaHeading { delta_rad: 1.0 },
            Pose2::from_array([0.0, 0.0, 3.0]),
        );
        assert!(wrap_angle(o.yaw_rad - (3.0 + 1.0)).abs() < 0.01, "{o:?}");
    }
}
