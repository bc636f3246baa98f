//! Prediction beside execution: one drive against its rollouts ([`compare`]), validation of
//! a plan's ranking on the simulated Pioneer ([`validate`]) and the Tables 4-8 report
//! ([`report`]).

pub mod compare;
pub mod report;
pub mod validate;
