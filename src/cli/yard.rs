//! `hfta sim-robot`, `hfta drive` and `hfta report`: the yard runtime.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;

use hfta::plan::path::{parse_json, resample};
use hfta::plan_file::PlanFile;
use hfta::rollout::Rover;
use hfta::terrain::Terrain;
use hfta::viz::Canvas;
use hfta::yard::client::Pioneer;
use hfta::yard::drive::{
    self, ControllerKind, DriveConfig, Metrics, Odometry, Pose, PoseSource, SimTruth,
};
use hfta::yard::link::LinkSpec;
use hfta::yard::sim::{SimConfig, SimRobot};

use super::common::{RolloutArgs, write_json};
use super::rank::load_paths;

/// Arguments of `hfta sim-robot`.
#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// Yard terrain.
    #[arg(long, default_value = "mars-yard")]
    terrain: String,
    /// Replace every cell's soil (e.g. wood-board for the thesis's wood runs).
    #[arg(long)]
    soil: Option<String>,
    /// TCP address to listen on (loopback unless told otherwise; port 0 picks one).
    #[arg(long, default_value = "127.0.0.1:8101")]
    listen: String,
    /// Serve on a new pty instead of TCP; its path is printed.
    #[arg(long)]
    pty: bool,
    /// Start at the first waypoint of this shipped path, facing along it.
    #[arg(long)]
    at_path: Option<String>,
    /// Start at the first point of a plan's chosen path (`hfta plan --out`), facing along it,
    /// with the plan's rover.
    #[arg(long, conflicts_with = "at_path")]
    at_plan: Option<PathBuf>,
    /// Start pose `X,Y,DEG` (overrides --at-path and --at-plan).
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Command latency, ms (the thesis measured 130-230 ms end to end).
    #[arg(long, default_value_t = 100)]
    command_delay_ms: u64,
    /// Sensing latency, ms.
    #[arg(long, default_value_t = 130)]
    sensing_delay_ms: u64,
    /// Robot watchdog, ms.
    #[arg(long, default_value_t = 2000)]
    watchdog_ms: u64,
    /// Inject garbage bytes and a bad-checksum packet this often, ms (0: never).
    #[arg(long, default_value_t = 0)]
    garbage_every_ms: u64,
    /// Serve the synthetic overhead camera's frames on this TCP address (port 0 picks one);
    /// `hfta drive --pose camera:tcp:ADDR` reads them.
    #[arg(long)]
    camera: Option<String>,
    /// Camera frame size, WxH (the thesis: 320x240, sometimes 640x480).
    #[arg(long, default_value = "640x480")]
    camera_size: String,
    /// Camera rate, Hz (8-30).
    #[arg(long, default_value_t = 15.0)]
    camera_hz: f64,
    /// Probability that a frame is corrupted (lost rows, torn, garbage).
    #[arg(long, default_value_t = 0.03)]
    camera_corrupt: f64,
    /// Sensor noise, grey levels (standard deviation).
    #[arg(long, default_value_t = 3.0)]
    camera_noise: f64,
    /// Camera tilt from straight down, deg (the yard images as a trapezoid).
    #[arg(long, default_value_t = 6.0)]
    camera_tilt_deg: f64,
    /// Barrel distortion k1 of the lens (0: none).
    #[arg(long, default_value_t = -0.03, allow_hyphen_values = true)]
    camera_k1: f64,
    /// Write surveyed calibration pairs (pixel, world point on the dot plane) for `hfta calibrate`.
    #[arg(long)]
    camera_pairs_out: Option<PathBuf>,
    /// Also save every frame as PNG in this folder, with truth.csv (a folder `hfta locate` reads).
    #[arg(long)]
    camera_record: Option<PathBuf>,
    /// Seed of the camera's noise and corruption.
    #[arg(long, default_value_t = 1)]
    camera_seed: u64,
}

/// Parse `WxH`.
pub(super) fn parse_size(s: &str, what: &str) -> anyhow::Result<(u32, u32)> {
    let bad = || anyhow::anyhow!("{what}: expected WIDTHxHEIGHT such as 640x480, got `{s}`");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    anyhow::ensure!(
        (32..=4096).contains(&w) && (32..=4096).contains(&h),
        "{what}: {w}x{h} is out of 32..4096"
    );
    Ok((w, h))
}

