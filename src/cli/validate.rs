//! `hfta validate`: plan, then drive candidates spanning the ranking on the simulated Pioneer
//! and print predicted beside executed, with the rank correlation of the HFTA cost.

use std::path::PathBuf;

use hfta::pipeline::PlanRequest;
use hfta::yard::review::validate::{self, Progress, ValidateRequest};
use hfta::yard::sim::pioneer::SimConfig;

use super::common::{MapsArgs, RolloutArgs, TerrainArgs, write_json};
use super::points::Point;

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
    let t = a
        .terrain
        .open(a.rollout.soil.as_deref(), Some(a.maps.footprint_m))?;
    let maps = a.maps.options();
    let req = ValidateRequest {
        terrain: &t,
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
                (Some(m), _) => format!("{:.1} s", m.time_s),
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
    match report.spearman_cost {
        Some(r) => println!("Spearman rank correlation of predicted vs executed HFTA cost: {r:.3}"),
        None => println!("Spearman rank correlation: undefined (a constant cost)"),
    }
    let json = a.out_dir.join("validate.json");
    write_json(&json, &report)?;
    println!("wrote {} (and a drive log per candidate)", json.display());
    Ok(())
}
