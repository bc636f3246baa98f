//! `hfta plan`: the whole pipeline, with the ranking, the plan JSON and two pictures.

use std::path::PathBuf;

use anyhow::Context;

use hfta::pipeline::{PlanOutcome, PlanRequest};
use hfta::plan_file::PlanFile;
use hfta::refine::IterationStats;
use hfta::refine::anytime::Screening;

use hfta::refine::choice::RefinedPlan;
use hfta::rollout::cost::{self, Score};
use hfta::terrain::open::Coords;
use hfta::viz::figures;

use super::common::{MapsArgs, RolloutArgs, TerrainArgs};
use super::points::Point;

/// The plan as GeoJSON, written atomically.
fn write_geojson(
    path: &std::path::Path,
    t: &hfta::terrain::Terrain,
    out: &PlanOutcome,
) -> anyhow::Result<()> {
    let v = hfta::geojson::plan(t.georef.as_ref(), &out.planned.dstar, &out.scores, &|k| {
        out.batch.path_points(k).to_vec()
    });
    let what = format!(
        "{} LineStrings in WGS84 lon/lat from {}",
        out.scores.len() + 1,
        t.georef.as_ref().map_or("?", |g| g.crs.as_str())
    );
    super::common::write_geojson(path, v, &what)
}

/// Arguments of `hfta plan`.
#[derive(clap::Args, Debug)]
pub struct PlanArgs {
    #[command(flatten)]
    pub terrain: TerrainArgs,
    #[command(flatten)]
    pub maps: MapsArgs,
    /// Start `X,Y`, metres.
    #[arg(long, allow_hyphen_values = true)]
    pub start: Point,
    /// Goal `X,Y`, metres.
    #[arg(long, allow_hyphen_values = true)]
    pub goal: Point,
    /// Candidates (the first follows the D* path).
    #[arg(long, value_parser = super::numbers::candidates(), default_value_t = 512)]
    pub candidates: usize,
    /// Perturbation seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Skip the QP smoothing.
    #[arg(long)]
    pub no_smooth: bool,
    #[command(flatten)]
    pub rollout: RolloutArgs,
    /// Plan JSON (chosen path, ranking, stage times).
    #[arg(long, default_value = "plan.json")]
    pub out: PathBuf,
    /// Terrain with the candidates coloured by cost and the chosen one bold (default: beside
    /// --out, `STEM.png`).
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Power against time of the chosen path, thesis Figure 5b (default: `STEM-power.png`
    /// beside --out).
    #[arg(long)]
    pub power_png: Option<PathBuf>,
    /// Rows of the ranking to print.
    #[arg(long, default_value_t = 12)]
    pub top: usize,
    #[command(flatten)]
    pub refine: super::refine_args::RefineArgs,
    /// What --start and --goal are: `local` metres of the terrain (default) or `crs`, the
    /// DEM's own coordinates (easting,northing, or lon,lat for a geographic DEM).
    #[arg(long, value_enum, default_value_t = Coords::Local)]
    pub coords: Coords,
    /// Also write the D* path, the candidates and the chosen path as GeoJSON (WGS84 lon/lat,
    /// RFC 7946) for GIS tools; needs a GeoTIFF terrain with GeoKeys (geographic or UTM).
    #[arg(long)]
    pub geojson: Option<PathBuf>,
    #[command(flatten)]
    pub figures: super::common::FigureArgs,
}

/// A picture's path: the one given, else beside `--out` with its stem (`runs/a.json` ->
/// `runs/a.png`, `runs/a-power.png`), never silently in the working directory.
fn picture(a: &PlanArgs, given: &Option<PathBuf>, suffix: &str) -> PathBuf {
    given.clone().unwrap_or_else(|| {
        let stem = a
            .out
            .file_stem()
            .map_or("plan".into(), |s| s.to_string_lossy());
        a.out.with_file_name(format!("{stem}{suffix}"))
    })
}

impl PlanArgs {
    /// `cargo run --release` with no arguments: the hfta-512 workload.
    pub fn demo() -> Self {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            a: PlanArgs,
        }
        Wrap::parse_from(["hfta", "hemisphere", "--start", "12,6", "--goal", "32,6"]).a
    }
}

