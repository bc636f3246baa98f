//! Planning: D* Lite over the triage map, perturbed candidates, QP smoothing.

pub mod box_qp;
pub mod candidates;
pub mod corridor;
pub mod dstar;
pub mod incremental;
pub mod perturb;
pub mod smooth;

use serde::{Deserialize, Serialize};

use crate::terrain::maps::{Maps, Triage};
use crate::terrain::{Grid, Terrain};
use dstar::{CostGrid, DStarLite, W_MIN};
use smooth::{QpStatus, SmoothParams};

/// Why planning failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// Start or goal is off the map.
    #[error("{what} {point:?} is off the map {extent:?}")]
    OffMap {
        /// `start` or `goal`.
        what: &'static str,
        /// The point.
        point: [f32; 2],
        /// Map extent.
        extent: [f32; 4],
    },
    /// Start or goal sits on, or too close to, a not-traversable cell.
    #[error(
        "{what} {point:?} is on or within {clearance_m} m of a not-traversable cell (obstacle, nodata or low goodness)"
    )]
    Blocked {
        /// Required clearance.
        clearance_m: f32,
        /// `start` or `goal`.
        what: &'static str,
        /// The point.
        point: [f32; 2],
    },
    /// A setting out of range.
    #[error("{field}: expected {expected}")]
    Setting {
        /// The setting.
        field: &'static str,
        /// What was expected, and what came.
        expected: String,
    },
    /// Start and goal are the same cell: there is no path to plan.
    #[error(
        "start {start:?} and goal {goal:?} are in the same cell; give points at least one cell apart"
    )]
    SameCell {
        /// Start.
        start: [f32; 2],
        /// Goal.
        goal: [f32; 2],
    },
    /// No traversable route exists.
    #[error("no traversable route from {start:?} to {goal:?}")]
    NoRoute {
        /// Start.
        start: [f32; 2],
        /// Goal.
        goal: [f32; 2],
    },
}

/// The most candidates one plan may ask for (each is a path of a few hundred points and a
/// rollout; the results of more than this many are not worth the memory).
pub const MAX_CANDIDATES: usize = 65_536;

/// Knobs of the whole planning stage.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PlanParams {
    /// Extra cost per unit of badness: cell weight is `1 + goodness_weight * (1 - goodness)`.
    pub goodness_weight: f32,
    /// Extra weight factor of cells of unknown traversability.
    pub unknown_factor: f32,
    /// Spacing of candidate waypoints, metres.
    pub spacing_m: f32,
    /// Clearance the rover needs from not-traversable cells and the map's edge, metres (its
    /// half-width plus a margin, `Rover::planning_clearance_m`; the pipeline never plans with
    /// less than its rover's): D* plans in this configuration space (blocked cells and the
    /// edge inflated by it), candidates are kept out of it and the smoother's corridor margin
    /// is set to it.
    pub clearance_m: f32,
    /// Perturbation.
    pub perturb: perturb::PerturbParams,
    /// Smoothing (`None`: candidates are not smoothed).
    pub smooth: Option<SmoothParams>,
}

impl PlanParams {
    /// Every knob finite and in range, 1 to [`MAX_CANDIDATES`] candidates.
    pub fn check(&self) -> Result<(), PlanError> {
        let bad = |field, expected: String| Err(PlanError::Setting { field, expected });
        for (field, v) in [
            ("goodness_weight", self.goodness_weight),
            ("unknown_factor", self.unknown_factor),
            ("clearance_m", self.clearance_m),
            ("perturb.amplitude_m", self.perturb.amplitude_m),
            ("perturb.detour_share", self.perturb.detour_share),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("a number >= 0, got {v}"));
            }
        }
        if !(self.spacing_m.is_finite() && self.spacing_m > 0.0) {
            return bad(
                "spacing_m",
                format!("a positive number, got {}", self.spacing_m),
            );
        }
        let n = self.perturb.count;
        if !(1..=MAX_CANDIDATES).contains(&n) {
            return bad("candidates", format!("1 to {MAX_CANDIDATES}, got {n}"));
        }
        Ok(())
    }
}

