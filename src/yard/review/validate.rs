//! Validation of the ranking against the yard: drive candidates that span one plan's ranking
//! on the simulated Pioneer (in this process, over loopback TCP, in real time with its
//! command and sensing delays) and set what each drive measured beside what its rollouts
//! predicted.

use std::net::TcpListener;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use serde::Serialize;

use crate::control::ControllerKind;
use crate::control::follower::SettingError;
use crate::pipeline::{self, PipelineError, PlanOutcome, PlanRequest};
use crate::plan_file::Prediction;
use crate::rollout::Steering;
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, CostWeights, FAIL_COST, Score, hfta_cost};
use crate::terrain::Terrain;
use crate::yard::arcos::client::Pioneer;
use crate::yard::drive::config::DriveConfig;
use crate::yard::drive::error::DriveError;
use crate::yard::drive::learner::LearnSetup;
use crate::yard::drive::pose_source::SimTruth;
use crate::yard::drive::run::{self as drive, Driven, Run};
use crate::yard::record::metrics::Metrics;
use crate::yard::sim::pioneer::{SimConfig, SimRobot};

/// Which rows of a ranking to drive: the best, the worst that succeeded, and `n - 2` spread
/// evenly by rank between them. Fewer when fewer candidates succeeded.
pub fn span(ranking: &[Score], n: usize) -> Vec<usize> {
    let ok: Vec<usize> = (0..ranking.len())
        .filter(|&i| !ranking[i].outcome.failed())
        .collect();
    if ok.len() <= n {
        return ok;
    }
    let mut picks: Vec<usize> = (0..n)
        .map(|k| ok[(k * (ok.len() - 1) + (n - 1) / 2) / (n - 1).max(1)])
        .collect();
    picks.dedup();
    picks
}

/// One validated candidate.
#[derive(Clone, Debug, Serialize)]
pub struct Validated {
    /// Rank in the plan.
    pub rank: usize,
    /// Candidate name.
    pub name: String,
    /// The rollouts' prediction.
    pub predicted: Prediction,
    /// What the drive measured: also for a drive that failed on the way (`error` then says
    /// why, and the metrics say how far it got); `None` when it failed before it started.
    pub executed: Option<Metrics>,
    /// Why the drive failed.
    pub error: Option<String>,
    /// HFTA cost of the drive with the plan's references (failures cost [`FAIL_COST`]).
    pub executed_cost: f32,
}

/// Drive `path` on a fresh simulated robot started at its first point, facing along it,
/// learning the ground as it goes when `learn` is given. An error is a drive that could not
/// start; one that failed on the way is a [`Driven`] with its failure.
pub fn drive_on_sim(
    terrain: &Terrain,
    sim: &SimConfig,
    cfg: &DriveConfig,
    path: &[[f32; 2]],
    name: &str,
    log: &Path,
    learn: Option<&LearnSetup>,
) -> Result<Driven, DriveError> {
    let setup = |e: String| DriveError::Setup(e);
    if path.len() < 2 {
        return Err(setup(format!("path `{name}` has fewer than two points")));
    }
    let sc = SimConfig {
        start: crate::path::start_pose(path),
        ..sim.clone()
    };
    let robot = SimRobot::new(terrain, sc).map_err(|e| setup(e.to_string()))?;
    let listener = TcpListener::bind("127.0.0.1:0").map_err(|e| setup(format!("loopback: {e}")))?;
    let addr = listener
        .local_addr()
        .map_err(|e| setup(format!("loopback: {e}")))?;
    let phys = robot.clone();
    let physics = std::thread::spawn(move || phys.run_physics());
    let server = robot.clone();
    let serving = std::thread::spawn(move || {
        if let Ok((mut s, _)) = listener.accept() {
            let _ = s.set_read_timeout(Some(Duration::from_millis(5)));
            let _ = s.set_nodelay(true);
            let _ = server.serve(&mut s);
        }
    });
    let result = (|| {
        let spec = format!("tcp:{addr}").parse().map_err(setup)?;
        let mut pioneer = Pioneer::connect(&spec)?;
        let path64: Vec<[f64; 2]> = path.iter().map(|p| [p[0] as f64, p[1] as f64]).collect();
        let stop = AtomicBool::new(false);
        let mut ctl = cfg.make_controller(None, None)?;
        let run = Run {
            mcap_path: None,
            path: &path64,
            path_name: name,
            terrain_label: &terrain.name,
            cfg,
            log_path: log,
            predicted: None,
        };
        let extras = drive::Extras {
            learn: learn.cloned(),
            ..Default::default()
        };
        drive::drive_measured(
            &mut pioneer,
            &mut SimTruth::default(),
            &mut *ctl,
            &run,
            &stop,
            extras,
        )
    })();
    robot.shutdown();
    let _ = physics.join();
    // The server ends when the client closes; a client that never connected leaves it in
    // accept, so wake it.
    let _ = std::net::TcpStream::connect(addr);
    let _ = serving.join();
    result
}

