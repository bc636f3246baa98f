//! A regular, cell-centred grid in the world frame.
//!
//! Cell `(i, j)` covers `[x0 + i c, x0 + (i+1) c) x [y0 + j c, y0 + (j+1) c)` and its sample
//! stands for the cell centre. Row `j = 0` is the southern (lowest-y) row, so loaders of
//! north-up rasters (ESRI ASCII, images, GeoTIFF) flip their rows.

use serde::{Deserialize, Serialize};

/// The most cells a terrain grid may have: 2^24 (4096 x 4096). The maps, the planner and the
/// rollouts keep about 30 bytes per cell, so a terrain at the limit needs about 500 MB; every
/// loader and generator checks its size against this before it allocates.
pub const MAX_CELLS: usize = 1 << 24;

/// The cell counts `nx x ny` that cover `extent_m` (x, y, m) at `cell_m` (rounded), checked
/// in f64 before anything is allocated: finite, at least 2 x 2, at most [`MAX_CELLS`]; the
/// error says what was expected.
pub fn checked_dims(extent_m: [f64; 2], cell_m: f64) -> Result<(usize, usize), String> {
    if !(cell_m.is_finite() && cell_m > 0.0) {
        return Err(format!("a positive cell size, got {cell_m} m"));
    }
    let n = extent_m.map(|e| (e / cell_m).round());
    if !n.iter().all(|v| v.is_finite() && *v >= 2.0) || n[0] * n[1] > MAX_CELLS as f64 {
        return Err(format!(
            "a grid of 2 x 2 to {MAX_CELLS} cells, got {} x {} m at {cell_m} m cells ({} x {} cells)",
            extent_m[0], extent_m[1], n[0], n[1]
        ));
    }
    Ok((n[0] as usize, n[1] as usize))
}

/// A `nx x ny` grid of `T` with a cell size in metres and a world-frame origin (south-west
/// corner of cell `(0, 0)`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid<T> {
    /// Cells along world x.
    pub nx: usize,
    /// Cells along world y.
    pub ny: usize,
    /// Edge length of one square cell, metres.
    pub cell_m: f32,
    /// World position of the south-west corner of cell (0, 0), metres.
    pub origin_w: [f32; 2],
    /// Row-major samples, `data[j * nx + i]`.
    pub data: Vec<T>,
}

impl<T: Clone> Grid<T> {
    /// A grid filled with `value`.
    pub fn filled(nx: usize, ny: usize, cell_m: f32, origin_w: [f32; 2], value: T) -> Self {
        Self {
            nx,
            ny,
            cell_m,
            origin_w,
            data: vec![value; nx * ny],
        }
    }

    /// A grid of the same shape filled with `value`.
    pub fn like<U>(other: &Grid<U>, value: T) -> Self {
        Self::filled(other.nx, other.ny, other.cell_m, other.origin_w, value)
    }
}

impl<T> Grid<T> {
    /// Flat index of cell `(i, j)`.
    #[inline]
    pub fn idx(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }

    /// Sample of cell `(i, j)`; panics when out of range (callers check with [`Self::cell_of`]).
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> &T {
        &self.data[j * self.nx + i]
    }

    /// Mutable sample of cell `(i, j)`.
    #[inline]
    pub fn at_mut(&mut self, i: usize, j: usize) -> &mut T {
        let k = j * self.nx + i;
        &mut self.data[k]
    }

    /// World-frame centre of cell `(i, j)`, metres.
    #[inline]
    pub fn center_w(&self, i: usize, j: usize) -> [f32; 2] {
        [
            self.origin_w[0] + (i as f32 + 0.5) * self.cell_m,
            self.origin_w[1] + (j as f32 + 0.5) * self.cell_m,
        ]
    }

