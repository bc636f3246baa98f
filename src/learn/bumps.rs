//! The map's own height error as the learner models it. A map declares its vertical accuracy
//! (`--height-error SIGMA_M[,CORR_M]`, as a DEM's metadata states its RMSE): an RMS and a
//! correlation length, never the error itself. The replays and rollouts run on the map's
//! heights, and bumps the map lacks cost the rover energy; a filter that replays on the map's
//! heights alone explains that energy with the only thing it can move, the soil, and learns
//! it as looser ground (on the rough field, 3 cm RMS at 1 m had roams-sand learnt at 40% of
//! its k_phi from two windows).
//!
//! So the error is drawn [`Bumps::draws`] times, each a smooth field of the declared RMS and
//! correlation ([`crate::terrain::height_error`], as a truth world draws its own, with seeds of
//! the learner's), and each draw is a plant of the map with that field added. A window is
//! replayed under one soil on the map and on every draw (common to every hypothesis of the
//! update): the mean extra energy is what bumps of that size cost on that stretch, and its
//! spread, with the spread of the poses, is how little one window's ground is known. The
//! filter shifts every hypothesis's predicted energy by the mean and widens its sigmas by the
//! spreads: the likelihood marginalised over the height error, to first order (a Gaussian
//! with the draws' moments), in place of one that takes the map's heights as exact.
//! The prediction of the rest of the drive rolls soil sample k out on draw k
//! ([`Bumps::roll_out`]), so it pays for bumps too. The re-ranker does not: a few fixed draws
//! are bumps that exist nowhere but in them, and a choice among dozens of fresh routes picks
//! the one that happens to miss them (tried on field-hidden: three switches of six spent
//! 12-22% more); the mean bump cost is much the same per metre on every route, so the map's
//! heights rank them as its expectation would.

use std::sync::Arc;

use super::observation::Sample;
use super::replay::replay;
use crate::path::NamedPath;
use crate::rollout::{Batch, MovingStart, Plant, RolloutError, RolloutResult};
use crate::terrain::height_error::{HeightError, add_height_error};
use crate::terrain::{SoilParams, Terrain};

/// Draws of the declared height error, each the map's plant with one draw added.
#[derive(Clone, Debug)]
pub struct Bumps {
    /// One plant per draw, soil tables set by each use.
    plants: Vec<Arc<Plant>>,
}

/// What the height error makes of one window: the moments, over the draws, of the replay's
/// departure from the same replay on the map's heights.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowSpread {
    /// Mean extra wheel energy over the window, J.
    pub energy_shift_j: f64,
    /// Variance of the extra energy, J^2.
    pub energy_var_j2: f64,
    /// Per window sample, the mean squared distance of a draw's pose from the map's, m^2.
    pub pos_var_m2: Vec<f64>,
    /// Draws whose replay ran the whole window.
    pub draws: usize,
}

/// A seed of draw `k` of the learner's, apart from any truth world's (which follow the
/// world's own seed).
fn draw_seed(seed: u64, k: usize) -> u64 {
    (seed ^ 0xB0B5_5EED_0000_0000).wrapping_add(0x9E37_79B9 * (k as u64 + 1))
}

