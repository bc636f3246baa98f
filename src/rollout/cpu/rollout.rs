//! CPU twin of `shaders/rollout.wgsl`: the SWS-1 rollout step, one function per WGSL
//! function, same names, same order of operations, so the two read side by side. The WGSL
//! `step` is cut here into [`command`] ([`attitude`], [`steer`]), [`wheel_commands`],
//! [`physics`] and [`account`], so the lane engine (`super::lanes`) can run each part either per
//! rollout or across rollouts.
#![allow(
    clippy::too_many_arguments,
    clippy::needless_range_loop,
    clippy::manual_is_multiple_of,
    reason = "mirrors the WGSL"
)]

use crate::rollout::types::{Job, OBSTACLE_CELL, SimParams, State, status};
use crate::rollout::wheel::{SoilGpu, exp_approx, janosi, janosi_both, slip};

/// What [`cell_at`] means by "off the map" in the kernel (`OFF_MAP_CELL` in the WGSL).
pub(crate) const OFF_MAP_CELL: u32 = 0xFFFF_FFFE;
/// Newton (with bisection safeguard) iterations of each implicit solve.
pub const NEWTON_ITERS: usize = 3;
/// A Newton step below these ends the solve early (same rule in the WGSL twin): body speed,
/// lateral slip ratio, yaw rate.
pub(crate) const SPEED_TOL_MPS: f32 = 1e-6;
pub(crate) const BETA_TOL: f32 = 1e-6;
pub(crate) const YAW_TOL_RPS: f32 = 1e-6;
/// Lateral demand below which there is no drift to solve for, N.
pub(crate) const LATERAL_MIN_N: f32 = 1e-3;
/// Segments searched for the nearest one (the last achieved waypoint).
const NEAR_WINDOW: u32 = 4;
/// Time constant of the acceleration seen by load transfer, s.
pub(crate) const ACCEL_TAU_S: f32 = 0.2;
/// Velocity scale of the smooth sign of compaction resistance, m/s.
pub(crate) const V_EPS: f32 = 0.01;

/// Read-only inputs of a batch, in the kernel's binding order.
pub struct Inputs<'a> {
    /// Batch constants (binding 0).
    pub params: &'a SimParams,
    /// Heights, row-major (binding 1).
    pub heights: &'a [f32],
    /// Soil class per cell or [`OBSTACLE_CELL`] (binding 2).
    pub cells: &'a [u32],
    /// Soil table, `sample * n_classes + class` (binding 3).
    pub soils: &'a [SoilGpu],
    /// Path points of all jobs (binding 4).
    pub points: &'a [[f32; 2]],
    /// Jobs (binding 5).
    pub jobs: &'a [Job],
}

/// Height at world point (bilinear between cell centres, clamped).
#[inline]
pub fn height_at(p: &SimParams, heights: &[f32], x: f32, y: f32) -> f32 {
    let fx = ((x - p.origin_x) * p.inv_cell - 0.5).clamp(0.0, (p.nx - 1) as f32);
    let fy = ((y - p.origin_y) * p.inv_cell - 0.5).clamp(0.0, (p.ny - 1) as f32);
    let i0 = (fx as u32).min(p.nx - 2);
    let j0 = (fy as u32).min(p.ny - 2);
    let tx = fx - i0 as f32;
    let ty = fy - j0 as f32;
    let k = (j0 * p.nx + i0) as usize;
    let a = heights[k];
    let b = heights[k + 1];
    let c = heights[k + p.nx as usize];
    let d = heights[k + p.nx as usize + 1];
    let ab = a + (b - a) * tx;
    let cd = c + (d - c) * tx;
    ab + (cd - ab) * ty
}

