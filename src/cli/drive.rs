//! `hfta drive`: drive a path (or a plan's chosen path) on a Pioneer with a controller.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;

use hfta::control::ControllerKind;
use hfta::path::resample;
use hfta::plan_file::PlanFile;
use hfta::pose::Pose2;
use hfta::rollout::Rover;
use hfta::yard::arcos::client::Pioneer;
use hfta::yard::arcos::link::LinkSpec;
use hfta::yard::drive::config::DriveConfig;
use hfta::yard::drive::pose_source::{Odometry, PoseSource, SimTruth};
use hfta::yard::drive::run as drive;
use hfta::yard::drive::viewer::Viewer;

/// Arguments of `hfta drive`.
#[derive(clap::Args, Debug)]
pub struct DriveArgs {
    /// A plan JSON from `hfta plan` (drives its chosen path).
    #[arg(long, conflicts_with = "path")]
    plan: Option<PathBuf>,
    /// A paths JSON, optionally `FILE:NAME` to pick one path (default: the first).
    #[arg(long)]
    path: Option<String>,
    /// The robot: tcp:HOST:PORT, serial:DEVICE[@BAUD] or auto (tcp:127.0.0.1:8101, then /dev/ttyUSB0).
    #[arg(long, default_value = "auto")]
    robot: String,
    /// Controller (default: the one the plan's rollouts simulated, else carrot).
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// Rover preset or TOML whose follower drives (default: the plan's rover, else p3at).
    #[arg(long)]
    rover: Option<String>,
    /// Pose source: `robot` (odometry), `sim` (simulator truth, SIM_STAT), or
    /// `camera:SOURCE` for the overhead camera (SOURCE: tcp:HOST:PORT from `sim-robot --camera`,
    /// device:N, video:FILE or dir:FOLDER; needs the `vision` feature).
    #[arg(long, default_value = "robot")]
    pose: String,
    /// Localizer settings with the homography (from `hfta calibrate`), for `--pose camera:...`.
    #[arg(long)]
    camera_config: Option<PathBuf>,
    /// Run log (CSV); metrics go beside it as .json.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Also log the run as MCAP (Foxglove and other MCAP tools): poses, commands, wheel
    /// speeds, slip, carrot and camera fixes as timestamped JSON messages.
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Terrain label for reports (e.g. sand, wood).
    #[arg(long, default_value = "yard")]
    label: String,
    /// Yard frame from the plan frame: `DX,DY,DEG` (default identity).
    #[arg(long, allow_hyphen_values = true)]
    yard_offset: Option<String>,
    /// Loop rate, Hz (default: the rover follower's `rate_hz`).
    #[arg(long, value_parser = super::numbers::within::<f32>(0.5, 100.0))]
    rate_hz: Option<f32>,
    /// Fixed carrot radius, m (default: the rover follower's).
    #[arg(long, value_parser = super::numbers::positive::<f32>(100.0))]
    carrot_m: Option<f32>,
    /// Adaptive carrot alpha, s (radius = alpha |v|; default: the rover follower's).
    #[arg(long, value_parser = super::numbers::positive::<f32>(100.0))]
    alpha_s: Option<f32>,
    /// Top speed of either carrot law, m/s (default: the rover follower's).
    #[arg(long, value_parser = super::numbers::positive::<f32>(10.0))]
    cruise_mps: Option<f32>,
    /// The network for `--controller neural` (from `hfta train`).
    #[arg(long)]
    net: Option<PathBuf>,
    /// Input for `--controller human`: keyboard (terminal, or the view window's keys: arrows or
    /// WASD, space enables, Esc/q ends), gamepad (feature `gamepad`: right trigger enables, left
    /// stick drives, Start ends), or script:FILE (timed stick states `t_s,enable,x,y`).
    #[arg(long, default_value = "keyboard")]
    input: String,
    /// Show the driver's view in a window (feature `vision`).
    #[arg(long)]
    view: bool,
    /// Record the driver's view to this video file (.avi, MJPG; feature `vision`).
    #[arg(long)]
    view_record: Option<PathBuf>,
}

