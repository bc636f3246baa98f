//! The CPU engine: `L` rollouts advance together, one step at a time, as the lanes of SIMD
//! registers.
//!
//! What differs in kind from rollout to rollout stays per lane: the follower's segment search
//! at each sensing ([`sense_follow`]; only the lanes that sense need it, so it does not pay
//! across lanes), the command queue, table lookups (soil class, heights, soil constants, the
//! latter broadcast when every lane has the same row), costs and stops ([`account`]). The
//! arithmetic runs across the lanes in fixed-size arrays that the compiler turns into SIMD,
//! written as selects where the scalar twin branches: attitude (heading sine and cosine,
//! wheel positions, grid indices, bilinear heights, plane fit), body and wheel commands
//! ([`body_command`] with its polynomial atan2),
//! and the wheel-soil physics (Bekker contact, the lateral and longitudinal Newton solves with a
//! Janosi exponential per wheel and iteration, the skid-steer yaw balance). [`run_batch`] picks
//! AVX-512 or AVX2 code at run time where the CPU has them. Every lane does exactly the
//! arithmetic of the scalar twin ([`super::reference`]) in the same order (the wheel functions
//! are the scalar ones, called lane by lane; inlined, their branches become selects), no fused
//! multiply-adds (Rust never contracts), and Newton iterations masked per lane (a lane that
//! converged keeps its iterate and re-evaluates the residual at it, which gives the same
//! thrusts again). So a batch gives
//! bit-for-bit the states of [`super::reference::run_job`], which the tests check.
//!
//! Why across rollouts and not across wheels: vectorising the per-wheel loops of one rollout
//! was measured bit-identical and no faster (six wheels fill eight lanes badly, and the solves'
//! sums over wheels serialise); across rollouts every lane is busy and the sums stay per lane.
//! On an earlier 2-core AVX-512 box hfta-512's rollouts took 0.22 s with 16 lanes, 0.27 s with
//! AVX2, 0.33 s portable, 0.47 s one rollout at a time (dt 0.02 s); on the 2-core AVX2 box
//! 0.09 s at dt 0.05 s (README, Performance).
//!
//! A group holds two registers' worth of lanes (16 with AVX2, 32 with AVX-512): the solves'
//! chains of dependent divisions, square roots and exponentials then have a second register's
//! independent work to overlap with, which one register's worth left idle (one thread of
//! hfta-512, AVX2: 0.85 of the time of 8 lanes). The lanes take the jobs longest path first
//! ([`longest_first`]), so the batch ends on short rollouts.

#![allow(
    clippy::too_many_arguments,
    clippy::needless_range_loop,
    reason = "lane code mirrors the scalar twin's arithmetic and branches one for one"
)]

use std::sync::atomic::{AtomicUsize, Ordering};

use bytemuck::Zeroable;

use super::reference::{
    Attitude, BETA_TOL, Command, Inputs, LATERAL_MIN_N, NEWTON_ITERS, OFF_MAP_CELL, Physics,
    SPEED_TOL_MPS, Solved, V_EPS, YAW_TOL_RPS, accel_lag, account, apply_due, arrive_due, cell_at,
    goal_of, initial_state, issue, newton_update, pose_of, sense_follow, sense_start, sensed_pose,
    senses_in_step, step_8_integrate,
};
use crate::control::follower::body_command;
use crate::kernel_math::approx::{exp_approx, ln_approx, sin_cos_approx};
use crate::rollout::kernel::types::{OBSTACLE_CELL, SimParams, State, status};
use crate::rollout::kernel::wheel::{janosi, janosi_both, slip};

/// Values of one quantity across the lanes.
type V<const L: usize> = [f32; L];

/// One value per wheel (8 at most) and lane, wheel-major.
type W<const L: usize> = [[f32; L]; 8];

/// `[f(0), f(1), ...]` (a plain loop: `std::array::from_fn` does not vectorise here).
#[inline(always)]
fn map<const L: usize>(f: impl Fn(usize) -> f32) -> V<L> {
    let mut o = [0.0; L];
    for l in 0..L {
        o[l] = f(l);
    }
    o
}

/// [`map`] for flags.
#[inline(always)]
fn mask<const L: usize>(f: impl Fn(usize) -> bool) -> [bool; L] {
    let mut o = [false; L];
    for l in 0..L {
        o[l] = f(l);
    }
    o
}

/// `acc += x` lane by lane.
#[inline(always)]
fn add_to<const L: usize>(acc: &mut V<L>, x: &V<L>) {
    for l in 0..L {
        acc[l] += x[l];
    }
}

/// [`janosi_both`] across lanes (after inlining, its branch becomes a select).
#[inline(always)]
fn janosi_both_l<const L: usize>(x: &V<L>, a: &V<L>) -> (V<L>, V<L>) {
    let mut j = [0.0; L];
    let mut d = [0.0; L];
    for l in 0..L {
        (j[l], d[l]) = janosi_both(x[l], a[l]);
    }
    (j, d)
}

/// [`janosi`] across lanes.
#[inline(always)]
fn janosi_l<const L: usize>(x: &V<L>, a: &V<L>) -> V<L> {
    map(|l| janosi(x[l], a[l]))
}

/// [`slip`] across lanes.
#[inline(always)]
fn slip_l<const L: usize>(u: &V<L>, vg: &V<L>) -> (V<L>, V<L>) {
    let mut s = [0.0; L];
    let mut d = [0.0; L];
    for l in 0..L {
        (s[l], d[l]) = slip(u[l], vg[l]);
    }
    (s, d)
}

/// The lateral shear sum of the scalar twin (`lateral_sum`) across lanes.
#[inline(always)]
fn lateral_sum_l<const L: usize>(n: usize, cap: &W<L>, a: &W<L>, beta: &V<L>) -> (V<L>, V<L>) {
    let mut f = [0.0; L];
    let mut df = [0.0; L];
    for i in 0..n {
        let (j, dj) = janosi_both_l(beta, &a[i]);
        for l in 0..L {
            f[l] += cap[i][l] * j[l];
            df[l] += cap[i][l] * dj[l];
        }
    }
    (f, df)
}