pub fn run(a: PlanArgs) -> anyhow::Result<()> {
    // The GPU (where asked for) is made ready while the terrain loads and the maps and D* run.
    let (mut backend, note) = a.rollout.backend_spawned(&a.rollout.rover()?);
    let t = a
        .terrain
        .open(a.rollout.soil.as_deref(), Some(a.maps.footprint_m))?;
    anyhow::ensure!(
        a.geojson.is_none() || t.georef.is_some(),
        "--geojson: terrain `{}` has no coordinate system (GeoJSON needs a GeoTIFF with GeoKeys)",
        t.name
    );
    let refine = a
        .refine
        .resolve(a.candidates, a.seed, a.rollout.soil_samples)?;
    let first = refine.first_candidates(a.candidates);
    let point = |p: &Point, what: &str| {
        t.local_point(p.0, a.coords)
            .with_context(|| format!("--{what} with --coords crs"))
    };
    let maps = a.maps.options();
    let req = PlanRequest::new(point(&a.start, "start")?, point(&a.goal, "goal")?)
        .candidates(first)
        .seed(a.seed)
        .smooth(!a.no_smooth)
        .batch(a.rollout.spec())
        .rover(a.rollout.rover()?)
        .weights(a.rollout.weights())
        .rank_by(a.rollout.rank_by)
        .triage(maps.triage)
        .goodness(maps.goodness);
    let what = refine.describe(&req);
    eprintln!(
        "planning on {} ({} x {} cells), {what} x {} soil samples, rover {}",
        t.name, t.height.nx, t.height.ny, req.batch.soil_samples, req.rover.name
    );
    let mut stages = super::progress::Stages::default();
    let mut progress = |stage: &str, done: usize, total: usize| stages.update(stage, done, total);
    let RefinedPlan {
        outcome: out,
        iterations,
        screening,
    } = refine
        .plan(&t, &req, &mut backend, &mut progress)
        .context("planning")?;
    if let Some(n) = note.get() {
        eprintln!("hfta: {n}");
    }
    if iterations.len() > 1 || screening.is_some() {
        super::refine_args::report(&iterations, screening.as_ref());
    }
    report(&a, &t, &req, &out, iterations, screening)
}

fn report(
    a: &PlanArgs,
    t: &hfta::terrain::Terrain,
    req: &PlanRequest,
    out: &PlanOutcome,
    iterations: Vec<IterationStats>,
    screening: Option<Screening>,
) -> anyhow::Result<()> {
    let tm = &out.times;
    let th = &out.throughput;
    println!(
        "stages: maps {:.3} s, planning {:.3} s, batch {:.3} s, rollouts {:.3} s ({}), ranking {:.3} s; total {:.3} s",
        tm.maps_s, tm.planning_s, tm.batch_s, tm.rollout_s, out.backend, tm.rank_s, tm.total_s
    );
    println!(
        "rollouts: {} at {:.0}/s, {:.2e} wheel-steps/s, {:.0} simulated s per wall s",
        th.rollouts, th.rollouts_per_s, th.wheel_steps_per_s, th.sim_s_per_s
    );
    let shown: Vec<Score> = out.scores.iter().take(a.top).cloned().collect();
    print!("{}", cost::table(&shown, req.batch.soil_samples));
    let failed = out.scores.iter().filter(|s| s.p_fail >= 1.0).count();
    if out.scores.len() > shown.len() {
        println!(
            "... {} more ({} failed in every sample)",
            out.scores.len() - shown.len(),
            failed
        );
    }
    let mut file = PlanFile::from_outcome(t, req, out, iterations)?;
    file.screening = screening;
    let best = &file.chosen;
    println!(
        "chosen: {} ({}, {:.1} J, {:.2} m*s)",
        best.name,
        best.predicted.outcome.name(),
        best.predicted.energy_j,
        best.predicted.path_error_ms
    );
    file.write(&a.out)
        .with_context(|| format!("{}: cannot write", a.out.display()))?;
    println!("wrote {}", a.out.display());
    if let Some(g) = &a.geojson {
        write_geojson(g, t, out)?;
    }
    plan_picture(a, t, req, out, &file.chosen.points)?;
    // The figures after the plan file: one that cannot be drawn loses nothing.
    if file.refinement.len() > 1 || file.screening.is_some() {
        super::refine_args::figure(
            &file.refinement,
            file.screening.as_ref(),
            &a.figures,
            &picture(a, &a.refine.refine_png, "-refine.png"),
        )?;
    }
    // Power against time of the chosen path, nominal soil.
    let (_, trace) = out.batch.trace(best.candidate * out.batch.n_samples);
    let t_s: Vec<f32> = trace.iter().map(|p| p.t).collect();
    let power_w: Vec<f32> = trace.iter().map(|p| p.power_w).collect();
    a.figures.save(
        &figures::power_chart(&best.name, &t_s, &power_w, best.predicted.energy_j),
        &picture(a, &a.power_png, "-power.png"),
        "wheel power of the chosen path against time",
    )
}

/// The terrain picture: candidates coloured by cost, failures dark, D* and the chosen path.
fn plan_picture(
    a: &PlanArgs,
    t: &hfta::terrain::Terrain,
    req: &PlanRequest,
    out: &PlanOutcome,
    chosen_pts: &[[f32; 2]],
) -> anyhow::Result<()> {
    let layers = figures::PlanLayers {
        dstar: &out.planned.dstar,
        candidates: out
            .scores
            .iter()
            .rev()
            .map(|s| figures::CandidateLine {
                pts: out.batch.path_points(s.candidate),
                cost: (s.p_fail < 1.0).then_some(s.cost_mean),
            })
            .collect(),
        chosen: Some(chosen_pts),
        start: req.start,
        goal: req.goal,
    };
    let title = format!(
        "{}: {} candidates, rover {}",
        t.name,
        out.scores.len(),
        req.rover.name
    );
    a.figures.save(
        &figures::plan_map(&title, &t.height, &out.maps.triage, &layers),
        &picture(a, &a.png, ".png"),
        "terrain, candidates by cost, D* and chosen path",
    )
}
