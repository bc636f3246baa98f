//! The smoothing QP of one axis, solved on its band: a primal active-set method whose every
//! step is one banded LDL' solve.
//!
//! The smoothing objective of [`super::smooth`] does not couple the axes: per axis it is
//! `f(x) = lambda sum_r (x_{r-1} - 2 x_r + x_{r+1})^2 + sum_i (x_i - p_i)^2` with both ends
//! fixed and every interior `x_i` in `[lo_i, hi_i]`, a strictly convex QP whose Hessian
//! `H = 2 (lambda D'D + I)` is pentadiagonal. The primal active-set method (Nocedal and
//! Wright, *Numerical Optimization*, 2nd ed., Algorithm 16.3) starts at the feasible `x = p`
//! with no bound held; each iteration minimises `f` with the held variables at their bounds
//! (H restricted to the free variables is banded too: an O(n) factorization), steps toward
//! that minimiser until a bound blocks (which is then held), and at the minimiser releases the
//! held bound with the most negative multiplier, or stops when none is negative: the KKT
//! conditions hold. Smoothing paths, few bounds are ever active, and most paths take one
//! solve. A bounded number of iterations guards against cycling on degenerate bounds; the
//! caller then falls back to the interior-point solver.
#![allow(
    clippy::needless_range_loop,
    reason = "index loops follow the factorization's recurrences"
)]

/// How [`AxisQp::solve`] ended.
#[derive(Clone, Debug, PartialEq)]
pub enum AxisOutcome {
    /// The minimiser.
    Solved {
        /// The minimiser, ends included.
        x: Vec<f64>,
        /// Active-set iterations (banded solves) it took.
        iterations: u32,
    },
    /// Some `lo_i > hi_i`: no point satisfies the bounds.
    Infeasible,
    /// The iteration cap was reached.
    NotConverged,
}

/// The smoothing QP of one axis on `n` points: its Hessian (it depends on `n` and the
/// smoothness only, so one serves both axes of a path) and the factorization's workspace.
pub struct AxisQp {
    h: Band,
    work: Band,
}

impl AxisQp {
    /// The QP of `n` points (at least 3) with curvature weight `lambda`.
    pub fn new(n: usize, lambda: f64) -> Self {
        debug_assert!(n >= 3);
        Self {
            h: Band::hessian(n, lambda),
            work: Band::zeros(n),
        }
    }

    /// Minimise `lambda |D x|^2 + |x - p|^2` over `x` with `x_0 = p_0`, `x_{n-1} = p_{n-1}`
    /// and `lo_i <= x_i <= hi_i` for the interior points (`p`, `lo`, `hi` have the QP's `n`
    /// entries; the ends' bounds are ignored). At most `max_iter` active-set iterations.
    pub fn solve(&mut self, p: &[f64], lo: &[f64], hi: &[f64], max_iter: u32) -> AxisOutcome {
        let n = p.len();
        assert!(n == self.h.d0.len() && lo.len() == n && hi.len() == n);
        if (1..n - 1).any(|i| !(lo[i] <= hi[i])) {
            return AxisOutcome::Infeasible;
        }
        let (h, work) = (&self.h, &mut self.work);
        // Which variables are held: the ends always; a bound while it is active.
        let mut held = vec![false; n];
        (held[0], held[n - 1]) = (true, true);
        let mut x = p.to_vec();
        for i in 1..n - 1 {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
        let scale = p.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for iteration in 1..=max_iter {
            let target = work.minimiser(h, p, &x, &held);
            // Step toward the subproblem's minimiser until the first bound it would cross.
            let mut alpha = 1.0;
            let mut blocking = None;
            for i in 1..n - 1 {
                if held[i] {
                    continue;
                }
                let d = target[i] - x[i];
                let room = if d > 0.0 {
                    hi[i] - x[i]
                } else if d < 0.0 {
                    lo[i] - x[i]
                } else {
                    continue;
                };
                if room / d < alpha {
                    (alpha, blocking) = ((room / d).max(0.0), Some(i));
                }
            }
            if let Some(j) = blocking {
                for i in 1..n - 1 {
                    if !held[i] {
                        x[i] += alpha * (target[i] - x[i]);
                    }
                }
                x[j] = if target[j] > x[j] { hi[j] } else { lo[j] };
                held[j] = true;
                continue;
            }
            x = target;
            // Multipliers of the held bounds: the gradient H x - 2 p must push against the bound.
            let grad = h.times(&x);
            let mut worst = (0.0, None);
            for i in 1..n - 1 {
                if !held[i] {
                    continue;
                }
                let g = grad[i] - 2.0 * p[i];
                // At the lower bound the multiplier is g, at the upper one -g (lo = hi: either).
                let mu = if x[i] <= lo[i] { g } else { -g };
                let mu = if lo[i] == hi[i] { mu.abs() } else { mu };
                if mu < worst.0 - 1e-11 * scale {
                    worst = (mu, Some(i));
                }
            }
            match worst.1 {
                Some(i) => held[i] = false,
                None => {
                    return AxisOutcome::Solved {
                        x,
                        iterations: iteration,
                    };
                }
            }
        }
        AxisOutcome::NotConverged
    }
}

/// (D'D)[a][b] on `n` points, a <= b <= a + 2 (D: the second differences at the interior
/// points): the sum over the interior rows r (second differences at r - 1, r, r + 1) that
/// touch both.
pub(super) fn dtd(n: usize, a: usize, b: usize) -> f64 {
    let coef = [1.0, -2.0, 1.0];
    let (lo, hi) = (b.saturating_sub(1).max(1), (a + 1).min(n - 2));
    (lo..=hi).map(|r| coef[a + 1 - r] * coef[b + 1 - r]).sum()
}

/// A symmetric pentadiagonal matrix by its diagonals (`d1[i]` = entry (i, i+1), `d2[i]` =
/// (i, i+2)), or its LDL' factors in the same places.
struct Band {
    d0: Vec<f64>,
    d1: Vec<f64>,
    d2: Vec<f64>,
}

impl Band {
    fn zeros(n: usize) -> Self {
        Self {
            d0: vec![0.0; n],
            d1: vec![0.0; n],
            d2: vec![0.0; n],
        }
    }

