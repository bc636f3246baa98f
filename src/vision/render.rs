//! The synthetic overhead camera: renders BGR frames of the yard with the rover's three paper
//! dots as the thesis's webcam saw them (5.1-5.3): perspective of a camera not quite above the
//! yard, slight barrel distortion, sensor noise, slowly changing light, and now and then a
//! corrupted frame (the thesis's USB/UDP packet loss: a band of lost rows, a torn band, or a
//! burst of garbage).
//!
//! The renderer shares no code with the localizer (`super::locate`, feature `vision`): it draws
//! from the camera model and the rover's true pose; the localizer only sees pixels.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::camera_model::CameraModel;
use super::config::DotLayout;
use crate::pose::Pose2;
use crate::terrain::Terrain;

/// BGR colours of the scene.
mod colour {
    pub const FLOOR: [u8; 3] = [58, 60, 64];
    pub const SAND: [u8; 3] = [140, 178, 204];
    pub const WOOD: [u8; 3] = [62, 104, 150];
    pub const SAND_BOARD: [u8; 3] = [112, 152, 184];
    pub const BOULDER: [u8; 3] = [128, 130, 126];
    pub const BODY: [u8; 3] = [34, 34, 168];
    pub const YELLOW: [u8; 3] = [24, 214, 236];
    pub const BLUE: [u8; 3] = [196, 92, 28];
    pub const PURPLE: [u8; 3] = [164, 40, 144];
}

/// Imperfections of the synthetic camera.
#[derive(Clone, Debug)]
pub struct Effects {
    /// Sensor noise, standard deviation in 8-bit levels per channel.
    pub noise_sigma: f64,
    /// Relative amplitude of the slow light change (0.15 = +/-15%).
    pub light_amplitude: f64,
    /// Period of the light change, s.
    pub light_period_s: f64,
    /// Probability that a frame is corrupted.
    pub corrupt_prob: f64,
}

impl Default for Effects {
    fn default() -> Self {
        Self {
            noise_sigma: 3.0,
            light_amplitude: 0.12,
            light_period_s: 17.0,
            corrupt_prob: 0.03,
        }
    }
}

/// The kinds of corruption.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Corruption {
    /// A band of rows lost and filled with grey.
    LostRows,
    /// A band shifted sideways (torn frame).
    Torn,
    /// A band of random bytes.
    Garbage,
}

/// One rendered frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Row-major BGR bytes.
    pub bgr: Vec<u8>,
    /// The corruption applied, if any, and whether its band crossed the rover's image.
    pub corruption: Option<(Corruption, bool)>,
}

/// The yard as the fixed camera sees it, with everything that does not move precomputed.
pub struct YardScene {
    /// The camera.
    pub cam: CameraModel,
    /// The rover's marking.
    pub dots: DotLayout,
    /// The rover's top plate, length x width, m.
    pub plate_m: [f64; 2],
    background: Vec<u8>,
    vignette: Vec<u16>,
    noise: Vec<i8>,
    rng: ChaCha8Rng,
    effects: Effects,
}

