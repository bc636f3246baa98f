//! The GPU kernel against its CPU twin, on whatever adapter exists (lavapipe in CI):
//! three terrains x 256 rollouts and seeded random cases. Same outcome per rollout; energy,
//! path error and time within 1e-3 relative.
//!
//! The bound: both sides run the same f32 operations in the same order (exp and log through
//! the shared `approx` functions), so they differ only by the rounding of division, `sqrt`,
//! `atan2` and `sin`/`cos`, which Vulkan leaves to the driver within a few ULP. On Vulkan the
//! kernel is hfta's own SPIR-V with every float operation decorated `NoContraction`
//! (`rollout::gpu::shader`), so no driver fuses a multiply-add the CPU rounds twice; elsewhere
//! (Metal, DX12, GL) the driver may. Over a few thousand stable steps that stays near 1e-6
//! relative. An absolute floor of 1e-3 (J, m s, s) covers
//! quantities that are themselves near zero, such as the path error of a straight path.
//!
//! Skid steering gets a looser bound, 2e-2 on energy and path error (outcome and time still
//! 1e-3): its heading comes from the difference of two nearly equal side thrusts, solved by a
//! safeguarded Newton, and on rough ground a rounding-level difference in that difference
//! can flip one bracketing step and shift the track by millimetres, which the path error
//! integral then keeps. Measured on lavapipe: most skid-steer rollouts agree to 1e-4, the
//! worst of 256 to 1.2e-2.
//!
//! Without an adapter the tests skip with a message, unless HFTA_REQUIRE_GPU is set (CI),
//! in which case they fail.

use hfta::bench;
use hfta::path::NamedPath;
use hfta::pipeline;
use hfta::rollout::backend::Backend;
use hfta::rollout::gpu::shader::Contraction;
use hfta::rollout::gpu::{GpuContext, adapter_required};
use hfta::rollout::{Batch, BatchSpec, RolloutResult, Rover};
use hfta::terrain::Terrain;
use proptest::prelude::*;

fn gpu() -> Option<GpuContext> {
    match GpuContext::acquire(true) {
        Ok(Some(g)) => {
            eprintln!("GPU agreement on {}", g.describe());
            Some(g)
        }
        Ok(None) | Err(_) if adapter_required() => {
            panic!("HFTA_REQUIRE_GPU is set but no wgpu adapter was found")
        }
        _ => {
            eprintln!("skipping: no wgpu adapter (install mesa-vulkan-drivers for lavapipe)");
            None
        }
    }
}

/// hfta-512's batch (planned on the CPU), for the tests that count what a GPU run of it does.
fn hfta512_batch() -> Batch {
    let t = Terrain::load("hemisphere").unwrap();
    pipeline::plan(
        &t,
        &bench::hfta512_request(512),
        &mut Backend::Cpu,
        &mut |_, _, _| {},
    )
    .unwrap()
    .batch
}

/// The skid-steer bound on energy and path error (see the module comment).
const SKID_REL: f32 = 2e-2;

fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-3
}

fn agree(g: &mut GpuContext, b: &Batch, what: &str) -> (usize, f32) {
    agree_within(g, b, what, 1e-3)
}

fn agree_within(g: &mut GpuContext, b: &Batch, what: &str, rel: f32) -> (usize, f32) {
    let cpu: Vec<RolloutResult> = b.run_cpu();
    let gpu: Vec<RolloutResult> = g
        .run(b, &mut |_, _| {})
        .unwrap()
        .iter()
        .map(RolloutResult::from)
        .collect();
    assert_eq!(cpu.len(), gpu.len());
    let mut worst = 0.0f32;
    let period_s = b.plant.params.period_steps * b.plant.params.dt;
    for (k, (c, x)) in cpu.iter().zip(&gpu).enumerate() {
        assert_eq!(
            c.outcome, x.outcome,
            "{what} rollout {k}: outcome\ncpu {c:?}\ngpu {x:?}"
        );
        // "Stuck" is a threshold on progress per 5 s window: a rover creeping at the threshold
        // is judged stuck in whichever window the last rounding tips (seen: 115 s on one side,
        // 150 s on the other, p3at adaptive on rough-field). The outcome must agree; its
        // figures do not rank (a failure costs FAIL_COST).
        if c.outcome == hfta::rollout::Outcome::Stuck {
            continue;
        }
        for (name, a, bb, tol) in [
            ("energy", c.energy_j, x.energy_j, rel),
            ("path error", c.path_error_ms, x.path_error_ms, rel),
            ("time", c.time_s, x.time_s, 1e-3_f32.max(rel)),
        ] {
            // Arrival is seen at sensings only, so time may differ by a control period more.
            let slack = if name == "time" { period_s } else { 0.0 };
            assert!(
                close(a, bb, tol) || (a - bb).abs() <= tol * a.abs().max(bb.abs()) + slack,
                "{what} rollout {k}: {name} cpu {a} gpu {bb}\ncpu {c:?}\ngpu {x:?}"
            );
            let d = (a - bb).abs() / a.abs().max(bb.abs()).max(1e-3);
            if d > 1e-4 {
                println!("  {what} rollout {k}: {name} differs by {d:.2e}");
            }
            worst = worst.max(d);
        }
    }
    let reached = cpu.iter().filter(|r| !r.outcome.failed()).count();
    println!(
        "{what}: {} rollouts agree ({} reached), worst relative difference {:.2e}",
        cpu.len(),
        reached,
        worst
    );
    (reached, worst)
}

