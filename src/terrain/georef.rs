//! A DEM's georeferencing: its GeoTIFF GeoKeys (OGC GeoTIFF 1.1, as GDAL reads them), and how
//! the terrain's local metres map to the DEM's own coordinates and to WGS84 longitude and
//! latitude (for GeoJSON, RFC 7946).
//!
//! A geographic DEM (degrees) becomes a local metric grid by a local equirectangular
//! projection about the tile's centre latitude `phi0`, with the WGS84 radii of curvature:
//! metres per degree of latitude `pi/180 M(phi0)`, of longitude `pi/180 N(phi0) cos(phi0)`
//! (`M`, `N`: meridional and prime-vertical radii; Snyder, *Map Projections: A Working
//! Manual*, USGS PP 1395, 1987, eq. 4-18 and 4-20). The east-west scale is then exact at
//! `phi0` and off by `N(phi) cos(phi) / (N(phi0) cos(phi0)) - 1` at latitude `phi`:
//! [`GeoRef::scale_error`] gives its worst value over the tile (0.9% at the edges of a 1-degree
//! tile at 40 N). A projected DEM keeps its easting and northing, in metres.

use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis, m.
const A_M: f64 = 6_378_137.0;
/// WGS84 first eccentricity squared.
const E2: f64 = 6.694_379_990_14e-3;

/// The GeoKeys hfta reads.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GeoKeys {
    /// GTModelTypeGeoKey: 1 projected, 2 geographic.
    pub model: Option<u16>,
    /// GTRasterTypeGeoKey 2: the tiepoint is a pixel's centre (else its corner).
    pub pixel_is_point: bool,
    /// GeographicTypeGeoKey (EPSG code, e.g. 4326).
    pub geographic: Option<u16>,
    /// ProjectedCSTypeGeoKey (EPSG code, e.g. 32611 for UTM 11N).
    pub projected: Option<u16>,
    /// ProjLinearUnitsGeoKey (EPSG unit: 9001 metre, 9002 foot, 9003 US survey foot).
    pub linear_unit: Option<u16>,
}

impl GeoKeys {
    /// From the GeoKeyDirectoryTag's shorts (header of 4, then 4 per key; values stored in the
    /// directory itself, location 0, are read; others are ignored).
    pub fn parse(dir: &[u16]) -> Result<Self, String> {
        if dir.len() < 4 || dir.len() < 4 + 4 * dir[3] as usize {
            return Err(format!(
                "a GeoKey directory of 4 + 4 x keys shorts, got {} shorts",
                dir.len()
            ));
        }
        let mut k = Self::default();
        for e in dir[4..4 + 4 * dir[3] as usize].chunks_exact(4) {
            if e[1] != 0 {
                continue;
            }
            match e[0] {
                1024 => k.model = Some(e[3]),
                1025 => k.pixel_is_point = e[3] == 2,
                2048 => k.geographic = Some(e[3]),
                3072 => k.projected = Some(e[3]),
                3076 => k.linear_unit = Some(e[3]),
                _ => {}
            }
        }
        Ok(k)
    }

    /// Metres per unit of a projected CRS's coordinates.
    pub fn unit_m(&self) -> Result<f64, String> {
        match self.linear_unit {
            None | Some(9001) => Ok(1.0),
            Some(9002) => Ok(0.3048),
            Some(9003) => Ok(1200.0 / 3937.0),
            Some(u) => Err(format!(
                "ProjLinearUnitsGeoKey: metre (9001), foot (9002) or US survey foot (9003), got {u}"
            )),
        }
    }
}

/// Metres per degree of latitude and of longitude at latitude `lat_deg` (WGS84).
pub fn m_per_deg(lat_deg: f64) -> [f64; 2] {
    let phi = lat_deg.to_radians();
    let w = 1.0 - E2 * phi.sin().powi(2);
    let m = A_M * (1.0 - E2) / w.powf(1.5);
    let n = A_M / w.sqrt();
    let k = std::f64::consts::PI / 180.0;
    [k * m, k * n * phi.cos()]
}

/// How local metres map to the DEM's coordinates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeoRef {
    /// The CRS, `EPSG:4326`, `EPSG:32611`, or `geographic` / `projected` without a code.
    pub crs: String,
    /// Whether its coordinates are longitude and latitude, degrees.
    pub geographic: bool,
    /// DEM coordinates (x, y: easting/northing or longitude/latitude) of local (0, 0).
    pub origin: [f64; 2],
    /// Local metres per DEM unit along x and y.
    pub m_per_unit: [f64; 2],
}

