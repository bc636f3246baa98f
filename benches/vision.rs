//! Overhead-camera benchmark: one frame through the Appendix A localizer at 320x240 (the
//! thesis's size) and 640x480, on one OpenCV thread, both while tracking (search windows around
//! the last dots) and cold (whole image: the first frame, or after a lost fix). Each iteration
//! checks that the rover was found. Aim: 640x480 at 30 Hz or more on one core (< 33 ms).

use criterion::{Criterion, criterion_group, criterion_main};
use hfta::terrain::Terrain;
use hfta::vision::calibrate;
use hfta::vision::camera_model::CameraModel;
use hfta::vision::config::{DotLayout, LocatorConfig};
use hfta::vision::locate::{Locator, bgr_mat};
use hfta::vision::render::{Effects, YardScene};

fn per_frame(c: &mut Criterion) {
    opencv::core::set_num_threads(1).unwrap();
    let t = Terrain::load("mars-yard").unwrap();
    let mut g = c.benchmark_group("locate_frame");
    for (w, h) in [(320u32, 240u32), (640, 480)] {
        let cam = CameraModel::overhead(w, h, [6.096, 3.048], 6.0, -0.03);
        let fx = Effects {
            corrupt_prob: 0.0,
            ..Default::default()
        };
        let mut scene = YardScene::new(&t, cam, DotLayout::default(), fx, 2);
        let cal = calibrate::fit(&scene.calibration_pairs([6.096, 3.048], 9, 5)).unwrap();
        let cfg = LocatorConfig {
            homography: Some(cal.h),
            ..Default::default()
        };
        let frames: Vec<_> = (0..16)
            .map(|k| {
                let f = scene.render(Some([1.5, 1.5, 0.1]), k as f64 / 30.0);
                bgr_mat(&f.bgr, f.width, f.height).unwrap()
            })
            .collect();
        let mut loc = Locator::new(cfg.clone()).unwrap();
        let mut k = 0usize;
        g.bench_function(format!("{w}x{h}_tracking"), |b| {
            b.iter(|| {
                k += 1;
                let fix = loc.locate(&frames[k % 16], k as f64 / 30.0).unwrap();
                assert!(fix.pose.is_some());
            })
        });
        let mut cold = Locator::new(cfg).unwrap();
        g.bench_function(format!("{w}x{h}_cold"), |b| {
            b.iter(|| {
                cold.reset();
                let fix = cold.locate(&frames[0], 0.0).unwrap();
                assert!(fix.pose.is_some());
            })
        });
    }
    g.finish();
}

criterion_group!(benches, per_frame);
criterion_main!(benches);
