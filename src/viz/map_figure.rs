//! Map figures: world-frame panels (x east, y north, metres) with a raster, colour bars,
//! class legends, polylines, markers and a scale bar, side by side under one title.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Rgb;
use super::figure::{FONT, Figure, FigureError, nice_round, rgb};

/// A colour bar beside a panel: `color(t)` for `t` in [0, 1] spans `range`.
pub struct ColourBar {
    /// Quantity and unit, e.g. `height (m)`.
    pub label: String,
    /// Values at the bottom and top of the bar.
    pub range: (f64, f64),
    /// The ramp.
    pub color: fn(f32) -> Rgb,
}

/// A polyline in world metres.
pub struct Line {
    /// Vertices, world frame (m).
    pub pts: Vec<[f64; 2]>,
    /// Colour.
    pub color: Rgb,
    /// Opacity in [0, 1].
    pub alpha: f64,
    /// Stroke width (px).
    pub width_px: u32,
    /// Legend text; lines sharing a style give it once.
    pub label: Option<String>,
}

/// Marker shapes.
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    /// Filled disc.
    Disc,
    /// Filled triangle.
    Triangle,
    /// Cross.
    Cross,
}

/// A labelled point.
pub struct Marker {
    /// Position, world frame (m).
    pub at: [f64; 2],
    /// Colour.
    pub color: Rgb,
    /// Shape.
    pub shape: Shape,
    /// Legend text.
    pub label: String,
}

/// The pixel colour of a world point (m), `None` where there is nothing (drawn grey).
pub type PixelFn<'a> = Box<dyn Fn([f32; 2]) -> Option<Rgb> + 'a>;

/// One map panel.
pub struct MapPanel<'a> {
    /// Panel title.
    pub title: String,
    /// World extent `[x0, y0, x1, y1]` (m).
    pub extent_w: [f64; 4],
    /// Raster colour of a world point.
    pub pixel: Option<PixelFn<'a>>,
    /// Colour bars to the right of the panel.
    pub bars: Vec<ColourBar>,
    /// Class legend entries (filled squares), e.g. triage classes.
    pub classes: Vec<(String, Rgb)>,
    /// Polylines, drawn in order.
    pub lines: Vec<Line>,
    /// Markers, drawn over the lines.
    pub markers: Vec<Marker>,
}

impl<'a> MapPanel<'a> {
    /// An empty panel over `extent_w`.
    pub fn new(title: impl Into<String>, extent_w: [f64; 4]) -> Self {
        Self {
            title: title.into(),
            extent_w,
            pixel: None,
            bars: Vec::new(),
            classes: Vec::new(),
            lines: Vec::new(),
            markers: Vec::new(),
        }
    }
}

/// Panels side by side under one title.
pub struct MapFigure<'a> {
    /// Figure title.
    pub title: String,
    /// The panels.
    pub panels: Vec<MapPanel<'a>>,
    /// Longer side of each panel's plot area (px).
    pub plot_px: u32,
}

const BAR_COLUMN_PX: u32 = 96;
const Y_LABELS_PX: u32 = 62;
const X_LABELS_PX: u32 = 44;
const CAPTION_PT: u32 = 17;
const TITLE_PX: u32 = 34;
const MARGIN_PX: u32 = 10;

impl MapFigure<'_> {
    fn plot_dims(&self) -> (u32, u32) {
        let e = self
            .panels
            .first()
            .map_or([0.0, 0.0, 1.0, 1.0], |p| p.extent_w);
        let (w, h) = ((e[2] - e[0]).max(1e-9), (e[3] - e[1]).max(1e-9));
        let s = self.plot_px as f64 / w.max(h);
        (
            ((w * s).round() as u32).max(80),
            ((h * s).round() as u32).max(80),
        )
    }

    fn panel_width(&self) -> u32 {
        let bars = self.panels.iter().map(|p| p.bars.len()).max().unwrap_or(0) as u32;
        self.plot_dims().0 + Y_LABELS_PX + 2 * MARGIN_PX + bars * BAR_COLUMN_PX
    }
}

