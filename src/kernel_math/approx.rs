//! The transcendental functions of the rollout kernel and the follower, written out so that
//! the scalar twin, the SIMD lanes and the WGSL kernel (`exp_approx`, `ln_approx`,
//! `sin_cos_approx`, `atan2_approx` in `shaders/rollout.wgsl`, its "approx" section) do the same
//! arithmetic: range reduction and a polynomial, with selects instead of branches. The lanes
//! then vectorise them (libm's `logf`, `sincosf` and `atan2f` are calls, one lane at a time),
//! and CPU and GPU differ only by the rounding of their divisions and square roots.

use std::f32::consts::{FRAC_2_PI, SQRT_2};

/// exp(x) by range reduction to 2^i * 2^f, |f| <= 1/2, and a degree-6 Taylor polynomial of
/// 2^f (relative error ~2e-7 near 0, ~1e-6 at |x| = 30 from rounding x log2 e). The kernel's
/// `exp_approx` is the same arithmetic, so the CPU and GPU backends agree to rounding; it is
/// also ~3x cheaper than libm's `expf`. `x` is clamped to [-87, 88], where 2^i is a normal
/// float: below, the result is ~1.6e-38 instead of a denormal or 0; above, f32 overflows anyway.
#[inline]
pub fn exp_approx(x: f32) -> f32 {
    let t = x.clamp(-87.0, 88.0) * std::f32::consts::LOG2_E;
    let i = (t + 0.5).floor(); // not round(): WGSL rounds ties to even
    let f = t - i;
    let p = 1.0
        + f * (std::f32::consts::LN_2
            + f * (0.240_226_5
                + f * (0.055_504_11
                    + f * (0.009_618_129 + f * (0.001_333_355_8 + f * 0.000_154_035_3)))));
    // 2^i from the biased exponent i + 127 (1..=254 here), read off the mantissa of
    // 2^23 + i + 127 instead of a float-to-int conversion: the same bits as
    // `((i as i32 + 127) as u32) << 23`, and it vectorises (the saturating `as` does not).
    let biased = (i + 127.0 + 8_388_608.0)
        .to_bits()
        .wrapping_sub(0x4B00_0000);
    p * f32::from_bits(biased << 23)
}

/// ln 2 in two parts: `e * LN2_HI` is exact for |e| < 2^11 (0x3F317200, 16 significant bits).
pub(crate) const LN2_HI: f32 = 0.693_145_75;
/// ln 2 - LN2_HI.
pub(crate) const LN2_LO: f32 = 1.428_606_8e-6;
/// pi/2 in three parts (Cephes `sinf`): `q * PIO2_1` exact for small q.
pub(crate) const PIO2_1: f32 = 1.570_312_5;
/// The second part of pi/2.
pub(crate) const PIO2_2: f32 = 4.837_513e-4;
/// The third part of pi/2.
pub(crate) const PIO2_3: f32 = 7.549_79e-8;

/// ln(x) for a positive normal `x` (the kernel's loads, clamped to at least 1e-30 by its
/// callers): `x = 2^e m` with `m` in [sqrt(1/2), sqrt(2)) off the float's bits, then
/// `ln m = 2 atanh(s)`, `s = (m - 1) / (m + 1)`, by the odd series to `s^9` (|s| <= 0.1716:
/// truncation below 2e-9 relative), and `e ln 2` in two parts (Cody and Waite, *Software
/// Manual for the Elementary Functions*, 1980), so the error stays ~1 ulp of the result for
/// any `e`. Zero, negative, subnormal, infinite or NaN inputs give meaningless values.
#[inline]
pub fn ln_approx(x: f32) -> f32 {
    let bits = x.to_bits();
    let m = f32::from_bits((bits & 0x007F_FFFF) | 0x3F80_0000); // [1, 2)
    let e = ((bits >> 23) & 0xFF) as i32 - 127;
    let big = m > SQRT_2;
    let m = if big { 0.5 * m } else { m };
    let e = (if big { e + 1 } else { e }) as f32;
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let series = 2.0 * s * (1.0 + z * (1.0 / 3.0 + z * (0.2 + z * (1.0 / 7.0 + z * (1.0 / 9.0)))));
    e * LN2_HI + (e * LN2_LO + series)
}

/// (sin a, cos a) for |a| up to a few turns (the kernel's headings, wrapped to [-pi, pi)):
/// `a = q pi/2 + r` with `q` the nearest integer and `r` by pi/2 in three parts (Cody and
/// Waite; Cephes `sinf`/`cosf`), the Cephes minimax polynomials on |r| <= pi/4 (~1 ulp), and
/// the quadrant of `q` by selects. Off by at most ~2e-7 absolute from libm's.
#[inline]
pub fn sin_cos_approx(a: f32) -> (f32, f32) {
    let q = (a * FRAC_2_PI + 0.5).floor(); // not round(): WGSL rounds ties to even
    let r = ((a - q * PIO2_1) - q * PIO2_2) - q * PIO2_3;
    let z = r * r;
    let sin_r = r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let cos_r =
        1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    // q mod 4 off the mantissa of 2^23 + q + 64 (as `trunc_u32` in the lane code: it
    // vectorises where `as` does not); meaningful for |q| < 64.
    let quadrant = (q + 64.0 + 8_388_608.0).to_bits() & 3;
    let (s, c) = if quadrant & 1 == 1 {
        (cos_r, -sin_r)
    } else {
        (sin_r, cos_r)
    };
    if quadrant & 2 == 2 { (-s, -c) } else { (s, c) }
}

