//! Re-ranking from where the rover stands: with the soil the drive has learnt, plan again from
//! the rover's position to the goal (fresh D* Lite candidates, smoothed as every plan's) and
//! roll them out beside the remainder of the path being driven, under soil samples drawn from
//! the posterior ([`crate::learn::SoilFilter::soil_table`]). A switch is proposed only when the
//! new best beats the remainder by [`ReplanSettings::margin`] (hysteresis) and no sooner than
//! [`ReplanSettings::hold_s`] after the last one; every decision is kept with its reason.
//!
//! It runs on the learner's thread, in a rayon pool of one thread, so the control loop and the
//! simulated robot keep their cores.

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::path::NamedPath;
use crate::pipeline::{self, PlanRequest};
use crate::rollout::backend::Backend;
use crate::rollout::cost::{self, Score};
use crate::rollout::{BatchSpec, Plant, Rover};
use crate::terrain::{SoilParams, Terrain};

/// What the drive does with a better path (`--replan`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ReplanMode {
    /// Never re-rank.
    #[default]
    Off,
    /// Switch to it.
    Auto,
    /// Show it in the driver's view and switch when the person accepts (y) it.
    Ask,
}

/// How the re-ranker plans and decides.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanSettings {
    /// Off, auto or ask.
    pub mode: ReplanMode,
    /// Seconds between re-rankings at the steady rate.
    pub every_s: f64,
    /// Fresh candidates per re-ranking.
    pub candidates: usize,
    /// Posterior soil samples each is rolled out under.
    pub samples: usize,
    /// The new best must spend less energy than the remainder by this share (and cost no
    /// more), or fail less often.
    pub margin: f32,
    /// Seconds after a switch before the next may be proposed.
    pub hold_s: f64,
    /// No re-ranking within this distance of the goal, m.
    pub near_goal_m: f64,
    /// Fresh candidates that start more than this off the rover's heading are dropped, rad.
    pub max_turn_rad: f64,
}

impl Default for ReplanSettings {
    fn default() -> Self {
        Self {
            mode: ReplanMode::Off,
            every_s: 1.0,
            candidates: 48,
            samples: 4,
            margin: 0.1,
            hold_s: 5.0,
            near_goal_m: 1.0,
            max_turn_rad: 1.0,
        }
    }
}

/// One path's prediction in a decision.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathCost {
    /// Candidate name (`rest` for the remainder of the path being driven).
    pub name: String,
    /// HFTA cost (the ranking's).
    pub cost: f32,
    /// Failure probability over the soil samples.
    pub p_fail: f32,
    /// Wheel energy, J.
    pub energy_j: f32,
    /// Time, s.
    pub time_s: f32,
}

impl From<&Score> for PathCost {
    fn from(s: &Score) -> Self {
        Self {
            name: s.name.clone(),
            cost: s.cost_mean,
            p_fail: s.p_fail,
            energy_j: s.energy_j,
            time_s: s.time_s,
        }
    }
}

/// What a re-ranking decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Action {
    /// Stay on the path.
    Keep,
    /// Switch to the new best (auto).
    Switch,
    /// Propose it to the person (ask).
    Propose,
}

/// One re-ranking: when, why it ran, the remainder and the new best, and what it decided.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Run time, s.
    pub t_s: f64,
    /// Why it ran: `steady` (the 1 Hz rate) or `estimate moved`.
    pub trigger: String,
    /// The remainder of the path being driven.
    pub remainder: Option<PathCost>,
    /// The best fresh candidate.
    pub best: Option<PathCost>,
    /// Fresh candidates ranked.
    pub candidates: usize,
    /// What it decided.
    pub action: Action,
    /// Why.
    pub why: String,
    /// Wall time of the re-ranking, s.
    pub took_s: f64,
}

/// The re-ranker of a drive.
pub struct Replanner {
    map: Arc<Terrain>,
    rover: Rover,
    spec: BatchSpec,
    goal: [f32; 2],
    settings: ReplanSettings,
    backend: Backend,
    pool: rayon::ThreadPool,
    last_switch_s: f64,
    seed: u64,
}

/// The heading of a path's first stretch (its first point to the first one 0.3 m away), rad.
fn start_heading(pts: &[[f32; 2]]) -> Option<f64> {
    let a = pts.first()?;
    let b = pts
        .iter()
        .find(|p| (p[0] - a[0]).hypot(p[1] - a[1]) > 0.3)
        .or(pts.last())?;
    Some(((b[1] - a[1]) as f64).atan2((b[0] - a[0]) as f64))
}

