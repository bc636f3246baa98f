//! The whole HFTA pipeline: maps -> D* -> perturbation -> QP -> rollouts -> ranking, with the
//! wall time of every stage. `hfta plan`, `hfta bench` and the benchmarks share it.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::control::follower::Law;
use crate::path::NamedPath;
use crate::plan::{self, PlanError, PlanParams, Planned};
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, CostWeights, RankBy, Score};
use crate::rollout::{Batch, BatchSpec, Plant, RolloutError, RolloutResult, Rover};
use crate::terrain::maps::{self, GoodnessParams, Maps};
use crate::terrain::{Terrain, TriageThresholds};

/// What to plan: [`PlanRequest::new`] gives the defaults (64 candidates of seed 1, smoothed,
/// rocky8, the batch's default step, nominal soil, the carrot law, equal HFTA weights, ranked
/// by the mean, the terrain's triage), and the builder methods change one knob each, as
/// Clarabel's settings builder does.
///
/// ```
/// use hfta::pipeline::PlanRequest;
/// use hfta::rollout::Rover;
///
/// let req = PlanRequest::new([12.0, 6.0], [32.0, 6.0]).candidates(512).rover(Rover::p3at());
/// assert_eq!(req.plan.perturb.count, 512);
/// assert_eq!(req.plan.perturb.seed, 1); // left at its default
/// assert_eq!(req.rover.name, "p3at");
/// ```
#[derive(Clone, Debug)]
pub struct PlanRequest {
    /// Start, world m.
    pub start: [f32; 2],
    /// Goal, world m.
    pub goal: [f32; 2],
    /// Planning knobs (candidate count and seed live in `plan.perturb`).
    pub plan: PlanParams,
    /// Rollout settings.
    pub batch: BatchSpec,
    /// Rover.
    pub rover: Rover,
    /// HFTA weights.
    pub weights: CostWeights,
    /// Ranking statistic.
    pub rank_by: RankBy,
    /// Triage thresholds (None: the terrain's).
    pub triage: Option<TriageThresholds>,
    /// Goodness-map knobs (the footprint among them).
    pub goodness: GoodnessParams,
}

impl PlanRequest {
    /// A plan from `start` to `goal` (world m) with every other knob at its default.
    pub fn new(start: [f32; 2], goal: [f32; 2]) -> Self {
        Self {
            start,
            goal,
            plan: PlanParams::default(),
            batch: BatchSpec::default(),
            rover: Rover::rocky8(),
            weights: CostWeights::default(),
            rank_by: RankBy::Mean,
            triage: None,
            goodness: GoodnessParams::default(),
        }
    }

    /// Candidates of the one-shot plan (the first follows the D* path).
    pub fn candidates(mut self, n: usize) -> Self {
        self.plan.perturb.count = n;
        self
    }

    /// Seed of the perturbations.
    pub fn seed(mut self, seed: u64) -> Self {
        self.plan.perturb.seed = seed;
        self
    }

    /// QP smoothing on or off.
    pub fn smooth(mut self, on: bool) -> Self {
        self.plan.smooth = on.then(Default::default);
        self
    }

    /// The rover.
    pub fn rover(mut self, rover: Rover) -> Self {
        self.rover = rover;
        self
    }

    /// The rollout settings.
    pub fn batch(mut self, batch: BatchSpec) -> Self {
        self.batch = batch;
        self
    }

    /// Soil samples per candidate.
    pub fn soil_samples(mut self, n: usize) -> Self {
        self.batch.soil_samples = n;
        self
    }

    /// The follower's law.
    pub fn law(mut self, law: Law) -> Self {
        self.batch.law = law;
        self
    }

    /// HFTA weights.
    pub fn weights(mut self, w: CostWeights) -> Self {
        self.weights = w;
        self
    }

    /// The statistic candidates rank on.
    pub fn rank_by(mut self, by: RankBy) -> Self {
        self.rank_by = by;
        self
    }

    /// Triage thresholds (`None`: the terrain's).
    pub fn triage(mut self, t: Option<TriageThresholds>) -> Self {
        self.triage = t;
        self
    }

    /// Goodness-map knobs.
    pub fn goodness(mut self, g: GoodnessParams) -> Self {
        self.goodness = g;
        self
    }

    /// The planning knobs as planned with: never less clearance than the rover's.
    pub fn plan_params(&self) -> PlanParams {
        PlanParams {
            clearance_m: self.plan.clearance_m.max(self.rover.planning_clearance_m()),
            ..self.plan
        }
    }
}

