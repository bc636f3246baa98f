//! Paths in the world frame: named path files, validation and resampling.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::io::{InputError, parse_json, read_text};

/// A path with a name, as shipped with a terrain or written by `hfta path`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NamedPath {
    /// Name, for example `path1`.
    pub name: String,
    /// Waypoints `[x, y]`, world frame, metres.
    pub points: Vec<[f32; 2]>,
}

impl NamedPath {
    /// `paths` named `{prefix}{first}`, `{prefix}{first + 1}`, ... (candidates, test paths).
    pub fn numbered(prefix: &str, first: usize, paths: &[Vec<[f32; 2]>]) -> Vec<NamedPath> {
        paths
            .iter()
            .enumerate()
            .map(|(k, p)| NamedPath {
                name: format!("{prefix}{}", first + k),
                points: p.clone(),
            })
            .collect()
    }
}

/// A JSON file of named paths: `{ "paths": [ { "name": ..., "points": [[x, y], ...] } ] }`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PathsFile {
    /// The paths.
    pub paths: Vec<NamedPath>,
}

/// Why a path cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// Fewer than two waypoints.
    #[error("path `{name}`: needs at least two waypoints, has {count}")]
    TooShort {
        /// Path name.
        name: String,
        /// Waypoints given.
        count: usize,
    },
    /// A waypoint is NaN or infinite.
    #[error("path `{name}`: waypoint {index} is not finite: {point:?}")]
    NotFinite {
        /// Path name.
        name: String,
        /// 0-based waypoint index.
        index: usize,
        /// The waypoint.
        point: [f32; 2],
    },
    /// Two consecutive waypoints coincide.
    #[error("path `{name}`: waypoints {index} and {} are the same point {point:?}", index + 1)]
    Duplicate {
        /// Path name.
        name: String,
        /// Index of the first of the pair.
        index: usize,
        /// The point.
        point: [f32; 2],
    },
    /// Resampled at the follower's spacing, the path would have more points than a path may.
    #[error(
        "path `{name}`: {length_m} m at the follower's {spacing_m} m spacing (a fifth of the carrot radius) is {points} points, more than the {MAX_POINTS} a path may have: use a larger carrot radius or a shorter path"
    )]
    TooManyPoints {
        /// Path name.
        name: String,
        /// Its length, m.
        length_m: f32,
        /// The spacing asked for, m.
        spacing_m: f32,
        /// The points it would take.
        points: f64,
    },
    /// A waypoint lies off the terrain.
    #[error("path `{name}`: waypoint {index} {point:?} is off the map {extent:?}")]
    OffMap {
        /// Path name.
        name: String,
        /// Waypoint index.
        index: usize,
        /// The point.
        point: [f32; 2],
        /// The terrain extent `[x0, y0, x1, y1]`.
        extent: [f32; 4],
    },
}

impl NamedPath {
    /// Check the path's own shape (length, finiteness, no repeated points) and, given a map
    /// extent, that every waypoint is on it.
    pub fn validate(&self, extent: Option<[f32; 4]>) -> Result<(), PathError> {
        let name = self.name.clone();
        if self.points.len() < 2 {
            return Err(PathError::TooShort {
                name,
                count: self.points.len(),
            });
        }
        for (index, p) in self.points.iter().enumerate() {
            if !p[0].is_finite() || !p[1].is_finite() {
                return Err(PathError::NotFinite {
                    name,
                    index,
                    point: *p,
                });
            }
            if let Some(e) = extent {
                if p[0] < e[0] || p[0] > e[2] || p[1] < e[1] || p[1] > e[3] {
                    return Err(PathError::OffMap {
                        name,
                        index,
                        point: *p,
                        extent: e,
                    });
                }
            }
        }
        for (index, w) in self.points.windows(2).enumerate() {
            if dist(w[0], w[1]) < 1e-6 {
                return Err(PathError::Duplicate {
                    name,
                    index,
                    point: w[0],
                });
            }
        }
        Ok(())
    }
}

