//! Netpbm greymaps (PGM) as heightmaps: binary `P5` and plain `P2`.

use std::path::Path;

use super::dem_limits::check_size;
use super::raster::{HeightRange, Raster, from_north_up, scale};
use crate::io::InputError;

/// A header token for an error: as it is, or, when it is the pixel bytes a header missing a
/// field runs into, their count (never the bytes).
fn shown_token(t: &str, field: &str) -> String {
    if t.len() <= 20 && t.chars().all(|c| c.is_ascii_graphic()) {
        format!("`{t}`")
    } else {
        format!(
            "{} bytes of binary data (is the header missing {field}?)",
            t.len()
        )
    }
}

/// The next whitespace-separated token of a PGM from `pos` (skipping `#` comments) and its
/// line (counted in `line`); `None` at the end.
fn next_token(bytes: &[u8], pos: &mut usize, line: &mut usize) -> Option<(String, usize)> {
    loop {
        while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
            if bytes[*pos] == b'\n' {
                *line += 1;
            }
            *pos += 1;
        }
        if *pos < bytes.len() && bytes[*pos] == b'#' {
            while *pos < bytes.len() && bytes[*pos] != b'\n' {
                *pos += 1;
            }
            continue;
        }
        break;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    (start < *pos).then(|| {
        (
            String::from_utf8_lossy(&bytes[start..*pos]).into_owned(),
            *line,
        )
    })
}

/// Netpbm greymap: binary `P5` (8 or 16-bit big-endian) or plain `P2`.
pub fn parse_pgm(
    path: &Path,
    bytes: &[u8],
    cell_m: f32,
    range: HeightRange,
) -> Result<Raster, InputError> {
    let mut pos = 0usize;
    let mut line = 1usize;
    let mut token = |pos: &mut usize| next_token(bytes, pos, &mut line);
    let magic = token(&mut pos).map(|t| t.0).unwrap_or_default();
    if magic != "P5" && magic != "P2" {
        return Err(InputError::line(
            path,
            1,
            format!("PGM magic `P5` or `P2`, got `{magic}`"),
        ));
    }
    let mut header = [0usize; 3];
    for (k, name) in ["width", "height", "maxval"].iter().enumerate() {
        let (t, l) = token(&mut pos)
            .ok_or_else(|| InputError::field(path, *name, "missing (truncated header)"))?;
        header[k] = t.parse().map_err(|_| {
            InputError::line(
                path,
                l,
                format!("a whole number for {name}, got {}", shown_token(&t, name)),
            )
        })?;
    }
    let [nx, ny, maxval] = header;
    check_size(path, nx, ny)?;
    if maxval == 0 || maxval > 65535 {
        return Err(InputError::field(
            path,
            "maxval",
            format!("1..=65535, got {maxval}"),
        ));
    }
    let n = nx * ny;
    let mut vals = Vec::with_capacity(n);
    if magic == "P5" {
        pos += 1; // exactly one whitespace byte after maxval
        let bpp = if maxval > 255 { 2 } else { 1 };
        let data = bytes.get(pos..).unwrap_or(&[]);
        if data.len() < n * bpp {
            return Err(InputError::format(
                path,
                format!(
                    "PGM data: expected {} bytes for {nx} x {ny}, found {} (truncated file?)",
                    n * bpp,
                    data.len()
                ),
            ));
        }
        for k in 0..n {
            let v = if bpp == 2 {
                u16::from_be_bytes([data[2 * k], data[2 * k + 1]]) as usize
            } else {
                data[k] as usize
            };
            if v > maxval {
                return Err(InputError::format(
                    path,
                    format!("PGM sample {k} = {v} exceeds maxval {maxval}"),
                ));
            }
            vals.push(scale(v as f32, maxval as f32, range));
        }
    } else {
        for k in 0..n {
            let (t, l) = token(&mut pos).ok_or_else(|| {
                InputError::format(
                    path,
                    format!("PGM data: expected {n} samples, found {k} (truncated file?)"),
                )
            })?;
            let v: usize = t.parse().map_err(|_| {
                InputError::line(path, l, format!("a whole-number sample, got `{t}`"))
            })?;
            if v > maxval {
                return Err(InputError::line(
                    path,
                    l,
                    format!("a sample <= maxval {maxval}, got {v}"),
                ));
            }
            vals.push(scale(v as f32, maxval as f32, range));
        }
    }
    Ok(Raster {
        heights: from_north_up(nx, ny, cell_m, [0.0, 0.0], vals),
        georeferenced: false,
        georef: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: HeightRange = HeightRange {
        min_m: 0.0,
        max_m: 1.0,
    };

    #[test]
    fn pgm_binary_and_plain() {
        let mut p5 = b"P5\n# c\n2 2\n65535\n".to_vec();
        for v in [0u16, 65535, 32768, 0] {
            p5.extend_from_slice(&v.to_be_bytes());
        }
        let r = parse_pgm(Path::new("a.pgm"), &p5, 0.1, R).unwrap();
        assert_eq!(*r.heights.at(1, 1), 1.0);
        let p2 = b"P2 2 1 10\n0 10\n";
        let r = parse_pgm(Path::new("b.pgm"), p2, 0.1, R).unwrap();
        assert_eq!(*r.heights.at(1, 0), 1.0);
        let e = parse_pgm(Path::new("c.pgm"), &p5[..p5.len() - 1], 0.1, R)
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.pgm") && e.contains("truncated"), "{e}");
        let e = parse_pgm(Path::new("d.pgm"), b"P2 2 1 10\n0 x\n", 0.1, R)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
