//! Points and poses on the command line: `X,Y` metres, `X,Y,DEG` poses and `X0,Y0,X1,Y1`
//! windows, each a parser that names what it expected.

use std::str::FromStr;

/// A world point given as `X,Y` in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point(pub [f64; 2]);

impl Point {
    /// As the terrain's local metres (f32, the grid's precision).
    pub fn m(&self) -> [f32; 2] {
        [self.0[0] as f32, self.0[1] as f32]
    }
}

impl FromStr for Point {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (x, y) = s
            .split_once(',')
            .ok_or_else(|| format!("expected X,Y in metres, got `{s}`"))?;
        let p = |v: &str| -> Result<f64, String> {
            let f: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("`{v}` is not a number"))?;
            if f.is_finite() {
                Ok(f)
            } else {
                Err(format!("`{v}` is not finite"))
            }
        };
        let (x, y) = (p(x)?, p(y)?);
        if x.abs() > f32::MAX as f64 || y.abs() > f32::MAX as f64 {
            return Err(format!("`{s}` is out of range"));
        }
        Ok(Point([x, y]))
    }
}

/// The farthest a pose may be from the yard's origin, m (a yard, or a DEM's local frame, is
/// at most a few hundred kilometres across).
pub const MAX_POSE_M: f64 = 1e6;

/// A pose given as `X,Y,DEG`: metres and a heading in degrees (`--start`, `--yard-offset`),
/// within [`MAX_POSE_M`] and one turn either way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseArg(pub hfta::pose::Pose2);

impl FromStr for PoseArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("expected X,Y,DEG (three numbers), got `{s}`"))?;
        match v[..] {
            [x, y, deg]
                if v.iter().all(|x| x.is_finite())
                    && x.abs().max(y.abs()) <= MAX_POSE_M
                    && deg.abs() <= 360.0 =>
            {
                Ok(Self(hfta::pose::Pose2 {
                    x_m: x,
                    y_m: y,
                    yaw_rad: deg.to_radians(),
                }))
            }
            _ => Err(format!(
                "expected X,Y,DEG: metres within +-{MAX_POSE_M:e} and degrees within +-360, got `{s}`"
            )),
        }
    }
}

/// `X0,Y0,X1,Y1`: four finite numbers.
pub fn window(s: &str) -> Result<[f64; 4], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{x}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match v[..] {
        [a, b, c, d] if v.iter().all(|x| x.is_finite()) => Ok([a, b, c, d]),
        _ => Err(format!(
            "expected X0,Y0,X1,Y1 (four finite numbers), got `{s}`"
        )),
    }
}

/// `X0,Y0,X1,Y1` of a yard (`--yard`, metres in the yard frame): a [`window`] within
/// [`MAX_POSE_M`] of the origin, X0 < X1 and Y0 < Y1 (a yard of 1e30 m was accepted, and the
/// view was made to hold it).
pub fn yard_extent(s: &str) -> Result<[f64; 4], String> {
    let [x0, y0, x1, y1] = window(s)?;
    if [x0, y0, x1, y1].iter().all(|v| v.abs() <= MAX_POSE_M) && x0 < x1 && y0 < y1 {
        Ok([x0, y0, x1, y1])
    } else {
        Err(format!(
            "expected X0,Y0,X1,Y1: metres within +-{MAX_POSE_M:e}, X0 < X1 and Y0 < Y1, got `{s}`"
        ))
    }
}