impl PathsFile {
    /// Load and check a paths file (shape only; map checks come with the terrain).
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let text = read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parse paths JSON of either layout: `{"paths": [{"name", "points"}]}`, or the output of
    /// `hfta path` (`{"candidates": [{"index", "points"}, ...]}`, named `cand<index>`); `path`
    /// names the source in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, InputError> {
        #[derive(Deserialize)]
        struct Candidates {
            candidates: Vec<Candidate>,
        }
        #[derive(Deserialize)]
        struct Candidate {
            index: usize,
            points: Vec<[f32; 2]>,
        }
        // The layout by its top-level key; then the typed parse, whose errors carry the line.
        let is_candidates = serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| {
                v.as_object()
                    .map(|o| o.contains_key("candidates") && !o.contains_key("paths"))
            })
            .unwrap_or(false);
        let f = if is_candidates {
            let c: Candidates = parse_json(path, text)?;
            PathsFile {
                paths: c
                    .candidates
                    .into_iter()
                    .map(|c| NamedPath {
                        name: format!("cand{}", c.index),
                        points: c.points,
                    })
                    .collect(),
            }
        } else {
            parse_json::<PathsFile>(path, text)?
        };
        for (k, p) in f.paths.iter().enumerate() {
            p.validate(None)
                .map_err(|e| InputError::field(path, format!("paths[{k}]"), e.to_string()))?;
        }
        Ok(f)
    }

    /// `FILE[:NAME]` as the file and the name, if one is given (a `:` followed by a folder or
    /// a `.json` name is part of the file).
    pub fn split_spec(spec: &str) -> (&str, Option<&str>) {
        match spec.rsplit_once(':') {
            Some((f, n)) if !n.contains('/') && !n.ends_with(".json") => (f, Some(n)),
            _ => (spec, None),
        }
    }

    /// The file of a `FILE[:NAME]` spec.
    pub fn file_of(spec: &str) -> &Path {
        Path::new(Self::split_spec(spec).0)
    }

    /// One path of a paths file, named by `FILE:NAME` (or `FILE`: its first path).
    pub fn load_one(spec: &str) -> Result<NamedPath, InputError> {
        let (file, pick) = Self::split_spec(spec);
        let file = Path::new(file);
        let mut paths = Self::load(file)?.paths;
        let found = match pick {
            Some(n) => paths.iter().position(|p| p.name == n),
            None => (!paths.is_empty()).then_some(0),
        };
        match (found, pick) {
            (Some(k), _) => Ok(paths.swap_remove(k)),
            (None, Some(n)) => Err(InputError::field(
                file,
                "paths",
                format!(
                    "no path named `{n}` (it has {})",
                    paths
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )),
            (None, None) => Err(InputError::field(file, "paths", "no paths")),
        }
    }

    /// Write as pretty JSON.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(
            path,
            serde_json::to_string_pretty(self).expect("paths serialise"),
        )
    }
}

/// The pose at the start of a path: its first point, facing its second (x, y m, yaw rad).
pub fn start_pose(points: &[[f32; 2]]) -> [f32; 3] {
    let (a, b) = (points[0], points[1]);
    [a[0], a[1], (b[1] - a[1]).atan2(b[0] - a[0])]
}

/// Euclidean distance.
#[inline]
pub fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Length of a polyline, metres: the sum of its segments' Euclidean lengths, 0 for fewer than
/// two points.
///
/// ```
/// use hfta::path::length;
///
/// assert_eq!(length(&[[0.0, 0.0], [3.0, 4.0], [3.0, 6.0]]), 7.0);
/// // A point, or nothing, has no length; a repeated point adds none.
/// assert_eq!(length(&[[1.0f32, 1.0]]), 0.0);
/// assert_eq!(length::<f64>(&[]), 0.0);
/// assert_eq!(length(&[[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]), 1.0);
/// ```
pub fn length<T: Coord>(points: &[[T; 2]]) -> T {
    points
        .windows(2)
        .map(|w| {
            let (dx, dy) = (w[0][0] - w[1][0], w[0][1] - w[1][1]);
            (dx * dx + dy * dy).sqrt()
        })
        .sum()
}

