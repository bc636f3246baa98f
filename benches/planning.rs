//! Planning benchmarks: D* Lite on a 1000 x 1000 grid (fresh, and replanning after a local
//! change), one QP smoothing of a 400-point path, and the goodness map of a 1000 x 1000 rough
//! terrain with windows of 3 to 81 cells across (its cost should not grow with the window).
//! Each checks its answer while timing.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use hfta::path::{resample, roughness};
use hfta::plan::dstar::{CostGrid, DStarLite, W_MIN};
use hfta::plan::smooth::{QpStatus, SmoothParams, smooth};
use hfta::terrain::Grid;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 1000;

fn grid() -> CostGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let w = (0..N * N)
        .map(|_| {
            if rng.random_bool(0.1) {
                0
            } else {
                W_MIN + rng.random_range(0..3000)
            }
        })
        .collect();
    let mut g = CostGrid { nx: N, ny: N, w };
    g.w[0] = W_MIN;
    g.w[N * N - 1] = W_MIN;
    g
}

fn dstar(c: &mut Criterion) {
    let g = grid();
    let (start, goal) = (0, N * N - 1);
    let mut grp = c.benchmark_group("dstar_1000x1000");
    grp.sample_size(10);
    grp.bench_function("fresh", |b| {
        b.iter(|| {
            let mut d = DStarLite::new(g.clone(), start, goal);
            assert!(d.plan().is_some());
        })
    });
    let mut planned = DStarLite::new(g.clone(), start, goal);
    let cost = planned.plan().unwrap();
    let path = planned.path().unwrap();
    // A local change: block a 3x3 patch on the path, a third of the way from the start (the
    // rover's end, where D* Lite's backward search has the least to repair... and the most
    // to gain over a fresh search).
    let c0 = path[path.len() / 3];
    let changes: Vec<(usize, u32)> = (0..9).map(|k| (c0 + (k % 3) + (k / 3) * N, 0u32)).collect();
    grp.bench_function("replan_after_local_change", |b| {
        b.iter_batched(
            || planned_clone(&g, start, goal),
            |mut d| {
                d.update_cells(&changes);
                let c = d.replan().unwrap();
                assert!(c >= cost);
            },
            BatchSize::LargeInput,
        )
    });
    grp.finish();
}

fn planned_clone(g: &CostGrid, start: usize, goal: usize) -> DStarLite {
    // Planning is part of the setup, not of the measured replan.
    let mut d = DStarLite::new(g.clone(), start, goal);
    d.plan();
    d
}

fn qp(c: &mut Criterion) {
    let free = Grid::filled(200, 200, 0.1, [0.0, 0.0], f32::INFINITY);
    let pts: Vec<[f32; 2]> = resample(&[[1.0, 10.0], [19.0, 10.0]], 18.0 / 399.0)
        .into_iter()
        .enumerate()
        .map(|(k, p)| [p[0], p[1] + 0.3 * ((k as f32) * 0.7).sin()])
        .collect();
    assert_eq!(pts.len(), 400);
    c.bench_function("qp_smooth_400_points", |b| {
        b.iter(|| {
            let s = smooth(&pts, &free, &SmoothParams::default());
            assert_eq!(s.status, QpStatus::Solved);
            assert!(roughness(&s.points) < roughness(&pts));
        })
    });
    // The same path in a narrow corridor (boxes of 0.06 m against the path's 0.3 m wiggle):
    // many bounds active, one active-set step each.
    let narrow = Grid::filled(200, 200, 0.1, [0.0, 0.0], 0.45f32);
    c.bench_function("qp_smooth_400_points_narrow_corridor", |b| {
        b.iter(|| {
            let s = smooth(&pts, &narrow, &SmoothParams::default());
            assert_eq!(s.status, QpStatus::Solved);
        })
    });
}

fn goodness(c: &mut Criterion) {
    use hfta::terrain::TriageThresholds;
    use hfta::terrain::maps::{self, GoodnessParams};
    let t = hfta::terrain::Terrain::load("rough-field").unwrap();
    let height = hfta::terrain::generate::rough([100.0, 100.0], 0.1, 7, 0.05, 1.0);
    let t = hfta::terrain::Terrain {
        soil: Grid::like(&height, 0u8),
        obstacle: Grid::like(&height, false),
        height,
        ..t
    };
    let mut grp = c.benchmark_group("goodness_1000x1000");
    grp.sample_size(10);
    for half_width in [1usize, 4, 40] {
        let gp = GoodnessParams {
            footprint_radius_m: half_width as f32 * 0.1,
            ..Default::default()
        };
        grp.bench_function(format!("window_{}_cells", 2 * half_width + 1), |b| {
            b.iter(|| {
                let m = maps::compute(&t, &gp, TriageThresholds::default()).unwrap();
                assert!(m.goodness.data.iter().any(|g| *g > 0.0));
            })
        });
    }
    grp.finish();
}

criterion_group!(benches, dstar, qp, goodness);
criterion_main!(benches);
