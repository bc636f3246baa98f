//! Least-squares planes over square windows at a cost per cell that does not depend on the
//! window's size.
//!
//! The goodness map ([`super::maps`]) fits `z = a + b u + c v` to the heights in the
//! `(2s+1) x (2s+1)` window about every cell (`u`, `v` in cells from the centre; Livianu 2008,
//! 3.1.2.2, the plane fit of GESTALT, Goldberg et al. 2002). The normal equations need only
//! window sums: those of `1, u, v, u^2, v^2, uv` are the clipped rectangle's, in closed form;
//! those of `z, u z, v z, z^2` are box filters, separable into a pass along the rows and one down
//! the columns, each a difference of prefix sums (the summed-area table of Crow 1984, one axis at
//! a time). On a rectangle the centred `u` and `v` are orthogonal, so the fit needs no matrix
//! solve. The height range in the window (for the step term) is a separable sliding max and min
//! (van Herk 1992; Gil and Werman 1993): three comparisons per cell whatever `s` is.
//!
//! Rows are processed in bands of at least `2s` rows (each with its `s`-row halo), in parallel;
//! a window with any non-finite height has no fit.

use rayon::prelude::*;

use super::grid::Grid;

/// The plane fitted to one window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFit {
    /// Rise of the plane per cell along `i` (world x), height units.
    pub dz_di: f64,
    /// Rise of the plane per cell along `j` (world y), height units.
    pub dz_dj: f64,
    /// RMS of the residual heights, height units.
    pub rms: f64,
    /// The window's height range less the span of the plane over it, at least 0: a lower bound
    /// of the residual's peak-to-peak (`z = plane + r` gives `range z <= range plane + range r`)
    /// that equals it where the plane is level.
    pub step: f64,
}

/// `out[k] = f(k, fit)` for every cell `k` of `h` (row-major), with the plane fitted to the
/// `(2s+1) x (2s+1)` window about it (clipped at the edges; `None` where the window holds a
/// non-finite height or is one cell wide). Bands of rows run in parallel, each written straight
/// into its rows of `out` (no whole-map list of fits: on an 8000^2 DEM that was 1.5 GB).
pub fn fill_fits<T: Send>(
    h: &Grid<f32>,
    s: usize,
    out: &mut [T],
    f: impl Fn(usize, Option<PlaneFit>) -> T + Sync,
) {
    assert_eq!(out.len(), h.nx * h.ny, "one output per cell");
    if out.is_empty() {
        return;
    }
    // At least the window's reach, so its overlap stays a small share.
    let band = (2 * s).max(64).min(h.ny.max(1));
    out.par_chunks_mut(band * h.nx)
        .enumerate()
        .for_each(|(b, rows)| {
            let j0 = b * band;
            band_fits(h, s, j0, (j0 + band).min(h.ny), rows, &f);
        });
}

/// Window sums along one axis, for the centre `c` of a window clipped to `[lo, hi]`:
/// `(count, sum of u, sum of u^2)` with `u = x - c`.
fn axis_moments(lo: usize, hi: usize, c: usize) -> (f64, f64, f64) {
    let (a, b) = (lo as f64 - c as f64, hi as f64 - c as f64);
    let n = b - a + 1.0;
    // Sums of consecutive integers and of their squares, from `a` to `b`.
    let s1 = (a + b) * n / 2.0;
    let sq = |x: f64| x * (x + 1.0) * (2.0 * x + 1.0) / 6.0;
    let s2 = if a >= 0.0 {
        sq(b) - sq(a - 1.0)
    } else if b <= 0.0 {
        sq(-a) - sq(-b - 1.0)
    } else {
        sq(-a) + sq(b)
    };
    (n, s1, s2)
}

/// The window `[c - s, c + s]` clipped to `[0, n)`.
fn clip(c: usize, s: usize, n: usize) -> (usize, usize) {
    (c.saturating_sub(s), (c + s).min(n - 1))
}

/// Prefix sums down a band's rows of one quantity: `p[(r + 1) w + i] = sum of q over rows
/// 0..=r`, column by column.
struct ColumnPrefix {
    w: usize,
    p: Vec<f64>,
}

impl ColumnPrefix {
    fn new(w: usize, rows: usize) -> Self {
        Self {
            w,
            p: vec![0.0; (rows + 1) * w],
        }
    }
    /// Append row `r` (rows come in order).
    fn push(&mut self, r: usize, i: usize, q: f64) {
        self.p[(r + 1) * self.w + i] = self.p[r * self.w + i] + q;
    }
    /// Sum over rows `lo..=hi` in column `i`.
    fn sum(&self, lo: usize, hi: usize, i: usize) -> f64 {
        self.p[(hi + 1) * self.w + i] - self.p[lo * self.w + i]
    }
}

