//! How far a window's observed wheel energy may be from a replay's, learnt per soil class from
//! the windows themselves: a posterior over a grid of scales of the default sigma
//! ([`super::FilterSettings`]'s `energy_sigma_rel |E| + energy_sigma_j`).
//!
//! The default sigma is wide enough for ground the replay models poorly (bumps the map lacks,
//! scatter within a class), and on firm ground, where a 2 s window costs under 2 J, its floor
//! leaves the energy almost no say. Neither is known before driving, so the scale is a
//! hyper-parameter learnt by its evidence (MacKay, "Bayesian interpolation", Neural Computation
//! 4(3), 1992; for a particle filter's static parameter, Kitagawa, JASA 93(443), 1998): each
//! window's evidence for a scale `s` is its predictive density under the particles' weights
//! before the window,
//!
//! `p(window | s) = sum_i w_i p_pose,i N(E_obs; E_i, (s sigma)^2 + var_bumps)`,
//!
//! accumulated over the class's windows from a uniform prior on the grid. A particle is then
//! weighed by its pose likelihood times its energy density averaged over the scales' posterior.
//! Windows that agree with one another under some particles favour small scales; windows that
//! no soil explains alike (the replay missing what the ground does) favour wide ones.

use super::weights::{log_sum_exp, lse_normalise, weights};

/// The scales of the default energy sigma the posterior is over: from 0.2 (1% + 0.1 J, about
/// what the replay misses on ground it models, 0.8% a window in a synthetic drive) to 1.5 (the
/// default widened by half). A grid on to 3.3 was tried on `scripts/learn-worlds.sh` (plan
/// seeds 1 and 3, at 64 particles): its prior's wider mean lets a class's first windows say
/// less, and the rest of a drive came within 10% on 22 of 31 drives against this grid's 24
/// (firm-yard's four 7-13% low against 6-11%).
pub const SCALES: [f64; 6] = [0.2, 0.3, 0.5, 0.7, 1.0, 1.5];

/// One particle's replayed energy beside a window's observed one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyFit {
    /// Replayed (shifted by the bumps' mean where a height error is declared) less observed, J.
    pub resid_j: f64,
    /// The default sigma for this window, J.
    pub sigma_j: f64,
    /// Variance the declared height error adds, J^2 (0 without one).
    pub extra_var_j2: f64,
}

impl EnergyFit {
    /// Half the chi-square at the default sigma (scale 1): the log likelihood less its
    /// constant, the same for every particle of a window.
    pub fn half_chi2(&self) -> f64 {
        0.5 * self.resid_j.powi(2) / (self.sigma_j.powi(2) + self.extra_var_j2)
    }

    /// ln N(resid; 0, (s sigma)^2 + extra) at scale `s`.
    fn log_density(&self, s: f64) -> f64 {
        let v = (s * self.sigma_j).powi(2) + self.extra_var_j2;
        -0.5 * (self.resid_j.powi(2) / v + (std::f64::consts::TAU * v).ln())
    }
}

/// The posterior over [`SCALES`] of one class.
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseScale {
    /// Accumulated log evidence per scale (the prior is uniform).
    log_evidence: [f64; SCALES.len()],
}

impl Default for NoiseScale {
    fn default() -> Self {
        Self {
            log_evidence: [0.0; SCALES.len()],
        }
    }
}

impl NoiseScale {
    /// The posterior probabilities of [`SCALES`].
    pub fn posterior(&self) -> Vec<f64> {
        weights(&self.log_evidence)
    }

    /// The posterior mean scale.
    pub fn mean_scale(&self) -> f64 {
        self.posterior()
            .iter()
            .zip(SCALES)
            .map(|(p, s)| p * s)
            .sum()
    }