/// Start the synthetic overhead camera: render at `hz`, stream to clients, optionally record.
fn start_camera(a: &SimArgs, t: &Terrain, robot: Arc<SimRobot>) -> anyhow::Result<()> {
    use hfta::vision::camera_model::CameraModel;
    use hfta::vision::config::DotLayout;
    use hfta::vision::render::{Effects, YardScene};
    use hfta::vision::stream::{FrameHeader, FrameServer};
    let Some(addr) = &a.camera else { return Ok(()) };
    let (w, h) = parse_size(&a.camera_size, "--camera-size")?;
    anyhow::ensure!(
        (8.0..=30.0).contains(&a.camera_hz),
        "--camera-hz: expected 8..30, got {}",
        a.camera_hz
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&a.camera_corrupt),
        "--camera-corrupt: expected 0..1"
    );
    anyhow::ensure!(
        a.camera_noise >= 0.0 && a.camera_noise < 50.0,
        "--camera-noise: expected 0..50"
    );
    let ext = t.height.extent_w();
    let yard = [(ext[2] - ext[0]) as f64, (ext[3] - ext[1]) as f64];
    let cam = CameraModel::overhead(w, h, yard, a.camera_tilt_deg, a.camera_k1);
    let fx = Effects {
        noise_sigma: a.camera_noise,
        corrupt_prob: a.camera_corrupt,
        ..Default::default()
    };
    let mut scene = YardScene::new(t, cam, DotLayout::default(), fx, a.camera_seed);
    if let Some(p) = &a.camera_pairs_out {
        let pairs = scene.calibration_pairs(yard, 9, 5);
        hfta::vision::pairs::write_pairs(p, &pairs)?;
        println!("wrote {} calibration pairs to {}", pairs.len(), p.display());
    }
    let server =
        FrameServer::bind(addr).with_context(|| format!("--camera {addr}: cannot bind"))?;
    println!("camera on {} ({w}x{h} at {} Hz)", server.addr, a.camera_hz);
    let record = a.camera_record.clone();
    let mut truth_csv = match &record {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create", dir.display()))?;
            let f = std::fs::File::create(dir.join("truth.csv"))
                .with_context(|| format!("{}: cannot create truth.csv", dir.display()))?;
            let mut f = std::io::BufWriter::new(f);
            use std::io::Write;
            writeln!(f, "file,t_s,x_m,y_m,th_rad,flags")?;
            Some(f)
        }
        None => None,
    };
    let period = Duration::from_secs_f64(1.0 / a.camera_hz);
    std::thread::spawn(move || {
        use std::io::Write;
        let t0 = std::time::Instant::now();
        let mut next = t0;
        let mut seq = 0u64;
        loop {
            next += period;
            let now = std::time::Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
            if server.clients() == 0 && truth_csv.is_none() {
                continue;
            }
            let t_s = t0.elapsed().as_secs_f64();
            let pose = robot.truth();
            let f = scene.render(Some(pose), t_s);
            let flags = match f.corruption {
                Some((_, true)) => 3,
                Some((_, false)) => 1,
                None => 0,
            };
            let hdr = FrameHeader {
                seq,
                t_s,
                width: f.width as u16,
                height: f.height as u16,
                flags,
                truth: pose,
            };
            server.publish(&hdr, &f.bgr);
            if let (Some(dir), Some(csv)) = (&record, truth_csv.as_mut()) {
                let name = format!("frame{seq:06}.png");
                let rgb: Vec<u8> = f
                    .bgr
                    .chunks_exact(3)
                    .flat_map(|p| [p[2], p[1], p[0]])
                    .collect();
                let ok = hfta::viz::write_rgb_png(&dir.join(&name), f.width, f.height, &rgb)
                    .is_ok()
                    && writeln!(
                        csv,
                        "{name},{t_s:.4},{:.5},{:.5},{:.5},{flags}",
                        pose[0], pose[1], pose[2]
                    )
                    .is_ok()
                    && csv.flush().is_ok();
                if !ok {
                    eprintln!(
                        "sim-robot: cannot record to {}; recording stopped",
                        dir.display()
                    );
                    truth_csv = None;
                }
            }
            seq += 1;
        }
    });
    Ok(())
}

