//! The drive: the loop ([`run`]) and its settings ([`config`]), its per-cycle state
//! ([`cycle`]: pacing, the path [`tracker`], the [`slip`] window), where the pose comes from
//! ([`pose_source`], the overhead [`camera`]), and what shows the run as it goes ([`viewer`]:
//! the [`status_line`], the driver's `view_window`), and these parts built from what a person
//! asked for ([`setup`]).

pub mod camera;
pub mod config;
pub mod cycle;
pub mod error;
pub mod learner;
pub mod pose_source;
pub mod run;
pub mod setup;
pub mod slip;
pub mod status_line;
pub mod tracker;
#[cfg(feature = "vision")]
pub mod view_window;
pub mod viewer;
