//! A Pioneer client: ARCOS handshake, a reader thread that decodes SIPs continuously, wheel
//! velocity commands, and a clean stop (zero velocity, CLOSE) on drop.

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::pose::Pose2;
use crate::yard::arcos::link::{Link, LinkSpec};
use crate::yard::arcos::odometry::SipOdometry;
use crate::yard::arcos::protocol::{self, Decoder, Packet, Sip, cmd};
use crate::yard::error::YardError;
use crate::yard::robot::{Robot, RobotState, SimulatorTruth};

/// How long to wait for each handshake reply.
pub const SYNC_REPLY_TIMEOUT: Duration = Duration::from_millis(1000);
/// Handshake attempts before giving up (ARIA gives up after about ten misses).
pub const SYNC_RETRIES: u32 = 4;
/// The control loop stops the robot when no SIP came for this long.
pub const SIP_TIMEOUT: Duration = Duration::from_millis(1000);

/// What the reader thread has seen.
#[derive(Clone, Debug, Default)]
struct Telemetry {
    /// The newest SIP in the rover's terms.
    state: Option<RobotState>,
    /// Odometry over the SIPs so far.
    odometry: SipOdometry,
    /// Latest SIMSTAT true pose and when it arrived.
    truth: Option<(Instant, Pose2)>,
    /// Wheel energy the simulator's plant has spent (hfta's SIMSTAT extension), J.
    plant_energy_j: Option<f64>,
    /// Decoder counters.
    stats: protocol::DecodeStats,
    /// Packets with a SIP's id too short to be one.
    short_sips: u64,
}

impl Telemetry {
    /// For a "no SIP" error: the SIP-id packets that came but were too short to read.
    fn short_sips_detail(&self) -> String {
        if self.short_sips > 0 {
            format!(
                ", but {} packets with a SIP's id too short to read (a robot of another type?)",
                self.short_sips
            )
        } else {
            String::new()
        }
    }

    /// The newest state with the session's energy and link errors.
    fn state(&self) -> Option<RobotState> {
        self.state.map(|s| RobotState {
            energy_j: self.plant_energy_j,
            link_errors: self.stats.checksum_errors + self.stats.skipped_bytes,
            ..s
        })
    }
}

/// A connected, opened Pioneer.
pub struct Pioneer {
    /// The link's name, for errors.
    pub link: String,
    /// Robot name, type and subtype from the SYNC2 reply.
    pub identity: [String; 3],
    writer: Arc<Mutex<Box<dyn Write + Send>>>,
    telemetry: Arc<Mutex<Telemetry>>,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    closed: bool,
}

fn send(w: &mut dyn Write, p: &Packet) -> std::io::Result<()> {
    w.write_all(&p.encode())?;
    w.flush()
}

