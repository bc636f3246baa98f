//! The rollouts simulate the controller as it runs in the yard: commands computed at the loop's
//! rate, held for a period, reaching the motors after the sensing and command latency; and
//! arrival within the goal tolerance.

use hfta::control::follower::{self, Law, Timing};
use hfta::path::NamedPath;
use hfta::rollout::cpu::reference::{attitude, physics, wheel_commands};
use hfta::rollout::{Batch, BatchSpec, Outcome, Rover};
use hfta::terrain::Terrain;

fn yard_path(t: &Terrain, name: &str) -> NamedPath {
    t.path(name).unwrap().clone()
}

fn with_timing(rate_hz: f32, command_s: f32, sensing_s: f32) -> Rover {
    let mut r = Rover::p3at();
    r.follower.rate_hz = rate_hz;
    r.follower.command_latency_s = command_s;
    r.follower.sensing_latency_s = sensing_s;
    r
}

/// At the step rate with no latency the timing machinery must be plain per-step control: a
/// loop written here from the follower and the physics (sense, command, step, every step)
/// gives the same poses bit for bit as the batch's trace.
#[test]
fn no_latency_at_the_step_rate_is_control_every_step() {
    let t = Terrain::load("mars-yard").unwrap();
    for law in [Law::Carrot, Law::Adaptive] {
        let spec = BatchSpec {
            law,
            ..Default::default()
        };
        let rover = with_timing(1.0 / spec.dt, 0.0, 0.0);
        let b = Batch::new(&t, &rover, &[yard_path(&t, "curvy-cw")], &spec).unwrap();
        let (res, trace) = b.trace(0);
        assert_eq!(res.outcome, Outcome::Reached);
        let inp = b.inputs();
        let job = b.jobs[0];
        let path = b.path_points(0);
        let g = b.plant.params.gains;
        let mut s = hfta::rollout::cpu::reference::initial_state(&b.points, &job);
        let mut poses = Vec::new();
        loop {
            let att = attitude(&inp, &mut s).expect("stays on the map");
            let r = follower::radius(&g, s.v);
            let fol = follower::follow(&g, path, job.ds_m, &mut s.wp, [s.x, s.y], r);
            let goal = *path.last().unwrap();
            let (v, w, dgoal) = follower::body_command(&g, [s.x, s.y, s.yaw], fol.carrot, goal);
            if follower::arrived(&g, path, s.wp, [s.x, s.y], r, dgoal) {
                break;
            }
            let (u, ex, ey) = wheel_commands(&b.plant.params, v, w);
            physics(&inp, 0, &mut s, &att, &u, &ex, &ey, w).expect("no failure");
            s.t += b.plant.params.dt;
            poses.push([s.x, s.y]);
        }
        assert_eq!(poses.len(), trace.len(), "{law:?}");
        for (k, (a, b)) in poses.iter().zip(&trace).enumerate() {
            assert_eq!(*a, [b.x, b.y], "step {k}");
        }
    }
}

/// With the yard's timing each command reaches the motors `latency_steps` after its sensing
/// and holds until the next one: the rover stands still until the first arrives, and the
/// commands in effect change only at those steps.
#[test]
fn commands_hold_for_a_period_and_arrive_after_the_latency() {
    let t = Terrain::load("mars-yard").unwrap();
    let rover = Rover::p3at();
    // A step fine enough for several steps per period and a latency of many steps.
    let spec = BatchSpec {
        dt: 0.02,
        ..Default::default()
    };
    let timing = Timing::new(&rover.follower, spec.dt).unwrap();
    assert!(timing.period_steps > 5.0 && timing.latency_steps >= 11);
    let b = Batch::new(&t, &rover, &[yard_path(&t, "curvy-ccw")], &spec).unwrap();
    let (res, trace) = b.trace(0);
    assert_eq!(res.outcome, Outcome::Reached, "{res:?}");
    let start = b.path_points(0)[0];
    // trace[k] is the state after step k (commands of step k).
    for p in &trace[..timing.latency_steps as usize] {
        assert_eq!((p.v_cmd, p.omega_cmd), (0.0, 0.0));
        assert!((p.x - start[0]).abs() < 1e-4 && (p.y - start[1]).abs() < 1e-4);
    }
    assert!(trace[timing.latency_steps as usize].v_cmd > 0.0);
    let applies: Vec<usize> = (0..)
        .map(|n| (Timing::sense_step(timing.period_steps, n) + timing.latency_steps) as usize)
        .take_while(|&k| k < trace.len())
        .collect();
    let mut changes = 0;
    for k in 1..trace.len() {
        let (a, c) = (&trace[k - 1], &trace[k]);
        if (a.v_cmd, a.omega_cmd) != (c.v_cmd, c.omega_cmd) {
            assert!(
                applies.contains(&k),
                "command changed at step {k}, between periods"
            );
            changes += 1;
        }
    }
    assert!(
        changes > applies.len() / 2,
        "{changes} of {}",
        applies.len()
    );
}

/// Reached means within the goal tolerance whatever the latency, and latency changes the
/// prediction (it need not lengthen the run: a rover that sees itself late also slows late
/// before the goal, which on curvy-cw makes up the later start).
#[test]
fn arrival_is_within_the_goal_tolerance_at_any_latency() {
    let t = Terrain::load("mars-yard").unwrap();
    let path = yard_path(&t, "curvy-cw");
    let goal = *path.points.last().unwrap();
    let mut energies = Vec::new();
    for latency in [0.0, 0.23, 0.5] {
        let rover = with_timing(9.0, latency / 2.0, latency / 2.0);
        let b = Batch::new(
            &t,
            &rover,
            std::slice::from_ref(&path),
            &BatchSpec::default(),
        )
        .unwrap();
        let (res, trace) = b.trace(0);
        assert_eq!(res.outcome, Outcome::Reached, "latency {latency}: {res:?}");
        let end = trace.last().unwrap();
        let d = ((end.x - goal[0]).powi(2) + (end.y - goal[1]).powi(2)).sqrt();
        // The trace ends with the pose the arriving sensing saw.
        assert!(d < rover.follower.goal_tol_m, "{d} m from the goal");
        energies.push(res.energy_j);
    }
    assert!(
        energies[0] != energies[1] && energies[1] != energies[2],
        "{energies:?}"
    );
}