/// What is left of a polyline from the point on it nearest `p` to its end, m (the nearest
/// point over the whole line, so on a path that passes near itself it can be the other pass);
/// 0 for fewer than two points.
pub fn remaining_m(points: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let (mut best_d2, mut best_left) = (f64::INFINITY, 0.0);
    let mut after = length(points);
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let seg = dx.hypot(dy);
        after -= seg;
        let t = if seg > 0.0 {
            (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (seg * seg)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (qx, qy) = (a[0] + t * dx, a[1] + t * dy);
        let d2 = (p[0] - qx).powi(2) + (p[1] - qy).powi(2);
        if d2 < best_d2 {
            best_d2 = d2;
            best_left = after.max(0.0) + (1.0 - t) * seg;
        }
    }
    best_left
}

/// A polyline's coordinate: `f32` in the planner and the rollouts, `f64` in the yard.
pub trait Coord:
    Copy
    + std::iter::Sum
    + std::ops::Sub<Output = Self>
    + std::ops::Add<Output = Self>
    + std::ops::Mul<Output = Self>
{
    /// Square root.
    fn sqrt(self) -> Self;
}

impl Coord for f32 {
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
}

impl Coord for f64 {
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

/// The most points a resampled path may have (2^22: a 42 km route at 1 cm, 64 MiB of f32
/// pairs in a batch's point buffer per path).
pub const MAX_POINTS: usize = 1 << 22;

/// [`resample`], refused with [`PathError::TooManyPoints`] (or a spacing that is not a
/// positive number) before anything is allocated.
pub fn resample_checked(
    name: &str,
    points: &[[f32; 2]],
    ds_m: f32,
) -> Result<Vec<[f32; 2]>, PathError> {
    let total = length(points);
    let n = total as f64 / ds_m as f64;
    if !(ds_m > 0.0 && n.is_finite() && n <= MAX_POINTS as f64) {
        return Err(PathError::TooManyPoints {
            name: name.into(),
            length_m: total,
            spacing_m: ds_m,
            points: n,
        });
    }
    Ok(resample(points, ds_m))
}

/// Resample a polyline to (nearly) uniform spacing `ds_m`, keeping both endpoints.
///
/// The polyline's [`length`] `L` is cut into `n = ceil(L / ds_m)` equal steps of `L / n <=
/// ds_m` along the line, so the result has `n + 1` points on the polyline: the first and the
/// last exactly, the others at arc length `k L / n` (a corner between two of them is cut, so
/// their straight-line distance can be shorter than the step). A path shorter than `ds_m`
/// becomes its two endpoints; fewer than two points, or a path of zero length, come back
/// unchanged. `ds_m` must be positive.
///
/// A path already resampled at `ds_m` comes back as it is (its mean gap within one step's
/// share under `ds_m`, as `L / n` is, and every gap within 10% of the mean): resampling is
/// idempotent, so a path read back from a file (a plan's
/// GeoJSON, a plan file's chosen path) rolls out on exactly the points it was written from,
/// where a second pass would move each by the rounding of its arc length (at a 9 km path's
/// 1 mm of f32, enough to reorder near-tied candidates by their path error).
///
/// ```
/// use hfta::path::{length, resample};
///
/// // 10 m straight at 3 m: ceil(10 / 3) = 4 steps of 2.5 m.
/// let r = resample(&[[0.0, 0.0], [10.0, 0.0]], 3.0);
/// assert_eq!(r, [[0.0, 0.0], [2.5, 0.0], [5.0, 0.0], [7.5, 0.0], [10.0, 0.0]]);
///
/// // An L of 2 m + 2 m at 1 m: the corner is a sample, the length is kept.
/// let l = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]];
/// let r = resample(&l, 1.0);
/// assert_eq!(r.len(), 5);
/// assert_eq!((r[0], r[2], r[4]), ([0.0, 0.0], [2.0, 0.0], [2.0, 2.0]));
/// assert!((length(&r) - length(&l)).abs() < 1e-6);
///
/// // Shorter than the spacing: just the endpoints. Degenerate paths: as they are.
/// assert_eq!(resample(&[[0.0, 0.0], [0.5, 0.0]], 1.0), [[0.0, 0.0], [0.5, 0.0]]);
/// assert_eq!(resample(&[[1.0, 2.0]], 0.1), [[1.0, 2.0]]);
/// assert_eq!(resample(&[[1.0, 2.0], [1.0, 2.0]], 0.1), [[1.0, 2.0], [1.0, 2.0]]);
///
/// // Resampled once, it stays.
/// let wavy: Vec<[f32; 2]> = (0..40).map(|k| [k as f32 * 0.3, (k as f32 * 0.2).sin()]).collect();
/// let once = resample(&wavy, 0.1);
/// assert_eq!(resample(&once, 0.1), once);
/// ```
pub fn resample(points: &[[f32; 2]], ds_m: f32) -> Vec<[f32; 2]> {
    let total = length(points);
    if points.len() < 2 || total <= 0.0 {
        return points.to_vec();
    }
    // Already resampled at ds_m: a mean gap in (ds (1 - 1/gaps), ds] (within the 1e-3 an f32
    // sum over a km path's 10^5 gaps drifts by) and every gap within 10% of it (f32's 1 mm at
    // 10 km moves a 9 cm gap by 2%).
    let gaps = points.len() - 1;
    let mean = total / gaps as f32;
    let even = |w: &[[f32; 2]]| (dist(w[0], w[1]) - mean).abs() <= 0.1 * mean;
    let (lo, hi) = (ds_m * (1.0 - 1.0 / gaps as f32), ds_m);
    if mean <= hi * 1.001 && mean >= lo * 0.999 && points.windows(2).all(even) {
        return points.to_vec();
    }
    let n = ((total / ds_m).ceil() as usize).max(1);
    let step = total / n as f32;
    let mut out = Vec::with_capacity(n + 1);
    out.push(points[0]);
    let (mut seg, mut seg_start) = (0usize, 0.0f32);
    for k in 1..n {
        let s = k as f32 * step;
        while seg + 1 < points.len() - 1 && seg_start + dist(points[seg], points[seg + 1]) < s {
            seg_start += dist(points[seg], points[seg + 1]);
            seg += 1;
        }
        let l = dist(points[seg], points[seg + 1]).max(1e-9);
        let t = ((s - seg_start) / l).clamp(0.0, 1.0);
        let (a, b) = (points[seg], points[seg + 1]);
        out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
    }
    out.push(*points.last().unwrap());
    out
}

/// Sum of squared second differences, m^2 (the QP's curvature proxy).
pub fn roughness(points: &[[f32; 2]]) -> f64 {
    points
        .windows(3)
        .map(|w| {
            let dx = (w[0][0] - 2.0 * w[1][0] + w[2][0]) as f64;
            let dy = (w[0][1] - 2.0 * w[1][1] + w[2][1]) as f64;
            dx * dx + dy * dy
        })
        .sum()
}

#[cfg(test)]
mod tests {

    #[test]
    fn resampling_past_the_point_bound_is_refused_before_allocating() {
        let long = [[0.0f32, 0.0], [1e6, 0.0]];
        let e = resample_checked("far", &long, 0.004).unwrap_err();
        assert!(matches!(e, PathError::TooManyPoints { .. }), "{e}");
        assert!(e.to_string().contains("carrot radius"), "{e}");
        assert!(resample_checked("zero", &long, 0.0).is_err());
        assert!(resample_checked("nan", &[[0.0, 0.0], [f32::NAN, 0.0]], 0.1).is_err());
        // Within the bound: what resample gives.
        let ok = resample_checked("near", &long, 1e3).unwrap();
        assert_eq!(ok, resample(&long, 1e3));
    }
    use super::*;

    #[test]
    fn remaining_is_measured_from_the_nearest_point_along_the_rest() {
        let l = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]];
        // Beside the first leg at x = 0.5: 1.5 m of it and the 2 m leg are left.
        assert!((remaining_m(&l, [0.5, 0.3]) - 3.5).abs() < 1e-12);
        // Beside the second leg at y = 1.5: 0.5 m left; past the end: nothing.
        assert!((remaining_m(&l, [2.4, 1.5]) - 0.5).abs() < 1e-12);
        assert_eq!(remaining_m(&l, [3.0, 5.0]), 0.0);
        assert_eq!(remaining_m(&l[..1], [3.0, 5.0]), 0.0);
    }

    #[test]
    fn both_paths_layouts_read_and_the_named_one_round_trips() {
        let f = PathsFile {
            paths: vec![NamedPath {
                name: "a".into(),
                points: vec![[0.0, 0.0], [1.5, 0.25]],
            }],
        };
        let text = serde_json::to_string(&f).unwrap();
        let back = PathsFile::parse(Path::new("p.json"), &text).unwrap();
        assert_eq!(back.paths, f.paths);
        let cands = r#"{"terrain": "x", "candidates": [{"index": 3, "qp_status": null,
            "length_m": 1.0, "points": [[0, 0], [1, 0]]}]}"#;
        let c = PathsFile::parse(Path::new("c.json"), cands).unwrap();
        assert_eq!(c.paths[0].name, "cand3");
        assert_eq!(c.paths[0].points, vec![[0.0, 0.0], [1.0, 0.0]]);
        let e = PathsFile::parse(
            Path::new("bad.json"),
            r#"{"candidates": [{"index": 1, "points": [[0, 0]]}]}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("bad.json") && e.contains("paths[0]"), "{e}");
    }

    #[test]
    fn resample_keeps_ends_and_spacing() {
        let p = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        let r = resample(&p, 0.1);
        assert_eq!(r.first(), Some(&[0.0, 0.0]));
        assert_eq!(r.last(), Some(&[1.0, 1.0]));
        assert_eq!(r.len(), 21);
        for w in r.windows(2) {
            assert!(dist(w[0], w[1]) <= 0.1001);
        }
    }

    #[test]
    fn validation_catches_bad_paths() {
        let p = |pts: Vec<[f32; 2]>| NamedPath {
            name: "p".into(),
            points: pts,
        };
        assert!(matches!(
            p(vec![[0.0, 0.0]]).validate(None),
            Err(PathError::TooShort { .. })
        ));
        assert!(matches!(
            p(vec![[0.0, 0.0], [f32::NAN, 1.0]]).validate(None),
            Err(PathError::NotFinite { index: 1, .. })
        ));
        assert!(matches!(
            p(vec![[0.0, 0.0], [0.0, 0.0]]).validate(None),
            Err(PathError::Duplicate { .. })
        ));
        let e = p(vec![[0.0, 0.0], [5.0, 0.0]]).validate(Some([0.0, 0.0, 4.0, 4.0]));
        assert!(matches!(e, Err(PathError::OffMap { index: 1, .. })));
        let err = PathsFile::parse(
            Path::new("x.json"),
            "{\"paths\": [{\"name\": \"a\", \"points\": [[0, 0]]}]}",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("x.json") && err.contains("paths[0]"), "{err}");
        let err = PathsFile::parse(Path::new("x.json"), "{\"paths\": [\n{\"name\": 3}]}")
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2"), "{err}");
    }
}
