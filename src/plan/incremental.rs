//! D* Lite kept across the re-rankings of a drive: the maps, the configuration space and the
//! search tree are built once; each re-ranking moves the start to where the rover stands
//! ([`DStarLite::set_start`]), re-weighs the cells whose soil was found costlier or cheaper
//! than the map's ([`DStarLite::update_cells`]), repairs only the part of the tree that
//! changed, and draws fresh candidates around the repaired route as a one-shot plan does
//! ([`super::candidates_along`]).

use super::dstar::{CostGrid, DStarLite, W_MIN};
use super::perturb::PerturbParams;
use super::{PlanError, PlanParams, Planned, Prepared, Route, candidates_along, check_free};
use crate::terrain::Grid;
use crate::terrain::Terrain;
use crate::terrain::maps::Maps;

/// A class factor within this share of the one applied leaves its cells as they are (a
/// posterior that moves a little does not rewrite the map at every re-ranking).
pub const REWEIGH_TOLERANCE: f32 = 0.02;

/// The largest weight a re-weighed cell may take (the planner's weights are `u32`; an edge
/// costs at most `1414 * w / 1000`, far from overflowing `u64` path costs).
pub const W_MAX: u32 = 1_000_000;

/// A D* Lite search toward one goal, repaired as the rover moves and the soil is learnt.
pub struct IncrementalPlanner {
    maps: Maps,
    pp: PlanParams,
    inflated: Grid<bool>,
    clearance_m: Grid<f32>,
    /// The weights of the maps alone (every class factor 1).
    base_w: Vec<u32>,
    /// Map soil class of each cell.
    class: Vec<u8>,
    /// The factor each class's cells carry now.
    factors: Vec<f32>,
    dstar: DStarLite,
    goal: [f32; 2],
    goal_cell: usize,
}

impl IncrementalPlanner {
    /// A planner toward `goal` (world m) on `t` with its `maps`, under `pp` (its perturbation
    /// is replaced at each [`Self::plan_from`]). Nothing is searched until then.
    pub fn new(
        t: &Terrain,
        maps: Maps,
        goal: [f32; 2],
        pp: &PlanParams,
    ) -> Result<Self, PlanError> {
        pp.check()?;
        let goal_cell = super::cell_of(&maps.goodness, "goal", goal)?;
        let Prepared {
            inflated,
            clearance_m,
            grid,
        } = super::prepare(&maps, pp);
        check_free(&grid, goal_cell, "goal", goal, pp)?;
        let base_w = grid.w.clone();
        Ok(Self {
            maps,
            pp: *pp,
            inflated,
            clearance_m,
            base_w,
            class: t.soil.data.clone(),
            factors: vec![1.0; t.soils.len()],
            // The start is set at each plan.
            dstar: DStarLite::new(grid, goal_cell, goal_cell),
            goal,
            goal_cell,
        })
    }

    /// The weights the search holds now.
    pub fn grid(&self) -> &CostGrid {
        self.dstar.grid()
    }

    /// The factor each map class's cells carry now.
    pub fn factors(&self) -> &[f32] {
        &self.factors
    }

    /// Vertices expanded by every search so far.
    pub fn expanded(&self) -> u64 {
        self.dstar.expanded()
    }

    /// Carry `factors[k]` on the weight of every cell of map class `k` (a cell's weight is its
    /// maps' weight times the factor, at least [`W_MIN`] so the heuristic stays admissible, at
    /// most [`W_MAX`]; blocked cells stay blocked). Classes whose factor moved by less than
    /// [`REWEIGH_TOLERANCE`] keep theirs. Returns the cells re-weighed.
    ///
    /// # Panics
    /// When `factors` does not hold one factor per map class (a caller's bug).
    pub fn reweigh(&mut self, factors: &[f32]) -> usize {
        assert_eq!(
            factors.len(),
            self.factors.len(),
            "one factor per map class"
        );
        let moved: Vec<bool> = factors
            .iter()
            .zip(&self.factors)
            .map(|(&new, &old)| (new / old - 1.0).abs() > REWEIGH_TOLERANCE)
            .collect();
        if !moved.contains(&true) {
            return 0;
        }
        for (f, (&new, &m)) in self.factors.iter_mut().zip(factors.iter().zip(&moved)) {
            if m {
                *f = new;
            }
        }
        let changes: Vec<(usize, u32)> = self
            .class
            .iter()
            .zip(&self.base_w)
            .enumerate()
            .filter(|&(_, (&k, &w))| w != 0 && moved.get(k as usize) == Some(&true))
            .map(|(c, (&k, &w))| {
                let f = self.factors[k as usize] as f64;
                let w = (w as f64 * f).round().clamp(W_MIN as f64, W_MAX as f64);
                (c, w as u32)
            })
            .collect();
        self.dstar.update_cells(&changes);
        changes.len()
    }

