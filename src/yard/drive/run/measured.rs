//! What a drive measured: its metrics (thesis 6.2) and what its learner found, from the drive
//! loop's state when it ends.

use super::{DriveError, Loop};
use crate::learn::rest::RestOutcome;
use crate::yard::record::metrics::{Ending, Learning, Metrics};

impl Loop<'_> {
    /// The run's metrics (thesis 6.2), with how it ended.
    pub(super) fn metrics(&self, result: &Result<(), DriveError>) -> Metrics {
        let run = self.run;
        let length = crate::path::length(run.path);
        let time = self.st.last_fix_s();
        let last = self.robot.last_state();
        let ended = match result {
            Ok(()) if self.st.reached => Ending::Reached,
            Ok(()) => Ending::Quit,
            Err(e) => e.ending(),
        };
        Metrics {
            controller: self.ctl.kind(),
            terrain: run.terrain_label.to_string(),
            path: run.path_name.to_string(),
            pose: self.pose_src.name().to_string(),
            length_m: length,
            time_s: time,
            v_avg: self.st.driven_m / time.max(1e-6),
            driven_m: self.st.driven_m,
            path_error_ms: self.st.total_err_ms,
            delta_avg: self.st.total_err_ms / time.max(1e-6),
            total_slip_m: self.st.window.total_m,
            sigma_avg: self.st.window.total_m / time.max(1e-6),
            cycles: self.st.cycles,
            reached: self.st.reached,
            link_errors: last.map_or(0, |s| s.link_errors),
            path_points: crate::yard::record::metrics::outline(run.path),
            path_file: self.extras.path_file.clone(),
            path_point_count: run.path.len() as u64,
            trained_on: self.extras.trained_on.clone(),
            camera: self.extras.camera.as_ref().map(|c| c.camera_stats()),
            energy_j: last.and_then(|s| s.energy_j),
            predicted: run.predicted,
            ended: Some(ended),
            why: result.as_ref().err().map(|e| e.to_string()),
            learning: self.learning(time, last.and_then(|s| s.energy_j)),
        }
    }

    /// What the learner found, with the rest of the drive set beside its prediction (the run
    /// ended at `end_t_s` having spent `end_energy_j`).
    fn learning(&self, end_t_s: f64, end_energy_j: Option<f64>) -> Option<Learning> {
        let last = self.learnt.last.as_ref()?;
        let mut took = self.learnt.took_s.clone();
        took.sort_by(f64::total_cmp);
        Some(Learning {
            estimate: last.estimate.clone(),
            rest: self
                .learnt
                .rest
                .as_ref()
                .map(|p| RestOutcome::new(p, end_t_s, end_energy_j)),
            reports: took.len() as u32,
            update_median_s: took.get(took.len() / 2).copied().unwrap_or(0.0),
            update_max_s: took.last().copied().unwrap_or(0.0),
            decisions: self.learnt.decisions.clone(),
            switches: self.learnt.switches,
        })
    }
}
