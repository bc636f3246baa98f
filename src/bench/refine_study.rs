//! The refinement against the one-shot plan, over seeded random start/goal pairs on the
//! shipped terrains with both rovers: the best cost of each, both ranked against the one-shot
//! plan's references (so the two compare). The contender is the cross-entropy refinement at
//! an equal count of rollouts, or the anytime plan ([`crate::refine::anytime`]) at the
//! one-shot plan's own wall time or wheel-steps.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::pipeline::{PipelineError, PlanOutcome, PlanRequest};
use crate::refine::anytime::{AnytimeParams, Budget};
use crate::refine::{self, IterationStats, RefineParams};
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
    /// Wall time of the one-shot plan, s.
    pub one_shot_s: f64,
    /// Wall time of the refined plan, s.
    pub refined_s: f64,
    /// Wall time at which the refined plan first matched the one-shot plan's best, s (anytime
    /// plans; none where it never did).
    pub matched_at_s: Option<f64>,
    /// Runs of each plan the figures are the medians of ([`study`]'s `repeats`).
    pub runs: usize,
}

/// The study's verdict over its pairs.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Summary {
    /// Pairs.
    pub pairs: usize,
    /// Pairs where the refined plan's best is lower.
    pub lower: usize,
    /// Pairs where it is higher.
    pub higher: usize,
    /// Pairs where it is higher by more than 0.5%.
    pub higher_half_pct: usize,
    /// The largest loss, as a share of the one-shot cost (0 when none).
    pub worst_loss: f32,
    /// Median improvement (positive: lower cost).
    pub median_gain: f32,
    /// Median of the refined plan's wall time over the one-shot plan's.
    pub median_time_ratio: f64,
    /// Median over the pairs of the time at which the refined plan matched the one-shot
    /// plan's best, over the one-shot plan's time (a pair never matched counts as infinite).
    pub median_match_ratio: Option<f64>,
}

impl Summary {
    /// Over `rows`.
    pub fn of(rows: &[PairResult]) -> Self {
        let gains: Vec<f64> = rows.iter().map(|r| r.improvement() as f64).collect();
        let matched = rows.iter().any(|r| r.matched_at_s.is_some());
        Self {
            pairs: rows.len(),
            lower: rows.iter().filter(|r| r.refined < r.one_shot).count(),
            higher: rows.iter().filter(|r| r.refined > r.one_shot).count(),
            higher_half_pct: rows.iter().filter(|r| r.improvement() < -0.005).count(),
            worst_loss: rows.iter().map(|r| -r.improvement()).fold(0.0, f32::max),
            median_gain: median(gains) as f32,
            median_time_ratio: median(
                rows.iter()
                    .map(|r| r.refined_s / r.one_shot_s.max(1e-9))
                    .collect(),
            ),
            median_match_ratio: matched.then(|| {
                median(
                    rows.iter()
                        .map(|r| {
                            r.matched_at_s
                                .map_or(f64::INFINITY, |m| m / r.one_shot_s.max(1e-9))
                        })
                        .collect(),
                )
            }),
        }
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "  refined lower on {} of {} pairs ({:.1}%), higher on {} ({} by more than 0.5%, worst {:.2}%); median improvement {:.1}%",
            self.lower,
            self.pairs,
            100.0 * self.lower as f64 / self.pairs.max(1) as f64,
            self.higher,
            self.higher_half_pct,
            100.0 * self.worst_loss,
            100.0 * self.median_gain
        )?;
        write!(
            f,
            "  wall time: refined over one-shot, median {:.2}",
            self.median_time_ratio
        )?;
        if let Some(m) = self.median_match_ratio {
            write!(
                f,
                "; matched the one-shot best at a median {m:.2} of its time"
            )?;
        }
        writeln!(f)
    }
}

