//! `hfta view`: the driver's view of a logged run, as a PNG or a window replay.

use std::path::{Path, PathBuf};

use anyhow::Context;

#[cfg(feature = "vision")]
use hfta::control::ControllerKind;
use hfta::yard::drive::config::DriveConfig;
#[cfg(feature = "vision")]
use hfta::yard::drive::viewer::ViewFrame;
use hfta::yard::record::log::LogRow;
use hfta::yard::record::metrics::Metrics;

/// Arguments of `hfta view`.
#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// A drive log (CSV); its metrics JSON beside it gives the path.
    log: PathBuf,
    /// Show the run up to this time, s (default: the end).
    #[arg(long, value_parser = super::numbers::within::<f64>(0.0, 1e9))]
    at_s: Option<f64>,
    /// Write the world-frame view at that time as PNG (no window needed).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Replay in a window up to that time (feature `vision`), then keep it up this long, s.
    #[arg(long, value_parser = super::numbers::within::<f64>(0.0, 86_400.0))]
    hold_s: Option<f64>,
    /// Record the replay to a video file (.avi, MJPG; feature `vision`).
    #[arg(long)]
    record: Option<PathBuf>,
    /// The yard's extent `X0,Y0,X1,Y1` (m, yard frame): outlined, and the view made to hold it.
    #[arg(long, value_parser = super::points::yard_extent, allow_hyphen_values = true)]
    yard: Option<[f64; 4]>,
}

/// What the log gives for the readout at cycle `c`: speed from the wheel speeds, the slip,
/// what is left of the path, the run time, and the plan's prediction from the metrics. The
/// log keeps no energy per cycle: the run's energy (the metrics') shows at its last cycle (at
/// `log_end_s`), a dash before.
fn readout(m: &Metrics, c: &LogRow, log_end_s: f64) -> hfta::viz::driver_view::Readout {
    hfta::viz::driver_view::Readout {
        speed_mps: 0.5 * (c.wheels_mps[0] + c.wheels_mps[1]),
        slip_m: c.slip_mag_m,
        to_goal_m: Some(hfta::path::remaining_m(
            &m.path_points,
            [c.pose.x_m, c.pose.y_m],
        )),
        time_s: c.t_s,
        energy_j: if c.t_s >= log_end_s { m.energy_j } else { None },
        predicted_time_s: m.predicted.map(|p| p.time_s as f64),
        predicted_energy_j: m.predicted.map(|p| p.energy_j as f64),
        soil_lines: Vec::new(),
    }
}

/// The cycles of a drive log (at least one).
fn read_cycles(p: &Path) -> anyhow::Result<Vec<LogRow>> {
    let rows = hfta::yard::record::log::read(p)?;
    anyhow::ensure!(!rows.is_empty(), "{}: no cycles in the log", p.display());
    Ok(rows)
}

pub fn run(a: ViewArgs) -> anyhow::Result<()> {
    use hfta::viz::driver_view::{DriverView, ViewState};
    anyhow::ensure!(
        a.png.is_some() || a.hold_s.is_some() || a.record.is_some(),
        "nothing to do: give --png FILE, --hold-s S (a window) or --record FILE"
    );
    let m = Metrics::read(&a.log)?;
    let cycles = read_cycles(&a.log)?;
    let end = a.at_s.unwrap_or(f64::INFINITY);
    let log_end_s = cycles[cycles.len() - 1].t_s;
    let upto: Vec<&LogRow> = cycles.iter().take_while(|c| c.t_s <= end).collect();
    anyhow::ensure!(
        !upto.is_empty(),
        "--at-s {end}: the log starts at {:.2} s",
        cycles[0].t_s
    );
    let view = DriverView::around_yard(&m.path_points, a.yard, 0.5, 120.0);
    // Breadcrumbs every slip-dt, as the live view drops them; frame k shows those up to its time.
    let mut crumbs = Crumbs::default();
    let mut last_t = f64::NEG_INFINITY;
    for c in &upto {
        if c.t_s - last_t >= DriveConfig::default().slip_dt_s {
            crumbs.t_s.push(c.t_s);
            crumbs.points.push([c.pose.x_m, c.pose.y_m]);
            last_t = c.t_s;
        }
    }
    let last = upto[upto.len() - 1];
    if let Some(png) = &a.png {
        let r = readout(&m, last, log_end_s);
        let pm = view.draw(&ViewState {
            pose: Some(last.pose),
            carrot_r_m: last.carrot_r_m,
            slip_m: last.slip_m,
            breadcrumbs: crumbs.until(last.t_s),
            readout: Some(&r),
            yard_m: a.yard,
            ..ViewState::of_path(&m.path_points)
        });
        pm.save_png(png)
            .with_context(|| format!("{}: cannot write PNG", png.display()))?;
        println!(
            "wrote {} ({}x{}, at t = {:.2} s)",
            png.display(),
            view.width,
            view.height,
            last.t_s
        );
    }
    if a.hold_s.is_some() || a.record.is_some() {
        replay_window(&a, &m, &upto, view, &crumbs, log_end_s)?;
    }
    Ok(())
}

