//! `hfta report`: thesis Tables 4-8 from drive logs and a picture of the tracks.

use std::path::PathBuf;

use hfta::control::ControllerKind;
use hfta::viz::Canvas;
use hfta::yard::metrics::Metrics;

/// Arguments of `hfta report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Run logs (CSV) or their metrics (JSON).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Picture of the driven tracks over the paths.
    #[arg(long, default_value = "report.png")]
    png: PathBuf,
}

pub fn run(a: ReportArgs) -> anyhow::Result<()> {
    let mut runs = Vec::new();
    let mut tracks = Vec::new();
    for p in &a.logs {
        let m = Metrics::read(p)?;
        let csv = if p.extension().is_some_and(|e| e == "csv") {
            p.clone()
        } else {
            p.with_extension("csv")
        };
        // A run whose CSV is gone still has its metrics: it shows in the tables, not the picture.
        let track: Vec<[f32; 2]> = match hfta::yard::log::read(&csv) {
            Ok(rows) => rows
                .iter()
                .map(|r| [r.pose[0] as f32, r.pose[1] as f32])
                .collect(),
            Err(_) => Vec::new(),
        };
        tracks.push((
            m.controller,
            track,
            m.path_points
                .iter()
                .map(|q| [q[0] as f32, q[1] as f32])
                .collect::<Vec<_>>(),
        ));
        runs.push(m);
    }
    print!("{}", hfta::yard::report::tables(&runs));
    let all: Vec<[f32; 2]> = tracks
        .iter()
        .flat_map(|(_, t, p)| t.iter().chain(p.iter()).copied())
        .collect();
    if !all.is_empty() {
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for p in &all {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
        let m = 0.2;
        let mut c = Canvas::new([x0 - m, y0 - m, x1 + m, y1 + m], 900, 1);
        for (_, _, path) in &tracks {
            c.polyline(path, [230, 230, 230], 2.0, 255);
        }
        for (ctl, t, _) in &tracks {
            let col = match ctl {
                ControllerKind::Carrot => [255, 160, 40],
                ControllerKind::Adaptive => [60, 200, 255],
                ControllerKind::Neural => [200, 80, 255],
                ControllerKind::Human => [80, 230, 80],
            };
            c.polyline(t, col, 1.5, 220);
        }
        c.save(&a.png).map_err(anyhow::Error::msg)?;
        println!(
            "wrote {} (paths white, carrot orange, adaptive blue, neural purple, human green)",
            a.png.display()
        );
    }
    Ok(())
}
