//! The plan file (`plan.json`): what `hfta plan` chose and what its rollouts predicted, with
//! the rover and controller they simulated, so `hfta drive --plan` drives the same follower
//! and shows the prediction beside the execution. This module writes and reads it.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::control::follower::Law;
use crate::io::parse_json;
use crate::io::{InputError, read_text};
use crate::pipeline::{PipelineError, PlanOutcome, PlanRequest, StageTimes, Throughput};
use crate::refine::IterationStats;
use crate::rollout::cost::Score;
use crate::rollout::{Outcome, Rover};
use crate::terrain::Terrain;

/// What the rollouts predicted for one candidate (means over its soil samples).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Most common outcome.
    pub outcome: Outcome,
    /// Time to the goal, s.
    pub time_s: f32,
    /// Wheel energy (eq. 3), J.
    pub energy_j: f32,
    /// Path error (eq. 1-2), m s.
    pub path_error_ms: f32,
    /// Distance lost to slip, m.
    pub slip_dist_m: f32,
    /// HFTA cost (mean over the soil samples).
    pub cost: f32,
}

impl From<&Score> for Prediction {
    fn from(s: &Score) -> Self {
        Self {
            outcome: s.outcome,
            time_s: s.time_s,
            energy_j: s.energy_j,
            path_error_ms: s.path_error_ms,
            slip_dist_m: s.slip_dist_m,
            cost: s.cost_mean,
        }
    }
}

/// The chosen candidate.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Chosen {
    /// Candidate index.
    pub candidate: usize,
    /// Candidate name.
    pub name: String,
    /// The path as the rollouts drove it (resampled at the follower's spacing), m.
    pub points: Vec<[f32; 2]>,
    /// What the rollouts predicted for it.
    pub predicted: Prediction,
}

impl Chosen {
    /// The candidate `out` would drive ([`PlanOutcome::chosen`]) as the rollouts drove it:
    /// plan.json's `chosen`, and the Python module's `Plan.chosen`.
    pub fn of(out: &PlanOutcome) -> Result<Self, PipelineError> {
        let best = out.chosen()?;
        Ok(Self {
            candidate: best.candidate,
            name: best.name.clone(),
            points: out.batch.path_points(best.candidate).to_vec(),
            predicted: Prediction::from(best),
        })
    }
}

/// The whole plan file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlanFile {
    /// Terrain name.
    pub terrain: String,
    /// The rover the rollouts simulated, every setting (the follower and its timing too).
    pub rover: Rover,
    /// The follower's law the rollouts ran (files of older builds say `"adaptive": bool`).
    #[serde(alias = "adaptive", deserialize_with = "law_or_adaptive_flag")]
    pub law: Law,
    /// Rollout time step, s.
    pub dt_s: f32,
    /// Start, m.
    pub start: [f32; 2],
    /// Goal, m.
    pub goal: [f32; 2],
    /// Backend that ran the rollouts.
    pub backend: String,
    /// The chosen candidate and its prediction.
    pub chosen: Chosen,
    /// Stage times.
    pub times: StageTimes,
    /// Rollout throughput.
    pub throughput: Throughput,
    /// The D* Lite path, m.
    pub dstar: Vec<[f32; 2]>,
    /// The ranking, best first.
    pub ranking: Vec<Score>,
    /// Per refinement iteration: rollouts spent, best and elite cost, the distribution's mean
    /// and spread (one entry without refinement; none in files of older builds).
    #[serde(default)]
    pub refinement: Vec<crate::refine::IterationStats>,
    /// What an anytime plan screened and at what fidelity (none for a one-shot or
    /// cross-entropy plan, and in files of older builds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub screening: Option<crate::refine::anytime::Screening>,
    /// The DEM's coordinate system and the chosen path in it, when the terrain has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crs: Option<ChosenInCrs>,
}

/// A law, or the `adaptive` flag older plan files hold in its place.
fn law_or_adaptive_flag<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Law, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        Law(Law),
        Adaptive(bool),
    }
    Ok(match Either::deserialize(d)? {
        Either::Law(l) => l,
        Either::Adaptive(true) => Law::Adaptive,
        Either::Adaptive(false) => Law::Carrot,
    })
}

