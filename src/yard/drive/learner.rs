//! The drive's learner: the soil filter ([`crate::learn`]) on a thread of its own beside the
//! control loop, fed one [`Sample`] per cycle through a channel (never blocking the loop), its
//! reports taken back without waiting. Once the rover has driven
//! [`LearnSetup::predict_after_m`], it predicts the rest of the drive from where the rover
//! stands, under the learned soil and under the map's, with the rollouts the plan ran (same
//! plant, follower and step), so the run's metrics can say how far each was from what the rover
//! then did.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::Instant;

use crate::learn::bumps::Bumps;
use crate::learn::observation::moving_start;
use crate::learn::rest::{RestPrediction, predicted, predicted_on_bumps};
use crate::learn::{FilterSettings, Sample, SoilEstimate, SoilFilter, Update};
use crate::path::NamedPath;
use crate::replan::{Decision, Ground, ReplanMode, ReplanSettings, Replanner};
use crate::rollout::{BatchSpec, Plant, RolloutError, Rover};
use crate::terrain::{SoilParams, Terrain};

/// The most memory the draws of a declared height error may hold, bytes (4 GiB: a map of
/// about 33 million cells).
pub const HEIGHT_DRAWS_BYTES: u64 = 4 << 30;

/// The span of poses the rover's speed and yaw rate are read over where the rest of the drive
/// is predicted from, s (three cycles of the 9 Hz loop).
const MOTION_SPAN_S: f64 = 0.3;

/// What the learner needs: the map the plan was made on, the rover, the soil library the
/// hypotheses span, the filter's settings and how often it updates.
#[derive(Clone, Debug)]
pub struct LearnSetup {
    /// The map.
    pub map: Arc<Terrain>,
    /// The rover, as the drive's follower runs it.
    pub rover: Rover,
    /// The rollouts' settings (step and law) for the prediction of the rest.
    pub spec: BatchSpec,
    /// The soils the hypotheses span.
    pub library: Vec<SoilParams>,
    /// The filter's settings.
    pub filter: FilterSettings,
    /// Seconds between filter updates.
    pub every_s: f64,
    /// Predict the rest of the drive once the rover has driven this far, m.
    pub predict_after_m: f64,
    /// Soil samples drawn from the posterior for that prediction.
    pub samples: usize,
    /// Re-ranking from where the rover stands (`--replan`).
    pub replan: ReplanSettings,
}

impl LearnSetup {
    /// The defaults for `rover` on `map` under the rollouts' `spec`: the shipped soil library,
    /// the filter's default settings, an update a second, the rest predicted after 2 m under 4
    /// posterior samples (sample 0 the posterior mean; README, "Learning the ground while
    /// driving", on 16).
    pub fn new(map: Arc<Terrain>, rover: Rover, spec: BatchSpec) -> Self {
        Self {
            map,
            rover,
            spec,
            library: crate::terrain::SoilLibrary::builtin().classes().to_vec(),
            filter: FilterSettings::default(),
            every_s: 1.0,
            predict_after_m: 2.0,
            samples: 4,
            replan: ReplanSettings::default(),
        }
    }
}

impl LearnSetup {
    /// [`LearnSetup::new`] on the terrain `map` names (a shipped name or a manifest), for
    /// `controller`'s law (carrot for the person and the network, whose rollouts are the
    /// carrot's) at the rollouts' step `dt_s`.
    pub fn load(
        map: &str,
        rover: &Rover,
        dt_s: f32,
        controller: crate::control::ControllerKind,
    ) -> Result<Self, crate::io::InputError> {
        let map = Terrain::load(map)?;
        let spec = BatchSpec {
            dt: dt_s,
            law: controller.law().unwrap_or_default(),
            ..Default::default()
        };
        Ok(Self::new(Arc::new(map), rover.clone(), spec))
    }
}

