//! The drive loop's state from one cycle to the next: the pacing on measured time, the path
//! tracker (the follower against the path), the speed estimate the adaptive carrot uses, the
//! slip window (eq. 4) and the run's totals. [`crate::yard::drive::run::drive`] is the loop around it.

use std::time::{Duration, Instant};

use crate::control::Observation;
use crate::control::follower::{self, Gains};
use crate::pose::{Pose2, wrap_angle};
use crate::yard::drive::slip::{SlipWindow, no_fix_share};
use crate::yard::drive::tracker::{PathTracker, Tracked};

/// Cycles at a fixed rate on the monotonic clock: the first at once (t = 0, as the rollouts'
/// first sensing), then one a period after it, however long each took (a late cycle does not
/// push the later ones back).
#[derive(Clone, Debug)]
pub struct Pacer {
    t0: Instant,
    next: Instant,
    period: Duration,
}

impl Pacer {
    /// Cycles at `rate_hz`, starting now.
    pub fn new(rate_hz: f64) -> Self {
        let t0 = Instant::now();
        Self {
            t0,
            next: t0,
            period: Duration::from_secs_f64(1.0 / rate_hz),
        }
    }

    /// Wait for the next cycle; its time since the start, s.
    pub fn wait(&mut self) -> f64 {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        }
        self.next += self.period;
        self.t0.elapsed().as_secs_f64()
    }
}

/// One cycle's measurements.
#[derive(Clone, Copy, Debug)]
pub struct Sensed {
    /// Run time, s.
    pub t_s: f64,
    /// Time since the last fix, s (0 at the first).
    pub dt_s: f64,
    /// The pose.
    pub pose: Pose2,
    /// The follower's reading.
    pub tracked: Tracked,
    /// Slip vector of the last finished window (eq. 4), m.
    pub slip_m: [f64; 2],
    /// Its length, m.
    pub slip_mag_m: f64,
    /// Its direction relative to the heading, rad (what a controller on the rover can use).
    pub slip_yaw_rad: f64,
}

impl Sensed {
    /// What the controller is told.
    pub fn observation(&self) -> Observation {
        Observation {
            t_s: self.t_s,
            phi_rad: self.tracked.phi_rad,
            v_cmd_mps: self.tracked.v_cmd_mps,
            w_cmd_rps: self.tracked.w_cmd_rps,
            arrived: self.tracked.arrived,
            slip_mag_m: self.slip_mag_m,
            slip_yaw_rad: self.slip_yaw_rad,
        }
    }
}

/// What the loop carries between cycles.
#[derive(Clone, Debug)]
pub struct CycleState {
    tracker: PathTracker,
    /// The slip window and its breadcrumbs.
    pub window: SlipWindow,
    /// Ground speed from the poses, low-passed, m/s (the adaptive carrot's |v|).
    speed_mps: f64,
    /// The last fix and its time.
    last: Option<(f64, Pose2)>,
    /// Path error integrated over time (eq. 2), m s.
    pub total_err_ms: f64,
    /// Cycles logged.
    pub cycles: u64,
    /// Distance driven, summed over the logged poses, m.
    pub driven_m: f64,
    misses: u32,
    /// The stop rule fired at the last fix.
    pub reached: bool,
}

impl CycleState {
    /// Follow `path` (evenly spaced at the follower's spacing) with `gains`; slip over windows
    /// of `slip_dt_s`.
    pub fn new(gains: Gains, path: &[[f64; 2]], slip_dt_s: f64) -> Self {
        Self {
            tracker: PathTracker::new(gains, path),
            window: SlipWindow::new(slip_dt_s),
            speed_mps: 0.0,
            last: None,
            total_err_ms: 0.0,
            cycles: 0,
            driven_m: 0.0,
            misses: 0,
            reached: false,
        }
    }

    /// Follow `path` from now on (a re-ranking's switch): a new tracker, the slip window and
    /// the run's totals kept.
    pub fn follow(&mut self, gains: Gains, path: &[[f64; 2]]) {
        self.tracker = PathTracker::new(gains, path);
        self.reached = false;
    }

    /// A fix at `pose` at time `t_s`, the robot reporting `wheels_mps` (left, right): speed,
    /// dead reckoning and the slip window (eq. 4), then the follower.
    pub fn sense(&mut self, t_s: f64, wheels_mps: [f64; 2], pose: Pose2) -> Sensed {
        self.misses = 0;
        let dt = self.last.map(|(lt, _)| t_s - lt).unwrap_or(0.0);
        if let Some((_, lp)) = self.last {
            if dt > 0.0 {
                let v = (pose.x_m - lp.x_m).hypot(pose.y_m - lp.y_m) / dt;
                self.speed_mps += (v - self.speed_mps) * 0.5;
            }
            // Dead reckoning from the measured wheel speeds (eq. 4's p_r).
            self.window
                .dead_reckon(0.5 * (wheels_mps[0] + wheels_mps[1]), lp.yaw_rad, dt);
        }
        self.window.observe(t_s, [pose.x_m, pose.y_m]);
        let slip = self.window.slip_m;
        let tracked = self.tracker.sense(pose, self.speed_mps);
        self.reached = tracked.arrived;
        self.total_err_ms += tracked.err_m * dt;
        let slip_mag = slip[0].hypot(slip[1]);
        let slip_yaw = if slip_mag > 0.0 {
            wrap_angle(slip[1].atan2(slip[0]) - pose.yaw_rad)
        } else {
            0.0
        };
        Sensed {
            t_s,
            dt_s: dt,
            pose,
            tracked,
            slip_m: slip,
            slip_mag_m: slip_mag,
            slip_yaw_rad: slip_yaw,
        }
    }

