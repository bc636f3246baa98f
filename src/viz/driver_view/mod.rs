//! The teleoperator's world-frame view (thesis 5.2.3.1 and Figure 7): the path over a black
//! background, the rover as a small red circle with its heading, the carrot radius as a larger
//! red circle, the active slip vector (reset every slip-dt) and a red breadcrumb every slip-dt;
//! and, so a person can read it, the yard's outline, a scale bar, and beside the map a readout
//! (speed, slip, distance to the goal, time and energy against the plan's prediction, the soil
//! estimate) and a proposed path switch drawn in its own colour with its saving and the keys
//! that take or refuse it. Drawn with tiny-skia, text in the figures' face (see [`text`]), so it
//! also renders headless; the window (OpenCV highgui, feature `vision`) adds the run time, the
//! update rate and the camera image.

use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};

use super::Rgb;
use crate::pose::Pose2;

pub mod colour;
pub mod panel;
pub mod text;

pub use panel::{Proposal, Readout};

use panel::LineKind;
use text::TextItem;

/// Drawn slip length per metre of slip: slip over a 0.5 s window is centimetres, so it is
/// drawn ten times longer to be readable.
pub const SLIP_SCALE: f64 = 10.0;
/// Frame width, px.
pub const BORDER_PX: u32 = 4;
/// Rover circle radius, m.
pub const ROVER_RADIUS_M: f64 = 0.06;
/// Width of the readout panel right of the map, px.
pub const PANEL_W_PX: u32 = 300;
/// The picture is at least this tall, so the panel's lines fit beside a flat map, px.
pub const MIN_HEIGHT_PX: u32 = 260;
/// Text size, px, and the step from one line to the next.
pub const TEXT_PX: f64 = 15.0;
/// Line step of the readout, px.
pub const LINE_PX: i32 = 19;
/// The scale bar's left end: this far from the map's left and bottom edges, px.
pub const SCALE_INSET_PX: u32 = 14;

/// What one view frame shows (yard frame, metres). The readout, the proposal and the yard
/// are optional: a caller without them gets the bare view.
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
    /// The numbers beside the map.
    pub readout: Option<&'a Readout>,
    /// A path switch waiting for the driver's answer.
    pub proposal: Option<Proposal<'a>>,
    /// The yard's (terrain's) extent, `[x0, y0, x1, y1]`, m, drawn as its outline.
    pub yard_m: Option<[f64; 4]>,
}

impl<'a> ViewState<'a> {
    /// A bare view of `path` (no rover, no readout), for callers to fill in.
    pub fn of_path(path: &'a [[f64; 2]]) -> Self {
        Self {
            path,
            pose: None,
            carrot_r_m: 0.0,
            slip_m: [0.0; 2],
            breadcrumbs: &[],
            readout: None,
            proposal: None,
            yard_m: None,
        }
    }
}

/// The scale bar of a view: where it starts, its length in metres and in pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleBar {
    /// Left end (top-left of its 2 px bar), px.
    pub start_px: [u32; 2],
    /// Length, m (a round 1, 2 or 5 times a power of ten).
    pub len_m: f64,
    /// Length, px.
    pub len_px: u32,
    /// The length as written beside it ("1 m", "50 cm").
    pub label: String,
}

/// The mapping from the yard to the picture: y up, fixed scale; the map on the left, the
/// readout panel on the right.
#[derive(Clone, Copy, Debug)]
pub struct DriverView {
    extent: [f64; 4],
    px_per_m: f64,
    /// Width of the map with its frame, px (the panel starts here).
    pub map_width: u32,
    /// Height of the map with its frame, px.
    pub map_height: u32,
    /// Picture width, px.
    pub width: u32,
    /// Picture height, px.
    pub height: u32,
}

impl DriverView {
    /// A view of `extent_w = [x0, y0, x1, y1]` at `px_per_m`.
    pub fn new(extent_w: [f64; 4], px_per_m: f64) -> Self {
        let m = 2 * BORDER_PX;
        let map_width = ((extent_w[2] - extent_w[0]) * px_per_m).ceil() as u32 + m;
        let map_height = ((extent_w[3] - extent_w[1]) * px_per_m).ceil() as u32 + m;
        Self {
            extent: extent_w,
            px_per_m,
            map_width,
            map_height,
            width: map_width + PANEL_W_PX,
            height: map_height.max(MIN_HEIGHT_PX),
        }
    }

    /// A view around a path with `margin_m` on every side.
    pub fn around(path: &[[f64; 2]], margin_m: f64, px_per_m: f64) -> Self {
        Self::around_yard(path, None, margin_m, px_per_m)
    }

