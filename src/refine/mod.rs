//! Rollout-driven refinement of the candidates: the cross-entropy method (Rubinstein 1999; de
//! Boer, Kroese, Mannor and Rubinstein, "A tutorial on the cross-entropy method", 2005) over
//! the perturbation [`Shape`] (six sine-mode amplitudes and a detour height), with a kernel
//! density estimate over the elites ([`ShapeKde`]) as its sampling distribution. The prior
//! draws only the three coarse modes; the estimate moves the finer three as well (their
//! bandwidth starts at its floor), so a refined path can bend where no prior draw does.
//!
//! Iteration 0 is the one-shot plan. Each next iteration takes the elites of all rollouts so
//! far (by the ranking's own key: mean cost, CVaR 0.9 or failure probability) among the
//! candidates that beat the base path (the D* path itself), by the shapes their paths took
//! after the pull-back; draws a share of its population from the estimate over them, as large
//! as the share of the elites wanted that were found, and the rest from the prior, continuing
//! the one-shot draws (so with no candidate better than the D* path, it samples on as a larger
//! one-shot plan would); turns the shapes into paths in the same candidate space
//! (displacement, pull-back, QP), rolls them out and ranks everything again. Costs use the
//! energy and path-error references of iteration 0 throughout, so they stay comparable, and the
//! best candidate is the best of everything rolled out: it never gets worse. Stops after the
//! iterations asked for, or once the best has improved by less than the tolerance in two
//! iterations in a row.

pub mod anytime;
mod budget;
pub mod choice;
mod shape_kde;
pub mod trust_region;

pub use shape_kde::ShapeKde;

use std::time::Instant;

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::path::NamedPath;
use crate::pipeline::{PipelineError, PlanOutcome, PlanRequest, Throughput, candidate_name};
use crate::plan::perturb::{self, Shape};
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, RankBy, Score};
use crate::rollout::{Batch, Plant, RolloutResult};
use crate::terrain::Terrain;

/// Knobs of the refinement.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RefineParams {
    /// Iterations including the one-shot plan (1: no refinement).
    pub iterations: usize,
    /// Candidates drawn per refining iteration.
    pub population: usize,
    /// Best candidates the distribution is fitted to (its kernels' centres).
    pub elites: usize,
    /// Stop once the best cost improved by less than this in two iterations in a row.
    pub tolerance: f32,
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
    /// Best cost so far (the statistic ranked on: CVaR 0.9 for `cvar`, else the mean).
    pub best: f32,
    /// Mean cost of the elites after this iteration.
    pub elite_mean: f32,
    /// Mean of the elites this iteration's distribution was fitted to (none for iteration 0
    /// and where none beat the base path; modes, then detour), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_m: Option<Vec<f32>>,
    /// Its spread: the kernels' bandwidth, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spread_m: Option<Vec<f32>>,
    /// Candidates of this iteration drawn from the prior rather than the distribution.
    #[serde(default)]
    pub from_prior: usize,
    /// Wall time from the start of the plan at the end of this iteration, s (anytime plans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_s: Option<f64>,
    /// Wheel-steps spent so far, coarse and fine (anytime plans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_steps: Option<u64>,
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
    plan_on(t, None, req, rp, backend, progress)
}

/// [`plan`] on a plant already built for the request ([`crate::pipeline::plan_on`]).
pub fn plan_on(
    t: &Terrain,
    plant: Option<Arc<Plant>>,
    req: &PlanRequest,
    rp: &RefineParams,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(PlanOutcome, Vec<IterationStats>), PipelineError> {
    rp.check(req.plan.perturb.count, req.batch.soil_samples)?;
    let out = crate::pipeline::plan_on(t, plant, req, backend, progress)?;
    refine(req, rp, out, backend, progress)
}

/// What a user asks a refined plan to spend: candidates of the one-shot plan, iterations,
/// and optionally the population, the elites, or a budget of rollouts in all split evenly
/// over the iterations (which then sets the candidates and the population).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineBudget {
    /// One-shot candidates.
    pub candidates: usize,
    /// Iterations, the one-shot plan included.
    pub iterations: usize,
    /// Candidates per refining iteration (default: `candidates`).
    pub population: Option<usize>,
    /// Elites (default: [`RefineParams::default_elites`]).
    pub elites: Option<usize>,
    /// Rollouts in all.
    pub budget: Option<usize>,
    /// Seed of the draws.
    pub seed: u64,
}

impl RefineBudget {
    /// The one-shot candidates and the refinement's knobs, for `samples` soil samples per
    /// candidate.
    pub fn resolve(&self, samples: usize) -> Result<(usize, RefineParams), crate::plan::PlanError> {
        let (first, population) = match self.budget {
            Some(b) => {
                let per = b / (self.iterations.max(1) * samples.max(1));
                if per < 2 {
                    return Err(crate::plan::PlanError::Setting {
                        field: "budget",
                        expected: format!(
                            "2 or more candidates per iteration; a budget of {b} over {} \
                             iterations x {samples} soil samples leaves {per}",
                            self.iterations
                        ),
                    });
                }
                (per, per)
            }
            None => (self.candidates, self.population.unwrap_or(self.candidates)),
        };
        let rp = RefineParams {
            iterations: self.iterations,
            population,
            elites: self
                .elites
                .unwrap_or(RefineParams::default_elites(population)),
            seed: self.seed,
            ..Default::default()
        };
        Ok((first, rp))
    }
}