    /// `H = 2 (lambda D'D + I)` of the smoothing objective on `n` points.
    fn hessian(n: usize, lambda: f64) -> Self {
        let mut h = Self::zeros(n);
        for a in 0..n {
            h.d0[a] = 2.0 * lambda * dtd(n, a, a) + 2.0;
            if a + 1 < n {
                h.d1[a] = 2.0 * lambda * dtd(n, a, a + 1);
            }
            if a + 2 < n {
                h.d2[a] = 2.0 * lambda * dtd(n, a, a + 2);
            }
        }
        h
    }

    /// `self * x`.
    fn times(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        (0..n)
            .map(|i| {
                let mut s = self.d0[i] * x[i];
                if i + 1 < n {
                    s += self.d1[i] * x[i + 1];
                }
                if i + 2 < n {
                    s += self.d2[i] * x[i + 2];
                }
                if i >= 1 {
                    s += self.d1[i - 1] * x[i - 1];
                }
                if i >= 2 {
                    s += self.d2[i - 2] * x[i - 2];
                }
                s
            })
            .collect()
    }

    /// The minimiser of `1/2 x'Hx - 2 p'x` with the `held` variables at their values in `x`:
    /// `H_FF x_F = 2 p_F - H_FH x_H`, written as the whole band with the held rows and
    /// columns replaced by the identity (still symmetric and banded), factored here as LDL'.
    fn minimiser(&mut self, h: &Band, p: &[f64], x: &[f64], held: &[bool]) -> Vec<f64> {
        let n = p.len();
        let mut rhs: Vec<f64> = (0..n)
            .map(|i| if held[i] { x[i] } else { 2.0 * p[i] })
            .collect();
        for i in 0..n {
            if held[i] {
                continue;
            }
            for (j, hij) in [
                (i.wrapping_sub(2), if i >= 2 { h.d2[i - 2] } else { 0.0 }),
                (i.wrapping_sub(1), if i >= 1 { h.d1[i - 1] } else { 0.0 }),
                (i + 1, if i + 1 < n { h.d1[i] } else { 0.0 }),
                (i + 2, if i + 2 < n { h.d2[i] } else { 0.0 }),
            ] {
                if j < n && held[j] {
                    rhs[i] -= hij * x[j];
                }
            }
        }
        // The reduced matrix's entries: (i, j) kept when both are free, identity rows else.
        let entry = |band: &[f64], i: usize, off: usize| {
            if held[i] || held[i + off] {
                0.0
            } else {
                band[i]
            }
        };
        // LDL' of a bandwidth-2 matrix: L(i, i-2), L(i, i-1) into d2[i-2], d1[i-1].
        for i in 0..n {
            let a0 = if held[i] { 1.0 } else { h.d0[i] };
            let l2 = if i >= 2 {
                entry(&h.d2, i - 2, 2) / self.d0[i - 2]
            } else {
                0.0
            };
            let l1 = if i >= 1 {
                let mut v = entry(&h.d1, i - 1, 1);
                if i >= 2 {
                    v -= l2 * self.d1[i - 2] * self.d0[i - 2];
                }
                v / self.d0[i - 1]
            } else {
                0.0
            };
            let mut d = a0;
            if i >= 1 {
                d -= l1 * l1 * self.d0[i - 1];
            }
            if i >= 2 {
                d -= l2 * l2 * self.d0[i - 2];
            }
            self.d0[i] = d;
            if i >= 1 {
                self.d1[i - 1] = l1;
            }
            if i >= 2 {
                self.d2[i - 2] = l2;
            }
        }
        // L z = rhs, then D, then L' x = y.
        for i in 1..n {
            rhs[i] -= self.d1[i - 1] * rhs[i - 1];
            if i >= 2 {
                rhs[i] -= self.d2[i - 2] * rhs[i - 2];
            }
        }
        for i in 0..n {
            rhs[i] /= self.d0[i];
        }
        for i in (0..n).rev() {
            if i + 1 < n {
                rhs[i] -= self.d1[i] * rhs[i + 1];
            }
            if i + 2 < n {
                rhs[i] -= self.d2[i] * rhs[i + 2];
            }
        }
        rhs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f(x) summed straight from the second differences.
    fn objective(p: &[f64], x: &[f64], lambda: f64) -> f64 {
        let n = p.len();
        let mut f: f64 = x.iter().zip(p).map(|(a, b)| (a - b) * (a - b)).sum();
        for r in 1..n - 1 {
            let d = x[r - 1] - 2.0 * x[r] + x[r + 1];
            f += lambda * d * d;
        }
        f
    }

    /// Unbounded, the minimiser solves (lambda D'D + I) x = p on the interior: its gradient
    /// there is zero, measured by finite differences of f itself.
    #[test]
    fn without_active_bounds_the_gradient_vanishes() {
        let n = 40;
        let p: Vec<f64> = (0..n)
            .map(|k| ((k * 7919 % 13) as f64 - 6.0) * 0.1)
            .collect();
        let wide = vec![1e9; n];
        let lo: Vec<f64> = p.iter().zip(&wide).map(|(a, b)| a - b).collect();
        let hi: Vec<f64> = p.iter().zip(&wide).map(|(a, b)| a + b).collect();
        let AxisOutcome::Solved { x, iterations } = AxisQp::new(n, 50.0).solve(&p, &lo, &hi, 100)
        else {
            panic!("not solved");
        };
        assert_eq!(iterations, 1);
        assert_eq!((x[0], x[n - 1]), (p[0], p[n - 1]));
        for i in 1..n - 1 {
            let e = 1e-6;
            let (mut a, mut b) = (x.clone(), x.clone());
            a[i] += e;
            b[i] -= e;
            let g = (objective(&p, &a, 50.0) - objective(&p, &b, 50.0)) / (2.0 * e);
            assert!(g.abs() < 1e-5, "point {i}: gradient {g}");
        }
    }

    /// With bounds active, no feasible perturbation lowers f (a KKT check by sampling), the
    /// bounds hold, and some are active.
    #[test]
    fn bounded_solutions_are_optimal_and_feasible() {
        let n = 30;
        let p: Vec<f64> = (0..n)
            .map(|k| if k % 2 == 0 { 0.3 } else { -0.3 } + (k as f64) * 0.05)
            .collect();
        let b: Vec<f64> = (0..n)
            .map(|k| 0.05 + 0.2 * ((k % 5) as f64) / 4.0)
            .collect();
        let lo: Vec<f64> = p.iter().zip(&b).map(|(a, b)| a - b).collect();
        let hi: Vec<f64> = p.iter().zip(&b).map(|(a, b)| a + b).collect();
        let AxisOutcome::Solved { x, iterations } = AxisQp::new(n, 20.0).solve(&p, &lo, &hi, 1000)
        else {
            panic!("not solved");
        };
        assert!(iterations > 1);
        let active = (1..n - 1)
            .filter(|&i| x[i] == lo[i] || x[i] == hi[i])
            .count();
        assert!(active > 3, "{active} active");
        let f0 = objective(&p, &x, 20.0);
        for i in 1..n - 1 {
            assert!(x[i] >= lo[i] && x[i] <= hi[i]);
            for step in [1e-4, -1e-4] {
                let mut y = x.clone();
                y[i] = (y[i] + step).clamp(lo[i], hi[i]);
                assert!(
                    objective(&p, &y, 20.0) >= f0 - 1e-12,
                    "point {i} step {step}"
                );
            }
        }
    }

    #[test]
    fn crossed_bounds_are_infeasible() {
        let p = vec![0.0; 5];
        let (lo, hi) = (vec![0.1; 5], vec![-0.1; 5]);
        assert_eq!(
            AxisQp::new(5, 1.0).solve(&p, &lo, &hi, 10),
            AxisOutcome::Infeasible
        );
    }
}
