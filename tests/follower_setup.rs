//! One rover file, one follower: the rollouts (the plant a plan's batches share) and the drive
//! (its loop settings) build the same gains, timing and time budget from it, and refuse the
//! same bad settings naming the same field. The gains are checked against the file's numbers
//! worked out here by hand, not only against each other.

use std::path::Path;

use hfta::control::ControllerKind;
use hfta::control::follower::Law;
use hfta::path::NamedPath;
use hfta::rollout::{Batch, BatchSpec, Plant, Rover};
use hfta::terrain::Terrain;
use hfta::yard::drive::config::DriveConfig;

const FILE: &str =
    "base = 'p3at'\n[follower]\ncarrot_radius_m = 0.5\nrate_hz = 8.0\nslow_angle_deg = 45.0\n";

#[test]
fn the_rollouts_and_the_drive_build_one_follower_from_one_rover_file() {
    let rover = Rover::from_toml(Path::new("yard.toml"), FILE).unwrap();
    let t = Terrain::load("mars-yard").unwrap();
    let path = NamedPath {
        name: "line".into(),
        points: vec![[0.5, 1.5], [3.5, 1.5]],
    };
    for law in [Law::Carrot, Law::Adaptive] {
        let spec = BatchSpec {
            law,
            ..Default::default()
        };
        let plant = std::sync::Arc::new(Plant::new(&t, &rover, &spec).unwrap());
        let drive = DriveConfig::for_rover(&rover, ControllerKind::from(law), spec.dt).unwrap();
        // The same gains, timing and law, in the kernel's parameter block too.
        assert_eq!(plant.follower, drive.follower, "{law:?}");
        assert_eq!(plant.params.gains, drive.gains(), "{law:?}");
        // Worked out from the file: the p3at preset's alpha 2.0 and clamp 0.2-0.6 m, the
        // file's 0.5 m radius (spacing 0.1 m) and 45 deg, the preset's 180 deg/s limit.
        let g = drive.gains();
        let alpha = if law == Law::Adaptive { 2.0 } else { 0.0 };
        assert_eq!(g.adaptive_alpha_s, alpha);
        assert_eq!(g.carrot_radius_m, 0.5);
        assert_eq!(g.slow_angle_rad, 45f32.to_radians());
        assert_eq!(g.max_yaw_rate_rps, 180f32.to_radians());
        // 2.5 x the reach max(0.5, 0.6) over the 0.1 m spacing, plus 2.
        assert_eq!(g.search_window, 17);
        // 8 Hz at dt 0.05 s: a command every 2.5 steps; 0.13 s of sensing and 0.1 s of
        // command latency, 2.6 and 2 steps (not rounded).
        let timing = drive.follower.timing;
        assert_eq!(timing.period_steps, 2.5);
        assert!(
            (timing.sense_latency_steps - 2.6).abs() < 1e-5,
            "{timing:?}"
        );
        assert!(
            (timing.command_latency_steps - 2.0).abs() < 1e-5,
            "{timing:?}"
        );
        // One time budget: four times the cruise time over the path plus 30 s.
        let b = Batch::on(&plant, &[path.clone()]).unwrap();
        let len_m = 3.0;
        let want_s = 4.0 * len_m / 0.3 + 30.0;
        assert!((drive.time_budget_s(len_m as f64) - want_s as f64).abs() < 1e-3);
        assert_eq!(b.jobs[0].max_steps, (want_s / spec.dt).ceil() as u32);
    }
}

#[test]
fn the_rollouts_and_the_drive_refuse_the_same_settings() {
    let t = Terrain::load("mars-yard").unwrap();
    for (text, law, field) in [
        (
            "base = 'p3at'\n[follower]\nrate_hz = 200.0\n",
            Law::Carrot,
            "follower.rate_hz",
        ),
        (
            "base = 'p3at'\n[follower]\nrate_hz = 0.2\n",
            Law::Carrot,
            "follower.rate_hz",
        ),
        (
            "base = 'p3at'\n[follower]\nadaptive_alpha_s = 0.0\n",
            Law::Adaptive,
            "follower.adaptive_alpha_s",
        ),
        (
            "base = 'p3at'\n[follower]\ncommand_latency_s = 2.0\n",
            Law::Carrot,
            "follower.command_latency_s",
        ),
    ] {
        // A rover file can hold a setting only a law or a step refuses; range errors are
        // refused already when the file is read.
        let rover = match Rover::from_toml(Path::new("bad.toml"), text) {
            Ok(r) => r,
            Err(e) => {
                assert!(e.to_string().contains(field), "{e}");
                let mut r = Rover::p3at();
                r.follower.rate_hz = if text.contains("200") { 200.0 } else { 0.2 };
                r
            }
        };
        let spec = BatchSpec {
            law,
            ..Default::default()
        };
        let rollouts = Plant::new(&t, &rover, &spec).unwrap_err().to_string();
        let drive = DriveConfig::for_rover(&rover, ControllerKind::from(law), spec.dt)
            .unwrap_err()
            .to_string();
        assert!(rollouts.contains(field), "rollouts: {rollouts}");
        assert!(drive.contains(field), "drive: {drive}");
    }
}
