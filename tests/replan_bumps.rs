//! The re-ranker with the map's height error declared (`--height-error`): soil sample k of
//! every rollout on draw k of the error. Bumps of almost nothing decide as the map's heights
//! do (the draws' results are paired and merged as one batch's); bumps of the rough field's
//! scale move what the paths cost, and each draw is a ground a switch must save on.

use std::sync::Arc;

use hfta::pipeline::{self, PlanRequest};
use hfta::pose::Pose2;
use hfta::replan::{Action, Decision, ReplanMode, ReplanSettings, Replanner};
use hfta::rollout::Rover;
use hfta::rollout::backend::Backend;
use hfta::terrain::Terrain;
use hfta::terrain::height_error::HeightError;

mod common;
use common::soil_tables::table;

#[test]
fn bumps_of_almost_nothing_decide_as_the_maps_heights_and_real_bumps_move_the_costs() {
    let map = Terrain::load("rough-field").unwrap();
    let rover = Rover::p3at();
    let (start, goal) = ([2.0, 8.0], [10.0, 8.0]);
    let req = PlanRequest::new(start, goal)
        .candidates(32)
        .rover(rover.clone());
    let out = pipeline::plan(&map, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let worst = out.scores.iter().rev().find(|s| s.p_fail == 0.0).unwrap();
    let pts = out.batch.path_points(worst.candidate).to_vec();
    let samples = 3;
    let map_table = table(&map, &rover, samples);
    let (pose, k): (Pose2, usize) = Pose2::along(&pts, 1.0);
    let decide = |height_error: Option<HeightError>| -> Decision {
        let settings = ReplanSettings {
            mode: ReplanMode::Auto,
            samples,
            threads: 2,
            height_error,
            ..Default::default()
        };
        let mut r = Replanner::new(
            Arc::new(map.clone()),
            rover.clone(),
            req.batch,
            goal,
            settings,
        )
        .unwrap();
        r.decide(0.0, pose, &pts[k..], &map_table, "test").0
    };
    let energy = |d: &Decision| d.remainder.as_ref().expect("a remainder").energy_j;
    let plain = decide(None);
    assert_eq!(plain.action, Action::Switch, "{plain:?}");

    let tiny = decide(Some(HeightError {
        sigma_m: 1e-5,
        correlation_m: 1.0,
    }));
    assert_eq!(
        (tiny.action, tiny.best.as_ref().map(|b| &b.name)),
        (plain.action, plain.best.as_ref().map(|b| &b.name)),
        "{tiny:?}"
    );
    let off = |a: f32, b: f32| (a - b).abs() / b;
    assert!(
        off(energy(&tiny), energy(&plain)) < 0.005,
        "{tiny:?}\n{plain:?}"
    );
    let (tb, pb) = (tiny.best.as_ref().unwrap(), plain.best.as_ref().unwrap());
    assert!(off(tb.energy_j, pb.energy_j) < 0.005, "{tb:?} {pb:?}");

    let rough = decide(Some(HeightError {
        sigma_m: 0.03,
        correlation_m: 1.0,
    }));
    assert!(
        off(energy(&rough), energy(&plain)) > 0.01,
        "3 cm of bumps left the remainder at {} J against {} J",
        energy(&rough),
        energy(&plain)
    );
}
