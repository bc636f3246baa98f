//! What the rollout kernel (`shaders/rollout.wgsl`) and its CPU twins share: the GPU ABI (the
//! buffers' structs, status codes and constants, [`types`]) and the wheel-soil formulas
//! ([`wheel`]).

pub mod types;
pub mod wheel;
