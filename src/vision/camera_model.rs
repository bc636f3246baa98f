//! A pinhole camera with one radial distortion term, hung above the yard: the geometry of the
//! synthetic overhead camera (the thesis's webcam 20 ft above the 20 ft x 10 ft yard, 5.1).
//!
//! Frames: world is the yard frame (x along the long side, y across, z up, metres). The camera
//! frame has x to the image right, y to the image bottom and z along the optical axis. Pixel
//! coordinates `u` (right) and `v` (down) have their origin at the top-left pixel's corner.
//!
//! Distortion: x_d = x_u (1 + k1 r^2) in normalised coordinates (Brown's radial model, first
//! term; k1 < 0 is the barrel of a wide-angle lens).

use nalgebra::{Matrix3, Vector3};

/// Intrinsics, pose and distortion of one camera.
#[derive(Clone, Debug)]
pub struct CameraModel {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Focal length, px.
    pub f_px: f64,
    /// Principal point, px.
    pub c_px: [f64; 2],
    /// Radial distortion k1 (normalised coordinates).
    pub k1: f64,
    /// Rotation from camera to world.
    pub r_wc: Matrix3<f64>,
    /// Camera centre in the world, m.
    pub centre_w: Vector3<f64>,
}

impl CameraModel {
    /// The yard camera: about 6.1 m (20 ft) above the middle of a `yard_m` yard, 62 deg
    /// horizontal field of view, tilted by `tilt_deg` about the yard's x axis and rolled a little
    /// (so the yard images as a trapezoid), barrel distortion `k1`. Image right is world +x and
    /// image up is world +y, so the picture reads like a map.
    pub fn overhead(width: u32, height: u32, yard_m: [f64; 2], tilt_deg: f64, k1: f64) -> Self {
        let f_px = (width as f64 / 2.0) / (31.0f64).to_radians().tan();
        // Looking straight down: camera x = world x, camera y = world -y, camera z = world -z.
        let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let tilt = nalgebra::Rotation3::from_euler_angles(
            tilt_deg.to_radians(),
            0.4 * tilt_deg.to_radians(),
            0.6f64.to_radians(),
        );
        let r_wc = tilt.matrix() * down;
        // Shift the camera back against its tilt so the optical axis still meets the yard centre.
        let h = 6.1;
        let axis = r_wc * Vector3::new(0.0, 0.0, 1.0);
        let mid = Vector3::new(yard_m[0] / 2.0, yard_m[1] / 2.0, 0.0);
        let centre_w = mid - axis * (h / -axis.z);
        Self {
            width,
            height,
            f_px,
            c_px: [width as f64 / 2.0 + 3.0, height as f64 / 2.0 - 2.0],
            k1,
            r_wc,
            centre_w,
        }
    }

    /// Pixel of a world point, or `None` behind the camera.
    pub fn project(&self, p_w: [f64; 3]) -> Option<[f64; 2]> {
        let pc = self.r_wc.transpose() * (Vector3::from(p_w) - self.centre_w);
        if pc.z <= 1e-9 {
            return None;
        }
        let (x, y) = (pc.x / pc.z, pc.y / pc.z);
        let d = 1.0 + self.k1 * (x * x + y * y);
        Some([
            self.c_px[0] + self.f_px * x * d,
            self.c_px[1] + self.f_px * y * d,
        ])
    }

    /// Unit-free ray direction (world frame) through pixel `(u, v)`, distortion removed by
    /// fixed-point iteration (converges for the mild k1 used here).
    pub fn ray_w(&self, u: f64, v: f64) -> Vector3<f64> {
        let (xd, yd) = (
            (u - self.c_px[0]) / self.f_px,
            (v - self.c_px[1]) / self.f_px,
        );
        let (mut x, mut y) = (xd, yd);
        for _ in 0..6 {
            let d = 1.0 + self.k1 * (x * x + y * y);
            x = xd / d;
            y = yd / d;
        }
        self.r_wc * Vector3::new(x, y, 1.0)
    }

    /// Where the ray through pixel `(u, v)` meets the horizontal plane `z = z_m`.
    pub fn unproject_to_plane(&self, u: f64, v: f64, z_m: f64) -> Option<[f64; 2]> {
        let d = self.ray_w(u, v);
        if d.z.abs() < 1e-12 {
            return None;
        }
        let s = (z_m - self.centre_w.z) / d.z;
        if s <= 0.0 {
            return None;
        }
        Some([self.centre_w.x + s * d.x, self.centre_w.y + s * d.y])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_and_unproject_are_inverse() {
        let cam = CameraModel::overhead(640, 480, [6.096, 3.048], 6.0, -0.03);
        for p in [[0.3, 0.2, 0.0], [3.0, 1.5, 0.28], [5.9, 2.9, 0.1]] {
            let px = cam.project(p).unwrap();
            let q = cam.unproject_to_plane(px[0], px[1], p[2]).unwrap();
            assert!(
                (q[0] - p[0]).abs() < 1e-6 && (q[1] - p[1]).abs() < 1e-6,
                "{p:?} -> {q:?}"
            );
        }
    }

    #[test]
    fn yard_fits_in_the_frame_as_a_trapezoid() {
        let cam = CameraModel::overhead(320, 240, [6.096, 3.048], 6.0, -0.03);
        let corners = [[0.0, 0.0], [6.096, 0.0], [6.096, 3.048], [0.0, 3.048]]
            .map(|c| cam.project([c[0], c[1], 0.0]).unwrap());
        for c in corners {
            assert!(
                c[0] > 0.0 && c[0] < 320.0 && c[1] > 0.0 && c[1] < 240.0,
                "{c:?}"
            );
        }
        // Image right is +x and image up is +y.
        assert!(corners[1][0] > corners[0][0] && corners[3][1] < corners[0][1]);
        // Tilt: the near and far edges image with different lengths.
        let near = corners[1][0] - corners[0][0];
        let far = corners[2][0] - corners[3][0];
        assert!((near - far).abs() > 2.0, "near {near} far {far}");
    }
}
