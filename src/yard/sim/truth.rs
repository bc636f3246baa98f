//! Truth worlds: the ground the simulated robot drives, which is not the map the planner
//! reads. A truth-world file names the map it differs from and says how:
//!
//! ```toml
//! terrain = "mars-yard"          # a shipped terrain's name, or a manifest/DEM path relative
//!                                # to this file, opened as every command opens a terrain
//! says = "the boards are sanded over: wood drives as beach sand"
//! seed = 7                       # every random part (scatter, height error) follows it
//!
//! [[swap]]                       # one soil replaced by another everywhere
//! from = "wood-board"
//! to = "beach-sand"
//!
//! [[patch]]                      # a region given another soil: a circle (`centre_m` and
//! to = "dry-sand"                # `radius_m`) and/or a rectangle `rect_m = [x0, y0, x1, y1]`
//! centre_m = [3.0, 1.5]          # (their union); with `from`, only the cells of that class
//! radius_m = 0.4                 # inside the region change
//!
//! [scatter]                      # seeded scatter of every class's parameters
//! width = 2.0                    # 1.0: the width of `--soil-samples`' distribution
//! variants = 16                  # per class (default 16; classes x variants <= 255)
//! scale_m = 0.1                  # the side of the square patches that share a variant
//!                                # (default: one map cell)
//!
//! [height]                       # seeded height error, smooth
//! sigma_m = 0.01                 # its RMS over the map: below the map's cell size
//! correlation_m = 0.2            # its lattice spacing (default 5 cells)
//! ```
//!
//! The world is built in that order: swaps, then patches in the file's order (a patch's `from`
//! reads the soil after the swaps and earlier patches), then the scatter over the classes that
//! are left, then the height error. The planner never reads this file; only the simulated
//! robot (`hfta sim-robot --truth`, `hfta validate --truth`) does.
//!
//! Scatter: each class used by the world becomes `variants` classes, named `CLASS#k`, whose
//! k_c and k_phi are multiplied by `exp(SIGMA_MODULI * width * z)`, cohesion by
//! `exp(SIGMA_COHESION * width * z)`, K by `exp(SIGMA_K * width * z)` and tan(phi) by
//! `1 + SIGMA_TAN_PHI * width * z` (clamped to [0.5, 1.5]), with the sigmas of
//! [`crate::rollout::soil_sample`] and an independent `z` per parameter and variant. The
//! `variants` draws of each parameter are standardised (mean 0, standard deviation 1) before
//! scaling, so a class's variants have exactly the requested spread about its nominal
//! (geometric) mean. Each patch of `scale_m` gets a variant by a seeded hash of its indices.
//!
//! Height error: smooth value noise, standard normal values on a square lattice of
//! `correlation_m` spacing interpolated bilinearly at every cell centre, then shifted to mean 0
//! and scaled to an RMS of exactly `sigma_m` over the map's finite cells; nodata stays nodata.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::io::InputError;
use crate::terrain::open::TerrainSource;
use crate::terrain::{Grid, SoilLibrary, SoilParams, Terrain};

