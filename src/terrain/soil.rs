//! Soil classes: the Bekker/Wong terramechanics parameters of each class, loaded from
//! `terrains/soils.toml`.
//!
//! Units in the file follow Wong (*Theory of Ground Vehicles*, 3rd ed., Table 2.3): `k_c` in
//! kN/m^(n+1), `k_phi` in kN/m^(n+2), cohesion in kPa, friction angle in degrees, shear
//! deformation modulus `K` in metres. [`SoilParams`] holds them in SI (N, m).

use std::path::Path;

use serde::Deserialize;

use crate::io::{self as error, InputError, read_text};

/// The wheel width the pressure-sinkage modulus k_c / b + k_phi is checked at, m.
pub const MODULUS_WIDTH_M: f64 = 0.1;
/// The least modulus at [`MODULUS_WIDTH_M`], kN/m^(n+2): a tenth of Wong's softest ground
/// (Table 2.3: snow, Sweden, k_c 10.55 and k_phi 66.08, 171 at 0.1 m; heavy clay 122).
pub const MIN_MODULUS_KN: f64 = 10.0;
/// The normal stress the shear strength is checked at, kPa (a small rover's wheel).
pub const SHEAR_NORMAL_KPA: f64 = 10.0;
/// The least shear strength there, kPa (Wong Table 2.3's weakest, snow: c 1.03 kPa and phi
/// 19.7 deg, 4.6 kPa).
pub const MIN_SHEAR_KPA: f64 = 0.5;

