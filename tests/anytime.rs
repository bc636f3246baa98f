//! The anytime plan (`hfta plan --time-budget S` / `--step-budget N`): its prior draws are the
//! one-shot plan's, it keeps to its budget, a budget of wheel-steps repeats the plan, it beats
//! a one-shot plan of the same wheel-steps on seeded pairs, and the command line writes what it
//! screened.

use hfta::bench::refine_study::{self, Contender};
use hfta::pipeline::PlanOutcome;
use hfta::refine::IterationStats;
use hfta::refine::anytime::{self, AnytimeParams, Budget, Screening};
use hfta::rollout::backend::Backend;
use hfta::rollout::gpu::{GpuContext, adapter_required};
use hfta::terrain::Terrain;

fn anytime_on(
    t: &Terrain,
    ap: &AnytimeParams,
    backend: &mut Backend,
) -> (PlanOutcome, Vec<IterationStats>, Screening) {
    let req = hfta::bench::hfta512_request(512);
    anytime::plan(t, &req, ap, backend, &mut |_, _, _| {}).unwrap()
}

/// A prior draw keeps its name and its path: the anytime plan's `cand17` is the one-shot
/// plan's `cand17`, point for point (the one-shot plan built by the pipeline, not by the
/// anytime plan's code).
#[test]
fn the_prior_draws_are_the_one_shot_plans_and_a_step_budget_repeats() {
    let t = Terrain::load("hemisphere").unwrap();
    let one = hfta::pipeline::plan(
        &t,
        &hfta::bench::hfta512_request(512),
        &mut Backend::Cpu,
        &mut |_, _, _| {},
    )
    .unwrap();
    let budget = one.batch.wheel_steps(&one.results);
    let ap = AnytimeParams::new(Budget::WheelSteps(budget));
    let (out, stats, sc) = anytime_on(&t, &ap, &mut Backend::Cpu);
    let mut prior = 0;
    for s in &out.scores {
        let Some(k) = s
            .name
            .strip_prefix("cand")
            .and_then(|r| r.split(' ').next())
            .and_then(|k| k.parse::<usize>().ok())
        else {
            assert!(s.name.starts_with("it"), "{}", s.name);
            continue;
        };
        if k < 512 {
            let theirs = one.scores.iter().find(|o| o.candidate == k).unwrap();
            assert_eq!(theirs.name, s.name);
            assert_eq!(
                out.batch.path_points(s.candidate),
                one.batch.path_points(theirs.candidate),
                "{}",
                s.name
            );
            prior += 1;
        }
    }
    assert!(
        prior >= ap.keep,
        "{prior} prior draws among the fine candidates"
    );
    // What it says it screened adds up, and it kept to the budget (an iteration is started
    // only while the last one's cost fits).
    assert_eq!(sc.fine, out.scores.len());
    assert_eq!(out.results.len(), sc.fine);
    assert!(sc.screened >= sc.prior_draws && sc.prior_draws >= ap.chunk);
    let spent = sc.coarse_wheel_steps + sc.fine_wheel_steps;
    assert_eq!(stats.last().unwrap().wheel_steps, Some(spent));
    assert!(spent <= budget, "{spent} wheel-steps spent of {budget}");
    assert!(spent as f64 >= 0.8 * budget as f64, "{spent} of {budget}");
    assert!(stats.len() >= 3, "{stats:?}");
    // The best never gets worse.
    for w in stats.windows(2) {
        assert!(w[1].best <= w[0].best, "{stats:?}");
    }
    // A budget of wheel-steps is the same plan again.
    let (again, _, sc2) = anytime_on(&t, &ap, &mut Backend::Cpu);
    let names = |o: &PlanOutcome| o.scores.iter().map(|s| s.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&out), names(&again));
    assert_eq!(sc.coarse_wheel_steps, sc2.coarse_wheel_steps);
}