/// Breadcrumbs of a logged run and their times.
#[derive(Default)]
struct Crumbs {
    t_s: Vec<f64>,
    points: Vec<[f64; 2]>,
}

impl Crumbs {
    /// The breadcrumbs dropped by time `t_s`.
    fn until(&self, t_s: f64) -> &[[f64; 2]] {
        &self.points[..self.t_s.partition_point(|t| *t <= t_s)]
    }
}

#[cfg(feature = "vision")]
fn replay_window(
    a: &ViewArgs,
    m: &Metrics,
    upto: &[&LogRow],
    view: hfta::viz::driver_view::DriverView,
    crumbs: &Crumbs,
    log_end_s: f64,
) -> anyhow::Result<()> {
    use hfta::viz::driver_view::ViewState;
    let show = a.hold_s.is_some();
    let mut w = hfta::yard::drive::view_window::ViewWindow::open(
        view,
        None,
        a.record.as_deref(),
        9.0,
        show,
    )?;
    for (k, c) in upto.iter().enumerate() {
        let dt = if k > 0 { c.t_s - upto[k - 1].t_s } else { 0.0 };
        let controller = <ControllerKind as clap::ValueEnum>::from_str(&c.controller, true)
            .unwrap_or(ControllerKind::Carrot);
        let r = readout(m, c, log_end_s);
        let frame = ViewFrame {
            state: ViewState {
                pose: Some(c.pose),
                carrot_r_m: c.carrot_r_m,
                slip_m: c.slip_m,
                breadcrumbs: crumbs.until(c.t_s),
                readout: Some(&r),
                yard_m: a.yard,
                ..ViewState::of_path(&m.path_points)
            },
            t_s: c.t_s,
            rate_hz: if dt > 0.0 { 1.0 / dt } else { 0.0 },
            controller,
            enabled: true,
            wheels_cmd_mps: c.cmd_mps,
            speed_mps: 0.5 * (c.wheels_mps[0] + c.wheels_mps[1]),
        };
        w.show_frame(&frame)?;
    }
    if let Some(h) = a.hold_s {
        println!(
            "showing the driver's view at t = {:.2} s for {h} s",
            upto[upto.len() - 1].t_s
        );
        let _ = std::io::Write::flush(&mut std::io::stdout());
        w.hold(h)?;
    }
    if let Some(r) = &a.record {
        println!("wrote {}", r.display());
    }
    Ok(())
}

#[cfg(not(feature = "vision"))]
fn replay_window(
    _a: &ViewArgs,
    _m: &Metrics,
    _upto: &[&LogRow],
    _view: hfta::viz::driver_view::DriverView,
    _crumbs: &Crumbs,
    _log_end_s: f64,
) -> anyhow::Result<()> {
    anyhow::bail!(
        "--hold-s and --record use an OpenCV window, built with the `vision` feature (--png works without it)"
    )
}
