//! The yard's one error type: link and robot failures, each naming the link.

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
