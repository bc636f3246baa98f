//! Re-ranking from where the rover stands: with the soil the drive has learnt, plan again from
//! the rover's position to the goal and roll the fresh candidates out beside the remainder of
//! the path being driven, under soil samples drawn from the posterior
//! ([`crate::learn::SoilFilter::soil_table`]). The D* Lite search is kept across re-rankings
//! ([`IncrementalPlanner`]): each moves its start to the rover, re-weighs the cells of every
//! class whose ground the posterior found costlier or cheaper than the map's
//! ([`soil_cost::factors`]) and repairs the route, around which fresh candidates are drawn and
//! smoothed as every plan's. Every path, fresh or the remainder, is rolled out from as the rover
//! stands ([`LEAD_IN_M`]). A switch is proposed only when the new best beats the remainder by
//! [`ReplanSettings::margin`] in every posterior sample ([`verdict::judge`], hysteresis) and
//! no sooner than [`ReplanSettings::hold_s`] after the last one; every decision is kept with
//! its reason.
//!
//! It runs on the learner's thread, in a rayon pool of [`ReplanSettings::threads`] (one in a
//! drive), so the control loop and the simulated robot keep their cores.

pub mod from_rover;
pub mod soil_cost;
pub mod verdict;

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::learn::SettledTable;
use crate::path::NamedPath;
use crate::pipeline::{self, PlanRequest};
use crate::plan::incremental::IncrementalPlanner;
use crate::rollout::backend::{Backend, BackendChoice, Note};
use crate::rollout::cost::{self, Score};
use crate::rollout::screen::{self, Screen};
use crate::rollout::{BatchSpec, Plant, RolloutResult, Rover};
use crate::terrain::{SoilParams, Terrain};
pub use from_rover::LEAD_IN_M;
use from_rover::{along_heading, led_in};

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
    /// The new best must spend less energy than the remainder by this share, on the mean and
    /// in every posterior sample, and cost no more, or fail less often
    /// ([`verdict::judge`]).
    pub margin: f32,
    /// Seconds after a switch before the next may be proposed.
    pub hold_s: f64,
    /// A switch must also hold with every class the filter has updated from fewer windows
    /// than this sampled as the map's ([`crate::learn::SoilFilter::settled_table`]): one or
    /// two windows of a class are its ground along a metre or less, and whatever differs there
    /// from the map (the scatter within the class, the map's own height error) is learnt as
    /// the class ([`Replanner::decide_on`]). 1: no such check.
    pub min_windows: u32,
    /// No re-ranking within this distance of the goal, m.
    pub near_goal_m: f64,
    /// Fresh candidates that start more than this off the rover's heading are dropped, rad.
    pub max_turn_rad: f64,
    /// Threads of the re-ranker's pool (1 in a drive: the control loop, the learner and a
    /// simulated robot share the 2-core box with it).
    pub threads: usize,
    /// Screening of a broad set ([`screen`]): when more than twice `screen.keep` fresh
    /// candidates start along the rover's heading, all are rolled out coarsely under the
    /// table's first row and only the best `keep` at the plan's step under every sample. A
    /// drive's 48 are never screened; hfta-512's scale is.
    pub screen: Screen,
    /// Where the re-rankings' rollouts run (the screen's, the fresh candidates' and the
    /// remainder's): `--backend` of `drive` and `validate`. The CPU by default; a GPU is
    /// acquired beside the drive's start ([`Backend::spawn`]) and kept for the whole drive.
    pub backend: BackendChoice,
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
            min_windows: 3,
            near_goal_m: 1.0,
            max_turn_rad: 1.0,
            threads: 1,
            screen: Screen::default(),
            backend: BackendChoice::Cpu,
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
    /// The D* weight factor of each map class under the posterior
    /// ([`soil_cost::factors`]; 1: as the map).
    #[serde(default)]
    pub class_factors: Vec<f32>,
    /// Cells whose D* weight this re-ranking changed.
    #[serde(default)]
    pub reweighed_cells: usize,
    /// What it decided.
    pub action: Action,
    /// Why.
    pub why: String,
    /// Wall time of the re-ranking, s.
    pub took_s: f64,
    /// Of it, the rollouts' (fresh candidates and the remainder, the coarse screen's
    /// included), s.
    #[serde(default)]
    pub rollout_s: f64,
    /// Fresh candidates screened coarsely before [`Self::candidates`] of them were rolled out
    /// at the plan's step (0: none screened, every one rolled out at it).
    #[serde(default)]
    pub screened: usize,
    /// What ran its rollouts ([`Backend::describe`]), batch by batch where they differ (`X;
    /// then Y`: a GPU lost on one batch says so, and the CPU ran that batch again and the
    /// rest); empty for a decision that rolled nothing out (near the goal, no fresh plan).
    #[serde(default)]
    pub backend: String,
}

