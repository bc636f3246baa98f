//! Compare the GPU and CPU final states of a terrain's paths:
//! `cargo run --release --example gpu_vs_cpu -- TERRAIN [ROVER]`.
use hfta::rollout::gpu::GpuContext;
use hfta::rollout::{Batch, BatchSpec, Rover};
use hfta::terrain::Terrain;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let t = Terrain::load(&a[1]).unwrap();
    let rover = Rover::load(a.get(2).map(|s| s.as_str()).unwrap_or("rocky8")).unwrap();
    let b = Batch::new(&t, &rover, &t.paths, &BatchSpec::default()).unwrap();
    let mut g = GpuContext::acquire(true).unwrap().expect("an adapter");
    let gs = g.run(&b, &mut |_, _| {}).unwrap();
    let cs = hfta::rollout::cpu::run_batch(&b.inputs(), &mut |_, _| {});
    for (x, y) in gs.iter().zip(&cs) {
        println!("gpu {:?}\ncpu {:?}\n", x, y);
    }
}
