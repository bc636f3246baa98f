//! The anytime plan (`hfta plan --time-budget S`, `--step-budget N`): multi-fidelity screening
//! of a broad prior, then a refinement that keeps exploring, within a budget of wall time or
//! wheel-steps rather than of rollouts.
//!
//! 1. **Screen.** The prior's draws (the one-shot plan's, in its order: draw `k` is the same
//!    shape in both) are rolled out at a coarse step ([`AnytimeParams::screen_dt_s`]) under one
//!    soil row (the nominal soil), in chunks, until [`AnytimeParams::screen_share`] of the
//!    budget is spent. The time-step study (`hfta bench --dt-study`) is why a coarse ranking
//!    can stand in for the fine one: energy is off by a median 1.2% at 0.08 s.
//! 2. **Keep.** The screen's best [`AnytimeParams::keep`] by the ranking's key are rolled out
//!    at the plan's step under every soil sample. Only these fine rollouts are ranked and
//!    written; they are costed against the screened set's references carried to the fine step
//!    ([`Screened::fine_refs`]), so the weighting of energy against path error is the broad
//!    prior's, as in a one-shot plan of that size.
//! 3. **Refine until the budget is spent.** Each iteration draws a population: most from a
//!    kernel density estimate over the shapes of the best fine candidates (the cross-entropy
//!    method, [`super::ShapeKde`]), a share from the prior, continuing its draws (so the plan
//!    keeps exploring basins the estimate has not seen); screens the population at the coarse
//!    step and promotes its best few to the fine step. Beside them, a few shapes drawn close
//!    around the best fine candidate go to the fine step directly: a trust region
//!    ([`AnytimeParams::polish`]) whose radius halves when it finds nothing better, since the
//!    coarse step cannot rank such near neighbours. An iteration is started only when the
//!    last one's cost still fits in what is left, so a time budget is overrun by at most the
//!    spread of one iteration's time.
//! 4. **The tail.** When a whole iteration no longer fits, the trust region alone runs on
//!    (its draws at the plan's step, no population) while its last round's cost fits.
//!
//! The best candidate is the best of every fine rollout: what was found never gets worse.

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use super::budget::Spend;
pub use super::budget::{Budget, Screening};
use super::trust_region::{Moved, TrustRegion};
use super::{IterationStats, ShapeKde};
use crate::path::NamedPath;
use crate::pipeline::{
    PipelineError, PlanOutcome, PlanRequest, StageTimes, Throughput, candidate_name,
};
use crate::plan::PlanError;
use crate::plan::candidates::{CandidateSpace, Candidates};
use crate::plan::perturb::{self, Shape};
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, Score};
use crate::rollout::screen::{self, Screen, Screened};
use crate::rollout::{Batch, Plant, RolloutResult};
use crate::terrain::Terrain;

/// The most candidates one anytime plan screens (16 one-shot plans' worth of the largest).
pub const MAX_SCREENED: usize = 16 * crate::plan::MAX_CANDIDATES;

/// The share of a wall-time budget an anytime plan waits for an `auto` backend still being
/// acquired before it runs on the CPU instead.
pub const ACQUIRE_SHARE: f64 = 0.2;

/// Knobs of the anytime plan.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct AnytimeParams {
    /// What may be spent.
    pub budget: Budget,
    /// Step of the screening rollouts, s.
    pub screen_dt_s: f32,
    /// Share of the budget spent screening the prior before any fine rollout.
    pub screen_share: f32,
    /// Prior draws of the first screening batch (the later ones are sized by its cost).
    pub chunk: usize,
    /// The screen's best rolled out at the plan's step.
    pub keep: usize,
    /// Candidates drawn per refining iteration (screened coarsely).
    pub population: usize,
    /// Of them, the share drawn from the prior rather than the estimate.
    pub prior_share: f32,
    /// Of them, the best by the coarse screen promoted to the plan's step.
    pub promote: usize,
    /// Best fine candidates the estimate is fitted to.
    pub elites: usize,
    /// Shapes drawn per iteration around the best fine candidate ([`TrustRegion`]), rolled
    /// out at the plan's step directly. 0: none.
    pub polish: usize,
    /// The trust region's first radius (its draws' standard deviation per parameter), as a
    /// share of the prior's amplitude.
    pub polish_radius: f32,
    /// Seed of the estimate's draws (the prior's seed is the plan's).
    pub seed: u64,
}

