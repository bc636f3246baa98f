//! The simulated Pioneer: its physics on the shared plant ([`pioneer`]), its motion commands
//! ([`motion`]), its ARCOS server ([`server`]), the same robot driven in this process
//! without a link ([`in_process`]), its watched physics thread ([`physics_thread`]), the
//! server's one driving seat ([`session_slot`]), and the worlds it drives that differ from the map
//! ([`truth`], with the soil scatter in [`soil_scatter`] and the height error in
//! [`crate::terrain::height_error`]).

pub mod in_process;
pub mod motion;
pub mod physics_thread;
pub mod pioneer;
pub mod server;
pub mod session_slot;
pub mod soil_scatter;
pub mod truth;
