//! Overhead-camera localization on the synthetic camera (issue: camera pose source): the
//! Appendix A localizer against the renderer's true poses over a whole yard run.
#![cfg(feature = "vision")]

use hfta::pose::Pose2;
use hfta::terrain::Terrain;
use hfta::vision::calibrate;
use hfta::vision::camera_model::CameraModel;
use hfta::vision::config::{DotLayout, LocatorConfig};
use hfta::vision::locate::{FixStatus, Locator};
use hfta::vision::render::{Effects, YardScene};

const YARD_M: [f64; 2] = [6.096, 3.048];

/// Poses along a path at `v` m/s sampled at `hz`, heading along the path.
fn trajectory(points: &[[f32; 2]], v: f64, hz: f64) -> Vec<Pose2> {
    let mut out = Vec::new();
    let step = v / hz;
    let mut carry = 0.0;
    for w in points.windows(2) {
        let (a, b) = (
            [w[0][0] as f64, w[0][1] as f64],
            [w[1][0] as f64, w[1][1] as f64],
        );
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let th = (b[1] - a[1]).atan2(b[0] - a[0]);
        let mut s = carry;
        while s < len {
            let f = s / len;
            out.push(Pose2 {
                x_m: a[0] + (b[0] - a[0]) * f,
                y_m: a[1] + (b[1] - a[1]) * f,
                yaw_rad: th,
            });
            s += step;
        }
        carry = s - len;
    }
    out
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[((v.len() - 1) as f64 * p).round() as usize]
}

struct Run {
    pos_cm: Vec<f64>,
    head_deg: Vec<f64>,
    corrupted_hit: usize,
    corrupted_flagged: usize,
    unreliable_clean: usize,
    bad_accepted: usize,
}

/// The synthetic yard camera at `width` x `height` with `effects`, and the localizer settings
/// calibrated from its surveyed pairs (returned too).
fn calibrated(
    width: u32,
    height: u32,
    effects: Effects,
    seed: u64,
) -> (
    Terrain,
    YardScene,
    LocatorConfig,
    Vec<hfta::vision::pairs::Pair>,
) {
    let t = Terrain::load("mars-yard").unwrap();
    let cam = CameraModel::overhead(width, height, YARD_M, 6.0, -0.03);
    let scene = YardScene::new(&t, cam, DotLayout::default(), effects, seed);
    let pairs = scene.calibration_pairs(YARD_M, 9, 5);
    let cal = calibrate::fit(&pairs).unwrap();
    let cfg = LocatorConfig {
        homography: Some(cal.h),
        ..Default::default()
    };
    (t, scene, cfg, pairs)
}

fn run(width: u32, height: u32, path: &str, corrupt: f64) -> Run {
    let fx = Effects {
        corrupt_prob: corrupt,
        ..Default::default()
    };
    let (t, mut scene, cfg, _) = calibrated(width, height, fx, 11);
    let mut loc = Locator::new(cfg).unwrap();
    let traj = trajectory(&t.path(path).unwrap().points, 0.3, 10.0);
    let mut r = Run {
        pos_cm: vec![],
        head_deg: vec![],
        corrupted_hit: 0,
        corrupted_flagged: 0,
        unreliable_clean: 0,
        bad_accepted: 0,
    };
    for (k, p) in traj.iter().enumerate() {
        let f = scene.render(Some(*p), k as f64 / 10.0);
        let fix = loc
            .locate_bgr(&f.bgr, f.width, f.height, k as f64 / 10.0)
            .unwrap();
        let hit = matches!(f.corruption, Some((_, true)));
        if hit {
            r.corrupted_hit += 1;
        }
        match fix.pose {
            Some(q) => {
                let e = ((q.x_m - p.x_m).powi(2) + (q.y_m - p.y_m).powi(2)).sqrt() * 100.0;
                let dh = hfta::pose::wrap_angle(q.yaw_rad - p.yaw_rad).to_degrees();
                if hit && (e > 2.0 || dh.abs() > 3.0) {
                    r.bad_accepted += 1;
                    eprintln!(
                        "frame {k}: {:?} accepted: {e:.1} cm {dh:.1} deg, counts {:?}, residual {:.1} cm",
                        f.corruption,
                        fix.counts,
                        fix.residual_m * 100.0
                    );
                }
                if !hit {
                    r.pos_cm.push(e);
                    r.head_deg.push(dh.abs());
                }
            }
            None => {
                if hit {
                    r.corrupted_flagged += 1;
                } else if f.corruption.is_none() {
                    r.unreliable_clean += 1;
                    eprintln!(
                        "frame {k}: clean frame rejected: {:?} {:?}",
                        fix.status, fix.counts
                    );
                }
            }
        }
    }
    r
}

