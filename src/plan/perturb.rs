//! Candidate paths: seeded perturbations of the D* path.
//!
//! Each candidate `k > 0` displaces the base path sideways by a smooth field that vanishes at
//! both ends, `d(s) = sum_{m=1..3} a_m sin(m pi s)` with `a_m ~ U(-A, A) / m` (`s` is the
//! normalised arc length), and a share of them also take a detour: a raised-cosine bulge of
//! either sign around the stretch of the base path with the lowest goodness. A candidate that
//! touches a not-traversable cell (or leaves the map) is pulled back towards the base path by
//! halving its displacement; candidate 0 is the base path itself.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::terrain::Grid;

/// Knobs of the perturbation.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PerturbParams {
    /// Number of candidates including the base path.
    pub count: usize,
    /// Seed; the same seed gives the same candidates.
    pub seed: u64,
    /// Largest lateral amplitude, metres; 0 means 15% of the path length, capped at 4 m.
    pub amplitude_m: f32,
    /// Share of candidates that take a detour around the worst stretch.
    pub detour_share: f32,
}

impl Default for PerturbParams {
    fn default() -> Self {
        Self {
            count: 64,
            seed: 1,
            amplitude_m: 0.0,
            detour_share: 0.3,
        }
    }
}

/// Generate candidates from `base` (already resampled to a fine, even spacing).
///
/// `free(p)` says whether world point `p` is traversable; `goodness` locates the worst stretch
/// for the detours.
pub fn perturb(
    base: &[[f32; 2]],
    goodness: &Grid<f32>,
    free: &dyn Fn([f32; 2]) -> bool,
    pp: &PerturbParams,
) -> Vec<Vec<[f32; 2]>> {
    let n = base.len();
    let mut out = Vec::with_capacity(pp.count);
    if pp.count == 0 {
        return out;
    }
    out.push(base.to_vec());
    if n < 3 {
        while out.len() < pp.count {
            out.push(base.to_vec());
        }
        return out;
    }
    // Arc length and unit normals of the base path.
    let mut s = vec![0.0f32; n];
    for k in 1..n {
        s[k] = s[k - 1] + crate::path::dist(base[k - 1], base[k]);
    }
    let total = s[n - 1].max(1e-6);
    let normals: Vec<[f32; 2]> = (0..n)
        .map(|k| {
            let (a, b) = (base[k.saturating_sub(1)], base[(k + 1).min(n - 1)]);
            let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
            let l = (tx * tx + ty * ty).sqrt().max(1e-9);
            [-ty / l, tx / l]
        })
        .collect();
    let amp = if pp.amplitude_m > 0.0 {
        pp.amplitude_m
    } else {
        (0.15 * total).min(4.0)
    };
    // Worst stretch: lowest mean goodness over a window of ~15% of the path.
    let g_at = |p: [f32; 2]| {
        goodness
            .cell_of(p)
            .map(|(i, j)| *goodness.at(i, j))
            .unwrap_or(0.0)
    };
    let w = (n / 7).max(1);
    let gs: Vec<f32> = base.iter().map(|&p| g_at(p)).collect();
    let (mut worst_c, mut worst_g) = (n / 2, f32::INFINITY);
    for c in w..n.saturating_sub(w) {
        let m: f32 = gs[c - w..c + w].iter().sum::<f32>() / (2 * w) as f32;
        if m < worst_g {
            worst_g = m;
            worst_c = c;
        }
    }
    let (sc, half) = (
        s[worst_c] / total,
        (2.0 * w as f32 * total / n as f32 / total).max(0.1),
    );
    for k in 1..pp.count {
        let mut rng =
            ChaCha8Rng::seed_from_u64(pp.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k as u64);
        let a: [f32; 3] = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.333..0.333),
        ];
        let detour = rng.random::<f32>() < pp.detour_share;
        let side = if k % 2 == 0 { 1.0 } else { -1.0 };
        let d_amp = rng.random_range(0.5f32..1.5) * amp * side;
        let disp: Vec<f32> = s
            .iter()
            .map(|&si| {
                let u = si / total;
                let pi = std::f32::consts::PI;
                let mut d = amp
                    * (a[0] * (pi * u).sin()
                        + a[1] * (2.0 * pi * u).sin()
                        + a[2] * (3.0 * pi * u).sin());
                if detour {
                    let x = (u - sc) / half;
                    if x.abs() < 1.0 {
                        d += d_amp * 0.5 * (1.0 + (pi * x).cos()) * (4.0 * u * (1.0 - u)).min(1.0);
                    }
                }
                d
            })
            .collect();
        let mut scale = 1.0f32;
        let cand = loop {
            let c: Vec<[f32; 2]> = (0..n)
                .map(|i| {
                    [
                        base[i][0] + normals[i][0] * disp[i] * scale,
                        base[i][1] + normals[i][1] * disp[i] * scale,
                    ]
                })
                .collect();
            let ok = c.iter().all(|&p| free(p))
                && c.windows(2)
                    .all(|w| free([(w[0][0] + w[1][0]) * 0.5, (w[0][1] + w[1][1]) * 0.5]));
            if ok {
                break c;
            }
            scale *= 0.5;
            if scale < 0.01 {
                break base.to_vec();
            }
        };
        out.push(cand);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::resample;

    #[test]
    fn candidates_are_seeded_fixed_at_ends_and_free() {
        let g = Grid::filled(100, 100, 0.1, [0.0, 0.0], 1.0f32);
        let base = resample(&[[1.0, 5.0], [9.0, 5.0]], 0.1);
        // A blocked disc just above the line.
        let free = |p: [f32; 2]| {
            (p[0] - 5.0).powi(2) + (p[1] - 6.0).powi(2) > 0.64
                && p[0] > 0.0
                && p[1] > 0.0
                && p[0] < 10.0
                && p[1] < 10.0
        };
        let pp = PerturbParams {
            count: 40,
            seed: 3,
            ..Default::default()
        };
        let a = perturb(&base, &g, &free, &pp);
        let b = perturb(&base, &g, &free, &pp);
        assert_eq!(a, b);
        assert_eq!(a.len(), 40);
        for c in &a {
            assert_eq!(c[0], base[0]);
            assert!(crate::path::dist(*c.last().unwrap(), *base.last().unwrap()) < 1e-5);
            assert!(c.iter().all(|&p| free(p)));
        }
        let distinct = a.iter().filter(|c| *c != &base).count();
        assert!(distinct > 30, "{distinct}");
    }
}
