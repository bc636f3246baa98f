//! The refinement against the one-shot plan at equal rollout budget, over seeded random
//! start/goal pairs on the shipped terrains with both rovers: the best cost of each, both
//! ranked against the one-shot plan's references (so the two compare).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::pipeline::{PipelineError, PlanOutcome, PlanRequest};
use crate::refine::{self, RefineParams};
use crate::rollout::Rover;
use crate::rollout::backend::Backend;
use crate::rollout::cost;
use crate::terrain::Terrain;

/// Terrains and rovers the pairs are drawn on, in turn.
pub const CASES: [(&str, &str); 5] = [
    ("hemisphere", "rocky8"),
    ("bump-turns", "rocky8"),
    ("rough-field", "rocky8"),
    ("rough-field", "p3at"),
    ("mars-yard", "p3at"),
];

/// One pair's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct PairResult {
    /// Terrain.
    pub terrain: String,
    /// Rover.
    pub rover: String,
    /// Start, m.
    pub start: [f32; 2],
    /// Goal, m.
    pub goal: [f32; 2],
    /// Best cost of the one-shot plan.
    pub one_shot: f32,
    /// Best cost of the refined plan, against the same references.
    pub refined: f32,
}

impl PairResult {
    /// Relative improvement of the refined plan (positive: lower cost).
    pub fn improvement(&self) -> f32 {
        (self.one_shot - self.refined) / self.one_shot.abs().max(1e-6)
    }
}

/// `pairs` seeded pairs (over [`CASES`] in turn): the one-shot plan with `iterations x
/// per_iteration` candidates against `iterations` iterations of `per_iteration`.
pub fn study(
    pairs: usize,
    seed: u64,
    iterations: usize,
    per_iteration: usize,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&PairResult),
) -> Result<Vec<PairResult>, PipelineError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    let terrains: Vec<Terrain> = CASES
        .iter()
        .map(|(t, _)| Terrain::load(t).expect("a shipped terrain"))
        .collect();
    for k in 0..pairs {
        let c = k % CASES.len();
        let (t, rover) = (
            &terrains[c],
            Rover::load(CASES[c].1).expect("a rover preset"),
        );
        // Draw until the planner accepts the pair (start and goal clear of obstacles).
        let mut tries = 0;
        let (req, one) = loop {
            tries += 1;
            let (start, goal) = random_pair(t, &mut rng);
            let mut req = crate::bench::hfta512_request(iterations * per_iteration);
            (req.start, req.goal, req.rover) = (start, goal, rover.clone());
            match crate::pipeline::plan(t, &req, backend, &mut |_, _, _| {}) {
                Ok(one) => break (req, one),
                Err(PipelineError::Plan(_)) if tries < 100 => continue,
                Err(e) => return Err(e),
            }
        };
        let mut small = req.clone();
        small.plan.perturb.count = per_iteration;
        let rp = RefineParams {
            iterations,
            population: per_iteration,
            elites: RefineParams::default_elites(per_iteration),
            // Stop only when nothing improves at all (spending less than the budget).
            tolerance: 0.0,
            ..Default::default()
        };
        let (refined, _) = refine::plan(t, &small, &rp, backend, &mut |_, _, _| {})?;
        let refs = cost::references(&one.results);
        let r = PairResult {
            terrain: t.name.clone(),
            rover: rover.name.clone(),
            start: req.start,
            goal: req.goal,
            one_shot: best(&one, &req, refs),
            refined: best(&refined, &req, refs),
        };
        progress(&r);
        out.push(r);
    }
    Ok(out)
}

/// The best cost (the statistic ranked on) of a plan's rollouts against `refs`.
fn best(out: &PlanOutcome, req: &PlanRequest, refs: (f32, f32)) -> f32 {
    let names: Vec<String> = (0..out.results.len() / req.batch.soil_samples)
        .map(|k| k.to_string())
        .collect();
    let scores = cost::rank_with_refs(
        &out.results,
        &names,
        req.batch.soil_samples,
        req.weights,
        req.rank_by,
        refs,
    );
    scores[0].cost(req.rank_by)
}

/// A start and a goal inside the map (15% margin), at least 40% of its smaller side apart.
fn random_pair(t: &Terrain, rng: &mut ChaCha8Rng) -> ([f32; 2], [f32; 2]) {
    let [x0, y0, x1, y1] = t.height.extent_w();
    let (mx, my) = (0.15 * (x1 - x0), 0.15 * (y1 - y0));
    let min_d = 0.4 * (x1 - x0).min(y1 - y0);
    loop {
        let mut p = || {
            [
                rng.random_range(x0 + mx..x1 - mx),
                rng.random_range(y0 + my..y1 - my),
            ]
        };
        let (a, b) = (p(), p());
        if crate::path::dist(a, b) >= min_d {
            return (a, b);
        }
    }
}