impl Replanner {
    /// A re-ranker toward `goal` on `map` for `rover` under the rollouts' `spec`.
    pub fn new(
        map: Arc<Terrain>,
        rover: Rover,
        spec: BatchSpec,
        goal: [f32; 2],
        settings: ReplanSettings,
    ) -> Result<Self, crate::rollout::RolloutError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .thread_name(|_| "hfta-replan".into())
            .build()
            .map_err(|e| crate::rollout::RolloutError::Setting {
                field: "replan",
                expected: format!("a thread for the re-ranker: {e}"),
            })?;
        Ok(Self {
            map,
            rover,
            spec,
            goal,
            settings,
            backend: Backend::Cpu,
            pool,
            last_switch_s: f64::NEG_INFINITY,
            seed: 1,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ReplanSettings {
        &self.settings
    }

    /// The drive switched paths at `t_s`, or the person refused a proposal (the hold starts).
    pub fn switched(&mut self, t_s: f64) {
        self.last_switch_s = t_s;
    }

    /// Re-rank at `t_s` with the rover at `pose` (x, y, heading), the path ahead `remainder`
    /// (starting at the rover), under the posterior soil `table` (`samples x map classes`).
    /// Returns the decision and, for a switch or a proposal, the new path (resampled, yard
    /// frame).
    pub fn decide(
        &mut self,
        t_s: f64,
        pose: crate::pose::Pose2,
        remainder: &[[f32; 2]],
        table: &[SoilParams],
        trigger: &str,
    ) -> (Decision, Option<Vec<[f64; 2]>>) {
        let t0 = Instant::now();
        let mut d = Decision {
            t_s,
            trigger: trigger.into(),
            remainder: None,
            best: None,
            candidates: 0,
            action: Action::Keep,
            why: String::new(),
            took_s: 0.0,
        };
        let done = |mut d: Decision, why: String, path| {
            d.why = why;
            d.took_s = t0.elapsed().as_secs_f64();
            (d, path)
        };
        let to_goal = (pose.x_m - self.goal[0] as f64).hypot(pose.y_m - self.goal[1] as f64);
        if to_goal < self.settings.near_goal_m {
            return done(d, format!("{to_goal:.2} m from the goal"), None);
        }
        let plant = match Plant::new(&self.map, &self.rover, &self.spec) {
            Ok(p) => Arc::new(p.with_soils(table)),
            Err(e) => return done(d, format!("plant: {e}"), None),
        };
        self.seed += 1;
        let req = PlanRequest::new([pose.x_m as f32, pose.y_m as f32], self.goal)
            .candidates(self.settings.candidates)
            .seed(self.seed)
            .rover(self.rover.clone())
            .batch(plant.spec);
        let (map, backend) = (&self.map, &mut self.backend);
        let out = self.pool.install(|| {
            pipeline::plan_on(map, Some(plant.clone()), &req, backend, &mut |_, _, _| {})
        });
        let out = match out {
            Ok(o) => o,
            Err(e) => return done(d, format!("no fresh plan: {e}"), None),
        };
        let refs = cost::references(&out.results);
        let rest = [NamedPath {
            name: "rest".into(),
            points: remainder.to_vec(),
        }];
        let rem = match crate::rollout::Batch::on(&plant, &rest) {
            Ok(b) => {
                let rs = self.pool.install(|| b.run_cpu());
                let s = cost::rank_with_refs(
                    &rs,
                    &["rest".to_string()],
                    plant.spec.soil_samples,
                    req.weights,
                    req.rank_by,
                    refs,
                );
                s.into_iter().next()
            }
            Err(_) => None,
        };
        d.remainder = rem.as_ref().map(PathCost::from);
        // The fresh candidates the rover can take from its heading.
        let ok_heading = |s: &Score| {
            start_heading(out.batch.path_points(s.candidate)).is_some_and(|h| {
                crate::pose::wrap_angle(h - pose.yaw_rad).abs() <= self.settings.max_turn_rad
            })
        };
        let fresh: Vec<&Score> = out.scores.iter().filter(|s| ok_heading(s)).collect();
        d.candidates = fresh.len();
        let Some(best) = fresh.first() else {
            return done(
                d,
                "no fresh candidate starts along the rover's heading".into(),
                None,
            );
        };
        d.best = Some(PathCost::from(*best));
        let Some(rem) = rem else {
            return done(d, "the remainder could not be rolled out".into(), None);
        };
        let by = req.rank_by;
        let (cb, cr) = (best.cost(by), rem.cost(by));
        let (eb, er) = (best.energy_j, rem.energy_j);
        let safer = best.p_fail + 0.25 <= rem.p_fail;
        let cheaper =
            best.p_fail <= rem.p_fail && cb <= cr && eb <= er * (1.0 - self.settings.margin);
        if !(safer || cheaper) {
            let why = format!(
                "the remainder holds: {er:.1} J, cost {cr:.3}, p_fail {:.2} against the best fresh \
                 {eb:.1} J, {cb:.3}, {:.2} (a switch needs {:.0}% less energy at no more cost, or \
                 a quarter less failure)",
                rem.p_fail,
                best.p_fail,
                100.0 * self.settings.margin
            );
            return done(d, why, None);
        }
        if t_s - self.last_switch_s < self.settings.hold_s {
            let why = format!("{:.1} s since the last switch", t_s - self.last_switch_s);
            return done(d, why, None);
        }
        d.action = match self.settings.mode {
            ReplanMode::Ask => Action::Propose,
            _ => Action::Switch,
        };
        let why = format!(
            "{} costs {cb:.3} against the remainder's {cr:.3} (p_fail {:.2} / {:.2}), saving {:.1} J",
            best.name,
            best.p_fail,
            rem.p_fail,
            rem.energy_j - best.energy_j
        );
        let path = out
            .batch
            .path_points(best.candidate)
            .iter()
            .map(|p| [p[0] as f64, p[1] as f64])
            .collect();
        done(d, why, Some(path))
    }
}
