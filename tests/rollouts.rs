//! Rollout input checks, determinism, soil uncertainty and the `plan` / `rank` / `wheel` CLI
//! end to end.

use std::process::Command;

use hfta::path::{NamedPath, PathError};
use hfta::pipeline::{self, PlanRequest};
use hfta::rollout::backend::Backend;
use hfta::rollout::cost::{self, CostWeights, RankBy};
use hfta::rollout::{Batch, BatchSpec, Outcome, RolloutError, Rover};
use hfta::terrain::Terrain;

fn named(points: Vec<[f32; 2]>) -> NamedPath {
    NamedPath {
        name: "p".into(),
        points,
    }
}

#[test]
fn bad_paths_are_errors_not_panics() {
    let t = Terrain::load("slope-flat").unwrap();
    let r = Rover::rocky8();
    let spec = BatchSpec::default();
    let cases = [
        (vec![[2.0, 3.0], [f32::NAN, 3.0]], "not finite"),
        (vec![[2.0, 3.0]], "at least two"),
        (vec![[2.0, 3.0], [40.0, 3.0]], "off the map"),
        (vec![[2.0, 3.0], [2.0, 3.0], [5.0, 3.0]], "same point"),
    ];
    for (pts, needle) in cases {
        let e = Batch::new(&t, &r, &[named(pts)], &spec).unwrap_err();
        assert!(matches!(e, RolloutError::Path(_)), "{e}");
        assert!(
            e.to_string().contains(needle),
            "`{e}` should say `{needle}`"
        );
    }
    let bad_dt = BatchSpec { dt: 0.0, ..spec };
    assert!(Batch::new(&t, &r, &[named(vec![[2.0, 3.0], [5.0, 3.0]])], &bad_dt).is_err());
    assert!(matches!(
        named(vec![[0.0, 0.0], [0.0, 0.0]]).validate(None),
        Err(PathError::Duplicate { .. })
    ));
}

#[test]
fn a_path_through_a_boulder_ends_in_an_obstacle_outcome() {
    let t = Terrain::load("mars-yard").unwrap();
    // Straight through the boulder at (5.75, 0.35).
    let r = Batch::new(
        &t,
        &Rover::p3at(),
        &[named(vec![[4.8, 0.35], [5.95, 0.35]])],
        &BatchSpec::default(),
    )
    .unwrap()
    .run_cpu();
    assert_eq!(r[0].outcome, Outcome::Obstacle, "{:?}", r[0]);
}

fn small_request(seed: u64, samples: usize) -> PlanRequest {
    PlanRequest::new([12.0, 6.0], [32.0, 6.0])
        .candidates(24)
        .seed(seed)
        .soil_samples(samples)
}

#[test]
fn same_seed_same_plan() {
    let t = Terrain::load("hemisphere").unwrap();
    let run = |seed| {
        pipeline::plan(
            &t,
            &small_request(seed, 1),
            &mut Backend::Cpu,
            &mut |_, _, _| {},
        )
        .unwrap()
    };
    let (a, b, c) = (run(3), run(3), run(4));
    assert_eq!(a.results, b.results);
    assert_eq!(a.planned.candidates, b.planned.candidates);
    assert_ne!(a.planned.candidates, c.planned.candidates);
    assert!(a.scores.iter().any(|s| s.outcome == Outcome::Reached));
}

#[test]
fn soil_uncertainty_statistics() {
    let t = Terrain::load("rough-field").unwrap();
    let p = t.paths[0].clone();
    let spec = BatchSpec {
        soil_samples: 16,
        soil_seed: 11,
        ..Default::default()
    };
    let b = Batch::new(&t, &Rover::rocky8(), &[p.clone(), p], &spec).unwrap();
    let r = b.run_cpu();
    assert_eq!(r.len(), 32);
    assert_eq!(
        r[..16],
        r[16..],
        "the same path under the same samples gives the same results"
    );
    let distinct = r[..16]
        .iter()
        .map(|x| x.energy_j.to_bits())
        .collect::<std::collections::HashSet<_>>()
        .len();
    assert!(
        distinct > 8,
        "soil samples differ: {distinct} distinct energies"
    );
    let names = vec!["a".to_string(), "b".to_string()];
    for by in [RankBy::Mean, RankBy::Cvar, RankBy::Pfail] {
        let s = cost::rank(&r, &names, 16, CostWeights::default(), by);
        for x in &s {
            assert!(x.cost_cvar90 >= x.cost_mean - 1e-6, "CVaR >= mean");
            assert!((0.0..=1.0).contains(&x.p_fail));
        }
    }
    let again = Batch::new(&t, &Rover::rocky8(), &[t.paths[0].clone()], &spec)
        .unwrap()
        .run_cpu();
    assert_eq!(again[..], r[..16], "seeded samples are reproducible");
}

