//! The single-wheel terramechanics of SWS-1: Bekker rigid-wheel sinkage and compaction
//! resistance, Mohr-Coulomb shear capacity and Janosi-Hanamoto thrust.
//!
//! These are the formulas the rollout kernel (`shaders/rollout.wgsl`) and its CPU twin use,
//! written once here for the CPU and mirrored in WGSL.

use crate::kernel_math::approx::exp_approx;

/// Soil parameters of one class in one soil sample, as the kernels see them.
/// Keep in sync with `struct Soil` in `shaders/rollout.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SoilGpu {
    /// Bekker sinkage exponent n.
    pub n: f32,
    /// Bekker cohesive modulus k_c, N/m^(n+1).
    pub k_c: f32,
    /// Bekker frictional modulus k_phi, N/m^(n+2).
    pub k_phi: f32,
    /// Cohesion c, Pa.
    pub c_pa: f32,
    /// tan(phi) of the internal friction angle.
    pub tan_phi: f32,
    /// Janosi shear deformation modulus K, m.
    pub k_shear_m: f32,
    /// Derived for the batch's wheel by [`SoilGpu::with_wheel`]:
    /// ln(3 / ((3 - n)(k_c + b k_phi) sqrt(D))), so ln z = e (this + ln W).
    pub ln_sink_c: f32,
    /// e = 2 / (2n + 1).
    pub sink_e: f32,
    /// (k_c + b k_phi) / (n + 1), so R_c = this z^(n+1).
    pub rc_c: f32,
    /// 1 / K, 1/m.
    pub inv_k: f32,
    /// b c, N/m (cohesive shear per metre of contact).
    pub bc: f32,
    /// Padding to 48 bytes.
    pub _pad: f32,
}

impl SoilGpu {
    /// Fill in the wheel-dependent constants of the contact formulas for a wheel of
    /// `radius_m` and `width_m` (what [`contact`] computes each time).
    pub fn with_wheel(mut self, radius_m: f32, width_m: f32) -> Self {
        let d = 2.0 * radius_m;
        let k_eq = self.k_c + width_m * self.k_phi;
        self.ln_sink_c = (3.0 / ((3.0 - self.n) * k_eq * d.sqrt())).ln();
        self.sink_e = 2.0 / (2.0 * self.n + 1.0);
        self.rc_c = k_eq / (self.n + 1.0);
        self.inv_k = 1.0 / self.k_shear_m;
        self.bc = width_m * self.c_pa;
        self
    }
}

impl From<&crate::terrain::SoilParams> for SoilGpu {
    fn from(s: &crate::terrain::SoilParams) -> Self {
        Self {
            n: s.n,
            k_c: s.k_c,
            k_phi: s.k_phi,
            c_pa: s.c_pa,
            tan_phi: s.phi_rad.tan(),
            k_shear_m: s.k_shear_m,
            ln_sink_c: 0.0,
            sink_e: 0.0,
            rc_c: 0.0,
            inv_k: 0.0,
            bc: 0.0,
            _pad: 0.0,
        }
    }
}

/// Static contact of a wheel: what depends on load and soil but not on slip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Static sinkage z, m.
    pub sinkage_m: f32,
    /// Contact length L, m.
    pub length_m: f32,
    /// Compaction resistance R_c, N.
    pub resistance_n: f32,
    /// Shear capacity S = A c + W tan(phi), N.
    pub capacity_n: f32,
    /// L / K, the Janosi shape factor.
    pub a: f32,
}