impl Default for PlanParams {
    fn default() -> Self {
        Self {
            goodness_weight: 4.0,
            unknown_factor: 1.25,
            spacing_m: 0.25,
            clearance_m: 0.3,
            perturb: Default::default(),
            smooth: Some(Default::default()),
        }
    }
}

/// The planning stage's products.
#[derive(Clone, Debug, Serialize)]
pub struct Planned {
    /// D* Lite path through cell centres (start and goal exact), metres.
    pub dstar: Vec<[f32; 2]>,
    /// D* cost in the planner's integer units (1000 per metre of perfect ground).
    pub dstar_cost: u64,
    /// Vertices D* expanded.
    pub expanded: u64,
    /// Candidates (candidate 0 derives from the D* path).
    pub candidates: Vec<Vec<[f32; 2]>>,
    /// Smoothing outcome per candidate (`None` when smoothing is off).
    pub qp_status: Vec<Option<QpStatus>>,
    /// The perturbation each candidate took (candidate 0: none), after the pull-back.
    pub shapes: Vec<perturb::Shape>,
    /// Where more candidates come from (the refinement draws there).
    #[serde(skip)]
    pub space: candidates::CandidateSpace,
}

/// D* cell weights from goodness and triage; cells in `inflated` are blocked.
pub fn cost_grid(maps: &Maps, inflated: &Grid<bool>, pp: &PlanParams) -> CostGrid {
    let w = maps
        .goodness
        .data
        .iter()
        .zip(&maps.triage.data)
        .zip(&inflated.data)
        .map(|((&g, &t), &blocked)| match t {
            _ if blocked => 0,
            Triage::NotTraversable => 0,
            Triage::Unknown => {
                (W_MIN as f32 * (1.0 + pp.goodness_weight * (1.0 - g)) * pp.unknown_factor).round()
                    as u32
            }
            Triage::Traversable => {
                (W_MIN as f32 * (1.0 + pp.goodness_weight * (1.0 - g))).round() as u32
            }
        })
        .collect();
    CostGrid {
        nx: maps.goodness.nx,
        ny: maps.goodness.ny,
        w,
    }
}

/// Blocked cells for corridors and candidate checks: not-traversable triage.
pub fn blocked(maps: &Maps) -> Grid<bool> {
    let mut b = Grid::like(&maps.triage, false);
    for (o, t) in b.data.iter_mut().zip(&maps.triage.data) {
        *o = *t == Triage::NotTraversable;
    }
    b
}

/// What D* plans on, made from the maps once: the blocked cells inflated by the rover's
/// clearance, the clearance to them (the smoother's corridor) and the cell weights.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// Cells within the clearance of a blocked cell or the edge.
    pub inflated: Grid<bool>,
    /// Clearance to the nearest blocked cell or the map's edge, m.
    pub clearance_m: Grid<f32>,
    /// D* weights ([`cost_grid`]).
    pub grid: CostGrid,
}

/// The configuration space of `pp.clearance_m` on `maps`.
pub fn prepare(maps: &Maps, pp: &PlanParams) -> Prepared {
    let blocked = blocked(maps);
    let clearance_m = corridor::clearance_with_edge_m(&blocked);
    let reach = pp.clearance_m + maps.goodness.cell_m * std::f32::consts::FRAC_1_SQRT_2;
    let mut inflated = Grid::like(&blocked, false);
    for (o, c) in inflated.data.iter_mut().zip(&clearance_m.data) {
        *o = *c < reach;
    }
    // Only the clearance and the inflated obstacles are needed from here.
    drop(blocked);
    let grid = cost_grid(maps, &inflated, pp);
    Prepared {
        inflated,
        clearance_m,
        grid,
    }
}

