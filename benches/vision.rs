//! Overhead-camera benchmark: one frame through the Appendix A localizer at 320x240 (the
//! thesis's size) and 640x480, on one OpenCV thread, both while tracking (search windows around
//! the last dots) and cold (whole image: the first frame, or after a lost fix). Each iteration
//! checks that the rover was found. Aim: 640x480 at 30 Hz or more on one core (< 33 ms).
//! `hfta bench --camera` runs the same workload for a user.

use criterion::{Criterion, criterion_group, criterion_main};
use hfta::vision::bench::workload;
use hfta::vision::locate::Locator;

fn per_frame(c: &mut Criterion) {
    opencv::core::set_num_threads(1).unwrap();
    let mut g = c.benchmark_group("locate_frame");
    for (w, h) in [(320u32, 240u32), (640, 480)] {
        let wl = workload(w, h).unwrap();
        let n = wl.frames.len();
        let mut loc = Locator::new(wl.config.clone()).unwrap();
        let mut k = 0usize;
        g.bench_function(format!("{w}x{h}_tracking"), |b| {
            b.iter(|| {
                k += 1;
                let fix = loc.locate(&wl.frames[k % n], k as f64 / 30.0).unwrap();
                assert!(fix.pose.is_some());
            })
        });
        let mut cold = Locator::new(wl.config.clone()).unwrap();
        g.bench_function(format!("{w}x{h}_cold"), |b| {
            b.iter(|| {
                cold.reset();
                let fix = cold.locate(&wl.frames[0], 0.0).unwrap();
                assert!(fix.pose.is_some());
            })
        });
    }
    g.finish();
}

criterion_group!(benches, per_frame);
criterion_main!(benches);
