//! `hfta validate` in-process: a small plan on the yard, three candidates across its ranking
//! driven on the simulated Pioneer (real time, with its delays) through the library, each
//! drive set beside its prediction.

use hfta::control::ControllerKind;
use hfta::pipeline;
use hfta::rollout::Rover;
use hfta::rollout::backend::Backend;
use hfta::terrain::Terrain;
use hfta::yard::drive::config::DriveConfig;
use hfta::yard::review::validate;
use hfta::yard::sim::pioneer::SimConfig;

#[test]
fn drives_across_the_ranking_match_their_predictions() {
    let t = Terrain::load("mars-yard").unwrap();
    let mut req = hfta::bench::hfta512_request(12);
    (req.start, req.goal, req.rover) = ([0.5, 1.5], [3.0, 1.2], Rover::p3at());
    let out = pipeline::plan(&t, &req, &mut Backend::Cpu, &mut |_, _, _| {}).unwrap();
    let picks = validate::span(&out.scores, 3);
    assert_eq!(picks.len(), 3);
    let cfg = DriveConfig::for_rover(&req.rover, ControllerKind::Carrot, req.batch.dt).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path_of = |c: usize| out.batch.path_points(c).to_vec();
    let mut seen = 0;
    let sim = SimConfig::default();
    let validation = validate::Validation {
        terrain: &t,
        sim: &sim,
        cfg: &cfg,
        weights: req.weights,
        refs: hfta::rollout::cost::references(&out.results),
        log_dir: dir.path(),
    };
    let rows = validation.run(&out.scores, &picks, &path_of, &mut |done, n, _| {
        assert_eq!(n, 3);
        seen = done;
    });
    assert_eq!(seen, 3);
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
