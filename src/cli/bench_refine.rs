//! `hfta bench --refine-study`: the refined plan against the one-shot plan over seeded pairs
//! and the long diagonals, printed as a table with its summary.

use anyhow::Context;

use super::common::BackendArgs;

/// What `hfta bench --refine-study` holds against the one-shot plan.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(super) enum StudyContender {
    Anytime,
    AnytimeSteps,
    Cem,
}

/// The refinement study's flags of `hfta bench --refine-study`.
#[derive(clap::Args, Debug)]
pub struct RefineStudyArgs {
    /// Seeds of the refinement study's start/goal pairs (`5,6,7`; each its own pairs).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1",
        requires = "refine_study"
    )]
    pub pairs_seed: Vec<u64>,
    /// Pairs per seed of the refinement study.
    #[arg(long, value_parser = super::numbers::count(1, 10_000), default_value_t = 20, requires = "refine_study")]
    pub pairs: usize,
    /// The refined plan of the study: `anytime` (screened, refined until the one-shot plan's
    /// wall time is spent), `anytime-steps` (the same, until its wheel-steps are) or `cem`
    /// (the cross-entropy refinement, 4 iterations of a quarter of --candidates).
    #[arg(long, value_enum, default_value_t = StudyContender::Anytime, requires = "refine_study")]
    pub contender: StudyContender,
    /// Soil samples per candidate in the refinement study.
    #[arg(long, value_parser = super::numbers::count(1, 4096), default_value_t = 1, requires = "refine_study")]
    pub soil_samples: usize,
}

/// The refinement study, printed as a table (and written with --json).
pub(super) fn refine_study(
    a: &RefineStudyArgs,
    backend: &BackendArgs,
    candidates: usize,
    repeats: usize,
    json: &Option<std::path::PathBuf>,
) -> anyhow::Result<()> {
    use hfta::bench::refine_study::{self, Contender};
    let mut backend = backend.select()?;
    let contender = match a.contender {
        StudyContender::Cem => Contender::Cem {
            iterations: 4,
            per_iteration: (candidates / 4).max(2),
        },
        StudyContender::Anytime | StudyContender::AnytimeSteps => Contender::Anytime {
            candidates,
            wall: matches!(a.contender, StudyContender::Anytime),
        },
    };
    println!(
        "refinement study: best cost (one-shot plan's references), {contender:?} against {} one-shot candidates, {} soil samples; each figure the median of {repeats} runs of its plan",
        candidates, a.soil_samples
    );
    println!(
        "  {:>4} {:<12} {:<7} {:>15} {:>15} {:>9} {:>9} {:>7} {:>8} {:>8} {:>8}",
        "seed",
        "terrain",
        "rover",
        "start",
        "goal",
        "one-shot",
        "refined",
        "better",
        "1-shot s",
        "refin. s",
        "match s"
    );
    let row = |seed: &str, r: &refine_study::PairResult| {
        println!(
            "  {:>4} {:<12} {:<7} {:>15} {:>15} {:>9.4} {:>9.4} {:>6.1}% {:>8.3} {:>8.3} {:>8}",
            seed,
            r.terrain,
            r.rover,
            format!("{:.1},{:.1}", r.start[0], r.start[1]),
            format!("{:.1},{:.1}", r.goal[0], r.goal[1]),
            r.one_shot,
            r.refined,
            100.0 * r.improvement(),
            r.one_shot_s,
            r.refined_s,
            r.matched_at_s.map_or("-".into(), |s| format!("{s:.3}")),
        )
    };
    let mut rows = Vec::new();
    for &seed in &a.pairs_seed {
        let s = seed.to_string();
        rows.extend(refine_study::study(
            a.pairs,
            seed,
            contender,
            a.soil_samples,
            repeats,
            &mut backend,
            &mut |r| row(&s, r),
        )?);
    }
    print!("{}", refine_study::Summary::of(&rows));
    println!("the long diagonals (plan seeds 1-3; the seed column is the plan's):");
    let mut k = 0;
    let mut show = |r: &refine_study::PairResult| {
        k += 1;
        row(&format!("p{}", (k - 1) % 3 + 1), r)
    };
    let diagonals =
        refine_study::diagonals(contender, a.soil_samples, repeats, &mut backend, &mut show)?;
    print!("{}", refine_study::Summary::of(&diagonals));
    rows.extend(diagonals);
    if let Some(path) = json {
        hfta::io::write_json_atomic(path, &rows)
            .with_context(|| format!("{}: cannot write", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
