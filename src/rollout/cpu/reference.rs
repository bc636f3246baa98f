//! The reference CPU twin of `shaders/rollout.wgsl` (its "reference.rs" section): the SWS-1
//! rollout step, one function per WGSL function, same names, same order of operations, so the
//! two read side by side. A step is [`command`] (before the first step [`sense_start`]; then
//! [`attitude`] and the commands in effect, [`apply_due`]), [`wheel_commands`], [`physics`],
//! [`account`] and the controller cycle whose pose the step passed ([`sense_after`]:
//! [`sensed_pose`], [`sense_follow`], the follower's body command, [`issue`], [`arrive_due`];
//! the schedule is `crate::control::timing`'s), so the lane engine (`super::lanes`) can run
//! each part either per rollout or across rollouts; [`physics`] is cut into the numbered steps of
//! `docs/model.md`, [`step_3_motors`] to [`step_8_integrate`], in all three copies.
#![allow(
    clippy::too_many_arguments,
    clippy::needless_range_loop,
    clippy::manual_is_multiple_of,
    reason = "mirrors the WGSL"
)]

use crate::control::follower::{arrived, body_command, follow, radius, wrap_angle};
use crate::control::timing::Timing;
use crate::kernel_math::COMMAND_QUEUE;
use crate::kernel_math::approx::{exp_approx, ln_approx, sin_cos_approx};
use crate::rollout::kernel::types::{Job, OBSTACLE_CELL, SimParams, State, status};
use crate::rollout::kernel::wheel::{SoilGpu, janosi, janosi_both, slip};
use crate::rollout::moving_start::MovingStart;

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
    /// Where every job starts under way instead of at rest (host side: the states the
    /// kernel starts from are [`initial_state`]'s).
    pub moving: Option<&'a MovingStart>,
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
    /// Body speed command last landed, m/s (one landing inside the step blends in).
    pub v_cmd: f32,
    /// Yaw-rate command last landed, rad/s.
    pub omega_cmd: f32,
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
    /// cos(roll), the roll about the pitched body x axis (`cp cr` is the plane normal's
    /// vertical part).
    pub cr: f32,
    /// sin(roll), positive left side up (gravity along body y is `g cp sr`).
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
    let (sy, cy) = sin_cos_approx(s.yaw);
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
    // cos/sin of pitch and roll straight from the slopes (no trigonometry): the plane
    // z = slope_x x + slope_y y has the unit normal (-slope_x, -slope_y, 1) cn, so gravity in
    // the body frame is g (-sp, cp sr, cp cr) with cp cr = cn (ZYX Euler, roll about the
    // pitched x axis); its three parts square to exactly one.
    let cp = 1.0 / (1.0 + slope_x * slope_x).sqrt();
    let cn = 1.0 / (1.0 + slope_x * slope_x + slope_y * slope_y).sqrt();
    Some(Attitude {
        cls,
        cp,
        sp: slope_x * cp,
        cr: cn / cp,
        sr: slope_y * cn,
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

/// Steps 3-8 of `docs/model.md` after the wheel commands: [`step_3_motors`],
/// [`step_4_loads`], [`step_5_contact`], [`step_6_lateral`], [`step_7_longitudinal`],
/// [`step_8_integrate`] (the WGSL `physics`, cut the same way). `ucmd`, `ex`, `ey`: rim-speed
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
    step_3_motors(p, s, ucmd);
    let w = step_4_loads(p, s, att)?;
    let c = step_5_contact(inp, soil_sample, att, &w);
    let lat = step_6_lateral(p, s, att, &c)?;
    let mut h = [0.0f32; 8];
    let mut sl = [0.0f32; 8];
    let (v, omega) =
        step_7_longitudinal(p, s, att, &c, &lat.capx, ex, ey, omega_cmd, &mut h, &mut sl);
    let solved = Solved {
        v,
        omega,
        beta: lat.beta,
        sgn_req: lat.sgn_req,
        v_n: s.v,
    };
    Some(step_8_integrate(
        p,
        s,
        att,
        solved,
        &h,
        &sl,
        ex,
        accel_lag(p),
    ))
}

/// Step 3, the motors (`docs/model.md` step 3): each rim speed follows its command, clamped to
/// the rim-speed limit, with the first-order lag `motor_tau_s` discretized exactly,
/// `u += (u_cmd - u)(1 - exp(-dt/tau))` (explicit Euler, dt / tau, would make the response, and
/// the energy of every transient, depend on dt).
#[inline(always)]
pub(crate) fn step_3_motors(p: &SimParams, s: &mut State, ucmd: &[f32; 8]) {
    let lag = 1.0 - exp_approx(-p.dt / p.motor_tau_s);
    for i in 0..p.n_wheels as usize {
        s.u[i] += (ucmd[i].clamp(-p.max_speed_mps, p.max_speed_mps) - s.u[i]) * lag;
    }
}

/// Step 4, the normal loads (`docs/model.md` step 4): `W_i = m g cos(pitch) cos(roll) / N`
/// (the plane normal's share of gravity, [`attitude`]) minus the load transfer of the centre
/// of mass height `h`, `m h a_x x_i / sum x_i^2` for pitch and the (low-passed) longitudinal
/// acceleration, `m h a_y y_i / sum y_i^2` for roll (`g cos(pitch) sin(roll)`) and the
/// centripetal acceleration. `None` (and `tip-over`) when the left or right side, the front
/// or the rear carries no load.
#[inline(always)]
pub(crate) fn step_4_loads(p: &SimParams, s: &mut State, att: &Attitude) -> Option<[f32; 8]> {
    let n = p.n_wheels as usize;
    let m = p.mass_kg;
    let g = p.gravity;
    let w0 = m * g * att.cp * att.cr / n as f32;
    let ax_eff = g * att.sp + s.accel;
    let ay_eff = g * att.cp * att.sr + s.v * s.omega;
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
    Some(w)
}

/// Each wheel's static contact with its soil ([`step_5_contact`]).
pub(crate) struct Contacts {
    /// Compaction resistance R_c, N.
    pub rc: [f32; 8],
    /// Shear capacity S, N.
    pub cap: [f32; 8],
    /// Janosi shape factor L/K.
    pub a: [f32; 8],
}

/// Step 5, the contact per wheel (`docs/model.md` step 5) under loads `w`, soil of the wheel's
/// cell: Bekker sinkage (Wong eq. 2.47) `z = [3 W / ((3 - n)(k_c + b k_phi) sqrt(D))]^(2/(2n+1))`
/// capped at the radius, compaction resistance (Wong eq. 2.48) `R_c = (k_c + b k_phi)
/// z^(n+1) / (n+1)`, contact length `L = sqrt(D z)` and the Mohr-Coulomb shear capacity
/// `S = b L c + W tan(phi)`. `z` and `z^(n+1)` come through one logarithm of the load (the
/// soil's wheel constants from `SoilGpu::with_wheel`).
#[inline(always)]
pub(crate) fn step_5_contact(
    inp: &Inputs,
    soil_sample: u32,
    att: &Attitude,
    w: &[f32; 8],
) -> Contacts {
    let p = inp.params;
    let mut c = Contacts {
        rc: [0.0; 8],
        cap: [0.0; 8],
        a: [1.0; 8],
    };
    let d = 2.0 * p.wheel_radius_m;
    let ln_r = ln_approx(p.wheel_radius_m);
    for i in 0..p.n_wheels as usize {
        let soil = inp.soils[(soil_sample * p.n_classes + att.cls[i]) as usize];
        let wi = w[i].max(0.0);
        let ln_z = (soil.sink_e * (soil.ln_sink_c + ln_approx(wi.max(1e-30)))).min(ln_r);
        let zs = exp_approx(ln_z);
        let l = (d * zs).sqrt().max(1e-4);
        c.rc[i] = soil.rc_c * exp_approx((soil.n + 1.0) * ln_z);
        c.cap[i] = soil.bc * l + wi * soil.tan_phi;
        c.a[i] = l * soil.inv_k;
    }
    c
}

/// The lateral drift of one step ([`step_6_lateral`]).
pub(crate) struct Lateral {
    /// Lateral slip ratio beta.
    pub beta: f32,
    /// Sign of the lateral demand.
    pub sgn_req: f32,
    /// Each wheel's capacity left for thrust, `sqrt(S^2 - F_y^2)`, N.
    pub capx: [f32; 8],
}

/// Step 6, the lateral drift (`docs/model.md` step 6): the demand `m (g sin(roll) + v omega)`
/// balanced by the wheels' lateral shear of Janosi form, `sum S_i J(beta L_i / K_i)`, at the
/// lateral slip beta (safeguarded Newton from last step's beta); demand beyond the capacity at
/// beta = 1 is a `slide` (`None`). The lateral shear used is taken out of each wheel's
/// capacity for thrust. Sets `s.beta`.
#[inline(always)]
pub(crate) fn step_6_lateral(
    p: &SimParams,
    s: &mut State,
    att: &Attitude,
    c: &Contacts,
) -> Option<Lateral> {
    let n = p.n_wheels as usize;
    let (cap, a) = (&c.cap, &c.a);
    let f_req = p.mass_kg * (p.gravity * att.cp * att.sr + s.v * s.omega);
    let mut beta = 0.0;
    if f_req.abs() > LATERAL_MIN_N {
        // J(1) >= 1 - 1/a: the exact capacity is only needed when demand passes that bound.
        let mut f_lb = 0.0;
        for i in 0..n {
            f_lb += cap[i] * (1.0 - 1.0 / a[i]).max(0.0);
        }
        if f_req.abs() > f_lb {
            let (f_cap, _) = lateral_sum(n, cap, a, 1.0);
            if f_req.abs() > f_cap {
                s.status = status::SLIDE;
                return None;
            }
        }
        beta = s.beta.clamp(0.0, 1.0);
        let mut blo = 0.0;
        let mut bhi = 1.0;
        for _ in 0..NEWTON_ITERS {
            let (f, df) = lateral_sum(n, cap, a, beta);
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
    Some(Lateral {
        beta,
        sgn_req,
        capx,
    })
}

/// Step 7, the longitudinal balance (`docs/model.md` step 7), implicit in the body speed v:
/// `m (v - v_n)/dt = sum (H_i - R_c,i sgn(v)) - m g sin(pitch)` with the Janosi-Hanamoto thrust
/// `H(s) = S [1 - (K/(s L)) (1 - exp(-s L/K))]` at the unified slip, by safeguarded Newton
/// ([`long_residual`]); skid steer adds the yaw balance implicit in omega, the wheels' drive
/// moment against the lateral scrub of wheels turning about the centre (Wong ch. 7,
/// [`yaw_residual`]), and the thrusts at the new yaw rate; all-wheel steer takes the commanded
/// `omega_cmd`. Returns (v, omega) and leaves thrust `h` and slip `sl` per wheel at them.
#[inline(always)]
pub(crate) fn step_7_longitudinal(
    p: &SimParams,
    s: &State,
    att: &Attitude,
    c: &Contacts,
    capx: &[f32; 8],
    ex: &[f32; 8],
    ey: &[f32; 8],
    omega_cmd: f32,
    h: &mut [f32; 8],
    sl: &mut [f32; 8],
) -> (f32, f32) {
    let n = p.n_wheels as usize;
    let m = p.mass_kg;
    let (cap, a, rc) = (&c.cap, &c.a, &c.rc);
    let mut omega = s.omega;
    if p.steer_mode == 1 {
        omega = omega_cmd;
    }
    let grav_x = m * p.gravity * att.sp;
    let mut amax = grav_x.abs();
    for i in 0..n {
        amax += cap[i] + rc[i];
    }
    let v_n = s.v;
    let mut lo = v_n - amax / m * p.dt - 1e-4;
    let mut hi = v_n + amax / m * p.dt + 1e-4;
    let mut v = v_n;
    // Ends with `h`, `sl` evaluated at the final `v`: either Newton converged there or this is
    // the evaluation after the last update.
    for it in 0..=NEWTON_ITERS {
        let (gv, dgv) = long_residual(
            p, n, v, omega, v_n, &s.u, ex, ey, capx, a, rc, grav_x, h, sl,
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
            let (gw, dgw) = yaw_residual(p, n, v, omega, s.omega, &s.u, capx, cap, a);
            if (gw / dgw).abs() < YAW_TOL_RPS {
                break;
            }
            omega = newton_update(omega, gw, dgw, &mut wlo, &mut whi);
        }
        // The thrusts at the new yaw rate.
        long_residual(
            p, n, v, omega, v_n, &s.u, ex, ey, capx, a, rc, grav_x, h, sl,
        );
    }
    (v, omega)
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

/// The factor of the acceleration's low-pass per step, `1 - exp(-dt / tau)` (computed once per
/// step by the callers of [`step_8_integrate`]: the lane code would otherwise evaluate it per
/// lane).
#[inline(always)]
pub(crate) fn accel_lag(p: &SimParams) -> f32 {
    1.0 - exp_approx(-p.dt / ACCEL_TAU_S)
}

/// Step 8, the integration (`docs/model.md` step 8; the costs are [`account`]'s): the pose from
/// the body speed along the slope projected to the ground plane and the drift
/// `v_y = -sgn beta |v|`, along the heading at the middle of the step; the acceleration
/// low-passed with `accel_lag` ([`accel_lag`]) for the next step's load transfer; and the sums
/// over the wheels the costs need, power `sum |u_i H_i|` (eq. 3), mean |slip| and mean rim
/// speed (thrust `h`, slip `sl`, rolling direction `ex` per wheel).
#[inline(always)]
pub(crate) fn step_8_integrate(
    p: &SimParams,
    s: &mut State,
    att: &Attitude,
    r: Solved,
    h: &[f32; 8],
    sl: &[f32; 8],
    ex: &[f32; 8],
    accel_lag: f32,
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
    // The heading at the middle of the step (the start's turned by omega dt / 2, its cosine
    // and sine by their Taylor series: off by 2e-8 for the 0.025 rad half-turn of 1 rad/s
    // at dt 0.05 s): the pose is then second order in dt, where the start's heading lagged every
    // turn by half a step.
    let half = 0.5 * omega * p.dt;
    let (ch, sh) = (1.0 - 0.5 * half * half, half * (1.0 - half * half / 6.0));
    let (cy, sy) = (att.cy * ch - att.sy * sh, att.sy * ch + att.cy * sh);
    let v_y = -sgn_req * beta * v.abs();
    let vh = v * att.cp;
    s.x += (cy * vh - sy * v_y) * p.dt;
    s.y += (sy * vh + cy * v_y) * p.dt;
    s.yaw = wrap_angle(s.yaw + omega * p.dt);
    // Load transfer sees the acceleration through a 0.2 s low-pass (the body's suspension);
    // the raw step-to-step value is too noisy near standstill.
    let accel_raw = ((v - v_n) / p.dt).clamp(-0.5 * g, 0.5 * g);
    s.accel += (accel_raw - s.accel) * accel_lag;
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

/// What the wheels are asked for in one step: the ground under the rover and the body
/// commands in effect (a command landing inside the step blended in by its share).
#[derive(Clone, Copy, Debug)]
pub struct Command {
    /// Wheel soils and body attitude.
    pub att: Attitude,
    /// Body speed command, m/s.
    pub v_cmd: f32,
    /// Yaw-rate command, rad/s.
    pub omega_cmd: f32,
}

/// The points of a job's path.
#[inline(always)]
pub fn path_of<'a>(inp: &Inputs<'a>, job: &Job) -> &'a [[f32; 2]] {
    &inp.points[job.path_start as usize..(job.path_start + job.path_len) as usize]
}

/// The last point of a job's path.
#[inline(always)]
pub fn goal_of(inp: &Inputs, job: &Job) -> [f32; 2] {
    inp.points[(job.path_start + job.path_len - 1) as usize]
}

/// The pose and speed of a state, `[x, y, yaw, v]` (what [`sensed_pose`] interpolates).
#[inline(always)]
pub fn pose_of(s: &State) -> [f32; 4] {
    [s.x, s.y, s.yaw, s.v]
}

/// The pose a cycle sees at the share `f` of the step just taken, from `before` (its start) to
/// `s` (its end), `[x, y, yaw, v]`: interpolated back from the end, so that `f = 1` is the end
/// state exactly (`crate::control::timing`).
#[inline(always)]
pub fn sensed_pose(s: &State, before: &[f32; 4], f: f32) -> [f32; 4] {
    let b = 1.0 - f;
    [
        s.x - b * (s.x - before[0]),
        s.y - b * (s.y - before[1]),
        wrap_angle(s.yaw - b * wrap_angle(s.yaw - before[2])),
        s.v - b * (s.v - before[3]),
    ]
}

/// Whether the next cycle's pose falls in the step just taken (`s.step - 1`, the instants
/// `(k, k + 1]`), and where, as a share of the step. None once a cycle found the rover arrived.
#[inline(always)]
pub fn senses_in_step(p: &SimParams, s: &State) -> Option<f32> {
    let at = Timing::sensed_at(p.period_steps, p.sense_latency_steps, s.n_sensed);
    let end = s.step as f32;
    if s.arriving == 0 && at <= end {
        Some((at - (end - 1.0)).clamp(0.0, 1.0))
    } else {
        None
    }
}

/// Sensing, the follower's half (per rollout): carrot following (eq. 5, or eq. 6 with the
/// radius from the sensed speed) on the sensed `pose` ([`sensed_pose`]); records the path
/// error and progress. Returns the carrot.
#[inline(always)]
pub fn sense_follow(inp: &Inputs, job: &Job, s: &mut State, pose: &[f32; 4]) -> [f32; 2] {
    let g = &inp.params.gains;
    let r = radius(g, pose[3]);
    let fol = follow(
        g,
        path_of(inp, job),
        job.ds_m,
        &mut s.wp,
        [pose[0], pose[1]],
        r,
    );
    s.err_m = fol.path_err_m;
    s.progress_m = fol.progress_m;
    fol.carrot
}

/// Sensing, the command's half: queue the cycle's body command `(v_cmd, omega_cmd)` for the
/// motors (it lands `command_latency_steps` after the cycle) and mark the rover arriving when
/// the sensed `pose` is (`dgoal_m` from the goal, or the goal passed within the carrot radius:
/// [`arrived`]).
#[inline(always)]
pub fn issue(
    inp: &Inputs,
    job: &Job,
    s: &mut State,
    pose: &[f32; 4],
    v_cmd: f32,
    omega_cmd: f32,
    dgoal_m: f32,
) {
    let g = &inp.params.gains;
    let k = s.n_sensed as usize % COMMAND_QUEUE;
    s.queue_v[k] = v_cmd;
    s.queue_omega[k] = omega_cmd;
    s.n_sensed += 1;
    let r = radius(g, pose[3]);
    if arrived(g, path_of(inp, job), s.wp, [pose[0], pose[1]], r, dgoal_m) {
        s.arriving = 1;
    }
}

/// A rollout whose arriving cycle has come (within half a step of the step just ended) has
/// reached: it ends at that cycle's instant, as the drive does.
#[inline(always)]
pub fn arrive_due(p: &SimParams, s: &mut State) {
    if s.arriving != 0 && Timing::cycle_at(p.period_steps, s.n_sensed - 1) <= s.step as f32 + 0.5 {
        s.status = status::REACHED;
    }
}

/// One cycle on the sensed `pose`: [`sense_follow`], [`body_command`], [`issue`].
#[inline]
pub fn sense(inp: &Inputs, job: &Job, s: &mut State, pose: &[f32; 4]) {
    let carrot = sense_follow(inp, job, s, pose);
    let (v, w, dgoal) = body_command(
        &inp.params.gains,
        [pose[0], pose[1], pose[2]],
        carrot,
        goal_of(inp, job),
    );
    issue(inp, job, s, pose, v, w, dgoal);
}

/// Before the first step: the cycles whose poses are older than the start (the rover stands
/// there), at most [`COMMAND_QUEUE`] of them, then [`arrive_due`].
#[inline]
pub fn sense_start(inp: &Inputs, job: &Job, s: &mut State) {
    let p = inp.params;
    for _ in 0..COMMAND_QUEUE {
        if s.arriving == 0
            && Timing::sensed_at(p.period_steps, p.sense_latency_steps, s.n_sensed) <= 0.0
        {
            let pose = pose_of(s);
            sense(inp, job, s, &pose);
        }
    }
    arrive_due(p, s);
}

/// After a step (`before` the pose and speed at its start): the cycle whose pose fell in it,
/// if one did ([`senses_in_step`], [`sensed_pose`], [`sense`]), then [`arrive_due`].
#[inline]
pub fn sense_after(inp: &Inputs, job: &Job, s: &mut State, before: &[f32; 4]) {
    if s.status != status::RUNNING {
        return;
    }
    if let Some(f) = senses_in_step(inp.params, s) {
        let pose = sensed_pose(s, before, f);
        sense(inp, job, s, &pose);
    }
    arrive_due(inp.params, s);
}

/// The commands in effect for this step: every command landed by its start takes effect (the
/// newest holds), and one landing inside the step drives the share of it after it lands.
/// Returns the body commands (v m/s, omega rad/s) the wheels get for the step.
#[inline(always)]
pub fn apply_due(p: &SimParams, s: &mut State) -> (f32, f32) {
    let now = s.step as f32;
    while s.n_applied < s.n_sensed
        && Timing::lands_at(p.period_steps, p.command_latency_steps, s.n_applied) <= now
    {
        let k = s.n_applied as usize % COMMAND_QUEUE;
        s.v_cmd = s.queue_v[k];
        s.omega_cmd = s.queue_omega[k];
        s.n_applied += 1;
    }
    let (mut v, mut w) = (s.v_cmd, s.omega_cmd);
    if s.n_applied < s.n_sensed {
        let lands = Timing::lands_at(p.period_steps, p.command_latency_steps, s.n_applied);
        let after = now + 1.0 - lands;
        if after > 0.0 {
            let k = s.n_applied as usize % COMMAND_QUEUE;
            v += (s.queue_v[k] - v) * after;
            w += (s.queue_omega[k] - w) * after;
        }
    }
    (v, w)
}

/// Steps 1-2 of a step: before the first step the cycles that see the start
/// ([`sense_start`]); [`attitude`]; the commands in effect ([`apply_due`]). `None` when the
/// rover stopped (on the map's edge, an obstacle, or arrived: `s.status`).
#[inline]
pub fn command(inp: &Inputs, job: &Job, s: &mut State) -> Option<Command> {
    if s.step == 0 {
        sense_start(inp, job, s);
        if s.status != status::RUNNING {
            return None;
        }
    }
    let att = attitude(inp, s)?;
    let (v_cmd, omega_cmd) = apply_due(inp.params, s);
    Some(Command {
        att,
        v_cmd,
        omega_cmd,
    })
}

/// Step 3's wheel commands (`docs/model.md`; the motors are [`step_3_motors`]): rim-speed
/// commands and rolling directions (body x, y) for body commands `v_cmd`, `omega_cmd`:
/// skid-steer sides `u_i = v - omega y_i`, or each wheel steered along its own velocity.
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

/// The rest of step 8 (`docs/model.md`): costs (energy eq. 3, path error eq. 2 on the last
/// sensed error, slip) and stops.
#[inline(always)]
pub fn account(
    p: &SimParams,
    job: &Job,
    s: &mut State,
    ph: &Physics,
    trace: Option<&mut Vec<TracePoint>>,
) {
    let (v, v_y) = (s.v, s.v_y);
    s.energy_j += ph.power_w * p.dt;
    s.peak_power_w = s.peak_power_w.max(ph.power_w);
    s.path_error_ms += s.err_m * p.dt;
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
            v_cmd: s.v_cmd,
            omega_cmd: s.omega_cmd,
        });
    }
    if v - s.v_cmd > 0.5 * p.gains.cruise_speed_mps {
        s.overspeed_steps += 1;
    }
    if v < -0.5 * p.gains.cruise_speed_mps {
        // Sliding backwards against a forward command: traction lost on the slope.
        s.status = status::SLIDE;
    } else if s.step % p.stuck_window_steps == 0 {
        if s.overspeed_steps >= p.stuck_window_steps {
            // Faster than commanded by half the cruise speed for a whole window: the wheels
            // no longer hold the rover (downhill on a low-friction soil).
            s.status = status::RUNAWAY;
        } else if s.progress_m - s.checkpoint_m < p.stuck_min_progress_m {
            s.status = status::STUCK;
        }
        s.checkpoint_m = s.progress_m;
        s.overspeed_steps = 0;
    }
    if s.status == status::RUNNING && s.step >= job.max_steps {
        s.status = status::TIMEOUT;
    }
}

