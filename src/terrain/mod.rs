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

pub mod arrays;
mod dem_limits;
pub mod generate;
pub mod georef;
pub mod grid;
pub mod height_error;
pub mod load_progress;
pub mod manifest;
pub mod maps;
pub mod open;
pub mod pgm;
pub mod raster;
pub mod roughness_layer;
pub mod soil;
mod tiff_chunks;
mod triage;
pub mod window;

use std::path::{Path, PathBuf};

pub use crate::io::InputError;
pub use grid::Grid;
pub use raster::HeightRange;
pub use soil::{SoilLibrary, SoilParams};
pub use triage::TriageThresholds;

use crate::path::{NamedPath, PathsFile};
use manifest::{HeightSource, Manifest, Region, paint, region_ok};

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
    pub triage: TriageThresholds,
    /// The DEM's coordinate system, when the heightmap's GeoKeys gave one.
    pub georef: Option<georef::GeoRef>,
    /// The quantum of the DEM's heights when they are quantized (integer metres...), m: the
    /// goodness map does not count roughness and steps within it.
    pub vertical_step_m: Option<f32>,
    /// The manifest's `[roughness]` layer on this grid, if it gives one.
    pub roughness: Option<roughness_layer::RoughnessLayer>,
}

/// A boulder of the generated Mars yard: centre (m) and radius (m); an obstacle.
type Boulder = ([f32; 2], f32);

/// The manifest a bare DEM file stands for (its name the file's stem, its own cell, one soil),
/// or `None` when `path` is not a DEM.
fn dem_manifest(path: &Path) -> Option<String> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    if !matches!(ext.as_str(), "tif" | "tiff" | "asc") {
        return None;
    }
    let name = path.file_stem()?.to_string_lossy().to_string();
    let file = path.file_name()?.to_string_lossy().to_string();
    let q = |s: &str| toml::Value::String(s.to_string()).to_string();
    Some(format!(
        "name = {}
[height.file]
path = {}
[soil]
default = \"roams-sand\"
",
        q(&name),
        q(&file)
    ))
}

/// A generated terrain's `height.size_m` at `cell_m`: within [`grid::checked_dims`].
fn check_size(path: &Path, s: [f32; 2], cell_m: f32) -> Result<(), InputError> {
    grid::checked_dims([s[0] as f64, s[1] as f64], cell_m as f64)
        .map(|_| ())
        .map_err(|e| InputError::field(path, "height.size_m", e))
}

/// A manifest's heights, the Mars yard's boulders, the DEM's coordinate system and the quantum
/// of its heights.
type BuiltHeight = (Grid<f32>, Vec<Boulder>, Option<georef::GeoRef>, Option<f32>);

/// `Err` naming `field` unless every value is finite.
fn finite(path: &Path, field: &str, v: &[f32]) -> Result<(), InputError> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(InputError::field(
            path,
            field,
            format!("finite numbers, got {x}"),
        )),
        None => Ok(()),
    }
}

impl Terrain {
    /// Load a manifest. `spec` may be a path or the name of a shipped terrain (`hemisphere`
    /// finds `terrains/hemisphere.toml`), or a GeoTIFF / ESRI ASCII DEM (`.tif`, `.tiff`,
    /// `.asc`), which loads as a manifest of that file alone: its own cell, soil `roams-sand`.
    ///
    /// A name is looked up by [`resolve`]: `terrains/NAME.toml` under the current folder, then
    /// under the crate's own. What comes back has every grid (height, soil, obstacles) of the
    /// manifest's size at its cell, the manifest's named paths and its triage thresholds
    /// (when it names none: pct:20,80 for a generated terrain, `limits` for a
    /// `[height.file]` DEM). A file that is missing or does not parse is an
    /// [`InputError`] naming the file.
    ///
    /// ```
    /// use hfta::terrain::{Terrain, TriageThresholds};
    ///
    /// // 44 x 36 m at 0.1 m cells, a 2 m cap in the middle, the thesis's four paths.
    /// let t = Terrain::load("hemisphere").unwrap();
    /// assert_eq!(t.name, "hemisphere");
    /// assert_eq!((t.height.nx, t.height.ny, t.height.cell_m), (440, 360, 0.1));
    /// assert_eq!((t.soil.nx, t.obstacle.ny), (440, 360));
    /// assert!(t.source.unwrap().ends_with("terrains/hemisphere.toml"));
    /// assert_eq!(t.triage, TriageThresholds::default());
    /// assert_eq!(t.paths.len(), 4);
    /// let peak = t.height.data.iter().cloned().fold(f32::MIN, f32::max);
    /// assert!((peak - 2.0).abs() < 0.01, "{peak}");
    ///
    /// // A name that is no terrain: an error that says which file it looked for.
    /// let e = Terrain::load("no-such-terrain").unwrap_err();
    /// assert!(e.to_string().contains("no-such-terrain.toml"), "{e}");
    /// ```
    pub fn load(spec: &str) -> Result<Self, InputError> {
        Self::load_window(spec, None)
    }

