//! What the learnt soil does to the D* weights of a re-ranking: each map class's cells are
//! re-weighed by how much harder its ground is to roll over under the posterior than under the
//! map's soil, so D* routes around ground found costly and across ground found firmer.

use crate::rollout::Rover;
use crate::rollout::kernel::wheel::{SoilGpu, contact};
use crate::rollout::plant::GRAVITY_MPS2;
use crate::terrain::SoilParams;

/// Resistance every ground costs beyond compaction (rolling on firm ground, skid-steer scrub),
/// as a share of a wheel's load: so that ground the model finds resistance-free still costs its
/// distance, and a factor never divides by zero.
pub const RESISTANCE_FLOOR: f32 = 0.05;

/// The largest factor a class may take: ground on which a wheel cannot develop the thrust its
/// compaction resistance needs takes it ("found impassable", still routed across where there is
/// no other way, since the rover may stand on it).
pub const FACTOR_MAX: f32 = 8.0;

/// The smallest factor: ground found firmer than the map's at most halves the weight.
pub const FACTOR_MIN: f32 = 0.5;

/// The rolling-resistance coefficient of one wheel of `rover` at its static load on `soil`:
/// compaction resistance over load, `R_c / W` (Bekker via Wong, *Theory of Ground Vehicles*,
/// eq. 2.48, [`contact`]), or `None` when the wheel cannot move at all (its Mohr-Coulomb shear
/// capacity `S` at most `R_c`).
pub fn resistance(soil: &SoilParams, rover: &Rover) -> Option<f32> {
    let wheels = rover.wheels_b.len().max(1) as f32;
    let load_n = rover.mass_kg * GRAVITY_MPS2 / wheels;
    let c = contact(
        &SoilGpu::from(soil),
        load_n,
        rover.wheel_radius_m,
        rover.wheel_width_m,
    );
    (c.capacity_n > c.resistance_n).then(|| c.resistance_n / load_n.max(1e-6))
}

/// The D* weight factor of each map class on the ground `means` (one soil per map class: the
/// posterior mean where the class has been learnt):
/// `(floor + rho_posterior) / (floor + rho_map)` with `rho` [`resistance`] and the floor
/// [`RESISTANCE_FLOOR`], clamped to [`FACTOR_MIN`, `FACTOR_MAX`]; [`FACTOR_MAX`] where a wheel
/// cannot move on the posterior's mean ground. 1 where the posterior is the map. The mean, not
/// the samples, and the map's soil for a class not yet learnt: its prior's spread is
/// uncertainty the rollouts sample, not ground anybody has found costly.
///
/// # Panics
/// When `means` does not hold one soil per map class (a caller's bug).
pub fn factors(map: &[SoilParams], means: &[SoilParams], rover: &Rover) -> Vec<f32> {
    assert_eq!(map.len(), means.len(), "one posterior mean per map class");
    map.iter()
        .zip(means)
        .map(|(m, p)| {
            let Some(rho_map) = resistance(m, rover) else {
                // The map already holds this ground impassable: what was learnt cannot make
                // it worse.
                return 1.0;
            };
            match resistance(p, rover) {
                Some(rho) => ((RESISTANCE_FLOOR + rho) / (RESISTANCE_FLOOR + rho_map))
                    .clamp(FACTOR_MIN, FACTOR_MAX),
                None => FACTOR_MAX,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::SoilLibrary;

    fn soil(name: &str) -> SoilParams {
        SoilLibrary::builtin()
            .get(name)
            .unwrap_or_else(|| panic!("{name} is built in"))
            .clone()
    }

    #[test]
    fn the_map_itself_is_factor_one() {
        let map = [soil("beach-sand"), soil("wood-board")];
        let f = factors(&map, &map, &Rover::p3at());
        assert_eq!(f, vec![1.0, 1.0]);
    }

    #[test]
    fn looser_ground_costs_more_and_firmer_less() {
        let rover = Rover::p3at();
        // Compaction resistance by hand, Wong eq. 2.47-2.48, for dry sand under a P3-AT wheel.
        let s = soil("dry-sand");
        let load = rover.mass_kg * 9.81 / rover.wheels_b.len() as f32;
        let (b, d) = (rover.wheel_width_m, 2.0 * rover.wheel_radius_m);
        let k = s.k_c + b * s.k_phi;
        let z = (3.0 * load / ((3.0 - s.n) * k * d.sqrt())).powf(2.0 / (2.0 * s.n + 1.0));
        let rc = k * z.powf(s.n + 1.0) / (s.n + 1.0);
        let rho = resistance(&s, &rover).expect("a P3-AT rolls on dry sand");
        assert!(
            (rho - rc / load).abs() < 1e-4 * rho.max(1e-3),
            "{rho} vs {}",
            rc / load
        );
        let board = soil("wood-board");
        let f = factors(
            std::slice::from_ref(&board),
            std::slice::from_ref(&s),
            &rover,
        );
        assert!(f[0] > 1.0, "dry sand where the map says board: {f:?}");
        let f = factors(
            std::slice::from_ref(&s),
            std::slice::from_ref(&board),
            &rover,
        );
        assert!(
            f[0] < 1.0 && f[0] >= FACTOR_MIN,
            "board where the map says sand: {f:?}"
        );
    }
}
