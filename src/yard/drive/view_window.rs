//! The driver's view as a desktop window (OpenCV highgui), optionally recorded to a video file:
//! the world-frame picture of [`crate::viz::driver_view`] with the run time, update rate and
//! controller written on it, and beside it the overhead camera's image with the detected dots
//! and a box around the rover when the camera is the pose source (thesis 5.2.3.1, Figure 7).

use std::path::Path;

use opencv::core::{self, Mat, Point, Rect, Scalar, Size};
use opencv::prelude::*;
use opencv::{highgui, imgproc, videoio};

use crate::control::key::Key;
use crate::vision::VisionError;
use crate::vision::locate::bgr_mat;
use crate::viz::driver_view::{DriverView, to_bgr};
use crate::yard::drive::camera::CameraFeed;
use crate::yard::drive::viewer::{ViewFrame, Viewer};

/// The window title.
pub const WINDOW: &str = "hfta driver's view";

/// A highgui window showing the driver's view.
pub struct ViewWindow {
    view: DriverView,
    camera: Option<CameraFeed>,
    writer: Option<(videoio::VideoWriter, Size)>,
    record_path: Option<String>,
    fps: f64,
    show: bool,
    /// The picture on screen, shown again while holding (a window that missed its first paint,
    /// as on a loaded X server, is repainted).
    last: Option<Mat>,
}

impl ViewWindow {
    /// Open the window (`show`; false only records) for `view`, with the camera's frames beside
    /// it if given, recording to `record` (an .avi written with MJPG) at `fps`.
    pub fn open(
        view: DriverView,
        camera: Option<CameraFeed>,
        record: Option<&Path>,
        fps: f64,
        show: bool,
    ) -> Result<Self, VisionError> {
        if show {
            crate::vision::require_display(
                "run on a desktop, under `xvfb-run`, or record with --view-record / --record only",
            )?;
            highgui::named_window(
                WINDOW,
                highgui::WINDOW_AUTOSIZE | highgui::WINDOW_GUI_NORMAL,
            )?;
            highgui::move_window(WINDOW, 0, 0)?;
        }
        Ok(Self {
            view,
            camera,
            writer: None,
            record_path: record.map(|p| p.display().to_string()),
            fps,
            show,
            last: None,
        })
    }