/// The flat cell of world point `p` on grid `h` (`what`: `start` or `goal`, for the error).
pub fn cell_of<T>(h: &Grid<T>, what: &'static str, p: [f32; 2]) -> Result<usize, PlanError> {
    let (i, j) = h.cell_of(p).ok_or(PlanError::OffMap {
        what,
        point: p,
        extent: h.extent_w(),
    })?;
    Ok(h.idx(i, j))
}

/// [`PlanError::Blocked`] when flat cell `c` is blocked in `grid`.
pub fn check_free(
    grid: &CostGrid,
    c: usize,
    what: &'static str,
    p: [f32; 2],
    pp: &PlanParams,
) -> Result<(), PlanError> {
    if grid.w[c] == 0 {
        return Err(PlanError::Blocked {
            what,
            point: p,
            clearance_m: pp.clearance_m,
        });
    }
    Ok(())
}

/// Run D*, perturb and (optionally) smooth: `start` to `goal` in world metres.
pub fn plan(
    t: &Terrain,
    maps: &Maps,
    start: [f32; 2],
    goal: [f32; 2],
    pp: &PlanParams,
) -> Result<Planned, PlanError> {
    pp.check()?;
    let s = cell_of(&t.height, "start", start)?;
    let g = cell_of(&t.height, "goal", goal)?;
    if s == g {
        return Err(PlanError::SameCell { start, goal });
    }
    let Prepared {
        inflated,
        clearance_m,
        grid,
    } = prepare(maps, pp);
    check_free(&grid, s, "start", start, pp)?;
    check_free(&grid, g, "goal", goal, pp)?;
    let mut ds = DStarLite::new(grid, s, g);
    let cost = ds.plan().ok_or(PlanError::NoRoute { start, goal })?;
    let cells = ds.path().ok_or(PlanError::NoRoute { start, goal })?;
    let route = Route {
        start,
        goal,
        cells: &cells,
        cost,
        expanded: ds.expanded(),
    };
    Ok(candidates_along(maps, pp, route, inflated, clearance_m))
}

/// A D* route: its cells from start to goal, its cost and the search's expansions.
pub struct Route<'a> {
    /// Start, world m.
    pub start: [f32; 2],
    /// Goal, world m.
    pub goal: [f32; 2],
    /// Flat cells, start to goal.
    pub cells: &'a [usize],
    /// D* cost.
    pub cost: u64,
    /// Vertices expanded.
    pub expanded: u64,
}

/// The candidates of `pp.perturb` around `route` (the D* path through cell centres, its ends
/// exact), smoothed inside the corridor of `clearance_m`.
pub fn candidates_along(
    maps: &Maps,
    pp: &PlanParams,
    route: Route<'_>,
    inflated: Grid<bool>,
    clearance_m: Grid<f32>,
) -> Planned {
    let h = &maps.goodness;
    let mut dstar: Vec<[f32; 2]> = route
        .cells
        .iter()
        .map(|&c| h.center_w(c % h.nx, c / h.nx))
        .collect();
    dstar[0] = route.start;
    *dstar.last_mut().unwrap() = route.goal;
    if dstar.len() == 2 && dstar[0] == dstar[1] {
        dstar.pop();
    }
    let base = crate::path::resample(&dstar, pp.spacing_m);
    let frame = perturb::Frame::new(&base, &maps.goodness, &pp.perturb);
    let shapes = perturb::shapes(&frame, &pp.perturb);
    let space = candidates::CandidateSpace {
        frame,
        inflated,
        clearance_m,
        // On cells coarser than the shift, a D* route's stair steps are a cell high: the QP
        // may move points by a cell to smooth them (yards' cells keep the setting as it is).
        smooth: pp.smooth.map(|sp| SmoothParams {
            margin_m: pp.clearance_m,
            max_shift_m: sp.max_shift_m.max(maps.goodness.cell_m),
            ..sp
        }),
    };
    let made = space.paths(&shapes);
    Planned {
        dstar,
        dstar_cost: route.cost,
        expanded: route.expanded,
        candidates: made.paths,
        qp_status: made.qp_status,
        shapes: made.shapes,
        space,
    }
}
