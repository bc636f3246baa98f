//! The maps on real public DEMs (lon/lat GeoTIFFs of tens and hundreds of metres, fetched by
//! `scripts/fetch-dems.sh`; skipped with a message where they are missing, unless
//! HFTA_REQUIRE_DEMS is set): goodness at the DEM's own scale and triage from the rover's
//! limits, held against slope computed here by Horn's method (a 3 x 3 Sobel gradient, not the
//! maps' plane fit) on the same heights.

mod common;

use std::path::PathBuf;

use hfta::terrain::maps::{self, GoodnessParams, Triage};
use hfta::terrain::{Terrain, TriageThresholds};

/// The fetched DEM `name`, or None (with a message) where it is missing and not required.
fn dem(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("HFTA_DEMS_DIR").map_or("/opt/hfta-dems".into(), PathBuf::from);
    let p = dir.join(name);
    if p.exists() {
        return Some(p);
    }
    if std::env::var_os("HFTA_REQUIRE_DEMS").is_some() {
        panic!(
            "HFTA_REQUIRE_DEMS is set but {} is missing (scripts/setup-system.sh --dems)",
            p.display()
        );
    }
    eprintln!(
        "skipping {name}: no {} (scripts/setup-system.sh --dems)",
        p.display()
    );
    None
}

/// Horn's slope in degrees of every interior cell whose 3 x 3 heights are all finite.
fn horn_slopes_deg(t: &Terrain) -> Vec<(usize, f64)> {
    let h = &t.height;
    let z = |i: usize, j: usize| h.data[j * h.nx + i] as f64;
    let mut out = Vec::new();
    for j in 1..h.ny - 1 {
        for i in 1..h.nx - 1 {
            let w: Vec<f64> = (0..9).map(|k| z(i + k % 3 - 1, j + k / 3 - 1)).collect();
            if !w.iter().all(|v| v.is_finite()) {
                continue;
            }
            let c = h.cell_m as f64;
            let dx = ((w[2] + 2.0 * w[5] + w[8]) - (w[0] + 2.0 * w[3] + w[6])) / (8.0 * c);
            let dy = ((w[6] + 2.0 * w[7] + w[8]) - (w[0] + 2.0 * w[1] + w[2])) / (8.0 * c);
            out.push((j * h.nx + i, dx.hypot(dy).atan().to_degrees()));
        }
    }
    out
}

/// On `name` (cells of about `cell_m`): more than half the cells slope under 15 deg, under
/// half are not traversable, every cell steeper than the limit (by Horn's slope, with 3 deg
/// for the two gradients' difference) is not traversable and every gentle one is not refused.
fn check(name: &str, cell_m: f32) {
    let Some(p) = dem(name) else { return };
    let t = Terrain::load(p.to_str().unwrap()).unwrap();
    assert_eq!(t.triage, TriageThresholds::Limits, "a DEM's default triage");
    assert!(
        (t.height.cell_m / cell_m - 1.0).abs() < 0.05,
        "{}",
        t.height.cell_m
    );
    let gp = GoodnessParams::default();
    let notes = maps::notes(&t, gp.footprint_radius_m).join("\n");
    assert!(
        notes.contains("unknown and counted as goodness 0.8"),
        "{notes}"
    );
    assert!(notes.contains("triage from the rover's limits"), "{notes}");
    let m = maps::compute(&t, &gp, t.triage).unwrap();
    let slopes = horn_slopes_deg(&t);
    let n = slopes.len() as f64;
    let gentle = slopes.iter().filter(|(_, s)| *s < 15.0).count() as f64 / n;
    let blocked = m
        .triage
        .data
        .iter()
        .filter(|c| **c == Triage::NotTraversable)
        .count() as f64
        / m.triage.data.len() as f64;
    eprintln!(
        "{name}: {:.1}% of cells under 15 deg, {:.1}% not traversable",
        100.0 * gentle,
        100.0 * blocked
    );
    assert!(
        gentle > 0.5,
        "{name}: the test needs a DEM mostly under 15 deg"
    );
    assert!(
        blocked < 0.5,
        "{name}: {:.1}% not traversable",
        100.0 * blocked
    );
    let limit = gp.max_slope_deg as f64;
    for &(k, s) in &slopes {
        let c = m.triage.data[k];
        if s > limit + 3.0 {
            assert_eq!(c, Triage::NotTraversable, "{name}: cell {k} at {s:.1} deg");
        }
        if s < 0.5 * limit - 3.0 {
            assert_ne!(c, Triage::NotTraversable, "{name}: cell {k} at {s:.1} deg");
        }
    }
}

