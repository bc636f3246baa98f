//! A batch's settings (time step, soil samples, the follower's law, resampling) and the
//! error of bad rollout input.

use serde::{Deserialize, Serialize};

use crate::control::follower::{Law, SettingError};
use crate::path::PathError;

/// Bad rollout input.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    /// A path is malformed or off the map.
    #[error(transparent)]
    Path(#[from] PathError),
    /// A setting is out of range.
    #[error("{field}: {expected}")]
    Setting {
        /// The setting.
        field: &'static str,
        /// What was expected.
        expected: String,
    },
    /// The GPU backend failed.
    #[error("GPU backend: {0}")]
    Gpu(String),
}

impl From<SettingError> for RolloutError {
    fn from(e: SettingError) -> Self {
        Self::Setting {
            field: e.field,
            expected: e.expected,
        }
    }
}

/// The most rollouts one batch may hold (candidates x soil samples): each keeps a 208-byte
/// state and a result, so a batch at the limit needs about 300 MB.
pub const MAX_ROLLOUTS: usize = 1 << 20;

/// Batch settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BatchSpec {
    /// Time step, s.
    pub dt: f32,
    /// Soil samples per candidate (1 = nominal soil only).
    pub soil_samples: usize,
    /// Seed of the soil samples.
    pub soil_seed: u64,
    /// Spacing the paths are resampled to, m (0: a fifth of the carrot radius).
    pub spacing_m: f32,
    /// The follower's law.
    pub law: Law,
}

impl Default for BatchSpec {
    fn default() -> Self {
        Self {
            // The dt study's choice (`hfta bench --dt-study`, README "Time step"): 0.06 s also
            // passes on hfta-512, but there the 9 Hz loop with 0.5 s of latency needs more
            // commands in flight than the kernels queue, and the energy bias over bumps grows.
            dt: 0.05,
            soil_samples: 1,
            soil_seed: 7,
            spacing_m: 0.0,
            law: Law::Carrot,
        }
    }
}
