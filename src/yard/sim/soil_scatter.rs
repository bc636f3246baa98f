//! A truth world's soil scatter: each soil class of the world becomes `variants` classes whose
//! parameters are drawn from the `--soil-samples` distribution ([`crate::rollout::soil_sample`])
//! widened by `width`, and every patch of `scale_m` x `scale_m` gets one of them by a seeded
//! hash. The plant's soil grid is `u8`, so classes x variants is held to 255. The formulas are
//! in [`super::truth`]'s module doc.

use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::io::InputError;
use crate::rollout::soil_sample::{SIGMA_COHESION, SIGMA_K, SIGMA_MODULI, SIGMA_TAN_PHI};
use crate::terrain::{Grid, SoilParams};

/// Variants per class when the file gives none.
pub const DEFAULT_VARIANTS: usize = 16;
/// The widest scatter a file may ask for, in widths of `--soil-samples`' distribution.
pub const MAX_WIDTH: f32 = 5.0;
/// The factor on tan(phi) is clamped to `[1 - TAN_PHI_CLAMP, 1 + TAN_PHI_CLAMP]`.
pub const TAN_PHI_CLAMP: f32 = 0.5;

/// A checked `[scatter]` table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scatter {
    /// Width in units of `--soil-samples`' distribution (1.0: the same sigmas).
    pub width: f32,
    /// Variants per class.
    pub variants: usize,
    /// Side of the square patches sharing one variant, m.
    pub scale_m: f32,
}

impl Scatter {
    /// The `[scatter]` of `path` checked: `width` in (0, [`MAX_WIDTH`]], `variants` in
    /// 2..=255 (default [`DEFAULT_VARIANTS`]), `scale_m` at least the map's `cell_m` (default).
    pub fn checked(
        path: &Path,
        width: f32,
        variants: Option<usize>,
        scale_m: Option<f32>,
        cell_m: f32,
    ) -> Result<Self, InputError> {
        if !(width.is_finite() && width > 0.0 && width <= MAX_WIDTH) {
            return Err(InputError::field(
                path,
                "scatter.width",
                format!("a width in (0, {MAX_WIDTH}] (1.0: --soil-samples' spread), got {width}"),
            ));
        }
        let variants = variants.unwrap_or(DEFAULT_VARIANTS);
        if !(2..=255).contains(&variants) {
            return Err(InputError::field(
                path,
                "scatter.variants",
                format!("2 to 255 variants per class, got {variants}"),
            ));
        }
        let scale_m = scale_m.unwrap_or(cell_m);
        if !(scale_m.is_finite() && scale_m >= cell_m) {
            return Err(InputError::field(
                path,
                "scatter.scale_m",
                format!("at least the map's cell of {cell_m} m, got {scale_m}"),
            ));
        }
        Ok(Self {
            width,
            variants,
            scale_m,
        })
    }
}

/// `n` standard normal draws, standardised to mean 0 and standard deviation 1.
fn standardised(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let z: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
    let mean = z.iter().sum::<f64>() / n as f64;
    let sd = (z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64)
        .sqrt()
        .max(1e-12);
    z.iter().map(|v| (v - mean) / sd).collect()
}

/// The `s.variants` variants of `base` (index `class` in its world), seeded by `seed`.
pub fn variants(base: &SoilParams, class: usize, s: &Scatter, seed: u64) -> Vec<SoilParams> {
    let mut rng = ChaCha8Rng::seed_from_u64(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (0x5343_0000 + class as u64),
    );
    let v = s.variants;
    let w = s.width as f64;
    let [zc, zphi, zco, ztan, zk] = std::array::from_fn(|_| standardised(&mut rng, v));
    let lognormal = |sigma: f32, z: f64| (sigma as f64 * w * z).exp();
    let clamp = TAN_PHI_CLAMP as f64;
    (0..v)
        .map(|k| {
            let tan = (base.phi_rad as f64).tan()
                * (1.0 + SIGMA_TAN_PHI as f64 * w * ztan[k]).clamp(1.0 - clamp, 1.0 + clamp);
            SoilParams {
                name: format!("{}#{k}", base.name),
                k_c: (base.k_c as f64 * lognormal(SIGMA_MODULI, zc[k])) as f32,
                k_phi: (base.k_phi as f64 * lognormal(SIGMA_MODULI, zphi[k])) as f32,
                c_pa: (base.c_pa as f64 * lognormal(SIGMA_COHESION, zco[k])) as f32,
                phi_rad: tan.atan() as f32,
                k_shear_m: (base.k_shear_m as f64 * lognormal(SIGMA_K, zk[k])) as f32,
                source: format!(
                    "{} scattered (truth world: width {}, variant {k} of {v})",
                    base.source, s.width
                ),
                ..base.clone()
            }
        })
        .collect()
}

