//! The localizer's settings (thesis Appendix A): image preparation, the per-colour YCrCb
//! thresholds, the morphology, the pixel-count checks, the rover's dot triangle and the
//! image-to-world homography written by `hfta calibrate`. Every field has a default that suits
//! the synthetic yard camera; a TOML file overrides any of them.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::VisionError;

/// An axis-aligned box in YCrCb (8-bit OpenCV scaling: Y, Cr, Cb in 0..=255), inclusive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YCrCbRange {
    /// Luma range.
    pub y: [u8; 2],
    /// Red-difference range.
    pub cr: [u8; 2],
    /// Blue-difference range.
    pub cb: [u8; 2],
}

/// How to flip the prepared image (the thesis flipped "to correct coordinates").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flip {
    /// Keep as captured.
    #[default]
    None,
    /// Mirror left-right.
    Horizontal,
    /// Mirror top-bottom.
    Vertical,
    /// Both (a 180 deg turn).
    Both,
}

/// The three paper dots on the rover's top, in the rover frame (x forward, y left, m, origin at
/// the rover's centre): an isosceles triangle with yellow at the apex in front (thesis 5.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DotLayout {
    /// Yellow dot (apex, front), m.
    pub yellow_m: [f64; 2],
    /// Blue dot (rear left), m.
    pub blue_m: [f64; 2],
    /// Purple dot (rear right), m.
    pub purple_m: [f64; 2],
    /// Dot diameter, m.
    pub diameter_m: f64,
    /// Height of the dots above the ground, m; the homography is for this plane.
    pub height_m: f64,
}

impl Default for DotLayout {
    fn default() -> Self {
        Self {
            yellow_m: [0.16, 0.0],
            blue_m: [-0.13, 0.14],
            purple_m: [-0.13, -0.14],
            diameter_m: 0.12,
            height_m: 0.28,
        }
    }
}

impl DotLayout {
    /// The dots in the order yellow, blue, purple.
    pub fn points(&self) -> [[f64; 2]; 3] {
        [self.yellow_m, self.blue_m, self.purple_m]
    }
}

/// Everything the localizer needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocatorConfig {
    /// Resize every frame to this `[width, height]` first (the thesis: 320x240); none keeps it.
    pub resize: Option<[u32; 2]>,
    /// Flip after resizing.
    pub flip: Flip,
    /// Crop `[x, y, width, height]` (prepared-image pixels) to the yard; none keeps all.
    pub crop_px: Option<[u32; 4]>,
    /// Half-size of the search window around the last known dot, in prepared-image pixels
    /// (0 searches the whole image every frame).
    pub window_px: u32,
    /// Dilation kernel size, px (odd; 1 = off).
    pub dilate_px: u32,
    /// Erosion kernel size, px (odd; 1 = off).
    pub erode_px: u32,
    /// Median filter aperture, px (odd; 1 = off).
    pub median_px: u32,
    /// Yellow threshold.
    pub yellow: YCrCbRange,
    /// Blue threshold.
    pub blue: YCrCbRange,
    /// Purple threshold.
    pub purple: YCrCbRange,
    /// Fewest pixels a dot may have; none: 30% of the dot's expected area at the image scale.
    pub min_px: Option<u32>,
    /// Most pixels a dot may have; none: 300% of the expected area.
    pub max_px: Option<u32>,
    /// The rover's dots.
    pub dots: DotLayout,
    /// Largest RMS distance (m) between the measured dots and the fitted triangle before the fix
    /// is called unreliable (a dot found on the wrong blob, a torn frame).
    pub max_fit_residual_m: f64,
    /// Check every frame for the signatures of lost packets (rows of one flat value) and
    /// garbage (rows of random bytes) inside the crop before looking for dots.
    pub integrity_check: bool,
    /// A row whose mean absolute difference between neighbouring pixels (grey levels) is below
    /// this is a flat fill: a lost packet.
    pub min_row_texture: f64,
    /// A row above this is garbage.
    pub max_row_texture: f64,
    /// Fastest the rover can move, m/s: a fix farther than this allows from the last good one
    /// (within a second) is a torn frame, not motion.
    pub max_speed_mps: f64,
    /// Image (captured frame pixels, OpenCV convention: pixel centres at integers) to world (m)
    /// at the dot plane, row-major; from `hfta calibrate`.
    pub homography: Option<[[f64; 3]; 3]>,
    /// Reprojection RMS of the calibration, m (informational, written by `hfta calibrate`).
    pub calibration_rms_m: Option<f64>,
}

impl Default for LocatorConfig {
    fn default() -> Self {
        Self {
            resize: None,
            flip: Flip::None,
            crop_px: None,
            window_px: 40,
            dilate_px: 3,
            erode_px: 3,
            median_px: 3,
            yellow: YCrCbRange {
                y: [90, 255],
                cr: [130, 200],
                cb: [0, 75],
            },
            blue: YCrCbRange {
                y: [20, 200],
                cr: [40, 115],
                cb: [160, 255],
            },
            purple: YCrCbRange {
                y: [20, 200],
                cr: [150, 230],
                cb: [145, 230],
            },
            min_px: None,
            max_px: None,
            dots: DotLayout::default(),
            max_fit_residual_m: 0.02,
            integrity_check: true,
            min_row_texture: 0.05,
            max_row_texture: 40.0,
            max_speed_mps: 1.0,
            homography: None,
            calibration_rms_m: None,
        }
    }
}

