//! The re-ranking's timing (`hfta bench --replan`): one decision at hfta-512's scale (512
//! fresh candidates from the rover's position and the remainder of the chosen path, under soil
//! samples of the soil filter's), and the drive loop's period at its 9 Hz while re-rankings run
//! back to back beside it, as they do in a drive (the re-ranker's one-thread pool).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::learn::{FilterSettings, SoilFilter};
use crate::pipeline::{self, PipelineError};
use crate::pose::Pose2;
use crate::replan::{ReplanMode, ReplanSettings, Replanner};
use crate::rollout::Rover;
use crate::rollout::backend::Backend;
use crate::terrain::{SoilLibrary, Terrain};

/// What the re-ranking bench measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ReplanTimes {
    /// Fresh candidates per decision.
    pub candidates: usize,
    /// Posterior soil samples each is rolled out under.
    pub samples: usize,
    /// Wall time of each decision, s.
    pub decision_s: Vec<f64>,
    /// The loop's target period, s.
    pub period_target_s: f64,
    /// The loop's periods while re-ranking ran, s.
    pub periods_s: Vec<f64>,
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

    /// The period's median, 95th percentile and largest, s.
    pub fn period_stats_s(&self) -> [f64; 3] {
        let mut s = self.periods_s.clone();
        s.sort_by(f64::total_cmp);
        let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize];
        [at(0.5), at(0.95), at(1.0)]
    }
}

/// Plan hfta-512 on `t` (hemisphere), then time `repeat` re-rankings from 2 m along its chosen
/// path with `candidates` fresh candidates under `samples` soil samples, and a 9 Hz loop of
/// `loop_s` seconds beside back-to-back re-rankings.
pub fn study(
    t: &Terrain,
    candidates: usize,
    samples: usize,
    repeat: usize,
    loop_s: f64,
) -> Result<ReplanTimes, PipelineError> {
    let req = super::hfta512_request(candidates);
    let out = pipeline::plan(t, &req, &mut Backend::Cpu, &mut |_, _, _| {})?;
    let chosen = out.chosen()?;
    let pts = out.batch.path_points(chosen.candidate).to_vec();
    // The rover 2 m along the chosen path, heading along it.
    let mut k = 1;
    let mut d = 0.0;
    while k + 1 < pts.len() && d < 2.0 {
        d += (pts[k][0] - pts[k - 1][0]).hypot(pts[k][1] - pts[k - 1][1]);
        k += 1;
    }
    let pose = Pose2 {
        x_m: pts[k][0] as f64,
        y_m: pts[k][1] as f64,
        yaw_rad: ((pts[k + 1][1] - pts[k][1]) as f64).atan2((pts[k + 1][0] - pts[k][0]) as f64),
    };
    let remainder = pts[k..].to_vec();
    let rover: Rover = req.rover.clone();
    let lib = SoilLibrary::builtin().classes().to_vec();
    let filter = SoilFilter::new(t, &rover, &lib, FilterSettings::default())?;
    let table = filter.soil_table(samples, 1);
    let settings = ReplanSettings {
        mode: ReplanMode::Auto,
        candidates,
        samples,
        ..Default::default()
    };
    let map = Arc::new(t.clone());
    let goal = super::HFTA512_GOAL;
    let mut r = Replanner::new(
        map.clone(),
        rover.clone(),
        req.batch,
        goal,
        settings.clone(),
    )?;
    let mut decision_s = Vec::new();
    for _ in 0..repeat.max(1) {
        let (dec, _) = r.decide(0.0, pose, &remainder, &table, "bench");
        decision_s.push(dec.took_s);
    }
    // The loop beside back-to-back re-rankings.
    let stop = Arc::new(AtomicBool::new(false));
    let (stop2, table2, rem2) = (stop.clone(), table.clone(), remainder.clone());
    let mut r2 = Replanner::new(map, rover, req.batch, goal, settings)?;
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
    Ok(ReplanTimes {
        candidates,
        samples,
        decision_s,
        period_target_s: period,
        periods_s,
    })
}
