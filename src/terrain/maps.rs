//! Goodness and triage maps (Livianu 2008, 3.1.2.2).
//!
//! Goodness per cell comes from a least-squares plane fitted to the heights inside a
//! rover-sized disc: its slope, the RMS roughness of the residual and the step (peak-to-peak
//! residual). Each is mapped linearly to [0, 1] against a limit and the goodness is the worst
//! of the three, so one bad property is enough to mark a cell bad. Triage splits the goodness
//! into not-traversable / unknown / traversable at the 20th and 80th percentiles (the
//! thesis's split), or at absolute thresholds.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Terrain;
use super::grid::Grid;

/// Triage class of a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum Triage {
    /// Lower band of goodness, obstacles and nodata.
    NotTraversable = 0,
    /// Middle band.
    Unknown = 1,
    /// Upper band.
    Traversable = 2,
}

/// How goodness is turned into triage classes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum TriageThresholds {
    /// Percentiles of the map's finite goodness values (thesis: 20 and 80). Ties (within
    /// 1e-3) go up, so a uniform map is all traversable.
    Percentile {
        /// Below this percentile: not traversable.
        lo: f32,
        /// At or above this percentile: traversable.
        hi: f32,
    },
    /// Absolute goodness values.
    Absolute {
        /// Below: not traversable.
        lo: f32,
        /// At or above: traversable.
        hi: f32,
    },
}

impl Default for TriageThresholds {
    fn default() -> Self {
        Self::Percentile { lo: 20.0, hi: 80.0 }
    }
}

impl std::str::FromStr for TriageThresholds {
    type Err = String;
    /// `pct:20,80` or `abs:0.3,0.7`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (kind, rest) = s
            .split_once(':')
            .ok_or("expected `pct:LO,HI` or `abs:LO,HI`")?;
        let (lo, hi) = rest.split_once(',').ok_or("expected two numbers LO,HI")?;
        let lo: f32 = lo
            .trim()
            .parse()
            .map_err(|_| format!("`{lo}` is not a number"))?;
        let hi: f32 = hi
            .trim()
            .parse()
            .map_err(|_| format!("`{hi}` is not a number"))?;
        if !(lo <= hi) {
            return Err("LO must not exceed HI".into());
        }
        match kind {
            "pct" if (0.0..=100.0).contains(&lo) && hi <= 100.0 => Ok(Self::Percentile { lo, hi }),
            "abs" if (0.0..=1.0).contains(&lo) && hi <= 1.0 => Ok(Self::Absolute { lo, hi }),
            _ => Err("pct takes 0..100, abs takes 0..1".into()),
        }
    }
}

/// Knobs of the goodness map. Defaults suit a rover of about 1 m footprint.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct GoodnessParams {
    /// Radius of the plane-fit disc, metres: about half the rover's footprint.
    pub footprint_radius_m: f32,
    /// Slope at which goodness reaches 0, degrees (rocky8 loses traction beyond ~20 deg).
    pub max_slope_deg: f32,
    /// RMS roughness at which goodness reaches 0, metres.
    pub max_roughness_m: f32,
    /// Step height at which goodness reaches 0, metres (about a wheel radius).
    pub max_step_m: f32,
}

/// The largest plane-fit disc, in cells of radius: the goodness map costs (2r+1)^2 per cell,
/// so this bounds it at about 10,000 operations per cell.
pub const MAX_FOOTPRINT_CELLS: f32 = 50.0;

/// A goodness setting out of range.
#[derive(Debug, thiserror::Error)]
#[error("{field}: expected {expected}")]
pub struct GoodnessError {
    /// The setting (as `--footprint-m` sets it: `footprint_radius_m`).
    pub field: &'static str,
    /// What was expected, and what came.
    pub expected: String,
}

/// The most window samples the goodness map may visit in all (cells x disc cells, each twice):
/// about half a minute on two cores; a terrain and footprint beyond it are refused before the
/// work starts.
pub const MAX_GOODNESS_WORK: f64 = 4e9;