/// Soil class of the cell under a world point, `None` off the map.
#[inline]
pub fn cell_at(p: &SimParams, cells: &[u32], x: f32, y: f32) -> Option<u32> {
    let fx = (x - p.origin_x) * p.inv_cell;
    let fy = (y - p.origin_y) * p.inv_cell;
    if !(fx >= 0.0 && fy >= 0.0 && fx < p.nx as f32 && fy < p.ny as f32) {
        return None;
    }
    Some(cells[(fy as u32 * p.nx + fx as u32) as usize])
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

/// Wrap an angle to (-pi, pi].
#[inline(always)]
pub fn wrap_angle(a: f32) -> f32 {
    let two_pi = std::f32::consts::TAU;
    a - two_pi * ((a + std::f32::consts::PI) / two_pi).floor()
}

/// Distance from `q` to segment `a`-`b` and the projection parameter `t` (unclamped).
#[inline(always)]
pub fn seg_dist(q: [f32; 2], a: [f32; 2], b: [f32; 2]) -> (f32, f32) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = (dx * dx + dy * dy).max(1e-12);
    let t = ((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2;
    let tc = t.clamp(0.0, 1.0);
    let (px, py) = (a[0] + dx * tc - q[0], a[1] + dy * tc - q[1]);
    ((px * px + py * py).sqrt(), t)
}

/// The follower's view of the path: carrot point, path error, updated waypoint.
#[derive(Clone, Copy, Debug)]
pub struct Follow {
    /// Carrot point (eq. 5), world m.
    pub carrot: [f32; 2],
    /// Perpendicular distance to the path near the last achieved waypoint (eq. 1), m.
    pub path_err_m: f32,
    /// Progress along the path, m.
    pub progress_m: f32,
    /// Projection parameter on the last segment (arrival past the end).
    pub t_last: f32,
}

/// Carrot-following on the true pose (thesis eq. 5, 6): advance the last achieved waypoint,
/// measure the path error against the segments beside it, and find the first forward
/// intersection of the carrot circle with the path.
#[inline]
pub fn follow(p: &SimParams, pts: &[[f32; 2]], job: &Job, s: &mut State, radius: f32) -> Follow {
    let q = [s.x, s.y];
    let nseg = job.path_len - 1;
    let base = job.path_start as usize;
    let pt = |k: u32| pts[base + k as usize];
    // Last achieved waypoint: the nearest of the next few segments, never backwards (a
    // rover covers far less than a segment per step).
    let last = (s.wp + p.search_window).min(nseg - 1);
    let near = (s.wp + NEAR_WINDOW).min(nseg - 1);
    let mut best = f32::INFINITY;
    let mut best_k = s.wp;
    // The searched segments' distances, reused below (the WGSL recomputes them; same values).
    let first = s.wp;
    let mut seen = [(0.0f32, 0.0f32); NEAR_WINDOW as usize + 1];
    for k in first..=near {
        let r = seg_dist(q, pt(k), pt(k + 1));
        seen[(k - first) as usize] = r;
        if r.0 < best - 1e-4 {
            best = r.0;
            best_k = k;
        }
    }
    s.wp = best_k;
    // Path error (eq. 1) against the segments around the achieved waypoint.
    let k0 = if s.wp > 0 { s.wp - 1 } else { 0 };
    let k1 = (s.wp + 1).min(nseg - 1);
    let mut err = f32::INFINITY;
    for k in k0..=k1 {
        let d = if k >= first && k <= near {
            seen[(k - first) as usize].0
        } else {
            seg_dist(q, pt(k), pt(k + 1)).0
        };
        err = err.min(d);
    }
    let t_wp = seen[(s.wp - first) as usize].1;
    let progress = (s.wp as f32 + t_wp.clamp(0.0, 1.0)) * job.ds_m;
    let t_last = if nseg - 1 <= near {
        seen[(nseg - 1 - first) as usize].1
    } else {
        seg_dist(q, pt(nseg - 1), pt(nseg)).1
    };
    // Carrot: first segment ahead whose far end leaves the circle.
    let goal = pt(nseg);
    let mut carrot = pt((s.wp + 1).min(nseg));
    let mut found = false;
    let r2 = radius * radius;
    let mut k = s.wp;
    while k <= last && !found {
        let a = pt(k);
        let b = pt(k + 1);
        let (fx, fy) = (a[0] - q[0], a[1] - q[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let aa = dx * dx + dy * dy;
        let bb = 2.0 * (fx * dx + fy * dy);
        let cc = fx * fx + fy * fy - r2;
        let disc = bb * bb - 4.0 * aa * cc;
        if disc >= 0.0 && aa > 1e-12 {
            let t = (-bb + disc.sqrt()) / (2.0 * aa);
            if (0.0..=1.0).contains(&t) {
                carrot = [a[0] + dx * t, a[1] + dy * t];
                found = true;
            }
        }
        k += 1;
    }
    let (gx, gy) = (goal[0] - q[0], goal[1] - q[1]);
    if !found && s.wp + p.search_window >= nseg && gx * gx + gy * gy <= r2 {
        carrot = goal;
    }
    Follow {
        carrot,
        path_err_m: err,
        progress_m: progress,
        t_last,
    }
}

/// Sum over wheels of lateral shear at lateral slip `beta`, and its derivative.
fn lateral_sum(n: usize, cap: &[f32; 8], a: &[f32; 8], beta: f32) -> (f32, f32) {
    let mut f = 0.0;
    let mut df = 0.0;
    for i in 0..n {
        let (j, dj) = janosi_both(beta, a[i]);
        f += cap[i] * j;
        df += cap[i] * dj;
    }
    (f, df)
}

/// Longitudinal residual G(v) = m (v - v_n)/dt - F(v) and G'(v), for body speed `v` with yaw
/// rate `omega`. Writes the per-wheel thrust and slip.
fn long_residual(
    p: &SimParams,
    n: usize,
    v: f32,
    omega: f32,
    v_n: f32,
    u: &[f32; 8],
    ex: &[f32; 8],
    ey: &[f32; 8],
    capx: &[f32; 8],
    a: &[f32; 8],
    rc: &[f32; 8],
    grav_x: f32,
    h: &mut [f32; 8],
    sl: &mut [f32; 8],
) -> (f32, f32) {
    let mut f = -grav_x;
    let mut df = 0.0;
    let rn = 1.0 / (v * v + V_EPS * V_EPS).sqrt();
    let sat = v * rn;
    let dsat = V_EPS * V_EPS * rn * rn * rn;
    for i in 0..n {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let vg = (v - omega * yb) * ex[i] + omega * xb * ey[i];
        let (s, ds) = slip(u[i], vg);
        let x = s.abs();
        let (j, dj) = janosi_both(x, a[i]);
        let hi = if s < 0.0 { -capx[i] * j } else { capx[i] * j };
        let dh = capx[i] * dj * ds * ex[i];
        h[i] = hi;
        sl[i] = s;
        f += ex[i] * (hi - rc[i] * sat);
        df += ex[i] * (dh - rc[i] * dsat);
    }
    let g = p.mass_kg * (v - v_n) / p.dt - f;
    let dg = p.mass_kg / p.dt - df;
    (g, dg)
}

/// Yaw residual of skid steering: I (w - w_n)/dt - (drive moment + lateral resistance moment).
fn yaw_residual(
    p: &SimParams,
    n: usize,
    v: f32,
    omega: f32,
    omega_n: f32,
    u: &[f32; 8],
    capx: &[f32; 8],
    cap: &[f32; 8],
    a: &[f32; 8],
) -> (f32, f32) {
    let mut m = 0.0;
    let mut dm = 0.0;
    for i in 0..n {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let vg = v - omega * yb;
        let (s, ds) = slip(u[i], vg);
        let x = s.abs();
        let (j, dj) = janosi_both(x, a[i]);
        let hi = if s < 0.0 { -capx[i] * j } else { capx[i] * j };
        let dh = capx[i] * dj * ds * (-yb);
        m += -yb * hi;
        dm += -yb * dh;
        // Lateral scrub of the wheel turning about the centre (Wong, skid-steering, ch. 7).
        let vlat = omega * xb;
        let den = vg.abs().max(vlat.abs()).max(1e-3);
        let beta = vlat.abs() / den;
        let (jl, djl) = janosi_both(beta, a[i]);
        let sgn = if omega < 0.0 { -1.0 } else { 1.0 };
        m -= xb.abs() * cap[i] * jl * sgn;
        if vlat.abs() < den {
            dm -= xb.abs() * xb.abs() * cap[i] * djl / den;
        }
    }
    let g = p.yaw_inertia * (omega - omega_n) / p.dt - m;
    let dg = p.yaw_inertia / p.dt - dm;
    (g, dg)
}

/// One safeguarded Newton update inside the bracket [lo, hi].
pub(crate) fn newton_update(x: f32, g: f32, dg: f32, lo: &mut f32, hi: &mut f32) -> f32 {
    if g > 0.0 {
        *hi = x;
    } else {
        *lo = x;
    }
    let xn = x - g / dg;
    // Inclusive: a converged iterate sits on the bracket end it just moved.
    if xn >= *lo && xn <= *hi {
        xn
    } else {
        0.5 * (*lo + *hi)
    }
}

/// Optional per-step record for the chosen path's plots (CPU only).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct TracePoint {
    /// Time, s.
    pub t: f32,
    /// World x, m.
    pub x: f32,
    /// World y, m.
    pub y: f32,
    /// Total wheel power, W.
    pub power_w: f32,
    /// Mean |slip|.
    pub slip: f32,
    /// Body speed, m/s.
    pub v: f32,
}

/// The ground under the rover: each wheel's soil class and the attitude of the plane through
/// the wheel contacts.
#[derive(Clone, Copy, Debug)]
pub struct Attitude {
    /// Soil class per wheel.
    pub cls: [u32; 8],
    /// cos(pitch).
    pub cp: f32,
    /// sin(pitch), positive nose up.
    pub sp: f32,
    /// cos(roll).
    pub cr: f32,
    /// sin(roll), positive left side up.
    pub sr: f32,
    /// cos(yaw), for the pose update.
    pub cy: f32,
    /// sin(yaw).
    pub sy: f32,
}

/// Step 1: wheel positions, heights and soils (the WGSL `attitude`). Sets `s.status` and returns
/// `None` when the body centre or a wheel is off the map or on an obstacle.
#[inline]
pub fn attitude(inp: &Inputs, s: &mut State) -> Option<Attitude> {
    let p = inp.params;
    let n = p.n_wheels as usize;
    let cy = s.yaw.cos();
    let sy = s.yaw.sin();
    // The body centre must be clear too (a boulder between the wheels stops the rover as
    // surely as one under a wheel).
    let c0 = cell_at(p, inp.cells, s.x, s.y).unwrap_or(OFF_MAP_CELL);
    if c0 == OFF_MAP_CELL {
        s.status = status::OFF_MAP;
        return None;
    }
    if c0 == OBSTACLE_CELL {
        s.status = status::OBSTACLE;
        return None;
    }
    let mut z = [0.0f32; 8];
    let mut cls = [0u32; 8];
    // No return from inside the loop (the WGSL twin must not: lavapipe mis-runs divergent
    // returns from loops); the stop is recorded and acted on after it.
    let mut stop = status::RUNNING;
    for i in 0..n {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let wx = s.x + cy * xb - sy * yb;
        let wy = s.y + sy * xb + cy * yb;
        let c = cell_at(p, inp.cells, wx, wy).unwrap_or(OFF_MAP_CELL);
        if c == OFF_MAP_CELL && stop == status::RUNNING {
            stop = status::OFF_MAP;
        }
        if c == OBSTACLE_CELL && stop == status::RUNNING {
            stop = status::OBSTACLE;
        }
        cls[i] = c.min(p.n_classes - 1);
        z[i] = height_at(p, inp.heights, wx, wy);
    }
    if stop != status::RUNNING {
        s.status = stop;
        return None;
    }
    let mut slope_x = 0.0;
    let mut slope_y = 0.0;
    for i in 0..n {
        slope_x += p.wheels[i][2] * z[i];
        slope_y += p.wheels[i][3] * z[i];
    }
    // cos/sin of pitch and roll straight from the slopes (no trigonometry).
    let cp = 1.0 / (1.0 + slope_x * slope_x).sqrt();
    let cr = 1.0 / (1.0 + slope_y * slope_y).sqrt();
    Some(Attitude {
        cls,
        cp,
        sp: slope_x * cp,
        cr,
        sr: slope_y * cr,
        cy,
        sy,
    })
}

/// What one physics step produced, for the costs.
#[derive(Clone, Copy, Debug)]
pub struct Physics {
    /// Total wheel power sum |u_i H_i|, W.
    pub power_w: f32,
    /// Mean |slip| over the wheels.
    pub slip_abs: f32,
    /// Mean rim speed along the body axis, m/s.
    pub u_mean: f32,
}

/// Steps 3-6: motors, loads, wheel-soil contact, lateral drift, the implicit force (and skid-steer
/// yaw) balances, and the pose update (the WGSL `physics`). `ucmd`, `ex`, `ey`: rim-speed
/// command and rolling direction per wheel; `omega_cmd`: yaw-rate command (all-wheel steer).
/// Sets `s.status` and returns `None` on tip-over or slide.
pub fn physics(
    inp: &Inputs,
    soil_sample: u32,
    s: &mut State,
    att: &Attitude,
    ucmd: &[f32; 8],
    ex: &[f32; 8],
    ey: &[f32; 8],
    omega_cmd: f32,
) -> Option<Physics> {
    let p = inp.params;
    let n = p.n_wheels as usize;
    let (cp, sp, cr, sr) = (att.cp, att.sp, att.cr, att.sr);
    let lag = (p.dt / p.motor_tau_s).min(1.0);
    for i in 0..n {
        s.u[i] += (ucmd[i].clamp(-p.max_speed_mps, p.max_speed_mps) - s.u[i]) * lag;
    }
    // 3. Normal loads with load transfer (pitch, roll, acceleration, centripetal).
    let m = p.mass_kg;
    let g = p.gravity;
    let w0 = m * g * cp * cr / n as f32;
    let ax_eff = g * sp + s.accel;
    let ay_eff = g * sr + s.v * s.omega;
    let mut w = [0.0f32; 8];
    let mut left = 0.0;
    let mut right = 0.0;
    let mut front = 0.0;
    let mut rear = 0.0;
    for i in 0..n {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        w[i] = w0
            - m * p.cg_height_m * ax_eff * xb / p.sum_x2
            - m * p.cg_height_m * ay_eff * yb / p.sum_y2;
        if yb > 0.0 {
            left += w[i]
        } else {
            right += w[i]
        }
        if xb > 0.0 {
            front += w[i]
        } else if xb < 0.0 {
            rear += w[i]
        }
    }
    if left <= 0.0 || right <= 0.0 || front <= 0.0 || rear <= 0.0 {
        s.status = status::TIP_OVER;
        return None;
    }
    // 4. Static contact per wheel (Bekker sinkage, compaction resistance, shear capacity).
    let mut rc = [0.0f32; 8];
    let mut cap = [0.0f32; 8];
    let mut a = [1.0f32; 8];
    let d = 2.0 * p.wheel_radius_m;
    let ln_r = p.wheel_radius_m.ln();
    for i in 0..n {
        let soil = inp.soils[(soil_sample * p.n_classes + att.cls[i]) as usize];
        let wi = w[i].max(0.0);
        // Bekker sinkage z = (c W)^e capped at r, and z^(n+1), through one logarithm (the
        // soil's wheel constants come from SoilGpu::with_wheel).
        let ln_z = (soil.sink_e * (soil.ln_sink_c + wi.max(1e-30).ln())).min(ln_r);
        let zs = exp_approx(ln_z);
        let l = (d * zs).sqrt().max(1e-4);
        rc[i] = soil.rc_c * exp_approx((soil.n + 1.0) * ln_z);
        cap[i] = soil.bc * l + wi * soil.tan_phi;
        a[i] = l * soil.inv_k;
    }
    // 6. Lateral drift: quasi-static Janosi balance of gravity and centripetal demand.
    let f_req = m * (g * sr + s.v * s.omega);
    let mut beta = 0.0;
    if f_req.abs() > LATERAL_MIN_N {
        // J(1) >= 1 - 1/a: the exact capacity is only needed when demand passes that bound.
        let mut f_lb = 0.0;
        for i in 0..n {
            f_lb += cap[i] * (1.0 - 1.0 / a[i]).max(0.0);
        }
        if f_req.abs() > f_lb {
            let (f_cap, _) = lateral_sum(n, &cap, &a, 1.0);
            if f_req.abs() > f_cap {
                s.status = status::SLIDE;
                return None;
            }
        }
        beta = s.beta.clamp(0.0, 1.0);
        let mut blo = 0.0;
        let mut bhi = 1.0;
        for _ in 0..NEWTON_ITERS {
            let (f, df) = lateral_sum(n, &cap, &a, beta);
            let df = df.max(1e-6);
            if ((f - f_req.abs()) / df).abs() < BETA_TOL {
                break;
            }
            beta = newton_update(beta, f - f_req.abs(), df, &mut blo, &mut bhi);
        }
    }
    s.beta = beta;
    let mut capx = [0.0f32; 8];
    for i in 0..n {
        let fy = cap[i] * janosi(beta, a[i]);
        capx[i] = (cap[i] * cap[i] - fy * fy).max(0.0).sqrt();
    }
    let sgn_req = if f_req < 0.0 { -1.0 } else { 1.0 };
    // 5. Longitudinal force balance, implicit in v (safeguarded Newton).
    let mut omega = s.omega;
    if p.steer_mode == 1 {
        omega = omega_cmd;
    }
    let grav_x = m * g * sp;
    let mut amax = grav_x.abs();
    for i in 0..n {
        amax += cap[i] + rc[i];
    }
    let v_n = s.v;
    let mut lo = v_n - amax / m * p.dt - 1e-4;
    let mut hi = v_n + amax / m * p.dt + 1e-4;
    let mut v = v_n;
    let mut h = [0.0f32; 8];
    let mut sl = [0.0f32; 8];
    // Ends with `h`, `sl` evaluated at the final `v`: either Newton converged there or this is
    // the evaluation after the last update.
    for it in 0..=NEWTON_ITERS {
        let (gv, dgv) = long_residual(
            p, n, v, omega, v_n, &s.u, ex, ey, &capx, &a, &rc, grav_x, &mut h, &mut sl,
        );
        if it == NEWTON_ITERS || (gv / dgv).abs() < SPEED_TOL_MPS {
            break;
        }
        v = newton_update(v, gv, dgv, &mut lo, &mut hi);
    }
    // Skid steering: yaw balance, implicit in omega.
    if p.steer_mode == 0 {
        let mut mmax = 0.0;
        for i in 0..n {
            mmax += (p.wheels[i][0].abs() + p.wheels[i][1].abs()) * cap[i];
        }
        let mut wlo = s.omega - mmax / p.yaw_inertia * p.dt - 1e-4;
        let mut whi = s.omega + mmax / p.yaw_inertia * p.dt + 1e-4;
        for _ in 0..NEWTON_ITERS {
            let (gw, dgw) = yaw_residual(p, n, v, omega, s.omega, &s.u, &capx, &cap, &a);
            if (gw / dgw).abs() < YAW_TOL_RPS {
                break;
            }
            omega = newton_update(omega, gw, dgw, &mut wlo, &mut whi);
        }
        // The thrusts at the new yaw rate.
        long_residual(
            p, n, v, omega, v_n, &s.u, ex, ey, &capx, &a, &rc, grav_x, &mut h, &mut sl,
        );
    }
    Some(integrate(
        p,
        s,
        att,
        Solved {
            v,
            omega,
            beta,
            sgn_req,
            v_n,
        },
        &h,
        &sl,
        ex,
    ))
}

/// The balances' solution for one step.
pub(crate) struct Solved {
    /// Body speed, m/s.
    pub v: f32,
    /// Yaw rate, rad/s.
    pub omega: f32,
    /// Lateral slip ratio.
    pub beta: f32,
    /// Sign of the lateral demand.
    pub sgn_req: f32,
    /// Body speed of the previous step, m/s.
    pub v_n: f32,
}

/// The end of [`physics`]: integrate the pose (speed along the slope projected to the ground
/// plane), low-pass the acceleration, and sum power and slip over the wheels (thrust `h`, slip
/// `sl`, rolling direction `ex` per wheel).
#[inline(always)]
pub(crate) fn integrate(
    p: &SimParams,
    s: &mut State,
    att: &Attitude,
    r: Solved,
    h: &[f32; 8],
    sl: &[f32; 8],
    ex: &[f32; 8],
) -> Physics {
    let n = p.n_wheels as usize;
    let g = p.gravity;
    let Solved {
        v,
        omega,
        beta,
        sgn_req,
        v_n,
    } = r;
    let (cy, sy) = (att.cy, att.sy);
    let v_y = -sgn_req * beta * v.abs();
    let vh = v * att.cp;
    s.x += (cy * vh - sy * v_y) * p.dt;
    s.y += (sy * vh + cy * v_y) * p.dt;
    s.yaw = wrap_angle(s.yaw + omega * p.dt);
    // Load transfer sees the acceleration through a 0.2 s low-pass (the body's suspension);
    // the raw step-to-step value is too noisy near standstill.
    let accel_raw = ((v - v_n) / p.dt).clamp(-0.5 * g, 0.5 * g);
    s.accel += (accel_raw - s.accel) * (p.dt / ACCEL_TAU_S).min(1.0);
    s.v = v;
    s.v_y = v_y;
    s.omega = omega;
    let mut power = 0.0;
    let mut slip_abs = 0.0;
    let mut u_mean = 0.0;
    for i in 0..n {
        power += (s.u[i] * h[i]).abs();
        slip_abs += sl[i].abs();
        u_mean += s.u[i] * ex[i];
    }
    Physics {
        power_w: power,
        slip_abs: slip_abs / n as f32,
        u_mean: u_mean / n as f32,
    }
}

/// What the follower asks of the rover in one step: the ground under it, the follower's view
/// of the path and the body commands (the WGSL `step` before the wheel commands).
#[derive(Clone, Copy, Debug)]
pub struct Command {
    /// Wheel soils and body attitude.
    pub att: Attitude,
    /// Carrot, path error and progress.
    pub fol: Follow,
    /// Distance to the goal, m.
    pub dgoal: f32,
    /// Body speed command, m/s.
    pub v_cmd: f32,
    /// Yaw-rate command, rad/s.
    pub omega_cmd: f32,
}

/// Steps 1-2 of a step: [`attitude`], then [`steer`]. `None` when the rover stopped on the
/// map's edge or an obstacle (`s.status`).
#[inline]
pub fn command(inp: &Inputs, job: &Job, s: &mut State) -> Option<Command> {
    let att = attitude(inp, s)?;
    Some(steer(inp, job, s, att))
}

/// Step 2: the follower (eq. 5 / eq. 6) on the true pose and the body commands it gives.
#[inline]
pub fn steer(inp: &Inputs, job: &Job, s: &mut State, att: Attitude) -> Command {
    let p = inp.params;
    let fol = follow_carrot(inp, job, s);
    let goal = goal_of(inp, job);
    let (v_cmd, omega_cmd, dgoal) = body_command(p, [s.x, s.y, s.yaw], fol.carrot, goal);
    Command {
        att,
        fol,
        dgoal,
        v_cmd,
        omega_cmd,
    }
}

/// [`follow`] with the fixed or adaptive (eq. 6, r = alpha |v|, clamped) carrot radius.
#[inline]
pub fn follow_carrot(inp: &Inputs, job: &Job, s: &mut State) -> Follow {
    let p = inp.params;
    let mut radius = p.carrot_radius_m;
    if p.adaptive_alpha_s > 0.0 {
        radius = (p.adaptive_alpha_s * s.v.abs()).clamp(p.carrot_min_m, p.carrot_max_m);
    }
    follow(p, inp.points, job, s, radius)
}

/// The last point of a job's path.
#[inline(always)]
pub fn goal_of(inp: &Inputs, job: &Job) -> [f32; 2] {
    inp.points[(job.path_start + job.path_len - 1) as usize]
}

/// Body commands toward the `carrot` from `pose` (x, y, yaw): yaw rate proportional to the
/// heading error, speed slowed by the heading error and near the `goal`. Returns (v_cmd,
/// omega_cmd, distance to the goal).
#[inline(always)]
pub fn body_command(
    p: &SimParams,
    pose: [f32; 3],
    carrot: [f32; 2],
    goal: [f32; 2],
) -> (f32, f32, f32) {
    let herr = wrap_angle(atan2_approx(carrot[1] - pose[1], carrot[0] - pose[0]) - pose[2]);
    let omega_cmd = (p.heading_gain * herr).clamp(-p.max_yaw_rate, p.max_yaw_rate);
    let (gx, gy) = (goal[0] - pose[0], goal[1] - pose[1]);
    let dgoal = (gx * gx + gy * gy).sqrt();
    let v_cmd = p.cruise_speed_mps
        * (1.0 - herr.abs() / p.slow_angle_rad).clamp(0.0, 1.0)
        * (dgoal / (3.0 * p.goal_tol_m)).clamp(0.3, 1.0);
    (v_cmd, omega_cmd, dgoal)
}

/// Wheel rim-speed commands and rolling directions (body x, y) for body commands `v_cmd`,
/// `omega_cmd`: skid-steer sides, or each wheel steered along its own velocity.
#[inline]
pub fn wheel_commands(p: &SimParams, v_cmd: f32, omega_cmd: f32) -> ([f32; 8], [f32; 8], [f32; 8]) {
    let mut ucmd = [0.0f32; 8];
    let mut ex = [1.0f32; 8];
    let mut ey = [0.0f32; 8];
    for i in 0..p.n_wheels as usize {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        ucmd[i] = v_cmd - omega_cmd * yb;
        if p.steer_mode == 1 {
            let wvx = v_cmd - omega_cmd * yb;
            let wvy = omega_cmd * xb;
            let mag = (wvx * wvx + wvy * wvy).sqrt();
            if mag > 1e-4 {
                ex[i] = wvx / mag;
                ey[i] = wvy / mag;
            }
            ucmd[i] = mag;
        }
    }
    (ucmd, ex, ey)
}

/// Steps 7-8 of a step: costs (energy eq. 3, path error eq. 2, slip) and stops.
#[inline]
pub fn account(
    p: &SimParams,
    job: &Job,
    s: &mut State,
    c: &Command,
    ph: &Physics,
    trace: Option<&mut Vec<TracePoint>>,
) {
    let (v, v_y) = (s.v, s.v_y);
    s.energy_j += ph.power_w * p.dt;
    s.peak_power_w = s.peak_power_w.max(ph.power_w);
    s.path_error_ms += c.fol.path_err_m * p.dt;
    s.slip_time += ph.slip_abs * p.dt;
    s.slip_dist_m += ((ph.u_mean - v) * (ph.u_mean - v) + v_y * v_y).sqrt() * p.dt;
    s.dist_m += (v * v + v_y * v_y).sqrt() * p.dt;
    s.t += p.dt;
    s.step += 1;
    if let Some(tr) = trace {
        tr.push(TracePoint {
            t: s.t,
            x: s.x,
            y: s.y,
            power_w: ph.power_w,
            slip: ph.slip_abs,
            v,
        });
    }
    let nseg = job.path_len - 1;
    if s.wp + 1 >= nseg && (c.dgoal < p.goal_tol_m || c.fol.t_last > 1.0) {
        s.status = status::REACHED;
    } else if v < -0.5 * p.cruise_speed_mps {
        // Sliding backwards against a forward command: traction lost on the slope.
        s.status = status::SLIDE;
    } else if s.step % p.stuck_window_steps == 0 {
        if c.fol.progress_m - s.checkpoint_m < p.stuck_min_progress_m {
            s.status = status::STUCK;
        }
        s.checkpoint_m = c.fol.progress_m;
    }
    if s.status == status::RUNNING && s.step >= job.max_steps {
        s.status = status::TIMEOUT;
    }
}

/// Advance one rollout by one step (the WGSL `step`): [`command`], [`wheel_commands`],
/// [`physics`], [`account`].
pub fn step(inp: &Inputs, job: &Job, s: &mut State, trace: Option<&mut Vec<TracePoint>>) {
    if s.status != status::RUNNING {
        return;
    }
    let Some(c) = command(inp, job, s) else {
        return;
    };
    let (ucmd, ex, ey) = wheel_commands(inp.params, c.v_cmd, c.omega_cmd);
    let Some(ph) = physics(
        inp,
        job.soil_sample,
        s,
        &c.att,
        &ucmd,
        &ex,
        &ey,
        c.omega_cmd,
    ) else {
        return;
    };
    account(inp.params, job, s, &c, &ph, trace);
}

/// The start state of a job: at the first waypoint, facing the first segment, at rest.
pub fn initial_state(points: &[[f32; 2]], job: &Job) -> State {
    let a = points[job.path_start as usize];
    let b = points[job.path_start as usize + 1];
    State {
        x: a[0],
        y: a[1],
        yaw: (b[1] - a[1]).atan2(b[0] - a[0]),
        ..State::zeroed()
    }
}

use bytemuck::Zeroable;

/// Run one job to its end (the WGSL `main` loop for one invocation).
pub fn run_job(inp: &Inputs, job: &Job, mut trace: Option<&mut Vec<TracePoint>>) -> State {
    let mut s = initial_state(inp.points, job);
    while s.status == status::RUNNING {
        step(inp, job, &mut s, trace.as_deref_mut());
    }
    s
}

/// Advance a skid-steered robot driven by explicit side rim speeds, m/s (the simulated
/// Pioneer): [`attitude`] and [`physics`] without the follower. `None` once it stopped
/// (`s.status` says why).
pub fn plant_step(
    inp: &Inputs,
    soil_sample: u32,
    s: &mut State,
    left_mps: f32,
    right_mps: f32,
) -> Option<Physics> {
    let p = inp.params;
    if s.status != status::RUNNING {
        return None;
    }
    let att = attitude(inp, s)?;
    let mut ucmd = [0.0f32; 8];
    for i in 0..p.n_wheels as usize {
        ucmd[i] = if p.wheels[i][1] > 0.0 {
            left_mps
        } else {
            right_mps
        };
    }
    let ph = physics(inp, soil_sample, s, &att, &ucmd, &[1.0; 8], &[0.0; 8], 0.0)?;
    s.t += p.dt;
    s.step += 1;
    Some(ph)
}

#[cfg(test)]
mod tests {
    use super::*;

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
