//! Heightmap, soil, manifest and path loaders on small files written by the tests, their
//! errors on bad input, and random bytes fed to every parser.

use std::io::Cursor;
use std::path::Path;

use hfta::path::PathsFile;
use hfta::terrain::raster::{self, HeightRange};
use hfta::terrain::{SoilLibrary, Terrain};
use proptest::prelude::*;
use tiff::encoder::{Compression, TiffEncoder, colortype, compression};
use tiff::tags::Tag;

const R: HeightRange = HeightRange {
    min_m: 0.0,
    max_m: 2.0,
};

fn tiff_bytes<C: colortype::ColorType>(
    w: u32,
    h: u32,
    data: &[C::Inner],
    comp: Compression,
    nodata: Option<&str>,
) -> Vec<u8>
where
    [C::Inner]: tiff::encoder::TiffValue,
{
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap().with_compression(comp);
        let mut img = enc.new_image::<C>(w, h).unwrap();
        img.encoder()
            .write_tag(Tag::ModelPixelScaleTag, &[0.5f64, 0.5, 0.0][..])
            .unwrap();
        img.encoder()
            .write_tag(
                Tag::ModelTiepointTag,
                &[0.0f64, 0.0, 0.0, 100.0, 200.0, 0.0][..],
            )
            .unwrap();
        if let Some(nd) = nodata {
            img.encoder().write_tag(Tag::GdalNodata, nd).unwrap();
        }
        img.write_data(data).unwrap();
    }
    buf.into_inner()
}

fn comps() -> Vec<(&'static str, Compression)> {
    vec![
        ("none", Compression::Uncompressed),
        ("lzw", Compression::Lzw),
        (
            "deflate",
            Compression::Deflate(compression::DeflateLevel::Balanced),
        ),
    ]
}

#[test]
fn geotiff_sample_types_and_compressions() {
    let p = Path::new("t.tif");
    for (name, comp) in comps() {
        let b = tiff_bytes::<colortype::Gray8>(3, 2, &[1, 2, 3, 4, 5, 6], comp, Some("5"));
        let r = raster::parse_geotiff(p, &b, 1.0, None).unwrap();
        let g = &r.heights;
        assert!(r.georeferenced, "{name}");
        assert_eq!((g.nx, g.ny, g.cell_m), (3, 2, 0.5));
        // Local metres from the south-west corner; the tiepoint's coordinates in the GeoRef.
        assert_eq!(g.origin_w, [0.0, 0.0]);
        assert_eq!(r.georef.as_ref().unwrap().origin, [100.0, 199.0]);
        assert_eq!(*g.at(0, 1), 1.0, "{name}: north row first in the file");
        assert_eq!(*g.at(0, 0), 4.0);
        assert!(g.at(1, 0).is_nan(), "{name}: nodata");

        let b = tiff_bytes::<colortype::Gray16>(2, 2, &[0, 65535, 100, 200], comp, None);
        let r = raster::parse_geotiff(p, &b, 1.0, Some(R)).unwrap();
        assert!(
            (r.heights.at(1, 1) - 2.0).abs() < 1e-6,
            "{name}: u16 with range"
        );

        let b = tiff_bytes::<colortype::GrayI16>(2, 1, &[-5, 7], comp, Some("-9999"));
        let r = raster::parse_geotiff(p, &b, 1.0, None).unwrap();
        assert_eq!(r.heights.data, vec![-5.0, 7.0], "{name}: i16 metres");

        let b = tiff_bytes::<colortype::GrayI32>(2, 1, &[-70_000, 8_848], comp, None);
        let r = raster::parse_geotiff(p, &b, 1.0, None).unwrap();
        assert_eq!(
            r.heights.data,
            vec![-70_000.0, 8_848.0],
            "{name}: i32 metres"
        );
        let b =
            tiff_bytes::<colortype::Gray64Float>(2, 1, &[4321.25, -32768.0], comp, Some("-32768"));
        let r = raster::parse_geotiff(p, &b, 1.0, None).unwrap();
        assert_eq!(r.heights.data[0], 4321.25, "{name}: f64");
        assert!(r.heights.data[1].is_nan(), "{name}: f64 nodata");
        let b =
            tiff_bytes::<colortype::Gray32Float>(2, 1, &[-9999.0, -9999.0], comp, Some("-9999"));
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("t.tif"), &b).unwrap();
        let m = "name = \"n\"\ncell_m = 0.5\n[height.file]\npath = \"t.tif\"\n[soil]\ndefault = \"roams-sand\"\n";
        std::fs::write(dir.path().join("n.toml"), m).unwrap();
        let e = Terrain::load(dir.path().join("n.toml").to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.tif") && e.contains("no finite height"),
            "{name}: {e}"
        );
        let b = tiff_bytes::<colortype::Gray32Float>(2, 1, &[1.5, -9999.0], comp, Some("-9999"));
        let r = raster::parse_geotiff(p, &b, 1.0, None).unwrap();
        assert_eq!(r.heights.data[0], 1.5, "{name}: f32");
        assert!(r.heights.data[1].is_nan(), "{name}: f32 nodata");
    }
}