/// The scalar twin's longitudinal residual (`long_residual`) across lanes: G(v), G'(v), and
/// per wheel thrust `h` and slip `sl`.
#[inline(always)]
fn long_residual_l<const L: usize>(
    inp: &Inputs,
    v: &V<L>,
    omega: &V<L>,
    v_n: &V<L>,
    w: &Wheels<L>,
    grav_x: &V<L>,
    h: &mut W<L>,
    sl: &mut W<L>,
) -> (V<L>, V<L>) {
    let p = inp.params;
    let mut f = [0.0; L];
    let mut df = [0.0; L];
    let mut sat = [0.0; L];
    let mut dsat = [0.0; L];
    for l in 0..L {
        f[l] = -grav_x[l];
        let rn = 1.0 / (v[l] * v[l] + V_EPS * V_EPS).sqrt();
        sat[l] = v[l] * rn;
        dsat[l] = V_EPS * V_EPS * rn * rn * rn;
    }
    for i in 0..p.n_wheels as usize {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let mut vg = [0.0; L];
        for l in 0..L {
            vg[l] = (v[l] - omega[l] * yb) * w.ex[i][l] + omega[l] * xb * w.ey[i][l];
        }
        let (s, ds) = slip_l(&w.u[i], &vg);
        let x: V<L> = map(|l| s[l].abs());
        let (j, dj) = janosi_both_l(&x, &w.a[i]);
        for l in 0..L {
            let (capx, ex) = (w.capx[i][l], w.ex[i][l]);
            let hi = if s[l] < 0.0 {
                -capx * j[l]
            } else {
                capx * j[l]
            };
            let dh = capx * dj[l] * ds[l] * ex;
            h[i][l] = hi;
            sl[i][l] = s[l];
            f[l] += ex * (hi - w.rc[i][l] * sat[l]);
            df[l] += ex * (dh - w.rc[i][l] * dsat[l]);
        }
    }
    let mut g = [0.0; L];
    let mut dg = [0.0; L];
    for l in 0..L {
        g[l] = p.mass_kg * (v[l] - v_n[l]) / p.dt - f[l];
        dg[l] = p.mass_kg / p.dt - df[l];
    }
    (g, dg)
}

/// The scalar twin's skid-steer yaw residual (`yaw_residual`) across lanes.
#[inline(always)]
fn yaw_residual_l<const L: usize>(
    inp: &Inputs,
    v: &V<L>,
    omega: &V<L>,
    omega_n: &V<L>,
    w: &Wheels<L>,
) -> (V<L>, V<L>) {
    let p = inp.params;
    let mut m = [0.0; L];
    let mut dm = [0.0; L];
    for i in 0..p.n_wheels as usize {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let vg: V<L> = map(|l| v[l] - omega[l] * yb);
        let (s, ds) = slip_l(&w.u[i], &vg);
        let x: V<L> = map(|l| s[l].abs());
        let (j, dj) = janosi_both_l(&x, &w.a[i]);
        let mut vlat = [0.0; L];
        let mut den = [0.0; L];
        let mut beta = [0.0; L];
        for l in 0..L {
            let capx = w.capx[i][l];
            let hi = if s[l] < 0.0 {
                -capx * j[l]
            } else {
                capx * j[l]
            };
            let dh = capx * dj[l] * ds[l] * (-yb);
            m[l] += -yb * hi;
            dm[l] += -yb * dh;
            vlat[l] = omega[l] * xb;
            den[l] = vg[l].abs().max(vlat[l].abs()).max(1e-3);
            beta[l] = vlat[l].abs() / den[l];
        }
        let (jl, djl) = janosi_both_l(&beta, &w.a[i]);
        for l in 0..L {
            let cap = w.cap[i][l];
            let sgn = if omega[l] < 0.0 { -1.0 } else { 1.0 };
            m[l] -= xb.abs() * cap * jl[l] * sgn;
            let dm_l = dm[l] - xb.abs() * xb.abs() * cap * djl[l] / den[l];
            dm[l] = if vlat[l].abs() < den[l] { dm_l } else { dm[l] };
        }
    }
    let mut g = [0.0; L];
    let mut dg = [0.0; L];
    for l in 0..L {
        g[l] = p.yaw_inertia * (omega[l] - omega_n[l]) / p.dt - m[l];
        dg[l] = p.yaw_inertia / p.dt - dm[l];
    }
    (g, dg)
}

/// Per wheel and lane: what the force balances need.
struct Wheels<const L: usize> {
    /// Rim speeds after the motor lag, m/s.
    u: W<L>,
    /// Rolling direction, body x and y.
    ex: W<L>,
    ey: W<L>,
    /// Compaction resistance, N.
    rc: W<L>,
    /// Shear capacity, N.
    cap: W<L>,
    /// Longitudinal share of the capacity after lateral drift, N.
    capx: W<L>,
    /// Janosi shape factor L/K.
    a: W<L>,
}

/// One Newton sweep over the lanes not yet `done`: converged lanes (step below `tol`) are
/// marked done, the others take a safeguarded step.
#[inline(always)]
fn newton_lanes<const L: usize>(
    x: &mut V<L>,
    g: &V<L>,
    dg: &V<L>,
    lo: &mut V<L>,
    hi: &mut V<L>,
    tol: f32,
    last: bool,
    done: &mut [bool; L],
) {
    // [`newton_update`] for every lane, kept where the lane steps (selects, so it vectorises).
    for l in 0..L {
        let converged = last || (g[l] / dg[l]).abs() < tol;
        let step = !done[l] && !converged;
        let (mut nlo, mut nhi) = (lo[l], hi[l]);
        let xn = newton_update(x[l], g[l], dg[l], &mut nlo, &mut nhi);
        x[l] = if step { xn } else { x[l] };
        lo[l] = if step { nlo } else { lo[l] };
        hi[l] = if step { nhi } else { hi[l] };
        done[l] = done[l] || converged;
    }
}

/// The integer part of `v` for 0 <= v < 2^23, read off the mantissa of 2^23 + floor(v): what
/// `v as u32` gives there, and it vectorises (the saturating `as` does not). Meaningless
/// outside that range; callers bound or discard it.
#[inline(always)]
fn trunc_u32(v: f32) -> u32 {
    (v.floor() + 8_388_608.0)
        .to_bits()
        .wrapping_sub(0x4B00_0000)
}

