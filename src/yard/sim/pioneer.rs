//! A simulated Pioneer 3-AT: speaks ARCOS on TCP or a pty, drives the SWS-1 skid-steer model
//! over a yard terrain in real time, sends SIPs at 10 Hz with the odometry the robot's own
//! encoders would give, answers SIM_STAT with the true pose and the wheel energy its plant has
//! spent (eq. 3, the same sum as the rollouts'), delays commands and sensing as
//! the thesis's system did (130-230 ms, 5.2), and stops by its own watchdog when commands stop
//! for 2 s.

use std::collections::VecDeque;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytemuck::Zeroable;

use crate::pose::Pose2;
use crate::rollout::kernel::types::{State, status};
use crate::rollout::{BatchSpec, Plant, Rover};
use crate::terrain::Terrain;
use crate::yard::arcos::protocol::Sip;
use crate::yard::sim::motion::Motion;

/// Settings of the simulated robot.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Start pose: x, y (m), heading (rad).
    pub start: [f32; 3],
    /// Delay from a command's arrival to the motors, ms.
    pub command_delay_ms: u64,
    /// Age of the state a SIP reports, ms.
    pub sensing_delay_ms: u64,
    /// SIP period, ms (ARCOS: 100).
    pub sip_period_ms: u64,
    /// Watchdog: stop after this long without a command, ms (ARCOS: 2000).
    pub watchdog_ms: u64,
    /// Insert a burst of random bytes into the stream this often, ms (0: never).
    pub garbage_every_ms: u64,
    /// Close a connection that has sent no valid packet for this long, ms (AMRISim: 60 s).
    pub idle_timeout_ms: u64,
    /// Drop a client that has opened no session (SYNC0, SYNC1, SYNC2, then OPEN) this long
    /// after it connected, ms: hfta's and ARIA's clients open within a second, and retry the
    /// handshake for about five when replies go missing.
    pub handshake_timeout_ms: u64,
    /// Physics step, s.
    pub dt: f32,
    /// The robot (skid-steered; a Pioneer 3-AT unless told otherwise).
    pub rover: Rover,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            start: [0.5, 1.5, 0.0],
            command_delay_ms: 100,
            sensing_delay_ms: 130,
            sip_period_ms: 100,
            watchdog_ms: 2000,
            garbage_every_ms: 0,
            idle_timeout_ms: 60_000,
            handshake_timeout_ms: 5_000,
            dt: 0.02,
            rover: Rover::p3at(),
        }
    }
}

/// The pose of a plant state.
fn true_pose(s: &State) -> Pose2 {
    Pose2 {
        x_m: s.x as f64,
        y_m: s.y as f64,
        yaw_rad: s.yaw as f64,
    }
}

struct Robot {
    state: State,
    /// Motion commands and when they take effect (after the command delay).
    pending: VecDeque<(Instant, Motion)>,
    /// The motion in force.
    motion: Motion,
    last_command: Instant,
    watchdog_fired: bool,
    enabled: bool,
    /// Encoder odometry.
    odom: Pose2,
    /// (time, SIP, true pose, wheel energy) history for the sensing delay.
    history: VecDeque<(Instant, Sip, Pose2, f64)>,
    /// Wheel energy spent by the plant (eq. 3), J.
    energy_j: f64,
    /// The energy when the current client opened the connection, J.
    energy_at_open_j: f64,
    /// Last VEL (m/s) and RVEL (rad/s).
    vel_rvel: (f64, f64),
}

/// The simulated robot, shared between the physics thread and the connection.
pub struct SimRobot {
    robot: Mutex<Robot>,
    plant: Plant,
    cfg: SimConfig,
    track_m: f64,
    stop: AtomicBool,
}

