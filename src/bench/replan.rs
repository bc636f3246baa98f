//! The re-ranking's timing (`hfta bench --replan`): one decision at hfta-512's scale (512
//! fresh candidates from the rover's position and the remainder of the chosen path, under soil
//! samples of the soil filter's), and the drive loop's period at its 9 Hz while re-rankings run
//! back to back beside it, as they do in a drive, on the re-ranker's one thread (a drive's)
//! and on two.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::learn::{FilterSettings, SoilFilter};
use crate::pipeline::{self, PipelineError};
use crate::pose::Pose2;
use crate::replan::{ReplanMode, ReplanSettings, Replanner};
use crate::rollout::Rover;
use crate::rollout::backend::{Backend, BackendChoice};
use crate::terrain::{SoilLibrary, SoilParams, Terrain};

/// What the re-ranking bench measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ReplanTimes {
    /// Fresh candidates per decision.
    pub candidates: usize,
    /// Posterior soil samples each is rolled out under.
    pub samples: usize,
    /// Threads of the re-ranker's pool.
    pub threads: usize,
    /// What ran the decisions' rollouts ([`Replanner::ready`]).
    pub backend: String,
    /// Wall time of each decision, s.
    pub decision_s: Vec<f64>,
    /// Of each, the rollouts', s.
    pub rollout_s: Vec<f64>,
    /// Wall time of a one-shot plan of as many candidates from the same pose under the same
    /// soil table on as many threads (maps, D* from scratch, candidates, rollouts, ranking):
    /// what a decision costs without the kept search, s.
    pub scratch_s: Vec<f64>,
    /// The loop's target period, s.
    pub period_target_s: f64,
    /// The loop's periods while re-ranking ran, s.
    pub periods_s: Vec<f64>,
    /// The screen against every candidate at the plan's step.
    pub screen: Vec<ScreenPair>,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

impl ReplanTimes {
    /// Median decision time, s.
    pub fn decision_median_s(&self) -> f64 {
        median(&self.decision_s)
    }

    /// Median time of the one-shot plan of the same size, s.
    pub fn scratch_median_s(&self) -> f64 {
        median(&self.scratch_s)
    }

    /// The period's median, 95th percentile and largest, s.
    pub fn period_stats_s(&self) -> [f64; 3] {
        let mut s = self.periods_s.clone();
        s.sort_by(f64::total_cmp);
        let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
        [at(0.5), at(0.95), at(1.0)]
    }
}

impl std::fmt::Display for ReplanTimes {
    /// The bench's two lines: the decision's median beside a one-shot plan's, and the loop's
    /// period.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [p50, p95, max] = self.period_stats_s();
        let ms = |s: f64| 1e3 * s;
        writeln!(
            f,
            "re-ranking (hemisphere, {} candidates + the remainder, {} soil samples, {} thread(s), \
             rollouts on {}): median {:.0} ms of {}, {:.0} ms of it rollouts (a one-shot plan of \
             that size from there: {:.0} ms)",
            self.candidates,
            self.samples,
            self.threads,
            self.backend,
            ms(self.decision_median_s()),
            self.decision_s.len(),
            ms(median(&self.rollout_s)),
            ms(self.scratch_median_s()),
        )?;
        write!(
            f,
            "  9 Hz loop beside back-to-back re-rankings: {} periods, median {:.1} ms, p95 {:.1} \
             ms, max {:.1} ms (target {:.1} ms)",
            self.periods_s.len(),
            ms(p50),
            ms(p95),
            ms(max),
            ms(self.period_target_s)
        )?;
        let n = self.screen.len();
        let same = self.screen.iter().filter(|p| p.same_action).count();
        let rel = |i: usize| -> Vec<f64> {
            let mut v: Vec<f64> = self
                .screen
                .iter()
                .map(|p| 100.0 * (p.screened[i] / p.every[i] - 1.0) as f64)
                .collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let (e, c) = (rel(0), rel(2));
        let same_best = self
            .screen
            .iter()
            .filter(|p| p.screened[..2] == p.every[..2])
            .count();
        let last = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
        write!(
            f,
            "\n  screened vs every candidate at the plan's step ({n} decisions: 2, 6, 10 m along, \
             the map's and a dry-sand table): same action {same}/{n}, same best path {same_best}/{n}; the best's energy {:+.1}% \
             median, {:+.1}% max; its cost {:+.1}% median, {:+.1}% max; unscreened decision \
             median {:.0} ms",
            median(&e),
            last(&e),
            median(&c),
            last(&c),
            ms(median(
                &self.screen.iter().map(|p| p.took_s[1]).collect::<Vec<_>>()
            )),
        )
    }
}

