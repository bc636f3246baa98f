//! `hfta path`: D* Lite path and candidates.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use hfta::plan::perturb::PerturbParams;
use hfta::plan::smooth::{QpStatus, SmoothParams};
use hfta::plan::{self, PlanParams};
use hfta::viz::figures;

use super::common::{MapsArgs, TerrainArgs, write_json};
use super::points::Point;

/// Arguments of `hfta path`.
#[derive(clap::Args, Debug)]
pub struct PathArgs {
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
    /// Number of candidates (the first follows the D* path).
    #[arg(long, value_parser = super::numbers::candidates(), default_value_t = 16)]
    candidates: usize,
    /// Smooth every candidate with the corridor QP.
    #[arg(long)]
    smooth: bool,
    /// Perturbation seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output JSON.
    #[arg(long)]
    out: PathBuf,
    /// Also draw the terrain, the D* path and the candidates.
    #[arg(long)]
    png: Option<PathBuf>,
    #[command(flatten)]
    figures: super::common::FigureArgs,
    /// Rover preset or TOML: its half-width sets the clearance from obstacles and the edge.
    #[arg(long, default_value = "rocky8")]
    rover: String,
}

#[derive(Serialize)]
struct CandidateOut<'a> {
    index: usize,
    qp_status: Option<QpStatus>,
    length_m: f32,
    points: &'a [[f32; 2]],
}

#[derive(Serialize)]
struct PathOut<'a> {
    terrain: &'a str,
    start: [f32; 2],
    goal: [f32; 2],
    dstar: &'a [[f32; 2]],
    dstar_cost: u64,
    dstar_expanded: u64,
    candidates: Vec<CandidateOut<'a>>,
}

pub fn run(a: PathArgs) -> anyhow::Result<()> {
    let (t, m) = a.maps.open_with_maps(&a.terrain)?;
    let pp = PlanParams {
        perturb: PerturbParams {
            count: a.candidates.max(1),
            seed: a.seed,
            ..Default::default()
        },
        smooth: a.smooth.then(SmoothParams::default),
        clearance_m: hfta::rollout::Rover::load(&a.rover)?.planning_clearance_m(),
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let planned = plan::plan(&t, &m, a.start.m(), a.goal.m(), &pp).context("planning")?;
    let solved = planned
        .qp_status
        .iter()
        .filter(|s| s.is_some_and(|s| s.is_solved()))
        .count();
    eprintln!(
        "D* Lite: {} cells, {:.2} m, {} vertices expanded; {} candidates{} in {:.0} ms",
        planned.dstar.len(),
        hfta::path::length(&planned.dstar),
        planned.expanded,
        planned.candidates.len(),
        if a.smooth {
            format!(" ({solved} smoothed)")
        } else {
            String::new()
        },
        t0.elapsed().as_secs_f64() * 1e3
    );
    let out = PathOut {
        terrain: &t.name,
        start: a.start.m(),
        goal: a.goal.m(),
        dstar: &planned.dstar,
        dstar_cost: planned.dstar_cost,
        dstar_expanded: planned.expanded,
        candidates: planned
            .candidates
            .iter()
            .enumerate()
            .map(|(index, c)| CandidateOut {
                index,
                qp_status: planned.qp_status[index],
                length_m: hfta::path::length(c),
                points: c,
            })
            .collect(),
    };
    write_json(&a.out, &out)?;
    println!("wrote {}", a.out.display());
    if let Some(png) = &a.png {
        let fig = figures::path_map(
            &format!(
                "{}: D* Lite and {} candidates",
                t.name,
                planned.candidates.len()
            ),
            &t.height,
            &m.triage,
            &planned.dstar,
            planned.candidates.get(1..).unwrap_or(&[]),
            a.start.m(),
            a.goal.m(),
        );
        a.figures
            .save(&fig, png, "terrain, D* path and candidates")?;
    }
    Ok(())
}
