//! Calibration (thesis 5.2.2, "a projective transform"): the homography from captured-frame
//! pixels to yard metres on the dot plane, fitted by OpenCV's `findHomography` (least squares
//! over all pairs after the DLT), with its reprojection error.
//!
//! Pairs come from a CSV file ([`super::pairs`]) or from clicks on a frame, one per known world
//! point.

use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;

use super::VisionError;
use super::config::apply_homography;
pub use super::pairs::{Pair, read_pairs, write_pairs};

/// A fitted homography and how well it reprojects its pairs.
#[derive(Clone, Debug)]
pub struct Calibration {
    /// Row-major image-to-world homography.
    pub h: [[f64; 3]; 3],
    /// RMS world-frame error over the pairs, m.
    pub rms_m: f64,
    /// Largest world-frame error, m.
    pub max_m: f64,
    /// Per-pair world-frame error, m.
    pub errors_m: Vec<f64>,
}

/// Fit the homography; needs at least four pairs, not all on one line.
pub fn fit(pairs: &[Pair]) -> Result<Calibration, VisionError> {
    let err = |msg: String| VisionError::Config {
        path: "calibration pairs".into(),
        msg,
    };
    if pairs.len() < 4 {
        return Err(err(format!(
            "need at least 4 image/world pairs, got {}",
            pairs.len()
        )));
    }
    let img: Vector<Point2f> = pairs
        .iter()
        .map(|(p, _)| Point2f::new(p[0] as f32, p[1] as f32))
        .collect();
    let world: Vector<Point2f> = pairs
        .iter()
        .map(|(_, w)| Point2f::new(w[0] as f32, w[1] as f32))
        .collect();
    let mut mask = Mat::default();
    let hm = opencv::calib3d::find_homography(&img, &world, &mut mask, 0, 3.0)?;
    if hm.empty() {
        return Err(err(
            "the points are degenerate (collinear or repeated); no homography".into(),
        ));
    }
    let mut h = [[0.0; 3]; 3];
    for (r, row) in h.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = *hm.at_2d::<f64>(r as i32, c as i32)?;
        }
    }
    let errors_m: Vec<f64> = pairs
        .iter()
        .map(|(p, w)| match apply_homography(&h, *p) {
            Some(q) => ((q[0] - w[0]).powi(2) + (q[1] - w[1]).powi(2)).sqrt(),
            None => f64::INFINITY,
        })
        .collect();
    let rms_m = (errors_m.iter().map(|e| e * e).sum::<f64>() / errors_m.len() as f64).sqrt();
    let max_m = errors_m.iter().cloned().fold(0.0, f64::max);
    Ok(Calibration {
        h,
        rms_m,
        max_m,
        errors_m,
    })
}

/// Collect pairs by clicking each of `world` (in order) on `frame` in a window; Esc aborts.
pub fn click_pairs(frame: &Mat, world: &[[f64; 2]]) -> Result<Vec<Pair>, VisionError> {
    use opencv::highgui;
    use std::sync::{Arc, Mutex};
    const WIN: &str = "hfta calibrate: click each point in turn (Esc aborts)";
    super::require_display("clicking needs one; give --pairs FILE instead")?;
    highgui::named_window(WIN, highgui::WINDOW_AUTOSIZE)?;
    let clicks: Arc<Mutex<Vec<[f64; 2]>>> = Arc::default();
    let c2 = clicks.clone();
    highgui::set_mouse_callback(
        WIN,
        Some(Box::new(move |ev, x, y, _| {
            if ev == highgui::EVENT_LBUTTONDOWN {
                c2.lock().expect("clicks").push([x as f64, y as f64]);
            }
        })),
    )?;
    loop {
        let n = clicks.lock().expect("clicks").len();
        if n >= world.len() {
            break;
        }
        let mut shown = frame.clone();
        let msg = format!(
            "click world point {} of {}: ({:.2}, {:.2}) m",
            n + 1,
            world.len(),
            world[n][0],
            world[n][1]
        );
        opencv::imgproc::put_text(
            &mut shown,
            &msg,
            opencv::core::Point::new(8, 20),
            opencv::imgproc::FONT_HERSHEY_SIMPLEX,
            0.5,
            opencv::core::Scalar::new(0.0, 255.0, 0.0, 0.0),
            1,
            opencv::imgproc::LINE_AA,
            false,
        )?;
        highgui::imshow(WIN, &shown)?;
        if highgui::wait_key(30)? == 27 {
            highgui::destroy_window(WIN)?;
            return Err(VisionError::Config {
                path: "calibration".into(),
                msg: "aborted by the user".into(),
            });
        }
    }
    highgui::destroy_window(WIN)?;
    let c = clicks.lock().expect("clicks");
    Ok(c.iter().zip(world).map(|(p, w)| (*p, *w)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_pairs_give_zero_error_and_too_few_are_refused() {
        // A known homography: scale, rotate, a little perspective.
        let h = [
            [0.01, 0.002, -1.0],
            [-0.001, -0.011, 3.0],
            [1e-5, 2e-5, 1.0],
        ];
        let mut pairs = Vec::new();
        for u in [20.0, 200.0, 400.0, 600.0] {
            for v in [30.0, 240.0, 450.0] {
                let w = apply_homography(&h, [u, v]).unwrap();
                pairs.push(([u, v], w));
            }
        }
        let c = fit(&pairs).unwrap();
        assert!(c.rms_m < 1e-5, "rms {}", c.rms_m);
        assert!(fit(&pairs[..3]).is_err());
    }
}