impl LearnSetup {
    /// The setup of `drive --learn [--replan MODE --backend B]`: on `map`, else the plan's
    /// terrain, at the plan's step (else the rollouts' default); an error naming `--map` when
    /// neither names a map.
    pub fn for_drive(
        map: Option<&str>,
        plan: Option<&crate::plan_file::PlanFile>,
        rover: &Rover,
        controller: crate::control::ControllerKind,
        replan: ReplanMode,
        backend: crate::rollout::backend::BackendChoice,
    ) -> Result<Self, crate::yard::drive::error::DriveError> {
        let setup = crate::yard::drive::error::DriveError::Setup;
        let Some(map) = map.or(plan.map(|p| p.terrain.as_str())) else {
            return Err(setup(
                "--learn needs the map the path was planned on: --map TERRAIN or --plan FILE"
                    .into(),
            ));
        };
        let dt = plan.map_or(BatchSpec::default().dt, |p| p.dt_s);
        let mut s = Self::load(map, rover, dt, controller)
            .map_err(|e| setup(format!("--map {map}: {e}")))?;
        s.replan.mode = replan;
        s.replan.backend = backend;
        Ok(s)
    }
}

impl LearnSetup {
    /// This setup with the map's declared height error (`--height-error`), which the filter
    /// marginalises over and the learner's rollouts draw ([`crate::learn::bumps`]); an error
    /// naming the option where it does not fit the map ([`Self::height_error_fits`]).
    pub fn with_height_error(
        mut self,
        h: Option<crate::terrain::height_error::HeightError>,
    ) -> Result<Self, crate::yard::drive::error::DriveError> {
        if let Some(h) = &h {
            Self::height_error_fits(&self.map, h)
                .map_err(crate::yard::drive::error::DriveError::Setup)?;
        }
        self.filter.height_error = h;
        Ok(self)
    }

    /// Why `h` does not fit `map`: a correlation finer than the map's cell, or draws of it
    /// (the filter's and the rest's, each a plant of the whole map) beyond
    /// [`HEIGHT_DRAWS_BYTES`].
    pub fn height_error_fits(
        map: &Terrain,
        h: &crate::terrain::height_error::HeightError,
    ) -> Result<(), String> {
        let cells = map.height.data.len() as u64;
        let draws = 2 * FilterSettings::default().height_draws as u64;
        // A plant holds a height (f32) and a class (u32) per cell.
        let bytes = cells * 8 * draws;
        if bytes > HEIGHT_DRAWS_BYTES {
            return Err(format!(
                "--height-error: {draws} draws of a map of {cells} cells would hold {:.1} GiB \
                 (at most {:.0}); cut the map to the drive's surroundings with --window",
                bytes as f64 / (1u64 << 30) as f64,
                HEIGHT_DRAWS_BYTES as f64 / (1u64 << 30) as f64
            ));
        }
        let cell_m = map.height.cell_m;
        if h.correlation_m < cell_m {
            return Err(format!(
                "--height-error: a correlation of at least the map's cell of {cell_m} m, got {} m",
                h.correlation_m
            ));
        }
        Ok(())
    }
}

/// One report of the learner.
#[derive(Clone, Debug)]
pub struct LearnReport {
    /// Run time of the window's newest sample, s.
    pub t_s: f64,
    /// What the window did.
    pub update: Update,
    /// The estimate after it.
    pub estimate: SoilEstimate,
    /// The rest of the drive, predicted once.
    pub rest: Option<RestPrediction>,
    /// Wall time of the update (and prediction), s.
    pub took_s: f64,
    /// A re-ranking's decision, when one ran.
    pub decision: Option<Decision>,
    /// The path it switches to or proposes (yard frame, resampled).
    pub new_path: Option<Vec<[f64; 2]>>,
}

/// What the loop tells the learner.
enum Msg {
    /// This cycle's observation.
    Sample(Sample),
    /// The drive now follows this path (since run time `t_s`).
    Switched { t_s: f64, path: Vec<[f64; 2]> },
    /// The person refused the proposal at run time `t_s` (the hold starts, as after a switch).
    Refused { t_s: f64 },
}

