//! The drive's settings: the rover's follower (the one its rollouts ran), its wheel geometry
//! and limits, the slip window, and the controller they name.

use crate::control::follower::{FollowerSetup, Gains, SettingError};
use crate::control::{Controller, ControllerKind};
use crate::rollout::{BatchSpec, Rover};
use crate::yard::drive::error::DriveError;

/// Loop and controller settings: the rover (its follower is the one its rollouts ran, its
/// wheel geometry and limits), the follower under the controller's law as
/// [`Rover::follower_setup`] builds and checks it for the rollouts too, and the slip window.
#[derive(Clone, Debug)]
pub struct DriveConfig {
    /// Controller.
    pub controller: ControllerKind,
    /// The rover driven.
    pub rover: Rover,
    /// Its follower's gains and timing under the controller's law (the carrot's for the
    /// network and the person, whose observations the follower still makes).
    pub follower: FollowerSetup,
    /// Slip window, s (thesis: about 0.5 s).
    pub slip_dt_s: f64,
}

impl DriveConfig {
    /// The settings of `rover` driven by `controller`, its follower checked at the rollouts'
    /// step `dt_s` (the plan's) as a batch checks it.
    pub fn for_rover(
        rover: &Rover,
        controller: ControllerKind,
        dt_s: f32,
    ) -> Result<Self, SettingError> {
        let law = controller.law().unwrap_or_default();
        Ok(Self {
            controller,
            rover: rover.clone(),
            follower: rover.follower_setup(law, dt_s, rover.follower.spacing_m())?,
            slip_dt_s: 0.5,
        })
    }

    /// Loop rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rover.follower.rate_hz as f64
    }

    /// The follower's constants, as the rollouts' kernel has them.
    pub fn gains(&self) -> Gains {
        self.follower.gains
    }

    /// Time allowed for a path of `length_m`, s: the rollouts' budget
    /// ([`Rover::time_budget_s`]); a person gets an hour.
    pub fn time_budget_s(&self, length_m: f64) -> f64 {
        match self.controller {
            ControllerKind::Human => 3600.0,
            _ => self.rover.time_budget_s(length_m as f32) as f64,
        }
    }

    /// The controller these settings name: the follower for the carrot laws, `net` for the
    /// neural controller, `human` for a person; an error when the one it needs is missing.
    pub fn make_controller(
        &self,
        net: Option<crate::control::neural::Net>,
        human: Option<Box<dyn crate::control::human::HumanInput>>,
    ) -> Result<Box<dyn Controller>, DriveError> {
        use crate::control::{FollowerControl, human::HumanControl, neural::NeuralControl};
        let lim = self.rover.max_speed_mps;
        Ok(match (self.controller, net, human) {
            (ControllerKind::Carrot | ControllerKind::Adaptive, _, _) => Box::new(
                FollowerControl::new(self.follower.law, self.rover.half_track_m(), lim),
            ),
            (ControllerKind::Neural, Some(n), _) => Box::new(NeuralControl::new(
                n,
                self.rover.follower.cruise_speed_mps as f64,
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
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self::for_rover(
            &Rover::p3at(),
            ControllerKind::Carrot,
            BatchSpec::default().dt,
        )
        .expect("the p3at preset's follower is valid")
    }
}