/// [`super::reference::attitude`] for the `live` lanes: trigonometry and the body-centre check
/// per lane, wheel positions, grid indices and the bilinear heights across lanes, the table
/// lookups lane by lane. Stopped lanes get their status and `None`.
#[inline(always)]
fn attitude_lanes<const L: usize>(
    inp: &Inputs,
    st: &mut [State; L],
    live: &[bool; L],
) -> [Option<Attitude>; L] {
    let p = inp.params;
    let n = p.n_wheels as usize;
    let nx = p.nx as usize;
    let mut ok = *live;
    let mut x = [0.0; L];
    let mut y = [0.0; L];
    let mut cy = [1.0; L];
    let mut sy = [0.0; L];
    // The heading's sine and cosine across lanes (stopped lanes compute and drop them).
    let yaw: V<L> = map(|l| st[l].yaw);
    for l in 0..L {
        (sy[l], cy[l]) = sin_cos_approx(yaw[l]);
    }
    for l in 0..L {
        if !ok[l] {
            continue;
        }
        let s = &mut st[l];
        (x[l], y[l]) = (s.x, s.y);
        let c0 = cell_at(p, inp.cells, s.x, s.y).unwrap_or(OFF_MAP_CELL);
        if c0 == OFF_MAP_CELL {
            s.status = status::OFF_MAP;
            ok[l] = false;
        } else if c0 == OBSTACLE_CELL {
            s.status = status::OBSTACLE;
            ok[l] = false;
        }
    }
    let (nxf, nyf) = (p.nx as f32, p.ny as f32);
    let (hx_max, hy_max) = ((p.nx - 1) as f32, (p.ny - 1) as f32);
    let mut stop = [status::RUNNING; L];
    let mut cls = [[0u32; 8]; L];
    let mut z: W<L> = [[0.0; L]; 8];
    for i in 0..n {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let mut inb = [false; L];
        let mut cell_k = [0u32; L];
        let mut hk = [0u32; L];
        let mut tx = [0.0; L];
        let mut ty = [0.0; L];
        for l in 0..L {
            let wx = x[l] + cy[l] * xb - sy[l] * yb;
            let wy = y[l] + sy[l] * xb + cy[l] * yb;
            // cell_at
            let fx = (wx - p.origin_x) * p.inv_cell;
            let fy = (wy - p.origin_y) * p.inv_cell;
            inb[l] = fx >= 0.0 && fy >= 0.0 && fx < nxf && fy < nyf;
            let k = trunc_u32(fy).wrapping_mul(p.nx).wrapping_add(trunc_u32(fx));
            cell_k[l] = if inb[l] { k } else { 0 };
            // height_at
            let hx = ((wx - p.origin_x) * p.inv_cell - 0.5).clamp(0.0, hx_max);
            let hy = ((wy - p.origin_y) * p.inv_cell - 0.5).clamp(0.0, hy_max);
            let i0 = trunc_u32(hx).min(p.nx - 2);
            let j0 = trunc_u32(hy).min(p.ny - 2);
            tx[l] = hx - i0 as f32;
            ty[l] = hy - j0 as f32;
            hk[l] = j0.wrapping_mul(p.nx).wrapping_add(i0);
        }
        let mut corner = [[0.0; L]; 4];
        for l in 0..L {
            let c = if inb[l] {
                inp.cells[cell_k[l] as usize]
            } else {
                OFF_MAP_CELL
            };
            if c == OFF_MAP_CELL && stop[l] == status::RUNNING {
                stop[l] = status::OFF_MAP;
            }
            if c == OBSTACLE_CELL && stop[l] == status::RUNNING {
                stop[l] = status::OBSTACLE;
            }
            cls[l][i] = c.min(p.n_classes - 1);
            // One bounds check for the four corners (i0 <= nx - 2, j0 <= ny - 2).
            let k = hk[l] as usize;
            let q = &inp.heights[k..k + nx + 2];
            corner[0][l] = q[0];
            corner[1][l] = q[1];
            corner[2][l] = q[nx];
            corner[3][l] = q[nx + 1];
        }
        for l in 0..L {
            let [a, b, c, d] = [corner[0][l], corner[1][l], corner[2][l], corner[3][l]];
            let ab = a + (b - a) * tx[l];
            let cd = c + (d - c) * tx[l];
            z[i][l] = ab + (cd - ab) * ty[l];
        }
    }
    let mut slope_x = [0.0; L];
    let mut slope_y = [0.0; L];
    for i in 0..n {
        for l in 0..L {
            slope_x[l] += p.wheels[i][2] * z[i][l];
            slope_y[l] += p.wheels[i][3] * z[i][l];
        }
    }
    let mut out = [None; L];
    for l in 0..L {
        if !ok[l] {
            continue;
        }
        if stop[l] != status::RUNNING {
            st[l].status = stop[l];
            continue;
        }
        let cp = 1.0 / (1.0 + slope_x[l] * slope_x[l]).sqrt();
        let cn = 1.0 / (1.0 + slope_x[l] * slope_x[l] + slope_y[l] * slope_y[l]).sqrt();
        out[l] = Some(Attitude {
            cls: cls[l],
            cp,
            sp: slope_x[l] * cp,
            cr: cn / cp,
            sr: slope_y[l] * cn,
            cy: cy[l],
            sy: sy[l],
        });
    }
    out
}

/// Per lane: the attitude under the rover and the body commands in effect (lanes without a
/// command keep a flat, level stand-in and zero commands).
struct Ground<const L: usize> {
    /// cos(pitch), sin(pitch), cos(roll), sin(roll).
    cp: V<L>,
    sp: V<L>,
    cr: V<L>,
    sr: V<L>,
    /// Body speed command, m/s.
    v_cmd: V<L>,
    /// Yaw-rate command, rad/s.
    omega_cmd: V<L>,
}

