//! The local pool: a campaign's pending jobs on this machine's cores, a worker per job at
//! once, stopped cleanly by Ctrl-C (no job starts after it; those running finish and write
//! their results, so the same command resumes). SLURM's array (`slurm.rs`) is the pool of a
//! cluster; this is the pool of one machine.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::job::{self, JobResult, Terrains};
use super::{Campaign, Job};

/// How a run of the pool ended.
#[derive(Debug, Default)]
pub struct PoolRun {
    /// Jobs that ran (done or failed, each with its result file).
    pub ran: usize,
    /// Result files that could not be written (`FILE: error`).
    pub write_errors: Vec<String>,
    /// Ctrl-C stopped it before every pending job had started.
    pub interrupted: bool,
}

/// The jobs of `c` still to run (`retry_failed`: failed ones too).
pub fn pending(c: &Campaign, retry_failed: bool) -> Vec<&Job> {
    c.jobs
        .iter()
        .filter(|j| job::pending(c, j, retry_failed))
        .collect()
}

/// Run `jobs` of `c` with `workers` at once until done or `stop` is set; `on_result` hears of
/// each finished job from the worker that ran it.
pub fn run(
    c: &Campaign,
    jobs: &[&Job],
    workers: usize,
    stop: &AtomicBool,
    on_result: &(dyn Fn(&JobResult) + Sync),
) -> Result<PoolRun, rayon::ThreadPoolBuildError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers.max(1))
        .build()?;
    let errors = std::sync::Mutex::new(Vec::new());
    let ran = std::sync::atomic::AtomicUsize::new(0);
    let terrains = Terrains::default();
    pool.install(|| {
        jobs.par_iter().for_each(|j| {
            if stop.load(Ordering::SeqCst) {
                return;
            }
            match job::run(c, j, &terrains) {
                Ok(res) => on_result(&res),
                Err(e) => errors
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push(format!("{}: {e}", c.result_path(j).display())),
            }
            ran.fetch_add(1, Ordering::SeqCst);
        })
    });
    Ok(PoolRun {
        ran: ran.into_inner(),
        write_errors: errors.into_inner().unwrap_or_else(|p| p.into_inner()),
        interrupted: stop.load(Ordering::SeqCst),
    })
}
