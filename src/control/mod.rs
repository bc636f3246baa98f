//! Controllers: the carrot and adaptive carrot follower shared by the rollouts and the yard
//! (thesis 3.1.2.3, 4.2), the human at the joystick (5.2.3.1) and the slip-control neural
//! network learned from the human's runs (4.4, 6.5), all behind [`Controller`], the one thing
//! the drive loop calls each cycle.

pub mod follower;
pub mod human;
pub mod key;
pub mod neural;
pub mod setting;
pub mod timing;

use serde::{Deserialize, Serialize};

/// Which controller drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum ControllerKind {
    /// Fixed-radius carrot following (eq. 5).
    Carrot,
    /// Adaptive carrot following, radius alpha |v| (eq. 6).
    Adaptive,
    /// The slip-control neural network (thesis 4.4), trained by `hfta train`.
    Neural,
    /// A person with a gamepad or the keyboard, watching the driver's view (thesis 5.2.3.1).
    Human,
}

impl From<follower::Law> for ControllerKind {
    fn from(law: follower::Law) -> Self {
        match law {
            follower::Law::Carrot => Self::Carrot,
            follower::Law::Adaptive => Self::Adaptive,
        }
    }
}

impl ControllerKind {
    /// The follower's law this controller drives by; `None` for the network and the human.
    pub fn law(self) -> Option<follower::Law> {
        match self {
            Self::Carrot => Some(follower::Law::Carrot),
            Self::Adaptive => Some(follower::Law::Adaptive),
            Self::Neural | Self::Human => None,
        }
    }
}

/// What a controller knows at one cycle: the follower's reading of the sensed pose against the
/// path (the carrot, the body command of its speed schedule, the stop rule) and the slip over
/// the slip window (eq. 4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Observation {
    /// Run time, s.
    pub t_s: f64,
    /// Heading error to the carrot, rad.
    pub phi_rad: f64,
    /// The follower's body speed command, m/s.
    pub v_cmd_mps: f64,
    /// The follower's yaw-rate command, rad/s.
    pub w_cmd_rps: f64,
    /// The follower's stop rule fired: the rover is at the goal.
    pub arrived: bool,
    /// |sigma| over the slip window, m.
    pub slip_mag_m: f64,
    /// Direction of the slip relative to the heading, rad.
    pub slip_yaw_rad: f64,
}

/// A controller's answer for one cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Decision {
    /// Left and right wheel speeds, m/s.
    pub wheels_mps: [f64; 2],
    /// Driving is enabled (the human's trigger; always true for the autonomous controllers).
    pub enabled: bool,
    /// The controller ends the run (the human quit, or a script ran out).
    pub quit: bool,
}

/// Something that picks the wheel speeds each cycle of the drive loop.
pub trait Controller {
    /// Which controller this is (for the log and the metrics).
    fn kind(&self) -> ControllerKind;
    /// The wheel speeds for this cycle.
    fn decide(&mut self, obs: &Observation) -> Decision;
    /// The last wheel command given, m/s (the drive loop holds, then fades it, while the pose
    /// source has no fix; before the first decision the controller's starting command).
    fn last_wheels_mps(&self) -> [f64; 2];
}

/// The autonomous follower (carrot or adaptive carrot): the follower's body command as wheel
/// speeds, as the rollouts apply it ([`follower::side_speeds`]).
#[derive(Clone, Debug)]
pub struct FollowerControl {
    kind: ControllerKind,
    half_track_m: f32,
    max_wheel_mps: f32,
    last: [f64; 2],
}

impl FollowerControl {
    /// The follower under `law` for wheels `half_track_m` from the centre, limited to
    /// `max_wheel_mps`.
    pub fn new(law: follower::Law, half_track_m: f32, max_wheel_mps: f32) -> Self {
        Self {
            kind: ControllerKind::from(law),
            half_track_m,
            max_wheel_mps,
            last: [0.0; 2],
        }
    }
}

impl Controller for FollowerControl {
    fn kind(&self) -> ControllerKind {
        self.kind
    }

    fn decide(&mut self, obs: &Observation) -> Decision {
        let (l, r) = follower::side_speeds(
            obs.v_cmd_mps as f32,
            obs.w_cmd_rps as f32,
            self.half_track_m,
            self.max_wheel_mps,
        );
        self.last = [l as f64, r as f64];
        Decision {
            wheels_mps: self.last,
            enabled: true,
            quit: false,
        }
    }

    fn last_wheels_mps(&self) -> [f64; 2] {
        self.last
    }
}
