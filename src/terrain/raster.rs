//! Heightmap file loaders: ESRI ASCII grid, GeoTIFF, 16-bit PNG and PGM.
//!
//! Every loader returns a [`Raster`]: heights in metres (NaN for nodata) on a south-up
//! [`Grid`], plus whether the file itself carried a cell size (ESRI header, GeoTIFF
//! `ModelPixelScaleTag`). Errors name the file and the line or field.

use std::io::Cursor;
use std::path::Path;

use super::dem_limits::{LOCAL_FROM_M, MAX_COORD, cell_f32, check_size};
use super::georef::{GeoKeys, GeoRef};
use super::grid::Grid;
use crate::io::InputError;

/// A decoded heightmap.
#[derive(Clone, Debug)]
pub struct Raster {
    /// Heights, metres; NaN marks nodata.
    pub heights: Grid<f32>,
    /// True when the file gave the cell size and origin (so the manifest's are defaults).
    pub georeferenced: bool,
    /// The DEM's CRS and how local metres map to it, when its GeoKeys say.
    pub georef: Option<GeoRef>,
}

/// Height range for integer images: sample 0 maps to `min_m`, the format's maximum to `max_m`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct HeightRange {
    /// Height of the darkest sample, metres.
    pub min_m: f32,
    /// Height of the brightest sample, metres.
    pub max_m: f32,
}

/// Build a south-up grid from north-up rows (`rows[0]` is the northern row).
pub(super) fn from_north_up(
    nx: usize,
    ny: usize,
    cell_m: f32,
    origin_w: [f32; 2],
    north_up: Vec<f32>,
) -> Grid<f32> {
    let mut data = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        let r = ny - 1 - j;
        data.extend_from_slice(&north_up[r * nx..(r + 1) * nx]);
    }
    Grid {
        nx,
        ny,
        cell_m,
        origin_w,
        data,
    }
}

/// ESRI ASCII grid (`ncols`, `nrows`, `xllcorner|xllcenter`, `yllcorner|yllcenter`, `cellsize`,
/// optional `NODATA_value`, then `nrows` rows of `ncols` numbers, north first).
pub fn parse_esri_ascii(path: &Path, text: &str) -> Result<Raster, InputError> {
    let mut ncols = None;
    let mut nrows = None;
    let mut x0 = None;
    let mut y0 = None;
    let mut centre = false;
    let mut cell = None;
    let mut nodata = None;
    let mut lines = text.lines().enumerate().peekable();
    // Header: keyword lines until the first line starting with a number.
    while let Some(&(no, line)) = lines.peek() {
        let mut it = line.split_whitespace();
        let Some(key) = it.next() else {
            lines.next();
            continue;
        };
        if key.parse::<f64>().is_ok() {
            break;
        }
        let val = it
            .next()
            .ok_or_else(|| InputError::line(path, no + 1, format!("a value after `{key}`")))?;
        let num: f64 = val.parse().map_err(|_| {
            InputError::line(path, no + 1, format!("a number for `{key}`, got `{val}`"))
        })?;
        match key.to_ascii_lowercase().as_str() {
            "ncols" => ncols = Some(num),
            "nrows" => nrows = Some(num),
            "xllcorner" => x0 = Some(num),
            "yllcorner" => y0 = Some(num),
            "xllcenter" => {
                x0 = Some(num);
                centre = true
            }
            "yllcenter" => {
                y0 = Some(num);
                centre = true
            }
            "cellsize" => cell = Some(num),
            "nodata_value" => nodata = Some(num),
            _ => {
                return Err(InputError::line(
                    path,
                    no + 1,
                    format!("a header keyword, got `{key}`"),
                ));
            }
        }
        lines.next();
    }
    let get = |v: Option<f64>, name: &str| {
        v.ok_or_else(|| InputError::field(path, name, "required header field is missing"))
    };
    let ncols_f = get(ncols, "ncols")?;
    let nrows_f = get(nrows, "nrows")?;
    let cell = get(cell, "cellsize")?;
    let (mut x0, mut y0) = (get(x0, "xllcorner")?, get(y0, "yllcorner")?);
    if ncols_f.fract() != 0.0 || nrows_f.fract() != 0.0 || ncols_f < 1.0 || nrows_f < 1.0 {
        return Err(InputError::field(
            path,
            "ncols/nrows",
            "positive whole numbers",
        ));
    }
    let (nx, ny) = (ncols_f as usize, nrows_f as usize);
    check_size(path, nx, ny)?;
    let cell_m = cell_f32(path, "cellsize", cell, nx.max(ny))?;
    for (name, v) in [("xllcorner", x0), ("yllcorner", y0)] {
        if !(v.is_finite() && v.abs() <= MAX_COORD) {
            return Err(InputError::field(
                path,
                name,
                format!("a finite coordinate within +-{MAX_COORD:e}, got {v}"),
            ));
        }
    }
    if centre {
        x0 -= cell / 2.0;
        y0 -= cell / 2.0;
    }
    let vals = asc_values(path, lines, [nx, ny], nodata)?;
    // Far from the origin (a UTM easting and northing), f32 world coordinates resolve only
    // centimetres to a quarter metre: made local from the south-west corner as a GeoTIFF's
    // are, with the grid's own coordinates kept in the GeoRef (the file names no CRS).
    let far = [x0, y0, x0 + nx as f64 * cell, y0 + ny as f64 * cell]
        .iter()
        .any(|v| v.abs() > LOCAL_FROM_M);
    let (origin_w, georef) = if far {
        let g = GeoRef {
            crs: "unknown (ESRI ASCII grid)".into(),
            geographic: false,
            origin: [x0, y0],
            m_per_unit: [1.0, 1.0],
        };
        ([0.0, 0.0], Some(g))
    } else {
        ([x0 as f32, y0 as f32], None)
    };
    Ok(Raster {
        heights: from_north_up(nx, ny, cell_m, origin_w, vals),
        georeferenced: true,
        georef,
    })
}