fn report(name: &str, r: &mut Run) -> (f64, f64) {
    let n = r.pos_cm.len();
    let (p50, p95, pmax) = (
        pct(&mut r.pos_cm, 0.5),
        pct(&mut r.pos_cm, 0.95),
        pct(&mut r.pos_cm, 1.0),
    );
    let (h50, h95, hmax) = (
        pct(&mut r.head_deg, 0.5),
        pct(&mut r.head_deg, 0.95),
        pct(&mut r.head_deg, 1.0),
    );
    println!(
        "{name}: {n} fixes; position error cm p50 {p50:.2} p95 {p95:.2} max {pmax:.2}; heading deg p50 {h50:.2} p95 {h95:.2} max {hmax:.2}; \
         corrupted over the rover {} (flagged {}, accepted with a bad pose {}); clean frames rejected {}",
        r.corrupted_hit, r.corrupted_flagged, r.bad_accepted, r.unreliable_clean
    );
    (pmax, hmax)
}

#[test]
fn whole_run_at_640x480_is_within_2cm_and_3deg() {
    let mut r = run(640, 480, "curvy-cw", 0.0);
    let (pmax, hmax) = report("640x480 curvy-cw", &mut r);
    assert!(pmax < 2.0 && hmax < 3.0);
    assert_eq!(r.unreliable_clean, 0);
}

#[test]
fn whole_run_at_320x240_is_within_2cm_and_3deg() {
    let mut r = run(320, 240, "curvy-ccw", 0.0);
    let (pmax, hmax) = report("320x240 curvy-ccw", &mut r);
    assert!(pmax < 2.0 && hmax < 3.0);
}

#[test]
fn corrupted_frames_are_skipped_not_believed() {
    let mut r = run(640, 480, "circle", 0.3);
    report("640x480 circle, 30% corrupted", &mut r);
    assert!(
        r.corrupted_hit > 5,
        "too few corrupted frames to judge: {}",
        r.corrupted_hit
    );
    assert_eq!(r.bad_accepted, 0, "a corrupted frame gave a bad pose");
    assert!(
        r.corrupted_flagged * 10 >= r.corrupted_hit * 8,
        "too few corrupted frames flagged"
    );
    assert_eq!(r.unreliable_clean, 0);
}

#[test]
fn no_rover_is_not_found() {
    let (_, mut scene, cfg, _) = calibrated(640, 480, Effects::default(), 3);
    let mut loc = Locator::new(cfg).unwrap();
    for k in 0..5 {
        let f = scene.render(None, k as f64);
        let fix = loc
            .locate_bgr(&f.bgr, f.width, f.height, k as f64 / 10.0)
            .unwrap();
        assert_eq!(fix.status, FixStatus::NotFound, "{:?}", fix.counts);
        assert!(fix.pose.is_none());
    }
}

#[test]
fn frames_from_a_video_file_are_localized() {
    use hfta::vision::locate::bgr_mat;
    use hfta::vision::source::FrameSource;
    use opencv::prelude::*;
    let fx = Effects {
        corrupt_prob: 0.0,
        ..Default::default()
    };
    let (t, mut scene, cfg, pairs) = calibrated(640, 480, fx, 5);
    // Crop to the yard (Appendix A): JPEG flattens the dark floor around it into rows of one
    // value, which the integrity check would take for lost packets.
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, 0.0f64, 0.0f64);
    for (px, _) in &pairs {
        (u0, v0, u1, v1) = (u0.min(px[0]), v0.min(px[1]), u1.max(px[0]), v1.max(px[1]));
    }
    let crop = [
        (u0 - 10.0) as u32,
        (v0 - 10.0) as u32,
        (u1 - u0 + 20.0) as u32,
        (v1 - v0 + 20.0) as u32,
    ];
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("run.avi");
    let traj = trajectory(&t.path("curvy-cw").unwrap().points, 0.3, 10.0);
    let traj = &traj[..60];
    {
        let fourcc = opencv::videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
        let mut w = opencv::videoio::VideoWriter::new(
            video.to_str().unwrap(),
            fourcc,
            10.0,
            opencv::core::Size::new(640, 480),
            true,
        )
        .unwrap();
        assert!(w.is_opened().unwrap());
        for (k, p) in traj.iter().enumerate() {
            let f = scene.render(Some(*p), k as f64 / 10.0);
            w.write(&bgr_mat(&f.bgr, f.width, f.height).unwrap())
                .unwrap();
        }
        w.release().unwrap();
    }
    let mut src = FrameSource::open(&format!("video:{}", video.display())).unwrap();
    let mut loc = Locator::new(LocatorConfig {
        crop_px: Some(crop),
        ..cfg
    })
    .unwrap();
    let (mut n, mut ok, mut worst) = (0, 0, 0.0f64);
    while let Some(c) = src.next_frame().unwrap() {
        let fix = loc.locate(&c.image, c.t_s).unwrap();
        if let Some(q) = fix.pose {
            let p = traj[n];
            worst = worst.max(((q.x_m - p.x_m).powi(2) + (q.y_m - p.y_m).powi(2)).sqrt() * 100.0);
            ok += 1;
        }
        n += 1;
    }
    println!("video (MJPG): {ok} of {n} frames localized, worst position error {worst:.2} cm");
    assert_eq!(n, traj.len());
    assert!(ok == n && worst < 2.0, "{ok}/{n}, worst {worst:.2} cm");
}

#[test]
fn hfta_bench_camera_prints_both_sizes() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(["bench", "--camera"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("320x240") && text.contains("640x480"));
}