/// The learner of a drive.
pub struct Learner {
    tx: Option<Sender<Msg>>,
    rx: Receiver<LearnReport>,
    worker: Option<JoinHandle<()>>,
}

/// The worker's state.
struct Worker {
    setup: LearnSetup,
    filter: SoilFilter,
    plant: Arc<Plant>,
    /// The map's declared height error drawn on the rollouts' plant (`--height-error`).
    bumps: Option<Bumps>,
    path: Vec<[f64; 2]>,
    samples: Vec<Sample>,
    travel_m: f64,
    next_update_s: f64,
    predicted: bool,
    /// Index of the path point nearest the rover so far (it only moves ahead).
    progress: usize,
    replanner: Option<Replanner>,
    next_replan_s: f64,
    /// (ln k_phi, phi deg, likely soil) per class at the last re-ranking.
    replanned_on: Vec<(f64, f64, String)>,
}

impl Learner {
    /// Start the learner for a drive of `path` (yard frame = the map's world frame).
    pub fn start(
        setup: LearnSetup,
        path: &[[f64; 2]],
    ) -> Result<Self, crate::pipeline::PipelineError> {
        let filter = SoilFilter::new(
            &setup.map,
            &setup.rover,
            &setup.library,
            setup.filter.clone(),
        )?;
        let plant = Arc::new(Plant::new(&setup.map, &setup.rover, &setup.spec)?);
        // The filter's draws of the error, on the rollouts' step (the same seeds: the same
        // fields).
        let bumps = match setup.filter.height_error {
            Some(h) => Some(Bumps::new(
                &setup.map,
                &plant,
                h,
                setup.filter.height_draws,
                setup.filter.seed,
            )?),
            None => None,
        };
        let mut replanner = match (setup.replan.mode, path.last()) {
            (ReplanMode::Off, _) | (_, None) => None,
            (_, Some(g)) => Some(Replanner::new(
                setup.map.clone(),
                setup.rover.clone(),
                setup.spec,
                [g[0] as f32, g[1] as f32],
                setup.replan.clone(),
            )?),
        };
        // A GPU asked for and missing fails the drive's start, not its first re-ranking.
        if let Some(r) = &mut replanner {
            r.ready()?;
        }
        let (tx, rx_s) = channel::<Msg>();
        let (tx_r, rx) = channel::<LearnReport>();
        let mut w = Worker {
            next_update_s: setup.every_s,
            setup,
            filter,
            plant,
            bumps,
            path: path.to_vec(),
            samples: Vec::new(),
            travel_m: 0.0,
            predicted: false,
            progress: 0,
            replanner,
            next_replan_s: 0.0,
            replanned_on: Vec::new(),
        };
        let worker = std::thread::Builder::new()
            .name("hfta-learner".into())
            .spawn(move || {
                while let Ok(m) = rx_s.recv() {
                    let s = match m {
                        Msg::Sample(s) => s,
                        Msg::Switched { t_s, path } => {
                            w.path = path;
                            w.progress = 0;
                            if let Some(r) = &mut w.replanner {
                                r.switched(t_s);
                            }
                            continue;
                        }
                        Msg::Refused { t_s } => {
                            if let Some(r) = &mut w.replanner {
                                r.switched(t_s);
                            }
                            continue;
                        }
                    };
                    if let Some(r) = w.observe(s) {
                        if tx_r.send(r).is_err() {
                            return;
                        }
                    }
                }
            })
            .map_err(|e| RolloutError::Setting {
                field: "learner",
                expected: format!("a thread for the soil filter: {e}"),
            })?;
        Ok(Self {
            tx: Some(tx),
            rx,
            worker: Some(worker),
        })
    }