/// Static contact of a rigid wheel of `radius_m` and `width_m` carrying `load_n` on `soil`.
///
/// - Sinkage, Bekker (1956) via Wong, *Theory of Ground Vehicles* 3rd ed., eq. 2.47:
///   `z = [3 W / ((3 - n)(k_c + b k_phi) sqrt(D))]^(2/(2n+1))`, capped at the radius.
/// - Compaction resistance, Wong eq. 2.48: `R_c = (k_c + b k_phi) z^(n+1) / (n+1)`.
/// - Contact length `L = sqrt(D z)` (the chord of the sunk arc for small z), area `A = b L`.
/// - Shear capacity, Mohr-Coulomb: `S = A c + W tan(phi)`.
#[inline]
pub fn contact(soil: &SoilGpu, load_n: f32, radius_m: f32, width_m: f32) -> Contact {
    let d = 2.0 * radius_m;
    let k_eq = soil.k_c + width_m * soil.k_phi;
    let w = load_n.max(0.0);
    let base = 3.0 * w / ((3.0 - soil.n) * k_eq * d.sqrt());
    let z = base.powf(2.0 / (2.0 * soil.n + 1.0)).min(radius_m);
    let l = (d * z).sqrt().max(1e-4);
    let rc = k_eq * z.powf(soil.n + 1.0) / (soil.n + 1.0);
    let s = width_m * l * soil.c_pa + w * soil.tan_phi;
    Contact {
        sinkage_m: z,
        length_m: l,
        resistance_n: rc,
        capacity_n: s,
        a: l / soil.k_shear_m,
    }
}

/// Below this `a x` the Janosi terms use their Taylor series: the closed forms cancel
/// catastrophically in f32 there (truncation error of the series at the switch ~1e-8).
pub(crate) const SERIES_BELOW: f32 = 0.1;

/// [`janosi`] and [`janosi_d`] together, sharing one exponential.
#[inline]
pub fn janosi_both(x: f32, a: f32) -> (f32, f32) {
    let ax = a * x;
    if ax < SERIES_BELOW {
        return (janosi(x, a), janosi_d(x, a));
    }
    let e = exp_approx(-ax);
    let inv = 1.0 / ax;
    (1.0 - (1.0 - e) * inv, a * (1.0 - e - ax * e) * inv * inv)
}

/// Janosi-Hanamoto (1961) share of the shear capacity mobilised at slip `x` (0..1):
/// `J(x) = 1 - (K / (x L)) (1 - exp(-x L / K))` with `a = L / K`; a series near 0.
#[inline]
pub fn janosi(x: f32, a: f32) -> f32 {
    let ax = a * x;
    if ax < SERIES_BELOW {
        return ax * (0.5 - ax * (1.0 / 6.0 - ax * (1.0 / 24.0 - ax / 120.0)));
    }
    1.0 - (1.0 - exp_approx(-ax)) / ax
}

/// dJ/dx of [`janosi`].
#[inline]
pub fn janosi_d(x: f32, a: f32) -> f32 {
    let ax = a * x;
    if ax < SERIES_BELOW {
        return a * (0.5 - ax * (1.0 / 3.0 - ax * (1.0 / 8.0 - ax / 30.0)));
    }
    let e = exp_approx(-ax);
    a * (1.0 - e - ax * e) / (ax * ax)
}

/// Speed below which [`slip`] stops dividing by the speeds, m/s.
const SLIP_EPS_MPS: f32 = 1e-3;

/// Longitudinal slip of a wheel of rim speed `u` over ground speed `vg` (m/s), unified form
/// of the driving `(r w - v) / (r w)` and skidding `(r w - v) / v` definitions (Wong 2.3):
/// `s = (u - vg) / max(|u|, |vg|, eps)` clamped to [-1, 1], with ds/dvg.
#[inline]
pub fn slip(u: f32, vg: f32) -> (f32, f32) {
    let (au, av) = (u.abs(), vg.abs());
    // One reciprocal: the denominator is max(|u|, |vg|, eps) in every regime.
    let inv = 1.0 / au.max(av).max(SLIP_EPS_MPS);
    let s = (u - vg) * inv;
    // Skidding: d/dvg of (u - vg) / |vg| is -u sign(vg) / vg^2 (the sign as a select, not
    // `signum`: same bits, and the lane code keeps it a vector select).
    let skid = -u * inv * inv;
    let skid = if vg.is_sign_negative() { -skid } else { skid };
    let ds = if au >= av || av < SLIP_EPS_MPS {
        -inv
    } else {
        skid
    };
    // Saturated beyond +-1, where the slip no longer depends on vg.
    let saturated = s.abs() > 1.0;
    (s.clamp(-1.0, 1.0), if saturated { 0.0 } else { ds })
}

