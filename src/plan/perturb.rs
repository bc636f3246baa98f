//! Candidate paths: seeded perturbations of the D* path.
//!
//! Each candidate `k > 0` displaces the base path sideways by a smooth field that vanishes at
//! both ends, `d(s) = sum_{m=1..3} a_m sin(m pi s)` with `a_m ~ U(-A, A) / m` (`s` is the
//! normalised arc length), and a share of them also take a detour: a raised-cosine bulge of
//! either sign around the stretch of the base path with the lowest goodness. A candidate that
//! touches a not-traversable cell (or leaves the map) is pulled back towards the base path by
//! halving its displacement; candidate 0 is the base path itself.
//!
//! A shape has three finer modes as well (`m = 4..6`, [`MODES`]), which the prior leaves at
//! zero: the one-shot plan samples the three coarse modes, and the refinement (`crate::refine`)
//! moves all six, polishing a path's bends at a scale the prior's draws do not reach.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::terrain::Grid;

/// Knobs of the perturbation.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PerturbParams {
    /// Number of candidates including the base path.
    pub count: usize,
    /// Seed; the same seed gives the same candidates.
    pub seed: u64,
    /// Largest lateral amplitude, metres; 0 means 15% of the path length, capped at
    /// [`auto_amplitude_cap_m`] (4 m on a yard, three cells on a coarse DEM).
    pub amplitude_m: f32,
    /// Share of candidates that take a detour around the worst stretch.
    pub detour_share: f32,
}

impl Default for PerturbParams {
    fn default() -> Self {
        Self {
            count: 64,
            seed: 1,
            amplitude_m: 0.0,
            detour_share: 0.3,
        }
    }
}

/// Sine modes of a shape's lateral displacement, `m = 1..=MODES`.
pub const MODES: usize = 6;

/// The modes the prior draws (`m = 1..=PRIOR_MODES`); the others start at zero and only the
/// refinement moves them.
pub const PRIOR_MODES: usize = 3;

/// One candidate's perturbation: the amplitudes of the sine modes of the lateral
/// displacement, and the signed height of the detour bulge (0: none), metres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    /// `a_m` of `sum_m a_m sin(m pi s)`, m = 1..=6 (the prior's draws: m <= 3).
    pub modes_m: [f32; MODES],
    /// Height of the raised-cosine detour around the worst stretch (sign: side).
    pub detour_m: f32,
}

impl Shape {
    /// Parameters of a shape: the modes and the detour.
    pub const DIM: usize = MODES + 1;

    /// The parameters as one vector (modes, then detour), for the refinement's distribution.
    pub fn to_array(self) -> [f32; Self::DIM] {
        std::array::from_fn(|k| match k {
            k if k < MODES => self.modes_m[k],
            _ => self.detour_m,
        })
    }
    /// From [`Self::to_array`]'s layout.
    pub fn from_array(v: [f32; Self::DIM]) -> Self {
        Self {
            modes_m: std::array::from_fn(|k| v[k]),
            detour_m: v[MODES],
        }
    }

    /// Every amplitude times `k`.
    pub fn scaled(self, k: f32) -> Self {
        Self::from_array(self.to_array().map(|v| v * k))
    }
}

/// The automatic amplitude's cap on a yard, m.
const YARD_CAP_M: f32 = 4.0;

/// The cap of the automatic amplitude on cells of `cell_m`: 4 m, or three cells where that is
/// more. A yard's 4 m spans its whole width; on a DEM of 74-233 m cells a 4 m detour of a 5 km
/// path never leaves the D* route's cells, so the candidates would all be one route, and three
/// cells let them take the neighbouring cells on either side.
pub fn auto_amplitude_cap_m(cell_m: f32) -> f32 {
    YARD_CAP_M.max(3.0 * cell_m)
}

/// The base path's frame for displacing it: arc length, normals, the amplitude scale and the
/// worst stretch (the lowest mean goodness over ~15% of the path) the detours bulge around.
#[derive(Clone, Debug)]
pub struct Frame {
    base: Vec<[f32; 2]>,
    s: Vec<f32>,
    total: f32,
    normals: Vec<[f32; 2]>,
    /// Largest lateral amplitude, m.
    pub amplitude_m: f32,
    worst_u: f32,
    half_u: f32,
}

