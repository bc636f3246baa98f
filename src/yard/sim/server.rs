//! The simulated Pioneer's side of ARCOS, as MobileSim and AMRISim serve it (their
//! `EmulatePioneer`): the SYNC handshake, OPEN/CLOSE sessions, SIPs on a fixed 100 ms
//! schedule, the motion commands, CONFIG and SIM_STAT; a session that ends in any way (CLOSE,
//! the link closing, an idle link) leaves the robot stopped with its motors disabled.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::yard::arcos::protocol::{self, Decoder, Packet, cmd, id};
use crate::yard::arcos::simstat;
use crate::yard::sim::motion::Motion;
use crate::yard::sim::pioneer::SimRobot;
use crate::yard::sim::session_slot::{HANDOVER_GRACE, SessionSlot};

/// A server-side link: a byte stream whose read timeout can be set (the SIP schedule is kept
/// by waiting for input only until the next SIP is due).
pub trait ServerLink: Read + Write {
    /// Wait at most `d` in a read.
    fn set_read_wait(&mut self, d: Duration) -> std::io::Result<()>;
}

impl ServerLink for std::net::TcpStream {
    fn set_read_wait(&mut self, d: Duration) -> std::io::Result<()> {
        self.set_read_timeout(Some(d))
    }
}

impl ServerLink for serialport::TTYPort {
    fn set_read_wait(&mut self, d: Duration) -> std::io::Result<()> {
        serialport::SerialPort::set_timeout(self, d).map_err(std::io::Error::other)
    }
}

/// Longest wait for input between checks of the SIP schedule and the shutdown flag.
const MAX_READ_WAIT: Duration = Duration::from_millis(5);

/// How a session ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SessionEnd {
    /// The client sent CLOSE; whether the robot was at rest when it came.
    Closed {
        /// The body was at rest.
        at_rest: bool,
    },
    /// The link closed (EOF) without CLOSE.
    LinkClosed,
    /// No valid packet came for the idle timeout.
    Idle,
    /// No session was opened (SYNC0, SYNC1, SYNC2, then OPEN, as ARIA's clients do and
    /// AMRISim expects) within the handshake timeout: a client that says nothing, or only
    /// bytes that are no ARCOS packet.
    NoSession,
    /// The simulator is shutting down.
    Shutdown,
}

impl SessionEnd {
    /// A line for the simulator's output.
    pub fn describe(&self) -> &'static str {
        match self {
            SessionEnd::Closed { at_rest: true } => "CLOSE with the robot at rest",
            SessionEnd::Closed { at_rest: false } => "CLOSE while the robot was moving",
            SessionEnd::LinkClosed => "link closed without CLOSE; robot stopped",
            SessionEnd::Idle => "idle; robot stopped",
            SessionEnd::NoSession => "no session opened (SYNC, then OPEN) in time; dropped",
            SessionEnd::Shutdown => "simulator shutting down",
        }
    }
}

/// The CONFIG reply (0x20) in AMRISim's layout: the identity (class, subclass, serial `SIM`,
/// the name), limits, the SIP period and the watchdog, the firmware string `S.0`. ARIA takes
/// serial `SIM` as a simulator and does not probe for hardware.
pub fn config_reply(name: &str, sip_period_ms: u64, watchdog_ms: u64) -> Packet {
    let mut d = Vec::with_capacity(160);
    let str0 = |d: &mut Vec<u8>, s: &str| {
        d.extend_from_slice(s.as_bytes());
        d.push(0);
    };
    let i16s = |d: &mut Vec<u8>, vs: &[i16]| {
        vs.iter()
            .for_each(|v| d.extend_from_slice(&v.to_le_bytes()))
    };
    str0(&mut d, "Pioneer");
    str0(&mut d, "p3at-sh");
    str0(&mut d, "SIM");
    d.push(0);
    // Top rotational and translational velocity and acceleration (AMRISim's 9999), max PWM.
    i16s(&mut d, &[9999, 9999, 9999, 9999, 400]);
    str0(&mut d, name);
    d.push(sip_period_ms.min(255) as u8);
    d.extend_from_slice(&[0, 0]); // host baud, AUX1 baud
    i16s(&mut d, &[0, 0]); // gripper, front sonar
    d.push(0); // rear sonar (a byte)
    i16s(&mut d, &[0, 0, watchdog_ms.min(i16::MAX as u64) as i16]);
    d.push(0);
    // Stall PWM, post-stall idle, joystick velocities, then the current limits and gains
    // (rot vel, trans vel, rot acc/dec, rot PID, trans acc/dec, trans PID).
    i16s(&mut d, &[0, 0, 0, 0]);
    i16s(&mut d, &[100, 700, 100, 100, 0, 0, 0, 300, 300, 0, 0, 0]);
    // Bumper segments, charger, sonar cycle, autobaud, gyro.
    d.extend_from_slice(&[0, 0, 0, 0, 2, 0]);
    i16s(&mut d, &[0]); // drift factor
    d.extend_from_slice(&[0, 0]); // AUX2, AUX3 baud
    i16s(&mut d, &[0, 0]); // encoder ticks per mm, shutdown voltage
    d.extend_from_slice(b"S.0\0");
    i16s(&mut d, &[0, 0]); // gyro errors
    d.push(0); // kinematic delay
    i16s(&mut d, &[9999, 9999, 0, 0, 0, 0]); // lateral limits, charge threshold
    Packet {
        id: id::CONFIG,
        data: d,
    }
}