    /// [`Self::load`], with a `[height.file]` DEM cut to `window` (as the manifest's
    /// `height.window`, which it replaces); an error for a generated terrain.
    pub fn load_window(spec: &str, window: Option<[f64; 4]>) -> Result<Self, InputError> {
        let path = resolve(spec);
        let text = match dem_manifest(&path) {
            Some(t) => t,
            None => crate::io::read_text(&path)?,
        };
        let mut m: Manifest = crate::io::parse_toml(&path, &text)?;
        if let Some(w) = window {
            match &mut m.height {
                HeightSource::File(f) => f.window = Some(w),
                _ => {
                    return Err(InputError::field(
                        &path,
                        "height.window",
                        "a `[height.file]` DEM to cut (this terrain is generated)",
                    ));
                }
            }
        }
        Self::from_manifest(&path, &m)
    }

    /// Build from manifest text; relative paths resolve against `path`'s folder.
    pub fn from_manifest_text(path: &Path, text: &str) -> Result<Self, InputError> {
        let m: Manifest = crate::io::parse_toml(path, text)?;
        Self::from_manifest(path, &m)
    }

    fn from_manifest(path: &Path, m: &Manifest) -> Result<Self, InputError> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let lib = match &m.soils {
            Some(p) => SoilLibrary::load(&dir.join(p))?,
            None => SoilLibrary::builtin(),
        };
        Self::build(path, dir, m, &lib)
    }

    fn build(path: &Path, dir: &Path, m: &Manifest, lib: &SoilLibrary) -> Result<Self, InputError> {
        let (height, boulders, georef, vertical_step_m) = Self::build_height(path, dir, m)?;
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
            // Percentiles of goodness are the thesis's split for its yards; on a DEM of real
            // ground they say nothing, the rover's limits do.
            None if matches!(m.height, HeightSource::File(_)) => TriageThresholds::Limits,
            None => TriageThresholds::default(),
        };
        if let (Some(_), HeightSource::File(f)) = (&m.roughness, &m.height)
            && f.window.is_some()
        {
            return Err(InputError::field(
                path,
                "roughness",
                "a layer stretched over the whole map, which a window would cut from the \
                 heights alone: cut the layer to the same window, or leave the window out",
            ));
        }
        let roughness = m
            .roughness
            .as_ref()
            .map(|f| roughness_layer::load(f, path, dir, &height))
            .transpose()?;
        Ok(Self {
            name: m.name.clone(),
            roughness,
            height,
            soil,
            soils,
            obstacle,
            paths,
            source: Some(path.to_path_buf()),
            triage,
            georef,
            vertical_step_m,
        })
    }

    /// The height grid a manifest's `[height]` describes, and the Mars yard's boulders
    /// (centre, radius; obstacles).
    fn build_height(path: &Path, dir: &Path, m: &Manifest) -> Result<BuiltHeight, InputError> {
        if let Some(c) = m.cell_m
            && !(c > 0.0 && c.is_finite())
        {
            return Err(InputError::field(
                path,
                "cell_m",
                format!("a positive number, got {c}"),
            ));
        }
        let mut boulders = Vec::new();
        let (mut georef, mut step) = (None, None);
        let height = match (&m.height, m.cell_m) {
            (HeightSource::File(f), c) => {
                let l = f.load(path, dir, c)?;
                (georef, step) = (l.georef, l.vertical_step_m);
                l.heights
            }
            (generated, Some(c)) => Self::generated_height(path, generated, c, &mut boulders)?,
            (_, None) => {
                return Err(InputError::field(
                    path,
                    "cell_m",
                    "a positive number of metres (a generated terrain has no cell of its own)",
                ));
            }
        };
        Ok((height, boulders, georef, step))
    }

    /// The heights of a generator (every `[height.NAME]` but `file`), its numbers checked.
    fn generated_height(
        path: &Path,
        source: &HeightSource,
        c: f32,
        boulders: &mut Vec<Boulder>,
    ) -> Result<Grid<f32>, InputError> {
        let size_ok = |s: [f32; 2]| check_size(path, s, c);
        Ok(match source {
            HeightSource::File(_) => unreachable!("file heights are read by HeightFile::load"),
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
                for (field, v) in [("pitch_deg", pitch_deg), ("roll_deg", roll_deg)] {
                    if !(v.abs() < 80.0) {
                        return Err(InputError::field(
                            path,
                            format!("height.plane.{field}"),
                            format!("a slope within +/-80 deg, got {v}"),
                        ));
                    }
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
                finite(path, "height.hemisphere.center_m", center_m)?;
                finite(path, "height.hemisphere.radius_m", &[*radius_m])?;
                if !(*radius_m > 0.0 && *height_m > 0.0 && height_m <= radius_m) {
                    return Err(InputError::field(
                        path,
                        "height.hemisphere.height_m",
                        format!("0 < height_m <= radius_m, got {height_m} and {radius_m}"),
                    ));
                }
                generate::hemisphere(*size_m, c, *center_m, *radius_m, *height_m)
            }
            HeightSource::Bumps { size_m, bumps } => {
                size_ok(*size_m)?;
                for (k, b) in bumps.iter().enumerate() {
                    let field = |f: &str| format!("height.bumps.bumps[{k}].{f}");
                    finite(path, &field("center_m"), &b.center_m)?;
                    finite(path, &field("height_m"), &[b.height_m])?;
                    if !(b.sigma_m > 0.0 && b.sigma_m.is_finite()) {
                        return Err(InputError::field(
                            path,
                            field("sigma_m"),
                            format!("a positive number, got {}", b.sigma_m),
                        ));
                    }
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
                finite(path, "height.rough.amplitude_m", &[*amplitude_m])?;
                if !(*correlation_m > 0.0 && correlation_m.is_finite()) {
                    return Err(InputError::field(
                        path,
                        "height.rough.correlation_m",
                        format!("a positive number, got {correlation_m}"),
                    ));
                }
                generate::rough(*size_m, c, *seed, *amplitude_m, *correlation_m)
            }
            HeightSource::MarsYard {
                seed,
                boards_m,
                boulders_m,
            } => {
                size_ok(generate::MARS_YARD_SIZE_M)?;
                for (k, b) in boards_m.iter().enumerate() {
                    finite(path, &format!("height.mars-yard.boards_m[{k}]"), b)?;
                }
                for (k, b) in boulders_m.iter().enumerate() {
                    let field = format!("height.mars-yard.boulders_m[{k}]");
                    finite(path, &field, b)?;
                    if !(b[2] > 0.0) {
                        return Err(InputError::field(
                            path,
                            field,
                            format!("a positive radius, got {}", b[2]),
                        ));
                    }
                }
                *boulders = boulders_m
                    .iter()
                    .map(|b| ([b[0], b[1]], b[2]))
                    .collect::<Vec<_>>();
                generate::mars_yard(c, *seed, boards_m, boulders)
            }
        })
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
        let c = height.cell_m;
        // Soil classes used, in first-use order; index 0 is the default.
        let mut soils: Vec<SoilParams> = Vec::new();
        let mut class_index = |name: &str, field: &str| -> Result<u8, InputError> {
            if let Some(k) = soils.iter().position(|s| s.name == name) {
                return Ok(k as u8);
            }
            let s = lib.require(path, field, name)?;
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
