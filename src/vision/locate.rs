//! The Appendix A localizer, with OpenCV: resize, flip, crop, YCrCb; for each of yellow, blue
//! and purple: window around the last known dot, threshold, dilate, erode, median, centroid;
//! pixel-count checks; homography to the world; the rover's pose as the rigid fit of its dot
//! triangle (centre and heading; thesis 5.2.2). A fix that fails a check is returned as
//! `Unreliable` or `NotFound`, never as a pose.

use std::time::Instant;

use opencv::core::{self, Mat, Point, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::VisionError;
use super::config::{Flip, LocatorConfig, YCrCbRange, apply_homography, fit_rigid_2d};
use crate::pose::Pose2;

/// The names of the dots, in the order of [`super::config::DotLayout::points`].
pub const DOT_NAMES: [&str; 3] = ["yellow", "blue", "purple"];

/// The outcome of one frame.
#[derive(Clone, Debug, PartialEq)]
pub enum FixStatus {
    /// All checks passed.
    Ok,
    /// None of the dots is in the image.
    NotFound,
    /// Something was seen but failed a check (a dot missing or too big, a torn triangle).
    Unreliable(String),
}

/// What one frame gave.
#[derive(Clone, Debug)]
pub struct Fix {
    /// Pose (yard frame) when `status` is `Ok`.
    pub pose: Option<Pose2>,
    /// Outcome.
    pub status: FixStatus,
    /// Dot centroids in captured-frame pixels (yellow, blue, purple), where found.
    pub dots_px: [Option<[f64; 2]>; 3],
    /// Pixel counts of each dot after filtering.
    pub counts: [u32; 3],
    /// RMS distance of the dots from the fitted triangle, m.
    pub residual_m: f64,
    /// Processing time, ms.
    pub ms: f64,
}

/// The localizer; keeps its buffers and the last dot positions between frames.
pub struct Locator {
    cfg: LocatorConfig,
    h: [[f64; 3]; 3],
    last_px: Option<[[f64; 2]; 3]>,
    /// Last good pose and its capture time.
    last_pose: Option<(f64, Pose2)>,
    kernel_dilate: Mat,
    kernel_erode: Mat,
    prepared: Mat,
    ycrcb: Mat,
    mask: Mat,
    tmp: Mat,
    tmp2: Mat,
}

impl Locator {
    /// A localizer for `cfg`, which must hold a homography (from `hfta calibrate`).
    pub fn new(cfg: LocatorConfig) -> Result<Self, VisionError> {
        cfg.validate().map_err(|msg| VisionError::Config {
            path: "locator config".into(),
            msg,
        })?;
        let h = cfg.homography.ok_or_else(|| VisionError::Config {
            path: "locator config".into(),
            msg: "no homography: run `hfta calibrate` first".into(),
        })?;
        let k = |n: u32| {
            imgproc::get_structuring_element(
                imgproc::MORPH_ELLIPSE,
                Size::new(n as i32, n as i32),
                Point::new(-1, -1),
            )
        };
        Ok(Self {
            kernel_dilate: k(cfg.dilate_px)?,
            kernel_erode: k(cfg.erode_px)?,
            cfg,
            h,
            last_px: None,
            last_pose: None,
            prepared: Mat::default(),
            ycrcb: Mat::default(),
            mask: Mat::default(),
            tmp: Mat::default(),
            tmp2: Mat::default(),
        })
    }

    /// Forget the last position (the next frame searches the whole image).
    pub fn reset(&mut self) {
        self.last_px = None;
        self.last_pose = None;
    }

    /// Localize the rover in a BGR frame (8-bit, 3 channels) captured at `t_s` (seconds on any
    /// clock that increases; used by the motion check).
    pub fn locate(&mut self, frame: &Mat, t_s: f64) -> Result<Fix, VisionError> {
        let t0 = Instant::now();
        if frame.empty() || frame.typ() != core::CV_8UC3 {
            return Err(VisionError::Source {
                source_name: "frame".into(),
                msg: format!(
                    "expected a non-empty 8-bit BGR image, got type {}",
                    frame.typ()
                ),
            });
        }
        let (raw_w, raw_h) = (frame.cols(), frame.rows());
        // Prepare: resize, flip, crop (thesis Appendix A, first three steps).
        // Resize and flip into the locator's buffers only when asked; otherwise work on the
        // frame itself (no per-frame copy).
        let resized = match self.cfg.resize {
            Some([w, h]) if (w as i32, h as i32) != (raw_w, raw_h) => {
                imgproc::resize(
                    frame,
                    &mut self.tmp,
                    Size::new(w as i32, h as i32),
                    0.0,
                    0.0,
                    imgproc::INTER_AREA,
                )?;
                &self.tmp
            }
            _ => frame,
        };
        let prepared = match self.cfg.flip {
            Flip::None => resized,
            f => {
                let code = match f {
                    Flip::Horizontal => 1,
                    Flip::Vertical => 0,
                    _ => -1,
                };
                core::flip(resized, &mut self.prepared, code)?;
                &self.prepared
            }
        };
        let (pw, ph) = (prepared.cols(), prepared.rows());
        let crop = match self.cfg.crop_px {
            Some([x, y, w, h]) => {
                let r = Rect::new(x as i32, y as i32, w as i32, h as i32) & Rect::new(0, 0, pw, ph);
                if r.width <= 0 || r.height <= 0 {
                    return Err(VisionError::Config {
                        path: "locator config".into(),
                        msg: format!("crop_px {x},{y},{w},{h} lies outside the {pw}x{ph} image"),
                    });
                }
                r
            }
            None => Rect::new(0, 0, pw, ph),
        };
        let ms = |t0: Instant| t0.elapsed().as_secs_f64() * 1e3;
        {
            let roi = Mat::roi(prepared, crop)?;
            if self.cfg.integrity_check
                && let Some(why) = damaged_rows(&self.cfg, &roi, &mut self.tmp2, &mut self.mask)?
            {
                self.last_px = None;
                return Ok(Fix {
                    pose: None,
                    status: FixStatus::Unreliable(why),
                    dots_px: [None; 3],
                    counts: [0; 3],
                    residual_m: f64::NAN,
                    ms: ms(t0),
                });
            }
            imgproc::cvt_color(&roi, &mut self.ycrcb, imgproc::COLOR_BGR2YCrCb, 0)?;
        }
        let flip = self.cfg.flip;
        let to_raw = move |p: [f64; 2]| -> [f64; 2] {
            let (mut u, mut v) = (p[0] + crop.x as f64, p[1] + crop.y as f64);
            if matches!(flip, Flip::Horizontal | Flip::Both) {
                u = (pw - 1) as f64 - u;
            }
            if matches!(flip, Flip::Vertical | Flip::Both) {
                v = (ph - 1) as f64 - v;
            }
            let (sx, sy) = (raw_w as f64 / pw as f64, raw_h as f64 / ph as f64);
            [(u + 0.5) * sx - 0.5, (v + 0.5) * sy - 0.5]
        };
        // Expected dot area in prepared pixels, from the homography's scale at the image centre.
        let c = to_raw([crop.width as f64 / 2.0, crop.height as f64 / 2.0]);
        let c1 = to_raw([crop.width as f64 / 2.0 + 1.0, crop.height as f64 / 2.0]);
        let m_per_px = match (apply_homography(&self.h, c), apply_homography(&self.h, c1)) {
            (Some(a), Some(b)) => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt(),
            _ => 0.01,
        };
        let r_px = self.cfg.dots.diameter_m / 2.0 / m_per_px.max(1e-6);
        let expected = std::f64::consts::PI * r_px * r_px;
        let min_px = self.cfg.min_px.unwrap_or((0.3 * expected).max(3.0) as u32);
        let max_px = self.cfg.max_px.unwrap_or((3.0 * expected).max(12.0) as u32);

        let (found, counts) = self.find_dots(crop, min_px, max_px)?;
        let fix = Fix {
            pose: None,
            status: FixStatus::Ok,
            dots_px: found.map(|p| p.map(to_raw)),
            counts,
            residual_m: f64::NAN,
            ms: 0.0,
        };
        let mut fix = self.pose_from_dots(fix, found, [min_px, max_px], t_s)?;
        fix.ms = ms(t0);
        Ok(fix)
    }

    /// The three dots' centroids (pixels of the cropped image) and pixel counts: first in a
    /// window around each dot's last position, then, where a count is out of
    /// `min_px..=max_px`, in the whole crop.
    #[allow(
        clippy::type_complexity,
        reason = "three dots, each an optional centroid"
    )]
    fn find_dots(
        &mut self,
        crop: Rect,
        min_px: u32,
        max_px: u32,
    ) -> Result<([Option<[f64; 2]>; 3], [u32; 3]), VisionError> {
        let ranges = [self.cfg.yellow, self.cfg.blue, self.cfg.purple];
        let mut found: [Option<[f64; 2]>; 3] = [None; 3];
        let mut counts = [0u32; 3];
        let mut tried_full = false;
        for attempt in 0..2 {
            for (i, range) in ranges.iter().enumerate() {
                let win = match (self.last_px, self.cfg.window_px, attempt) {
                    (Some(last), w, 0) if w > 0 => {
                        let (x, y) = (last[i][0].round() as i32, last[i][1].round() as i32);
                        let w = w as i32;
                        Rect::new(x - w, y - w, 2 * w + 1, 2 * w + 1)
                            & Rect::new(0, 0, crop.width, crop.height)
                    }
                    _ => {
                        tried_full = true;
                        Rect::new(0, 0, crop.width, crop.height)
                    }
                };
                let (cnt, cen) = if win.width > 0 && win.height > 0 {
                    self.dot_in(win, range)?
                } else {
                    (0, None)
                };
                counts[i] = cnt;
                found[i] = cen.map(|p| [p[0] + win.x as f64, p[1] + win.y as f64]);
            }
            let all_ok = counts.iter().all(|&n| n >= min_px && n <= max_px);
            if all_ok || tried_full {
                break;
            }
        }
        Ok((found, counts))
    }

    /// Check the dots found (their pixel counts within `px_range`), map them to the world
    /// through the homography, fit the rover's pose (the triangle's rigid fit), and check the
    /// fit's residual and the motion since the last fix; the checked `fix`.
    fn pose_from_dots(
        &mut self,
        mut fix: Fix,
        found: [Option<[f64; 2]>; 3],
        px_range: [u32; 2],
        t_s: f64,
    ) -> Result<Fix, VisionError> {
        let [min_px, max_px] = px_range;
        let counts = fix.counts;
        if counts.iter().all(|&n| n < min_px) {
            self.last_px = None;
            fix.status = FixStatus::NotFound;
            return Ok(fix);
        }
        for i in 0..3 {
            if counts[i] < min_px || counts[i] > max_px {
                self.last_px = None;
                fix.status = FixStatus::Unreliable(format!(
                    "{} dot has {} px (expected {min_px}..{max_px})",
                    DOT_NAMES[i], counts[i]
                ));
                return Ok(fix);
            }
        }
        let mut world = [[0.0; 2]; 3];
        for (w, p) in world.iter_mut().zip(fix.dots_px) {
            let p = p.expect("counted dots have centroids");
            *w = apply_homography(&self.h, p).ok_or_else(|| VisionError::Config {
                path: "locator config".into(),
                msg: "homography maps a dot to infinity".into(),
            })?;
        }
        let (t, th, res) = fit_rigid_2d(&self.cfg.dots.points(), &world);
        fix.residual_m = res;
        if res > self.cfg.max_fit_residual_m {
            self.last_px = None;
            fix.status = FixStatus::Unreliable(format!(
                "dot triangle off by {:.1} cm RMS (limit {:.1} cm)",
                res * 100.0,
                self.cfg.max_fit_residual_m * 100.0
            ));
            return Ok(fix);
        }
        if let Some((lt, lp)) = self.last_pose
            && t_s > lt
            && t_s - lt < 1.0
        {
            let jump = ((t[0] - lp.x_m).powi(2) + (t[1] - lp.y_m).powi(2)).sqrt();
            let allowed = self.cfg.max_speed_mps * (t_s - lt) + 0.05;
            if jump > allowed {
                self.last_px = None;
                fix.status = FixStatus::Unreliable(format!(
                    "jumped {:.2} m in {:.2} s (at most {allowed:.2} m): a torn frame",
                    jump,
                    t_s - lt
                ));
                return Ok(fix);
            }
        }
        self.last_px = Some(found.map(|p| p.expect("found")));
        let pose = Pose2 {
            x_m: t[0],
            y_m: t[1],
            yaw_rad: th,
        };
        self.last_pose = Some((t_s, pose));
        fix.pose = Some(pose);
        Ok(fix)
    }

    /// Localize from raw BGR bytes (row-major, `width` x `height` x 3).
    pub fn locate_bgr(
        &mut self,
        bgr: &[u8],
        width: u32,
        height: u32,
        t_s: f64,
    ) -> Result<Fix, VisionError> {
        let mat = bgr_mat(bgr, width, height)?;
        self.locate(&mat, t_s)
    }

    /// Threshold, dilate, erode, median and centroid of one dot within `win` of the YCrCb image:
    /// (pixel count, centroid in window pixels).
    fn dot_in(
        &mut self,
        win: Rect,
        r: &YCrCbRange,
    ) -> Result<(u32, Option<[f64; 2]>), VisionError> {
        let roi = Mat::roi(&self.ycrcb, win)?;
        let lo = Scalar::new(r.y[0] as f64, r.cr[0] as f64, r.cb[0] as f64, 0.0);
        let hi = Scalar::new(r.y[1] as f64, r.cr[1] as f64, r.cb[1] as f64, 0.0);
        core::in_range(&roi, &lo, &hi, &mut self.mask)?;
        let border = imgproc::morphology_default_border_value()?;
        // Dilate, then erode (a closing), each only where its kernel is wider than a pixel.
        for (px, erode) in [(self.cfg.dilate_px, false), (self.cfg.erode_px, true)] {
            if px <= 1 {
                continue;
            }
            let (src, dst, anchor) = (&self.mask, &mut self.tmp2, Point::new(-1, -1));
            let bc = core::BORDER_CONSTANT;
            if erode {
                imgproc::erode(src, dst, &self.kernel_erode, anchor, 1, bc, border)?;
            } else {
                imgproc::dilate(src, dst, &self.kernel_dilate, anchor, 1, bc, border)?;
            }
            std::mem::swap(&mut self.mask, &mut self.tmp2);
        }
        if self.cfg.median_px > 1 {
            imgproc::median_blur(&self.mask, &mut self.tmp2, self.cfg.median_px as i32)?;
            std::mem::swap(&mut self.mask, &mut self.tmp2);
        }
        let m = imgproc::moments(&self.mask, true)?;
        let n = m.m00.round() as u32;
        if m.m00 < 0.5 {
            return Ok((0, None));
        }
        Ok((n, Some([m.m10 / m.m00, m.m01 / m.m00])))
    }
}

