//! Real-DEM georeferencing end to end: a geographic (lon/lat) GeoTIFF with GeoKeys, written
//! here like an SRTM 1-arc-second tile, plans from `--coords crs` start and goal, and its
//! GeoJSON comes back (with GDAL's `ogrinfo`, an independent reader, where installed) with the
//! right CRS, feature count and the start and goal within half a pixel. A UTM DEM's GeoJSON
//! lands at the right longitude and latitude.

mod common;

use std::io::Cursor;
use std::path::Path;
use std::process::Command;

use tiff::encoder::{TiffEncoder, colortype};
use tiff::tags::Tag;

/// An f32 GeoTIFF, north row first, with pixel scale, tiepoint and GeoKeys.
fn geotiff(path: &Path, w: u32, h: u32, z: &[f32], scale: [f64; 2], tie: [f64; 2], keys: &[u16]) {
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap();
        let mut img = enc.new_image::<colortype::Gray32Float>(w, h).unwrap();
        let e = img.encoder();
        e.write_tag(Tag::ModelPixelScaleTag, &[scale[0], scale[1], 0.0][..])
            .unwrap();
        e.write_tag(
            Tag::ModelTiepointTag,
            &[0.0, 0.0, 0.0, tie[0], tie[1], 0.0][..],
        )
        .unwrap();
        e.write_tag(Tag::GeoKeyDirectoryTag, keys).unwrap();
        img.write_data(z).unwrap();
    }
    std::fs::write(path, buf.into_inner()).unwrap();
}

fn hill(w: usize, h: usize, px_m: f64) -> Vec<f32> {
    (0..h)
        .flat_map(|r| {
            (0..w).map(move |c| {
                let (x, y) = (c as f64 - 0.6 * w as f64, r as f64 - 0.5 * h as f64);
                (300.0 + 40.0 * (-(x * x + y * y) / 400.0).exp() + 0.002 * px_m * c as f64) as f32
            })
        })
        .collect()
}

