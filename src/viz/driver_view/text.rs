//! Text on the driver's view, in the face the PNG figures use (DejaVu Sans, compiled in and
//! registered with plotters by [`crate::viz::figure`]): plotters' bitmap backend rasterises it
//! (ab_glyph) onto an RGB copy of the pixmap, which is then written back.

use plotters::prelude::*;
use tiny_skia::Pixmap;

use crate::viz::Rgb;
use crate::viz::figure::{FONT, FigureError, register_font};

/// One line of text: its top-left corner (px), colour and size (px).
#[derive(Clone, Debug, PartialEq)]
pub struct TextItem {
    /// Top-left corner, px from the picture's top-left.
    pub at_px: [i32; 2],
    /// The text.
    pub text: String,
    /// Colour.
    pub colour: Rgb,
    /// Font size, px.
    pub size_px: f64,
}

/// Draw `items` onto the opaque pixmap `pm`.
pub fn draw(pm: &mut Pixmap, items: &[TextItem]) -> Result<(), FigureError> {
    if items.is_empty() {
        return Ok(());
    }
    register_font();
    let (w, h) = (pm.width(), pm.height());
    // The pixmap is opaque, so its premultiplied RGBA is plain RGB plus 255.
    let mut rgb: Vec<u8> = pm
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        for t in items {
            let c = t.colour;
            let style = (FONT, t.size_px)
                .into_font()
                .color(&RGBColor(c[0], c[1], c[2]));
            root.draw_text(&t.text, &style, (t.at_px[0], t.at_px[1]))?;
        }
        root.present()?;
    }
    for (d, s) in pm.data_mut().chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        d[..3].copy_from_slice(s);
        d[3] = 255;
    }
    Ok(())
}