/// What the one-shot plan is held against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Contender {
    /// The cross-entropy refinement, `iterations` of `per_iteration` candidates, against a
    /// one-shot plan of all of them.
    Cem {
        /// Iterations, the first included.
        iterations: usize,
        /// Candidates per iteration.
        per_iteration: usize,
    },
    /// The anytime plan against a one-shot plan of `candidates`, with the one-shot plan's
    /// wall time (`wall: true`) or its wheel-steps as its budget.
    Anytime {
        /// One-shot candidates.
        candidates: usize,
        /// Equal wall time (else equal wheel-steps).
        wall: bool,
    },
}

impl PairResult {
    /// Relative improvement of the refined plan (positive: lower cost).
    pub fn improvement(&self) -> f32 {
        (self.one_shot - self.refined) / self.one_shot.abs().max(1e-6)
    }
}

impl Contender {
    /// Candidates of the one-shot plan it is held against.
    pub fn one_shot_candidates(&self) -> usize {
        match *self {
            Contender::Cem {
                iterations,
                per_iteration,
            } => iterations * per_iteration,
            Contender::Anytime { candidates, .. } => candidates,
        }
    }
}

/// The long diagonals the refinement once lost on (rocky8, plan seeds 1-3): terrain, start,
/// goal.
pub const DIAGONALS: [(&str, [f32; 2], [f32; 2]); 2] = [
    ("bump-turns", [2.0, 2.0], [17.0, 18.0]),
    ("rough-field", [2.0, 2.0], [21.0, 13.0]),
];

/// [`DIAGONALS`] with plan seeds 1-3: the one-shot plan against `contender`, under
/// `soil_samples` soil samples, each plan run `repeats` times ([`study`]).
pub fn diagonals(
    contender: Contender,
    soil_samples: usize,
    repeats: usize,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&PairResult),
) -> Result<Vec<PairResult>, PipelineError> {
    let mut out = Vec::new();
    for (name, start, goal) in DIAGONALS {
        let t = Terrain::load(name).expect("a shipped terrain");
        for seed in 1..=3 {
            let mut req = crate::bench::hfta512_request(contender.one_shot_candidates())
                .seed(seed)
                .soil_samples(soil_samples);
            (req.start, req.goal) = (start, goal);
            let one = crate::pipeline::plan(&t, &req, backend, &mut |_, _, _| {})?;
            let r = compare(&t, &req, one, contender, repeats, backend)?;
            progress(&r);
            out.push(r);
        }
    }
    Ok(out)
}

/// `pairs` seeded pairs (over [`CASES`] in turn): the one-shot plan against `contender`,
/// under `soil_samples` soil samples. Each plan runs `repeats` times and a pair's figures are
/// the medians: the one-shot plan's wall time (its rollouts are the same every run), which is
/// the anytime plan's budget, and the refined plan's best cost, wall time and time matched.
/// On a shared box a single run's wall time drifts by up to half, and so does the budget.
pub fn study(
    pairs: usize,
    seed: u64,
    contender: Contender,
    soil_samples: usize,
    repeats: usize,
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
            let mut req = crate::bench::hfta512_request(contender.one_shot_candidates())
                .soil_samples(soil_samples);
            (req.start, req.goal, req.rover) = (start, goal, rover.clone());
            match crate::pipeline::plan(t, &req, backend, &mut |_, _, _| {}) {
                Ok(one) => break (req, one),
                Err(PipelineError::Plan(_)) if tries < 100 => continue,
                Err(e) => return Err(e),
            }
        };
        let r = compare(t, &req, one, contender, repeats, backend)?;
        progress(&r);
        out.push(r);
    }
    Ok(out)
}

