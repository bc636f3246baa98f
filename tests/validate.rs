//! `hfta validate` in-process: a small plan on the yard, three candidates across its ranking
//! driven on the simulated Pioneer (real time, with its delays) through the library function
//! the command calls, each drive set beside its prediction.

use hfta::pipeline::PlanRequest;
use hfta::rollout::Rover;
use hfta::rollout::backend::Backend;
use hfta::terrain::Terrain;
use hfta::yard::review::validate::{self, Progress, ValidateRequest};

#[test]
fn drives_across_the_ranking_match_their_predictions() {
    let t = Terrain::load("mars-yard").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let req = ValidateRequest {
        learn: false,
        replan: hfta::replan::ReplanMode::Off,
        replan_backend: hfta::rollout::backend::BackendChoice::Cpu,
        height_error: None,
        terrain: &t,
        world: None,
        plan: PlanRequest::new([0.5, 1.5], [3.0, 1.2])
            .candidates(12)
            .rover(Rover::p3at()),
        drive: 3,
        sim: Default::default(),
        log_dir: dir.path(),
    };
    let mut seen = 0;
    let report = validate::validate(&req, &mut Backend::Cpu, &mut |p| {
        if let Progress::Driven { done, total, .. } = p {
            assert_eq!(total, 3);
            seen = done;
        }
    })
    .unwrap();
    assert_eq!(seen, 3);
    assert_eq!((report.planned, report.rows.len()), (12, 3));
    let rows = report.rows;
    print!("{}", validate::table(&rows));
    for r in &rows {
        let m = r
            .executed
            .as_ref()
            .unwrap_or_else(|| panic!("{}: {:?}", r.name, r.error));
        assert!(m.reached, "{}", r.name);
        let p = &r.predicted;
        assert!(
            (m.time_s / p.time_s as f64 - 1.0).abs() < 0.05,
            "{}: time {} vs {}",
            r.name,
            m.time_s,
            p.time_s
        );
        let e = m.energy_j.expect("the simulated robot reports its energy");
        assert!(
            (e / p.energy_j as f64 - 1.0).abs() < 0.10,
            "{}: energy {e} vs {}",
            r.name,
            p.energy_j
        );
        assert!(
            (m.path_error_ms - p.path_error_ms as f64).abs()
                < (0.25 * p.path_error_ms as f64).max(0.02),
            "{}: path error {} vs {}",
            r.name,
            m.path_error_ms,
            p.path_error_ms
        );
        assert!(dir.path().join(format!("drive-{}.csv", r.name)).exists());
    }
    assert!(validate::cost_correlation(&rows).is_some());
}
