//! The HFTA cost (thesis 3.2): a weighted average of normalised wheel energy (eq. 3) and path
//! error (eq. 1-2), with failures ranked last and soil-uncertainty risk (mean, CVaR 0.9,
//! failure probability) over each candidate's soil samples.

use serde::{Deserialize, Serialize};

use super::result::{Outcome, RolloutResult};

/// Cost given to a failed rollout, in units of the normalised cost (a typical successful
/// candidate costs about 1).
pub const FAIL_COST: f32 = 10.0;

/// Weights of the two HFTA terms; they are normalised to sum to 1.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct CostWeights {
    /// Weight of energy.
    pub energy: f32,
    /// Weight of path error.
    pub path_error: f32,
}

impl Default for CostWeights {
    fn default() -> Self {
        Self::energy_share(0.5)
    }
}

impl CostWeights {
    /// Energy weighted `energy`, path error `1 - energy` (the CLI's `--energy-weight`, the
    /// Python module's `energy_weight`).
    pub fn energy_share(energy: f32) -> Self {
        Self {
            energy,
            path_error: 1.0 - energy,
        }
    }
}

/// Statistic candidates are ranked on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum RankBy {
    /// Mean cost over soil samples.
    Mean,
    /// Conditional value at risk: mean of the worst 10% of sample costs.
    Cvar,
    /// Failure probability, then mean cost.
    Pfail,
}

/// What a candidate ranks on, lower first: the one ordering of the ranking's sort, the
/// refinement's elites and convergence, and a campaign's chosen path. Candidates that failed
/// in every soil sample come last; then the statistic `by` names, then a second one to break
/// ties (mean: CVaR; CVaR: mean; failure probability: mean cost).
///
/// ```
/// use hfta::rollout::cost::{RankBy, RankKey};
///
/// let safe = RankKey { all_failed: false, primary: 0.0, secondary: 1.3 }; // p_fail, cost
/// let risky = RankKey { all_failed: false, primary: 0.25, secondary: 0.9 };
/// assert!(safe < risky); // ranked by failure probability first, whatever the cost
/// let dead = RankKey { all_failed: true, primary: 1.0, secondary: 10.0 };
/// assert!(risky < dead);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RankKey {
    /// Failed in every sample.
    pub all_failed: bool,
    /// The statistic ranked on.
    pub primary: f32,
    /// The tie-breaker.
    pub secondary: f32,
}

impl RankKey {
    /// The key of `s` ranked by `by`.
    pub fn of(s: &Score, by: RankBy) -> Self {
        let (primary, secondary) = match by {
            RankBy::Mean => (s.cost_mean, s.cost_cvar90),
            RankBy::Cvar => (s.cost_cvar90, s.cost_mean),
            RankBy::Pfail => (s.p_fail, s.cost_mean),
        };
        Self {
            all_failed: s.p_fail >= 1.0,
            primary,
            secondary,
        }
    }

    /// Whether this key improves on `before` by at least `tol` in the first term where the
    /// two differ (a candidate that does not always fail improves on one that does by any
    /// margin); equal keys improve only at `tol` 0.
    pub fn improves_on(&self, before: &Self, tol: f32) -> bool {
        if self.all_failed != before.all_failed {
            return !self.all_failed;
        }
        let gain = if self.primary != before.primary {
            before.primary - self.primary
        } else {
            before.secondary - self.secondary
        };
        gain >= tol
    }
}

impl Eq for RankKey {}

impl PartialOrd for RankKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for RankKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.all_failed
            .cmp(&other.all_failed)
            .then(self.primary.total_cmp(&other.primary))
            .then(self.secondary.total_cmp(&other.secondary))
    }
}

/// One candidate's row of the ranking.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Score {
    /// 1-based rank.
    pub rank: usize,
    /// Candidate index.
    pub candidate: usize,
    /// Candidate name.
    pub name: String,
    /// Most common outcome over the samples.
    pub outcome: Outcome,
    /// Mean energy over successful samples (or over all if none succeeded), J.
    pub energy_j: f32,
    /// Mean path error, m s.
    pub path_error_ms: f32,
    /// Mean time, s.
    pub time_s: f32,
    /// Mean slip ratio.
    pub mean_slip: f32,
    /// Mean distance lost to slip, m.
    pub slip_dist_m: f32,
    /// Energy per metre travelled, J/m; absent (not NaN, which JSON would write as null)
    /// when it travelled under half a metre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub energy_per_m: Option<f32>,
    /// Mean HFTA cost over samples (failures count [`FAIL_COST`]).
    pub cost_mean: f32,
    /// CVaR 0.9 of the sample costs.
    pub cost_cvar90: f32,
    /// Share of samples that failed.
    pub p_fail: f32,
}

impl Score {
    /// The HFTA cost statistic ranking `by` orders on: CVaR 0.9 for `cvar`, else the mean
    /// (failure probability ranks on the mean once the probabilities tie).
    pub fn cost(&self, by: RankBy) -> f32 {
        match by {
            RankBy::Cvar => self.cost_cvar90,
            RankBy::Mean | RankBy::Pfail => self.cost_mean,
        }
    }