/// The fits of rows `j0..j1` into `out` (those rows), from rows `j0 - s .. j1 + s` (clipped).
fn band_fits<T>(
    h: &Grid<f32>,
    s: usize,
    j0: usize,
    j1: usize,
    out: &mut [T],
    f: &(impl Fn(usize, Option<PlaneFit>) -> T + Sync),
) {
    let (nx, ny) = (h.nx, h.ny);
    let (r0, r1) = (j0.saturating_sub(s), (j1 + s).min(ny));
    let rows = &h.data[r0 * nx..r1 * nx];
    // Heights about the band's mean, so the sums of z^2 stay small on a DEM with a large
    // relief (the fit does not depend on the reference; its rounding does).
    let finite = rows.iter().filter(|z| z.is_finite());
    let (sum, count) = finite.fold((0.0f64, 0usize), |(s, n), z| (s + *z as f64, n + 1));
    let z_ref = if count > 0 { sum / count as f64 } else { 0.0 };
    let nr = r1 - r0;
    // Row pass: window sums along i, accumulated down the columns as they come.
    let [mut cz, mut cuz, mut cvz, mut czz, mut cbad] =
        std::array::from_fn(|_| ColumnPrefix::new(nx, nr));
    // The heights about the reference, transposed (`local_t[i nr + r]`), so that the sliding
    // extremes along a row run as the column pass's do: across lanes, vectorised (one row at a
    // time they were a fifth of the map's time).
    let mut local_t = vec![0.0f32; nr * nx];
    let mut prefix = vec![[0.0f64; 4]; nx + 1];
    for r in 0..nr {
        let row = &rows[r * nx..(r + 1) * nx];
        for (i, z) in row.iter().enumerate() {
            let (zl, bad) = if z.is_finite() {
                (*z as f64 - z_ref, 0.0)
            } else {
                (0.0, 1.0)
            };
            local_t[i * nr + r] = zl as f32;
            let p = prefix[i];
            prefix[i + 1] = [p[0] + zl, p[1] + i as f64 * zl, p[2] + zl * zl, p[3] + bad];
        }
        for i in 0..nx {
            let (lo, hi) = clip(i, s, nx);
            let d = |k: usize| prefix[hi + 1][k] - prefix[lo][k];
            let sz = d(0);
            cz.push(r, i, sz);
            cuz.push(r, i, d(1) - i as f64 * sz);
            cvz.push(r, i, r as f64 * sz);
            czz.push(r, i, d(2));
            cbad.push(r, i, d(3));
        }
    }
    // Row pass of the extremes (on the transposed heights), then the column pass.
    let untransposed = |t: Vec<f32>| {
        let mut v = vec![0.0f32; nr * nx];
        for (i, col) in t.chunks_exact(nr.max(1)).enumerate() {
            for (r, x) in col.iter().enumerate() {
                v[r * nx + i] = *x;
            }
        }
        v
    };
    let row_max = untransposed(sliding(&local_t, nx, nr, s, f32::max));
    let row_min = untransposed(sliding(&local_t, nx, nr, s, f32::min));
    let col_max = sliding(&row_max, nr, nx, s, f32::max);
    let col_min = sliding(&row_min, nr, nx, s, f32::min);
    // The window's moments along i, column by column (the same for every row).
    let columns: Vec<(usize, usize, (f64, f64, f64))> = (0..nx)
        .map(|i| {
            let (lo, hi) = clip(i, s, nx);
            (lo, hi, axis_moments(lo, hi, i))
        })
        .collect();
    for j in j0..j1 {
        let (lo_j, hi_j) = clip(j, s, ny);
        let (a, b, rr) = (lo_j - r0, hi_j - r0, j - r0);
        let (nv, sv, svv) = axis_moments(lo_j, hi_j, j);
        for (i, &(lo_i, hi_i, (nu, su, suu))) in columns.iter().enumerate() {
            let fit = if cbad.sum(a, b, i) > 0.0 {
                None
            } else {
                let sz = cz.sum(a, b, i);
                let sums = WindowSums {
                    n: nu * nv,
                    su: su * nv,
                    sv: sv * nu,
                    suu: suu * nv,
                    svv: svv * nu,
                    sz,
                    suz: cuz.sum(a, b, i),
                    svz: cvz.sum(a, b, i) - rr as f64 * sz,
                    szz: czz.sum(a, b, i),
                };
                let range = (col_max[rr * nx + i] - col_min[rr * nx + i]) as f64;
                sums.fit(range, (hi_i - lo_i) as f64, (hi_j - lo_j) as f64)
            };
            out[(j - j0) * nx + i] = f(j * nx + i, fit);
        }
    }
}

