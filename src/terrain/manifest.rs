//! The terrain manifest's schema (`terrains/NAME.toml`): the height source, soil and obstacle
//! regions, and reading a `[height.file]` heightmap with its checks.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::generate;
use super::georef::GeoRef;
use super::grid::Grid;
use super::raster::{self, HeightRange, Raster};
use crate::io::{InputError, read_bytes, read_text};

/// `[height.file]`: a heightmap file (`.asc`, `.tif`, `.png`, `.pgm`), relative to the
/// manifest.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightFile {
    /// File path.
    pub path: PathBuf,
    /// Maps integer image samples to metres (required for PNG and PGM).
    pub range: Option<HeightRange>,
    /// Multiplies every height (default 1).
    #[serde(default = "one")]
    pub z_scale: f32,
    /// Origin of a non-georeferenced image, metres (default 0, 0).
    pub origin_m: Option<[f32; 2]>,
    /// Cell size of the file when it has none of its own (default: the manifest's).
    pub file_cell_m: Option<f32>,
    /// Keep only this rectangle `[x0, y0, x1, y1]`, cut before resampling, in the DEM's own
    /// coordinates (its CRS units when its GeoKeys give one, else the file's metres).
    pub window: Option<[f64; 4]>,
}

/// A heightmap file as read: the heights at the manifest's cell size, the DEM's coordinate
/// system and the quantum of its heights.
pub(super) struct LoadedHeights {
    pub heights: Grid<f32>,
    pub georef: Option<GeoRef>,
    pub vertical_step_m: Option<f32>,
}

/// The quantum of a DEM's heights when they are quantized (integer metres, decimetres): the
/// smallest positive difference between distinct heights, when every height is a whole number
/// of it from the lowest and it is at least a millimetre; `None` for continuous heights.
/// Looks at up to 200,000 samples spread over the file.
pub fn vertical_step(heights: &[f32]) -> Option<f32> {
    let stride = (heights.len() / 200_000).max(1);
    let mut v: Vec<f64> = heights
        .iter()
        .step_by(stride)
        .filter(|z| z.is_finite())
        .map(|&z| z as f64)
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let q = v
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if !(q.is_finite() && q >= 1e-3) {
        return None;
    }
    let z0 = v[0];
    let tol = 1e-3 * q + 1e-6 * v.last().unwrap().abs().max(z0.abs());
    v.iter()
        .all(|z| {
            let k = ((z - z0) / q).round();
            (z - z0 - k * q).abs() <= tol
        })
        .then_some(q as f32)
}

/// The cells of `r` inside `w = [x0, y0, x1, y1]` (DEM coordinates; see
/// [`HeightFile::window`]), at least 2 x 2 of them.
fn crop(r: &Raster, w: [f64; 4]) -> Result<Grid<f32>, String> {
    if !(w.iter().all(|v| v.is_finite()) && w[0] < w[2] && w[1] < w[3]) {
        return Err(format!("finite x0 < x1 and y0 < y1, got {w:?}"));
    }
    let local = |x: f64, y: f64| match &r.georef {
        Some(g) => g.from_crs([x, y]),
        None => [x as f32, y as f32],
    };
    let (a, b) = (local(w[0], w[1]), local(w[2], w[3]));
    let h = &r.heights;
    let idx = |v: f32, o: f32, n: usize| ((v - o) / h.cell_m).clamp(0.0, n as f32);
    let (i0, i1) = (
        idx(a[0].min(b[0]), h.origin_w[0], h.nx),
        idx(a[0].max(b[0]), h.origin_w[0], h.nx),
    );
    let (j0, j1) = (
        idx(a[1].min(b[1]), h.origin_w[1], h.ny),
        idx(a[1].max(b[1]), h.origin_w[1], h.ny),
    );
    let (i0, i1, j0, j1) = (
        i0.floor() as usize,
        i1.ceil() as usize,
        j0.floor() as usize,
        j1.ceil() as usize,
    );
    if i1 < i0 + 2 || j1 < j0 + 2 {
        return Err(format!(
            "a window over at least 2 x 2 of the DEM's cells, got {w:?}, which covers {} x {} \
             (the DEM spans {:?} in local metres)",
            i1.saturating_sub(i0),
            j1.saturating_sub(j0),
            h.extent_w()
        ));
    }
    let mut data = Vec::with_capacity((i1 - i0) * (j1 - j0));
    for j in j0..j1 {
        data.extend_from_slice(&h.data[j * h.nx + i0..j * h.nx + i1]);
    }
    Ok(Grid {
        nx: i1 - i0,
        ny: j1 - j0,
        cell_m: h.cell_m,
        origin_w: [
            h.origin_w[0] + i0 as f32 * h.cell_m,
            h.origin_w[1] + j0 as f32 * h.cell_m,
        ],
        data,
    })
}

