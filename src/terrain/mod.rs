//! Terrains: a heightmap, a soil class per cell and obstacles, described by a manifest
//! `terrains/NAME.toml`, plus the goodness and triage maps derived from them.
//!
//! ```toml
//! name = "hemisphere"
//! cell_m = 0.1
//! paths = "hemisphere.paths.json"   # optional named paths (relative to the manifest)
//! [height.hemisphere]               # a generator (flat, plane, hemisphere, bumps, rough,
//!                                   # mars-yard) or `[height.file]`
//! size_m = [40.0, 30.0]
//! center_m = [20.0, 15.0]
//! radius_m = 12.0
//! height_m = 2.0
//! [soil]
//! default = "roams-sand"
//! regions = [{ class = "wood-board", rect_m = [1.0, 1.0, 3.0, 2.0] }]
//! ```

pub mod generate;
pub mod grid;
pub mod maps;
pub mod raster;
pub mod soil;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use crate::io::InputError;
pub use grid::Grid;
pub use raster::HeightRange;
pub use soil::{SoilLibrary, SoilParams};

use crate::path::{NamedPath, PathsFile};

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
}

impl HeightFile {
    /// Read the file's heights (checked: its size before decoding, the numbers of the
    /// manifest's table), scaled and resampled to `cell_m`; `manifest` names the table's
    /// file in errors.
    fn load(&self, manifest: &Path, dir: &Path, cell_m: f32) -> Result<Grid<f32>, InputError> {
        let (path, c) = (manifest, cell_m);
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
        let mut r = raster::load(&file, self.file_cell_m.unwrap_or(c), self.range)?;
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
        if (r.heights.cell_m - c).abs() > 1e-6 * c {
            r.heights.resampled(c).map_err(|e| {
                InputError::field(
                    path,
                    "cell_m",
                    format!("{e} (resampling {})", file.display()),
                )
            })
        } else {
            Ok(r.heights)
        }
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

/// A parsed manifest.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Terrain name.
    pub name: String,
    /// One line on what it is for.
    #[serde(default)]
    pub description: String,
    /// Cell size of the terrain, metres.
    pub cell_m: f32,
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
    /// Triage thresholds for this terrain (`pct:20,80` or `abs:0.3,0.7`); the thesis's
    /// percentiles by default. Near-flat terrains want absolute ones: percentiles would mark
    /// a fifth of a sand ripple not traversable.
    pub triage: Option<String>,
}

/// A loaded terrain.
#[derive(Clone, Debug)]
pub struct Terrain {
    /// Name from the manifest.
    pub name: String,
    /// Heights, metres (NaN = nodata).
    pub height: Grid<f32>,
    /// Index into `soils` per cell.
    pub soil: Grid<u8>,
    /// Soil classes used by this terrain.
    pub soils: Vec<SoilParams>,
    /// Not-traversable cells (obstacles and nodata).
    pub obstacle: Grid<bool>,
    /// Named paths shipped with the terrain.
    pub paths: Vec<NamedPath>,
    /// The manifest file, if loaded from one.
    pub source: Option<PathBuf>,
    /// Triage thresholds the manifest asks for.
    pub triage: maps::TriageThresholds,
}

/// A boulder of the generated Mars yard: centre (m) and radius (m); an obstacle.
type Boulder = ([f32; 2], f32);

/// A generated terrain's `height.size_m` at `cell_m`: within [`grid::checked_dims`].
fn check_size(path: &Path, s: [f32; 2], cell_m: f32) -> Result<(), InputError> {
    grid::checked_dims([s[0] as f64, s[1] as f64], cell_m as f64)
        .map(|_| ())
        .map_err(|e| InputError::field(path, "height.size_m", e))
}

impl Terrain {
    /// Load a manifest. `spec` may be a path or the name of a shipped terrain (`hemisphere`
    /// finds `terrains/hemisphere.toml`).
    pub fn load(spec: &str) -> Result<Self, InputError> {
        let path = resolve(spec);
        let text = crate::io::read_text(&path)?;
        Self::from_manifest_text(&path, &text)
    }

    /// Build from manifest text; relative paths resolve against `path`'s folder.
    pub fn from_manifest_text(path: &Path, text: &str) -> Result<Self, InputError> {
        let m: Manifest = crate::io::parse_toml(path, text)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let lib = match &m.soils {
            Some(p) => SoilLibrary::load(&dir.join(p))?,
            None => SoilLibrary::builtin(),
        };
        Self::build(path, dir, &m, &lib)
    }

