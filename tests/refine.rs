//! The refinement (cross-entropy over the perturbation shapes): better than the one-shot plan
//! at equal rollout budget, never worse across its iterations, deterministic, lower CVaR with
//! soil samples, and the same on the GPU backend (lavapipe in CI).

use hfta::bench::refine_study;
use hfta::pipeline::{PlanOutcome, PlanRequest};
use hfta::refine::{self, IterationStats, RefineParams};
use hfta::rollout::Rover;
use hfta::rollout::backend::Backend;
use hfta::rollout::cost::{self, RankBy};
use hfta::rollout::gpu::{GpuContext, adapter_required};
use hfta::terrain::Terrain;

fn params(iterations: usize, population: usize) -> RefineParams {
    RefineParams {
        iterations,
        population,
        elites: RefineParams::default_elites(population),
        ..Default::default()
    }
}

/// The refined plan of `req` on the CPU backend.
fn on_cpu(t: &Terrain, req: &PlanRequest, rp: &RefineParams) -> (PlanOutcome, Vec<IterationStats>) {
    refine::plan(t, req, rp, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap()
}

/// `hfta bench --refine-study`'s workload: 20 seeded pairs over the terrains and both rovers,
/// 4 x 128 refined against 512 one-shot candidates. The refined best is lower on at least 80%
/// of the pairs and never higher (measured: lower on all 20, median 2.2%; over 24 pair seeds,
/// 480 pairs, it was higher on 20, so this holds for these pairs, not for every draw).
#[test]
fn at_equal_budget_the_refined_plan_beats_the_one_shot_plan() {
    let cem = refine_study::Contender::Cem {
        iterations: 4,
        per_iteration: 128,
    };
    let rows = refine_study::study(20, 1, cem, 1, 1, &mut Backend::Cpu, &mut |r| {
        println!("{r:?}")
    })
    .unwrap();
    let lower = rows.iter().filter(|r| r.refined < r.one_shot).count();
    assert!(lower >= 16, "lower on {lower} of 20: {rows:?}");
    for r in &rows {
        assert!(r.refined <= r.one_shot, "{r:?}");
    }
}

/// Where no candidate beats the D* path there is nothing to fit: the population comes from the
/// prior, and is what a larger one-shot plan draws (here iteration 0 is the D* path alone).
#[test]
fn with_nothing_better_than_the_dstar_path_it_samples_on_like_a_larger_one_shot_plan() {
    let t = Terrain::load("hemisphere").unwrap();
    let req = hfta::bench::hfta512_request(1);
    let (refined, stats) = on_cpu(&t, &req, &params(2, 24));
    assert_eq!(stats[1].from_prior, 24);
    assert!(stats[1].spread_m.is_none());
    let wide = hfta::pipeline::plan(
        &t,
        &hfta::bench::hfta512_request(25),
        &mut Backend::Cpu,
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(refined.planned.candidates, wide.planned.candidates);
    assert_eq!(refined.planned.shapes, wide.planned.shapes);
}

#[test]
fn the_best_never_gets_worse_and_a_seed_repeats_the_run() {
    let t = Terrain::load("hemisphere").unwrap();
    let mut req = hfta::bench::hfta512_request(64);
    req.rover = Rover::rocky8();
    let rp = params(4, 64);
    let (a, sa) = on_cpu(&t, &req, &rp);
    let (b, sb) = on_cpu(&t, &req, &rp);
    assert_eq!(sa.len(), 4);
    for w in sa.windows(2) {
        assert!(w[1].best <= w[0].best, "{sa:?}");
        assert_eq!(w[1].rollouts, w[0].rollouts + 64);
        assert!(w[1].spread_m.is_some());
    }
    assert!(sa[3].best < sa[0].best, "{sa:?}");
    assert_eq!(a.scores[0].name, b.scores[0].name);
    assert_eq!(a.planned.candidates, b.planned.candidates);
    assert_eq!(sa.last().unwrap().best, sb.last().unwrap().best);
    // Every candidate is ranked, and the batch holds every path in order.
    assert_eq!(a.scores.len(), 256);
    assert!(a.batch.path_points(a.scores[0].candidate).len() > 2);
}

#[test]
fn with_soil_samples_refinement_lowers_the_best_cvar_on_the_rough_field() {
    let t = Terrain::load("rough-field").unwrap();
    let mut req = hfta::bench::hfta512_request(32);
    (req.start, req.goal) = ([2.0, 8.0], [22.0, 8.0]);
    req.batch.soil_samples = 8;
    req.rank_by = RankBy::Cvar;
    let (out, stats) = on_cpu(&t, &req, &params(4, 32));
    println!("{stats:?}");
    assert!(stats.last().unwrap().best < stats[0].best, "{stats:?}");
    // The key is the CVaR 0.9: recomputed from the chosen candidate's own eight rollouts.
    let best = &out.scores[0];
    let refs = cost::references(&out.results[..32 * 8]);
    let mut costs: Vec<f32> = out.results[best.candidate * 8..(best.candidate + 1) * 8]
        .iter()
        .map(|r| {
            if r.outcome.failed() {
                cost::FAIL_COST
            } else {
                cost::hfta_cost(r.energy_j, r.path_error_ms, refs, req.weights)
            }
        })
        .collect();
    costs.sort_by(|a, b| b.total_cmp(a));
    assert!(
        (costs[0] - best.cost_cvar90).abs() < 1e-5,
        "{costs:?} {best:?}"
    );
}

#[test]
fn the_gpu_backend_refines_to_the_same_plan() {
    let g = match GpuContext::acquire(true) {
        Ok(Some(g)) => g,
        _ if adapter_required() => panic!("HFTA_REQUIRE_GPU is set but no wgpu adapter was found"),
        _ => {
            eprintln!("skipping: no wgpu adapter (install mesa-vulkan-drivers for lavapipe)");
            return;
        }
    };
    let t = Terrain::load("hemisphere").unwrap();
    let req = hfta::bench::hfta512_request(32);
    let rp = params(3, 32);
    let (c, sc) = on_cpu(&t, &req, &rp);
    let (x, sx) = refine::plan(
        &t,
        &req,
        &rp,
        &mut Backend::Gpu(Box::new(g)),
        &mut |_, _, _| {},
    )
    .unwrap();
    println!("cpu {sc:?}\ngpu {sx:?}");
    assert_eq!(c.scores.len(), x.scores.len());
    for (a, b) in sc.iter().zip(&sx) {
        assert!(
            (a.best - b.best).abs() <= 1e-3 * a.best.abs().max(1e-3),
            "{a:?} {b:?}"
        );
    }
}

#[test]
fn hfta_plan_refines_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args(["plan", "hemisphere", "--start", "12,6", "--goal", "32,6"])
            .args(extra)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let o = run(&["--iterations", "3", "--budget", "96"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("refinement (best and elite-mean cost"),
        "{stdout}"
    );
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("plan.json")).unwrap()).unwrap();
    let its = plan["refinement"].as_array().unwrap();
    assert_eq!(its.len(), 3);
    assert_eq!(its[2]["rollouts"], 96);
    assert_eq!(plan["ranking"].as_array().unwrap().len(), 96);
    assert!(dir.path().join("plan-refine.png").exists());
    // A budget too small for its iterations is an error naming the option.
    let o = run(&["--iterations", "4", "--budget", "6"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--budget 6"));
}