#[test]
fn three_terrains_256_rollouts_each() {
    let Some(mut g) = gpu() else { return };
    // Hemisphere: the hfta-512 candidates, first 256.
    let t = Terrain::load("hemisphere").unwrap();
    let out = pipeline::plan(
        &t,
        &bench::hfta512_request(256),
        &mut Backend::Cpu,
        &mut |_, _, _| {},
    )
    .unwrap();
    let (reached, _) = agree(&mut g, &out.batch, "hemisphere");
    assert!(reached > 128);
    // A slope with roll: candidates from the planner on it.
    let t = Terrain::load("slope-up10-roll20").unwrap();
    let mut req = bench::hfta512_request(256);
    req.start = [2.0, 3.0];
    req.goal = [12.0, 3.0];
    let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    agree(&mut g, &out.batch, "slope-up10-roll20");
    // Rough field with four soils, 16 candidates x 16 soil samples, skid-steer rover too.
    let t = Terrain::load("rough-field").unwrap();
    let mut req = bench::hfta512_request(16);
    req.start = [2.0, 8.0];
    req.goal = [22.0, 8.0];
    req.batch.soil_samples = 16;
    let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    assert_eq!(out.batch.jobs.len(), 256);
    agree(&mut g, &out.batch, "rough-field (mixed soils, 16 samples)");
    let paths = NamedPath::numbered("c", 0, &out.planned.candidates);
    let b = Batch::new(
        &t,
        &Rover::p3at(),
        &paths,
        &BatchSpec {
            soil_samples: 16,
            law: hfta::control::follower::Law::Adaptive,
            ..Default::default()
        },
    )
    .unwrap();
    agree_within(&mut g, &b, "rough-field p3at adaptive", SKID_REL);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, failure_persistence: None, .. ProptestConfig::default() })]
    #[test]
    fn random_cases_agree(seed in 0u64..10_000, sx in 1.5f32..6.0, sy in 1.5f32..14.5, gx in 17.0f32..22.5, gy in 1.5f32..14.5, skid in any::<bool>()) {
        let Some(mut g) = gpu() else { return Ok(()) };
        let t = Terrain::load("rough-field").unwrap();
        let mut req = bench::hfta512_request(8);
        req.start = [sx, sy];
        req.goal = [gx, gy];
        req.plan.perturb.seed = seed;
        req.batch.soil_samples = 4;
        req.batch.soil_seed = seed;
        if skid {
            req.rover = Rover::p3at();
        }
        let Ok(out) = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}) else { return Ok(()) };
        agree_within(&mut g, &out.batch, &format!("random case seed {seed}"), if skid { SKID_REL } else { 1e-3 });
    }
}

/// hfta-512's whole batch of rollouts is one submission and one read-back (counted), and
/// what comes back agrees with the CPU's lanes.
/// On Vulkan the pipeline is built from hfta's SPIR-V, contraction forbidden (what
/// `tests/wgsl_gpu_ready.rs` reads back), not from the WGSL module, and says so.
#[test]
fn the_vulkan_kernel_forbids_contraction() {
    let Some(mut g) = gpu() else { return };
    if g.api() != hfta::rollout::gpu::wgpu::Backend::Vulkan {
        eprintln!("skipping: {} is not Vulkan", g.describe());
        return;
    }
    assert_eq!(g.contraction(), Contraction::Forbidden);
    assert!(
        g.describe().contains("no FMA contraction"),
        "{}",
        g.describe()
    );
    g.prepare(6).unwrap();
}

