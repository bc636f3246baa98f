//! Saving figures: one drawing, rendered by plotters to a PNG (and optionally an SVG beside
//! it), written atomically. The text face is DejaVu Sans, compiled into the binary, so figures
//! look the same on a bare machine without system fonts.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

/// A figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// Drawing failed inside plotters.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// An axis would span a range that is not finite or is empty: the data holds infinities
    /// or NaN, or values too far apart to draw (plotters would loop or panic on it).
    #[error(
        "{axis} axis: cannot draw the range {lo} .. {hi} (expected finite numbers, the second larger)"
    )]
    Range {
        /// Which axis.
        axis: &'static str,
        /// Its low end.
        lo: f64,
        /// Its high end.
        hi: f64,
    },
    /// Encoding or writing the file failed.
    #[error("{path}: cannot write: {msg}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for FigureError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        Self::Draw(e.to_string())
    }
}

/// `lo..hi` as an axis plotters can draw: both finite, `hi > lo`, the span finite and not
/// lost in `lo`'s precision.
pub fn check_axis(axis: &'static str, lo: f64, hi: f64) -> Result<(), FigureError> {
    let span = hi - lo;
    let ok = lo.is_finite()
        && hi.is_finite()
        && span.is_finite()
        && span > 1e-9 * lo.abs().max(hi.abs())
        && span > 0.0;
    if ok {
        Ok(())
    } else {
        Err(FigureError::Range { axis, lo, hi })
    }
}

/// Something drawable onto any plotters backend at a fixed pixel size.
pub trait Figure {
    /// Pixel size (width, height).
    fn size_px(&self) -> (u32, u32);
    /// Draw onto `root`, which is already filled white.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>;
}

/// The face every figure uses.
pub const FONT: &str = "sans-serif";

static FONT_ONCE: Once = Once::new();

/// Register [`FONT`] with plotters (once; every drawing that writes text calls this first).
pub fn register_font() {
    FONT_ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        // The font is compiled in and known good; a failure here is a broken build.
        if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_err() {
            panic!("the compiled-in DejaVu Sans does not parse");
        }
    });
}

/// Render `fig` to `png` and, when `svg`, to the same name with `.svg`; both atomically.
/// Returns the files written.
pub fn save(fig: &impl Figure, png: &Path, svg: bool) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let (w, h) = fig.size_px();
    let mut rgb = vec![255u8; (w as usize) * (h as usize) * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        fig.draw(&root)?;
        root.present()?;
    }
    let bytes = encode_png(w, h, &rgb).map_err(|msg| FigureError::Write {
        path: png.to_path_buf(),
        msg,
    })?;
    write(png, bytes.as_slice())?;
    let mut written = vec![png.to_path_buf()];
    if svg {
        let path = png.with_extension("svg");
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
            root.fill(&WHITE)?;
            fig.draw(&root)?;
            root.present()?;
        }
        write(&path, text.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), FigureError> {
    crate::io::write_atomic(path, bytes).map_err(|e| FigureError::Write {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })
}

fn encode_png(w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(rgb).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

/// A "nice" round number near `x` (1, 2 or 5 times a power of ten), for scale bars.
pub fn nice_round(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    let f = x / p;
    let m = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    m * p
}

/// `[r, g, b]` as a plotters colour.
pub fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_round_picks_1_2_5_steps() {
        assert_eq!(nice_round(0.9), 1.0);
        assert_eq!(nice_round(1.4), 1.0);
        assert_eq!(nice_round(2.9), 2.0);
        assert_eq!(nice_round(4.0), 5.0);
        assert_eq!(nice_round(8.0), 10.0);
        assert!((nice_round(0.031) - 0.02).abs() < 1e-12);
        assert_eq!(nice_round(430.0), 500.0);
        assert_eq!(nice_round(f64::NAN), 1.0);
    }

    #[test]
    fn axes_must_be_finite_and_non_empty() {
        assert!(check_axis("x", 0.0, 1.0).is_ok());
        assert!(check_axis("x", 5e5, 5e5 + 20.0).is_ok());
        for (lo, hi) in [
            (0.0, f64::INFINITY),
            (f64::NAN, 1.0),
            (1.0, 1.0),
            (2.0, 1.0),
            (-1e308, 1e308),
            (1e20, 1e20 + 1.0),
        ] {
            let e = check_axis("y", lo, hi).unwrap_err().to_string();
            assert!(e.starts_with("y axis: cannot draw"), "{e}");
        }
    }
}
