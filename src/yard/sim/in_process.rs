//! The simulated Pioneer driven in this process, as a [`Robot`]: the same delays as over
//! ARCOS and no link, for tests and tools that want the drive loop without a server.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::terrain::Terrain;
use crate::yard::arcos::protocol::{self, Sip};
use crate::yard::error::YardError;
use crate::yard::robot::{Robot, Telemetry};
use crate::yard::sim::pioneer::{SimConfig, SimRobot};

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
