//! The planar pose of the rover, and angle wrapping, for the yard runtime and its tools. (The
//! kernels keep their own f32 state, laid out for the GPU: `rollout::kernel::types::State`.)

use serde::{Deserialize, Serialize};

/// A pose in a world frame (the yard's or the terrain's): position in metres, heading in
/// radians counter-clockwise from +x.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub yaw_rad: f64,
}

impl Pose2 {
    /// Standing at the first point of `pts` (two or more), facing its second: a drive's
    /// odometry origin.
    pub fn start_of(pts: &[[f64; 2]]) -> Self {
        Self {
            x_m: pts[0][0],
            y_m: pts[0][1],
            yaw_rad: (pts[1][1] - pts[0][1]).atan2(pts[1][0] - pts[0][0]),
        }
    }

    /// From `[x m, y m, yaw rad]`.
    pub fn from_array(p: [f64; 3]) -> Self {
        Self {
            x_m: p[0],
            y_m: p[1],
            yaw_rad: p[2],
        }
    }

    /// As `[x m, y m, yaw rad]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.x_m, self.y_m, self.yaw_rad]
    }

    /// The pose that `local` (a pose in this pose's frame) is in the world frame.
    pub fn compose(self, local: Pose2) -> Pose2 {
        let (c, s) = (self.yaw_rad.cos(), self.yaw_rad.sin());
        Pose2 {
            x_m: self.x_m + c * local.x_m - s * local.y_m,
            y_m: self.y_m + s * local.x_m + c * local.y_m,
            yaw_rad: self.yaw_rad + local.yaw_rad,
        }
    }

    /// Standing `along_m` along the polyline `points` (at least two points): at its first
    /// vertex that far along or farther (at most the last but one), facing the next; with that
    /// vertex's index, where the path ahead starts.
    ///
    /// ```
    /// use hfta::pose::Pose2;
    ///
    /// let (p, k) = Pose2::along(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 2.0]], 1.0);
    /// assert_eq!((p.x_m, p.y_m, k), (1.0, 0.0, 1));
    /// assert!((p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    /// // Past the end it stands on the last segment.
    /// assert_eq!(Pose2::along(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 9.0).1, 1);
    /// ```
    pub fn along(points: &[[f32; 2]], along_m: f64) -> (Self, usize) {
        let mut k = 0;
        let mut d = 0.0;
        while k + 2 < points.len() && d < along_m {
            let (a, b) = (points[k], points[k + 1]);
            d += ((b[0] - a[0]) as f64).hypot((b[1] - a[1]) as f64);
            k += 1;
        }
        let (a, b) = (points[k], points[k + 1]);
        let pose = Self {
            x_m: a[0] as f64,
            y_m: a[1] as f64,
            yaw_rad: ((b[1] - a[1]) as f64).atan2((b[0] - a[0]) as f64),
        };
        (pose, k)
    }

    /// Where the point `local_m` (in this pose's frame) is in the world frame, m.
    pub fn apply(self, local_m: [f64; 2]) -> [f64; 2] {
        let p = self.compose(Pose2 {
            x_m: local_m[0],
            y_m: local_m[1],
            yaw_rad: 0.0,
        });
        [p.x_m, p.y_m]
    }
}

/// Wrap an angle to [-pi, pi), rad.
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn composing_moves_and_turns_in_the_parent_frame() {
        let base = Pose2 {
            x_m: 1.0,
            y_m: 2.0,
            yaw_rad: FRAC_PI_2,
        };
        let p = base.compose(Pose2 {
            x_m: 0.5,
            y_m: 0.0,
            yaw_rad: 0.25,
        });
        assert!((p.x_m - 1.0).abs() < 1e-12 && (p.y_m - 2.5).abs() < 1e-12);
        assert!((p.yaw_rad - (FRAC_PI_2 + 0.25)).abs() < 1e-12);
        assert_eq!(Pose2::from_array(p.to_array()), p);
    }

    #[test]
    fn wrapping_lands_in_half_open_pi() {
        for (a, w) in [
            (3.0 * PI, -PI),
            (-PI, -PI),
            (PI, -PI),
            (0.5, 0.5),
            (-7.0, -7.0 + 2.0 * PI),
        ] {
            assert!(
                (wrap_angle(a) - w).abs() < 1e-12,
                "{a} -> {}",
                wrap_angle(a)
            );
        }
    }
}