impl GoodnessParams {
    /// Every knob finite and positive, the footprint at most [`MAX_FOOTPRINT_CELLS`] cells of
    /// `cell_m` in radius, and the whole map over `n_cells` cells within [`MAX_GOODNESS_WORK`].
    pub fn check(&self, cell_m: f32, n_cells: usize) -> Result<(), GoodnessError> {
        for (field, v) in [
            ("footprint_radius_m", self.footprint_radius_m),
            ("max_slope_deg", self.max_slope_deg),
            ("max_roughness_m", self.max_roughness_m),
            ("max_step_m", self.max_step_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GoodnessError {
                    field,
                    expected: format!("a positive number, got {v}"),
                });
            }
        }
        if !(self.max_slope_deg < 90.0) {
            return Err(GoodnessError {
                field: "max_slope_deg",
                expected: format!("under 90, got {}", self.max_slope_deg),
            });
        }
        let r = self.footprint_radius_m / cell_m;
        if r > MAX_FOOTPRINT_CELLS {
            return Err(GoodnessError {
                field: "footprint_radius_m",
                expected: format!(
                    "at most {MAX_FOOTPRINT_CELLS} cells ({} m at this terrain's {cell_m} m \
                     cells), got {} m",
                    MAX_FOOTPRINT_CELLS * cell_m,
                    self.footprint_radius_m
                ),
            });
        }
        let work = n_cells as f64 * std::f64::consts::PI * (r as f64).max(1.0).powi(2);
        if work > MAX_GOODNESS_WORK {
            return Err(GoodnessError {
                field: "footprint_radius_m",
                expected: format!(
                    "a map within {MAX_GOODNESS_WORK:.0e} window samples, got {work:.1e} \
                     ({n_cells} cells x a disc of {r:.0} cells radius): use a smaller footprint \
                     or a coarser cell_m"
                ),
            });
        }
        Ok(())
    }
}

impl Default for GoodnessParams {
    fn default() -> Self {
        Self {
            footprint_radius_m: 0.4,
            max_slope_deg: 30.0,
            max_roughness_m: 0.05,
            max_step_m: 0.15,
        }
    }
}

/// Goodness (0 = worst, 1 = best) and triage for every cell, plus the plane-fit slope.
#[derive(Clone, Debug)]
pub struct Maps {
    /// Goodness in [0, 1].
    pub goodness: Grid<f32>,
    /// Fitted slope per cell, degrees.
    pub slope_deg: Grid<f32>,
    /// Triage class per cell.
    pub triage: Grid<Triage>,
    /// The goodness thresholds that were applied (lo, hi).
    pub thresholds: (f32, f32),
}

/// Compute goodness and triage for a terrain; an error for knobs out of range
/// ([`GoodnessParams::check`]).
pub fn compute(
    t: &Terrain,
    gp: &GoodnessParams,
    tt: TriageThresholds,
) -> Result<Maps, GoodnessError> {
    let h = &t.height;
    gp.check(h.cell_m, h.len())?;
    let rc = (gp.footprint_radius_m / h.cell_m).ceil().max(1.0) as isize;
    let r2 = (gp.footprint_radius_m / h.cell_m).powi(2).max(1.0);
    let tan_max = gp.max_slope_deg.to_radians().tan();
    let rows: Vec<(Vec<f32>, Vec<f32>)> = (0..h.ny)
        .into_par_iter()
        .map(|j| {
            let mut good = vec![0.0f32; h.nx];
            let mut slope = vec![90.0f32; h.nx];
            for i in 0..h.nx {
                if t.obstacle.data[h.idx(i, j)] {
                    continue;
                }
                // Plane fit z = a + b u + c v in local cell units (u, v) about the window mean.
                let (mut n, mut su, mut sv, mut sz) = (0.0f64, 0.0, 0.0, 0.0);
                let (mut suu, mut svv, mut suv, mut suz, mut svz) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
                let mut nan = false;
                for dj in -rc..=rc {
                    for di in -rc..=rc {
                        if ((di * di + dj * dj) as f32) > r2 {
                            continue;
                        }
                        let (ii, jj) = (i as isize + di, j as isize + dj);
                        if ii < 0 || jj < 0 || ii >= h.nx as isize || jj >= h.ny as isize {
                            continue;
                        }
                        let z = *h.at(ii as usize, jj as usize) as f64;
                        if !z.is_finite() {
                            nan = true;
                            continue;
                        }
                        let (u, v) = (di as f64, dj as f64);
                        n += 1.0;
                        su += u;
                        sv += v;
                        sz += z;
                        suu += u * u;
                        svv += v * v;
                        suv += u * v;
                        suz += u * z;
                        svz += v * z;
                    }
                }
                if nan || n < 3.0 {
                    continue;
                }
                let m = nalgebra::Matrix3::new(n, su, sv, su, suu, suv, sv, suv, svv);
                let rhs = nalgebra::Vector3::new(sz, suz, svz);
                let Some(sol) = m.lu().solve(&rhs) else {
                    continue;
                };
                let (a, b, c) = (sol[0], sol[1], sol[2]);
                let (mut ss, mut rmin, mut rmax) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
                for dj in -rc..=rc {
                    for di in -rc..=rc {
                        if ((di * di + dj * dj) as f32) > r2 {
                            continue;
                        }
                        let (ii, jj) = (i as isize + di, j as isize + dj);
                        if ii < 0 || jj < 0 || ii >= h.nx as isize || jj >= h.ny as isize {
                            continue;
                        }
                        let z = *h.at(ii as usize, jj as usize) as f64;
                        let res = z - (a + b * di as f64 + c * dj as f64);
                        ss += res * res;
                        rmin = rmin.min(res);
                        rmax = rmax.max(res);
                    }
                }
                let grad = (b * b + c * c).sqrt() / h.cell_m as f64;
                let rough = (ss / n).sqrt();
                let step = rmax - rmin;
                let g_slope = 1.0 - grad / tan_max as f64;
                let g_rough = 1.0 - rough / gp.max_roughness_m as f64;
                let g_step = 1.0 - step / gp.max_step_m as f64;
                good[i] = g_slope.min(g_rough).min(g_step).clamp(0.0, 1.0) as f32;
                slope[i] = grad.atan().to_degrees() as f32;
            }
            (good, slope)
        })
        .collect();
    let mut goodness = Grid::like(h, 0.0f32);
    let mut slope_deg = Grid::like(h, 0.0f32);
    for (j, (g, s)) in rows.into_iter().enumerate() {
        goodness.data[j * h.nx..(j + 1) * h.nx].copy_from_slice(&g);
        slope_deg.data[j * h.nx..(j + 1) * h.nx].copy_from_slice(&s);
    }
    let (triage, thresholds) = triage(&goodness, &t.obstacle, tt);
    Ok(Maps {
        goodness,
        slope_deg,
        triage,
        thresholds,
    })
}

