//! What one rollout returns: how it ended and its totals (the kernel's final [`State`]).

use serde::{Deserialize, Serialize};

use super::kernel::types::{State, Totals, status};

/// How a rollout ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Reached the last waypoint.
    Reached,
    /// Stopped making progress (slip near 100%).
    Stuck,
    /// Lost all load on one side, the front or the rear.
    TipOver,
    /// Lateral demand beyond the soil's capacity.
    Slide,
    /// Drove into an obstacle or nodata cell.
    Obstacle,
    /// Left the map.
    OffMap,
    /// Ran out of time.
    Timeout,
    /// Ran faster than commanded for a whole stuck window: the wheels no longer hold it.
    Runaway,
}

impl Outcome {
    /// From a kernel status code.
    pub fn from_code(c: u32) -> Self {
        match c {
            status::REACHED => Self::Reached,
            status::STUCK => Self::Stuck,
            status::TIP_OVER => Self::TipOver,
            status::SLIDE => Self::Slide,
            status::OBSTACLE => Self::Obstacle,
            status::OFF_MAP => Self::OffMap,
            status::RUNAWAY => Self::Runaway,
            _ => Self::Timeout,
        }
    }
    /// Whether the rollout failed.
    pub fn failed(self) -> bool {
        self != Self::Reached
    }
    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Reached => "reached",
            Self::Stuck => "stuck",
            Self::TipOver => "tip-over",
            Self::Slide => "slide",
            Self::Obstacle => "obstacle",
            Self::OffMap => "off-map",
            Self::Timeout => "timeout",
            Self::Runaway => "runaway",
        }
    }
}

/// The result of one rollout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RolloutResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Simulated time, s.
    pub time_s: f32,
    /// Wheel energy (eq. 3), J.
    pub energy_j: f32,
    /// Path error (eq. 1-2), m s.
    pub path_error_ms: f32,
    /// Time-mean wheel slip ratio.
    pub mean_slip: f32,
    /// Distance lost to slip, m.
    pub slip_dist_m: f32,
    /// Distance travelled, m.
    pub dist_m: f32,
    /// Steps simulated.
    pub steps: u32,
    /// Peak wheel power, W.
    pub peak_power_w: f32,
}

impl From<&State> for RolloutResult {
    fn from(s: &State) -> Self {
        Self::from(&Totals::from(s))
    }
}

impl From<&Totals> for RolloutResult {
    fn from(s: &Totals) -> Self {
        Self {
            outcome: Outcome::from_code(s.status),
            time_s: s.t,
            energy_j: s.energy_j,
            path_error_ms: s.path_error_ms,
            mean_slip: if s.t > 0.0 { s.slip_time / s.t } else { 0.0 },
            slip_dist_m: s.slip_dist_m,
            dist_m: s.dist_m,
            steps: s.step,
            peak_power_w: s.peak_power_w,
        }
    }
}
