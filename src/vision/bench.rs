//! The camera workload shared by `hfta bench --camera` and `benches/vision.rs`: synthetic yard
//! frames with the rover still, localized while tracking (search windows) and cold (whole
//! image), one OpenCV thread.

use std::time::Instant;

use opencv::core::Mat;

use super::VisionError;
use super::calibrate;
use super::camera_model::CameraModel;
use super::config::{DotLayout, LocatorConfig};
use super::locate::{Locator, bgr_mat};
use super::render::{Effects, YardScene};
use crate::terrain::Terrain;

/// Frames and a calibrated config for one image size.
pub struct Workload {
    /// Sixteen frames of the rover at rest (noise and light differ).
    pub frames: Vec<Mat>,
    /// Settings with the homography.
    pub config: LocatorConfig,
}

/// The workload at `width` x `height` on the shipped mars-yard.
pub fn workload(width: u32, height: u32) -> Result<Workload, VisionError> {
    let t = Terrain::load("mars-yard")?;
    let yard = [6.096, 3.048];
    let cam = CameraModel::overhead(width, height, yard, 6.0, -0.03);
    let fx = Effects {
        corrupt_prob: 0.0,
        ..Default::default()
    };
    let mut scene = YardScene::new(&t, cam, DotLayout::default(), fx, 2);
    let cal = calibrate::fit(&scene.calibration_pairs(yard, 9, 5))?;
    let frames = (0..16)
        .map(|k| {
            let f = scene.render(
                Some(crate::pose::Pose2::from_array([1.5, 1.5, 0.1])),
                k as f64 / 30.0,
            );
            bgr_mat(&f.bgr, f.width, f.height)
        })
        .collect::<Result<_, _>>()?;
    Ok(Workload {
        frames,
        config: LocatorConfig {
            homography: Some(cal.h),
            ..Default::default()
        },
    })
}

/// Mean time per frame (ms) while tracking and cold, over `n` frames each.
pub fn per_frame_ms(w: &Workload, n: usize) -> Result<(f64, f64), VisionError> {
    opencv::core::set_num_threads(1)?;
    let mut loc = Locator::new(w.config.clone())?;
    // Warm up (OpenCV's first calls allocate), then time.
    for k in 0..50 {
        loc.locate(&w.frames[k % w.frames.len()], k as f64 / 30.0)?;
    }
    let t0 = Instant::now();
    for k in 50..50 + n {
        let fix = loc.locate(&w.frames[k % w.frames.len()], k as f64 / 30.0)?;
        if fix.pose.is_none() {
            return Err(VisionError::Source {
                source_name: "camera bench".into(),
                msg: format!(
                    "rover lost on frame {k} of a rover at rest: {:?}",
                    fix.status
                ),
            });
        }
    }
    let tracking = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
    let t0 = Instant::now();
    for k in 0..n {
        loc.reset();
        loc.locate(&w.frames[k % w.frames.len()], 0.0)?;
    }
    let cold = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
    Ok((tracking, cold))
}
