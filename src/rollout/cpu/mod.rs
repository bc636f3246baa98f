//! The CPU backend: rayon workers, each advancing a group of rollouts together on SIMD lanes
//! ([`lanes`]), every lane running the CPU twin of the WGSL kernel ([`reference`](mod@reference)).

pub mod lanes;
pub mod reference;

use super::kernel::types::State;
pub use reference::{Inputs, TracePoint, run_job};

/// Run every job of `inp` on the CPU; `progress(done, total)` is called now and then.
pub fn run_batch(inp: &Inputs, progress: &mut dyn FnMut(usize, usize)) -> Vec<State> {
    lanes::run_batch(inp, progress)
}