/// The bench's re-ranker: switching on its own, `candidates` fresh under `samples` samples on
/// `threads`, its rollouts on `backend`.
fn settings(
    candidates: usize,
    samples: usize,
    threads: usize,
    backend: BackendChoice,
) -> ReplanSettings {
    ReplanSettings {
        mode: ReplanMode::Auto,
        candidates,
        samples,
        threads,
        backend,
        ..Default::default()
    }
}

/// Plan hfta-512 on `t` (hemisphere), then time `repeat` re-rankings from 2 m along its chosen
/// path with `candidates` fresh candidates under `samples` soil samples of the soil filter's
/// table before any window (a drive's first re-ranking's: the map's soils and the batch's
/// scatter, [`SoilFilter::soil_table`]) on `threads` threads
/// (and as many one-shot plans of that size from there on as many), and a 9 Hz loop of
/// `loop_s` seconds beside back-to-back re-rankings; the rollouts of the decisions and of the
/// one-shot plans on `backend`. The screen's check ([`ScreenPair`]) stays on the CPU.
pub fn study(
    t: &Terrain,
    candidates: usize,
    samples: usize,
    threads: usize,
    repeat: usize,
    loop_s: f64,
    backend: BackendChoice,
) -> Result<ReplanTimes, PipelineError> {
    let req = super::hfta512_request(candidates);
    let out = pipeline::plan(t, &req, &mut Backend::Cpu, &mut |_, _, _| {})?;
    let chosen = out.chosen()?;
    let pts = out.batch.path_points(chosen.candidate).to_vec();
    // The rover 2 m along the chosen path, heading along it.
    let (pose, remainder) = stand_at(&pts, 2.0);
    let rover: Rover = req.rover.clone();
    let lib = SoilLibrary::builtin().classes().to_vec();
    let filter = SoilFilter::new(t, &rover, &lib, FilterSettings::default())?;
    let table = filter.soil_table(samples, 1);
    let settings = settings(candidates, samples, threads, backend);
    let map = Arc::new(t.clone());
    let goal = super::HFTA512_GOAL;
    let mut r = Replanner::new(
        map.clone(),
        rover.clone(),
        req.batch,
        goal,
        settings.clone(),
    )?;
    let backend_said = r.ready()?;
    let (mut scratch_backend, _) = Backend::select(backend)?;
    let mut decision_s = Vec::new();
    let mut rollout_s = Vec::new();
    let mut scratch_s = Vec::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| crate::rollout::RolloutError::Setting {
            field: "threads",
            expected: format!("{threads} threads for the bench: {e}"),
        })?;
    // The one-shot plan rolls out under the same soil table.
    let scratch =
        crate::pipeline::PlanRequest::new([pose.x_m as f32, pose.y_m as f32], super::HFTA512_GOAL)
            .candidates(candidates)
            .soil_samples(samples);
    let scratch_plant =
        Arc::new(crate::rollout::Plant::new(t, &rover, &scratch.batch)?.with_soils(&table));
    for _ in 0..repeat.max(1) {
        let (dec, _) = r.decide(0.0, pose, &remainder, &table, "bench");
        decision_s.push(dec.took_s);
        rollout_s.push(dec.rollout_s);
        let t0 = Instant::now();
        let plant = Some(scratch_plant.clone());
        pool.install(|| {
            pipeline::plan_on(t, plant, &scratch, &mut scratch_backend, &mut |_, _, _| {})
        })?;
        scratch_s.push(t0.elapsed().as_secs_f64());
    }
    // The loop beside back-to-back re-rankings.
    let stop = Arc::new(AtomicBool::new(false));
    let (stop2, table2, rem2) = (stop.clone(), table.clone(), remainder.clone());
    let mut r2 = Replanner::new(map, rover, req.batch, goal, settings)?;
    r2.ready()?;
    let busy = std::thread::spawn(move || {
        let mut t_s = 0.0;
        while !stop2.load(Ordering::Relaxed) {
            t_s += 10.0;
            r2.decide(t_s, pose, &rem2, &table2, "bench");
        }
    });
    let period = 1.0 / 9.0;
    let mut pacer = crate::yard::drive::cycle::Pacer::new(9.0);
    let t0 = Instant::now();
    let mut last = pacer.wait();
    let mut periods_s = Vec::new();
    while t0.elapsed().as_secs_f64() < loop_s {
        let now = pacer.wait();
        periods_s.push(now - last);
        last = now;
    }
    stop.store(true, Ordering::Relaxed);
    let _ = busy.join();
    let screen = screen_check(t, &req, &pts, candidates, samples, threads)?;
    Ok(ReplanTimes {
        candidates,
        samples,
        threads,
        backend: backend_said,
        decision_s,
        rollout_s,
        scratch_s,
        period_target_s: period,
        periods_s,
        screen,
    })
}

