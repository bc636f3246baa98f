//! A simulated Pioneer 3-AT: speaks ARCOS on TCP or a pty, drives the SWS-1 skid-steer model
//! over a yard terrain in real time, sends SIPs at 10 Hz with the odometry the robot's own
//! encoders would give, answers SIM_STAT with the true pose and the wheel energy its plant has
//! spent (eq. 3, the same sum as the rollouts'), delays commands and sensing as
//! the thesis's system did (130-230 ms, 5.2), and stops by its own watchdog when commands stop
//! for 2 s.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bytemuck::Zeroable;

use super::protocol::{self, Decoder, Packet, Sip, cmd};
use crate::rollout::kernel::types::{State, status};
use crate::rollout::{BatchSpec, Plant, Rover};
use crate::terrain::Terrain;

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
            dt: 0.02,
            rover: Rover::p3at(),
        }
    }
}

struct Robot {
    state: State,
    /// Wheel targets (left, right) m/s and when they take effect.
    pending: VecDeque<(Instant, f32, f32)>,
    target: (f32, f32),
    last_command: Instant,
    watchdog_fired: bool,
    enabled: bool,
    /// Encoder odometry: x, y (m), heading (rad).
    odom: [f64; 3],
    /// (time, SIP, true pose, wheel energy) history for the sensing delay.
    history: VecDeque<(Instant, Sip, [f64; 3], f64)>,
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
                target: (0.0, 0.0),
                last_command: now,
                watchdog_fired: false,
                enabled: false,
                odom: [0.0; 3],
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

