//! What the drive observes of the rover each cycle, for the soil filter.

use crate::pose::Pose2;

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
