//! The yard runtime: drive a chosen path on a Pioneer 3-AT (ARCOS over serial or TCP), or on
//! the simulated Pioneer that speaks the same protocol.

pub mod camera;
pub mod client;
pub mod compare;
pub mod cycle;
pub mod drive;
pub mod link;
pub mod log;
pub mod mcap_log;
pub mod metrics;
pub mod pose_source;
pub mod protocol;
pub mod report;
pub mod robot;
pub mod sim;
pub mod sim_motion;
pub mod sim_server;
pub mod simstat;
pub mod slip;
pub mod status_line;
pub mod tracker;
pub mod validate;
#[cfg(feature = "vision")]
pub mod view;

/// Whether a read error only means "nothing yet" (read timeout or signal), not a broken link.
pub fn is_quiet(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}

/// Link and robot failures. Every variant names the link.
#[derive(Debug, thiserror::Error)]
pub enum YardError {
    /// The link could not be opened, read or written.
    #[error("{link}: {source}")]
    Io {
        /// Link name.
        link: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The robot never answered the SYNC handshake.
    #[error(
        "{link}: no answer to SYNC after {after_ms} ms{detail} (is a Pioneer or simulator there?)"
    )]
    NoSync {
        /// Link name.
        link: String,
        /// Time spent trying.
        after_ms: u64,
        /// What came instead, if anything (", last reply: ...").
        detail: String,
    },
    /// SIPs stopped.
    #[error("{link}: no SIP for {after_ms} ms{detail}; robot stopped")]
    SipTimeout {
        /// Link name.
        link: String,
        /// Time since the last SIP.
        after_ms: u64,
        /// What came instead, if anything (", but N SIP packets too short to read").
        detail: String,
    },
    /// The pose camera failed (its source ended or broke).
    #[error("camera {0}")]
    Camera(String),
    /// `--pose sim` against a server that does not answer SIM_STAT.
    #[error("no simulator pose after {after_s:.1} s (is the server a simulator? use --pose robot)")]
    NoSimulatorPose {
        /// Time without an answer.
        after_s: f64,
    },
    /// The other end closed the link.
    #[error("{link}: closed by the robot")]
    Closed {
        /// Link name.
        link: String,
    },
}
