//! Multi-fidelity screening: a broad set of paths rolled out at a coarse fidelity (a longer
//! time step, one soil row) to keep the few worth rolling out at the plan's. The time-step
//! study (`hfta bench --dt-study`, README "Time step") is why it can work: at 0.08 s a
//! rollout's energy is off by a median 1.2% against the fine step, so the coarse ranking's
//! head should hold the fine ranking's best. That it does at the screen's 0.1 s is measured,
//! not assumed: `tests/replan_screen.rs` and `hfta bench --replan` hold the screen against
//! every candidate rolled out at the plan's step.

use std::sync::Arc;

use super::backend::Backend;
use super::cost::{self, CostWeights, RankBy};
use super::result::RolloutResult;
use super::{Batch, BatchSpec, Plant, RolloutError, Rover};
use crate::path::NamedPath;
use crate::terrain::Terrain;

/// How a broad set is screened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Screen {
    /// Paths kept for the fine rollouts.
    pub keep: usize,
    /// The coarse rollouts' time step, s (at most 0.1, [`Plant::new`]).
    pub dt_s: f32,
}

impl Default for Screen {
    fn default() -> Self {
        Self {
            keep: 32,
            dt_s: 0.1,
        }
    }
}

/// What a screening kept.
#[derive(Clone, Debug, PartialEq)]
pub struct Screened {
    /// Indices of the kept paths into the screened set, best first.
    pub kept: Vec<usize>,
    /// The cost references of the whole screened set at the coarse step (energy J, path
    /// error m s, [`cost::references`]); [`Self::fine_refs`] carries them to the fine step.
    pub refs: (f32, f32),
    /// The coarse rollouts, one per screened path.
    pub coarse: Vec<RolloutResult>,
    /// Wall time of the coarse rollouts, s.
    pub rollout_s: f64,
}

/// The coarse plant of `rover` on `t` beside a plan's `spec`: `screen`'s step, one soil row
/// (set it with [`Plant::set_soils`] to a table's first row: the nominal or posterior-mean
/// soil of every class).
pub fn coarse_plant(
    t: &Terrain,
    rover: &Rover,
    spec: &BatchSpec,
    screen: &Screen,
) -> Result<Plant, RolloutError> {
    let coarse = BatchSpec {
        dt: screen.dt_s,
        soil_samples: 1,
        ..*spec
    };
    Plant::new(t, rover, &coarse)
}

/// Roll `paths` out on `coarse` on `backend` (the CPU runs them in the caller's rayon pool)
/// and keep the best `keep` by the ranking's key (`w`, `by`); with what ran them
/// ([`Backend::run`]'s description).
pub fn screen(
    coarse: &Arc<Plant>,
    paths: &[Vec<[f32; 2]>],
    keep: usize,
    w: CostWeights,
    by: RankBy,
    backend: &mut Backend,
) -> Result<(Screened, String), RolloutError> {
    let named: Vec<NamedPath> = paths
        .iter()
        .enumerate()
        .map(|(k, p)| NamedPath {
            name: format!("s{k}"),
            points: p.clone(),
        })
        .collect();
    let batch = Batch::on(coarse, &named)?;
    let t0 = std::time::Instant::now();
    let (results, ran) = backend.run(&batch, &mut |_, _| {})?;
    let rollout_s = t0.elapsed().as_secs_f64();
    let names: Vec<String> = named.into_iter().map(|n| n.name).collect();
    let refs = cost::references(&results);
    let scores = cost::rank_with_refs(&results, &names, batch.n_samples, w, by, refs);
    let screened = Screened {
        kept: scores.iter().take(keep).map(|s| s.candidate).collect(),
        refs,
        coarse: results,
        rollout_s,
    };
    Ok((screened, ran))
}

impl Screened {
    /// The broad set's references at the fine step under every sample, for costing the kept
    /// few's fine rollouts (`fine[j * samples + k]`: kept path `j` under sample `k`) as they
    /// would be costed unscreened: the coarse references times the median fine-over-coarse
    /// ratio over the kept paths' samples that succeeded at both (what the coarse step and the
    /// one soil row leave out, measured on the paths rolled out both ways).
    pub fn fine_refs(&self, fine: &[RolloutResult], samples: usize) -> (f32, f32) {
        let mut ratio_e = Vec::new();
        let mut ratio_p = Vec::new();
        for (j, &i) in self.kept.iter().enumerate() {
            let c = &self.coarse[i];
            if c.outcome.failed() || !(c.energy_j > 0.0 && c.path_error_ms > 0.0) {
                continue;
            }
            for f in fine[j * samples..(j + 1) * samples].iter() {
                if !f.outcome.failed() {
                    ratio_e.push(f.energy_j / c.energy_j);
                    ratio_p.push(f.path_error_ms / c.path_error_ms);
                }
            }
        }
        let med = |mut v: Vec<f32>| {
            v.sort_by(f32::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(1.0)
        };
        (self.refs.0 * med(ratio_e), self.refs.1 * med(ratio_p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On the thesis's yard, the fine ranking's best of a varied set is among the coarse
    /// screen's few: screened against every path rolled out at the fine step.
    #[test]
    fn the_coarse_screen_keeps_the_fine_best() {
        let t = Terrain::load("mars-yard").unwrap();
        let rover = Rover::p3at();
        let spec = BatchSpec::default();
        let fine = Arc::new(Plant::new(&t, &rover, &spec).unwrap());
        let coarse = Arc::new(coarse_plant(&t, &rover, &spec, &Screen::default()).unwrap());
        // Paths from (0.5, 1.5) to (5.5, 1.5) bowing north and south by up to 1 m.
        let paths: Vec<Vec<[f32; 2]>> = (0..24)
            .map(|k| {
                let bow = (k as f32 - 11.5) / 11.5;
                (0..=20)
                    .map(|i| {
                        let s = i as f32 / 20.0;
                        [0.5 + 5.0 * s, 1.5 + bow * (std::f32::consts::PI * s).sin()]
                    })
                    .collect()
            })
            .collect();
        let w = CostWeights::default();
        let (s, ran) = screen(&coarse, &paths, 4, w, RankBy::Mean, &mut Backend::Cpu).unwrap();
        assert!(ran.starts_with("cpu"), "{ran}");
        assert_eq!(s.kept.len(), 4);
        let named: Vec<NamedPath> = paths
            .iter()
            .enumerate()
            .map(|(k, p)| NamedPath {
                name: format!("f{k}"),
                points: p.clone(),
            })
            .collect();
        let batch = Batch::on(&fine, &named).unwrap();
        let names: Vec<String> = named.iter().map(|n| n.name.clone()).collect();
        let ranked = cost::rank(&batch.run_cpu(), &names, 1, w, RankBy::Mean);
        assert!(
            s.kept.contains(&ranked[0].candidate),
            "fine best {} not in the screen's {:?}",
            ranked[0].candidate,
            s.kept
        );
        assert!(s.refs.0 > 0.0 && s.refs.1 > 0.0);
    }
}
