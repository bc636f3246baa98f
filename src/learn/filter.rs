//! The soil filter: one regularized particle filter per soil class of the map, over
//! [`Hypothesis`]es of what that class really is, updated from windows of the drive replayed
//! on the rollouts' plant ([`super::replay`]).
//!
//! The prior of a class mixes its map soil, scattered twice as wide as the batch's soil
//! samples, with every class of the soil library at the samples' width (the ground may be
//! another soil altogether: boards sanded over, sand where the map has wood). A window updates
//! the class that carried at least [`FilterSettings::dominance`] of its wheel-samples; its K
//! particles are replayed in one plant whose soil table holds them as K samples, the other
//! classes at their posterior means. The weights multiply by the likelihood of the observed
//! poses (and energy where the robot reports it); below half the particles' effective number,
//! they are resampled (systematic) and jittered (Musso et al., "Improving regularised particle
//! filters", 2001). Where the map declares its height error, each window's likelihood is
//! marginalised over draws of it ([`super::bumps`]).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::bumps::{Bumps, WindowSpread};
use super::energy_noise::{EnergyFit, NoiseScale};
use super::estimate::{ClassEstimate, SoilEstimate};
use super::hypothesis::Hypothesis;
use super::observation::{Sample, travel_m};
use super::replay::{classes_under, replay};
use super::weights::{lse_normalise, systematic, weights};
use crate::rollout::{BatchSpec, Plant, RolloutError, Rover};
use crate::terrain::height_error::HeightError;
use crate::terrain::{SoilParams, Terrain};

/// How the filter weighs and moves its particles.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterSettings {
    /// Particles per soil class (256: at 64, the prior's few particles per library soil left
    /// the rest after three windows on firm ground to whichever draw survived; README,
    /// "256 particles, not 64").
    pub particles: usize,
    /// Length of a replayed window, s.
    pub window_s: f64,
    /// Windows over less travel than this carry no slip to speak of and are skipped, m.
    pub min_travel_m: f64,
    /// Pose error sigma: this plus [`Self::pos_sigma_rel`] of the travel so far in the window, m.
    pub pos_sigma_m: f64,
    /// Relative part of the pose error sigma.
    pub pos_sigma_rel: f64,
    /// Energy error sigma: this share of the observed energy plus [`Self::energy_sigma_j`].
    pub energy_sigma_rel: f64,
    /// Absolute part of the energy error sigma, J.
    pub energy_sigma_j: f64,
    /// Learn a scale of that sigma per class from the windows' evidence
    /// ([`super::energy_noise`]); `false`: the sigma as set.
    pub energy_noise_learnt: bool,
    /// Independent observations a window counts as (its samples' errors are correlated).
    pub window_weight: f64,
    /// Share of a window's wheel-samples one class must carry for the window to update it.
    pub dominance: f64,
    /// Width of the prior around the map's soil, in the batch's soil-sample sigmas.
    pub prior_width: f32,
    /// Share of the prior on the map's own soil (the rest spread over the library).
    pub prior_map_share: f64,
    /// Jitter after a resampling, in the soil-sample sigmas.
    pub jitter_width: f32,
    /// Plant step of the replays, s.
    pub dt_s: f32,
    /// Seed of the prior, resampling and jitter (and of the height error's draws).
    pub seed: u64,
    /// The map's declared height error (`--height-error`), which the likelihood marginalises
    /// over ([`super::bumps`]); `None`: the map's heights are taken as exact.
    pub height_error: Option<HeightError>,
    /// Draws of that error.
    pub height_draws: usize,
}

impl Default for FilterSettings {
    fn default() -> Self {
        Self {
            particles: 256,
            window_s: 2.0,
            min_travel_m: 0.2,
            pos_sigma_m: 0.01,
            pos_sigma_rel: 0.03,
            energy_sigma_rel: 0.05,
            energy_sigma_j: 0.5,
            energy_noise_learnt: true,
            window_weight: 3.0,
            dominance: 0.8,
            prior_width: 2.0,
            prior_map_share: 0.5,
            jitter_width: 0.15,
            dt_s: 0.02,
            seed: 11,
            height_error: None,
            height_draws: 8,
        }
    }
}

