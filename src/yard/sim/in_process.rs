//! The simulated Pioneer driven in this process, as a [`Robot`]: the same delays as over
//! ARCOS and no link, for tests and tools that want the drive loop without a server.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::pose::Pose2;
use crate::terrain::Terrain;
use crate::yard::arcos::odometry::SipOdometry;
use crate::yard::error::YardError;
use crate::yard::robot::{Robot, RobotState, SimulatorTruth};
use crate::yard::sim::pioneer::{SimConfig, SimRobot};

/// What the simulated robot has reported.
#[derive(Default)]
struct Reported {
    odometry: SipOdometry,
    state: Option<RobotState>,
    truth: Option<Pose2>,
}

/// The simulated Pioneer driven in this process: its physics runs on a thread of its own in
/// real time, commands take effect after its command delay and reports are as old as its
/// sensing delay, as over ARCOS; odometry integrates the reports' 15-bit counters as the
/// client does.
pub struct InProcessSim {
    sim: Arc<SimRobot>,
    physics: Option<JoinHandle<()>>,
    half_track_m: f64,
    tel: Mutex<Reported>,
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
            tel: Mutex::default(),
            closed: false,
        };
        // The first report, as a client waits for the first SIP after OPEN.
        let t0 = Instant::now();
        while me.sim.sensed().is_none() && t0.elapsed() < Duration::from_secs(1) {
            std::thread::sleep(Duration::from_millis(5));
        }
        Ok(me)
    }

    /// Take the newest report.
    fn refresh(&self) -> Option<RobotState> {
        let (sip, truth, energy) = self.sim.sensed()?;
        let mut r = self.tel.lock().expect("telemetry lock");
        let state = RobotState {
            energy_j: Some(energy),
            ..r.odometry.read(Instant::now(), &sip)
        };
        r.state = Some(state);
        r.truth = Some(truth);
        Some(state)
    }
}

impl Robot for InProcessSim {
    fn state(&self) -> Result<RobotState, YardError> {
        self.refresh().ok_or_else(|| YardError::SipTimeout {
            link: "in-process simulator".into(),
            after_ms: 0,
            detail: String::new(),
        })
    }

    fn last_state(&self) -> Option<RobotState> {
        self.tel.lock().expect("telemetry lock").state
    }

    fn command_velocity(&self, v_mps: f64, w_rps: f64) -> Result<(), YardError> {
        let h = self.half_track_m;
        self.sim
            .command((v_mps - w_rps * h) as f32, (v_mps + w_rps * h) as f32);
        Ok(())
    }

    fn stop(&mut self) {
        self.close();
    }

    fn simulator(&self) -> Option<&dyn SimulatorTruth> {
        Some(self)
    }
}

impl SimulatorTruth for InProcessSim {
    fn true_pose(&self, _timeout: Duration) -> Result<Option<Pose2>, YardError> {
        self.refresh();
        Ok(self.tel.lock().expect("telemetry lock").truth)
    }
}

impl InProcessSim {
    /// Stop the robot and end the session (idempotent).
    pub fn close(&mut self) {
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
