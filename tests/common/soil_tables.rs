//! Soil tables the re-ranking tests roll out under.

use hfta::learn::{FilterSettings, SoilFilter};
use hfta::rollout::Rover;
use hfta::terrain::{SoilLibrary, SoilParams, Terrain};

/// The soil table of a filter on `t` before any window (its soils, then the batch's scatter).
pub fn table(t: &Terrain, rover: &Rover, samples: usize) -> Vec<SoilParams> {
    let lib = SoilLibrary::builtin();
    SoilFilter::new(t, rover, lib.classes(), FilterSettings::default())
        .unwrap()
        .soil_table(samples, 3)
}

/// `t` with every class's soil replaced by the library's `name`.
pub fn all(t: &Terrain, name: &str) -> Terrain {
    let lib = SoilLibrary::builtin();
    let soil = lib.get(name).unwrap();
    let mut out = t.clone();
    for s in out.soils.iter_mut() {
        *s = SoilParams {
            name: s.name.clone(),
            ..soil.clone()
        };
    }
    out
}
