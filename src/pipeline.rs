//! The whole HFTA pipeline: maps -> D* -> perturbation -> QP -> rollouts -> ranking, with the
//! wall time of every stage. `hfta plan`, `hfta bench` and the benchmarks share it.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::path::NamedPath;
use crate::plan::{self, PlanError, PlanParams, Planned};
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, CostWeights, RankBy, Score};
use crate::rollout::{Batch, BatchSpec, RolloutError, RolloutResult, Rover};
use crate::terrain::maps::{self, GoodnessParams, Maps};
use crate::terrain::{Terrain, TriageThresholds};

/// What to plan.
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
    /// All of it.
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
}

/// Run the whole pipeline. `backend` runs the rollouts (CPU lanes or GPU); `progress` hears
/// about stages (`stage`, done, total).
pub fn plan(
    t: &Terrain,
    req: &PlanRequest,
    backend: &mut Backend,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<PlanOutcome, PipelineError> {
    let t_all = Instant::now();
    let mut times = StageTimes::default();
    let t0 = Instant::now();
    let m = maps::compute(t, &req.goodness, req.triage.unwrap_or(t.triage))?;
    times.maps_s = t0.elapsed().as_secs_f64();
    progress("maps", 1, 1);
    let t0 = Instant::now();
    let pp = PlanParams {
        clearance_m: req.plan.clearance_m.max(req.rover.planning_clearance_m()),
        ..req.plan
    };
    let planned = plan::plan(t, &m, req.start, req.goal, &pp)?;
    times.planning_s = t0.elapsed().as_secs_f64();
    progress("planning", 1, 1);
    let t0 = Instant::now();
    let named: Vec<NamedPath> = planned
        .candidates
        .iter()
        .enumerate()
        .map(|(k, c)| NamedPath {
            name: if k == 0 {
                "cand0 (D*)".into()
            } else {
                format!("cand{k}")
            },
            points: c.clone(),
        })
        .collect();
    let batch = Batch::new(t, &req.rover, &named, &req.batch)?;
    times.batch_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (results, backend) = backend.run(&batch, &mut |d, n| progress("rollouts", d, n))?;
    times.rollout_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let names: Vec<String> = named.iter().map(|n| n.name.clone()).collect();
    let scores = cost::rank(
        &results,
        &names,
        req.batch.soil_samples,
        req.weights,
        req.rank_by,
    );
    times.rank_s = t0.elapsed().as_secs_f64();
    times.total_s = t_all.elapsed().as_secs_f64();
    let throughput = Throughput::of(&batch, &results, times.rollout_s);
    Ok(PlanOutcome {
        maps: m,
        planned,
        batch,
        results,
        scores,
        times,
        throughput,
        backend,
    })
}