use super::soil_scatter::{Scatter, scatter};
use crate::terrain::height_error::{HeightError, add_height_error};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TruthFile {
    terrain: String,
    says: String,
    seed: u64,
    #[serde(default)]
    swap: Vec<SwapRow>,
    #[serde(default)]
    patch: Vec<PatchRow>,
    scatter: Option<ScatterRow>,
    height: Option<HeightRow>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SwapRow {
    from: String,
    to: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PatchRow {
    to: String,
    from: Option<String>,
    centre_m: Option<[f32; 2]>,
    radius_m: Option<f32>,
    rect_m: Option<[f32; 4]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScatterRow {
    width: f32,
    variants: Option<usize>,
    scale_m: Option<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HeightRow {
    sigma_m: f32,
    correlation_m: Option<f32>,
}

/// One soil replaced by another everywhere.
#[derive(Clone, Debug, PartialEq)]
pub struct Swap {
    /// The class on the map.
    pub from: String,
    /// The class it drives as.
    pub to: String,
}

/// A region of the world: the union of a disc and a rectangle (either may be absent, not both).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Disc: centre (m) and radius (m).
    pub circle_m: Option<([f32; 2], f32)>,
    /// Rectangle `[x0, y0, x1, y1]`, m.
    pub rect_m: Option<[f32; 4]>,
}

impl Region {
    /// Whether the point `p` (m) is inside.
    pub fn contains(&self, p: [f32; 2]) -> bool {
        let in_disc = self
            .circle_m
            .is_some_and(|(c, r)| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) <= r * r);
        let in_rect = self
            .rect_m
            .is_some_and(|r| p[0] >= r[0] && p[0] <= r[2] && p[1] >= r[1] && p[1] <= r[3]);
        in_disc || in_rect
    }
}

/// A region given another soil.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// Where.
    pub region: Region,
    /// Only the cells of this class change (`None`: every cell inside).
    pub from: Option<String>,
    /// The class the cells drive as.
    pub to: String,
}

/// A checked truth-world file.
#[derive(Clone, Debug)]
pub struct TruthWorld {
    /// The file.
    pub path: PathBuf,
    /// The map it differs from, as opened (`terrain`, resolved against the file's folder).
    pub terrain: String,
    /// One line: what differs from the map.
    pub says: String,
    /// Seed of the scatter and the height error.
    pub seed: u64,
    /// Swaps, in the file's order.
    pub swaps: Vec<Swap>,
    /// Patches, in the file's order.
    pub patches: Vec<Patch>,
    /// Scatter of the soil parameters.
    pub scatter: Option<Scatter>,
    /// Height error.
    pub height: Option<HeightError>,
    /// The map's name, size and cell, as checked.
    map_shape: (String, usize, usize, f32),
}

/// A terrain spec of a truth file: a name stays a name, a path is taken from the file's folder.
fn resolve_spec(file: &Path, spec: &str) -> String {
    let looks_like_path = spec.contains('/')
        || [".toml", ".tif", ".tiff", ".asc"]
            .iter()
            .any(|e| spec.to_ascii_lowercase().ends_with(e));
    match (looks_like_path, file.parent()) {
        (true, Some(dir)) if !Path::new(spec).is_absolute() => {
            dir.join(spec).to_string_lossy().into_owned()
        }
        _ => spec.to_string(),
    }
}

impl TruthWorld {
    /// Read and check a truth-world file: every field in range, every soil class known, the
    /// map it names opened (so the height error is held below its cell size and every region
    /// and class is checked against it). Errors name the file, the field, the value and what
    /// was expected.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, InputError> {
        let path = path.as_ref();
        let text = crate::io::read_text(path)?;
        Self::parse(path, &text)
    }

    /// [`Self::load`] from text; `path` names the file in errors and anchors relative paths.
    pub fn parse(path: &Path, text: &str) -> Result<Self, InputError> {
        let f: TruthFile = crate::io::parse_toml(path, text)?;
        let field = |name: String, expected: String| InputError::field(path, name, expected);
        if f.says.trim().is_empty() || f.says.contains('\n') {
            return Err(field("says".into(), "one non-empty line".into()));
        }
        let terrain = resolve_spec(path, &f.terrain);
        let map = TerrainSource::named(&terrain).open(None).map_err(|e| {
            field(
                "terrain".into(),
                format!("a terrain that opens, got `{}`: {e}", f.terrain),
            )
        })?;
        let map = map.terrain;
        let lib = SoilLibrary::builtin();
        let known = |name: &str, at: String| -> Result<String, InputError> {
            let on_map = map.soils.iter().any(|s| s.name == name);
            if on_map || lib.get(name).is_some() {
                Ok(name.to_string())
            } else {
                Err(field(
                    at,
                    format!(
                        "a known soil class ({}), got `{name}`",
                        lib.names().join(", ")
                    ),
                ))
            }
        };
        let mut swaps = Vec::new();
        for (k, s) in f.swap.iter().enumerate() {
            swaps.push(Swap {
                from: known(&s.from, format!("swap[{k}].from"))?,
                to: known(&s.to, format!("swap[{k}].to"))?,
            });
        }
        let mut patches = Vec::new();
        for (k, p) in f.patch.iter().enumerate() {
            let at = |f: &str| format!("patch[{k}].{f}");
            let circle_m = match (p.centre_m, p.radius_m) {
                (None, None) => None,
                (Some(c), Some(r))
                    if c.iter().all(|v| v.is_finite()) && r > 0.0 && r.is_finite() =>
                {
                    Some((c, r))
                }
                (Some(_), Some(r)) => {
                    return Err(field(
                        at("radius_m"),
                        format!("a finite centre and a positive radius, got {r}"),
                    ));
                }
                (c, _) => {
                    let (name, other) = if c.is_some() {
                        ("radius_m", "centre_m")
                    } else {
                        ("centre_m", "radius_m")
                    };
                    return Err(field(at(name), format!("a value beside `{other}`")));
                }
            };
            if let Some(r) = p.rect_m
                && !(r.iter().all(|v| v.is_finite()) && r[0] <= r[2] && r[1] <= r[3])
            {
                return Err(field(
                    at("rect_m"),
                    format!("finite [x0, y0, x1, y1] with x0 <= x1 and y0 <= y1, got {r:?}"),
                ));
            }
            let region = Region {
                circle_m,
                rect_m: p.rect_m,
            };
            if circle_m.is_none() && p.rect_m.is_none() {
                return Err(field(
                    at("rect_m"),
                    "a region: `centre_m` and `radius_m`, and/or `rect_m`".into(),
                ));
            }
            let covered = (0..map.soil.ny)
                .any(|j| (0..map.soil.nx).any(|i| region.contains(map.soil.center_w(i, j))));
            if !covered {
                return Err(field(
                    at("rect_m"),
                    format!(
                        "a region covering at least one cell of `{}` (extent {:?} m)",
                        map.name,
                        map.soil.extent_w()
                    ),
                ));
            }
            patches.push(Patch {
                region,
                from: p
                    .from
                    .as_deref()
                    .map(|s| known(s, at("from")))
                    .transpose()?,
                to: known(&p.to, at("to"))?,
            });
        }
        let scatter = match &f.scatter {
            None => None,
            Some(s) => Some(Scatter::checked(
                path,
                s.width,
                s.variants,
                s.scale_m,
                map.soil.cell_m,
            )?),
        };
        let cell_m = map.height.cell_m;
        let height = match &f.height {
            None => None,
            Some(h) => {
                if !(h.sigma_m.is_finite() && h.sigma_m > 0.0 && h.sigma_m < cell_m) {
                    return Err(field(
                        "height.sigma_m".into(),
                        format!(
                            "a positive error below the map's cell of {cell_m} m, got {}",
                            h.sigma_m
                        ),
                    ));
                }
                let correlation_m = h.correlation_m.unwrap_or(5.0 * cell_m);
                if !(correlation_m.is_finite() && correlation_m >= cell_m) {
                    return Err(field(
                        "height.correlation_m".into(),
                        format!("at least the map's cell of {cell_m} m, got {correlation_m}"),
                    ));
                }
                Some(HeightError {
                    sigma_m: h.sigma_m,
                    correlation_m,
                })
            }
        };
        let world = Self {
            path: path.to_path_buf(),
            terrain,
            says: f.says.trim().to_string(),
            seed: f.seed,
            swaps,
            patches,
            scatter,
            height,
            map_shape: (map.name.clone(), map.soil.nx, map.soil.ny, cell_m),
        };
        // What only building it shows (a class not on the map, too many classes).
        world.world(&map)?;
        Ok(world)
    }

    /// Open the map this file names, as every command opens a terrain.
    pub fn open_map(&self) -> Result<Terrain, crate::terrain::open::OpenError> {
        Ok(TerrainSource::named(&self.terrain).open(None)?.terrain)
    }

    /// The simulator's terrain: `map` (the one this file names) with the swaps, patches,
    /// scatter and height error applied; the same every time for one seed. Its name, paths,
    /// obstacles and triage are the map's.
    pub fn world(&self, map: &Terrain) -> Result<Terrain, InputError> {
        let (name, nx, ny, cell) = &self.map_shape;
        if (&map.name, map.soil.nx, map.soil.ny, map.height.cell_m) != (name, *nx, *ny, *cell) {
            return Err(InputError::field(
                &self.path,
                "terrain",
                format!(
                    "the map it was checked against (`{name}`, {nx} x {ny} cells of {cell} m), \
                     got `{}` ({} x {} of {} m)",
                    map.name, map.soil.nx, map.soil.ny, map.height.cell_m
                ),
            ));
        }
        let mut w = map.clone();
        let mut classes = SoilTable::new(map);
        for (k, s) in self.swaps.iter().enumerate() {
            let from = classes.on_map(&self.path, &format!("swap[{k}].from"), &s.from)?;
            let to = classes.index(&self.path, &format!("swap[{k}].to"), &s.to)?;
            for c in &mut classes.cells.data {
                if *c == from {
                    *c = to;
                }
            }
        }
        for (k, p) in self.patches.iter().enumerate() {
            let from = match &p.from {
                Some(f) => Some(classes.on_map(&self.path, &format!("patch[{k}].from"), f)?),
                None => None,
            };
            let to = classes.index(&self.path, &format!("patch[{k}].to"), &p.to)?;
            let g = &mut classes.cells;
            for j in 0..g.ny {
                for i in 0..g.nx {
                    let c = *g.at(i, j);
                    if from.is_none_or(|f| f == c) && p.region.contains(g.center_w(i, j)) {
                        *g.at_mut(i, j) = to;
                    }
                }
            }
        }
        let (mut cells, mut soils) = classes.compacted(&self.path)?;
        if let Some(s) = &self.scatter {
            (cells, soils) = scatter(&self.path, s, self.seed, &cells, &soils)?;
        }
        w.soil = cells;
        w.soils = soils;
        if let Some(h) = &self.height {
            add_height_error(&mut w.height, h, self.seed);
        }
        Ok(w)
    }
}

