//! The switching rule of a re-ranking: whether the best fresh candidate beats the remainder of
//! the path being driven by enough to leave it (hysteresis against the posterior's noise).

use crate::rollout::RolloutResult;
use crate::rollout::cost::{RankBy, Score};

/// How much less often the new path must fail, alone, to justify a switch.
pub const SAFER_BY: f32 = 0.25;

/// Whether `best` (with its rollouts `best_rs`, one per posterior soil sample) should replace
/// the remainder `rem` (`rem_rs`, the same samples in the same order: sample `k` is one soil
/// table row for both, so the two are compared pair by pair). It should when it fails at least
/// [`SAFER_BY`] less often, or when it fails no more often, costs no more (by `by`), spends
/// `margin` less energy on the mean, and spends `margin` less in every sample in which the
/// remainder reached (and reaches there itself): a saving that only some of the posterior's
/// grounds promise is within what the posterior does not know. `Ok` with the reason to switch,
/// `Err` with the reason to hold.
pub fn judge(
    best: &Score,
    best_rs: &[RolloutResult],
    rem: &Score,
    rem_rs: &[RolloutResult],
    margin: f32,
    by: RankBy,
) -> Result<String, String> {
    let (cb, cr) = (best.cost(by), rem.cost(by));
    let (eb, er) = (best.energy_j, rem.energy_j);
    if best.p_fail + SAFER_BY <= rem.p_fail {
        return Ok(format!(
            "{} fails in {:.0}% of the posterior's grounds against the remainder's {:.0}%",
            best.name,
            100.0 * best.p_fail,
            100.0 * rem.p_fail
        ));
    }
    let hold = |why: String| {
        Err(format!(
            "the remainder holds: {er:.1} J, cost {cr:.3}, p_fail {:.2} against the best fresh \
             {eb:.1} J, {cb:.3}, {:.2}: {why}",
            rem.p_fail, best.p_fail
        ))
    };
    let pct = 100.0 * margin;
    if best.p_fail > rem.p_fail {
        return hold("it fails more often".into());
    }
    if cb > cr {
        return hold("it costs more".into());
    }
    if eb > er * (1.0 - margin) {
        return hold(format!("a switch needs {pct:.0}% less energy"));
    }
    let short = best_rs
        .iter()
        .zip(rem_rs)
        .filter(|(_, r)| !r.outcome.failed())
        .filter(|(b, r)| b.outcome.failed() || b.energy_j > r.energy_j * (1.0 - margin))
        .count();
    if short > 0 {
        return hold(format!(
            "in {short} of {} soil samples it saves less than {pct:.0}%",
            rem_rs.len()
        ));
    }
    Ok(format!(
        "{} costs {cb:.3} against the remainder's {cr:.3} (p_fail {:.2} / {:.2}), saving {:.1} J, \
         {pct:.0}% or more in every soil sample",
        best.name,
        best.p_fail,
        rem.p_fail,
        er - eb
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::cost::{self, CostWeights};
    use crate::rollout::{Outcome, RolloutResult};

    fn run(energy_j: f32, outcome: Outcome) -> RolloutResult {
        RolloutResult {
            outcome,
            energy_j,
            time_s: 10.0,
            path_error_ms: 0.1,
            mean_slip: 0.1,
            slip_dist_m: 0.1,
            dist_m: 3.0,
            steps: 200,
            peak_power_w: 20.0,
        }
    }

    /// Scores of the remainder and a fresh path over the same samples, ranked together.
    fn judged(rem: &[RolloutResult], fresh: &[RolloutResult]) -> Result<String, String> {
        let n = rem.len();
        let all: Vec<RolloutResult> = rem.iter().chain(fresh).cloned().collect();
        let names = ["rest".to_string(), "fresh".to_string()];
        let mut s = cost::rank(&all, &names, n, CostWeights::default(), RankBy::Mean);
        s.sort_by_key(|x| x.candidate);
        judge(&s[1], fresh, &s[0], rem, 0.1, RankBy::Mean)
    }

    #[test]
    fn a_saving_every_sample_promises_switches() {
        let r = Outcome::Reached;
        let rem = [run(100.0, r), run(120.0, r), run(80.0, r)];
        let fresh = [run(85.0, r), run(100.0, r), run(70.0, r)];
        let why = judged(&rem, &fresh).expect("15-17% less in every sample");
        assert!(why.contains("every soil sample"), "{why}");
    }

    #[test]
    fn a_saving_on_the_mean_that_one_sample_denies_holds() {
        let r = Outcome::Reached;
        // 20% less on the mean, but in the third sample only 5% less.
        let rem = [run(100.0, r), run(120.0, r), run(80.0, r)];
        let fresh = [run(70.0, r), run(85.0, r), run(76.0, r)];
        let why = judged(&rem, &fresh).expect_err("one sample saves 5%");
        assert!(why.contains("in 1 of 3 soil samples"), "{why}");
    }

    #[test]
    fn failing_less_often_switches_and_more_often_holds() {
        let (r, s) = (Outcome::Reached, Outcome::Stuck);
        let rem = [run(100.0, s), run(100.0, s), run(100.0, r), run(100.0, r)];
        let fresh = [run(130.0, r), run(130.0, r), run(130.0, r), run(130.0, r)];
        assert!(judged(&rem, &fresh).is_ok(), "half the failures: safer");
        let why = judged(&fresh, &rem).expect_err("more failures");
        assert!(why.contains("fails more often"), "{why}");
    }
}