/// atan2(y, x) in (-pi, pi], to ~2e-7 rad: the ratio min/max of |x|, |y| in [0, 1], reduced
/// once more above tan(pi/8) by atan(a) = pi/4 + atan((a - 1)/(a + 1)), and the Cephes `atanf`
/// polynomial (Moshier, *Methods and Programs for Mathematical Functions*, 1989); then the
/// octant and quadrant. Branch-free (selects), so it vectorises across rollouts, and the WGSL
/// twin's `atan2_approx` is the same arithmetic. `atan2(0, 0)` is 0, as in libm.
#[inline(always)]
pub fn atan2_approx(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let hi = ax.max(ay);
    let lo = ax.min(ay);
    let a = if hi > 0.0 { lo / hi } else { 0.0 };
    let reduce = a > 0.414_213_57;
    let t = if reduce { (a - 1.0) / (a + 1.0) } else { a };
    let z = t * t;
    let r = (((0.080_537_445 * z - 0.138_776_86) * z + 0.199_777_1) * z - 0.333_329_5) * z * t + t;
    let r = if reduce { r + FRAC_PI_4 } else { r };
    let r = if ay > ax { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 { -r } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_approx_is_accurate() {
        let mut x = -30.0f32;
        while x < 10.0 {
            let (a, b) = (exp_approx(x), x.exp());
            assert!(
                ((a - b) / b).abs() < 3e-7 + 1e-7 * x.abs(),
                "{x}: {a} vs {b}"
            );
            x += 0.0137;
        }
        // The ends of the range stay normal floats (a too-wide clamp once gave garbage
        // exponents there).
        let tiny = exp_approx(-200.0);
        assert!(tiny > 0.0 && tiny < 2e-38, "{tiny}");
        let big = exp_approx(200.0);
        assert!(big.is_finite() && big > 1e38, "{big}");
        assert!(exp_approx(f32::NAN).is_nan());
    }

    #[test]
    fn ln_approx_is_accurate() {
        // Loads from a milli-newton to a mega-newton, and the clamp's 1e-30.
        let mut x = 1e-3f32;
        while x < 1e6 {
            let (a, b) = (ln_approx(x), x.ln());
            assert!((a - b).abs() <= 2e-7 * b.abs().max(1.0), "{x}: {a} vs {b}");
            x *= 1.0137;
        }
        for x in [
            1e-30f32,
            1.0,
            2.0,
            0.5,
            std::f32::consts::SQRT_2,
            1.0 + f32::EPSILON,
        ] {
            let (a, b) = (ln_approx(x), x.ln());
            assert!((a - b).abs() <= 2e-7 * b.abs().max(1.0), "{x}: {a} vs {b}");
        }
        assert_eq!(ln_approx(1.0), 0.0);
    }

    #[test]
    fn sin_cos_approx_is_accurate() {
        // Beyond the wrapped range on both sides, through every quadrant boundary.
        let mut a = -7.0f32;
        while a < 7.0 {
            let (s, c) = sin_cos_approx(a);
            let (sd, cd) = ((a as f64).sin(), (a as f64).cos());
            assert!((s as f64 - sd).abs() < 2.5e-7, "sin {a}: {s} vs {sd}");
            assert!((c as f64 - cd).abs() < 2.5e-7, "cos {a}: {c} vs {cd}");
            a += 0.001_37;
        }
        for k in -4..=4 {
            let a = k as f32 * std::f32::consts::FRAC_PI_2;
            let (s, c) = sin_cos_approx(a);
            assert!((s as f64 - (a as f64).sin()).abs() < 2.5e-7, "{k}");
            assert!((c as f64 - (a as f64).cos()).abs() < 2.5e-7, "{k}");
        }
    }

    #[test]
    fn atan2_approx_is_accurate_everywhere() {
        let mut worst = 0.0f64;
        for i in -200..=200 {
            for j in -200..=200 {
                let (y, x) = (i as f32 * 0.037, j as f32 * 0.029);
                let e = (atan2_approx(y, x) as f64 - (y as f64).atan2(x as f64)).abs();
                worst = worst.max(e);
            }
        }
        assert!(worst < 4e-7, "max error {worst} rad");
        assert_eq!(atan2_approx(0.0, 0.0), 0.0);
        assert_eq!(atan2_approx(0.0, -1.0), std::f32::consts::PI);
        assert!((atan2_approx(-1e-30, -1.0) + std::f32::consts::PI).abs() < 1e-6);
        assert!((atan2_approx(1.0, 1e-30) - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
    }
}
