//! The drive's settings: the rover's follower (the one its rollouts ran), its wheel geometry
//! and limits, the slip window, and the controller they name.

use serde::{Deserialize, Serialize};

use crate::control::follower::{FollowerConfig, Gains};
use crate::control::{Controller, ControllerKind};
use crate::rollout::Rover;
use crate::yard::drive::error::DriveError;

/// Loop and controller settings: the rover's follower (the one its rollouts ran), its wheel
/// geometry and limits, and the slip window.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveConfig {
    /// Controller.
    pub controller: ControllerKind,
    /// The follower: carrot laws, speed schedule, goal tolerance and the loop rate.
    pub follower: FollowerConfig,
    /// Slip window, s (thesis: about 0.5 s).
    pub slip_dt_s: f64,
    /// Half the distance between the left and right wheels, m.
    pub half_track_m: f32,
    /// Wheel speed limit, m/s.
    pub max_wheel_mps: f32,
    /// Yaw-rate command limit, rad/s.
    pub max_yaw_rate_rps: f32,
}

impl DriveConfig {
    /// The settings of `rover` driven by `controller`.
    pub fn for_rover(rover: &Rover, controller: ControllerKind) -> Self {
        Self {
            controller,
            follower: rover.follower.clone(),
            slip_dt_s: 0.5,
            half_track_m: rover.half_track_m(),
            max_wheel_mps: rover.max_speed_mps,
            max_yaw_rate_rps: rover.max_yaw_rate_dps.to_radians(),
        }
    }

    /// Loop rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.follower.rate_hz as f64
    }

    /// The controller these settings name: the follower for the carrot laws, `net` for the
    /// neural controller, `human` for a person; an error when the one it needs is missing.
    pub fn make_controller(
        &self,
        net: Option<crate::control::neural::Net>,
        human: Option<Box<dyn crate::control::human::HumanInput>>,
    ) -> Result<Box<dyn Controller>, DriveError> {
        use crate::control::{FollowerControl, human::HumanControl, neural::NeuralControl};
        let lim = self.max_wheel_mps;
        Ok(match (self.controller, net, human) {
            (ControllerKind::Carrot | ControllerKind::Adaptive, _, _) => {
                Box::new(FollowerControl::new(
                    self.controller == ControllerKind::Adaptive,
                    self.half_track_m,
                    lim,
                ))
            }
            (ControllerKind::Neural, Some(n), _) => Box::new(NeuralControl::new(
                n,
                self.follower.cruise_speed_mps as f64,
                lim as f64,
            )),
            (ControllerKind::Human, _, Some(h)) => Box::new(HumanControl::new(h, lim as f64)),
            (ControllerKind::Neural, None, _) => {
                return Err(DriveError::Setup(
                    "the neural controller needs a network (train one with `hfta train`)".into(),
                ));
            }
            (ControllerKind::Human, _, None) => {
                return Err(DriveError::Setup(
                    "the human controller needs an input device".into(),
                ));
            }
        })
    }

    /// The follower's constants for a path resampled at the follower's spacing.
    pub fn gains(&self) -> Gains {
        Gains::new(
            &self.follower,
            self.controller == ControllerKind::Adaptive,
            self.max_yaw_rate_rps,
            self.follower.spacing_m(),
        )
    }
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self::for_rover(&Rover::p3at(), ControllerKind::Carrot)
    }
}