/// The `nx` x `ny` values of an ESRI ASCII grid after its header (`NODATA_value` cells NaN).
fn asc_values<'a>(
    path: &Path,
    lines: impl Iterator<Item = (usize, &'a str)>,
    [nx, ny]: [usize; 2],
    nodata: Option<f64>,
) -> Result<Vec<f32>, InputError> {
    let mut vals = Vec::with_capacity(nx * ny);
    let mut last_line = 0;
    for (no, line) in lines {
        last_line = no + 1;
        for tok in line.split_whitespace() {
            let v: f64 = tok
                .parse()
                .map_err(|_| InputError::line(path, no + 1, format!("a number, got `{tok}`")))?;
            if v.is_nan() {
                return Err(InputError::line(
                    path,
                    no + 1,
                    "a height, got NaN (use NODATA_value for missing cells)",
                ));
            }
            if vals.len() == nx * ny {
                return Err(InputError::line(
                    path,
                    no + 1,
                    format!("only {} values ({nx} x {ny})", nx * ny),
                ));
            }
            vals.push(if Some(v) == nodata {
                f32::NAN
            } else {
                v as f32
            });
        }
    }
    if vals.len() != nx * ny {
        return Err(InputError::line(
            path,
            last_line.max(1),
            format!(
                "{} values ({nx} x {ny}), found {} (truncated file?)",
                nx * ny,
                vals.len()
            ),
        ));
    }
    Ok(vals)
}