    /// Its [`RankKey`] ranked `by`.
    pub fn key(&self, by: RankBy) -> RankKey {
        RankKey::of(self, by)
    }
}

/// The normalisation references: medians of energy and path error over successful rollouts.
pub fn references(results: &[RolloutResult]) -> (f32, f32) {
    let med = |mut v: Vec<f32>| -> f32 {
        if v.is_empty() {
            return 1.0;
        }
        v.sort_by(f32::total_cmp);
        v[v.len() / 2].max(1e-3)
    };
    let ok: Vec<&RolloutResult> = results.iter().filter(|r| !r.outcome.failed()).collect();
    (
        med(ok.iter().map(|r| r.energy_j).collect()),
        med(ok.iter().map(|r| r.path_error_ms).collect()),
    )
}

/// The HFTA cost of one successful traversal (thesis 3.2): the weighted mean of its energy and
/// path error, each over its reference `refs` = (energy J, path error m s).
pub fn hfta_cost(energy_j: f32, path_error_ms: f32, refs: (f32, f32), w: CostWeights) -> f32 {
    let wsum = (w.energy + w.path_error).max(1e-9);
    (w.energy * energy_j / refs.0 + w.path_error * path_error_ms / refs.1) / wsum
}

/// Rank candidates from their rollouts (`results[c * samples + k]`), against the
/// [`references`] of these results.
pub fn rank(
    results: &[RolloutResult],
    names: &[String],
    samples: usize,
    w: CostWeights,
    by: RankBy,
) -> Vec<Score> {
    rank_with_refs(results, names, samples, w, by, references(results))
}

/// [`rank`] against given references (energy J, path error m s), so rankings of different
/// sets of rollouts compare (the refinement keeps those of its first iteration).
pub fn rank_with_refs(
    results: &[RolloutResult],
    names: &[String],
    samples: usize,
    w: CostWeights,
    by: RankBy,
    refs: (f32, f32),
) -> Vec<Score> {
    let cost = |r: &RolloutResult| -> f32 {
        if r.outcome.failed() {
            FAIL_COST
        } else {
            hfta_cost(r.energy_j, r.path_error_ms, refs, w)
        }
    };
    let mut scores: Vec<Score> = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let rs = &results[c * samples..(c + 1) * samples];
            let mut costs: Vec<f32> = rs.iter().map(cost).collect();
            costs.sort_by(|a, b| b.total_cmp(a));
            let tail = samples.div_ceil(10).max(1);
            let cvar = costs[..tail].iter().sum::<f32>() / tail as f32;
            let mean = costs.iter().sum::<f32>() / samples as f32;
            let ok: Vec<&RolloutResult> = rs.iter().filter(|r| !r.outcome.failed()).collect();
            let pool: Vec<&RolloutResult> = if ok.is_empty() {
                rs.iter().collect()
            } else {
                ok
            };
            let avg = |f: &dyn Fn(&RolloutResult) -> f32| {
                pool.iter().map(|r| f(r)).sum::<f32>() / pool.len() as f32
            };
            let outcome = most_common(rs);
            let dist = avg(&|r| r.dist_m);
            Score {
                rank: 0,
                candidate: c,
                name: name.clone(),
                outcome,
                energy_j: avg(&|r| r.energy_j),
                path_error_ms: avg(&|r| r.path_error_ms),
                time_s: avg(&|r| r.time_s),
                mean_slip: avg(&|r| r.mean_slip),
                slip_dist_m: avg(&|r| r.slip_dist_m),
                energy_per_m: (dist >= 0.5).then(|| avg(&|r| r.energy_j) / dist),
                cost_mean: mean,
                cost_cvar90: cvar,
                p_fail: rs.iter().filter(|r| r.outcome.failed()).count() as f32 / samples as f32,
            }
        })
        .collect();
    scores.sort_by(|a, b| {
        a.key(by)
            .cmp(&b.key(by))
            .then(a.candidate.cmp(&b.candidate))
    });
    for (k, s) in scores.iter_mut().enumerate() {
        s.rank = k + 1;
    }
    scores
}

/// The most common outcome of one candidate's samples `rs` (not empty); of outcomes as common,
/// one that did not fail, else the first seen. (A hash map's counts had left ties to its
/// random iteration order: the same rollouts could be labelled stuck in one run and tipped
/// over in the next.)
fn most_common(rs: &[RolloutResult]) -> Outcome {
    let mut counts: Vec<(Outcome, usize)> = Vec::with_capacity(4);
    for r in rs {
        match counts.iter_mut().find(|(o, _)| *o == r.outcome) {
            Some((_, n)) => *n += 1,
            None => counts.push((r.outcome, 1)),
        }
    }
    // `max_by_key` keeps the last of equal keys: reversed, that is the first seen.
    let (outcome, _) = *counts
        .iter()
        .rev()
        .max_by_key(|(o, n)| (*n, !o.failed()))
        .expect("one sample at least");
    outcome
}

