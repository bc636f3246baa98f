//! ARCOS as ARIA and MobileSim/AMRISim speak it, and how drives end. An ARIA-style client
//! exchanges bytes with hfta's simulated Pioneer (handshake, CONFIG, SIM_STAT, the SIP
//! schedule); the drive loop names a server that is no simulator; every ending of `hfta
//! drive` (arrival, SIGTERM, a hung or vanished client) leaves the robot stopped and the log
//! and metrics on disk.

use std::io::{BufRead, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hfta::yard::arcos::protocol::{Decoder, Packet, Sip, cmd, id};
use hfta::yard::arcos::simstat;
use hfta::yard::record::metrics::{Ending, Metrics};
use hfta::yard::robot::{RobotState, SimulatorTruth};
use hfta::yard::sim::server::SessionEnd;

mod common;
use common::{ServedSim, hfta, paths_file};

/// Packets read from `s` for `dur`.
fn read_for(s: &mut TcpStream, dec: &mut Decoder, dur: Duration) -> Vec<(Instant, Packet)> {
    let mut out = Vec::new();
    let mut buf = [0u8; 512];
    let t0 = Instant::now();
    s.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
    while t0.elapsed() < dur {
        if let Ok(n) = s.read(&mut buf) {
            if n == 0 {
                break;
            }
            let now = Instant::now();
            out.extend(dec.push(&buf[..n]).into_iter().map(|p| (now, p)));
        }
    }
    out
}

fn send(s: &mut TcpStream, p: &Packet) {
    s.write_all(&p.encode()).unwrap();
}

#[test]
fn an_aria_style_client_and_the_simulated_pioneer_exchange_what_mobilesim_would() {
    let sim = ServedSim::start("circle", Default::default());
    let mut s = TcpStream::connect(&sim.addr).unwrap();
    let mut dec = Decoder::default();
    // SYNC0 and SYNC1 come back byte for byte; SYNC2 brings the three identity strings.
    s.write_all(&[0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00]).unwrap();
    let mut b = [0u8; 6];
    s.read_exact(&mut b).unwrap();
    assert_eq!(b, [0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00]);
    s.write_all(&[0xFA, 0xFB, 0x03, 0x01, 0x00, 0x01]).unwrap();
    s.read_exact(&mut b).unwrap();
    assert_eq!(b, [0xFA, 0xFB, 0x03, 0x01, 0x00, 0x01]);
    send(&mut s, &Packet::bare(cmd::SYNC2));
    let got = read_for(&mut s, &mut dec, Duration::from_millis(300));
    let names: Vec<&[u8]> = got[0].1.data.split(|c| *c == 0).take(3).collect();
    assert_eq!(
        (got[0].1.id, names[1], names[2]),
        (2, &b"Pioneer"[..], &b"p3at-sh"[..])
    );
    // OPEN: no echo of it (its id is SYNC1's), SIPs from now on.
    send(&mut s, &Packet::int(cmd::OPEN, 1));
    send(&mut s, &Packet::int(cmd::CONFIG, 1));
    let got = read_for(&mut s, &mut dec, Duration::from_millis(400));
    assert!(
        got.iter().all(|(_, p)| p.id != cmd::SYNC1),
        "nothing but SIPs and CONFIG after OPEN: {:?}",
        got.iter().map(|(_, p)| p.id).collect::<Vec<_>>()
    );
    let config = &got
        .iter()
        .find(|(_, p)| p.id == id::CONFIG)
        .expect("CONFIG")
        .1;
    let strs: Vec<&[u8]> = config.data.split(|c| *c == 0).take(3).collect();
    assert_eq!(
        strs,
        [&b"Pioneer"[..], b"p3at-sh", b"SIM"],
        "serial SIM: a simulator"
    );
    // SIM_STAT 1: one reply in AMRISim's layout with hfta's extension.
    send(&mut s, &simstat::request(1));
    let got = read_for(&mut s, &mut dec, Duration::from_millis(300));
    let replies: Vec<&Packet> = got
        .iter()
        .map(|(_, p)| p)
        .filter(|p| p.id == id::SIMSTAT)
        .collect();
    assert_eq!(replies.len(), 1);
    assert_eq!(replies[0].data.len(), simstat::STANDARD_LEN + 8);
    let st = simstat::decode(replies[0]).unwrap();
    let start = hfta::path::start_pose(
        &hfta::terrain::Terrain::load("mars-yard")
            .unwrap()
            .path("circle")
            .unwrap()
            .points,
    );
    assert!((st.x_m - start[0] as f64).abs() < 0.002 && st.energy_j.is_some());
    // A bare SIM_STAT reads as 0 (stop), as in MobileSim: no reply. 2: one before every SIP.
    send(&mut s, &Packet::bare(cmd::SIM_STAT));
    let got = read_for(&mut s, &mut dec, Duration::from_millis(300));
    assert!(got.iter().all(|(_, p)| p.id != id::SIMSTAT));
    send(&mut s, &simstat::request(2));
    let got = read_for(&mut s, &mut dec, Duration::from_millis(2300));
    let n_stat = got.iter().filter(|(_, p)| p.id == id::SIMSTAT).count();
    let sips: Vec<Instant> = got
        .iter()
        .filter(|(_, p)| Sip::from_packet(p).is_some())
        .map(|(t, _)| *t)
        .collect();
    assert!(
        n_stat + 1 >= sips.len() && n_stat <= sips.len() + 1,
        "{n_stat} {}",
        sips.len()
    );
    // The SIP schedule: 100 ms on average, without drift (a fixed schedule, not "100 ms
    // after the last one was sent").
    // (The first SIP may have waited in the socket since before this window.)
    let sips = &sips[1..];
    let mean_ms = (sips[sips.len() - 1] - sips[0]).as_secs_f64() * 1000.0 / (sips.len() - 1) as f64;
    let gaps: Vec<u128> = sips.windows(2).map(|w| (w[1] - w[0]).as_millis()).collect();
    assert!(
        (mean_ms - 100.0).abs() < 2.0,
        "SIP period {mean_ms:.1} ms: {gaps:?}"
    );
    println!("SIP gaps, ms (as received over loopback): {gaps:?}");
    // CLOSE ends the session with the robot at rest (it never moved).
    send(&mut s, &Packet::int(cmd::CLOSE, 1));
    let t0 = Instant::now();
    while sim.ended.lock().unwrap().is_none() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        *sim.ended.lock().unwrap(),
        Some(SessionEnd::Closed { at_rest: true })
    );
}

