//! QP smoothing in a real corridor: outputs stay clear of obstacles, endpoints stay put,
//! curvature drops, and an infeasible corridor comes back as a status with the input path.

use hfta::path::{resample, roughness};
use hfta::plan::corridor::clearance_m;
use hfta::plan::smooth::{QpStatus, SmoothParams, smooth};
use hfta::terrain::Grid;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn smoothed_paths_stay_in_the_corridor() {
    // A 12 m x 6 m map with a wall of boulders either side of a wavy channel.
    let mut blocked = Grid::filled(120, 60, 0.1, [0.0, 0.0], false);
    for i in 0..120 {
        let x = i as f32 * 0.1;
        let yc = 3.0 + 0.8 * (x * 0.6).sin();
        for j in 0..60 {
            let y = j as f32 * 0.1 + 0.05;
            if (y - yc).abs() > 1.2 {
                *blocked.at_mut(i, j) = true;
            }
        }
    }
    let clearance = clearance_m(&blocked);
    let sp = SmoothParams {
        margin_m: 0.25,
        ..Default::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for case in 0..20 {
        let raw: Vec<[f32; 2]> = resample(
            &[
                [0.5, 3.0 + 0.8 * 0.3f32.sin()],
                [11.5, 3.0 + 0.8 * 6.9f32.sin()],
            ],
            0.1,
        )
        .into_iter()
        .map(|p| {
            [
                p[0],
                3.0 + 0.8 * (p[0] * 0.6).sin() + rng.random_range(-0.3..0.3),
            ]
        })
        .collect();
        let s = smooth(&raw, &clearance, &sp);
        assert_eq!(s.status, QpStatus::Solved, "case {case}");
        assert_eq!(s.points[0], raw[0]);
        assert_eq!(s.points.last(), raw.last());
        assert!(
            roughness(&s.points) < roughness(&raw),
            "case {case}: smoother than the input"
        );
        for p in &s.points[1..s.points.len() - 1] {
            let (i, j) = clearance.cell_of(*p).expect("on the map");
            assert!(!*blocked.at(i, j), "case {case}: {p:?} in an obstacle");
            assert!(
                *clearance.at(i, j) >= sp.margin_m - 0.1 - 1e-3,
                "case {case}: {p:?} too close: {}",
                clearance.at(i, j)
            );
        }
    }
}

#[test]
fn a_point_inside_an_obstacle_makes_the_corridor_infeasible() {
    let mut blocked = Grid::filled(50, 50, 0.1, [0.0, 0.0], false);
    for j in 20..30 {
        for i in 20..30 {
            *blocked.at_mut(i, j) = true;
        }
    }
    let clearance = clearance_m(&blocked);
    let raw = resample(&[[0.5, 2.5], [4.5, 2.5]], 0.1);
    let s = smooth(&raw, &clearance, &SmoothParams::default());
    assert_eq!(s.status, QpStatus::Infeasible);
    assert_eq!(s.points, raw, "the input path comes back unchanged");
}

/// The map's edge bounds the corridor like an obstacle. The regression: on bump-turns, a
/// candidate near the edge (where the clearance to obstacles is large) was smoothed to
/// (-0.008, 5.46), off the map, and the whole plan failed.
#[test]
fn candidates_near_the_map_edge_are_smoothed_onto_the_map() {
    use hfta::pipeline;
    use hfta::rollout::backend::Backend;
    let t = hfta::terrain::Terrain::load("bump-turns").unwrap();
    let mut req = hfta::bench::hfta512_request(12);
    req.start = [2.0, 2.0];
    req.goal = [17.0, 18.0];
    let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {})
        .unwrap_or_else(|e| panic!("{e}"));
    let [x0, y0, x1, y1] = t.height.extent_w();
    for c in &out.planned.candidates {
        for p in c {
            assert!(
                p[0] >= x0 && p[0] <= x1 && p[1] >= y0 && p[1] <= y1,
                "{p:?}"
            );
        }
    }
}