/// The filter of one class of the map.
#[derive(Clone, Debug)]
struct ClassFilter {
    particles: Vec<Hypothesis>,
    /// Log weights, normalised so the largest is 0.
    log_w: Vec<f64>,
    updates: u32,
    /// The library index of the map's own soil for this class.
    map_base: usize,
    /// The energy likelihood's scale learnt from this class's windows.
    noise: NoiseScale,
}

/// What one window did.
#[derive(Clone, Debug, PartialEq)]
pub enum Update {
    /// The window updated this map class (index into the map's soils).
    Updated {
        /// Map class index.
        class: usize,
        /// Effective number of particles after the update (before any resampling).
        ess: f64,
        /// The particles were resampled.
        resampled: bool,
    },
    /// The window was not used, and why.
    Skipped(&'static str),
}

/// A soil table without the classes learnt from too few windows
/// ([`SoilFilter::settled_table`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SettledTable {
    /// `samples x map classes`, as [`SoilFilter::soil_table`].
    pub table: Vec<SoilParams>,
    /// The classes sampled as unlearnt though some window updated them, with their windows.
    pub young: Vec<(String, u32)>,
}

/// The online soil filter of a drive.
#[derive(Clone, Debug)]
pub struct SoilFilter {
    /// The map's plant, its soil table replaced in place for each update.
    plant: Plant,
    /// Draws of the map's declared height error, where one is declared.
    bumps: Option<Bumps>,
    /// The map's soils.
    map_soils: Vec<SoilParams>,
    /// The hypotheses' base classes: the library, and the map's soils it lacks.
    library: Vec<SoilParams>,
    classes: Vec<ClassFilter>,
    settings: FilterSettings,
    rng: ChaCha8Rng,
    used: u32,
    skipped: u32,
}

