//! The teleoperator's world-frame view (thesis 5.2.3.1 and Figure 7): the path over a black
//! background, the rover as a small red circle with its heading, the carrot radius as a larger
//! red circle, the active slip vector (reset every slip-dt) and a red breadcrumb every slip-dt.
//! Drawn with tiny-skia, so it also renders headless; the window (OpenCV highgui, feature
//! `vision`) adds the run time, the update rate and the camera image.

use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};

use super::Rgb;
use crate::pose::Pose2;

/// Colours of the view, exact so tests can look for them.
pub mod colour {
    use super::Rgb;
    /// Background (thesis: black).
    pub const BACKGROUND: Rgb = [0, 0, 0];
    /// Frame around the view (lets a screenshot find it).
    pub const BORDER: Rgb = [70, 70, 200];
    /// The path.
    pub const PATH: Rgb = [255, 255, 255];
    /// Rover, carrot circle and breadcrumbs (thesis: red).
    pub const ROVER: Rgb = [255, 0, 0];
    /// Heading tick.
    pub const HEADING: Rgb = [0, 220, 0];
    /// Slip vector.
    pub const SLIP: Rgb = [255, 255, 0];
}

/// Drawn slip length per metre of slip: slip over a 0.5 s window is centimetres, so it is
/// drawn ten times longer to be readable.
pub const SLIP_SCALE: f64 = 10.0;
/// Frame width, px.
pub const BORDER_PX: u32 = 4;
/// Rover circle radius, m.
pub const ROVER_RADIUS_M: f64 = 0.06;

/// What one view frame shows (yard frame, metres).
#[derive(Clone, Copy, Debug)]
pub struct ViewState<'a> {
    /// The path.
    pub path: &'a [[f64; 2]],
    /// The rover, if localized.
    pub pose: Option<Pose2>,
    /// Carrot radius, m.
    pub carrot_r_m: f64,
    /// Slip vector of the current window, m.
    pub slip_m: [f64; 2],
    /// Positions every slip-dt.
    pub breadcrumbs: &'a [[f64; 2]],
}

/// The mapping from the yard to the picture: y up, fixed scale.
#[derive(Clone, Copy, Debug)]
pub struct DriverView {
    extent: [f64; 4],
    px_per_m: f64,
    /// Picture width, px.
    pub width: u32,
    /// Picture height, px.
    pub height: u32,
}

impl DriverView {
    /// A view of `extent_w = [x0, y0, x1, y1]` at `px_per_m`.
    pub fn new(extent_w: [f64; 4], px_per_m: f64) -> Self {
        let m = 2 * BORDER_PX;
        Self {
            extent: extent_w,
            px_per_m,
            width: ((extent_w[2] - extent_w[0]) * px_per_m).ceil() as u32 + m,
            height: ((extent_w[3] - extent_w[1]) * px_per_m).ceil() as u32 + m,
        }
    }

    /// A view around a path with `margin_m` on every side.
    pub fn around(path: &[[f64; 2]], margin_m: f64, px_per_m: f64) -> Self {
        let mut e = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        for p in path {
            e = [
                e[0].min(p[0]),
                e[1].min(p[1]),
                e[2].max(p[0]),
                e[3].max(p[1]),
            ];
        }
        Self::new(
            [
                e[0] - margin_m,
                e[1] - margin_m,
                e[2] + margin_m,
                e[3] + margin_m,
            ],
            px_per_m,
        )
    }

    /// Pixel (x right, y down, from the picture's top-left corner) of a yard point.
    pub fn world_to_px(&self, p: [f64; 2]) -> [f32; 2] {
        [
            (BORDER_PX as f64 + (p[0] - self.extent[0]) * self.px_per_m) as f32,
            (BORDER_PX as f64 + (self.extent[3] - p[1]) * self.px_per_m) as f32,
        ]
    }