pub fn run(a: DriveArgs) -> anyhow::Result<()> {
    let plan = a.plan.as_deref().map(PlanFile::read).transpose()?;
    let (rover, cfg) = settings(&a, plan.as_ref())?;
    let (name, pts) = chosen_path(&a, plan.as_ref(), &cfg)?;
    let controller = cfg.controller;
    let log = a.log.clone().unwrap_or_else(|| {
        PathBuf::from(format!("drive-{controller:?}-{name}.csv").to_lowercase())
    });
    let mut src = pose_source(&a, &pts, &log)?;
    let human = match controller {
        ControllerKind::Human => Some(human_input(&a.input, a.view)?),
        _ => None,
    };
    #[cfg(feature = "vision")]
    let camera_feed = src.camera_feed();
    let mut viewer = open_viewer(
        &a,
        &pts,
        cfg.rate_hz(),
        #[cfg(feature = "vision")]
        camera_feed,
    )?;
    // A person driving from a terminal sees a live status line (in front of the window).
    if controller == ControllerKind::Human && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        viewer = Some(Box::new(hfta::yard::drive::status_line::StatusLine::new(
            std::io::stderr(),
            viewer,
        )));
    }
    let net = match (controller, &a.net) {
        (ControllerKind::Neural, Some(p)) => Some(hfta::control::neural::Net::load(p)?),
        (ControllerKind::Neural, None) => {
            anyhow::bail!("--controller neural needs --net FILE (train one with `hfta train`)")
        }
        _ => None,
    };
    let mut ctl = cfg.make_controller(net, human)?;
    // Ctrl-C, SIGTERM and SIGHUP end the run through the loop, which stops the robot and keeps
    // the log; installed before the robot is touched.
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    ctrlc::set_handler(move || s2.store(true, std::sync::atomic::Ordering::SeqCst))
        .context("installing the Ctrl-C/SIGTERM/SIGHUP handler")?;
    // Every setting is checked before the robot is touched.
    let spec: LinkSpec = a.robot.parse().map_err(anyhow::Error::msg)?;
    let mut robot = Pioneer::connect(&spec)?;
    eprintln!(
        "connected to {} on {}",
        robot.identity.join(" / "),
        robot.link
    );
    let subtype = robot.identity[2].to_lowercase();
    if !subtype.starts_with(&rover.name.to_lowercase()) {
        eprintln!(
            "warning: the follower is set up for rover `{}` but the robot is a `{}`; commands \
             and any prediction assume the former (give --rover, or plan with --rover p3at)",
            rover.name, robot.identity[2]
        );
    }
    let run = drive::Run {
        path: &pts,
        path_name: &name,
        terrain_label: &a.label,
        cfg: &cfg,
        log_path: &log,
        mcap_path: a.mcap.as_deref(),
        predicted: plan.as_ref().map(|p| p.chosen.predicted),
    };
    let m = drive::drive(
        &mut robot,
        &mut *src,
        &mut *ctl,
        &run,
        &stop,
        viewer.as_mut().map(|v| &mut **v as &mut dyn Viewer),
    );
    // The terminal back to normal (the status line ended, raw mode off) before any output.
    drop(viewer);
    drop(ctl);
    let m = m.with_context(|| {
        format!(
            "driving `{name}` (the log so far in {}, how it ended in {})",
            log.display(),
            log.with_extension("json").display()
        )
    })?;
    let json = log.with_extension("json");
    print_metrics(&m);
    println!("wrote {} and {}", log.display(), json.display());
    Ok(())
}

/// The rover and the loop settings: `--rover`, else the plan's, else the P3-AT; the
/// controller given, else the plan's law; the follower's settings from the command line.
fn settings(a: &DriveArgs, plan: Option<&PlanFile>) -> anyhow::Result<(Rover, DriveConfig)> {
    let rover = match (&a.rover, plan) {
        (Some(spec), _) => Rover::load(spec)?,
        (None, Some(p)) => p.rover.clone(),
        (None, None) => Rover::p3at(),
    };
    let planned_law = plan.map(|p| {
        if p.adaptive {
            ControllerKind::Adaptive
        } else {
            ControllerKind::Carrot
        }
    });
    let controller = a
        .controller
        .or(planned_law)
        .unwrap_or(ControllerKind::Carrot);
    let mut cfg = DriveConfig::for_rover(&rover, controller);
    let f = &mut cfg.follower;
    for (v, field) in [
        (&a.rate_hz, &mut f.rate_hz),
        (&a.carrot_m, &mut f.carrot_radius_m),
        (&a.alpha_s, &mut f.adaptive_alpha_s),
        (&a.cruise_mps, &mut f.cruise_speed_mps),
    ] {
        if let Some(v) = v {
            *field = *v;
        }
    }
    f.check()
        .map_err(|(field, e)| anyhow::anyhow!("{field} (from the command line): {e}"))?;
    anyhow::ensure!(
        f.rate_hz >= 0.5 && f.rate_hz <= 100.0,
        "--rate-hz: expected 0.5..100, got {}",
        f.rate_hz
    );
    if let (Some(p), Some(law)) = (plan, planned_law)
        && (p.rover.follower != cfg.follower || law != controller)
    {
        eprintln!(
            "warning: the plan's rollouts simulated {law:?} with rover {}'s follower; this run \
             drives {controller:?} with other settings, so its prediction is of another controller",
            p.rover.name
        );
    }
    Ok((rover, cfg))
}

