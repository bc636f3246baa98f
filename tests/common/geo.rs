//! What the GeoJSON round trips share: GDAL's `ogr2ogr` and a ranking held to another.

use std::path::Path;
use std::process::Command;

/// `ogr2ogr ARGS` in `dir`; panics with its stderr on failure.
pub fn ogr2ogr(dir: &Path, args: &[&str]) {
    let o = Command::new("ogr2ogr")
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Two `ranking` arrays of plan or rank JSON the same, rank by rank, bit for bit: name,
/// outcome, energy, time, path error and cost.
pub fn assert_same_ranking(got: &[serde_json::Value], want: &[serde_json::Value]) {
    assert_eq!(got.len(), want.len());
    for (a, b) in got.iter().zip(want) {
        for f in [
            "name",
            "outcome",
            "energy_j",
            "time_s",
            "path_error_ms",
            "cost_mean",
        ] {
            assert_eq!(a[f], b[f], "rank {}: {f}", b["rank"]);
        }
    }
}

/// `input` rewritten by `ogr2ogr` as GeoJSON in EPSG:4326 to `out`, as a GIS user's routes.
pub fn ogr2ogr_wgs84(dir: &Path, out: &str, input: &str) {
    ogr2ogr(dir, &["-f", "GeoJSON", "-t_srs", "EPSG:4326", out, input]);
}
