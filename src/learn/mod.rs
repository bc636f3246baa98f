//! The ground learned while driving: a posterior over the soil actually under the wheels,
//! identified from the rover's own motion, that the rollouts can sample.
//!
//! Iagnemma, Kang, Shibly and Dubowsky (IEEE T-RO 20(5), 2004, "Online terrain parameter
//! estimation for wheeled mobile robots") identify cohesion and friction angle from a rover's
//! wheel data. Here the measurement model is the rollouts' own plant
//! ([`crate::rollout::Plant`]): every few cycles the last window of the drive is replayed
//! ([`replay`]) from its first observed pose, the wheels turning as the robot reported, under
//! K soil hypotheses ([`hypothesis`]) of the class the wheels were on; each is weighted by how
//! well it explains the observed poses and wheel energy, and the particles are resampled
//! ([`filter`], a regularized particle filter, one per soil class of the map).

pub mod bumps;
pub mod energy_noise;
pub mod estimate;
pub mod filter;
pub mod hypothesis;
pub mod observation;
pub mod replay;
pub mod rest;
pub mod weights;

pub use estimate::{ClassEstimate, SoilEstimate};
pub use filter::{FilterSettings, SettledTable, SoilFilter, Update};
pub use observation::Sample;
