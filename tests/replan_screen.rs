//! The re-ranker's coarse screen of a broad set of fresh candidates against the same decision
//! with every candidate rolled out at the plan's step, on the yards a drive re-ranks on (the
//! bench checks hfta-512's hemisphere): the screen must pick a best as good as the exhaustive
//! decision's and decide the same.

use std::sync::Arc;

use hfta::pipeline::{self, PlanRequest};
use hfta::pose::Pose2;
use hfta::replan::{Action, Decision, ReplanMode, ReplanSettings, Replanner};
use hfta::rollout::Rover;
use hfta::rollout::backend::Backend;
use hfta::rollout::screen::{self, Screen};
use hfta::terrain::Terrain;

mod common;
use common::soil_tables::{all, table};

/// A one-shot plan of 32 candidates for `rover` on `map` and the worst of them that reaches:
/// driving it, the re-rankings have a reason to switch.
fn worst_reaching(
    map: &Terrain,
    rover: &Rover,
    start: [f32; 2],
    goal: [f32; 2],
) -> (PlanRequest, Vec<[f32; 2]>) {
    let req = PlanRequest::new(start, goal)
        .candidates(32)
        .rover(rover.clone());
    let out = pipeline::plan(map, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let worst = out.scores.iter().rev().find(|s| s.p_fail == 0.0).unwrap();
    let pts = out.batch.path_points(worst.candidate).to_vec();
    (req, pts)
}

/// The screen's selection against the exhaustive ranking of a one-shot plan of 160
/// candidates under 3 soil samples on `t`: the best of the 16 it keeps, by the exhaustive
/// ranking's own costs, is that ranking's best or within 2% of its cost.
fn screen_keeps_the_best(t: &Terrain, start: [f32; 2], goal: [f32; 2]) {
    let rover = Rover::p3at();
    let req = PlanRequest::new(start, goal)
        .candidates(160)
        .soil_samples(3)
        .rover(rover.clone());
    let out = pipeline::plan(t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let n = out.batch.n_candidates;
    let paths: Vec<Vec<[f32; 2]>> = (0..n).map(|c| out.batch.path_points(c).to_vec()).collect();
    let sc = Screen::default();
    let coarse = Arc::new(screen::coarse_plant(t, &rover, &req.batch, &sc).unwrap());
    let kept = screen::screen(
        &coarse,
        &paths,
        16,
        req.weights,
        req.rank_by,
        &mut Backend::Cpu,
    )
    .unwrap()
    .0
    .kept;
    let cost_of = |c: usize| out.scores.iter().find(|s| s.candidate == c).unwrap();
    let best = &out.scores[0];
    let best_kept = kept
        .iter()
        .map(|&c| cost_of(c))
        .min_by(|a, b| a.key(req.rank_by).partial_cmp(&b.key(req.rank_by)).unwrap())
        .unwrap();
    assert!(
        best_kept.p_fail <= best.p_fail && best_kept.cost_mean <= 1.02 * best.cost_mean,
        "{}: kept best {} ({}, rank {}) against {} ({})",
        t.name,
        best_kept.name,
        best_kept.cost_mean,
        best_kept.rank,
        best.name,
        best.cost_mean
    );
}

#[test]
fn the_screen_keeps_the_exhaustive_rankings_best() {
    let yard = Terrain::load("mars-yard").unwrap();
    let field = Terrain::load("rough-field").unwrap();
    for (t, start, goal) in [
        (yard.clone(), [0.5, 1.5], [5.5, 1.5]),
        (all(&yard, "dry-sand"), [0.5, 1.5], [5.5, 1.5]),
        (field.clone(), [2.0, 8.0], [10.0, 8.0]),
        (all(&field, "clay"), [2.0, 8.0], [10.0, 8.0]),
    ] {
        screen_keeps_the_best(&t, start, goal);
    }
}

/// Decisions `along_m` along the worst reaching candidate of a plan from `start` to `goal` on `terrain`, under
/// the map's table and one that found every class `other`, by a screened re-ranker (160
/// fresh candidates, 16 kept) and one that screens nothing.
fn screened_and_every(
    terrain: &str,
    start: [f32; 2],
    goal: [f32; 2],
    other: &str,
    along: [f64; 2],
) -> Vec<(Decision, Decision)> {
    let map = Terrain::load(terrain).unwrap();
    let rover = Rover::p3at();
    let (req, pts) = worst_reaching(&map, &rover, start, goal);
    let samples = 3;
    let settings = ReplanSettings {
        mode: ReplanMode::Auto,
        candidates: 160,
        samples,
        threads: 2,
        screen: Screen {
            keep: 16,
            dt_s: 0.1,
        },
        ..Default::default()
    };
    let every = ReplanSettings {
        screen: Screen {
            keep: 1000,
            ..settings.screen
        },
        ..settings.clone()
    };
    let map = Arc::new(map);
    let mut pairs = Vec::new();
    for t in [
        table(&map, &rover, samples),
        table(&all(&map, other), &rover, samples),
    ] {
        let new = |s: &ReplanSettings| {
            Replanner::new(map.clone(), rover.clone(), req.batch, goal, s.clone()).unwrap()
        };
        let (mut a, mut b) = (new(&settings), new(&every));
        for along_m in along {
            let (pose, k): (Pose2, usize) = Pose2::along(&pts, along_m);
            let (x, _) = a.decide(0.0, pose, &pts[k..], &t, "test");
            let (y, _) = b.decide(0.0, pose, &pts[k..], &t, "test");
            pairs.push((x, y));
        }
    }
    pairs
}

fn check(pairs: &[(Decision, Decision)]) {
    let switches = pairs
        .iter()
        .filter(|(s, _)| s.action == Action::Switch)
        .count();
    assert!(switches > 0, "no decision switched: {pairs:?}");
    for (s, e) in pairs {
        assert!(s.screened > 32, "screened {} of 160: {s:?}", s.screened);
        assert_eq!(s.candidates, 16, "{s:?}");
        assert_eq!(e.screened, 0, "the exhaustive decision screens nothing");
        assert!(e.candidates > 32, "{e:?}");
        assert_eq!(
            s.remainder,
            e.remainder.clone().map(|r| hfta::replan::PathCost {
                cost: s.remainder.as_ref().unwrap().cost,
                ..r
            }),
            "the remainder is rolled out alike"
        );
        assert_eq!(s.action, e.action, "screened {s:?}\nevery {e:?}");
    }
}

#[test]
fn on_the_mars_yard_the_screen_decides_as_every_candidate_does() {
    let pairs = screened_and_every("mars-yard", [0.5, 1.5], [5.5, 1.5], "dry-sand", [1.0, 2.5]);
    check(&pairs);
}

#[test]
fn on_the_rough_field_the_screen_decides_as_every_candidate_does() {
    let pairs = screened_and_every("rough-field", [2.0, 8.0], [10.0, 8.0], "clay", [1.5, 4.0]);
    check(&pairs);
}

/// The re-ranker with its rollouts on a GPU (lavapipe in CI) decides as on the CPU: the same
/// actions, bests and remainders, with energies within the kernels' agreement. Without an
/// adapter it skips, unless HFTA_REQUIRE_GPU is set.
#[test]
fn on_a_gpu_the_re_ranker_decides_as_on_the_cpu() {
    use hfta::rollout::backend::BackendChoice;
    let map = Arc::new(Terrain::load("mars-yard").unwrap());
    let rover = Rover::p3at();
    let goal = [5.5, 1.5];
    let (req, pts) = worst_reaching(&map, &rover, [0.5, 1.5], goal);
    let settings = |backend| ReplanSettings {
        mode: ReplanMode::Auto,
        candidates: 96,
        samples: 2,
        threads: 2,
        screen: Screen {
            keep: 16,
            dt_s: 0.1,
        },
        backend,
        ..Default::default()
    };
    let new = |b| Replanner::new(map.clone(), rover.clone(), req.batch, goal, settings(b));
    let mut on_gpu = new(BackendChoice::Gpu).unwrap();
    match on_gpu.ready() {
        Ok(said) => eprintln!("re-ranking on {said}"),
        Err(e) if hfta::rollout::gpu::adapter_required() => {
            panic!("HFTA_REQUIRE_GPU is set but the re-ranker has no GPU: {e}")
        }
        Err(e) => {
            eprintln!("skipping: no wgpu adapter for the re-ranker ({e})");
            return;
        }
    }
    let mut on_cpu = new(BackendChoice::Cpu).unwrap();
    let close = |a: &Option<hfta::replan::PathCost>, b: &Option<hfta::replan::PathCost>| {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        a.name == b.name
            && ((a.energy_j - b.energy_j) / b.energy_j).abs() < 1e-3
            && ((a.time_s - b.time_s) / b.time_s).abs() < 1e-3
    };
    let mut switches = 0;
    for t in [
        table(&map, &rover, 2),
        table(&all(&map, "dry-sand"), &rover, 2),
    ] {
        for along_m in [1.0, 2.5] {
            let (pose, k): (Pose2, usize) = Pose2::along(&pts, along_m);
            let (g, _) = on_gpu.decide(0.0, pose, &pts[k..], &t, "test");
            let (c, _) = on_cpu.decide(0.0, pose, &pts[k..], &t, "test");
            assert!(g.backend.starts_with("gpu"), "{}", g.backend);
            assert!(c.backend.starts_with("cpu"), "{}", c.backend);
            assert!(g.screened > 32 && g.screened == c.screened, "{g:?}\n{c:?}");
            assert_eq!(g.action, c.action, "gpu {g:?}\ncpu {c:?}");
            assert!(close(&g.best, &c.best), "gpu {g:?}\ncpu {c:?}");
            assert!(close(&g.remainder, &c.remainder), "gpu {g:?}\ncpu {c:?}");
            switches += (g.action == Action::Switch) as usize;
        }
    }
    assert!(
        switches > 0,
        "no decision switched, so none was compared at a switch"
    );
}
