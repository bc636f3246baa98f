//! The yard control loop (thesis 4.1-4.2, 5.2-5.3): at the camera rate, read the pose, measure
//! the path error and its direction and the slip vector over the slip-dt window (eq. 4), let the
//! controller pick wheel speeds, command the robot and log the cycle.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::YardError;
use super::log::{LOG_HEADER, LogRow};
use super::pose_source::PoseSource;
use super::robot::Robot;
use super::slip::{SlipWindow, no_fix_share};
use super::tracker::PathTracker;
use crate::control::follower::{self, FollowerConfig, Gains};
use crate::pose::{Pose2, wrap_angle};
use crate::rollout::Rover;

/// Which controller drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum ControllerKind {
    /// Fixed-radius carrot following (eq. 5).
    Carrot,
    /// Adaptive carrot following, radius alpha |v| (eq. 6).
    Adaptive,
    /// The slip-control neural network (thesis 4.4), trained by `hfta train`.
    Neural,
    /// A person with a gamepad or the keyboard, watching the driver's view (thesis 5.2.3.1).
    Human,
}

/// What a view of the run shows each cycle (the driver's view, thesis Figure 7).
#[derive(Clone, Copy, Debug)]
pub struct ViewFrame<'a> {
    /// The world-frame picture's content.
    pub state: crate::viz::driver_view::ViewState<'a>,
    /// Run time, s.
    pub t_s: f64,
    /// Control-loop update rate, Hz.
    pub rate_hz: f64,
    /// Controller.
    pub controller: ControllerKind,
    /// Driving enabled (the human's trigger; always true for the autonomous controllers).
    pub enabled: bool,
}

/// Something that shows the run as it goes (a window) and may hand back the keys pressed in it.
pub trait Viewer {
    /// Show one cycle; returns the teleoperation keys pressed since the last call.
    fn show(&mut self, frame: &ViewFrame) -> Vec<crate::control::human::Key>;
}

/// The optional parts of a run: the network, the human's input device and a view.
#[derive(Default)]
pub struct Extras<'a> {
    /// The network for [`ControllerKind::Neural`].
    pub net: Option<&'a crate::control::neural::Net>,
    /// The input device for [`ControllerKind::Human`].
    pub human: Option<&'a mut dyn crate::control::human::HumanInput>,
    /// A view to update every cycle.
    pub viewer: Option<&'a mut dyn Viewer>,
}

/// Loop and controller settings: the rover's follower (the one its rollouts ran), its wheel
/// geometry and limits, and the slip window.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveConfig {
    /// Controller.
    pub controller: ControllerKind,
    /// The follower: carrot laws, speed schedule, goal tolerance and the loop rate.
    pub follower: FollowerConfig,
    /// Slip window, s (thesis: about 0.5 s).
    pub slip_dt_s: f64,
    /// Half the distance between the left and right wheels, m.
    pub half_track_m: f32,
    /// Wheel speed limit, m/s.
    pub max_wheel_mps: f32,
    /// Yaw-rate command limit, rad/s.
    pub max_yaw_rate_rps: f32,
}

impl DriveConfig {
    /// The settings of `rover` driven by `controller`.
    pub fn for_rover(rover: &Rover, controller: ControllerKind) -> Self {
        Self {
            controller,
            follower: rover.follower.clone(),
            slip_dt_s: 0.5,
            half_track_m: rover.half_track_m(),
            max_wheel_mps: rover.max_speed_mps,
            max_yaw_rate_rps: rover.max_yaw_rate_dps.to_radians(),
        }
    }

    /// Loop rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.follower.rate_hz as f64
    }

    /// The follower's constants for a path resampled at the follower's spacing.
    pub fn gains(&self) -> Gains {
        Gains::new(
            &self.follower,
            self.controller == ControllerKind::Adaptive,
            self.max_yaw_rate_rps,
            self.follower.spacing_m(),
        )
    }
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self::for_rover(&Rover::p3at(), ControllerKind::Carrot)
    }
}