/// SplitMix64: the patch hash.
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The variant (0..`n`) of the patch `(bx, by)` under `seed`.
pub fn patch_variant(seed: u64, bx: u64, by: u64, n: usize) -> usize {
    (mix(mix(seed ^ 0x7061_7463_6800_0000) ^ mix(bx) ^ mix(by).rotate_left(17)) % n as u64) as usize
}

/// `cells` over `soils` scattered as `s` says: class `b`'s cells become `b * variants + k`,
/// `k` their patch's variant. An error naming `scatter.variants` when the classes would be
/// more than 255.
pub fn scatter(
    path: &Path,
    s: &Scatter,
    seed: u64,
    cells: &Grid<u8>,
    soils: &[SoilParams],
) -> Result<(Grid<u8>, Vec<SoilParams>), InputError> {
    let total = soils.len() * s.variants;
    if total > 255 {
        return Err(InputError::field(
            path,
            "scatter.variants",
            format!(
                "at most 255 soil classes in all: {} classes ({}) x {} variants = {total}; \
                 give at most {} variants",
                soils.len(),
                soils
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                s.variants,
                255 / soils.len().max(1)
            ),
        ));
    }
    let table: Vec<SoilParams> = soils
        .iter()
        .enumerate()
        .flat_map(|(b, base)| variants(base, b, s, seed))
        .collect();
    let mut out = cells.clone();
    for j in 0..cells.ny {
        for i in 0..cells.nx {
            let p = cells.center_w(i, j);
            let bx = ((p[0] - cells.origin_w[0]) / s.scale_m).floor().max(0.0) as u64;
            let by = ((p[1] - cells.origin_w[1]) / s.scale_m).floor().max(0.0) as u64;
            let k = patch_variant(seed, bx, by, s.variants);
            *out.at_mut(i, j) = (*cells.at(i, j) as usize * s.variants + k) as u8;
        }
    }
    Ok((out, table))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::SoilLibrary;

    fn scatter_of(width: f32, variants: usize) -> Scatter {
        Scatter {
            width,
            variants,
            scale_m: 0.1,
        }
    }

    #[test]
    fn variants_have_the_requested_log_spread_about_the_nominal() {
        let sand = SoilLibrary::builtin().get("beach-sand").unwrap().clone();
        for width in [1.0f32, 2.0] {
            let v = variants(&sand, 0, &scatter_of(width, 16), 3);
            let logs: Vec<f64> = v
                .iter()
                .map(|s| (s.k_phi as f64 / sand.k_phi as f64).ln())
                .collect();
            let mean = logs.iter().sum::<f64>() / 16.0;
            let sd = (logs.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / 16.0).sqrt();
            assert!(mean.abs() < 1e-5, "{mean}");
            let want = 0.3 * width as f64; // SIGMA_MODULI, written out
            assert!((sd / want - 1.0).abs() < 1e-4, "{sd} vs {want}");
            assert!(
                v.iter()
                    .all(|s| s.n == sand.n && s.name.starts_with("beach-sand#"))
            );
            let tan_ratio: Vec<f32> = v
                .iter()
                .map(|s| s.phi_rad.tan() / sand.phi_rad.tan())
                .collect();
            assert!(tan_ratio.iter().all(|r| (0.5..=1.5).contains(r)));
            assert!(tan_ratio.iter().any(|r| (r - 1.0).abs() > 0.01));
        }
    }

    #[test]
    fn too_many_classes_is_an_error_naming_the_field() {
        let lib = SoilLibrary::builtin();
        let soils: Vec<SoilParams> = lib.classes()[..4].to_vec();
        let cells = Grid::filled(4, 4, 0.1, [0.0, 0.0], 0u8);
        let e = scatter(Path::new("t.toml"), &scatter_of(1.0, 64), 1, &cells, &soils)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.toml") && e.contains("scatter.variants") && e.contains("256"),
            "{e}"
        );
        assert!(scatter(Path::new("t.toml"), &scatter_of(1.0, 63), 1, &cells, &soils).is_ok());
    }

    #[test]
    fn patches_share_a_variant_and_the_variants_are_all_used() {
        let cells = Grid::filled(40, 40, 0.025, [0.0, 0.0], 0u8);
        let sand = vec![SoilLibrary::builtin().get("beach-sand").unwrap().clone()];
        let s = scatter_of(1.0, 8);
        let (g, t) = scatter(Path::new("t.toml"), &s, 5, &cells, &sand).unwrap();
        assert_eq!(t.len(), 8);
        // 0.1 m patches of 4 x 4 cells: every cell of a patch has its patch's class.
        for j in 0..40 {
            for i in 0..40 {
                assert_eq!(g.at(i, j), g.at(i / 4 * 4, j / 4 * 4));
            }
        }
        let mut seen = [false; 8];
        g.data.iter().for_each(|&c| seen[c as usize] = true);
        assert!(seen.iter().all(|&x| x), "{seen:?}");
    }
}