impl SimRobot {
    /// A robot on `terrain` (p3at), at rest at the configured start.
    pub fn new(
        terrain: &Terrain,
        cfg: SimConfig,
    ) -> Result<Arc<Self>, crate::rollout::RolloutError> {
        let rover = cfg.rover.clone();
        if rover.steering != crate::rollout::Steering::Skid {
            return Err(crate::rollout::RolloutError::Setting {
                field: "rover",
                expected: format!(
                    "a skid-steered rover for the simulated Pioneer, got {} ({:?})",
                    rover.name, rover.steering
                ),
            });
        }
        let track_m = rover.wheels_b.iter().map(|w| w[1]).fold(0.0f32, f32::max) as f64 * 2.0;
        let [x, y, th] = cfg.start;
        let plant = Plant::new(
            terrain,
            &rover,
            &BatchSpec {
                dt: cfg.dt,
                ..Default::default()
            },
        )?;
        let state = State {
            x,
            y,
            yaw: th,
            ..State::zeroed()
        };
        let now = Instant::now();
        Ok(Arc::new(Self {
            robot: Mutex::new(Robot {
                state,
                pending: VecDeque::new(),
                motion: Motion::Wheels(0.0, 0.0),
                last_command: now,
                watchdog_fired: false,
                enabled: false,
                odom: Pose2::default(),
                history: VecDeque::new(),
                energy_j: 0.0,
                energy_at_open_j: 0.0,
                vel_rvel: (0.0, 0.0),
            }),
            plant,
            cfg,
            track_m,
            stop: AtomicBool::new(false),
        }))
    }

    /// True pose.
    pub fn truth(&self) -> Pose2 {
        true_pose(&self.robot.lock().expect("robot lock").state)
    }