/// The soil grid being edited and the classes it indexes (the map's, then the ones added).
struct SoilTable {
    cells: Grid<u16>,
    soils: Vec<SoilParams>,
}

impl SoilTable {
    fn new(map: &Terrain) -> Self {
        Self {
            cells: Grid {
                nx: map.soil.nx,
                ny: map.soil.ny,
                cell_m: map.soil.cell_m,
                origin_w: map.soil.origin_w,
                data: map.soil.data.iter().map(|&c| c as u16).collect(),
            },
            soils: map.soils.clone(),
        }
    }

    /// The index of class `name` that some cell now has; an error naming `field` when none has.
    fn on_map(&self, path: &Path, field: &str, name: &str) -> Result<u16, InputError> {
        let used: Vec<&str> = self
            .used()
            .into_iter()
            .map(|k| self.soils[k as usize].name.as_str())
            .collect();
        let k = self.soils.iter().position(|s| s.name == name);
        match k {
            Some(k) if used.contains(&name) => Ok(k as u16),
            _ => Err(InputError::field(
                path,
                field,
                format!(
                    "a class on the map at this point ({}), got `{name}`",
                    used.join(", ")
                ),
            )),
        }
    }

    /// The index of class `name`, added from the built-in library if new.
    fn index(&mut self, path: &Path, field: &str, name: &str) -> Result<u16, InputError> {
        if let Some(k) = self.soils.iter().position(|s| s.name == name) {
            return Ok(k as u16);
        }
        let lib = SoilLibrary::builtin();
        let s = lib.require(path, field, name)?;
        self.soils.push(s.clone());
        Ok((self.soils.len() - 1) as u16)
    }

