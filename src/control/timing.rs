//! When the controller runs, what it sees and when its commands reach the motors, as the
//! rollouts simulate it: the yard's loop at its own rate and latencies, not rounded to the
//! rollout step.
//!
//! The rollout's clock is the controller's. Cycle `n` runs at `n T` (`T = 1 / rate_hz`); it sees
//! the pose the rover had `sensing_latency_s` earlier, at `n T - tau_s` (before time 0 the rover
//! stands at its start), and its command reaches the motors `command_latency_s` after the
//! cycle, at `n T + tau_c`, holding until the next one lands. In rollout steps of `dt` these
//! instants fall between steps: a pose sensed inside a step is interpolated between the step's
//! start and end states, and a command landing inside a step drives it in proportion to the
//! share of the step after it lands (the scalar twin's `sensed_pose` and `apply_due`). The cycle
//! that finds the rover arrived ends the rollout at its own time `n T`, as the drive's clock and
//! energy end at that cycle.
//!
//! Before this, both instants were rounded to whole steps and the sensing latency was added to
//! the command's: at dt 0.05 s the yard's 0.23 s became 0.25 s, the 9 Hz cycles came 0.10 and
//! 0.15 s apart, and a rollout ended at the arriving pose's time, 0.13 s before the cycle that
//! saw it.

use crate::control::setting::SettingError;
use crate::kernel_math::COMMAND_QUEUE;

/// The controller's timing in rollout steps of `dt` (all fractional).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Control period in steps (>= 1).
    pub period_steps: f32,
    /// Age of the pose a cycle sees, steps.
    pub sense_latency_steps: f32,
    /// From a cycle to its command reaching the motors, steps.
    pub command_latency_steps: f32,
}

impl Timing {
    /// The timing at rollout step `dt` of a loop at `rate_hz` seeing poses `sensing_latency_s`
    /// old and landing its commands `command_latency_s` after each cycle (a rover file's
    /// `[follower]` settings: `FollowerConfig::timing`); an error names the setting when the
    /// rate is faster than the step or the latency would need more than [`COMMAND_QUEUE`]
    /// commands in flight.
    pub fn new(
        rate_hz: f32,
        sensing_latency_s: f32,
        command_latency_s: f32,
        dt: f32,
    ) -> Result<Self, SettingError> {
        let period_steps = (1.0 / (rate_hz as f64 * dt as f64)) as f32;
        if !(period_steps >= 0.999) {
            return Err(SettingError::new(
                "follower.rate_hz",
                format!(
                    "at most 1/dt = {:.0} Hz (one command per step), got {rate_hz}",
                    1.0 / dt
                ),
            ));
        }
        let t = Self {
            period_steps: period_steps.max(1.0),
            sense_latency_steps: (sensing_latency_s as f64 / dt as f64) as f32,
            command_latency_steps: (command_latency_s as f64 / dt as f64) as f32,
        };
        if Self::max_in_flight(t.period_steps, t.latency_steps()) as usize > COMMAND_QUEUE {
            return Err(SettingError::new(
                "follower.command_latency_s",
                format!(
                    "command plus sensing latency of at most {} control periods, got {:.3} s at {rate_hz} Hz",
                    COMMAND_QUEUE - 1,
                    sensing_latency_s + command_latency_s,
                ),
            ));
        }
        Ok(t)
    }

    /// Sensing plus command latency, steps: from the pose a cycle sees to its command landing.
    pub fn latency_steps(&self) -> f32 {
        self.sense_latency_steps + self.command_latency_steps
    }

    /// The most commands the queue holds at once. Cycle `n`'s command is written once its pose
    /// time `n P - Ls` has been stepped to (at the end of step `k`, `n P - Ls` in `(k, k + 1]`)
    /// and leaves the queue at the first step start at or after it lands, `n P + Lc`; so those
    /// waiting when it is written have `m P` in `(k - Lc, k + 1 + Ls]`, an interval of `L + 1`
    /// steps holding at most `ceil((L + 1) / P)` cycles `P` apart (tight: the phase of the cycles
    /// against the steps comes round to it). The unit test counts it on the schedule itself.
    pub fn max_in_flight(period_steps: f32, latency_steps: f32) -> u32 {
        ((latency_steps as f64 + 1.0) / period_steps as f64).ceil() as u32
    }

    /// The instant cycle `n` runs, steps (the rollout's clock is the controller's).
    #[inline(always)]
    pub fn cycle_at(period_steps: f32, n: u32) -> f32 {
        n as f32 * period_steps
    }

    /// The instant of the pose cycle `n` sees, steps (negative: the rover at its start).
    #[inline(always)]
    pub fn sensed_at(period_steps: f32, sense_latency_steps: f32, n: u32) -> f32 {
        n as f32 * period_steps - sense_latency_steps
    }