/// Split goodness into triage classes; obstacles are always not traversable.
pub fn triage(
    goodness: &Grid<f32>,
    obstacle: &Grid<bool>,
    tt: TriageThresholds,
) -> (Grid<Triage>, (f32, f32)) {
    let (lo, hi) = match tt {
        TriageThresholds::Absolute { lo, hi } => (lo, hi),
        TriageThresholds::Percentile { lo, hi } => {
            let mut v: Vec<f32> = goodness
                .data
                .iter()
                .zip(&obstacle.data)
                .filter(|(_, o)| !**o)
                .map(|(g, _)| *g)
                .collect();
            if v.is_empty() {
                (1.0, 1.0)
            } else {
                v.sort_by(f32::total_cmp);
                // Goodness closer than this counts as equal, so float noise on uniform
                // ground does not split it.
                const TIE: f32 = 1e-3;
                let at = |p: f32| v[((p / 100.0) * (v.len() - 1) as f32).round() as usize] - TIE;
                (at(lo), at(hi))
            }
        }
    };
    let mut out = Grid::like(goodness, Triage::Unknown);
    for ((t, g), o) in out.data.iter_mut().zip(&goodness.data).zip(&obstacle.data) {
        *t = if *o || *g < lo || *g <= 0.0 {
            Triage::NotTraversable
        } else if *g >= hi {
            Triage::Traversable
        } else {
            Triage::Unknown
        };
    }
    (out, (lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::generate;

    fn terrain(h: Grid<f32>) -> Terrain {
        Terrain {
            name: "t".into(),
            soil: Grid::like(&h, 0u8),
            obstacle: Grid::like(&h, false),
            height: h,
            soils: vec![],
            paths: vec![],
            source: None,
            triage: TriageThresholds::default(),
        }
    }

    #[test]
    fn flat_is_all_good_and_traversable() {
        let m = compute(
            &terrain(generate::blank([3.0, 3.0], 0.1)),
            &GoodnessParams::default(),
            TriageThresholds::default(),
        )
        .unwrap();
        assert!(m.goodness.data.iter().all(|g| (*g - 1.0).abs() < 1e-6));
        assert!(m.triage.data.iter().all(|t| *t == Triage::Traversable));
    }

    #[test]
    fn slope_is_measured() {
        let m = compute(
            &terrain(generate::plane([4.0, 4.0], 0.1, 15.0, 0.0)),
            &GoodnessParams::default(),
            TriageThresholds::default(),
        )
        .unwrap();
        let s = *m.slope_deg.at(20, 20);
        assert!((s - 15.0).abs() < 0.1, "{s}");
        let g = *m.goodness.at(20, 20);
        assert!((g - (1.0 - 15f32.to_radians().tan() / 30f32.to_radians().tan())).abs() < 1e-3);
    }

    #[test]
    fn percentile_split_on_a_bump() {
        let t = terrain(generate::hemisphere(
            [10.0, 10.0],
            0.1,
            [5.0, 5.0],
            3.0,
            1.0,
        ));
        let m = compute(
            &t,
            &GoodnessParams::default(),
            TriageThresholds::Percentile { lo: 20.0, hi: 80.0 },
        )
        .unwrap();
        let n = m.triage.data.len() as f32;
        let bad = m
            .triage
            .data
            .iter()
            .filter(|t| **t == Triage::NotTraversable)
            .count() as f32;
        assert!(bad / n > 0.05 && bad / n <= 0.21, "{}", bad / n);
        assert_eq!(*m.triage.at(0, 0), Triage::Traversable);
        let abs: TriageThresholds = "abs:0.1,0.9".parse().unwrap();
        assert_eq!(abs, TriageThresholds::Absolute { lo: 0.1, hi: 0.9 });
        assert!("pct:90,10".parse::<TriageThresholds>().is_err());
    }
}
