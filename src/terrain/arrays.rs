//! A terrain from arrays its caller already holds (the Python module's `Terrain.from_arrays`,
//! a NumPy heightmap read with rasterio or made in a notebook), checked as a DEM file's header
//! and samples are: its size against the terrain budget, its cell as the f32 the grid keeps,
//! its heights finite or NaN (nodata, an obstacle), every soil index naming a class.

use std::path::Path;

use super::dem_limits::cell_f32;
use super::{Grid, InputError, SoilLibrary, Terrain, TriageThresholds};

/// Where each cell's soil comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum SoilLayout {
    /// Every cell on this class of the library.
    Uniform(String),
    /// `index[j * nx + i]` is the position in `classes` (class names of the library) of cell
    /// `(i, j)`'s soil.
    Classes {
        /// One index per cell, row-major, row 0 the southern.
        index: Vec<u8>,
        /// The classes the indices name.
        classes: Vec<String>,
    },
}

/// The arrays of a terrain, row-major with row `j = 0` the southern (lowest-y) one, as
/// [`Grid`] keeps them (a north-up raster is flipped first).
#[derive(Clone, Debug)]
pub struct TerrainArrays {
    /// The terrain's name.
    pub name: String,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Edge of a square cell, m.
    pub cell_m: f64,
    /// World position of the south-west corner of cell (0, 0), m.
    pub origin_w: [f64; 2],
    /// Heights, m (NaN: nodata, not traversable).
    pub heights: Vec<f32>,
    /// The soil of each cell.
    pub soil: SoilLayout,
    /// Cells that are not traversable (besides nodata), when given.
    pub obstacles: Option<Vec<bool>>,
    /// Triage thresholds (`limits`, the rover's, as for a DEM file, when `None`).
    pub triage: Option<TriageThresholds>,
}

/// The largest origin coordinate, m: beyond it world metres in f32 lose the centimetre (make
/// the coordinates local first, as the DEM loaders do).
const MAX_ORIGIN_M: f64 = super::dem_limits::LOCAL_FROM_M * 13.0;

