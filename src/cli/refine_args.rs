//! The refinement's flags of `hfta plan` (the cross-entropy iterations, or the anytime plan's
//! budget) and what it prints and draws.

use std::path::{Path, PathBuf};

use anyhow::Context;

use hfta::refine::IterationStats;
use hfta::refine::anytime::Screening;
use hfta::refine::choice::{RefineAsk, Refinement};
use hfta::viz::figures;

/// How `hfta plan` refines its candidates.
#[derive(clap::Args, Debug)]
pub struct RefineArgs {
    /// Iterations of the refinement, the one-shot candidates included (1: none): each next
    /// one draws --population candidates from a kernel density estimate over the shapes of
    /// the best so far that beat the D* path (cross-entropy method), smooths and rolls them
    /// out.
    #[arg(long, value_parser = super::numbers::count(1, 64), default_value_t = 1)]
    pub iterations: usize,
    /// Candidates per refining iteration (default: --candidates; 64 for an anytime plan).
    #[arg(long, value_parser = super::numbers::candidates())]
    pub population: Option<usize>,
    /// Best candidates the distribution is fitted to (default: a sixteenth of the population;
    /// 8 for an anytime plan).
    #[arg(long, value_parser = super::numbers::count(1, hfta::plan::MAX_CANDIDATES as u64))]
    pub elites: Option<usize>,
    /// Rollouts in all, split evenly over the iterations (sets --candidates and
    /// --population to budget / (iterations x soil samples)).
    #[arg(long, value_parser = super::numbers::count(2, hfta::rollout::MAX_ROLLOUTS as u64))]
    pub budget: Option<usize>,
    /// An anytime plan: the best path found within this many seconds of wall time (maps and
    /// D* included). The prior is screened at a coarse step, its best rolled out at the
    /// plan's, then refined while the time lasts (replaces --candidates and --iterations).
    #[arg(long, value_parser = super::numbers::positive::<f64>(86_400.0), conflicts_with_all = ["iterations", "budget", "step_budget"])]
    pub time_budget: Option<f64>,
    /// The anytime plan with a budget of wheel-steps instead (the same plan on any machine).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1 << 50), conflicts_with_all = ["iterations", "budget"])]
    pub step_budget: Option<u64>,
    /// Best cost against rollouts spent (or wall time, for an anytime plan), when refining
    /// (default: `STEM-refine.png` beside --out).
    #[arg(long)]
    pub refine_png: Option<PathBuf>,
}

impl RefineArgs {
    /// The refinement of a plan of `candidates` one-shot candidates (seed `seed`) under
    /// `samples` soil samples.
    pub fn resolve(
        &self,
        candidates: usize,
        seed: u64,
        samples: usize,
    ) -> anyhow::Result<Refinement> {
        let ask = RefineAsk {
            iterations: self.iterations,
            population: self.population,
            elites: self.elites,
            budget: self.budget,
            time_budget_s: self.time_budget,
            step_budget: self.step_budget,
            ..RefineAsk::one_shot(candidates, seed, samples)
        };
        let what = match (self.time_budget, self.step_budget) {
            (None, None) => format!("--budget {}", self.budget.unwrap_or_default()),
            _ => "the anytime plan".into(),
        };
        ask.resolve().context(what)
    }
}

/// The refinement's progress: what was screened, and a line per iteration.
pub fn report(its: &[IterationStats], screening: Option<&Screening>) {
    if let Some(s) = screening {
        println!(
            "screened {} candidates ({} prior draws) at dt {} s under {} soil row ({:.3} s, {:.2e} wheel-steps); {} rolled out at the plan's step ({:.2e} wheel-steps); {:.3} s in all",
            s.screened,
            s.prior_draws,
            s.dt_s,
            s.soil_rows,
            s.coarse_rollout_s,
            s.coarse_wheel_steps as f64,
            s.fine,
            s.fine_wheel_steps as f64,
            s.wall_s
        );
    }
    let refs = if screening.is_some() {
        "the screened prior's references"
    } else {
        "iteration 0's references"
    };
    println!("refinement (best and elite-mean cost, {refs}):");
    println!(
        "  {:>4} {:>9} {:>10} {:>9} {:>11} {:>10} {:>9}",
        "it", "rollouts", "candidates", "best", "elite mean", "from prior", "wall ms"
    );
    for s in its {
        println!(
            "  {:>4} {:>9} {:>10} {:>9.4} {:>11.4} {:>10} {:>9}",
            s.iteration,
            s.rollouts,
            s.candidates,
            s.best,
            s.elite_mean,
            s.from_prior,
            s.wall_s.map_or("-".into(), |w| format!("{:.1}", 1e3 * w))
        );
    }
}

/// Best and elite cost against rollouts spent (or wall time, for an anytime plan) in `png`.
pub fn figure(
    its: &[IterationStats],
    screening: Option<&Screening>,
    figures_args: &super::common::FigureArgs,
    png: &Path,
) -> anyhow::Result<()> {
    let best: Vec<f32> = its.iter().map(|s| s.best).collect();
    let elite: Vec<f32> = its.iter().map(|s| s.elite_mean).collect();
    let chart = match its.iter().map(|s| s.wall_s).collect::<Option<Vec<f64>>>() {
        Some(wall) if screening.is_some() => figures::anytime_chart(&wall, &best, &elite),
        _ => {
            let rollouts: Vec<usize> = its.iter().map(|s| s.rollouts).collect();
            figures::refine_chart(&rollouts, &best, &elite)
        }
    };
    figures_args.save(
        &chart,
        png,
        "best and elite-mean cost as the refinement spent",
    )
}
