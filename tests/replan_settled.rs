//! A switch that rests on a class's first windows is held: the re-ranker judges the best fresh
//! path against the remainder again under the table without the classes learnt from fewer
//! than `min_windows` windows ([`hfta::learn::SoilFilter::settled_table`]), and switches only
//! where the saving holds there too.

use std::sync::Arc;

use hfta::learn::SettledTable;
use hfta::path::NamedPath;
use hfta::pipeline::{self, PlanRequest};
use hfta::pose::Pose2;
use hfta::replan::{Action, Ground, LEAD_IN_M, ReplanMode, ReplanSettings, Replanner};
use hfta::rollout::backend::Backend;
use hfta::rollout::{Batch, Plant, Rover};
use hfta::terrain::{SoilParams, Terrain};

mod common;
use common::soil_tables::{all, table};

#[test]
fn a_switch_the_settled_ground_does_not_justify_is_held() {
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
    let settings = ReplanSettings {
        mode: ReplanMode::Auto,
        samples,
        threads: 2,
        ..Default::default()
    };
    let map_table = table(&map, &rover, samples);
    let sand = table(&all(&map, "dry-sand"), &rover, samples);

    let (pose, k): (Pose2, usize) = Pose2::along(&pts, 1.0);
    let rest = &pts[k..];
    let decide = |settled: Option<&[SoilParams]>| {
        let settled = settled.map(|t| SettledTable {
            table: t.to_vec(),
            young: vec![("roams-sand".to_string(), 1)],
        });
        let mut r = Replanner::new(
            Arc::new(map.clone()),
            rover.clone(),
            req.batch,
            goal,
            settings.clone(),
        )
        .unwrap();
        let soil = Ground {
            table: &map_table,
            settled: settled.as_ref(),
        };
        r.decide_on(0.0, pose, rest, &soil, "test")
    };

    // Under the map's table the worst path is left.
    let (plain, new_path) = decide(None);
    assert_eq!(plain.action, Action::Switch, "{plain:?}");
    let new_path: Vec<[f32; 2]> = new_path
        .unwrap()
        .iter()
        .map(|p| [p[0] as f32, p[1] as f32])
        .collect();

    // Judged again under the very table that justified it, the switch stands as it was.
    let (same, _) = decide(Some(&map_table));
    assert_eq!(
        (same.action, &same.best, &same.why),
        (plain.action, &plain.best, &plain.why)
    );

    // On all-dry-sand ground the new path saves less than the switch's 10% over the
    // remainder, by a rollout of the two paths of its own: the switch is held, and says why.
    let spec = hfta::rollout::BatchSpec {
        soil_samples: samples,
        ..req.batch
    };
    let plant = Arc::new(Plant::new(&map, &rover, &spec).unwrap().with_soils(&sand));
    // Both led in from LEAD_IN_M behind the rover along its heading, as a re-ranking rolls
    // every path out.
    let behind = [
        (pose.x_m - LEAD_IN_M * pose.yaw_rad.cos()) as f32,
        (pose.y_m - LEAD_IN_M * pose.yaw_rad.sin()) as f32,
    ];
    let led = |p: &[[f32; 2]]| std::iter::once(behind).chain(p.iter().copied()).collect();
    let paths = [("new", led(&new_path)), ("rest", led(rest))].map(|(n, p)| NamedPath {
        name: n.into(),
        points: p,
    });
    let batch = Batch::on(&plant, &paths).unwrap();
    let (rs, _) = Backend::Cpu.run(&batch, &mut |_, _| {}).unwrap();
    let mean = |c: usize| {
        let e: f32 = rs[c * samples..(c + 1) * samples]
            .iter()
            .map(|r| r.energy_j)
            .sum();
        e / samples as f32
    };
    assert!(
        mean(0) > 0.9 * mean(1),
        "on dry sand the new path saves {:.1} of {:.1} J",
        mean(1) - mean(0),
        mean(1)
    );
    let (held, path) = decide(Some(&sand));
    assert_eq!(held.action, Action::Keep, "{held:?}");
    assert!(path.is_none());
    assert_eq!(held.best, plain.best, "the same best, judged again");
    assert!(
        held.why
            .contains("rests on roams-sand's 1 window(s) (3 asked)"),
        "{}",
        held.why
    );
}
