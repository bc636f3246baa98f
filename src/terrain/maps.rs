//! Goodness and triage maps (Livianu 2008, 3.1.2.2).
//!
//! Goodness per cell comes from a least-squares plane fitted to the heights inside a
//! rover-sized square window ([`super::window`], O(1) per cell whatever its size): its slope,
//! the RMS roughness of the residual and the step (the window's height range beyond the
//! plane's own span). Each is mapped linearly to [0, 1] against a limit and the goodness is the worst
//! of the three, so one bad property is enough to mark a cell bad. Triage splits the goodness
//! into not-traversable / unknown / traversable at the 20th and 80th percentiles (the
//! thesis's split, the default of generated terrains), at absolute thresholds, or at
//! thresholds from the goodness limits (the rover's: the default of a DEM).
//!
//! A DEM coarser than the footprint cannot see the rover's roughness or steps: there goodness
//! is slope at the DEM's own scale, with roughness and steps unknown at a stated cost
//! ([`GoodnessParams::unresolved_goodness`]).

use serde::{Deserialize, Serialize};

use super::Terrain;
use super::grid::Grid;
use super::triage::TriageThresholds;
use super::window;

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

/// Knobs of the goodness map. Defaults suit a rover of about 1 m footprint.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct GoodnessParams {
    /// Half-width of the square plane-fit window, metres: about half the rover's footprint
    /// (the window is `2 round(r / cell) + 1` cells on a side, at least 3).
    pub footprint_radius_m: f32,
    /// Slope at which goodness reaches 0, degrees (rocky8 loses traction beyond ~20 deg).
    pub max_slope_deg: f32,
    /// RMS roughness at which goodness reaches 0, metres.
    pub max_roughness_m: f32,
    /// Step height at which goodness reaches 0, metres (about a wheel radius).
    pub max_step_m: f32,
    /// The goodness of roughness and steps a DEM's cells cannot resolve (cells coarser than
    /// the footprint, [`Self::resolves_footprint`]): unknown, counted at this stated cost
    /// rather than measured as hill curvature or taken as fatal.
    #[serde(default = "default_unresolved")]
    pub unresolved_goodness: f32,
}

fn default_unresolved() -> f32 {
    0.8
}

/// The largest plane-fit window half-width, in cells. The map's cost per cell does not depend
/// on it ([`super::window`]), but each band of rows the map works on holds about `6 s` rows of
/// sums, so this bounds the memory (and a window of over 500 cells is no rover's footprint).
pub const MAX_FOOTPRINT_CELLS: f32 = 256.0;

/// A goodness setting out of range.
#[derive(Debug, thiserror::Error)]
#[error("{field}: expected {expected}")]
pub struct GoodnessError {
    /// The setting (as `--footprint-m` sets it: `footprint_radius_m`).
    pub field: &'static str,
    /// What was expected, and what came.
    pub expected: String,
}

impl GoodnessParams {
    /// Every knob finite and positive, the slope limit under 90 degrees and the footprint at
    /// most [`MAX_FOOTPRINT_CELLS`] cells of `cell_m`.
    pub fn check(&self, cell_m: f32) -> Result<(), GoodnessError> {
        for (field, v) in [
            ("footprint_radius_m", self.footprint_radius_m),
            ("max_slope_deg", self.max_slope_deg),
            ("max_roughness_m", self.max_roughness_m),
            ("max_step_m", self.max_step_m),
            ("unresolved_goodness", self.unresolved_goodness),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GoodnessError {
                    field,
                    expected: format!("a positive number, got {v}"),
                });
            }
        }
        if !(self.unresolved_goodness <= 1.0) {
            return Err(GoodnessError {
                field: "unresolved_goodness",
                expected: format!("at most 1, got {}", self.unresolved_goodness),
            });
        }
        if !(self.max_slope_deg < 90.0) {
            return Err(GoodnessError {
                field: "max_slope_deg",
                expected: format!("under 90, got {}", self.max_slope_deg),
            });
        }
        if self.footprint_radius_m / cell_m > MAX_FOOTPRINT_CELLS {
            return Err(GoodnessError {
                field: "footprint_radius_m",
                expected: format!(
                    "at most {MAX_FOOTPRINT_CELLS} cells ({} m at this terrain's {cell_m} m \
                     cells), got {} m: use a smaller footprint or a coarser cell_m",
                    MAX_FOOTPRINT_CELLS * cell_m,
                    self.footprint_radius_m
                ),
            });
        }
        Ok(())
    }

    /// Whether cells of `cell_m` resolve the footprint: at most its half-width, so the plane
    /// fit's window is the rover's size and its residual is ground a wheel meets. Coarser
    /// cells measure slope at their own scale only; their 3 x 3 residual is terrain curvature.
    pub fn resolves_footprint(&self, cell_m: f32) -> bool {
        cell_m <= self.footprint_radius_m
    }

    /// The goodness at half the slope limit (`1 - tan(max / 2) / tan(max)`): the upper
    /// threshold of [`TriageThresholds::Limits`].
    pub fn half_slope_goodness(&self) -> f32 {
        let m = self.max_slope_deg.to_radians();
        1.0 - (0.5 * m).tan() / m.tan()
    }

    /// `tt` as absolute thresholds where it is [`TriageThresholds::Limits`] (lower 0: a cell
    /// at any limit is not traversable; upper [`Self::half_slope_goodness`]); the others as
    /// they are.
    pub fn thresholds(&self, tt: TriageThresholds) -> TriageThresholds {
        match tt {
            TriageThresholds::Limits => TriageThresholds::Absolute {
                lo: 0.0,
                hi: self.half_slope_goodness(),
            },
            t => t,
        }
    }

    /// The window's half-width in cells of `cell_m` (at least 1).
    pub fn half_width_cells(&self, cell_m: f32) -> usize {
        (self.footprint_radius_m / cell_m).round().max(1.0) as usize
    }
}

