//! The yard runtime: drive a chosen path on a Pioneer 3-AT (ARCOS over serial or TCP), or on
//! the simulated Pioneer that speaks the same protocol.
//!
//! Its rooms, lowest first; a room imports only rooms below it:
//! [`error`] and [`robot`] (the error type, the trait the drive loop drives), [`arcos`] (the
//! protocol, links, the Pioneer client, SIM_STAT), [`sim`] (the simulated Pioneer), [`record`]
//! (the drive log, its MCAP copy, the metrics), [`drive`] (the loop, its state, pose sources,
//! views), [`review`] (prediction beside execution, validation, the report).

pub mod arcos;
pub mod drive;
pub mod error;
pub mod record;
pub mod review;
pub mod robot;
pub mod sim;
