//! The CPU backend: rayon workers, each advancing a group of rollouts together on SIMD lanes
//! ([`lanes`]), every lane running the CPU twin of the WGSL kernel ([`rollout`]).

pub mod lanes;
pub mod rollout;

use super::types::State;
pub use rollout::{Inputs, TracePoint, run_job};

/// Run every job of `inp` on the CPU; `progress(done, total)` is called now and then.
pub fn run_batch(inp: &Inputs, progress: &mut dyn FnMut(usize, usize)) -> Vec<State> {
    lanes::run_batch(inp, progress)
}