#[test]
fn truncated_geotiff_is_an_error_naming_the_file() {
    let b = tiff_bytes::<colortype::Gray16>(16, 16, &[7u16; 256], Compression::Lzw, None);
    for cut in [8, b.len() / 2, b.len() - 4] {
        let e = raster::parse_geotiff(Path::new("cut.tif"), &b[..cut], 1.0, None);
        if let Err(e) = e {
            assert!(e.to_string().contains("cut.tif"), "{e}");
        }
    }
    let e = raster::parse_geotiff(Path::new("cut.tif"), &b[..8], 1.0, None).unwrap_err();
    assert!(e.to_string().contains("cut.tif"));
}

/// A 16384 x 16384 Deflate TIFF of zeros (a few hundred KB on disk, 268 million samples):
/// refused from its header before a byte is decoded, naming the file and the budget.
#[test]
fn a_small_file_of_a_huge_raster_is_refused_before_decoding() {
    let (w, h) = (16384u32, 16384u32);
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf)
            .unwrap()
            .with_compression(Compression::Deflate(compression::DeflateLevel::Fast));
        // The whole image at once: tiff 0.10's `write_strip` alone leaves the data
        // uncompressed under a Deflate tag.
        enc.write_image::<colortype::Gray8>(w, h, &vec![0u8; (w * h) as usize])
            .unwrap();
    }
    let bytes = buf.into_inner();
    assert!(bytes.len() < 4 << 20, "{} bytes", bytes.len());
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("huge.tif"), &bytes).unwrap();
    let m = "name = \"h\"\ncell_m = 1\n[height.file]\npath = \"huge.tif\"\n[soil]\ndefault = \"roams-sand\"\n";
    std::fs::write(dir.path().join("h.toml"), m).unwrap();
    let e = Terrain::load(dir.path().join("h.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("huge.tif") && e.contains("16384 x 16384") && e.contains("67108864 cells"),
        "{e}"
    );
}

fn png_bytes(w: u32, h: u32, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(depth);
        let mut wr = enc.write_header().unwrap();
        wr.write_image_data(data).unwrap();
    }
    out
}

#[test]
fn png_16_bit_and_8_bit() {
    let mut data = Vec::new();
    for v in [0u16, 65535, 32768, 1000] {
        data.extend_from_slice(&v.to_be_bytes());
    }
    let b = png_bytes(2, 2, png::BitDepth::Sixteen, &data);
    let r = raster::parse_png(Path::new("h.png"), &b, 0.2, R).unwrap();
    assert_eq!(*r.heights.at(1, 1), 2.0);
    assert_eq!(r.heights.cell_m, 0.2);
    let b = png_bytes(2, 1, png::BitDepth::Eight, &[0, 255]);
    let r = raster::parse_png(Path::new("h.png"), &b, 0.2, R).unwrap();
    assert_eq!(r.heights.data, vec![0.0, 2.0]);
    let e = raster::parse_png(Path::new("h.png"), &b[..b.len() - 20], 0.2, R).unwrap_err();
    assert!(e.to_string().contains("h.png"));
}

fn write(dir: &Path, name: &str, body: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn manifest_with_file_heightmap_resamples_and_scales() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "h.asc", b"ncols 4\nnrows 4\nxllcorner 0\nyllcorner 0\ncellsize 0.5\nNODATA_value -1\n1 1 1 1\n1 1 1 1\n1 1 -1 1\n1 1 1 1\n");
    let m = write(
        dir.path(),
        "t.toml",
        b"name='t'\ncell_m=0.25\n[height.file]\npath='h.asc'\nz_scale=2.0\n[soil]\ndefault='clay'\nregions=[{class='wood-board', rect_m=[0,0,1,1]}]\n[[obstacles]]\ncircle_m=[1.8,1.8,0.2]\n",
    );
    let t = Terrain::load(m.to_str().unwrap()).unwrap();
    assert_eq!((t.height.nx, t.height.ny, t.height.cell_m), (8, 8, 0.25));
    assert_eq!(*t.height.at(0, 0), 2.0);
    assert!(
        t.obstacle.data.iter().any(|o| *o),
        "nodata and obstacle cells are blocked"
    );
    assert_eq!(t.soils.len(), 2);
    assert_eq!(t.soils[*t.soil.at(0, 0) as usize].name, "wood-board");
    assert_eq!(t.soils[*t.soil.at(7, 7) as usize].name, "clay");
}

