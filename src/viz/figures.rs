//! The product's figures, composed from [`MapFigure`] and [`LineChart`]: the plan map, the
//! terrain maps, the chosen path's power (thesis Fig. 5b), the refinement's best cost, the
//! network's error curve (thesis Fig. 13) and the yard report's tracks.

use super::chart::{LineChart, Series};
use super::map_figure::{ColourBar, KM_AXES_FROM_M, Line, MapFigure, MapPanel, Marker, Shape};
use super::{Rgb, ShadedHeights, blend, cost_color, height_ramp, ramp, sample, triage_color};
use crate::terrain::Grid;
use crate::terrain::maps::{Maps, Triage};

const NOT_TRAVERSABLE: Rgb = [150, 30, 30];
const DSTAR: Rgb = [255, 255, 255];
const CHOSEN: Rgb = [20, 120, 255];
const START: Rgb = [20, 200, 20];
const GOAL: Rgb = [220, 30, 220];
const FAILED: Rgb = [25, 25, 25];

fn f64_pts(pts: &[[f32; 2]]) -> Vec<[f64; 2]> {
    pts.iter().map(|p| [p[0] as f64, p[1] as f64]).collect()
}

fn extent_f64(e: [f32; 4]) -> [f64; 4] {
    e.map(|v| v as f64)
}

/// A panel of shaded heights with the not-traversable cells tinted, and a height colour bar.
fn terrain_panel<'a>(
    title: &str,
    heights: &'a Grid<f32>,
    triage: &'a Grid<Triage>,
) -> MapPanel<'a> {
    let shade = ShadedHeights::new(heights);
    let (lo, hi) = shade.range;
    let mut p = MapPanel::new(title, extent_f64(heights.extent_w()));
    p.pixel = Some(Box::new(move |w| {
        let base = shade.at(w)?;
        Some(match sample(triage, w) {
            Some(Triage::NotTraversable) => blend(NOT_TRAVERSABLE, base, 0.55),
            _ => base,
        })
    }));
    p.bars.push(ColourBar {
        label: "height (m)".into(),
        range: (lo as f64, hi as f64),
        color: height_ramp,
    });
    p.classes.push((
        "not traversable".into(),
        blend(NOT_TRAVERSABLE, [150, 150, 150], 0.55),
    ));
    p
}

fn start_goal(p: &mut MapPanel, start: [f32; 2], goal: [f32; 2]) {
    p.markers.push(Marker {
        at: [start[0] as f64, start[1] as f64],
        color: START,
        shape: Shape::Disc,
        label: "start".into(),
    });
    p.markers.push(Marker {
        at: [goal[0] as f64, goal[1] as f64],
        color: GOAL,
        shape: Shape::Triangle,
        label: "goal".into(),
    });
}

/// One candidate of a plan figure: its points and its cost, `None` when it failed.
pub struct CandidateLine<'a> {
    /// Path points, world frame (m).
    pub pts: &'a [[f32; 2]],
    /// HFTA cost (lower is better), `None` for a candidate that failed in every sample.
    pub cost: Option<f32>,
}

/// What a plan figure shows over the terrain.
pub struct PlanLayers<'a> {
    /// The D* Lite path.
    pub dstar: &'a [[f32; 2]],
    /// Candidates, drawn worst first.
    pub candidates: Vec<CandidateLine<'a>>,
    /// The chosen path, if ranked.
    pub chosen: Option<&'a [[f32; 2]]>,
    /// Start and goal (m).
    pub start: [f32; 2],
    /// Goal (m).
    pub goal: [f32; 2],
}

/// The frame of a plan on a map of kilometres ([`KM_AXES_FROM_M`] or more across) where
/// its paths cover under a quarter of the map: their bounding box, a fifth wider on every
/// side, grown to the map's aspect and kept on the map. `None` on a yard, or where the plan
/// spans the map: the whole map is drawn.
fn plan_frame(map: [f64; 4], layers: &PlanLayers) -> Option<[f64; 4]> {
    let [x0, y0, x1, y1] = map;
    let (w, h) = (x1 - x0, y1 - y0);
    if w.max(h) < KM_AXES_FROM_M {
        return None;
    }
    let pts = layers
        .candidates
        .iter()
        .flat_map(|c| c.pts.iter())
        .chain(layers.dstar)
        .chain([&layers.start, &layers.goal]);
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for p in pts {
        let (x, y) = (p[0] as f64, p[1] as f64);
        b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
    }
    // At least a fiftieth of the map, so a plan of one point still has a frame.
    let pad = (0.2 * (b[2] - b[0]).max(b[3] - b[1])).max(0.02 * w.max(h));
    let (mut fw, mut fh) = (b[2] - b[0] + 2.0 * pad, b[3] - b[1] + 2.0 * pad);
    if !(fw * fh < 0.25 * w * h) {
        return None;
    }
    // The map's aspect, so the figure keeps its shape; a frame that then outgrows the map
    // (a long thin plan along one side) is the map.
    if fw / fh < w / h {
        fw = fh * w / h;
    } else {
        fh = fw * h / w;
    }
    if !(fw < w && fh < h) {
        return None;
    }
    let (cx, cy) = (0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]));
    let fx0 = (cx - 0.5 * fw).clamp(x0, x1 - fw);
    let fy0 = (cy - 0.5 * fh).clamp(y0, y1 - fh);
    Some([fx0, fy0, fx0 + fw, fy0 + fh])
}

