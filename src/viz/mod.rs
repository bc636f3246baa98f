//! Pictures: rasters (heights, goodness, triage), paths and simple plots, drawn with
//! tiny-skia and written as PNG.

use std::path::Path;

use tiny_skia::{Color, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::terrain::Grid;
use crate::terrain::maps::Triage;

pub mod driver_view;
pub mod plot;

/// RGB colour.
pub type Rgb = [u8; 3];

/// A picture of a world-frame rectangle, north up.
pub struct Canvas {
    /// The pixels.
    pub pixmap: Pixmap,
    extent: [f32; 4],
    px_per_m: f32,
    x_off: f32,
}

impl Canvas {
    /// A canvas over `extent_w = [x0, y0, x1, y1]` at most `max_px` wide or tall, with `panels`
    /// side-by-side copies (each its own extent, see [`Self::panel`]).
    pub fn new(extent_w: [f32; 4], max_px: u32, panels: u32) -> Self {
        let (w, h) = (extent_w[2] - extent_w[0], extent_w[3] - extent_w[1]);
        let px_per_m = max_px as f32 / w.max(h);
        let pw = (w * px_per_m).ceil().max(1.0) as u32;
        let ph = (h * px_per_m).ceil().max(1.0) as u32;
        let mut pixmap = Pixmap::new(pw * panels, ph).expect("non-zero canvas");
        pixmap.fill(Color::from_rgba8(20, 20, 20, 255));
        Self {
            pixmap,
            extent: extent_w,
            px_per_m,
            x_off: 0.0,
        }
    }

    /// Draw into panel `k` from now on.
    pub fn panel(&mut self, k: u32) {
        let w = ((self.extent[2] - self.extent[0]) * self.px_per_m).ceil();
        self.x_off = k as f32 * w;
    }

    /// World to pixel.
    pub fn px(&self, p: [f32; 2]) -> (f32, f32) {
        (
            self.x_off + (p[0] - self.extent[0]) * self.px_per_m,
            (self.extent[3] - p[1]) * self.px_per_m,
        )
    }

    /// Paint every pixel of the current panel from the grid cell under it.
    pub fn raster<T>(&mut self, g: &Grid<T>, color: impl Fn(&T) -> Option<Rgb>) {
        let pw = ((self.extent[2] - self.extent[0]) * self.px_per_m).ceil() as u32;
        let ph = self.pixmap.height();
        let stride = self.pixmap.width();
        let x_off = self.x_off as u32;
        let data = self.pixmap.data_mut();
        for py in 0..ph {
            for px in 0..pw {
                let x = self.extent[0] + (px as f32 + 0.5) / self.px_per_m;
                let y = self.extent[3] - (py as f32 + 0.5) / self.px_per_m;
                let Some((i, j)) = g.cell_of([x, y]) else {
                    continue;
                };
                if let Some(c) = color(g.at(i, j)) {
                    let k = 4 * (py * stride + px + x_off) as usize;
                    data[k..k + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
                }
            }
        }
    }

    /// A polyline in world coordinates.
    pub fn polyline(&mut self, pts: &[[f32; 2]], c: Rgb, width_px: f32, alpha: u8) {
        if pts.len() < 2 {
            return;
        }
        let mut pb = PathBuilder::new();
        let (x, y) = self.px(pts[0]);
        pb.move_to(x, y);
        for &p in &pts[1..] {
            let (x, y) = self.px(p);
            pb.line_to(x, y);
        }
        let Some(path) = pb.finish() else { return };
        let mut paint = Paint::default();
        paint.set_color_rgba8(c[0], c[1], c[2], alpha);
        paint.anti_alias = true;
        let stroke = Stroke {
            width: width_px,
            ..Stroke::default()
        };
        self.pixmap
            .stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }

    /// A filled disc of `r_px` pixels at world point `p`.
    pub fn dot(&mut self, p: [f32; 2], r_px: f32, c: Rgb) {
        let (x, y) = self.px(p);
        if let Some(path) = PathBuilder::from_circle(x, y, r_px) {
            let mut paint = Paint::default();
            paint.set_color_rgba8(c[0], c[1], c[2], 255);
            paint.anti_alias = true;
            self.pixmap.fill_path(
                &path,
                &paint,
                tiny_skia::FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// Write PNG.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        self.pixmap
            .save_png(path)
            .map_err(|e| format!("{}: cannot write PNG: {e}", path.display()))
    }
}

/// A perceptual-ish ramp (dark blue -> teal -> yellow) for `t` in [0, 1].
pub fn ramp(t: f32) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    let stops: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let x = t * 4.0;
    let k = (x as usize).min(3);
    let f = x - k as f32;
    let c = |a: f32, b: f32| (a + (b - a) * f) as u8;
    [
        c(stops[k][0], stops[k + 1][0]),
        c(stops[k][1], stops[k + 1][1]),
        c(stops[k][2], stops[k + 1][2]),
    ]
}

/// Green -> yellow -> red for a cost share `t` in [0, 1] (0 is best).
pub fn cost_color(t: f32) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    if t < 0.5 {
        [(510.0 * t) as u8, 200, 40]
    } else {
        [255, (200.0 * (2.0 - 2.0 * t)) as u8, 40]
    }
}

/// Colour of a triage class.
pub fn triage_color(t: &Triage) -> Option<Rgb> {
    Some(match t {
        Triage::NotTraversable => [170, 40, 40],
        Triage::Unknown => [200, 170, 60],
        Triage::Traversable => [60, 150, 70],
    })
}

/// Shaded heights: ramp by height, darkened by a simple hillshade; nodata black.
pub fn height_picture(c: &mut Canvas, h: &Grid<f32>) {
    let (lo, hi) = h.finite_range().unwrap_or((0.0, 1.0));
    let span = (hi - lo).max(1e-6);
    let mut shade = Grid::like(h, [0u8; 3]);
    for j in 0..h.ny {
        for i in 0..h.nx {
            let z = *h.at(i, j);
            if !z.is_finite() {
                *shade.at_mut(i, j) = [0, 0, 0];
                continue;
            }
            let zx = *h.at((i + 1).min(h.nx - 1), j) - *h.at(i.saturating_sub(1), j);
            let zy = *h.at(i, (j + 1).min(h.ny - 1)) - *h.at(i, j.saturating_sub(1));
            let (nx, ny) = (-zx / (2.0 * h.cell_m), -zy / (2.0 * h.cell_m));
            let lit =
                ((nx * -0.5 + ny * 0.5 + 1.0) / (nx * nx + ny * ny + 1.0).sqrt()).clamp(0.35, 1.2);
            let base = ramp(0.15 + 0.7 * (z - lo) / span);
            *shade.at_mut(i, j) = base.map(|v| ((v as f32 * lit).min(255.0)) as u8);
        }
    }
    c.raster(&shade, |v| Some(*v));
}

/// Write 8-bit RGB rows (`width` x `height` x 3 bytes) as a PNG file.
pub fn write_rgb_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), String> {
    let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc
        .write_header()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    w.write_image_data(rgb)
        .map_err(|e| format!("{}: {e}", path.display()))
}
