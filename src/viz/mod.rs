//! Pictures. Figures (maps with colour bars, line charts) are drawn with plotters and saved
//! as PNG and optionally SVG ([`figure`]); the live driver view is drawn with tiny-skia
//! ([`driver_view`]). This module holds the colour ramps they share.

use std::path::Path;

use crate::terrain::Grid;
use crate::terrain::maps::Triage;

pub mod chart;
pub mod driver_view;
pub mod figure;
pub mod figures;
pub mod map_figure;

/// RGB colour.
pub type Rgb = [u8; 3];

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

/// The height colour ramp (the middle of [`ramp`], so shading stays readable).
pub fn height_ramp(t: f32) -> Rgb {
    ramp(0.15 + 0.7 * t.clamp(0.0, 1.0))
}

/// Shaded heights: [`height_ramp`] by height, darkened by a simple hillshade (light from the
/// north-west), computed cell by cell where a figure samples them (a map of 8000^2 cells is
/// drawn without shading all of them); nodata cells are `None`.
pub struct ShadedHeights<'a> {
    h: &'a Grid<f32>,
    /// The finite height range (m).
    pub range: (f32, f32),
}

impl<'a> ShadedHeights<'a> {
    /// Shading of `h`.
    pub fn new(h: &'a Grid<f32>) -> Self {
        Self {
            h,
            range: h.finite_range().unwrap_or((0.0, 1.0)),
        }
    }

    /// The colour at world point `p` (m).
    pub fn at(&self, p: [f32; 2]) -> Option<Rgb> {
        let h = self.h;
        let (i, j) = h.cell_of(p)?;
        let z = *h.at(i, j);
        if !z.is_finite() {
            return None;
        }
        let (lo, hi) = self.range;
        let zx = *h.at((i + 1).min(h.nx - 1), j) - *h.at(i.saturating_sub(1), j);
        let zy = *h.at(i, (j + 1).min(h.ny - 1)) - *h.at(i, j.saturating_sub(1));
        let (nx, ny) = (-zx / (2.0 * h.cell_m), -zy / (2.0 * h.cell_m));
        let lit =
            ((nx * -0.5 + ny * 0.5 + 1.0) / (nx * nx + ny * ny + 1.0).sqrt()).clamp(0.35, 1.2);
        let lit = if lit.is_finite() { lit } else { 1.0 };
        let base = height_ramp((z - lo) / (hi - lo).max(1e-6));
        Some(base.map(|v| ((v as f32 * lit).min(255.0)) as u8))
    }
}

/// `a` over `b` with opacity `alpha` in [0, 1].
pub fn blend(a: Rgb, b: Rgb, alpha: f32) -> Rgb {
    let m = |x: u8, y: u8| (x as f32 * alpha + y as f32 * (1.0 - alpha)).round() as u8;
    [m(a[0], b[0]), m(a[1], b[1]), m(a[2], b[2])]
}

/// The grid value under world point `p` (m), if inside.
pub fn sample<T: Copy>(g: &Grid<T>, p: [f32; 2]) -> Option<T> {
    g.cell_of(p).map(|(i, j)| *g.at(i, j))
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
