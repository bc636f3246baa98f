//! `hfta rank`: roll out given paths and rank them by the HFTA cost.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;

use hfta::path::PathsFile;
use hfta::rollout::cost::{self, CostWeights, RankBy, Score};
use hfta::rollout::{Batch, BatchSpec, RolloutResult};

use super::common::{RolloutArgs, write_json};

/// Arguments of `hfta rank`.
#[derive(clap::Args, Debug)]
pub struct RankArgs {
    /// Terrain manifest path, or the name of a shipped terrain (rollouts need no maps).
    terrain: String,
    /// Paths JSON (`{"paths": [{"name", "points"}]}` or the output of `hfta path`); default:
    /// the terrain's own paths.
    #[arg(long)]
    paths: Option<PathBuf>,
    #[command(flatten)]
    rollout: RolloutArgs,
    /// Write the table as JSON.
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
    let t = hfta::terrain::Terrain::load(&a.terrain)
        .with_context(|| format!("loading terrain `{}`", a.terrain))?;
    let t = a.rollout.apply_soil(t)?;
    let paths = match &a.paths {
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
    let batch = Batch::new(&t, &rover, &paths, &spec).context("building the rollout batch")?;
    let (results, backend) = a.rollout.run(&batch)?;
    let names: Vec<String> = paths.iter().map(|p| p.name.clone()).collect();
    let scores = cost::rank(
        &results,
        &names,
        spec.soil_samples,
        a.rollout.weights(),
        a.rollout.rank_by,
    );
    println!(
        "terrain {}, rover {}, {} paths x {} soil samples ({})",
        t.name,
        rover.name,
        paths.len(),
        spec.soil_samples,
        backend
    );
    print!("{}", cost::table(&scores, spec.soil_samples));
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
