//! The simulated Pioneer: its physics on the shared plant ([`pioneer`]), its motion commands
//! ([`motion`]), its ARCOS server ([`server`]) and the same robot driven in this process
//! without a link ([`in_process`]).

pub mod in_process;
pub mod motion;
pub mod pioneer;
pub mod server;
