//! What the drive observes of the rover each cycle, for the soil filter.

use crate::pose::{Pose2, wrap_angle};
use crate::rollout::MovingStart;

/// One cycle's observation, all in the yard (terrain world) frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Run time, s.
    pub t_s: f64,
    /// The pose from the pose source (the simulator's truth or the overhead camera).
    pub pose: Pose2,
    /// Wheel rim speeds the robot reported (SIP), left and right, m/s.
    pub wheels_mps: [f64; 2],
    /// Wheel energy spent so far, J, where the robot reports it.
    pub energy_j: Option<f64>,
    /// A motor reported stalled.
    pub stalled: bool,
}

/// Distance travelled over a window of samples, m (the polyline of its poses).
pub fn travel_m(window: &[Sample]) -> f64 {
    window
        .windows(2)
        .map(|w| (w[1].pose.x_m - w[0].pose.x_m).hypot(w[1].pose.y_m - w[0].pose.y_m))
        .sum()
}

/// The body's forward speed (along the mean of the two headings) and yaw rate from `a` to `b`,
/// m/s and rad/s; both 0 where `b` is not later than `a`.
pub fn body_rates(a: &Sample, b: &Sample) -> (f64, f64) {
    let dt = b.t_s - a.t_s;
    if dt <= 0.0 {
        return (0.0, 0.0);
    }
    let (dx, dy) = (b.pose.x_m - a.pose.x_m, b.pose.y_m - a.pose.y_m);
    let turn = wrap_angle(b.pose.yaw_rad - a.pose.yaw_rad);
    let mid = a.pose.yaw_rad + 0.5 * turn;
    ((dx * mid.cos() + dy * mid.sin()) / dt, turn / dt)
}

/// How the rover moves at the newest sample of `samples` (in time order): its heading, and its
/// forward speed and yaw rate over the last `span_s` of poses (at least two samples; a single
/// one reads as standing), with the rim speeds it reported. A rollout started from it
/// ([`MovingStart`]) does not pay the standing start the rover is past.
pub fn moving_start(samples: &[Sample], span_s: f64) -> Option<MovingStart> {
    let last = samples.last()?;
    let first = samples
        .iter()
        .rev()
        .find(|s| s.t_s <= last.t_s - span_s)
        .or(samples.first())?;
    let (speed, yaw_rate) = body_rates(first, last);
    Some(MovingStart {
        yaw_rad: last.pose.yaw_rad as f32,
        speed_mps: speed as f32,
        yaw_rate_rps: yaw_rate as f32,
        rims_mps: [last.wheels_mps[0] as f32, last.wheels_mps[1] as f32],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t_s: f64, x_m: f64, yaw_rad: f64) -> Sample {
        Sample {
            t_s,
            pose: Pose2 {
                x_m,
                y_m: 0.0,
                yaw_rad,
            },
            wheels_mps: [0.29, 0.31],
            energy_j: None,
            stalled: false,
        }
    }

    #[test]
    fn the_start_reads_speed_and_yaw_rate_off_the_poses_of_the_span() {
        // 0.3 m/s along +x, then 0.5 m/s over the last 0.3 s, turning at 0.1 rad/s, a sample
        // every 0.1 s: the speed is the span's, not the whole history's (0.37 m/s).
        let x = |k: usize| {
            if k <= 6 {
                0.03 * k as f64
            } else {
                0.18 + 0.05 * (k - 6) as f64
            }
        };
        let s: Vec<Sample> = (0..10)
            .map(|k| at(k as f64 * 0.1, x(k), 0.01 * k as f64))
            .collect();
        let m = moving_start(&s, 0.25).unwrap();
        // (Projected on the span's mean heading, 0.075 rad off these poses' +x: cos 0.075.)
        assert!((m.speed_mps - 0.5 * 0.075f32.cos()).abs() < 1e-4, "{m:?}");
        assert!((m.yaw_rate_rps - 0.1).abs() < 1e-4, "{m:?}");
        assert!((m.yaw_rad - 0.09).abs() < 1e-6);
        assert_eq!(m.rims_mps, [0.29, 0.31]);
        // Across the +-pi seam the yaw rate stays small; one sample reads as standing.
        let seam = [at(0.0, 0.0, 3.1), at(0.1, 0.0, -3.1)];
        let m = moving_start(&seam, 0.3).unwrap();
        assert!(
            (m.yaw_rate_rps - (std::f32::consts::TAU - 6.2) / 0.1).abs() < 1e-3,
            "{m:?}"
        );
        assert_eq!(moving_start(&seam[..1], 0.3).unwrap().speed_mps, 0.0);
        assert!(moving_start(&[], 0.3).is_none());
    }
}
