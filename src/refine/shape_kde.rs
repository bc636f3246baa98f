//! The refinement's sampling distribution: a Gaussian kernel density estimate over the elites'
//! shapes (Silverman 1986, "Density Estimation for Statistics and Data Analysis", ch. 4), in
//! place of the cross-entropy method's single Gaussian. The cost over shapes has narrow basins
//! (a few percent of the amplitude wide, `hfta bench --refine-study`), and a kernel on each
//! elite keeps drawing inside each of them where one Gaussian over all of them draws between.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::plan::perturb::Shape;

/// Parameters of a shape (the mode amplitudes, then the detour height).
const DIM: usize = Shape::DIM;

/// A kernel density estimate over shapes: a Gaussian kernel on each centre, the same diagonal
/// bandwidth for all. A centre without a detour keeps it out of its draws (the prior leaves the
/// detour out of most candidates; a kernel should not switch it on).
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeKde {
    /// The kernels' centres: the elites' shapes.
    pub centres: Vec<Shape>,
    /// The kernels' standard deviation per parameter (modes, then detour), m.
    pub bandwidth_m: [f32; DIM],
}

/// Silverman's rule-of-thumb factor for a Gaussian kernel over `n` points in `d` dimensions,
/// `(4 / (d + 2))^(1 / (d + 4)) n^(-1 / (d + 4))` (Silverman 1986, ch. 4, the normal reference
/// rule): the bandwidth is this times the points' standard deviation (0.73 for 8 shapes).
pub fn silverman_factor(d: usize, n: usize) -> f32 {
    let e = 1.0 / (d + 4) as f32;
    (4.0 / (d + 2) as f32).powf(e) * (n.max(1) as f32).powf(-e)
}

impl ShapeKde {
    /// The estimate over `elites` with Silverman's bandwidth, each at least `floor_m`; none
    /// without elites.
    pub fn fit(elites: &[Shape], floor_m: f32) -> Option<Self> {
        if elites.is_empty() {
            return None;
        }
        let v: Vec<[f32; DIM]> = elites.iter().map(|e| e.to_array()).collect();
        let n = v.len() as f32;
        let h = silverman_factor(DIM, v.len());
        let bandwidth_m = std::array::from_fn(|k| {
            let m = v.iter().map(|e| e[k]).sum::<f32>() / n;
            let var = v.iter().map(|e| (e[k] - m).powi(2)).sum::<f32>() / n;
            (h * var.sqrt()).max(floor_m)
        });
        Some(Self {
            centres: elites.to_vec(),
            bandwidth_m,
        })
    }

    /// One kernel on `centre` with `sigma_m` in every parameter: the draws of a trust region
    /// around it (Conn, Gould and Toint, "Trust-Region Methods", 2000: the region shrinks
    /// where it finds nothing better), the detour left off where the centre has none.
    pub fn around(centre: Shape, sigma_m: f32) -> Self {
        Self {
            centres: vec![centre],
            bandwidth_m: [sigma_m; DIM],
        }
    }

    /// The centres' mean, m.
    pub fn mean_m(&self) -> [f32; DIM] {
        let n = self.centres.len().max(1) as f32;
        let mut m = [0.0f32; DIM];
        for c in &self.centres {
            for (m, v) in m.iter_mut().zip(c.to_array()) {
                *m += v / n;
            }
        }
        m
    }

    /// `n` seeded draws: a centre picked uniformly, plus its kernel's noise.
    pub fn sample(&self, n: usize, seed: u64) -> Vec<Shape> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let c = self.centres[rng.random_range(0..self.centres.len())].to_array();
                let mut x = c;
                for k in 0..DIM {
                    let detour_off = k == DIM - 1 && c[k] == 0.0;
                    if !detour_off {
                        let z: f32 = rng.sample(StandardNormal);
                        x[k] += self.bandwidth_m[k] * z;
                    }
                }
                Shape::from_array(x)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn silverman_factor_is_the_textbook_one() {
        // One dimension, one point: (4/3)^(1/5), the "1.06" of the normal reference rule.
        assert!((silverman_factor(1, 1) - 1.0592).abs() < 1e-4);
        // It shrinks as n^(-1/(d+4)): 2^8 points halve it in four dimensions.
        let r = silverman_factor(4, 256) / silverman_factor(4, 1);
        assert!((r - 0.5).abs() < 1e-6, "{r}");
        assert!((silverman_factor(4, 8) - 0.7330).abs() < 1e-4);
    }

    #[test]
    fn draws_are_the_mixture_of_the_kernels() {
        let e = [
            Shape::from_array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            Shape::from_array([3.0, 0.0, 0.0, 0.5, 0.0, 0.0, 2.0]),
        ];
        let kde = ShapeKde::fit(&e, 0.1).unwrap();
        let h = silverman_factor(7, 2);
        assert_eq!(kde.mean_m(), [2.0, 0.0, 0.0, 0.25, 0.0, 0.0, 1.0]);
        assert_eq!(kde.bandwidth_m, [h, 0.1, 0.1, 0.25 * h, 0.1, 0.1, h]);
        assert!(ShapeKde::fit(&[], 0.1).is_none());
        let n = 20_000;
        let d = kde.sample(n, 9);
        assert_eq!(d, kde.sample(n, 9));
        // Mean of the centres; variance of the centres plus the kernel's: 1 + h^2.
        let m: f32 = d.iter().map(|s| s.modes_m[0]).sum::<f32>() / n as f32;
        let v: f32 = d.iter().map(|s| (s.modes_m[0] - m).powi(2)).sum::<f32>() / n as f32;
        assert!((m - 2.0).abs() < 0.03, "{m}");
        assert!((v - (1.0 + h * h)).abs() < 0.05, "{v}");
        // Half the draws come from the centre without a detour and keep it off.
        let off = d.iter().filter(|s| s.detour_m == 0.0).count() as f32 / n as f32;
        assert!((off - 0.5).abs() < 0.02, "{off}");
    }

    #[test]
    fn a_trust_region_draws_around_its_centre() {
        let c = Shape::from_array([0.5, -0.2, 0.1, 0.05, 0.0, -0.03, 0.0]);
        let n = 20_000;
        let d = ShapeKde::around(c, 0.03).sample(n, 4);
        for k in 0..DIM - 1 {
            let v: Vec<f32> = d.iter().map(|s| s.to_array()[k]).collect();
            let m = v.iter().sum::<f32>() / n as f32;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f32>() / n as f32).sqrt();
            assert!((m - c.to_array()[k]).abs() < 1e-3, "{k}: {m}");
            assert!((sd - 0.03).abs() < 1e-3, "{k}: {sd}");
        }
        assert!(d.iter().all(|s| s.detour_m == 0.0), "no detour switched on");
    }
}