/// `one` (the one-shot plan of `req`) against `contender` on the same request, each run
/// `repeats` times (`one` is the first of the one-shot plan's): the medians.
fn compare(
    t: &Terrain,
    req: &PlanRequest,
    one: PlanOutcome,
    contender: Contender,
    repeats: usize,
    backend: &mut Backend,
) -> Result<PairResult, PipelineError> {
    let repeats = repeats.max(1);
    let refs = cost::references(&one.results);
    let one_best = best_of(&one.results, req, refs);
    let mut one_s = vec![one.times.total_s];
    for _ in 1..repeats {
        let again = crate::pipeline::plan(t, req, backend, &mut |_, _, _| {})?;
        one_s.push(again.times.total_s);
    }
    let one_shot_s = median(one_s);
    let (mut costs, mut times, mut matched) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..repeats {
        let (refined, stats) = run_contender(t, req, &one, one_shot_s, contender, backend)?;
        costs.push(best_of(&refined.results, req, refs) as f64);
        times.push(refined.times.total_s);
        // Never matched counts as later than any time.
        matched.push(matched_at(&refined, &stats, req, refs, one_best).unwrap_or(f64::INFINITY));
    }
    let matched_at_s = Some(median(matched)).filter(|m| m.is_finite());
    Ok(PairResult {
        terrain: t.name.clone(),
        rover: req.rover.name.clone(),
        start: req.start,
        goal: req.goal,
        one_shot: one_best,
        refined: median(costs) as f32,
        one_shot_s,
        refined_s: median(times),
        matched_at_s,
        runs: repeats,
    })
}

/// The middle value (the upper of the two middle ones for an even count; NaN for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// One run of `contender` against `one` (the one-shot plan of `req`, its wall time taken as
/// `one_shot_s`).
fn run_contender(
    t: &Terrain,
    req: &PlanRequest,
    one: &PlanOutcome,
    one_shot_s: f64,
    contender: Contender,
    backend: &mut Backend,
) -> Result<(PlanOutcome, Vec<IterationStats>), PipelineError> {
    match contender {
        Contender::Cem {
            iterations,
            per_iteration,
        } => {
            let mut small = req.clone();
            small.plan.perturb.count = per_iteration;
            let rp = RefineParams {
                iterations,
                population: per_iteration,
                elites: RefineParams::default_elites(per_iteration),
                // Stop only when nothing improves at all (spending less than the budget).
                tolerance: 0.0,
                seed: req.plan.perturb.seed,
            };
            refine::plan(t, &small, &rp, backend, &mut |_, _, _| {})
        }
        Contender::Anytime { wall, .. } => {
            let budget = if wall {
                Budget::WallS(one_shot_s)
            } else {
                Budget::WheelSteps(one.batch.wheel_steps(&one.results))
            };
            let mut ap = AnytimeParams::new(budget);
            ap.seed = req.plan.perturb.seed;
            let (o, s, _) = refine::anytime::plan(t, req, &ap, backend, &mut |_, _, _| {})?;
            Ok((o, s))
        }
    }
}

/// The wall time of the first iteration whose candidates so far (the first
/// `stats.candidates`, in the order of their rollouts) match `target` against `refs`.
fn matched_at(
    out: &PlanOutcome,
    stats: &[IterationStats],
    req: &PlanRequest,
    refs: (f32, f32),
    target: f32,
) -> Option<f64> {
    stats.iter().find_map(|s| {
        let prefix = &out.results[..s.candidates * req.batch.soil_samples];
        (best_of(prefix, req, refs) <= target)
            .then_some(s.wall_s)
            .flatten()
    })
}

/// The best cost of `results` (candidate-major, the request's soil samples per candidate)
/// against `refs`, by the request's ranking: the figure the study compares.
pub fn best_of(
    results: &[crate::rollout::RolloutResult],
    req: &PlanRequest,
    refs: (f32, f32),
) -> f32 {
    let names: Vec<String> = (0..results.len() / req.batch.soil_samples)
        .map(|k| k.to_string())
        .collect();
    let scores = cost::rank_with_refs(
        results,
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

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn the_median_is_the_middle_run_whatever_the_order() {
        assert_eq!(median(vec![0.3, 0.1, 0.2]), 0.2);
        assert_eq!(
            median(vec![f64::INFINITY, 0.5, f64::INFINITY]),
            f64::INFINITY
        );
        assert_eq!(median(vec![0.5, f64::INFINITY, 0.4]), 0.5);
        assert_eq!(median(vec![0.7]), 0.7);
        assert!(median(vec![]).is_nan());
    }
}
