//! Learning the ground while driving, in process and in real time: the simulated Pioneer on
//! a world whose soil is not the map's, the drive's learner replaying its windows on the map's
//! plant. After 2 m it predicts the rest of the drive; the metrics set that beside what the
//! rover then did. On ground that is the map's it must stay put.

use std::path::Path;

use hfta::control::ControllerKind;
use hfta::rollout::{BatchSpec, Rover};
use hfta::terrain::{SoilLibrary, Terrain};
use hfta::yard::drive::config::DriveConfig;
use hfta::yard::drive::learner::LearnSetup;
use hfta::yard::drive::pose_source::SimTruth;
use hfta::yard::drive::run::{Extras, Run, drive_with};
use hfta::yard::record::metrics::Metrics;

/// Drive `pts` (yard frame) on the simulated Pioneer in `world`, learning against the
/// mars-yard map with `setup`, `person` (if any) at the driver's view.
fn drive_in(
    world: &Terrain,
    pts: &[[f64; 2]],
    name: &str,
    setup: LearnSetup,
    person: Option<&mut Person>,
    log: &Path,
) -> Metrics {
    let cfg = DriveConfig::for_rover(&setup.rover, ControllerKind::Carrot, 0.05).unwrap();
    let p32: Vec<[f32; 2]> = pts.iter().map(|q| [q[0] as f32, q[1] as f32]).collect();
    let sim = hfta::yard::sim::pioneer::SimConfig {
        start: hfta::path::start_pose(&p32),
        ..Default::default()
    };
    let mut robot = hfta::yard::sim::in_process::InProcessSim::start(world, sim).unwrap();
    let mut ctl = cfg.make_controller(None, None).unwrap();
    let run = Run {
        path: pts,
        path_name: name,
        terrain_label: &world.name,
        cfg: &cfg,
        log_path: log,
        mcap_path: None,
        predicted: None,
    };
    let extras = Extras {
        learn: Some(setup),
        viewer: person.map(|p| p as &mut dyn hfta::yard::drive::viewer::Viewer),
        ..Default::default()
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    drive_with(
        &mut robot,
        &mut SimTruth::default(),
        &mut *ctl,
        &run,
        &stop,
        extras,
    )
    .unwrap()
}

/// mars-yard's shipped path `name`, resampled as the rollouts resample it.
fn yard_path(name: &str) -> Vec<[f64; 2]> {
    let map = Terrain::load("mars-yard").unwrap();
    hfta::path::resample(
        &map.path(name).unwrap().points,
        Rover::p3at().follower.spacing_m(),
    )
    .iter()
    .map(|q| [q[0] as f64, q[1] as f64])
    .collect()
}

/// The learner's setup against the mars-yard map, re-ranking by `mode`.
fn setup(mode: hfta::replan::ReplanMode) -> LearnSetup {
    let map = std::sync::Arc::new(Terrain::load("mars-yard").unwrap());
    let mut s = LearnSetup::new(map, Rover::p3at(), BatchSpec::default());
    s.replan.mode = mode;
    s
}

/// Drive mars-yard's `path` on the simulated Pioneer in `world`, learning against the map.
fn learn_drive(world: &Terrain, path: &str, log: &Path) -> Metrics {
    let s = setup(hfta::replan::ReplanMode::Off);
    drive_in(world, &yard_path(path), path, s, None, log)
}

#[test]
fn on_dry_sand_under_a_beach_sand_map_the_rest_is_predicted_from_what_was_learnt() {
    let dir = tempfile::tempdir().unwrap();
    let dry = SoilLibrary::builtin().get("dry-sand").unwrap().clone();
    let world = Terrain::load("mars-yard").unwrap().with_uniform_soil(dry);
    let (l1, l2) = (dir.path().join("dry.csv"), dir.path().join("map.csv"));
    let a = std::thread::spawn(move || learn_drive(&world, "curvy-cw", &l1));
    let b = std::thread::spawn(move || {
        learn_drive(&Terrain::load("mars-yard").unwrap(), "curvy-cw", &l2)
    });
    let (dry, same) = (a.join().unwrap(), b.join().unwrap());
    for (m, what) in [(&dry, "dry sand"), (&same, "the map")] {
        let l = m
            .learning
            .as_ref()
            .expect("a learning drive reports what it learnt");
        let rest = l.rest.as_ref().expect("the rest is predicted after 2 m");
        eprintln!(
            "{what}: rest {:.1} s {:.1} J executed; learned {:.1} s {:.1} J (gap {:.1}% / {:.1}%), \
             map {:.1} s {:.1} J (gap {:.1}% / {:.1}%); {}; updates {} median {:.1} ms max {:.1} ms",
            rest.time_s,
            rest.energy_j.unwrap(),
            rest.predicted.learned.time_s,
            rest.predicted.learned.energy_j,
            100.0 * rest.learned_time_gap,
            100.0 * rest.learned_energy_gap.unwrap(),
            rest.predicted.on_map.time_s,
            rest.predicted.on_map.energy_j,
            100.0 * rest.map_time_gap,
            100.0 * rest.map_energy_gap.unwrap(),
            l.estimate.classes[0].line(),
            l.reports,
            1e3 * l.update_median_s,
            1e3 * l.update_max_s,
        );
        assert!(m.reached, "{what}: {:?}", m.why);
        assert!(rest.predicted.at_travel_m >= 2.0);
    }
    let r = dry.learning.as_ref().unwrap().rest.as_ref().unwrap();
    assert!(r.map_energy_gap.unwrap() > 0.2, "{r:?}");
    assert!(r.learned_energy_gap.unwrap() < 0.1, "{r:?}");
    assert!(r.learned_time_gap < 0.1, "{r:?}");
    let s = same.learning.as_ref().unwrap();
    assert_eq!(s.estimate.classes[0].class, "beach-sand");
    let r = s.rest.as_ref().unwrap();
    assert!(r.learned_energy_gap.unwrap() < 0.1, "{r:?}");
}

/// Plan mars-yard from (0.5, 1.5) to (5.5, 1.5) with the P3-AT, then drive the chosen path in
/// `world`, re-ranking as it goes (`--replan auto`).
fn replan_drive(world: &Terrain, log: &Path) -> Metrics {
    let map = Terrain::load("mars-yard").unwrap();
    let req = hfta::pipeline::PlanRequest::new([0.5, 1.5], [5.5, 1.5])
        .candidates(32)
        .rover(Rover::p3at());
    let mut cpu = hfta::rollout::backend::Backend::Cpu;
    let out = hfta::pipeline::plan(&map, &req, &mut cpu, &mut |_, _, _| {}).unwrap();
    let chosen = out.chosen().unwrap();
    let pts: Vec<[f64; 2]> = out
        .batch
        .path_points(chosen.candidate)
        .iter()
        .map(|q| [q[0] as f64, q[1] as f64])
        .collect();
    let s = setup(hfta::replan::ReplanMode::Auto);
    drive_in(world, &pts, &chosen.name, s, None, log)
}

#[test]
fn on_the_maps_own_ground_the_re_ranker_keeps_the_planned_path_and_logs_why() {
    let dir = tempfile::tempdir().unwrap();
    let m = replan_drive(
        &Terrain::load("mars-yard").unwrap(),
        &dir.path().join("r.csv"),
    );
    assert!(m.reached, "{:?}", m.why);
    let l = m.learning.as_ref().unwrap();
    for d in &l.decisions {
        eprintln!(
            "{:.1} s {} {:?}: {} ({} candidates, {:.0} ms)",
            d.t_s,
            d.trigger,
            d.action,
            d.why,
            d.candidates,
            1e3 * d.took_s
        );
    }
    // About one a second while more than a metre from the goal, each with its reason.
    assert!(l.decisions.len() >= 8, "{}", l.decisions.len());
    assert_eq!(l.decisions[0].trigger, "estimate moved");
    assert!(l.decisions.iter().any(|d| d.trigger == "steady"));
    assert!(l.decisions.iter().all(|d| !d.why.is_empty()));
    let ranked: Vec<_> = l
        .decisions
        .iter()
        .filter(|d| d.remainder.is_some())
        .collect();
    assert!(ranked.len() >= 5, "most re-rankings roll the remainder out");
    assert!(ranked.iter().all(|d| d.best.is_some() && d.candidates > 0));
    // D* weighs the map's classes as the map does: the beach sand learnt as itself stays near
    // factor 1, the boards never driven at 1 exactly (the prior's spread is no evidence).
    for d in &ranked {
        assert_eq!(d.class_factors.len(), 3, "{d:?}");
        assert!(
            d.class_factors.iter().all(|f| (0.8..=1.25).contains(f)),
            "{:?}",
            d.class_factors
        );
        let as_map = d.class_factors.iter().filter(|&&f| f == 1.0).count();
        assert!(as_map >= 2, "{:?}", d.class_factors);
        assert!(d.rollout_s > 0.0 && d.rollout_s <= d.took_s);
    }
    assert_eq!(l.switches, 0, "{:?}", l.decisions);
    assert!(
        l.decisions
            .iter()
            .all(|d| d.action == hfta::replan::Action::Keep)
    );
}

/// A person at the driver's view who answers every proposed switch with `answer` (y or n),
/// and counts the proposals seen drawn.
struct Person {
    answer: hfta::control::key::Key,
    proposals_seen: usize,
}

impl hfta::yard::drive::viewer::Viewer for Person {
    fn show(&mut self, f: &hfta::yard::drive::viewer::ViewFrame) -> Vec<hfta::control::key::Key> {
        match f.state.proposal {
            Some(p) if p.path.len() >= 2 => {
                self.proposals_seen += 1;
                vec![self.answer]
            }
            _ => Vec::new(),
        }
    }
}

/// mars-yard's hand-drawn `curvy-cw` driven on the map with `--replan ask`: the re-ranker finds
/// straighter paths from the first second on, and the person answers each proposal.
fn ask_drive(answer: hfta::control::key::Key, log: &Path) -> (Metrics, usize) {
    let mut person = Person {
        answer,
        proposals_seen: 0,
    };
    let world = Terrain::load("mars-yard").unwrap();
    let s = setup(hfta::replan::ReplanMode::Ask);
    let m = drive_in(
        &world,
        &yard_path("curvy-cw"),
        "curvy-cw",
        s,
        Some(&mut person),
        log,
    );
    (m, person.proposals_seen)
}

#[test]
fn with_ask_the_person_accepts_or_refuses_each_proposed_switch() {
    use hfta::control::key::Key;
    let dir = tempfile::tempdir().unwrap();
    let (la, lr) = (dir.path().join("yes.csv"), dir.path().join("no.csv"));
    let yes = std::thread::spawn(move || ask_drive(Key::AcceptSwitch, &la));
    let no = std::thread::spawn(move || ask_drive(Key::RefuseSwitch, &lr));
    let ((yes, seen_yes), (no, seen_no)) = (yes.join().unwrap(), no.join().unwrap());
    let (ly, ln) = (yes.learning.unwrap(), no.learning.unwrap());
    let proposed = |l: &hfta::yard::record::metrics::Learning| {
        l.decisions
            .iter()
            .filter(|d| d.action == hfta::replan::Action::Propose)
            .count()
    };
    assert!(seen_yes >= 1 && proposed(&ly) >= 1, "{:?}", ly.decisions);
    assert!(ly.switches >= 1);
    assert!(
        ly.decisions
            .iter()
            .any(|d| d.why.contains("accepted by the person"))
    );
    assert!(yes.reached && no.reached);
    // Refused: the path is kept, and each refusal holds the next proposal off for 5 s.
    assert!(seen_no >= 1 && proposed(&ln) >= 1, "{:?}", ln.decisions);
    assert_eq!(ln.switches, 0);
    assert!(
        ln.decisions
            .iter()
            .any(|d| d.why.contains("refused by the person"))
    );
    let props: Vec<f64> = ln
        .decisions
        .iter()
        .filter(|d| d.action == hfta::replan::Action::Propose)
        .map(|d| d.t_s)
        .collect();
    assert!(props.windows(2).all(|w| w[1] - w[0] >= 5.0), "{props:?}");
}
