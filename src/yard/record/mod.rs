//! What a drive leaves behind: the drive-log CSV and the network's training samples from it
//! ([`log`]), its MCAP copy ([`mcap_log`]) and the run's metrics JSON ([`metrics`]).

pub mod log;
pub mod mcap_log;
pub mod metrics;
