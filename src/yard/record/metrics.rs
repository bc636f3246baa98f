//! A drive's metrics (thesis 6.2): the JSON written beside each drive log, read by `hfta
//! report`, `hfta train` and the tests. This module owns that format.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::control::ControllerKind;

/// Per-run metrics (thesis 6.2).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Metrics {
    /// Controller.
    pub controller: ControllerKind,
    /// Terrain label (e.g. sand, wood).
    pub terrain: String,
    /// Path name.
    pub path: String,
    /// Pose2 source.
    pub pose: String,
    /// Path length (eq. 7), m.
    pub length_m: f64,
    /// Run time tau, s.
    pub time_s: f64,
    /// v_avg = distance driven / time, m/s (the poses' distance, not the path's length: a
    /// robot that started at the goal did not drive the path).
    pub v_avg: f64,
    /// Distance driven, summed over the logged poses, m (absent in files from before it was
    /// recorded).
    #[serde(default)]
    pub driven_m: f64,
    /// Total path error delta (eq. 2), m s.
    pub path_error_ms: f64,
    /// delta_avg = delta / tau, m.
    pub delta_avg: f64,
    /// Total slip: sum of |sigma| over slip windows, m.
    pub total_slip_m: f64,
    /// sigma_avg = total slip / tau, m/s.
    pub sigma_avg: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Whether the last waypoint was reached.
    pub reached: bool,
    /// Checksum errors and skipped bytes seen on the link.
    pub link_errors: u64,
    /// The path driven (yard frame), as an outline for reports and the view: every point up
    /// to [`OUTLINE_POINTS`], else that many picked evenly along it, both ends kept
    /// ([`outline`]). The path itself is referred to by `path_file`, `path` and
    /// `path_point_count`: the metrics never embed every point (a 1 um carrot made them 1.9 GB).
    pub path_points: Vec<[f64; 2]>,
    /// The file the path came from (the plan or paths JSON given to `hfta drive`), its name
    /// in it being `path`; absent for a path built in code and in older files.
    #[serde(default)]
    pub path_file: Option<String>,
    /// Points of the path the drive followed (evenly spaced at the follower's spacing); 0 in
    /// older files, whose `path_points` hold them all.
    #[serde(default)]
    pub path_point_count: u64,
    /// For a neural run: the runs its network was trained on (`controller,terrain,path`).
    #[serde(default)]
    pub trained_on: Vec<String>,
    /// For a camera run: frames, failures and the error against the simulator's truth.
    #[serde(default)]
    pub camera: Option<CameraStats>,
    /// Wheel energy the robot spent (eq. 3), J, where it reports it (hfta's simulator does).
    #[serde(default)]
    pub energy_j: Option<f64>,
    /// What the plan's rollouts predicted for this path (`drive --plan`).
    #[serde(default)]
    pub predicted: Option<crate::plan_file::Prediction>,
    /// How the run ended (absent in files from before it was recorded).
    #[serde(default)]
    pub ended: Option<Ending>,
    /// Why, when it ended before the goal: the error as `hfta drive` printed it.
    #[serde(default)]
    pub why: Option<String>,
    /// What the drive learnt of the ground (`drive --learn`).
    #[serde(default)]
    pub learning: Option<Learning>,
}

/// What a drive learnt of the ground: the soil filter's last estimate, its windows, its cost,
/// and the rest of the drive predicted from where the rover stood beside what it then did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Learning {
    /// The last estimate.
    pub estimate: crate::learn::SoilEstimate,
    /// The rest of the drive, predicted and executed.
    pub rest: Option<crate::learn::rest::RestOutcome>,
    /// Filter updates reported.
    pub reports: u32,
    /// Median and largest wall time of an update (with its prediction), s.
    pub update_median_s: f64,
    /// Largest.
    pub update_max_s: f64,
    /// Every re-ranking (`--replan`): when, why, the remainder and the best fresh candidate,
    /// what it decided and why.
    #[serde(default)]
    pub decisions: Vec<crate::replan::Decision>,
    /// Paths switched to.
    #[serde(default)]
    pub switches: u32,
}

/// The most points of a path the metrics keep as its outline ([`Metrics::path_points`]): a
/// 10 m path at 1 cm, some 32 KB of JSON.
pub const OUTLINE_POINTS: usize = 1000;

/// `points` as an outline of at most [`OUTLINE_POINTS`]: all of them when they are that few,
/// else that many at evenly spaced indices, the first and the last always among them.
pub fn outline(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = points.len();
    if n <= OUTLINE_POINTS {
        return points.to_vec();
    }
    let last = (OUTLINE_POINTS - 1) as f64;
    (0..OUTLINE_POINTS)
        .map(|k| points[((k as f64 / last) * (n - 1) as f64).round() as usize])
        .collect()
}

