//! `hfta campaign`: expand a spec into jobs, run them (a local pool, or a SLURM job array),
//! run one array task, count what is done, merge the results.

use std::path::PathBuf;

use anyhow::Context;

use hfta::campaign::job::{self, Status};
use hfta::campaign::pool;
use hfta::campaign::slurm::{self, SlurmOptions};
use hfta::campaign::{Campaign, table};

/// Arguments of `hfta campaign`.
#[derive(clap::Args, Debug)]
pub struct CampaignArgs {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Subcommand, Debug)]
enum Cmd {
    /// List the jobs the spec expands to, with their ids.
    Jobs(Folder),
    /// Run every pending job: a local pool, or with --slurm a SLURM job array.
    Run(RunArgs),
    /// Run one array task's jobs (what the SLURM batch script calls).
    RunTask(TaskArgs),
    /// Count done, failed (with the error) and pending jobs; SLURM's view where present.
    Status(Folder),
    /// Write results.csv, results.json and summary.json into the campaign folder.
    Merge(Folder),
}

#[derive(clap::Args, Debug)]
struct Folder {
    /// The campaign spec (TOML): terrains with pairs, rovers, soil samples, candidates,
    /// iterations.
    spec: PathBuf,
    /// The campaign folder (default: the spec's path without `.toml`).
    #[arg(long)]
    dir: Option<PathBuf>,
}

impl Folder {
    fn load(&self) -> anyhow::Result<Campaign> {
        Ok(Campaign::load(&self.spec, self.dir.as_deref())?)
    }
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    #[command(flatten)]
    folder: Folder,
    /// Jobs at once in the local pool (default: one per core).
    #[arg(long, value_parser = super::numbers::count(1, 1024))]
    jobs: Option<usize>,
    /// Run failed jobs again (by default a failure is a result, kept).
    #[arg(long)]
    retry_failed: bool,
    /// Submit to SLURM as a job array (`sbatch --array`) instead of running here.
    #[arg(long)]
    slurm: bool,
    /// SLURM partition.
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// SLURM time limit per task, e.g. 00:30:00.
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// CPUs per SLURM task (the task's planner uses that many threads).
    #[arg(long, requires = "slurm", value_parser = super::numbers::count(1, 4096))]
    cpus_per_task: Option<u32>,
    /// Jobs per SLURM array task (default: enough that the array stays under 1000 tasks).
    #[arg(long, requires = "slurm", value_parser = super::numbers::count(1, 1_000_000))]
    chunk: Option<usize>,
    /// One more argument for sbatch, as given (repeatable), e.g. --sbatch-arg=--qos=long.
    #[arg(long = "sbatch-arg", requires = "slurm", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
}

#[derive(clap::Args, Debug)]
struct TaskArgs {
    #[command(flatten)]
    folder: Folder,
    /// Array task index ($SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    index: usize,
    /// Jobs per task.
    #[arg(long, default_value_t = 1, value_parser = super::numbers::count(1, 1_000_000))]
    chunk: usize,
    /// Run failed jobs again.
    #[arg(long)]
    retry_failed: bool,
}

pub fn run(a: CampaignArgs) -> anyhow::Result<()> {
    match a.cmd {
        Cmd::Jobs(f) => {
            let c = f.load()?;
            for j in &c.jobs {
                println!(
                    "{}  {} ({:.1},{:.1}) -> ({:.1},{:.1}) {} soil {} cand {} it {}",
                    j.id,
                    j.terrain,
                    j.start[0],
                    j.start[1],
                    j.goal[0],
                    j.goal[1],
                    j.rover,
                    j.soil_samples,
                    j.candidates,
                    j.iterations
                );
            }
            println!("{} jobs into {}", c.jobs.len(), c.dir.display());
            Ok(())
        }
        Cmd::Run(r) if r.slurm => submit(&r),
        Cmd::Run(r) => run_local(&r),
        Cmd::RunTask(t) => run_task(&t),
        Cmd::Status(f) => status(&f.load()?),
        Cmd::Merge(f) => merge(&f.load()?),
    }
}