    /// The cell containing world point `p_w`, or `None` off the map.
    #[inline]
    pub fn cell_of(&self, p_w: [f32; 2]) -> Option<(usize, usize)> {
        let fx = (p_w[0] - self.origin_w[0]) / self.cell_m;
        let fy = (p_w[1] - self.origin_w[1]) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx as usize, fy as usize);
        (i < self.nx && j < self.ny).then_some((i, j))
    }

    /// World extent `[x_min, y_min, x_max, y_max]`, metres.
    pub fn extent_w(&self) -> [f32; 4] {
        [
            self.origin_w[0],
            self.origin_w[1],
            self.origin_w[0] + self.nx as f32 * self.cell_m,
            self.origin_w[1] + self.ny as f32 * self.cell_m,
        ]
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True for a grid without cells.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The 8-connected neighbours of cell `(i, j)` inside the grid ([`neighbours8`] of its
    /// `nx x ny`): the four edge neighbours first (+x, -x, +y, -y), then the four diagonal
    /// ones (+x+y, +x-y, -x+y, -x-y), leaving out those off the grid. `(i, j)` itself is
    /// never among them.
    ///
    /// ```
    /// use hfta::terrain::Grid;
    ///
    /// let g = Grid::filled(4, 3, 0.1, [0.0, 0.0], 0u8);
    /// // An inner cell has all eight, edge neighbours before diagonal ones.
    /// let inner: Vec<_> = g.neighbours8(1, 1).collect();
    /// assert_eq!(
    ///     inner,
    ///     [(2, 1), (0, 1), (1, 2), (1, 0), (2, 2), (2, 0), (0, 2), (0, 0)]
    /// );
    /// // A corner has three, an edge cell five: nothing off the grid.
    /// assert_eq!(g.neighbours8(0, 0).collect::<Vec<_>>(), [(1, 0), (0, 1), (1, 1)]);
    /// assert_eq!(g.neighbours8(3, 1).count(), 5);
    /// // A 1 x 1 grid's only cell has none.
    /// assert_eq!(Grid::filled(1, 1, 0.1, [0.0, 0.0], 0u8).neighbours8(0, 0).count(), 0);
    /// ```
    #[inline]
    pub fn neighbours8(&self, i: usize, j: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        neighbours8(self.nx, self.ny, i, j)
    }
}

/// The 8-connected neighbours of cell `(i, j)` of an `nx x ny` grid, in the order of
/// [`Grid::neighbours8`] (which is this over its own size); for grids kept as bare
/// dimensions and a flat vector (the planner's cost grid).
#[inline]
pub fn neighbours8(
    nx: usize,
    ny: usize,
    i: usize,
    j: usize,
) -> impl Iterator<Item = (usize, usize)> {
    const D: [(isize, isize); 8] = [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
    ];
    D.iter().filter_map(move |&(di, dj)| {
        let (ni, nj) = (i as isize + di, j as isize + dj);
        (ni >= 0 && nj >= 0 && (ni as usize) < nx && (nj as usize) < ny)
            .then_some((ni as usize, nj as usize))
    })
}

impl Grid<f32> {
    /// Bilinear interpolation between cell centres at world point `p_w`, clamped at the edges.
    /// NaN cells (nodata) propagate NaN.
    #[inline]
    pub fn bilinear(&self, p_w: [f32; 2]) -> f32 {
        let fx = ((p_w[0] - self.origin_w[0]) / self.cell_m - 0.5).clamp(0.0, (self.nx - 1) as f32);
        let fy = ((p_w[1] - self.origin_w[1]) / self.cell_m - 0.5).clamp(0.0, (self.ny - 1) as f32);
        let i0 = (fx as usize).min(self.nx.saturating_sub(2));
        let j0 = (fy as usize).min(self.ny.saturating_sub(2));
        let i1 = (i0 + 1).min(self.nx - 1);
        let j1 = (j0 + 1).min(self.ny - 1);
        let tx = fx - i0 as f32;
        let ty = fy - j0 as f32;
        let a = *self.at(i0, j0);
        let b = *self.at(i1, j0);
        let c = *self.at(i0, j1);
        let d = *self.at(i1, j1);
        let ab = a + (b - a) * tx;
        let cd = c + (d - c) * tx;
        ab + (cd - ab) * ty
    }

    /// Resample to a new cell size over the same extent (bilinear), keeping NaN where any
    /// contributing sample is NaN; an error (from [`checked_dims`]) when the result would
    /// be smaller than 2 x 2 or larger than [`MAX_CELLS`].
    pub fn resampled(&self, cell_m: f32) -> Result<Grid<f32>, String> {
        let extent = [
            self.nx as f64 * self.cell_m as f64,
            self.ny as f64 * self.cell_m as f64,
        ];
        let (nx, ny) = checked_dims(extent, cell_m as f64)?;
        let mut out = Grid::filled(nx, ny, cell_m, self.origin_w, 0.0f32);
        for j in 0..ny {
            for i in 0..nx {
                let p = out.center_w(i, j);
                *out.at_mut(i, j) = self.bilinear(p);
            }
        }
        Ok(out)
    }

    /// Finite minimum and maximum, or `None` if every sample is NaN.
    pub fn finite_range(&self) -> Option<(f32, f32)> {
        let mut it = self.data.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_of_and_center_round_trip() {
        let g = Grid::filled(10, 5, 0.5, [1.0, -2.0], 0u8);
        for j in 0..5 {
            for i in 0..10 {
                assert_eq!(g.cell_of(g.center_w(i, j)), Some((i, j)));
            }
        }
        assert_eq!(g.cell_of([0.99, 0.0]), None);
        assert_eq!(g.cell_of([6.01, 0.0]), None);
        assert_eq!(g.cell_of([f32::NAN, 0.0]), None);
    }

    #[test]
    fn bilinear_reproduces_a_plane() {
        let mut g = Grid::filled(8, 6, 0.25, [0.0, 0.0], 0.0f32);
        for j in 0..6 {
            for i in 0..8 {
                let [x, y] = g.center_w(i, j);
                *g.at_mut(i, j) = 0.3 * x - 0.7 * y + 1.0;
            }
        }
        let v = g.bilinear([1.1, 0.9]);
        assert!((v - (0.3 * 1.1 - 0.7 * 0.9 + 1.0)).abs() < 1e-5);
        let r = g.resampled(0.5).unwrap();
        assert_eq!((r.nx, r.ny), (4, 3));
    }
}
