//! `hfta bench`: the hfta-512 workload and the rollout-scaling workload, for a user.

use std::time::Instant;

use anyhow::Context;

use hfta::bench;
use hfta::pipeline::{self, Throughput};
use hfta::terrain::Terrain;

use super::common::BackendArgs;

/// Arguments of `hfta bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    backend: BackendArgs,
    /// Candidates of the plan workload.
    #[arg(long, value_parser = super::numbers::candidates(), default_value_t = 512)]
    candidates: usize,
    /// Repeats of the plan workload, or of each plan of the refinement study (the median is
    /// reported).
    #[arg(long, value_parser = super::numbers::count(1, 1000), default_value_t = 3)]
    repeat: usize,
    /// Also run the rollout-scaling workload up to this many rollouts (0: skip).
    #[arg(long, value_parser = super::numbers::count(0, hfta::rollout::MAX_ROLLOUTS as u64), default_value_t = 0)]
    scaling_max: usize,
    /// Also run the time-step study: the hfta-512 candidates at dt 0.005 to 0.08 s against
    /// 0.0025 s (energy and path error per rollout, median and p95, and outcome agreement).
    #[arg(long)]
    dt_study: bool,
    /// Instead of the plan workload: the refinement study, --pairs seeded random start/goal
    /// pairs per seed over hemisphere, bump-turns, rough-field and mars-yard (both rovers),
    /// the refined plan against a one-shot plan of --candidates.
    #[arg(long)]
    refine_study: bool,
    #[command(flatten)]
    study: super::bench_refine::RefineStudyArgs,
    /// Instead: the re-ranking's timing, one decision of 512 fresh candidates and the hfta-512
    /// remainder under 2 soil samples (`--repeat` times) on the re-ranker's 1 thread and on 2,
    /// and the 9 Hz loop's period beside it.
    #[arg(long)]
    replan: bool,
    /// Only the camera workload instead: time per frame of the overhead-camera localizer at
    /// 320x240 and 640x480 on one thread (feature `vision`).
    #[arg(long)]
    camera: bool,
    /// Also write the figures as JSON to this file (stage medians, every run, throughput,
    /// lane code, threads, dt, the scaling rows).
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

#[cfg(feature = "vision")]
fn camera() -> anyhow::Result<()> {
    use hfta::vision::bench;
    println!("camera localizer (synthetic yard frames, one OpenCV thread), mean per frame:");
    println!(
        "  {:>9} {:>12} {:>10} {:>12} {:>10}",
        "size", "tracking ms", "frames/s", "cold ms", "frames/s"
    );
    for (w, h) in [(320, 240), (640, 480)] {
        let wl = bench::workload(w, h)?;
        let (tr, cold) = bench::per_frame_ms(&wl, 300)?;
        println!(
            "  {:>9} {:>12.3} {:>10.0} {:>12.3} {:>10.0}",
            format!("{w}x{h}"),
            tr,
            1e3 / tr,
            cold,
            1e3 / cold
        );
    }
    Ok(())
}

#[cfg(not(feature = "vision"))]
fn camera() -> anyhow::Result<()> {
    anyhow::bail!(
        "`hfta bench --camera` needs the `vision` feature (OpenCV): `cargo run --release --features vision -- bench --camera`"
    )
}

