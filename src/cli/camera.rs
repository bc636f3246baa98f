//! `hfta calibrate` and `hfta locate`: the overhead camera's homography, and the localizer run
//! over any frame source with its error distribution and per-frame time.

use std::path::PathBuf;

/// Arguments of `hfta calibrate`.
#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {
    /// Image/world pairs, CSV `u_px,v_px,x_m,y_m` (for the simulator: `sim-robot --camera-pairs-out`).
    #[arg(long, conflicts_with = "frame")]
    pairs: Option<PathBuf>,
    /// Pick the image points by clicking on this frame instead (needs a display)...
    #[arg(long, requires = "world")]
    frame: Option<PathBuf>,
    /// ...one click per world point of this CSV (`x_m,y_m` per line), in order.
    #[arg(long)]
    world: Option<PathBuf>,
    /// Start from these localizer settings (thresholds, dots); default: the built-in ones.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Where to write the settings with the homography.
    #[arg(long, default_value = "camera.toml")]
    out: PathBuf,
    /// Refuse a calibration whose RMS reprojection error (world frame) exceeds this, m.
    #[arg(long, value_parser = super::numbers::positive::<f64>(1.0), default_value_t = 0.01)]
    max_rms_m: f64,
}

/// Arguments of `hfta locate`.
#[derive(clap::Args, Debug)]
pub struct LocateArgs {
    /// Frames: dir:FOLDER, video:FILE, device:N, tcp:HOST:PORT, or a folder/video path.
    source: String,
    /// Localizer settings with the homography (from `hfta calibrate`).
    #[arg(long, default_value = "camera.toml")]
    config: PathBuf,
    /// Per-frame poses as CSV.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop after this many frames.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    max_frames: Option<u64>,
    /// OpenCV worker threads (1 measures one core).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=256), default_value_t = 1)]
    threads: i32,
}

#[cfg(not(feature = "vision"))]
fn no_vision(cmd: &str) -> anyhow::Result<()> {
    anyhow::bail!(
        "`hfta {cmd}` uses OpenCV, built with the `vision` feature: `bash scripts/setup-system.sh --vision`, \
         then `cargo run --release --features vision -- {cmd} ...`"
    )
}

#[cfg(not(feature = "vision"))]
pub fn calibrate(_a: CalibrateArgs) -> anyhow::Result<()> {
    no_vision("calibrate")
}

#[cfg(not(feature = "vision"))]
pub fn locate(_a: LocateArgs) -> anyhow::Result<()> {
    no_vision("locate")
}

#[cfg(feature = "vision")]
pub fn calibrate(a: CalibrateArgs) -> anyhow::Result<()> {
    use anyhow::Context;
    use hfta::vision::calibrate as cal;
    use hfta::vision::config::LocatorConfig;
    let pairs = match (&a.pairs, &a.frame, &a.world) {
        (Some(p), _, _) => cal::read_pairs(p)?,
        (None, Some(f), Some(w)) => {
            let img =
                opencv::imgcodecs::imread(&f.to_string_lossy(), opencv::imgcodecs::IMREAD_COLOR)?;
            anyhow::ensure!(
                !opencv::prelude::MatTraitConst::empty(&img),
                "{}: not an image OpenCV can read",
                f.display()
            );
            let text = std::fs::read_to_string(w)
                .with_context(|| format!("{}: cannot read", w.display()))?;
            let mut world = Vec::new();
            for (n, line) in text.lines().enumerate() {
                let line = line.split('#').next().unwrap_or("").trim();
                if line.is_empty() || line.starts_with("x_m") {
                    continue;
                }
                let v: Vec<f64> = line
                    .split(',')
                    .map(|s| s.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .ok()
                    .filter(|v: &Vec<f64>| v.len() == 2)
                    .with_context(|| {
                        format!("{}: line {}: expected x_m,y_m", w.display(), n + 1)
                    })?;
                world.push([v[0], v[1]]);
            }
            cal::click_pairs(&img, &world)?
        }
        _ => anyhow::bail!("give --pairs FILE, or --frame IMAGE with --world FILE"),
    };
    let c = cal::fit(&pairs)?;
    println!(
        "{:>9} {:>9} {:>8} {:>8} {:>9}",
        "u_px", "v_px", "x_m", "y_m", "error_cm"
    );
    for ((px, w), e) in pairs.iter().zip(&c.errors_m) {
        println!(
            "{:>9.2} {:>9.2} {:>8.3} {:>8.3} {:>9.2}",
            px[0],
            px[1],
            w[0],
            w[1],
            e * 100.0
        );
    }
    println!(
        "homography from {} pairs: reprojection RMS {:.2} cm, max {:.2} cm",
        pairs.len(),
        c.rms_m * 100.0,
        c.max_m * 100.0
    );
    anyhow::ensure!(
        c.rms_m <= a.max_rms_m,
        "reprojection RMS {:.2} cm exceeds --max-rms-m {:.2} cm: check the pairs (a swapped or mis-clicked point?)",
        c.rms_m * 100.0,
        a.max_rms_m * 100.0
    );
    let mut cfg = match &a.config {
        Some(p) => LocatorConfig::load(p)?,
        None => LocatorConfig::default(),
    };
    cfg.homography = Some(c.h);
    cfg.calibration_rms_m = Some(c.rms_m);
    cfg.save(&a.out)?;
    println!("wrote {}", a.out.display());
    Ok(())
}

#[cfg(feature = "vision")]
pub fn locate(a: LocateArgs) -> anyhow::Result<()> {
    use std::io::Write;

    use anyhow::Context;
    use hfta::vision::config::LocatorConfig;
    use hfta::vision::locate::Locator;
    use hfta::vision::source::FrameSource;
    use hfta::yard::drive::camera::{CameraTally, FRAME_LOG_HEADER};
    opencv::core::set_num_threads(a.threads)?;
    let cfg = LocatorConfig::load(&a.config)?;
    let mut loc = Locator::new(cfg)?;
    let mut src = FrameSource::open(&a.source)?;
    let mut out = match &a.out {
        Some(p) => {
            let mut f = std::io::BufWriter::new(
                std::fs::File::create(p)
                    .with_context(|| format!("{}: cannot create", p.display()))?,
            );
            writeln!(f, "{FRAME_LOG_HEADER}")?;
            Some(f)
        }
        None => None,
    };
    let mut tally = CameraTally::default();
    let mut size = (0, 0);
    let mut n = 0u64;
    while a.max_frames.is_none_or(|m| n < m) {
        let Some(cap) = src.next_frame()? else { break };
        size = (
            opencv::prelude::MatTraitConst::cols(&cap.image),
            opencv::prelude::MatTraitConst::rows(&cap.image),
        );
        let fix = loc.locate(&cap.image, cap.t_s)?;
        let row = tally.add(&cap, &fix);
        if let Some(f) = out.as_mut() {
            writeln!(f, "{row}")?;
        }
        n += 1;
        if n.is_multiple_of(100) {
            eprintln!("locate: {n} frames");
        }
    }
    anyhow::ensure!(n > 0, "{}: no frames", a.source);
    let st = tally.stats();
    let t = tally.ms_summary();
    println!("{}", st.line());
    println!(
        "per frame at {}x{} on {} thread(s): mean {:.2} ms, p50 {:.2}, p95 {:.2}, max {:.2} ms ({:.0} frames/s)",
        size.0,
        size.1,
        a.threads,
        st.mean_ms,
        t[0],
        t[1],
        t[2],
        1e3 / st.mean_ms.max(1e-9)
    );
    if let Some(p) = &a.out {
        println!("wrote {}", p.display());
    }
    Ok(())
}
