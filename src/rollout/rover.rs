//! Rover presets and their TOML overrides. All rover numbers live here.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::control::follower::{FollowerConfig, FollowerSetup, Gains, Law, SettingError};
use crate::io::{InputError, read_text};

/// How the rover turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Steering {
    /// Left and right wheels at different speeds; turning skids the wheels sideways
    /// (Pioneer 3-AT).
    Skid,
    /// Every wheel steered along its own velocity (Rocky 8): yaw follows the command.
    AllWheel,
}

/// A rover model: mass, geometry, wheels, limits and its follower.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rover {
    /// Preset name.
    pub name: String,
    /// Total mass, kg.
    pub mass_kg: f32,
    /// Centre-of-mass height above the contact plane, m.
    pub cg_height_m: f32,
    /// Yaw moment of inertia, kg m^2.
    pub yaw_inertia_kgm2: f32,
    /// Wheel radius, m.
    pub wheel_radius_m: f32,
    /// Wheel width b, m.
    pub wheel_width_m: f32,
    /// Wheel contact points in the body frame (x forward, y left), m. At most 8.
    pub wheels_b: Vec<[f32; 2]>,
    /// Steering kind.
    pub steering: Steering,
    /// Top rim speed, m/s.
    pub max_speed_mps: f32,
    /// Top yaw rate command, deg/s.
    pub max_yaw_rate_dps: f32,
    /// Motor speed-loop time constant, s.
    pub motor_tau_s: f32,
    /// Follower settings (the same for the rollouts and the yard).
    pub follower: FollowerConfig,
}

/// Maximum wheels per rover (fixed arrays in the kernels).
pub const MAX_WHEELS: usize = 8;

/// Margin beyond the rover's half-width that planning keeps from obstacles and the map's
/// edge, m (heading error and lateral slip move the wheels that far).
pub const PLANNING_MARGIN_M: f32 = 0.1;

/// The yard's control-loop rate, Hz (the thesis's camera loop ran at 7-10 Hz).
pub const YARD_RATE_HZ: f32 = 9.0;
/// The yard's command latency (command to motors), s.
pub const YARD_COMMAND_LATENCY_S: f32 = 0.1;
/// The yard's sensing latency (age of the pose the controller sees), s: the simulated robot's
/// 130 ms (the thesis measured 130-230 ms end to end).
pub const YARD_SENSING_LATENCY_S: f32 = 0.13;

impl Rover {
    /// JPL's Rocky 8: six wheels, all driven and steered (thesis 3.1.1.2), 0.2 m x 0.08 m
    /// wheels (the design's calibration note). 50 kg (82 N a wheel) keeps a 20 deg climb on the
    /// calibrated Mars sand inside the thesis's 1-250 J/m.
    pub fn rocky8() -> Self {
        Self {
            name: "rocky8".into(),
            mass_kg: 50.0,
            cg_height_m: 0.35,
            yaw_inertia_kgm2: 8.0,
            wheel_radius_m: 0.1,
            wheel_width_m: 0.08,
            wheels_b: vec![
                [0.4, 0.35],
                [0.0, 0.35],
                [-0.4, 0.35],
                [0.4, -0.35],
                [0.0, -0.35],
                [-0.4, -0.35],
            ],
            steering: Steering::AllWheel,
            max_speed_mps: 0.5,
            max_yaw_rate_dps: 30.0,
            motor_tau_s: 0.1,
            follower: FollowerConfig {
                carrot_radius_m: 1.0,
                adaptive_alpha_s: 2.5,
                carrot_min_m: 0.6,
                carrot_max_m: 1.6,
                heading_gain: 1.5,
                slow_angle_deg: 60.0,
                cruise_speed_mps: 0.4,
                goal_tol_m: 0.3,
                rate_hz: YARD_RATE_HZ,
                command_latency_s: YARD_COMMAND_LATENCY_S,
                sensing_latency_s: YARD_SENSING_LATENCY_S,
            },
        }
    }