impl SoilFilter {
    /// A filter for `rover` driving on `map`, its hypotheses spanning `library` (the soils
    /// file's classes; the map's own are added where missing).
    pub fn new(
        map: &Terrain,
        rover: &Rover,
        library: &[SoilParams],
        settings: FilterSettings,
    ) -> Result<Self, RolloutError> {
        if settings.particles < 2 {
            return Err(RolloutError::Setting {
                field: "particles",
                expected: "at least 2".into(),
            });
        }
        let spec = BatchSpec {
            dt: settings.dt_s,
            ..Default::default()
        };
        let plant = Plant::new(map, rover, &spec)?;
        let bumps = match settings.height_error {
            Some(h) => Some(Bumps::new(
                map,
                &plant,
                h,
                settings.height_draws,
                settings.seed,
            )?),
            None => None,
        };
        let mut lib: Vec<SoilParams> = library.to_vec();
        let mut map_base = Vec::new();
        for s in &map.soils {
            let k = match lib.iter().position(|l| l.name == s.name) {
                Some(k) => {
                    // The map's numbers are the map's, whatever the library says.
                    lib[k] = s.clone();
                    k
                }
                None => {
                    lib.push(s.clone());
                    lib.len() - 1
                }
            };
            map_base.push(k);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        let k = settings.particles;
        let n_map = ((k as f64) * settings.prior_map_share).round() as usize;
        let classes = map_base
            .iter()
            .map(|&b| {
                let particles: Vec<Hypothesis> = (0..k)
                    .map(|j| {
                        if j == 0 {
                            Hypothesis::nominal(b)
                        } else if j < n_map {
                            Hypothesis::draw(b, settings.prior_width, &mut rng)
                        } else {
                            Hypothesis::draw((j - n_map) % lib.len(), 1.0, &mut rng)
                        }
                    })
                    .collect();
                ClassFilter {
                    log_w: vec![0.0; particles.len()],
                    particles,
                    updates: 0,
                    map_base: b,
                    noise: NoiseScale::default(),
                }
            })
            .collect();
        Ok(Self {
            plant,
            bumps,
            map_soils: map.soils.clone(),
            library: lib,
            classes,
            settings,
            rng,
            used: 0,
            skipped: 0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &FilterSettings {
        &self.settings
    }

    /// The posterior mean soil of map class `c`.
    fn mean_soil(&self, c: usize) -> SoilParams {
        let f = &self.classes[c];
        let w = weights(&f.log_w);
        let soils: Vec<SoilParams> = f.particles.iter().map(|h| h.soil(&self.library)).collect();
        let gm = |g: &dyn Fn(&SoilParams) -> f64| -> f32 {
            soils
                .iter()
                .zip(&w)
                .map(|(s, w)| w * g(s).max(1e-30).ln())
                .sum::<f64>()
                .exp() as f32
        };
        let n = soils
            .iter()
            .zip(&w)
            .map(|(s, w)| w * s.n as f64)
            .sum::<f64>() as f32;
        let tan_phi = gm(&|s| (s.phi_rad as f64).tan());
        SoilParams {
            name: self.map_soils[c].name.clone(),
            n,
            k_c: gm(&|s| s.k_c as f64),
            k_phi: gm(&|s| s.k_phi as f64),
            c_pa: gm(&|s| s.c_pa as f64),
            phi_rad: tan_phi.atan(),
            k_shear_m: gm(&|s| s.k_shear_m as f64),
            density_kg_m3: self.map_soils[c].density_kg_m3,
            source: "posterior mean of the drive's soil filter".into(),
        }
    }

    /// Use one window of the drive (samples in time order, the newest last; only its last
    /// [`FilterSettings::window_s`] is replayed).
    pub fn update(&mut self, samples: &[Sample]) -> Update {
        let Some(last) = samples.last() else {
            return self.skip("no samples");
        };
        let from = samples
            .iter()
            .position(|s| s.t_s >= last.t_s - self.settings.window_s)
            .unwrap_or(0);
        let window = &samples[from..];
        if window.len() < 3 {
            return self.skip("fewer than three samples");
        }
        if window.iter().any(|s| s.stalled) {
            return self.skip("a motor stalled");
        }
        if travel_m(window) < self.settings.min_travel_m {
            return self.skip("too little travel");
        }
        let under = classes_under(&self.plant, window);
        let Some(&(class, share)) = under.first() else {
            return self.skip("off the map");
        };
        if share < self.settings.dominance {
            return self.skip("mixed soils under the wheels");
        }
        let c = class as usize;
        let means: Vec<SoilParams> = (0..self.classes.len()).map(|k| self.mean_soil(k)).collect();
        let spread = self.bump_spread(&means, window);
        let rows = self.hypothesis_table(c, &means);
        self.plant.set_soils(&rows);
        let (pose_ll, energy) = self.log_likelihoods(c, window, spread.as_ref());
        let learnt = self.settings.energy_noise_learnt;
        let f = &mut self.classes[c];
        let ll: Vec<f64> = if learnt {
            f.noise.weigh(&f.log_w, &pose_ll, &energy)
        } else {
            (0..pose_ll.len())
                .map(|i| pose_ll[i] - energy[i].map_or(0.0, |e| e.half_chi2()))
                .collect()
        };
        for (w, l) in f.log_w.iter_mut().zip(&ll) {
            *w += l;
        }
        lse_normalise(&mut f.log_w);
        f.updates += 1;
        let w = weights(&f.log_w);
        let ess = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
        let resampled = ess < 0.5 * f.particles.len() as f64;
        if resampled {
            let u0: f64 = self.rng.random::<f64>();
            let idx = systematic(&w, f.particles.len(), u0);
            let old = std::mem::take(&mut f.particles);
            f.particles = idx.into_iter().map(|i| old[i]).collect();
            for h in f.particles.iter_mut() {
                h.jitter(self.settings.jitter_width, &mut self.rng);
            }
            f.log_w.iter_mut().for_each(|w| *w = 0.0);
        }
        self.used += 1;
        Update::Updated {
            class: c,
            ess,
            resampled,
        }
    }

    fn skip(&mut self, why: &'static str) -> Update {
        self.skipped += 1;
        Update::Skipped(why)
    }

    /// What the declared height error makes of `window` ([`Bumps::spread`]) under `means`
    /// (every class's posterior mean); `None` where no error is declared (or the replays
    /// stopped).
    fn bump_spread(&mut self, means: &[SoilParams], window: &[Sample]) -> Option<WindowSpread> {
        let bumps = self.bumps.as_mut()?;
        bumps.set_soils(means);
        self.plant.set_soils(means);
        bumps.spread(&self.plant, 0, window)
    }

    /// The soil table of an update of class `c`: each of its particles as a soil sample, the
    /// other classes at their posterior `means`.
    fn hypothesis_table(&self, c: usize, means: &[SoilParams]) -> Vec<SoilParams> {
        let n_cls = self.map_soils.len();
        let f = &self.classes[c];
        let mut rows = Vec::with_capacity(f.particles.len() * n_cls);
        for h in &f.particles {
            for (k, m) in means.iter().enumerate() {
                rows.push(if k == c {
                    h.soil(&self.library)
                } else {
                    m.clone()
                });
            }
        }
        rows
    }

    /// The pose log likelihood of `window` under each particle of class `c`, replayed on the
    /// plant whose soil table is [`Self::hypothesis_table`]'s, and its energy beside the
    /// observed (`None` where the robot reports none or the replay stopped); with the height
    /// error's `spread`, each replay's energy is shifted by its mean and the sigmas widened by
    /// its spreads.
    fn log_likelihoods(
        &self,
        c: usize,
        window: &[Sample],
        spread: Option<&WindowSpread>,
    ) -> (Vec<f64>, Vec<Option<EnergyFit>>) {
        let (plant, f) = (&self.plant, &self.classes[c]);
        let st = &self.settings;
        let n = window.len();
        let mut travel = vec![0.0; n];
        for k in 1..n {
            let (a, b) = (&window[k - 1].pose, &window[k].pose);
            travel[k] = travel[k - 1] + (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
        }
        let e_obs = match (window[0].energy_j, window[n - 1].energy_j) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        (0..f.particles.len())
            .map(|k| {
                let r = replay(plant, k as u32, window);
                if r.stopped {
                    return (-1e3, None);
                }
                let mut chi2 = 0.0;
                for j in 1..n {
                    let sigma = st.pos_sigma_m + st.pos_sigma_rel * travel[j];
                    // A draw's pose departs in the plane, x and y each carrying half of it.
                    let var = sigma.powi(2) + spread.map_or(0.0, |s| 0.5 * s.pos_var_m2[j]);
                    let (o, p) = (&window[j].pose, &r.poses[j]);
                    chi2 += ((o.x_m - p.x_m).powi(2) + (o.y_m - p.y_m).powi(2)) / var;
                }
                let pose_ll = -0.5 * chi2 * st.window_weight / (n - 1) as f64;
                let energy = e_obs.map(|e| EnergyFit {
                    resid_j: r.energy_j + spread.map_or(0.0, |s| s.energy_shift_j) - e,
                    sigma_j: st.energy_sigma_rel * e.abs() + st.energy_sigma_j,
                    extra_var_j2: spread.map_or(0.0, |s| s.energy_var_j2),
                });
                (pose_ll, energy)
            })
            .unzip()
    }

    /// The estimate now.
    pub fn estimate(&self) -> SoilEstimate {
        let classes = (0..self.classes.len())
            .map(|c| {
                let f = &self.classes[c];
                let w = weights(&f.log_w);
                let mut share = vec![0.0; self.library.len()];
                for (h, w) in f.particles.iter().zip(&w) {
                    share[h.base] += w;
                }
                let (best, likely_share) =
                    share
                        .iter()
                        .enumerate()
                        .fold(
                            (f.map_base, -1.0),
                            |a, (k, s)| if *s > a.1 { (k, *s) } else { a },
                        );
                let soils: Vec<SoilParams> =
                    f.particles.iter().map(|h| h.soil(&self.library)).collect();
                let stat = |g: &dyn Fn(&SoilParams) -> f64| {
                    let m: f64 = soils.iter().zip(&w).map(|(s, w)| w * g(s)).sum();
                    let v: f64 = soils
                        .iter()
                        .zip(&w)
                        .map(|(s, w)| w * (g(s) - m).powi(2))
                        .sum();
                    (m, v.max(0.0).sqrt())
                };
                let (_, ln_k_phi_sd) = stat(&|s| (s.k_phi as f64).ln());
                let (phi_deg, phi_sd_deg) = stat(&|s| (s.phi_rad as f64).to_degrees());
                let (c_pa, _) = stat(&|s| s.c_pa as f64);
                ClassEstimate {
                    class: self.map_soils[c].name.clone(),
                    likely: self.library[best].name.clone(),
                    likely_share,
                    mean: self.mean_soil(c),
                    ln_k_phi_sd,
                    phi_deg,
                    phi_sd_deg,
                    c_kpa: c_pa / 1000.0,
                    updates: f.updates,
                    energy_noise_scale: if self.settings.energy_noise_learnt {
                        f.noise.mean_scale()
                    } else {
                        1.0
                    },
                }
            })
            .collect();
        SoilEstimate {
            classes,
            windows_used: self.used,
            windows_skipped: self.skipped,
            height_error: self.settings.height_error,
        }
    }

    /// A soil table of `samples` samples drawn from the posterior for the rollouts
    /// (`samples x map classes`, sample-major, as [`Plant::with_soils`] takes it): sample 0 is
    /// every class's posterior mean, the others a particle of each class drawn by weight. A
    /// class no window has updated is sampled as a one-shot plan samples it: its map soil, then
    /// the map soil scattered by the batch's soil-sample sigmas. (The prior's share on other
    /// library soils is there for a window to find another soil; it is not a belief to plan
    /// on, and its mean is looser than most map soils.)
    pub fn soil_table(&self, samples: usize, seed: u64) -> Vec<SoilParams> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n_cls = self.classes.len();
        let mut draws: Vec<Vec<usize>> = Vec::with_capacity(n_cls);
        for f in &self.classes {
            let w = weights(&f.log_w);
            let u0: f64 = rng.random::<f64>();
            let mut idx = systematic(&w, samples.max(1), u0);
            // Shuffled, so sample k pairs independent draws of the classes.
            for i in (1..idx.len()).rev() {
                idx.swap(i, rng.random_range(0..=i));
            }
            draws.push(idx);
        }
        let mut rows = Vec::with_capacity(samples * n_cls);
        for k in 0..samples {
            for (c, f) in self.classes.iter().enumerate() {
                rows.push(match (f.updates, k) {
                    (0, 0) => self.map_soils[c].clone(),
                    (0, _) => Hypothesis::draw(f.map_base, 1.0, &mut rng).soil(&self.library),
                    (_, 0) => self.mean_soil(c),
                    _ => f.particles[draws[c][k]].soil(&self.library),
                });
            }
        }
        rows
    }

    /// `table` ([`Self::soil_table`]'s, drawn with `seed`) with every class that fewer than
    /// `min_windows` windows have updated sampled as one no window has (its map soil, then the
    /// batch's scatter, from a draw stream of its own, so that every other class's rows stay
    /// `table`'s), with the names of those classes and their windows; `None` when no class is
    /// between 0 and `min_windows` windows. The re-ranker holds a switch to what it predicts
    /// under both tables: a saving only a class's first windows promise rests on ground the
    /// rover has barely driven ([`crate::replan::ReplanSettings::min_windows`]).
    pub fn settled_table(
        &self,
        table: &[SoilParams],
        seed: u64,
        min_windows: u32,
    ) -> Option<SettledTable> {
        let n_cls = self.classes.len();
        let young: Vec<usize> = (0..n_cls)
            .filter(|&c| (1..min_windows).contains(&self.classes[c].updates))
            .collect();
        if young.is_empty() {
            return None;
        }
        let mut rows = table.to_vec();
        for &c in &young {
            let f = &self.classes[c];
            let mut own =
                ChaCha8Rng::seed_from_u64(seed ^ (0x9E37_79B9_7F4A_7C15 * (c as u64 + 1)));
            rows[c] = self.map_soils[c].clone();
            for k in 1..rows.len() / n_cls {
                rows[k * n_cls + c] =
                    Hypothesis::draw(f.map_base, 1.0, &mut own).soil(&self.library);
            }
        }
        Some(SettledTable {
            table: rows,
            young: young
                .iter()
                .map(|&c| (self.map_soils[c].name.clone(), self.classes[c].updates))
                .collect(),
        })
    }
}