/// The chosen path in the DEM's own coordinates.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ChosenInCrs {
    /// How local metres map to the DEM's coordinates.
    pub georef: crate::terrain::georef::GeoRef,
    /// The chosen path's points: easting/northing, or lon/lat, in the DEM's units.
    pub points: Vec<[f64; 2]>,
}

impl PlanFile {
    /// The plan file of `out`, planned on `t` for `req` (`refinement`: the iterations'
    /// figures): its chosen candidate ([`PlanOutcome::chosen`]) as the rollouts drove it, and
    /// that path in the DEM's coordinates when the terrain has them. The one place a plan's
    /// outcome becomes its file.
    pub fn from_outcome(
        t: &Terrain,
        req: &PlanRequest,
        out: &PlanOutcome,
        refinement: Vec<IterationStats>,
    ) -> Result<Self, PipelineError> {
        let chosen = Chosen::of(out)?;
        let points = &chosen.points;
        Ok(Self {
            terrain: t.name.clone(),
            rover: req.rover.clone(),
            law: req.batch.law,
            dt_s: req.batch.dt,
            start: req.start,
            goal: req.goal,
            backend: out.backend.clone(),
            crs: t.georef.as_ref().map(|g| ChosenInCrs {
                georef: g.clone(),
                points: points.iter().map(|&p| g.to_crs(p)).collect(),
            }),
            chosen,
            times: out.times,
            throughput: out.throughput,
            dstar: out.planned.dstar.clone(),
            ranking: out.scores.clone(),
            refinement,
            screening: None,
        })
    }

    /// Read a plan file; errors name the file and the line.
    pub fn read(path: &Path) -> Result<Self, InputError> {
        let text = read_text(path)?;
        let f: Self = parse_json(path, &text)?;
        if f.chosen.points.len() < 2 {
            return Err(InputError::field(
                path,
                "chosen.points",
                "two points or more",
            ));
        }
        // Its own file, read as input: the rover is checked as a rover TOML is.
        f.rover.validate(path)?;
        Ok(f)
    }

    /// Write it atomically (a temporary file beside it, then a rename).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        crate::io::write_json_atomic(path, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_file_round_trips_and_bad_ones_name_the_problem() {
        let score = Score {
            rank: 1,
            candidate: 3,
            name: "cand3".into(),
            outcome: Outcome::Reached,
            energy_j: 12.5,
            path_error_ms: 0.25,
            time_s: 30.0,
            mean_slip: 0.1,
            slip_dist_m: 0.4,
            energy_per_m: Some(2.0),
            cost_mean: 0.9,
            cost_cvar90: 0.9,
            p_fail: 0.0,
        };
        let f = PlanFile {
            terrain: "mars-yard".into(),
            rover: Rover::p3at(),
            law: Law::Adaptive,
            dt_s: 0.02,
            start: [0.5, 1.5],
            goal: [5.5, 1.5],
            backend: "cpu".into(),
            chosen: Chosen {
                candidate: 3,
                name: "cand3".into(),
                points: vec![[0.5, 1.5], [1.0, 1.5], [5.5, 1.5]],
                predicted: Prediction::from(&score),
            },
            times: StageTimes::default(),
            throughput: Throughput::default(),
            dstar: vec![[0.5, 1.5], [5.5, 1.5]],
            ranking: vec![score],
            refinement: vec![],
            screening: None,
            crs: None,
        };
        let dir = std::env::temp_dir().join(format!("hfta-planfile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("plan.json");
        f.write(&p).unwrap();
        let g = PlanFile::read(&p).unwrap();
        assert_eq!(g.rover, f.rover);
        assert_eq!(g.chosen.points, f.chosen.points);
        assert_eq!(g.chosen.predicted, f.chosen.predicted);
        assert!(g.law == Law::Adaptive && g.ranking[0].name == "cand3");
        // A file of an older build says `"adaptive": true` where this one says the law.
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("\"law\": \"adaptive\""), "{text}");
        for (old, law) in [("true", Law::Adaptive), ("false", Law::Carrot)] {
            let legacy = text.replace("\"law\": \"adaptive\"", &format!("\"adaptive\": {old}"));
            std::fs::write(&p, legacy).unwrap();
            assert_eq!(PlanFile::read(&p).unwrap().law, law);
        }
        std::fs::write(&p, "{\"terrain\": 3}").unwrap();
        let e = PlanFile::read(&p).unwrap_err().to_string();
        assert!(e.contains("plan.json") && e.contains("line 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