    /// Draw one frame.
    pub fn draw(&self, s: &ViewState) -> Pixmap {
        let mut pm = Pixmap::new(self.width, self.height).expect("view size is positive");
        pm.fill(rgb(colour::BORDER));
        let inner = tiny_skia::Rect::from_xywh(
            BORDER_PX as f32,
            BORDER_PX as f32,
            (self.width - 2 * BORDER_PX) as f32,
            (self.height - 2 * BORDER_PX) as f32,
        )
        .expect("inner rect");
        pm.fill_rect(
            inner,
            &paint(colour::BACKGROUND),
            Transform::identity(),
            None,
        );
        self.polyline(&mut pm, s.path, colour::PATH, 2.0);
        for b in s.breadcrumbs {
            self.disc(&mut pm, *b, 2.5, colour::ROVER);
        }
        if let Some(pose) = s.pose {
            let p = [pose.x_m, pose.y_m];
            let r_px = (s.carrot_r_m * self.px_per_m) as f32;
            self.ring(&mut pm, p, r_px, colour::ROVER);
            let ahead = pose.apply([0.2, 0.0]);
            self.polyline(&mut pm, &[p, ahead], colour::HEADING, 2.0);
            let tip = [
                p[0] + SLIP_SCALE * s.slip_m[0],
                p[1] + SLIP_SCALE * s.slip_m[1],
            ];
            self.polyline(&mut pm, &[p, tip], colour::SLIP, 3.0);
            self.disc(
                &mut pm,
                p,
                (ROVER_RADIUS_M * self.px_per_m) as f32,
                colour::ROVER,
            );
        }
        pm
    }

    fn polyline(&self, pm: &mut Pixmap, pts: &[[f64; 2]], c: Rgb, w: f32) {
        let mut pb = PathBuilder::new();
        for (i, p) in pts.iter().enumerate() {
            let q = self.world_to_px(*p);
            if i == 0 {
                pb.move_to(q[0], q[1]);
            } else {
                pb.line_to(q[0], q[1]);
            }
        }
        if let Some(path) = pb.finish() {
            let stroke = Stroke {
                width: w,
                ..Default::default()
            };
            pm.stroke_path(&path, &paint(c), &stroke, Transform::identity(), None);
        }
    }

    fn disc(&self, pm: &mut Pixmap, p: [f64; 2], r_px: f32, c: Rgb) {
        let q = self.world_to_px(p);
        if let Some(path) = PathBuilder::from_circle(q[0], q[1], r_px.max(1.0)) {
            pm.fill_path(
                &path,
                &paint(c),
                tiny_skia::FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    fn ring(&self, pm: &mut Pixmap, p: [f64; 2], r_px: f32, c: Rgb) {
        let q = self.world_to_px(p);
        if let Some(path) = PathBuilder::from_circle(q[0], q[1], r_px.max(1.0)) {
            let stroke = Stroke {
                width: 1.5,
                ..Default::default()
            };
            pm.stroke_path(&path, &paint(c), &stroke, Transform::identity(), None);
        }
    }
}

fn rgb(c: Rgb) -> Color {
    Color::from_rgba8(c[0], c[1], c[2], 255)
}

fn paint(c: Rgb) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(rgb(c));
    p.anti_alias = true;
    p
}

/// Row-major BGR bytes of an opaque pixmap (what OpenCV shows).
pub fn to_bgr(pm: &Pixmap) -> Vec<u8> {
    pm.data()
        .chunks_exact(4)
        .flat_map(|p| [p[2], p[1], p[0]])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_path_rover_and_slip_where_the_mapping_says() {
        let path = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]];
        let v = DriverView::around(&path, 0.5, 100.0);
        let pm = v.draw(&ViewState {
            path: &path,
            pose: Some(Pose2::from_array([1.0, 0.3, 0.0])),
            carrot_r_m: 0.4,
            slip_m: [0.0, 0.04],
            breadcrumbs: &[[0.5, 0.1]],
        });
        let at = |p: [f32; 2]| {
            let i = 4 * (p[1].round() as usize * v.width as usize + p[0].round() as usize);
            [pm.data()[i], pm.data()[i + 1], pm.data()[i + 2]]
        };
        assert_eq!(at(v.world_to_px([1.5, 0.0])), colour::PATH);
        assert_eq!(at(v.world_to_px([1.0, 0.3])), colour::ROVER);
        assert_eq!(
            at(v.world_to_px([1.0, 0.3 + 0.7 * SLIP_SCALE * 0.04])),
            colour::SLIP
        );
        assert_eq!(at(v.world_to_px([1.0, -0.3])), colour::BACKGROUND);
        assert_eq!(at([1.0, 1.0]), colour::BORDER);
    }
}