/// How a drive ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ending {
    /// The follower's stop rule fired at the goal.
    Reached,
    /// The controller or the view's Quit key ended it.
    Quit,
    /// Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1 or another ending signal
    /// ([`crate::stop_signals`]).
    Interrupted,
    /// The time budget ran out.
    Timeout,
    /// The link to the robot failed or the robot stopped reporting.
    LinkLost,
    /// The pose source gave no pose (the camera failed, or the server is no simulator).
    NoPose,
    /// The log could not be written, or the run could not start.
    Failed,
}

impl Metrics {
    /// Read a run's metrics: the JSON itself, or the JSON beside a drive log (`run.csv` ->
    /// `run.json`).
    pub fn read(path: &Path) -> Result<Self, crate::io::InputError> {
        let json = if path.extension().is_some_and(|e| e == "json") {
            path.to_path_buf()
        } else {
            path.with_extension("json")
        };
        let text = crate::io::read_text(&json)?;
        let m: Self = crate::io::parse_json(&json, &text)?;
        m.check(&json)?;
        Ok(m)
    }

    /// Check every number a report draws on against the range a drive can record
    /// ([`crate::yard::record::limits`]): errors name `path` and the field.
    pub fn check(&self, path: &Path) -> Result<(), crate::io::InputError> {
        use crate::yard::record::limits::Quantity as Q;
        let field = |name: String, q: Q, v: f64| {
            q.check(v)
                .map(|_| ())
                .map_err(|e| crate::io::InputError::field(path, name, e))
        };
        for (name, q, v) in [
            ("length_m", Q::Distance, self.length_m),
            ("time_s", Q::Time, self.time_s),
            ("v_avg", Q::Speed, self.v_avg),
            ("driven_m", Q::Distance, self.driven_m),
            ("path_error_ms", Q::ErrorTime, self.path_error_ms),
            ("delta_avg", Q::Distance, self.delta_avg),
            ("total_slip_m", Q::Distance, self.total_slip_m),
            ("sigma_avg", Q::Speed, self.sigma_avg),
        ] {
            field(name.into(), q, v)?;
        }
        if let Some(e) = self.energy_j {
            field("energy_j".into(), Q::Energy, e)?;
        }
        for (k, p) in self.path_points.iter().enumerate() {
            for (c, v) in p.iter().enumerate() {
                field(format!("path_points[{k}][{c}]"), Q::Position, *v)?;
            }
        }
        if let Some(p) = &self.predicted {
            for (name, q, v) in [
                ("predicted.time_s", Q::Time, p.time_s),
                ("predicted.energy_j", Q::Energy, p.energy_j),
                ("predicted.path_error_ms", Q::ErrorTime, p.path_error_ms),
                ("predicted.slip_dist_m", Q::Distance, p.slip_dist_m),
            ] {
                field(name.into(), q, v as f64)?;
            }
            if !p.cost.is_finite() {
                let e = format!("a finite cost, got {}", p.cost);
                return Err(crate::io::InputError::field(path, "predicted.cost", e));
            }
        }
        Ok(())
    }

    /// Write them as pretty JSON, atomically (a temporary file, then a rename).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        crate::io::write_json_atomic(path, self)
    }
}

/// How the camera did over a run.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct CameraStats {
    /// Frames received.
    pub frames: u64,
    /// Frames that gave a pose.
    pub ok: u64,
    /// Frames without the rover.
    pub not_found: u64,
    /// Frames that failed a check (corrupted, torn, a dot missing).
    pub unreliable: u64,
    /// Frames the simulator says it corrupted.
    pub corrupted_by_sim: u64,
    /// Of those, how many still gave a pose (their band missed the rover or left it intact).
    pub corrupted_accepted: u64,
    /// Camera rate, frames per second of run.
    pub rate_hz: f64,
    /// Mean processing time per frame, ms.
    pub mean_ms: f64,
    /// Position error against the truth, cm: p50, p95, max (empty without truth).
    pub position_cm: Vec<f64>,
    /// Heading error, deg: p50, p95, max.
    pub heading_deg: Vec<f64>,
}

