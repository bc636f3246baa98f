//! A drive that asks for its re-rankings on a GPU where there is none fails at its start, with
//! the GPU's own error, before a cycle runs: not at its first re-ranking, seconds into the
//! drive. Its own test binary, because it hides the adapters through the environment
//! (`WGPU_BACKEND`, which wgpu reads when hfta makes its instance).

use hfta::control::ControllerKind;
use hfta::replan::ReplanMode;
use hfta::rollout::Rover;
use hfta::rollout::backend::BackendChoice;
use hfta::yard::drive::learner::{LearnSetup, Learner};

#[test]
fn a_re_ranker_asked_for_a_missing_gpu_fails_the_drives_start() {
    // SAFETY: the only test of this binary, so no other thread reads the environment. Metal
    // is not built on Linux: wgpu offers no adapter at all.
    unsafe { std::env::set_var("WGPU_BACKEND", "metal") };
    let rover = Rover::p3at();
    let path = [[0.5, 1.5], [3.0, 1.5], [5.5, 1.5]];
    let mut setup = LearnSetup::load("mars-yard", &rover, 0.05, ControllerKind::Carrot).unwrap();
    setup.replan.mode = ReplanMode::Auto;
    setup.replan.backend = BackendChoice::Gpu;
    let t0 = std::time::Instant::now();
    let Err(e) = Learner::start(setup.clone(), &path) else {
        panic!("a learner started on a GPU that is not there");
    };
    assert!(e.to_string().contains("no GPU adapter"), "{e}");
    // `auto` falls back to the CPU, and a drive without re-ranking never asks.
    setup.replan.backend = BackendChoice::Auto;
    assert!(Learner::start(setup.clone(), &path).is_ok());
    setup.replan.mode = ReplanMode::Off;
    setup.replan.backend = BackendChoice::Gpu;
    assert!(Learner::start(setup, &path).is_ok());
    eprintln!("refused in {:.2} s", t0.elapsed().as_secs_f64());
}