/// GeoTIFF (or plain TIFF, or BigTIFF), striped or tiled, with one band of u8, u16, i16, u32,
/// i32, f32 or f64 samples, uncompressed, LZW, Deflate or PackBits, predictors 2 and 3 (all
/// decoded by the `tiff` crate). `GDAL_NODATA` cells become NaN; `ModelPixelScaleTag` and `ModelTiepointTag` give
/// cell size and origin when present. Integer samples are metres unless `range` is given.
pub fn parse_geotiff(
    path: &Path,
    bytes: &[u8],
    cell_m: f32,
    range: Option<HeightRange>,
) -> Result<Raster, InputError> {
    use tiff::decoder::{Decoder, DecodingResult};
    use tiff::tags::Tag;
    let err = |e: tiff::TiffError| InputError::format(path, format!("TIFF: {e}"));
    let mut dec = Decoder::new(Cursor::new(bytes)).map_err(err)?;
    let (w, h) = dec.dimensions().map_err(err)?;
    let (nx, ny) = (w as usize, h as usize);
    check_size(path, nx, ny)?;
    let nodata: Option<f64> =
        match dec.get_tag_ascii_string(Tag::GdalNodata) {
            Ok(s) => Some(s.trim_matches(char::from(0)).trim().parse().map_err(|_| {
                InputError::field(path, "GDAL_NODATA", format!("a number, got `{s}`"))
            })?),
            Err(_) => None,
        };
    let mut scale = dec.get_tag_f64_vec(Tag::ModelPixelScaleTag).ok();
    let mut tie = dec.get_tag_f64_vec(Tag::ModelTiepointTag).ok();
    if let (None, Ok(m)) = (&scale, dec.get_tag_f64_vec(Tag::ModelTransformationTag)) {
        let (s, t) = transformation(path, &m)?;
        (scale, tie) = (Some(s), Some(t));
    }
    let to_m = |v: f64, max: f64| -> f32 {
        match range {
            Some(r) => (r.min_m as f64 + (r.max_m - r.min_m) as f64 * v / max) as f32,
            None => v as f32,
        }
    };
    let conv = |v: f64, max: f64| {
        if Some(v) == nodata {
            f32::NAN
        } else {
            to_m(v, max)
        }
    };
    let to_f32 = |img: DecodingResult| -> Result<Vec<f32>, InputError> {
        Ok(match img {
            DecodingResult::U8(v) => ints(v, u8::MAX, &conv),
            DecodingResult::U16(v) => ints(v, u16::MAX, &conv),
            DecodingResult::I16(v) => ints(v, i16::MAX, &conv),
            DecodingResult::I32(v) => ints(v, i32::MAX, &conv),
            DecodingResult::U32(v) => ints(v, u32::MAX, &conv),
            DecodingResult::F32(v) => v.into_iter().map(|x| float(x as f64, nodata)).collect(),
            DecodingResult::F64(v) => v.into_iter().map(|x| float(x, nodata)).collect(),
            _ => {
                return Err(InputError::format(
                    path,
                    "TIFF sample type: expected u8, u16, i16, u32, i32, f32 or f64",
                ));
            }
        })
    };
    let vals = super::tiff_chunks::read_chunks(path, bytes, &mut dec, nx, ny, to_f32)?;
    let keys = match dec.get_tag_u16_vec(Tag::GeoKeyDirectoryTag) {
        Ok(d) => {
            Some(GeoKeys::parse(&d).map_err(|e| InputError::field(path, "GeoKeyDirectoryTag", e))?)
        }
        Err(_) => None,
    };
    match (&scale, &tie) {
        (Some(s), Some(t)) if s.len() >= 2 && t.len() >= 6 => georeferenced(
            path,
            nx,
            ny,
            vals,
            [s[0], s[1]],
            [t[0], t[1], t[3], t[4]],
            keys,
        ),
        (Some(s), _) if s.len() >= 2 && !(s[0] > 0.0 && s[1] > 0.0) => Err(InputError::field(
            path,
            "ModelPixelScaleTag",
            format!("positive pixel sizes, got {:?}", &s[..2]),
        )),
        _ => Ok(Raster {
            heights: from_north_up(nx, ny, cell_m, [0.0, 0.0], vals),
            georeferenced: false,
            georef: None,
        }),
    }
}

/// Integer samples through `conv(value, full scale)`.
fn ints<T: Copy + Into<f64>>(v: Vec<T>, max: T, conv: &impl Fn(f64, f64) -> f32) -> Vec<f32> {
    let max = max.into();
    v.into_iter().map(|x| conv(x.into(), max)).collect()
}

/// The pixel scale and tiepoint of a ModelTransformationTag (a row-major 4 x 4 matrix taking
/// raster (I, J, 0, 1) to model (X, Y, Z, 1)) that only scales and translates; a rotated or
/// sheared raster is an error that says how to make it north-up.
fn transformation(path: &Path, m: &[f64]) -> Result<(Vec<f64>, Vec<f64>), InputError> {
    let bad = |why: String| InputError::field(path, "ModelTransformationTag", why);
    if m.len() < 16 || !m.iter().all(|v| v.is_finite()) {
        return Err(bad(format!("16 finite numbers, got {}", m.len())));
    }
    if m[1] != 0.0 || m[4] != 0.0 {
        // gdalwarp with no target grid writes the source north up, in its own CRS.
        let out = path.with_file_name(format!(
            "{}-northup.tif",
            path.file_stem().unwrap_or_default().to_string_lossy()
        ));
        return Err(bad(format!(
            "a north-up raster (no rotation or shear), got row terms {} and {}: warp it north \
             up first: gdalwarp -r bilinear {} {}",
            m[1],
            m[4],
            path.display(),
            out.display()
        )));
    }
    // X = a I + d, Y = f J + h, f < 0 for north-up rows.
    Ok((vec![m[0], -m[5], 0.0], vec![0.0, 0.0, 0.0, m[3], m[7], 0.0]))
}

/// A floating-point sample in metres, NaN for nodata, NaN and infinities.
fn float(x: f64, nodata: Option<f64>) -> f32 {
    if !x.is_finite() || Some(x) == nodata {
        f32::NAN
    } else {
        x as f32
    }
}

