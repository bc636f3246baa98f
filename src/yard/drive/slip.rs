//! The slip vector of thesis eq. 4 over a window of `slip_dt` (about 0.5 s): the rover's travel
//! in the world frame minus its travel by dead reckoning from the measured wheel speeds, both
//! from the window's start.

/// Slip-window state of a run.
#[derive(Clone, Debug, Default)]
pub struct SlipWindow {
    /// Window length, s.
    window_s: f64,
    /// When the current window started, s.
    start_t: f64,
    /// World position at the window's start.
    start_world: Option<[f64; 2]>,
    /// Dead-reckoned position now and at the window's start (from the run's start).
    dead: [f64; 2],
    dead_at_start: [f64; 2],
    /// The slip vector of the last finished window, m.
    pub slip_m: [f64; 2],
    /// Sum of |slip| over finished windows, m.
    pub total_m: f64,
    /// Positions where windows ended (the view's breadcrumbs).
    pub breadcrumbs: Vec<[f64; 2]>,
}

impl SlipWindow {
    /// A window of `window_s` seconds.
    pub fn new(window_s: f64) -> Self {
        Self {
            window_s,
            ..Default::default()
        }
    }

    /// Dead-reckon `dt` seconds at wheel speed `v_mps` along heading `yaw_rad` (eq. 4's p_r).
    pub fn dead_reckon(&mut self, v_mps: f64, yaw_rad: f64, dt: f64) {
        self.dead[0] += v_mps * yaw_rad.cos() * dt;
        self.dead[1] += v_mps * yaw_rad.sin() * dt;
    }

    /// The rover is at `world` at time `t`: close the window when it is `window_s` old.
    pub fn observe(&mut self, t: f64, world: [f64; 2]) {
        let w0 = *self.start_world.get_or_insert(world);
        let travel = [world[0] - w0[0], world[1] - w0[1]];
        let dr = [
            self.dead[0] - self.dead_at_start[0],
            self.dead[1] - self.dead_at_start[1],
        ];
        if t - self.start_t >= self.window_s {
            let sigma = [travel[0] - dr[0], travel[1] - dr[1]];
            self.breadcrumbs.push(world);
            self.slip_m = sigma;
            self.total_m += (sigma[0].powi(2) + sigma[1].powi(2)).sqrt();
            self.start_t = t;
            self.start_world = Some(world);
            self.dead_at_start = self.dead;
        }
    }
}

/// The share of the last command to keep after `misses` cycles without a reliable fix at
/// `rate_hz`: all of it for one cycle, then half as much each cycle, nothing after a second.
pub fn no_fix_share(misses: u32, rate_hz: f64) -> f64 {
    if misses <= 1 {
        1.0
    } else if (misses as f64) < rate_hz {
        0.5f64.powi(misses as i32 - 1)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slip_is_world_travel_minus_dead_reckoning_per_window() {
        let mut w = SlipWindow::new(0.5);
        // 10 cycles of 0.1 s: wheels say 0.3 m/s along +x, the rover moves 0.2 m/s along +x
        // and drifts 0.05 m/s along +y.
        let mut t = 0.0;
        w.observe(t, [0.0, 0.0]);
        for k in 1..=10 {
            w.dead_reckon(0.3, 0.0, 0.1);
            t = k as f64 * 0.1;
            w.observe(t, [0.2 * t, 0.05 * t]);
        }
        // Windows closed at 0.5 and 1.0 s.
        assert_eq!(w.breadcrumbs.len(), 2);
        let expect = [0.5 * (0.2 - 0.3), 0.5 * 0.05];
        assert!((w.slip_m[0] - expect[0]).abs() < 1e-9 && (w.slip_m[1] - expect[1]).abs() < 1e-9);
        let mag = (expect[0].powi(2) + expect[1].powi(2)).sqrt();
        assert!((w.total_m - 2.0 * mag).abs() < 1e-9, "{}", w.total_m);
    }

    #[test]
    fn without_a_fix_the_command_halves_then_stops() {
        let shares: Vec<f64> = (1..=10).map(|m| no_fix_share(m, 9.0)).collect();
        assert_eq!(&shares[..4], &[1.0, 0.5, 0.25, 0.125]);
        assert_eq!(shares[8], 0.0);
    }
}