impl Default for GoodnessParams {
    fn default() -> Self {
        Self {
            footprint_radius_m: 0.4,
            max_slope_deg: 30.0,
            max_roughness_m: 0.05,
            max_step_m: 0.15,
            unresolved_goodness: default_unresolved(),
        }
    }
}

/// Goodness (0 = worst, 1 = best) and triage for every cell. (The plane fit's slope is one of
/// goodness's terms; no grid of it is kept, which on an 8000^2 DEM is 256 MB.)
#[derive(Clone, Debug)]
pub struct Maps {
    /// Goodness in [0, 1].
    pub goodness: Grid<f32>,
    /// Triage class per cell.
    pub triage: Grid<Triage>,
    /// The goodness thresholds that were applied (lo, hi).
    pub thresholds: (f32, f32),
}

/// Compute goodness and triage for a terrain; an error for knobs out of range
/// ([`GoodnessParams::check`]). Cells that are obstacles, or whose window holds nodata, have
/// goodness 0.
pub fn compute(
    t: &Terrain,
    gp: &GoodnessParams,
    tt: TriageThresholds,
) -> Result<Maps, GoodnessError> {
    let h = &t.height;
    gp.check(h.cell_m)?;
    let tan_max = gp.max_slope_deg.to_radians().tan() as f64;
    let cell_m = h.cell_m as f64;
    let q = t.vertical_step_m.unwrap_or(0.0) as f64;
    let resolves = gp.resolves_footprint(h.cell_m);
    let unresolved = gp.unresolved_goodness as f64;
    let layer = t.roughness.as_ref().map(|r| &r.rms_m.data);
    let f = |k: usize, fit: Option<window::PlaneFit>| {
        let fit = fit.filter(|_| !t.obstacle.data[k])?;
        // Not `hypot`: a plane's rise per cell is far from overflow, and libm's hypot was a
        // tenth of the map's time.
        let grad = (fit.dz_di * fit.dz_di + fit.dz_dj * fit.dz_dj).sqrt() / cell_m;
        let g_slope = 1.0 - grad / tan_max;
        if !resolves {
            // What the cells cannot resolve: the layer's roughness (standing for the steps
            // too, as a rock or roughness product does), else unknown at the stated cost.
            let g_rest = match layer.map(|l| l[k]) {
                Some(r) if r.is_finite() => 1.0 - r as f64 / gp.max_roughness_m as f64,
                _ => unresolved,
            };
            return Some(g_slope.min(g_rest).clamp(0.0, 1.0) as f32);
        }
        // Quantized heights: the residual holds the rounding's own noise, variance q^2 / 12
        // (uniform over a quantum; Widrow and Kollar, Quantization Noise, 2008), and any window
        // spans a quantum of range by rounding alone; neither is terrain.
        let rms = (fit.rms * fit.rms - q * q / 12.0).max(0.0).sqrt();
        let step = (fit.step - q).max(0.0);
        let g_rough = 1.0 - rms / gp.max_roughness_m as f64;
        let g_step = 1.0 - step / gp.max_step_m as f64;
        let good = g_slope.min(g_rough).min(g_step).clamp(0.0, 1.0);
        Some(good as f32)
    };
    let mut goodness = Grid::like(h, 0.0f32);
    let s = gp.half_width_cells(h.cell_m);
    window::fill_fits(h, s, &mut goodness.data, |k, fit| f(k, fit).unwrap_or(0.0));
    let (triage, thresholds) = triage(&goodness, &t.obstacle, gp.thresholds(tt));
    Ok(Maps {
        goodness,
        triage,
        thresholds,
    })
}