/// A GeoTIFF with pixel scale `(sx, sy)` and tiepoint `(I, J, X, Y)` (raster point (I, J) at
/// DEM coordinates (X, Y); rows run south): a geographic DEM (GeoKeys model 2) in the local
/// frame of [`GeoRef::geographic`], a projected one at its easting and northing in metres
/// (its linear unit applied). Pixels are resampled to square cells of the smaller side where
/// they are not square (bilinear; nodata where any neighbour is).
fn georeferenced(
    path: &Path,
    nx: usize,
    ny: usize,
    vals: Vec<f32>,
    scale: [f64; 2],
    tie: [f64; 4],
    keys: Option<GeoKeys>,
) -> Result<Raster, InputError> {
    let [sx, sy] = scale;
    if !(sx > 0.0 && sy > 0.0 && sx.is_finite() && sy.is_finite()) {
        return Err(InputError::field(
            path,
            "ModelPixelScaleTag",
            format!("positive pixel sizes, got {scale:?}"),
        ));
    }
    let k = keys.unwrap_or_default();
    // The north-west corner of pixel (0, 0); PixelIsPoint puts the tiepoint at its centre.
    let half = if k.pixel_is_point { 0.5 } else { 0.0 };
    let x0 = tie[2] - (tie[0] + half) * sx;
    let north = tie[3] + (tie[1] + half) * sy;
    let south = north - ny as f64 * sy;
    let (cell_xy, origin, georef) = if k.model == Some(2) {
        if !(x0 >= -360.0 && x0 + nx as f64 * sx <= 360.0 && south >= -90.0 && north <= 90.0) {
            return Err(InputError::field(
                path,
                "ModelTiepointTag",
                format!("a geographic tile within +-90 deg latitude, got {south}..{north}"),
            ));
        }
        let g = GeoRef::geographic(k.geographic, x0, south, north - south);
        let cell = [sx * g.m_per_unit[0], sy * g.m_per_unit[1]];
        (cell, [0.0, 0.0], Some(g))
    } else {
        let unit = k
            .unit_m()
            .map_err(|e| InputError::field(path, "GeoKeyDirectoryTag", e))?;
        // Local metres from the south-west corner (f32 world coordinates at a UTM northing
        // would resolve only a quarter metre); the DEM's own coordinates live in the GeoRef.
        let g = GeoRef {
            crs: match (keys, k.projected) {
                (_, Some(e)) => format!("EPSG:{e}"),
                (Some(_), None) => "projected".into(),
                (None, None) => "unknown (no GeoKeys)".into(),
            },
            geographic: false,
            origin: [x0, south],
            m_per_unit: [unit, unit],
        };
        ([sx * unit, sy * unit], [0.0, 0.0], Some(g))
    };
    let n = nx.max(ny);
    cell_f32(path, "ModelPixelScaleTag", cell_xy[0], n)?;
    cell_f32(path, "ModelPixelScaleTag", cell_xy[1], n)?;
    if !tie.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORD) {
        return Err(InputError::field(
            path,
            "ModelTiepointTag",
            format!("finite coordinates within +-{MAX_COORD:e}, got {tie:?}"),
        ));
    }
    let heights = if (cell_xy[0] - cell_xy[1]).abs() <= 1e-9 * cell_xy[0] {
        from_north_up(nx, ny, cell_xy[0] as f32, origin, vals)
    } else {
        square_cells(path, nx, ny, &vals, cell_xy, origin)?
    };
    Ok(Raster {
        heights,
        georeferenced: true,
        georef,
    })
}

