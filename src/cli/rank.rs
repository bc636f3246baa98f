//! `hfta rank`: roll out given paths and rank them by the HFTA cost.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use hfta::path::PathsFile;
use hfta::rollout::cost::{self, CostWeights, RankBy, Score};
use hfta::rollout::{Batch, BatchSpec, RolloutResult};

use super::common::{RolloutArgs, TerrainArgs, Worlds, write_json};

/// Arguments of `hfta rank`.
#[derive(clap::Args, Debug)]
pub struct RankArgs {
    /// The terrain (rollouts need no maps).
    #[command(flatten)]
    terrain: TerrainArgs,
    /// Paths JSON (`{"paths": [{"name", "points"}]}` or the output of `hfta path`), or a
    /// `.geojson` of LineStrings (routes drawn in QGIS, `hfta plan --geojson`) in lon/lat or
    /// the DEM's CRS; default: the terrain's own paths.
    #[arg(long)]
    paths: Option<PathBuf>,
    /// The GeoJSON property that names a route (`--paths *.geojson`).
    #[arg(long, default_value = "name")]
    name_field: String,
    /// Write the ranking as GeoJSON LineStrings in WGS84 lon/lat (needs a DEM with a CRS).
    #[arg(long)]
    geojson: Option<PathBuf>,
    /// Roll the paths out on this truth world's ground (`terrains/truth/`) instead of the
    /// map's: what they would cost on the ground as it is, which no plan can know (the
    /// re-ranking study's bound). TERRAIN must be the map the file names.
    #[arg(long, conflicts_with_all = ["window", "shard"])]
    truth: Option<PathBuf>,
    #[command(flatten)]
    rollout: RolloutArgs,
    /// Write the table as JSON (with --shard: the shard's raw results, for `hfta rank-merge`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Roll out only shard I of N of the paths (`I/N`, 0-based, contiguous blocks); needs
    /// --out. `hfta rank-merge` reassembles the N shards into the unsharded ranking.
    #[arg(long, requires = "out")]
    shard: Option<hfta::rollout::shard::ShardId>,
}

/// Arguments of `hfta rank-merge`.
#[derive(clap::Args, Debug)]
pub struct RankMergeArgs {
    /// The shard files of one batch (`hfta rank --shard I/N --out FILE`), any order.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Write the merged table as JSON, as `hfta rank --out` writes it unsharded.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Serialize)]
pub struct RankOut<'a> {
    pub terrain: &'a str,
    pub rover: &'a str,
    pub spec: BatchSpec,
    pub weights: CostWeights,
    pub rank_by: RankBy,
    pub backend: &'a str,
    pub ranking: &'a [Score],
    pub rollouts: &'a [RolloutResult],
}