#[test]
fn soil_map_from_a_class_image() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "soil.png",
        &png_bytes(2, 1, png::BitDepth::Eight, &[0, 255]),
    );
    let m = write(
        dir.path(),
        "t.toml",
        b"name='t'\ncell_m=0.5\n[height.flat]\nsize_m=[2.0,1.0]\n[soil]\ndefault='clay'\nimage='soil.png'\nclasses={ '0' = 'beach-sand', '255' = 'wood-board' }\n",
    );
    let t = Terrain::load(m.to_str().unwrap()).unwrap();
    assert_eq!(t.soils[*t.soil.at(0, 0) as usize].name, "beach-sand");
    assert_eq!(t.soils[*t.soil.at(3, 1) as usize].name, "wood-board");
    let bad = write(
        dir.path(),
        "u.toml",
        b"name='t'\ncell_m=0.5\n[height.flat]\nsize_m=[2.0,1.0]\n[soil]\ndefault='clay'\nimage='soil.png'\nclasses={ '0' = 'beach-sand' }\n",
    );
    let e = Terrain::load(bad.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("soil.png") && e.contains("255"), "{e}");
}

#[test]
fn manifest_errors_name_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str)] = &[
        (
            "name='t'\ncell_m=0.1\n[height.flat]\nsize_m=[2,2]\n[soil]\ndefault='moon-cheese'\n",
            "soil.default",
        ),
        (
            "name='t'\ncell_m=0.1\n[height.flat]\nsize_m=[2,'x']\n[soil]\ndefault='clay'\n",
            "height.flat.size_m[1]",
        ),
        (
            "name='t'\ncell_m=-1\n[height.flat]\nsize_m=[2,2]\n[soil]\ndefault='clay'\n",
            "cell_m",
        ),
        (
            "name='t'\ncell_m=0.1\n[height.flat]\n[soil]\ndefault='clay'\n",
            "size_m",
        ),
        (
            "name='t'\ncell_m=0.1\n[height.volcano]\n[soil]\ndefault='clay'\n",
            "volcano",
        ),
        (
            "name='t'\ncell_m=0.1\n[height.file]\npath='missing.asc'\n[soil]\ndefault='clay'\n",
            "missing.asc",
        ),
        (
            "name='t'\ncell_m=0.1\n[height.file]\npath='h.png'\n[soil]\ndefault='clay'\n",
            "range",
        ),
        (
            "name='t'\ncell_m=0.1\n[height.flat]\nsize_m=[2,2]\n[soil]\ndefault='clay'\n[[obstacles]]\nrect_m=[1,1,0,0]\n",
            "obstacles[0]",
        ),
    ];
    write(
        dir.path(),
        "h.png",
        &png_bytes(1, 1, png::BitDepth::Eight, &[0]),
    );
    for (k, (body, needle)) in cases.iter().enumerate() {
        let m = write(dir.path(), &format!("m{k}.toml"), body.as_bytes());
        let e = Terrain::load(m.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            e.contains(needle),
            "case {k}: `{e}` should mention `{needle}`"
        );
        assert!(
            e.contains(".toml") || e.contains(".asc") || e.contains(".png"),
            "case {k}: `{e}` names no file"
        );
    }
}

#[test]
fn every_shipped_terrain_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") && p.file_name().unwrap() != "soils.toml" {
            let t = Terrain::load(p.to_str().unwrap()).unwrap_or_else(|e| panic!("{e}"));
            assert!(t.height.data.iter().any(|v| v.is_finite()));
            for path in &t.paths {
                path.validate(Some(t.height.extent_w()))
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            }
            n += 1;
        }
    }
    assert!(n >= 12, "expected the shipped terrains, found {n}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, .. ProptestConfig::default() })]

    #[test]
    fn parsers_never_panic_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let p = Path::new("fuzz");
        let text = String::from_utf8_lossy(&bytes);
        let _ = raster::parse_esri_ascii(p, &text);
        let _ = raster::parse_geotiff(p, &bytes, 1.0, None);
        let _ = raster::parse_png(p, &bytes, 1.0, R);
        let _ = hfta::terrain::pgm::parse_pgm(p, &bytes, 1.0, R);
        let _ = SoilLibrary::parse(p, &text);
        let _ = PathsFile::parse(p, &text);
        let _ = Terrain::from_manifest_text(Path::new("fuzz.toml"), &text);
    }

    #[test]
    fn parsers_never_panic_on_mutated_valid_files(pos in 0usize..400, byte in any::<u8>(), cut in 0usize..400) {
        let asc = b"ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5 6\n".to_vec();
        let tif = tiff_bytes::<colortype::Gray16>(4, 4, &[9u16; 16], Compression::Lzw, Some("0"));
        let pgm = b"P5 2 2 255\n\x01\x02\x03\x04".to_vec();
        let pngb = png_bytes(2, 2, png::BitDepth::Eight, &[1, 2, 3, 4]);
        for mut f in [asc, tif, pgm, pngb] {
            if !f.is_empty() {
                let k = pos % f.len();
                f[k] = byte;
                f.truncate(cut.max(1).min(f.len()));
            }
            let p = Path::new("fuzz");
            let _ = raster::parse_esri_ascii(p, &String::from_utf8_lossy(&f));
            let _ = raster::parse_geotiff(p, &f, 1.0, None);
            let _ = raster::parse_png(p, &f, 1.0, R);
            let _ = hfta::terrain::pgm::parse_pgm(p, &f, 1.0, R);
        }
    }
}