#[test]
fn a_vanished_client_leaves_the_robot_stopped_and_a_drive_closes_at_rest() {
    // A client that opens, drives forward and goes away without CLOSE.
    let sim = ServedSim::start("circle", Default::default());
    {
        let mut s = TcpStream::connect(&sim.addr).unwrap();
        for p in [
            Packet::bare(0),
            Packet::bare(1),
            Packet::bare(2),
            Packet::int(cmd::OPEN, 1),
            Packet::int(cmd::ENABLE, 1),
            Packet::int(cmd::VEL, 300),
        ] {
            send(&mut s, &p);
            std::thread::sleep(Duration::from_millis(50));
        }
        std::thread::sleep(Duration::from_millis(800));
    }
    let t0 = Instant::now();
    while sim.ended.lock().unwrap().is_none() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(*sim.ended.lock().unwrap(), Some(SessionEnd::LinkClosed));
    // Stopped: after its deceleration (the motors' lag) it stays where it is.
    std::thread::sleep(Duration::from_millis(700));
    let at = sim.robot.truth();
    std::thread::sleep(Duration::from_millis(800));
    let later = sim.robot.truth();
    assert!(
        (later.x_m - at.x_m).hypot(later.y_m - at.y_m) < 0.01,
        "stopped: {at:?} then {later:?}"
    );
    // A drive to the end closes with the robot at rest (zero velocity, then wait for rest).
    let sim = ServedSim::start("curvy-ccw", Default::default());
    let dir = tempfile::tempdir().unwrap();
    let m = sim.drive("curvy-ccw", &dir.path().join("d.csv")).unwrap();
    assert_eq!(m.ended, Some(Ending::Reached));
    let t0 = Instant::now();
    while sim.ended.lock().unwrap().is_none() && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(
        *sim.ended.lock().unwrap(),
        Some(SessionEnd::Closed { at_rest: true })
    );
    let back = Metrics::read(&dir.path().join("d.csv")).unwrap();
    assert_eq!(back.ended, Some(Ending::Reached));
}

/// A robot that reports but never answers SIM_STAT (a real Pioneer, or a server that is no
/// simulator), through the `Robot` trait.
struct NoSimulator;