impl AnytimeParams {
    /// The defaults for `budget`.
    pub fn new(budget: Budget) -> Self {
        Self {
            budget,
            screen_dt_s: Screen::default().dt_s,
            screen_share: 0.3,
            chunk: 64,
            keep: 32,
            population: 64,
            prior_share: 0.25,
            promote: 16,
            elites: 8,
            polish: 8,
            polish_radius: 0.05,
            seed: 1,
        }
    }

    /// A budget that is positive and finite, shares within (0, 1), counts of at least one.
    pub fn check(&self) -> Result<(), PlanError> {
        let bad = |field, expected: &str| PlanError::Setting {
            field,
            expected: expected.into(),
        };
        match self.budget {
            Budget::WallS(s) if !(s.is_finite() && s > 0.0 && s <= 86_400.0) => {
                return Err(bad("time budget", "between 0 and 86400 s"));
            }
            Budget::WheelSteps(0) => return Err(bad("step budget", "at least 1 wheel-step")),
            _ => {}
        }
        let shares = self.screen_share > 0.0
            && self.screen_share < 1.0
            && (0.0..=1.0).contains(&self.prior_share);
        if !shares {
            return Err(bad("screen share", "shares between 0 and 1"));
        }
        if !(self.polish_radius > 0.0 && self.polish_radius <= 1.0) {
            return Err(bad("trust region", "a radius in (0, 1] of the amplitude"));
        }
        if [
            self.chunk,
            self.keep,
            self.population,
            self.promote,
            self.elites,
        ]
        .contains(&0)
        {
            return Err(bad("population", "counts of at least 1"));
        }
        Ok(())
    }
}

/// Candidates made from shapes and rolled out, in the order of their rollouts.
#[derive(Default)]
struct Rolled {
    named: Vec<NamedPath>,
    batch: Option<Batch>,
    results: Vec<RolloutResult>,
    made: Candidates,
}

impl Rolled {
    fn push(
        &mut self,
        named: Vec<NamedPath>,
        batch: Batch,
        results: Vec<RolloutResult>,
        made: Candidates,
    ) {
        match &mut self.batch {
            Some(b) => b.append(batch),
            None => self.batch = Some(batch),
        }
        self.named.extend(named);
        self.results.extend(results);
        self.made.paths.extend(made.paths);
        self.made.qp_status.extend(made.qp_status);
        self.made.shapes.extend(made.shapes);
    }

    /// Ranked against `refs` under `samples` soil rows.
    fn rank(&self, samples: usize, req: &PlanRequest, refs: (f32, f32)) -> Vec<Score> {
        let names: Vec<String> = self.named.iter().map(|n| n.name.clone()).collect();
        cost::rank_with_refs(
            &self.results,
            &names,
            samples,
            req.weights,
            req.rank_by,
            refs,
        )
    }

    /// The candidates at `idx`, and their names.
    fn pick(&self, idx: &[usize]) -> (Candidates, Vec<String>) {
        let made = Candidates {
            paths: idx.iter().map(|&i| self.made.paths[i].clone()).collect(),
            qp_status: idx.iter().map(|&i| self.made.qp_status[i]).collect(),
            shapes: idx.iter().map(|&i| self.made.shapes[i]).collect(),
        };
        (
            made,
            idx.iter().map(|&i| self.named[i].name.clone()).collect(),
        )
    }
}

/// Where a plan rolls its candidates out, and what it has spent.
struct Roller<'a> {
    space: CandidateSpace,
    coarse: Arc<Plant>,
    fine: Arc<Plant>,
    spend: Spend,
    times: StageTimes,
    screening: Screening,
    budget: Budget,
    backend: &'a mut Backend,
    progress: &'a mut dyn FnMut(&str, usize, usize),
}

