//! What the soil filter believes ([`super::SoilFilter::estimate`]): per class of the map, the
//! library soil it most likely is, the posterior mean and its spread; and how that is said to a
//! person (a line), the drive log (a few words) and the driver's view (two short lines).

use crate::terrain::SoilParams;

/// The estimate of one class of the map.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassEstimate {
    /// The map's name of the class.
    pub class: String,
    /// The library soil with the most posterior weight.
    pub likely: String,
    /// Its posterior share.
    pub likely_share: f64,
    /// The posterior mean soil (geometric means of the moduli, cohesion, K and tan phi).
    pub mean: SoilParams,
    /// Posterior standard deviation of ln k_phi (a relative uncertainty).
    pub ln_k_phi_sd: f64,
    /// Posterior mean and standard deviation of the friction angle, degrees.
    pub phi_deg: f64,
    /// Its standard deviation, degrees.
    pub phi_sd_deg: f64,
    /// Posterior mean of the cohesion, kPa.
    pub c_kpa: f64,
    /// Windows that updated this class.
    pub updates: u32,
    /// The posterior mean scale of the energy likelihood's sigma learnt from those windows
    /// ([`super::energy_noise`]; 1: the default sigma).
    #[serde(default = "one")]
    pub energy_noise_scale: f64,
}

fn one() -> f64 {
    1.0
}

impl ClassEstimate {
    /// One line for a person: `"beach-sand: as dry-sand (82%), k_phi 1.2e6 x/ 1.3, phi 30+-2
    /// deg, c 0.8 kPa, 7 updates, energy sigma x0.38"`.
    pub fn line(&self) -> String {
        format!(
            "{}: as {} ({:.0}%), k_phi {:.2e} x/ {:.2}, phi {:.0}+-{:.0} deg, c {:.1} kPa, {} updates, energy sigma x{:.2}",
            self.class,
            self.likely,
            100.0 * self.likely_share,
            self.mean.k_phi,
            self.ln_k_phi_sd.exp(),
            self.phi_deg,
            self.phi_sd_deg,
            self.c_kpa,
            self.updates,
            self.energy_noise_scale
        )
    }
}

impl SoilEstimate {
    /// The estimate in a few words per class, for the drive log's `soil` column:
    /// `beach-sand=dry-sand 93% k_phi 1.51e6 phi 28` per class, joined by `;`.
    pub fn compact(&self) -> String {
        self.classes
            .iter()
            .map(|c| {
                format!(
                    "{}={} {:.0}% k_phi {:.2e} phi {:.0}",
                    c.class,
                    c.likely,
                    100.0 * c.likely_share,
                    c.mean.k_phi,
                    c.phi_deg
                )
            })
            .collect::<Vec<_>>()
            .join(";")
    }
}

impl ClassEstimate {
    /// Two short lines for the driver's view: the class and what it drives as, then its
    /// friction angle and k_phi with their spreads.
    pub fn view_lines(&self) -> [String; 2] {
        [
            format!(
                "{}: {} {:.0}%",
                self.class,
                self.likely,
                100.0 * self.likely_share
            ),
            format!(
                "  phi {:.0}+-{:.0} deg, k_phi x/{:.2}",
                self.phi_deg,
                self.phi_sd_deg,
                self.ln_k_phi_sd.exp()
            ),
        ]
    }
}

/// The estimate of every class of the map.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SoilEstimate {
    /// Per map class, in the map's order.
    pub classes: Vec<ClassEstimate>,
    /// Windows used so far.
    pub windows_used: u32,
    /// Windows skipped so far.
    pub windows_skipped: u32,
    /// The map's height error the filter allowed for (`--height-error`), if one was declared.
    #[serde(default)]
    pub height_error: Option<crate::terrain::height_error::HeightError>,
}