impl Figure for MapFigure<'_> {
    fn size_px(&self) -> (u32, u32) {
        let (_, ph) = self.plot_dims();
        let w = self.panel_width() * self.panels.len().max(1) as u32;
        let h = TITLE_PX + ph + X_LABELS_PX + CAPTION_PT + 16 + 2 * MARGIN_PX;
        (w, h)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let area = root.titled(&self.title, (FONT, 20))?;
        let cols = area.split_evenly((1, self.panels.len().max(1)));
        // Every panel keeps room for the most bars, so all plot areas keep the map's aspect.
        let most_bars = self.panels.iter().map(|p| p.bars.len()).max().unwrap_or(0) as u32;
        for (p, col) in self.panels.iter().zip(cols.iter()) {
            let map_w = col.dim_in_pixel().0 - most_bars * BAR_COLUMN_PX;
            let (map_area, bar_area) = col.split_horizontally(map_w);
            draw_panel(p, &map_area)?;
            let bar_cols = bar_area.split_evenly((1, p.bars.len().max(1)));
            for (b, a) in p.bars.iter().zip(bar_cols.iter()) {
                draw_bar(b, a)?;
            }
        }
        Ok(())
    }
}

/// A map this wide or tall (m), or a frame this far from the origin, is drawn with its axes
/// in km (a DEM's tens of kilometres read as `40`, not `40000.0`).
pub const KM_AXES_FROM_M: f64 = 5000.0;

fn draw_panel<DB: DrawingBackend>(
    p: &MapPanel,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), FigureError> {
    let [x0, y0, x1, y1] = p.extent_w;
    super::figure::check_axis("x", x0, x1)?;
    super::figure::check_axis("y", y0, y1)?;
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, CAPTION_PT))
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABELS_PX)
        .y_label_area_size(Y_LABELS_PX)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let km = [x1 - x0, y1 - y0, x1.abs(), y1.abs()]
        .into_iter()
        .fold(0.0, f64::max)
        >= KM_AXES_FROM_M;
    let in_km = |v: &f64| {
        let t = format!("{:.3}", v / 1000.0);
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    };
    let mut mesh = chart.configure_mesh();
    mesh.disable_mesh()
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14));
    if km {
        mesh.x_desc("x east (km)")
            .y_desc("y north (km)")
            .x_label_formatter(&in_km)
            .y_label_formatter(&in_km);
    } else {
        mesh.x_desc("x east (m)").y_desc("y north (m)");
    }
    mesh.draw()?;
    let (pw, ph) = chart.plotting_area().dim_in_pixel();
    if let Some(pixel) = &p.pixel {
        let mut buf = Vec::with_capacity((pw * ph * 3) as usize);
        for py in 0..ph {
            let y = y1 - (py as f64 + 0.5) / ph as f64 * (y1 - y0);
            for px in 0..pw {
                let x = x0 + (px as f64 + 0.5) / pw as f64 * (x1 - x0);
                buf.extend_from_slice(&pixel([x as f32, y as f32]).unwrap_or([200, 200, 200]));
            }
        }
        if let Some(img) = BitMapElement::with_owned_buffer((x0, y1), (pw, ph), buf) {
            chart.draw_series(std::iter::once(img))?;
        }
    }
    let mut labelled = false;
    for l in &p.lines {
        let c = rgb(l.color).mix(l.alpha);
        let style = c.stroke_width(l.width_px);
        let pts = l.pts.iter().map(|q| (q[0], q[1]));
        let anno = chart.draw_series(LineSeries::new(pts, style))?;
        if let Some(label) = &l.label {
            labelled = true;
            let legend = rgb(l.color).stroke_width(l.width_px.max(2));
            anno.label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], legend));
        }
    }
    for m in &p.markers {
        labelled = true;
        let c = rgb(m.color);
        let at = (m.at[0], m.at[1]);
        match m.shape {
            Shape::Disc => {
                chart
                    .draw_series(std::iter::once(Circle::new(at, 6, c.filled())))?
                    .label(&m.label)
                    .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.filled()));
            }
            Shape::Triangle => {
                chart
                    .draw_series(std::iter::once(TriangleMarker::new(at, 8, c.filled())))?
                    .label(&m.label)
                    .legend(move |(x, y)| TriangleMarker::new((x + 9, y), 6, c.filled()));
            }
            Shape::Cross => {
                chart
                    .draw_series(std::iter::once(Cross::new(at, 6, c.stroke_width(3))))?
                    .label(&m.label)
                    .legend(move |(x, y)| Cross::new((x + 9, y), 5, c.stroke_width(3)));
            }
        }
    }
    for (name, color) in &p.classes {
        labelled = true;
        let c = rgb(*color);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x + 3, y - 6), (x + 15, y + 6)], c.filled()));
    }
    let corner = legend_corner(p);
    draw_scale_bar(&mut chart, p.extent_w, corner != Corner::LowerLeft)?;
    if labelled {
        let position = match corner {
            Corner::UpperRight => SeriesLabelPosition::UpperRight,
            Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
            Corner::LowerRight => SeriesLabelPosition::LowerRight,
            Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
        };
        chart
            .configure_series_labels()
            .position(position)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;
    }
    Ok(())
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Corner {
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
}