/// Where and how the candidates are driven.
pub struct Validation<'a> {
    /// The terrain the simulated robot drives on.
    pub terrain: &'a Terrain,
    /// The simulated robot (its start is set per path).
    pub sim: &'a SimConfig,
    /// The drive loop and follower.
    pub cfg: &'a DriveConfig,
    /// HFTA weights of the plan.
    pub weights: CostWeights,
    /// The plan's cost references (energy J, path error m s: `cost::references` of its
    /// rollouts), so a drive's cost compares with the ranking's.
    pub refs: (f32, f32),
    /// Folder for the drive logs.
    pub log_dir: &'a Path,
    /// Learn the ground on each drive (against the map planned on).
    pub learn: Option<LearnSetup>,
}

impl Validation<'_> {
    /// Drive each of `picks` (rows of `ranking`, with their resampled paths from `path_of`)
    /// on the simulated robot, one after another; `progress(done, total, row)` after each.
    pub fn run(
        &self,
        ranking: &[Score],
        picks: &[usize],
        path_of: &dyn Fn(usize) -> Vec<[f32; 2]>,
        progress: &mut dyn FnMut(usize, usize, &Validated),
    ) -> Vec<Validated> {
        let mut out = Vec::new();
        for (k, &i) in picks.iter().enumerate() {
            let s = &ranking[i];
            let log = self.log_dir.join(format!("drive-{}.csv", s.name));
            // A previous run's metrics must not stay beside this run's log when this drive
            // fails before it starts (and writes none).
            let _ = std::fs::remove_file(log.with_extension("json"));
            let path = path_of(s.candidate);
            let r = drive_on_sim(
                self.terrain,
                self.sim,
                self.cfg,
                &path,
                &s.name,
                &log,
                self.learn.as_ref(),
            );
            // A drive that failed on the way (stuck until its time ran out, the link lost)
            // keeps what it measured until then, its learning included.
            let (executed, error) = match r {
                Ok(d) => (Some(d.metrics), d.failure.map(|e| e.to_string())),
                Err(e) => (None, Some(e.to_string())),
            };
            let executed_cost = match &executed {
                Some(m) if m.reached => hfta_cost(
                    m.energy_j.unwrap_or(f64::NAN) as f32,
                    m.path_error_ms as f32,
                    self.refs,
                    self.weights,
                ),
                _ => FAIL_COST,
            };
            let predicted = Prediction::from(s);
            let v = Validated {
                rank: s.rank,
                name: s.name.clone(),
                predicted,
                executed,
                error,
                executed_cost,
            };
            progress(k + 1, picks.len(), &v);
            out.push(v);
        }
        out
    }
}

/// The world the simulated robot drives when it is not the map planned on (a truth world,
/// `crate::yard::sim::truth`).
#[derive(Clone, Copy, Debug)]
pub struct DrivenWorld<'a> {
    /// The simulator's terrain.
    pub terrain: &'a Terrain,
    /// The file it came from.
    pub file: &'a Path,
    /// One line: what differs from the map.
    pub says: &'a str,
}

/// The truth world of a report.
#[derive(Clone, Debug, Serialize)]
pub struct TruthSummary {
    /// The truth-world file.
    pub file: String,
    /// What differs from the map.
    pub says: String,
}