impl hfta::yard::robot::Robot for NoSimulator {
    fn state(&self) -> Result<RobotState, hfta::yard::error::YardError> {
        std::thread::sleep(Duration::from_millis(2));
        Ok(self.last_state().unwrap())
    }
    fn last_state(&self) -> Option<RobotState> {
        Some(RobotState {
            seq: 1,
            at: Instant::now(),
            wheels_mps: [0.0; 2],
            odom: Default::default(),
            moving: false,
            stalled: [false; 2],
            motors_enabled: true,
            battery_v: Some(13.0),
            energy_j: None,
            link_errors: 0,
        })
    }
    fn command_velocity(&self, _: f64, _: f64) -> Result<(), hfta::yard::error::YardError> {
        Ok(())
    }
    fn stop(&mut self) {}
    fn simulator(&self) -> Option<&dyn SimulatorTruth> {
        Some(self)
    }
}

impl SimulatorTruth for NoSimulator {
    fn true_pose(
        &self,
        t: Duration,
    ) -> Result<Option<hfta::pose::Pose2>, hfta::yard::error::YardError> {
        std::thread::sleep(t);
        Ok(None)
    }
}

#[test]
fn pose_sim_against_a_server_that_is_no_simulator_says_so_within_two_seconds() {
    use hfta::yard::drive::config::DriveConfig;
    use hfta::yard::drive::run::Run;
    let dir = tempfile::tempdir().unwrap();
    let cfg = DriveConfig::default();
    let pts: Vec<[f64; 2]> = (0..40).map(|i| [0.5 + i as f64 * 0.09, 1.5]).collect();
    let log = dir.path().join("nosim.csv");
    let run = Run {
        path: &pts,
        path_name: "straight",
        terrain_label: "none",
        cfg: &cfg,
        log_path: &log,
        mcap_path: None,
        predicted: None,
    };
    let mut ctl = cfg.make_controller(None, None).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let t0 = Instant::now();
    let err = hfta::yard::drive::run::drive(
        &mut NoSimulator,
        &mut hfta::yard::drive::pose_source::SimTruth::default(),
        &mut *ctl,
        &run,
        &stop,
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(t0.elapsed() < Duration::from_secs(4), "{:?}", t0.elapsed());
    assert!(
        err.contains("no simulator pose after 2") && err.contains("--pose robot"),
        "{err}"
    );
    let m = Metrics::read(&log).unwrap();
    assert_eq!(m.ended, Some(Ending::NoPose));
    assert!(m.why.unwrap().contains("no simulator pose"));
}

/// `hfta sim-robot` on loopback at the start of `path`, and its output lines.
fn sim_robot(path: &str) -> (common::Sim, std::sync::mpsc::Receiver<String>) {
    let mut s = common::sim(&["--listen", "127.0.0.1:0", "--at-path", path]);
    let out = s.out.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in out.lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    (s, rx)
}

/// The first line from `rx` containing `what` within `within`.
fn wait_line(
    rx: &std::sync::mpsc::Receiver<String>,
    what: &str,
    within: Duration,
) -> Option<String> {
    let t0 = Instant::now();
    while t0.elapsed() < within {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(100))
            && l.contains(what)
        {
            return Some(l);
        }
    }
    None
}

fn kill(sig: &str, pid: u32) {
    assert!(
        Command::new("kill")
            .args([sig, &pid.to_string()])
            .status()
            .unwrap()
            .success()
    );
}

#[test]
fn sigterm_mid_run_stops_the_robot_and_keeps_every_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, lines) = sim_robot("circle");
    let addr = sim.addr.clone();
    let log = dir.path().join("term.csv");
    let mut d = hfta()
        .args(["drive", "--path", &format!("{}:circle", paths_file())])
        .args(["--robot", &format!("tcp:{addr}"), "--pose", "sim", "--log"])
        .arg(&log)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(wait_line(&lines, "client connected", Duration::from_secs(10)).is_some());
    std::thread::sleep(Duration::from_secs(3));
    kill("-TERM", d.id());
    let status = d.wait().unwrap();
    let mut err = String::new();
    d.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(!status.success() && err.contains("interrupted"), "{err}");
    let gone = wait_line(&lines, "client gone", Duration::from_secs(5)).expect("session end");
    assert!(gone.contains("CLOSE with the robot at rest"), "{gone}");
    let m = Metrics::read(&log).unwrap();
    assert_eq!(m.ended, Some(Ending::Interrupted));
    let rows = std::fs::read_to_string(&log).unwrap().lines().count() as u64;
    assert!(
        m.cycles > 10 && rows == m.cycles + 1,
        "{rows} rows, {} cycles",
        m.cycles
    );
    drop(sim);
}

