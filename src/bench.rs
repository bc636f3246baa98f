//! The performance workloads, shared by `hfta bench` and `benches/` (`docs/architecture.md`):
//! `hfta-512` (hemisphere, rocky8, 512 candidates x 20 m, dt 0.02 s, the whole plan) and
//! `rollout-scaling` (64 .. 65536 rollouts of the hfta-512 candidates, repeated).

use crate::path::NamedPath;
use crate::pipeline::PlanRequest;
use crate::plan::PlanParams;
use crate::plan::perturb::PerturbParams;
use crate::rollout::cost::{CostWeights, RankBy};
use crate::rollout::{Batch, BatchSpec, Rover};
use crate::terrain::Terrain;

/// Start of the hfta-512 workload on the shipped hemisphere, m.
pub const HFTA512_START: [f32; 2] = [12.0, 6.0];
/// Goal of the hfta-512 workload (20 m from the start), m.
pub const HFTA512_GOAL: [f32; 2] = [32.0, 6.0];

/// The hfta-512 request with `candidates` candidates.
pub fn hfta512_request(candidates: usize) -> PlanRequest {
    PlanRequest {
        start: HFTA512_START,
        goal: HFTA512_GOAL,
        plan: PlanParams {
            perturb: PerturbParams {
                count: candidates,
                seed: 1,
                ..Default::default()
            },
            ..Default::default()
        },
        batch: BatchSpec::default(),
        rover: Rover::rocky8(),
        weights: CostWeights::default(),
        rank_by: RankBy::Mean,
        triage: None,
        goodness: Default::default(),
    }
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