/// What `hfta validate` asks: plan `plan` on `terrain`, then drive `drive` candidates that
/// span its ranking on the simulated Pioneer (`sim`'s delays; its rover and step are the
/// plan's) in `world` (the map itself when `None`), logging each drive into `log_dir`.
pub struct ValidateRequest<'a> {
    /// The terrain planned on (and driven, unless `world` is given).
    pub terrain: &'a Terrain,
    /// The world driven, when it differs from the map.
    pub world: Option<DrivenWorld<'a>>,
    /// The plan (its rover must be skid-steered, one soil sample).
    pub plan: PlanRequest,
    /// Candidates to drive (2 or more).
    pub drive: usize,
    /// The simulated robot's delays and watchdog.
    pub sim: SimConfig,
    /// Folder for the drive logs.
    pub log_dir: &'a Path,
    /// Learn the ground on each drive (`--learn`), against the map planned on.
    pub learn: bool,
    /// Re-rank from where the rover stands on each drive (`--replan auto`; implies `learn`).
    pub replan: crate::replan::ReplanMode,
    /// Where the re-rankings' rollouts run (`--backend`, as the plan's).
    pub replan_backend: crate::rollout::backend::BackendChoice,
    /// The map's declared height error the learner allows for (`--height-error`).
    pub height_error: Option<crate::terrain::height_error::HeightError>,
}