    /// Class indices some cell has, ascending.
    fn used(&self) -> Vec<u16> {
        let mut seen = vec![false; self.soils.len()];
        for &c in &self.cells.data {
            seen[c as usize] = true;
        }
        (0..self.soils.len() as u16)
            .filter(|&k| seen[k as usize])
            .collect()
    }

    /// The grid as `u8` over only the classes some cell has (in their table order); an error
    /// when more than 255 are left.
    fn compacted(&self, path: &Path) -> Result<(Grid<u8>, Vec<SoilParams>), InputError> {
        let used = self.used();
        if used.len() > 255 {
            return Err(InputError::field(
                path,
                "patch",
                format!("at most 255 soil classes in the world, got {}", used.len()),
            ));
        }
        let mut new_index = vec![0u8; self.soils.len()];
        for (n, &k) in used.iter().enumerate() {
            new_index[k as usize] = n as u8;
        }
        let cells = Grid {
            nx: self.cells.nx,
            ny: self.cells.ny,
            cell_m: self.cells.cell_m,
            origin_w: self.cells.origin_w,
            data: self
                .cells
                .data
                .iter()
                .map(|&c| new_index[c as usize])
                .collect(),
        };
        let soils = used
            .iter()
            .map(|&k| self.soils[k as usize].clone())
            .collect();
        Ok((cells, soils))
    }
}