impl Bumps {
    /// `draws` plants of `plant`'s map (`map`, the plant built from it) with the declared
    /// `error` added, seeded by `seed`.
    pub fn new(
        map: &Terrain,
        plant: &Plant,
        error: HeightError,
        draws: usize,
        seed: u64,
    ) -> Result<Self, RolloutError> {
        if draws < 2 {
            return Err(RolloutError::Setting {
                field: "height-error draws",
                expected: format!("at least 2, got {draws}"),
            });
        }
        let plants = (0..draws)
            .map(|k| {
                let mut t = map.clone();
                add_height_error(&mut t.height, &error, draw_seed(seed, k));
                Plant::new(&t, &plant.rover, &plant.spec).map(|mut p| {
                    p.soils = plant.soils.clone();
                    Arc::new(p)
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { plants })
    }

    /// How many draws.
    pub fn draws(&self) -> usize {
        self.plants.len()
    }

    /// Set every draw's soil table to `rows` (as [`Plant::set_soils`]); a draw shared with a
    /// batch still running is copied first.
    pub fn set_soils(&mut self, rows: &[SoilParams]) {
        for p in &mut self.plants {
            Arc::make_mut(p).set_soils(rows);
        }
    }

    /// `window` replayed under soil sample `sample` of `map` (the map's heights) and of every
    /// draw (whose tables must be the same): the draws' departure from the map's replay. `None`
    /// when the map's replay stopped or fewer than two draws ran the whole window.
    pub fn spread(&self, map: &Plant, sample: u32, window: &[Sample]) -> Option<WindowSpread> {
        let base = replay(map, sample, window);
        if base.stopped {
            return None;
        }
        let runs: Vec<_> = self
            .plants
            .iter()
            .map(|p| replay(p, sample, window))
            .filter(|r| !r.stopped)
            .collect();
        if runs.len() < 2 {
            return None;
        }
        let n = runs.len() as f64;
        let de: Vec<f64> = runs.iter().map(|r| r.energy_j - base.energy_j).collect();
        let shift = de.iter().sum::<f64>() / n;
        let var = de.iter().map(|d| (d - shift).powi(2)).sum::<f64>() / (n - 1.0);
        let pos_var_m2 = (0..base.poses.len())
            .map(|j| {
                let b = &base.poses[j];
                runs.iter()
                    .map(|r| (r.poses[j].x_m - b.x_m).powi(2) + (r.poses[j].y_m - b.y_m).powi(2))
                    .sum::<f64>()
                    / n
            })
            .collect();
        Some(WindowSpread {
            energy_shift_j: shift,
            energy_var_j2: var,
            pos_var_m2,
            draws: runs.len(),
        })
    }

    /// `paths` rolled out on the CPU under every soil sample of the draws' table (set by
    /// [`Self::set_soils`]), sample k on draw k (mod the draws), each started as `moving`
    /// says: the results path-major as [`Batch::on`]'s, so they rank as one batch's.
    pub fn roll_out(
        &self,
        paths: &[NamedPath],
        moving: Option<MovingStart>,
    ) -> Result<Vec<RolloutResult>, RolloutError> {
        let n = self.plants[0].spec.soil_samples;
        let mut out: Vec<Option<RolloutResult>> = vec![None; paths.len() * n];
        for (d, plant) in self.plants.iter().enumerate() {
            let mut b = Batch::on(plant, paths)?;
            b.moving = moving;
            b.jobs
                .retain(|j| j.soil_sample as usize % self.plants.len() == d);
            if b.jobs.is_empty() {
                continue;
            }
            let per = b.jobs.len() / paths.len();
            b.n_samples = per;
            let samples: Vec<usize> = b.jobs[..per]
                .iter()
                .map(|j| j.soil_sample as usize)
                .collect();
            let rs = b.run_cpu();
            for (i, r) in rs.into_iter().enumerate() {
                let (c, k) = (i / per, samples[i % per]);
                out[c * n + k] = Some(r);
            }
        }
        Ok(out
            .into_iter()
            .map(|r| r.expect("every sample rolled out on its draw"))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::{BatchSpec, Rover};

    fn rough_field() -> Terrain {
        Terrain::load("terrains/rough-field.toml").expect("rough-field loads")
    }

    fn error() -> HeightError {
        HeightError {
            sigma_m: 0.03,
            correlation_m: 1.0,
        }
    }

    #[test]
    fn each_soil_sample_rolls_out_on_its_own_draw_of_the_error() {
        let map = rough_field();
        let spec = BatchSpec {
            soil_samples: 3,
            ..Default::default()
        };
        let plant = Plant::new(&map, &Rover::p3at(), &spec).unwrap();
        let mut bumps = Bumps::new(&map, &plant, error(), 2, 7).unwrap();
        // Three soil samples: the map's, looser, firmer.
        let rows: Vec<SoilParams> = [1.0f32, 0.5, 2.0]
            .iter()
            .flat_map(|f| {
                map.soils.iter().map(move |s| SoilParams {
                    k_phi: s.k_phi * f,
                    ..s.clone()
                })
            })
            .collect();
        bumps.set_soils(&rows);
        let paths: Vec<NamedPath> = [[[2.0, 8.0], [6.0, 8.5]], [[2.0, 7.5], [5.0, 7.0]]]
            .iter()
            .enumerate()
            .map(|(k, p)| NamedPath {
                name: format!("p{k}"),
                points: p.to_vec(),
            })
            .collect();
        let merged = bumps.roll_out(&paths, None).unwrap();
        // Independently: the map plus draw d built again from its seed, every sample rolled
        // out on it, and sample k taken from the draw k mod 2.
        for d in 0..2 {
            let mut t = map.clone();
            add_height_error(&mut t.height, &error(), draw_seed(7, d));
            let own = Arc::new(
                Plant::new(&t, &Rover::p3at(), &spec)
                    .unwrap()
                    .with_soils(&rows),
            );
            let all = Batch::on(&own, &paths).unwrap().run_cpu();
            for c in 0..paths.len() {
                for k in (d..3).step_by(2) {
                    assert_eq!(merged[c * 3 + k], all[c * 3 + k], "path {c} sample {k}");
                }
            }
        }
        // And the draws differ from the map's heights: the same rollouts on the map are not
        // these.
        let flat = Arc::new(plant.with_soils(&rows));
        let on_map = Batch::on(&flat, &paths).unwrap().run_cpu();
        assert_ne!(on_map, merged);
    }

    #[test]
    fn a_window_on_the_draws_departs_from_the_map_from_its_first_pose_on() {
        let map = rough_field();
        let spec = BatchSpec {
            dt: 0.02,
            ..Default::default()
        };
        let plant = Plant::new(&map, &Rover::p3at(), &spec).unwrap();
        let bumps = Bumps::new(&map, &plant, error(), 8, 11).unwrap();
        let window: Vec<Sample> = (0..19)
            .map(|k| Sample {
                t_s: k as f64 * 0.11,
                pose: crate::pose::Pose2 {
                    x_m: 2.0 + 0.3 * k as f64 * 0.11,
                    y_m: 8.0,
                    yaw_rad: 0.0,
                },
                wheels_mps: [0.3, 0.3],
                energy_j: None,
                stalled: false,
            })
            .collect();
        let s = bumps.spread(&plant, 0, &window).expect("every replay runs");
        assert_eq!(s.draws, 8);
        assert_eq!(s.pos_var_m2.len(), window.len());
        assert_eq!(
            s.pos_var_m2[0], 0.0,
            "every replay starts at the observed pose"
        );
        assert!(s.pos_var_m2[18] > 0.0 && s.energy_var_j2 > 0.0, "{s:?}");
        assert!(Bumps::new(&map, &plant, error(), 1, 11).is_err());
    }
}