/// Why a validation could not run.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// The simulated robot is a skid-steered Pioneer.
    #[error(
        "--rover: the simulated robot is a skid-steered Pioneer; `{0}` steers every wheel (give p3at or a TOML with base = \"p3at\")"
    )]
    NotSkidSteered(String),
    /// Validation drives the nominal soil.
    #[error("--soil-samples: validation drives the nominal soil; expected 1, got {0}")]
    SoilSamples(usize),
    /// Planning failed.
    #[error("planning: {0}")]
    Plan(#[from] PipelineError),
    /// The follower's settings.
    #[error(transparent)]
    Setting(#[from] SettingError),
    /// The learner's settings (`--height-error`).
    #[error("{0}")]
    Setup(String),
    /// Too few candidates reached the goal in the rollouts.
    #[error("only {0} candidate(s) succeeded in the rollouts; nothing to compare")]
    TooFew(usize),
    /// The log folder.
    #[error("{path}: cannot create: {source}")]
    LogDir {
        /// The folder.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// A validation's outcome (`validate.json`).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Terrain name.
    pub terrain: String,
    /// Rover name.
    pub rover: String,
    /// The controller driven (the plan's law).
    pub controller: ControllerKind,
    /// Candidates planned.
    pub planned: usize,
    /// Backend that ran the rollouts.
    pub backend: String,
    /// The world driven when it was not the map.
    pub truth: Option<TruthSummary>,
    /// Spearman's rank correlation of predicted and executed cost.
    pub spearman_cost: Option<f64>,
    /// Spearman's rank correlation of predicted and executed energy over the drives that
    /// reached the goal.
    pub spearman_energy: Option<f64>,
    /// A row per candidate driven, by rank.
    pub rows: Vec<Validated>,
}

/// What a validation tells its caller as it goes.
pub enum Progress<'a> {
    /// The plan is ranked; `picks` of its candidates will be driven, in about `drive_s`.
    Planned {
        /// The plan.
        out: &'a PlanOutcome,
        /// Candidates to drive.
        picks: usize,
        /// Their predicted time together, s.
        drive_s: f32,
    },
    /// The `done`-th of `total` drives ended.
    Driven {
        /// Drives done.
        done: usize,
        /// Drives in all.
        total: usize,
        /// Its row.
        row: &'a Validated,
    },
}

/// Plan `req`, drive the candidates that span its ranking and compare; `progress` hears of the
/// plan and of each drive.
pub fn validate(
    req: &ValidateRequest,
    backend: &mut Backend,
    progress: &mut dyn FnMut(Progress),
) -> Result<Report, ValidateError> {
    let rover = &req.plan.rover;
    if rover.steering != Steering::Skid {
        return Err(ValidateError::NotSkidSteered(rover.name.clone()));
    }
    if req.plan.batch.soil_samples != 1 {
        return Err(ValidateError::SoilSamples(req.plan.batch.soil_samples));
    }
    if let Some(h) = &req.height_error {
        LearnSetup::height_error_fits(req.terrain, h).map_err(ValidateError::Setup)?;
    }
    let controller = ControllerKind::from(req.plan.batch.law);
    let cfg = DriveConfig::for_rover(rover, controller, req.plan.batch.dt)?;
    let out = pipeline::plan(req.terrain, &req.plan, backend, &mut |_, _, _| {})?;
    let picks = span(&out.scores, req.drive);
    if picks.len() < 2 {
        return Err(ValidateError::TooFew(picks.len()));
    }
    std::fs::create_dir_all(req.log_dir).map_err(|source| ValidateError::LogDir {
        path: req.log_dir.display().to_string(),
        source,
    })?;
    progress(Progress::Planned {
        out: &out,
        picks: picks.len(),
        drive_s: picks.iter().map(|&i| out.scores[i].time_s).sum(),
    });
    let sim = SimConfig {
        dt: req.plan.batch.dt,
        rover: rover.clone(),
        ..req.sim.clone()
    };
    let validation = Validation {
        terrain: req.world.map_or(req.terrain, |w| w.terrain),
        sim: &sim,
        cfg: &cfg,
        weights: req.plan.weights,
        refs: cost::references(&out.results),
        log_dir: req.log_dir,
        learn: (req.learn || req.replan != crate::replan::ReplanMode::Off)
            .then(|| {
                let map = std::sync::Arc::new(req.terrain.clone());
                let mut s = LearnSetup::new(map, rover.clone(), req.plan.batch);
                s.replan.mode = req.replan;
                s.replan.backend = req.replan_backend;
                s.with_height_error(req.height_error)
            })
            .transpose()
            .map_err(|e| ValidateError::Setup(e.to_string()))?,
    };
    let path_of = |c: usize| out.batch.path_points(c).to_vec();
    let rows = validation.run(&out.scores, &picks, &path_of, &mut |done, total, row| {
        progress(Progress::Driven { done, total, row })
    });
    Ok(Report {
        terrain: req.terrain.name.clone(),
        rover: rover.name.clone(),
        controller,
        planned: out.scores.len(),
        backend: out.backend.clone(),
        truth: req.world.map(|w| TruthSummary {
            file: w.file.display().to_string(),
            says: w.says.to_string(),
        }),
        spearman_cost: cost_correlation(&rows),
        spearman_energy: energy_correlation(&rows),
        rows,
    })
}

/// Spearman's rank correlation of predicted and executed HFTA cost over `rows`.
pub fn cost_correlation(rows: &[Validated]) -> Option<f64> {
    let p: Vec<f64> = rows.iter().map(|r| r.predicted.cost as f64).collect();
    let e: Vec<f64> = rows.iter().map(|r| r.executed_cost as f64).collect();
    crate::yard::review::compare::spearman(&p, &e)
}

/// Spearman's rank correlation of predicted and executed wheel energy over the `rows` whose
/// drive reached the goal.
pub fn energy_correlation(rows: &[Validated]) -> Option<f64> {
    let (p, e): (Vec<f64>, Vec<f64>) = rows
        .iter()
        .filter_map(|r| {
            let m = r.executed.as_ref().filter(|m| m.reached)?;
            Some((r.predicted.energy_j as f64, m.energy_j?))
        })
        .unzip();
    crate::yard::review::compare::spearman(&p, &e)
}

/// What each drive learnt: the rest of it from where the rover stood after 2 m, executed
/// beside its prediction under the learned soil (its samples' time and energy, its posterior
/// mean's energy) and under the map's, and the soil of the map class the learner used most.
pub fn learning_table(rows: &[Validated]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>4}  {:<12} {:>7} {:>17} {:>17} {:>12} {:>17}  learnt",
        "rank", "path", "after m", "executed s / J", "learned s / J", "at mean J", "map s / J"
    );
    let pct = |g: Option<f64>| g.map_or("-".to_string(), |g| format!("{:.0}%", 100.0 * g));
    for r in rows {
        let Some(l) = r.executed.as_ref().and_then(|m| m.learning.as_ref()) else {
            continue;
        };
        let most = l.estimate.classes.iter().max_by_key(|c| c.updates);
        let learnt = most.map_or("-".into(), |c| {
            format!(
                "{} as {} ({:.0}%)",
                c.class,
                c.likely,
                100.0 * c.likely_share
            )
        });
        let Some(o) = &l.rest else {
            let _ = writeln!(
                s,
                "{:>4}  {:<12} {:>7}  (no prediction)  {learnt}",
                r.rank, r.name, "-"
            );
            continue;
        };
        let p = &o.predicted;
        // A drive that failed on the way: what the rest was predicted to do beside it.
        let learnt = match r.executed.as_ref().filter(|m| !m.reached) {
            Some(_) => format!(
                "{learnt}; did not reach, predicted {}",
                p.learned.outcome.name()
            ),
            None => learnt,
        };
        let _ = writeln!(
            s,
            "{:>4}  {:<12} {:>7.1} {:>17} {:>17} {:>12} {:>17}  {learnt}",
            r.rank,
            r.name,
            p.at_travel_m,
            format!(
                "{:.1} / {}",
                o.time_s,
                o.energy_j.map_or("-".into(), |e| format!("{e:.1}"))
            ),
            format!(
                "{:.1} / {:.1} ({}/{})",
                p.learned.time_s,
                p.learned.energy_j,
                pct(Some(o.learned_time_gap)),
                pct(o.learned_energy_gap)
            ),
            p.learned_at_mean.map_or("-".into(), |m| format!(
                "{:.1} ({})",
                m.energy_j,
                pct(o.mean_energy_gap)
            )),
            format!(
                "{:.1} / {:.1} ({}/{})",
                p.on_map.time_s,
                p.on_map.energy_j,
                pct(Some(o.map_time_gap)),
                pct(o.map_energy_gap)
            ),
        );
    }
    s
}