    fn build(path: &Path, dir: &Path, m: &Manifest, lib: &SoilLibrary) -> Result<Self, InputError> {
        let (height, boulders) = Self::build_height(path, dir, m)?;
        let (soil, soils) = Self::build_soil(path, dir, m, lib, &height)?;
        let obstacle = Self::build_obstacles(path, m, &height, &boulders)?;
        let paths = match &m.paths {
            Some(p) => PathsFile::load(&dir.join(p))?.paths,
            None => Vec::new(),
        };
        let triage = match &m.triage {
            Some(s) => s
                .parse()
                .map_err(|e: String| InputError::field(path, "triage", e))?,
            None => maps::TriageThresholds::default(),
        };
        Ok(Self {
            name: m.name.clone(),
            height,
            soil,
            soils,
            obstacle,
            paths,
            source: Some(path.to_path_buf()),
            triage,
        })
    }

    /// The height grid a manifest's `[height]` describes, and the Mars yard's boulders
    /// (centre, radius; obstacles).
    fn build_height(
        path: &Path,
        dir: &Path,
        m: &Manifest,
    ) -> Result<(Grid<f32>, Vec<Boulder>), InputError> {
        if !(m.cell_m > 0.0 && m.cell_m.is_finite()) {
            return Err(InputError::field(
                path,
                "cell_m",
                format!("a positive number, got {}", m.cell_m),
            ));
        }
        let size_ok = |s: [f32; 2]| check_size(path, s, m.cell_m);
        let c = m.cell_m;
        let mut boulders = Vec::new();
        let height = match &m.height {
            HeightSource::File(f) => f.load(path, dir, c)?,
            HeightSource::Flat { size_m } => {
                size_ok(*size_m)?;
                generate::blank(*size_m, c)
            }
            HeightSource::Plane {
                size_m,
                pitch_deg,
                roll_deg,
            } => {
                size_ok(*size_m)?;
                if pitch_deg.abs() >= 80.0 || roll_deg.abs() >= 80.0 {
                    return Err(InputError::field(
                        path,
                        "height.pitch_deg",
                        "slopes within +/-80 deg",
                    ));
                }
                generate::plane(*size_m, c, *pitch_deg, *roll_deg)
            }
            HeightSource::Hemisphere {
                size_m,
                center_m,
                radius_m,
                height_m,
            } => {
                size_ok(*size_m)?;
                if !(*radius_m > 0.0 && *height_m > 0.0 && height_m <= radius_m) {
                    return Err(InputError::field(
                        path,
                        "height.height_m",
                        "0 < height_m <= radius_m",
                    ));
                }
                generate::hemisphere(*size_m, c, *center_m, *radius_m, *height_m)
            }
            HeightSource::Bumps { size_m, bumps } => {
                size_ok(*size_m)?;
                if bumps.iter().any(|b| !(b.sigma_m > 0.0)) {
                    return Err(InputError::field(path, "height.bumps.sigma_m", "positive"));
                }
                generate::bumps(*size_m, c, bumps)
            }
            HeightSource::Rough {
                size_m,
                seed,
                amplitude_m,
                correlation_m,
            } => {
                size_ok(*size_m)?;
                if !(*correlation_m > 0.0) {
                    return Err(InputError::field(path, "height.correlation_m", "positive"));
                }
                generate::rough(*size_m, c, *seed, *amplitude_m, *correlation_m)
            }
            HeightSource::MarsYard {
                seed,
                boards_m,
                boulders_m,
            } => {
                size_ok(generate::MARS_YARD_SIZE_M)?;
                boulders = boulders_m
                    .iter()
                    .map(|b| ([b[0], b[1]], b[2]))
                    .collect::<Vec<_>>();
                generate::mars_yard(c, *seed, boards_m, &boulders)
            }
        };
        Ok((height, boulders))
    }

