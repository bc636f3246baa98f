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

/// A drive that fails on the way (stuck until its time runs out) keeps what it measured in the
/// report, its learning included; a metrics file a previous run left beside its log does not
/// stand in for a drive that fails before it starts.
#[test]
fn a_drive_that_fails_on_the_way_keeps_its_metrics_in_the_report() {
    use hfta::yard::drive::config::DriveConfig;
    use hfta::yard::drive::learner::LearnSetup;
    use hfta::yard::review::validate::Validation;
    use hfta::yard::sim::pioneer::SimConfig;
    let map = Terrain::load("mars-yard").unwrap();
    // Ground no wheel can shear: no cohesion, hardly any friction.
    let mut mud = hfta::terrain::SoilLibrary::builtin()
        .get("dry-sand")
        .unwrap()
        .clone();
    (mud.name, mud.c_pa, mud.phi_rad) = ("mud".into(), 0.0, 0.5f32.to_radians());
    let world = map.clone().with_uniform_soil(mud);
    let req = PlanRequest::new([0.5, 1.5], [1.1, 1.5])
        .candidates(2)
        .rover(Rover::p3at());
    let plan = hfta::pipeline::plan(&map, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let cfg = DriveConfig::default();
    let sim = SimConfig {
        dt: req.batch.dt,
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let v = Validation {
        terrain: &world,
        sim: &sim,
        cfg: &cfg,
        weights: req.weights,
        refs: hfta::rollout::cost::references(&plan.results),
        log_dir: dir.path(),
        learn: Some(LearnSetup::new(
            std::sync::Arc::new(map.clone()),
            Rover::p3at(),
            req.batch,
        )),
    };
    let path_of = |k: usize| plan.planned.candidates[k].clone();
    let rows = v.run(&plan.scores, &[0], &path_of, &mut |_, _, _| {});
    print!("{}", validate::table(&rows));
    let r = &rows[0];
    let e = r.error.as_deref().expect("a drive on mud does not reach");
    assert!(e.contains("did not reach"), "{e}");
    let m = r
        .executed
        .as_ref()
        .expect("the stuck drive's metrics are kept");
    assert!(!m.reached && m.time_s > 20.0, "{m:?}");
    assert!(m.learning.is_some(), "the learner's block is kept");
    assert!(validate::table(&rows).contains("did not reach"));
    // A drive that fails before it starts (a path of one point) reports no metrics, not the
    // file the stuck drive left.
    let one_point = |_: usize| vec![plan.planned.candidates[0][0]];
    let rows = v.run(&plan.scores, &[0], &one_point, &mut |_, _, _| {});
    assert!(rows[0].executed.is_none() && rows[0].error.is_some());
}