/// [`super::reference::physics`] for the lanes with a command (`cmds[l]` is `Some`), in step
/// with each other, cut as the twin is: [`gather_lanes`], [`wheel_commands_lanes`],
/// [`step_3_motors_lanes`], [`step_4_loads_lanes`], [`step_5_contact_lanes`],
/// [`step_6_lateral_lanes`], [`step_7_longitudinal_lanes`], [`step_8_integrate_lanes`]. Lanes
/// without one take part with harmless stand-in values and are left untouched.
#[inline(always)]
fn physics_lanes<const L: usize>(
    inp: &Inputs,
    soil_sample: &[u32; L],
    st: &mut [State; L],
    cmds: &[Option<Command>; L],
) -> [Option<Physics>; L] {
    let p = inp.params;
    let mut ok: [bool; L] = mask(|l| cmds[l].is_some());
    let mut wh = Wheels {
        u: [[0.0; L]; 8],
        ex: [[1.0; L]; 8],
        ey: [[0.0; L]; 8],
        rc: [[0.0; L]; 8],
        cap: [[0.0; L]; 8],
        capx: [[0.0; L]; 8],
        a: [[1.0; L]; 8],
    };
    let mut gr = Ground {
        cp: [1.0; L],
        sp: [0.0; L],
        cr: [1.0; L],
        sr: [0.0; L],
        v_cmd: [0.0; L],
        omega_cmd: [0.0; L],
    };
    // The soil-table row under each wheel per lane, looked up where the contact needs it (a
    // table of the soils' seven constants per wheel and lane, initialised and filled at every
    // step, cost a measured 1.5% more instructions than the monolithic function had).
    let mut rows = [[u32::MAX; L]; 8];
    if !gather_lanes(inp, soil_sample, st, cmds, &ok, &mut wh, &mut gr, &mut rows) {
        return [None; L];
    }
    // The wheel-by-lane arrays are the caller's, written in place.
    let mut ucmd: W<L> = [[0.0; L]; 8];
    wheel_commands_lanes(p, &gr, &mut wh, &mut ucmd);
    step_3_motors_lanes(p, &ucmd, &mut wh, st, &ok);
    let mut w: W<L> = [[0.0; L]; 8];
    step_4_loads_lanes(p, st, &gr, &mut ok, &mut w);
    step_5_contact_lanes(inp, &w, &rows, &mut wh);
    let (beta, f_req) = step_6_lateral_lanes(p, st, &gr, &mut wh, &mut ok);
    let mut h: W<L> = [[0.0; L]; 8];
    let mut sl: W<L> = [[0.0; L]; 8];
    let (v, omega) = step_7_longitudinal_lanes(inp, st, &gr, &wh, &ok, &mut h, &mut sl);
    step_8_integrate_lanes(p, st, cmds, &ok, &wh, &beta, &f_req, &v, &omega, &h, &sl)
}

/// The lanes' inputs to [`physics_lanes`]: the rim speeds (into `wh.u`), the attitude and
/// commands of the lanes with a command (into `gr`), and the soil table's row under each wheel
/// (into `row`; lanes without a command take the first commanded lane's rows). False when no
/// lane is `ok`.
#[inline(always)]
fn gather_lanes<const L: usize>(
    inp: &Inputs,
    soil_sample: &[u32; L],
    st: &[State; L],
    cmds: &[Option<Command>; L],
    ok: &[bool; L],
    wh: &mut Wheels<L>,
    gr: &mut Ground<L>,
    row: &mut [[u32; L]; 8],
) -> bool {
    let p = inp.params;
    let n = p.n_wheels as usize;
    for l in 0..L {
        for i in 0..n {
            wh.u[i][l] = st[l].u[i];
        }
        let Some(c) = &cmds[l] else { continue };
        (gr.cp[l], gr.sp[l], gr.cr[l], gr.sr[l]) = (c.att.cp, c.att.sp, c.att.cr, c.att.sr);
        gr.omega_cmd[l] = c.omega_cmd;
        gr.v_cmd[l] = c.v_cmd;
        for i in 0..n {
            row[i][l] = soil_sample[l] * p.n_classes + c.att.cls[i];
        }
    }
    let Some(first) = (0..L).find(|&l| ok[l]) else {
        return false;
    };
    for i in 0..n {
        for l in 0..L {
            row[i][l] = if ok[l] { row[i][l] } else { row[i][first] };
        }
    }
    true
}

/// Step 3's wheel commands ([`super::reference::wheel_commands`] across lanes): the rim-speed
/// commands into `ucmd`, and the rolling directions into `wh.ex`, `wh.ey`.
#[inline(always)]
fn wheel_commands_lanes<const L: usize>(
    p: &SimParams,
    gr: &Ground<L>,
    wh: &mut Wheels<L>,
    ucmd: &mut W<L>,
) {
    let (v_cmd, omega_cmd) = (&gr.v_cmd, &gr.omega_cmd);
    for i in 0..p.n_wheels as usize {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        let wvx: V<L> = map(|l| v_cmd[l] - omega_cmd[l] * yb);
        if p.steer_mode == 1 {
            let wvy: V<L> = map(|l| omega_cmd[l] * xb);
            let mag: V<L> = map(|l| (wvx[l] * wvx[l] + wvy[l] * wvy[l]).sqrt());
            // The divisions of every lane, then the selects (a vector division, not eight).
            let ex: V<L> = map(|l| wvx[l] / mag[l]);
            let ey: V<L> = map(|l| wvy[l] / mag[l]);
            for l in 0..L {
                let turn = mag[l] > 1e-4;
                wh.ex[i][l] = if turn { ex[l] } else { 1.0 };
                wh.ey[i][l] = if turn { ey[l] } else { 0.0 };
            }
            ucmd[i] = mag;
        } else {
            ucmd[i] = wvx;
        }
    }
}

/// Step 3, the motors ([`super::reference::step_3_motors`] across lanes): the exact first-order
/// lag toward `ucmd` in `wh.u`, kept in the states of the `ok` lanes.
#[inline(always)]
fn step_3_motors_lanes<const L: usize>(
    p: &SimParams,
    ucmd: &W<L>,
    wh: &mut Wheels<L>,
    st: &mut [State; L],
    ok: &[bool; L],
) {
    let n = p.n_wheels as usize;
    let lag = 1.0 - exp_approx(-p.dt / p.motor_tau_s);
    for i in 0..n {
        for l in 0..L {
            wh.u[i][l] += (ucmd[i][l].clamp(-p.max_speed_mps, p.max_speed_mps) - wh.u[i][l]) * lag;
        }
    }
    for l in 0..L {
        if ok[l] {
            for i in 0..n {
                st[l].u[i] = wh.u[i][l];
            }
        }
    }
}