    /// ActivMedia Pioneer 3-AT: four wheels, skid steer, 21.5 cm wheels, 0.7 m/s and
    /// 180 deg/s (thesis 5.1); 12 kg body with its camera mast and laptop payload, 505 mm wide
    /// (ARIA `p3at-sh.p`).
    pub fn p3at() -> Self {
        Self {
            name: "p3at".into(),
            mass_kg: 14.0,
            cg_height_m: 0.2,
            yaw_inertia_kgm2: 0.6,
            wheel_radius_m: 0.1075,
            wheel_width_m: 0.09,
            wheels_b: vec![[0.134, 0.2], [-0.134, 0.2], [0.134, -0.2], [-0.134, -0.2]],
            steering: Steering::Skid,
            max_speed_mps: 0.7,
            max_yaw_rate_dps: 180.0,
            motor_tau_s: 0.1,
            // The yard's tuning (thesis Tables 4-5: about 0.25 m/s on the curvy paths). The
            // adaptive radius passes the fixed one at 0.225 m/s and tops out at cruise speed.
            follower: FollowerConfig {
                carrot_radius_m: 0.45,
                adaptive_alpha_s: 2.0,
                carrot_min_m: 0.2,
                carrot_max_m: 0.6,
                heading_gain: 2.0,
                slow_angle_deg: 69.0,
                cruise_speed_mps: 0.3,
                goal_tol_m: 0.12,
                rate_hz: YARD_RATE_HZ,
                command_latency_s: YARD_COMMAND_LATENCY_S,
                sensing_latency_s: YARD_SENSING_LATENCY_S,
            },
        }
    }