    /// The soil class grid (the default, then the class image, then the regions, in that
    /// order) and the classes used, in first-use order.
    fn build_soil(
        path: &Path,
        dir: &Path,
        m: &Manifest,
        lib: &SoilLibrary,
        height: &Grid<f32>,
    ) -> Result<(Grid<u8>, Vec<SoilParams>), InputError> {
        let c = m.cell_m;
        // Soil classes used, in first-use order; index 0 is the default.
        let mut soils: Vec<SoilParams> = Vec::new();
        let mut class_index = |name: &str, field: &str| -> Result<u8, InputError> {
            if let Some(k) = soils.iter().position(|s| s.name == name) {
                return Ok(k as u8);
            }
            let s = lib.get(name).ok_or_else(|| {
                InputError::field(
                    path,
                    field,
                    format!(
                        "a known soil class ({}), got `{name}`",
                        lib.names().join(", ")
                    ),
                )
            })?;
            if soils.len() == 255 {
                return Err(InputError::field(
                    path,
                    field,
                    "at most 255 soil classes per terrain",
                ));
            }
            soils.push(s.clone());
            Ok((soils.len() - 1) as u8)
        };
        let default = class_index(&m.soil.default, "soil.default")?;
        let mut soil = Grid::like(height, default);
        if let Some(img) = &m.soil.image {
            let img_path = dir.join(img);
            let classes = raster::parse_png(
                &img_path,
                &crate::io::read_bytes(&img_path)?,
                c,
                HeightRange {
                    min_m: 0.0,
                    max_m: 255.0,
                },
            )?;
            let mut lut = [None::<u8>; 256];
            for (k, name) in &m.soil.classes {
                let grey: u8 = k.parse().map_err(|_| {
                    InputError::field(
                        path,
                        format!("soil.classes.{k}"),
                        "a grey value 0..=255 as key",
                    )
                })?;
                lut[grey as usize] = Some(class_index(name, &format!("soil.classes.{k}"))?);
            }
            let g = &classes.heights;
            for j in 0..soil.ny {
                for i in 0..soil.nx {
                    // Stretch the class image over the terrain (nearest sample).
                    let si = (i * g.nx / soil.nx).min(g.nx - 1);
                    let sj = (j * g.ny / soil.ny).min(g.ny - 1);
                    let grey = g.at(si, sj).round() as usize;
                    *soil.at_mut(i, j) = lut[grey].ok_or_else(|| {
                        InputError::field(
                            &img_path,
                            "soil.classes",
                            format!("a class for grey value {grey}"),
                        )
                    })?;
                }
            }
        }
        for (k, r) in m.soil.regions.iter().enumerate() {
            let name = r.class.as_deref().ok_or_else(|| {
                InputError::field(
                    path,
                    format!("soil.regions[{k}].class"),
                    "a soil class name",
                )
            })?;
            let idx = class_index(name, &format!("soil.regions[{k}].class"))?;
            region_ok(path, &format!("soil.regions[{k}]"), r)?;
            paint(&mut soil, r, idx);
        }
        Ok((soil, soils))
    }

    /// Obstacle cells: the height grid's nodata cells, the manifest's obstacles and boulders.
    fn build_obstacles(
        path: &Path,
        m: &Manifest,
        height: &Grid<f32>,
        boulders: &[Boulder],
    ) -> Result<Grid<bool>, InputError> {
        let mut obstacle = Grid::like(height, false);
        for (o, h) in obstacle.data.iter_mut().zip(&height.data) {
            *o = !h.is_finite();
        }
        for (k, r) in m.obstacles.iter().enumerate() {
            region_ok(path, &format!("obstacles[{k}]"), r)?;
            paint(&mut obstacle, r, true);
        }
        for (c, rad) in boulders {
            let r = Region {
                rect_m: None,
                circle_m: Some([c[0], c[1], *rad]),
                class: None,
            };
            paint(&mut obstacle, &r, true);
        }
        Ok(obstacle)
    }

    /// A named shipped path.
    pub fn path(&self, name: &str) -> Option<&NamedPath> {
        self.paths.iter().find(|p| p.name == name)
    }

    /// Replace every cell's soil by `class` from `lib` (for "the same yard, on wood").
    pub fn with_uniform_soil(mut self, soil: SoilParams) -> Self {
        self.soils = vec![soil];
        self.soil.data.fill(0);
        self
    }
}

fn region_ok(path: &Path, field: &str, r: &Region) -> Result<(), InputError> {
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

fn paint<T: Copy>(g: &mut Grid<T>, r: &Region, v: T) {
    for j in 0..g.ny {
        for i in 0..g.nx {
            if r.contains(g.center_w(i, j)) {
                *g.at_mut(i, j) = v;
            }
        }
    }
}

/// Turn a terrain name into its manifest path: an existing path is used as is, else
/// `terrains/NAME.toml` under the current folder, then under the crate's own folder.
pub fn resolve(spec: &str) -> PathBuf {
    let p = PathBuf::from(spec);
    if p.exists() || spec.ends_with(".toml") {
        return p;
    }
    let local = PathBuf::from("terrains").join(format!("{spec}.toml"));
    if local.exists() {
        return local;
    }
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("terrains")
        .join(format!("{spec}.toml"));
    if shipped.exists() { shipped } else { local }
}
