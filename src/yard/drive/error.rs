//! Why a drive ended early.

use crate::yard::error::YardError;
use crate::yard::record::mcap_log::McapError;

/// Why a drive ended early.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// The link failed.
    #[error(transparent)]
    Yard(#[from] YardError),
    /// Ctrl-C.
    #[error("interrupted; robot stopped")]
    Interrupted,
    /// Too slow.
    #[error("did not reach the last waypoint within {0:.0} s; robot stopped")]
    Timeout(f64),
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
