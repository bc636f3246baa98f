//! What the rollout kernel (`shaders/rollout.wgsl`) and its CPU twins share: the GPU ABI (the
//! buffers' structs, status codes and constants, [`types`]) and the wheel-soil formulas
//! ([`wheel`]). The transcendental functions they call, and the follower's loop sizes, sit one
//! layer lower in [`crate::kernel_math`], where the follower can use them too.

pub mod types;
pub mod wheel;
