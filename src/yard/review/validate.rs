//! Validation of the ranking against the yard: drive candidates that span one plan's ranking
//! on the simulated Pioneer (in this process, over loopback TCP, in real time with its
//! command and sensing delays) and set what each drive measured beside what its rollouts
//! predicted.

use std::net::TcpListener;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use serde::Serialize;

use crate::plan_file::Prediction;
use crate::rollout::cost::{CostWeights, FAIL_COST, Score, hfta_cost};
use crate::terrain::Terrain;
use crate::yard::arcos::client::Pioneer;
use crate::yard::drive::config::DriveConfig;
use crate::yard::drive::error::DriveError;
use crate::yard::drive::pose_source::SimTruth;
use crate::yard::drive::run::{self as drive, Run};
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
    /// What the drive measured (`None`: the drive failed; `error` says why).
    pub executed: Option<Metrics>,
    /// Why the drive failed.
    pub error: Option<String>,
    /// HFTA cost of the drive with the plan's references (failures cost [`FAIL_COST`]).
    pub executed_cost: f32,
}

/// Drive `path` on a fresh simulated robot started at its first point, facing along it.
pub fn drive_on_sim(
    terrain: &Terrain,
    sim: &SimConfig,
    cfg: &DriveConfig,
    path: &[[f32; 2]],
    name: &str,
    log: &Path,
) -> Result<Metrics, DriveError> {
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
        drive::drive(
            &mut pioneer,
            &mut SimTruth::default(),
            &mut *ctl,
            &run,
            &stop,
            None,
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
            let path = path_of(s.candidate);
            let r = drive_on_sim(self.terrain, self.sim, self.cfg, &path, &s.name, &log);
            let (executed, error) = match r {
                Ok(m) => (Some(m), None),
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

/// Spearman's rank correlation of predicted and executed HFTA cost over `rows`.
pub fn cost_correlation(rows: &[Validated]) -> Option<f64> {
    let p: Vec<f64> = rows.iter().map(|r| r.predicted.cost as f64).collect();
    let e: Vec<f64> = rows.iter().map(|r| r.executed_cost as f64).collect();
    crate::yard::review::compare::spearman(&p, &e)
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
            m.map(crate::yard::review::compare::executed_outcome)
                .unwrap_or_else(|| r.error.as_deref().unwrap_or("failed")),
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
            energy_per_m: 0.0,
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