    /// Hand the learner this cycle's observation (never blocks).
    pub fn observe(&self, s: Sample) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Msg::Sample(s));
        }
    }

    /// Tell the learner the person refused the proposed switch at run time `t_s`.
    pub fn refused(&self, t_s: f64) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Msg::Refused { t_s });
        }
    }

    /// Tell the learner the drive follows `path` from run time `t_s` on (a switch).
    pub fn switched(&self, t_s: f64, path: Vec<[f64; 2]>) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Msg::Switched { t_s, path });
        }
    }

    /// The reports that arrived since the last call (never blocks).
    pub fn reports(&self) -> Vec<LearnReport> {
        let mut out = Vec::new();
        loop {
            match self.rx.try_recv() {
                Ok(r) => out.push(r),
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return out,
            }
        }
    }

    /// Stop the learner: it finishes the samples it has, and its last reports come back.
    pub fn finish(mut self) -> Vec<LearnReport> {
        self.tx = None;
        if let Some(h) = self.worker.take() {
            let _ = h.join();
        }
        self.reports()
    }
}

impl Drop for Learner {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(h) = self.worker.take() {
            let _ = h.join();
        }
    }
}

impl Worker {
    fn observe(&mut self, s: Sample) -> Option<LearnReport> {
        if let Some(last) = self.samples.last() {
            self.travel_m += (s.pose.x_m - last.pose.x_m).hypot(s.pose.y_m - last.pose.y_m);
        }
        self.samples.push(s);
        // Keep what the next window can need.
        let keep_s = self.setup.filter.window_s + self.setup.every_s + 1.0;
        let cut = self
            .samples
            .iter()
            .position(|x| x.t_s >= s.t_s - keep_s)
            .unwrap_or(0);
        self.samples.drain(..cut);
        if s.t_s < self.next_update_s {
            return None;
        }
        self.next_update_s = s.t_s + self.setup.every_s;
        let t0 = Instant::now();
        let update = self.filter.update(&self.samples);
        let rest = if !self.predicted && self.travel_m >= self.setup.predict_after_m {
            self.predicted = true;
            self.predict_rest(&s)
        } else {
            None
        };
        let estimate = self.filter.estimate();
        let (decision, new_path) = self.replan(&s, &estimate);
        Some(LearnReport {
            t_s: s.t_s,
            update,
            estimate,
            rest,
            took_s: t0.elapsed().as_secs_f64(),
            decision,
            new_path,
        })
    }

    /// Re-rank when the estimate moved since the last re-ranking, or at the steady rate.
    fn replan(
        &mut self,
        s: &Sample,
        est: &SoilEstimate,
    ) -> (Option<Decision>, Option<Vec<[f64; 2]>>) {
        if self.replanner.is_none() {
            return (None, None);
        }
        let now: Vec<(f64, f64, String)> = est
            .classes
            .iter()
            .map(|c| ((c.mean.k_phi as f64).ln(), c.phi_deg, c.likely.clone()))
            .collect();
        let moved = self.replanned_on.len() != now.len()
            || now
                .iter()
                .zip(&self.replanned_on)
                .any(|(a, b)| (a.0 - b.0).abs() > 0.3 || (a.1 - b.1).abs() > 2.0 || a.2 != b.2);
        let trigger = if moved {
            "estimate moved"
        } else if s.t_s >= self.next_replan_s {
            "steady"
        } else {
            return (None, None);
        };
        let rest = self.remainder(s);
        if rest.len() < 2 {
            return (None, None);
        }
        let (samples, min_windows) = (self.setup.replan.samples, self.setup.replan.min_windows);
        let seed = 2 + s.t_s as u64;
        let table = self.filter.soil_table(samples, seed);
        let settled = self.filter.settled_table(&table, seed, min_windows);
        let ground = Ground {
            table: &table,
            settled: settled.as_ref(),
        };
        let r = self.replanner.as_mut().expect("checked above");
        let out = r.decide_on(s.t_s, s.pose, &rest, &ground, trigger);
        self.next_replan_s = s.t_s + self.setup.replan.every_s;
        self.replanned_on = now;
        (Some(out.0), out.1)
    }