#[test]
fn a_hung_client_is_stopped_by_the_watchdog_and_a_second_client_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, lines) = sim_robot("circle");
    let addr = sim.addr.clone();
    let mut d = hfta()
        .args(["drive", "--path", &format!("{}:circle", paths_file())])
        .args(["--robot", &format!("tcp:{addr}"), "--pose", "sim", "--log"])
        .arg(dir.path().join("hung.csv"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    assert!(wait_line(&lines, "client connected", Duration::from_secs(10)).is_some());
    // A second client while the first drives: refused once the handover grace is over, its
    // connection closed.
    let mut other = TcpStream::connect(&addr).unwrap();
    other
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    assert_eq!(other.read(&mut [0u8; 16]).unwrap_or(0), 0, "closed");
    assert!(wait_line(&lines, "refused", Duration::from_secs(10)).is_some());
    std::thread::sleep(Duration::from_secs(2));
    // The driver hangs (SIGSTOP): its link stays open, its commands stop.
    kill("-STOP", d.id());
    let t0 = Instant::now();
    let wd = wait_line(&lines, "watchdog", Duration::from_secs(6));
    assert!(wd.is_some(), "the watchdog fired");
    assert!(t0.elapsed() < Duration::from_secs(4), "{:?}", t0.elapsed());
    kill("-KILL", d.id());
    let _ = d.wait();
    let gone = wait_line(&lines, "client gone", Duration::from_secs(5)).expect("session end");
    assert!(gone.contains("without CLOSE; robot stopped"), "{gone}");
    drop(sim);
}

/// A fake robot on loopback: answers each packet it reads with `reply(packet)`'s packets.
fn fake_robot(reply: fn(&Packet) -> Vec<Packet>) -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        let Ok((mut s, _)) = l.accept() else { return };
        s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let mut dec = Decoder::default();
        let mut buf = [0u8; 256];
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(6) {
            match s.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => {
                    for p in dec.push(&buf[..n]) {
                        for r in reply(&p) {
                            if s.write_all(&r.encode()).is_err() {
                                return;
                            }
                        }
                    }
                }
                Err(_) => {}
            }
        }
    });
    addr
}

