//! Where the drive loop's pose comes from: the robot's odometry, a simulator's truth, or the
//! overhead camera ([`crate::yard::drive::camera`]); and what only a camera source reports
//! about itself ([`CameraReport`]), which the drive is handed beside the source.

use std::time::{Duration, Instant};

use crate::pose::Pose2;
use crate::yard::error::YardError;
use crate::yard::record::metrics::CameraStats;
use crate::yard::robot::Robot;

/// Where the loop's pose comes from. `None` means "no reliable fix this cycle": the loop
/// holds its last command instead of steering on a bad fix.
pub trait PoseSource {
    /// The current pose, if reliable.
    fn pose(&mut self, robot: &dyn Robot) -> Result<Option<Pose2>, YardError>;
    /// Name for the log.
    fn name(&self) -> &'static str;
}

/// How a camera pose source did (frames, failures, error against the truth), for the run's
/// metrics; the camera hands one out beside itself.
pub trait CameraReport {
    /// The statistics so far.
    fn camera_stats(&self) -> CameraStats;
}

/// The robot's own odometry, placed in the yard frame by the start pose.
pub struct Odometry {
    /// Yard pose of the odometry origin.
    pub start: Pose2,
}

impl PoseSource for Odometry {
    fn pose(&mut self, robot: &dyn Robot) -> Result<Option<Pose2>, YardError> {
        Ok(Some(self.start.compose(robot.state()?.odom)))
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
    /// come for [`SIM_POSE_TIMEOUT`] (a real robot, or a server that is no simulator); at
    /// once for a robot that cannot be a simulator.
    fn pose(&mut self, robot: &dyn Robot) -> Result<Option<Pose2>, YardError> {
        robot.state()?;
        let Some(sim) = robot.simulator() else {
            return Err(YardError::NoSimulatorPose { after_s: 0.0 });
        };
        match sim.true_pose(Duration::from_millis(150))? {
            Some(p) => {
                self.unanswered_since = None;
                Ok(Some(p))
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
