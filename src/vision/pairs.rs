//! Calibration pairs: image pixel (OpenCV convention, pixel centres at integers) and yard
//! metres on the dots' plane, as CSV `u_px,v_px,x_m,y_m` per line (`#` comments, an optional
//! header). Written by `hfta sim-robot --camera-pairs-out`, read by `hfta calibrate`.

use std::path::Path;

use super::VisionError;

/// One image/world correspondence: pixel (OpenCV convention) and yard metres.
pub type Pair = ([f64; 2], [f64; 2]);

/// Read pairs from a CSV file; errors name the file and line.
pub fn read_pairs(path: &Path) -> Result<Vec<Pair>, VisionError> {
    let text = std::fs::read_to_string(path).map_err(|e| VisionError::Io {
        path: path.display().to_string(),
        source: e,
    })?;
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || line.starts_with("u_px") {
            continue;
        }
        let v: Result<Vec<f64>, _> = line.split(',').map(|s| s.trim().parse::<f64>()).collect();
        match v {
            Ok(v) if v.len() == 4 && v.iter().all(|x| x.is_finite()) => {
                out.push(([v[0], v[1]], [v[2], v[3]]))
            }
            _ => {
                return Err(VisionError::Config {
                    path: path.display().to_string(),
                    msg: format!(
                        "line {}: expected u_px,v_px,x_m,y_m (four numbers), got `{line}`",
                        n + 1
                    ),
                });
            }
        }
    }
    Ok(out)
}

/// Write pairs as CSV.
pub fn write_pairs(path: &Path, pairs: &[Pair]) -> Result<(), VisionError> {
    let mut s = String::from("u_px,v_px,x_m,y_m\n");
    for (px, w) in pairs {
        s += &format!("{:.4},{:.4},{:.5},{:.5}\n", px[0], px[1], w[0], w[1]);
    }
    std::fs::write(path, s).map_err(|e| VisionError::Io {
        path: path.display().to_string(),
        source: e,
    })
}