impl GeoRef {
    /// A geographic DEM whose south-west corner is `(lon0, lat0)` and which spans `height_deg`
    /// of latitude: the local frame of its centre latitude.
    pub fn geographic(epsg: Option<u16>, lon0: f64, lat0: f64, height_deg: f64) -> Self {
        let [m_lat, m_lon] = m_per_deg(lat0 + 0.5 * height_deg);
        Self {
            crs: epsg.map_or("geographic".into(), |e| format!("EPSG:{e}")),
            geographic: true,
            origin: [lon0, lat0],
            m_per_unit: [m_lon, m_lat],
        }
    }

    /// DEM coordinates of local point `p` (metres).
    pub fn to_crs(&self, p: [f32; 2]) -> [f64; 2] {
        [
            self.origin[0] + p[0] as f64 / self.m_per_unit[0],
            self.origin[1] + p[1] as f64 / self.m_per_unit[1],
        ]
    }

    /// Local metres of DEM coordinates `c`.
    pub fn from_crs(&self, c: [f64; 2]) -> [f32; 2] {
        [
            ((c[0] - self.origin[0]) * self.m_per_unit[0]) as f32,
            ((c[1] - self.origin[1]) * self.m_per_unit[1]) as f32,
        ]
    }

    /// WGS84 longitude and latitude of local point `p`: directly for a geographic DEM, by the
    /// inverse transverse Mercator for a UTM one (EPSG 32601-32660 north, 32701-32760 south);
    /// `None` for other CRSs.
    pub fn to_wgs84(&self, p: [f32; 2]) -> Option<[f64; 2]> {
        let c = self.to_crs(p);
        if self.geographic {
            return Some(c);
        }
        let (zone, north) = self.utm_zone()?;
        Some(utm_inverse(c[0], c[1], zone, north))
    }

    /// The UTM zone and hemisphere (north: true) of a UTM CRS (EPSG 32601-32660 north,
    /// 32701-32760 south); `None` for any other.
    fn utm_zone(&self) -> Option<(u32, bool)> {
        let code: u32 = self.crs.strip_prefix("EPSG:")?.parse().ok()?;
        match code {
            32601..=32660 => Some((code - 32600, true)),
            32701..=32760 => Some((code - 32700, false)),
            _ => None,
        }
    }

    /// Whether WGS84 lon/lat convert to and from this CRS ([`Self::to_wgs84`],
    /// [`Self::from_wgs84`]): geographic, or UTM.
    pub fn converts_wgs84(&self) -> bool {
        self.geographic || self.utm_zone().is_some()
    }

    /// Local metres of WGS84 longitude and latitude `ll`: directly for a geographic DEM, by the
    /// forward transverse Mercator for a UTM one; `None` for other CRSs.
    pub fn from_wgs84(&self, ll: [f64; 2]) -> Option<[f32; 2]> {
        if self.geographic {
            return Some(self.from_crs(ll));
        }
        let (zone, north) = self.utm_zone()?;
        let false_northing = if north { 0.0 } else { 10_000_000.0 };
        let [e, n] = utm_forward(ll[0], ll[1], zone);
        Some(self.from_crs([e, n + false_northing]))
    }

    /// One line on the frame, for a terrain spanning `extent_w` local metres: the CRS and, for
    /// a geographic DEM, the latitude of the frame and its worst scale error over the tile.
    pub fn describe(&self, extent_w: [f32; 4]) -> String {
        if !self.geographic {
            return format!(
                "{} coordinates, local metres from ({:.2}, {:.2})",
                self.crs, self.origin[0], self.origin[1]
            );
        }
        let lat = |y: f32| self.to_crs([0.0, y])[1];
        let (lat0, lat1) = (lat(extent_w[1]), lat(extent_w[3]));
        format!(
            "{} lon/lat in a local equirectangular frame at {:.4} deg latitude (east-west scale \
             error up to {:.3}% at the tile's north and south edges)",
            self.crs,
            0.5 * (lat0 + lat1),
            100.0 * self.scale_error(lat0, lat1)
        )
    }