/// An owned OpenCV BGR image with a copy of `bgr`.
pub fn bgr_mat(bgr: &[u8], width: u32, height: u32) -> Result<Mat, VisionError> {
    if bgr.len() != width as usize * height as usize * 3 {
        return Err(VisionError::Source {
            source_name: "frame".into(),
            msg: format!("{} bytes for a {width}x{height} BGR image", bgr.len()),
        });
    }
    let mut m = Mat::new_rows_cols_with_default(
        height as i32,
        width as i32,
        core::CV_8UC3,
        Scalar::all(0.0),
    )?;
    m.data_bytes_mut()?.copy_from_slice(bgr);
    Ok(m)
}

/// The frame-integrity check: the mean absolute difference between horizontally adjacent
/// grey pixels of each row. A lost packet leaves rows of one flat fill (near 0), garbage
/// leaves rows of noise (far above any natural texture). Three such rows in a row condemn
/// the frame. Crop to the yard: a featureless area (a dark floor after JPEG compression) can
/// look like a flat fill.
fn damaged_rows(
    cfg: &LocatorConfig,
    roi: &impl core::ToInputArray,
    gray: &mut Mat,
    diff: &mut Mat,
) -> Result<Option<String>, VisionError> {
    imgproc::cvt_color(roi, gray, imgproc::COLOR_BGR2GRAY, 0)?;
    let (w, h) = (gray.cols(), gray.rows());
    if w < 3 {
        return Ok(None);
    }
    let a = Mat::roi(&*gray, Rect::new(1, 0, w - 1, h))?;
    let b = Mat::roi(&*gray, Rect::new(0, 0, w - 1, h))?;
    core::absdiff(&a, &b, diff)?;
    let mut rows = Mat::default();
    core::reduce(&*diff, &mut rows, 1, core::REDUCE_AVG, core::CV_32F)?;
    let mut run = 0;
    for r in 0..h {
        let t = *rows.at_2d::<f32>(r, 0)? as f64;
        if t < cfg.min_row_texture || t > cfg.max_row_texture {
            run += 1;
            if run >= 2 {
                let kind = if t < cfg.min_row_texture {
                    "flat rows (lost packets)"
                } else {
                    "rows of noise (garbage)"
                };
                return Ok(Some(format!("corrupted frame: {kind} at row {r}")));
            }
        } else {
            run = 0;
        }
    }
    Ok(None)
}
