//! A soil hypothesis: a class of the soil library scaled by log-normal factors, the form of
//! the batch's soil samples ([`crate::rollout::soil_sample`]), so a hypothesis can be any soil
//! the library spans and the scatter around it.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::rollout::soil_sample::{SIGMA_COHESION, SIGMA_K, SIGMA_MODULI, SIGMA_TAN_PHI};
use crate::terrain::SoilParams;

/// Bounds of a log factor: a hypothesis never scales a parameter beyond e^4 (55x) either way.
const Z_MAX: f32 = 4.0;
/// Friction angle bounds of a hypothesis, rad (5 to 60 degrees).
const PHI_MIN_RAD: f32 = 0.087;
const PHI_MAX_RAD: f32 = 1.047;

/// One hypothesis of the soil of a class: the library class `base` with its k_c, k_phi,
/// cohesion, tan(phi) and K multiplied by `exp(z)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hypothesis {
    /// Index into the filter's soil library.
    pub base: usize,
    /// Log factors of k_c, k_phi, cohesion, tan(phi), K.
    pub z: [f32; 5],
}

/// The log-factor sigmas of the batch's soil samples, per parameter (k_c, k_phi, c, tan phi,
/// K); a prior or jitter scales them.
pub const SAMPLE_SIGMAS: [f32; 5] = [
    SIGMA_MODULI,
    SIGMA_MODULI,
    SIGMA_COHESION,
    SIGMA_TAN_PHI,
    SIGMA_K,
];

impl Hypothesis {
    /// The library class `base` itself.
    pub fn nominal(base: usize) -> Self {
        Self { base, z: [0.0; 5] }
    }

    /// `base` with log factors drawn from the sample sigmas times `width`.
    pub fn draw(base: usize, width: f32, rng: &mut impl Rng) -> Self {
        let mut h = Self::nominal(base);
        h.jitter(width, rng);
        h
    }

    /// Move the log factors by normal steps of the sample sigmas times `width`, clamped.
    pub fn jitter(&mut self, width: f32, rng: &mut impl Rng) {
        for (z, s) in self.z.iter_mut().zip(SAMPLE_SIGMAS) {
            let n: f32 = StandardNormal.sample(rng);
            *z = (*z + width * s * n).clamp(-Z_MAX, Z_MAX);
        }
    }

    /// The soil this hypothesis stands for (named after its base class).
    pub fn soil(&self, library: &[SoilParams]) -> SoilParams {
        let b = &library[self.base];
        let e = |k: usize| self.z[k].exp();
        let tan_phi = (b.phi_rad.tan() * e(3)).clamp(PHI_MIN_RAD.tan(), PHI_MAX_RAD.tan());
        SoilParams {
            name: b.name.clone(),
            n: b.n,
            k_c: b.k_c * e(0),
            k_phi: b.k_phi * e(1),
            c_pa: b.c_pa * e(2),
            phi_rad: tan_phi.atan(),
            k_shear_m: b.k_shear_m * e(4),
            density_kg_m3: b.density_kg_m3,
            source: format!("hypothesis on {}", b.name),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn lib() -> Vec<SoilParams> {
        vec![SoilParams {
            name: "s".into(),
            n: 1.0,
            k_c: 1000.0,
            k_phi: 1e6,
            c_pa: 1000.0,
            phi_rad: 0.5,
            k_shear_m: 0.02,
            density_kg_m3: 1600.0,
            source: String::new(),
        }]
    }

    #[test]
    fn the_nominal_hypothesis_is_its_base_class_and_factors_scale_it() {
        let l = lib();
        let s = Hypothesis::nominal(0).soil(&l);
        assert_eq!(
            (s.k_c, s.k_phi, s.c_pa, s.k_shear_m),
            (1000.0, 1e6, 1000.0, 0.02)
        );
        assert!((s.phi_rad - 0.5).abs() < 1e-6);
        let h = Hypothesis {
            base: 0,
            z: [2f32.ln(), 0.5f32.ln(), 0.0, 0.0, 3f32.ln()],
        };
        let s = h.soil(&l);
        assert!((s.k_c - 2000.0).abs() < 0.1 && (s.k_phi - 5e5).abs() < 1.0);
        assert!((s.k_shear_m - 0.06).abs() < 1e-6);
    }

    #[test]
    fn drawn_factors_have_the_requested_spread_and_stay_bounded() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let zs: Vec<f32> = (0..4000)
            .map(|_| Hypothesis::draw(0, 2.0, &mut rng).z[1])
            .collect();
        let mean = zs.iter().sum::<f32>() / zs.len() as f32;
        let sd = (zs.iter().map(|z| (z - mean).powi(2)).sum::<f32>() / zs.len() as f32).sqrt();
        assert!((sd - 2.0 * SIGMA_MODULI).abs() < 0.03, "sd {sd}");
        let mut h = Hypothesis::nominal(0);
        for _ in 0..10_000 {
            h.jitter(5.0, &mut rng);
        }
        assert!(h.z.iter().all(|z| z.abs() <= Z_MAX));
        let phi = h.soil(&lib()).phi_rad;
        assert!((PHI_MIN_RAD - 1e-4..=PHI_MAX_RAD + 1e-4).contains(&phi));
    }
}