/// The predicted-vs-executed table, one row per drive.
pub fn table(rows: &[Validated]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>4}  {:<12} {:>15} {:>17} {:>15} {:>15} {:>13}  outcome",
        "rank", "path", "time s", "energy J", "err m*s", "slip m", "cost"
    );
    let pair = |p: f64, e: Option<f64>, prec: usize| match e {
        Some(e) => format!("{p:.prec$}/{e:.prec$}"),
        None => format!("{p:.prec$}/-"),
    };
    for r in rows {
        let m = r.executed.as_ref();
        let p = &r.predicted;
        let _ = writeln!(
            s,
            "{:>4}  {:<12} {:>15} {:>17} {:>15} {:>15} {:>13}  {}/{}",
            r.rank,
            r.name,
            pair(p.time_s as f64, m.map(|m| m.time_s), 1),
            pair(p.energy_j as f64, m.and_then(|m| m.energy_j), 1),
            pair(p.path_error_ms as f64, m.map(|m| m.path_error_ms), 3),
            pair(p.slip_dist_m as f64, m.map(|m| m.total_slip_m), 3),
            pair(p.cost as f64, Some(r.executed_cost as f64), 3),
            p.outcome.name(),
            r.error.as_deref().unwrap_or_else(|| {
                m.map_or("failed", crate::yard::review::compare::executed_outcome)
            }),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::Outcome;

    fn score(rank: usize, outcome: Outcome) -> Score {
        Score {
            rank,
            candidate: rank,
            name: format!("c{rank}"),
            outcome,
            energy_j: rank as f32,
            path_error_ms: 1.0,
            time_s: 1.0,
            mean_slip: 0.0,
            slip_dist_m: 0.0,
            energy_per_m: None,
            cost_mean: rank as f32,
            cost_cvar90: rank as f32,
            p_fail: 0.0,
        }
    }

    #[test]
    fn the_span_takes_the_best_the_worst_success_and_evenly_between() {
        let mut r: Vec<Score> = (1..=20).map(|k| score(k, Outcome::Reached)).collect();
        r.extend((21..=24).map(|k| score(k, Outcome::Stuck)));
        let picks = span(&r, 8);
        assert_eq!(picks.len(), 8);
        assert_eq!((picks[0], picks[7]), (0, 19));
        assert!(
            picks.windows(2).all(|w| w[1] > w[0] && w[1] - w[0] <= 3),
            "{picks:?}"
        );
        assert_eq!(span(&r[..3], 8), [0, 1, 2]);
    }
}
