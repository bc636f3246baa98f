//! The rest of a drive predicted from where the rover stands: the rollouts of the path that
//! remains, under the learned soil and under the map's, and set beside what the rover then did.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::bumps::Bumps;
use crate::path::NamedPath;
use crate::rollout::cost;
use crate::rollout::{MovingStart, Outcome, Plant, RolloutResult};

/// A prediction of one rollout set: the mean over the soil samples that reached.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Predicted {
    /// Most common outcome.
    pub outcome: Outcome,
    /// Time, s.
    pub time_s: f64,
    /// Wheel energy, J.
    pub energy_j: f64,
}

/// The rest of the drive predicted from where the rover stood.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RestPrediction {
    /// Run time the prediction starts from, s: the instant its observations describe (the
    /// sample's time less the sensing latency the pose, the rims and the energy are old).
    pub at_t_s: f64,
    /// Distance driven by then, m.
    pub at_travel_m: f64,
    /// Wheel energy the robot had reported by then, J (where it reports it).
    pub at_energy_j: Option<f64>,
    /// Under the learned soil (posterior samples).
    pub learned: Predicted,
    /// Under the learned soil's posterior mean alone (every class at its mean; on the map's
    /// declared height error, the mean on every draw).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learned_at_mean: Option<Predicted>,
    /// Under the map's soil.
    pub on_map: Predicted,
}

/// What the rover did after a [`RestPrediction`], and how far each prediction was from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RestOutcome {
    /// The prediction.
    pub predicted: RestPrediction,
    /// Time the rover took from the prediction to the run's end, s.
    pub time_s: f64,
    /// Energy it spent, J (where the robot reports it).
    pub energy_j: Option<f64>,
    /// |learned - executed| / executed, time.
    pub learned_time_gap: f64,
    /// Same for the posterior mean's prediction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_time_gap: Option<f64>,
    /// Same for the map's prediction.
    pub map_time_gap: f64,
    /// |learned - executed| / executed, energy.
    pub learned_energy_gap: Option<f64>,
    /// Same for the posterior mean's prediction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mean_energy_gap: Option<f64>,
    /// Same for the map's prediction.
    pub map_energy_gap: Option<f64>,
}

impl RestOutcome {
    /// `p` set beside a run that ended at `end_t_s` with `end_energy_j` spent.
    pub fn new(p: &RestPrediction, end_t_s: f64, end_energy_j: Option<f64>) -> Self {
        let time_s = end_t_s - p.at_t_s;
        let energy_j = match (end_energy_j, p.at_energy_j) {
            (Some(b), Some(a)) => Some(b - a),
            _ => None,
        };
        let gap = |pred: f64, got: f64| (pred - got).abs() / got.abs().max(1e-9);
        Self {
            learned_time_gap: gap(p.learned.time_s, time_s),
            mean_time_gap: p.learned_at_mean.map(|m| gap(m.time_s, time_s)),
            map_time_gap: gap(p.on_map.time_s, time_s),
            learned_energy_gap: energy_j.map(|e| gap(p.learned.energy_j, e)),
            mean_energy_gap: p
                .learned_at_mean
                .and_then(|m| Some(gap(m.energy_j, energy_j?))),
            map_energy_gap: energy_j.map(|e| gap(p.on_map.energy_j, e)),
            predicted: p.clone(),
            time_s,
            energy_j,
        }
    }
}

/// The rollouts of `paths[0]` on `plant` under each of its soil samples, started as the rover
/// moves (`moving`), summarised as the ranking summarises a candidate ([`cost::rank`]: the
/// most common outcome, the means over the samples that reached); `None` when the path cannot
/// be rolled out.
pub fn predicted(
    plant: &Arc<Plant>,
    paths: &[NamedPath],
    moving: Option<MovingStart>,
) -> Option<Predicted> {
    let mut batch = crate::rollout::Batch::on(plant, paths).ok()?;
    batch.moving = moving;
    summarised(&batch.run_cpu(), paths, batch.n_samples)
}

/// [`predicted`] with the map's declared height error: soil sample k of the draws' table
/// rolled out on draw k ([`Bumps::roll_out`]).
pub fn predicted_on_bumps(
    bumps: &Bumps,
    paths: &[NamedPath],
    moving: Option<MovingStart>,
) -> Option<Predicted> {
    let rs = bumps.roll_out(paths, moving).ok()?;
    summarised(&rs, paths, rs.len() / paths.len().max(1))
}

/// The first path's summary over its `n` samples' rollouts `rs` (path-major).
fn summarised(rs: &[RolloutResult], paths: &[NamedPath], n: usize) -> Option<Predicted> {
    let names: Vec<String> = paths.iter().map(|p| p.name.clone()).collect();
    let (w, by) = (cost::CostWeights::default(), cost::RankBy::Mean);
    let s = cost::rank(rs, &names, n, w, by).into_iter().next()?;
    Some(Predicted {
        outcome: s.outcome,
        time_s: s.time_s as f64,
        energy_j: s.energy_j as f64,
    })
}