/// When a whole iteration no longer fits a budget of wheel-steps, the trust region alone runs
/// on: the last iterations add its draws only (no population, nothing from the prior), they
/// start only while their cost fits, and the plan spends more of its budget than the whole
/// iterations had.
#[test]
fn the_tail_of_the_budget_goes_to_the_trust_region_alone() {
    let t = Terrain::load("hemisphere").unwrap();
    let req = hfta::bench::hfta512_request(512);
    let one = hfta::pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let budget = one.batch.wheel_steps(&one.results);
    let mut ap = AnytimeParams::new(Budget::WheelSteps(budget));
    // A screen of 45% (the default before 0.3) leaves this budget's whole iterations at 92.6%
    // of it; with 0.3 they happen to end at 98.7%, where no round of the region fits.
    ap.screen_share = 0.45;
    let (_, stats, sc) = anytime_on(&t, &ap, &mut Backend::Cpu);
    let is_tail = |w: &[IterationStats]| {
        w[1].mean_m.is_none()
            && w[1].from_prior == 0
            && w[1].candidates == w[0].candidates + ap.polish
    };
    let first = stats
        .windows(2)
        .position(is_tail)
        .expect("some rounds of the trust region alone")
        + 1;
    assert!(first >= 2, "whole iterations come first: {first}");
    assert!(
        stats[first..].windows(2).all(is_tail),
        "once the tail starts, every round is the trust region's"
    );
    let steps = |i: usize| stats[i].wheel_steps.unwrap();
    let (whole, spent) = (steps(first - 1), steps(stats.len() - 1));
    assert_eq!(spent, sc.coarse_wheel_steps + sc.fine_wheel_steps);
    // What each round spent, and the most a round may pass the budget by: the spread of the
    // rounds' costs.
    let rounds: Vec<u64> = (first..stats.len())
        .map(|i| steps(i) - steps(i - 1))
        .collect();
    let spread = rounds.iter().max().unwrap() - rounds.iter().min().unwrap();
    println!("budget {budget}, whole iterations {whole}, with the tail {spent}, rounds {rounds:?}");
    assert!(spent > whole, "{spent} {whole}");
    assert!(spent <= budget + spread, "{spent} > {budget} + {spread}");
}

/// `hfta bench --refine-study --repeat 3`: each pair's plans run three times and its row holds
/// the medians. At equal wheel-steps the plans are the same every run, so the median costs are
/// the single run's, bit for bit.
#[test]
fn the_study_repeats_each_plan_and_keeps_the_medians() {
    let c = Contender::Anytime {
        candidates: 512,
        wall: false,
    };
    let study =
        |repeats| refine_study::study(3, 2, c, 1, repeats, &mut Backend::Cpu, &mut |_| {}).unwrap();
    let (once, thrice) = (study(1), study(3));
    assert_eq!(once.len(), thrice.len());
    for (a, b) in once.iter().zip(&thrice) {
        assert_eq!((a.runs, b.runs), (1, 3));
        assert_eq!((a.start, a.goal), (b.start, b.goal));
        assert_eq!(a.one_shot.to_bits(), b.one_shot.to_bits(), "{a:?} {b:?}");
        assert_eq!(a.refined.to_bits(), b.refined.to_bits(), "{a:?} {b:?}");
        assert!(b.one_shot_s > 0.0 && b.refined_s > 0.0, "{b:?}");
    }
}

/// Ten seeded pairs (seed 1) over the terrains and both rovers: the anytime plan given the
/// one-shot plan's wheel-steps is lower on at least 8, never higher by more than 0.5%, and
/// lower by a median of at least 6% (measured: lower on all 10, median 12.6%; 3.3% before the
/// refinement had finer modes than the prior's, 4.0% before the trust region took 8 fine
/// rollouts of every iteration).
#[test]
fn at_equal_wheel_steps_it_beats_the_one_shot_plan() {
    let c = Contender::Anytime {
        candidates: 512,
        wall: false,
    };
    let rows = refine_study::study(10, 1, c, 1, 1, &mut Backend::Cpu, &mut |r| {
        println!("{r:?}")
    })
    .unwrap();
    let s = refine_study::Summary::of(&rows);
    assert!(s.lower >= 8, "{s}");
    assert_eq!(s.higher_half_pct, 0, "{s}");
    // The finer modes (4-6, the refinement's alone) are what take the gain past the prior's
    // shape space: 12.6% on these pairs with them, 3.3% with the three coarse modes only.
    assert!(s.median_gain >= 0.06, "{s}");
}