/// plan.png: shaded terrain with a height bar, the not-traversable overlay, candidates
/// coloured by cost with a cost bar, failed ones dark, D* and the chosen path, start and goal.
pub fn plan_map<'a>(
    title: &str,
    heights: &'a Grid<f32>,
    triage: &'a Grid<Triage>,
    layers: &PlanLayers,
) -> MapFigure<'a> {
    let mut p = terrain_panel("terrain, candidates and chosen path", heights, triage);
    let costs = layers.candidates.iter().filter_map(|c| c.cost);
    let (lo, hi) = costs.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), c| {
        (a.min(c), b.max(c))
    });
    let ranked = lo.is_finite();
    let span = if ranked { (hi - lo).max(1e-6) } else { 1.0 };
    // The legend's candidate entry goes with the best one (drawn last), in its colour.
    let best_drawn = layers.candidates.iter().rposition(|c| c.cost.is_some());
    let mut first_failed = true;
    for (k, c) in layers.candidates.iter().enumerate() {
        let (color, alpha, label) = match c.cost {
            Some(v) => {
                let l = (Some(k) == best_drawn).then(|| "candidate (colour: cost)".to_string());
                (cost_color((v - lo) / span), 0.8, l)
            }
            None => {
                let l = first_failed.then(|| "failed candidate".to_string());
                first_failed = false;
                (FAILED, 0.7, l)
            }
        };
        p.lines.push(Line {
            pts: f64_pts(c.pts),
            color,
            alpha,
            width_px: 1,
            label,
        });
    }
    p.lines.push(Line {
        pts: f64_pts(layers.dstar),
        color: DSTAR,
        alpha: 1.0,
        width_px: 2,
        label: Some("D* Lite path".into()),
    });
    if let Some(ch) = layers.chosen {
        p.lines.push(Line {
            pts: f64_pts(ch),
            color: [0, 0, 0],
            alpha: 1.0,
            width_px: 5,
            label: None,
        });
        p.lines.push(Line {
            pts: f64_pts(ch),
            color: CHOSEN,
            alpha: 1.0,
            width_px: 3,
            label: Some("chosen path".into()),
        });
    }
    start_goal(&mut p, layers.start, layers.goal);
    if let Some(e) = plan_frame(p.extent_w, layers) {
        p.extent_w = e;
        p.title = "candidates and chosen path (framed on the plan)".into();
    }
    if ranked {
        p.bars.push(ColourBar {
            label: "HFTA cost (-)".into(),
            range: (lo as f64, hi as f64),
            color: cost_color,
        });
    }
    MapFigure {
        title: title.into(),
        panels: vec![p],
        plot_px: 720,
    }
}

/// map.png: heights, goodness and triage side by side, each with its bar or legend.
pub fn terrain_maps<'a>(title: &str, heights: &'a Grid<f32>, maps: &'a Maps) -> MapFigure<'a> {
    let e = extent_f64(heights.extent_w());
    let shade = ShadedHeights::new(heights);
    let (lo, hi) = shade.range;
    let mut h = MapPanel::new("heights (hillshaded)", e);
    h.pixel = Some(Box::new(move |w| shade.at(w)));
    h.bars.push(ColourBar {
        label: "height (m)".into(),
        range: (lo as f64, hi as f64),
        color: height_ramp,
    });
    let mut g = MapPanel::new("goodness", e);
    let good = &maps.goodness;
    g.pixel = Some(Box::new(move |w| {
        sample(good, w).filter(|v| v.is_finite()).map(ramp)
    }));
    g.bars.push(ColourBar {
        label: "goodness (-)".into(),
        range: (0.0, 1.0),
        color: ramp,
    });
    let mut t = MapPanel::new(
        format!(
            "triage (goodness thresholds {:.2} / {:.2})",
            maps.thresholds.0, maps.thresholds.1
        ),
        e,
    );
    let tri = &maps.triage;
    t.pixel = Some(Box::new(move |w| {
        sample(tri, w).and_then(|c| triage_color(&c))
    }));
    for (name, class) in [
        ("traversable", Triage::Traversable),
        ("unknown", Triage::Unknown),
        ("not traversable", Triage::NotTraversable),
    ] {
        t.classes
            .push((name.into(), triage_color(&class).unwrap_or([0, 0, 0])));
    }
    MapFigure {
        title: title.into(),
        panels: vec![h, g, t],
        plot_px: 520,
    }
}

