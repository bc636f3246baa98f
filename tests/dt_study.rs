//! The time-step study beyond hfta-512: the default dt against dt 0.0025 s on rough ground, a
//! bumpy course with turns and the skid-steered P3-AT in the yard.

use hfta::bench::dt_study::{self, DtRow};
use hfta::pipeline;
use hfta::rollout::backend::Backend;
use hfta::rollout::{BatchSpec, Rover};
use hfta::terrain::Terrain;

fn study(name: &str, start: [f32; 2], goal: [f32; 2], rover: Rover, dts: &[f32]) -> Vec<DtRow> {
    let t = Terrain::load(name).unwrap();
    let mut req = hfta::bench::hfta512_request(48);
    (req.start, req.goal, req.rover) = (start, goal, rover.clone());
    let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let paths = hfta::path::NamedPath::numbered("c", 0, &out.planned.candidates);
    let s = dt_study::study(&t, &rover, &paths, 0.0025, dts, &mut Backend::Cpu).unwrap();
    for r in &s.rows {
        println!(
            "{name} {}: dt {} energy {:.2}/{:.2}% path error {:.2}/{:.2}% same {:.1}% ({} compared)",
            rover.name,
            r.dt_s,
            r.energy_rel.median * 100.0,
            r.energy_rel.p95 * 100.0,
            r.path_error_rel.median * 100.0,
            r.path_error_rel.p95 * 100.0,
            r.same_outcome * 100.0,
            r.compared,
        );
    }
    s.rows
}

#[test]
fn the_default_dt_passes_the_study_on_rough_ground_and_in_the_yard() {
    let dt = BatchSpec::default().dt;
    let cases = [
        ("hemisphere", [12.0, 6.0], [32.0, 6.0], Rover::rocky8()),
        ("rough-field", [2.0, 8.0], [22.0, 8.0], Rover::rocky8()),
        ("mars-yard", [0.5, 1.5], [5.5, 1.5], Rover::p3at()),
        ("rough-field", [2.0, 8.0], [10.0, 8.0], Rover::p3at()),
    ];
    for (name, start, goal, rover) in cases {
        let rover_name = rover.name.clone();
        let row = &study(name, start, goal, rover, &[dt])[0];
        assert!(row.passes, "{name} with {rover_name} at dt {dt}: {row:?}");
        assert!(row.compared >= 40, "{row:?}");
    }
}

/// Over the bumps the energy carries a first-order bias in dt (1.8% at 0.025 s, 3.2% at 0.05 s
/// on the controller's own timing; 1.6% and 2.7% when the timing was rounded to the step, which
/// offset part of it; the wheels' slip on the climbs): the same for every candidate (the 95th percentile stays
/// within half a point of the median), so the ranking does not see it; path error and
/// outcomes pass.
#[test]
fn over_the_bumps_the_energy_bias_is_uniform_and_shrinks_with_dt() {
    let dt = BatchSpec::default().dt;
    let rows = study(
        "bump-turns",
        [2.0, 2.0],
        [17.0, 18.0],
        Rover::rocky8(),
        &[dt / 2.0, dt],
    );
    let (half, full) = (&rows[0], &rows[1]);
    for r in &rows {
        assert_eq!(r.same_outcome, 1.0, "{r:?}");
        assert!(
            r.path_error_rel.median <= 0.01 && r.path_error_rel.p95 <= 0.05,
            "{r:?}"
        );
        assert!(r.energy_rel.p95 - r.energy_rel.median < 0.005, "{r:?}");
    }
    assert!(full.energy_rel.median < 0.035, "{full:?}");
    assert!(
        half.energy_rel.median < 0.7 * full.energy_rel.median,
        "{half:?} vs {full:?}"
    );
}