fn hfta(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

#[test]
fn cli_plan_rank_and_wheel_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = hfta(
        &[
            "plan",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--candidates",
            "16",
            "--soil-samples",
            "2",
        ],
        d,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("chosen:") && text.contains("rollouts:"),
        "{text}"
    );
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("plan.json")).unwrap()).unwrap();
    assert!(plan["chosen"]["points"].as_array().unwrap().len() > 10);
    assert_eq!(plan["ranking"].as_array().unwrap().len(), 16);
    for png in ["plan.png", "plan-power.png"] {
        let b = std::fs::read(d.join(png)).unwrap();
        assert_eq!(&b[1..4], b"PNG", "{png}");
    }
    let out = hfta(&["rank", "hemisphere", "--out", "rank.json"], d);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("path4"));
    assert!(d.join("rank.json").exists());
    let out = hfta(
        &[
            "wheel", "--soil", "dry-sand", "--load", "114", "--slip", "0.2",
        ],
        d,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("sinkage") && text.contains("27.9"),
        "{text}"
    );
    // Bad input: clear errors, non-zero exit, no panic.
    for (args, needle) in [
        (
            vec!["wheel", "--soil", "cheese", "--load", "1", "--slip", "0.1"],
            "unknown soil",
        ),
        (vec!["rank", "hemisphere", "--rover", "tank"], "rocky8"),
        (
            vec!["plan", "hemisphere", "--start", "-5,6", "--goal", "32,6"],
            "off the map",
        ),
        (vec!["rank", "no-such-terrain"], "no-such-terrain"),
    ] {
        let out = hfta(&args, d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    std::fs::write(
        d.join("bad.json"),
        "{\"paths\": [{\"name\": \"x\", \"points\": [[1, 1], [1, NaN]]}]}",
    )
    .unwrap();
    let out = hfta(&["rank", "hemisphere", "--paths", "bad.json"], d);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.json"));
}

/// The CPU engine runs rollouts side by side on SIMD lanes (`rollout::cpu::lanes`); every
/// state it returns must be bit for bit the scalar twin's (`run_job`), for both steering
/// kinds, mixed soils, soil samples, and rollouts that end early (slides, tip-overs, stuck,
/// obstacles) while their neighbours drive on.
#[test]
fn the_lane_engine_gives_the_scalar_twins_states_bit_for_bit() {
    use hfta::rollout::cpu::{self, lanes, lanes::Simd};
    let mut outcomes = std::collections::BTreeSet::new();
    let mut check = |what: &str, b: &Batch| {
        let inp = b.inputs();
        let lanes = cpu::run_batch(&inp, &mut |_, _| {});
        assert_eq!(lanes.len(), b.jobs.len());
        // Every lane code this CPU runs, in groups of one and two registers (8 to 32 lanes),
        // gives the same states.
        for simd in [Simd::Portable, Simd::Avx2, Simd::Avx512] {
            if simd <= Simd::best() {
                for width in [lanes::Width::One, lanes::Width::Two] {
                    let other = lanes::run_batch_grouped(&inp, simd, width, &mut |_, _| {});
                    assert!(other == lanes, "{what}: {simd:?} in {width:?} differs");
                }
            }
        }
        // From inside a one-thread pool too (no helper thread may hold its only worker).
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let inside = pool.install(|| cpu::run_batch(&inp, &mut |_, _| {}));
        assert!(inside == lanes, "{what}: run from inside the pool differs");
        for (k, (s, job)) in lanes.iter().zip(&b.jobs).enumerate() {
            let scalar = cpu::run_job(&inp, job, None);
            assert_eq!(
                bytemuck::bytes_of(s),
                bytemuck::bytes_of(&scalar),
                "{what}: job {k}: lanes {s:?}\nscalar {scalar:?}"
            );
            outcomes.insert(Outcome::from_code(s.status).name());
        }
    };
    for (terrain, start, goal, samples) in [
        ("rough-field", [2.0, 8.0], [22.0, 8.0], 4),
        ("slope-up20-roll20", [2.0, 3.0], [12.0, 3.0], 1),
        ("bump-turns", [2.0, 2.0], [17.0, 18.0], 2),
    ] {
        let t = Terrain::load(terrain).unwrap();
        for rover in [Rover::rocky8(), Rover::p3at()] {
            let mut req = hfta::bench::hfta512_request(12);
            req.start = start;
            req.goal = goal;
            req.rover = rover.clone();
            req.batch.soil_samples = samples;
            if rover.wheels_b.len() == 4 {
                req.batch.law = hfta::control::follower::Law::Adaptive;
            }
            let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {})
                .unwrap_or_else(|e| panic!("{terrain}: {e}"));
            check(terrain, &out.batch);
        }
    }
    // Straight through a boulder beside paths that drive on.
    let t = Terrain::load("mars-yard").unwrap();
    let b = Batch::new(
        &t,
        &Rover::p3at(),
        &[
            named(vec![[4.8, 0.35], [5.95, 0.35]]),
            named(vec![[1.0, 1.0], [3.0, 1.5]]),
        ],
        &BatchSpec::default(),
    )
    .unwrap();
    check("boulder", &b);
    println!("outcomes seen: {outcomes:?}");
    assert!(outcomes.len() >= 3, "too few kinds of ending: {outcomes:?}");
}