/// The sums over one rectangular window (`u`, `v` about its cell; `z` about a reference).
struct WindowSums {
    n: f64,
    su: f64,
    sv: f64,
    suu: f64,
    svv: f64,
    sz: f64,
    suz: f64,
    svz: f64,
    szz: f64,
}

impl WindowSums {
    /// The least-squares plane (centred normal equations; on a rectangle the centred `u`, `v`
    /// are orthogonal) and its residual, with `range` the window's height range and `du`, `dv`
    /// its extent in cells.
    fn fit(&self, range: f64, du: f64, dv: f64) -> Option<PlaneFit> {
        let n = self.n;
        let cuu = self.suu - self.su * self.su / n;
        let cvv = self.svv - self.sv * self.sv / n;
        if n < 3.0 || cuu <= 0.0 || cvv <= 0.0 {
            return None;
        }
        let cuz = self.suz - self.su * self.sz / n;
        let cvz = self.svz - self.sv * self.sz / n;
        let czz = self.szz - self.sz * self.sz / n;
        let (b, c) = (cuz / cuu, cvz / cvv);
        let ss = (czz - b * cuz - c * cvz).max(0.0);
        Some(PlaneFit {
            dz_di: b,
            dz_dj: c,
            rms: (ss / n).sqrt(),
            step: (range - b.abs() * du - c.abs() * dv).max(0.0),
        })
    }
}

