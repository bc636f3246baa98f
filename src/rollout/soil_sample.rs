//! Soil uncertainty: K seeded samples of every soil class's parameters.
//!
//! Sample 0 is the nominal soil. The others multiply the Bekker moduli, cohesion and K by
//! log-normal factors and tan(phi) by a normal one (clamped), independently per class — the
//! spread of repeated bevameter tests on one soil (Wong, *Theory of Ground Vehicles*, 2.4,
//! reports scatter of tens of percent on k_c and k_phi, a few degrees on phi).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::kernel::wheel::SoilGpu;
use crate::terrain::SoilParams;

/// Log-normal sigma of k_c and k_phi.
pub const SIGMA_MODULI: f32 = 0.3;
/// Log-normal sigma of cohesion.
pub const SIGMA_COHESION: f32 = 0.3;
/// Relative sigma of tan(phi).
pub const SIGMA_TAN_PHI: f32 = 0.08;
/// Log-normal sigma of K.
pub const SIGMA_K: f32 = 0.25;

/// The soil table of a batch: `samples x classes`, sample-major.
pub fn sample(classes: &[SoilParams], samples: usize, seed: u64) -> Vec<SoilGpu> {
    let mut out = Vec::with_capacity(samples * classes.len());
    for k in 0..samples {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ k as u64);
        for c in classes {
            let mut s = SoilGpu::from(c);
            if k > 0 {
                let mut nrm = || -> f32 { StandardNormal.sample(&mut rng) };
                let m = (SIGMA_MODULI * nrm()).exp();
                s.k_c *= m;
                s.k_phi *= (SIGMA_MODULI * nrm()).exp();
                s.c_pa *= (SIGMA_COHESION * nrm()).exp();
                s.tan_phi *= (1.0 + SIGMA_TAN_PHI * nrm()).clamp(0.7, 1.3);
                s.k_shear_m *= (SIGMA_K * nrm()).exp();
            }
            out.push(s);
        }
    }
    out
}
