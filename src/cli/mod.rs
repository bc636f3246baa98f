//! The `hfta` command line. `main.rs` only calls [`run`].

mod bench;
mod bench_refine;
mod camera;
mod campaign;
mod common;
mod drive;
mod learn_args;
mod map;
mod numbers;
mod path;
mod plan;
mod points;
mod progress;
mod rank;
mod refine_args;
mod report;
mod sim_robot;
mod train;
mod validate;
mod view;
mod wheel;

use clap::{Parser, Subcommand};

/// hfta: plan, simulate and rank rover paths over harsh terrain, then drive them.
#[derive(Parser, Debug)]
#[command(name = "hfta", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Goodness and triage maps of a terrain, as a PNG.
    Map(map::MapArgs),
    /// D* Lite path and perturbed (optionally QP-smoothed) candidates.
    Path(path::PathArgs),
    /// The whole pipeline: maps, D*, candidates, QP, rollouts, ranking, pictures.
    Plan(plan::PlanArgs),
    /// The hfta-512 and rollout-scaling workloads: stage times and throughput.
    Bench(bench::BenchArgs),
    /// A simulated Pioneer 3-AT speaking ARCOS on TCP or a pty.
    SimRobot(sim_robot::SimArgs),
    /// Drive a path on a Pioneer (or the simulated one) with a controller; logs every cycle.
    Drive(drive::DriveArgs),
    /// Train the slip-control neural network (5-10-2, back-propagation) on drive logs.
    Train(train::TrainArgs),
    /// Comparison tables (thesis Tables 4-5) and a track picture from drive logs.
    Report(report::ReportArgs),
    /// The driver's view of a logged run: a PNG at a time, or a window replay (feature `vision`).
    View(view::ViewArgs),
    /// Fit the overhead camera's image-to-world homography from point pairs (feature `vision`).
    Calibrate(camera::CalibrateArgs),
    /// Run the overhead-camera localizer over frames: poses, error distribution, time per frame (feature `vision`).
    Locate(camera::LocateArgs),
    /// Roll out given paths and rank them by the HFTA cost.
    Rank(rank::RankArgs),
    /// Reassemble the shards of one `hfta rank --shard I/N` batch into its ranking.
    RankMerge(rank::RankMergeArgs),
    /// Many plans as one job (terrains x start/goal pairs x rovers x settings), run locally
    /// with a pool or as a SLURM job array; resumable, merged into one table.
    Campaign(campaign::CampaignArgs),
    /// Sinkage, compaction resistance, thrust and torque of one wheel.
    Wheel(wheel::WheelArgs),
    /// Plan, then drive candidates spanning the ranking on the simulated Pioneer: predicted
    /// beside executed, and the rank correlation of the HFTA cost. The rover is the P3-AT here
    /// (`--rover` takes a TOML with `base = "p3at"`; the simulated robot is skid-steered).
    Validate(validate::ValidateArgs),
}

/// Parse the arguments and run; errors are printed by `main`.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    progress::listen_to_terrain_loads();
    match cli.command {
        Some(Command::Map(a)) => map::run(a),
        Some(Command::Path(a)) => path::run(a),
        Some(Command::Wheel(a)) => wheel::run(a),
        Some(Command::Rank(a)) => rank::run(a),
        Some(Command::RankMerge(a)) => rank::merge(a),
        Some(Command::Campaign(a)) => campaign::run(a),
        Some(Command::Plan(a)) => plan::run(a),
        Some(Command::Bench(a)) => bench::run(a),
        Some(Command::SimRobot(a)) => sim_robot::run(a),
        Some(Command::Drive(a)) => drive::run(a),
        Some(Command::Report(a)) => report::run(a),
        Some(Command::View(a)) => view::run(a),
        Some(Command::Train(a)) => train::run(a),
        Some(Command::Calibrate(a)) => camera::calibrate(a),
        Some(Command::Locate(a)) => camera::locate(a),
        Some(Command::Validate(a)) => validate::run(a),
        None => {
            eprintln!(
                "hfta: no command given; running `hfta plan hemisphere --start 12,6 --goal 32,6` (512 candidates; see `hfta --help`)"
            );
            plan::run(plan::PlanArgs::demo())
        }
    }
}
