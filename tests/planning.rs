//! D* Lite against a plain Dijkstra (the `pathfinding` crate) on seeded random grids, and
//! incremental replanning against planning from scratch.

use hfta::plan::dstar::{CostGrid, DStarLite, INF, W_MIN};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_grid(rng: &mut ChaCha8Rng, nx: usize, ny: usize, p_block: f64) -> CostGrid {
    let w = (0..nx * ny)
        .map(|_| {
            if rng.random_bool(p_block) {
                0
            } else {
                W_MIN + rng.random_range(0..4000)
            }
        })
        .collect();
    CostGrid { nx, ny, w }
}

fn dijkstra_cost(g: &CostGrid, start: usize, goal: usize) -> Option<u64> {
    pathfinding::prelude::dijkstra(
        &start,
        |&s| {
            g.neighbours(s)
                .map(|n| (n, g.edge(s, n)))
                .filter(|&(_, c)| c < INF)
                .collect::<Vec<_>>()
        },
        |&s| s == goal,
    )
    .map(|(_, c)| c)
}

fn path_cost(g: &CostGrid, cells: &[usize]) -> u64 {
    cells.windows(2).map(|w| g.edge(w[0], w[1])).sum()
}

#[test]
fn dstar_lite_matches_dijkstra_on_200_random_grids() {
    let mut rng = ChaCha8Rng::seed_from_u64(2002);
    let mut reachable = 0;
    for case in 0..200 {
        let (nx, ny) = (rng.random_range(2..40), rng.random_range(2..40));
        let p_block = rng.random_range(0.0..0.35);
        let g = random_grid(&mut rng, nx, ny, p_block);
        let start = rng.random_range(0..nx * ny);
        let goal = rng.random_range(0..nx * ny);
        let expected = if g.w[start] == 0 || g.w[goal] == 0 {
            None
        } else {
            dijkstra_cost(&g, start, goal)
        };
        let mut d = DStarLite::new(g.clone(), start, goal);
        let got = if g.w[start] == 0 || g.w[goal] == 0 {
            d.plan().filter(|_| false)
        } else {
            d.plan()
        };
        assert_eq!(
            got, expected,
            "case {case}: {nx}x{ny} start {start} goal {goal}"
        );
        if let Some(c) = got {
            reachable += 1;
            let p = d.path().expect("a path when a cost exists");
            assert_eq!(p.first(), Some(&start));
            assert_eq!(p.last(), Some(&goal));
            assert_eq!(path_cost(&g, &p), c, "case {case}: extracted path cost");
        }
    }
    assert!(
        reachable > 100,
        "too few reachable cases ({reachable}) for a meaningful test"
    );
}

#[test]
fn replan_after_random_changes_equals_fresh_search_with_fewer_expansions() {
    let mut rng = ChaCha8Rng::seed_from_u64(44);
    let (mut fresh_total, mut incr_total, mut cases) = (0u64, 0u64, 0);
    for case in 0..60 {
        let (nx, ny) = (60, 60);
        let g = random_grid(&mut rng, nx, ny, 0.15);
        let (start, goal) = (0, nx * ny - 1);
        let mut g = g;
        g.w[start] = W_MIN;
        g.w[goal] = W_MIN;
        let mut d = DStarLite::new(g.clone(), start, goal);
        if d.plan().is_none() {
            continue;
        }
        let before = d.expanded();
        // A local change: a few cells near the current path flip.
        let path = d.path().unwrap();
        let centre = path[path.len() / 2];
        let mut changes = Vec::new();
        for _ in 0..rng.random_range(1..8) {
            let (ci, cj) = ((centre % nx) as isize, (centre / nx) as isize);
            let (i, j) = (
                (ci + rng.random_range(-3i64..=3) as isize).clamp(0, nx as isize - 1),
                (cj + rng.random_range(-3i64..=3) as isize).clamp(0, ny as isize - 1),
            );
            let c = j as usize * nx + i as usize;
            if c != start && c != goal {
                let w = if rng.random_bool(0.5) {
                    0
                } else {
                    W_MIN + rng.random_range(0..8000)
                };
                changes.push((c, w));
            }
        }
        d.update_cells(&changes);
        let incr = d.replan();
        let incr_exp = d.expanded() - before;
        let mut g2 = g.clone();
        for &(c, w) in &changes {
            g2.w[c] = w;
        }
        let mut f = DStarLite::new(g2.clone(), start, goal);
        let fresh = f.plan();
        assert_eq!(incr, fresh, "case {case}");
        assert_eq!(fresh, dijkstra_cost(&g2, start, goal), "case {case}");
        fresh_total += f.expanded();
        incr_total += incr_exp;
        cases += 1;
    }
    assert!(cases > 20);
    println!(
        "replan over {cases} local changes on 60x60 grids: {incr_total} vertices expanded vs {fresh_total} fresh ({:.1}x fewer)",
        fresh_total as f64 / incr_total.max(1) as f64
    );
    assert!(
        incr_total < fresh_total,
        "replanning should expand fewer vertices"
    );
}

