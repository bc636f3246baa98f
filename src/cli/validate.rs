//! `hfta validate`: plan, then drive candidates spanning the ranking on the simulated Pioneer
//! and print predicted beside executed, with the rank correlation of the HFTA cost.

use std::path::PathBuf;

use hfta::pipeline::PlanRequest;
use hfta::yard::review::validate::{self, DrivenWorld, Progress, ValidateRequest};
use hfta::yard::sim::pioneer::SimConfig;

use super::common::{MapsArgs, RolloutArgs, Worlds, write_json};
use super::points::Point;

/// Arguments of `hfta validate`.
#[derive(clap::Args, Debug)]
pub struct ValidateArgs {
    /// Terrain manifest path, or the name of a shipped terrain; with `--truth`, may be left
    /// out (the truth file names it) or must be the one it names.
    terrain: Option<String>,
    /// Cut a DEM terrain to `X0,Y0,X1,Y1` (as every command's `--window`).
    #[arg(long, value_parser = super::points::window, allow_hyphen_values = true)]
    window: Option<[f64; 4]>,
    /// Drive the candidates in this truth world (a world that differs from the map, see
    /// `terrains/truth/`) instead of on the map planned on.
    #[arg(long, conflicts_with = "window")]
    truth: Option<PathBuf>,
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
    /// Learn the ground on each drive (as `drive --learn`) and print the rest of each drive
    /// predicted after 2 m, under the learned and the map's soil, beside what followed.
    #[arg(long)]
    learn: bool,
    /// Re-rank from where the rover stands on each drive (implies `--learn`): `auto` switches
    /// to a path that beats the rest by 10% (`ask` needs a person at a view: not here).
    #[arg(long, value_enum, default_value = "off")]
    replan: hfta::replan::ReplanMode,
    /// With `--learn`, the map's vertical accuracy `SIGMA_M[,CORR_M]` (as `drive
    /// --height-error`): the learner allows for bumps of that size the map lacks.
    #[arg(long, value_parser = super::learn_args::height_error)]
    height_error: Option<hfta::terrain::height_error::HeightError>,
}

pub fn run(a: ValidateArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.replan != hfta::replan::ReplanMode::Ask,
        "--replan ask needs a person at the driver's view; validate drives unattended (use auto)"
    );
    anyhow::ensure!(
        a.height_error.is_none() || a.learn || a.replan != hfta::replan::ReplanMode::Off,
        "--height-error is what the learner allows for: give --learn (or --replan auto)"
    );
    let w = Worlds::open(
        a.terrain.as_deref(),
        None,
        a.window,
        a.truth.as_deref(),
        a.rollout.soil.as_deref(),
        Some(a.maps.footprint_m),
    )?;
    let (t, truth) = (w.map, w.truth);
    let maps = a.maps.options();
    let req = ValidateRequest {
        terrain: &t,
        world: truth.as_ref().map(|(w, world)| DrivenWorld {
            terrain: world,
            file: &w.path,
            says: &w.says,
        }),
        plan: PlanRequest::new(a.start.m(), a.goal.m())
            .candidates(a.candidates.max(2))
            .seed(a.seed)
            .batch(a.rollout.spec())
            .rover(a.rollout.rover_or("p3at")?)
            .weights(a.rollout.weights())
            .rank_by(a.rollout.rank_by)
            .triage(maps.triage)
            .goodness(maps.goodness),
        drive: a.drive,
        sim: SimConfig {
            command_delay_ms: a.command_delay_ms,
            sensing_delay_ms: a.sensing_delay_ms,
            ..Default::default()
        },
        log_dir: &a.out_dir,
        learn: a.learn,
        replan: a.replan,
        replan_backend: a.rollout.backend.backend,
        height_error: a.height_error,
    };
    let mut backend = a.rollout.backend()?;
    let report = validate::validate(&req, &mut backend, &mut |p| match p {
        Progress::Planned {
            out,
            picks,
            drive_s,
        } => eprintln!(
            "planned {} candidates on {} ({}); driving {picks} of them on the simulated {} in \
             real time (about {drive_s:.0} s)",
            out.scores.len(),
            t.name,
            out.backend,
            req.plan.rover.name,
        ),
        Progress::Driven { done, total, row } => {
            let how = match (&row.executed, &row.error) {
                (Some(m), Some(e)) => format!("failed after {:.1} s: {e}", m.time_s),
                (Some(m), None) => format!("{:.1} s", m.time_s),
                (None, Some(e)) => format!("failed: {e}"),
                (None, None) => "failed".into(),
            };
            eprintln!("  [{done}/{total}] rank {} {}: {how}", row.rank, row.name);
        }
    })?;
    println!(
        "predicted/executed per candidate ({:?}, {}):",
        report.controller, report.rover
    );
    print!("{}", validate::table(&report.rows));
    if let Some(w) = &report.truth {
        println!("driven in the truth world {}: {}", w.file, w.says);
    }
    if a.learn || a.replan != hfta::replan::ReplanMode::Off {
        println!(
            "the rest of each drive after 2 m, executed beside predicted (learned soil, map soil; off by time/energy):"
        );
        print!("{}", validate::learning_table(&report.rows));
    }
    match report.spearman_cost {
        Some(r) => println!("Spearman rank correlation of predicted vs executed HFTA cost: {r:.3}"),
        None => println!("Spearman rank correlation: undefined (a constant cost)"),
    }
    if let Some(r) = report.spearman_energy {
        println!("Spearman rank correlation of predicted vs executed energy (reached): {r:.3}");
    }
    let json = a.out_dir.join("validate.json");
    write_json(&json, &report)?;
    println!("wrote {} (and a drive log per candidate)", json.display());
    Ok(())
}