/// Step 4, the normal loads with load transfer ([`super::reference::step_4_loads`] across
/// lanes), into `w`. An `ok` lane whose side, front or rear carries nothing tips over (no
/// longer `ok`).
#[inline(always)]
fn step_4_loads_lanes<const L: usize>(
    p: &SimParams,
    st: &mut [State; L],
    gr: &Ground<L>,
    ok: &mut [bool; L],
    w: &mut W<L>,
) {
    let n = p.n_wheels as usize;
    let m = p.mass_kg;
    let g = p.gravity;
    let mut left = [0.0; L];
    let mut right = [0.0; L];
    let mut front = [0.0; L];
    let mut rear = [0.0; L];
    let mut w0 = [0.0; L];
    let mut ax_eff = [0.0; L];
    let mut ay_eff = [0.0; L];
    for l in 0..L {
        w0[l] = m * g * gr.cp[l] * gr.cr[l] / n as f32;
        ax_eff[l] = g * gr.sp[l] + st[l].accel;
        ay_eff[l] = g * gr.cp[l] * gr.sr[l] + st[l].v * st[l].omega;
    }
    for i in 0..n {
        let xb = p.wheels[i][0];
        let yb = p.wheels[i][1];
        for l in 0..L {
            w[i][l] = w0[l]
                - m * p.cg_height_m * ax_eff[l] * xb / p.sum_x2
                - m * p.cg_height_m * ay_eff[l] * yb / p.sum_y2;
        }
        // The side and end sums, each in wheel order as the twin's (the wheel's place picks
        // the sum once, not per lane: a branch inside the lane loop was left there, as
        // blends of half-width vectors).
        if yb > 0.0 {
            add_to(&mut left, &w[i]);
        } else {
            add_to(&mut right, &w[i]);
        }
        if xb > 0.0 {
            add_to(&mut front, &w[i]);
        } else if xb < 0.0 {
            add_to(&mut rear, &w[i]);
        }
    }
    for l in 0..L {
        if ok[l] && (left[l] <= 0.0 || right[l] <= 0.0 || front[l] <= 0.0 || rear[l] <= 0.0) {
            st[l].status = status::TIP_OVER;
            ok[l] = false;
        }
    }
}

/// Step 5, the contact per wheel ([`super::reference::step_5_contact`] across lanes): the
/// loads' logarithms first (one vector pass), then per wheel the soil constants of its `row`
/// per lane (looked up once and broadcast where every lane has the same row, as mostly one
/// soil lies under a wheel across the lanes), and sinkage, compaction resistance, shear
/// capacity and the Janosi shape factor into `wh`.
#[inline(always)]
fn step_5_contact_lanes<const L: usize>(
    inp: &Inputs,
    w: &W<L>,
    row: &[[u32; L]; 8],
    wh: &mut Wheels<L>,
) {
    let p = inp.params;
    let n = p.n_wheels as usize;
    let d = 2.0 * p.wheel_radius_m;
    let ln_r = ln_approx(p.wheel_radius_m);
    let mut ln_w: W<L> = [[0.0; L]; 8];
    for i in 0..n {
        for l in 0..L {
            ln_w[i][l] = ln_approx(w[i][l].max(0.0).max(1e-30));
        }
    }
    for i in 0..n {
        let r0 = row[i][0];
        let (mut sink_e, mut ln_sink_c, mut sn) = ([0.0; L], [0.0; L], [0.0; L]);
        let (mut rc_c, mut bc, mut tan_phi, mut inv_k) = ([0.0; L], [0.0; L], [0.0; L], [1.0; L]);
        if row[i].iter().all(|&r| r == r0) {
            let so = &inp.soils[r0 as usize];
            (sink_e, ln_sink_c, sn) = ([so.sink_e; L], [so.ln_sink_c; L], [so.n; L]);
            (rc_c, bc, tan_phi, inv_k) = ([so.rc_c; L], [so.bc; L], [so.tan_phi; L], [so.inv_k; L]);
        } else {
            for l in 0..L {
                let so = &inp.soils[row[i][l] as usize];
                (sink_e[l], ln_sink_c[l], sn[l]) = (so.sink_e, so.ln_sink_c, so.n);
                (rc_c[l], bc[l], tan_phi[l], inv_k[l]) = (so.rc_c, so.bc, so.tan_phi, so.inv_k);
            }
        }
        for l in 0..L {
            let wi = w[i][l].max(0.0);
            let ln_z = (sink_e[l] * (ln_sink_c[l] + ln_w[i][l])).min(ln_r);
            let zs = exp_approx(ln_z);
            let len = (d * zs).sqrt().max(1e-4);
            wh.rc[i][l] = rc_c[l] * exp_approx((sn[l] + 1.0) * ln_z);
            wh.cap[i][l] = bc[l] * len + wi * tan_phi[l];
            wh.a[i][l] = len * inv_k[l];
        }
    }
}

