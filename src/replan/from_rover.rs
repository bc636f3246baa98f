//! Paths as the rover stands: every path a re-ranking rolls out, fresh or the remainder, is
//! led in from behind the rover along its heading, and fresh candidates that start too far
//! off that heading are not the rover's to take.

/// How far behind the rover a rolled-out path starts, along its heading, m: a path's rollout
/// starts facing its first segment, so this makes every path of a re-ranking, fresh or the
/// remainder, start as the rover stands and pay for turning onto it.
pub const LEAD_IN_M: f64 = 0.15;

/// `pts` (starting at the rover) led in from [`LEAD_IN_M`] behind `pose` along its heading.
pub fn led_in(pose: crate::pose::Pose2, pts: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let (s, c) = pose.yaw_rad.sin_cos();
    let behind = [
        (pose.x_m - LEAD_IN_M * c) as f32,
        (pose.y_m - LEAD_IN_M * s) as f32,
    ];
    std::iter::once(behind).chain(pts.iter().copied()).collect()
}

/// The heading of a path's first stretch (its first point to the first one 0.3 m away), rad.
pub fn start_heading(pts: &[[f32; 2]]) -> Option<f64> {
    let a = pts.first()?;
    let b = pts
        .iter()
        .find(|p| (p[0] - a[0]).hypot(p[1] - a[1]) > 0.3)
        .or(pts.last())?;
    Some(((b[1] - a[1]) as f64).atan2((b[0] - a[0]) as f64))
}

/// Whether `pts` starts within `max_turn_rad` of `pose`'s heading.
pub fn along_heading(pts: &[[f32; 2]], pose: crate::pose::Pose2, max_turn_rad: f64) -> bool {
    start_heading(pts)
        .is_some_and(|h| crate::pose::wrap_angle(h - pose.yaw_rad).abs() <= max_turn_rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose2;

    #[test]
    fn a_led_in_path_starts_behind_the_rover_facing_its_heading() {
        let pose = Pose2 {
            x_m: 2.0,
            y_m: 1.0,
            yaw_rad: std::f64::consts::FRAC_PI_2,
        };
        // The path turns right away east; the rollout must start facing north.
        let led = led_in(pose, &[[2.0, 1.0], [3.0, 1.0]]);
        assert_eq!(led.len(), 3);
        let [x, y, yaw] = crate::path::start_pose(&led);
        assert!((x - 2.0).abs() < 1e-6 && (y - (1.0 - LEAD_IN_M as f32)).abs() < 1e-6);
        assert!((yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-5, "{yaw}");
        assert!(
            (start_heading(&led[1..]).unwrap()).abs() < 1e-9,
            "the path itself heads east"
        );
    }
}