    /// The instant cycle `n`'s command reaches the motors, steps.
    #[inline(always)]
    pub fn lands_at(period_steps: f32, command_latency_steps: f32, n: u32) -> f32 {
        n as f32 * period_steps + command_latency_steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A loop's rate and latencies (a rover file's `[follower]` settings).
    #[derive(Clone, Copy)]
    struct Cfg {
        rate_hz: f32,
        command_latency_s: f32,
        sensing_latency_s: f32,
    }

    fn cfg() -> Cfg {
        Cfg {
            rate_hz: 10.0,
            command_latency_s: 0.1,
            sensing_latency_s: 0.1,
        }
    }

    impl Timing {
        fn of(c: &Cfg, dt: f32) -> Result<Self, SettingError> {
            Timing::new(c.rate_hz, c.sensing_latency_s, c.command_latency_s, dt)
        }
    }

    #[test]
    fn timing_keeps_the_latencies_and_refuses_what_the_queue_cannot_hold() {
        let t = Timing::of(&cfg(), 0.02).unwrap();
        assert_eq!(t.period_steps, 5.0);
        assert!((t.sense_latency_steps - 5.0).abs() < 1e-5);
        assert!((t.command_latency_steps - 5.0).abs() < 1e-5);
        // The yard's P3-AT at dt 0.05 s: 0.13 s and 0.10 s kept (2.6 and 2 steps), not 5.
        let yard = Cfg {
            rate_hz: 9.0,
            command_latency_s: 0.1,
            sensing_latency_s: 0.13,
            ..cfg()
        };
        let t = Timing::of(&yard, 0.05).unwrap();
        assert!((t.sense_latency_steps - 2.6).abs() < 1e-5, "{t:?}");
        assert!((t.command_latency_steps - 2.0).abs() < 1e-5, "{t:?}");
        assert!((Timing::cycle_at(t.period_steps, 9) * 0.05 - 1.0).abs() < 1e-5);
        let every = Cfg {
            rate_hz: 50.0,
            command_latency_s: 0.0,
            sensing_latency_s: 0.0,
            ..cfg()
        };
        let t = Timing::of(&every, 0.02).unwrap();
        assert_eq!((t.period_steps, t.latency_steps()), (1.0, 0.0));
        let too_fast = Cfg {
            rate_hz: 100.0,
            ..cfg()
        };
        assert_eq!(
            Timing::of(&too_fast, 0.02).unwrap_err().field,
            "follower.rate_hz"
        );
        let too_late = Cfg {
            command_latency_s: 1.0,
            ..cfg()
        };
        assert_eq!(
            Timing::of(&too_late, 0.02).unwrap_err().field,
            "follower.command_latency_s"
        );
    }

    /// The queue's bound against the queue itself: cycles replayed as the kernel schedules them
    /// (f32 instants; written at the end of the step their pose falls in, or before step 0;
    /// gone at the first step start at or after they land), counting those waiting as each is
    /// written.
    #[test]
    fn the_queue_bound_is_what_the_schedule_keeps_in_flight() {
        let counted = |period: f32, ls: f32, lc: f32| {
            let n_max = 20_000u32;
            let written = |n: u32| Timing::sensed_at(period, ls, n).max(0.0).ceil();
            let gone = |n: u32| Timing::lands_at(period, lc, n).ceil();
            let (mut oldest, mut most) = (0u32, 0u32);
            for n in 0..n_max {
                let t = written(n);
                // Still waiting at the end of step t - 1: not gone by step start t - 1.
                while gone(oldest) <= t - 1.0 {
                    oldest += 1;
                }
                most = most.max(n + 1 - oldest);
            }
            most
        };
        for (period, ls, lc) in [
            (1.0, 0.0, 0.0),
            (1.0, 3.0, 4.0),
            (5.0, 5.0, 5.0),
            (5.0, 4.5, 4.5),
            (2.2222223, 2.6, 2.0),
            (1.8518518, 3.3333333, 5.0),
        ] {
            let (c, b) = (
                counted(period, ls, lc),
                Timing::max_in_flight(period, ls + lc),
            );
            assert!(
                c <= b && b <= c + 1,
                "P {period}, Ls {ls}, Lc {lc}: {c} counted, bound {b}"
            );
        }
        for k in 0..200 {
            let period = 1.0 + k as f32 * 0.037;
            for (ls, lc) in [(0.0, 0.0), (1.3, 1.7), (2.6, 2.0), (5.5, 5.25)] {
                let (c, b) = (
                    counted(period, ls, lc),
                    Timing::max_in_flight(period, ls + lc),
                );
                assert!(
                    c <= b && b <= c + 1,
                    "P {period}, L {ls}+{lc}: {c} counted, bound {b}"
                );
            }
        }
        // 9 Hz at dt 0.06 with 0.5 s of latency keeps at most 6 of the 8 slots (the old bound,
        // latency over the whole period steps, said 9 and refused it).
        let slow = Cfg {
            rate_hz: 9.0,
            command_latency_s: 0.3,
            sensing_latency_s: 0.2,
            ..cfg()
        };
        let t = Timing::of(&slow, 0.06).unwrap();
        assert!(Timing::max_in_flight(t.period_steps, t.latency_steps()) <= 6);
    }
}