impl Terrain {
    /// The terrain these arrays describe, soils from `lib`; `source` names the caller in
    /// errors (as a file's path would), each of which names the field and what was expected.
    pub fn from_arrays(
        a: TerrainArrays,
        lib: &SoilLibrary,
        source: &str,
    ) -> Result<Self, InputError> {
        let path = Path::new(source);
        let bad = |field: &str, expected: String| Err(InputError::field(path, field, expected));
        if a.nx < 2 || a.ny < 2 {
            return bad(
                "heights",
                format!("at least 2 x 2 cells, got {} x {}", a.nx, a.ny),
            );
        }
        if a.nx.saturating_mul(a.ny) > super::grid::MAX_CELLS {
            return bad(
                "heights",
                format!(
                    "at most {} cells, got {} x {}",
                    super::grid::MAX_CELLS,
                    a.nx,
                    a.ny
                ),
            );
        }
        let n = a.nx * a.ny;
        if a.heights.len() != n {
            return bad(
                "heights",
                format!(
                    "{n} samples for {} x {} cells, got {}",
                    a.nx,
                    a.ny,
                    a.heights.len()
                ),
            );
        }
        if let Some(k) = a.heights.iter().position(|h| h.is_infinite()) {
            return bad(
                "heights",
                format!(
                    "finite heights or NaN (nodata), got {} at cell ({}, {})",
                    a.heights[k],
                    k % a.nx,
                    k / a.nx
                ),
            );
        }
        let cell_m = cell_f32(path, "cell_m", a.cell_m, a.nx.max(a.ny))?;
        if !a
            .origin_w
            .iter()
            .all(|o| o.is_finite() && o.abs() <= MAX_ORIGIN_M)
        {
            return bad(
                "origin",
                format!(
                    "finite coordinates within {MAX_ORIGIN_M} m of 0 (local metres), got {:?}",
                    a.origin_w
                ),
            );
        }
        let origin_w = a.origin_w.map(|o| o as f32);
        let height = Grid {
            nx: a.nx,
            ny: a.ny,
            cell_m,
            origin_w,
            data: a.heights,
        };
        let known = || lib.names().join(", ");
        let (index, classes) = match a.soil {
            SoilLayout::Uniform(name) => (vec![0u8; n], vec![name]),
            SoilLayout::Classes { index, classes } => (index, classes),
        };
        if index.len() != n {
            return bad(
                "soil",
                format!(
                    "{n} indices for {} x {} cells, got {}",
                    a.nx,
                    a.ny,
                    index.len()
                ),
            );
        }
        if classes.is_empty() || classes.len() > 256 {
            return bad(
                "soil_classes",
                format!("1 to 256 classes, got {}", classes.len()),
            );
        }
        let mut soils = Vec::with_capacity(classes.len());
        for (k, name) in classes.iter().enumerate() {
            match lib.get(name) {
                Some(s) => soils.push(s.clone()),
                None => {
                    return bad(
                        &format!("soil_classes[{k}]"),
                        format!("a soil class ({}), got `{name}`", known()),
                    );
                }
            }
        }
        if let Some(k) = index.iter().position(|&c| c as usize >= soils.len()) {
            return bad(
                "soil",
                format!(
                    "indices below {} (the classes given), got {} at cell ({}, {})",
                    soils.len(),
                    index[k],
                    k % a.nx,
                    k / a.nx
                ),
            );
        }
        let soil = Grid {
            data: index,
            ..Grid::like(&height, 0u8)
        };
        let mut obstacle = Grid::like(&height, false);
        if let Some(o) = &a.obstacles {
            if o.len() != n {
                return bad(
                    "obstacles",
                    format!("{n} flags for {} x {} cells, got {}", a.nx, a.ny, o.len()),
                );
            }
            obstacle.data.copy_from_slice(o);
        }
        for (o, h) in obstacle.data.iter_mut().zip(&height.data) {
            *o |= !h.is_finite();
        }
        Ok(Self {
            name: a.name,
            height,
            soil,
            soils,
            obstacle,
            paths: Vec::new(),
            source: None,
            triage: a.triage.unwrap_or(TriageThresholds::Limits),
            georef: None,
            vertical_step_m: None,
            roughness: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arrays(nx: usize, ny: usize) -> TerrainArrays {
        TerrainArrays {
            name: "t".into(),
            nx,
            ny,
            cell_m: 0.1,
            origin_w: [0.0, 0.0],
            heights: (0..nx * ny).map(|k| (k % nx) as f32 * 0.01).collect(),
            soil: SoilLayout::Uniform("dry-sand".into()),
            obstacles: None,
            triage: None,
        }
    }

    #[test]
    fn arrays_become_the_grid_a_manifest_would_make() {
        let lib = SoilLibrary::builtin();
        let mut a = arrays(4, 3);
        a.heights[5] = f32::NAN;
        a.obstacles = Some((0..12).map(|k| k == 0).collect());
        let t = Terrain::from_arrays(a, &lib, "test").unwrap();
        assert_eq!((t.height.nx, t.height.ny, t.height.cell_m), (4, 3, 0.1));
        // Cell (1, 1) is index 5: nodata is an obstacle, as a DEM's is; cell 0 was flagged.
        assert!(t.obstacle.data[0] && t.obstacle.data[5]);
        assert_eq!(t.obstacle.data.iter().filter(|o| **o).count(), 2);
        assert_eq!(t.soils[0].name, "dry-sand");
        assert_eq!(*t.height.at(3, 2), 0.03);
    }

    #[test]
    fn each_bad_array_names_its_field() {
        let lib = SoilLibrary::builtin();
        let cases: Vec<(Box<dyn Fn(&mut TerrainArrays)>, &str)> = vec![
            (
                Box::new(|a| a.heights.pop().map(drop).unwrap_or(())),
                "`heights`",
            ),
            (
                Box::new(|a| a.heights[2] = f32::INFINITY),
                "inf at cell (2, 0)",
            ),
            (Box::new(|a| a.cell_m = 1e-40), "`cell_m`"),
            (Box::new(|a| a.origin_w = [5e5, 4.5e6]), "`origin`"),
            (
                Box::new(|a| a.soil = SoilLayout::Uniform("mud".into())),
                "got `mud`",
            ),
            (
                Box::new(|a| {
                    a.soil = SoilLayout::Classes {
                        index: vec![1; 12],
                        classes: vec!["dry-sand".into()],
                    }
                }),
                "indices below 1",
            ),
            (
                Box::new(|a| a.obstacles = Some(vec![false; 3])),
                "`obstacles`",
            ),
        ];
        for (mutate, says) in cases {
            let mut a = arrays(4, 3);
            mutate(&mut a);
            let e = Terrain::from_arrays(a, &lib, "Terrain.from_arrays").unwrap_err();
            let e = e.to_string();
            assert!(e.starts_with("Terrain.from_arrays: "), "{e}");
            assert!(e.contains(says), "{e} should say {says}");
        }
        let e = Terrain::from_arrays(arrays(1, 5), &lib, "x").unwrap_err();
        assert!(e.to_string().contains("at least 2 x 2"), "{e}");
    }
}
