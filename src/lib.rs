//! # hfta — high-fidelity traversability analysis
//!
//! Plan, simulate and rank rover paths over harsh terrain (Livianu 2008, "Human-in-the-loop
//! neural network control of a planetary rover on harsh terrain"), then drive the chosen one.
//!
//! Pipeline: [`terrain`] (heightmap, soils, goodness and triage maps) -> [`plan`] (D* Lite,
//! perturbed candidates, QP smoothing in the corridor) -> rollouts and ranking -> yard runtime.
#![warn(missing_docs)]
// Comparisons are written `!(x > 0.0)` on purpose where a NaN must fail the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bench;
pub mod campaign;
pub mod control;
pub mod geojson;
pub mod io;
pub mod kernel_math;
pub mod learn;
pub mod path;
pub mod pipeline;
pub mod plan;
pub mod plan_file;
pub mod pose;
pub mod refine;
pub mod replan;
pub mod rollout;
pub mod stop_signals;
pub mod terrain;
pub mod vision;
pub mod viz;
pub mod yard;