impl Frame {
    /// The frame of `base` (resampled to a fine, even spacing) over `goodness`.
    pub fn new(base: &[[f32; 2]], goodness: &Grid<f32>, pp: &PerturbParams) -> Self {
        let n = base.len();
        let mut s = vec![0.0f32; n];
        for k in 1..n {
            s[k] = s[k - 1] + crate::path::dist(base[k - 1], base[k]);
        }
        let total = s.last().copied().unwrap_or(0.0).max(1e-6);
        // Where the cells set the cap, a D* route's corners are a cell's 45 deg turns, and a
        // detour of cells displaced along the normals at the corner folds over itself (the
        // offset of a corner by more than its radius): there the tangent is taken over the
        // cap's length either side, which rounds each corner to a radius above the cap. On a
        // yard, over the neighbouring points, as it always was.
        let cap = auto_amplitude_cap_m(goodness.cell_m);
        let step = total / (n.max(2) - 1) as f32;
        let h = match cap > YARD_CAP_M {
            true => ((cap / step).round() as usize).max(1),
            false => 1,
        };
        let normals: Vec<[f32; 2]> = (0..n)
            .map(|k| {
                let (a, b) = (base[k.saturating_sub(h)], base[(k + h).min(n - 1)]);
                let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
                let l = (tx * tx + ty * ty).sqrt().max(1e-9);
                [-ty / l, tx / l]
            })
            .collect();
        let amplitude_m = if pp.amplitude_m > 0.0 {
            pp.amplitude_m
        } else {
            (0.15 * total).min(cap)
        };
        let g_at = |p: [f32; 2]| {
            goodness
                .cell_of(p)
                .map(|(i, j)| *goodness.at(i, j))
                .unwrap_or(0.0)
        };
        let w = (n / 7).max(1);
        let gs: Vec<f32> = base.iter().map(|&p| g_at(p)).collect();
        let (mut worst_c, mut worst_g) = (n / 2, f32::INFINITY);
        for c in w..n.saturating_sub(w) {
            let m: f32 = gs[c - w..c + w].iter().sum::<f32>() / (2 * w) as f32;
            if m < worst_g {
                worst_g = m;
                worst_c = c;
            }
        }
        Self {
            base: base.to_vec(),
            worst_u: s[worst_c.min(n.saturating_sub(1))] / total,
            half_u: (2.0 * w as f32 / n as f32).max(0.1),
            s,
            total,
            normals,
            amplitude_m,
        }
    }

    /// The base path.
    pub fn base(&self) -> &[[f32; 2]] {
        &self.base
    }

    /// The base path displaced by `shape`; where that touches a blocked cell (`free` false at a
    /// point or a segment's midpoint) the displacement is halved until it does not, down to
    /// the base path itself. Also the shape the path took: `shape` scaled by what the
    /// pull-back left of it (zero for the base path).
    pub fn candidate(
        &self,
        shape: &Shape,
        free: &dyn Fn([f32; 2]) -> bool,
    ) -> (Vec<[f32; 2]>, Shape) {
        if self.base.len() < 3 {
            return (self.base.clone(), Shape::default());
        }
        let pi = std::f32::consts::PI;
        let disp: Vec<f32> = self
            .s
            .iter()
            .map(|&si| {
                let u = si / self.total;
                // Modes left at zero (the prior's finer ones) add nothing, not even a rounding.
                let mut d = 0.0;
                for (m, &a) in shape.modes_m.iter().enumerate() {
                    if a != 0.0 {
                        d += a * ((m + 1) as f32 * pi * u).sin();
                    }
                }
                let x = (u - self.worst_u) / self.half_u;
                if shape.detour_m != 0.0 && x.abs() < 1.0 {
                    d += shape.detour_m
                        * 0.5
                        * (1.0 + (pi * x).cos())
                        * (4.0 * u * (1.0 - u)).min(1.0);
                }
                d
            })
            .collect();
        let mut scale = 1.0f32;
        loop {
            let c: Vec<[f32; 2]> = (0..self.base.len())
                .map(|i| {
                    [
                        self.base[i][0] + self.normals[i][0] * disp[i] * scale,
                        self.base[i][1] + self.normals[i][1] * disp[i] * scale,
                    ]
                })
                .collect();
            let ok = c.iter().all(|&p| free(p))
                && c.windows(2)
                    .all(|w| free([(w[0][0] + w[1][0]) * 0.5, (w[0][1] + w[1][1]) * 0.5]));
            if ok {
                return (c, shape.scaled(scale));
            }
            scale *= 0.5;
            if scale < 0.01 {
                return (self.base.clone(), Shape::default());
            }
        }
    }
}