impl Roller<'_> {
    /// `shapes` made into candidates named `names`, rolled out at the coarse step and appended
    /// to `into`.
    fn coarse(
        &mut self,
        into: &mut Rolled,
        shapes: &[Shape],
        names: Vec<String>,
    ) -> Result<(), PipelineError> {
        let t0 = Instant::now();
        let made = self.space.paths(shapes);
        self.times.planning_s += t0.elapsed().as_secs_f64();
        let named = named(names, &made.paths);
        let t0 = Instant::now();
        let batch = Batch::on(&self.coarse, &named)?;
        let (results, _) = self.backend.run(&batch, &mut |_, _| {})?;
        let dt = t0.elapsed().as_secs_f64();
        self.times.rollout_s += dt;
        self.screening.coarse_rollout_s += dt;
        let steps = batch.wheel_steps(&results);
        self.spend.steps += steps;
        self.screening.coarse_wheel_steps += steps;
        self.screening.screened += shapes.len();
        self.report();
        into.push(named, batch, results, made);
        Ok(())
    }

    /// `made` (named `names`) rolled out at the plan's step under every soil row, appended to
    /// `fine`.
    fn fine(
        &mut self,
        fine: &mut Rolled,
        made: Candidates,
        names: Vec<String>,
    ) -> Result<(), PipelineError> {
        let t0 = Instant::now();
        let named = named(names, &made.paths);
        let batch = Batch::on(&self.fine, &named)?;
        self.times.batch_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (results, _) = self.backend.run(&batch, &mut |_, _| {})?;
        self.times.rollout_s += t0.elapsed().as_secs_f64();
        let steps = batch.wheel_steps(&results);
        self.spend.steps += steps;
        self.screening.fine_wheel_steps += steps;
        fine.push(named, batch, results, made);
        self.report();
        Ok(())
    }

    /// The budget spent so far, in thousandths, as the `budget` stage's progress.
    fn report(&mut self) {
        let done = (1e3 * self.spend.fraction(self.budget)).clamp(0.0, 1e3) as usize;
        (self.progress)("budget", done, 1000);
    }
}

