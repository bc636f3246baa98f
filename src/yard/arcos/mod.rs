//! ARCOS, the Pioneer's protocol: framing and packets ([`protocol`]), links over serial or TCP
//! ([`link`]), the Pioneer client ([`client`]) and SIM_STAT, the simulators' true pose
//! ([`simstat`]).

pub mod client;
pub mod link;
pub mod protocol;
pub mod simstat;
