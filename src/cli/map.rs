//! `hfta map`: goodness and triage pictures.

use std::path::PathBuf;

use hfta::terrain::maps::Triage;
use hfta::viz::figures;

use super::common::{MapsArgs, TerrainArgs};

/// Arguments of `hfta map`.
#[derive(clap::Args, Debug)]
pub struct MapArgs {
    #[command(flatten)]
    terrain: TerrainArgs,
    #[command(flatten)]
    maps: MapsArgs,
    /// Output PNG: shaded heights | goodness | triage, side by side.
    #[arg(long)]
    png: PathBuf,
    #[command(flatten)]
    figures: super::common::FigureArgs,
}

pub fn run(a: MapArgs) -> anyhow::Result<()> {
    let (t, m) = a.maps.open_with_maps(&a.terrain)?;
    let title = format!(
        "{}: {} x {} cells of {} m",
        t.name, t.height.nx, t.height.ny, t.height.cell_m
    );
    a.figures.save(
        &figures::terrain_maps(&title, &t.height, &m),
        &a.png,
        "heights | goodness | triage",
    )?;
    let count = |k| {
        m.triage.data.iter().filter(|t| **t == k).count() as f64 / m.triage.len() as f64 * 100.0
    };
    println!(
        "triage: not traversable {:.1}%, unknown {:.1}%, traversable {:.1}%",
        count(Triage::NotTraversable),
        count(Triage::Unknown),
        count(Triage::Traversable)
    );
    Ok(())
}
