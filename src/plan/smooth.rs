//! QP path smoothing with Clarabel (Goulart & Chen, "Clarabel: An interior-point solver for
//! conic programs with quadratic objectives", 2024).
//!
//! For waypoints `p_0..p_{N-1}` find `x` minimising
//!
//! `lambda * sum_i |x_{i-1} - 2 x_i + x_{i+1}|^2 + sum_i |x_i - p_i|^2`
//!
//! (second differences are the curvature proxy; the second term keeps the path where the
//! planner put it) subject to `x_0 = p_0`, `x_{N-1} = p_{N-1}` and every interior point boxed
//! inside the traversable corridor: `|x_i - p_i|_inf <= b_i` with
//! `b_i = min(max_shift, (clearance(p_i) - margin - half cell diagonal) / sqrt 2)`, the largest
//! axis-aligned box inside the free disc around `p_i`. In Clarabel's form
//! `min 1/2 x'Px + q'x  s.t.  Ax + s = b, s in K` that is `P = 2 (lambda D'D + I)`,
//! `q = -2 p`, a zero cone for the endpoints and a non-negative cone for the boxes.
//!
//! Neither the objective nor the boxes couple the axes, and each axis's Hessian is
//! pentadiagonal, so [`smooth`] solves the two axes apart on their band
//! ([`super::box_qp`], a primal active-set method: one O(n) banded solve when no box is
//! active, one more per bound it holds or releases): hfta-512's planning stage went from
//! 0.087 to 0.011 s. Clarabel stays as the fallback (an axis that does not converge in
//! [`ACTIVE_SET_ITERS_PER_POINT`] iterations a point) and as the independent check of the
//! banded solution (the tests hold the two to 2e-5 m).
#![allow(
    clippy::needless_range_loop,
    reason = "index loops follow the maths (weights, axes)"
)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::NonnegativeConeT, SupportedConeT::ZeroConeT,
};
use serde::{Deserialize, Serialize};

use super::box_qp::{AxisOutcome, AxisQp, dtd};
use crate::terrain::Grid;

/// Outcome of one smoothing QP. The caller must look at it: anything but `Solved` /
/// `AlmostSolved` returns the input path unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum QpStatus {
    /// Optimal.
    Solved,
    /// Optimal to reduced accuracy.
    AlmostSolved,
    /// The corridor constraints cannot all hold (a point sits in or too near an obstacle).
    Infeasible,
    /// Iteration or time limit.
    MaxIterations,
    /// Numerical trouble or any other solver failure.
    NumericalError,
    /// Fewer than three points: nothing to smooth.
    Trivial,
}

impl QpStatus {
    /// Whether the returned points are the QP's solution.
    pub fn is_solved(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }
}

/// Knobs of the smoother.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct SmoothParams {
    /// Weight of the curvature term against the distance term. Raise it when paths still
    /// zig-zag, lower it when they cut too far from the planner's line.
    pub smoothness: f64,
    /// Clearance kept from blocked cells beyond the point itself, metres (about half the
    /// rover's width).
    pub margin_m: f32,
    /// No point moves more than this along either axis, metres.
    pub max_shift_m: f32,
}

impl Default for SmoothParams {
    fn default() -> Self {
        Self {
            smoothness: 200.0,
            margin_m: 0.3,
            max_shift_m: 1.0,
        }
    }
}