pub fn run(a: BenchArgs) -> anyhow::Result<()> {
    if a.camera {
        return camera();
    }
    if a.refine_study {
        return super::bench_refine::refine_study(
            &a.study,
            &a.backend,
            a.candidates,
            a.repeat,
            &a.json,
        );
    }
    if a.replan {
        let t = Terrain::load("hemisphere").context("the shipped hemisphere terrain")?;
        for threads in [1, 2] {
            let (n, repeat, choice) = (a.candidates, a.repeat.max(1), a.backend.backend);
            let r = hfta::bench::replan::study(&t, n, 2, threads, repeat, 10.0, choice)?;
            println!("{r}");
        }
        return Ok(());
    }
    let t = Terrain::load("hemisphere").context("the shipped hemisphere terrain")?;
    let req = bench::hfta512_request(a.candidates.max(1));
    let mut backend = a.backend.select()?;
    let mut runs = Vec::new();
    for _ in 0..a.repeat.max(1) {
        runs.push(pipeline::plan(&t, &req, &mut backend, &mut |_, _, _| {})?);
    }
    let times: Vec<_> = runs.iter().map(|r| r.times).collect();
    let tm = bench::median_stages(&times);
    // The throughput of the run whose rollout stage took the median time.
    let mut by_rollout: Vec<usize> = (0..runs.len()).collect();
    by_rollout.sort_by(|&x, &y| runs[x].times.rollout_s.total_cmp(&runs[y].times.rollout_s));
    let m = &runs[by_rollout[runs.len() / 2]];
    println!(
        "hfta-{} (hemisphere, rocky8, 20 m, dt {} s), backend {}, per-stage medians of {}:",
        a.candidates,
        req.batch.dt,
        m.backend,
        runs.len()
    );
    println!("  maps        {:8.3} s", tm.maps_s);
    println!(
        "  planning    {:8.3} s  (D* Lite, perturbation, QP smoothing)",
        tm.planning_s
    );
    println!("  batch       {:8.3} s", tm.batch_s);
    println!("  rollouts    {:8.3} s", tm.rollout_s);
    println!("  ranking     {:8.3} s", tm.rank_s);
    println!("  total       {:8.3} s", tm.total_s);
    print_throughput("  ", &m.throughput);
    let mut scaling = Vec::new();
    if a.scaling_max > 0 {
        println!(
            "rollout-scaling (hfta-512 candidates repeated), backend {}:",
            m.backend
        );
        println!(
            "  {:>8} {:>10} {:>12} {:>14} {:>14}",
            "rollouts", "wall s", "rollouts/s", "wheel-steps/s", "sim s / s"
        );
        let cands = &m.planned.candidates;
        for n in bench::scaling_sizes(a.scaling_max) {
            let b = bench::scaling_batch(&t, cands, n);
            let t0 = Instant::now();
            let bar = super::progress::bar(n as u64, "rollouts");
            let (r, _) = backend.run(&b, &mut |d, _| bar.set_position(d as u64))?;
            bar.finish_and_clear();
            let wall = t0.elapsed().as_secs_f64();
            let th = Throughput::of(&b, &r, wall);
            println!(
                "  {:>8} {:>10.3} {:>12.0} {:>14.3e} {:>14.0}",
                n, wall, th.rollouts_per_s, th.wheel_steps_per_s, th.sim_s_per_s
            );
            scaling.push(bench::ScalingRow {
                wall_s: wall,
                throughput: th,
            });
        }
    }
    let dt_study = if a.dt_study {
        Some(run_dt_study(
            &t,
            &req.rover,
            &m.planned.candidates,
            &mut backend,
        )?)
    } else {
        None
    };
    if let Some(path) = &a.json {
        let report = bench::BenchReport {
            workload: format!("hfta-{}", a.candidates),
            backend: m.backend.clone(),
            lanes: hfta::rollout::cpu::lanes::simd_name(),
            threads: rayon::current_num_threads(),
            dt_s: req.batch.dt,
            candidates: a.candidates,
            repeats: runs.len(),
            stage_medians_s: tm,
            runs: times,
            throughput: m.throughput,
            scaling,
            dt_study,
        };
        hfta::io::write_json_atomic(path, &report)
            .with_context(|| format!("{}: cannot write", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn print_throughput(ind: &str, th: &Throughput) {
    println!(
        "{ind}{} rollouts: {:.0} rollouts/s, {:.3e} wheel-steps/s, {:.0} simulated s per wall s",
        th.rollouts, th.rollouts_per_s, th.wheel_steps_per_s, th.sim_s_per_s
    );
}

/// The dt study on the plan's candidates, printed as a table.
fn run_dt_study(
    t: &Terrain,
    rover: &hfta::rollout::Rover,
    candidates: &[Vec<[f32; 2]>],
    backend: &mut hfta::rollout::backend::Backend,
) -> anyhow::Result<hfta::bench::dt_study::DtStudy> {
    use hfta::bench::dt_study::{self, MAX_MEDIAN_REL, MAX_P95_REL, MIN_SAME_OUTCOME};
    let paths = hfta::path::NamedPath::numbered("cand", 0, candidates);
    let (reference, dts) = bench::DT_STUDY;
    eprintln!(
        "dt study: {} rollouts at dt {reference} s (reference) and {dts:?} s",
        paths.len()
    );
    let s = dt_study::study(t, rover, &paths, reference, &dts, backend)?;
    println!(
        "dt study ({} rollouts against dt {} s, {:.2} s of rollouts; passes: median <= {}%, \
         p95 <= {}%, outcomes >= {}% the same):",
        s.rollouts,
        s.reference_dt_s,
        s.reference_wall_s,
        MAX_MEDIAN_REL * 100.0,
        MAX_P95_REL * 100.0,
        MIN_SAME_OUTCOME * 100.0
    );
    println!(
        "  {:>6} {:>8} {:>16} {:>16} {:>8} {:>7}",
        "dt s", "wall s", "energy med/p95 %", "p.err med/p95 %", "same %", "passes"
    );
    for r in &s.rows {
        println!(
            "  {:>6} {:>8.3} {:>7.2} / {:>6.2} {:>7.2} / {:>6.2} {:>8.1} {:>7}",
            r.dt_s,
            r.wall_s,
            r.energy_rel.median * 100.0,
            r.energy_rel.p95 * 100.0,
            r.path_error_rel.median * 100.0,
            r.path_error_rel.p95 * 100.0,
            r.same_outcome * 100.0,
            if r.passes { "yes" } else { "no" }
        );
    }
    match s.largest_passing_dt_s {
        Some(dt) => println!("  largest passing dt: {dt} s"),
        None => println!("  no dt passes"),
    }
    Ok(s)
}
