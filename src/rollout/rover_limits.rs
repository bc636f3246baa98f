//! What a rover may be: each number of a rover file in a range a ground vehicle has, wide
//! enough for every rover hfta ships (P3-AT, Rocky 8, the Husky of `rovers/`) and for the
//! vehicles terramechanics is written for (Wong, *Theory of Ground Vehicles*, 3rd ed., ch. 2
//! and 4: wheels of a few centimetres to about a metre and a half in radius, vehicles from a
//! few kilograms to tens of tonnes), and wheels placed so the rover stands on them: no two in
//! one place, not all on one line. "Positive and finite" alone let a 1e-30 kg rover "reach"
//! every goal and left a rover on collinear wheels to fail every candidate unexplained.

use std::path::Path;

use crate::io::InputError;

/// The range of one of [`FIELDS`] and its unit.
struct Range {
    lo: f32,
    hi: f32,
    unit: &'static str,
}

const fn range(lo: f32, hi: f32, unit: &'static str) -> Range {
    Range { lo, hi, unit }
}

/// The ranged fields, in the order [`check`] takes their values.
pub const FIELDS: [&str; 8] = [
    "mass_kg",
    "cg_height_m",
    "yaw_inertia_kgm2",
    "wheel_radius_m",
    "wheel_width_m",
    "max_speed_mps",
    "max_yaw_rate_dps",
    "motor_tau_s",
];

/// Their ranges, in [`FIELDS`] order.
const RANGES: [Range; 8] = [
    range(0.1, 100_000.0, "kg"),
    range(0.005, 5.0, "m"),
    range(1e-4, 1e7, "kg m^2"),
    range(0.01, 2.0, "m"),
    range(0.005, 2.0, "m"),
    range(0.01, 50.0, "m/s"),
    range(1.0, 3600.0, "deg/s"),
    range(0.001, 10.0, "s"),
];

/// How far a wheel may be from the body's origin, m (either axis).
pub const MAX_WHEEL_OFFSET_M: f32 = 20.0;

/// The narrowest wheel layout accepted, as the ratio of its lesser to its greater spread
/// (the eigenvalues of the wheels' scatter): under 1e-4, a footprint 1% as wide as it is
/// long, the wheels stand on one line and the ground's roll cannot be fitted to them.
pub const MIN_SPREAD_RATIO: f64 = 1e-4;

/// Check a rover's numbers (`values`, in [`FIELDS`] order) and its wheels (`wheels_b`,
/// `wheel_width_m`); errors name `path`, the field, the value and the range.
pub fn check(
    values: [f32; 8],
    wheels_b: &[[f32; 2]],
    wheel_width_m: f32,
    path: &Path,
) -> Result<(), InputError> {
    for ((g, field), v) in RANGES.iter().zip(FIELDS).zip(values) {
        if !(v >= g.lo && v <= g.hi) {
            return Err(InputError::field(
                path,
                field,
                format!(
                    "a number from {} to {} {}, got {}",
                    g.lo,
                    g.hi,
                    g.unit,
                    crate::io::shown(v)
                ),
            ));
        }
    }
    wheels(wheels_b, wheel_width_m, path)
}

/// The wheel layout: each wheel finite and within [`MAX_WHEEL_OFFSET_M`], no two closer than
/// a wheel's width (they would overlap), and not all on one line.
fn wheels(w: &[[f32; 2]], width_m: f32, path: &Path) -> Result<(), InputError> {
    let err = |field: String, msg: String| Err(InputError::field(path, field, msg));
    for (k, p) in w.iter().enumerate() {
        if !p.iter().all(|c| c.abs() <= MAX_WHEEL_OFFSET_M) {
            return err(
                format!("wheels_b[{k}]"),
                format!("x and y within {MAX_WHEEL_OFFSET_M} m of the body's origin, got {p:?}"),
            );
        }
    }
    for (i, a) in w.iter().enumerate() {
        for (j, b) in w.iter().enumerate().skip(i + 1) {
            let d = (a[0] - b[0]).hypot(a[1] - b[1]);
            if d < width_m {
                let what = if d == 0.0 {
                    "coincident"
                } else {
                    "overlapping"
                };
                return err(
                    format!("wheels_b[{j}]"),
                    format!(
                        "wheels {i} and {j} are {what}: {d} m apart, under the wheel width \
                         ({width_m} m)"
                    ),
                );
            }
        }
    }
    let n = w.len() as f64;
    let (mx, my) = w.iter().fold((0.0, 0.0), |(a, b), p| {
        (a + p[0] as f64 / n, b + p[1] as f64 / n)
    });
    let (mut sxx, mut syy, mut sxy) = (0.0f64, 0.0, 0.0);
    for p in w {
        let (dx, dy) = (p[0] as f64 - mx, p[1] as f64 - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // The scatter's eigenvalues, lesser over greater.
    let (tr, det) = (sxx + syy, sxx * syy - sxy * sxy);
    let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
    let (big, small) = (0.5 * tr + disc, 0.5 * tr - disc);
    if w.len() >= 2 && !(small > MIN_SPREAD_RATIO * big) {
        return err(
            "wheels_b".into(),
            format!(
                "wheels that are not all on one line (the ground's pitch and roll are fitted \
                 to them), got {w:?}: collinear"
            ),
        );
    }
    Ok(())
}