#[test]
fn moving_start_replans_correctly() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (nx, ny) = (30, 30);
    let mut g = random_grid(&mut rng, nx, ny, 0.1);
    g.w[0] = W_MIN;
    g.w[nx * ny - 1] = W_MIN;
    let mut d = DStarLite::new(g.clone(), 0, nx * ny - 1);
    if d.plan().is_none() {
        return;
    }
    let p = d.path().unwrap();
    let new_start = p[p.len() / 3];
    d.set_start(new_start);
    d.update_cells(&[(p[p.len() / 2], 0)]);
    let mut g2 = g.clone();
    g2.w[p[p.len() / 2]] = 0;
    assert_eq!(d.replan(), dijkstra_cost(&g2, new_start, nx * ny - 1));
}

/// `hfta bench --json`: the figures machine-readably, the stage medians those of the runs
/// it lists (recomputed here), the throughput of the rollouts it ran.
#[test]
fn bench_json_reports_stage_medians_of_its_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench.json");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args([
            "bench",
            "--backend",
            "cpu",
            "--candidates",
            "16",
            "--repeat",
            "3",
            "--json",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for stage in ["maps_s", "planning_s", "rollout_s", "total_s"] {
        let mut xs: Vec<f64> = runs.iter().map(|r| r[stage].as_f64().unwrap()).collect();
        xs.sort_by(f64::total_cmp);
        assert_eq!(
            v["stage_medians_s"][stage].as_f64().unwrap(),
            xs[1],
            "{stage}"
        );
        assert!(xs[0] > 0.0);
    }
    assert_eq!(v["throughput"]["rollouts"], 16);
    assert!(v["throughput"]["wheel_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!((v["dt_s"].as_f64().unwrap() - 0.05).abs() < 1e-9);
    assert!(v["threads"].as_u64().unwrap() >= 1 && !v["lanes"].as_str().unwrap().is_empty());
    assert_eq!(v["workload"], "hfta-16");
}

/// A normal run on a machine without a desktop says nothing that looks like an error (Mesa's
/// libwayland printed "error: XDG_RUNTIME_DIR is invalid or not set" twice), and `hfta plan`'s
/// pictures go beside `--out`, not into the working directory.
#[test]
fn a_plan_writes_beside_its_out_and_its_stderr_is_clean() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let plan = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args(["plan", "hemisphere", "--start", "12,6", "--goal", "32,6"])
            .args(["--candidates", "8", "--out"])
            .arg(dir.path().join("runs").join("a.json"))
            .env_remove("XDG_RUNTIME_DIR")
            .current_dir(&work)
            .output()
            .unwrap()
    };
    // The folder of --out does not exist: a clear error naming it, nothing written here.
    let o = plan();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("a.json") && err.contains("cannot write"),
        "{err}"
    );
    std::fs::create_dir(dir.path().join("runs")).unwrap();
    let o = plan();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.to_lowercase().contains("error"), "{err}");
    for f in ["a.json", "a.png", "a-power.png"] {
        assert!(dir.path().join("runs").join(f).exists(), "{f}");
    }
    assert_eq!(
        std::fs::read_dir(&work).unwrap().count(),
        0,
        "wrote into the working directory"
    );
}