/// Step 6, the lateral drift ([`super::reference::step_6_lateral`] across lanes, Newton masked
/// per lane): an `ok` lane whose demand passes the capacity slides (no longer `ok`). Returns
/// beta and the demand per lane; the capacities left for thrust into `wh.capx`.
#[inline(always)]
fn step_6_lateral_lanes<const L: usize>(
    p: &SimParams,
    st: &mut [State; L],
    gr: &Ground<L>,
    wh: &mut Wheels<L>,
    ok: &mut [bool; L],
) -> (V<L>, V<L>) {
    let n = p.n_wheels as usize;
    let m = p.mass_kg;
    let g = p.gravity;
    let mut f_req = [0.0; L];
    let mut need = [false; L];
    let mut f_lb = [0.0; L];
    for l in 0..L {
        f_req[l] = m * (g * gr.cp[l] * gr.sr[l] + st[l].v * st[l].omega);
        need[l] = ok[l] && f_req[l].abs() > LATERAL_MIN_N;
    }
    for i in 0..n {
        for l in 0..L {
            f_lb[l] += wh.cap[i][l] * (1.0 - 1.0 / wh.a[i][l]).max(0.0);
        }
    }
    let check: [bool; L] = mask(|l| need[l] && f_req[l].abs() > f_lb[l]);
    if check.iter().any(|&c| c) {
        let (f_cap, _) = lateral_sum_l(n, &wh.cap, &wh.a, &[1.0; L]);
        for l in 0..L {
            if check[l] && f_req[l].abs() > f_cap[l] {
                st[l].status = status::SLIDE;
                ok[l] = false;
                need[l] = false;
            }
        }
    }
    let mut beta: V<L> = map(|l| {
        if need[l] {
            st[l].beta.clamp(0.0, 1.0)
        } else {
            0.0
        }
    });
    let mut blo = [0.0; L];
    let mut bhi = [1.0; L];
    let mut done: [bool; L] = mask(|l| !need[l]);
    for _ in 0..NEWTON_ITERS {
        if done.iter().all(|&d| d) {
            break;
        }
        let (f, df) = lateral_sum_l(n, &wh.cap, &wh.a, &beta);
        let r: V<L> = map(|l| f[l] - f_req[l].abs());
        let df: V<L> = map(|l| df[l].max(1e-6));
        newton_lanes(
            &mut beta, &r, &df, &mut blo, &mut bhi, BETA_TOL, false, &mut done,
        );
    }
    for i in 0..n {
        let fy_share = janosi_l(&beta, &wh.a[i]);
        for l in 0..L {
            let cap = wh.cap[i][l];
            let fy = cap * fy_share[l];
            wh.capx[i][l] = (cap * cap - fy * fy).max(0.0).sqrt();
        }
    }
    (beta, f_req)
}

/// Step 7, the longitudinal balance and the skid-steer yaw balance
/// ([`super::reference::step_7_longitudinal`] across lanes, Newton masked per lane). Returns
/// (v, omega) per lane and leaves thrust `h` and slip `sl` at them.
#[inline(always)]
fn step_7_longitudinal_lanes<const L: usize>(
    inp: &Inputs,
    st: &[State; L],
    gr: &Ground<L>,
    wh: &Wheels<L>,
    ok: &[bool; L],
    h: &mut W<L>,
    sl: &mut W<L>,
) -> (V<L>, V<L>) {
    let p = inp.params;
    let n = p.n_wheels as usize;
    let m = p.mass_kg;
    let g = p.gravity;
    let v_n: V<L> = map(|l| st[l].v);
    let omega_n: V<L> = map(|l| st[l].omega);
    let mut omega: V<L> = if p.steer_mode == 1 {
        gr.omega_cmd
    } else {
        omega_n
    };
    let mut grav_x = [0.0; L];
    let mut amax = [0.0; L];
    for l in 0..L {
        grav_x[l] = m * g * gr.sp[l];
        amax[l] = grav_x[l].abs();
    }
    for i in 0..n {
        for l in 0..L {
            amax[l] += wh.cap[i][l] + wh.rc[i][l];
        }
    }
    let mut lo: V<L> = map(|l| v_n[l] - amax[l] / m * p.dt - 1e-4);
    let mut hi: V<L> = map(|l| v_n[l] + amax[l] / m * p.dt + 1e-4);
    let mut v = v_n;
    let mut done: [bool; L] = mask(|l| !ok[l]);
    for it in 0..=NEWTON_ITERS {
        let (gv, dgv) = long_residual_l(inp, &v, &omega, &v_n, wh, &grav_x, h, sl);
        newton_lanes(
            &mut v,
            &gv,
            &dgv,
            &mut lo,
            &mut hi,
            SPEED_TOL_MPS,
            it == NEWTON_ITERS,
            &mut done,
        );
        if done.iter().all(|&d| d) {
            break;
        }
    }
    // Skid steering: yaw balance, implicit in omega.
    if p.steer_mode == 0 {
        let mut mmax = [0.0; L];
        for i in 0..n {
            for l in 0..L {
                mmax[l] += (p.wheels[i][0].abs() + p.wheels[i][1].abs()) * wh.cap[i][l];
            }
        }
        let mut wlo: V<L> = map(|l| omega_n[l] - mmax[l] / p.yaw_inertia * p.dt - 1e-4);
        let mut whi: V<L> = map(|l| omega_n[l] + mmax[l] / p.yaw_inertia * p.dt + 1e-4);
        let mut done: [bool; L] = mask(|l| !ok[l]);
        for _ in 0..NEWTON_ITERS {
            if done.iter().all(|&d| d) {
                break;
            }
            let (gw, dgw) = yaw_residual_l(inp, &v, &omega, &omega_n, wh);
            newton_lanes(
                &mut omega,
                &gw,
                &dgw,
                &mut wlo,
                &mut whi,
                YAW_TOL_RPS,
                false,
                &mut done,
            );
        }
        long_residual_l(inp, &v, &omega, &v_n, wh, &grav_x, h, sl);
    }
    (v, omega)
}

/// Step 8, the integration, lane by lane ([`step_8_integrate`], the twin's own) for the `ok`
/// lanes: their lateral slip, pose, acceleration and what the costs need.
#[inline(always)]
fn step_8_integrate_lanes<const L: usize>(
    p: &SimParams,
    st: &mut [State; L],
    cmds: &[Option<Command>; L],
    ok: &[bool; L],
    wh: &Wheels<L>,
    beta: &V<L>,
    f_req: &V<L>,
    v: &V<L>,
    omega: &V<L>,
    h: &W<L>,
    sl: &W<L>,
) -> [Option<Physics>; L] {
    let n = p.n_wheels as usize;
    let accel_lag = accel_lag(p);
    let mut out: [Option<Physics>; L] = [None; L];
    for l in 0..L {
        let Some(c) = &cmds[l] else { continue };
        if !ok[l] {
            continue;
        }
        let s = &mut st[l];
        let v_n = s.v;
        s.beta = beta[l];
        let sgn_req = if f_req[l] < 0.0 { -1.0 } else { 1.0 };
        let mut hl = [0.0; 8];
        let mut sll = [0.0; 8];
        let mut exl = [1.0; 8];
        for i in 0..n {
            (hl[i], sll[i], exl[i]) = (h[i][l], sl[i][l], wh.ex[i][l]);
        }
        let r = Solved {
            v: v[l],
            omega: omega[l],
            beta: beta[l],
            sgn_req,
            v_n,
        };
        out[l] = Some(step_8_integrate(
            p, s, &c.att, r, &hl, &sll, &exl, accel_lag,
        ));
    }
    out
}

