//! A map's height error: smooth value noise (standard normal values on a square lattice of
//! `correlation_m` spacing, interpolated bilinearly at every cell centre), shifted to mean 0
//! and scaled to an RMS of exactly `sigma_m` over the map's finite cells. A truth world adds
//! one draw of it to the map it differs from (its file holds `sigma_m` below the map's cell
//! size and `correlation_m` at or above it); the learner draws it again, with seeds of its
//! own, where the map's vertical accuracy is declared (`--height-error`,
//! [`crate::learn::bumps`]), to know what bumps the map lacks may cost.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::terrain::Grid;

/// Seeded height error.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeightError {
    /// RMS over the map's finite cells, m (below the map's cell size).
    pub sigma_m: f32,
    /// Lattice spacing of the smooth noise, m.
    pub correlation_m: f32,
}

/// Add the smooth height error `h` (see the module's doc) to the finite cells of `g`, seeded
/// by `seed`; nodata stays nodata.
pub fn add_height_error(g: &mut Grid<f32>, h: &HeightError, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4845_4947_4854_0001);
    let step = h.correlation_m as f64;
    let ext = g.extent_w();
    let gx = (((ext[2] - ext[0]) as f64 / step).ceil() as usize) + 2;
    let gy = (((ext[3] - ext[1]) as f64 / step).ceil() as usize) + 2;
    let lattice: Vec<f64> = (0..gx * gy)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let node = |i: usize, j: usize| lattice[j.min(gy - 1) * gx + i.min(gx - 1)];
    let mut noise = vec![f64::NAN; g.data.len()];
    for j in 0..g.ny {
        for i in 0..g.nx {
            if !g.at(i, j).is_finite() {
                continue;
            }
            let p = g.center_w(i, j);
            let fx = (p[0] - ext[0]) as f64 / step;
            let fy = (p[1] - ext[1]) as f64 / step;
            let (ix, iy) = (fx.floor() as usize, fy.floor() as usize);
            let (tx, ty) = (fx - ix as f64, fy - iy as f64);
            let a = node(ix, iy) * (1.0 - tx) + node(ix + 1, iy) * tx;
            let b = node(ix, iy + 1) * (1.0 - tx) + node(ix + 1, iy + 1) * tx;
            noise[g.idx(i, j)] = a * (1.0 - ty) + b * ty;
        }
    }
    let finite: Vec<f64> = noise.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return;
    }
    let mean = finite.iter().sum::<f64>() / finite.len() as f64;
    let rms = (finite.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / finite.len() as f64)
        .sqrt()
        .max(1e-12);
    let scale = h.sigma_m as f64 / rms;
    for (z, n) in g.data.iter_mut().zip(&noise) {
        if n.is_finite() {
            *z += ((n - mean) * scale) as f32;
        }
    }
}
