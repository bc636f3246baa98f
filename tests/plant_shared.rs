//! A plan builds its plant (the terrain as the kernel's buffers) once: the one-shot batch,
//! every refinement iteration and the outcome's batch share it, and a campaign's jobs of one
//! rover and settings on one terrain share one too. One test in its own binary, so no other
//! test builds plants while it counts them.

use hfta::campaign::Campaign;
use hfta::campaign::job::{self, Terrains};
use hfta::path::NamedPath;
use hfta::pipeline::PlanRequest;
use hfta::refine::{self, RefineParams};
use hfta::rollout::backend::Backend;
use hfta::rollout::{Batch, Plant};
use hfta::terrain::Terrain;

#[test]
fn a_plan_and_a_campaign_worker_build_each_plant_once() {
    let t = Terrain::load("hemisphere").unwrap();
    let req = PlanRequest::new([12.0, 6.0], [32.0, 6.0]).candidates(24);
    let rp = RefineParams {
        iterations: 3,
        population: 12,
        elites: 2,
        tolerance: 0.0,
        ..Default::default()
    };
    let before = Plant::built();
    let (out, its) = refine::plan(&t, &req, &rp, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    assert_eq!(its.len(), 3, "every iteration ran");
    assert_eq!(
        Plant::built() - before,
        1,
        "one plant for the plan's three batches"
    );
    // The outcome's batch holds every candidate, in the order of the results, as a batch of
    // that path alone resamples it.
    assert_eq!(out.batch.n_candidates, 24 + 2 * 12);
    assert_eq!(out.batch.jobs.len(), out.results.len());
    for k in [0, 23, 24, 47] {
        let alone = Batch::new(
            &t,
            &req.rover,
            &[NamedPath {
                name: "alone".into(),
                points: out.planned.candidates[k].clone(),
            }],
            &req.batch,
        )
        .unwrap();
        assert_eq!(
            alone.path_points(0),
            out.batch.path_points(k),
            "candidate {k}"
        );
        assert_eq!(alone.jobs[0].max_steps, out.batch.jobs[k].max_steps);
    }

    // A campaign worker: two jobs (16 and 24 candidates) on one terrain, one rover, one
    // soil-sample count.
    let d = tempfile::tempdir().unwrap();
    let spec = d.path().join("c.toml");
    std::fs::write(
        &spec,
        "candidates = [16, 24]\n[[terrains]]\nterrain = 'hemisphere'\npairs = [[12, 6, 32, 6]]\n",
    )
    .unwrap();
    let c = Campaign::load(&spec, None).unwrap();
    assert_eq!(c.jobs.len(), 2);
    let terrains = Terrains::default();
    let before = Plant::built();
    for j in &c.jobs {
        let r = job::run(&c, j, &terrains).unwrap();
        assert!(r.found.is_some(), "{:?}", r.error);
    }
    assert_eq!(
        Plant::built() - before,
        1,
        "the worker's two jobs share one plant"
    );
}