    /// Stop the physics thread.
    pub fn shutdown(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Run the physics in real time until [`Self::shutdown`].
    pub fn run_physics(self: &Arc<Self>) {
        let dt = Duration::from_secs_f32(self.cfg.dt);
        let mut next = Instant::now();
        while !self.stop.load(Ordering::SeqCst) {
            next += dt;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
            let mut r = self.robot.lock().expect("robot lock");
            let now = Instant::now();
            while r.pending.front().is_some_and(|(t, _)| *t <= now) {
                let (_, m) = r.pending.pop_front().expect("a due command");
                r.motion = m.started(r.odom);
            }
            if now.duration_since(r.last_command) > Duration::from_millis(self.cfg.watchdog_ms)
                && !r.watchdog_fired
            {
                r.watchdog_fired = true;
                r.motion = Motion::Wheels(0.0, 0.0);
                r.pending.clear();
                if r.enabled {
                    say(&format!(
                        "watchdog: no command for {} ms, robot stopped",
                        self.cfg.watchdog_ms
                    ));
                }
            }
            let (l, rr) = if r.enabled {
                let (m, sides) = r.motion.sides(r.odom, &self.cfg.rover, self.track_m);
                r.motion = m;
                sides
            } else {
                (0.0, 0.0)
            };
            let mut s = r.state;
            if s.status == status::RUNNING {
                if let Some(ph) = self.plant.step_sides(0, &mut s, l, rr) {
                    r.energy_j += ph.power_w as f64 * self.cfg.dt as f64;
                }
            } else {
                // Against an obstacle or tipped: the wheels turn, the body does not move.
                s.v = 0.0;
                s.omega = 0.0;
            }
            // Encoder odometry from the wheel rim speeds (what ARCOS integrates).
            let (ul, ur) = (s.u[0] as f64, s.u[2] as f64);
            let v = 0.5 * (ul + ur);
            let w = (ur - ul) / self.track_m;
            let th = r.odom.yaw_rad;
            r.odom.x_m += v * th.cos() * self.cfg.dt as f64;
            r.odom.y_m += v * th.sin() * self.cfg.dt as f64;
            r.odom.yaw_rad = th + w * self.cfg.dt as f64;
            r.state = s;
            let sip = Sip {
                moving: v.abs() > 1e-3,
                x_raw: ((r.odom.x_m * 1000.0).round() as i64 & 0x7FFF) as u16,
                y_raw: ((r.odom.y_m * 1000.0).round() as i64 & 0x7FFF) as u16,
                th_rad: crate::pose::wrap_angle(r.odom.yaw_rad),
                left_mps: ul,
                right_mps: ur,
                battery_v: 13.0,
                stall: if s.status == status::RUNNING {
                    0
                } else {
                    0x0101
                },
                flags: r.enabled as u16,
            };
            let truth = true_pose(&s);
            let energy = r.energy_j;
            r.history.push_back((now, sip, truth, energy));
            while r.history.len() > 2
                && now.duration_since(r.history[1].0)
                    > Duration::from_millis(self.cfg.sensing_delay_ms)
            {
                r.history.pop_front();
            }
        }
    }

    /// The report a client gets now: the SIP, true pose and wheel energy since the session
    /// opened, all of `sensing_delay_ms` ago.
    pub fn sensed(&self) -> Option<(Sip, Pose2, f64)> {
        let r = self.robot.lock().expect("robot lock");
        r.history
            .front()
            .map(|(_, s, t, e)| (*s, *t, (e - r.energy_at_open_j).max(0.0)))
    }

    /// A new session: the energy it will be told counts from now, odometry starts at zero
    /// (as on a robot whose client connects afresh), nothing of the last session is pending,
    /// and the reports restart from the present state.
    pub(super) fn opened(&self) {
        let mut r = self.robot.lock().expect("robot lock");
        r.energy_at_open_j = r.energy_j;
        r.odom = Pose2::default();
        r.pending.clear();
        r.motion = Motion::Wheels(0.0, 0.0);
        r.vel_rvel = (0.0, 0.0);
        r.history.clear();
    }

    /// The body is at rest (translation under 1 mm/s, rotation under 0.1 deg/s).
    pub(super) fn at_rest(&self) -> bool {
        let r = self.robot.lock().expect("robot lock");
        r.state.v.abs() < 1e-3 && r.state.omega.abs() < 0.1f32.to_radians()
    }

    /// Set VEL (m/s) or RVEL (rad/s) and command the side wheel speeds they make.
    pub(super) fn vel_rvel(&self, v_mps: Option<f64>, w_rps: Option<f64>) {
        let (v, w) = {
            let mut r = self.robot.lock().expect("robot lock");
            if let Some(v) = v_mps {
                r.vel_rvel.0 = v;
            }
            if let Some(w) = w_rps {
                r.vel_rvel.1 = w;
            }
            r.vel_rvel
        };
        let half = self.track_m / 2.0;
        self.command((v - w * half) as f32, (v + w * half) as f32);
    }

    /// ESTOP: stop at once, dropping what is pending (no command delay).
    pub(super) fn estop(&self) {
        let mut r = self.robot.lock().expect("robot lock");
        r.pending.clear();
        r.motion = Motion::Wheels(0.0, 0.0);
        r.vel_rvel = (0.0, 0.0);
        r.last_command = Instant::now();
    }

    /// SETO: odometry back to zero.
    pub(super) fn reset_odometry(&self) {
        self.robot.lock().expect("robot lock").odom = Pose2::default();
    }

    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Whether [`Self::shutdown`] was called.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// Wheel speeds (left, right), m/s: they take effect after the command delay.
    pub fn command(&self, left: f32, right: f32) {
        self.motion(Motion::Wheels(left, right));
    }

    /// A motion command: it takes effect after the command delay.
    pub(super) fn motion(&self, m: Motion) {
        let mut r = self.robot.lock().expect("robot lock");
        let at = Instant::now() + Duration::from_millis(self.cfg.command_delay_ms);
        r.pending.push_back((at, m));
        r.last_command = Instant::now();
        r.watchdog_fired = false;
    }

    pub(super) fn touch(&self) {
        let mut r = self.robot.lock().expect("robot lock");
        r.last_command = Instant::now();
        r.watchdog_fired = false;
    }

    pub(super) fn set_enabled(&self, on: bool) {
        self.robot.lock().expect("robot lock").enabled = on;
    }

    /// A session opens (what OPEN and ENABLE 1 do over ARCOS): the energy counts from now and
    /// the motors are enabled.
    pub fn open_session(&self) {
        self.touch();
        self.opened();
        self.set_enabled(true);
    }

    /// A session closes (what CLOSE does): the robot is told to stop and the motors are
    /// disabled.
    pub fn close_session(&self) {
        self.command(0.0, 0.0);
        self.set_enabled(false);
    }
}

/// Print a line on standard output for whoever watches the simulator, flushed; a closed
/// output (`hfta sim-robot | head -1`) is ignored, never a panic.
pub fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}").and_then(|_| out.flush());
}
