//! `hfta validate`: plan, then drive candidates spanning the ranking on the simulated Pioneer
//! and print predicted beside executed, with the rank correlation of the HFTA cost.

use std::path::PathBuf;

use anyhow::Context;

use hfta::control::ControllerKind;
use hfta::pipeline::{self, PlanRequest};
use hfta::yard::drive::config::DriveConfig;
use hfta::yard::review::validate;
use hfta::yard::sim::pioneer::SimConfig;

use super::common::{MapsArgs, Point, RolloutArgs, TerrainArgs, write_json};

/// Arguments of `hfta validate`.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    maps: MapsArgs,
    /// Start `X,Y`, metres.
    #[arg(long, allow_hyphen_values = true)]
    start: Point,
    /// Goal `X,Y`, metres.
    #[arg(long, allow_hyphen_values = true)]
    goal: Point,
    /// Candidates to plan.
    #[arg(long, value_parser = super::numbers::candidates(), default_value_t = 64)]
    candidates: usize,
    /// Perturbation seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Candidates to drive: the best, the worst that succeeded and evenly between.
    #[arg(long, value_parser = super::numbers::count(2, hfta::plan::MAX_CANDIDATES as u64), default_value_t = 8)]
    drive: usize,
    /// Simulated robot's command latency, ms.
    #[arg(long, value_parser = super::numbers::millis(10_000), default_value_t = 100)]
    command_delay_ms: u64,
    /// Simulated robot's sensing latency, ms.
    #[arg(long, value_parser = super::numbers::millis(10_000), default_value_t = 130)]
    sensing_delay_ms: u64,
    #[command(flatten)]
    rollout: RolloutArgs,
    /// Folder for the drive logs and validate.json.
    #[arg(long, default_value = "validate")]
    out_dir: PathBuf,
}

pub fn run(a: ValidateArgs) -> anyhow::Result<()> {
    let t = a.terrain.open(a.rollout.soil.as_deref(), Some(a.maps.footprint_m))?;
    let rover = a.rollout.rover_or("p3at")?;
    anyhow::ensure!(
        rover.steering == hfta::rollout::Steering::Skid,
        "--rover: the simulated robot is a skid-steered Pioneer; `{}` steers every wheel (give p3at or a TOML with base = \"p3at\")",
        rover.name
    );
    let maps = a.maps.options();
    let req = PlanRequest::new(a.start.m(), a.goal.m())
        .candidates(a.candidates.max(2))
        .seed(a.seed)
        .batch(a.rollout.spec())
        .rover(rover.clone())
        .weights(a.rollout.weights())
        .rank_by(a.rollout.rank_by)
        .triage(maps.triage)
        .goodness(maps.goodness);
    anyhow::ensure!(
        req.batch.soil_samples == 1,
        "--soil-samples: validation drives the nominal soil; expected 1"
    );
    let mut backend = a.rollout.backend()?;
    let out = pipeline::plan(&t, &req, &mut backend, &mut |_, _, _| {}).context("planning")?;
    let picks = validate::span(&out.scores, a.drive);
    anyhow::ensure!(
        picks.len() >= 2,
        "only {} candidate(s) succeeded in the rollouts; nothing to compare",
        picks.len()
    );
    let controller = ControllerKind::from(req.batch.law);
    let cfg = DriveConfig::for_rover(&rover, controller, req.batch.dt)?;
    let sim = SimConfig {
        command_delay_ms: a.command_delay_ms,
        sensing_delay_ms: a.sensing_delay_ms,
        dt: req.batch.dt,
        rover: rover.clone(),
        ..Default::default()
    };
    std::fs::create_dir_all(&a.out_dir)
        .with_context(|| format!("{}: cannot create", a.out_dir.display()))?;
    let total_s: f32 = picks.iter().map(|&i| out.scores[i].time_s).sum();
    eprintln!(
        "planned {} candidates on {} ({}); driving {} of them on the simulated {} in real time (about {:.0} s)",
        out.scores.len(),
        t.name,
        out.backend,
        picks.len(),
        rover.name,
        total_s
    );
    let path_of = |c: usize| out.batch.path_points(c).to_vec();
    let validation = validate::Validation {
        terrain: &t,
        sim: &sim,
        cfg: &cfg,
        weights: req.weights,
        refs: hfta::rollout::cost::references(&out.results),
        log_dir: &a.out_dir,
    };
    let rows = validation.run(&out.scores, &picks, &path_of, &mut |done, n, v| {
        let how = match (&v.executed, &v.error) {
            (Some(m), _) => format!("{:.1} s", m.time_s),
            (None, Some(e)) => format!("failed: {e}"),
            (None, None) => "failed".into(),
        };
        eprintln!("  [{done}/{n}] rank {} {}: {how}", v.rank, v.name);
    });
    println!(
        "predicted/executed per candidate ({controller:?}, {}):",
        rover.name
    );
    print!("{}", validate::table(&rows));
    let rho = validate::cost_correlation(&rows);
    match rho {
        Some(r) => println!("Spearman rank correlation of predicted vs executed HFTA cost: {r:.3}"),
        None => println!("Spearman rank correlation: undefined (a constant cost)"),
    }
    #[derive(serde::Serialize)]
    struct Out<'a> {
        terrain: &'a str,
        rover: &'a str,
        controller: ControllerKind,
        spearman_cost: Option<f64>,
        rows: &'a [validate::Validated],
    }
    let json = a.out_dir.join("validate.json");
    write_json(
        &json,
        &Out {
            terrain: &t.name,
            rover: &rover.name,
            controller,
            spearman_cost: rho,
            rows: &rows,
        },
    )?;
    println!("wrote {} (and a drive log per candidate)", json.display());
    Ok(())
}
