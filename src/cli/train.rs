//! `hfta train`: the slip-control network from drive logs.

use std::path::PathBuf;

use hfta::yard::record::metrics::Metrics;

use super::common::write_json;

/// Arguments of `hfta train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Drive logs (CSV) to learn from; their metrics JSON beside them name the runs.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Where to save the network.
    #[arg(long, default_value = "net.json")]
    out: PathBuf,
    /// Passes over the training set.
    #[arg(long, value_parser = super::numbers::count(1, 100_000), default_value_t = 200)]
    epochs: usize,
    /// Seed (weights, shuffles, Monte Carlo copies).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output 1.0 is this wheel speed, m/s (the P3-AT's top speed).
    #[arg(long, value_parser = super::numbers::positive::<f32>(10.0), default_value_t = 0.7)]
    top_speed_mps: f32,
    /// Error curves of both sets, thesis Figure 13 (default: beside --out, `STEM-error.png`).
    #[arg(long)]
    png: Option<PathBuf>,
    #[command(flatten)]
    figures: super::common::FigureArgs,
    /// SNNS d_max: output errors below it are not propagated (thesis: 0.1).
    #[arg(long, value_parser = super::numbers::within::<f32>(0.0, 0.99), default_value_t = 0.1)]
    d_max: f32,
    /// Monte Carlo variation of the copies' uL(t-1), uR(t-1) inputs, fraction of top speed
    /// (not in the thesis; 0.15 keeps the closed loop off the previous command, see
    /// `control::neural::train`).
    #[arg(long, value_parser = super::numbers::within::<f32>(0.0, 1.0), default_value_t = 0.15)]
    augment_cmd_frac: f32,
    /// Train on the logs as they are, without each sample's mirror image (left and right
    /// swapped; not in the thesis, see `control::neural::train`).
    #[arg(long)]
    no_mirror: bool,
}

pub fn run(a: TrainArgs) -> anyhow::Result<()> {
    use hfta::control::neural::{self, TrainParams};
    let mut samples = Vec::new();
    let mut names = Vec::new();
    for p in &a.logs {
        samples.extend(hfta::yard::record::log::training_samples(
            &hfta::yard::record::log::read(p)?,
        ));
        if let Ok(m) = Metrics::read(p) {
            names.push(format!("{:?},{},{}", m.controller, m.terrain, m.path));
        }
    }
    anyhow::ensure!(
        samples.len() >= 20,
        "only {} samples in the logs; drive more first",
        samples.len()
    );
    let tp = TrainParams {
        epochs: a.epochs,
        seed: a.seed,
        d_max: a.d_max,
        augment_cmd_frac: a.augment_cmd_frac,
        mirror: !a.no_mirror,
        ..Default::default()
    };
    let bar = super::progress::bar(tp.epochs as u64, "epochs");
    let (mut net, curve) =
        neural::train_with_progress(&samples, a.top_speed_mps, &tp, &mut |e, _| {
            bar.set_position(e as u64)
        });
    bar.finish_and_clear();
    names.sort();
    names.dedup();
    net.trained_on = names;
    println!(
        "trained 5-10-2 on {} samples ({} train with x{} Monte Carlo copies, {} test), eta {}, d_max {}",
        samples.len(),
        samples.len().div_ceil(2),
        tp.augment + 1,
        samples.len() / 2,
        tp.eta,
        tp.d_max
    );
    println!("{:>6} {:>10} {:>10}", "epoch", "train RMS", "test RMS");
    for e in curve
        .iter()
        .filter(|e| e.epoch % (a.epochs / 10).max(1) == 0 || e.epoch == 0)
    {
        println!("{:>6} {:>10.4} {:>10.4}", e.epoch, e.train, e.test);
    }
    write_json(&a.out, &net)?;
    let png = a.png.clone().unwrap_or_else(|| {
        let stem = a
            .out
            .file_stem()
            .map_or("net".into(), |s| s.to_string_lossy());
        a.out.with_file_name(format!("{stem}-error.png"))
    });
    let epochs: Vec<usize> = curve.iter().map(|e| e.epoch).collect();
    let train: Vec<f32> = curve.iter().map(|e| e.train).collect();
    let test: Vec<f32> = curve.iter().map(|e| e.test).collect();
    println!("wrote {}", a.out.display());
    a.figures.save(
        &hfta::viz::figures::net_error_chart(&epochs, &train, &test),
        &png,
        "training and test RMS error against epoch",
    )?;
    Ok(())
}