impl CameraStats {
    /// Percentiles p50, p95 and max of `v` (empty stays empty).
    pub fn summary(v: &mut [f64]) -> Vec<f64> {
        if v.is_empty() {
            return vec![];
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        vec![at(0.5), at(0.95), at(1.0)]
    }

    /// One line for people.
    pub fn line(&self) -> String {
        let dist = |name: &str, unit: &str, v: &[f64]| match v {
            [a, b, c] => format!("{name} p50 {a:.2} p95 {b:.2} max {c:.2} {unit}"),
            _ => format!("{name}: no truth"),
        };
        format!(
            "camera: {} frames at {:.1} Hz, {} ok, {} not found, {} unreliable ({} corrupted by the sim, {} of those still usable); {:.2} ms/frame; {}; {}",
            self.frames,
            self.rate_hz,
            self.ok,
            self.not_found,
            self.unreliable,
            self.corrupted_by_sim,
            self.corrupted_accepted,
            self.mean_ms,
            dist("position error", "cm", &self.position_cm),
            dist("heading error", "deg", &self.heading_deg),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn learning() -> Learning {
        use crate::learn::rest::{Predicted, RestOutcome, RestPrediction};
        let p = |t, e| Predicted {
            outcome: crate::rollout::Outcome::Reached,
            time_s: t,
            energy_j: e,
        };
        let rest = RestPrediction {
            at_t_s: 7.0,
            at_travel_m: 2.1,
            at_energy_j: Some(30.0),
            learned: p(20.0, 100.0),
            learned_at_mean: Some(p(20.5, 95.0)),
            on_map: p(18.0, 70.0),
        };
        Learning {
            estimate: crate::learn::SoilEstimate {
                classes: Vec::new(),
                windows_used: 12,
                windows_skipped: 3,
                height_error: None,
            },
            rest: Some(RestOutcome::new(&rest, 27.0, Some(130.0))),
            reports: 15,
            update_median_s: 0.004,
            update_max_s: 0.02,
            decisions: Vec::new(),
            switches: 0,
        }
    }

    #[test]
    fn a_rest_outcome_measures_each_prediction_against_what_followed() {
        let r = learning().rest.unwrap();
        // 20 s and 100 J after the prediction at 7 s and 30 J; learned 20 s / 100 J, map 18 / 70.
        assert_eq!((r.time_s, r.energy_j), (20.0, Some(100.0)));
        assert!(r.learned_time_gap.abs() < 1e-12 && (r.map_time_gap - 0.1).abs() < 1e-12);
        assert!((r.map_energy_gap.unwrap() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn an_outline_is_bounded_and_keeps_both_ends() {
        let few: Vec<[f64; 2]> = (0..10).map(|k| [k as f64, 0.0]).collect();
        assert_eq!(outline(&few), few);
        let many: Vec<[f64; 2]> = (0..1_000_003).map(|k| [k as f64 * 1e-6, 0.0]).collect();
        let o = outline(&many);
        assert_eq!(o.len(), OUTLINE_POINTS);
        assert_eq!((o[0], o[o.len() - 1]), (many[0], many[many.len() - 1]));
        // Evenly spread: no gap more than one step over the mean.
        let step = (many.len() - 1) as f64 * 1e-6 / (OUTLINE_POINTS - 1) as f64;
        assert!(
            o.windows(2)
                .all(|w| (w[1][0] - w[0][0] - step).abs() <= 1e-6 + 1e-12)
        );
    }

    #[test]
    fn metrics_round_trip_through_their_json() {
        let m = Metrics {
            controller: ControllerKind::Adaptive,
            terrain: "sand".into(),
            path: "curvy-cw".into(),
            pose: "sim".into(),
            length_m: 6.0,
            time_s: 27.8,
            v_avg: 5.9 / 27.8,
            driven_m: 5.9,
            path_error_ms: 0.17,
            delta_avg: 0.17 / 27.8,
            total_slip_m: 1.35,
            sigma_avg: 1.35 / 27.8,
            cycles: 250,
            reached: true,
            link_errors: 2,
            path_points: vec![[0.5, 1.5], [1.0, 1.6]],
            path_file: Some("plan.json".into()),
            path_point_count: 2,
            trained_on: vec!["Adaptive,sand,curvy-cw".into()],
            camera: None,
            energy_j: Some(148.2),
            predicted: Some(crate::plan_file::Prediction {
                outcome: crate::rollout::Outcome::Reached,
                time_s: 27.8,
                energy_j: 148.1,
                path_error_ms: 0.15,
                slip_dist_m: 1.35,
                cost: 0.9,
            }),
            ended: Some(Ending::Interrupted),
            why: Some("interrupted; robot stopped".into()),
            learning: Some(learning()),
        };
        let dir = std::env::temp_dir().join(format!("hfta-metrics-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("run.csv");
        m.write(&log.with_extension("json")).unwrap();
        // Read back through the log's name, as `hfta report run.csv` does.
        let back = Metrics::read(&log).unwrap();
        assert_eq!(
            serde_json::to_value(&back).unwrap(),
            serde_json::to_value(&m).unwrap()
        );
        std::fs::write(dir.join("bad.json"), "{\"controller\": \"Fast\"}").unwrap();
        let e = Metrics::read(&dir.join("bad.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json") && e.contains("line 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