/// The path to drive (yard frame): the plan's chosen path, or one of a paths file resampled
/// as the rollouts resample a candidate; moved by `--yard-offset`.
fn chosen_path(
    a: &DriveArgs,
    plan: Option<&PlanFile>,
    cfg: &DriveConfig,
) -> anyhow::Result<(String, Vec<[f64; 2]>)> {
    let (name, points) = match (plan, &a.path) {
        (Some(p), _) => (p.chosen.name.clone(), p.chosen.points.clone()),
        (None, Some(spec)) => {
            let p = hfta::path::PathsFile::load_one(spec)?;
            (p.name, resample(&p.points, cfg.follower.spacing_m()))
        }
        (None, None) => anyhow::bail!("give --plan FILE or --path FILE[:NAME]"),
    };
    anyhow::ensure!(points.len() >= 2, "path `{name}` has fewer than two points");
    let offset = match &a.yard_offset {
        Some(o) => {
            let v: Vec<f64> = o
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| anyhow::anyhow!("--yard-offset: expected DX,DY,DEG, got `{o}`"))?;
            anyhow::ensure!(
                v.len() == 3 && v.iter().all(|x| x.is_finite()),
                "--yard-offset: expected DX,DY,DEG, got `{o}`"
            );
            Pose2 {
                x_m: v[0],
                y_m: v[1],
                yaw_rad: v[2].to_radians(),
            }
        }
        None => Pose2::default(),
    };
    let pts = points
        .iter()
        .map(|q| offset.apply([q[0] as f64, q[1] as f64]))
        .collect();
    Ok((name, pts))
}

/// The pose source `--pose` names.
fn pose_source(a: &DriveArgs, pts: &[[f64; 2]], log: &Path) -> anyhow::Result<Box<dyn PoseSource>> {
    let start = Pose2 {
        x_m: pts[0][0],
        y_m: pts[0][1],
        yaw_rad: (pts[1][1] - pts[0][1]).atan2(pts[1][0] - pts[0][0]),
    };
    Ok(match a.pose.as_str() {
        "robot" => Box::new(Odometry { start }),
        "sim" => Box::new(SimTruth::default()),
        other => match other.strip_prefix("camera:") {
            Some(spec) => camera_pose(spec, a.camera_config.as_deref(), log)?,
            None => anyhow::bail!("--pose: expected robot, sim or camera:SOURCE, got `{other}`"),
        },
    })
}

/// The run's metrics, the camera's statistics and the prediction beside the execution.
fn print_metrics(m: &hfta::yard::record::metrics::Metrics) {
    println!(
        "{:?} on {} / {}: v_avg {:.3} m/s, delta_avg {:.4} m, sigma_avg {:.4} m/s, path error {:.2} m*s, slip {:.3} m, {:.1} s, {} cycles",
        m.controller,
        m.terrain,
        m.path,
        m.v_avg,
        m.delta_avg,
        m.sigma_avg,
        m.path_error_ms,
        m.total_slip_m,
        m.time_s,
        m.cycles
    );
    if let Some(c) = &m.camera {
        println!("{}", c.line());
    }
    if let Some(p) = &m.predicted {
        println!("prediction (plan's rollouts) beside execution:");
        print!("{}", hfta::yard::review::compare::table(p, m));
    }
}

