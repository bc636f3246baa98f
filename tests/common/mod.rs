//! What the yard tests share: the simulated Pioneer served in process.
#![allow(dead_code, reason = "each test binary uses part of it")]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use hfta::yard::drive::config::DriveConfig;
use hfta::yard::record::metrics::Metrics;

pub mod figure;
pub mod geo;
pub mod soil_tables;

/// The `hfta` binary of this build.
pub fn hfta() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hfta"))
}

/// The shipped Mars-yard paths file.
pub fn paths_file() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("terrains/mars-yard.paths.json")
        .display()
        .to_string()
}

/// A running `hfta sim-robot` process, killed when dropped.
pub struct Sim {
    /// The process.
    pub child: Child,
    /// Where it listens (`HOST:PORT`, or the pty's path).
    pub addr: String,
    /// Its standard output after the first line.
    pub out: Option<BufReader<std::process::ChildStdout>>,
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Start `hfta sim-robot ARGS` and read where it listens from its first line.
pub fn sim(args: &[&str]) -> Sim {
    let mut child = hfta()
        .arg("sim-robot")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .or_else(|| line.trim().strip_prefix("pty: "))
        .unwrap_or_else(|| panic!("sim said `{line}`"))
        .to_string();
    Sim {
        child,
        addr,
        out: Some(out),
    }
}

/// The simulated Pioneer served over loopback TCP in this process (its physics and its ARCOS
/// server on threads of their own), on mars-yard at the start of `path`.
pub struct ServedSim {
    pub robot: std::sync::Arc<hfta::yard::sim::pioneer::SimRobot>,
    pub addr: String,
    /// How the served session ended, once it has.
    pub ended: std::sync::Arc<std::sync::Mutex<Option<hfta::yard::sim::server::SessionEnd>>>,
    conn: std::sync::Arc<std::sync::Mutex<Option<std::net::TcpStream>>>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl ServedSim {
    pub fn start(path: &str, cfg: hfta::yard::sim::pioneer::SimConfig) -> Self {
        let t = hfta::terrain::Terrain::load("mars-yard").unwrap();
        let cfg = hfta::yard::sim::pioneer::SimConfig {
            start: hfta::path::start_pose(&t.path(path).unwrap().points),
            ..cfg
        };
        let robot = hfta::yard::sim::pioneer::SimRobot::new(&t, cfg).unwrap();
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap().to_string();
        let conn = std::sync::Arc::new(std::sync::Mutex::new(None));
        let ended = std::sync::Arc::new(std::sync::Mutex::new(None));
        let (phys, server, keep, end) = (robot.clone(), robot.clone(), conn.clone(), ended.clone());
        let threads = vec![
            std::thread::spawn(move || phys.run_physics()),
            std::thread::spawn(move || {
                if let Ok((mut s, _)) = l.accept() {
                    s.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
                    *keep.lock().unwrap() = s.try_clone().ok();
                    *end.lock().unwrap() = server.serve(&mut s).ok();
                }
            }),
        ];
        Self {
            robot,
            addr,
            ended,
            conn,
            threads,
        }
    }

    /// The link fails: the simulator's end of the connection goes.
    pub fn cut(&self) {
        if let Some(s) = self.conn.lock().unwrap().take() {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
    }

    /// Drive `path` with the carrot, the simulator's pose, over the link (in process).
    pub fn drive(
        &self,
        path: &str,
        log: &Path,
    ) -> Result<Metrics, hfta::yard::drive::error::DriveError> {
        let t = hfta::terrain::Terrain::load("mars-yard").unwrap();
        let cfg = DriveConfig::default();
        let pts: Vec<[f64; 2]> = hfta::path::resample(
            &t.path(path).unwrap().points,
            cfg.rover.follower.spacing_m(),
        )
        .iter()
        .map(|q| [q[0] as f64, q[1] as f64])
        .collect();
        let mut robot = hfta::yard::arcos::client::Pioneer::connect(
            &format!("tcp:{}", self.addr).parse().unwrap(),
        )?;
        let mut ctl = cfg.make_controller(None, None)?;
        let run = hfta::yard::drive::run::Run {
            path: &pts,
            path_name: path,
            terrain_label: "default",
            cfg: &cfg,
            log_path: log,
            mcap_path: None,
            predicted: None,
        };
        let stop = std::sync::atomic::AtomicBool::new(false);
        hfta::yard::drive::run::drive(
            &mut robot,
            &mut hfta::yard::drive::pose_source::SimTruth::default(),
            &mut *ctl,
            &run,
            &stop,
            None,
        )
    }
}

impl Drop for ServedSim {
    fn drop(&mut self) {
        self.robot.shutdown();
        self.cut();
        // A server still waiting in accept is woken.
        let _ = std::net::TcpStream::connect(&self.addr);
        self.threads.drain(..).for_each(|h| {
            let _ = h.join();
        });
    }
}

/// Threads that keep the CPU busy until dropped (a loaded host beside a real-time test).
pub struct Busy {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Busy {
    /// `n` threads spinning.
    pub fn threads(n: usize) -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.threads.drain(..).for_each(|h| {
            let _ = h.join();
        });
    }
}

/// The Python with the `mcap` package (`scripts/setup-system.sh --mcap` makes it), or `None`
/// with a message where it is missing, unless `HFTA_REQUIRE_MCAP` is set (CI): then a failure.
pub fn mcap_python() -> Option<std::path::PathBuf> {
    let candidates = [
        std::env::var_os("HFTA_PYTHON").map(std::path::PathBuf::from),
        Some("/opt/hfta-py/bin/python".into()),
    ];
    for py in candidates.into_iter().flatten() {
        let ok = Command::new(&py)
            .args(["-c", "import mcap.reader"])
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(py);
        }
    }
    let msg = "no Python with the `mcap` package (run scripts/setup-system.sh --mcap)";
    if std::env::var_os("HFTA_REQUIRE_MCAP").is_some() {
        panic!("{msg}; HFTA_REQUIRE_MCAP is set");
    }
    eprintln!("skipping the MCAP read-back: {msg}");
    None
}

/// Messages per topic of an MCAP file, read by the Python `mcap` package (an implementation
/// independent of the Rust writer), which also checks that every message is JSON on a channel
/// with a JSON Schema.
pub fn mcap_topic_counts(py: &Path, file: &Path) -> std::collections::BTreeMap<String, usize> {
    const SCRIPT: &str = r#"
import json, sys
from mcap.reader import make_reader
counts = {}
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        assert channel.message_encoding == "json", channel.message_encoding
        assert schema.encoding == "jsonschema", schema.encoding
        json.loads(schema.data)
        json.loads(message.data)
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
print(json.dumps(counts))
"#;
    let o = Command::new(py)
        .args(["-c", SCRIPT])
        .arg(file)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "python mcap reader: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}