/// Plan `req` from its start to its goal within `ap`'s budget (`req.plan.perturb.count` is not
/// used: the budget sets how many candidates are drawn).
pub fn plan(
    t: &Terrain,
    req: &PlanRequest,
    ap: &AnytimeParams,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(PlanOutcome, Vec<IterationStats>, Screening), PipelineError> {
    ap.check()?;
    let spend = Spend {
        t0: Instant::now(),
        steps: 0,
    };
    let mut times = StageTimes::default();
    let mut pp = req.plan_params();
    pp.perturb.count = 1;
    let (m, mut planned) = crate::pipeline::maps_and_route(t, req, &pp, &mut times, progress)?;
    // A backend still being acquired (beside the maps and D*) is waited for here, not inside
    // the first chunk whose time sets how many the screen draws; on a clock, an `auto` one only
    // until a share of the budget has gone (probing for a GPU that is not there took 70-90 ms
    // on the development box, more than a short budget, before `auto` learned to skip machines
    // with no GPU device node), and the plan then runs on the CPU.
    let mut on_cpu = Backend::Cpu;
    let backend = match ap.budget {
        Budget::WallS(s) => {
            let deadline = spend.t0 + std::time::Duration::from_secs_f64(ACQUIRE_SHARE * s);
            match backend.resolve_by(deadline)? {
                true => backend,
                false => &mut on_cpu,
            }
        }
        Budget::WheelSteps(_) => {
            backend.resolve()?;
            backend
        }
    };
    let t0 = Instant::now();
    let fine_plant = Arc::new(Plant::new(t, &req.rover, &req.batch)?);
    let screen = Screen {
        keep: ap.keep,
        dt_s: ap.screen_dt_s,
    };
    let coarse_plant = Arc::new(screen::coarse_plant(t, &req.rover, &req.batch, &screen)?);
    times.batch_s = t0.elapsed().as_secs_f64();
    let (by, samples) = (req.rank_by, req.batch.soil_samples);
    let mut roller = Roller {
        space: planned.space.clone(),
        coarse: coarse_plant,
        fine: fine_plant,
        spend,
        times,
        screening: Screening {
            budget: Some(ap.budget),
            dt_s: ap.screen_dt_s,
            soil_rows: 1,
            ..Default::default()
        },
        budget: ap.budget,
        backend,
        progress,
    };
    let prior = |k: usize, space: &CandidateSpace| perturb::prior(&space.frame, &pp.perturb, k);

    // 1. The prior, screened coarsely: a first chunk of its draws to measure what one costs,
    //    then as many as the screen's share has room for in one batch (a batch's slowest
    //    lanes set its time, so a few large batches use the lanes better than many small).
    let mut next_prior = 0;
    let mut screened = Rolled::default();
    let mut per_candidate: Option<f64> = None;
    loop {
        let before = roller.spend.fraction(ap.budget);
        let room = ap.screen_share as f64 - before;
        let n = match per_candidate {
            None => ap.chunk,
            Some(p) => {
                let fits = (room / p).floor().min(1e6) as usize;
                fits.min(crate::plan::MAX_CANDIDATES - next_prior) / 8 * 8
            }
        };
        if per_candidate.is_some() && n < 8 {
            break;
        }
        let shapes: Vec<Shape> = (next_prior..next_prior + n)
            .map(|k| prior(k, &roller.space))
            .collect();
        let names = (next_prior..next_prior + n)
            .map(|k| candidate_name(0, k))
            .collect();
        roller.coarse(&mut screened, &shapes, names)?;
        next_prior += n;
        per_candidate = Some((roller.spend.fraction(ap.budget) - before).max(1e-9) / n as f64);
    }
    let refs_coarse = cost::references(&screened.results);
    let kept: Vec<usize> = screened
        .rank(1, req, refs_coarse)
        .iter()
        .take(ap.keep)
        .map(|s| s.candidate)
        .collect();

    // 2. The screen's best at the plan's step.
    let mut fine = Rolled::default();
    let (made, names) = screened.pick(&kept);
    roller.fine(&mut fine, made, names)?;
    let refs = Screened {
        kept,
        refs: refs_coarse,
        coarse: screened.results,
        rollout_s: 0.0,
    }
    .fine_refs(&fine.results, samples);
    let mut scores = fine.rank(samples, req, refs);
    let mut stats = vec![stats_of(0, &scores, &fine, ap, by, None, 0, &roller.spend)];

    // 3. Refine while the last iteration's cost still fits.
    let amplitude_m = roller.space.frame.amplitude_m;
    let floor = 0.02 * amplitude_m;
    let mut region = TrustRegion::new(ap.polish_radius);
    let mut stalled = 0u32;
    let mut it = 0;
    let mut last_cost = 0.0;
    let mut last_fine_cost = 0.0;
    loop {
        let before = roller.spend.fraction(ap.budget);
        // Stop when the next iteration would not fit, when the last spent nothing (every
        // rollout ended at its first step: a budget of wheel-steps would never run out), or
        // at the candidate bounds.
        let spent_nothing = it > 0 && last_cost <= 0.0;
        let whole_fits = before + last_cost <= 1.0;
        // Once a whole iteration no longer fits, what is left goes to rounds of the trust
        // region alone (no population), while the last fine batch's cost still fits: at
        // equal wall time an anytime plan had left a median 6% of its budget unspent.
        let polish_only = !whole_fits
            && it > 0
            && ap.polish > 0
            && scores[0].p_fail < 1.0
            && last_fine_cost > 0.0
            && before + last_fine_cost <= 1.0;
        if !(whole_fits || polish_only)
            || spent_nothing
            || fine.named.len() + ap.promote > crate::plan::MAX_CANDIDATES
            || roller.screening.screened + ap.population > MAX_SCREENED
        {
            break;
        }
        it += 1;
        let kde = match polish_only {
            true => None,
            false => {
                let elite_shapes: Vec<Shape> = scores
                    .iter()
                    .filter(|s| s.p_fail < 1.0)
                    .take(ap.elites)
                    .map(|s| fine.made.shapes[s.candidate])
                    .collect();
                ShapeKde::fit(&elite_shapes, floor)
            }
        };
        // The prior's share doubles with every iteration that found nothing better (the
        // estimate has settled in its basin: look elsewhere) and falls back on a gain.
        let share = (ap.prior_share * (1u32 << stalled.min(8)) as f32).min(1.0);
        let population = if polish_only { 0 } else { ap.population };
        let n_prior = match &kde {
            Some(_) => (population as f32 * share).round() as usize,
            None => population,
        };
        let mut names: Vec<String> = (0..population - n_prior)
            .map(|j| candidate_name(it, roller.screening.screened + j))
            .collect();
        names.extend((next_prior..next_prior + n_prior).map(|k| candidate_name(0, k)));
        let mut shapes = kde.as_ref().map_or_else(Vec::new, |k| {
            k.sample(
                population - n_prior,
                ap.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ it as u64,
            )
        });
        shapes.extend((next_prior..next_prior + n_prior).map(|k| prior(k, &roller.space)));
        next_prior += n_prior;
        let mut pop = Rolled::default();
        if !shapes.is_empty() {
            roller.coarse(&mut pop, &shapes, names)?;
        }
        let up: Vec<usize> = pop
            .rank(1, req, refs_coarse)
            .iter()
            .filter(|s| s.p_fail < 1.0)
            .take(ap.promote)
            .map(|s| s.candidate)
            .collect();
        // The trust region around the best, beside the promoted.
        let best = (scores[0].p_fail < 1.0).then(|| fine.made.shapes[scores[0].candidate]);
        let polish = match best {
            Some(b) if ap.polish > 0 => {
                let seed = ap.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ it as u64;
                region.draws(b, amplitude_m, ap.polish, seed)
            }
            _ => Vec::new(),
        };
        if !up.is_empty() || !polish.is_empty() {
            let (mut made, mut names) = pop.pick(&up);
            let t0 = Instant::now();
            let near = roller.space.paths(&polish);
            roller.times.planning_s += t0.elapsed().as_secs_f64();
            let first_polish = fine.named.len() + up.len();
            names.extend(
                (0..polish.len()).map(|j| candidate_name(it, roller.screening.screened + j)),
            );
            made.paths.extend(near.paths);
            made.qp_status.extend(near.qp_status);
            made.shapes.extend(near.shapes);
            let f0 = roller.spend.fraction(ap.budget);
            roller.fine(&mut fine, made, names)?;
            last_fine_cost = roller.spend.fraction(ap.budget) - f0;
            let was = scores[0].key(by);
            scores = fine.rank(samples, req, refs);
            let improved = scores[0].key(by).improves_on(&was, 1e-4);
            stalled = if improved { 0 } else { stalled + 1 };
            region.update(match (improved, scores[0].candidate >= first_polish) {
                (false, _) => Moved::Nothing,
                (true, true) => Moved::ByRegion,
                (true, false) => Moved::Elsewhere,
            });
        }
        stats.push(stats_of(
            it,
            &scores,
            &fine,
            ap,
            by,
            kde.as_ref(),
            n_prior,
            &roller.spend,
        ));
        if !polish_only {
            last_cost = roller.spend.fraction(ap.budget) - before;
        }
    }

    (roller.progress)("budget", 1000, 1000);
    let Roller {
        mut times,
        mut screening,
        spend,
        backend,
        ..
    } = roller;
    screening.prior_draws = next_prior;
    let batch = fine
        .batch
        .take()
        .expect("the screen keeps at least one candidate");
    let t0 = Instant::now();
    let scores = fine.rank(samples, req, refs);
    times.rank_s = t0.elapsed().as_secs_f64();
    planned.candidates = fine.made.paths;
    planned.shapes = fine.made.shapes;
    planned.qp_status = fine.made.qp_status;
    times.total_s = spend.t0.elapsed().as_secs_f64();
    screening.fine = planned.candidates.len();
    screening.wall_s = times.total_s;
    let throughput = Throughput::of(&batch, &fine.results, times.rollout_s);
    Ok((
        PlanOutcome {
            maps: m,
            planned,
            batch,
            results: fine.results,
            scores,
            times,
            throughput,
            backend: backend.describe(),
        },
        stats,
        screening,
    ))
}

/// `paths` under `names`.
fn named(names: Vec<String>, paths: &[Vec<[f32; 2]>]) -> Vec<NamedPath> {
    names
        .into_iter()
        .zip(paths)
        .map(|(name, p)| NamedPath {
            name,
            points: p.clone(),
        })
        .collect()
}

/// One iteration's figures ([`super::iteration_stats`]) with what was spent by then.
#[allow(clippy::too_many_arguments)]
fn stats_of(
    iteration: usize,
    scores: &[Score],
    fine: &Rolled,
    ap: &AnytimeParams,
    by: cost::RankBy,
    kde: Option<&ShapeKde>,
    from_prior: usize,
    spend: &Spend,
) -> IterationStats {
    IterationStats {
        wall_s: Some(spend.t0.elapsed().as_secs_f64()),
        wheel_steps: Some(spend.steps),
        ..super::iteration_stats(
            iteration,
            scores,
            fine.results.len(),
            ap.elites,
            by,
            kde,
            from_prior,
        )
    }
}