    /// The route from `start` (world m) to the goal under the weights held now, repaired from
    /// the last search, and the candidates of `perturb` around it.
    pub fn plan_from(
        &mut self,
        start: [f32; 2],
        perturb: PerturbParams,
    ) -> Result<Planned, PlanError> {
        let pp = PlanParams { perturb, ..self.pp };
        pp.check()?;
        let s = super::cell_of(&self.maps.goodness, "start", start)?;
        let goal = self.goal;
        if s == self.goal_cell {
            return Err(PlanError::SameCell { start, goal });
        }
        check_free(self.dstar.grid(), s, "start", start, &pp)?;
        self.dstar.set_start(s);
        let cost = self
            .dstar
            .replan()
            .ok_or(PlanError::NoRoute { start, goal })?;
        let cells = self
            .dstar
            .path()
            .ok_or(PlanError::NoRoute { start, goal })?;
        let route = Route {
            start,
            goal,
            cells: &cells,
            cost,
            expanded: self.dstar.expanded(),
        };
        Ok(candidates_along(
            &self.maps,
            &pp,
            route,
            self.inflated.clone(),
            self.clearance_m.clone(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::maps;

    /// Dijkstra over the same edge costs: the independent check of the repaired searches.
    fn dijkstra(grid: &CostGrid, from: usize, to: usize) -> Option<u64> {
        use std::cmp::Reverse;
        let mut dist = vec![u64::MAX; grid.w.len()];
        let mut heap = std::collections::BinaryHeap::new();
        dist[from] = 0;
        heap.push(Reverse((0u64, from)));
        while let Some(Reverse((d, u))) = heap.pop() {
            if u == to {
                return Some(d);
            }
            if d > dist[u] {
                continue;
            }
            for v in grid.neighbours(u) {
                let e = grid.edge(u, v);
                if e >= super::super::dstar::INF {
                    continue;
                }
                if d + e < dist[v] {
                    dist[v] = d + e;
                    heap.push(Reverse((d + e, v)));
                }
            }
        }
        None
    }

    fn field() -> Terrain {
        Terrain::load("rough-field").expect("a shipped terrain")
    }

    /// The goal of the rough field's shipped path.
    const GOAL: [f32; 2] = [22.0, 8.0];

    #[test]
    fn repaired_routes_cost_what_a_fresh_search_finds() {
        let t = field();
        let m = maps::compute(&t, &Default::default(), t.triage).unwrap();
        let pp = PlanParams::default();
        let mut p = IncrementalPlanner::new(&t, m, GOAL, &pp).unwrap();
        let few = PerturbParams {
            count: 1,
            ..pp.perturb
        };
        let g = p.goal_cell;
        let mut last_expanded = 0;
        // The rover advances while the class it starts on turns out four times costlier, then
        // half as costly.
        let starts = [[2.0, 8.0], [2.6, 7.7], [3.2, 7.4], [3.8, 7.1]];
        let under =
            t.soil.data[crate::plan::cell_of(&t.height, "start", starts[0]).unwrap()] as usize;
        for (k, (&st, fk)) in starts.iter().zip([1.0, 4.0, 4.0, 0.5]).enumerate() {
            let mut f = vec![1.0; p.factors().len()];
            f[under] = fk;
            p.reweigh(&f);
            let planned = p.plan_from(st, few).unwrap();
            let s = crate::plan::cell_of(&t.height, "start", st).unwrap();
            let fresh = dijkstra(p.grid(), s, g).unwrap();
            assert_eq!(planned.dstar_cost, fresh, "re-ranking {k}");
            let spent = p.expanded() - last_expanded;
            last_expanded = p.expanded();
            // A move of a cell or two with unchanged weights repairs far less than a search.
            if k == 2 {
                let mut scratch = DStarLite::new(p.grid().clone(), s, g);
                scratch.plan();
                assert!(
                    spent * 4 < scratch.expanded(),
                    "the repair expanded {spent}, a fresh search {}",
                    scratch.expanded()
                );
            }
        }
    }

    #[test]
    fn reweighing_keeps_blocked_cells_and_bounds() {
        let t = field();
        let m = maps::compute(&t, &Default::default(), t.triage).unwrap();
        let mut p = IncrementalPlanner::new(&t, m, GOAL, &PlanParams::default()).unwrap();
        let n = p.factors().len();
        let base = p.grid().w.clone();
        assert_eq!(p.reweigh(&vec![1.01; n]), 0, "within the tolerance");
        assert!(p.reweigh(&vec![0.01; n]) > 0);
        for (&w, &b) in p.grid().w.iter().zip(&base) {
            assert_eq!(w == 0, b == 0);
            assert!(w == 0 || w >= W_MIN);
        }
        p.reweigh(&vec![1.0; n]);
        assert_eq!(p.grid().w, base, "factor 1 is the map's weights");
    }
}