pub fn sim(a: SimArgs) -> anyhow::Result<()> {
    let ra = RolloutArgs::for_soil(a.soil.clone());
    let t = ra.apply_soil(
        Terrain::load(&a.terrain).with_context(|| format!("loading terrain `{}`", a.terrain))?,
    )?;
    let plan = a.at_plan.as_deref().map(PlanFile::read).transpose()?;
    let face = |p: &[[f32; 2]]| {
        let (a0, b0) = (p[0], p[1]);
        [a0[0], a0[1], (b0[1] - a0[1]).atan2(b0[0] - a0[0])]
    };
    let start = match (&a.start, &a.at_path) {
        (Some(s), _) => {
            let v: Vec<f32> = s
                .split(',')
                .map(|x| x.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .map_err(|_| anyhow::anyhow!("--start: expected X,Y,DEG, got `{s}`"))?;
            anyhow::ensure!(v.len() == 3, "--start: expected X,Y,DEG, got `{s}`");
            [v[0], v[1], v[2].to_radians()]
        }
        (None, Some(name)) => {
            let p = t
                .path(name)
                .with_context(|| format!("--at-path: terrain `{}` has no path `{name}`", t.name))?;
            face(&p.points)
        }
        (None, None) => match &plan {
            Some(p) => face(&p.chosen.points),
            None => SimConfig::default().start,
        },
    };
    if let Some(p) = &plan {
        anyhow::ensure!(
            p.terrain == t.name,
            "--at-plan: the plan is for terrain `{}`, this robot is on `{}` (give --terrain {})",
            p.terrain,
            t.name,
            p.terrain
        );
    }
    let cfg = SimConfig {
        start,
        command_delay_ms: a.command_delay_ms,
        sensing_delay_ms: a.sensing_delay_ms,
        watchdog_ms: a.watchdog_ms,
        garbage_every_ms: a.garbage_every_ms,
        rover: plan
            .as_ref()
            .map(|p| p.rover.clone())
            .unwrap_or_else(Rover::p3at),
        ..Default::default()
    };
    let robot = SimRobot::new(&t, cfg.clone())?;
    let phys = robot.clone();
    std::thread::spawn(move || phys.run_physics());
    let name = t
        .soils
        .iter()
        .map(|s| s.name.as_str())
        .collect::<Vec<_>>()
        .join("+");
    let banner = format!(
        "sim-robot: {} on {} ({name}) at ({:.2}, {:.2}, {:.0} deg)",
        cfg.rover.name,
        t.name,
        start[0],
        start[1],
        start[2].to_degrees()
    );
    if a.pty {
        let (mut master, slave) = serialport::TTYPort::pair().context("opening a pty pair")?;
        let path = serialport::SerialPort::name(&slave).unwrap_or_default();
        println!("pty: {path}");
        start_camera(&a, &t, robot.clone())?;
        println!("{banner}");
        flush();
        let _keep = slave;
        serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(20))?;
        loop {
            if let Err(e) = robot.serve(&mut master) {
                eprintln!("sim-robot: link error: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    let l = TcpListener::bind(&a.listen)
        .with_context(|| format!("--listen {}: cannot bind", a.listen))?;
    println!("listening on {}", l.local_addr()?);
    start_camera(&a, &t, robot.clone())?;
    println!("{banner}");
    flush();
    for conn in l.incoming() {
        let mut s = match conn {
            Ok(s) => s,
            Err(e) => {
                eprintln!("sim-robot: accept: {e}");
                continue;
            }
        };
        s.set_read_timeout(Some(Duration::from_millis(20)))?;
        s.set_nodelay(true)?;
        println!(
            "client connected: {}",
            s.peer_addr().map(|p| p.to_string()).unwrap_or_default()
        );
        flush();
        let r = robot.serve(&mut s);
        let p = robot.truth();
        println!(
            "client gone ({}); robot at ({:.3}, {:.3})",
            r.err()
                .map(|e| e.to_string())
                .unwrap_or_else(|| "closed".into()),
            p[0],
            p[1]
        );
        flush();
    }
    Ok(())
}

fn flush() {
    use std::io::Write;
    let _ = std::io::stdout().flush();
}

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
    /// Terrain label for reports (e.g. sand, wood).
    #[arg(long, default_value = "yard")]
    label: String,
    /// Yard frame from the plan frame: `DX,DY,DEG` (default identity).
    #[arg(long, allow_hyphen_values = true)]
    yard_offset: Option<String>,
    /// Loop rate, Hz (default: the rover follower's `rate_hz`).
    #[arg(long)]
    rate_hz: Option<f32>,
    /// Fixed carrot radius, m (default: the rover follower's).
    #[arg(long)]
    carrot_m: Option<f32>,
    /// Adaptive carrot alpha, s (radius = alpha |v|; default: the rover follower's).
    #[arg(long)]
    alpha_s: Option<f32>,
    /// Top speed of either carrot law, m/s (default: the rover follower's).
    #[arg(long)]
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

pub fn drive_cmd(a: DriveArgs) -> anyhow::Result<()> {
    let plan = a.plan.as_deref().map(PlanFile::read).transpose()?;
    let rover = match (&a.rover, &plan) {
        (Some(spec), _) => Rover::load(spec)?,
        (None, Some(p)) => p.rover.clone(),
        (None, None) => Rover::p3at(),
    };
    let planned_law = plan.as_ref().map(|p| {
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
    if let (Some(p), Some(law)) = (&plan, planned_law) {
        let same = p.rover.follower == cfg.follower && law == controller;
        if !same {
            eprintln!(
                "warning: the plan's rollouts simulated {law:?} with rover {}'s follower; this run \
                 drives {controller:?} with other settings, so its prediction is of another controller",
                p.rover.name
            );
        }
    }
    let (name, mut pts): (String, Vec<[f64; 2]>) = match (&plan, &a.path) {
        (Some(p), _) => (
            p.chosen.name.clone(),
            p.chosen
                .points
                .iter()
                .map(|q| [q[0] as f64, q[1] as f64])
                .collect(),
        ),
        (None, Some(spec)) => {
            let (file, pick) = match spec.rsplit_once(':') {
                Some((f, n)) if !n.contains('/') && !n.ends_with(".json") => (f, Some(n)),
                _ => (spec.as_str(), None),
            };
            let paths = load_paths(Path::new(file))?;
            let p = match pick {
                Some(n) => paths
                    .iter()
                    .find(|p| p.name == n)
                    .with_context(|| format!("{file}: no path named `{n}`"))?,
                None => paths.first().with_context(|| format!("{file}: no paths"))?,
            };
            p.validate(None)?;
            // Resampled as the rollouts resample a candidate (the follower's spacing).
            (
                p.name.clone(),
                resample(&p.points, cfg.follower.spacing_m())
                    .iter()
                    .map(|q| [q[0] as f64, q[1] as f64])
                    .collect(),
            )
        }
        (None, None) => anyhow::bail!("give --plan FILE or --path FILE[:NAME]"),
    };
    anyhow::ensure!(pts.len() >= 2, "path `{name}` has fewer than two points");
    if let Some(o) = &a.yard_offset {
        let v: Vec<f64> = o
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("--yard-offset: expected DX,DY,DEG"))?;
        anyhow::ensure!(v.len() == 3, "--yard-offset: expected DX,DY,DEG");
        let (c, s) = (v[2].to_radians().cos(), v[2].to_radians().sin());
        for p in &mut pts {
            *p = [v[0] + c * p[0] - s * p[1], v[1] + s * p[0] + c * p[1]];
        }
    }
    let spec: LinkSpec = a.robot.parse().map_err(anyhow::Error::msg)?;
    let start = Pose {
        x: pts[0][0],
        y: pts[0][1],
        th: (pts[1][1] - pts[0][1]).atan2(pts[1][0] - pts[0][0]),
    };
    let log = a.log.clone().unwrap_or_else(|| {
        PathBuf::from(format!("drive-{controller:?}-{name}.csv").to_lowercase())
    });
    let mut src: Box<dyn PoseSource> = match a.pose.as_str() {
        "robot" => Box::new(Odometry { start }),
        "sim" => Box::new(SimTruth),
        other => match other.strip_prefix("camera:") {
            Some(spec) => camera_pose(spec, a.camera_config.as_deref(), &log)?,
            None => anyhow::bail!("--pose: expected robot, sim or camera:SOURCE, got `{other}`"),
        },
    };
    let mut human: Option<Box<dyn hfta::control::human::HumanInput>> = match controller {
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
    let net = match (controller, &a.net) {
        (ControllerKind::Neural, Some(p)) => Some(hfta::control::neural::Net::load(p)?),
        (ControllerKind::Neural, None) => {
            anyhow::bail!("--controller neural needs --net FILE (train one with `hfta train`)")
        }
        _ => None,
    };
    // Every setting is checked before the robot is touched.
    let mut robot = Pioneer::connect(&spec)?;
    eprintln!(
        "connected to {} on {}",
        robot.identity.join(" / "),
        robot.link
    );
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = ctrlc::set_handler(move || s2.store(true, std::sync::atomic::Ordering::SeqCst));
    let m = drive::drive(
        &mut robot,
        &mut *src,
        &pts,
        &name,
        &a.label,
        &cfg,
        &log,
        &stop,
        drive::Extras {
            net: net.as_ref(),
            human: human
                .as_mut()
                .map(|h| &mut **h as &mut dyn hfta::control::human::HumanInput),
            viewer: viewer.as_mut().map(|v| &mut **v as &mut dyn drive::Viewer),
        },
    )
    .with_context(|| format!("driving `{name}` (log so far in {})", log.display()))?;
    let mut m = m;
    m.predicted = plan.as_ref().map(|p| p.chosen.predicted);
    let json = log.with_extension("json");
    write_json(&json, &m)?;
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
        print!("{}", hfta::yard::compare::table(p, &m));
    }
    println!("wrote {} and {}", log.display(), json.display());
    Ok(())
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
    camera: Option<hfta::yard::camera::CameraFeed>,
) -> anyhow::Result<Option<Box<dyn drive::Viewer>>> {
    if !a.view && a.view_record.is_none() {
        return Ok(None);
    }
    let view = hfta::viz::driver_view::DriverView::around(pts, 0.5, 120.0);
    let w = hfta::yard::view::ViewWindow::open(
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
) -> anyhow::Result<Option<Box<dyn drive::Viewer>>> {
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
    let cam = hfta::yard::camera::CameraPose::start(spec, cfg, &frames, Duration::from_secs(5))?;
    match cam.first_pose(Duration::from_secs(5)) {
        Some(p) => eprintln!(
            "camera {spec}: rover found at ({:.3}, {:.3}, {:.1} deg); frames logged to {}",
            p.x,
            p.y,
            p.th.to_degrees(),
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

fn load_metrics(p: &Path) -> anyhow::Result<Metrics> {
    let json = if p.extension().is_some_and(|e| e == "json") {
        p.to_path_buf()
    } else {
        p.with_extension("json")
    };
    let text = std::fs::read_to_string(&json)
        .with_context(|| format!("{}: cannot read the run's metrics", json.display()))?;
    Ok(parse_json(&json, &text)?)
}

/// Table 4/5 layout: absolute metrics per run, then adaptive relative to carrot for each
/// terrain x path both ran.
pub fn report_tables(runs: &[Metrics]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>8} {:>10} {:>10} {:>9} {:>8}",
        "controller,terrain,path", "v_avg", "delta_avg", "sigma_avg", "time s", "reached"
    );
    for m in runs {
        let _ = writeln!(
            s,
            "{:<28} {:>8.3} {:>10.4} {:>10.4} {:>9.1} {:>8}",
            format!("{:?},{},{}", m.controller, m.terrain, m.path),
            m.v_avg,
            m.delta_avg,
            m.sigma_avg,
            m.time_s,
            m.reached
        );
    }
    let has_pair = runs.iter().any(|a| {
        a.controller == ControllerKind::Adaptive
            && runs.iter().any(|c| {
                c.controller == ControllerKind::Carrot && c.terrain == a.terrain && c.path == a.path
            })
    });
    if has_pair {
        let _ = writeln!(
            s,
            "\nadaptive vs carrot (relative change; + speed and - error, - slip are better):"
        );
        let _ = writeln!(
            s,
            "{:<22} {:>10} {:>11} {:>11}",
            "terrain,path", "v_avg", "delta_avg", "sigma_avg"
        );
    }
    for a in runs
        .iter()
        .filter(|m| m.controller == ControllerKind::Adaptive)
    {
        if let Some(c) = runs.iter().find(|m| {
            m.controller == ControllerKind::Carrot && m.terrain == a.terrain && m.path == a.path
        }) {
            let rel = |x: f64, y: f64| 100.0 * (x - y) / y.abs().max(1e-9);
            let _ = writeln!(
                s,
                "{:<22} {:>9.1}% {:>10.1}% {:>10.1}%",
                format!("{},{}", a.terrain, a.path),
                rel(a.v_avg, c.v_avg),
                rel(a.delta_avg, c.delta_avg),
                rel(a.sigma_avg, c.sigma_avg)
            );
        }
    }
    let neural: Vec<&Metrics> = runs
        .iter()
        .filter(|m| m.controller == ControllerKind::Neural)
        .collect();
    if !neural.is_empty() {
        let _ = writeln!(
            s,
            "\nneural networks vs their training sets (thesis Tables 6-8: absolute, then relative to the set's mean):"
        );
        let _ = writeln!(
            s,
            "{:<28} {:<22} {:<7} {:>20} {:>24} {:>22}",
            "training set (runs)",
            "neural run",
            "path",
            "v_avg m/s",
            "delta_avg m",
            "sigma_avg m/s"
        );
        for n in neural {
            let set: Vec<&Metrics> = runs
                .iter()
                .filter(|m| {
                    m.controller != ControllerKind::Neural
                        && n.trained_on
                            .contains(&format!("{:?},{},{}", m.controller, m.terrain, m.path))
                })
                .collect();
            if set.is_empty() {
                continue;
            }
            let mean =
                |f: fn(&Metrics) -> f64| set.iter().map(|m| f(m)).sum::<f64>() / set.len() as f64;
            let rel = |x: f64, y: f64| 100.0 * (x - y) / y.abs().max(1e-9);
            let seen = set.iter().any(|m| m.path == n.path);
            let cell =
                |d: f64, x: f64, prec: usize| format!("{d:.prec$}->{x:.prec$} {:+.0}%", rel(x, d));
            let _ = writeln!(
                s,
                "{:<28} {:<22} {:<7} {:>20} {:>24} {:>22}",
                format!("{} ({})", n.trained_on.join("+"), set.len()),
                format!("N,{},{}", n.terrain, n.path),
                if seen { "same" } else { "unseen" },
                cell(mean(|m| m.v_avg), n.v_avg, 3),
                cell(mean(|m| m.delta_avg), n.delta_avg, 4),
                cell(mean(|m| m.sigma_avg), n.sigma_avg, 4),
            );
        }
    }
    s
}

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
    #[arg(long, default_value_t = 200)]
    epochs: usize,
    /// Seed (weights, shuffles, Monte Carlo copies).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output 1.0 is this wheel speed, m/s (the P3-AT's top speed).
    #[arg(long, default_value_t = 0.7)]
    top_speed_mps: f32,
    /// Error curves of both sets (thesis Figure 13).
    #[arg(long, default_value = "net-error.png")]
    png: PathBuf,
    /// SNNS d_max: output errors below it are not propagated (thesis: 0.1).
    #[arg(long, default_value_t = 0.1)]
    d_max: f32,
    /// Monte Carlo variation of the copies' uL(t-1), uR(t-1) inputs, fraction of top speed
    /// (not in the thesis; 0.15 keeps the closed loop off the previous command, see
    /// `control::neural::train`).
    #[arg(long, default_value_t = 0.15)]
    augment_cmd_frac: f32,
}

pub fn train(a: TrainArgs) -> anyhow::Result<()> {
    use hfta::control::neural::{self, TrainParams};
    let mut samples = Vec::new();
    let mut names = Vec::new();
    for p in &a.logs {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
        let s =
            neural::samples_from_log(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
        samples.extend(s);
        if let Ok(m) = load_metrics(p) {
            names.push(format!("{:?},{},{}", m.controller, m.terrain, m.path));
        }
    }
    anyhow::ensure!(
        samples.len() >= 20,
        "only {} samples in the logs; drive more first",
        samples.len()
    );
    anyhow::ensure!(
        (0.0..1.0).contains(&a.d_max),
        "--d-max: expected 0..1, got {}",
        a.d_max
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&a.augment_cmd_frac),
        "--augment-cmd-frac: expected 0..1, got {}",
        a.augment_cmd_frac
    );
    let tp = TrainParams {
        epochs: a.epochs,
        seed: a.seed,
        d_max: a.d_max,
        augment_cmd_frac: a.augment_cmd_frac,
        ..Default::default()
    };
    let (mut net, curve) = neural::train(&samples, a.top_speed_mps, &tp);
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
    let tr: Vec<(f32, f32)> = curve.iter().map(|e| (e.epoch as f32, e.train)).collect();
    let te: Vec<(f32, f32)> = curve.iter().map(|e| (e.epoch as f32, e.test)).collect();
    let axes = hfta::viz::plot::line_plot(
        &a.png,
        &[
            hfta::viz::plot::Series {
                xy: &tr,
                color: [30, 90, 200],
            },
            hfta::viz::plot::Series {
                xy: &te,
                color: [200, 40, 40],
            },
        ],
        800,
        360,
    )
    .map_err(anyhow::Error::msg)?;
    println!(
        "wrote {} and {} (blue train, red test; RMS {:.3}..{:.3})",
        a.out.display(),
        a.png.display(),
        axes.y.0,
        axes.y.1
    );
    Ok(())
}

pub fn report(a: ReportArgs) -> anyhow::Result<()> {
    let mut runs = Vec::new();
    let mut tracks = Vec::new();
    for p in &a.logs {
        let m = load_metrics(p)?;
        let csv = if p.extension().is_some_and(|e| e == "csv") {
            p.clone()
        } else {
            p.with_extension("csv")
        };
        let track: Vec<[f32; 2]> = std::fs::read_to_string(&csv)
            .map(|t| {
                t.lines()
                    .skip(1)
                    .filter_map(|l| {
                        let mut it = l.split(',').skip(1);
                        Some([it.next()?.parse().ok()?, it.next()?.parse().ok()?])
                    })
                    .collect()
            })
            .unwrap_or_default();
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
    print!("{}", report_tables(&runs));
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

/// Arguments of `hfta view`.
#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// A drive log (CSV); its metrics JSON beside it gives the path.
    log: PathBuf,
    /// Show the run up to this time, s (default: the end).
    #[arg(long)]
    at_s: Option<f64>,
    /// Write the world-frame view at that time as PNG (no window needed).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Replay in a window up to that time (feature `vision`), then keep it up this long, s.
    #[arg(long)]
    hold_s: Option<f64>,
    /// Record the replay to a video file (.avi, MJPG; feature `vision`).
    #[arg(long)]
    record: Option<PathBuf>,
}

/// One logged cycle, as the view needs it.
pub struct LoggedCycle {
    /// Run time, s.
    pub t_s: f64,
    /// Pose.
    pub pose: [f64; 3],
    /// Slip vector of the window, m.
    pub slip_m: [f64; 2],
    /// Carrot radius, m.
    pub carrot_r_m: f64,
    /// Controller name (shown by the window replay).
    #[cfg_attr(not(feature = "vision"), allow(dead_code))]
    pub controller: String,
}

/// Read the cycles of a drive log.
pub fn read_cycles(p: &Path) -> anyhow::Result<Vec<LoggedCycle>> {
    let text =
        std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .with_context(|| format!("{}: not a drive log (no `{n}` column)", p.display()))
    };
    let idx = [
        col("t_s")?,
        col("x_m")?,
        col("y_m")?,
        col("th_rad")?,
        col("slip_x_m")?,
        col("slip_y_m")?,
        col("carrot_r_m")?,
    ];
    let ctl = col("controller")?;
    let mut out = Vec::new();
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let v: Vec<f64> = idx
            .iter()
            .map(|&i| f.get(i).and_then(|s| s.parse().ok()))
            .collect::<Option<_>>()
            .with_context(|| {
                format!(
                    "{}: line {}: expected numbers in the log's columns",
                    p.display(),
                    n + 2
                )
            })?;
        out.push(LoggedCycle {
            t_s: v[0],
            pose: [v[1], v[2], v[3]],
            slip_m: [v[4], v[5]],
            carrot_r_m: v[6],
            controller: f.get(ctl).unwrap_or(&"").to_string(),
        });
    }
    anyhow::ensure!(!out.is_empty(), "{}: no cycles in the log", p.display());
    Ok(out)
}

pub fn view(a: ViewArgs) -> anyhow::Result<()> {
    use hfta::viz::driver_view::{DriverView, ViewState};
    anyhow::ensure!(
        a.png.is_some() || a.hold_s.is_some() || a.record.is_some(),
        "nothing to do: give --png FILE, --hold-s S (a window) or --record FILE"
    );
    let m = load_metrics(&a.log)?;
    let cycles = read_cycles(&a.log)?;
    let end = a.at_s.unwrap_or(f64::INFINITY);
    let upto: Vec<&LoggedCycle> = cycles.iter().take_while(|c| c.t_s <= end).collect();
    anyhow::ensure!(
        !upto.is_empty(),
        "--at-s {end}: the log starts at {:.2} s",
        cycles[0].t_s
    );
    let view = DriverView::around(&m.path_points, 0.5, 120.0);
    // Breadcrumbs every slip-dt, as the live view drops them; frame k shows those up to its time.
    let mut crumbs = Crumbs::default();
    let mut last_t = f64::NEG_INFINITY;
    for c in &upto {
        if c.t_s - last_t >= DriveConfig::default().slip_dt_s {
            crumbs.t_s.push(c.t_s);
            crumbs.points.push([c.pose[0], c.pose[1]]);
            last_t = c.t_s;
        }
    }
    let last = upto[upto.len() - 1];
    if let Some(png) = &a.png {
        let pm = view.draw(&ViewState {
            path: &m.path_points,
            pose: Some(last.pose),
            carrot_r_m: last.carrot_r_m,
            slip_m: last.slip_m,
            breadcrumbs: crumbs.until(last.t_s),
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
        replay_window(&a, &m, &upto, view, &crumbs)?;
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
    upto: &[&LoggedCycle],
    view: hfta::viz::driver_view::DriverView,
    crumbs: &Crumbs,
) -> anyhow::Result<()> {
    use hfta::viz::driver_view::ViewState;
    let show = a.hold_s.is_some();
    let mut w = hfta::yard::view::ViewWindow::open(view, None, a.record.as_deref(), 9.0, show)?;
    for (k, c) in upto.iter().enumerate() {
        let dt = if k > 0 { c.t_s - upto[k - 1].t_s } else { 0.0 };
        let controller = <ControllerKind as clap::ValueEnum>::from_str(&c.controller, true)
            .unwrap_or(ControllerKind::Carrot);
        let frame = drive::ViewFrame {
            state: ViewState {
                path: &m.path_points,
                pose: Some(c.pose),
                carrot_r_m: c.carrot_r_m,
                slip_m: c.slip_m,
                breadcrumbs: crumbs.until(c.t_s),
            },
            t_s: c.t_s,
            rate_hz: if dt > 0.0 { 1.0 / dt } else { 0.0 },
            controller,
            enabled: true,
        };
        w.show_frame(&frame)?;
    }
    if let Some(h) = a.hold_s {
        println!(
            "showing the driver's view at t = {:.2} s for {h} s",
            upto[upto.len() - 1].t_s
        );
        flush();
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
    _upto: &[&LoggedCycle],
    _view: hfta::viz::driver_view::DriverView,
    _crumbs: &Crumbs,
) -> anyhow::Result<()> {
    anyhow::bail!(
        "--hold-s and --record use an OpenCV window, built with the `vision` feature (--png works without it)"
    )
}
