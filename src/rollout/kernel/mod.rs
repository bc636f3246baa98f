//! What the rollout kernel (`shaders/rollout.wgsl`) and its CPU twins share: the GPU ABI (the
//! buffers' structs, status codes and constants, [`types`]), the wheel-soil formulas
//! ([`wheel`]) and the transcendental functions they call ([`approx`]).

pub mod approx;
pub mod types;
pub mod wheel;
