//! Rollout-driven refinement of the candidates: the cross-entropy method (Rubinstein 1999; de
//! Boer, Kroese, Mannor and Rubinstein, "A tutorial on the cross-entropy method", 2005) over
//! the perturbation [`Shape`] (three sine-mode amplitudes and a detour height).
//!
//! Iteration 0 is the one-shot plan. Each next iteration fits a diagonal Gaussian to the shapes
//! of the elites of all rollouts so far (by the ranking's own key: mean cost, CVaR 0.9 or
//! failure probability), smoothed with the previous fit and kept above a floor so it never
//! collapses, draws a population of shapes from it (seeded), turns them into paths in the same
//! candidate space (displacement, pull-back, Clarabel QP), rolls them out and ranks everything
//! again. Costs use the energy and path-error references of iteration 0 throughout, so they
//! stay comparable, and the best candidate is the best of everything rolled out: it never gets
//! worse. Stops after the iterations asked for, or once the best has improved by less than the
//! tolerance in two iterations in a row.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::path::NamedPath;
use crate::pipeline::{PipelineError, PlanOutcome, PlanRequest, Throughput};
use crate::plan::perturb::Shape;
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, RankBy, Score};
use crate::rollout::{Batch, RolloutResult};
use crate::terrain::Terrain;

/// Knobs of the refinement.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RefineParams {
    /// Iterations including the one-shot plan (1: no refinement).
    pub iterations: usize,
    /// Candidates drawn per refining iteration.
    pub population: usize,
    /// Best candidates the distribution is refitted to.
    pub elites: usize,
    /// Stop once the best cost improved by less than this in two iterations in a row.
    pub tolerance: f32,
    /// Weight of the new fit against the previous one (1: no memory).
    pub smoothing: f32,
    /// Seed of the draws.
    pub seed: u64,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self {
            iterations: 1,
            population: 128,
            elites: 8,
            tolerance: 1e-3,
            smoothing: 0.7,
            seed: 1,
        }
    }
}

/// One iteration's figures (plan.json's `refinement`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct IterationStats {
    /// 0: the one-shot candidates.
    pub iteration: usize,
    /// Rollouts spent so far (candidates x soil samples).
    pub rollouts: usize,
    /// Candidates so far.
    pub candidates: usize,
    /// Best ranking key so far (mean cost, CVaR 0.9 or failure probability).
    pub best: f32,
    /// Mean key of the elites after this iteration.
    pub elite_mean: f32,
    /// Mean of the distribution this iteration drew from (none for iteration 0), m.
    pub mean_m: Option<[f32; 4]>,
    /// Its standard deviation, m.
    pub spread_m: Option<[f32; 4]>,
}

/// A diagonal Gaussian over shapes (modes, then detour; metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    /// Mean.
    pub mean: [f32; 4],
    /// Standard deviation.
    pub std: [f32; 4],
}

impl Gaussian {
    /// The maximum-likelihood fit to `elites`, blended with `prev` (`smoothing` of the new
    /// one), each deviation at least `floor`.
    pub fn fit(elites: &[Shape], prev: Option<&Gaussian>, smoothing: f32, floor: f32) -> Self {
        let n = elites.len().max(1) as f32;
        let mut mean = [0.0f32; 4];
        for e in elites {
            for (m, v) in mean.iter_mut().zip(e.to_array()) {
                *m += v / n;
            }
        }
        let mut std = [0.0f32; 4];
        for e in elites {
            for ((s, v), m) in std.iter_mut().zip(e.to_array()).zip(mean) {
                *s += (v - m) * (v - m) / n;
            }
        }
        let mut g = Self {
            mean,
            std: std.map(f32::sqrt),
        };
        if let Some(p) = prev {
            for k in 0..4 {
                g.mean[k] = smoothing * g.mean[k] + (1.0 - smoothing) * p.mean[k];
                g.std[k] = smoothing * g.std[k] + (1.0 - smoothing) * p.std[k];
            }
        }
        g.std = g.std.map(|s| s.max(floor));
        g
    }

    /// `n` seeded draws.
    pub fn sample(&self, n: usize, seed: u64) -> Vec<Shape> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normals: Vec<Normal<f32>> = (0..4)
            .map(|k| Normal::new(self.mean[k], self.std[k]).expect("finite deviation"))
            .collect();
        (0..n)
            .map(|_| Shape::from_array(std::array::from_fn(|k| normals[k].sample(&mut rng))))
            .collect()
    }
}

