//! D* Lite (Koenig & Likhachev, "D* Lite", AAAI 2002; the optimised version of their Fig. 4)
//! on an 8-connected grid.
//!
//! Costs are integers so that plans can be compared exactly: each cell has a weight
//! `w >= 1000` (0 = blocked) and the edge between neighbours `u`, `v` costs
//! `round(base * (w_u + w_v) / 2000)` with `base` 1000 straight and 1414 diagonal. The
//! heuristic is the octile distance in the same units, which never overestimates because
//! `w >= 1000`. The search runs from the goal back to the start, so when cells change only the
//! affected part of the tree is repaired ([`DStarLite::update_cells`] then
//! [`DStarLite::replan`]).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::terrain::grid::neighbours8;

/// Cost that means "unreachable".
pub const INF: u64 = u64::MAX / 4;
/// Weight of a free cell of perfect goodness.
pub const W_MIN: u32 = 1000;

/// Cell weights of an `nx x ny` grid, row-major; 0 blocks a cell, else `>= W_MIN`.
#[derive(Clone, Debug, PartialEq)]
pub struct CostGrid {
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
    /// Weights.
    pub w: Vec<u32>,
}

impl CostGrid {
    /// Edge cost between neighbouring cells `a` and `b` (flat indices), or `INF` if either is
    /// blocked.
    #[inline]
    pub fn edge(&self, a: usize, b: usize) -> u64 {
        let (wa, wb) = (self.w[a], self.w[b]);
        if wa == 0 || wb == 0 {
            return INF;
        }
        let diag = (a % self.nx != b % self.nx) && (a / self.nx != b / self.nx);
        let base: u64 = if diag { 1414 } else { 1000 };
        (base * (wa as u64 + wb as u64) + 1000) / 2000
    }

    /// 8-connected neighbours of flat index `s`, as flat indices, in the order of
    /// [`Grid::neighbours8`](crate::terrain::Grid::neighbours8) (the one neighbour iterator).
    #[inline]
    pub fn neighbours(&self, s: usize) -> impl Iterator<Item = usize> + '_ {
        let nx = self.nx;
        neighbours8(nx, self.ny, s % nx, s / nx).map(move |(i, j)| j * nx + i)
    }

    /// Octile distance heuristic between flat indices.
    #[inline]
    pub fn h(&self, a: usize, b: usize) -> u64 {
        let dx = (a % self.nx).abs_diff(b % self.nx) as u64;
        let dy = (a / self.nx).abs_diff(b / self.nx) as u64;
        1000 * dx.max(dy) + 414 * dx.min(dy)
    }
}

type Key = (u64, u64);

/// The `queued` entry of a vertex not in the queue: a key's first part is at most `INF`, so
/// this is never one.
const NOT_QUEUED: u64 = u64::MAX;

/// The up-to-8 neighbours of a vertex, without an allocation per expansion.
fn neighbour_array(grid: &CostGrid, u: usize) -> ([usize; 9], usize) {
    let mut out = [0usize; 9];
    let mut n = 0;
    for s in grid.neighbours(u) {
        out[n] = s;
        n += 1;
    }
    (out, n)
}

/// An incremental planner from `start` to `goal` over a [`CostGrid`].
pub struct DStarLite {
    grid: CostGrid,
    g: Vec<u64>,
    rhs: Vec<u64>,
    /// First part of each queued vertex's current key, or [`NOT_QUEUED`] (lazy deletion). The
    /// second part is always `min(g, rhs)` of the vertex as it is now: every change of `g` or
    /// `rhs` goes through [`Self::update_vertex`], which re-queues the vertex when its key
    /// changed. 8 bytes a vertex instead of a whole key's 16 (an `Option`'s 24): on an
    /// 8000^2 grid that is 1 GB less.
    queued: Vec<u64>,
    heap: BinaryHeap<Reverse<(Key, usize)>>,
    start: usize,
    last: usize,
    goal: usize,
    km: u64,
    expanded: u64,
}

impl DStarLite {
    /// A planner; nothing is searched until [`Self::plan`].
    ///
    /// `start` and `goal` are flat indices `j * nx + i`; they must be inside the grid.
    pub fn new(grid: CostGrid, start: usize, goal: usize) -> Self {
        let n = grid.w.len();
        assert!(
            start < n && goal < n,
            "start and goal must be inside the grid"
        );
        let mut s = Self {
            grid,
            g: vec![INF; n],
            rhs: vec![INF; n],
            queued: vec![NOT_QUEUED; n],
            heap: BinaryHeap::new(),
            start,
            last: start,
            goal,
            km: 0,
            expanded: 0,
        };
        s.rhs[goal] = 0;
        let k = s.key(goal);
        s.push(goal, k);
        s
    }

    /// The grid being planned on.
    pub fn grid(&self) -> &CostGrid {
        &self.grid
    }

    #[inline]
    fn key(&self, s: usize) -> Key {
        let m = self.g[s].min(self.rhs[s]);
        (
            m.saturating_add(self.grid.h(self.start, s))
                .saturating_add(self.km)
                .min(INF),
            m,
        )
    }

    fn push(&mut self, s: usize, k: Key) {
        self.queued[s] = k.0;
        self.heap.push(Reverse((k, s)));
    }

    fn top(&mut self) -> Option<(Key, usize)> {
        while let Some(&Reverse((k, s))) = self.heap.peek() {
            if self.queued[s] == k.0 && k.1 == self.g[s].min(self.rhs[s]) {
                return Some((k, s));
            }
            self.heap.pop();
        }
        None
    }

