//! `hfta report`: thesis Tables 4-8 from drive logs and a picture of the tracks.

use std::path::PathBuf;

use clap::ValueEnum;
use hfta::viz::figures::{self, RunTrack};
use hfta::yard::record::recorded::RecordedRun;

/// Arguments of `hfta report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Run logs (CSV) or their metrics (JSON).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Picture of the driven tracks over the paths.
    /// (Default: `report.png` beside the first log.)
    #[arg(long)]
    png: Option<PathBuf>,
    #[command(flatten)]
    figures: super::common::FigureArgs,
}

pub fn run(a: ReportArgs) -> anyhow::Result<()> {
    let mut runs = Vec::new();
    let mut tracks = Vec::new();
    for p in &a.logs {
        // Each run's metrics and, where it is still there, its log, checked as input.
        let run = RecordedRun::read(p)?;
        tracks.push((
            run.metrics.controller,
            run.track(),
            run.metrics
                .path_points
                .iter()
                .map(|q| [q[0] as f32, q[1] as f32])
                .collect::<Vec<_>>(),
        ));
        runs.push(run.metrics);
    }
    print!("{}", hfta::yard::review::report::tables(&runs));
    // One colour per run (the Tableau 10 palette), so runs of one controller stay apart.
    const PALETTE: [[u8; 3]; 10] = [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [214, 39, 40],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [127, 127, 127],
        [188, 189, 34],
        [23, 190, 207],
    ];
    let shown: Vec<RunTrack> = tracks
        .iter()
        .zip(&a.logs)
        .enumerate()
        .filter(|(_, ((_, t, _), _))| !t.is_empty())
        .map(|(k, ((ctl, track, path), log))| RunTrack {
            name: format!(
                "{}: {}",
                log.file_stem().unwrap_or_default().to_string_lossy(),
                ctl.to_possible_value()
                    .map_or("?".into(), |v| v.get_name().to_string())
            ),
            color: PALETTE[k % PALETTE.len()],
            path,
            track,
        })
        .collect();
    if !shown.is_empty() {
        let png = a
            .png
            .clone()
            .unwrap_or_else(|| a.logs[0].with_file_name("report.png"));
        a.figures.save(
            &figures::report_tracks(&format!("{} runs", shown.len()), &shown),
            &png,
            "planned paths and driven tracks",
        )?;
    }
    Ok(())
}
