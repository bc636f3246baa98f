//! The re-ranker's rollouts on the map's heights or, where the map declares its height error
//! (`--height-error`, [`ReplanSettings::height_error`](super::ReplanSettings::height_error)),
//! on draws of it: soil sample k on draw k ([`Bumps::roll_out`]), so the pairwise rule of
//! [`super::verdict`] asks a switch to save in every draw of the bumps the map lacks as in
//! every posterior ground.

use std::sync::Arc;
use std::time::Instant;

use crate::learn::bumps::Bumps;
use crate::path::NamedPath;
use crate::pipeline::{self, PipelineError, PlanRequest, RolledOut, Throughput};
use crate::plan::Planned;
use crate::rollout::backend::Backend;
use crate::rollout::{Batch, Plant, RolloutError, RolloutResult, cost};

/// `paths` rolled out on `plant`'s table (or on the draws', the same table), on `backend`:
/// the results, path-major, and what ran them.
pub(super) fn run(
    plant: &Arc<Plant>,
    bumps: Option<&Bumps>,
    paths: &[NamedPath],
    backend: &mut Backend,
) -> Result<(Vec<RolloutResult>, String), RolloutError> {
    match bumps {
        None => backend.run(&Batch::on(plant, paths)?, &mut |_, _| {}),
        Some(b) => {
            let mut ran = String::new();
            let rs = b.roll_out::<RolloutError>(paths, &mut |batch| {
                let (rs, on) = backend.run(batch, &mut |_, _| {})?;
                ran = on;
                Ok(rs)
            })?;
            Ok((rs, ran))
        }
    }
}

/// [`pipeline::roll_out`], on the draws where there are any.
pub(super) fn roll_out(
    plant: &Arc<Plant>,
    bumps: Option<&Bumps>,
    planned: &Planned,
    req: &PlanRequest,
    backend: &mut Backend,
) -> Result<RolledOut, PipelineError> {
    let Some(_) = bumps else {
        return pipeline::roll_out(plant, planned, req, backend, &mut |_, _, _| {});
    };
    let named: Vec<NamedPath> = (planned.candidates.iter().enumerate())
        .map(|(k, c)| NamedPath {
            name: pipeline::candidate_name(0, k),
            points: c.clone(),
        })
        .collect();
    let t0 = Instant::now();
    let batch = Batch::on(plant, &named)?;
    let batch_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let (results, backend) = run(plant, bumps, &named, backend)?;
    let rollout_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let names: Vec<String> = named.iter().map(|n| n.name.clone()).collect();
    let n = plant.spec.soil_samples;
    let scores = cost::rank(&results, &names, n, req.weights, req.rank_by);
    let rank_s = t0.elapsed().as_secs_f64();
    Ok(RolledOut {
        throughput: Throughput::of(&batch, &results, rollout_s),
        batch,
        results,
        scores,
        backend,
        batch_s,
        rollout_s,
        rank_s,
    })
}
