//! GeoJSON (RFC 7946), both ways. Out: a plan (the D* path, every candidate and the chosen
//! path) or a ranking as LineStrings in WGS84 longitude/latitude, with their ranking figures as
//! properties, for QGIS, GDAL (`ogrinfo`) and web maps; needs a DEM whose coordinates convert
//! to WGS84 ([`GeoRef::to_wgs84`]: geographic, or UTM). In: the routes a user drew
//! ([`read_routes`]), LineStrings in lon/lat (on a geographic or UTM DEM) or in the DEM's own
//! CRS, as paths in the terrain's local metres.

use std::path::Path;

use serde_json::{Value, json};

use crate::io::InputError;
use crate::path::NamedPath;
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

/// A LineString feature, typed so that a plan of km-long candidates (tens of thousands of
/// points each) serialises straight to the file without a `Value` per coordinate.
#[derive(serde::Serialize)]
pub struct Feature {
    #[serde(rename = "type")]
    kind: &'static str,
    geometry: LineString,
    properties: Value,
}

#[derive(serde::Serialize)]
struct LineString {
    #[serde(rename = "type")]
    kind: &'static str,
    coordinates: Vec<[f64; 2]>,
}

/// A FeatureCollection of LineStrings ([`plan`], [`ranked`]), to write with
/// [`crate::io::write_json_compact_atomic`].
#[derive(serde::Serialize)]
pub struct FeatureCollection {
    #[serde(rename = "type")]
    kind: &'static str,
    name: &'static str,
    /// The features, in order.
    pub features: Vec<Feature>,
}