/// The rollouts still running are compacted on the device between chunks: each dispatch of
/// hfta-512's batch covers exactly the workgroups its rollouts still running need, counted
/// from the CPU twin's own step counts (a rollout that ended after `s` steps runs in the chunks
/// before step `s`), so the finished ones take no lanes from a later chunk.
#[test]
fn each_chunk_dispatches_only_the_rollouts_still_running() {
    use hfta::rollout::gpu::{CHUNKS_PER_SYNC, STEPS_PER_CHUNK, WORKGROUP};
    let Some(mut g) = gpu() else { return };
    let batch = hfta512_batch();
    let cpu = batch.run_cpu();
    g.trace_dispatches();
    g.run(&batch, &mut |_, _| {}).unwrap();
    let expected: Vec<u32> = (0..CHUNKS_PER_SYNC)
        .map(|c| {
            let left = cpu.iter().filter(|r| r.steps > c * STEPS_PER_CHUNK).count() as u32;
            left.div_ceil(WORKGROUP)
        })
        .collect();
    assert_eq!(g.traced_workgroups(), &expected[..]);
    // The check can fail: the batch's rollouts end in different chunks.
    let shrinking = expected.windows(2).filter(|w| w[1] < w[0]).count();
    assert!(shrinking >= 2, "workgroups per chunk {expected:?}");
    let used: Vec<u32> = expected.into_iter().take_while(|&w| w > 0).collect();
    println!("workgroups per chunk: {used:?}");
}

#[test]
fn the_hfta512_batch_costs_one_host_sync() {
    let Some(mut g) = gpu() else { return };
    let batch = hfta512_batch();
    let before = g.host_syncs();
    let (reached, _) = agree(&mut g, &batch, "hfta-512");
    assert!(reached > 0);
    assert_eq!(g.host_syncs() - before, 1, "host syncs for one batch");
    // Only the totals come back, not the states.
    let n = batch.jobs.len() as u64;
    let totals = size_of::<hfta::rollout::kernel::types::Totals>() as u64;
    assert_eq!(g.last_readback_bytes(), n * totals);
    assert!(5 * totals < size_of::<hfta::rollout::kernel::types::State>() as u64);
}

#[test]
fn buffers_are_reused_across_batches() {
    let Some(mut g) = gpu() else { return };
    let t = Terrain::load("slope-flat").unwrap();
    let p = t.path("straight").unwrap().clone();
    let small = Batch::new(
        &t,
        &Rover::rocky8(),
        std::slice::from_ref(&p),
        &BatchSpec::default(),
    )
    .unwrap();
    let big = Batch::new(&t, &Rover::rocky8(), &vec![p; 100], &BatchSpec::default()).unwrap();
    let a = g.run(&small, &mut |_, _| {}).unwrap();
    let b = g.run(&big, &mut |_, _| {}).unwrap();
    let c = g.run(&small, &mut |_, _| {}).unwrap();
    assert_eq!(
        a, c,
        "a smaller batch after a bigger one reuses the buffers and gives the same answer"
    );
    assert!(b.iter().all(|s| *s == b[0]));
}

#[test]
fn a_device_lost_mid_batch_falls_back_to_the_cpu_losing_nothing() {
    use hfta::rollout::backend::Backend;
    let Some(g) = gpu() else { return };
    let t = Terrain::load("slope-roll10").unwrap();
    let p = t.path("straight").unwrap().clone();
    let b = Batch::new(&t, &Rover::rocky8(), &vec![p; 8], &BatchSpec::default()).unwrap();
    g.simulate_device_loss();
    let mut backend = Backend::Gpu(Box::new(g));
    let (r, desc) = backend.run(&b, &mut |_, _| {}).unwrap();
    assert!(desc.contains("cpu fallback"), "{desc}");
    assert_eq!(r, b.run_cpu(), "every result is there, computed on the CPU");
    assert!(
        matches!(backend, Backend::Cpu),
        "later batches go to the CPU"
    );
}

/// The compiled kernel is kept between processes where the adapter offers pipeline caches: a
/// context writes the cache file after compiling, a second one made on it loads it and gives
/// the same results; a file of junk (truncated, another driver's) is no error either.
#[test]
fn the_pipeline_cache_is_kept_and_reused() {
    if gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let t = Terrain::load("slope-roll10").unwrap();
    let p = t.path("straight").unwrap().clone();
    let b = Batch::new(&t, &Rover::rocky8(), &vec![p; 4], &BatchSpec::default()).unwrap();
    let mut first = GpuContext::acquire_caching(true, Some(dir.path()))
        .unwrap()
        .unwrap();
    let Some(file) = first.pipeline_cache_file().map(|f| f.to_path_buf()) else {
        eprintln!("skipping: {} offers no pipeline cache", first.describe());
        return;
    };
    let a = first.run(&b, &mut |_, _| {}).unwrap();
    let kept = std::fs::read(&file).unwrap();
    assert!(!kept.is_empty(), "{}", file.display());
    drop(first);
    let mut second = GpuContext::acquire_caching(true, Some(dir.path()))
        .unwrap()
        .unwrap();
    assert_eq!(second.run(&b, &mut |_, _| {}).unwrap(), a);
    drop(second);
    std::fs::write(&file, b"not a pipeline cache").unwrap();
    let mut third = GpuContext::acquire_caching(true, Some(dir.path()))
        .unwrap()
        .unwrap();
    assert_eq!(third.run(&b, &mut |_, _| {}).unwrap(), a);
}
