//! Rollout benchmarks: the whole hfta-512 plan, its rollout stage, and rollout scaling on the
//! CPU backend (64 .. 4096 here; `hfta bench --scaling-max 65536` runs the big sizes once).
//! Each checks its answer while timing.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use hfta::bench;
use hfta::pipeline;
use hfta::rollout::Outcome;
use hfta::rollout::backend::Backend;
use hfta::terrain::Terrain;

fn hfta512(c: &mut Criterion) {
    let t = Terrain::load("hemisphere").unwrap();
    let req = bench::hfta512_request(512);
    let mut g = c.benchmark_group("hfta-512");
    g.sample_size(10);
    g.bench_function("plan_cpu", |b| {
        b.iter(|| {
            let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
            assert!(out.scores[0].outcome == Outcome::Reached);
        })
    });
    let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    g.throughput(Throughput::Elements(out.batch.jobs.len() as u64));
    g.bench_function("rollouts_cpu", |b| {
        b.iter(|| {
            let r = out.batch.run_cpu();
            assert_eq!(r, out.results);
        })
    });
    g.finish();
    let mut g = c.benchmark_group("rollout-scaling-cpu");
    g.sample_size(10);
    for n in bench::scaling_sizes(4096) {
        let batch = bench::scaling_batch(&t, &out.planned.candidates, n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &batch, |b, batch| {
            b.iter(|| assert_eq!(batch.run_cpu().len(), n))
        });
    }
    g.finish();
    // The same on the GPU backend, if there is an adapter (lavapipe is CPU emulation).
    let Ok(Some(mut gpu)) = hfta::rollout::gpu::GpuContext::acquire(true) else {
        eprintln!("no wgpu adapter: GPU benchmarks skipped");
        return;
    };
    let label = if gpu.is_cpu_emulation() {
        "gpu-cpu-emulation"
    } else {
        "gpu"
    };
    eprintln!("GPU benchmarks on {}", gpu.describe());
    let mut g = c.benchmark_group(format!("hfta-512-{label}"));
    g.sample_size(10);
    g.throughput(Throughput::Elements(out.batch.jobs.len() as u64));
    g.bench_function("rollouts", |b| {
        b.iter(|| {
            let r = gpu.run(&out.batch, &mut |_, _| {}).unwrap();
            assert_eq!(r.len(), out.results.len());
        })
    });
    g.finish();
    let mut g = c.benchmark_group(format!("rollout-scaling-{label}"));
    g.sample_size(10);
    for n in bench::scaling_sizes(4096) {
        let batch = bench::scaling_batch(&t, &out.planned.candidates, n);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &batch, |b, batch| {
            b.iter(|| assert_eq!(gpu.run(batch, &mut |_, _| {}).unwrap().len(), n))
        });
    }
    g.finish();
}

criterion_group!(benches, hfta512);
criterion_main!(benches);
