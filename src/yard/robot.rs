//! What the drive loop needs of a robot, in the rover's terms (as openrr's `arci` traits put
//! it: a base that takes a velocity, reports odometry and stops): its newest state (wheel
//! speeds, odometry, stalls, battery and energy where reported), a body-velocity command and a
//! clean stop. A simulator also answers its true pose ([`SimulatorTruth`]), reached through
//! [`Robot::simulator`].
//!
//! The ARCOS client ([`crate::yard::arcos::client::Pioneer`]) implements both over serial or
//! TCP, turning SIPs (protocol units, wrapped counters) into these terms; the in-process
//! simulated Pioneer ([`crate::yard::sim::in_process::InProcessSim`]) implements them without
//! a link.

use std::time::{Duration, Instant};

use crate::pose::Pose2;
use crate::yard::error::YardError;

/// One report from a robot, in the rover's terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// Reports taken this session, this one included (monotonic).
    pub seq: u64,
    /// When the report arrived (monotonic clock).
    pub at: Instant,
    /// Wheel velocities, left and right, m/s.
    pub wheels_mps: [f64; 2],
    /// Odometry: the pose in the robot's start frame (x, y in m, heading in rad).
    pub odom: Pose2,
    /// The robot says it is moving.
    pub moving: bool,
    /// The left and right motors are stalled.
    pub stalled: [bool; 2],
    /// The motors are enabled.
    pub motors_enabled: bool,
    /// Battery, V, where reported.
    pub battery_v: Option<f64>,
    /// Wheel energy the robot's plant has spent this session, J, where reported (hfta's
    /// simulated Pioneer does, through SIM_STAT; a real robot does not).
    pub energy_j: Option<f64>,
    /// Link errors so far this session (packets dropped for their checksum, bytes skipped).
    pub link_errors: u64,
}

impl RobotState {
    /// The robot's speed from its wheel speeds, m/s.
    pub fn speed_mps(&self) -> f64 {
        0.5 * (self.wheels_mps[0] + self.wheels_mps[1])
    }
}

/// A robot the drive loop can drive.
pub trait Robot {
    /// The newest report; an error when reports stopped.
    fn state(&self) -> Result<RobotState, YardError>;
    /// The newest report however old, `None` before the first (for a run's summary, after a
    /// stop or a lost link).
    fn last_state(&self) -> Option<RobotState>;
    /// Drive by body velocity: forward speed, m/s, and yaw rate, rad/s (counter-clockwise).
    fn command_velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError>;
    /// Stop the robot and end the session (idempotent).
    fn stop(&mut self);
    /// The simulator this robot may be, for its true pose; `None` for a robot that cannot be
    /// one.
    fn simulator(&self) -> Option<&dyn SimulatorTruth> {
        None
    }
}

/// What only a simulator answers: its true pose (hfta's simulated Pioneer, MobileSim, AMRISim).
pub trait SimulatorTruth {
    /// The true pose, asked now; `None` when no answer came within `timeout` (a server that is
    /// no simulator never answers).
    fn true_pose(&self, timeout: Duration) -> Result<Option<Pose2>, YardError>;
}
