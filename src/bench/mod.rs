//! The performance workloads, shared by `hfta bench` and `benches/` (`docs/architecture.md`):
//! `hfta-512` (hemisphere, rocky8, 512 candidates x 20 m at the default dt, 0.05 s, the whole plan) and
//! `rollout-scaling` (64 .. 65536 rollouts of the hfta-512 candidates, repeated).

use serde::Serialize;

pub mod dt_study;
pub mod refine_study;
pub mod replan;

use crate::path::NamedPath;
use crate::pipeline::{PlanRequest, StageTimes, Throughput};
use crate::rollout::{Batch, BatchSpec, Rover};
use crate::terrain::Terrain;

/// Start of the hfta-512 workload on the shipped hemisphere, m.
pub const HFTA512_START: [f32; 2] = [12.0, 6.0];
/// Goal of the hfta-512 workload (20 m from the start), m.
pub const HFTA512_GOAL: [f32; 2] = [32.0, 6.0];

/// The hfta-512 request with `candidates` candidates.
pub fn hfta512_request(candidates: usize) -> PlanRequest {
    PlanRequest::new(HFTA512_START, HFTA512_GOAL).candidates(candidates)
}

/// A batch of `n` rollouts cycling through `candidates`.
pub fn scaling_batch(t: &Terrain, candidates: &[Vec<[f32; 2]>], n: usize) -> Batch {
    let paths: Vec<NamedPath> = (0..n)
        .map(|k| NamedPath {
            name: format!("r{k}"),
            points: candidates[k % candidates.len()].clone(),
        })
        .collect();
    Batch::new(t, &Rover::rocky8(), &paths, &BatchSpec::default())
        .expect("hfta-512 candidates are valid")
}

/// Batch sizes of the scaling workload up to `max`.
pub fn scaling_sizes(max: usize) -> Vec<usize> {
    let mut v = vec![64];
    while *v.last().unwrap() * 4 <= max {
        let n = *v.last().unwrap() * 4;
        v.push(n);
    }
    v
}

/// The median of each stage's time over `runs` (each stage on its own: the medians need not
/// add up to the median total).
pub fn median_stages(runs: &[StageTimes]) -> StageTimes {
    let med = |f: fn(&StageTimes) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    StageTimes {
        maps_s: med(|t| t.maps_s),
        planning_s: med(|t| t.planning_s),
        batch_s: med(|t| t.batch_s),
        rollout_s: med(|t| t.rollout_s),
        rank_s: med(|t| t.rank_s),
        total_s: med(|t| t.total_s),
    }
}

/// One size of the rollout-scaling workload.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ScalingRow {
    /// Wall time, s.
    pub wall_s: f64,
    /// Rollouts, rollouts/s, wheel-steps/s, simulated s per wall s.
    pub throughput: Throughput,
}

/// What `hfta bench --json` writes.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The workload (`hfta-512`, or `hfta-N` for another candidate count).
    pub workload: String,
    /// The backend as it describes itself.
    pub backend: String,
    /// The CPU lane code (`avx512, 32 lanes`, ...), whatever the backend.
    pub lanes: &'static str,
    /// Worker threads of the CPU backend.
    pub threads: usize,
    /// Time step, s.
    pub dt_s: f32,
    /// Candidates.
    pub candidates: usize,
    /// Runs of the plan.
    pub repeats: usize,
    /// Per-stage medians over the runs.
    pub stage_medians_s: StageTimes,
    /// Every run's stage times, in order.
    pub runs: Vec<StageTimes>,
    /// The rollout stage's throughput in the run with the median rollout time.
    pub throughput: Throughput,
    /// The rollout-scaling workload, when run.
    pub scaling: Vec<ScalingRow>,
    /// The time-step study, when run (`--dt-study`).
    pub dt_study: Option<dt_study::DtStudy>,
}

/// The time steps of the dt study, s: the reference, then the ones compared with it.
pub const DT_STUDY: (f32, [f32; 7]) = (0.0025, [0.005, 0.01, 0.02, 0.04, 0.05, 0.06, 0.08]);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_stage_has_its_own_median() {
        let t = |maps_s, rollout_s, total_s| StageTimes {
            maps_s,
            planning_s: 1.0,
            batch_s: 0.0,
            rollout_s,
            rank_s: 0.0,
            total_s,
        };
        // The median total (0.5) belongs to the run with the largest rollout time.
        let m = median_stages(&[t(0.3, 0.1, 0.4), t(0.1, 0.9, 0.5), t(0.2, 0.2, 0.9)]);
        assert_eq!((m.maps_s, m.rollout_s, m.total_s), (0.2, 0.2, 0.5));
        assert_eq!(median_stages(&[]).total_s, 0.0);
    }
}