    /// The path from the rover at `s` to the goal: its position, then the path's points ahead
    /// of the nearest one.
    fn remainder(&mut self, s: &Sample) -> Vec<[f32; 2]> {
        let d2 = |p: &[f64; 2]| (p[0] - s.pose.x_m).powi(2) + (p[1] - s.pose.y_m).powi(2);
        let ahead = (self.progress + 200).min(self.path.len());
        if let Some((k, _)) = self.path[self.progress..ahead]
            .iter()
            .enumerate()
            .min_by(|a, b| d2(a.1).total_cmp(&d2(b.1)))
        {
            self.progress += k;
        }
        let mut pts = vec![[s.pose.x_m as f32, s.pose.y_m as f32]];
        pts.extend(
            self.path[(self.progress + 1).min(self.path.len())..]
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32]),
        );
        pts
    }

    fn predict_rest(&mut self, s: &Sample) -> Option<RestPrediction> {
        // From the rover's heading and speed, not from rest along the path.
        let moving = Some(moving_start(&self.samples, MOTION_SPAN_S)?);
        let pts = self.remainder(s);
        if pts.len() < 2 {
            return None;
        }
        let paths = [NamedPath {
            name: "rest".into(),
            points: pts,
        }];
        // With the map's height error declared, a sample per draw of it (the bumps' spread is
        // wider than the posterior's).
        let n = match &self.bumps {
            Some(b) => self.setup.samples.max(b.draws()),
            None => self.setup.samples,
        };
        let table = self.filter.soil_table(n, 1);
        // Sample 0 is every class's posterior mean: the same soils in every row.
        let n_cls = table.len() / n.max(1);
        let at_mean: Vec<_> = (0..n)
            .flat_map(|_| table[..n_cls].iter().cloned())
            .collect();
        let mut roll = |table: &[_]| match &mut self.bumps {
            Some(b) => {
                b.set_soils(table);
                predicted_on_bumps(b, &paths, moving)
            }
            None => {
                let plant = Arc::new((*self.plant).clone().with_soils(table));
                predicted(&plant, &paths, moving)
            }
        };
        let learned = roll(&table)?;
        let learned_at_mean = roll(&at_mean);
        let on_map = predicted(&self.plant, &paths, moving)?;
        // The pose, the rims and the energy are the follower's sensing latency old (as the
        // rollouts take them): the prediction is of the rest from the instant they describe.
        let latency_s = self.setup.rover.follower.sensing_latency_s as f64;
        Some(RestPrediction {
            at_t_s: s.t_s - latency_s,
            at_travel_m: self.travel_m,
            at_energy_j: s.energy_j,
            learned,
            learned_at_mean,
            on_map,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::height_error::HeightError;

    #[test]
    fn a_declared_height_error_must_fit_the_map_its_cell_and_the_memory_of_its_draws() {
        let mut map = Terrain::load("terrains/rough-field.toml").unwrap();
        let h = |correlation_m| HeightError {
            sigma_m: 0.03,
            correlation_m,
        };
        assert_eq!(LearnSetup::height_error_fits(&map, &h(1.0)), Ok(()));
        let e = LearnSetup::height_error_fits(&map, &h(0.05)).unwrap_err();
        assert!(e.contains("the map's cell of 0.1 m"), "{e}");
        // A 6000 x 6000 map: 16 draws of it would hold 4.3 GiB.
        map.height.nx = 6000;
        map.height.ny = 6000;
        map.height.data = vec![0.0; 6000 * 6000];
        let e = LearnSetup::height_error_fits(&map, &h(1.0)).unwrap_err();
        assert!(
            e.contains("16 draws") && e.contains("4.3 GiB") && e.contains("--window"),
            "{e}"
        );
    }
}