fn hfta(dir: &Path, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn manifest(dir: &Path, tif: &str, cell_m: f32) {
    let m = format!(
        "name = \"dem\"\ncell_m = {cell_m}\ntriage = \"abs:0.2,0.5\"\n[height.file]\npath = \"{tif}\"\n[soil]\ndefault = \"roams-sand\"\n"
    );
    std::fs::write(dir.join("dem.toml"), m).unwrap();
}

/// ogrinfo's summary of a GeoJSON file, or None (with a message) where GDAL is missing and
/// HFTA_REQUIRE_GDAL is unset.
fn ogrinfo(path: &Path) -> Option<String> {
    match Command::new("ogrinfo")
        .args(["-ro", "-al", "-so"])
        .arg(path)
        .output()
    {
        Ok(o) => {
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            Some(String::from_utf8_lossy(&o.stdout).into_owned())
        }
        Err(_) if std::env::var_os("HFTA_REQUIRE_GDAL").is_some() => {
            panic!(
                "HFTA_REQUIRE_GDAL is set but ogrinfo is missing (scripts/setup-system.sh --gdal)"
            )
        }
        Err(_) => {
            eprintln!("skipping the ogrinfo check: no GDAL (scripts/setup-system.sh --gdal)");
            None
        }
    }
}

#[test]
fn a_geographic_dem_plans_from_lon_lat_and_its_geojson_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 1 arc-second pixels at 34.2 N: about 25.6 m east-west, 30.8 m north-south.
    let (w, h, px) = (120usize, 100usize, 1.0 / 3600.0);
    let (lon0, lat_n) = (-118.20, 34.22);
    geotiff(
        &d.join("srtm.tif"),
        w as u32,
        h as u32,
        &hill(w, h, 25.0),
        [px, px],
        [lon0, lat_n],
        &[1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326],
    );
    manifest(d, "srtm.tif", 25.0);
    let (start, goal) = ([-118.195, 34.205], [-118.172, 34.21]);
    let out = hfta(
        d,
        &[
            "plan",
            "dem.toml",
            "--coords",
            "crs",
            "--start",
            &format!("{},{}", start[0], start[1]),
            "--goal",
            &format!("{},{}", goal[0], goal[1]),
            "--candidates",
            "16",
            "--rover",
            "p3at",
            "--geojson",
            "plan.geojson",
        ],
    );
    assert!(
        out.contains("17 LineStrings in WGS84 lon/lat from EPSG:4326"),
        "{out}"
    );
    let gj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("plan.geojson")).unwrap()).unwrap();
    let feats = gj["features"].as_array().unwrap();
    assert_eq!(feats.len(), 17);
    let chosen = feats
        .iter()
        .find(|f| f["properties"]["role"] == "chosen")
        .unwrap();
    let pts = chosen["geometry"]["coordinates"].as_array().unwrap();
    let at = |k: usize| [pts[k][0].as_f64().unwrap(), pts[k][1].as_f64().unwrap()];
    for (p, want) in [(at(0), start), (at(pts.len() - 1), goal)] {
        assert!(
            (p[0] - want[0]).abs() < 0.5 * px && (p[1] - want[1]).abs() < 0.5 * px,
            "{p:?} vs {want:?}"
        );
    }
    // plan.json keeps the DEM's own coordinates of the chosen path.
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["crs"]["georef"]["crs"], "EPSG:4326");
    let p0 = &plan["crs"]["points"][0];
    assert!((p0[0].as_f64().unwrap() - start[0]).abs() < 0.5 * px);
    if let Some(info) = ogrinfo(&d.join("plan.geojson")) {
        assert!(info.contains("Feature Count: 17"), "{info}");
        assert!(info.contains("WGS 84"), "{info}");
        assert!(info.contains("Geometry: Line String"), "{info}");
    }
    // The plan's GeoJSON ranked again as routes from GIS: the plan's ranking, and GeoJSON out.
    let rank = |routes: &str| {
        let out = hfta(
            d,
            &[
                "rank",
                "dem.toml",
                "--paths",
                routes,
                "--rover",
                "p3at",
                "--out",
                "rank.json",
                "--geojson",
                "ranked.geojson",
            ],
        );
        assert!(
            out.contains("wrote ranked.geojson (16 LineStrings"),
            "{out}"
        );
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("rank.json")).unwrap()).unwrap();
        r["ranking"].as_array().unwrap().clone()
    };
    // The plan's ranking, bit for bit: the file's 9 decimals bring every point back to the
    // f32 it was rolled out from, and a path already resampled at the rollouts' spacing is
    // rolled out as it is (`path::resample`), so every rollout repeats the plan's.
    let same_as_plan = |ranking: &[serde_json::Value]| {
        common::geo::assert_same_ranking(ranking, plan["ranking"].as_array().unwrap())
    };
    same_as_plan(&rank("plan.geojson"));
    // Routes as GDAL writes them (ogr2ogr, EPSG:4326), where GDAL is installed; one in
    // another CRS is refused with the command that reprojects it.
    if ogrinfo(&d.join("ranked.geojson")).is_some() {
        let ogr = |args: &[&str]| common::geo::ogr2ogr(d, args);
        common::geo::ogr2ogr_wgs84(d, "routes.geojson", "plan.geojson");
        same_as_plan(&rank("routes.geojson"));
        ogr(&[
            "-f",
            "GeoJSON",
            "-t_srs",
            "EPSG:32611",
            "utm.geojson",
            "plan.geojson",
        ]);
        let o = Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args([
                "rank",
                "dem.toml",
                "--paths",
                "utm.geojson",
                "--rover",
                "p3at",
            ])
            .current_dir(d)
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && e.contains("ogr2ogr -t_srs EPSG:4326"),
            "{e}"
        );
    }
}

/// A 100 x 80 DEM of 10 m pixels in UTM 11N (EPSG 32611), north-west corner at 392,000 E,
/// 3,786,000 N, and its manifest `dem.toml`.
fn utm_dem(d: &Path) {
    let (w, h) = (100usize, 80usize);
    geotiff(
        &d.join("utm.tif"),
        w as u32,
        h as u32,
        &hill(w, h, 10.0),
        [10.0, 10.0],
        [392_000.0, 3_786_000.0],
        &[
            1, 1, 0, 3, 1024, 0, 1, 1, 3072, 0, 1, 32611, 3076, 0, 1, 9001,
        ],
    );
    manifest(d, "utm.tif", 10.0);
}

