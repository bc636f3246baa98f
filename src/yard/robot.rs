//! What the drive loop needs of a robot: its status (wheel speeds, odometry), a velocity
//! command, a simulator's true pose, and a clean stop. The ARCOS client
//! ([`super::client::Pioneer`]) implements it over serial or TCP; [`InProcessSim`] implements
//! it on the simulated Pioneer in this process, with the same delays and no link, for tests
//! and tools that want the drive loop without a server.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::YardError;
use super::protocol::{self, Sip};
use super::sim::{SimConfig, SimRobot};
use crate::terrain::Terrain;

/// What a robot has reported (for the ARCOS client: what its reader thread has seen).
#[derive(Clone, Debug, Default)]
pub struct Telemetry {
    /// Latest SIP and when it arrived.
    pub sip: Option<(Instant, Sip)>,
    /// Odometry unwrapped from the 15-bit counters: x, y (m) in the robot's start frame.
    pub odom_m: [f64; 2],
    /// Latest SIMSTAT true pose (x, y, heading) and when it arrived.
    pub truth: Option<(Instant, [f64; 3])>,
    /// Wheel energy the simulator's plant has spent (hfta's SIMSTAT extension), J.
    pub plant_energy_j: Option<f64>,
    /// Decoder counters.
    pub stats: protocol::DecodeStats,
    /// SIPs received.
    pub sips: u64,
    /// Packets with a SIP's id too short to be one.
    pub short_sips: u64,
}

impl Telemetry {
    /// For a "no SIP" error: the SIP-id packets that came but were too short to read.
    pub fn short_sips_detail(&self) -> String {
        if self.short_sips > 0 {
            format!(
                ", but {} packets with a SIP's id too short to read (a robot of another type?)",
                self.short_sips
            )
        } else {
            String::new()
        }
    }
}

/// A robot the drive loop can drive.
pub trait Robot {
    /// The newest status report; an error when reports stopped.
    fn fresh_sip(&self) -> Result<Sip, YardError>;
    /// What the robot has reported so far (odometry, truth, energy, link counters).
    fn telemetry(&self) -> Telemetry;
    /// Drive by body velocity, m/s and rad/s.
    fn velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError>;
    /// A simulator's true pose, asked now; `None` when no answer came within `timeout` (a
    /// real robot has none).
    fn fresh_truth(&self, timeout: Duration) -> Result<Option<[f64; 3]>, YardError>;
    /// Stop the robot and end the session (idempotent).
    fn close(&mut self);
}

/// The simulated Pioneer driven in this process: its physics runs on a thread of its own in
/// real time, commands take effect after its command delay and reports are as old as its
/// sensing delay, as over ARCOS; odometry integrates the reports' 15-bit counters as the
/// client does.
pub struct InProcessSim {
    sim: Arc<SimRobot>,
    physics: Option<JoinHandle<()>>,
    half_track_m: f64,
    tel: Mutex<(Telemetry, Option<(u16, u16)>)>,
    closed: bool,
}

impl InProcessSim {
    /// Start a simulated robot on `terrain` and open a session with it (motors enabled).
    pub fn start(terrain: &Terrain, cfg: SimConfig) -> Result<Self, crate::rollout::RolloutError> {
        let half_track_m = cfg.rover.half_track_m() as f64;
        let sim = SimRobot::new(terrain, cfg)?;
        let phys = sim.clone();
        let physics = std::thread::spawn(move || phys.run_physics());
        sim.open_session();
        let me = Self {
            sim,
            physics: Some(physics),
            half_track_m,
            tel: Mutex::new((Telemetry::default(), None)),
            closed: false,
        };
        // The first report, as a client waits for the first SIP after OPEN.
        let t0 = Instant::now();
        while me.sim.sensed().is_none() && t0.elapsed() < Duration::from_secs(1) {
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(me)
    }

    /// Take the newest report into the telemetry.
    fn refresh(&self) -> Option<Sip> {
        let (sip, truth, energy) = self.sim.sensed()?;
        let mut g = self.tel.lock().expect("telemetry lock");
        let (t, last) = &mut *g;
        if let Some((px, py)) = *last {
            t.odom_m[0] +=
                protocol::unwrap15(px, sip.x_raw) as f64 * protocol::p3at::DIST_CONV / 1000.0;
            t.odom_m[1] +=
                protocol::unwrap15(py, sip.y_raw) as f64 * protocol::p3at::DIST_CONV / 1000.0;
        }
        *last = Some((sip.x_raw, sip.y_raw));
        let now = Instant::now();
        t.sip = Some((now, sip));
        t.sips += 1;
        t.truth = Some((now, truth));
        t.plant_energy_j = Some(energy);
        Some(sip)
    }
}

impl Robot for InProcessSim {
    fn fresh_sip(&self) -> Result<Sip, YardError> {
        self.refresh().ok_or_else(|| YardError::SipTimeout {
            link: "in-process simulator".into(),
            after_ms: 0,
            detail: String::new(),
        })
    }

    fn telemetry(&self) -> Telemetry {
        self.tel.lock().expect("telemetry lock").0.clone()
    }

    fn velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError> {
        let h = self.half_track_m;
        self.sim
            .command((v_mps - w_rps * h) as f32, (v_mps + w_rps * h) as f32);
        Ok(())
    }

    fn fresh_truth(&self, _timeout: Duration) -> Result<Option<[f64; 3]>, YardError> {
        self.refresh();
        Ok(self
            .tel
            .lock()
            .expect("telemetry lock")
            .0
            .truth
            .map(|(_, p)| p))
    }

    fn close(&mut self) {
        if self.closed {
            return;
        }
        self.closed = true;
        self.sim.close_session();
        self.sim.shutdown();
        if let Some(h) = self.physics.take() {
            let _ = h.join();
        }
    }
}

impl Drop for InProcessSim {
    fn drop(&mut self) {
        self.close();
    }
}