/// One soil class in SI units, ready for the wheel-soil model.
#[derive(Clone, Debug, PartialEq, serde::Serialize, Deserialize)]
pub struct SoilParams {
    /// Class name, for example `dry-sand`.
    pub name: String,
    /// Bekker sinkage exponent n (dimensionless), 0 < n < 3.
    pub n: f32,
    /// Bekker cohesive modulus k_c, N/m^(n+1).
    pub k_c: f32,
    /// Bekker frictional modulus k_phi, N/m^(n+2).
    pub k_phi: f32,
    /// Cohesion c, Pa.
    pub c_pa: f32,
    /// Internal friction angle phi, rad.
    pub phi_rad: f32,
    /// Janosi-Hanamoto shear deformation modulus K, m.
    pub k_shear_m: f32,
    /// Bulk density, kg/m^3.
    pub density_kg_m3: f32,
    /// Where the numbers come from.
    pub source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SoilRow {
    name: String,
    n: f64,
    k_c_kn: f64,
    k_phi_kn: f64,
    c_kpa: f64,
    phi_deg: f64,
    k_m: f64,
    density_kg_m3: f64,
    source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SoilFile {
    soil: Vec<SoilRow>,
}

/// All soil classes of a soils file, by name.
#[derive(Clone, Debug, Default)]
pub struct SoilLibrary {
    classes: Vec<SoilParams>,
}

impl SoilLibrary {
    /// Load and validate a soils file.
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let text = read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parse soils TOML; `path` only names the source in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, InputError> {
        let file: SoilFile = error::parse_toml(path, text)?;
        let mut classes = Vec::with_capacity(file.soil.len());
        for (k, row) in file.soil.into_iter().enumerate() {
            let field = |f: &str| format!("soil[{k}].{f} ({})", row.name);
            let check = |v: f64, f: &str, lo: f64, hi: f64| -> Result<f32, InputError> {
                if v.is_finite() && v >= lo && v <= hi {
                    Ok(v as f32)
                } else {
                    Err(InputError::field(
                        path,
                        field(f),
                        format!("a number in [{lo}, {hi}], got {v}"),
                    ))
                }
            };
            let n = check(row.n, "n", 0.05, 2.5)?;
            let k_c = check(row.k_c_kn, "k_c_kn", 0.0, 1e6)? * 1e3;
            let k_phi = check(row.k_phi_kn, "k_phi_kn", 0.0, 1e9)? * 1e3;
            let c_pa = check(row.c_kpa, "c_kpa", 0.0, 1e4)? * 1e3;
            let phi_rad = check(row.phi_deg, "phi_deg", 0.0, 80.0)?.to_radians();
            let k_shear_m = check(row.k_m, "k_m", 1e-5, 1.0)?;
            let density_kg_m3 = check(row.density_kg_m3, "density_kg_m3", 1.0, 2e4)?;
            // Ground softer than any of Wong's Table 2.3 let a wheel sink for free: a soil of
            // k_c 1e-30 and k_phi 0 ranked cheaper than a board.
            let modulus = row.k_c_kn / MODULUS_WIDTH_M + row.k_phi_kn;
            if !(modulus >= MIN_MODULUS_KN) {
                return Err(InputError::field(
                    path,
                    field("k_phi_kn"),
                    format!(
                        "a pressure-sinkage modulus k_c / b + k_phi of at least {MIN_MODULUS_KN} \
                         kN/m^(n+2) at b = {MODULUS_WIDTH_M} m (Wong's softest ground, snow, \
                         has 171), got {modulus:e} (k_c_kn {}, k_phi_kn {})",
                        row.k_c_kn, row.k_phi_kn
                    ),
                ));
            }
            let strength = row.c_kpa + SHEAR_NORMAL_KPA * row.phi_deg.to_radians().tan();
            if !(strength >= MIN_SHEAR_KPA) {
                return Err(InputError::field(
                    path,
                    field("phi_deg"),
                    format!(
                        "a shear strength c + sigma tan(phi) of at least {MIN_SHEAR_KPA} kPa at \
                         sigma = {SHEAR_NORMAL_KPA} kPa (no wheel drives on ground without it), \
                         got {strength} (c_kpa {}, phi_deg {})",
                        row.c_kpa, row.phi_deg
                    ),
                ));
            }
            if row.name.trim().is_empty() {
                return Err(InputError::field(
                    path,
                    format!("soil[{k}].name"),
                    "a non-empty name",
                ));
            }
            if classes.iter().any(|c: &SoilParams| c.name == row.name) {
                return Err(InputError::field(
                    path,
                    field("name"),
                    "a name not used before",
                ));
            }
            classes.push(SoilParams {
                name: row.name,
                n,
                k_c,
                k_phi,
                c_pa,
                phi_rad,
                k_shear_m,
                density_kg_m3,
                source: row.source,
            });
        }
        Ok(Self { classes })
    }

    /// The soils file shipped with hfta (`terrains/soils.toml`), compiled in.
    pub fn builtin() -> Self {
        Self::parse(
            Path::new("terrains/soils.toml"),
            include_str!("../../terrains/soils.toml"),
        )
        .expect("the shipped soils.toml is valid (tested)")
    }

    /// The class `name`, or an error naming `path`'s `field` that lists the known classes.
    pub fn require(&self, path: &Path, field: &str, name: &str) -> Result<&SoilParams, InputError> {
        self.get(name).ok_or_else(|| {
            InputError::field(
                path,
                field,
                format!(
                    "a known soil class ({}), got `{name}`",
                    self.names().join(", ")
                ),
            )
        })
    }

    /// Class by name.
    pub fn get(&self, name: &str) -> Option<&SoilParams> {
        self.classes.iter().find(|c| c.name == name)
    }

    /// All class names.
    pub fn names(&self) -> Vec<&str> {
        self.classes.iter().map(|c| c.name.as_str()).collect()
    }

    /// All classes.
    pub fn classes(&self) -> &[SoilParams] {
        &self.classes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_has_the_required_classes() {
        let lib = SoilLibrary::builtin();
        for name in [
            "dry-sand",
            "sandy-loam",
            "clay",
            "lunar-nominal",
            "mars-simulant",
            "beach-sand",
            "wood-board",
            "sand-board",
            "roams-sand",
        ] {
            let s = lib.get(name).unwrap_or_else(|| panic!("missing {name}"));
            assert!(!s.source.is_empty(), "{name} cites no source");
        }
        let sand = lib.get("dry-sand").unwrap();
        assert!((sand.k_phi - 1_528_430.0).abs() < 1.0);
    }

    #[test]
    fn bad_rows_name_file_and_field() {
        let p = Path::new("bad.toml");
        let neg = "[[soil]]\nname='x'\nn=1.0\nk_c_kn=-1\nk_phi_kn=1\nc_kpa=0\nphi_deg=30\nk_m=0.01\ndensity_kg_m3=1500\nsource='s'\n";
        let e = SoilLibrary::parse(p, neg).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains("k_c_kn"), "{e}");
        let missing = "[[soil]]\nname='x'\nn=1.0\nk_c_kn=1\nc_kpa=0\nphi_deg=30\nk_m=0.01\ndensity_kg_m3=1500\nsource='s'\n";
        let e = SoilLibrary::parse(p, missing).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains("k_phi_kn"), "{e}");
        let text = "[[soil]]\nname='x'\nn='one'\n";
        let e = SoilLibrary::parse(p, text).unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
    }
}
