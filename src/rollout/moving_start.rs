//! A rollout that starts moving: the rover's measured state at the first point of its path,
//! for predictions made from where a driving rover stands (the rest of a drive).
//!
//! A plan's rollouts start at rest, heading along the path's first segment, as the rover does
//! at the start of a drive. A rover already under way is not at rest: started from rest, the
//! rest of a drive pays the standing start again (on the P3-AT, 0.1-0.25 s and a fraction of a
//! joule: the motors' lag and the command latency) and heads where the path points, not where
//! the rover does.

/// The rover's motion where the rollout starts, as a Pioneer and a pose source report it;
/// [`super::cpu::reference::initial_state`] sets a rollout's state from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingStart {
    /// Heading, rad (world frame, from the pose source).
    pub yaw_rad: f32,
    /// Body forward speed, m/s (from the pose source).
    pub speed_mps: f32,
    /// Yaw rate, rad/s (from the pose source).
    pub yaw_rate_rps: f32,
    /// Rim speeds the robot reported, left and right, m/s (SIP).
    pub rims_mps: [f32; 2],
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::path::NamedPath;
    use crate::rollout::{Batch, BatchSpec, Plant, Rover};
    use crate::terrain::Terrain;

    fn straight_on_flat() -> Batch {
        let t = Terrain::load("terrains/mars-yard.toml").expect("mars-yard loads");
        let spec = BatchSpec {
            soil_samples: 1,
            ..BatchSpec::default()
        };
        let plant = Arc::new(Plant::new(&t, &Rover::p3at(), &spec).expect("plant"));
        let path = NamedPath {
            name: "straight".into(),
            points: vec![[0.5, 1.5], [4.5, 1.5]],
        };
        Batch::on(&plant, &[path]).expect("batch")
    }

    /// A rover already at cruise speed reaches the end sooner than one that starts from rest,
    /// by about its standing start: the distance it would cover at cruise in the time it takes
    /// to reach it, less the distance it covers meanwhile (a first-order lag from rest loses
    /// `tau` at cruise, `v tau`, plus the command latency).
    #[test]
    fn a_rover_under_way_does_not_pay_the_standing_start_again() {
        let b = straight_on_flat();
        let rest = b.run_cpu()[0];
        let cruise = b.plant.params.gains.cruise_speed_mps;
        let mut moving = b.clone();
        moving.moving = Some(MovingStart {
            yaw_rad: 0.0,
            speed_mps: cruise,
            yaw_rate_rps: 0.0,
            rims_mps: [cruise, cruise],
        });
        let under_way = moving.run_cpu()[0];
        assert_eq!(rest.outcome, under_way.outcome);
        let saved_s = rest.time_s - under_way.time_s;
        // The standing start's cost from the motors' lag and the command delay alone.
        let p = &b.plant.params;
        let delay_s = p.command_latency_steps * p.dt;
        let lag_s = p.motor_tau_s + delay_s;
        assert!(
            saved_s > 0.5 * lag_s && saved_s < 2.0 * lag_s + 0.5,
            "saved {saved_s} s, the standing start's lag {lag_s} s"
        );
        // The acceleration energy is not paid again either.
        assert!(
            under_way.energy_j < rest.energy_j,
            "{under_way:?} vs {rest:?}"
        );
    }

    /// A rollout's own state 2 m into a curved drive, as the start of its remainder, predicts
    /// the time and energy that rollout then took: the whole rollout is the truth here.
    #[test]
    fn the_remainder_from_a_rollouts_own_state_predicts_what_it_then_did() {
        let t = Terrain::load("terrains/mars-yard.toml").expect("mars-yard loads");
        let spec = BatchSpec {
            soil_samples: 1,
            ..BatchSpec::default()
        };
        let plant = Arc::new(Plant::new(&t, &Rover::p3at(), &spec).expect("plant"));
        let whole = Batch::on(&plant, &[t.path("curvy-cw").expect("shipped").clone()]).unwrap();
        let inp = whole.inputs();
        let job = whole.jobs[0];
        let mut s = crate::rollout::cpu::reference::initial_state(&inp, &job);
        while s.status == crate::rollout::kernel::types::status::RUNNING && s.dist_m < 2.0 {
            crate::rollout::cpu::reference::step(&inp, &job, &mut s, None);
        }
        let at = s;
        let end = crate::rollout::cpu::run_job(&inp, &job, None);
        let (truth_s, truth_j) = (end.t - at.t, end.energy_j - at.energy_j);
        // The rest of the path: the rover's position, then the points past its last segment.
        let pts = whole.path_points(0);
        let mut rest = vec![[at.x, at.y]];
        rest.extend_from_slice(&pts[at.wp as usize + 2..]);
        let named = NamedPath {
            name: "rest".into(),
            points: rest,
        };
        let from_rest = Batch::on(&plant, std::slice::from_ref(&named)).unwrap();
        let mut under_way = from_rest.clone();
        let p = &plant.params;
        let side = |left: bool| {
            (0..p.n_wheels as usize)
                .find(|&i| (p.wheels[i][1] > 0.0) == left)
                .map(|i| at.u[i])
                .unwrap()
        };
        under_way.moving = Some(MovingStart {
            yaw_rad: at.yaw,
            speed_mps: at.v,
            yaw_rate_rps: at.omega,
            rims_mps: [side(true), side(false)],
        });
        let (r, m) = (from_rest.run_cpu()[0], under_way.run_cpu()[0]);
        let off = |got: f32, want: f32| (got - want).abs() / want;
        assert!(
            off(m.time_s, truth_s) < 0.01 && off(m.energy_j, truth_j) < 0.01,
            "under way {m:?} against the rollout's own {truth_s} s {truth_j} J"
        );
        // The standing start costs the model little on this path (0.05 s and 0.2 J of 18 s and
        // 96 J when written), but the start under way comes nearer, in time and energy together
        // (deterministic rollouts: equal only if the start were ignored). It matters more where
        // the rover does not head along the remainder (below) and where its pose is old (the
        // learner's rest of a drive).
        let both =
            |x: &crate::rollout::RolloutResult| off(x.time_s, truth_s) + off(x.energy_j, truth_j);
        assert!(both(&m) < both(&r), "under way {m:?}, from rest {r:?}");
    }

    /// Started heading 1 rad (57 degrees) off the path, the rollout turns back onto it and
    /// strays further from it than one started along it; the start sets the motors to the rims
    /// given.
    #[test]
    fn the_heading_and_the_motors_are_the_rovers_not_the_paths() {
        let b = straight_on_flat();
        let m = MovingStart {
            yaw_rad: 1.0,
            speed_mps: 0.2,
            yaw_rate_rps: 0.1,
            rims_mps: [0.18, 0.22],
        };
        let s = crate::rollout::cpu::reference::under_way(
            &m,
            &b.plant.params,
            bytemuck::Zeroable::zeroed(),
        );
        assert_eq!((s.yaw, s.v, s.omega), (1.0, 0.2, 0.1));
        let p = &b.plant.params;
        for i in 0..p.n_wheels as usize {
            let want = if p.wheels[i][1] > 0.0 { 0.18 } else { 0.22 };
            assert_eq!(s.u[i], want);
        }
        // The body command whose rims are those: v = mean, omega = difference / track.
        assert!((s.v_cmd - 0.2).abs() < 1e-6);
        assert!(s.omega_cmd > 0.0);
        let mut aligned = b.clone();
        aligned.moving = Some(MovingStart { yaw_rad: 0.0, ..m });
        let mut off = b.clone();
        off.moving = Some(m);
        let (a, o) = (aligned.run_cpu()[0], off.run_cpu()[0]);
        assert!(o.path_error_ms > a.path_error_ms, "{o:?} vs {a:?}");
    }
}