/// Advance one rollout by one step (the WGSL `step`): [`command`], [`wheel_commands`],
/// [`physics`], [`account`], then the cycle whose pose the step passed ([`sense_after`]).
pub fn step(inp: &Inputs, job: &Job, s: &mut State, trace: Option<&mut Vec<TracePoint>>) {
    if s.status != status::RUNNING {
        return;
    }
    let Some(c) = command(inp, job, s) else {
        return;
    };
    let before = pose_of(s);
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
    account(inp.params, job, s, &ph, trace);
    sense_after(inp, job, s, &before);
}

/// The start state of a job: at the first waypoint, facing the first segment, at rest, or
/// under way as `inp.moving` says ([`MovingStart`]).
pub fn initial_state(inp: &Inputs, job: &Job) -> State {
    let [x, y, yaw] = crate::path::start_pose(&inp.points[job.path_start as usize..]);
    let s = State {
        x,
        y,
        yaw,
        ..State::zeroed()
    };
    match inp.moving {
        Some(m) => under_way(m, inp.params, s),
        None => s,
    }
}

/// `s` (at rest at the path's start) under way as `m` says: heading, speed and yaw rate as
/// measured, the motors turning at the reported rim speeds (each wheel its side's; a steered
/// rover's wheels at the speeds the equivalent body command gives them), and that body command
/// in effect until the rollout's first own command lands. The body command is the one whose
/// skid-steer rim speeds `v - omega y_i` are the reported ones (the track from the outermost
/// wheels).
pub(crate) fn under_way(m: &MovingStart, p: &SimParams, mut s: State) -> State {
    let n = p.n_wheels as usize;
    let (y_left, y_right) = p.wheels[..n]
        .iter()
        .fold((0.0f32, 0.0f32), |(l, r), w| (l.max(w[1]), r.min(w[1])));
    let track = y_left - y_right;
    // A speed or yaw rate off a short gap between poses can be wild: no faster than the
    // rover's rims go, none where it is not finite.
    let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
    let [left, right] = m.rims_mps.map(finite);
    s.yaw = m.yaw_rad;
    s.v = finite(m.speed_mps).clamp(-p.max_speed_mps, p.max_speed_mps);
    s.omega = finite(m.yaw_rate_rps);
    s.v_cmd = 0.5 * (left + right);
    s.omega_cmd = if track > 0.0 {
        (right - left) / track
    } else {
        0.0
    };
    let u = if p.steer_mode == 1 {
        wheel_commands(p, s.v_cmd, s.omega_cmd).0
    } else {
        side_speeds(p, left, right)
    };
    for i in 0..n {
        s.u[i] = u[i].clamp(-p.max_speed_mps, p.max_speed_mps);
    }
    s
}

/// Each wheel's side's rim speed, m/s: `left_mps` for the wheels left of the body's x axis
/// (y > 0), `right_mps` for the others (skid steer).
pub(crate) fn side_speeds(p: &SimParams, left_mps: f32, right_mps: f32) -> [f32; 8] {
    let mut u = [0.0f32; 8];
    for i in 0..p.n_wheels as usize {
        u[i] = if p.wheels[i][1] > 0.0 {
            left_mps
        } else {
            right_mps
        };
    }
    u
}

use bytemuck::Zeroable;

/// Run one job to its end (the WGSL `main` loop for one invocation).
pub fn run_job(inp: &Inputs, job: &Job, mut trace: Option<&mut Vec<TracePoint>>) -> State {
    let mut s = initial_state(inp, job);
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
    let ucmd = side_speeds(p, left_mps, right_mps);
    let ph = physics(inp, soil_sample, s, &att, &ucmd, &[1.0; 8], &[0.0; 8], 0.0)?;
    s.t += p.dt;
    s.step += 1;
    Some(ph)
}