/// On the long diagonals where the anytime plan's screen and estimate end on the one-shot
/// plan's own best (the same draw: bump-turns and rough-field at plan seed 1, rough-field at
/// 3), the trust region around the best is what lowers it, at equal wheel-steps: without it
/// the best is no lower; with it, lower by at least 0.1%.
#[test]
fn the_trust_region_lowers_the_best_the_screen_shares_with_the_one_shot_plan() {
    use hfta::bench::refine_study::DIAGONALS;
    for (k, seed) in [(0, 1), (1, 1), (1, 3)] {
        let (name, start, goal) = DIAGONALS[k];
        let t = Terrain::load(name).unwrap();
        let mut req = hfta::bench::hfta512_request(512).seed(seed);
        (req.start, req.goal) = (start, goal);
        let one = hfta::pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
        let refs = hfta::rollout::cost::references(&one.results);
        let one_best = refine_study::best_of(&one.results, &req, refs);
        let mut ap = AnytimeParams::new(Budget::WheelSteps(one.batch.wheel_steps(&one.results)));
        ap.seed = seed;
        // The screen these diagonals were found with (45%, the default before 0.3): with the
        // default's shorter screen the estimate's own draws already beat the one-shot best on
        // bump-turns, and the region's part is no longer the whole of the gain.
        ap.screen_share = 0.45;
        let refined = |ap: &AnytimeParams| {
            let (o, _, _) =
                anytime::plan(&t, &req, ap, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
            refine_study::best_of(&o.results, &req, refs)
        };
        let with = refined(&ap);
        ap.polish = 0;
        let without = refined(&ap);
        assert!(
            without >= one_best,
            "{name} seed {seed}: {without} < {one_best} already"
        );
        assert!(
            with < 0.999 * one_best,
            "{name} seed {seed}: {with} against the one-shot plan's {one_best}"
        );
    }
}

/// With the screen's first chunk alone, the GPU backend keeps the same candidates and finds
/// the same best (lavapipe in CI).
#[test]
fn the_gpu_backend_screens_to_the_same_plan() {
    let g = match GpuContext::acquire(true) {
        Ok(Some(g)) => g,
        _ if adapter_required() => panic!("HFTA_REQUIRE_GPU is set but no wgpu adapter was found"),
        _ => {
            eprintln!("skipping: no wgpu adapter (install mesa-vulkan-drivers for lavapipe)");
            return;
        }
    };
    let t = Terrain::load("hemisphere").unwrap();
    let mut ap = AnytimeParams::new(Budget::WheelSteps(1));
    ap.screen_share = 1e-9;
    let (cpu, cs, _) = anytime_on(&t, &ap, &mut Backend::Cpu);
    let (gpu, gs, gsc) = anytime_on(&t, &ap, &mut Backend::Gpu(Box::new(g)));
    assert_eq!(gsc.prior_draws, ap.chunk);
    assert_eq!(cpu.scores.len(), gpu.scores.len());
    assert!(
        (cs[0].best - gs[0].best).abs() <= 1e-3 * cs[0].best.abs(),
        "{cs:?} {gs:?}"
    );
}

#[test]
fn hfta_plan_plans_within_a_time_budget_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args(["plan", "hemisphere", "--start", "12,6", "--goal", "32,6"])
            .args(extra)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let o = run(&["--time-budget", "0.5"]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("screened "), "{stdout}");
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("plan.json")).unwrap()).unwrap();
    let sc = &plan["screening"];
    assert_eq!(sc["budget"]["wall_s"], 0.5);
    assert_eq!(sc["dt_s"].as_f64(), Some(0.1));
    let fine = sc["fine"].as_u64().unwrap() as usize;
    assert_eq!(plan["ranking"].as_array().unwrap().len(), fine);
    assert!(sc["screened"].as_u64().unwrap() as usize > fine);
    let its = plan["refinement"].as_array().unwrap();
    assert!(its.iter().all(|i| i["wall_s"].as_f64().is_some()));
    assert!(dir.path().join("plan-refine.png").exists());
    // Bad budgets and mixed modes are refused, naming the option.
    for (args, says) in [
        (&["--time-budget", "0"][..], "--time-budget"),
        (&["--time-budget", "nan"][..], "--time-budget"),
        (&["--step-budget", "0"][..], "--step-budget"),
        (
            &["--time-budget", "1", "--iterations", "3"][..],
            "cannot be used with",
        ),
    ] {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