/// Serve TCP clients from `l` until the simulator shuts down: one drives the robot at a time;
/// another waits for the seat up to [`HANDOVER_GRACE`] (a client reconnecting right after its
/// CLOSE) and is then refused (closed) while the first still drives. Each connection's start
/// and end go to `say`.
pub fn serve_tcp(robot: &Arc<SimRobot>, l: &TcpListener, say: fn(&str)) {
    let slot = SessionSlot::default();
    for conn in l.incoming() {
        if robot.stopping() {
            return;
        }
        let s = match conn {
            Ok(s) => s,
            Err(e) => {
                say(&format!("accept: {e}"));
                continue;
            }
        };
        let (robot, slot) = (robot.clone(), slot.clone());
        std::thread::spawn(move || {
            let peer = s.peer_addr().map(|p| p.to_string()).unwrap_or_default();
            let Some(seat) = slot.take(HANDOVER_GRACE) else {
                say(&format!(
                    "client {peer} refused: another client is connected"
                ));
                return;
            };
            say(&format!("client connected: {peer}"));
            let mut s = s;
            let end = s.set_nodelay(true).and_then(|_| robot.serve(&mut s));
            // The seat is free once the session is over, before anything is said of it.
            drop(seat);
            let p = robot.truth();
            say(&format!(
                "client gone ({}); robot at ({:.3}, {:.3})",
                match end {
                    Ok(e) => e.describe().to_string(),
                    Err(e) => format!("link error: {e}; robot stopped"),
                },
                p.x_m,
                p.y_m
            ));
        });
    }
}

/// One connection's state.
struct Session {
    open: bool,
    /// When the client connected: it has the handshake timeout from then to open a session.
    connected: Instant,
    simstat_each_sip: bool,
    next_sip: Instant,
    /// When the last valid packet came (bytes that are no packet do not count).
    last_input: Instant,
    last_garbage: Instant,
    rng_state: u32,
}

impl SimRobot {
    /// Write a SIMSTAT reply: the true pose and hfta's extension (exact heading, energy).
    fn send_simstat<S: Write>(&self, io: &mut S) -> std::io::Result<()> {
        if let Some((_, t, e)) = self.sensed() {
            let mut st = simstat::SimStat::pose(t.x_m, t.y_m, t.yaw_rad, Some(e));
            let ms = (self.config().dt * 1000.0).round() as u16;
            st.intervals_ms = [ms, ms, ms];
            io.write_all(&simstat::encode(&st).encode())?;
        }
        Ok(())
    }

