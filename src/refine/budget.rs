//! What an anytime plan may spend and what it has spent: a budget of wall time or of
//! wheel-steps ([`Budget`]), the running count against it, and the record of what was
//! screened at which fidelity (plan.json's `screening`).

use std::time::Instant;

use serde::{Deserialize, Serialize};

/// What the anytime plan may spend.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Budget {
    /// Wall time from the start of the plan (maps and D* included), s.
    WallS(f64),
    /// Wheel-steps simulated, coarse and fine alike (deterministic: the same plan on any
    /// machine and under any load).
    WheelSteps(u64),
}

impl std::fmt::Display for Budget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::WallS(s) => write!(f, "{s} s of wall time"),
            Self::WheelSteps(n) => write!(f, "{n} wheel-steps"),
        }
    }
}

/// What an anytime plan screened, and at what fidelity (plan.json's `screening`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Screening {
    /// The budget.
    pub budget: Option<Budget>,
    /// Step of the screening rollouts, s.
    pub dt_s: f32,
    /// Soil rows the screen rolled out under (1: the nominal soil).
    pub soil_rows: usize,
    /// Candidates screened at the coarse step, refinement populations included.
    pub screened: usize,
    /// Of them, prior draws.
    pub prior_draws: usize,
    /// Candidates rolled out at the plan's step (the ranking's candidates).
    pub fine: usize,
    /// Wheel-steps at the coarse step and at the plan's.
    pub coarse_wheel_steps: u64,
    /// Wheel-steps at the plan's step.
    pub fine_wheel_steps: u64,
    /// Wall time of the coarse rollouts, s.
    pub coarse_rollout_s: f64,
    /// Wall time of the whole plan, s.
    pub wall_s: f64,
}

/// What has been spent, against the budget.
pub(super) struct Spend {
    /// When the plan started.
    pub(super) t0: Instant,
    /// Wheel-steps simulated so far, coarse and fine.
    pub(super) steps: u64,
}

impl Spend {
    /// The share of `b` spent.
    pub(super) fn fraction(&self, b: Budget) -> f64 {
        match b {
            Budget::WallS(s) => self.t0.elapsed().as_secs_f64() / s,
            Budget::WheelSteps(n) => self.steps as f64 / n as f64,
        }
    }
}