/// The ranking as a text table.
pub fn table(scores: &[Score], samples: usize) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let risk = samples > 1;
    let _ = write!(
        s,
        "{:>4}  {:<14} {:<9} {:>10} {:>10} {:>8} {:>7} {:>8} {:>8}",
        "rank", "path", "outcome", "energy J", "err m*s", "time s", "slip", "J/m", "cost"
    );
    if risk {
        let _ = write!(s, " {:>8} {:>6}", "CVaR0.9", "P(fail)");
    }
    s.push('\n');
    for r in scores {
        let _ = write!(
            s,
            "{:>4}  {:<14} {:<9} {:>10.1} {:>10.2} {:>8.1} {:>7.3} {:>8} {:>8.3}",
            r.rank,
            r.name,
            r.outcome.name(),
            r.energy_j,
            r.path_error_ms,
            r.time_s,
            r.mean_slip,
            r.energy_per_m.map_or("-".into(), |e| format!("{e:.1}")),
            r.cost_mean
        );
        if risk {
            let _ = write!(s, " {:>8.3} {:>6.2}", r.cost_cvar90, r.p_fail);
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(outcome: Outcome, e: f32, d: f32) -> RolloutResult {
        RolloutResult {
            outcome,
            time_s: 10.0,
            energy_j: e,
            path_error_ms: d,
            mean_slip: 0.1,
            slip_dist_m: 0.1,
            dist_m: 5.0,
            steps: 500,
            peak_power_w: 1.0,
        }
    }

    #[test]
    fn references_are_the_medians_of_the_successful_rollouts() {
        let rs = [
            r(Outcome::Reached, 1.0, 1.0),
            r(Outcome::Reached, 2.0, 1.0),
            r(Outcome::Stuck, 100.0, 100.0),
            r(Outcome::Reached, 3.0, 1.0),
            r(Outcome::Reached, 4.0, 1.0),
            r(Outcome::Reached, 5.0, 1.0),
        ];
        assert_eq!(references(&rs), (3.0, 1.0));
        // A single sample's mean cost is the cost of its rollout at these references.
        let s = rank(
            &rs,
            &(0..6).map(|k| format!("c{k}")).collect::<Vec<_>>(),
            1,
            CostWeights::default(),
            RankBy::Mean,
        );
        let c4 = s.iter().find(|x| x.candidate == 4).unwrap();
        assert_eq!(
            c4.cost_mean,
            hfta_cost(4.0, 1.0, (3.0, 1.0), CostWeights::default())
        );
    }

    #[test]
    fn failures_rank_last_and_costs_order() {
        let res = vec![
            r(Outcome::Reached, 100.0, 2.0),
            r(Outcome::Stuck, 10.0, 0.1),
            r(Outcome::Reached, 50.0, 1.0),
        ];
        let names: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let s = rank(&res, &names, 1, CostWeights::default(), RankBy::Mean);
        assert_eq!(
            s.iter().map(|x| x.name.as_str()).collect::<Vec<_>>(),
            ["c", "a", "b"]
        );
        assert_eq!(s[2].outcome, Outcome::Stuck);
        assert_eq!(s[2].p_fail, 1.0);
    }

    #[test]
    fn cvar_takes_the_worst_tail() {
        let mut res = Vec::new();
        for k in 0..10 {
            res.push(r(
                if k == 0 {
                    Outcome::Slide
                } else {
                    Outcome::Reached
                },
                100.0,
                1.0,
            ));
        }
        let s = rank(
            &res,
            &["x".to_string()],
            10,
            CostWeights::default(),
            RankBy::Cvar,
        );
        assert_eq!(s[0].cost_cvar90, FAIL_COST);
        assert!((s[0].p_fail - 0.1).abs() < 1e-6);
        assert!((s[0].cost_mean - (FAIL_COST + 9.0) / 10.0).abs() < 1e-5);
    }

    #[test]
    fn the_most_common_outcome_breaks_ties_the_same_way_every_time() {
        use Outcome::*;
        let of = |os: &[Outcome]| {
            let rs: Vec<RolloutResult> = os.iter().map(|&o| r(o, 1.0, 1.0)).collect();
            let names = vec!["c".to_string()];
            rank(&rs, &names, os.len(), CostWeights::default(), RankBy::Mean)[0].outcome
        };
        // Two failures as common: the first seen, on every call (new hash maps each time
        // had iterated in a different order).
        for _ in 0..64 {
            assert_eq!(of(&[Stuck, TipOver, TipOver, Stuck]), Stuck);
            assert_eq!(of(&[TipOver, Stuck, Stuck, TipOver]), TipOver);
        }
        // As common as a failure, reaching wins; the more common wins outright.
        assert_eq!(of(&[Slide, Reached, Slide, Reached]), Reached);
        assert_eq!(of(&[Reached, Slide, Slide, Timeout]), Slide);
        assert_eq!(of(&[OffMap]), OffMap);
    }
}