/// The human's input device (`view`: the driver's-view window is open and can take keys).
fn human_input(
    spec: &str,
    view: bool,
) -> anyhow::Result<Box<dyn hfta::control::human::HumanInput>> {
    use hfta::control::human::{Keyboard, Script};
    if let Some(f) = spec.strip_prefix("script:") {
        return Ok(Box::new(
            Script::load(Path::new(f)).map_err(anyhow::Error::msg)?,
        ));
    }
    match spec {
        "keyboard" => {
            use std::io::IsTerminal;
            if std::io::stdin().is_terminal() {
                eprintln!(
                    "keyboard: arrows or WASD drive, space enables/disables, Esc or q ends the run"
                );
                Ok(Box::new(Keyboard::terminal().context(
                    "keyboard: cannot put the terminal in raw mode",
                )?))
            } else {
                anyhow::ensure!(
                    view,
                    "--input keyboard without a terminal needs --view (the keys then come from the view window)"
                );
                eprintln!("keyboard: no terminal; keys come from the driver's view window");
                Ok(Box::new(Keyboard::window_only()))
            }
        }
        #[cfg(feature = "gamepad")]
        "gamepad" => Ok(Box::new(
            hfta::control::human::Gamepad::first().map_err(anyhow::Error::msg)?,
        )),
        #[cfg(not(feature = "gamepad"))]
        "gamepad" => anyhow::bail!(
            "--input gamepad needs the `gamepad` feature: `bash scripts/setup-system.sh --gamepad`, then build with `--features gamepad`"
        ),
        other => anyhow::bail!("--input: expected keyboard, gamepad or script:FILE, got `{other}`"),
    }
}

/// The driver's-view window, if asked for.
#[cfg(feature = "vision")]
fn open_viewer(
    a: &DriveArgs,
    pts: &[[f64; 2]],
    rate_hz: f64,
    camera: Option<hfta::yard::drive::pose_source::CameraFeed>,
) -> anyhow::Result<Option<Box<dyn Viewer>>> {
    if !a.view && a.view_record.is_none() {
        return Ok(None);
    }
    let view = hfta::viz::driver_view::DriverView::around(pts, 0.5, 120.0);
    let w = hfta::yard::drive::view_window::ViewWindow::open(
        view,
        camera,
        a.view_record.as_deref(),
        rate_hz,
        a.view,
    )?;
    Ok(Some(Box::new(w)))
}

#[cfg(not(feature = "vision"))]
fn open_viewer(
    a: &DriveArgs,
    _pts: &[[f64; 2]],
    _rate_hz: f64,
) -> anyhow::Result<Option<Box<dyn Viewer>>> {
    anyhow::ensure!(
        !a.view && a.view_record.is_none(),
        "--view and --view-record use an OpenCV window, built with the `vision` feature: \
         `bash scripts/setup-system.sh --vision`, then `cargo run --release --features vision -- drive ...`"
    );
    Ok(None)
}

/// The overhead-camera pose source; frames are logged beside the run log.
#[cfg(feature = "vision")]
fn camera_pose(
    spec: &str,
    config: Option<&Path>,
    log: &Path,
) -> anyhow::Result<Box<dyn PoseSource>> {
    let cfg_path =
        config.context("--pose camera:... needs --camera-config FILE (from `hfta calibrate`)")?;
    let cfg = hfta::vision::config::LocatorConfig::load(cfg_path)?;
    let frames = log.with_extension("camera.csv");
    let cam = hfta::yard::drive::camera::CameraPose::start(
        spec,
        cfg,
        &frames,
        std::time::Duration::from_secs(5),
    )?;
    match cam.first_pose(std::time::Duration::from_secs(5)) {
        Some(p) => eprintln!(
            "camera {spec}: rover found at ({:.3}, {:.3}, {:.1} deg); frames logged to {}",
            p.x_m,
            p.y_m,
            p.yaw_rad.to_degrees(),
            frames.display()
        ),
        None => anyhow::bail!(
            "camera {spec}: no rover found in 5 s of frames (see {})",
            frames.display()
        ),
    }
    Ok(Box::new(cam))
}

#[cfg(not(feature = "vision"))]
fn camera_pose(
    _spec: &str,
    _config: Option<&Path>,
    _log: &Path,
) -> anyhow::Result<Box<dyn PoseSource>> {
    anyhow::bail!(
        "--pose camera:... needs the overhead-camera localizer, built with the `vision` feature: \
         `bash scripts/setup-system.sh --vision`, then `cargo run --release --features vision -- drive ...`"
    )
}