/// hfta path's picture: terrain, D* path, candidates (not yet ranked), start and goal.
pub fn path_map<'a>(
    title: &str,
    heights: &'a Grid<f32>,
    triage: &'a Grid<Triage>,
    dstar: &[[f32; 2]],
    candidates: &[Vec<[f32; 2]>],
    start: [f32; 2],
    goal: [f32; 2],
) -> MapFigure<'a> {
    let mut p = terrain_panel("terrain, D* path and candidates", heights, triage);
    for (k, c) in candidates.iter().enumerate() {
        let label = (k == 0).then(|| "smoothed candidate".to_string());
        p.lines.push(Line {
            pts: f64_pts(c),
            color: [120, 200, 255],
            alpha: 0.6,
            width_px: 1,
            label,
        });
    }
    p.lines.push(Line {
        pts: f64_pts(dstar),
        color: DSTAR,
        alpha: 1.0,
        width_px: 2,
        label: Some("D* Lite path".into()),
    });
    start_goal(&mut p, start, goal);
    MapFigure {
        title: title.into(),
        panels: vec![p],
        plot_px: 720,
    }
}

/// plan-power.png: total wheel power against time with the energy in the title (Fig. 5b).
pub fn power_chart(name: &str, t_s: &[f32], power_w: &[f32], energy_j: f32) -> LineChart {
    LineChart {
        title: format!("wheel power of the chosen path {name}: energy {energy_j:.1} J"),
        x_label: "time (s)".into(),
        y_label: "total wheel power (W)".into(),
        series: vec![Series {
            name: "power, nominal soil".into(),
            color: [200, 30, 30],
            xy: t_s
                .iter()
                .zip(power_w)
                .map(|(&t, &p)| (t as f64, p as f64))
                .collect(),
            markers: false,
        }],
        size_px: (900, 380),
        y_from_zero: true,
    }
}

/// Two named curves over one integer abscissa, in the style of the product's line charts.
struct TwoCurves<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    x: &'a [usize],
    curves: [(&'a str, [u8; 3], &'a [f32]); 2],
    markers: bool,
    width_px: u32,
    y_from_zero: bool,
}

impl TwoCurves<'_> {
    fn chart(self) -> LineChart {
        let series = self
            .curves
            .iter()
            .map(|&(name, color, v)| Series {
                name: name.into(),
                color,
                xy: self
                    .x
                    .iter()
                    .zip(v)
                    .map(|(&x, &y)| (x as f64, y as f64))
                    .collect(),
                markers: self.markers,
            })
            .collect();
        LineChart {
            title: self.title.into(),
            x_label: self.x_label.into(),
            y_label: self.y_label.into(),
            series,
            size_px: (self.width_px, 380),
            y_from_zero: self.y_from_zero,
        }
    }
}

/// plan-refine.png: best and elite-mean cost against rollouts spent.
pub fn refine_chart(rollouts: &[usize], best: &[f32], elite_mean: &[f32]) -> LineChart {
    TwoCurves {
        title: "refinement: cost against rollouts spent (iteration 0 references)",
        x_label: "rollouts spent",
        y_label: "HFTA cost (-)",
        x: rollouts,
        curves: [
            ("elite mean", [150, 150, 220], elite_mean),
            ("best so far", [30, 30, 200], best),
        ],
        markers: true,
        width_px: 760,
        y_from_zero: false,
    }
    .chart()
}

/// plan-refine.png of an anytime plan: best and elite-mean cost against wall time, with the
/// budget's end when it is one of time.
pub fn anytime_chart(wall_s: &[f64], best: &[f32], elite_mean: &[f32]) -> LineChart {
    let series = [
        ("elite mean", [150, 150, 220], elite_mean),
        ("best so far", [30, 30, 200], best),
    ]
    .into_iter()
    .map(|(name, color, v)| Series {
        name: name.into(),
        color,
        xy: wall_s
            .iter()
            .zip(v)
            .map(|(&x, &y)| (1e3 * x, y as f64))
            .collect(),
        markers: true,
    })
    .collect();
    LineChart {
        title: "anytime plan: cost against wall time (screened prior's references)".into(),
        x_label: "wall time since the plan started (ms)".into(),
        y_label: "HFTA cost (-)".into(),
        series,
        size_px: (760, 380),
        y_from_zero: false,
    }
}