    /// The cycle at `t_s` was logged with `pose`.
    pub fn logged(&mut self, t_s: f64, pose: Pose2) {
        self.cycles += 1;
        if let Some((_, lp)) = self.last {
            self.driven_m += (pose.x_m - lp.x_m).hypot(pose.y_m - lp.y_m);
        }
        self.last = Some((t_s, pose));
    }

    /// A cycle without a reliable fix at `rate_hz`: the share of the last command to keep
    /// ([`no_fix_share`]).
    pub fn no_fix(&mut self, rate_hz: f64) -> f64 {
        self.misses += 1;
        no_fix_share(self.misses, rate_hz)
    }

    /// The carrot radius at the present speed estimate, m.
    pub fn carrot_radius_m(&self) -> f64 {
        follower::radius(self.tracker.gains(), self.speed_mps as f32) as f64
    }

    /// Time of the last fix, s (0 before any).
    pub fn last_fix_s(&self) -> f64 {
        self.last.map(|(t, _)| t).unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::follower::Law;
    use crate::rollout::Rover;

    fn state(adaptive: bool) -> CycleState {
        let rover = Rover::p3at();
        let f = &rover.follower;
        let law = if adaptive { Law::Adaptive } else { Law::Carrot };
        let g = Gains::new(f, law, rover.max_yaw_rate_dps.to_radians(), f.spacing_m());
        let path: Vec<[f64; 2]> = (0..=40).map(|i| [i as f64 * 0.09, 1.0]).collect();
        CycleState::new(g, &path, 0.5)
    }

    #[test]
    fn path_error_integrates_over_the_time_between_fixes_and_slip_is_travel_minus_dead_reckoning() {
        let mut st = state(false);
        let at = |x: f64, y: f64| Pose2 {
            x_m: x,
            y_m: y,
            yaw_rad: 0.0,
        };
        // Ten fixes 0.1 s apart, 2 cm left of the path, moving 0.2 m/s while the wheels say
        // 0.3 m/s: after each 0.5 s window the slip is -0.05 m along x.
        for k in 0..=10 {
            let t = k as f64 * 0.1;
            let s = st.sense(t, [0.3, 0.3], at(0.2 + 0.2 * t, 1.02));
            st.logged(t, s.pose);
        }
        assert!(
            (st.total_err_ms - 0.02 * 1.0).abs() < 1e-6,
            "{}",
            st.total_err_ms
        );
        assert!(
            (st.window.slip_m[0] + 0.05).abs() < 1e-9,
            "{:?}",
            st.window.slip_m
        );
        assert!(st.window.slip_m[1].abs() < 1e-12);
        assert!(
            (st.window.total_m - 0.10).abs() < 1e-9,
            "two windows closed"
        );
        assert_eq!(st.cycles, 11);
        // The slip points backwards: relative to the heading, pi.
        let s = st.sense(1.1, [0.3, 0.3], at(0.42, 1.02));
        assert!((s.slip_yaw_rad.abs() - std::f64::consts::PI).abs() < 1e-9);
        // The speed estimate followed the poses (0.2 m/s), which the adaptive radius uses.
        let mut ad = state(true);
        for k in 0..=20 {
            let t = k as f64 * 0.1;
            let s = ad.sense(t, [0.3, 0.3], at(0.2 + 0.2 * t, 1.0));
            ad.logged(t, s.pose);
        }
        let g = Gains::new(
            &Rover::p3at().follower,
            Law::Adaptive,
            1.0,
            Rover::p3at().follower.spacing_m(),
        );
        assert!((ad.carrot_radius_m() - follower::radius(&g, 0.2) as f64).abs() < 1e-3);
    }

    #[test]
    fn without_a_fix_the_command_fades_and_a_fix_resets_it() {
        let mut st = state(false);
        assert_eq!(st.no_fix(9.0), 1.0);
        assert_eq!(st.no_fix(9.0), 0.5);
        assert_eq!(st.no_fix(9.0), 0.25);
        st.sense(
            0.0,
            [0.0; 2],
            Pose2 {
                x_m: 0.0,
                y_m: 1.0,
                yaw_rad: 0.0,
            },
        );
        assert_eq!(st.no_fix(9.0), 1.0);
        for _ in 0..9 {
            st.no_fix(9.0);
        }
        assert_eq!(st.no_fix(9.0), 0.0, "after a second: stand still");
    }
}