/// The re-ranker of a drive.
pub struct Replanner {
    /// The map's soils, the D* factors' reference.
    map_soils: Vec<SoilParams>,
    /// The map's plant, built once; its soil table replaced at each re-ranking.
    plant: Arc<Plant>,
    /// The screen's coarse plant (its step, one soil row), built once beside it.
    coarse: Arc<Plant>,
    /// The D* Lite search toward the goal, kept and repaired.
    planner: IncrementalPlanner,
    /// The plan request of every re-ranking, its start replaced by the rover's position.
    req: PlanRequest,
    settings: ReplanSettings,
    backend: Backend,
    /// What `--backend auto` picked, once the backend is acquired.
    backend_note: Note,
    pool: rayon::ThreadPool,
    last_switch_s: f64,
    seed: u64,
}

impl Replanner {
    /// A re-ranker toward `goal` on `map` for `rover` under the rollouts' `spec`.
    pub fn new(
        map: Arc<Terrain>,
        rover: Rover,
        spec: BatchSpec,
        goal: [f32; 2],
        settings: ReplanSettings,
    ) -> Result<Self, pipeline::PipelineError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(settings.threads.max(1))
            .thread_name(|_| "hfta-replan".into())
            .build()
            .map_err(|e| crate::rollout::RolloutError::Setting {
                field: "replan",
                expected: format!("{} thread(s) for the re-ranker: {e}", settings.threads),
            })?;
        let plant = Arc::new(Plant::new(&map, &rover, &spec)?);
        let coarse = Arc::new(screen::coarse_plant(&map, &rover, &spec, &settings.screen)?);
        let req = PlanRequest::new(goal, goal)
            .candidates(settings.candidates)
            .rover(rover)
            .batch(spec);
        // A GPU is acquired on its own thread while the maps and D* Lite are built.
        let n_wheels = Some(plant.params.n_wheels);
        let (backend, backend_note) = Backend::spawn(settings.backend, n_wheels);
        let maps = crate::terrain::maps::compute(&map, &req.goodness, map.triage)?;
        let planner = IncrementalPlanner::new(&map, maps, goal, &req.plan_params())?;
        Ok(Self {
            map_soils: map.soils.clone(),
            plant,
            coarse,
            planner,
            req,
            settings,
            backend,
            backend_note,
            pool,
            last_switch_s: f64::NEG_INFINITY,
            seed: 1,
        })
    }

    /// Wait for the backend being acquired (a GPU, [`ReplanSettings::backend`]) and describe
    /// it, with what `--backend auto` picked: a drive calls this before it starts, so that a
    /// GPU asked for and missing is an error then, not a failed decision later.
    pub fn ready(&mut self) -> Result<String, crate::rollout::RolloutError> {
        self.backend.resolve()?;
        // Described from inside the re-ranker's pool: the CPU's threads are the pool's.
        let backend = &self.backend;
        let said = self.pool.install(|| backend.describe());
        Ok(match self.backend_note.get() {
            Some(note) => format!("{said} ({note})"),
            None => said,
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
    /// (starting at the rover), rolling out under the posterior soil `table` (`samples x map
    /// classes`, as [`crate::learn::SoilFilter::soil_table`] gives it) and weighing D*'s cells
    /// by its first row (the posterior mean of a class the filter has learnt, the map's soil of
    /// one it has not).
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
        let soil = Ground {
            table,
            settled: None,
        };
        self.decide_on(t_s, pose, remainder, &soil, trigger)
    }

    /// [`Self::decide`] under `soil`: a switch the posterior table justifies is held unless
    /// it is justified too under [`Ground::settled`], the table without the classes learnt
    /// from fewer than [`ReplanSettings::min_windows`] windows (the best and the remainder
    /// rolled out again under it).
    pub fn decide_on(
        &mut self,
        t_s: f64,
        pose: crate::pose::Pose2,
        remainder: &[[f32; 2]],
        soil: &Ground,
        trigger: &str,
    ) -> (Decision, Option<Vec<[f64; 2]>>) {
        let table = soil.table;
        let t0 = Instant::now();
        let mut d = Decision {
            t_s,
            trigger: trigger.into(),
            remainder: None,
            best: None,
            candidates: 0,
            class_factors: Vec::new(),
            reweighed_cells: 0,
            action: Action::Keep,
            why: String::new(),
            took_s: 0.0,
            rollout_s: 0.0,
            screened: 0,
            backend: String::new(),
        };
        let done = |mut d: Decision, why: String, path| {
            d.why = why;
            d.took_s = t0.elapsed().as_secs_f64();
            (d, path)
        };
        let goal = self.req.goal;
        let to_goal = (pose.x_m - goal[0] as f64).hypot(pose.y_m - goal[1] as f64);
        if to_goal < self.settings.near_goal_m {
            return done(d, format!("{to_goal:.2} m from the goal"), None);
        }
        // The last re-ranking's batches are gone, so this replaces the table in place.
        Arc::make_mut(&mut self.plant).set_soils(table);
        let plant = self.plant.clone();
        self.seed += 1;
        let start = [pose.x_m as f32, pose.y_m as f32];
        let req = PlanRequest {
            start,
            batch: plant.spec,
            ..self.req.clone()
        }
        .seed(self.seed);
        let ground = &table[..self.map_soils.len()];
        let factors = soil_cost::factors(&self.map_soils, ground, &req.rover);
        let reweighed = self.planner.reweigh(&factors);
        Arc::make_mut(&mut self.coarse).set_soils(ground);
        let (planner, backend, coarse) = (&mut self.planner, &mut self.backend, &self.coarse);
        let (keep, max_turn) = (self.settings.screen.keep, self.settings.max_turn_rad);
        let out = self.pool.install(|| {
            let mut planned = planner.plan_from(start, req.plan.perturb)?;
            let mut fresh = std::mem::take(&mut planned.candidates);
            // A broad set: the candidates the rover can take from its heading, screened.
            let along: Vec<usize> = (0..fresh.len())
                .filter(|&k| along_heading(&fresh[k], pose, max_turn))
                .collect();
            let mut screened = None;
            if along.len() > 2 * keep {
                let led: Vec<Vec<[f32; 2]>> =
                    along.iter().map(|&k| led_in(pose, &fresh[k])).collect();
                let (s, ran) =
                    screen::screen(coarse, &led, keep, req.weights, req.rank_by, backend)?;
                fresh = s.kept.iter().map(|&i| fresh[along[i]].clone()).collect();
                screened = Some((along.len(), s, ran));
            }
            planned.candidates = fresh.iter().map(|c| led_in(pose, c)).collect();
            let mut rolled =
                pipeline::roll_out(&plant, &planned, &req, backend, &mut |_, _, _| {})?;
            let mut refs = cost::references(&rolled.results);
            if let Some((_, s, _)) = &screened {
                // Costed against the broad set's references, as they would be unscreened.
                let names: Vec<String> = (0..fresh.len())
                    .map(|k| pipeline::candidate_name(0, k))
                    .collect();
                let n = plant.spec.soil_samples;
                refs = s.fine_refs(&rolled.results, n);
                let (w, by) = (req.weights, req.rank_by);
                rolled.scores = cost::rank_with_refs(&rolled.results, &names, n, w, by, refs);
            }
            Ok::<_, pipeline::PipelineError>((fresh, rolled, screened, refs))
        });
        d.reweighed_cells = reweighed;
        d.class_factors = self.planner.factors().to_vec();
        let (fresh_paths, out, screened, refs) = match out {
            Ok(o) => o,
            Err(e) => return done(d, format!("no fresh plan: {e}"), None),
        };
        d.rollout_s = out.rollout_s;
        // What ran each batch, in order (a GPU lost on one says so, and the CPU ran the rest).
        let mut ran = Vec::new();
        if let Some((n, s, on)) = screened {
            d.screened = n;
            d.rollout_s += s.rollout_s;
            ran.push(on);
        }
        ran.push(out.backend.clone());
        let rest = [NamedPath {
            name: "rest".into(),
            points: led_in(pose, remainder),
        }];
        let n = plant.spec.soil_samples;
        let (rem, took_s) = self.roll_ranked(&rest, refs);
        d.rollout_s += took_s;
        let rem = rem.ok().and_then(|r| {
            ran.push(r.ran);
            r.scores.into_iter().next().map(|s| (s, r.results))
        });
        ran.dedup();
        d.backend = ran.join("; then ");
        d.remainder = rem.as_ref().map(|(s, _)| PathCost::from(s));
        // The fresh candidates the rover can take from its heading.
        let ok_heading = |s: &Score| along_heading(&fresh_paths[s.candidate], pose, max_turn);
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
        let Some((rem, rem_rs)) = rem else {
            return done(d, "the remainder could not be rolled out".into(), None);
        };
        let best_rs = &out.results[best.candidate * n..(best.candidate + 1) * n];
        let margin = self.settings.margin;
        let why = match verdict::judge(best, best_rs, &rem, &rem_rs, margin, req.rank_by) {
            Ok(why) => why,
            Err(why) => return done(d, why, None),
        };
        if t_s - self.last_switch_s < self.settings.hold_s {
            let why = format!("{:.1} s since the last switch", t_s - self.last_switch_s);
            return done(d, why, None);
        }
        let best_k = best.candidate;
        if let Some(settled) = soil.settled {
            // The plant's table replaced in place: nothing else holds it now.
            drop((out, plant));
            Arc::make_mut(&mut self.plant).set_soils(&settled.table);
            let best_path = led_in(pose, &fresh_paths[best_k]);
            let (held, took_s) = self.holds_under(best_path, &rest[0].points, refs);
            d.rollout_s += took_s;
            if let Err(without) = held {
                let few: Vec<String> = settled
                    .young
                    .iter()
                    .map(|(c, k)| format!("{c}'s {k} window(s)"))
                    .collect();
                let why = format!(
                    "{why}; but the saving rests on {} ({} asked): with that ground as the \
                     map's, {without}",
                    few.join(" and "),
                    self.settings.min_windows
                );
                return done(d, why, None);
            }
        }
        d.action = match self.settings.mode {
            ReplanMode::Ask => Action::Propose,
            _ => Action::Switch,
        };
        let path = crate::path::resample(&fresh_paths[best_k], self.plant.spacing_m())
            .iter()
            .map(|p| [p[0] as f64, p[1] as f64])
            .collect();
        done(d, why, Some(path))
    }
}

impl Replanner {
    /// Roll `paths` out on the re-ranker's plant under its table as it stands, on its backend
    /// in its pool, and rank them against `refs`: the scores, the rollouts (path-major) and
    /// what ran them, or why not. With the wall time, s.
    fn roll_ranked(
        &mut self,
        paths: &[NamedPath],
        refs: (f32, f32),
    ) -> (Result<Ranked, String>, f64) {
        let t0 = Instant::now();
        let (backend, pool) = (&mut self.backend, &self.pool);
        let out = crate::rollout::Batch::on(&self.plant, paths)
            .map_err(|e| e.to_string())
            .and_then(|b| {
                let rs = pool.install(|| backend.run(&b, &mut |_, _| {}));
                rs.map_err(|e| e.to_string())
            });
        let took_s = t0.elapsed().as_secs_f64();
        let out = out.map(|(rs, on)| {
            let names: Vec<String> = paths.iter().map(|p| p.name.clone()).collect();
            let (n, w, by) = (
                self.plant.spec.soil_samples,
                self.req.weights,
                self.req.rank_by,
            );
            Ranked {
                scores: cost::rank_with_refs(&rs, &names, n, w, by, refs),
                results: rs,
                ran: on,
            }
        });
        (out, took_s)
    }

    /// Judge the fresh path `best` against the remainder `rest` (both led in) again under the
    /// plant's table ([`verdict::judge`], the decision's cost references `refs`): `Ok` where
    /// the switch holds there too. With the rollouts' wall time, s.
    fn holds_under(
        &mut self,
        best: Vec<[f32; 2]>,
        rest: &[[f32; 2]],
        refs: (f32, f32),
    ) -> (Result<String, String>, f64) {
        let paths = [
            NamedPath {
                name: "fresh".into(),
                points: best,
            },
            NamedPath {
                name: "rest".into(),
                points: rest.to_vec(),
            },
        ];
        let (out, took_s) = self.roll_ranked(&paths, refs);
        let Ranked {
            scores,
            results: rs,
            ..
        } = match out {
            Ok(o) => o,
            Err(e) => return (Err(format!("it could not be rolled out ({e})")), took_s),
        };
        let n = self.plant.spec.soil_samples;
        let of = |name: &str| scores.iter().find(|s| s.name == name).expect("both ranked");
        let (b, r) = (of("fresh"), of("rest"));
        let rs_of = |s: &Score| &rs[s.candidate * n..(s.candidate + 1) * n];
        let judged = verdict::judge(
            b,
            rs_of(b),
            r,
            rs_of(r),
            self.settings.margin,
            self.req.rank_by,
        );
        (judged, took_s)
    }
}

/// Paths rolled out and ranked ([`Replanner::roll_ranked`]).
struct Ranked {
    /// Their scores, best first.
    scores: Vec<Score>,
    /// Their rollouts, path-major (the plant's soil samples per path).
    results: Vec<RolloutResult>,
    /// What ran them ([`Backend::run`]'s description).
    ran: String,
}

/// The soil a re-ranking rolls out under ([`Replanner::decide_on`]).
pub struct Ground<'a> {
    /// The posterior's table (`samples x map classes`).
    pub table: &'a [SoilParams],
    /// The same without the classes learnt from too few windows
    /// ([`crate::learn::SoilFilter::settled_table`]); `None`: no such class.
    pub settled: Option<&'a SettledTable>,
}