/// The name of candidate `k` of refinement iteration `iteration` (0: the one-shot plan, whose
/// candidate 0 follows the D* path): `cand0 (D*)`, `cand7`, `it2.cand600`.
pub fn candidate_name(iteration: usize, k: usize) -> String {
    match (iteration, k) {
        (0, 0) => "cand0 (D*)".into(),
        (0, k) => format!("cand{k}"),
        (it, k) => format!("it{it}.cand{k}"),
    }
}

/// Wall time per stage, seconds.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct StageTimes {
    /// Goodness and triage maps.
    pub maps_s: f64,
    /// D*, perturbation and QP smoothing.
    pub planning_s: f64,
    /// Building the rollout batch.
    pub batch_s: f64,
    /// Rollouts.
    pub rollout_s: f64,
    /// Ranking.
    pub rank_s: f64,
    /// Wall time of the whole plan, refinement included (more than the stages' sum).
    pub total_s: f64,
}

/// Throughput of the rollout stage.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct Throughput {
    /// Rollouts.
    pub rollouts: usize,
    /// Rollouts per second.
    pub rollouts_per_s: f64,
    /// Wheel-steps per second.
    pub wheel_steps_per_s: f64,
    /// Simulated seconds per wall second.
    pub sim_s_per_s: f64,
}

impl Throughput {
    /// From a finished batch and its wall time.
    pub fn of(batch: &Batch, results: &[RolloutResult], wall_s: f64) -> Self {
        let sim: f64 = results.iter().map(|r| r.time_s as f64).sum();
        let w = wall_s.max(1e-9);
        Self {
            rollouts: results.len(),
            rollouts_per_s: results.len() as f64 / w,
            wheel_steps_per_s: batch.wheel_steps(results) as f64 / w,
            sim_s_per_s: sim / w,
        }
    }
}

/// Everything a plan produced.
pub struct PlanOutcome {
    /// Maps.
    pub maps: Maps,
    /// D* path and candidates.
    pub planned: Planned,
    /// The rollout batch (resampled paths, soil table).
    pub batch: Batch,
    /// One result per job.
    pub results: Vec<RolloutResult>,
    /// Ranking, best first.
    pub scores: Vec<Score>,
    /// Stage times.
    pub times: StageTimes,
    /// Rollout throughput.
    pub throughput: Throughput,
    /// Which backend ran the rollouts.
    pub backend: String,
}

impl PlanOutcome {
    /// The candidate to drive: the best ranked, unless every candidate failed in every soil
    /// sample. The one rule for `hfta plan`'s plan file and a campaign's result.
    pub fn chosen(&self) -> Result<&Score, PipelineError> {
        match self.scores.first() {
            Some(best) if best.p_fail < 1.0 => Ok(best),
            Some(best) => Err(PipelineError::AllFailed {
                best: best.name.clone(),
                outcome: best.outcome.name(),
            }),
            None => Err(PipelineError::AllFailed {
                best: "none".into(),
                outcome: "not ranked",
            }),
        }
    }
}