/// The one-shot plan of `req`, refined by `rp` (with `rp.iterations == 1`, the one-shot plan
/// and its single iteration's figures).
pub fn plan(
    t: &Terrain,
    req: &PlanRequest,
    rp: &RefineParams,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(PlanOutcome, Vec<IterationStats>), PipelineError> {
    rp.check(req.plan.perturb.count, req.batch.soil_samples)?;
    let out = crate::pipeline::plan(t, req, backend, progress)?;
    refine(t, req, rp, out, backend, progress)
}

impl RefineParams {
    /// The elites for a population unless told: a sixteenth of it (8 of 128; a quarter and an
    /// eighth did worse on `hfta bench --refine-study`), at least 1.
    pub fn default_elites(population: usize) -> usize {
        (population / 16).max(1)
    }

    /// At least one iteration, a population of 2 and 1 elite when refining, and all the
    /// candidates (`first` one-shot, then the populations) within
    /// [`crate::plan::MAX_CANDIDATES`] and their rollouts within
    /// [`crate::rollout::MAX_ROLLOUTS`].
    pub fn check(&self, first: usize, samples: usize) -> Result<(), crate::plan::PlanError> {
        let bad = |field, expected: String| crate::plan::PlanError::Setting { field, expected };
        if self.iterations == 0 {
            return Err(bad("iterations", "at least 1".into()));
        }
        if self.iterations > 1 && (self.population < 2 || self.elites == 0) {
            return Err(bad(
                "population",
                format!(
                    "a population of 2 or more and at least 1 elite, got {} and {}",
                    self.population, self.elites
                ),
            ));
        }
        let total = first as u128 + (self.iterations as u128 - 1) * self.population as u128;
        if total > crate::plan::MAX_CANDIDATES as u128
            || total * samples as u128 > crate::rollout::MAX_ROLLOUTS as u128
        {
            return Err(bad(
                "iterations",
                format!(
                    "at most {} candidates and {} rollouts over all iterations, got {total} \
                     candidates x {samples} soil samples",
                    crate::plan::MAX_CANDIDATES,
                    crate::rollout::MAX_ROLLOUTS
                ),
            ));
        }
        let tolerance_ok = self.tolerance.is_finite() && self.tolerance >= 0.0;
        if !(tolerance_ok && self.smoothing > 0.0 && self.smoothing <= 1.0) {
            return Err(bad(
                "tolerance",
                "a tolerance of 0 or more and a smoothing in (0, 1]".into(),
            ));
        }
        Ok(())
    }
}

/// The key a candidate ranks on, lower is better.
pub fn key(s: &Score, by: RankBy) -> f32 {
    match by {
        RankBy::Mean => s.cost_mean,
        RankBy::Cvar => s.cost_cvar90,
        RankBy::Pfail => s.p_fail + 1e-3 * s.cost_mean,
    }
}

/// Refine `out` (the one-shot plan of `req`) by `rp`; returns the plan over every candidate
/// rolled out, ranked with iteration 0's references, and the figures of each iteration.
pub fn refine(
    t: &Terrain,
    req: &PlanRequest,
    rp: &RefineParams,
    mut out: PlanOutcome,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(PlanOutcome, Vec<IterationStats>), PipelineError> {
    let samples = req.batch.soil_samples;
    let refs = cost::references(&out.results);
    let mut names: Vec<String> = out.scores.iter().map(|_| String::new()).collect();
    for s in &out.scores {
        names[s.candidate] = s.name.clone();
    }
    let rank = |results: &[RolloutResult], names: &[String]| {
        cost::rank_with_refs(results, names, samples, req.weights, req.rank_by, refs)
    };
    let floor = 0.02 * out.planned.space.frame.amplitude_m;
    let mut stats = vec![iteration_stats(
        0,
        &out.scores,
        out.results.len(),
        names.len(),
        rp,
        req.rank_by,
        None,
    )];
    let (mut dist, mut stall) = (None::<Gaussian>, 0);
    for it in 1..rp.iterations {
        let elites: Vec<Shape> = out
            .scores
            .iter()
            .filter(|s| s.p_fail < 1.0)
            .take(rp.elites)
            .map(|s| out.planned.shapes[s.candidate])
            .collect();
        if elites.is_empty() {
            break;
        }
        let g = Gaussian::fit(&elites, dist.as_ref(), rp.smoothing, floor);
        let shapes = g.sample(
            rp.population,
            rp.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ it as u64,
        );
        let t0 = Instant::now();
        let (paths, qp) = out.planned.space.paths(&shapes);
        out.times.planning_s += t0.elapsed().as_secs_f64();
        let first = names.len();
        let named = NamedPath::numbered(&format!("it{it}.cand"), first, &paths);
        let t0 = Instant::now();
        let batch = Batch::new(t, &req.rover, &named, &req.batch)?;
        out.times.batch_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (results, _) = backend.run(&batch, &mut |d, n| progress("rollouts", d, n))?;
        out.times.rollout_s += t0.elapsed().as_secs_f64();
        names.extend(named.into_iter().map(|n| n.name));
        out.results.extend(results);
        out.planned.candidates.extend(paths);
        out.planned.qp_status.extend(qp);
        out.planned.shapes.extend(shapes);
        let before = key(&out.scores[0], req.rank_by);
        out.scores = rank(&out.results, &names);
        let after = key(&out.scores[0], req.rank_by);
        stats.push(iteration_stats(
            it,
            &out.scores,
            out.results.len(),
            names.len(),
            rp,
            req.rank_by,
            Some(g),
        ));
        progress("refinement", it + 1, rp.iterations);
        dist = Some(g);
        stall = if before - after < rp.tolerance {
            stall + 1
        } else {
            0
        };
        if stall >= 2 {
            break;
        }
    }
    // One batch over every candidate, for what reads the plan afterwards (the chosen path's
    // trace, the plan file); its jobs are in the order of `results`.
    let named: Vec<NamedPath> = out
        .planned
        .candidates
        .iter()
        .zip(&names)
        .map(|(p, n)| NamedPath {
            name: n.clone(),
            points: p.clone(),
        })
        .collect();
    out.batch = Batch::new(t, &req.rover, &named, &req.batch)?;
    out.throughput = Throughput::of(&out.batch, &out.results, out.times.rollout_s);
    out.times.total_s = out.times.maps_s
        + out.times.planning_s
        + out.times.batch_s
        + out.times.rollout_s
        + out.times.rank_s;
    Ok((out, stats))
}

fn iteration_stats(
    iteration: usize,
    scores: &[Score],
    rollouts: usize,
    candidates: usize,
    rp: &RefineParams,
    by: RankBy,
    g: Option<Gaussian>,
) -> IterationStats {
    let elite: Vec<f32> = scores.iter().take(rp.elites).map(|s| key(s, by)).collect();
    IterationStats {
        iteration,
        rollouts,
        candidates,
        best: scores.first().map(|s| key(s, by)).unwrap_or(f32::NAN),
        elite_mean: elite.iter().sum::<f32>() / elite.len().max(1) as f32,
        mean_m: g.map(|g| g.mean),
        spread_m: g.map(|g| g.std),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_is_the_elites_mean_and_deviation_above_the_floor() {
        let e = [
            Shape::from_array([1.0, 0.0, 0.0, 0.0]),
            Shape::from_array([3.0, 0.0, 0.0, 2.0]),
        ];
        let g = Gaussian::fit(&e, None, 1.0, 0.1);
        assert_eq!(g.mean, [2.0, 0.0, 0.0, 1.0]);
        assert_eq!(g.std, [1.0, 0.1, 0.1, 1.0]);
        let h = Gaussian::fit(&e, Some(&g), 0.5, 0.0);
        assert_eq!(h.mean, [2.0, 0.0, 0.0, 1.0]);
        // Draws follow the fit and repeat with the seed.
        let d = g.sample(4000, 9);
        assert_eq!(d, g.sample(4000, 9));
        let m: f32 = d.iter().map(|s| s.modes_m[0]).sum::<f32>() / 4000.0;
        let v: f32 = d.iter().map(|s| (s.modes_m[0] - m).powi(2)).sum::<f32>() / 4000.0;
        assert!(
            (m - 2.0).abs() < 0.05 && (v.sqrt() - 1.0).abs() < 0.05,
            "{m} {v}"
        );
    }
}