    /// A view around a path and, if given, the yard `[x0, y0, x1, y1]`, with `margin_m` on
    /// every side.
    pub fn around_yard(
        path: &[[f64; 2]],
        yard_m: Option<[f64; 4]>,
        margin_m: f64,
        px_per_m: f64,
    ) -> Self {
        let mut e = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        let corners = yard_m.map(|y| [[y[0], y[1]], [y[2], y[3]]]);
        for p in path.iter().chain(corners.iter().flatten()) {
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

    /// Scale, px per m.
    pub fn px_per_m(&self) -> f64 {
        self.px_per_m
    }

    /// Pixel (x right, y down, from the picture's top-left corner) of a yard point.
    pub fn world_to_px(&self, p: [f64; 2]) -> [f32; 2] {
        [
            (BORDER_PX as f64 + (p[0] - self.extent[0]) * self.px_per_m) as f32,
            (BORDER_PX as f64 + (self.extent[3] - p[1]) * self.px_per_m) as f32,
        ]
    }

    /// The scale bar: about a fifth of the map's width, rounded to 1, 2 or 5 times a power of
    /// ten, at the map's bottom-left corner.
    pub fn scale_bar(&self) -> ScaleBar {
        let inner_m = (self.map_width - 2 * BORDER_PX) as f64 / self.px_per_m;
        let len_m = super::figure::nice_round(inner_m / 5.0);
        let label = if len_m >= 1.0 {
            format!("{len_m} m")
        } else {
            format!("{} cm", (len_m * 100.0).round())
        };
        ScaleBar {
            start_px: [
                BORDER_PX + SCALE_INSET_PX,
                self.map_height - BORDER_PX - SCALE_INSET_PX,
            ],
            len_m,
            len_px: (len_m * self.px_per_m).round() as u32,
            label,
        }
    }

    /// Top-left corner of the readout's first line, px.
    pub fn readout_origin_px(&self) -> [i32; 2] {
        [self.map_width as i32 + 12, 12]
    }

    /// Draw one frame.
    pub fn draw(&self, s: &ViewState) -> Pixmap {
        let mut pm = Pixmap::new(self.width, self.height).expect("view size is positive");
        pm.fill(rgb(colour::BORDER));
        let inner = tiny_skia::Rect::from_xywh(
            BORDER_PX as f32,
            BORDER_PX as f32,
            (self.map_width - 2 * BORDER_PX) as f32,
            (self.map_height - 2 * BORDER_PX) as f32,
        )
        .expect("inner rect");
        pm.fill_rect(
            inner,
            &paint(colour::BACKGROUND),
            Transform::identity(),
            None,
        );
        let panel = tiny_skia::Rect::from_xywh(
            self.map_width as f32,
            0.0,
            PANEL_W_PX as f32,
            self.height as f32,
        )
        .expect("panel rect");
        pm.fill_rect(panel, &paint(colour::PANEL), Transform::identity(), None);
        if let Some(y) = s.yard_m {
            let ring = [
                [y[0], y[1]],
                [y[2], y[1]],
                [y[2], y[3]],
                [y[0], y[3]],
                [y[0], y[1]],
            ];
            self.polyline(&mut pm, &ring, colour::YARD, 2.0);
        }
        if let Some(p) = &s.proposal {
            self.polyline(&mut pm, p.path, colour::PROPOSAL, 2.0);
        }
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
        let bar = self.scale_bar();
        self.draw_scale_bar(&mut pm, &bar);
        let mut items = vec![TextItem {
            at_px: [bar.start_px[0] as i32, bar.start_px[1] as i32 - 22],
            text: bar.label.clone(),
            colour: colour::SCALE,
            size_px: TEXT_PX - 2.0,
        }];
        items.extend(self.panel_text(s));
        // The face is compiled in and registered (a broken one panics there): a failure here
        // would leave the text out of this frame rather than end a run.
        let _ = text::draw(&mut pm, &items);
        pm
    }

    /// The panel's lines: the readout, then the proposal.
    fn panel_text(&self, s: &ViewState) -> Vec<TextItem> {
        let mut lines = s.readout.map(panel::readout_lines).unwrap_or_default();
        if let Some(p) = &s.proposal {
            if !lines.is_empty() {
                lines.push((LineKind::Heading, String::new()));
            }
            lines.extend(panel::proposal_lines(p));
        }
        let [x, y0] = self.readout_origin_px();
        lines
            .into_iter()
            .enumerate()
            .filter(|(_, (_, t))| !t.is_empty())
            .map(|(k, (kind, text))| TextItem {
                at_px: [x, y0 + LINE_PX * k as i32],
                text,
                colour: match kind {
                    LineKind::Value => colour::TEXT,
                    LineKind::Heading => colour::HEADING_TEXT,
                    LineKind::Proposal => colour::PROPOSAL,
                },
                size_px: TEXT_PX,
            })
            .collect()
    }

    /// A 2 px bar with 6 px ticks at its ends.
    fn draw_scale_bar(&self, pm: &mut Pixmap, b: &ScaleBar) {
        let [x, y] = b.start_px.map(|v| v as f32);
        let rects = [
            (x, y, b.len_px as f32, 2.0),
            (x, y - 6.0, 2.0, 8.0),
            (x + b.len_px as f32 - 2.0, y - 6.0, 2.0, 8.0),
        ];
        let mut p = paint(colour::SCALE);
        p.anti_alias = false;
        for (rx, ry, w, h) in rects {
            if let Some(r) = tiny_skia::Rect::from_xywh(rx, ry, w, h) {
                pm.fill_rect(r, &p, Transform::identity(), None);
            }
        }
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
mod tests;
