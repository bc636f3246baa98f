//! The time-step study: the hfta-512 candidates rolled out at several `dt` against the finest
//! as the reference, per rollout, so the default `dt` is the largest that changes nothing a
//! ranking would see.
//!
//! Per dt: the relative difference of energy and of path error from the reference, rollout by
//! rollout (median and 95th percentile over the rollouts that reached the goal at both dt),
//! and the share of rollouts with the same outcome. A dt passes when both medians are within
//! [`MAX_MEDIAN_REL`], both 95th percentiles within [`MAX_P95_REL`] and at least
//! [`MIN_SAME_OUTCOME`] of the outcomes agree.

use serde::Serialize;

use crate::path::NamedPath;
use crate::rollout::backend::Backend;
use crate::rollout::{Batch, BatchSpec, Outcome, RolloutError, RolloutResult, Rover};
use crate::terrain::Terrain;

/// The most a dt may move the median rollout's energy or path error.
pub const MAX_MEDIAN_REL: f64 = 0.01;
/// The most a dt may move the 95th-percentile rollout's energy or path error.
pub const MAX_P95_REL: f64 = 0.05;
/// The least share of rollouts whose outcome a dt may not change.
pub const MIN_SAME_OUTCOME: f64 = 0.99;
/// Below these the difference is taken relative to the floor instead (a straight path's path
/// error is near zero): 1 J of energy, 0.05 m s of path error.
pub const FLOOR_ENERGY_J: f64 = 1.0;
/// See [`FLOOR_ENERGY_J`].
pub const FLOOR_PATH_ERROR_MS: f64 = 0.05;

/// Median and 95th percentile.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Spread {
    /// 50th percentile.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Spread {
    /// Nearest-rank percentiles of `v` (zero for no values).
    pub fn of(mut v: Vec<f64>) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let at = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Self {
            median: at(0.5),
            p95: at(0.95),
        }
    }
}

/// One dt against the reference.
#[derive(Clone, Debug, Serialize)]
pub struct DtRow {
    /// Time step, s.
    pub dt_s: f32,
    /// Wall time of the rollouts, s.
    pub wall_s: f64,
    /// Relative difference of energy from the reference.
    pub energy_rel: Spread,
    /// Relative difference of path error from the reference.
    pub path_error_rel: Spread,
    /// Share of rollouts with the reference's outcome.
    pub same_outcome: f64,
    /// Rollouts compared for energy and path error (reached at both dt).
    pub compared: usize,
    /// Within every bound.
    pub passes: bool,
}

/// The whole study.
#[derive(Clone, Debug, Serialize)]
pub struct DtStudy {
    /// The reference (finest) dt, s.
    pub reference_dt_s: f32,
    /// Wall time of the reference rollouts, s.
    pub reference_wall_s: f64,
    /// Rollouts per dt.
    pub rollouts: usize,
    /// One row per dt, finest first.
    pub rows: Vec<DtRow>,
    /// The largest dt that passes, if any.
    pub largest_passing_dt_s: Option<f32>,
}

/// Roll `paths` out at `reference_dt` and at each of `dts` on `backend` and compare.
pub fn study(
    t: &Terrain,
    rover: &Rover,
    paths: &[NamedPath],
    reference_dt: f32,
    dts: &[f32],
    backend: &mut Backend,
) -> Result<DtStudy, RolloutError> {
    let mut run = |dt: f32| -> Result<(Vec<RolloutResult>, f64), RolloutError> {
        let spec = BatchSpec {
            dt,
            ..Default::default()
        };
        let b = Batch::new(t, rover, paths, &spec)?;
        let t0 = std::time::Instant::now();
        let (r, _) = backend.run(&b, &mut |_, _| {})?;
        Ok((r, t0.elapsed().as_secs_f64()))
    };
    let (reference, reference_wall_s) = run(reference_dt)?;
    let mut rows = Vec::new();
    for &dt in dts {
        let (r, wall_s) = run(dt)?;
        rows.push(compare(dt, wall_s, &reference, &r));
    }
    let largest_passing_dt_s = rows
        .iter()
        .filter(|r| r.passes)
        .map(|r| r.dt_s)
        .max_by(f32::total_cmp);
    Ok(DtStudy {
        reference_dt_s: reference_dt,
        reference_wall_s,
        rollouts: paths.len(),
        rows,
        largest_passing_dt_s,
    })
}

/// One dt's results against the reference's, rollout by rollout.
pub fn compare(dt_s: f32, wall_s: f64, reference: &[RolloutResult], r: &[RolloutResult]) -> DtRow {
    let rel =
        |a: f32, b: f32, floor: f64| (a as f64 - b as f64).abs() / (b as f64).abs().max(floor);
    let same = reference
        .iter()
        .zip(r)
        .filter(|(a, b)| a.outcome == b.outcome)
        .count();
    let both: Vec<(&RolloutResult, &RolloutResult)> = reference
        .iter()
        .zip(r)
        .filter(|(a, b)| a.outcome == Outcome::Reached && b.outcome == Outcome::Reached)
        .collect();
    let energy_rel = Spread::of(
        both.iter()
            .map(|(a, b)| rel(b.energy_j, a.energy_j, FLOOR_ENERGY_J))
            .collect(),
    );
    let path_error_rel = Spread::of(
        both.iter()
            .map(|(a, b)| rel(b.path_error_ms, a.path_error_ms, FLOOR_PATH_ERROR_MS))
            .collect(),
    );
    let same_outcome = same as f64 / reference.len().max(1) as f64;
    let passes = energy_rel.median <= MAX_MEDIAN_REL
        && path_error_rel.median <= MAX_MEDIAN_REL
        && energy_rel.p95 <= MAX_P95_REL
        && path_error_rel.p95 <= MAX_P95_REL
        && same_outcome >= MIN_SAME_OUTCOME;
    DtRow {
        dt_s,
        wall_s,
        energy_rel,
        path_error_rel,
        same_outcome,
        compared: both.len(),
        passes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let s = Spread::of((1..=100).map(f64::from).collect());
        assert_eq!((s.median, s.p95), (50.0, 95.0));
        let s = Spread::of(vec![3.0, 1.0, 2.0]);
        assert_eq!((s.median, s.p95), (2.0, 3.0));
        assert_eq!(Spread::of(vec![]), Spread::default());
    }
}