/// A smoothed path and its solver outcome.
#[derive(Clone, Debug)]
pub struct Smoothed {
    /// The smoothed points, or the input when not solved.
    pub points: Vec<[f32; 2]>,
    /// Solver outcome.
    pub status: QpStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Smooth `points` inside the corridor given by `clearance_m` (see
/// [`crate::plan::corridor::clearance_m`]).
pub fn smooth(points: &[[f32; 2]], clearance_m: &Grid<f32>, sp: &SmoothParams) -> Smoothed {
    let n = points.len();
    if n < 3 {
        return Smoothed {
            points: points.to_vec(),
            status: QpStatus::Trivial,
            iterations: 0,
        };
    }
    let bounds = box_bounds(points, clearance_m, sp);
    smooth_banded(points, &bounds, sp).unwrap_or_else(|| smooth_clarabel(points, &bounds, sp))
}

/// Active-set iterations per axis and point before [`smooth`] hands the QP to Clarabel: each
/// bound is usually taken once and seldom released, so 3 per point is only reached by cycling
/// on degenerate bounds (never on the shipped terrains).
const ACTIVE_SET_ITERS_PER_POINT: u32 = 3;

/// The QP axis by axis on its band ([`AxisQp`], one Hessian for both), or `None` when an
/// axis did not converge.
fn smooth_banded(points: &[[f32; 2]], bounds: &[f64], sp: &SmoothParams) -> Option<Smoothed> {
    let n = points.len();
    let mut qp = AxisQp::new(n, sp.smoothness);
    let cap = ACTIVE_SET_ITERS_PER_POINT * n as u32;
    let mut out = points.to_vec();
    let mut iterations = 0;
    for ax in 0..2 {
        let p: Vec<f64> = points.iter().map(|q| q[ax] as f64).collect();
        let lo: Vec<f64> = p.iter().zip(bounds).map(|(c, b)| c - b).collect();
        let hi: Vec<f64> = p.iter().zip(bounds).map(|(c, b)| c + b).collect();
        match qp.solve(&p, &lo, &hi, cap) {
            AxisOutcome::Solved { x, iterations: it } => {
                for k in 1..n - 1 {
                    out[k][ax] = x[k] as f32;
                }
                iterations += it;
            }
            AxisOutcome::Infeasible => {
                return Some(Smoothed {
                    points: points.to_vec(),
                    status: QpStatus::Infeasible,
                    iterations,
                });
            }
            AxisOutcome::NotConverged => return None,
        }
    }
    Some(Smoothed {
        points: out,
        status: QpStatus::Solved,
        iterations,
    })
}

/// The QP with Clarabel's interior-point method, both axes in one problem.
fn smooth_clarabel(points: &[[f32; 2]], bounds: &[f64], sp: &SmoothParams) -> Smoothed {
    let n = points.len();
    let q = linear_term(points);
    let b = constraints_rhs(points, bounds);
    let fail = |status| Smoothed {
        points: points.to_vec(),
        status,
        iterations: 0,
    };
    SOLVERS.with_borrow_mut(|cache| {
        let Some(solver) = cached_solver(cache, n, sp.smoothness) else {
            return fail(QpStatus::NumericalError);
        };
        if solver.update_q(&q).is_err() || solver.update_b(&b).is_err() {
            return fail(QpStatus::NumericalError);
        }
        solver.solve();
        read_solution(solver, points)
    })
}

thread_local! {
    /// Solvers by (points, smoothness bits), one set per thread: every path of a length has
    /// the same P and A (they depend on the count and the smoothness only), so a solver set up
    /// once (equilibration, the KKT system's symbolic factorization) takes each path's q and b
    /// as a data update. It is always set up from the same canonical q and b, so a path's
    /// result does not depend on which path a thread solved before it.
    static SOLVERS: std::cell::RefCell<SolverCache> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Solvers by (point count, smoothness bits).
type SolverCache = Vec<((usize, u64), DefaultSolver<f64>)>;

/// Distinct path lengths kept per thread.
const CACHED_SOLVERS: usize = 16;

fn cached_solver(
    cache: &mut SolverCache,
    n: usize,
    smoothness: f64,
) -> Option<&mut DefaultSolver<f64>> {
    let key = (n, smoothness.to_bits());
    if let Some(k) = cache.iter().position(|(c, _)| *c == key) {
        return Some(&mut cache[k].1);
    }
    let pmat = objective(n, smoothness);
    let amat = constraints_matrix(n);
    let (q0, b0) = (vec![0.0; 2 * n], vec![1.0; 4 + 4 * (n - 2)]);
    let cones = [ZeroConeT(4), NonnegativeConeT(4 * (n - 2))];
    let solver = DefaultSolver::new(&pmat, &q0, &amat, &b0, &cones, settings(1e-6)).ok()?;
    if cache.len() >= CACHED_SOLVERS {
        cache.remove(0);
    }
    cache.push((key, solver));
    cache.last_mut().map(|(_, s)| s)
}

/// Clarabel's settings at tolerance `tol` (gap and feasibility); below 1e-6 with iterative
/// refinement.
fn settings(tol: f64) -> clarabel::solver::DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .iterative_refinement_enable(tol < 1e-6)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .build()
        .expect("valid settings")
}

fn read_solution(solver: &DefaultSolver<f64>, points: &[[f32; 2]]) -> Smoothed {
    let n = points.len();
    let status = match solver.solution.status {
        SolverStatus::Solved => QpStatus::Solved,
        SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::Infeasible
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
        _ => QpStatus::NumericalError,
    };
    let iterations = solver.info.iterations;
    if !status.is_solved() {
        return Smoothed {
            points: points.to_vec(),
            status,
            iterations,
        };
    }
    let x = &solver.solution.x;
    let mut out: Vec<[f32; 2]> = (0..n)
        .map(|k| [x[2 * k] as f32, x[2 * k + 1] as f32])
        .collect();
    // Endpoints exactly as given (the solver meets them to ~1e-9).
    out[0] = points[0];
    out[n - 1] = points[n - 1];
    Smoothed {
        points: out,
        status,
        iterations,
    }
}

/// Half-width of each point's box, m: the corridor's clearance less the margin and half a
/// cell's diagonal, over sqrt 2 (the box inside the clearance circle), within the map and
/// `max_shift_m`.
fn box_bounds(points: &[[f32; 2]], clearance_m: &Grid<f32>, sp: &SmoothParams) -> Vec<f64> {
    let half_diag = clearance_m.cell_m * std::f32::consts::FRAC_1_SQRT_2;
    let [x0, y0, x1, y1] = clearance_m.extent_w();
    points
        .iter()
        .map(|&p| {
            let c = clearance_m
                .cell_of(p)
                .map(|(i, j)| *clearance_m.at(i, j))
                .unwrap_or(0.0);
            let free = (c - sp.margin_m - half_diag) * std::f32::consts::FRAC_1_SQRT_2;
            // The box also stays on the map (one reaching past the edge let the QP move points
            // off it, and the rollouts refused the path). No margin here: how close to the
            // edge a rover may drive is the rollout's call (an `off-map` outcome).
            let edge = (p[0] - x0).min(x1 - p[0]).min(p[1] - y0).min(y1 - p[1]) - 1e-3;
            free.min(edge).min(sp.max_shift_m) as f64
        })
        .collect()
}

/// The objective 1/2 x'Px + q'x of `|x - p|^2 + lambda |D x|^2` (D: second differences),
/// P upper-triangular, x interleaved (x0, y0, x1, ...), built column by column: P is banded,
/// each variable couples to its own axis two points either side.
fn objective(n: usize, smoothness: f64) -> CscMatrix<f64> {
    let nv = 2 * n;
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], vec![], vec![]);
    for col in 0..nv {
        let (b, ax) = (col / 2, col % 2);
        for a in b.saturating_sub(2)..=b {
            let v = 2.0 * smoothness * dtd(n, a, b) + if a == b { 2.0 } else { 0.0 };
            if v != 0.0 {
                rowval.push(2 * a + ax);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nv, nv, colptr, rowval, nzval)
}

/// The objective's linear term q = -2 p.
fn linear_term(points: &[[f32; 2]]) -> Vec<f64> {
    points
        .iter()
        .flat_map(|p| [-2.0 * p[0] as f64, -2.0 * p[1] as f64])
        .collect()
}

/// Constraints A x + s = b: the endpoints fixed (4 equalities: x0, y0, then the last point's),
/// then each interior point within its box (4 inequalities: x <= p + b, -x <= -(p - b), the
/// same for y). A depends on the point count only, built column by column.
fn constraints_matrix(n: usize) -> CscMatrix<f64> {
    let rows = 4 + 4 * (n - 2);
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], vec![], vec![]);
    for col in 0..2 * n {
        let (k, ax) = (col / 2, col % 2);
        if k == 0 || k == n - 1 {
            rowval.push(if k == 0 { ax } else { 2 + ax });
            nzval.push(1.0);
        } else {
            let r = 4 + 4 * (k - 1) + 2 * ax;
            rowval.extend([r, r + 1]);
            nzval.extend([1.0, -1.0]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, 2 * n, colptr, rowval, nzval)
}

/// The right-hand side b of [`constraints_matrix`] for `points` and their box half-widths.
fn constraints_rhs(points: &[[f32; 2]], bounds: &[f64]) -> Vec<f64> {
    let n = points.len();
    let mut b = vec![0.0; 4 + 4 * (n - 2)];
    for ax in 0..2 {
        b[ax] = points[0][ax] as f64;
        b[2 + ax] = points[n - 1][ax] as f64;
    }
    for k in 1..n - 1 {
        for ax in 0..2 {
            let r = 4 + 4 * (k - 1) + 2 * ax;
            let c = points[k][ax] as f64;
            (b[r], b[r + 1]) = (c + bounds[k], -(c - bounds[k]));
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::roughness;

    fn zigzag(n: usize) -> Vec<[f32; 2]> {
        (0..n)
            .map(|k| [k as f32 * 0.2, if k % 2 == 0 { 0.05 } else { -0.05 } + 5.0])
            .collect()
    }

    /// A thread's cached solver gives a path the same bits whatever it solved before (the
    /// plan's determinism across threads and machines rests on this).
    #[test]
    fn a_result_does_not_depend_on_what_the_solver_solved_before() {
        let free = Grid::filled(100, 100, 0.1, [0.0, 0.0], f32::INFINITY);
        let a = zigzag(30);
        let b: Vec<[f32; 2]> = a.iter().map(|p| [p[0], 10.0 - 0.7 * p[1]]).collect();
        let sp = SmoothParams::default();
        let bounds = box_bounds(&a, &free, &sp);
        let first = smooth_clarabel(&a, &bounds, &sp);
        let other = smooth_clarabel(&b, &bounds, &sp);
        let again = smooth_clarabel(&a, &bounds, &sp);
        assert_eq!(first.status, QpStatus::Solved);
        assert_ne!(first.points, other.points);
        assert_eq!(first.points, again.points);
        assert_eq!(first.iterations, again.iterations);
        // And on a thread that never saw `a` before.
        let fresh = std::thread::spawn(move || smooth_clarabel(&a, &bounds, &sp).points)
            .join()
            .unwrap();
        assert_eq!(first.points, fresh);
    }

    #[test]
    fn smooths_inside_the_corridor() {
        let free = Grid::filled(100, 100, 0.1, [0.0, 0.0], f32::INFINITY);
        let p = zigzag(40);
        let s = smooth(&p, &free, &SmoothParams::default());
        assert_eq!(s.status, QpStatus::Solved);
        assert_eq!(s.points[0], p[0]);
        assert_eq!(s.points[39], p[39]);
        assert!(roughness(&s.points) < roughness(&p) * 0.1);
        for (a, b) in s.points.iter().zip(&p) {
            assert!((a[0] - b[0]).abs() <= 1.0 + 1e-4 && (a[1] - b[1]).abs() <= 1.0 + 1e-4);
        }
    }

    /// The banded P built column by column is the objective's Hessian: x'Px / 2 equals
    /// `|x|^2 + lambda |D x|^2` summed straight from the second differences, for random x.
    #[test]
    fn the_objective_matrix_is_the_smoothing_objective() {
        let pts = zigzag(9);
        let lambda = 3.5;
        let pmat = objective(pts.len(), lambda);
        let x: Vec<f64> = (0..18)
            .map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.3)
            .collect();
        // Upper triangle stored: x'Px = sum_diag + 2 sum_offdiag.
        let mut quad = 0.0;
        for col in 0..18 {
            for k in pmat.colptr[col]..pmat.colptr[col + 1] {
                let (row, v) = (pmat.rowval[k], pmat.nzval[k]);
                quad += v * x[row] * x[col] * if row == col { 1.0 } else { 2.0 };
            }
        }
        let mut want: f64 = x.iter().map(|v| v * v).sum();
        for ax in 0..2 {
            for r in 1..8 {
                let d = x[2 * (r - 1) + ax] - 2.0 * x[2 * r + ax] + x[2 * (r + 1) + ax];
                want += lambda * d * d;
            }
        }
        assert!(
            (quad / 2.0 - want).abs() < 1e-9 * want,
            "{} vs {want}",
            quad / 2.0
        );
        // And the constraints: A x against the endpoints and the boxes.
        let bounds = vec![0.25; 9];
        let (amat, b) = (
            constraints_matrix(pts.len()),
            constraints_rhs(&pts, &bounds),
        );
        let mut ax = vec![0.0; b.len()];
        for col in 0..18 {
            for k in amat.colptr[col]..amat.colptr[col + 1] {
                ax[amat.rowval[k]] += amat.nzval[k] * x[col];
            }
        }
        assert_eq!(&ax[..4], &[x[0], x[1], x[16], x[17]]);
        assert_eq!((ax[4], ax[5], ax[6]), (x[2], -x[2], x[3]));
        assert_eq!(b[4], pts[1][0] as f64 + 0.25);
        assert_eq!(b[5], -(pts[1][0] as f64 - 0.25));
    }

    /// The banded active-set solution is Clarabel's, an independent interior-point solver of
    /// the same QP in its general form, to Clarabel's tolerance: free, partly boxed and
    /// tightly boxed paths; the objective summed straight from the definition.
    #[test]
    fn the_banded_solver_agrees_with_clarabel() {
        let sp = SmoothParams::default();
        let mut active_seen = 0;
        for (case, n) in [(0, 12), (1, 40), (2, 90), (3, 200)] {
            let p: Vec<[f32; 2]> = (0..n)
                .map(|k| {
                    let w = ((k * 7919 + case * 31) % 17) as f32 / 17.0 - 0.5;
                    [
                        k as f32 * 0.1 + 0.3 * w,
                        5.0 + 0.4 * w + 0.002 * (k * k) as f32,
                    ]
                })
                .collect();
            for width in [2.0, 0.1, 0.02] {
                let bounds: Vec<f64> = (0..n)
                    .map(|k| width * (0.5 + ((k * 13) % 7) as f64 / 7.0))
                    .collect();
                let banded = smooth_banded(&p, &bounds, &sp).expect("converged");
                // Clarabel on a fresh solver at 1e-10 (the planner's 1e-6 stops up to 0.7 mm
                // short of the optimum on tight boxes).
                let cones = [ZeroConeT(4), NonnegativeConeT(4 * (n - 2))];
                let mut solver = DefaultSolver::new(
                    &objective(n, sp.smoothness),
                    &linear_term(&p),
                    &constraints_matrix(n),
                    &constraints_rhs(&p, &bounds),
                    &cones,
                    settings(1e-10),
                )
                .unwrap();
                solver.solve();
                let ipm = read_solution(&solver, &p);
                assert!(banded.status.is_solved() && ipm.status.is_solved());
                let mut worst = 0.0f32;
                for (k, (a, b)) in banded.points.iter().zip(&ipm.points).enumerate() {
                    for ax in 0..2 {
                        worst = worst.max((a[ax] - b[ax]).abs());
                        let off = (a[ax] - p[k][ax]).abs() as f64;
                        // (within the f32 rounding of the coordinate)
                        let ulp = 1e-6 + 2e-7 * p[k][ax].abs() as f64;
                        assert!(
                            off <= bounds[k] + ulp,
                            "case {case} point {k} outside its box"
                        );
                        if k > 0 && k < n - 1 && (off - bounds[k]).abs() < ulp {
                            active_seen += 1;
                        }
                    }
                }
                let f = |pts: &[[f32; 2]]| {
                    let mut f = 0.0f64;
                    for ax in 0..2 {
                        for k in 0..n {
                            let d = pts[k][ax] as f64 - p[k][ax] as f64;
                            f += d * d;
                        }
                        for r in 1..n - 1 {
                            let d = pts[r - 1][ax] as f64 - 2.0 * pts[r][ax] as f64
                                + pts[r + 1][ax] as f64;
                            f += sp.smoothness * d * d;
                        }
                    }
                    f
                };
                let (fb, fi) = (f(&banded.points), f(&ipm.points));
                assert!(
                    (fb - fi).abs() <= 1e-7 * fi,
                    "case {case} width {width}: {fb} vs {fi}"
                );
                assert!(
                    worst < 2e-5,
                    "case {case} n {n} width {width}: off by {worst} m"
                );
            }
        }
        assert!(active_seen > 20, "the cases hold few bounds: {active_seen}");
    }

    /// A long path in a narrow corridor holds most of its bounds and still converges on the
    /// band (no Clarabel fallback), each bound taken about once.
    #[test]
    fn a_narrow_corridor_converges_on_the_band() {
        let narrow = Grid::filled(200, 200, 0.1, [0.0, 0.0], 0.45f32);
        let p: Vec<[f32; 2]> = (0..400)
            .map(|k| [1.0 + k as f32 * 0.045, 10.0 + 0.3 * (k as f32 * 0.7).sin()])
            .collect();
        let sp = SmoothParams::default();
        let bounds = box_bounds(&p, &narrow, &sp);
        let s = smooth_banded(&p, &bounds, &sp).expect("converged on the band");
        assert_eq!(s.status, QpStatus::Solved);
        assert!(
            s.iterations > 100 && s.iterations < 2 * 400,
            "{}",
            s.iterations
        );
    }

    #[test]
    fn infeasible_corridor_is_a_status() {
        let tight = Grid::filled(100, 100, 0.1, [0.0, 0.0], 0.05f32);
        let p = zigzag(10);
        let s = smooth(&p, &tight, &SmoothParams::default());
        assert_eq!(s.status, QpStatus::Infeasible);
        assert_eq!(s.points, p);
    }
}
