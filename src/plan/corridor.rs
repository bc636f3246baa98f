//! Clearance: Euclidean distance from each cell centre to the nearest blocked cell centre
//! (Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions", 2012), in metres.

use crate::terrain::Grid;

/// Distance transform of `blocked` in metres; `f32::INFINITY` everywhere when nothing is
/// blocked. Map edges count as free here; see [`clearance_with_edge_m`].
pub fn clearance_m(blocked: &Grid<bool>) -> Grid<f32> {
    let (nx, ny) = (blocked.nx, blocked.ny);
    const BIG: f32 = 1e20;
    let mut f: Vec<f32> = blocked
        .data
        .iter()
        .map(|&b| if b { 0.0 } else { BIG })
        .collect();
    let mut buf = vec![0.0f32; nx.max(ny)];
    let mut out = vec![0.0f32; nx.max(ny)];
    // Columns then rows.
    for i in 0..nx {
        for j in 0..ny {
            buf[j] = f[j * nx + i];
        }
        edt_1d(&buf[..ny], &mut out[..ny]);
        for j in 0..ny {
            f[j * nx + i] = out[j];
        }
    }
    for j in 0..ny {
        buf[..nx].copy_from_slice(&f[j * nx..(j + 1) * nx]);
        edt_1d(&buf[..nx], &mut out[..nx]);
        f[j * nx..(j + 1) * nx].copy_from_slice(&out[..nx]);
    }
    let c = blocked.cell_m;
    let data = f
        .into_iter()
        .map(|d2| {
            if d2 >= BIG * 0.5 {
                f32::INFINITY
            } else {
                d2.sqrt() * c
            }
        })
        .collect();
    Grid {
        nx,
        ny,
        cell_m: c,
        origin_w: blocked.origin_w,
        data,
    }
}

/// Clearance with the map's edge as an obstacle: the distance to the nearest blocked cell
/// centre or to the centre of the nearest cell just outside the map, whichever is closer, m.
/// Planning uses this, so that no candidate asks the rover to drive off the map.
pub fn clearance_with_edge_m(blocked: &Grid<bool>) -> Grid<f32> {
    let mut d = clearance_m(blocked);
    let (nx, ny, c) = (d.nx, d.ny, d.cell_m);
    for j in 0..ny {
        for i in 0..nx {
            let edge = (i + 1).min(nx - i).min(j + 1).min(ny - j) as f32 * c;
            let v = &mut d.data[j * nx + i];
            *v = v.min(edge);
        }
    }
    d
}

/// 1-D squared distance transform of sampled function `f` (lower envelope of parabolas).
fn edt_1d(f: &[f32], d: &mut [f32]) {
    let n = f.len();
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f32; n + 1];
    let mut k = 0usize;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s =
                ((f[q] + (q * q) as f32) - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32));
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0: replace the first parabola
                v[0] = q;
                z[0] = f32::NEG_INFINITY;
                z[1] = f32::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f32::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let p = v[k];
        *dq = (q as f32 - p as f32).powi(2) + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        let mut b = Grid::filled(17, 11, 0.5, [0.0, 0.0], false);
        for &(i, j) in &[(3, 4), (12, 1), (16, 10), (8, 8)] {
            *b.at_mut(i, j) = true;
        }
        let d = clearance_m(&b);
        for j in 0..11 {
            for i in 0..17 {
                let mut best = f32::INFINITY;
                for jj in 0..11 {
                    for ii in 0..17 {
                        if *b.at(ii, jj) {
                            let dd = (((i as f32 - ii as f32).powi(2)
                                + (j as f32 - jj as f32).powi(2))
                            .sqrt())
                                * 0.5;
                            best = best.min(dd);
                        }
                    }
                }
                assert!(
                    (d.at(i, j) - best).abs() < 1e-4,
                    "({i},{j}) {} vs {best}",
                    d.at(i, j)
                );
            }
        }
        let free = clearance_m(&Grid::filled(4, 4, 1.0, [0.0, 0.0], false));
        assert!(free.data.iter().all(|v| v.is_infinite()));
    }

    #[test]
    fn the_edge_counts_as_a_ring_of_blocked_cells_outside_the_map() {
        let (nx, ny) = (9usize, 6usize);
        let mut b = Grid::filled(nx, ny, 0.25, [0.0, 0.0], false);
        *b.at_mut(5, 3) = true;
        let d = clearance_with_edge_m(&b);
        // Brute force over the obstacle and the cells of a ring one cell outside the map.
        let mut blocked: Vec<(i64, i64)> = vec![(5, 3)];
        for i in -1..=nx as i64 {
            blocked.push((i, -1));
            blocked.push((i, ny as i64));
        }
        for j in -1..=ny as i64 {
            blocked.push((-1, j));
            blocked.push((nx as i64, j));
        }
        for j in 0..ny {
            for i in 0..nx {
                let best = blocked
                    .iter()
                    .map(|&(ii, jj)| {
                        (((i as i64 - ii).pow(2) + (j as i64 - jj).pow(2)) as f32).sqrt() * 0.25
                    })
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    (d.at(i, j) - best).abs() < 1e-5,
                    "({i},{j}) {} vs {best}",
                    d.at(i, j)
                );
            }
        }
    }
}