impl RefineParams {
    /// The elites for a population unless told: a sixteenth of it, at least 1 (8 of 128; 4 and
    /// 16 did worse on `hfta bench --refine-study` over several pair seeds).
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
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(bad("tolerance", "a finite tolerance of 0 or more".into()));
        }
        Ok(())
    }
}

/// Refine `out` (the one-shot plan of `req`) by `rp`; returns the plan over every candidate
/// rolled out, ranked with iteration 0's references, and the figures of each iteration. Every
/// iteration's batch is built on the one-shot plan's plant and appended to `out.batch`, so
/// the outcome's batch holds every candidate in the order of its results.
pub fn refine(
    req: &PlanRequest,
    rp: &RefineParams,
    mut out: PlanOutcome,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(PlanOutcome, Vec<IterationStats>), PipelineError> {
    let t_refine = Instant::now();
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
        rp.elites,
        req.rank_by,
        None,
        0,
    )];
    let mut stall = 0;
    let pp = req.plan.perturb;
    let mut next_prior = pp.count;
    for it in 1..rp.iterations {
        let elites = elites(&out, rp.elites, req.rank_by);
        let kde = ShapeKde::fit(&elites, floor);
        let fitted = rp.population * elites.len() / rp.elites;
        let mut shapes = kde.as_ref().map_or_else(Vec::new, |k| {
            k.sample(
                fitted,
                rp.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ it as u64,
            )
        });
        let from_prior = rp.population - shapes.len();
        let frame = &out.planned.space.frame;
        shapes.extend((next_prior..next_prior + from_prior).map(|k| perturb::prior(frame, &pp, k)));
        next_prior += from_prior;
        let t0 = Instant::now();
        let made = out.planned.space.paths(&shapes);
        out.times.planning_s += t0.elapsed().as_secs_f64();
        let first = names.len();
        let named: Vec<NamedPath> = (first..)
            .zip(&made.paths)
            .map(|(k, p)| NamedPath {
                name: candidate_name(it, k),
                points: p.clone(),
            })
            .collect();
        let t0 = Instant::now();
        let batch = Batch::on(&out.batch.plant, &named)?;
        out.times.batch_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (results, _) = backend.run(&batch, &mut |d, n| progress("rollouts", d, n))?;
        out.times.rollout_s += t0.elapsed().as_secs_f64();
        names.extend(named.into_iter().map(|n| n.name));
        out.batch.append(batch);
        out.results.extend(results);
        out.planned.candidates.extend(made.paths);
        out.planned.qp_status.extend(made.qp_status);
        out.planned.shapes.extend(made.shapes);
        let before = out.scores[0].key(req.rank_by);
        out.scores = rank(&out.results, &names);
        let after = out.scores[0].key(req.rank_by);
        stats.push(iteration_stats(
            it,
            &out.scores,
            out.results.len(),
            rp.elites,
            req.rank_by,
            kde.as_ref(),
            from_prior,
        ));
        progress("refinement", it + 1, rp.iterations);
        stall = if !after.improves_on(&before, rp.tolerance) {
            stall + 1
        } else {
            0
        };
        if stall >= 2 {
            break;
        }
    }
    out.throughput = Throughput::of(&out.batch, &out.results, out.times.rollout_s);
    out.times.total_s += t_refine.elapsed().as_secs_f64();
    Ok((out, stats))
}

/// The figures after `iteration` from the ranking so far (`scores`, best first, over
/// `rollouts` rollouts): best, the mean of the best `elites`, the distribution drawn from.
/// The cross-entropy loop and the anytime plan share it (the latter adds its wall time).
pub(crate) fn iteration_stats(
    iteration: usize,
    scores: &[Score],
    rollouts: usize,
    elites: usize,
    by: RankBy,
    kde: Option<&ShapeKde>,
    from_prior: usize,
) -> IterationStats {
    let elite: Vec<f32> = scores.iter().take(elites).map(|s| s.cost(by)).collect();
    IterationStats {
        iteration,
        rollouts,
        candidates: scores.len(),
        best: scores.first().map_or(f32::NAN, |s| s.cost(by)),
        elite_mean: elite.iter().sum::<f32>() / elite.len().max(1) as f32,
        mean_m: kde.map(|k| k.mean_m().to_vec()),
        spread_m: kde.map(|k| k.bandwidth_m.to_vec()),
        from_prior,
        wall_s: None,
        wheel_steps: None,
    }
}

/// The shapes the best `n` candidates took, among those that beat the base path (candidate 0,
/// the D* path itself) and do not always fail.
fn elites(out: &PlanOutcome, n: usize, by: RankBy) -> Vec<Shape> {
    let base = out
        .scores
        .iter()
        .find(|s| s.candidate == 0)
        .map(|s| s.key(by));
    out.scores
        .iter()
        .filter(|s| s.p_fail < 1.0 && base.is_none_or(|b| s.key(by) < b))
        .take(n)
        .map(|s| out.planned.shapes[s.candidate])
        .collect()
}