/// The seeded shapes of candidates `0..count` ([`prior`] of each).
pub fn shapes(frame: &Frame, pp: &PerturbParams) -> Vec<Shape> {
    (0..pp.count).map(|k| prior(frame, pp, k)).collect()
}

/// Candidate `k`'s draw from the prior: `k = 0` is the base path (no displacement); candidate
/// `k` draws `a_m ~ U(-A, A) / m` and, with probability `detour_share`, a detour of
/// `U(0.5, 1.5) A` on alternating sides. Each `k` has its own seeded stream, so the draws of
/// a larger plan extend those of a smaller one.
pub fn prior(frame: &Frame, pp: &PerturbParams, k: usize) -> Shape {
    if k == 0 {
        return Shape::default();
    }
    let amp = frame.amplitude_m;
    let mut rng = ChaCha8Rng::seed_from_u64(pp.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k as u64);
    let a: [f32; PRIOR_MODES] = [
        rng.random_range(-1.0..1.0),
        rng.random_range(-0.5..0.5),
        rng.random_range(-0.333..0.333),
    ];
    let detour = rng.random::<f32>() < pp.detour_share;
    let side = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
    let d_amp = rng.random_range(0.5f32..1.5) * amp * side;
    Shape {
        modes_m: std::array::from_fn(|m| a.get(m).map_or(0.0, |x| x * amp)),
        detour_m: if detour { d_amp } else { 0.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::path::resample;

    #[test]
    fn candidates_are_seeded_fixed_at_ends_and_free() {
        let g = Grid::filled(100, 100, 0.1, [0.0, 0.0], 1.0f32);
        let base = resample(&[[1.0, 5.0], [9.0, 5.0]], 0.1);
        // A blocked disc just above the line.
        let free = |p: [f32; 2]| {
            (p[0] - 5.0).powi(2) + (p[1] - 6.0).powi(2) > 0.64
                && p[0] > 0.0
                && p[1] > 0.0
                && p[0] < 10.0
                && p[1] < 10.0
        };
        let pp = PerturbParams {
            count: 40,
            seed: 3,
            ..Default::default()
        };
        let frame = Frame::new(&base, &g, &pp);
        let drawn = shapes(&frame, &pp);
        assert_eq!(drawn, shapes(&frame, &pp));
        assert_eq!(drawn.len(), 40);
        assert_eq!(drawn[0], Shape::default());
        let (a, took): (Vec<_>, Vec<_>) = drawn.iter().map(|s| frame.candidate(s, &free)).unzip();
        assert_eq!(a[0], base);
        let mut pulled_back = 0;
        for ((c, t), d) in a.iter().zip(&took).zip(&drawn) {
            assert_eq!(c[0], base[0]);
            assert!(crate::path::dist(*c.last().unwrap(), *base.last().unwrap()) < 1e-5);
            assert!(c.iter().all(|&p| free(p)));
            // The shape taken is the drawn one scaled down by halvings, and displaces the base
            // path onto the candidate with nothing in the way.
            let k = if d.modes_m[0] != 0.0 {
                t.modes_m[0] / d.modes_m[0]
            } else {
                1.0
            };
            assert!(
                k == 0.0 || (k.log2().round() - k.log2()).abs() < 1e-4,
                "{k}"
            );
            assert!(
                t.to_array()
                    .iter()
                    .zip(d.to_array())
                    .all(|(t, d)| (t - k * d).abs() < 1e-5)
            );
            pulled_back += (k < 1.0) as usize;
            let (again, same) = frame.candidate(t, &|_| true);
            assert_eq!(same, *t);
            assert!(
                again
                    .iter()
                    .zip(c)
                    .all(|(p, q)| crate::path::dist(*p, *q) < 1e-5)
            );
        }
        assert!(pulled_back > 0, "the disc pulls some candidates back");
        let distinct = a.iter().filter(|c| *c != &base).count();
        assert!(distinct > 30, "{distinct}");
    }

    #[test]
    fn the_finer_modes_are_the_refinement_s_alone_and_displace_as_their_sines() {
        let g = Grid::filled(100, 100, 0.1, [0.0, 0.0], 1.0f32);
        let base = resample(&[[1.0, 5.0], [9.0, 5.0]], 0.1);
        let pp = PerturbParams {
            count: 200,
            ..Default::default()
        };
        let frame = Frame::new(&base, &g, &pp);
        let drawn = shapes(&frame, &pp);
        assert!(drawn.iter().all(|s| s.modes_m[PRIOR_MODES..] == [0.0; 3]));
        assert!(drawn.iter().any(|s| s.modes_m[2] != 0.0));
        // Along +x the normal is +y: the path's y is 5 m plus the displacement, here
        // 0.3 sin(4 pi u) - 0.2 sin(6 pi u) at u = (x - 1) / 8.
        let mut sh = Shape::default();
        sh.modes_m[3] = 0.3;
        sh.modes_m[5] = -0.2;
        let (c, took) = frame.candidate(&sh, &|_| true);
        assert_eq!(took, sh);
        let pi = std::f64::consts::PI;
        for p in &c {
            let u = (p[0] as f64 - 1.0) / 8.0;
            let want = 5.0 + 0.3 * (4.0 * pi * u).sin() - 0.2 * (6.0 * pi * u).sin();
            assert!((p[1] as f64 - want).abs() < 2e-5, "{p:?}: {want}");
        }
    }

    /// Whether the candidate ever runs backwards along the route it was drawn around: a
    /// segment whose direction is more than 120 deg from the base's at that point (a fold
    /// of the offset curve is a stretch run the wrong way).
    fn doubles_back(c: &[[f32; 2]], base: &[[f32; 2]]) -> bool {
        (1..c.len() - 1).any(|i| {
            let (a, b) = (c[i - 1], c[i + 1]);
            let (p, q) = (base[i - 1], base[i + 1]);
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [q[0] - p[0], q[1] - p[1]]);
            let cos = (u[0] * v[0] + u[1] * v[1]) / (u[0].hypot(u[1]) * v[0].hypot(v[1]));
            cos < -0.5
        })
    }

    #[test]
    fn detours_on_coarse_cells_round_the_route_s_corners_instead_of_folding() {
        // A D* route on 200 m cells: east, a 45 deg step, north-east, east again; 6.4 km.
        let g = Grid::filled(40, 40, 200.0, [0.0, 0.0], 1.0f32);
        let route = [
            [300.0, 300.0],
            [2300.0, 300.0],
            [4300.0, 2300.0],
            [6300.0, 2300.0],
        ];
        let base = resample(&route, 0.25);
        let pp = PerturbParams {
            count: 32,
            seed: 7,
            ..Default::default()
        };
        let frame = Frame::new(&base, &g, &pp);
        // 15% of 6.4 km capped at three cells.
        assert_eq!(frame.amplitude_m, auto_amplitude_cap_m(200.0));
        assert_eq!(frame.amplitude_m, 600.0);
        let free = |_: [f32; 2]| true;
        for (k, sh) in shapes(&frame, &pp).iter().enumerate() {
            let (c, _) = frame.candidate(sh, &free);
            assert!(!doubles_back(&c, &base), "candidate {k} folds at a corner");
        }
        // The yard's rule at the same corners (normals over the neighbouring points) folds:
        // what the coarse cells' tangent window is for.
        let yard = Grid::filled(40, 40, 1.0, [0.0, 0.0], 1.0f32);
        let wide = PerturbParams {
            amplitude_m: 600.0,
            ..pp
        };
        let f = Frame::new(&base, &yard, &wide);
        let folded = shapes(&f, &wide)
            .iter()
            .filter(|sh| doubles_back(&f.candidate(sh, &free).0, &base))
            .count();
        assert!(folded > 0, "no fold to guard against");
        // Yard cells keep the 4 m cap.
        assert_eq!(auto_amplitude_cap_m(0.1), 4.0);
        assert_eq!(auto_amplitude_cap_m(1.0), 4.0);
    }
}