/// Why a plan failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A goodness knob is out of range.
    #[error(transparent)]
    Goodness(#[from] maps::GoodnessError),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// Rollouts failed.
    #[error(transparent)]
    Rollout(#[from] RolloutError),
    /// Every candidate failed in every soil sample: nothing to drive.
    #[error("every candidate failed (best: {best} {outcome}); nothing to drive")]
    AllFailed {
        /// The best-ranked candidate.
        best: String,
        /// How it ended.
        outcome: &'static str,
    },
}

/// Run the whole pipeline. `backend` runs the rollouts (CPU lanes or GPU); `progress` hears
/// about stages (`stage`, done, total). The plant is built once, in the batch stage, and
/// every batch of the plan shares it.
pub fn plan(
    t: &Terrain,
    req: &PlanRequest,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<PlanOutcome, PipelineError> {
    plan_on(t, None, req, backend, progress)
}

/// The maps and planning stages of a plan: goodness and triage, then D*, `pp.perturb.count`
/// candidates and their QP, timed into `times`. [`plan_on`] and the anytime plan (which asks
/// for the D* path alone and draws its candidates itself) share it.
pub fn maps_and_route(
    t: &Terrain,
    req: &PlanRequest,
    pp: &PlanParams,
    times: &mut StageTimes,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(Maps, Planned), PipelineError> {
    let t0 = Instant::now();
    let m = maps::compute(t, &req.goodness, req.triage.unwrap_or(t.triage))?;
    times.maps_s = t0.elapsed().as_secs_f64();
    progress("maps", 1, 1);
    let t0 = Instant::now();
    let planned = plan::plan(t, &m, req.start, req.goal, pp)?;
    times.planning_s = t0.elapsed().as_secs_f64();
    progress("planning", 1, 1);
    Ok((m, planned))
}

/// [`plan`] on a plant already built for `t`, `req.rover` and `req.batch` (a campaign worker's
/// plans on one terrain share one), or on a new one when `plant` is `None`.
pub fn plan_on(
    t: &Terrain,
    plant: Option<Arc<Plant>>,
    req: &PlanRequest,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<PlanOutcome, PipelineError> {
    if let Some(p) = &plant {
        if p.rover != req.rover || p.spec != req.batch {
            return Err(RolloutError::Setting {
                field: "plant",
                expected: "a plant built for the request's rover and batch settings".into(),
            }
            .into());
        }
    }
    let t_all = Instant::now();
    let mut times = StageTimes::default();
    let (m, planned) = maps_and_route(t, req, &req.plan_params(), &mut times, progress)?;
    let t0 = Instant::now();
    let plant = match plant {
        Some(p) => p,
        None => Arc::new(Plant::new(t, &req.rover, &req.batch)?),
    };
    let plant_s = t0.elapsed().as_secs_f64();
    let r = roll_out(&plant, &planned, req, backend, progress)?;
    times.batch_s = plant_s + r.batch_s;
    times.rollout_s = r.rollout_s;
    times.rank_s = r.rank_s;
    times.total_s = t_all.elapsed().as_secs_f64();
    Ok(PlanOutcome {
        maps: m,
        planned,
        batch: r.batch,
        results: r.results,
        scores: r.scores,
        times,
        throughput: r.throughput,
        backend: r.backend,
    })
}

/// The candidates of a plan rolled out and ranked ([`roll_out`]).
pub struct RolledOut {
    /// The rollout batch.
    pub batch: Batch,
    /// One result per job.
    pub results: Vec<RolloutResult>,
    /// Ranking, best first.
    pub scores: Vec<Score>,
    /// Rollout throughput.
    pub throughput: Throughput,
    /// Which backend ran the rollouts.
    pub backend: String,
    /// Building the batch, s.
    pub batch_s: f64,
    /// The rollouts, s.
    pub rollout_s: f64,
    /// The ranking, s.
    pub rank_s: f64,
}

/// The rollout and ranking stages of a plan: `planned`'s candidates (named by
/// [`candidate_name`]) rolled out on `plant` under `req`'s batch settings and ranked by its
/// weights. [`plan_on`] and the drive's re-ranker (on an incrementally repaired route) share it.
pub fn roll_out(
    plant: &Arc<Plant>,
    planned: &Planned,
    req: &PlanRequest,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<RolledOut, PipelineError> {
    let named: Vec<NamedPath> = planned
        .candidates
        .iter()
        .enumerate()
        .map(|(k, c)| NamedPath {
            name: candidate_name(0, k),
            points: c.clone(),
        })
        .collect();
    rank_paths(plant, &named, req.weights, req.rank_by, backend, progress)
}

/// Given paths rolled out on `plant` (every soil sample of its batch settings) and ranked by
/// `weights` and `rank_by`, as `hfta rank` does and a plan's candidates are.
pub fn rank_paths(
    plant: &Arc<Plant>,
    named: &[NamedPath],
    weights: CostWeights,
    rank_by: RankBy,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<RolledOut, PipelineError> {
    let t0 = Instant::now();
    let batch = Batch::on(plant, named)?;
    let batch_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (results, backend) = backend.run(&batch, &mut |d, n| progress("rollouts", d, n))?;
    let rollout_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let names: Vec<String> = named.iter().map(|n| n.name.clone()).collect();
    let scores = cost::rank(&results, &names, plant.spec.soil_samples, weights, rank_by);
    let rank_s = t0.elapsed().as_secs_f64();
    let throughput = Throughput::of(&batch, &results, rollout_s);
    Ok(RolledOut {
        batch,
        results,
        scores,
        throughput,
        backend,
        batch_s,
        rollout_s,
        rank_s,
    })
}