#[test]
fn a_wrong_sync_reply_and_short_sips_are_named() {
    use hfta::yard::arcos::client::Pioneer;
    // Answers SYNC0 with packet 0x45.
    let addr = fake_robot(|_| vec![Packet::bare(0x45)]);
    let e = Pioneer::connect(&format!("tcp:{addr}").parse().unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("last reply: packet 0x45") && e.contains("to SYNC0"),
        "{e}"
    );
    // A proper handshake, then SIP-id packets of 4 bytes.
    let addr = fake_robot(|p| match (p.id, p.int_arg()) {
        (0 | 1, None) => vec![Packet::bare(p.id)],
        (2, None) => vec![hfta::yard::arcos::protocol::sync2_reply(
            "x", "Pioneer", "p3at-sh",
        )],
        _ => vec![Packet {
            id: id::SIP_STOPPED,
            data: vec![1, 2, 3, 4],
        }],
    });
    let e = Pioneer::connect(&format!("tcp:{addr}").parse().unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no SIP") && e.contains("too short"), "{e}");
}

/// How the one session of `sim` ended, waiting for it while `between` runs between looks (it
/// may write to the client); a 60 s cap only keeps a failing test from hanging.
fn session_end(sim: &ServedSim, mut between: impl FnMut()) -> SessionEnd {
    let t0 = Instant::now();
    loop {
        if let Some(end) = *sim.ended.lock().unwrap() {
            return end;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the session never ended"
        );
        between();
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The simulator's settings for the handshake tests: a short handshake, an idle timeout
/// that would take ten minutes (it reset on any byte, so a silent client held the simulator
/// 65 s and one junk byte a second held it forever).
fn short_handshake() -> hfta::yard::sim::pioneer::SimConfig {
    hfta::yard::sim::pioneer::SimConfig {
        handshake_timeout_ms: 300,
        idle_timeout_ms: 600_000,
        ..Default::default()
    }
}

#[test]
fn a_client_that_says_nothing_is_dropped_for_opening_no_session() {
    let sim = ServedSim::start("circle", short_handshake());
    let _silent = TcpStream::connect(&sim.addr).unwrap();
    assert_eq!(session_end(&sim, || {}), SessionEnd::NoSession);
}

#[test]
fn a_client_that_sends_only_junk_is_dropped_for_opening_no_session() {
    let sim = ServedSim::start("circle", short_handshake());
    let mut junk = TcpStream::connect(&sim.addr).unwrap();
    // Bytes with no packet header among them, as often as the server looks.
    let end = session_end(&sim, || {
        let _ = junk.write_all(&[0x55; 7]);
    });
    assert_eq!(end, SessionEnd::NoSession);
}

/// A client that closes and reconnects at once is served every time (a busy flag cleared
/// only once the old session had wound down refused 2 reconnects in 5); the server in
/// process, as `hfta sim-robot` runs it.
#[test]
fn a_reconnect_right_after_a_clean_close_is_served() {
    use hfta::yard::sim::{physics_thread, pioneer::SimRobot, server::serve_tcp};
    let t = hfta::terrain::Terrain::load("mars-yard").unwrap();
    let robot = SimRobot::new(&t, Default::default()).unwrap();
    let phys = physics_thread::spawn(&robot);
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let served = robot.clone();
    // What the simulator says takes a while, as a slow terminal or pipe would (the old flag
    // was cleared only after the session's last line).
    fn slow_say(_: &str) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let server = std::thread::spawn(move || serve_tcp(&served, &l, slow_say));
    let spec: hfta::yard::arcos::link::LinkSpec = format!("tcp:{addr}").parse().unwrap();
    for k in 0..4 {
        let mut p = hfta::yard::arcos::client::Pioneer::connect(&spec)
            .unwrap_or_else(|e| panic!("connection {k} refused: {e}"));
        p.close();
    }
    // As fast as a client can: the handshake, OPEN, CLOSE and at once the next connection,
    // whose SYNC0 must come back (a refused one is closed instead).
    let sync0 = [0xFA, 0xFB, 0x03, 0x00, 0x00, 0x00];
    for k in 0..20 {
        let mut s = TcpStream::connect(&addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        s.write_all(&sync0).unwrap();
        let mut b = [0u8; 6];
        s.read_exact(&mut b)
            .unwrap_or_else(|e| panic!("connection {k} refused: {e}"));
        assert_eq!(b, sync0, "connection {k}");
        for c in [cmd::SYNC1, cmd::SYNC2] {
            send(&mut s, &Packet::bare(c));
        }
        send(&mut s, &Packet::int(cmd::OPEN, 0));
        send(&mut s, &Packet::bare(cmd::CLOSE));
    }
    robot.shutdown();
    // The accepting loop looks at the shutdown with its next connection.
    let _ = TcpStream::connect(&addr);
    server.join().unwrap();
    phys.join().unwrap();
}

/// A physics thread that dies (a panic, as a negative speed in a plan's rover once made
/// `f32::clamp` do) shuts the robot down, so every session ends, and says why: what
/// `hfta sim-robot` exits with instead of listening on as a zombie.
#[test]
fn a_physics_thread_that_dies_shuts_the_robot_down_and_says_why() {
    use hfta::yard::sim::physics_thread::{self, PhysicsDied};
    let t = hfta::terrain::Terrain::load("mars-yard").unwrap();
    let robot = hfta::yard::sim::pioneer::SimRobot::new(&t, Default::default()).unwrap();
    let dies = physics_thread::spawn_running(&robot, || panic!("min > max in clamp"));
    match dies.join() {
        Err(PhysicsDied::Panicked(why)) => assert!(why.contains("clamp"), "{why}"),
        other => panic!("{other:?}"),
    }
    assert!(
        robot.stopping(),
        "the robot was shut down: its sessions end"
    );
    // A thread that returns before any shutdown is a death too.
    let robot = hfta::yard::sim::pioneer::SimRobot::new(&t, Default::default()).unwrap();
    let ends = physics_thread::spawn_running(&robot, || {});
    assert!(matches!(ends.join(), Err(PhysicsDied::Ended)));
    assert!(robot.stopping());
}
