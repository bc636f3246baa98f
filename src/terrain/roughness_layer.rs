//! `[roughness]`: an optional layer of the ground's RMS roughness at the rover's scale, from a
//! finer source than the DEM (a roughness or rock-abundance product resampled to metres RMS),
//! on its own grid and stretched over the map like the soil image. On a DEM coarser than the
//! footprint, whose cells cannot resolve roughness or steps, goodness takes the layer's value
//! for them ([`super::maps::compute`]); where it has none (nodata), they stay unknown at the
//! stated cost. Cells that resolve the footprint measure both from the heights and do not
//! use it.

use std::path::{Path, PathBuf};

use super::grid::Grid;
use super::manifest::RoughnessFile;
use crate::io::InputError;

/// A roughness layer on the terrain's grid.
#[derive(Clone, Debug)]
pub struct RoughnessLayer {
    /// RMS roughness per cell, m (NaN: unknown).
    pub rms_m: Grid<f32>,
    /// The file it came from.
    pub source: PathBuf,
}

/// Read the layer `f` names and stretch it over `like`'s grid (nearest sample, north up, as
/// the soil image); an error names the file and the first value that is not a roughness.
pub(super) fn load(
    f: &RoughnessFile,
    manifest: &Path,
    dir: &Path,
    like: &Grid<f32>,
) -> Result<RoughnessLayer, InputError> {
    let file = dir.join(&f.path);
    let r = super::manifest::read_heightmap(&file, like.cell_m, f.range).map_err(|e| {
        InputError::field(
            manifest,
            "roughness.path",
            format!("a readable raster: {e}"),
        )
    })?;
    let g = &r.heights;
    if let Some((k, v)) = g
        .data
        .iter()
        .enumerate()
        .find(|(_, v)| v.is_finite() && **v < 0.0 || v.is_infinite())
    {
        return Err(InputError::field(
            &file,
            "roughness",
            format!(
                "RMS roughness in metres, 0 or more (nodata where unknown), got {v} at \
                     column {}, row {} from the south",
                k % g.nx,
                k / g.nx
            ),
        ));
    }
    let mut rms_m = Grid::like(like, f32::NAN);
    for j in 0..rms_m.ny {
        for i in 0..rms_m.nx {
            let si = (i * g.nx / rms_m.nx).min(g.nx - 1);
            let sj = (j * g.ny / rms_m.ny).min(g.ny - 1);
            *rms_m.at_mut(i, j) = *g.at(si, sj);
        }
    }
    Ok(RoughnessLayer {
        rms_m,
        source: file,
    })
}