/// The corner for the legend: the one farthest from every marker (start and goal stay
/// visible), upper right on ties.
fn legend_corner(p: &MapPanel) -> Corner {
    let [x0, y0, x1, y1] = p.extent_w;
    let corners = [
        (Corner::UpperRight, [x1, y1]),
        (Corner::UpperLeft, [x0, y1]),
        (Corner::LowerRight, [x1, y0]),
        (Corner::LowerLeft, [x0, y0]),
    ];
    let clearance = |c: [f64; 2]| {
        p.markers
            .iter()
            .map(|m| (m.at[0] - c[0]).hypot(m.at[1] - c[1]))
            .fold(f64::INFINITY, f64::min)
    };
    let mut best = corners[0];
    for c in &corners[1..] {
        if clearance(c.1) > clearance(best.1) * 1.05 {
            best = *c;
        }
    }
    best.0
}

/// A black-on-white bar of a round length in a lower corner (left, or right when the
/// legend is there), labelled in metres.
fn draw_scale_bar<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    e: [f64; 4],
    left: bool,
) -> Result<(), FigureError> {
    let (w, h) = (e[2] - e[0], e[3] - e[1]);
    let len = nice_round(w / 5.0);
    let x = if left {
        e[0] + 0.05 * w
    } else {
        e[2] - 0.05 * w - len
    };
    let y = e[1] + 0.04 * h;
    let label = if len >= 1000.0 {
        format!("{} km", len / 1000.0)
    } else {
        format!("{len} m")
    };
    chart.draw_series(std::iter::once(Rectangle::new(
        [
            (x - 0.015 * w, y - 0.02 * h),
            (x + len + 0.015 * w, y + 0.06 * h),
        ],
        WHITE.mix(0.8).filled(),
    )))?;
    chart.draw_series(std::iter::once(PathElement::new(
        [(x, y), (x + len, y)],
        BLACK.stroke_width(4),
    )))?;
    chart.draw_series(std::iter::once(Text::new(
        label,
        (x, y + 0.052 * h),
        (FONT, 13),
    )))?;
    Ok(())
}

fn draw_bar<DB: DrawingBackend>(
    b: &ColourBar,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), FigureError> {
    let (lo, mut hi) = b.range;
    if lo.is_finite() && !(hi > lo) {
        hi = lo + 1.0;
    }
    super::figure::check_axis("colour bar", lo, hi)?;
    let mut chart = ChartBuilder::on(area)
        .caption(" ", (FONT, CAPTION_PT))
        .margin(MARGIN_PX)
        .margin_right(18)
        .x_label_area_size(X_LABELS_PX)
        .set_label_area_size(LabelAreaPosition::Left, 50)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(&b.label)
        .y_labels(8)
        .set_all_tick_mark_size(4)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
        .draw()?;
    const STEPS: usize = 96;
    let f = b.color;
    chart.draw_series((0..STEPS).map(|k| {
        let (a, z) = (k as f64 / STEPS as f64, (k + 1) as f64 / STEPS as f64);
        let c = rgb(f(((a + z) / 2.0) as f32));
        Rectangle::new(
            [(0.0, lo + a * (hi - lo)), (1.0, lo + z * (hi - lo))],
            c.filled(),
        )
    }))?;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(0.0, lo), (1.0, hi)],
        BLACK.stroke_width(1),
    )))?;
    Ok(())
}