    /// The worst east-west scale error of the local frame over a tile from `lat0` to `lat1`
    /// (zero for a projected DEM).
    pub fn scale_error(&self, lat0: f64, lat1: f64) -> f64 {
        if !self.geographic {
            return 0.0;
        }
        let at = |lat: f64| (m_per_deg(lat)[1] / self.m_per_unit[0] - 1.0).abs();
        at(lat0).max(at(lat1))
    }
}

/// WGS84 longitude and latitude (degrees) of a UTM easting/northing (metres) in `zone`, by the
/// inverse transverse Mercator series (Snyder 1987, eq. 8-12 to 8-25; about a millimetre
/// within the zone).
pub fn utm_inverse(easting: f64, northing: f64, zone: u32, north: bool) -> [f64; 2] {
    let k0 = 0.9996;
    let x = easting - 500_000.0;
    let y = if north {
        northing
    } else {
        northing - 10_000_000.0
    };
    let ep2 = E2 / (1.0 - E2);
    let m = y / k0;
    let mu = m / (A_M * (1.0 - E2 / 4.0 - 3.0 * E2 * E2 / 64.0 - 5.0 * E2.powi(3) / 256.0));
    let e1 = (1.0 - (1.0 - E2).sqrt()) / (1.0 + (1.0 - E2).sqrt());
    let phi1 = mu
        + (3.0 * e1 / 2.0 - 27.0 * e1.powi(3) / 32.0) * (2.0 * mu).sin()
        + (21.0 * e1 * e1 / 16.0 - 55.0 * e1.powi(4) / 32.0) * (4.0 * mu).sin()
        + (151.0 * e1.powi(3) / 96.0) * (6.0 * mu).sin()
        + (1097.0 * e1.powi(4) / 512.0) * (8.0 * mu).sin();
    let (s, c) = phi1.sin_cos();
    let t1 = (s / c).powi(2);
    let c1 = ep2 * c * c;
    let n1 = A_M / (1.0 - E2 * s * s).sqrt();
    let r1 = A_M * (1.0 - E2) / (1.0 - E2 * s * s).powf(1.5);
    let d = x / (n1 * k0);
    let lat = phi1
        - (n1 * s / c / r1)
            * (d * d / 2.0
                - (5.0 + 3.0 * t1 + 10.0 * c1 - 4.0 * c1 * c1 - 9.0 * ep2) * d.powi(4) / 24.0
                + (61.0 + 90.0 * t1 + 298.0 * c1 + 45.0 * t1 * t1 - 252.0 * ep2 - 3.0 * c1 * c1)
                    * d.powi(6)
                    / 720.0);
    let lon = (d - (1.0 + 2.0 * t1 + c1) * d.powi(3) / 6.0
        + (5.0 - 2.0 * c1 + 28.0 * t1 - 3.0 * c1 * c1 + 8.0 * ep2 + 24.0 * t1 * t1) * d.powi(5)
            / 120.0)
        / c;
    let lon0 = (zone as f64 - 1.0) * 6.0 - 180.0 + 3.0;
    [lon0 + lon.to_degrees(), lat.to_degrees()]
}