/// Per-run metrics (thesis 6.2).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Metrics {
    /// Controller.
    pub controller: ControllerKind,
    /// Terrain label (e.g. sand, wood).
    pub terrain: String,
    /// Path name.
    pub path: String,
    /// Pose2 source.
    pub pose: String,
    /// Path length (eq. 7), m.
    pub length_m: f64,
    /// Run time tau, s.
    pub time_s: f64,
    /// v_avg = length / time, m/s.
    pub v_avg: f64,
    /// Total path error delta (eq. 2), m s.
    pub path_error_ms: f64,
    /// delta_avg = delta / tau, m.
    pub delta_avg: f64,
    /// Total slip: sum of |sigma| over slip windows, m.
    pub total_slip_m: f64,
    /// sigma_avg = total slip / tau, m/s.
    pub sigma_avg: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Whether the last waypoint was reached.
    pub reached: bool,
    /// Checksum errors and skipped bytes seen on the link.
    pub link_errors: u64,
    /// The path driven (yard frame), for reports.
    pub path_points: Vec<[f64; 2]>,
    /// For a neural run: the runs its network was trained on (`controller,terrain,path`).
    #[serde(default)]
    pub trained_on: Vec<String>,
    /// For a camera run: frames, failures and the error against the simulator's truth.
    #[serde(default)]
    pub camera: Option<super::pose_source::CameraStats>,
    /// Wheel energy the robot spent (eq. 3), J, where it reports it (hfta's simulator does).
    #[serde(default)]
    pub energy_j: Option<f64>,
    /// What the plan's rollouts predicted for this path (`drive --plan`).
    #[serde(default)]
    pub predicted: Option<crate::plan_file::Prediction>,
}

impl Metrics {
    /// Read a run's metrics: the JSON itself, or the JSON beside a drive log (`run.csv` ->
    /// `run.json`).
    pub fn read(path: &Path) -> Result<Self, crate::io::InputError> {
        let json = if path.extension().is_some_and(|e| e == "json") {
            path.to_path_buf()
        } else {
            path.with_extension("json")
        };
        let text = crate::io::read_text(&json)?;
        crate::io::parse_json(&json, &text)
    }

    /// Write them as pretty JSON, atomically (a temporary file, then a rename).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        crate::io::write_json_atomic(path, self)
    }
}