impl Pioneer {
    /// Connect and open: SYNC0, SYNC1, SYNC2 (each echoed; SYNC2 answered with the robot's
    /// name), OPEN, ENABLE. Retries from SYNC0 on a wrong or missing reply; a SIP seen while
    /// syncing means the robot is still open from an earlier client, so it is closed first.
    pub fn connect(spec: &LinkSpec) -> Result<Self, YardError> {
        let Link {
            name,
            mut reader,
            mut writer,
            is_serial,
        } = Link::open(spec)?;
        let io = |e: std::io::Error| YardError::Io {
            link: name.clone(),
            source: e,
        };
        if is_serial {
            writer.write_all(b"WMS2\r").map_err(io)?;
        }
        let mut dec = Decoder::default();
        let mut buf = [0u8; 512];
        let mut identity = None;
        let mut wrong = String::new();
        let started = Instant::now();
        'attempts: for _ in 0..SYNC_RETRIES {
            for n in 0..3u8 {
                send(&mut *writer, &Packet::bare(n)).map_err(io)?;
                let deadline = Instant::now() + SYNC_REPLY_TIMEOUT;
                loop {
                    if Instant::now() > deadline {
                        continue 'attempts;
                    }
                    let got = match reader.read(&mut buf) {
                        Ok(0) => return Err(YardError::Closed { link: name.clone() }),
                        Ok(k) => k,
                        Err(e) if crate::yard::arcos::link::is_quiet(&e) => 0,
                        Err(e) => return Err(io(e)),
                    };
                    let mut done = false;
                    for p in dec.push(&buf[..got]) {
                        if Sip::from_packet(&p).is_some() {
                            send(&mut *writer, &Packet::int(cmd::CLOSE, 1)).map_err(io)?;
                            continue 'attempts;
                        }
                        if p.id == n {
                            if n == 2 {
                                let parts: Vec<String> = p
                                    .data
                                    .split(|b| *b == 0)
                                    .map(|s| String::from_utf8_lossy(s).into_owned())
                                    .collect();
                                identity = Some([
                                    parts.first().cloned().unwrap_or_default(),
                                    parts.get(1).cloned().unwrap_or_default(),
                                    parts.get(2).cloned().unwrap_or_default(),
                                ]);
                            }
                            done = true;
                        } else {
                            wrong = format!(
                                ", last reply: packet 0x{:02x} ({} data bytes) to SYNC{n}",
                                p.id,
                                p.data.len()
                            );
                            // Give the robot a moment before starting over.
                            std::thread::sleep(SYNC_REPLY_TIMEOUT / 4);
                            continue 'attempts;
                        }
                    }
                    if done {
                        break;
                    }
                }
            }
            break;
        }
        let Some(identity) = identity else {
            return Err(YardError::NoSync {
                link: name,
                after_ms: started.elapsed().as_millis() as u64,
                detail: wrong,
            });
        };
        send(&mut *writer, &Packet::int(cmd::OPEN, 1)).map_err(io)?;
        send(&mut *writer, &Packet::int(cmd::ENABLE, 1)).map_err(io)?;
        let telemetry = Arc::new(Mutex::new(Telemetry::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (t2, s2) = (telemetry.clone(), stop.clone());
        let reader = std::thread::spawn(move || read_loop(reader, dec, t2, s2));
        let me = Self {
            link: name,
            identity,
            writer: Arc::new(Mutex::new(writer)),
            telemetry,
            stop,
            reader: Some(reader),
            closed: false,
        };
        // The first SIP after OPEN.
        let t0 = Instant::now();
        while me.last_state().is_none() {
            if t0.elapsed() > SIP_TIMEOUT {
                return Err(YardError::SipTimeout {
                    link: me.link.clone(),
                    after_ms: t0.elapsed().as_millis() as u64,
                    detail: me
                        .telemetry
                        .lock()
                        .expect("telemetry lock")
                        .short_sips_detail(),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(me)
    }

    /// Send a packet.
    pub fn send(&self, p: &Packet) -> Result<(), YardError> {
        let mut w = self.writer.lock().expect("writer lock");
        send(&mut **w, p).map_err(|e| YardError::Io {
            link: self.link.clone(),
            source: e,
        })
    }

    /// Command left and right wheel speeds, m/s (VEL2). Also the heartbeat: the loop calls it
    /// every cycle, well inside ARCOS's 2 s watchdog.
    pub fn wheels(&self, left_mps: f64, right_mps: f64) -> Result<(), YardError> {
        self.send(&Packet::vel2(left_mps * 1000.0, right_mps * 1000.0))
    }

    /// Drive by body velocity: VEL (mm/s) and RVEL (deg/s), the commands ARIA's actions use;
    /// finer than VEL2's 20 mm/s wheel steps.
    pub fn velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError> {
        self.send(&Packet::int(cmd::VEL, (v_mps * 1000.0).round() as i32))?;
        self.send(&Packet::int(cmd::RVEL, w_rps.to_degrees().round() as i32))
    }

    /// Ask a simulator for one SIMSTAT reply (SIM_STAT 1); it lands in the telemetry.
    pub fn request_truth(&self) -> Result<(), YardError> {
        self.send(&crate::yard::arcos::simstat::request(1))
    }

    /// Ask the simulator for its true pose and wait up to `timeout` for a reply newer than the
    /// question; `None` when none came.
    pub fn fresh_truth(&self, timeout: Duration) -> Result<Option<Pose2>, YardError> {
        let asked = Instant::now();
        self.request_truth()?;
        loop {
            if let Some((at, p)) = self.telemetry.lock().expect("telemetry lock").truth {
                if at >= asked {
                    return Ok(Some(p));
                }
            }
            if asked.elapsed() > timeout {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// The latest SIP in the rover's terms, or an error naming the link when none came within
    /// [`SIP_TIMEOUT`].
    pub fn fresh_state(&self) -> Result<RobotState, YardError> {
        let t = self.telemetry.lock().expect("telemetry lock");
        match t.state() {
            Some(s) if s.at.elapsed() <= SIP_TIMEOUT => Ok(s),
            Some(s) => Err(YardError::SipTimeout {
                link: self.link.clone(),
                after_ms: s.at.elapsed().as_millis() as u64,
                detail: t.short_sips_detail(),
            }),
            None => Err(YardError::SipTimeout {
                link: self.link.clone(),
                after_ms: SIP_TIMEOUT.as_millis() as u64,
                detail: t.short_sips_detail(),
            }),
        }
    }

    /// The latest SIP in the rover's terms however old; `None` before the first.
    pub fn last_state(&self) -> Option<RobotState> {
        self.telemetry.lock().expect("telemetry lock").state()
    }

    /// Zero velocity, motors off, CLOSE. Idempotent; errors are ignored (the link may be gone).
    pub fn close(&mut self) {
        if self.closed {
            return;
        }
        self.closed = true;
        // Zero velocity, then wait (up to 1 s, repeating the command) until a SIP newer than
        // the command says the robot is at rest, and only then disable the motors and close:
        // a robot still rolling when its motors go limp coasts.
        let asked = Instant::now();
        let _ = self.wheels(0.0, 0.0);
        while asked.elapsed() < CLOSE_REST_WAIT {
            let at_rest = matches!(
                self.last_state(),
                Some(s) if s.at > asked && !s.moving
            );
            let link_gone = self.reader.as_ref().is_none_or(|h| h.is_finished());
            if at_rest || link_gone {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
            let _ = self.wheels(0.0, 0.0);
        }
        let _ = self.send(&Packet::int(cmd::ENABLE, 0));
        let _ = self.send(&Packet::int(cmd::CLOSE, 1));
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.reader.take() {
            let _ = h.join();
        }
    }
}

/// How long [`Pioneer::close`] waits for the robot to come to rest.
pub const CLOSE_REST_WAIT: Duration = Duration::from_secs(1);

impl Drop for Pioneer {
    fn drop(&mut self) {
        self.close();
    }
}

fn read_loop(
    mut r: Box<dyn Read + Send>,
    mut dec: Decoder,
    tel: Arc<Mutex<Telemetry>>,
    stop: Arc<AtomicBool>,
) {
    let mut buf = [0u8; 1024];
    while !stop.load(Ordering::SeqCst) {
        let n = match r.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if crate::yard::arcos::link::is_quiet(&e) => {
                continue;
            }
            Err(_) => break,
        };
        let packets = dec.push(&buf[..n]);
        let mut t = tel.lock().expect("telemetry lock");
        t.stats = dec.stats;
        for p in packets {
            let sip = Sip::from_packet(&p);
            if sip.is_none()
                && (p.id == protocol::id::SIP_MOVING || p.id == protocol::id::SIP_STOPPED)
            {
                t.short_sips += 1;
            }
            if let Some(s) = sip {
                t.state = Some(t.odometry.read(Instant::now(), &s));
            } else if let Some(st) = crate::yard::arcos::simstat::decode(&p) {
                let p = Pose2 {
                    x_m: st.x_m,
                    y_m: st.y_m,
                    yaw_rad: st.th_rad,
                };
                t.truth = Some((Instant::now(), p));
                if st.energy_j.is_some() {
                    t.plant_energy_j = st.energy_j;
                }
            }
        }
    }
}

impl Robot for Pioneer {
    fn state(&self) -> Result<RobotState, YardError> {
        self.fresh_state()
    }
    fn last_state(&self) -> Option<RobotState> {
        Pioneer::last_state(self)
    }
    fn command_velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError> {
        self.velocity(v_mps, w_rps)
    }
    fn stop(&mut self) {
        self.close()
    }
    /// A Pioneer client may be talking to a simulator (MobileSim, AMRISim, hfta's): it asks
    /// SIM_STAT, which a real robot leaves unanswered.
    fn simulator(&self) -> Option<&dyn SimulatorTruth> {
        Some(self)
    }
}

impl SimulatorTruth for Pioneer {
    fn true_pose(&self, timeout: Duration) -> Result<Option<Pose2>, YardError> {
        self.fresh_truth(timeout)
    }
}