impl LocatorConfig {
    /// Read a TOML file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let text = std::fs::read_to_string(path).map_err(|e| VisionError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        let cfg: Self = crate::io::parse_toml(path, &text)?;
        cfg.validate().map_err(|msg| VisionError::Config {
            path: path.display().to_string(),
            msg,
        })?;
        Ok(cfg)
    }

    /// Write as TOML.
    pub fn save(&self, path: &Path) -> Result<(), VisionError> {
        let text = toml::to_string_pretty(self).map_err(|e| VisionError::Config {
            path: path.display().to_string(),
            msg: e.to_string(),
        })?;
        std::fs::write(path, text).map_err(|e| VisionError::Io {
            path: path.display().to_string(),
            source: e,
        })
    }

    /// Check the settings that would otherwise fail deep inside OpenCV.
    pub fn validate(&self) -> Result<(), String> {
        for (name, k) in [
            ("dilate_px", self.dilate_px),
            ("erode_px", self.erode_px),
            ("median_px", self.median_px),
        ] {
            if k == 0 || k % 2 == 0 || k > 31 {
                return Err(format!("{name}: expected an odd size 1..=31, got {k}"));
            }
        }
        if let Some([w, h]) = self.resize
            && (w < 16 || h < 16)
        {
            return Err(format!("resize: expected at least 16x16, got {w}x{h}"));
        }
        if let Some([_, _, w, h]) = self.crop_px
            && (w == 0 || h == 0)
        {
            return Err("crop_px: width and height must be positive".into());
        }
        let d = &self.dots;
        if !(d.diameter_m > 0.0) || !(d.height_m >= 0.0) {
            return Err("dots: diameter_m must be > 0 and height_m >= 0".into());
        }
        let pts = d.points();
        let area = ((pts[1][0] - pts[0][0]) * (pts[2][1] - pts[0][1])
            - (pts[2][0] - pts[0][0]) * (pts[1][1] - pts[0][1]))
            .abs();
        if !(area > 1e-4) {
            return Err("dots: the three dots must form a triangle".into());
        }
        if let Some(h) = &self.homography
            && h.iter().flatten().any(|v| !v.is_finite())
        {
            return Err("homography: every entry must be finite".into());
        }
        if !(self.max_fit_residual_m > 0.0) {
            return Err("max_fit_residual_m: expected > 0".into());
        }
        if !(self.max_speed_mps > 0.0) {
            return Err("max_speed_mps: expected > 0".into());
        }
        if !(self.min_row_texture < self.max_row_texture) {
            return Err("min_row_texture must be below max_row_texture".into());
        }
        Ok(())
    }
}

/// Apply a row-major homography to a point; `None` at the line at infinity.
pub fn apply_homography(h: &[[f64; 3]; 3], p: [f64; 2]) -> Option<[f64; 2]> {
    let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
    if w.abs() < 1e-12 {
        return None;
    }
    Some([
        (h[0][0] * p[0] + h[0][1] * p[1] + h[0][2]) / w,
        (h[1][0] * p[0] + h[1][1] * p[1] + h[1][2]) / w,
    ])
}

/// The rigid 2-D transform (rotation `th`, translation `t`) that best maps `model` onto
/// `measured` in least squares (the 2-D case of Kabsch/Umeyama), and the RMS residual.
/// The rover's pose is this transform: its centre is the model origin and its heading `th`.
pub fn fit_rigid_2d(model: &[[f64; 2]; 3], measured: &[[f64; 2]; 3]) -> ([f64; 2], f64, f64) {
    let mean = |p: &[[f64; 2]; 3]| {
        [
            (p[0][0] + p[1][0] + p[2][0]) / 3.0,
            (p[0][1] + p[1][1] + p[2][1]) / 3.0,
        ]
    };
    let (mm, ms) = (mean(model), mean(measured));
    let (mut sdot, mut scross) = (0.0, 0.0);
    for i in 0..3 {
        let a = [model[i][0] - mm[0], model[i][1] - mm[1]];
        let b = [measured[i][0] - ms[0], measured[i][1] - ms[1]];
        sdot += a[0] * b[0] + a[1] * b[1];
        scross += a[0] * b[1] - a[1] * b[0];
    }
    let th = scross.atan2(sdot);
    let (c, s) = (th.cos(), th.sin());
    let t = [
        ms[0] - (c * mm[0] - s * mm[1]),
        ms[1] - (s * mm[0] + c * mm[1]),
    ];
    let mut ss = 0.0;
    for i in 0..3 {
        let q = [
            t[0] + c * model[i][0] - s * model[i][1],
            t[1] + s * model[i][0] + c * model[i][1],
        ];
        ss += (q[0] - measured[i][0]).powi(2) + (q[1] - measured[i][1]).powi(2);
    }
    (t, th, (ss / 3.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_fit_recovers_a_pose() {
        let d = DotLayout::default().points();
        let (x, y, th) = (2.0f64, 1.2f64, 2.5f64);
        let meas = d.map(|p| {
            [
                x + th.cos() * p[0] - th.sin() * p[1],
                y + th.sin() * p[0] + th.cos() * p[1],
            ]
        });
        let (t, got, res) = fit_rigid_2d(&d, &meas);
        assert!((t[0] - x).abs() < 1e-12 && (t[1] - y).abs() < 1e-12);
        assert!((got - th).abs() < 1e-12 && res < 1e-12);
    }

    #[test]
    fn defaults_validate_and_round_trip() {
        let c = LocatorConfig::default();
        c.validate().unwrap();
        let text = toml::to_string_pretty(&c).unwrap();
        let back: LocatorConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn bad_kernel_is_named() {
        let c = LocatorConfig {
            erode_px: 4,
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().contains("erode_px"));
    }
}
