//! `hfta drive`: drive a path (or a plan's chosen path) on a Pioneer with a controller.

use std::path::PathBuf;

use anyhow::Context;

use hfta::control::ControllerKind;
use hfta::control::follower::{CRUISE_RANGE_MPS, RATE_RANGE_HZ};
use hfta::plan_file::PlanFile;
use hfta::pose::Pose2;
use hfta::rollout::Rover;
use hfta::yard::arcos::client::Pioneer;
use hfta::yard::arcos::link::LinkSpec;
use hfta::yard::drive::config::DriveConfig;
use hfta::yard::drive::run as drive;
use hfta::yard::drive::setup;
use hfta::yard::drive::status_line::StatusLine;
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
    yard_offset: Option<super::points::PoseArg>,
    /// Loop rate, Hz (default: the rover follower's `rate_hz`).
    #[arg(long, value_parser = super::numbers::within::<f32>(RATE_RANGE_HZ.0 as f64, RATE_RANGE_HZ.1 as f64))]
    rate_hz: Option<f32>,
    /// Fixed carrot radius, m (default: the rover follower's).
    #[arg(long, value_parser = super::numbers::positive::<f32>(100.0))]
    carrot_m: Option<f32>,
    /// Adaptive carrot alpha, s (radius = alpha |v|; default: the rover follower's).
    #[arg(long, value_parser = super::numbers::positive::<f32>(100.0))]
    alpha_s: Option<f32>,
    /// Top speed of either carrot law, m/s (default: the rover follower's).
    #[arg(long, value_parser = super::numbers::within::<f32>(CRUISE_RANGE_MPS.0, CRUISE_RANGE_MPS.1))]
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
    /// The yard's extent `X0,Y0,X1,Y1` (m, yard frame), outlined in the driver's view.
    #[arg(long, value_parser = super::points::yard_extent, allow_hyphen_values = true)]
    yard: Option<[f64; 4]>,
    /// Record the driver's view to this video file (.avi, MJPG; feature `vision`).
    #[arg(long)]
    view_record: Option<PathBuf>,
    #[command(flatten)]
    learning: super::learn_args::DriveLearnArgs,
}

pub fn run(a: DriveArgs) -> anyhow::Result<()> {
    let plan = a.plan.as_deref().map(PlanFile::read).transpose()?;
    let (rover, cfg) = settings(&a, plan.as_ref())?;
    let (name, pts) = chosen_path(&a, plan.as_ref(), &cfg)?;
    let controller = cfg.controller;
    let log = a.log.clone().unwrap_or_else(|| {
        PathBuf::from(format!("drive-{controller:?}-{name}.csv").to_lowercase())
    });
    let mut pose = setup::pose_source(
        &a.pose,
        Pose2::start_of(&pts),
        a.camera_config.as_deref(),
        &log,
    )?;
    if let Some(n) = &pose.note {
        eprintln!("{n}");
    }
    let human = match controller {
        ControllerKind::Human => {
            let h = hfta::control::human::open(&a.input, a.view).map_err(anyhow::Error::msg)?;
            if let Some(n) = h.note {
                eprintln!("{n}");
            }
            Some(h)
        }
        _ => None,
    };
    let mut viewer = setup::view(
        &pts,
        a.yard,
        cfg.rate_hz(),
        a.view,
        a.view_record.as_deref(),
        &pose,
    )?;
    // A person driving from a terminal sees a live status line (in front of the window).
    if controller == ControllerKind::Human && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        viewer = Some(Box::new(StatusLine::new(std::io::stderr(), viewer)));
    }
    let net = match (controller, &a.net) {
        (ControllerKind::Neural, Some(p)) => Some(hfta::control::neural::Net::load(p)?),
        (ControllerKind::Neural, None) => {
            anyhow::bail!("--controller neural needs --net FILE (train one with `hfta train`)")
        }
        _ => None,
    };
    // What only some controllers and pose sources have goes to the drive beside them.
    let trained_on = net
        .as_ref()
        .map(|n| n.trained_on.clone())
        .unwrap_or_default();
    let (human, keys) = human.map_or((None, None), |h| (Some(h.input), h.keys));
    let mut ctl = cfg.make_controller(net, human)?;
    // Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1 and every other ending signal end the run
    // through the loop, which stops the robot, keeps the log and writes the metrics; installed
    // before the robot is touched.
    let stop = hfta::stop_signals::stop_flag().context("installing the signal handlers")?;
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
    let extras = drive::Extras {
        viewer: viewer.as_mut().map(|v| &mut **v as &mut dyn Viewer),
        keys,
        camera: pose.camera.take(),
        trained_on,
        learn: (a.learning.learn)
            .then(|| {
                let l = &a.learning;
                setup::LearnSetup::for_drive(
                    l.map.as_deref(),
                    plan.as_ref(),
                    &rover,
                    cfg.controller,
                    l.replan,
                    l.backend,
                )
                .and_then(|s| s.with_height_error(l.height_error))
            })
            .transpose()?,
        yard_m: a.yard,
        // The file the path came from, for the metrics (the name in it is the path's).
        path_file: (a.plan.as_deref())
            .or(a.path.as_deref().map(hfta::path::PathsFile::file_of))
            .map(|p| p.display().to_string()),
    };
    let m = drive::drive_with(
        &mut robot,
        &mut *pose.source,
        &mut *ctl,
        &run,
        &stop,
        extras,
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
    print!("{}", hfta::yard::review::compare::summary(&m));
    println!("wrote {} and {}", log.display(), json.display());
    Ok(())
}

/// The rover and the loop settings: `--rover`, else the plan's, else the P3-AT; the
/// controller given, else the plan's law; the follower's settings from the command line.
fn settings(a: &DriveArgs, plan: Option<&PlanFile>) -> anyhow::Result<(Rover, DriveConfig)> {
    let mut rover = match (&a.rover, plan) {
        (Some(spec), _) => Rover::load(spec)?,
        (None, Some(p)) => p.rover.clone(),
        (None, None) => Rover::p3at(),
    };
    let planned_law = plan.map(|p| ControllerKind::from(p.law));
    let controller = a
        .controller
        .or(planned_law)
        .unwrap_or(ControllerKind::Carrot);
    let f = &mut rover.follower;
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
    let dt_s = plan.map_or(hfta::rollout::BatchSpec::default().dt, |p| p.dt_s);
    let cfg = DriveConfig::for_rover(&rover, controller, dt_s)
        .map_err(|e| anyhow::anyhow!("{e} (rover and command line)"))?;
    if let (Some(p), Some(law)) = (plan, planned_law)
        && (p.rover.follower != rover.follower || law != controller)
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
            let r =
                hfta::path::resample_checked(&p.name, &p.points, cfg.rover.follower.spacing_m())
                    .with_context(|| format!("--path {spec}"))?;
            (p.name, r)
        }
        (None, None) => anyhow::bail!("give --plan FILE or --path FILE[:NAME]"),
    };
    anyhow::ensure!(points.len() >= 2, "path `{name}` has fewer than two points");
    let offset = a.yard_offset.map_or(Pose2::default(), |o| o.0);
    let pts = points
        .iter()
        .map(|q| offset.apply([q[0] as f64, q[1] as f64]))
        .collect();
    Ok((name, pts))
}