impl HeightFile {
    /// Read the file's heights (checked: its size before decoding, the numbers of the
    /// manifest's table), scaled and resampled to `cell_m` (`None`: the DEM's own cell);
    /// `manifest` names the table's file in errors.
    pub(super) fn load(
        &self,
        manifest: &Path,
        dir: &Path,
        cell_m: Option<f32>,
    ) -> Result<LoadedHeights, InputError> {
        let path = manifest;
        let file = dir.join(&self.path);
        if let Some(fc) = self.file_cell_m
            && !(fc.is_finite() && fc > 0.0)
        {
            return Err(InputError::field(
                path,
                "height.file_cell_m",
                format!("a positive number of metres, got {fc}"),
            ));
        }
        if let Some(o) = self.origin_m
            && !o.iter().all(|v| v.is_finite())
        {
            return Err(InputError::field(
                path,
                "height.origin_m",
                format!("two finite numbers, got {o:?}"),
            ));
        }
        if let Some(r) = self.range
            && !(r.min_m.is_finite() && r.max_m.is_finite() && r.min_m < r.max_m)
        {
            return Err(InputError::field(
                path,
                "height.range",
                format!("finite min_m < max_m, got {} .. {}", r.min_m, r.max_m),
            ));
        }
        let mut r = read_heightmap(
            &file,
            self.file_cell_m.or(cell_m).unwrap_or(1.0),
            self.range,
        )?;
        if cell_m.is_none() && self.file_cell_m.is_none() && !r.georeferenced {
            return Err(InputError::field(
                path,
                "cell_m",
                format!(
                    "a cell size in metres: {} gives none (no GeoTIFF pixel scale)",
                    file.display()
                ),
            ));
        }
        let c = cell_m.unwrap_or(r.heights.cell_m);
        // Whatever the format: a DEM of nothing but nodata has nothing to plan on.
        if !r.heights.data.iter().any(|z| z.is_finite()) {
            return Err(InputError::format(
                &file,
                "no finite height: every sample is nodata or not a number",
            ));
        }
        if !r.georeferenced {
            if let Some(o) = self.origin_m {
                r.heights.origin_w = o;
            }
        }
        if !self.z_scale.is_finite() {
            return Err(InputError::field(path, "height.z_scale", "a finite number"));
        }
        for v in &mut r.heights.data {
            *v *= self.z_scale;
        }
        let vertical_step_m = vertical_step(&r.heights.data);
        if let Some(w) = self.window {
            r.heights = crop(&r, w).map_err(|e| InputError::field(path, "height.window", e))?;
        }
        let heights = if (r.heights.cell_m - c).abs() > 1e-6 * c {
            r.heights.resampled(c).map_err(|e| {
                InputError::field(
                    path,
                    "cell_m",
                    format!("{e} (resampling {})", file.display()),
                )
            })?
        } else {
            r.heights
        };
        Ok(LoadedHeights {
            heights,
            georef: r.georef,
            vertical_step_m,
        })
    }
}

/// Where the heights come from: one sub-table, `[height.NAME]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum HeightSource {
    /// A heightmap file.
    File(HeightFile),
    /// Level ground.
    Flat {
        /// Extent, metres.
        size_m: [f32; 2],
    },
    /// A plane with pitch (rising along +x) and roll (rising along +y).
    Plane {
        /// Extent, metres.
        size_m: [f32; 2],
        /// Slope along +x, degrees.
        pitch_deg: f32,
        /// Slope along +y, degrees.
        roll_deg: f32,
    },
    /// A spherical cap.
    Hemisphere {
        /// Extent, metres.
        size_m: [f32; 2],
        /// Centre, metres.
        center_m: [f32; 2],
        /// Base radius, metres.
        radius_m: f32,
        /// Peak height, metres.
        height_m: f32,
    },
    /// Gaussian bumps.
    Bumps {
        /// Extent, metres.
        size_m: [f32; 2],
        /// The bumps.
        bumps: Vec<generate::Bump>,
    },
    /// Seeded fractal roughness.
    Rough {
        /// Extent, metres.
        size_m: [f32; 2],
        /// Random seed.
        seed: u64,
        /// Amplitude, metres.
        amplitude_m: f32,
        /// Coarsest feature size, metres.
        correlation_m: f32,
    },
    /// The thesis's 20 ft x 10 ft Mars yard.
    MarsYard {
        /// Seed of the sand ripple.
        #[serde(default)]
        seed: u64,
        /// Raised boards `[x0, y0, x1, y1]`, metres (give their soil in `soil.regions`).
        #[serde(default)]
        boards_m: Vec<[f32; 4]>,
        /// Boulders `[cx, cy, r]`, metres (also made obstacles).
        #[serde(default)]
        boulders_m: Vec<[f32; 3]>,
    },
}

fn one() -> f32 {
    1.0
}

/// A region of the map.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Axis-aligned rectangle `[x0, y0, x1, y1]`, metres.
    pub rect_m: Option<[f32; 4]>,
    /// Disc `[cx, cy, r]`, metres.
    pub circle_m: Option<[f32; 3]>,
    /// Soil class inside (soil regions only).
    pub class: Option<String>,
}