/// One decision made twice, screened and with every candidate rolled out at the plan's step.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ScreenPair {
    /// Metres along the chosen path the rover stands.
    pub along_m: f64,
    /// The soil table: `map` or `dry-sand` (every class found to be dry sand).
    pub table: String,
    /// The screened decision's best: energy J, time s and HFTA cost.
    pub screened: [f32; 3],
    /// The unscreened decision's best: energy J, time s and HFTA cost.
    pub every: [f32; 3],
    /// Whether both decided the same (keep or switch).
    pub same_action: bool,
    /// Wall time of the screened and the unscreened decision, s.
    pub took_s: [f64; 2],
}

/// The pose `along_m` along `pts`, heading along it, and the path ahead of it.
fn stand_at(pts: &[[f32; 2]], along_m: f64) -> (Pose2, Vec<[f32; 2]>) {
    let (pose, k) = Pose2::along(pts, along_m);
    (pose, pts[k..].to_vec())
}

/// The screen held against every candidate at the plan's step: decisions from 2, 6 and 10 m
/// along the chosen path `pts`, under the map's table and one where every class was found to
/// be dry sand (the D* weights move too), each made by a screened re-ranker and by one that
/// screens nothing, on the same fresh candidates (same seeds).
fn screen_check(
    t: &Terrain,
    req: &crate::pipeline::PlanRequest,
    pts: &[[f32; 2]],
    candidates: usize,
    samples: usize,
    threads: usize,
) -> Result<Vec<ScreenPair>, PipelineError> {
    let lib = SoilLibrary::builtin();
    let rover = &req.rover;
    let map_table =
        SoilFilter::new(t, rover, lib.classes(), FilterSettings::default())?.soil_table(samples, 1);
    let mut sand = t.clone();
    let dry = lib
        .get("dry-sand")
        .expect("dry-sand is in the built-in library");
    for s in sand.soils.iter_mut() {
        *s = SoilParams {
            name: s.name.clone(),
            ..dry.clone()
        };
    }
    let sand_table = SoilFilter::new(&sand, rover, lib.classes(), FilterSettings::default())?
        .soil_table(samples, 2);
    let settings = settings(candidates, samples, threads, BackendChoice::Cpu);
    let every = ReplanSettings {
        screen: crate::rollout::screen::Screen {
            keep: usize::MAX / 4,
            ..settings.screen
        },
        ..settings.clone()
    };
    let map = Arc::new(t.clone());
    let goal = super::HFTA512_GOAL;
    let mut out = Vec::new();
    for (name, table) in [("map", &map_table), ("dry-sand", &sand_table)] {
        let mut a = Replanner::new(
            map.clone(),
            rover.clone(),
            req.batch,
            goal,
            settings.clone(),
        )?;
        let mut b = Replanner::new(map.clone(), rover.clone(), req.batch, goal, every.clone())?;
        for along_m in [2.0, 6.0, 10.0] {
            let (pose, rest) = stand_at(pts, along_m);
            let (x, _) = a.decide(0.0, pose, &rest, table, "bench");
            let (y, _) = b.decide(0.0, pose, &rest, table, "bench");
            let best = |d: &crate::replan::Decision| {
                d.best
                    .as_ref()
                    .map_or([f32::NAN; 3], |b| [b.energy_j, b.time_s, b.cost])
            };
            out.push(ScreenPair {
                along_m,
                table: name.into(),
                screened: best(&x),
                every: best(&y),
                same_action: x.action == y.action,
                took_s: [x.took_s, y.took_s],
            });
        }
    }
    Ok(out)
}
