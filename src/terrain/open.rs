//! Opening a terrain for a command: the one path every command that takes a terrain goes
//! through, so each terrain option (a DEM window, a soil override, and for the maps the
//! triage and the footprint) means the same wherever it is accepted.

use crate::io::InputError;

use super::Terrain;
use super::maps::{self, GoodnessError, GoodnessParams, Maps};
use super::soil::SoilLibrary;
use super::triage::TriageThresholds;

/// Where a terrain comes from and what is changed on loading it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TerrainSource {
    /// A shipped terrain's name, a manifest, or a DEM file (`Terrain::load`).
    pub spec: String,
    /// Cut a DEM to `X0,Y0,X1,Y1` in its own coordinates (an error for a generated terrain).
    pub window: Option<[f64; 4]>,
    /// Replace every cell's soil by this class of the built-in library.
    pub soil: Option<String>,
}

/// How the goodness and triage maps are computed on it.
#[derive(Clone, Copy, Debug, Default)]
pub struct MapOptions {
    /// Triage thresholds (`None`: the terrain's own).
    pub triage: Option<TriageThresholds>,
    /// Goodness knobs (the footprint among them).
    pub goodness: GoodnessParams,
}

/// Why a terrain could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The terrain's files.
    #[error("loading terrain `{spec}`: {source}")]
    Load {
        /// What was asked for.
        spec: String,
        /// What went wrong.
        source: InputError,
    },
    /// An unknown soil class for the override.
    #[error("--soil: unknown soil `{name}`; known: {known}")]
    Soil {
        /// The class asked for.
        name: String,
        /// The classes there are.
        known: String,
    },
    /// A goodness knob out of range.
    #[error("--footprint-m / goodness: {0}")]
    Goodness(#[from] GoodnessError),
}

/// An opened terrain and what its user should be told once about how it reads.
#[derive(Clone, Debug)]
pub struct Opened {
    /// The terrain, cut and with its soil replaced as asked.
    pub terrain: Terrain,
    /// Lines about its coordinate system and how the goodness map reads it.
    pub notes: Vec<String>,
}

impl TerrainSource {
    /// A terrain by name or path, as it is.
    pub fn named(spec: &str) -> Self {
        Self {
            spec: spec.into(),
            ..Default::default()
        }
    }

    /// Load it; `footprint_m` is the goodness map's when the command computes maps (for the
    /// notes on how the map reads the terrain).
    ///
    /// ```
    /// use hfta::terrain::open::TerrainSource;
    ///
    /// let o = TerrainSource { soil: Some("wood-board".into()), ..TerrainSource::named("mars-yard") };
    /// let t = o.open(Some(0.4)).unwrap().terrain;
    /// assert_eq!(t.soils.len(), 1); // every cell on the one soil
    ///
    /// // A window cuts DEMs only: a generated terrain says so instead of ignoring it.
    /// let cut = TerrainSource { window: Some([0.0, 0.0, 5.0, 5.0]), ..TerrainSource::named("hemisphere") };
    /// assert!(cut.open(None).unwrap_err().to_string().contains("height.window"));
    /// ```
    pub fn open(&self, footprint_m: Option<f32>) -> Result<Opened, OpenError> {
        let t =
            Terrain::load_window(&self.spec, self.window).map_err(|source| OpenError::Load {
                spec: self.spec.clone(),
                source,
            })?;
        let t = match &self.soil {
            None => t,
            Some(name) => {
                let lib = SoilLibrary::builtin();
                let s = lib.get(name).ok_or_else(|| OpenError::Soil {
                    name: name.clone(),
                    known: lib.names().join(", "),
                })?;
                t.with_uniform_soil(s.clone())
            }
        };
        let mut notes: Vec<String> = t
            .georef
            .iter()
            .map(|g| g.describe(t.height.extent_w()))
            .collect();
        notes.extend(footprint_m.map_or_else(Vec::new, |f| maps::notes(&t, f)));
        Ok(Opened { terrain: t, notes })
    }
}

impl MapOptions {
    /// The goodness and triage maps of `t` with these options.
    pub fn maps(&self, t: &Terrain) -> Result<Maps, GoodnessError> {
        maps::compute(t, &self.goodness, self.triage.unwrap_or(t.triage))
    }
}

/// How a command's points (`--start`, `--goal`) are given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Coords {
    /// Local metres of the terrain.
    #[default]
    Local,
    /// The DEM's own coordinates (easting,northing, or lon,lat for a geographic DEM).
    Crs,
}

/// A point given in a DEM's coordinate system, on a terrain that has none.
#[derive(Debug, thiserror::Error)]
#[error("terrain `{terrain}` has no coordinate system to take points in")]
pub struct NoCrs {
    /// The terrain.
    pub terrain: String,
}

impl Terrain {
    /// `p` in the terrain's local metres, from the DEM's coordinates when `coords` says so.
    pub fn local_point(&self, p: [f64; 2], coords: Coords) -> Result<[f32; 2], NoCrs> {
        match (coords, &self.georef) {
            (Coords::Local, _) => Ok([p[0] as f32, p[1] as f32]),
            (Coords::Crs, Some(g)) => Ok(g.from_crs(p)),
            (Coords::Crs, None) => Err(NoCrs {
                terrain: self.name.clone(),
            }),
        }
    }
}
