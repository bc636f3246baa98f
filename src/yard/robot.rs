//! What the drive loop needs of a robot: its status (wheel speeds, odometry), a velocity
//! command, a simulator's true pose, and a clean stop. The ARCOS client
//! ([`crate::yard::arcos::client::Pioneer`]) implements it over serial or TCP;
//! [`crate::yard::sim::in_process::InProcessSim`] implements it on the simulated Pioneer in
//! this process.

use std::time::{Duration, Instant};

use crate::yard::arcos::protocol::{self, Sip};
use crate::yard::error::YardError;

/// What a robot has reported (for the ARCOS client: what its reader thread has seen).
#[derive(Clone, Debug, Default)]
pub struct Telemetry {
    /// Latest SIP and when it arrived.
    pub sip: Option<(Instant, Sip)>,
    /// Odometry unwrapped from the 15-bit counters: x, y (m) in the robot's start frame.
    pub odom_m: [f64; 2],
    /// Latest SIMSTAT true pose (x, y, heading) and when it arrived.
    pub truth: Option<(Instant, [f64; 3])>,
    /// Wheel energy the simulator's plant has spent (hfta's SIMSTAT extension), J.
    pub plant_energy_j: Option<f64>,
    /// Decoder counters.
    pub stats: protocol::DecodeStats,
    /// SIPs received.
    pub sips: u64,
    /// Packets with a SIP's id too short to be one.
    pub short_sips: u64,
}

impl Telemetry {
    /// For a "no SIP" error: the SIP-id packets that came but were too short to read.
    pub fn short_sips_detail(&self) -> String {
        if self.short_sips > 0 {
            format!(
                ", but {} packets with a SIP's id too short to read (a robot of another type?)",
                self.short_sips
            )
        } else {
            String::new()
        }
    }
}

/// A robot the drive loop can drive.
pub trait Robot {
    /// The newest status report; an error when reports stopped.
    fn fresh_sip(&self) -> Result<Sip, YardError>;
    /// What the robot has reported so far (odometry, truth, energy, link counters).
    fn telemetry(&self) -> Telemetry;
    /// Drive by body velocity, m/s and rad/s.
    fn velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError>;
    /// A simulator's true pose, asked now; `None` when no answer came within `timeout` (a
    /// real robot has none).
    fn fresh_truth(&self, timeout: Duration) -> Result<Option<[f64; 3]>, YardError>;
    /// Stop the robot and end the session (idempotent).
    fn close(&mut self);
}
