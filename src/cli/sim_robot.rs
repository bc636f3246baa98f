//! `hfta sim-robot`: the simulated Pioneer 3-AT on TCP or a pty, optionally with the
//! synthetic overhead camera.

use std::net::TcpListener;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;

use hfta::plan_file::PlanFile;
use hfta::rollout::Rover;
use hfta::yard::sim::physics_thread;
use hfta::yard::sim::pioneer::{SimConfig, SimRobot, say};
use hfta::yard::sim::server::SessionEnd;

/// Arguments of `hfta sim-robot`.
#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// Yard terrain (default mars-yard; with `--truth`, the one its file names).
    #[arg(long)]
    terrain: Option<String>,
    /// Cut a DEM terrain to `X0,Y0,X1,Y1` in its own coordinates (as every command's
    /// `--window`).
    #[arg(long, value_parser = super::points::window, allow_hyphen_values = true)]
    window: Option<[f64; 4]>,
    /// Replace every cell's soil (e.g. wood-board for the thesis's wood runs).
    #[arg(long)]
    soil: Option<String>,
    /// Drive a truth world, a world that differs from the map (see `terrains/truth/`): the
    /// file names the map and what differs.
    #[arg(long, conflicts_with_all = ["soil", "window"])]
    truth: Option<PathBuf>,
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
    start: Option<super::points::PoseArg>,
    /// Command latency, ms (the thesis measured 130-230 ms end to end).
    #[arg(long, value_parser = super::numbers::millis(10_000), default_value_t = 100)]
    command_delay_ms: u64,
    /// Sensing latency, ms.
    #[arg(long, value_parser = super::numbers::millis(10_000), default_value_t = 130)]
    sensing_delay_ms: u64,
    /// Robot watchdog, ms.
    #[arg(long, value_parser = super::numbers::millis(600_000), default_value_t = 2000)]
    watchdog_ms: u64,
    /// Inject garbage bytes and a bad-checksum packet this often, ms (0: never).
    #[arg(long, value_parser = super::numbers::millis(3_600_000), default_value_t = 0)]
    garbage_every_ms: u64,
    /// Serve the synthetic overhead camera's frames on this TCP address (port 0 picks one);
    /// `hfta drive --pose camera:tcp:ADDR` reads them.
    #[arg(long)]
    camera: Option<String>,
    /// Camera frame size, WxH (the thesis: 320x240, sometimes 640x480).
    #[arg(long, default_value = "640x480")]
    camera_size: String,
    /// Camera rate, Hz (8-30).
    #[arg(long, value_parser = super::numbers::within::<f64>(8.0, 30.0), default_value_t = 15.0)]
    camera_hz: f64,
    /// Probability that a frame is corrupted (lost rows, torn, garbage).
    #[arg(long, value_parser = super::numbers::within::<f64>(0.0, 1.0), default_value_t = 0.03)]
    camera_corrupt: f64,
    /// Sensor noise, grey levels (standard deviation).
    #[arg(long, value_parser = super::numbers::within::<f64>(0.0, 50.0), default_value_t = 3.0)]
    camera_noise: f64,
    /// Camera tilt from straight down, deg (the yard images as a trapezoid).
    #[arg(long, value_parser = super::numbers::within::<f64>(0.0, 30.0), default_value_t = 6.0)]
    camera_tilt_deg: f64,
    /// Barrel distortion k1 of the lens (0: none).
    #[arg(long, value_parser = super::numbers::within::<f64>(-0.5, 0.5), default_value_t = -0.03, allow_hyphen_values = true)]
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
fn start_camera(
    a: &SimArgs,
    t: &hfta::terrain::Terrain,
    robot: Arc<SimRobot>,
) -> anyhow::Result<()> {
    use hfta::vision::camera_model::CameraModel;
    use hfta::vision::camera_server::{self, Recorder};
    use hfta::vision::config::DotLayout;
    use hfta::vision::render::{Effects, YardScene};
    use hfta::vision::stream::FrameServer;
    let Some(addr) = &a.camera else { return Ok(()) };
    let (w, h) = parse_size(&a.camera_size, "--camera-size")?;
    let ext = t.height.extent_w();
    let yard = [(ext[2] - ext[0]) as f64, (ext[3] - ext[1]) as f64];
    let cam = CameraModel::overhead(w, h, yard, a.camera_tilt_deg, a.camera_k1);
    let fx = Effects {
        noise_sigma: a.camera_noise,
        corrupt_prob: a.camera_corrupt,
        ..Default::default()
    };
    let scene = YardScene::new(t, cam, DotLayout::default(), fx, a.camera_seed);
    if let Some(p) = &a.camera_pairs_out {
        let pairs = scene.calibration_pairs(yard, 9, 5);
        hfta::vision::pairs::write_pairs(p, &pairs)?;
        say(&format!(
            "wrote {} calibration pairs to {}",
            pairs.len(),
            p.display()
        ));
    }
    let server =
        FrameServer::bind(addr).with_context(|| format!("--camera {addr}: cannot bind"))?;
    say(&format!(
        "camera on {} ({w}x{h} at {} Hz)",
        server.addr, a.camera_hz
    ));
    let recorder = match &a.camera_record {
        Some(dir) => Some(
            Recorder::create(dir)
                .with_context(|| format!("--camera-record {}: cannot create", dir.display()))?,
        ),
        None => None,
    };
    camera_server::spawn(scene, server, a.camera_hz, recorder, move || robot.truth());
    Ok(())
}