#[test]
fn a_utm_dem_writes_geojson_at_its_longitude_and_latitude() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    utm_dem(d);
    hfta(
        d,
        &[
            "plan",
            "dem.toml",
            "--coords",
            "crs",
            "--start",
            "392100,3785400",
            "--goal",
            "392800,3785500",
            "--candidates",
            "8",
            "--rover",
            "p3at",
            "--geojson",
            "plan.geojson",
        ],
    );
    let gj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("plan.geojson")).unwrap()).unwrap();
    let p = &gj["features"][0]["geometry"]["coordinates"][0];
    // 392,100 E 3,785,400 N in 11N: GDAL's `gdaltransform -s_srs EPSG:32611 -t_srs EPSG:4326`
    // gives -118.171186101, 34.204041055 (within a centimetre, 1e-7 deg).
    let (lon, lat) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
    assert!(
        (lon + 118.171186101).abs() < 2e-7 && (lat - 34.204041055).abs() < 2e-7,
        "{lon} {lat}"
    );
    if let Some(info) = ogrinfo(&d.join("plan.geojson")) {
        assert!(info.contains("Feature Count: 9"), "{info}");
    }
    // Its lon/lat GeoJSON ranked again on the UTM DEM (forward transverse Mercator): the
    // plan's chosen path.
    let out = hfta(
        d,
        &[
            "rank",
            "dem.toml",
            "--paths",
            "plan.geojson",
            "--rover",
            "p3at",
            "--out",
            "rank.json",
        ],
    );
    assert!(out.contains("8 paths"), "{out}");
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("plan.json")).unwrap()).unwrap();
    let rank: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("rank.json")).unwrap()).unwrap();
    assert_eq!(rank["ranking"][0]["name"], plan["ranking"][0]["name"]);
}

/// An integer-metre DEM at 5 m cells (a gentle hill on a 2% plain): its rounding alone is
/// 0.29 m rms and a metre of range in every window, which marked nearly every cell not
/// traversable. Without the rounding's own noise the goodness is close to that of the same
/// hill in continuous heights.
#[test]
fn quantized_heights_are_not_read_as_rough_ground() {
    let dir = tempfile::tempdir().unwrap();
    let (n, cell) = (120usize, 5.0f64);
    let height = |c: usize, r: usize| {
        let (x, y) = (c as f64 * cell, r as f64 * cell);
        0.02 * x + 12.0 * (-((x - 300.0).powi(2) + (y - 300.0).powi(2)) / 2.0e4).exp()
    };
    let mut maps = Vec::new();
    for (name, round) in [("int", true), ("float", false)] {
        let mut asc = format!("ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize {cell}\n");
        for r in 0..n {
            let row: Vec<String> = (0..n)
                .map(|c| {
                    let z = height(c, n - 1 - r);
                    if round {
                        format!("{}", z.round())
                    } else {
                        format!("{z:.4}")
                    }
                })
                .collect();
            asc += &(row.join(" ") + "\n");
        }
        std::fs::write(dir.path().join(format!("{name}.asc")), asc).unwrap();
        let m = format!(
            "name = \"{name}\"\ncell_m = 5\n[height.file]\npath = \"{name}.asc\"\n[soil]\ndefault = \"roams-sand\"\n"
        );
        let p = dir.path().join(format!("{name}.toml"));
        std::fs::write(&p, m).unwrap();
        let t = hfta::terrain::Terrain::load(p.to_str().unwrap()).unwrap();
        assert_eq!(
            t.vertical_step_m,
            if round { Some(1.0) } else { None },
            "{name}"
        );
        let gp = hfta::terrain::maps::GoodnessParams {
            footprint_radius_m: 5.0,
            ..Default::default()
        };
        maps.push(hfta::terrain::maps::compute(&t, &gp, t.triage).unwrap());
    }
    let (q, f) = (&maps[0].goodness.data, &maps[1].goodness.data);
    let good = q.iter().filter(|g| **g > 0.0).count() as f64 / q.len() as f64;
    assert!(
        good > 0.9,
        "{:.0}% of the cells with goodness",
        good * 100.0
    );
    let mean_diff = q
        .iter()
        .zip(f)
        .map(|(a, b)| (a - b).abs() as f64)
        .sum::<f64>()
        / q.len() as f64;
    assert!(mean_diff < 0.15, "{mean_diff}");
}

