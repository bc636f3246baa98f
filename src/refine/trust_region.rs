//! A trust region around the best shape found so far (Conn, Gould and Toint, "Trust-Region
//! Methods", SIAM 2000): a few shapes drawn close around it each iteration, the region halved
//! after an iteration in which it found nothing better, kept while it moves the best, and
//! started afresh around a best found elsewhere. The anytime plan rolls its draws out at the
//! plan's step directly: the coarse screen cannot rank such near neighbours.

use super::ShapeKde;
use crate::plan::perturb::Shape;

/// The smallest radius, as a share of the prior's amplitude.
const MIN_RADIUS: f32 = 1e-3;

/// The region's radius, as a share of the prior's amplitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrustRegion {
    first: f32,
    radius: f32,
}

/// Which candidate became the best in an iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Moved {
    /// None: the best stayed.
    Nothing,
    /// One of the region's draws.
    ByRegion,
    /// Another (the estimate's or the prior's draws).
    Elsewhere,
}

impl TrustRegion {
    /// A region of `first` (a share of the amplitude) around whatever the best is.
    pub fn new(first: f32) -> Self {
        Self {
            first,
            radius: first,
        }
    }

    /// The radius now, as a share of the amplitude.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// `n` seeded draws around `centre`, the standard deviation of every parameter the radius
    /// times `amplitude_m` (the detour left off where the centre has none).
    pub fn draws(&self, centre: Shape, amplitude_m: f32, n: usize, seed: u64) -> Vec<Shape> {
        ShapeKde::around(centre, self.radius * amplitude_m).sample(n, seed)
    }

    /// After an iteration: halved when the best stayed, kept when a draw of the region moved
    /// it, back to the first radius when the best moved elsewhere.
    pub fn update(&mut self, moved: Moved) {
        self.radius = match moved {
            Moved::Nothing => (0.5 * self.radius).max(MIN_RADIUS),
            Moved::ByRegion => self.radius,
            Moved::Elsewhere => self.first,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_region_halves_on_a_miss_and_restarts_around_a_new_best() {
        let mut r = TrustRegion::new(0.05);
        r.update(Moved::Nothing);
        r.update(Moved::Nothing);
        assert_eq!(r.radius(), 0.0125);
        r.update(Moved::ByRegion);
        assert_eq!(r.radius(), 0.0125);
        r.update(Moved::Elsewhere);
        assert_eq!(r.radius(), 0.05);
        for _ in 0..20 {
            r.update(Moved::Nothing);
        }
        assert_eq!(r.radius(), MIN_RADIUS);
        let c = Shape::from_array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]);
        let d = r.draws(c, 2.0, 1000, 3);
        let sd = (d.iter().map(|s| (s.detour_m - 0.5).powi(2)).sum::<f32>() / 1000.0).sqrt();
        assert!(
            (sd - 2e-3).abs() < 2e-4,
            "the radius is a share of the amplitude: {sd}"
        );
    }
}
