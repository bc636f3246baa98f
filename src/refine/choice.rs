//! How a plan is refined, as a user asks for it: the one-shot candidates followed by the
//! cross-entropy iterations ([`super::plan`]), or the anytime plan within a budget of wall time
//! or wheel-steps ([`super::anytime::plan`]). `hfta plan`'s flags and the Python module's
//! keywords fill one [`RefineAsk`]; [`RefineAsk::resolve`] turns it into a [`Refinement`] and
//! [`Refinement::plan`] plans with it, so both front ends plan the same way.

use crate::pipeline::{PipelineError, PlanOutcome, PlanRequest};
use crate::plan::PlanError;
use crate::rollout::backend::Backend;
use crate::terrain::Terrain;

use super::anytime::{AnytimeParams, Budget, Screening};
use super::{IterationStats, RefineBudget, RefineParams};

/// What a user asks of a plan's refinement (every `None` at its default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineAsk {
    /// One-shot candidates (the first follows the D* path).
    pub candidates: usize,
    /// Seed of the perturbations (and of the refinement's draws).
    pub seed: u64,
    /// Soil samples per candidate.
    pub soil_samples: usize,
    /// Iterations, the one-shot plan included (1: none).
    pub iterations: usize,
    /// Candidates per refining iteration.
    pub population: Option<usize>,
    /// Best candidates the sampling distribution is fitted to.
    pub elites: Option<usize>,
    /// Rollouts in all, split evenly over the iterations.
    pub budget: Option<usize>,
    /// An anytime plan within this much wall time, s (maps and D* included).
    pub time_budget_s: Option<f64>,
    /// An anytime plan within this many wheel-steps.
    pub step_budget: Option<u64>,
}

impl RefineAsk {
    /// The one-shot plan of `candidates` candidates of seed `seed` under `soil_samples` soil
    /// samples, unrefined.
    pub fn one_shot(candidates: usize, seed: u64, soil_samples: usize) -> Self {
        Self {
            candidates,
            seed,
            soil_samples,
            iterations: 1,
            population: None,
            elites: None,
            budget: None,
            time_budget_s: None,
            step_budget: None,
        }
    }

    /// The refinement asked for: an anytime plan when a time or step budget is given (the
    /// time budget first), else the cross-entropy iterations; an error names the setting that
    /// is out of range.
    pub fn resolve(&self) -> Result<Refinement, PlanError> {
        let budget = match (self.time_budget_s, self.step_budget) {
            (Some(s), _) => Some(Budget::WallS(s)),
            (None, Some(n)) => Some(Budget::WheelSteps(n)),
            (None, None) => None,
        };
        if let Some(b) = budget {
            let mut ap = AnytimeParams::new(b);
            ap.seed = self.seed;
            ap.population = self.population.unwrap_or(ap.population);
            ap.elites = self.elites.unwrap_or(ap.elites);
            ap.promote = ap.promote.min(ap.population);
            ap.check()?;
            return Ok(Refinement::Anytime(ap));
        }
        let (first, rp) = RefineBudget {
            candidates: self.candidates,
            iterations: self.iterations,
            population: self.population,
            elites: self.elites,
            budget: self.budget,
            seed: self.seed,
        }
        .resolve(self.soil_samples)?;
        Ok(Refinement::Cem { first, rp })
    }
}

/// How a plan is refined, resolved ([`RefineAsk::resolve`]).
#[derive(Clone, Copy, Debug)]
pub enum Refinement {
    /// The one-shot candidates, then the cross-entropy iterations.
    Cem {
        /// One-shot candidates.
        first: usize,
        /// The iterations' knobs.
        rp: RefineParams,
    },
    /// The anytime plan.
    Anytime(AnytimeParams),
}

/// A plan and what its refinement did.
pub struct RefinedPlan {
    /// The plan: maps, candidates, rollouts and the ranking of everything rolled out.
    pub outcome: PlanOutcome,
    /// One line per iteration (the one-shot plan's first).
    pub iterations: Vec<IterationStats>,
    /// What an anytime plan screened (`None` for the cross-entropy iterations).
    pub screening: Option<Screening>,
}

impl Refinement {
    /// The one-shot candidates the plan's request should ask for (an anytime plan draws its
    /// own, so `asked` passes through).
    pub fn first_candidates(&self, asked: usize) -> usize {
        match self {
            Self::Cem { first, .. } => *first,
            Self::Anytime(_) => asked,
        }
    }

    /// A line saying what is planned: `512 candidates`, `an anytime plan within 0.2 s of wall
    /// time`.
    pub fn describe(&self, req: &PlanRequest) -> String {
        match self {
            Self::Anytime(ap) => format!("an anytime plan within {}", ap.budget),
            Self::Cem { .. } => format!("{} candidates", req.plan.perturb.count),
        }
    }

    /// Plan `req` on `t` with this refinement (`req`'s candidate count is the one-shot plan's:
    /// [`Self::first_candidates`]).
    pub fn plan(
        &self,
        t: &Terrain,
        req: &PlanRequest,
        backend: &mut Backend,
        progress: &mut dyn FnMut(&str, usize, usize),
    ) -> Result<RefinedPlan, PipelineError> {
        Ok(match self {
            Self::Cem { rp, .. } => {
                let (outcome, iterations) = super::plan(t, req, rp, backend, progress)?;
                RefinedPlan {
                    outcome,
                    iterations,
                    screening: None,
                }
            }
            Self::Anytime(ap) => {
                let (outcome, iterations, s) = super::anytime::plan(t, req, ap, backend, progress)?;
                RefinedPlan {
                    outcome,
                    iterations,
                    screening: Some(s),
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_time_budget_makes_an_anytime_plan_and_caps_the_promotions() {
        let ask = RefineAsk {
            time_budget_s: Some(0.5),
            population: Some(8),
            ..RefineAsk::one_shot(512, 3, 1)
        };
        let Refinement::Anytime(ap) = ask.resolve().unwrap() else {
            panic!("a time budget is an anytime plan");
        };
        assert_eq!(ap.budget, Budget::WallS(0.5));
        assert_eq!((ap.seed, ap.population, ap.promote), (3, 8, 8));
    }

    #[test]
    fn a_rollout_budget_splits_over_iterations_and_samples() {
        let ask = RefineAsk {
            iterations: 4,
            budget: Some(2048),
            ..RefineAsk::one_shot(512, 1, 2)
        };
        let Refinement::Cem { first, rp } = ask.resolve().unwrap() else {
            panic!("no time budget: the cross-entropy iterations");
        };
        // 2048 rollouts / (4 iterations x 2 samples) = 256 per iteration.
        assert_eq!((first, rp.population, rp.iterations), (256, 256, 4));
        let e = RefineAsk {
            budget: Some(3),
            ..ask
        }
        .resolve()
        .unwrap_err();
        assert!(e.to_string().contains("2 or more candidates"), "{e}");
    }

    #[test]
    fn a_zero_time_budget_is_refused() {
        let ask = RefineAsk {
            time_budget_s: Some(0.0),
            ..RefineAsk::one_shot(64, 1, 1)
        };
        assert!(ask.resolve().is_err());
    }
}
