//! Decoding a TIFF's strips or tiles into one f32 image, in parallel, with progress: the
//! part of reading a large DEM that takes time and memory.

use std::io::Cursor;
use std::path::Path;

use crate::io::InputError;

/// The image's samples as f32, north-up rows, decoded strip by strip or tile by tile, a group
/// of chunks at a time on all cores (each thread with its own decoder over the same bytes),
/// each converted as it comes, so no second full-size copy in the file's sample type exists;
/// progress is reported to [`super::load_progress`].
pub(super) fn read_chunks(
    path: &Path,
    bytes: &[u8],
    dec: &mut tiff::decoder::Decoder<Cursor<&[u8]>>,
    nx: usize,
    ny: usize,
    to_f32: impl Fn(tiff::decoder::DecodingResult) -> Result<Vec<f32>, InputError> + Sync,
) -> Result<Vec<f32>, InputError> {
    use rayon::prelude::*;
    use tiff::decoder::{ChunkType, Decoder};
    let err = |e: tiff::TiffError| InputError::format(path, format!("TIFF: {e}"));
    let n_chunks = match dec.get_chunk_type() {
        ChunkType::Strip => dec.strip_count().map_err(err)?,
        ChunkType::Tile => dec.tile_count().map_err(err)?,
    };
    let (cw, ch) = dec.chunk_dimensions();
    let (cw, ch) = (cw as usize, ch as usize);
    if cw == 0 || ch == 0 {
        return Err(InputError::format(path, "TIFF: zero-sized strips or tiles"));
    }
    let dims: Vec<(usize, usize)> = (0..n_chunks)
        .map(|i| {
            let (w, h) = dec.chunk_data_dimensions(i);
            (w as usize, h as usize)
        })
        .collect();
    let across = nx.div_ceil(cw);
    let mut out = vec![f32::NAN; nx * ny];
    let what = format!("reading {}", path.display());
    const GROUP: u32 = 64;
    for g0 in (0..n_chunks).step_by(GROUP as usize) {
        let g1 = (g0 + GROUP).min(n_chunks);
        let decoded: Vec<Result<Vec<f32>, InputError>> = (g0..g1)
            .into_par_iter()
            .map_init(
                || Decoder::new(Cursor::new(bytes)),
                |d, i| match d {
                    Ok(d) => to_f32(d.read_chunk(i).map_err(err)?),
                    Err(e) => Err(InputError::format(path, format!("TIFF: {e}"))),
                },
            )
            .collect();
        for (i, v) in (g0..g1).zip(decoded) {
            let v = v?;
            let (dw, dh) = dims[i as usize];
            let (x0, y0) = ((i as usize % across) * cw, (i as usize / across) * ch);
            if v.len() != dw * dh || x0 + dw > nx || y0 + dh > ny {
                return Err(InputError::format(
                    path,
                    format!(
                        "TIFF: chunk {i} holds {} samples for {dw} x {dh} at ({x0}, {y0}); expected one band of {nx} x {ny}",
                        v.len()
                    ),
                ));
            }
            for r in 0..dh {
                out[(y0 + r) * nx + x0..][..dw].copy_from_slice(&v[r * dw..(r + 1) * dw]);
            }
        }
        super::load_progress::report(&what, g1 as u64, n_chunks as u64);
    }
    Ok(out)
}
