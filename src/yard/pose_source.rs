//! Where the drive loop's pose comes from: the robot's odometry, a simulator's truth, or the
//! overhead camera (`super::camera`), and what a camera source reports about itself.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::YardError;
use super::robot::Robot;
use crate::pose::Pose2;

/// The camera's newest frame and the dots found in it, for the driver's view.
#[cfg(feature = "vision")]
pub type CameraFeed =
    std::sync::Arc<std::sync::Mutex<Option<(opencv::core::Mat, [Option<[f64; 2]>; 3])>>>;

/// Where the loop's pose comes from. `None` means "no reliable fix this cycle": the loop
/// holds its last command instead of steering on a bad fix.
pub trait PoseSource {
    /// The current pose, if reliable.
    fn pose(&mut self, robot: &dyn Robot) -> Result<Option<Pose2>, YardError>;
    /// Name for the log.
    fn name(&self) -> &'static str;
    /// How a camera source did (frames, failures, error against the truth).
    fn camera_stats(&self) -> Option<CameraStats> {
        None
    }
    /// The camera's newest frames, for the driver's view.
    #[cfg(feature = "vision")]
    fn camera_feed(&self) -> Option<CameraFeed> {
        None
    }
}

/// The robot's own odometry, placed in the yard frame by the start pose.
pub struct Odometry {
    /// Yard pose of the odometry origin.
    pub start: Pose2,
}

impl PoseSource for Odometry {
    fn pose(&mut self, robot: &dyn Robot) -> Result<Option<Pose2>, YardError> {
        let sip = robot.fresh_sip()?;
        let t = robot.telemetry();
        Ok(Some(self.start.compose(Pose2 {
            x_m: t.odom_m[0],
            y_m: t.odom_m[1],
            yaw_rad: sip.th_rad,
        })))
    }
    fn name(&self) -> &'static str {
        "robot"
    }
}

/// Simulator truth (SIM_STAT), for the simulated Pioneer, MobileSim and AMRISim.
#[derive(Clone, Debug, Default)]
pub struct SimTruth {
    /// When the run of unanswered requests began.
    unanswered_since: Option<Instant>,
}

/// How long a simulator may leave SIM_STAT unanswered before the run stops.
pub const SIM_POSE_TIMEOUT: Duration = Duration::from_secs(2);

impl PoseSource for SimTruth {
    /// The answer to a question asked now (an older answer would add a loop period to the
    /// sensing latency); no fix when none comes within 150 ms, and an error once none has
    /// come for [`SIM_POSE_TIMEOUT`] (a real robot, or a server that is no simulator).
    fn pose(&mut self, robot: &dyn Robot) -> Result<Option<Pose2>, YardError> {
        robot.fresh_sip()?;
        match robot.fresh_truth(Duration::from_millis(150))? {
            Some(p) => {
                self.unanswered_since = None;
                Ok(Some(Pose2::from_array(p)))
            }
            None => {
                let since = *self.unanswered_since.get_or_insert_with(Instant::now);
                if since.elapsed() >= SIM_POSE_TIMEOUT {
                    return Err(YardError::NoSimulatorPose {
                        after_s: since.elapsed().as_secs_f64(),
                    });
                }
                Ok(None)
            }
        }
    }
    fn name(&self) -> &'static str {
        "sim"
    }
}

/// How the camera did over a run.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CameraStats {
    /// Frames received.
    pub frames: u64,
    /// Frames that gave a pose.
    pub ok: u64,
    /// Frames without the rover.
    pub not_found: u64,
    /// Frames that failed a check (corrupted, torn, a dot missing).
    pub unreliable: u64,
    /// Frames the simulator says it corrupted.
    pub corrupted_by_sim: u64,
    /// Of those, how many still gave a pose (their band missed the rover or left it intact).
    pub corrupted_accepted: u64,
    /// Camera rate, frames per second of run.
    pub rate_hz: f64,
    /// Mean processing time per frame, ms.
    pub mean_ms: f64,
    /// Position error against the truth, cm: p50, p95, max (empty without truth).
    pub position_cm: Vec<f64>,
    /// Heading error, deg: p50, p95, max.
    pub heading_deg: Vec<f64>,
}

impl CameraStats {
    /// Percentiles p50, p95 and max of `v` (empty stays empty).
    pub fn summary(v: &mut [f64]) -> Vec<f64> {
        if v.is_empty() {
            return vec![];
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        vec![at(0.5), at(0.95), at(1.0)]
    }

    /// One line for people.
    pub fn line(&self) -> String {
        let dist = |name: &str, unit: &str, v: &[f64]| match v {
            [a, b, c] => format!("{name} p50 {a:.2} p95 {b:.2} max {c:.2} {unit}"),
            _ => format!("{name}: no truth"),
        };
        format!(
            "camera: {} frames at {:.1} Hz, {} ok, {} not found, {} unreliable ({} corrupted by the sim, {} of those still usable); {:.2} ms/frame; {}; {}",
            self.frames,
            self.rate_hz,
            self.ok,
            self.not_found,
            self.unreliable,
            self.corrupted_by_sim,
            self.corrupted_accepted,
            self.mean_ms,
            dist("position error", "cm", &self.position_cm),
            dist("heading error", "deg", &self.heading_deg),
        )
    }
}
