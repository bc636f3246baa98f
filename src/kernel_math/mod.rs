//! What the path follower ([`crate::control::follower`]) and the rollout kernel
//! ([`crate::rollout::kernel`], its CPU twins and `shaders/rollout.wgsl`) both use, below both
//! so that neither imports the other back: the transcendental functions written once per
//! language ([`approx`]: exp, ln, sin/cos, atan2) and the follower's loop sizes that the
//! kernel's state and the WGSL mirror. The WGSL's copies are checked against these by the
//! mirrored-constant test in `rollout::kernel::types`.

pub mod approx;

/// Commands waiting between sensing and the motors (the kernels' queue length: `State`'s
/// `queue_v` and `queue_omega`).
pub const COMMAND_QUEUE: usize = 8;

/// Segments searched for the nearest one (the last achieved waypoint) at each sensing.
pub const NEAR_WINDOW: u32 = 4;