impl Region {
    fn contains(&self, p: [f32; 2]) -> bool {
        let in_rect = self
            .rect_m
            .is_some_and(|r| p[0] >= r[0] && p[0] <= r[2] && p[1] >= r[1] && p[1] <= r[3]);
        let in_circle = self
            .circle_m
            .is_some_and(|c| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) <= c[2] * c[2]);
        in_rect || in_circle
    }
}

/// The soil map section.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilSection {
    /// Class of every cell no region or image covers.
    pub default: String,
    /// Later regions win.
    #[serde(default)]
    pub regions: Vec<Region>,
    /// An 8-bit greyscale class image (north up, stretched over the map), relative to the manifest.
    pub image: Option<PathBuf>,
    /// Grey value (as a string key) to class name, for `image`.
    #[serde(default)]
    pub classes: BTreeMap<String, String>,
}

/// `[roughness]`: a layer of RMS roughness at the rover's scale (read by
/// [`super::roughness_layer`]).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoughnessFile {
    /// The raster (`.asc`, `.tif`, `.png`, `.pgm`), relative to the manifest; values are RMS
    /// roughness in metres, nodata where unknown.
    pub path: PathBuf,
    /// Maps integer image samples to metres (required for PNG and PGM).
    pub range: Option<HeightRange>,
}

/// A parsed manifest.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Terrain name.
    pub name: String,
    /// One line on what it is for.
    #[serde(default)]
    pub description: String,
    /// Cell size of the terrain, metres; optional for a georeferenced DEM (`[height.file]`),
    /// which then keeps its own cell.
    #[serde(default)]
    pub cell_m: Option<f32>,
    /// Heights.
    pub height: HeightSource,
    /// Soil map.
    pub soil: SoilSection,
    /// Not-traversable regions.
    #[serde(default)]
    pub obstacles: Vec<Region>,
    /// A soils file to use instead of the shipped one, relative to the manifest.
    pub soils: Option<PathBuf>,
    /// Named paths (JSON), relative to the manifest.
    pub paths: Option<PathBuf>,
    /// A roughness layer at the rover's scale, for a DEM too coarse to resolve it
    /// ([`super::roughness_layer`]).
    pub roughness: Option<RoughnessFile>,
    /// Triage thresholds for this terrain (`pct:20,80` or `abs:0.3,0.7`); the thesis's
    /// percentiles by default. Near-flat terrains want absolute ones: percentiles would mark
    /// a fifth of a sand ripple not traversable.
    pub triage: Option<String>,
}

pub(super) fn region_ok(path: &Path, field: &str, r: &Region) -> Result<(), InputError> {
    if r.rect_m.is_none() && r.circle_m.is_none() {
        return Err(InputError::field(
            path,
            field,
            "`rect_m = [x0, y0, x1, y1]` or `circle_m = [cx, cy, r]`",
        ));
    }
    if let Some(rc) = r.rect_m {
        if !(rc.iter().all(|v| v.is_finite()) && rc[0] <= rc[2] && rc[1] <= rc[3]) {
            return Err(InputError::field(
                path,
                format!("{field}.rect_m"),
                "finite [x0, y0, x1, y1] with x0 <= x1, y0 <= y1",
            ));
        }
    }
    if let Some(c) = r.circle_m {
        if !(c.iter().all(|v| v.is_finite()) && c[2] > 0.0) {
            return Err(InputError::field(
                path,
                format!("{field}.circle_m"),
                "finite [cx, cy, r] with r > 0",
            ));
        }
    }
    Ok(())
}

pub(super) fn paint<T: Copy>(g: &mut Grid<T>, r: &Region, v: T) {
    for j in 0..g.ny {
        for i in 0..g.nx {
            if r.contains(g.center_w(i, j)) {
                *g.at_mut(i, j) = v;
            }
        }
    }
}

/// Load any supported heightmap by extension (`.asc`, `.tif`/`.tiff`, `.png`, `.pgm`).
/// `range` maps integer image samples to metres (required for PNG/PGM, optional for integer
/// GeoTIFFs, which otherwise read samples as metres).
pub(super) fn read_heightmap(
    path: &Path,
    cell_m: f32,
    range: Option<HeightRange>,
) -> Result<Raster, InputError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "asc" => raster::parse_esri_ascii(path, &read_text(path)?),
        "tif" | "tiff" => raster::parse_geotiff(path, &read_bytes(path)?, cell_m, range),
        "png" => {
            let range = range.ok_or_else(|| need_range(path))?;
            raster::parse_png(path, &read_bytes(path)?, cell_m, range)
        }
        "pgm" => {
            let range = range.ok_or_else(|| need_range(path))?;
            super::pgm::parse_pgm(path, &read_bytes(path)?, cell_m, range)
        }
        _ => Err(InputError::format(
            path,
            format!(
                "unknown heightmap extension `.{ext}`: expected .asc, .tif, .tiff, .png or .pgm"
            ),
        )),
    }
}

fn need_range(path: &Path) -> InputError {
    InputError::field(
        path,
        "height.range",
        "an image heightmap needs `range = { min_m, max_m }`",
    )
}