#[test]
fn an_srtm_tile_of_74_m_cells_is_read_by_slope_against_the_rovers_limit() {
    check("sierra-srtmgl3.tif", 73.8);
}

#[test]
fn a_dem_of_233_m_cells_is_read_by_slope_against_the_rovers_limit() {
    check("rmnp-233m.tif", 233.6);
}

#[test]
fn held_out_dems_of_72_and_156_m_cells_read_alike() {
    check("turkey-srtm.tif", 71.6);
    check("grenoble-cop-156m.tif", 156.4);
}

/// A km plan along a valley of a real DEM: the Kawuneeche valley in Rocky Mountain NP (the
/// 233 m tile), 8.6 km between two points given in lon/lat, with the field-scale rover the
/// repository ships (`rovers/husky.toml`): every candidate, the perturbed ones around D*'s cell
/// corners included, rolls out to the goal.
#[test]
fn a_valley_of_kilometres_plans_and_every_candidate_reaches() {
    let Some(p) = dem("rmnp-233m.tif") else {
        return;
    };
    let t = Terrain::load(p.to_str().unwrap()).unwrap();
    let g = t.georef.as_ref().expect("a lon/lat GeoTIFF");
    let start = g.from_wgs84([-105.8713, 40.2312]).unwrap();
    let goal = g.from_wgs84([-105.8536, 40.3032]).unwrap();
    let husky = [env!("CARGO_MANIFEST_DIR"), "rovers", "husky.toml"].join("/");
    let rover = hfta::rollout::Rover::load(&husky).unwrap();
    assert_eq!(rover.name, "husky");
    let req = hfta::pipeline::PlanRequest::new(start, goal)
        .candidates(16)
        .rover(rover);
    let mut cpu = hfta::rollout::backend::Backend::Cpu;
    let out = hfta::pipeline::plan(&t, &req, &mut cpu, &mut |_, _, _| {}).unwrap();
    let reached = out
        .scores
        .iter()
        .filter(|s| s.outcome == hfta::rollout::Outcome::Reached)
        .count();
    assert_eq!(reached, 16, "{:?}", out.scores);
    let len = hfta::path::length(out.batch.path_points(out.scores[0].candidate));
    assert!(len > 5000.0, "{len} m");
}

/// `hfta` with `args` in `dir`, its stdout; panics with stderr on failure.
fn hfta(dir: &std::path::Path, args: &[&str]) -> String {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{args:?}: {err}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The valley plan from the CLI in lon/lat, its GeoJSON read by GDAL and rewritten by
/// `ogr2ogr` (EPSG:4326), then ranked again as routes from GIS: the plan's ranking, bit for bit.
#[test]
fn the_valley_plans_geojson_through_ogr2ogr_ranks_as_the_plan() {
    let Some(p) = dem("rmnp-233m.tif") else {
        return;
    };
    let has_gdal = std::process::Command::new("ogr2ogr")
        .arg("--version")
        .output()
        .is_ok();
    if !has_gdal {
        assert!(
            std::env::var_os("HFTA_REQUIRE_GDAL").is_none(),
            "HFTA_REQUIRE_GDAL is set but ogr2ogr is missing (scripts/setup-system.sh --gdal)"
        );
        eprintln!("skipping: no GDAL (scripts/setup-system.sh --gdal)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (dem, husky) = (
        p.display().to_string(),
        [env!("CARGO_MANIFEST_DIR"), "rovers", "husky.toml"].join("/"),
    );
    let rover = ["--rover", husky.as_str()];
    let plan = [
        &["plan", dem.as_str()][..],
        &rover[..],
        &[
            "--coords",
            "crs",
            "--start=-105.8713,40.2312",
            "--goal=-105.8536,40.3032",
        ],
        &[
            "--candidates",
            "8",
            "--out",
            "plan.json",
            "--geojson",
            "plan.geojson",
        ],
    ]
    .concat();
    let out = hfta(d, &plan);
    assert!(
        out.contains("9 LineStrings in WGS84 lon/lat from EPSG:4326"),
        "{out}"
    );
    common::geo::ogr2ogr_wgs84(d, "routes.geojson", "plan.geojson");
    let rank = [
        &[
            "rank",
            dem.as_str(),
            "--paths",
            "routes.geojson",
            "--out",
            "rank.json",
        ][..],
        &rover[..],
    ]
    .concat();
    hfta(d, &rank);
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(d.join(f)).unwrap()).unwrap()
    };
    let (planned, ranked) = (read("plan.json"), read("rank.json"));
    let a = planned["ranking"].as_array().unwrap();
    assert_eq!(a.len(), 8);
    common::geo::assert_same_ranking(ranked["ranking"].as_array().unwrap(), a);
}
