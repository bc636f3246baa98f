//! The simulated robot's physics thread, watched: a thread that dies (a panic, or a return
//! before [`SimRobot::shutdown`]) shuts the robot down, so every session ends, and says why,
//! so that `hfta sim-robot` exits with the error instead of listening on as a zombie whose
//! sessions all close at once.

use std::sync::Arc;
use std::thread::JoinHandle;

use crate::yard::sim::pioneer::SimRobot;

/// How the physics thread died.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsDied {
    /// It panicked.
    #[error("the simulator's physics thread panicked: {0}")]
    Panicked(String),
    /// It returned while no shutdown had been asked for.
    #[error("the simulator's physics thread ended without a shutdown")]
    Ended,
}

/// The running physics thread of one robot.
pub struct PhysicsThread {
    handle: JoinHandle<()>,
    robot: Arc<SimRobot>,
}

/// Run `robot`'s physics in real time on a thread of its own.
pub fn spawn(robot: &Arc<SimRobot>) -> PhysicsThread {
    let phys = robot.clone();
    spawn_running(robot, move || phys.run_physics())
}

/// Run `body` as `robot`'s physics thread (what [`spawn`] runs: [`SimRobot::run_physics`]).
pub fn spawn_running(robot: &Arc<SimRobot>, body: impl FnOnce() + Send + 'static) -> PhysicsThread {
    PhysicsThread {
        handle: std::thread::spawn(body),
        robot: robot.clone(),
    }
}

impl PhysicsThread {
    /// Wait for the thread to end: `Ok` when it ended on a shutdown, else how it died. Either
    /// way the robot is shut down when this returns, so the sessions it served end.
    pub fn join(self) -> Result<(), PhysicsDied> {
        let ended = self.handle.join();
        let asked = self.robot.stopping();
        self.robot.shutdown();
        match ended {
            Err(payload) => Err(PhysicsDied::Panicked(panic_text(&*payload))),
            Ok(()) if asked => Ok(()),
            Ok(()) => Err(PhysicsDied::Ended),
        }
    }
}

/// A panic's message, where it has one.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    match (
        payload.downcast_ref::<&str>(),
        payload.downcast_ref::<String>(),
    ) {
        (Some(s), _) => s.to_string(),
        (_, Some(s)) => s.clone(),
        _ => "(no message)".into(),
    }
}