    /// One window of a class whose particles have log weights `log_w` (any offset): each
    /// particle's pose log likelihood `pose_ll` and its energy fit (`None` where the robot
    /// reports no energy or the replay stopped). Folds the window's evidence into the
    /// posterior and returns each particle's log likelihood, its energy density averaged over
    /// the posterior that now includes the window.
    pub fn weigh(
        &mut self,
        log_w: &[f64],
        pose_ll: &[f64],
        energy: &[Option<EnergyFit>],
    ) -> Vec<f64> {
        let lw0 = log_sum_exp(log_w.iter().cloned());
        if energy.iter().any(Option::is_some) {
            for (k, &s) in SCALES.iter().enumerate() {
                let terms = (0..log_w.len()).filter_map(|i| {
                    let e = energy[i]?;
                    Some(log_w[i] - lw0 + pose_ll[i] + e.log_density(s))
                });
                let ev = log_sum_exp(terms);
                if ev.is_finite() {
                    self.log_evidence[k] += ev;
                }
            }
            lse_normalise(&mut self.log_evidence);
        }
        let post = self.posterior();
        (0..pose_ll.len())
            .map(|i| match energy[i] {
                None => pose_ll[i],
                Some(e) => {
                    pose_ll[i]
                        + log_sum_exp(
                            SCALES
                                .iter()
                                .zip(&post)
                                .map(|(&s, p)| p.max(1e-300).ln() + e.log_density(s)),
                        )
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A class whose energy is `e(theta) = 10 theta` J over particles theta on a grid; windows
    /// observed at theta 1.0 with noise of `true_scale` times the 1 J default sigma. The
    /// learnt scale is compared with the one the windows were drawn with.
    fn learnt_scale(true_scale: f64, windows: usize, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let thetas: Vec<f64> = (0..64).map(|i| 0.7 + 0.6 * i as f64 / 63.0).collect();
        let mut log_w = vec![0.0; thetas.len()];
        let mut noise = NoiseScale::default();
        for _ in 0..windows {
            // Box-Muller.
            let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
            let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            let observed = 10.0 + true_scale * z;
            let fits: Vec<Option<EnergyFit>> = thetas
                .iter()
                .map(|t| {
                    Some(EnergyFit {
                        resid_j: 10.0 * t - observed,
                        sigma_j: 1.0,
                        extra_var_j2: 0.0,
                    })
                })
                .collect();
            let ll = noise.weigh(&log_w, &vec![0.0; thetas.len()], &fits);
            for (w, l) in log_w.iter_mut().zip(ll) {
                *w += l;
            }
        }
        noise.mean_scale()
    }

    #[test]
    fn the_scale_learnt_is_the_one_the_windows_were_drawn_with() {
        for seed in 1..=4 {
            let tight = learnt_scale(0.3, 40, seed);
            assert!(
                (0.2..=0.5).contains(&tight),
                "seed {seed}: 0.3 learnt as {tight}"
            );
            let wide = learnt_scale(1.5, 40, seed);
            assert!(wide >= 1.0, "seed {seed}: 1.5 learnt as {wide}");
            let default = learnt_scale(1.0, 40, seed);
            assert!(
                (0.7..=1.5).contains(&default),
                "seed {seed}: 1.0 learnt as {default}"
            );
        }
    }

    #[test]
    fn without_an_energy_the_scale_stays_uniform_and_the_pose_decides() {
        let mut noise = NoiseScale::default();
        let ll = noise.weigh(&[0.0, -1.0], &[-2.0, -3.0], &[None, None]);
        assert_eq!(ll, vec![-2.0, -3.0]);
        let p = noise.posterior();
        assert!(
            p.iter()
                .all(|x| (x - 1.0 / SCALES.len() as f64).abs() < 1e-12),
            "{p:?}"
        );
    }

    #[test]
    fn a_particle_is_weighed_by_its_energy_density_averaged_over_the_scales() {
        // After one window, check against the mixture written out: sum_s p(s) N(r; 0, s^2).
        let mut noise = NoiseScale::default();
        let fit = |r| {
            Some(EnergyFit {
                resid_j: r,
                sigma_j: 1.0,
                extra_var_j2: 0.0,
            })
        };
        let ll = noise.weigh(&[0.0, 0.0], &[0.0, 0.0], &[fit(0.1), fit(2.0)]);
        let p = noise.posterior();
        for (i, r) in [0.1f64, 2.0].iter().enumerate() {
            let mix: f64 = SCALES
                .iter()
                .zip(&p)
                .map(|(s, p)| {
                    p * (-0.5 * r * r / (s * s)).exp() / (s * (std::f64::consts::TAU).sqrt())
                })
                .sum();
            assert!(
                (ll[i] - mix.ln()).abs() < 1e-9,
                "{i}: {} vs {}",
                ll[i],
                mix.ln()
            );
        }
    }
}
