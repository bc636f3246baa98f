//! `[roughness]`: a roughness layer from a finer source than a coarse DEM. Held against the
//! goodness the maps' definition gives by hand on a plane of known slope: where the layer has
//! a value it replaces the unknown cost of what 50 m cells cannot resolve, where it has none
//! the cost stays; cells that resolve the footprint do not use it; bad layers are refused
//! naming the file.

use std::path::Path;

use hfta::terrain::Terrain;
use hfta::terrain::maps::{self, GoodnessParams, Triage};

/// An ESRI ASCII grid of `nx x ny` cells of `cell` m, value `f(i, j)` (j from the south).
fn asc(path: &Path, nx: usize, ny: usize, cell: f64, f: impl Fn(usize, usize) -> f64) {
    let mut s = format!(
        "ncols {nx}\nnrows {ny}\nxllcorner 0\nyllcorner 0\ncellsize {cell}\nNODATA_value -9999\n"
    );
    for j in (0..ny).rev() {
        let row: Vec<String> = (0..nx).map(|i| format!("{}", f(i, j))).collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

const SLOPE_DEG: f64 = 5.0;

fn dem(dir: &Path, cell: f64) {
    let g = SLOPE_DEG.to_radians().tan();
    asc(&dir.join("dem.asc"), 40, 40, cell, |i, _| {
        100.0 + g * cell * i as f64
    });
    // The layer on its own grid (20 x 20 cells over the same ground): smooth in the west,
    // beyond the 0.05 m limit in the east, unknown in the north-east quarter's top half.
    asc(&dir.join("rough.asc"), 20, 20, 2.0 * cell, |i, j| {
        match (i, j) {
            (i, j) if i >= 10 && j >= 15 => -9999.0,
            (i, _) if i >= 10 => 0.06,
            _ => 0.0,
        }
    });
}

fn manifest(dir: &Path, extra: &str) -> Terrain {
    let m = format!(
        "name = \"layered\"\n[height.file]\npath = \"dem.asc\"\n[soil]\ndefault = \"roams-sand\"\n{extra}"
    );
    let p = dir.join("t.toml");
    std::fs::write(&p, m).unwrap();
    Terrain::load(p.to_str().unwrap()).unwrap()
}

#[test]
fn a_roughness_layer_stands_for_what_coarse_cells_cannot_resolve() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dem(d, 50.0);
    let gp = GoodnessParams::default();
    let plain = manifest(d, "");
    let layered = manifest(d, "[roughness]\npath = \"rough.asc\"\n");
    let g_slope = 1.0 - SLOPE_DEG.to_radians().tan() / gp.max_slope_deg.to_radians().tan() as f64;
    let (a, b) = (
        maps::compute(&plain, &gp, plain.triage).unwrap(),
        maps::compute(&layered, &gp, layered.triage).unwrap(),
    );
    let (mut west, mut east, mut unknown) = (0, 0, 0);
    for j in 1..39 {
        for i in 1..39 {
            let (ga, gb) = (*a.goodness.at(i, j) as f64, *b.goodness.at(i, j) as f64);
            assert!(
                (ga - gp.unresolved_goodness as f64).abs() < 1e-6,
                "({i}, {j}) {ga}"
            );
            if i < 20 {
                // Smooth at the rover's scale: the slope alone (0.848), above the unknown 0.8.
                assert!(
                    (gb - g_slope).abs() < 1e-4,
                    "west ({i}, {j}): {gb} vs {g_slope}"
                );
                west += 1;
            } else if j >= 30 {
                assert_eq!(gb, ga, "no value: the unknown cost, as without the layer");
                unknown += 1;
            } else {
                assert_eq!(gb, 0.0, "({i}, {j}): 0.06 m RMS is beyond the limit");
                assert_eq!(*b.triage.at(i, j), Triage::NotTraversable);
                east += 1;
            }
        }
    }
    assert!(west > 0 && east > 0 && unknown > 0);
    let notes = maps::notes(&layered, gp.footprint_radius_m).join("\n");
    assert!(
        notes.contains("roughness and steps from the roughness layer") && notes.contains("87.5%"),
        "{notes}"
    );
}

#[test]
fn fine_cells_ignore_the_layer_and_bad_layers_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dem(d, 0.1);
    let gp = GoodnessParams::default();
    let plain = manifest(d, "");
    let layered = manifest(d, "[roughness]\npath = \"rough.asc\"\n");
    let (a, b) = (
        maps::compute(&plain, &gp, plain.triage).unwrap(),
        maps::compute(&layered, &gp, layered.triage).unwrap(),
    );
    assert_eq!(a.goodness.data, b.goodness.data);
    let notes = maps::notes(&layered, gp.footprint_radius_m).join("\n");
    assert!(notes.contains("is not used"), "{notes}");

    asc(&d.join("neg.asc"), 4, 4, 1.0, |i, j| {
        if (i, j) == (2, 1) { -0.5 } else { 0.01 }
    });
    let p = d.join("bad.toml");
    let m = "name = \"bad\"\n[height.file]\npath = \"dem.asc\"\n[soil]\ndefault = \"roams-sand\"\n";
    std::fs::write(&p, format!("{m}[roughness]\npath = \"neg.asc\"\n")).unwrap();
    let e = Terrain::load(p.to_str().unwrap()).unwrap_err().to_string();
    assert!(
        e.contains("neg.asc") && e.contains("got -0.5 at column 2, row 1"),
        "{e}"
    );
    std::fs::write(&p, format!("{m}[roughness]\npath = \"missing.asc\"\n")).unwrap();
    let e = Terrain::load(p.to_str().unwrap()).unwrap_err().to_string();
    assert!(
        e.contains("roughness.path") && e.contains("missing.asc"),
        "{e}"
    );
    let windowed = m.replace(
        "path = \"dem.asc\"\n",
        "path = \"dem.asc\"\nwindow = [0, 0, 2, 2]\n",
    );
    std::fs::write(&p, format!("{windowed}[roughness]\npath = \"rough.asc\"\n")).unwrap();
    let e = Terrain::load(p.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.contains("roughness") && e.contains("window"), "{e}");
}