    /// True pose (x, y, heading).
    pub fn truth(&self) -> [f64; 3] {
        let r = self.robot.lock().expect("robot lock");
        [r.state.x as f64, r.state.y as f64, r.state.yaw as f64]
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
            while r.pending.front().is_some_and(|(t, _, _)| *t <= now) {
                let (_, l, rr) = r.pending.pop_front().unwrap();
                r.target = (l, rr);
            }
            if now.duration_since(r.last_command) > Duration::from_millis(self.cfg.watchdog_ms)
                && !r.watchdog_fired
            {
                r.watchdog_fired = true;
                r.target = (0.0, 0.0);
                r.pending.clear();
                println!(
                    "watchdog: no command for {} ms, robot stopped",
                    self.cfg.watchdog_ms
                );
                let _ = std::io::stdout().flush();
            }
            let (l, rr) = if r.enabled { r.target } else { (0.0, 0.0) };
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
            let th = r.odom[2];
            r.odom[0] += v * th.cos() * self.cfg.dt as f64;
            r.odom[1] += v * th.sin() * self.cfg.dt as f64;
            r.odom[2] = th + w * self.cfg.dt as f64;
            r.state = s;
            let sip = Sip {
                moving: v.abs() > 1e-3,
                x_raw: ((r.odom[0] * 1000.0).round() as i64 & 0x7FFF) as u16,
                y_raw: ((r.odom[1] * 1000.0).round() as i64 & 0x7FFF) as u16,
                th_rad: crate::pose::wrap_angle(r.odom[2]),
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
            let truth = [s.x as f64, s.y as f64, s.yaw as f64];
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
    pub fn sensed(&self) -> Option<(Sip, [f64; 3], f64)> {
        let r = self.robot.lock().expect("robot lock");
        r.history
            .front()
            .map(|(_, s, t, e)| (*s, *t, (e - r.energy_at_open_j).max(0.0)))
    }

    /// A new client: the energy it will be told counts from now.
    fn opened(&self) {
        let mut r = self.robot.lock().expect("robot lock");
        r.energy_at_open_j = r.energy_j;
    }

    /// Wheel speeds (left, right), m/s: they take effect after the command delay.
    pub fn command(&self, left: f32, right: f32) {
        let mut r = self.robot.lock().expect("robot lock");
        let at = Instant::now() + Duration::from_millis(self.cfg.command_delay_ms);
        r.pending.push_back((at, left, right));
        r.last_command = Instant::now();
        r.watchdog_fired = false;
    }

    fn touch(&self) {
        let mut r = self.robot.lock().expect("robot lock");
        r.last_command = Instant::now();
        r.watchdog_fired = false;
    }

    fn set_enabled(&self, on: bool) {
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

    /// Serve one client connection until it closes or the link drops.
    pub fn serve<S: Read + Write>(&self, io: &mut S) -> std::io::Result<()> {
        let mut dec = Decoder::default();
        let mut buf = [0u8; 512];
        let mut open = false;
        let mut last_sip = Instant::now();
        let mut last_garbage = Instant::now();
        let mut rng_state = 0x1234_5678u32;
        loop {
            if self.stop.load(Ordering::SeqCst) {
                return Ok(());
            }
            match io.read(&mut buf) {
                Ok(0) => return Ok(()),
                Ok(n) => {
                    for p in dec.push(&buf[..n]) {
                        if !open {
                            match p.id {
                                0..=1 => io.write_all(&Packet::bare(p.id).encode())?,
                                2 => io.write_all(
                                    &protocol::sync2_reply("hfta-sim", "Pioneer", "p3at-sh")
                                        .encode(),
                                )?,
                                _ => {}
                            }
                            if p.id == cmd::OPEN && p.int_arg().is_some() {
                                open = true;
                                self.touch();
                                self.opened();
                            }
                            continue;
                        }
                        self.touch();
                        match p.id {
                            cmd::CLOSE => {
                                self.close_session();
                                return Ok(());
                            }
                            cmd::ENABLE => self.set_enabled(p.int_arg() == Some(1)),
                            cmd::VEL2 => {
                                if let Some((l, r)) = p.vel2_arg() {
                                    self.command((l / 1000.0) as f32, (r / 1000.0) as f32);
                                }
                            }
                            cmd::ESTOP => {
                                self.command(0.0, 0.0);
                            }
                            // VEL (mm/s) and RVEL (deg/s) set the translational and rotational
                            // parts; the robot turns them into side wheel speeds.
                            cmd::VEL | cmd::RVEL => {
                                if let Some(a) = p.int_arg() {
                                    let (v, w) = {
                                        let mut r = self.robot.lock().expect("robot lock");
                                        if p.id == cmd::VEL {
                                            r.vel_rvel.0 = a as f64 / 1000.0;
                                        } else {
                                            r.vel_rvel.1 = (a as f64).to_radians();
                                        }
                                        r.vel_rvel
                                    };
                                    let half = self.track_m / 2.0;
                                    self.command((v - w * half) as f32, (v + w * half) as f32);
                                }
                            }
                            cmd::SETO => {
                                self.robot.lock().expect("robot lock").odom = [0.0; 3];
                            }
                            cmd::SIM_STAT => {
                                if let Some((_, t, e)) = self.sensed() {
                                    let st = protocol::SimStat {
                                        x_m: t[0],
                                        y_m: t[1],
                                        th_rad: t[2],
                                        energy_j: Some(e),
                                    };
                                    io.write_all(&protocol::simstat(&st).encode())?;
                                }
                            }
                            _ => {}
                        }
                    }
                }
                Err(e) if super::is_quiet(&e) => {}
                Err(e) => return Err(e),
            }
            if open && last_sip.elapsed() >= Duration::from_millis(self.cfg.sip_period_ms) {
                last_sip = Instant::now();
                if let Some((sip, _, _)) = self.sensed() {
                    io.write_all(&sip.to_packet().encode())?;
                }
                if self.cfg.garbage_every_ms > 0
                    && last_garbage.elapsed() >= Duration::from_millis(self.cfg.garbage_every_ms)
                {
                    last_garbage = Instant::now();
                    let junk: Vec<u8> = (0..17)
                        .map(|_| {
                            rng_state ^= rng_state << 13;
                            rng_state ^= rng_state >> 17;
                            rng_state ^= rng_state << 5;
                            (rng_state & 0xFF) as u8
                        })
                        .collect();
                    // A burst of noise and a packet with a broken checksum.
                    io.write_all(&junk)?;
                    let mut bad = sip_bad_checksum();
                    bad.extend_from_slice(&[0xFA]);
                    io.write_all(&bad)?;
                }
                io.flush()?;
            }
        }
    }
}

fn sip_bad_checksum() -> Vec<u8> {
    let mut b = Packet::int(cmd::VEL, 100).encode();
    let k = b.len() - 1;
    b[k] ^= 0x55;
    b
}