/// Sliding `op` (max or min) over positions `[p - s, p + s]` clipped to `[0, n)` of `src`, laid
/// out as `n` positions of `w` lanes (`src[p * w + lane]`), by van Herk / Gil-Werman: prefix and
/// suffix extremes within blocks of `2s + 1` positions, so any window is one block's suffix and
/// the next one's prefix (a clipped window starts a block or ends the data).
fn sliding(
    src: &[f32],
    n: usize,
    w: usize,
    s: usize,
    op: impl Fn(f32, f32) -> f32 + Copy,
) -> Vec<f32> {
    let k = 2 * s + 1;
    let mut pre = src.to_vec();
    let mut suf = src.to_vec();
    // Block by block, so no position needs a division to find its block.
    for b0 in (0..n).step_by(k) {
        let b1 = (b0 + k).min(n);
        for p in b0 + 1..b1 {
            let (done, rest) = pre.split_at_mut(p * w);
            for (x, prev) in rest[..w].iter_mut().zip(&done[(p - 1) * w..]) {
                *x = op(*x, *prev);
            }
        }
        for p in (b0..b1 - 1).rev() {
            let (head, next) = suf.split_at_mut((p + 1) * w);
            for (x, nxt) in head[p * w..].iter_mut().zip(&next[..w]) {
                *x = op(*x, *nxt);
            }
        }
    }
    let mut out = vec![0.0f32; n * w];
    // The window [a, b] of position p, and the blocks of its ends, moved along with p.
    let (mut block_a, mut a_in) = (0usize, 0usize);
    let (mut block_b, mut b_in) = (
        s.min(n.saturating_sub(1)) / k,
        s.min(n.saturating_sub(1)) % k,
    );
    for p in 0..n {
        let (a, b) = clip(p, s, n);
        let o = &mut out[p * w..(p + 1) * w];
        if block_a == block_b {
            let from = if a_in == 0 {
                &pre[b * w..]
            } else {
                &suf[a * w..]
            };
            o.copy_from_slice(&from[..w]);
        } else {
            for ((x, sa), pb) in o.iter_mut().zip(&suf[a * w..]).zip(&pre[b * w..]) {
                *x = op(*sa, *pb);
            }
        }
        // Step both ends for p + 1: a moves once p reaches s, b until it reaches n - 1.
        if p >= s {
            a_in += 1;
            if a_in == k {
                (block_a, a_in) = (block_a + 1, 0);
            }
        }
        if p + s + 1 < n {
            b_in += 1;
            if b_in == k {
                (block_b, b_in) = (block_b + 1, 0);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fit by brute force: every window cell visited, the 3x3 normal equations solved.
    fn brute(h: &Grid<f32>, s: usize, i: usize, j: usize) -> Option<PlaneFit> {
        let (li, hi) = clip(i, s, h.nx);
        let (lj, hj) = clip(j, s, h.ny);
        let mut pts = vec![];
        for jj in lj..=hj {
            for ii in li..=hi {
                let z = *h.at(ii, jj) as f64;
                if !z.is_finite() {
                    return None;
                }
                pts.push((ii as f64 - i as f64, jj as f64 - j as f64, z));
            }
        }
        let mut m = nalgebra::Matrix3::zeros();
        let mut rhs = nalgebra::Vector3::zeros();
        for &(u, v, z) in &pts {
            let x = nalgebra::Vector3::new(1.0, u, v);
            m += x * x.transpose();
            rhs += x * z;
        }
        let sol = m.lu().solve(&rhs)?;
        let res: Vec<f64> = pts
            .iter()
            .map(|&(u, v, z)| z - (sol[0] + sol[1] * u + sol[2] * v))
            .collect();
        let ss: f64 = res.iter().map(|r| r * r).sum();
        let zs = pts.iter().map(|p| p.2);
        let range = zs.clone().fold(f64::MIN, f64::max) - zs.fold(f64::MAX, f64::min);
        let span = sol[1].abs() * (hi - li) as f64 + sol[2].abs() * (hj - lj) as f64;
        Some(PlaneFit {
            dz_di: sol[1],
            dz_dj: sol[2],
            rms: (ss / pts.len() as f64).sqrt(),
            step: (range - span).max(0.0),
        })
    }

    fn rough_grid(nx: usize, ny: usize) -> Grid<f32> {
        let mut g = Grid::filled(nx, ny, 0.1, [0.0, 0.0], 0.0f32);
        let mut state = 12345u64;
        for j in 0..ny {
            for i in 0..nx {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let noise = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
                *g.at_mut(i, j) = 50.0 + 0.03 * i as f32 - 0.07 * j as f32 + 0.2 * noise;
            }
        }
        g
    }

    #[test]
    fn box_sums_match_brute_force_everywhere_with_clipped_edges_and_nodata() {
        let mut h = rough_grid(37, 29);
        *h.at_mut(20, 5) = f32::NAN;
        // Window larger than the grid along both axes, wider than the band, and small.
        for s in [1, 3, 7, 40] {
            let mut fits = vec![None; h.nx * h.ny];
            fill_fits(&h, s, &mut fits, |_, f| f);
            for j in 0..h.ny {
                for i in 0..h.nx {
                    let (got, want) = (fits[h.idx(i, j)], brute(&h, s, i, j));
                    match (got, want) {
                        (None, None) => {}
                        (Some(g), Some(w)) => {
                            for (a, b) in [
                                (g.dz_di, w.dz_di),
                                (g.dz_dj, w.dz_dj),
                                (g.rms, w.rms),
                                (g.step, w.step),
                            ] {
                                assert!((a - b).abs() < 1e-4, "s {s} ({i},{j}): {g:?} vs {w:?}");
                            }
                        }
                        _ => panic!("s {s} ({i},{j}): {got:?} vs {want:?}"),
                    }
                }
            }
        }
    }

    #[test]
    fn sliding_extremes_match_a_direct_scan() {
        let src: Vec<f32> = (0..23).map(|p| ((p * 7919) % 31) as f32).collect();
        for s in 0..30 {
            let mx = sliding(&src, src.len(), 1, s, f32::max);
            let mn = sliding(&src, src.len(), 1, s, f32::min);
            for p in 0..src.len() {
                let (a, b) = clip(p, s, src.len());
                let win = &src[a..=b];
                assert_eq!(mx[p], win.iter().cloned().fold(f32::MIN, f32::max));
                assert_eq!(mn[p], win.iter().cloned().fold(f32::MAX, f32::min));
            }
        }
    }

    #[test]
    fn sliding_extremes_across_lanes_match_a_direct_scan() {
        // Positions by lanes, as the column pass and the transposed row pass lay them out.
        let (n, w) = (29, 5);
        let src: Vec<f32> = (0..n * w).map(|k| ((k * 104_729) % 97) as f32).collect();
        for s in [0, 1, 2, 4, 9, 14, 30] {
            let mx = sliding(&src, n, w, s, f32::max);
            let mn = sliding(&src, n, w, s, f32::min);
            for p in 0..n {
                let (a, b) = clip(p, s, n);
                for lane in 0..w {
                    let win = (a..=b).map(|q| src[q * w + lane]);
                    assert_eq!(mx[p * w + lane], win.clone().fold(f32::MIN, f32::max));
                    assert_eq!(mn[p * w + lane], win.fold(f32::MAX, f32::min));
                }
            }
        }
    }

    #[test]
    fn a_tall_band_grid_is_split_into_bands_without_seams() {
        // 200 rows: several 64-row bands; a 1-cell window must see across band edges.
        let h = rough_grid(5, 200);
        let mut fits = vec![None; h.nx * h.ny];
        fill_fits(&h, 1, &mut fits, |_, f| f);
        for j in [62, 63, 64, 65, 127, 128, 199] {
            let (g, w) = (fits[h.idx(2, j)].unwrap(), brute(&h, 1, 2, j).unwrap());
            assert!((g.rms - w.rms).abs() < 1e-5 && (g.step - w.step).abs() < 1e-5);
        }
    }
}
