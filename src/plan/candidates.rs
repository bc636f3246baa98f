//! The candidate space: a perturbation [`Shape`] becomes a path by displacing the base path in
//! its [`Frame`] (pulled back where it touches a blocked cell) and smoothing it with the QP
//! inside the corridor. The one-shot plan and the refinement (`crate::refine`) both draw
//! their candidates here.

use rayon::prelude::*;

use super::perturb::{Frame, Shape};
use super::smooth::{self, QpStatus, SmoothParams};
use crate::terrain::Grid;

/// What turns shapes into candidate paths.
#[derive(Clone, Debug)]
pub struct CandidateSpace {
    /// The base path's frame.
    pub frame: Frame,
    /// Cells a candidate may not touch (blocked, inflated by the rover's clearance).
    pub inflated: Grid<bool>,
    /// Clearance to the nearest blocked cell or the map's edge, m (the QP's corridor).
    pub clearance_m: Grid<f32>,
    /// QP smoothing (margin set to the clearance), or none.
    pub smooth: Option<SmoothParams>,
}

impl CandidateSpace {
    /// Whether world point `p` is on a free cell of the inflated map.
    pub fn free(&self, p: [f32; 2]) -> bool {
        self.inflated
            .cell_of(p)
            .is_some_and(|(i, j)| !*self.inflated.at(i, j))
    }

    /// The candidate path of each shape (the zero shape: the base path itself), smoothed in
    /// parallel, with the QP's outcome per path (`None` without smoothing).
    pub fn paths(&self, shapes: &[Shape]) -> Candidates {
        let free = |p: [f32; 2]| self.free(p);
        let (paths, (qp_status, shapes)) = shapes
            .par_iter()
            .map(|sh| {
                let (raw, took) = if *sh == Shape::default() {
                    (self.frame.base().to_vec(), Shape::default())
                } else {
                    self.frame.candidate(sh, &free)
                };
                match &self.smooth {
                    None => (raw, (None, took)),
                    Some(sp) => {
                        let s = smooth::smooth(&raw, &self.clearance_m, sp);
                        (s.points, (Some(s.status), took))
                    }
                }
            })
            .unzip();
        Candidates {
            paths,
            qp_status,
            shapes,
        }
    }
}

/// Candidate paths made from shapes.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    /// The smoothed paths.
    pub paths: Vec<Vec<[f32; 2]>>,
    /// The QP's outcome per path (`None` without smoothing).
    pub qp_status: Vec<Option<QpStatus>>,
    /// The shape each path took: the one asked for, scaled by the pull-back.
    pub shapes: Vec<Shape>,
}