/// Planning keeps the rover's half-width plus a margin from the map's edge: on the shipped
/// terrains no candidate ends off the map (hfta-512 lost 22 of 512 that way when the edge
/// counted as free and the clearance was 0.3 m for a 0.39 m half-width).
#[test]
fn no_candidate_leaves_the_map_on_the_shipped_terrains() {
    let cases = [
        ("hemisphere", [12.0, 6.0], [32.0, 6.0], Rover::rocky8(), 512),
        ("bump-turns", [2.0, 2.0], [17.0, 18.0], Rover::rocky8(), 128),
        ("rough-field", [2.0, 8.0], [22.0, 8.0], Rover::rocky8(), 64),
        ("rough-field", [2.0, 8.0], [10.0, 8.0], Rover::p3at(), 64),
        ("mars-yard", [0.5, 1.5], [5.5, 1.5], Rover::p3at(), 128),
    ];
    for (name, start, goal, rover, n) in cases {
        let t = Terrain::load(name).unwrap();
        let mut req = hfta::bench::hfta512_request(n);
        (req.start, req.goal, req.rover) = (start, goal, rover);
        let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
        let off = out
            .results
            .iter()
            .filter(|r| r.outcome == Outcome::OffMap)
            .count();
        assert_eq!(
            off, 0,
            "{name} with {}: {off} of {n} candidates end off the map",
            req.rover.name
        );
        let [x0, y0, x1, y1] = t.height.extent_w();
        let margin = req.rover.planning_clearance_m() - 0.5 * t.height.cell_m;
        for c in &out.planned.candidates {
            for p in &c[1..c.len() - 1] {
                let edge = (p[0] - x0).min(x1 - p[0]).min(p[1] - y0).min(y1 - p[1]);
                assert!(
                    edge >= margin - 0.05,
                    "{name}: waypoint {p:?} is {edge} m from the edge"
                );
            }
        }
    }
}

/// `--footprint-m` reaches the maps `hfta plan` plans on (it once loaded the terrain with the
/// default goodness knobs whatever the flag said): two footprints, two D* paths.
#[test]
fn the_footprint_changes_the_maps_hfta_plan_uses() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut dstar = Vec::new();
    for f in ["0.2", "0.7"] {
        let out = hfta(
            &[
                "plan",
                "hemisphere",
                "--start",
                "12,6",
                "--goal",
                "32,6",
                "--candidates",
                "4",
                "--footprint-m",
                f,
                "--out",
                "p.json",
            ],
            d,
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let plan: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("p.json")).unwrap()).unwrap();
        dstar.push(plan["dstar"].clone());
    }
    assert_ne!(dstar[0], dstar[1]);
}

/// The model's edges on the steepest shipped descent: a P3-AT that cannot stop in time passes
/// the goal and arrives there (it used to turn back at speed to a carrot behind it and run off
/// the map: 38 of 128 on the calibrated sand, 74 of 128 on wood), and one the wheels no longer
/// hold is a `runaway`. The runaways are checked on their traces, step by step, against the
/// rule as written (faster than the command by half the cruise speed for a whole 5 s window),
/// not against the kernel's own counter.
#[test]
fn slope_down20_p3at_arrives_past_the_goal_or_runs_away_never_off_the_map() {
    let lib = hfta::terrain::soil::SoilLibrary::builtin();
    for soil in ["roams-sand", "wood-board"] {
        let t = Terrain::load("slope-down20")
            .unwrap()
            .with_uniform_soil(lib.get(soil).unwrap().clone());
        let mut req = hfta::bench::hfta512_request(128);
        (req.start, req.goal, req.rover) = ([2.0, 3.0], [12.0, 3.0], Rover::p3at());
        let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
        let count = |o: Outcome| out.results.iter().filter(|r| r.outcome == o).count();
        assert_eq!(count(Outcome::OffMap), 0, "{soil}: off the map");
        assert!(count(Outcome::Reached) > 0, "{soil}: none reached");
        let batch = &out.batch;
        let cruise = req.rover.follower.cruise_speed_mps;
        let window = (5.0 / batch.plant.params.dt).round() as usize;
        let mut runaways = 0;
        for (k, r) in out.results.iter().enumerate() {
            let (res, trace) = batch.trace(k);
            assert_eq!(
                res.outcome, r.outcome,
                "{soil} cand{k}: trace and batch agree"
            );
            // Whole windows (steps 1..=w, w+1..=2w, ...) in which every step ran over.
            let over: Vec<bool> = trace.iter().map(|p| p.v - p.v_cmd > 0.5 * cruise).collect();
            let full = over
                .chunks(window)
                .any(|c| c.len() == window && c.iter().all(|&o| o));
            if r.outcome == Outcome::Runaway {
                runaways += 1;
                assert!(
                    full,
                    "{soil} cand{k}: a runaway with no window wholly over speed"
                );
            } else {
                assert!(
                    !full,
                    "{soil} cand{k}: {:?} after a whole window over speed",
                    r.outcome
                );
            }
        }
        assert!(
            runaways > 0,
            "{soil}: the descent has runaways (the model slides on it)"
        );
    }
}
