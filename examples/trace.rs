//! Print a rollout's trace: `cargo run --release --example trace -- TERRAIN PATH [ROVER] [every]`
//! (PATH: one of the terrain's paths, or `paths.json:NAME` as `hfta drive --path` takes it).
use hfta::rollout::{Batch, BatchSpec, Rover};
use hfta::terrain::Terrain;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let t = Terrain::load(&a[1]).unwrap();
    let p = match a[2].contains(".json") {
        true => hfta::path::PathsFile::load_one(&a[2]).unwrap(),
        false => t.path(&a[2]).unwrap().clone(),
    };
    let rover = Rover::load(a.get(3).map(|s| s.as_str()).unwrap_or("rocky8")).unwrap();
    let every: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(10);
    let b = Batch::new(&t, &rover, &[p], &BatchSpec::default()).unwrap();
    let (r, tr) = b.trace(0);
    for (k, q) in tr.iter().enumerate() {
        if k % every == 0 || k + 3 > tr.len() {
            println!(
                "{:7.2} x {:7.3} y {:7.3} v {:6.3} P {:8.2} slip {:6.3}",
                q.t, q.x, q.y, q.v, q.power_w, q.slip
            );
        }
    }
    println!("{r:?}");
}