/// What a user should know about how this terrain's goodness map reads it, once: quantized
/// heights, where each goodness term comes from (cells coarser than the rover's footprint
/// give slope at the DEM's own scale, roughness and steps unknown at a stated cost) and
/// triage from the rover's limits.
pub fn notes(t: &Terrain, footprint_radius_m: f32) -> Vec<String> {
    let mut v = Vec::new();
    if let Some(q) = t.vertical_step_m {
        v.push(format!(
            "heights are quantized in steps of {q} m: the goodness map does not count \
             roughness (rms q/sqrt 12) or steps (q) of the rounding itself"
        ));
    }
    let gp = GoodnessParams {
        footprint_radius_m,
        ..Default::default()
    };
    let resolves = gp.resolves_footprint(t.height.cell_m);
    match (&t.roughness, resolves) {
        (Some(r), false) => {
            let known = r.rms_m.data.iter().filter(|v| v.is_finite()).count();
            v.push(format!(
                "cells of {} m are coarser than the footprint's {footprint_radius_m} m: slope \
                 comes from 3 x 3 cells (the DEM's own scale); roughness and steps from the \
                 roughness layer {} against {} m RMS on {:.1}% of the cells, unknown and \
                 counted as goodness {} where it has no value",
                t.height.cell_m,
                r.source.display(),
                gp.max_roughness_m,
                100.0 * known as f64 / r.rms_m.data.len().max(1) as f64,
                gp.unresolved_goodness
            ));
        }
        (None, false) => v.push(format!(
            "cells of {} m are coarser than the footprint's {footprint_radius_m} m: slope \
             comes from 3 x 3 cells (the DEM's own scale); roughness and steps, which these \
             cells cannot resolve, are unknown and counted as goodness {} (not fatal)",
            t.height.cell_m, gp.unresolved_goodness
        )),
        (Some(r), true) => v.push(format!(
            "the roughness layer {} is not used: these cells resolve the footprint, and \
             roughness and steps come from the heights",
            r.source.display()
        )),
        (None, true) => {}
    }
    if resolves {
        v.push(format!(
            "slope, roughness and steps come from the heights over the footprint's {} x {} \
             cells",
            2 * gp.half_width_cells(t.height.cell_m) + 1,
            2 * gp.half_width_cells(t.height.cell_m) + 1
        ));
    }
    if t.triage == TriageThresholds::Limits {
        v.push(format!(
            "triage from the rover's limits: not traversable at {} deg of slope (or at the \
             roughness or step limit), traversable under {} deg (goodness {:.3})",
            gp.max_slope_deg,
            0.5 * gp.max_slope_deg,
            gp.half_slope_goodness()
        ));
    }
    v
}