    /// Re-queue `u` after its `g` or `rhs` changed; `old_min` is `min(g, rhs)` before the
    /// change (the second part of the key it is queued with, if it is).
    fn update_vertex(&mut self, u: usize, old_min: u64) {
        if self.g[u] != self.rhs[u] {
            let k = self.key(u);
            if (self.queued[u], old_min) != k {
                self.push(u, k);
            }
        } else {
            self.queued[u] = NOT_QUEUED;
        }
    }

    fn best_rhs(&self, u: usize) -> u64 {
        self.grid
            .neighbours(u)
            .map(|s| self.grid.edge(u, s).saturating_add(self.g[s]))
            .min()
            .unwrap_or(INF)
            .min(INF)
    }

    fn compute_shortest_path(&mut self) {
        while let Some((k_old, u)) = self.top() {
            let ks = self.key(self.start);
            if !(k_old < ks || self.rhs[self.start] != self.g[self.start]) {
                break;
            }
            let k_new = self.key(u);
            if k_old < k_new {
                self.push(u, k_new);
            } else if self.g[u] > self.rhs[u] {
                self.expanded += 1;
                self.g[u] = self.rhs[u];
                self.queued[u] = NOT_QUEUED;
                let gu = self.g[u];
                let (preds, n) = neighbour_array(&self.grid, u);
                for &s in &preds[..n] {
                    let old_min = self.g[s].min(self.rhs[s]);
                    if s != self.goal {
                        let c = self.grid.edge(s, u).saturating_add(gu).min(INF);
                        if c < self.rhs[s] {
                            self.rhs[s] = c;
                        }
                    }
                    self.update_vertex(s, old_min);
                }
            } else {
                self.expanded += 1;
                let g_old = self.g[u];
                let u_old_min = g_old.min(self.rhs[u]);
                self.g[u] = INF;
                let (mut touched, n) = neighbour_array(&self.grid, u);
                touched[n] = u;
                for &s in &touched[..n + 1] {
                    let old_min = if s == u {
                        u_old_min
                    } else {
                        self.g[s].min(self.rhs[s])
                    };
                    if s != self.goal {
                        let via_u = if s == u {
                            INF
                        } else {
                            self.grid.edge(s, u).saturating_add(g_old).min(INF)
                        };
                        if self.rhs[s] == via_u || s == u {
                            self.rhs[s] = self.best_rhs(s);
                        }
                    }
                    self.update_vertex(s, old_min);
                }
            }
        }
    }

    /// Search (or finish searching) and return the cost from start to goal, `None` if the
    /// goal cannot be reached.
    pub fn plan(&mut self) -> Option<u64> {
        self.compute_shortest_path();
        (self.g[self.start] < INF).then_some(self.g[self.start])
    }

    /// Change the weights of some cells (flat index, new weight). Call [`Self::replan`] after.
    pub fn update_cells(&mut self, changes: &[(usize, u32)]) {
        let mut affected = Vec::with_capacity(changes.len() * 9);
        for &(c, w) in changes {
            if self.grid.w[c] == w {
                continue;
            }
            self.grid.w[c] = w;
            affected.push(c);
            affected.extend(self.grid.neighbours(c));
        }
        affected.sort_unstable();
        affected.dedup();
        for u in affected {
            let old_min = self.g[u].min(self.rhs[u]);
            if u != self.goal {
                self.rhs[u] = self.best_rhs(u);
            }
            self.update_vertex(u, old_min);
        }
    }

    /// Move the start (the rover advanced) before a replan.
    pub fn set_start(&mut self, start: usize) {
        self.km += self.grid.h(self.last, start);
        self.last = start;
        self.start = start;
    }

    /// Repair the plan after [`Self::update_cells`] / [`Self::set_start`]; same contract as
    /// [`Self::plan`].
    pub fn replan(&mut self) -> Option<u64> {
        self.plan()
    }

    /// Vertices expanded so far (all searches together).
    pub fn expanded(&self) -> u64 {
        self.expanded
    }

    /// The cell sequence from start to goal by greedy descent on `g`, `None` if unreachable.
    pub fn path(&self) -> Option<Vec<usize>> {
        if self.g[self.start] >= INF {
            return None;
        }
        let mut out = vec![self.start];
        let mut s = self.start;
        while s != self.goal {
            let next = self
                .grid
                .neighbours(s)
                .map(|n| (self.grid.edge(s, n).saturating_add(self.g[n]), n))
                .min()?;
            if next.0 >= INF || out.len() > self.grid.w.len() {
                return None;
            }
            s = next.1;
            out.push(s);
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_cost() {
        let grid = CostGrid {
            nx: 10,
            ny: 1,
            w: vec![W_MIN; 10],
        };
        let mut d = DStarLite::new(grid, 0, 9);
        assert_eq!(d.plan(), Some(9000));
        assert_eq!(d.path().unwrap().len(), 10);
    }

    #[test]
    fn wall_blocks_then_opens() {
        let (nx, ny) = (5, 5);
        let mut w = vec![W_MIN; nx * ny];
        for j in 0..ny {
            w[j * nx + 2] = 0;
        }
        let mut d = DStarLite::new(CostGrid { nx, ny, w }, 0, 4);
        assert_eq!(d.plan(), None);
        d.update_cells(&[(2 * nx + 2, W_MIN)]);
        assert!(d.replan().is_some());
        assert!(d.path().unwrap().contains(&(2 * nx + 2)));
    }
}