/// North-up samples of `dx x dy` m pixels as a south-up grid of square cells of the smaller
/// side, bilinear between pixel centres; a cell near a nodata pixel is nodata.
fn square_cells(
    path: &Path,
    nx: usize,
    ny: usize,
    north_up: &[f32],
    pixel_m: [f64; 2],
    origin: [f32; 2],
) -> Result<Grid<f32>, InputError> {
    let c = pixel_m[0].min(pixel_m[1]);
    let (w, h) = (nx as f64 * pixel_m[0], ny as f64 * pixel_m[1]);
    let (mx, my) = ((w / c).round() as usize, (h / c).round() as usize);
    check_size(path, mx, my)?;
    let at = |i: usize, j: usize| north_up[j.min(ny - 1) * nx + i.min(nx - 1)];
    let mut data = Vec::with_capacity(mx * my);
    for j in 0..my {
        // Row j counts from the south; v is the north-up pixel row, u the column.
        let v = ((h - (j as f64 + 0.5) * c) / pixel_m[1] - 0.5).clamp(0.0, (ny - 1) as f64);
        for i in 0..mx {
            let u = (((i as f64 + 0.5) * c) / pixel_m[0] - 0.5).clamp(0.0, (nx - 1) as f64);
            let (i0, j0) = (u.floor() as usize, v.floor() as usize);
            let (fu, fv) = ((u - i0 as f64) as f32, (v - j0 as f64) as f32);
            let top = at(i0, j0) * (1.0 - fu) + at(i0 + 1, j0) * fu;
            let bottom = at(i0, j0 + 1) * (1.0 - fu) + at(i0 + 1, j0 + 1) * fu;
            data.push(top * (1.0 - fv) + bottom * fv);
        }
    }
    Ok(Grid {
        nx: mx,
        ny: my,
        cell_m: c as f32,
        origin_w: origin,
        data,
    })
}

/// Greyscale PNG, 8 or 16 bits; samples map linearly onto `range`.
pub fn parse_png(
    path: &Path,
    bytes: &[u8],
    cell_m: f32,
    range: HeightRange,
) -> Result<Raster, InputError> {
    let err = |e: png::DecodingError| InputError::format(path, format!("PNG: {e}"));
    let mut dec = png::Decoder::new(Cursor::new(bytes));
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut reader = dec.read_info().map_err(err)?;
    let info = reader.info();
    let (nx, ny) = (info.width as usize, info.height as usize);
    check_size(path, nx, ny)?;
    if info.color_type != png::ColorType::Grayscale {
        return Err(InputError::format(
            path,
            format!("PNG colour type {:?}: expected greyscale", info.color_type),
        ));
    }
    let depth = info.bit_depth;
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).map_err(err)?;
    let buf = &buf[..frame.buffer_size()];
    let vals: Vec<f32> = match depth {
        png::BitDepth::Sixteen => buf
            .chunks_exact(2)
            .map(|c| scale(u16::from_be_bytes([c[0], c[1]]) as f32, 65535.0, range))
            .collect(),
        png::BitDepth::Eight => buf.iter().map(|&b| scale(b as f32, 255.0, range)).collect(),
        d => {
            return Err(InputError::format(
                path,
                format!("PNG bit depth {d:?}: expected 8 or 16"),
            ));
        }
    };
    Ok(Raster {
        heights: from_north_up(nx, ny, cell_m, [0.0, 0.0], vals),
        georeferenced: false,
        georef: None,
    })
}

pub(super) fn scale(v: f32, max: f32, r: HeightRange) -> f32 {
    r.min_m + (r.max_m - r.min_m) * v / max
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn esri_ascii_flips_rows_and_reads_nodata() {
        let text = "ncols 3\nnrows 2\nxllcorner 10\nyllcorner 20\ncellsize 0.5\nNODATA_value -9999\n1 2 3\n4 -9999 6\n";
        let r = parse_esri_ascii(Path::new("t.asc"), text).unwrap();
        let g = &r.heights;
        assert_eq!(
            (g.nx, g.ny, g.cell_m, g.origin_w),
            (3, 2, 0.5, [10.0, 20.0])
        );
        assert_eq!(*g.at(0, 0), 4.0); // south row is the last line
        assert!(g.at(1, 0).is_nan());
        assert_eq!(*g.at(2, 1), 3.0);
    }

    #[test]
    fn esri_ascii_errors_name_the_line() {
        let p = Path::new("t.asc");
        let trunc = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5\n";
        let e = parse_esri_ascii(p, trunc).unwrap_err().to_string();
        assert!(
            e.contains("t.asc") && e.contains("line 7") && e.contains("truncated"),
            "{e}"
        );
        let bad = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n";
        let e = parse_esri_ascii(p, bad).unwrap_err().to_string();
        assert!(e.contains("line 6") && e.contains("`x`"), "{e}");
        let nan = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 NaN\n";
        assert!(
            parse_esri_ascii(p, nan)
                .unwrap_err()
                .to_string()
                .contains("NaN")
        );
        let nocell = "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\n1 2\n";
        assert!(
            parse_esri_ascii(p, nocell)
                .unwrap_err()
                .to_string()
                .contains("cellsize")
        );
        let neg = "ncols -2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n";
        assert!(
            parse_esri_ascii(p, neg)
                .unwrap_err()
                .to_string()
                .contains("ncols")
        );
    }
}