    /// Names of the presets.
    pub const PRESETS: [&'static str; 2] = ["rocky8", "p3at"];

    /// A preset by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "rocky8" => Some(Self::rocky8()),
            "p3at" | "p3-at" | "pioneer" => Some(Self::p3at()),
            _ => None,
        }
    }

    /// A preset name, or a TOML file with `base = "rocky8"` and any fields to override.
    pub fn load(spec: &str) -> Result<Self, InputError> {
        if let Some(r) = Self::preset(spec) {
            return Ok(r);
        }
        let path = Path::new(spec);
        if !path.exists() {
            return Err(InputError::field(
                path,
                "rover",
                format!(
                    "a preset ({}) or a rover TOML file",
                    Self::PRESETS.join(", ")
                ),
            ));
        }
        let text = read_text(path)?;
        Self::from_toml(path, &text)
    }

    /// A rover file: `base` picks the preset (default rocky8) and every other key overrides
    /// the preset's field of that name, tables (`[follower]`) key by key. The merged table is
    /// deserialised directly, so an error names `path` and the field as the user wrote it.
    ///
    /// ```
    /// use std::path::Path;
    /// use hfta::rollout::Rover;
    ///
    /// let r = Rover::from_toml(Path::new("heavy.toml"), "base = 'p3at'\nmass_kg = 20.0\n").unwrap();
    /// assert_eq!((r.name.as_str(), r.mass_kg), ("p3at", 20.0));
    /// assert_eq!(r.follower, Rover::p3at().follower); // what the file leaves alone
    ///
    /// let e = Rover::from_toml(Path::new("bad.toml"), "[follower]\nrate_hz = 'fast'\n");
    /// let e = e.unwrap_err().to_string();
    /// assert!(e.contains("bad.toml") && e.contains("follower.rate_hz"), "{e}");
    /// ```
    pub fn from_toml(path: &Path, text: &str) -> Result<Self, InputError> {
        let mut over: toml::Table = crate::io::parse_toml(path, text)?;
        let base_name = match over.remove("base") {
            Some(toml::Value::String(s)) => s,
            None => "rocky8".into(),
            Some(_) => return Err(InputError::field(path, "base", "a preset name string")),
        };
        let base = Self::preset(&base_name).ok_or_else(|| {
            InputError::field(
                path,
                "base",
                format!("one of {}, got `{base_name}`", Self::PRESETS.join(", ")),
            )
        })?;
        let mut table = toml::Table::try_from(&base).expect("a rover serialises to TOML");
        merge(&mut table, over);
        let r: Rover = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| InputError::field(path, e.path().to_string(), e.into_inner().message()))?;
        r.validate(path)?;
        Ok(r)
    }

    /// The follower of this rover under `law` at rollout step `dt_s`, on a path resampled at
    /// `spacing_m`: its gains and timing, built and checked here once for the rollouts and the
    /// drive alike (the settings' ranges, the control rate against the step and the command
    /// queue, a positive alpha for the adaptive law).
    pub fn follower_setup(
        &self,
        law: Law,
        dt_s: f32,
        spacing_m: f32,
    ) -> Result<FollowerSetup, SettingError> {
        self.follower.check()?;
        if law == Law::Adaptive && !(self.follower.adaptive_alpha_s > 0.0) {
            return Err(SettingError {
                field: "follower.adaptive_alpha_s",
                expected: format!(
                    "a positive alpha for the adaptive carrot (rover {}), got {}",
                    self.name, self.follower.adaptive_alpha_s
                ),
            });
        }
        let timing = self.follower.timing(dt_s)?;
        let gains = Gains::new(
            &self.follower,
            law,
            self.max_yaw_rate_dps.to_radians(),
            spacing_m,
        );
        Ok(FollowerSetup { law, gains, timing })
    }

    /// Time allowed to drive a path of `length_m`, s: four times the cruise time plus 30 s.
    /// One rule for a rollout's step budget and the drive's timeout, so a path the ranking
    /// saw time out is the path the drive gives up on.
    pub fn time_budget_s(&self, length_m: f32) -> f32 {
        4.0 * length_m / self.follower.cruise_speed_mps + 30.0
    }

    /// Check every field as a rover TOML's are (errors name the field and `path`): the one
    /// check of a rover read from a file, a rover TOML or a plan's. The ranges and the wheel
    /// layout are [`super::rover_limits`]'s.
    pub fn validate(&self, path: &Path) -> Result<(), InputError> {
        if !(2..=MAX_WHEELS).contains(&self.wheels_b.len()) {
            return Err(InputError::field(
                path,
                "wheels_b",
                format!("2 to {MAX_WHEELS} wheels"),
            ));
        }
        let values = [
            self.mass_kg,
            self.cg_height_m,
            self.yaw_inertia_kgm2,
            self.wheel_radius_m,
            self.wheel_width_m,
            self.max_speed_mps,
            self.max_yaw_rate_dps,
            self.motor_tau_s,
        ];
        super::rover_limits::check(values, &self.wheels_b, self.wheel_width_m, path)?;
        self.follower
            .check()
            .map_err(|e| InputError::field(path, e.field, e.expected))
    }

    /// Half the rover's width over its wheels' outer edges, m.
    pub fn half_width_m(&self) -> f32 {
        self.wheels_b.iter().map(|w| w[1].abs()).fold(0.0, f32::max) + 0.5 * self.wheel_width_m
    }

    /// The clearance to plan with: half the width plus [`PLANNING_MARGIN_M`], m.
    pub fn planning_clearance_m(&self) -> f32 {
        self.half_width_m() + PLANNING_MARGIN_M
    }

    /// Half the distance between the left and right wheels, m (skid-steer side speeds).
    pub fn half_track_m(&self) -> f32 {
        self.wheels_b.iter().map(|w| w[1].abs()).fold(0.0, f32::max)
    }

    /// Plane-fit weights per wheel: pitch slope = sum(wx_i z_i), roll slope = sum(wy_i z_i)
    /// (least squares z = c + a x + b y over the wheel contact points).
    pub fn plane_fit_weights(&self) -> Vec<[f32; 2]> {
        let n = self.wheels_b.len() as f64;
        let (mx, my) = self.wheels_b.iter().fold((0.0, 0.0), |(a, b), w| {
            (a + w[0] as f64 / n, b + w[1] as f64 / n)
        });
        let (mut sxx, mut syy, mut sxy) = (0.0f64, 0.0, 0.0);
        for w in &self.wheels_b {
            let (dx, dy) = (w[0] as f64 - mx, w[1] as f64 - my);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
        let det = sxx * syy - sxy * sxy;
        self.wheels_b
            .iter()
            .map(|w| {
                let (dx, dy) = (w[0] as f64 - mx, w[1] as f64 - my);
                [
                    ((syy * dx - sxy * dy) / det) as f32,
                    ((sxx * dy - sxy * dx) / det) as f32,
                ]
            })
            .collect()
    }
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn override_changes_only_what_it_names() {
        let r = Rover::from_toml(
            Path::new("r.toml"),
            "base = 'p3at'\nmass_kg = 20.0\n[follower]\ncarrot_radius_m = 0.5\n",
        )
        .unwrap();
        assert_eq!(r.mass_kg, 20.0);
        assert_eq!(r.follower.carrot_radius_m, 0.5);
        assert_eq!(r.follower.heading_gain, Rover::p3at().follower.heading_gain);
        let e = Rover::from_toml(Path::new("r.toml"), "mass_kg = -3.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("r.toml") && e.contains("mass_kg"), "{e}");
        let e = Rover::from_toml(Path::new("r.toml"), "mass_kg = 'heavy'\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mass_kg"), "{e}");
        let e = Rover::from_toml(Path::new("r.toml"), "base = 'tank'\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("tank"), "{e}");
        assert!(
            Rover::load("no-such-rover")
                .unwrap_err()
                .to_string()
                .contains("rocky8")
        );
    }

    #[test]
    fn plane_fit_weights_recover_slopes() {
        for r in [Rover::rocky8(), Rover::p3at()] {
            let w = r.plane_fit_weights();
            let z: Vec<f32> = r
                .wheels_b
                .iter()
                .map(|p| 0.2 * p[0] - 0.1 * p[1] + 3.0)
                .collect();
            let a: f32 = w.iter().zip(&z).map(|(w, z)| w[0] * z).sum();
            let b: f32 = w.iter().zip(&z).map(|(w, z)| w[1] * z).sum();
            assert!((a - 0.2).abs() < 1e-5 && (b + 0.1).abs() < 1e-5, "{a} {b}");
        }
    }
}
