//! Rollouts: every candidate path driven by a rover with the yard's slip-compensating carrot
//! follower over the terrain's soil (the SWS-1 model, `docs/model.md`), on the CPU (SIMD
//! lanes) or the GPU (wgpu), then ranked by the thesis's HFTA cost.
//!
//! The plant (`plant.rs`: terrain buffers, rover and follower constants) is built once per plan
//! and shared by every batch of it (`batch.rs`: the plant plus paths and jobs); `spec.rs` holds
//! a batch's settings, `result.rs` what a rollout returns.

pub mod backend;
pub mod batch;
pub mod cost;
pub mod cpu;
pub mod gpu;
pub mod kernel;
pub mod moving_start;
pub mod plant;
pub mod result;
pub mod rover;
pub mod rover_limits;
pub mod screen;
pub mod shard;
pub mod soil_sample;
pub mod spec;

pub use batch::Batch;
pub use moving_start::MovingStart;
pub use plant::Plant;
pub use result::{Outcome, RolloutResult};
pub use rover::{Rover, Steering};
pub use spec::{BatchSpec, MAX_ROLLOUTS, RolloutError};
