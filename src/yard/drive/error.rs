//! Why a drive ended early.

use crate::yard::error::YardError;
use crate::yard::record::mcap_log::McapError;
use crate::yard::record::metrics::Ending;

/// Why a drive ended early.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// The link failed.
    #[error(transparent)]
    Yard(#[from] YardError),
    /// Ctrl-C, SIGTERM or another ending signal ([`crate::stop_signals`]).
    #[error("interrupted; robot stopped")]
    Interrupted,
    /// Too slow.
    #[error("did not reach the last waypoint within {0:.0} s; robot stopped")]
    Timeout(f64),
    /// The robot's first pose is too far from the path's start to follow the path from it.
    #[error(
        "the robot is at ({:.2}, {:.2}), {distance_m:.2} m from the path's start ({:.2}, {:.2}); \
         a drive starts within {tolerance_m} m of it (place the robot there, or check \
         --yard-offset and the pose source); robot stopped",
        .at_m[0], .at_m[1], .start_m[0], .start_m[1]
    )]
    OffStart {
        /// Where the robot was, m (yard frame).
        at_m: [f64; 2],
        /// The path's first point, m.
        start_m: [f64; 2],
        /// Their distance, m.
        distance_m: f64,
        /// The most it may be, m.
        tolerance_m: f64,
    },
    /// The run was asked for something it cannot do.
    #[error("{0}")]
    Setup(String),
    /// Log output failed.
    #[error("{path}: cannot write the log: {source}")]
    Log {
        /// Log path.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The MCAP copy of the log failed.
    #[error(transparent)]
    Mcap(#[from] McapError),
}

impl DriveError {
    /// How a drive that ended on this error ended, for its metrics.
    pub fn ending(&self) -> Ending {
        match self {
            DriveError::Interrupted => Ending::Interrupted,
            DriveError::Timeout(_) => Ending::Timeout,
            DriveError::Yard(YardError::NoSimulatorPose { .. } | YardError::Camera(_)) => {
                Ending::NoPose
            }
            DriveError::Yard(_) => Ending::LinkLost,
            DriveError::Setup(_)
            | DriveError::OffStart { .. }
            | DriveError::Log { .. }
            | DriveError::Mcap(_) => Ending::Failed,
        }
    }
}