    /// Compose one picture of the view.
    pub fn compose(&self, f: &ViewFrame) -> Result<Mat, VisionError> {
        let pm = self.view.draw(&f.state);
        let mut world = bgr_mat(&to_bgr(&pm), pm.width(), pm.height())?;
        let green = Scalar::new(0.0, 230.0, 0.0, 0.0);
        let text = [
            format!(
                "t {:.1} s  {:.1} Hz  {:?}{}",
                f.t_s,
                f.rate_hz,
                f.controller,
                if f.enabled { "" } else { " (disabled: space)" }
            ),
            match f.state.pose {
                Some(p) => format!(
                    "x {:.2} y {:.2} m  hdg {:.0} deg",
                    p.x_m,
                    p.y_m,
                    p.yaw_rad.to_degrees()
                ),
                None => "no fix".into(),
            },
        ];
        for (i, t) in text.iter().enumerate() {
            imgproc::put_text(
                &mut world,
                t,
                Point::new(10, 22 + 18 * i as i32),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5,
                green,
                1,
                imgproc::LINE_8,
                false,
            )?;
        }
        let Some(feed) = &self.camera else {
            return Ok(world);
        };
        // A copy of the newest frame to draw on (the camera thread replaces the shared one).
        let Some((mut cam, dots)) = feed.lock().expect("feed lock").clone() else {
            return Ok(world);
        };
        let colours = [
            Scalar::new(0.0, 255.0, 255.0, 0.0),
            Scalar::new(255.0, 0.0, 0.0, 0.0),
            Scalar::new(255.0, 0.0, 255.0, 0.0),
        ];
        let found: Vec<[f64; 2]> = dots.iter().flatten().copied().collect();
        for (d, c) in dots.iter().zip(colours) {
            if let Some(p) = d {
                imgproc::circle(
                    &mut cam,
                    Point::new(p[0].round() as i32, p[1].round() as i32),
                    6,
                    c,
                    2,
                    imgproc::LINE_8,
                    0,
                )?;
            }
        }
        if found.len() == 3 {
            let cx = found.iter().map(|p| p[0]).sum::<f64>() / 3.0;
            let cy = found.iter().map(|p| p[1]).sum::<f64>() / 3.0;
            let half = (cam.cols() as f64 / 25.0).max(12.0) as i32;
            imgproc::rectangle(
                &mut cam,
                Rect::new(cx as i32 - half, cy as i32 - half, 2 * half, 2 * half),
                Scalar::new(0.0, 0.0, 255.0, 0.0),
                1,
                imgproc::LINE_8,
                0,
            )?;
        }
        // Same height as the world view, side by side.
        let h = world.rows();
        let w = (cam.cols() as f64 * h as f64 / cam.rows() as f64).round() as i32;
        let mut scaled = Mat::default();
        imgproc::resize(
            &cam,
            &mut scaled,
            Size::new(w, h),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        let mut both = Mat::default();
        let mut v = core::Vector::<Mat>::new();
        v.push(world);
        v.push(scaled);
        core::hconcat(&v, &mut both)?;
        Ok(both)
    }

    fn show_mat(&mut self, m: &Mat) -> Result<Vec<Key>, VisionError> {
        if let Some(path) = &self.record_path {
            if self.writer.is_none() {
                let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G')?;
                let size = m.size()?;
                let w = videoio::VideoWriter::new(path, fourcc, self.fps, size, true)?;
                if !w.is_opened()? {
                    return Err(VisionError::Source {
                        source_name: path.clone(),
                        msg: "cannot open a video writer (MJPG .avi)".into(),
                    });
                }
                self.writer = Some((w, size));
            }
            if let Some((w, size)) = &mut self.writer {
                if m.size()? == *size {
                    w.write(m)?;
                } else {
                    let mut r = Mat::default();
                    imgproc::resize(m, &mut r, *size, 0.0, 0.0, imgproc::INTER_AREA)?;
                    w.write(&r)?;
                }
            }
        }
        let mut keys = Vec::new();
        if self.show {
            highgui::imshow(WINDOW, m)?;
            loop {
                let k = highgui::wait_key_ex(1)?;
                if k < 0 {
                    break;
                }
                keys.extend(Key::from_window_code(k));
            }
        }
        Ok(keys)
    }

    /// Show a composed frame and return the keys pressed.
    pub fn show_frame(&mut self, f: &ViewFrame) -> Result<Vec<Key>, VisionError> {
        let m = self.compose(f)?;
        let keys = self.show_mat(&m)?;
        self.last = Some(m);
        Ok(keys)
    }

    /// Keep the window up (answering its events) for `secs`, or until Esc/q.
    pub fn hold(&mut self, secs: f64) -> Result<(), VisionError> {
        let t0 = std::time::Instant::now();
        let mut shown = t0;
        while self.show && t0.elapsed().as_secs_f64() < secs {
            if let Some(m) = &self.last
                && shown.elapsed().as_millis() >= 250
            {
                highgui::imshow(WINDOW, m)?;
                shown = std::time::Instant::now();
            }
            let k = highgui::wait_key_ex(30)?;
            if k >= 0 && Key::from_window_code(k) == Some(Key::Quit) {
                break;
            }
        }
        Ok(())
    }
}

impl Drop for ViewWindow {
    fn drop(&mut self) {
        if let Some((w, _)) = &mut self.writer {
            let _ = w.release();
        }
        if self.show {
            let _ = highgui::destroy_window(WINDOW);
        }
    }
}

impl Viewer for ViewWindow {
    fn show(&mut self, frame: &ViewFrame) -> Vec<Key> {
        match self.show_frame(frame) {
            Ok(k) => k,
            Err(e) => {
                eprintln!("driver's view: {e}; view closed");
                self.show = false;
                self.record_path = None;
                Vec::new()
            }
        }
    }
}