/// Split goodness into triage classes; obstacles are always not traversable.
pub fn triage(
    goodness: &Grid<f32>,
    obstacle: &Grid<bool>,
    tt: TriageThresholds,
) -> (Grid<Triage>, (f32, f32)) {
    let (lo, hi) = match tt {
        TriageThresholds::Absolute { lo, hi } => (lo, hi),
        // Without the goodness knobs: the default rover's limits.
        TriageThresholds::Limits => (0.0, GoodnessParams::default().half_slope_goodness()),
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
                // Goodness closer than this counts as equal, so float noise on uniform
                // ground does not split it.
                const TIE: f32 = 1e-3;
                let rank = |p: f32| ((p / 100.0) * (v.len() - 1) as f32).round() as usize;
                let (r_lo, r_hi) = (rank(lo), rank(hi));
                // Two selections, not a sort: each finds its rank's value in the whole slice
                // whatever order the other left it in.
                let g_lo = *v.select_nth_unstable_by(r_lo, f32::total_cmp).1;
                let g_hi = *v.select_nth_unstable_by(r_hi, f32::total_cmp).1;
                (g_lo - TIE, g_hi - TIE)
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
            georef: None,
            vertical_step_m: None,
            roughness: None,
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
        let g = *m.goodness.at(20, 20);
        assert!((g - (1.0 - 15f32.to_radians().tan() / 30f32.to_radians().tan())).abs() < 1e-3);
    }

    /// A DEM of 50 m cells: hills a wheel never meets (5 m of curvature over 3 x 3 cells)
    /// leave goodness to slope, with roughness and steps unknown at their stated cost; the
    /// rover's limits split it by slope alone.
    #[test]
    fn coarse_cells_count_slope_at_their_scale_and_roughness_as_unknown() {
        let mut h = generate::plane([2000.0, 2000.0], 50.0, 10.0, 0.0);
        for (k, z) in h.data.iter_mut().enumerate() {
            // A checkerboard of +-5 m: metres of residual over any 3 x 3 window.
            *z += if (k + k / 40) % 2 == 0 { 5.0 } else { -5.0 };
        }
        let gp = GoodnessParams::default();
        assert!(!gp.resolves_footprint(50.0) && gp.resolves_footprint(0.1));
        let m = compute(&terrain(h.clone()), &gp, TriageThresholds::Limits).unwrap();
        let g = *m.goodness.at(20, 20);
        let g_slope = 1.0 - 10f32.to_radians().tan() / 30f32.to_radians().tan();
        assert!((g - g_slope.min(0.8)).abs() < 0.02, "{g} against {g_slope}");
        assert!((m.thresholds.1 - gp.half_slope_goodness()).abs() < 1e-6);
        assert_eq!(
            *m.triage.at(20, 20),
            Triage::Traversable,
            "10 deg is under half the limit"
        );
        // The same heights read as if their cells resolved the footprint: all rough, all bad.
        let fine = GoodnessParams {
            footprint_radius_m: 50.0,
            ..gp
        };
        let m = compute(&terrain(h), &fine, TriageThresholds::Limits).unwrap();
        assert_eq!(*m.goodness.at(20, 20), 0.0);
        assert_eq!(*m.triage.at(20, 20), Triage::NotTraversable);
    }

    /// Under the rover's limits a slope past the limit is not traversable, one between half
    /// the limit and the limit is unknown, whatever the rest of the map is.
    #[test]
    fn the_rovers_limits_split_slopes() {
        let gp = GoodnessParams::default();
        for (deg, want) in [
            (5.0, Triage::Traversable),
            (14.0, Triage::Traversable),
            (16.0, Triage::Unknown),
            (29.0, Triage::Unknown),
            (31.0, Triage::NotTraversable),
            (40.0, Triage::NotTraversable),
        ] {
            let h = generate::plane([1500.0, 1500.0], 30.0, deg, 0.0);
            let m = compute(&terrain(h), &gp, TriageThresholds::Limits).unwrap();
            assert_eq!(*m.triage.at(25, 25), want, "{deg} deg");
        }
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
    }

    #[test]
    fn percentile_thresholds_are_the_sorted_order_statistics() {
        // Goodness with ties and obstacles, split at percentiles in order, equal and reversed:
        // the thresholds against the values a full sort puts at those ranks.
        let (nx, ny) = (37, 23);
        let mut g = Grid::filled(nx, ny, 0.1, [0.0, 0.0], 0.0f32);
        let mut o = Grid::like(&g, false);
        for (k, v) in g.data.iter_mut().enumerate() {
            *v = ((k * 7919) % 101) as f32 / 100.0;
            o.data[k] = k % 13 == 0;
        }
        let mut sorted: Vec<f32> = g
            .data
            .iter()
            .zip(&o.data)
            .filter(|(_, o)| !**o)
            .map(|(v, _)| *v)
            .collect();
        sorted.sort_by(f32::total_cmp);
        let at = |p: f32| sorted[((p / 100.0) * (sorted.len() - 1) as f32).round() as usize] - 1e-3;
        for (lo, hi) in [
            (20.0, 80.0),
            (0.0, 100.0),
            (50.0, 50.0),
            (70.0, 30.0),
            (1.0, 2.0),
        ] {
            let (_, got) = triage(&g, &o, TriageThresholds::Percentile { lo, hi });
            assert_eq!(got, (at(lo), at(hi)), "percentiles {lo}, {hi}");
        }
    }
}