/// UTM easting and northing (metres; northing negative south of the equator, before the
/// southern false northing) of WGS84 longitude and latitude (degrees) in `zone`, by
/// Snyder's forward transverse Mercator series (1987, eq. 8-9 to 8-11).
pub fn utm_forward(lon: f64, lat: f64, zone: u32) -> [f64; 2] {
    let (k0, ep2) = (0.9996, E2 / (1.0 - E2));
    let phi = lat.to_radians();
    let lam = (lon - ((zone as f64 - 1.0) * 6.0 - 177.0)).to_radians();
    let (s, c) = phi.sin_cos();
    let n = A_M / (1.0 - E2 * s * s).sqrt();
    let t = (s / c).powi(2);
    let cc = ep2 * c * c;
    let a = lam * c;
    let e4 = E2 * E2;
    let e6 = e4 * E2;
    let m = A_M
        * ((1.0 - E2 / 4.0 - 3.0 * e4 / 64.0 - 5.0 * e6 / 256.0) * phi
            - (3.0 * E2 / 8.0 + 3.0 * e4 / 32.0 + 45.0 * e6 / 1024.0) * (2.0 * phi).sin()
            + (15.0 * e4 / 256.0 + 45.0 * e6 / 1024.0) * (4.0 * phi).sin()
            - (35.0 * e6 / 3072.0) * (6.0 * phi).sin());
    let x = k0
        * n
        * (a + (1.0 - t + cc) * a.powi(3) / 6.0
            + (5.0 - 18.0 * t + t * t + 72.0 * cc - 58.0 * ep2) * a.powi(5) / 120.0);
    let y = k0
        * (m + n
            * (s / c)
            * (a * a / 2.0
                + (5.0 - t + 9.0 * cc + 4.0 * cc * cc) * a.powi(4) / 24.0
                + (61.0 - 58.0 * t + t * t + 600.0 * cc - 330.0 * ep2) * a.powi(6) / 720.0));
    [500_000.0 + x, y]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metres_per_degree_match_the_textbook_values() {
        // Snyder 1987 table 3 / NGA: at the equator 110,574 m per degree of latitude and
        // 111,320 of longitude; at 45 degrees 111,132 and 78,847.
        let [lat, lon] = m_per_deg(0.0);
        assert!(
            (lat - 110_574.0).abs() < 2.0 && (lon - 111_320.0).abs() < 2.0,
            "{lat} {lon}"
        );
        let [lat, lon] = m_per_deg(45.0);
        assert!(
            (lat - 111_132.0).abs() < 2.0 && (lon - 78_847.0).abs() < 2.0,
            "{lat} {lon}"
        );
    }

    /// GDAL's `gdaltransform -s_srs EPSG:4326 -t_srs EPSG:32611` takes -118.171186101,
    /// 34.204041055 to 392,100 E 3,785,400 N (the point the GeoJSON test reads back).
    #[test]
    fn lon_lat_become_local_metres_of_a_utm_dem() {
        let g = GeoRef {
            crs: "EPSG:32611".into(),
            geographic: false,
            origin: [392_000.0, 3_785_200.0],
            m_per_unit: [1.0, 1.0],
        };
        let [x, y] = g.from_wgs84([-118.171186101, 34.204041055]).unwrap();
        assert!(
            (x - 100.0).abs() < 0.02 && (y - 200.0).abs() < 0.02,
            "{x} {y}"
        );
        let back = g.to_wgs84([x, y]).unwrap();
        assert!((back[0] + 118.171186101).abs() < 1e-8 && (back[1] - 34.204041055).abs() < 1e-8);
        let other = GeoRef {
            crs: "EPSG:2193".into(),
            ..g
        };
        assert_eq!(
            other.from_wgs84([174.0, -41.0]),
            None,
            "no conversion for other CRSs"
        );
    }

    #[test]
    fn utm_inverse_matches_known_points_and_the_forward_series() {
        // The central meridian on the equator; at 45 N the meridian arc is 4,984,944.378 m.
        let [lon, lat] = utm_inverse(500_000.0, 0.0, 31, true);
        assert!((lon - 3.0).abs() < 1e-9 && lat.abs() < 1e-9);
        let [lon, lat] = utm_inverse(500_000.0, 0.9996 * 4_984_944.378, 31, true);
        assert!(
            (lon - 3.0).abs() < 1e-9 && (lat - 45.0).abs() < 1e-7,
            "{lat}"
        );
        // Off the meridian, both hemispheres: the forward series and back within 1e-7 deg.
        for (lon, lat, zone) in [(-118.17, 34.2, 11), (8.4, 49.0, 32), (15.9, -33.9, 33)] {
            let [e, n] = utm_forward(lon, lat, zone);
            let n = if lat < 0.0 { n + 10_000_000.0 } else { n };
            let [lo, la] = utm_inverse(e, n, zone, lat >= 0.0);
            assert!(
                (lo - lon).abs() < 1e-7 && (la - lat).abs() < 1e-7,
                "{lo} {la}"
            );
        }
    }

    #[test]
    fn geokeys_are_read_from_the_directory() {
        let dir = [
            1, 1, 0, 4, 1024, 0, 1, 2, 1025, 0, 1, 2, 2048, 0, 1, 4326, 3076, 0, 1, 9002,
        ];
        let k = GeoKeys::parse(&dir).unwrap();
        assert_eq!(k.model, Some(2));
        assert!(k.pixel_is_point);
        assert_eq!(k.geographic, Some(4326));
        assert_eq!(k.unit_m().unwrap(), 0.3048);
        assert!(GeoKeys::parse(&[1, 1, 0, 3, 1024]).is_err());
    }
}