pub fn run(a: RankArgs) -> anyhow::Result<()> {
    let w = Worlds::open(
        Some(&a.terrain.terrain),
        None,
        a.terrain.window,
        a.truth.as_deref(),
        a.rollout.soil.as_deref(),
        None,
    )?;
    let t = match w.truth {
        Some((_, world)) => world,
        None => w.map,
    };
    anyhow::ensure!(
        a.geojson.is_none() || t.georef.is_some(),
        "--geojson: terrain `{}` has no coordinate system (GeoJSON needs a GeoTIFF with GeoKeys)",
        t.name
    );
    let paths = match &a.paths {
        Some(p) if p.extension().is_some_and(|e| e == "geojson") => {
            let r = hfta::geojson::read_routes(p, t.georef.as_ref(), &a.name_field)?;
            if r.skipped > 0 {
                eprintln!(
                    "{}: {} features skipped (not LineStrings, or a plan's raw D* path)",
                    p.display(),
                    r.skipped
                );
            }
            r.paths
        }
        Some(p) => PathsFile::load(p)?.paths,
        None => t.paths.clone(),
    };
    anyhow::ensure!(
        !paths.is_empty(),
        "no paths: give --paths FILE (terrain `{}` ships none)",
        t.name
    );
    let rover = a.rollout.rover()?;
    let spec = a.rollout.spec();
    if let Some(shard) = a.shard {
        return run_shard(&a, &t, &rover, &paths, shard);
    }
    let plant = std::sync::Arc::new(
        hfta::rollout::Plant::new(&t, &rover, &spec).context("building the rollout batch")?,
    );
    let ranked = hfta::pipeline::rank_paths(
        &plant,
        &paths,
        a.rollout.weights(),
        a.rollout.rank_by,
        &mut a.rollout.backend()?,
        &mut |_, _, _| {},
    )
    .context("rolling out the paths")?;
    let (batch, results, scores, backend) =
        (ranked.batch, ranked.results, ranked.scores, ranked.backend);
    println!(
        "terrain {}, rover {}, {} paths x {} soil samples ({})",
        t.name,
        rover.name,
        paths.len(),
        spec.soil_samples,
        backend
    );
    print!("{}", cost::table(&scores, spec.soil_samples));
    if let Some(g) = &a.geojson {
        let v = hfta::geojson::ranked(t.georef.as_ref(), &scores, &|k| {
            batch.path_points(k).to_vec()
        });
        let what = format!("{} LineStrings in WGS84 lon/lat", scores.len());
        super::common::write_geojson(g, v, &what)?;
    }
    if let Some(out) = &a.out {
        let o = RankOut {
            terrain: &t.name,
            rover: &rover.name,
            spec,
            weights: a.rollout.weights(),
            rank_by: a.rollout.rank_by,
            backend: &backend,
            ranking: &scores,
            rollouts: &results,
        };
        write_json(out, &o)?;
        println!("wrote {}", out.display());
    }
    Ok(())
}

/// One shard of the batch: its block of paths rolled out, raw results written.
fn run_shard(
    a: &RankArgs,
    t: &hfta::terrain::Terrain,
    rover: &hfta::rollout::Rover,
    paths: &[hfta::path::NamedPath],
    shard: hfta::rollout::shard::ShardId,
) -> anyhow::Result<()> {
    let range = shard.paths(paths.len());
    anyhow::ensure!(
        !range.is_empty(),
        "--shard {}/{}: {} paths leave this shard empty (use fewer shards)",
        shard.index,
        shard.count,
        paths.len()
    );
    let spec = a.rollout.spec();
    let batch =
        Batch::new(t, rover, &paths[range.clone()], &spec).context("building the rollout batch")?;
    let (results, backend) = a.rollout.run(&batch)?;
    let out = a.out.as_ref().expect("clap requires --out with --shard");
    let s = hfta::rollout::shard::RankShard {
        shard,
        terrain: t.name.clone(),
        rover: rover.name.clone(),
        spec,
        weights: a.rollout.weights(),
        rank_by: a.rollout.rank_by,
        backend,
        names: paths.iter().map(|p| p.name.clone()).collect(),
        first_path: range.start,
        results,
    };
    write_json(out, &s)?;
    println!(
        "shard {}/{}: paths {}..{} of {}, {} rollouts ({}); wrote {}",
        shard.index,
        shard.count,
        range.start,
        range.end,
        paths.len(),
        s.results.len(),
        s.backend,
        out.display()
    );
    Ok(())
}

pub fn merge(a: RankMergeArgs) -> anyhow::Result<()> {
    let mut shards = Vec::new();
    for p in &a.shards {
        shards.push((p.clone(), hfta::rollout::shard::RankShard::read(p)?));
    }
    let m = hfta::rollout::shard::merge(shards)?;
    let h = &m.header;
    let scores = cost::rank(
        &m.results,
        &h.names,
        h.spec.soil_samples,
        h.weights,
        h.rank_by,
    );
    println!(
        "terrain {}, rover {}, {} paths x {} soil samples ({}; merged from {} shards)",
        h.terrain,
        h.rover,
        h.names.len(),
        h.spec.soil_samples,
        h.backend,
        h.shard.count
    );
    print!("{}", cost::table(&scores, h.spec.soil_samples));
    if let Some(out) = &a.out {
        let o = RankOut {
            terrain: &h.terrain,
            rover: &h.rover,
            spec: h.spec,
            weights: h.weights,
            rank_by: h.rank_by,
            backend: &h.backend,
            ranking: &scores,
            rollouts: &m.results,
        };
        write_json(out, &o)?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
