//! Line charts: named series against one x axis, with a title, labelled axes (units in the
//! labels), ticks, a grid and a legend.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Rgb;
use super::figure::{FONT, Figure, FigureError, rgb};

/// One named series of `(x, y)` samples; non-finite samples are skipped.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Colour.
    pub color: Rgb,
    /// Samples.
    pub xy: Vec<(f64, f64)>,
    /// Draw a marker at every sample (for short series such as iterations).
    pub markers: bool,
}

/// A line chart.
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// x axis label with unit, e.g. `time (s)`.
    pub x_label: String,
    /// y axis label with unit, e.g. `power (W)`.
    pub y_label: String,
    /// Series, drawn in order.
    pub series: Vec<Series>,
    /// Pixel size.
    pub size_px: (u32, u32),
    /// Start the y axis at zero unless the data go below it.
    pub y_from_zero: bool,
}

impl LineChart {
    /// The data range (x0, x1, y0, y1), padded so a flat series still has an extent.
    pub fn ranges(&self) -> (f64, f64, f64, f64) {
        let pts = || {
            self.series
                .iter()
                .flat_map(|s| s.xy.iter())
                .filter(|(x, y)| x.is_finite() && y.is_finite())
        };
        let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in pts() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            return (0.0, 1.0, 0.0, 1.0);
        }
        if self.y_from_zero {
            y0 = y0.min(0.0);
        }
        if x1 - x0 <= 0.0 {
            (x0, x1) = (x0 - 0.5, x1 + 0.5);
        }
        let pad = ((y1 - y0) * 0.05).max(1e-9 + y1.abs() * 1e-3);
        if !self.y_from_zero || y0 < 0.0 {
            y0 -= pad;
        }
        (x0, x1, y0, y1 + pad)
    }
}

impl Figure for LineChart {
    fn size_px(&self) -> (u32, u32) {
        self.size_px
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let (x0, x1, y0, y1) = self.ranges();
        super::figure::check_axis("x", x0, x1)?;
        super::figure::check_axis("y", y0, y1)?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 20))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .light_line_style(RGBColor(238, 238, 238))
            .draw()?;
        for s in &self.series {
            let c = rgb(s.color);
            let pts: Vec<(f64, f64)> =
                s.xy.iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                .label(&s.name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
            if s.markers {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()?;
        Ok(())
    }
}