#[test]
fn the_vertical_step_of_quantized_heights_is_found() {
    use hfta::terrain::manifest::vertical_step;
    let ints: Vec<f32> = (0..500).map(|k| ((k * 37) % 23) as f32 + 1200.0).collect();
    assert_eq!(vertical_step(&ints), Some(1.0));
    let dm: Vec<f32> = (0..500)
        .map(|k| ((k * 7) % 31) as f32 * 0.1 - 3.0)
        .collect();
    assert!((vertical_step(&dm).unwrap() - 0.1).abs() < 1e-4);
    let smooth: Vec<f32> = (0..500).map(|k| (k as f32 * 0.0137).sin() * 40.0).collect();
    assert_eq!(vertical_step(&smooth), None);
    assert_eq!(vertical_step(&[5.0; 10]), None);
    let mut holes = ints.clone();
    holes[3] = f32::NAN;
    assert_eq!(vertical_step(&holes), Some(1.0));
}

/// `--window` cuts a DEM in its own coordinates before resampling; the cut keeps the DEM's
/// frame (its corners map back to the window), plans, and a window off the DEM or on a
/// generated terrain is an error naming the field.
#[test]
fn a_window_cuts_the_dem_in_its_own_coordinates() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    utm_dem(d);
    let spec = d.join("dem.toml");
    let spec = spec.to_str().unwrap();
    let win = [392_200.0, 3_785_300.0, 392_700.0, 3_785_700.0];
    let t = hfta::terrain::Terrain::load_window(spec, Some(win)).unwrap();
    assert_eq!((t.height.nx, t.height.ny), (50, 40));
    let g = t.georef.as_ref().unwrap();
    let [x0, y0, x1, y1] = t.height.extent_w();
    let (a, b) = (g.to_crs([x0, y0]), g.to_crs([x1, y1]));
    for (got, want) in [a[0], a[1], b[0], b[1]].iter().zip(win) {
        assert!((got - want).abs() < 0.5, "{got} vs {want}");
    }
    hfta(
        d,
        &[
            "plan",
            "dem.toml",
            "--coords",
            "crs",
            "--window",
            "392200,3785300,392700,3785700",
            "--start",
            "392250,3785400",
            "--goal",
            "392650,3785350",
            "--candidates",
            "8",
            "--rover",
            "p3at",
        ],
    );
    let e = hfta::terrain::Terrain::load_window(spec, Some([0.0, 0.0, 10.0, 10.0]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("height.window") && e.contains("2 x 2"), "{e}");
    let e = hfta::terrain::Terrain::load_window("hemisphere", Some(win))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("height.window") && e.contains("generated"),
        "{e}"
    );
}

/// GTRasterTypeGeoKey PixelIsPoint puts the tiepoint at the centre of pixel (0, 0), so the
/// raster's corner is half a pixel further out than for PixelIsArea (GDAL's reading).
#[test]
fn pixel_is_point_moves_the_corner_half_a_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let z = vec![1.0f32; 16];
    let corner = |raster_type: u16| {
        let p = dir.path().join(format!("t{raster_type}.tif"));
        geotiff(
            &p,
            4,
            4,
            &z,
            [10.0, 10.0],
            [500_000.0, 4_000_000.0],
            &[
                1,
                1,
                0,
                3,
                1024,
                0,
                1,
                1,
                1025,
                0,
                1,
                raster_type,
                3072,
                0,
                1,
                32633,
            ],
        );
        let r = hfta::terrain::raster::parse_geotiff(&p, &std::fs::read(&p).unwrap(), 1.0, None)
            .unwrap();
        r.georef.unwrap().origin
    };
    // Area: the tiepoint is the north-west corner; the south-west corner is 40 m south.
    assert_eq!(corner(1), [500_000.0, 3_999_960.0]);
    // Point: the north-west corner is 5 m west and 5 m north of the tiepoint (gdalinfo on
    // the same file: Lower Left (499995.000, 3999965.000)).
    assert_eq!(corner(2), [499_995.0, 3_999_965.0]);
}

