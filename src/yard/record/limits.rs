//! What a drive's recorded numbers may be: each quantity of the drive log and the metrics
//! JSON has a range a drive can produce, checked when the files are read back, so a log of
//! NaN, infinities or 1e300 is an error naming the file, the line or field and the range
//! instead of a table of nonsense or a figure that never finishes drawing.

/// A kind of recorded quantity, with the range a drive can produce.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Run time, s: from 0 to [`MAX_RUN_S`].
    Time,
    /// A position in the yard frame, m: within [`MAX_YARD_M`] of the origin.
    Position,
    /// A distance or length, m: from 0 to twice [`MAX_YARD_M`].
    Distance,
    /// A signed displacement (a slip vector's component), m.
    Displacement,
    /// A heading, rad: within [`MAX_HEADING_RAD`] (an unwrapped heading may pass +-pi).
    Heading,
    /// An angle wrapped to +-pi, rad (written to 4 decimals, so up to 3.1416).
    Wrapped,
    /// A speed, either sign, m/s: within [`MAX_SPEED_MPS`].
    Speed,
    /// A yaw rate, either sign, rad/s: within [`MAX_YAW_RATE_RPS`].
    YawRate,
    /// A path error integrated over time, m s: from 0 to twice [`MAX_YARD_M`] times
    /// [`MAX_RUN_S`].
    ErrorTime,
    /// Energy, J: within [`MAX_ENERGY_J`], either sign (a robot may regenerate).
    Energy,
}

/// The farthest a recorded pose may be from the yard's origin, m (as `--start` and
/// `--yard-offset` allow).
pub const MAX_YARD_M: f64 = 1e6;
/// The longest run, s (a week: longer than any time budget hfta gives a drive).
pub const MAX_RUN_S: f64 = 7.0 * 86_400.0;
/// The largest speed any ground rover records, m/s (the P3-AT tops out at 0.7).
pub const MAX_SPEED_MPS: f64 = 100.0;
/// The largest yaw rate recorded, rad/s.
pub const MAX_YAW_RATE_RPS: f64 = 100.0;
/// The largest heading recorded, rad (a thousand turns unwrapped).
pub const MAX_HEADING_RAD: f64 = 2000.0 * std::f64::consts::PI;
/// The largest magnitude of a wrapped angle, rad: pi and a little more, so that pi written to
/// 4 decimals (3.1416) is in range.
pub const WRAPPED_MAX_RAD: f64 = std::f64::consts::PI + 1e-5;
/// The most energy recorded, J.
pub const MAX_ENERGY_J: f64 = 1e12;

impl Quantity {
    /// The closed range of the quantity.
    pub fn range(self) -> (f64, f64) {
        match self {
            Self::Time => (0.0, MAX_RUN_S),
            Self::Position => (-MAX_YARD_M, MAX_YARD_M),
            Self::Distance => (0.0, 2.0 * MAX_YARD_M),
            Self::Displacement => (-2.0 * MAX_YARD_M, 2.0 * MAX_YARD_M),
            Self::Heading => (-MAX_HEADING_RAD, MAX_HEADING_RAD),
            // Within pi, with room for the rounding of a logged angle.
            Self::Wrapped => (-WRAPPED_MAX_RAD, WRAPPED_MAX_RAD),
            Self::Speed => (-MAX_SPEED_MPS, MAX_SPEED_MPS),
            Self::YawRate => (-MAX_YAW_RATE_RPS, MAX_YAW_RATE_RPS),
            Self::ErrorTime => (0.0, 2.0 * MAX_YARD_M * MAX_RUN_S),
            Self::Energy => (-MAX_ENERGY_J, MAX_ENERGY_J),
        }
    }

    /// `v` if it is finite and in range, else what was expected (`a time in s from 0 to
    /// 604800, got inf`).
    pub fn check(self, v: f64) -> Result<f64, String> {
        let (lo, hi) = self.range();
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(format!(
                "{} from {lo} to {hi}, got {}",
                self.what(),
                crate::io::shown(v)
            ))
        }
    }

    fn what(self) -> &'static str {
        match self {
            Self::Time => "a time in s",
            Self::Position => "a position in m",
            Self::Distance => "a distance in m",
            Self::Displacement => "a displacement in m",
            Self::Heading => "a heading in rad",
            Self::Wrapped => "an angle in rad",
            Self::Speed => "a speed in m/s",
            Self::YawRate => "a yaw rate in rad/s",
            Self::ErrorTime => "a path error over time in m s",
            Self::Energy => "an energy in J",
        }
    }
}