/// One LineString feature. Coordinates go out at full double precision: read back, each
/// comes to the very f32 it was rolled out from (at 9 decimals, 0.1 mm, that held at 10 km from
/// the frame's origin but not at 2 km, where an f32 is finer), so a plan's GeoJSON ranked again
/// repeats the plan bit for bit; at 7 decimals, a centimetre of rounding on 7 cm segments moved
/// a candidate's energy by half a percent.
fn line(g: &GeoRef, pts: &[[f32; 2]], props: Value) -> Result<Feature, GeoJsonError> {
    let coordinates = pts
        .iter()
        .map(|&p| {
            g.to_wgs84(p)
                .ok_or_else(|| GeoJsonError::Unsupported(g.crs.clone()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Feature {
        kind: "Feature",
        geometry: LineString {
            kind: "LineString",
            coordinates,
        },
        properties: props,
    })
}

/// The LineStrings of a ranking (`paths[k]` the points of candidate `k`), in rank order, the
/// best (rank 1) marked `chosen`.
fn ranking(
    g: &GeoRef,
    scores: &[Score],
    paths: &dyn Fn(usize) -> Vec<[f32; 2]>,
) -> Result<Vec<Feature>, GeoJsonError> {
    scores
        .iter()
        .map(|s| {
            let role = if s.rank == 1 { "chosen" } else { "candidate" };
            line(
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
            )
        })
        .collect()
}

/// The FeatureCollection of a plan: `dstar` first, then each ranked candidate (`paths[k]` the
/// points of candidate `k`), the chosen one (rank 1) marked.
pub fn plan(
    georef: Option<&GeoRef>,
    dstar: &[[f32; 2]],
    scores: &[Score],
    paths: &dyn Fn(usize) -> Vec<[f32; 2]>,
) -> Result<FeatureCollection, GeoJsonError> {
    let g = georef.ok_or(GeoJsonError::NoCrs)?;
    let mut features = vec![line(g, dstar, json!({ "role": "dstar", "name": "D*" }))?];
    features.extend(ranking(g, scores, paths)?);
    Ok(FeatureCollection {
        kind: "FeatureCollection",
        name: "hfta plan",
        features,
    })
}

/// The FeatureCollection of `hfta rank`: each ranked path, the best marked `chosen`.
pub fn ranked(
    georef: Option<&GeoRef>,
    scores: &[Score],
    paths: &dyn Fn(usize) -> Vec<[f32; 2]>,
) -> Result<FeatureCollection, GeoJsonError> {
    let g = georef.ok_or(GeoJsonError::NoCrs)?;
    Ok(FeatureCollection {
        kind: "FeatureCollection",
        name: "hfta ranking",
        features: ranking(g, scores, paths)?,
    })
}

/// The EPSG code a GeoJSON `crs` member names (`EPSG:32611`, `urn:ogc:def:crs:EPSG::32611`),
/// 4326 for OGC's CRS84 or no member at all (RFC 7946: WGS84 lon/lat); `None` for a name it
/// does not know.
fn crs_code(v: &Value) -> Option<u32> {
    let Some(name) = v.pointer("/crs/properties/name").and_then(Value::as_str) else {
        return Some(4326);
    };
    if name.ends_with("CRS84") {
        return Some(4326);
    }
    let (_, code) = name.rsplit_once(':')?;
    name.contains("EPSG").then(|| code.parse().ok()).flatten()
}

/// What [`read_routes`] read.
#[derive(Clone, Debug)]
pub struct Routes {
    /// The routes, in the terrain's local metres, named.
    pub paths: Vec<NamedPath>,
    /// Features that are not routes: not LineStrings, or a plan's raw D* path (`role` `dstar`:
    /// the search's path before smoothing, not a candidate).
    pub skipped: usize,
}

/// The LineStrings of the GeoJSON file `path` (a FeatureCollection, as QGIS or `ogr2ogr`
/// writes it) as paths on a terrain of `georef`: coordinates in WGS84 lon/lat (RFC 7946, or
/// a `crs` member naming EPSG:4326 or CRS84) on a geographic or UTM DEM
/// ([`GeoRef::from_wgs84`]), or in the DEM's own CRS (a `crs` member naming its EPSG code). Each is named by its property `name_field`, else
/// `route{k}`; a MultiLineString's parts are `NAME#1`, `NAME#2`, ...
pub fn read_routes(
    path: &Path,
    georef: Option<&GeoRef>,
    name_field: &str,
) -> Result<Routes, InputError> {
    let text = crate::io::read_text(path)?;
    let v: Value = crate::io::parse_json(path, &text)?;
    let field = |f: &str, why: String| InputError::field(path, f, why);
    let g = georef.ok_or_else(|| {
        field(
            "crs",
            "a terrain with a coordinate system (a GeoTIFF with GeoKeys) to place the routes on"
                .into(),
        )
    })?;
    let code = crs_code(&v).ok_or_else(|| {
        field(
            "crs.properties.name",
            format!(
                "an EPSG code or CRS84, got {}",
                v.pointer("/crs/properties/name").unwrap()
            ),
        )
    })?;
    let dem_code: Option<u32> = g.crs.strip_prefix("EPSG:").and_then(|c| c.parse().ok());
    // In the DEM's own CRS, or in lon/lat where the DEM's CRS converts (geographic, UTM).
    let own = Some(code) == dem_code;
    if !(own || code == 4326 && g.converts_wgs84()) {
        return Err(field(
            "crs",
            format!(
                "routes in the DEM's CRS {} or in WGS84 lon/lat; these are in EPSG:{code}: \
                 reproject them with `ogr2ogr -t_srs {} OUT.geojson {}`",
                g.crs,
                g.crs,
                path.display()
            ),
        ));
    }
    let local = |c: [f64; 2]| {
        if own {
            g.from_crs(c)
        } else {
            g.from_wgs84(c).expect("checked above: the CRS converts")
        }
    };
    let features = v
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| field("features", "a FeatureCollection's array of features".into()))?;
    let mut out = Routes {
        paths: Vec::new(),
        skipped: 0,
    };
    for (k, f) in features.iter().enumerate() {
        let at = |s: &str| format!("features[{k}].{s}");
        if f.pointer("/properties/role").and_then(Value::as_str) == Some("dstar") {
            out.skipped += 1;
            continue;
        }
        let geom = &f["geometry"];
        let parts: Vec<&Value> = match geom["type"].as_str() {
            Some("LineString") => vec![&geom["coordinates"]],
            Some("MultiLineString") => geom["coordinates"]
                .as_array()
                .map(|a| a.iter().collect())
                .unwrap_or_default(),
            _ => {
                out.skipped += 1;
                continue;
            }
        };
        let name = match f.pointer(&format!("/properties/{name_field}")) {
            Some(Value::String(s)) => s.clone(),
            Some(Value::Number(n)) => n.to_string(),
            _ => format!("route{k}"),
        };
        for (p, coords) in parts.iter().enumerate() {
            let pts = coords
                .as_array()
                .ok_or_else(|| field(&at("geometry.coordinates"), "an array of positions".into()))?
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let x = c.get(0).and_then(Value::as_f64);
                    let y = c.get(1).and_then(Value::as_f64);
                    match (x, y) {
                        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Ok(local([x, y])),
                        _ => Err(field(
                            &at(&format!("geometry.coordinates[{i}]")),
                            format!("a position [x, y] of finite numbers, got {c}"),
                        )),
                    }
                })
                .collect::<Result<Vec<_>, _>>()?;
            let name = if parts.len() > 1 {
                format!("{name}#{}", p + 1)
            } else {
                name.clone()
            };
            out.paths.push(NamedPath { name, points: pts });
        }
    }
    if out.paths.is_empty() {
        return Err(field(
            "features",
            format!(
                "at least one LineString, got none of {} features",
                features.len()
            ),
        ));
    }
    Ok(out)
}