/// The terrain the robot drives: the map as asked, or the truth world built on the map its
/// file names (a `--terrain` beside it must be that map); and what the banner says of it.
fn world(a: &SimArgs) -> anyhow::Result<(hfta::terrain::Terrain, Option<String>)> {
    let w = super::common::Worlds::open(
        a.terrain.as_deref(),
        Some("mars-yard"),
        a.window,
        a.truth.as_deref(),
        a.soil.as_deref(),
        None,
    )?;
    Ok(match w.truth {
        None => (w.map, None),
        Some((f, world)) => (
            world,
            Some(format!("truth world {}: {}", f.path.display(), f.says)),
        ),
    })
}

pub fn run(a: SimArgs) -> anyhow::Result<()> {
    let (t, truth) = world(&a)?;
    let plan = a.at_plan.as_deref().map(PlanFile::read).transpose()?;
    let face = hfta::path::start_pose;
    let start = match (&a.start, &a.at_path) {
        (Some(s), _) => [s.0.x_m as f32, s.0.y_m as f32, s.0.yaw_rad as f32],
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
    // A physics thread that dies ends the process with its error: no zombie listener.
    let phys = physics_thread::spawn(&robot);
    std::thread::spawn(move || {
        if let Err(e) = phys.join() {
            eprintln!("hfta: error: {e}");
            std::process::exit(1);
        }
    });
    let name = match &truth {
        Some(line) => line.clone(),
        None => t
            .soils
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join("+"),
    };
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
        say(&format!("pty: {path}"));
        start_camera(&a, &t, robot.clone())?;
        say(&banner);
        let _keep = slave;
        loop {
            match robot.serve(&mut master) {
                // A pty has no connection to drop: nobody opened a session yet, serve again.
                Ok(SessionEnd::NoSession) => {}
                Ok(end) => say(&format!("session ended: {}", end.describe())),
                Err(e) => {
                    eprintln!("sim-robot: link error: {e}");
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    }
    let l = TcpListener::bind(&a.listen)
        .with_context(|| format!("--listen {}: cannot bind", a.listen))?;
    say(&format!("listening on {}", l.local_addr()?));
    start_camera(&a, &t, robot.clone())?;
    say(&banner);
    hfta::yard::sim::server::serve_tcp(&robot, &l, say);
    Ok(())
}
