//! What a drive leaves behind: the drive-log CSV and the network's training samples from it
//! ([`log`]), its MCAP copy ([`mcap_log`]) and the run's metrics JSON ([`metrics`]), the
//! ranges their numbers are checked against when read back ([`limits`]), and a run's two
//! files read together ([`recorded`]).

pub mod limits;
pub mod log;
pub mod mcap_log;
pub mod metrics;
pub mod recorded;