/// net-error.png: training and test RMS error against epoch (thesis Fig. 13).
pub fn net_error_chart(epochs: &[usize], train: &[f32], test: &[f32]) -> LineChart {
    TwoCurves {
        title: "neural controller: RMS error against epoch",
        x_label: "epoch",
        y_label: "RMS error of the wheel commands (-)",
        x: epochs,
        curves: [
            ("training set", [30, 90, 200], train),
            ("test set", [200, 40, 40], test),
        ],
        markers: false,
        width_px: 820,
        y_from_zero: true,
    }
    .chart()
}

/// One run of a report figure: the planned path and the driven track (world m).
pub struct RunTrack<'a> {
    /// Legend text, e.g. `run 2: adaptive`.
    pub name: String,
    /// Track colour.
    pub color: Rgb,
    /// The path the run followed.
    pub path: &'a [[f32; 2]],
    /// The driven (localized) track.
    pub track: &'a [[f32; 2]],
}

/// report.png: every run's path (grey) and driven track (its colour), in metres.
pub fn report_tracks(title: &str, runs: &[RunTrack]) -> MapFigure<'static> {
    let all = runs
        .iter()
        .flat_map(|r| r.path.iter().chain(r.track.iter()));
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in all {
        x0 = x0.min(p[0] as f64);
        y0 = y0.min(p[1] as f64);
        x1 = x1.max(p[0] as f64);
        y1 = y1.max(p[1] as f64);
    }
    if x0 > x1 {
        (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
    }
    let m = 0.1 * (x1 - x0).max(y1 - y0).max(0.5);
    let mut p = MapPanel::new(
        "planned paths and driven tracks",
        [x0 - m, y0 - m, x1 + m, y1 + m],
    );
    p.pixel = Some(Box::new(|_| Some([250, 250, 250])));
    for (k, r) in runs.iter().enumerate() {
        let label = (k == 0).then(|| "planned path".to_string());
        p.lines.push(Line {
            pts: f64_pts(r.path),
            color: [150, 150, 150],
            alpha: 1.0,
            width_px: 3,
            label,
        });
    }
    for r in runs {
        p.lines.push(Line {
            pts: f64_pts(r.track),
            color: r.color,
            alpha: 0.9,
            width_px: 2,
            label: Some(r.name.clone()),
        });
    }
    MapFigure {
        title: title.into(),
        panels: vec![p],
        plot_px: 720,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layers<'a>(pts: &'a [[f32; 2]]) -> PlanLayers<'a> {
        PlanLayers {
            dstar: pts,
            candidates: vec![CandidateLine {
                pts,
                cost: Some(1.0),
            }],
            chosen: Some(pts),
            start: pts[0],
            goal: *pts.last().unwrap(),
        }
    }

    #[test]
    fn a_plan_is_framed_on_a_km_map_only_where_it_is_small_and_the_frame_fits() {
        let map = [0.0, 0.0, 36_000.0, 44_000.0];
        // A valley plan in one corner: framed, inside the map, at its aspect, holding the plan.
        let valley = [[3500.0, 8000.0], [5000.0, 16_000.0]];
        let f = plan_frame(map, &layers(&valley)).unwrap();
        assert!(f[0] >= 0.0 && f[1] >= 0.0 && f[2] <= 36_000.0 && f[3] <= 44_000.0);
        assert!(f[0] <= 3500.0 && f[2] >= 5000.0 && f[1] <= 8000.0 && f[3] >= 16_000.0);
        let aspect = (f[2] - f[0]) / (f[3] - f[1]);
        assert!((aspect - 36.0 / 44.0).abs() < 1e-9, "{aspect}");
        // One point: a small frame, not an empty one.
        let f = plan_frame(map, &layers(&[[10_000.0, 10_000.0]])).unwrap();
        assert!(f[2] - f[0] > 100.0 && f[3] - f[1] > 100.0, "{f:?}");
        // A long thin plan along the whole map, the yard, a plan across the map: the map.
        let thin = [[100.0, 20_000.0], [35_900.0, 20_100.0]];
        assert_eq!(plan_frame(map, &layers(&thin)), None);
        assert_eq!(
            plan_frame([0.0, 0.0, 44.0, 36.0], &layers(&[[12.0, 6.0], [32.0, 6.0]])),
            None
        );
        let across = [[1000.0, 1000.0], [30_000.0, 40_000.0]];
        assert_eq!(plan_frame(map, &layers(&across)), None);
    }
}