/// Run jobs taken from `next` on `L` lanes until none are left: a lane whose rollout ended
/// hands its state to `out` (with the job's index) and takes the next job.
#[inline(always)]
fn run_lanes<const L: usize>(
    inp: &Inputs,
    order: &[u32],
    next: &AtomicUsize,
    finished: &AtomicUsize,
    out: &mut Vec<(usize, State)>,
) {
    let jobs = inp.jobs;
    let mut st = [State::zeroed(); L];
    let mut idx = [usize::MAX; L];
    loop {
        for l in 0..L {
            if idx[l] != usize::MAX && st[l].status == status::RUNNING {
                continue;
            }
            if idx[l] != usize::MAX {
                out.push((idx[l], st[l]));
                finished.fetch_add(1, Ordering::Relaxed);
                idx[l] = usize::MAX;
            }
            let k = next.fetch_add(1, Ordering::Relaxed);
            if k < jobs.len() {
                let k = order[k] as usize;
                idx[l] = k;
                st[l] = initial_state(inp, &jobs[k]);
            }
        }
        if idx.iter().all(|&k| k == usize::MAX) {
            return;
        }
        // Before a rollout's first step, the cycles that see its start (per lane).
        for l in 0..L {
            if idx[l] != usize::MAX && st[l].step == 0 {
                sense_start(inp, &jobs[idx[l]], &mut st[l]);
            }
        }
        let live = mask(|l| idx[l] != usize::MAX && st[l].status == status::RUNNING);
        let atts = attitude_lanes(inp, &mut st, &live);
        let mut cmds: [Option<Command>; L] = [None; L];
        let mut soil = [0u32; L];
        let mut before = [[0.0; 4]; L];
        for l in 0..L {
            let Some(att) = atts[l] else { continue };
            let (s, job) = (&mut st[l], &jobs[idx[l]]);
            let (v_cmd, omega_cmd) = apply_due(inp.params, s);
            cmds[l] = Some(Command {
                att,
                v_cmd,
                omega_cmd,
            });
            soil[l] = job.soil_sample;
            before[l] = pose_of(s);
        }
        let phs = physics_lanes(inp, &soil, &mut st, &cmds);
        let mut stepped = [false; L];
        for l in 0..L {
            if let (Some(_), Some(ph)) = (&cmds[l], &phs[l]) {
                account(inp.params, &jobs[idx[l]], &mut st[l], ph, None);
                stepped[l] = st[l].status == status::RUNNING;
            }
        }
        // The cycle whose pose the step passed: the follower per lane, its body commands
        // across lanes.
        let mut sensed: [Option<[f32; 4]>; L] = [None; L];
        let mut carrot = [[0.0; 2]; L];
        let mut goal = [[0.0; 2]; L];
        for l in 0..L {
            if !stepped[l] {
                continue;
            }
            let (s, job) = (&mut st[l], &jobs[idx[l]]);
            if let Some(f) = senses_in_step(inp.params, s) {
                let pose = sensed_pose(s, &before[l], f);
                carrot[l] = sense_follow(inp, job, s, &pose);
                goal[l] = goal_of(inp, job);
                sensed[l] = Some(pose);
            }
        }
        let gains = &inp.params.gains;
        let mut body = [(0.0, 0.0, 0.0); L];
        for l in 0..L {
            let q = sensed[l].unwrap_or_default();
            body[l] = body_command(gains, [q[0], q[1], q[2]], carrot[l], goal[l]);
        }
        for l in 0..L {
            if !stepped[l] {
                continue;
            }
            let (s, job) = (&mut st[l], &jobs[idx[l]]);
            if let Some(pose) = &sensed[l] {
                let (v, w, dgoal) = body[l];
                issue(inp, job, s, pose, v, w, dgoal);
            }
            arrive_due(inp.params, s);
        }
    }
}

/// Lanes per group of the portable build (two SSE registers).
const LANES_BASE: usize = 8;

/// Lanes in one AVX2 register.
const LANES_AVX2: usize = 8;

/// Lanes in one AVX-512 register.
const LANES_AVX512: usize = 16;

/// How many registers' worth of lanes a group holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// One: for batches too small to fill every worker's wide groups twice over.
    One,
    /// Two: more independent work to overlap each lane's chains of dependent operations.
    Two,
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_lanes_avx2(
    inp: &Inputs,
    width: Width,
    order: &[u32],
    next: &AtomicUsize,
    fin: &AtomicUsize,
    out: &mut Vec<(usize, State)>,
) {
    match width {
        Width::One => run_lanes::<LANES_AVX2>(inp, order, next, fin, out),
        Width::Two => run_lanes::<{ 2 * LANES_AVX2 }>(inp, order, next, fin, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_lanes_avx512(
    inp: &Inputs,
    width: Width,
    order: &[u32],
    next: &AtomicUsize,
    fin: &AtomicUsize,
    out: &mut Vec<(usize, State)>,
) {
    match width {
        Width::One => run_lanes::<LANES_AVX512>(inp, order, next, fin, out),
        Width::Two => run_lanes::<{ 2 * LANES_AVX512 }>(inp, order, next, fin, out),
    }
}

/// The lane code [`run_batch`] runs, from the plainest up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// 8 lanes, the build's baseline (SSE4.2 on x86-64-v2).
    Portable,
    /// 8 or 16 lanes, AVX2.
    Avx2,
    /// 16 or 32 lanes, AVX-512F.
    Avx512,
}

impl Simd {
    /// The best this CPU runs.
    pub fn best() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Self::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Portable
    }

    /// [`Simd::best`], capped by `HFTA_SIMD=avx512|avx2|portable` (for comparisons).
    pub fn detect() -> Self {
        let cap = match std::env::var("HFTA_SIMD").as_deref() {
            Ok("portable") => Self::Portable,
            Ok("avx2") => Self::Avx2,
            _ => Self::Avx512,
        };
        Self::best().min(cap)
    }

    /// The lanes of a group of `width`.
    pub fn lanes(self, width: Width) -> usize {
        match (self, width) {
            (Self::Portable, _) => LANES_BASE,
            (Self::Avx2, Width::One) => LANES_AVX2,
            (Self::Avx2, Width::Two) => 2 * LANES_AVX2,
            (Self::Avx512, Width::One) => LANES_AVX512,
            (Self::Avx512, Width::Two) => 2 * LANES_AVX512,
        }
    }

    /// For reports: "avx512, 32 lanes" (a large batch's groups).
    pub fn describe(self) -> &'static str {
        match self {
            Self::Avx512 => "avx512, 32 lanes",
            Self::Avx2 => "avx2, 16 lanes",
            Self::Portable => "portable, 8 lanes",
        }
    }
}