/// A ModelTransformationTag that scales and translates reads as the same pixel scale and
/// tiepoint; one that rotates is an error that says what to do.
#[test]
fn a_model_transformation_reads_as_scale_and_tiepoint() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, m: [f64; 16]| {
        let mut buf = Cursor::new(Vec::new());
        {
            let mut enc = TiffEncoder::new(&mut buf).unwrap();
            let mut img = enc.new_image::<colortype::Gray32Float>(4, 4).unwrap();
            img.encoder()
                .write_tag(Tag::ModelTransformationTag, &m[..])
                .unwrap();
            let keys: [u16; 12] = [1, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 32633];
            img.encoder()
                .write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
                .unwrap();
            img.write_data(&[2.0f32; 16]).unwrap();
        }
        let p = dir.path().join(name);
        std::fs::write(&p, buf.into_inner()).unwrap();
        hfta::terrain::raster::parse_geotiff(&p, &std::fs::read(&p).unwrap(), 1.0, None)
    };
    let m = [
        10.0,
        0.0,
        0.0,
        500_000.0,
        0.0,
        -10.0,
        0.0,
        4_000_000.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
    ];
    let r = write("m.tif", m).unwrap();
    assert_eq!(r.heights.cell_m, 10.0);
    assert_eq!(r.georef.unwrap().origin, [500_000.0, 3_999_960.0]);
    let mut rot = m;
    rot[1] = 2.0;
    let e = write("rot.tif", rot).unwrap_err().to_string();
    assert!(
        e.contains("ModelTransformationTag") && e.contains("gdalwarp"),
        "{e}"
    );
    // The command the error gives makes a raster hfta reads, where GDAL is installed.
    let cmd: Vec<&str> = e
        .split("up first: ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(cmd[0], "gdalwarp");
    match Command::new(cmd[0]).args(&cmd[1..]).output() {
        Ok(o) => {
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let out = Path::new(cmd[cmd.len() - 1]);
            let r =
                hfta::terrain::raster::parse_geotiff(out, &std::fs::read(out).unwrap(), 1.0, None)
                    .unwrap();
            assert!(
                r.heights.data.iter().any(|z| (*z - 2.0).abs() < 1e-6),
                "the heights came through"
            );
        }
        Err(_) if std::env::var_os("HFTA_REQUIRE_GDAL").is_some() => {
            panic!(
                "HFTA_REQUIRE_GDAL is set but gdalwarp is missing (scripts/setup-system.sh --gdal)"
            )
        }
        Err(_) => {
            eprintln!("skipping the gdalwarp check: no GDAL (scripts/setup-system.sh --gdal)")
        }
    }
}