impl YardScene {
    /// Precompute the yard background of `terrain` for `cam`.
    pub fn new(
        terrain: &Terrain,
        cam: CameraModel,
        dots: DotLayout,
        effects: Effects,
        seed: u64,
    ) -> Self {
        let (w, h) = (cam.width as usize, cam.height as usize);
        let mut background = vec![0u8; w * h * 3];
        let mut vignette = vec![0u16; w * h];
        let colour_of: Vec<[u8; 3]> = terrain
            .soils
            .iter()
            .map(|s| match s.name.as_str() {
                n if n.contains("wood") => colour::WOOD,
                n if n.contains("board") => colour::SAND_BOARD,
                _ => colour::SAND,
            })
            .collect();
        let diag = ((w * w + h * h) as f64).sqrt() / 2.0;
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let (uc, vc) = (u as f64 + 0.5, v as f64 + 0.5);
                let r =
                    ((uc - w as f64 / 2.0).powi(2) + (vc - h as f64 / 2.0).powi(2)).sqrt() / diag;
                vignette[i] = ((1.0 - 0.12 * r * r) * 256.0) as u16;
                let mut c = colour::FLOOR;
                if let Some(p) = cam.unproject_to_plane(uc, vc, 0.0)
                    && let Some((ci, cj)) = terrain.soil.cell_of([p[0] as f32, p[1] as f32])
                {
                    let z = *terrain.height.at(ci, cj);
                    c = if z > 0.05 {
                        let s = (0.8 + 2.0 * z as f64).min(1.3);
                        colour::BOULDER.map(|b| (b as f64 * s).min(255.0) as u8)
                    } else {
                        colour_of[*terrain.soil.at(ci, cj) as usize]
                    };
                    // Grain texture: a fixed hash of the cell, +/- 10 levels.
                    let hsh =
                        (ci as u32).wrapping_mul(73_856_093) ^ (cj as u32).wrapping_mul(19_349_663);
                    let d = (hsh % 21) as i32 - 10;
                    c = c.map(|b| (b as i32 + d).clamp(0, 255) as u8);
                }
                background[3 * i..3 * i + 3].copy_from_slice(&c);
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, effects.noise_sigma.max(1e-9)).expect("sigma > 0");
        let noise = (0..w * h * 3 + 8192)
            .map(|_| normal.sample(&mut rng).round().clamp(-127.0, 127.0) as i8)
            .collect();
        Self {
            cam,
            dots,
            plate_m: [0.50, 0.49],
            background,
            vignette,
            noise,
            rng,
            effects,
        }
    }

    /// Render the yard at time `t_s` with the rover at `pose` (none: no rover).
    pub fn render(&mut self, pose: Option<Pose2>, t_s: f64) -> Frame {
        let (w, h) = (self.cam.width as usize, self.cam.height as usize);
        let mut img = self.background.clone();
        let bbox = pose.map(|p| self.draw_rover(&mut img, p));
        // Light: a slow gain change with a slight warm/cool swing, times the lens vignette.
        let ph = (std::f64::consts::TAU * t_s / self.effects.light_period_s).sin();
        let gain = 1.0 + self.effects.light_amplitude * ph;
        let g = [
            (gain * (1.0 - 0.3 * self.effects.light_amplitude * ph) * 256.0) as u32,
            (gain * 256.0) as u32,
            (gain * (1.0 + 0.3 * self.effects.light_amplitude * ph) * 256.0) as u32,
        ];
        let off = self.rng.random_range(0..8192usize);
        let noise = &self.noise[off..off + w * h * 3];
        for (i, px) in img.chunks_exact_mut(3).enumerate() {
            let vg = self.vignette[i] as u32;
            for c in 0..3 {
                let lin = (((px[c] as u32 * g[c]) >> 8) * vg) >> 8;
                px[c] = (lin as i32 + noise[3 * i + c] as i32).clamp(0, 255) as u8;
            }
        }
        let corruption = if self.rng.random::<f64>() < self.effects.corrupt_prob {
            let kind = match self.rng.random_range(0..3) {
                0 => Corruption::LostRows,
                1 => Corruption::Torn,
                _ => Corruption::Garbage,
            };
            let r0 = self.rng.random_range(0..h);
            let r1 = (r0 + self.rng.random_range(h / 12..h / 3)).min(h);
            let row = w * 3;
            match kind {
                Corruption::LostRows => img[r0 * row..r1 * row].fill(128),
                Corruption::Torn => {
                    let shift = 3 * self.rng.random_range(w / 10..w / 2);
                    for r in r0..r1 {
                        img[r * row..(r + 1) * row].rotate_right(shift);
                    }
                }
                Corruption::Garbage => self.rng.fill(&mut img[r0 * row..r1 * row]),
            }
            let hit = bbox.is_some_and(|b| (b[1] as usize) < r1 && (b[3] as usize) >= r0);
            Some((kind, hit))
        } else {
            None
        };
        Frame {
            width: w as u32,
            height: h as u32,
            bgr: img,
            corruption,
        }
    }

    /// Draw the rover's top plate and dots, 3x3 supersampled; returns its pixel box
    /// `[u0, v0, u1, v1]`.
    fn draw_rover(&self, img: &mut [u8], pose: Pose2) -> [i64; 4] {
        let (w, h) = (self.cam.width as i64, self.cam.height as i64);
        let z = self.dots.height_m;
        let (c, s) = (pose.yaw_rad.cos(), pose.yaw_rad.sin());
        let to_w = |p: [f64; 2]| {
            [
                pose.x_m + c * p[0] - s * p[1],
                pose.y_m + s * p[0] + c * p[1],
            ]
        };
        let (hl, hw) = (self.plate_m[0] / 2.0, self.plate_m[1] / 2.0);
        let (mut u0, mut v0, mut u1, mut v1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
        for corner in [[hl, hw], [hl, -hw], [-hl, hw], [-hl, -hw]] {
            let q = to_w(corner);
            if let Some(px) = self.cam.project([q[0], q[1], z]) {
                u0 = u0.min(px[0].floor() as i64 - 2);
                v0 = v0.min(px[1].floor() as i64 - 2);
                u1 = u1.max(px[0].ceil() as i64 + 2);
                v1 = v1.max(px[1].ceil() as i64 + 2);
            }
        }
        let (u0, v0, u1, v1) = (u0.max(0), v0.max(0), u1.min(w - 1), v1.min(h - 1));
        let r2 = (self.dots.diameter_m / 2.0).powi(2);
        let dots = [
            (self.dots.yellow_m, colour::YELLOW),
            (self.dots.blue_m, colour::BLUE),
            (self.dots.purple_m, colour::PURPLE),
        ];
        const SS: usize = 3;
        for v in v0..=v1 {
            for u in u0..=u1 {
                let i = 3 * (v * w + u) as usize;
                let ground = [img[i], img[i + 1], img[i + 2]];
                let mut acc = [0u32; 3];
                for sv in 0..SS {
                    for su in 0..SS {
                        let (uf, vf) = (
                            u as f64 + (su as f64 + 0.5) / SS as f64,
                            v as f64 + (sv as f64 + 0.5) / SS as f64,
                        );
                        let col = match self.cam.unproject_to_plane(uf, vf, z) {
                            Some(p) => {
                                let (dx, dy) = (p[0] - pose.x_m, p[1] - pose.y_m);
                                let (rx, ry) = (c * dx + s * dy, -s * dx + c * dy);
                                if rx.abs() > hl || ry.abs() > hw {
                                    ground
                                } else {
                                    dots.iter()
                                        .find(|(d, _)| {
                                            (rx - d[0]).powi(2) + (ry - d[1]).powi(2) <= r2
                                        })
                                        .map(|(_, col)| *col)
                                        .unwrap_or(colour::BODY)
                                }
                            }
                            None => ground,
                        };
                        for k in 0..3 {
                            acc[k] += col[k] as u32;
                        }
                    }
                }
                for k in 0..3 {
                    img[i + k] = ((acc[k] + (SS * SS) as u32 / 2) / (SS * SS) as u32) as u8;
                }
            }
        }
        [u0, v0, u1, v1]
    }

    /// Calibration pairs as a surveyor would take them: a grid of world points on the dot plane
    /// and their pixels in the captured frame (OpenCV convention, pixel centres at integers).
    pub fn calibration_pairs(
        &self,
        yard_m: [f64; 2],
        nx: usize,
        ny: usize,
    ) -> Vec<([f64; 2], [f64; 2])> {
        let mut out = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let p = [
                    0.2 + (yard_m[0] - 0.4) * i as f64 / (nx - 1).max(1) as f64,
                    0.2 + (yard_m[1] - 0.4) * j as f64 / (ny - 1).max(1) as f64,
                ];
                if let Some(px) = self.cam.project([p[0], p[1], self.dots.height_m]) {
                    out.push(([px[0] - 0.5, px[1] - 0.5], p));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(w: u32, h: u32, fx: Effects) -> YardScene {
        let t = Terrain::load("mars-yard").unwrap();
        let cam = CameraModel::overhead(w, h, [6.096, 3.048], 6.0, -0.03);
        YardScene::new(&t, cam, DotLayout::default(), fx, 1)
    }

    #[test]
    fn dots_land_where_the_camera_model_puts_them() {
        let mut s = scene(
            320,
            240,
            Effects {
                noise_sigma: 0.0,
                corrupt_prob: 0.0,
                ..Default::default()
            },
        );
        let f = s.render(Some(Pose2::from_array([3.0, 1.5, 0.3])), 0.0);
        let (c, sn) = (0.3f64.cos(), 0.3f64.sin());
        let d = DotLayout::default().yellow_m;
        let q = [3.0 + c * d[0] - sn * d[1], 1.5 + sn * d[0] + c * d[1], 0.28];
        let px = s.cam.project(q).unwrap();
        let i = 3 * (px[1] as usize * 320 + px[0] as usize);
        let bgr = &f.bgr[i..i + 3];
        assert!(
            bgr[2] > 180 && bgr[1] > 150 && bgr[0] < 80,
            "yellow expected, got {bgr:?}"
        );
    }

    #[test]
    fn corrupted_frames_are_marked() {
        let mut s = scene(
            160,
            120,
            Effects {
                corrupt_prob: 1.0,
                ..Default::default()
            },
        );
        for k in 0..10 {
            assert!(
                s.render(Some(Pose2::from_array([3.0, 1.5, 0.0])), k as f64)
                    .corruption
                    .is_some()
            );
        }
    }
}