/// What [`run_batch`] uses on this CPU, for reports.
pub fn simd_name() -> &'static str {
    Simd::detect().describe()
}

/// One worker's share: lane groups pulling jobs until there are none.
fn run_worker(
    inp: &Inputs,
    order: &[u32],
    simd: Simd,
    width: Width,
    next: &AtomicUsize,
    fin: &AtomicUsize,
) -> Vec<(usize, State)> {
    let mut out = Vec::new();
    match simd {
        // SAFETY: `run_batch_with` caps `simd` at `Simd::best()`, Avx512 only with AVX-512F.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { run_lanes_avx512(inp, width, order, next, fin, &mut out) },
        // SAFETY: `run_batch_with` caps `simd` at `Simd::best()`, Avx2 only with AVX2.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { run_lanes_avx2(inp, width, order, next, fin, &mut out) },
        _ => run_lanes::<LANES_BASE>(inp, order, next, fin, &mut out),
    }
    out
}

/// The jobs in the order the lanes take them: the longest paths first (ties in job order),
/// so that the batch's last rollouts are short ones and fewer lanes idle while they finish
/// (longest processing time first; a rollout's steps scale with its path's length).
fn longest_first(inp: &Inputs) -> Vec<u32> {
    let len_m =
        |j: &crate::rollout::kernel::types::Job| j.path_len.saturating_sub(1) as f32 * j.ds_m;
    let mut order: Vec<u32> = (0..inp.jobs.len() as u32).collect();
    order.sort_by(|&a, &b| len_m(&inp.jobs[b as usize]).total_cmp(&len_m(&inp.jobs[a as usize])));
    order
}

/// Run every job of `inp` on the lanes of one group per rayon thread, calling
/// `progress(done, total)` now and then from the calling thread. The states come back in job
/// order.
pub fn run_batch(inp: &Inputs, progress: &mut dyn FnMut(usize, usize)) -> Vec<State> {
    run_batch_with(inp, Simd::detect(), progress)
}

/// The workers a batch of `total` jobs is shared among: one per rayon thread, at most one
/// per narrowest group's worth of jobs.
fn workers_for(total: usize) -> usize {
    rayon::current_num_threads()
        .min(total.div_ceil(LANES_BASE))
        .max(1)
}

/// [`run_batch`] with the lane code `simd`, or the best this CPU runs if that is less. Its
/// groups are two registers wide where the batch fills every worker's wide group at least
/// twice over, else one (a small batch would otherwise land on one worker).
pub fn run_batch_with(
    inp: &Inputs,
    simd: Simd,
    progress: &mut dyn FnMut(usize, usize),
) -> Vec<State> {
    let simd = simd.min(Simd::best());
    let total = inp.jobs.len();
    let width = if total >= 2 * workers_for(total) * simd.lanes(Width::Two) {
        Width::Two
    } else {
        Width::One
    };
    run_batch_grouped(inp, simd, width, progress)
}

/// [`run_batch_with`] in groups of `width` (the tests run both).
pub fn run_batch_grouped(
    inp: &Inputs,
    simd: Simd,
    width: Width,
    progress: &mut dyn FnMut(usize, usize),
) -> Vec<State> {
    use rayon::prelude::*;
    let simd = simd.min(Simd::best());
    let total = inp.jobs.len();
    let order = longest_first(inp);
    let next = AtomicUsize::new(0);
    let fin = AtomicUsize::new(0);
    let workers = workers_for(total);
    let parts: Vec<Vec<(usize, State)>> = if rayon::current_thread_index().is_some() {
        // Called from inside the pool: no waiting thread beside it (that would hold a worker).
        (0..workers)
            .into_par_iter()
            .map(|_| run_worker(inp, &order, simd, width, &next, &fin))
            .collect()
    } else {
        std::thread::scope(|scope| {
            let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
            let (order, next, fin) = (&order, &next, &fin);
            let run = scope.spawn(move || {
                let parts = (0..workers)
                    .into_par_iter()
                    .map(|_| run_worker(inp, order, simd, width, next, fin))
                    .collect();
                // Wakes the caller at once (a plain poll would add up to its period to the run).
                let _ = done_tx.send(());
                parts
            });
            let tick = std::time::Duration::from_millis(25);
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = done_rx.recv_timeout(tick) {
                progress(fin.load(Ordering::Relaxed), total);
            }
            run.join().expect("a rollout worker panicked")
        })
    };
    let mut states = vec![State::zeroed(); total];
    for (k, s) in parts.into_iter().flatten() {
        states[k] = s;
    }
    progress(total, total);
    states
}

#[cfg(test)]
mod tests {
    use super::{Simd, Width};

    /// The report's lane count is the one a large batch's groups run.
    #[test]
    fn describe_names_the_wide_groups_lanes() {
        for simd in [Simd::Portable, Simd::Avx2, Simd::Avx512] {
            let want = format!(", {} lanes", simd.lanes(Width::Two));
            assert!(
                simd.describe().ends_with(&want),
                "{simd:?}: {}",
                simd.describe()
            );
        }
    }
}