/// Thrust `H = sign(s) S J(|s|)` (N) of a wheel at slip `s`, and dH/ds.
#[inline]
pub fn thrust(s: f32, capacity_n: f32, a: f32) -> (f32, f32) {
    let x = s.abs();
    let h = capacity_n * janosi(x, a);
    (if s < 0.0 { -h } else { h }, capacity_n * janosi_d(x, a))
}

/// One wheel at one load and slip: its [`Contact`] and the Janosi thrust ([`thrust`]), net of
/// the compaction resistance, with the torque and the slope it could climb. What `hfta wheel`
/// prints and the Python module's `hfta.wheel` returns, from one computation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatingPoint {
    /// The contact patch and its resistances.
    pub contact: Contact,
    /// Thrust H at this slip, N (negative when skidding).
    pub thrust_n: f32,
    /// H less the compaction resistance against the direction of travel, N.
    pub net_thrust_n: f32,
    /// Wheel torque r H, N m.
    pub torque_nm: f32,
    /// The slope whose downhill weight the net thrust balances, deg: atan(net / load).
    pub climb_limit_deg: f32,
}

/// The [`OperatingPoint`] of a wheel of radius `radius_m` and width `width_m` under `load_n`
/// at slip ratio `slip` (in \[-1, 1\]; negative skids) on `soil`.
pub fn operating_point(
    soil: &SoilGpu,
    load_n: f32,
    slip: f32,
    radius_m: f32,
    width_m: f32,
) -> OperatingPoint {
    let c = contact(soil, load_n, radius_m, width_m);
    let (h, _) = thrust(slip, c.capacity_n, c.a);
    let net = h - c.resistance_n * slip.signum();
    OperatingPoint {
        contact: c,
        thrust_n: h,
        net_thrust_n: net,
        torque_nm: radius_m * h,
        climb_limit_deg: (net / load_n.max(1e-6)).atan().to_degrees(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dry_sand() -> SoilGpu {
        SoilGpu {
            n: 1.1,
            k_c: 990.0,
            k_phi: 1_528_430.0,
            c_pa: 1040.0,
            tan_phi: 28f32.to_radians().tan(),
            k_shear_m: 0.025,
            ..bytemuck::Zeroable::zeroed()
        }
    }

    #[test]
    fn design_note_numbers_on_dry_sand() {
        // docs/model.md: 0.2 m x 0.08 m wheel, 114 N, Wong's dry sand: z ~ 2.8 cm, R_c ~ 32 N.
        let c = contact(&dry_sand(), 114.0, 0.1, 0.08);
        assert!((c.sinkage_m - 0.028).abs() < 0.003, "{c:?}");
        assert!((c.resistance_n - 32.0).abs() < 4.0, "{c:?}");
        let (h, _) = thrust(0.2, c.capacity_n, c.a);
        assert!(
            h < c.resistance_n,
            "thrust at 20% slip does not cover R_c: {h}"
        );
        assert!((h - 17.0).abs() < 4.0, "{h}");
    }

    #[test]
    fn janosi_is_monotone_and_its_derivative_matches() {
        for &a in &[0.5f32, 3.0, 20.0] {
            let mut prev = 0.0;
            for k in 1..100 {
                let x = k as f32 / 100.0;
                let j = janosi(x, a);
                assert!(j > prev && j < 1.0);
                prev = j;
                let h = 1e-3;
                let num = (janosi(x + h, a) - janosi(x - h, a)) / (2.0 * h);
                assert!(
                    (num - janosi_d(x, a)).abs() < 2e-3 * a.max(1.0),
                    "a {a} x {x}"
                );
            }
        }
    }

    #[test]
    fn janosi_both_is_janosi_and_its_derivative() {
        let (j, dj) = janosi_both(0.3, 12.0);
        assert!((j - janosi(0.3, 12.0)).abs() < 1e-6 && (dj - janosi_d(0.3, 12.0)).abs() < 1e-5);
    }

    #[test]
    fn slip_definitions() {
        assert!((slip(1.0, 0.8).0 - 0.2).abs() < 1e-6);
        assert!((slip(0.8, 1.0).0 - (-0.2)).abs() < 1e-6);
        assert_eq!(slip(1.0, 0.0).0, 1.0);
        assert_eq!(slip(0.0, 1.0).0, -1.0);
        assert_eq!(slip(0.0, 0.0).0, 0.0);
    }
}
