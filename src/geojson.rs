//! A plan as GeoJSON (RFC 7946): the D* path, every candidate and the chosen path as
//! LineStrings in WGS84 longitude/latitude, with their ranking figures as properties, for QGIS,
//! GDAL (`ogrinfo`) and web maps. Needs a DEM whose coordinates convert to WGS84
//! ([`GeoRef::to_wgs84`]: geographic, or UTM).

use serde_json::{Value, json};

use crate::rollout::cost::Score;
use crate::terrain::georef::GeoRef;

/// Why a plan has no GeoJSON.
#[derive(Debug, thiserror::Error)]
pub enum GeoJsonError {
    /// The terrain has no CRS (a generated terrain, or a DEM without GeoKeys).
    #[error("the terrain has no coordinate system (GeoJSON needs a GeoTIFF with GeoKeys)")]
    NoCrs,
    /// The CRS does not convert to WGS84 here.
    #[error("the DEM's CRS {0} has no WGS84 conversion here (geographic or UTM, EPSG 326xx/327xx)")]
    Unsupported(String),
}

/// One LineString feature.
fn line(g: &GeoRef, pts: &[[f32; 2]], props: Value) -> Result<Value, GeoJsonError> {
    let coords = pts
        .iter()
        .map(|&p| {
            g.to_wgs84(p)
                .map(|[lon, lat]| json!([round7(lon), round7(lat)]))
                .ok_or_else(|| GeoJsonError::Unsupported(g.crs.clone()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(json!({
        "type": "Feature",
        "geometry": { "type": "LineString", "coordinates": coords },
        "properties": props,
    }))
}

/// Degrees to 7 decimals (about a centimetre).
fn round7(v: f64) -> f64 {
    (v * 1e7).round() / 1e7
}

/// The FeatureCollection of a plan: `dstar` first, then each ranked candidate (`paths[k]` the
/// points of candidate `k`), the chosen one (rank 1) marked.
pub fn plan(
    georef: Option<&GeoRef>,
    dstar: &[[f32; 2]],
    scores: &[Score],
    paths: &dyn Fn(usize) -> Vec<[f32; 2]>,
) -> Result<Value, GeoJsonError> {
    let g = georef.ok_or(GeoJsonError::NoCrs)?;
    let mut features = vec![line(g, dstar, json!({ "role": "dstar", "name": "D*" }))?];
    for s in scores {
        let role = if s.rank == 1 { "chosen" } else { "candidate" };
        features.push(line(
            g,
            &paths(s.candidate),
            json!({
                "role": role,
                "name": s.name,
                "rank": s.rank,
                "cost": s.cost_mean,
                "energy_j": s.energy_j,
                "path_error_ms": s.path_error_ms,
                "outcome": s.outcome.name(),
                "p_fail": s.p_fail,
            }),
        )?);
    }
    Ok(json!({
        "type": "FeatureCollection",
        "name": "hfta plan",
        "features": features,
    }))
}