/// GeoTIFF layouts as GDAL writes them (`gdal_translate` from an ASCII grid the test writes):
/// striped and tiled, uncompressed, LZW, Deflate and PackBits, horizontal (2) and
/// floating-point (3) predictors, i16 and f32 samples, BigTIFF; every one reads back to the
/// grid's own values, origin and cell. Skipped without GDAL unless HFTA_REQUIRE_GDAL is set.
#[test]
fn gdal_written_layouts_read_back_to_the_source_grid() {
    if Command::new("gdal_translate")
        .arg("--version")
        .output()
        .is_err()
    {
        assert!(
            std::env::var_os("HFTA_REQUIRE_GDAL").is_none(),
            "HFTA_REQUIRE_GDAL is set but gdal_translate is missing"
        );
        eprintln!(
            "skipping the GDAL layout test: no gdal_translate (scripts/setup-system.sh --gdal)"
        );
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let (nx, ny, cell) = (301usize, 203usize, 2.0f64);
    // Integer-valued heights so i16 holds them exactly; the south-west corner at (500000, 4e6).
    let z = |i: usize, j: usize| ((i * 7 + j * 13) % 500) as f64 - 100.0;
    let mut asc = format!(
        "ncols {nx}\nnrows {ny}\nxllcorner 500000\nyllcorner 4000000\ncellsize {cell}\nNODATA_value -9999\n"
    );
    for r in 0..ny {
        let j = ny - 1 - r; // ASCII grids list the north row first
        let row: Vec<String> = (0..nx)
            .map(|i| {
                if (i, j) == (5, 7) {
                    "-9999".into()
                } else {
                    format!("{}", z(i, j))
                }
            })
            .collect();
        asc.push_str(&row.join(" "));
        asc.push('\n');
    }
    let src = d.path().join("src.asc");
    std::fs::write(&src, asc).unwrap();
    let cases: &[(&str, &[&str])] = &[
        ("strip-none-f32", &["-ot", "Float32"]),
        (
            "strip-lzw-pred2-i16",
            &["-ot", "Int16", "-co", "COMPRESS=LZW", "-co", "PREDICTOR=2"],
        ),
        (
            "tiled-deflate-pred3-f32",
            &[
                "-ot",
                "Float32",
                "-co",
                "TILED=YES",
                "-co",
                "COMPRESS=DEFLATE",
                "-co",
                "PREDICTOR=3",
            ],
        ),
        (
            "tiled-packbits-i16",
            &[
                "-ot",
                "Int16",
                "-co",
                "TILED=YES",
                "-co",
                "BLOCKXSIZE=64",
                "-co",
                "BLOCKYSIZE=32",
                "-co",
                "COMPRESS=PACKBITS",
            ],
        ),
        (
            "bigtiff-tiled-lzw-f32",
            &[
                "-ot",
                "Float32",
                "-co",
                "BIGTIFF=YES",
                "-co",
                "TILED=YES",
                "-co",
                "COMPRESS=LZW",
            ],
        ),
    ];
    for (name, opts) in cases {
        let tif = d.path().join(format!("{name}.tif"));
        let o = Command::new("gdal_translate")
            .args(["-q", "-of", "GTiff", "-a_srs", "EPSG:32611"])
            .args(*opts)
            .arg(&src)
            .arg(&tif)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let bytes = std::fs::read(&tif).unwrap();
        let r = hfta::terrain::raster::parse_geotiff(&tif, &bytes, 1.0, None)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let h = &r.heights;
        assert_eq!((h.nx, h.ny, h.cell_m), (nx, ny, cell as f32), "{name}");
        let g = r.georef.as_ref().expect("GeoKeys");
        let sw = g.to_crs([0.0, 0.0]);
        assert!(
            (sw[0] - 500000.0).abs() < 1e-6 && (sw[1] - 4000000.0).abs() < 1e-6,
            "{name}: {sw:?}"
        );
        for j in 0..ny {
            for i in 0..nx {
                let got = *h.at(i, j);
                if (i, j) == (5, 7) {
                    assert!(got.is_nan(), "{name}: nodata at (5, 7) read as {got}");
                } else {
                    assert_eq!(got as f64, z(i, j), "{name}: cell ({i}, {j})");
                }
            }
        }
    }
}

/// A DEM file given where a terrain is expected loads at its own cell; a TIFF without a pixel
/// scale cannot, and says to give a manifest with `cell_m`.
#[test]
fn a_bare_dem_is_a_terrain_at_its_own_cell() {
    let d = tempfile::tempdir().unwrap();
    utm_dem(d.path());
    let t = hfta::terrain::Terrain::load(d.path().join("utm.tif").to_str().unwrap()).unwrap();
    assert_eq!(
        (t.name.as_str(), t.height.nx, t.height.ny, t.height.cell_m),
        ("utm", 100, 80, 10.0)
    );
    assert!(t.georef.is_some());
    // The same heights as the manifest at 10 m.
    let m = hfta::terrain::Terrain::load(d.path().join("dem.toml").to_str().unwrap()).unwrap();
    assert_eq!(t.height.data, m.height.data);
    let plain = d.path().join("plain.tif");
    let mut buf = Cursor::new(Vec::new());
    TiffEncoder::new(&mut buf)
        .unwrap()
        .write_image::<colortype::Gray32Float>(4, 3, &[1.0; 12])
        .unwrap();
    std::fs::write(&plain, buf.into_inner()).unwrap();
    let e = hfta::terrain::Terrain::load(plain.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cell_m") && e.contains("plain.tif"), "{e}");
}
