//! The rollouts simulate the controller as it runs in the yard: cycles at the loop's own rate
//! on poses as old as the sensing latency, commands reaching the motors the command latency
//! after their cycle and holding until the next lands, neither rounded to the step; and
//! arrival within the goal tolerance.

use hfta::control::follower::{self, Law};
use hfta::control::timing::Timing;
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
        let mut s = hfta::rollout::cpu::reference::initial_state(&inp, &job);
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

/// With the yard's timing each command reaches the motors `command_latency_steps` after its
/// cycle (cycles `period_steps` apart, not rounded to steps) and holds until the next lands:
/// the rover stands still until the first lands, the command last landed changes only at the
/// first step start at or after a landing, and a step with a landing inside it is driven by a
/// blend (its wheels' first move is less than a whole step's).
#[test]
fn commands_land_after_the_command_latency_and_hold_until_the_next() {
    let t = Terrain::load("mars-yard").unwrap();
    let rover = Rover::p3at();
    // A step fine enough for several steps per period and a latency of several steps.
    let spec = BatchSpec {
        dt: 0.02,
        ..Default::default()
    };
    let timing = rover.follower.timing(spec.dt).unwrap();
    assert!(timing.period_steps > 5.0 && timing.command_latency_steps >= 4.9);
    let b = Batch::new(&t, &rover, &[yard_path(&t, "curvy-ccw")], &spec).unwrap();
    let (res, trace) = b.trace(0);
    assert_eq!(res.outcome, Outcome::Reached, "{res:?}");
    let start = b.path_points(0)[0];
    let first = Timing::lands_at(timing.period_steps, timing.command_latency_steps, 0);
    // trace[k] is the state after step k; the steps wholly before the first landing stand.
    let standing = first.floor() as usize;
    assert!(standing >= 4, "{first}");
    for p in &trace[..standing] {
        assert_eq!((p.v_cmd, p.omega_cmd), (0.0, 0.0));
        assert!((p.x - start[0]).abs() < 1e-4 && (p.y - start[1]).abs() < 1e-4);
    }
    let landed: Vec<usize> = (0..)
        .map(|n| {
            Timing::lands_at(timing.period_steps, timing.command_latency_steps, n).ceil() as usize
        })
        .take_while(|&k| k < trace.len())
        .collect();
    assert!(trace[landed[0]].v_cmd > 0.0);
    let mut changes = 0;
    for k in 1..trace.len() {
        let (a, c) = (&trace[k - 1], &trace[k]);
        if (a.v_cmd, a.omega_cmd) != (c.v_cmd, c.omega_cmd) {
            assert!(
                landed.contains(&k),
                "command changed at step {k}, between landings"
            );
            changes += 1;
        }
    }
    assert!(changes > landed.len() / 2, "{changes} of {}", landed.len());
}

/// The cycles see the pose of `sensing_latency_s` ago and run at the loop's rate, whatever the
/// step: at 9 Hz with dt 0.05 s the cycles fall 2.22 steps apart, the yard's 0.13 s + 0.10 s is
/// kept (it was rounded to 0.25 s), and the rollouts at dt 0.05 and 0.01 s, which once ran two
/// different controllers (latency 0.25 s against 0.23 s), agree closely.
#[test]
fn the_yard_latency_is_kept_at_any_step() {
    let t = Terrain::load("mars-yard").unwrap();
    let path = yard_path(&t, "curvy-cw");
    let rover = Rover::p3at();
    let mut runs = Vec::new();
    for dt in [0.05, 0.01] {
        let timing = rover.follower.timing(dt).unwrap();
        let latency_s = timing.latency_steps() * dt;
        assert!(
            (latency_s - rover.follower.latency_s()).abs() < 1e-6,
            "dt {dt}: {latency_s}"
        );
        let spec = BatchSpec {
            dt,
            ..Default::default()
        };
        let b = Batch::new(&t, &rover, std::slice::from_ref(&path), &spec).unwrap();
        runs.push(b.run_cpu()[0]);
    }
    let (a, c) = (runs[0], runs[1]);
    assert_eq!((a.outcome, c.outcome), (Outcome::Reached, Outcome::Reached));
    let off = |x: f32, y: f32| (x - y).abs() / y;
    assert!(off(a.time_s, c.time_s) < 0.02, "{a:?}\n{c:?}");
    assert!(off(a.energy_j, c.energy_j) < 0.02, "{a:?}\n{c:?}");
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
        // The trace ends at the arriving cycle, its pose as old as the sensing latency: within
        // the tolerance plus what the rover drives in that time at its top speed.
        let slack = rover.max_speed_mps * rover.follower.sensing_latency_s;
        assert!(d < rover.follower.goal_tol_m + slack, "{d} m from the goal");
        energies.push(res.energy_j);
    }
    assert!(
        energies[0] != energies[1] && energies[1] != energies[2],
        "{energies:?}"
    );
}