    /// Serve one client connection until it ends (see [`SessionEnd`]); the robot is stopped
    /// and its motors disabled however the session ends.
    pub fn serve<S: ServerLink>(&self, io: &mut S) -> std::io::Result<SessionEnd> {
        let now = Instant::now();
        let mut sess = Session {
            open: false,
            connected: now,
            simstat_each_sip: false,
            next_sip: now,
            last_input: now,
            last_garbage: now,
            rng_state: 0x1234_5678,
        };
        // A client that vanishes with data unread resets the connection rather than closing
        // it: the same ending.
        let end = match self.serve_session(io, &mut sess) {
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::ConnectionReset
                        | std::io::ErrorKind::ConnectionAborted
                        | std::io::ErrorKind::BrokenPipe
                        | std::io::ErrorKind::UnexpectedEof
                ) =>
            {
                Ok(SessionEnd::LinkClosed)
            }
            end => end,
        };
        if sess.open && !matches!(end, Ok(SessionEnd::Closed { .. })) {
            self.close_session();
        }
        end
    }

    fn serve_session<S: ServerLink>(
        &self,
        io: &mut S,
        sess: &mut Session,
    ) -> std::io::Result<SessionEnd> {
        let mut dec = Decoder::default();
        let mut buf = [0u8; 512];
        let cfg = self.config().clone();
        let period = Duration::from_millis(cfg.sip_period_ms);
        loop {
            if self.stopping() {
                return Ok(SessionEnd::Shutdown);
            }
            let until_sip = sess.next_sip.saturating_duration_since(Instant::now());
            let wait = if sess.open {
                until_sip.clamp(Duration::from_millis(1), MAX_READ_WAIT)
            } else {
                MAX_READ_WAIT
            };
            io.set_read_wait(wait)?;
            match io.read(&mut buf) {
                Ok(0) => return Ok(SessionEnd::LinkClosed),
                Ok(n) => {
                    for p in dec.push(&buf[..n]) {
                        sess.last_input = Instant::now();
                        if let Some(end) = self.handle(io, sess, &p)? {
                            return Ok(end);
                        }
                    }
                }
                Err(e) if crate::yard::arcos::link::is_quiet(&e) => {}
                Err(e) => return Err(e),
            }
            if !sess.open
                && sess.connected.elapsed() > Duration::from_millis(cfg.handshake_timeout_ms)
            {
                return Ok(SessionEnd::NoSession);
            }
            if sess.last_input.elapsed() > Duration::from_millis(cfg.idle_timeout_ms) {
                return Ok(SessionEnd::Idle);
            }
            let now = Instant::now();
            if sess.open && now >= sess.next_sip {
                // A fixed schedule: the next SIP is one period after this one was due (after
                // a stall of more than a period, one period from now).
                sess.next_sip += period;
                if sess.next_sip < now {
                    sess.next_sip = now + period;
                }
                self.send_periodic(io, sess)?;
            }
        }
    }

    /// SIMSTAT when asked for before every SIP, the SIP, and the noise of `garbage_every_ms`.
    fn send_periodic<S: Write>(&self, io: &mut S, sess: &mut Session) -> std::io::Result<()> {
        if sess.simstat_each_sip {
            self.send_simstat(io)?;
        }
        if let Some((sip, _, _)) = self.sensed() {
            io.write_all(&sip.to_packet().encode())?;
        }
        let every = self.config().garbage_every_ms;
        if every > 0 && sess.last_garbage.elapsed() >= Duration::from_millis(every) {
            sess.last_garbage = Instant::now();
            let junk: Vec<u8> = (0..17)
                .map(|_| {
                    let x = &mut sess.rng_state;
                    *x ^= *x << 13;
                    *x ^= *x >> 17;
                    *x ^= *x << 5;
                    (*x & 0xFF) as u8
                })
                .collect();
            // A burst of noise and a packet with a broken checksum.
            io.write_all(&junk)?;
            let mut bad = Packet::int(cmd::VEL, 100).encode();
            let k = bad.len() - 1;
            bad[k] ^= 0x55;
            bad.push(0xFA);
            io.write_all(&bad)?;
        }
        io.flush()
    }

    /// One packet from the client; `Some` when it ends the session.
    fn handle<S: Write>(
        &self,
        io: &mut S,
        sess: &mut Session,
        p: &Packet,
    ) -> std::io::Result<Option<SessionEnd>> {
        if !sess.open {
            // The handshake: SYNC0 and SYNC1 echoed, SYNC2 answered with the identity; OPEN
            // (id 1 with an argument) opens the session. Anything else is ignored.
            match (p.id, p.int_arg()) {
                (cmd::SYNC0 | cmd::SYNC1, None) => io.write_all(&Packet::bare(p.id).encode())?,
                (cmd::SYNC2, None) => {
                    io.write_all(&protocol::sync2_reply("hfta-sim", "Pioneer", "p3at-sh").encode())?
                }
                (cmd::OPEN, Some(_)) => {
                    sess.open = true;
                    sess.next_sip = Instant::now();
                    self.touch();
                    self.opened();
                }
                _ => {}
            }
            return Ok(None);
        }
        self.touch();
        let arg = p.int_arg();
        match p.id {
            cmd::CLOSE => {
                let at_rest = self.at_rest();
                self.close_session();
                return Ok(Some(SessionEnd::Closed { at_rest }));
            }
            cmd::ENABLE => self.set_enabled(arg == Some(1)),
            cmd::VEL2 => {
                if let Some((l, r)) = p.vel2_arg() {
                    self.command((l / 1000.0) as f32, (r / 1000.0) as f32);
                }
            }
            cmd::ESTOP => self.estop(),
            cmd::STOP => self.command(0.0, 0.0),
            // VEL (mm/s) and RVEL/ROTATE (deg/s) set the translational and rotational parts;
            // the robot turns them into side wheel speeds.
            cmd::VEL => self.vel_rvel(arg.map(|a| a as f64 / 1000.0), None),
            cmd::RVEL | cmd::ROTATE => self.vel_rvel(None, arg.map(|a| (a as f64).to_radians())),
            cmd::MOVE => {
                if let Some(a) = arg {
                    self.motion(Motion::Move {
                        dist_m: a as f64 / 1000.0,
                        from: None,
                    });
                }
            }
            cmd::HEAD => {
                if let Some(a) = arg {
                    self.motion(Motion::Heading {
                        yaw_rad: crate::pose::wrap_angle((a as f64).to_radians()),
                    });
                }
            }
            cmd::DHEAD => {
                if let Some(a) = arg {
                    self.motion(Motion::DeltaHeading {
                        delta_rad: (a as f64).to_radians(),
                    });
                }
            }
            cmd::SETO => self.reset_odometry(),
            cmd::CONFIG => {
                let c = self.config();
                io.write_all(&config_reply("hfta-sim", c.sip_period_ms, c.watchdog_ms).encode())?;
            }
            // 0 stops periodic replies (so does a missing argument, as in MobileSim), 1 asks
            // for one, 2 for one before every SIP.
            cmd::SIM_STAT => match arg.unwrap_or(0) {
                1 => self.send_simstat(io)?,
                2 => sess.simstat_each_sip = true,
                _ => sess.simstat_each_sip = false,
            },
            _ => {}
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_reply_has_amrisims_layout() {
        let p = config_reply("hfta-sim", 100, 2000);
        let d = &p.data;
        // Class, subclass, serial, a 0 byte, then five i16 and the name.
        let strs: Vec<&[u8]> = d.split(|b| *b == 0).take(3).collect();
        assert_eq!(strs, [&b"Pioneer"[..], b"p3at-sh", b"SIM"]);
        let k = "Pioneer\0p3at-sh\0SIM\0".len() + 1;
        assert_eq!(&d[k..k + 2], &9999i16.to_le_bytes());
        assert_eq!(&d[k + 8..k + 10], &400i16.to_le_bytes());
        let name_at = k + 10;
        assert_eq!(&d[name_at..name_at + 9], b"hfta-sim\0");
        assert_eq!(d[name_at + 9], 100, "SIP period, ms");
        // Host and AUX1 baud, gripper (i16), front sonar (i16), rear sonar (byte), low
        // battery, revcount, then the watchdog.
        let wd = name_at + 10 + 2 + 2 + 2 + 1 + 2 + 2;
        assert_eq!(&d[wd..wd + 2], &2000i16.to_le_bytes());
        // The firmware string, then gyro errors, kinematic delay and six i16.
        let fw = d.windows(4).position(|w| w == b"S.0\0").unwrap();
        assert_eq!(
            d.len(),
            fw + 4 + 4 + 1 + 12,
            "ends after the lateral limits"
        );
        assert!(p.encode().len() <= protocol::MAX_LEN as usize + 3);
    }
}
