//! What a DEM's header may say, checked in the types the grid keeps: its dimensions against
//! the terrain budget, its cell size as the f32 the grid holds, its corners finite and within
//! any planet's coordinates, and when its coordinates are too large for f32 world metres.

use std::path::Path;

use crate::io::InputError;

/// A DEM of `nx` x `ny` samples within four times the terrain budget, checked before decoding.
pub(super) fn check_size(path: &Path, nx: usize, ny: usize) -> Result<(), InputError> {
    // A DEM may be read at up to four times the terrain budget (its samples, 4 bytes each,
    // before it is resampled to the manifest's cell size); checked before decoding.
    const MAX_CELLS: usize = 4 * super::grid::MAX_CELLS;
    if nx == 0 || ny == 0 || nx.saturating_mul(ny) > MAX_CELLS {
        return Err(InputError::format(
            path,
            format!("dimensions {nx} x {ny}: expected both positive and at most {MAX_CELLS} cells"),
        ));
    }
    Ok(())
}

/// Coordinates of an ESRI grid's corner beyond this many metres from the origin are made
/// local (f32 resolves a millimetre up to about 8 km, a centimetre to 130 km).
pub const LOCAL_FROM_M: f64 = 10_000.0;

/// The largest coordinate a DEM header may give, in its units (a projected CRS's metres reach
/// about 2e7; beyond 1e9 nothing on Earth or Mars is meant).
pub(super) const MAX_COORD: f64 = 1e9;

/// The largest side of a map, m (the Earth's circumference is 4e7).
const MAX_EXTENT_M: f64 = 1e8;

/// The smallest cell a DEM may have, m (a millimetre; below it a cell size is a unit mistake).
const MIN_CELL_M: f64 = 1e-3;

/// A cell size read as f64 (`field` of the file) as the f32 the grid keeps: at least
/// [`MIN_CELL_M`] and finite after the cast (1e-40 is a denormal and 1e39 infinite in f32),
/// with `n` cells of it within [`MAX_EXTENT_M`].
pub(super) fn cell_f32(path: &Path, field: &str, cell: f64, n: usize) -> Result<f32, InputError> {
    let c = cell as f32;
    if !(c.is_finite() && c as f64 >= MIN_CELL_M && c as f64 * n as f64 <= MAX_EXTENT_M) {
        return Err(InputError::field(
            path,
            field,
            format!(
                "a cell size of at least {MIN_CELL_M} m that is finite in 32-bit floats, \
                 with {n} cells of it within {MAX_EXTENT_M:e} m, got {cell} m"
            ),
        ));
    }
    Ok(c)
}