/// Why a drive ended early.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    /// The link failed.
    #[error(transparent)]
    Yard(#[from] YardError),
    /// Ctrl-C.
    #[error("interrupted; robot stopped")]
    Interrupted,
    /// Too slow.
    #[error("did not reach the last waypoint within {0:.0} s; robot stopped")]
    Timeout(f64),
    /// The run was asked for something it cannot do.
    #[error("{0}")]
    Setup(String),
    /// Log output failed.
    #[error("{path}: cannot write the log: {source}")]
    Log {
        /// Log path.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
}

/// Command side wheel speeds as the body velocity they make (VEL and RVEL, see
/// [`crate::yard::client::Pioneer::velocity`]).
fn send_wheels(
    robot: &dyn Robot,
    cfg: &DriveConfig,
    left: f64,
    right: f64,
) -> Result<(), YardError> {
    let half = cfg.half_track_m as f64;
    robot.velocity(0.5 * (left + right), (right - left) / (2.0 * half))
}

/// Show one cycle in the view, if there is one, and hand its keys to the human's input device;
/// true when the Quit key (Esc/q) was pressed, which ends any run.
fn show_view(extras: &mut Extras<'_>, frame: &ViewFrame) -> bool {
    let Some(v) = extras.viewer.as_deref_mut() else {
        return false;
    };
    let keys = v.show(frame);
    let quit = keys.contains(&crate::control::human::Key::Quit);
    if let Some(h) = extras.human.as_deref_mut() {
        keys.into_iter().for_each(|k| h.window_key(k));
    }
    quit
}

/// Drive `path` (yard frame, evenly spaced at the follower's spacing, as the rollouts resample
/// a candidate) to its end with the controller of `cfg`. Writes one CSV row per cycle to
/// `log`, stops the robot and flushes the log however the run ends.
#[allow(clippy::too_many_arguments)]
pub fn drive(
    robot: &mut dyn Robot,
    pose_src: &mut dyn PoseSource,
    path: &[[f64; 2]],
    path_name: &str,
    terrain_label: &str,
    cfg: &DriveConfig,
    log_path: &Path,
    interrupted: &AtomicBool,
    mut extras: Extras<'_>,
) -> Result<Metrics, DriveError> {
    use crate::control::human::{self, Reading};
    let net = extras.net;
    if cfg.controller == ControllerKind::Human && extras.human.is_none() {
        return Err(DriveError::Setup(
            "the human controller needs an input device".into(),
        ));
    }
    let log_err = |e| DriveError::Log {
        path: log_path.display().to_string(),
        source: e,
    };
    if path.len() < 2 {
        return Err(DriveError::Setup(
            "the path needs two points or more".into(),
        ));
    }
    let mut log = std::io::BufWriter::new(std::fs::File::create(log_path).map_err(log_err)?);
    writeln!(log, "{LOG_HEADER}").map_err(log_err)?;
    let length: f64 = path
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    let mut tracker = PathTracker::new(cfg.gains(), path);
    let cruise = cfg.follower.cruise_speed_mps as f64;
    let budget = if cfg.controller == ControllerKind::Human {
        3600.0
    } else {
        6.0 * length / cruise + 20.0
    };
    let mut enabled = cfg.controller != ControllerKind::Human;
    let rate_hz = cfg.rate_hz();
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let t0 = Instant::now();
    // The first cycle runs at once (t = 0, as the rollouts' first sensing), then one a period.
    let mut next = t0;
    let mut total_err = 0.0f64;
    let mut cycles = 0u64;
    let mut last: Option<(f64, Pose2)> = None;
    let mut speed = 0.0f64;
    let mut window = SlipWindow::new(cfg.slip_dt_s);
    // The network's uL(t-1), uR(t-1) start at its training runs' speed, as in the thesis's
    // runs, which begin once the rover is commanded forward; from rest it would extrapolate.
    let mut cmd = match (cfg.controller, net) {
        (ControllerKind::Neural, Some(n)) if n.start_speed_mps > 0.0 => {
            (n.start_speed_mps as f64, n.start_speed_mps as f64)
        }
        (ControllerKind::Neural, _) => (cruise, cruise),
        _ => (0.0f64, 0.0f64),
    };
    let mut reached = false;
    let mut misses = 0u32;
    let result = loop {
        if interrupted.load(Ordering::SeqCst) {
            break Err(DriveError::Interrupted);
        }
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        next += period;
        let t = t0.elapsed().as_secs_f64();
        if t > budget {
            break Err(DriveError::Timeout(budget));
        }
        let sip = match robot.fresh_sip() {
            Ok(s) => s,
            Err(e) => break Err(e.into()),
        };
        let pose = match pose_src.pose(robot) {
            Ok(p) => p,
            Err(e) => break Err(e.into()),
        };
        let Some(pose) = pose else {
            // No reliable fix: hold the last command for one cycle, then slow down by half each
            // cycle, and stand still after a second without a fix; never steer on a bad fix.
            misses += 1;
            let f = no_fix_share(misses, rate_hz);
            if let Err(e) = send_wheels(robot, cfg, cmd.0 * f, cmd.1 * f) {
                break Err(e.into());
            }
            // The view still updates (showing "no fix") and its keys still count.
            let frame = ViewFrame {
                state: crate::viz::driver_view::ViewState {
                    path,
                    pose: None,
                    carrot_r_m: follower::radius(tracker.gains(), speed as f32) as f64,
                    slip_m: window.slip_m,
                    breadcrumbs: &window.breadcrumbs,
                },
                t_s: t,
                rate_hz,
                controller: cfg.controller,
                enabled,
            };
            if show_view(&mut extras, &frame) {
                break Ok(());
            }
            continue;
        };
        misses = 0;
        let dt = last.map(|(lt, _)| t - lt).unwrap_or(0.0);
        if let Some((_, lp)) = last {
            if dt > 0.0 {
                let v = ((pose.x_m - lp.x_m).powi(2) + (pose.y_m - lp.y_m).powi(2)).sqrt() / dt;
                speed += (v - speed) * 0.5;
            }
            // Dead reckoning from the measured wheel speeds (eq. 4's p_r).
            window.dead_reckon(0.5 * (sip.left_mps + sip.right_mps), lp.yaw_rad, dt);
        }
        // Slip vector over the slip-dt window (eq. 4): world minus dead-reckoned travel.
        window.observe(t, [pose.x_m, pose.y_m]);
        let slip = window.slip_m;
        // The follower, as the rollouts ran it: carrot (eq. 5) or adaptive carrot (eq. 6)
        // with the measured speed, the speed schedule and the stop rule.
        let tr = tracker.sense(pose, speed);
        let (err, err_dir, phi, r) = (tr.err_m, tr.err_dir_rad, tr.phi_rad, tr.carrot_r_m);
        let (v_cmd, w_cmd) = (tr.v_cmd_mps, tr.w_cmd_rps);
        reached = tr.arrived;
        total_err += err * dt;
        let lim = cfg.max_wheel_mps as f64;
        let slip_mag = (slip[0].powi(2) + slip[1].powi(2)).sqrt();
        // Slip direction relative to the heading (what a controller on the rover can use).
        let slip_yaw = if slip_mag > 0.0 {
            wrap_angle(slip[1].atan2(slip[0]) - pose.yaw_rad)
        } else {
            0.0
        };
        let mut quit = false;
        if let (ControllerKind::Human, Some(h)) = (cfg.controller, extras.human.as_deref_mut()) {
            match h.read(t) {
                Reading::Quit => quit = true,
                Reading::Stick(s) => {
                    enabled = s.enabled;
                    cmd = human::wheel_speeds(&s, lim);
                }
            }
        }
        cmd = match (cfg.controller, net) {
            (ControllerKind::Human, _) if quit || reached => (0.0, 0.0),
            (ControllerKind::Human, _) => cmd,
            (ControllerKind::Neural, Some(n)) if !reached => {
                let (l, rr) = n.control(&[
                    phi as f32,
                    slip_mag as f32,
                    slip_yaw as f32,
                    cmd.0 as f32,
                    cmd.1 as f32,
                ]);
                ((l as f64).clamp(-lim, lim), (rr as f64).clamp(-lim, lim))
            }
            _ => {
                let (l, rr) = follower::side_speeds(
                    v_cmd as f32,
                    w_cmd as f32,
                    cfg.half_track_m,
                    cfg.max_wheel_mps,
                );
                (l as f64, rr as f64)
            }
        };
        if let Err(e) = send_wheels(robot, cfg, cmd.0, cmd.1) {
            break Err(e.into());
        }
        let row = LogRow {
            t_s: t,
            pose: [pose.x_m, pose.y_m, pose.yaw_rad],
            v_cmd_mps: v_cmd,
            w_cmd_rps: w_cmd,
            cmd_mps: [cmd.0, cmd.1],
            wheels_mps: [sip.left_mps, sip.right_mps],
            slip_m: slip,
            slip_mag_m: slip_mag,
            slip_yaw_rad: slip_yaw,
            path_err_m: err,
            path_err_dir_rad: err_dir,
            phi_err_rad: phi,
            carrot_r_m: r,
            controller: format!("{:?}", cfg.controller),
        }
        .to_csv();
        if let Err(e) = writeln!(log, "{row}") {
            break Err(log_err(e));
        }
        cycles += 1;
        last = Some((t, pose));
        let frame = ViewFrame {
            state: crate::viz::driver_view::ViewState {
                path,
                pose: Some([pose.x_m, pose.y_m, pose.yaw_rad]),
                carrot_r_m: r,
                slip_m: slip,
                breadcrumbs: &window.breadcrumbs,
            },
            t_s: t,
            rate_hz: if dt > 0.0 { 1.0 / dt } else { rate_hz },
            controller: cfg.controller,
            enabled,
        };
        quit |= show_view(&mut extras, &frame);
        if reached || quit {
            break Ok(());
        }
    };
    // A simulator reports the energy its plant spent (a real robot does not answer).
    if result.is_ok() && robot.telemetry().plant_energy_j.is_none() {
        let _ = robot.fresh_truth(Duration::from_millis(200));
    }
    robot.close();
    log.flush().map_err(log_err)?;
    result?;
    let time = last.map(|(t, _)| t).unwrap_or(0.0);
    let tel = robot.telemetry();
    Ok(Metrics {
        controller: cfg.controller,
        terrain: terrain_label.to_string(),
        path: path_name.to_string(),
        pose: pose_src.name().to_string(),
        length_m: length,
        time_s: time,
        v_avg: length / time.max(1e-6),
        path_error_ms: total_err,
        delta_avg: total_err / time.max(1e-6),
        total_slip_m: window.total_m,
        sigma_avg: window.total_m / time.max(1e-6),
        cycles,
        reached,
        link_errors: tel.stats.checksum_errors + tel.stats.skipped_bytes,
        path_points: path.to_vec(),
        trained_on: net.map(|n| n.trained_on.clone()).unwrap_or_default(),
        camera: pose_src.camera_stats(),
        energy_j: tel.plant_energy_j,
        predicted: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_round_trip_through_their_json() {
        let m = Metrics {
            controller: ControllerKind::Adaptive,
            terrain: "sand".into(),
            path: "curvy-cw".into(),
            pose: "sim".into(),
            length_m: 6.0,
            time_s: 27.8,
            v_avg: 6.0 / 27.8,
            path_error_ms: 0.17,
            delta_avg: 0.17 / 27.8,
            total_slip_m: 1.35,
            sigma_avg: 1.35 / 27.8,
            cycles: 250,
            reached: true,
            link_errors: 2,
            path_points: vec![[0.5, 1.5], [1.0, 1.6]],
            trained_on: vec!["Adaptive,sand,curvy-cw".into()],
            camera: None,
            energy_j: Some(148.2),
            predicted: Some(crate::plan_file::Prediction {
                outcome: crate::rollout::Outcome::Reached,
                time_s: 27.8,
                energy_j: 148.1,
                path_error_ms: 0.15,
                slip_dist_m: 1.35,
                cost: 0.9,
            }),
        };
        let dir = std::env::temp_dir().join(format!("hfta-metrics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("run.csv");
        m.write(&log.with_extension("json")).unwrap();
        // Read back through the log's name, as `hfta report run.csv` does.
        let back = Metrics::read(&log).unwrap();
        assert_eq!(
            serde_json::to_value(&back).unwrap(),
            serde_json::to_value(&m).unwrap()
        );
        std::fs::write(dir.join("bad.json"), "{\"controller\": \"Fast\"}").unwrap();
        let e = Metrics::read(&dir.join("bad.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json") && e.contains("line 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