fn run_local(r: &RunArgs) -> anyhow::Result<()> {
    let c = r.folder.load()?;
    let pending = pool::pending(&c, r.retry_failed);
    let workers = r
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    println!(
        "campaign {}: {} jobs, {} finished, {} to run with {workers} at once into {}",
        c.name,
        c.jobs.len(),
        c.jobs.len() - pending.len(),
        pending.len(),
        c.dir.display()
    );
    // Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1 and the rest: no new job starts.
    let stop = hfta::stop_signals::stop_flag()?;
    let bar = super::progress::bar(pending.len() as u64, "jobs");
    let run = pool::run(&c, &pending, workers, &stop, &|res| {
        if bar.is_hidden() {
            println!("{}", line(res));
        } else {
            bar.println(line(res));
        }
        bar.inc(1);
    })
    .context("starting the job pool")?;
    bar.finish_and_clear();
    let n = table::counts(&c);
    println!(
        "{} done, {} failed, {} pending",
        n.done,
        n.failed.len(),
        n.pending
    );
    anyhow::ensure!(
        run.write_errors.is_empty(),
        "cannot write results: {}",
        run.write_errors.join("; ")
    );
    if run.interrupted {
        anyhow::bail!(
            "interrupted: {} jobs pending; run the same command again to resume",
            n.pending
        );
    }
    Ok(())
}

fn line(r: &job::JobResult) -> String {
    match (&r.status, &r.found) {
        (Status::Done, Some(f)) => format!(
            "  done   {}: {} {} cost {:.4}, {:.1} J ({:.1} s)",
            r.job.id, f.chosen, f.outcome, f.cost, f.energy_j, r.wall_s
        ),
        _ => format!(
            "  failed {}: {}",
            r.job.id,
            r.error.as_deref().unwrap_or("?")
        ),
    }
}

fn submit(r: &RunArgs) -> anyhow::Result<()> {
    let c = r.folder.load()?;
    let exe = std::env::current_exe().context("locating the hfta binary for the tasks")?;
    let spec = std::path::absolute(&c.spec_path).context("the spec's absolute path")?;
    let dir = std::path::absolute(&c.dir).context("the folder's absolute path")?;
    let c = Campaign {
        spec_path: spec,
        dir,
        ..c
    };
    let chunk = r.chunk.unwrap_or(c.jobs.len().div_ceil(1000).max(1));
    let o = SlurmOptions {
        partition: r.partition.clone(),
        time: r.time.clone(),
        cpus_per_task: r.cpus_per_task,
        chunk,
        extra: r.sbatch_args.clone(),
    };
    let s = slurm::submit(&c, &o, &exe, r.retry_failed)?;
    println!(
        "submitted SLURM job {} (array {}, {} jobs per task) running {}",
        s.job_id,
        s.array,
        s.chunk,
        s.script.display()
    );
    println!(
        "`hfta campaign status {}` counts the results; resubmit the same way after a cancel",
        r.folder.spec.display()
    );
    Ok(())
}

fn run_task(t: &TaskArgs) -> anyhow::Result<()> {
    let c = t.folder.load()?;
    // The planner's threads: what SLURM gave the task, else the machine.
    if let Some(n) = std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
    let jobs = c.chunk(t.index, t.chunk);
    anyhow::ensure!(
        !jobs.is_empty(),
        "task {} with --chunk {}: past the {} jobs of the spec",
        t.index,
        t.chunk,
        c.jobs.len()
    );
    let terrains = job::Terrains::default();
    for j in jobs {
        if !job::pending(&c, j, t.retry_failed) {
            println!("  skip   {}: finished", j.id);
            continue;
        }
        let r = job::run(&c, j, &terrains)
            .with_context(|| format!("{}: cannot write", c.result_path(j).display()))?;
        println!("{}", line(&r));
    }
    Ok(())
}

fn status(c: &Campaign) -> anyhow::Result<()> {
    let n = table::counts(c);
    println!(
        "campaign {}: {} jobs: {} done, {} failed, {} pending ({:.1} s of planning so far)",
        c.name,
        n.jobs,
        n.done,
        n.failed.len(),
        n.pending,
        n.wall_s
    );
    for (id, e) in &n.failed {
        println!("  failed {id}: {e}");
    }
    for l in slurm::describe(c) {
        println!("{l}");
    }
    Ok(())
}

fn merge(c: &Campaign) -> anyhow::Result<()> {
    let m = table::merge(c);
    let files = table::write(c, &m)
        .with_context(|| format!("{}: cannot write the table", c.dir.display()))?;
    println!(
        "{:<28} {:>5} {:>6} {:>12} {:>12}",
        "terrain / rover", "done", "failed", "median cost", "median J"
    );
    for (k, g) in &m.summary {
        let f = |v: Option<f32>| v.map_or("-".into(), |x| format!("{x:.4}"));
        println!(
            "{:<28} {:>5} {:>6} {:>12} {:>12}",
            k,
            g.done,
            g.failed,
            f(g.median_cost),
            f(g.median_energy_j)
        );
    }
    if m.pending > 0 {
        println!("{} jobs pending (not in the table)", m.pending);
    }
    let names: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
    Ok(())
}
