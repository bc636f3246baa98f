//! ARCOS, the Pioneer's protocol: framing and packets ([`protocol`]), links over serial or TCP
//! ([`link`]), SIPs in the rover's terms ([`odometry`]), the Pioneer client ([`client`]) and
//! SIM_STAT, the simulators' true pose ([`simstat`]). Nothing above this room sees a SIP but the
//! simulated Pioneer, which sends them.

pub mod client;
pub mod link;
pub mod odometry;
pub mod protocol;
pub mod simstat;
