// SWS-1 rollouts: one invocation drives one rollout (candidate x soil sample) for a chunk of
// steps. Each section below is the twin of one Rust file, with the same function names and the
// same order of operations, in the order the Rust layers build on each other:
//
//   types      src/rollout/kernel/types.rs     status codes, SimParams (its nested Gains:
//                                              src/control/follower.rs), Job, State; Soil is
//                                              src/rollout/kernel/wheel.rs's SoilGpu; bindings
//   approx     src/kernel_math/approx.rs       exp_approx, ln_approx, sin_cos_approx, atan2_approx
//   wheel      src/rollout/kernel/wheel.rs     janosi, janosi_d, janosi_both, slip
//   follower   src/control/follower.rs         wrap_angle, seg_dist, radius, follow, body_command,
//                                              arrived; src/control/timing.rs's Timing::cycle_at,
//                                              sensed_at, lands_at
//   reference  src/rollout/cpu/reference.rs    height_at ... newton_update, attitude, physics
//                                              (step_3_motors .. step_8_integrate), the command,
//                                              wheel_commands, account, step
//   entry      src/rollout/gpu/mod.rs          main: the twin's run_job, a chunk of steps per
//                                              dispatch
//
// Structs are checked field by field against the Rust ones (tests/wgsl_layout.rs), constants
// against theirs (the mirrored-constant test in src/rollout/kernel/types.rs).

// ==== types: src/rollout/kernel/types.rs ======================================================

// Invocations per workgroup of `main` (src/rollout/gpu/shader.rs `WORKGROUP`).
const WORKGROUP: u32 = 64u;

// types.rs `status`.
const RUNNING: u32 = 0u;
const REACHED: u32 = 1u;
const STUCK: u32 = 2u;
const TIP_OVER: u32 = 3u;
const SLIDE: u32 = 4u;
const OBSTACLE: u32 = 5u;
const OFF_MAP: u32 = 6u;
const TIMEOUT: u32 = 7u;
const RUNAWAY: u32 = 8u;
// types.rs `OBSTACLE_CELL`.
const OBSTACLE_CELL: u32 = 0xFFFFFFFFu;

// src/control/follower.rs `Gains`, nested in SimParams: 48 bytes at offset 96, since a struct
// member of a uniform struct starts on, and spans, a multiple of 16.
struct Gains {
    carrot_radius_m: f32,
    adaptive_alpha_s: f32,
    carrot_min_m: f32,
    carrot_max_m: f32,
    heading_gain: f32,
    slow_angle_rad: f32,
    cruise_speed_mps: f32,
    goal_tol_m: f32,
    max_yaw_rate_rps: f32,
    search_window: u32,
    _pad0: u32,
    _pad1: u32,
}

// The rover's wheel count, set per pipeline (`GpuContext::pipeline_for`): every per-wheel
// loop is bounded by it, so a compiler sees a constant trip count and can unroll the loops and
// keep the per-wheel arrays in registers. It equals `p.n_wheels`, which the shader never reads.
override N_WHEELS: u32 = 4u;

// types.rs `SimParams`.
struct SimParams {
    nx: u32,
    ny: u32,
    n_classes: u32,
    n_wheels: u32,
    origin_x: f32,
    origin_y: f32,
    cell_m: f32,
    dt: f32,
    mass_kg: f32,
    gravity: f32,
    cg_height_m: f32,
    yaw_inertia: f32,
    wheel_radius_m: f32,
    wheel_width_m: f32,
    max_speed_mps: f32,
    motor_tau_s: f32,
    steer_mode: u32,
    sum_x2: f32,
    sum_y2: f32,
    stuck_window_steps: u32,
    stuck_min_progress_m: f32,
    inv_cell: f32,
    period_steps: f32,
    sense_latency_steps: f32,
    command_latency_steps: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    gains: Gains,
    wheels: array<vec4<f32>, 8>,
}

// src/rollout/kernel/wheel.rs `SoilGpu`; types.rs `Job`, `State`; src/rollout/gpu/mod.rs's
// chunk uniform.
struct Soil {
    n: f32,
    k_c: f32,
    k_phi: f32,
    c_pa: f32,
    tan_phi: f32,
    k_shear_m: f32,
    ln_sink_c: f32,
    sink_e: f32,
    rc_c: f32,
    inv_k: f32,
    bc: f32,
    _pad0: f32,
}

struct Job {
    path_start: u32,
    path_len: u32,
    soil_sample: u32,
    max_steps: u32,
    ds_m: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

struct State {
    x: f32,
    y: f32,
    yaw: f32,
    v: f32,
    v_y: f32,
    omega: f32,
    t: f32,
    energy_j: f32,
    path_error_ms: f32,
    slip_time: f32,
    slip_dist_m: f32,
    dist_m: f32,
    beta: f32,
    accel: f32,
    checkpoint_m: f32,
    peak_power_w: f32,
    wp: u32,
    step: u32,
    status: u32,
    n_sensed: u32,
    u: array<f32, 8>,
    n_applied: u32,
    err_m: f32,
    progress_m: f32,
    v_cmd: f32,
    omega_cmd: f32,
    overspeed_steps: u32,
    arriving: u32,
    _pad0: u32,
    queue_v: array<f32, 8>,
    queue_omega: array<f32, 8>,
}

// types.rs `Totals`: what the host reads back of a finished rollout.
struct Totals {
    status: u32,
    t: f32,
    energy_j: f32,
    path_error_ms: f32,
    slip_time: f32,
    slip_dist_m: f32,
    dist_m: f32,
    step: u32,
    peak_power_w: f32,
}

struct Chunk {
    n_jobs: u32,
    steps: u32,
    _pad0: u32,
    _pad1: u32,
}

// The rollouts still running, compacted on the device between chunks (src/rollout/gpu/mod.rs):
// `main` reads list `parity` (its first `count[parity]` entries, one invocation each) and
// appends the rollouts still running after its chunk to the other list; `next` sizes the
// following indirect dispatch from that count, empties the list just read and flips `parity`.
// Each list holds `chunk.n_jobs` entries.
struct Live {
    count: array<atomic<u32>, 2>,
    parity: u32,
    _pad: u32,
    list: array<u32>,
}

// The bindings, in the order of src/rollout/gpu/mod.rs's bind group (the twin's `Inputs`).
@group(0) @binding(0) var<uniform> p: SimParams;
@group(0) @binding(1) var<storage, read> heights: array<f32>;
@group(0) @binding(2) var<storage, read> cells: array<u32>;
@group(0) @binding(3) var<storage, read> soils: array<Soil>;
@group(0) @binding(4) var<storage, read> points: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read> jobs: array<Job>;
@group(0) @binding(6) var<storage, read_write> states: array<State>;
@group(0) @binding(7) var<uniform> chunk: Chunk;
@group(0) @binding(8) var<storage, read_write> live: Live;
@group(0) @binding(9) var<storage, read_write> totals: array<Totals>;
// `next` only (its own bind group): the workgroup count of the following dispatch.
@group(0) @binding(10) var<storage, read_write> next_args: array<u32, 3>;

// ==== approx: src/kernel_math/approx.rs ======================================================

// The range reductions' constants: std's (LOG2_E, PI, TAU, SQRT_2, FRAC_2_PI) and approx.rs's
// (ln 2 and pi/2 in parts).
const LOG2_E: f32 = 1.442695;
const PI: f32 = 3.1415927;
const TAU: f32 = 6.2831855;
const LN2_HI: f32 = 0.69314575;
const LN2_LO: f32 = 1.4286068e-6;
const SQRT_2: f32 = 1.4142135;
const FRAC_2_PI: f32 = 0.63661975;
const PIO2_1: f32 = 1.5703125;
const PIO2_2: f32 = 4.837513e-4;
const PIO2_3: f32 = 7.5497899e-8;

// approx.rs `exp_approx`: 2^i 2^f and a degree-6 polynomial.
fn exp_approx(x: f32) -> f32 {
    // [-87, 88]: 2^i stays a normal float (the CPU twin explains).
    let t = clamp(x, -87.0, 88.0) * LOG2_E;
    let i = floor(t + 0.5);
    let f = t - i;
    let q = 1.0
        + f * (0.6931472
            + f * (0.2402265 + f * (0.05550411 + f * (0.009618129 + f * (0.0013333558 + f * 0.0001540353)))));
    return q * bitcast<f32>(u32(i32(i) + 127) << 23u);
}

// approx.rs `ln_approx`.
// ln(x) for positive normal x: 2^e m, m in [sqrt(1/2), sqrt(2)), 2 atanh((m-1)/(m+1)) by its
// series, e ln 2 in two parts (the CPU twin's `ln_approx`, operation for operation).
fn ln_approx(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    let m0 = bitcast<f32>((bits & 0x007FFFFFu) | 0x3F800000u);
    let e0 = i32((bits >> 23u) & 0xFFu) - 127;
    let big = m0 > SQRT_2;
    let m = select(m0, 0.5 * m0, big);
    let e = f32(select(e0, e0 + 1, big));
    let s = (m - 1.0) / (m + 1.0);
    let z = s * s;
    let series = 2.0 * s * (1.0 + z * (1.0 / 3.0 + z * (0.2 + z * (1.0 / 7.0 + z * (1.0 / 9.0)))));
    return e * LN2_HI + (e * LN2_LO + series);
}

// (sin a, cos a): a = q pi/2 + r, pi/2 in three parts, Cephes polynomials, the quadrant by
// selects (the CPU twin's `sin_cos_approx`).
fn sin_cos_approx(a: f32) -> vec2<f32> {
    let q = floor(a * FRAC_2_PI + 0.5);
    let r = ((a - q * PIO2_1) - q * PIO2_2) - q * PIO2_3;
    let z = r * r;
    let sin_r = r + r * z * (-1.6666655e-1 + z * (8.332161e-3 + z * -1.9515296e-4));
    let cos_r = 1.0 - 0.5 * z + z * z * (4.1666646e-2 + z * (-1.3887316e-3 + z * 2.4433157e-5));
    let quadrant = u32(i32(q) + 64) & 3u;
    let sc = select(vec2<f32>(sin_r, cos_r), vec2<f32>(cos_r, -sin_r), (quadrant & 1u) == 1u);
    return select(sc, -sc, (quadrant & 2u) == 2u);
}

// approx.rs `atan2_approx` (the follower's heading error).
// atan2(y, x) to ~2e-7 rad, the same arithmetic as the CPU twin's `atan2_approx` (Cephes atanf
// polynomial after an octant and a tan(pi/8) reduction); atan2(0, 0) = 0.
fn atan2_approx(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let hi = max(ax, ay);
    let lo = min(ax, ay);
    var a = 0.0;
    if hi > 0.0 {
        a = lo / hi;
    }
    let reduce = a > 0.41421357;
    var t = a;
    if reduce {
        t = (a - 1.0) / (a + 1.0);
    }
    let z = t * t;
    var r = (((0.080537445 * z - 0.13877686) * z + 0.1997771) * z - 0.3333295) * z * t + t;
    if reduce {
        r = r + 0.7853982;
    }
    if ay > ax {
        r = 1.5707964 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 {
        r = -r;
    }
    return r;
}

// ==== wheel: src/rollout/kernel/wheel.rs =====================================================

// wheel.rs `SERIES_BELOW`: the Janosi terms switch to their Taylor series below a x = 0.1.
const SERIES_BELOW: f32 = 0.1;

// wheel.rs `janosi`, `janosi_d`, `janosi_both`, `slip`.
fn janosi(x: f32, a: f32) -> f32 {
    let ax = a * x;
    if ax < SERIES_BELOW {
        return ax * (0.5 - ax * (1.0 / 6.0 - ax * (1.0 / 24.0 - ax / 120.0)));
    }
    return 1.0 - (1.0 - exp_approx(-ax)) / ax;
}

fn janosi_d(x: f32, a: f32) -> f32 {
    let ax = a * x;
    if ax < SERIES_BELOW {
        return a * (0.5 - ax * (1.0 / 3.0 - ax * (1.0 / 8.0 - ax / 30.0)));
    }
    let e = exp_approx(-ax);
    return a * (1.0 - e - ax * e) / (ax * ax);
}

fn janosi_both(x: f32, a: f32) -> vec2<f32> {
    let ax = a * x;
    if ax < SERIES_BELOW {
        return vec2<f32>(janosi(x, a), janosi_d(x, a));
    }
    let e = exp_approx(-ax);
    let inv = 1.0 / ax;
    return vec2<f32>(1.0 - (1.0 - e) * inv, a * (1.0 - e - ax * e) * inv * inv);
}

// (s, ds/dvg)
fn slip(u: f32, vg: f32) -> vec2<f32> {
    let eps = 1e-3;
    let au = abs(u);
    let av = abs(vg);
    let inv = 1.0 / max(max(au, av), eps);
    var r = vec2<f32>((u - vg) * inv, -inv);
    if !(au >= av || av < eps) {
        r.y = -u * inv * inv * sign(vg);
    }
    if r.x > 1.0 {
        return vec2<f32>(1.0, 0.0);
    }
    if r.x < -1.0 {
        return vec2<f32>(-1.0, 0.0);
    }
    return r;
}

// ==== follower: src/control/follower.rs =======================================================

// The follower's loop sizes (src/kernel_math/mod.rs `COMMAND_QUEUE`, `NEAR_WINDOW`).
const NEAR_WINDOW: u32 = 4u;
const COMMAND_QUEUE: u32 = 8u;

// follower.rs `wrap_angle`, `seg_dist`.
fn wrap_angle(a: f32) -> f32 {
    return a - TAU * floor((a + PI) / TAU);
}

// (distance, t)
fn seg_dist(q: vec2<f32>, a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let dx = b.x - a.x;
    let dy = b.y - a.y;
    let l2 = max(dx * dx + dy * dy, 1e-12);
    let t = ((q.x - a.x) * dx + (q.y - a.y) * dy) / l2;
    let tc = clamp(t, 0.0, 1.0);
    let px = a.x + dx * tc - q.x;
    let py = a.y + dy * tc - q.y;
    return vec2<f32>(sqrt(px * px + py * py), t);
}

// The job's path point k (follower.rs takes the path as a slice: here it is the invocation's
// job's, in `points`).
fn pt(k: u32) -> vec2<f32> {
    return points[job.path_start + k];
}

// follower.rs `radius`: fixed (eq. 5), or adaptive r = alpha |v| clamped (eq. 6).
fn radius(g: Gains, speed_mps: f32) -> f32 {
    if g.adaptive_alpha_s > 0.0 {
        return clamp(g.adaptive_alpha_s * abs(speed_mps), g.carrot_min_m, g.carrot_max_m);
    }
    return g.carrot_radius_m;
}

// follower.rs `Follow`.
struct Follow {
    carrot: vec2<f32>,
    path_err_m: f32,
    progress_m: f32,
}

// follower.rs `follow` from `q` on the job's path (spacing job.ds_m), the last achieved
// waypoint in s.wp: advance it, the path error (eq. 1), the carrot (eq. 5).
fn follow(g: Gains, q: vec2<f32>, radius: f32) -> Follow {
    let nseg = job.path_len - 1u;
    let near = min(s.wp + NEAR_WINDOW, nseg - 1u);
    var best = 3.4e38;
    var best_k = s.wp;
    for (var k = s.wp; k <= near; k++) {
        let d = seg_dist(q, pt(k), pt(k + 1u)).x;
        if d < best - 1e-4 {
            best = d;
            best_k = k;
        }
    }
    s.wp = best_k;
    let last = min(s.wp + g.search_window, nseg - 1u);
    var k0 = 0u;
    if s.wp > 0u {
        k0 = s.wp - 1u;
    }
    let k1 = min(s.wp + 1u, nseg - 1u);
    var err = 3.4e38;
    for (var k = k0; k <= k1; k++) {
        err = min(err, seg_dist(q, pt(k), pt(k + 1u)).x);
    }
    let t_wp = seg_dist(q, pt(s.wp), pt(s.wp + 1u)).y;
    let progress = (f32(s.wp) + clamp(t_wp, 0.0, 1.0)) * job.ds_m;
    let goal = pt(nseg);
    var carrot = pt(min(s.wp + 1u, nseg));
    var found = false;
    let r2 = radius * radius;
    for (var k = s.wp; k <= last && !found; k++) {
        let a = pt(k);
        let b = pt(k + 1u);
        let fx = a.x - q.x;
        let fy = a.y - q.y;
        let dx = b.x - a.x;
        let dy = b.y - a.y;
        let qa = dx * dx + dy * dy;
        let qb = 2.0 * (fx * dx + fy * dy);
        let qc = fx * fx + fy * fy - r2;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 && qa > 1e-12 {
            let t = (-qb + sqrt(disc)) / (2.0 * qa);
            if t >= 0.0 && t <= 1.0 {
                carrot = vec2<f32>(a.x + dx * t, a.y + dy * t);
                found = true;
            }
        }
    }
    let gx = goal.x - q.x;
    let gy = goal.y - q.y;
    if !found && s.wp + g.search_window >= nseg && gx * gx + gy * gy <= r2 {
        carrot = goal;
    }
    return Follow(carrot, err, progress);
}

// follower.rs `body_command`: (v_cmd, omega_cmd, distance to the goal).
fn body_command(g: Gains, pose: vec3<f32>, carrot: vec2<f32>, goal: vec2<f32>) -> vec3<f32> {
    let herr = wrap_angle(atan2_approx(carrot.y - pose.y, carrot.x - pose.x) - pose.z);
    let omega_cmd = clamp(g.heading_gain * herr, -g.max_yaw_rate_rps, g.max_yaw_rate_rps);
    let gx = goal.x - pose.x;
    let gy = goal.y - pose.y;
    let dgoal = sqrt(gx * gx + gy * gy);
    let v_cmd = g.cruise_speed_mps
        * clamp(1.0 - abs(herr) / g.slow_angle_rad, 0.0, 1.0)
        * clamp(dgoal / (3.0 * g.goal_tol_m), 0.3, 1.0);
    return vec3<f32>(v_cmd, omega_cmd, dgoal);
}

// follower.rs `arrived`: the last achieved waypoint on the last segment, and the goal within
// goal_tol_m or passed (beyond it along the last segment, within the carrot radius of its
// line). The job's path is `pt`'s.
fn arrived(g: Gains, wp: u32, q: vec2<f32>, radius_m: f32, dgoal_m: f32) -> bool {
    let n = job.path_len;
    if wp + 2u < n {
        return false;
    }
    let a = pt(n - 2u);
    let b = pt(n - 1u);
    let dx = b.x - a.x;
    let dy = b.y - a.y;
    let px = q.x - b.x;
    let py = q.y - b.y;
    let along = px * dx + py * dy;
    let across = px * dy - py * dx;
    let passed = along >= 0.0 && across * across <= radius_m * radius_m * (dx * dx + dy * dy);
    return dgoal_m < g.goal_tol_m || passed;
}

// timing.rs `Timing::cycle_at`, `sensed_at`, `lands_at`: the instants, in steps, cycle n runs,
// of the pose it sees, and its command reaching the motors.
fn cycle_at(period_steps: f32, n: u32) -> f32 {
    return f32(n) * period_steps;
}

fn sensed_at(period_steps: f32, sense_latency_steps: f32, n: u32) -> f32 {
    return f32(n) * period_steps - sense_latency_steps;
}

fn lands_at(period_steps: f32, command_latency_steps: f32, n: u32) -> f32 {
    return f32(n) * period_steps + command_latency_steps;
}

// ==== reference: src/rollout/cpu/reference.rs =================================================

// reference.rs's constants: the off-map cell, the Newton solves, the smooth sign.
const OFF_MAP_CELL: u32 = 0xFFFFFFFEu;
const NEWTON_ITERS: u32 = 3u;
const LATERAL_MIN_N: f32 = 1e-3;
const SPEED_TOL_MPS: f32 = 1e-6;
const BETA_TOL: f32 = 1e-6;
const YAW_TOL_RPS: f32 = 1e-6;
const ACCEL_TAU_S: f32 = 0.2;
const V_EPS: f32 = 0.01;

// Per-invocation working state (the twin passes these as arguments and returns them).
var<private> s: State;
var<private> job: Job;
var<private> ex: array<f32, 8>;
var<private> ey: array<f32, 8>;
var<private> capx: array<f32, 8>;
var<private> cap: array<f32, 8>;
var<private> aa: array<f32, 8>;
var<private> rc: array<f32, 8>;
var<private> hh: array<f32, 8>;
var<private> sl: array<f32, 8>;
var<private> uc: array<f32, 8>;
var<private> ww: array<f32, 8>;
var<private> cls: array<u32, 8>;
// The twin's `Attitude`: cos pitch, sin pitch, cos roll, sin roll; (sin, cos) of the heading.
var<private> att: vec4<f32>;
var<private> heading: vec2<f32>;
// The twin's `Physics`: power, mean |slip|, mean rim speed.
var<private> ph: vec3<f32>;
// The step's body commands (v, omega), `apply_due`'s.
var<private> cmd: vec2<f32>;

// reference.rs `height_at`.
fn height_at(x: f32, y: f32) -> f32 {
    let fx = clamp((x - p.origin_x) * p.inv_cell - 0.5, 0.0, f32(p.nx - 1u));
    let fy = clamp((y - p.origin_y) * p.inv_cell - 0.5, 0.0, f32(p.ny - 1u));
    let i0 = min(u32(fx), p.nx - 2u);
    let j0 = min(u32(fy), p.ny - 2u);
    let tx = fx - f32(i0);
    let ty = fy - f32(j0);
    let k = j0 * p.nx + i0;
    let a = heights[k];
    let b = heights[k + 1u];
    let c = heights[k + p.nx];
    let d = heights[k + p.nx + 1u];
    let ab = a + (b - a) * tx;
    let cd = c + (d - c) * tx;
    return ab + (cd - ab) * ty;
}

// reference.rs `cell_at`: soil class, OBSTACLE_CELL, or OFF_MAP_CELL off the map.
fn cell_at(x: f32, y: f32) -> u32 {
    let fx = (x - p.origin_x) * p.inv_cell;
    let fy = (y - p.origin_y) * p.inv_cell;
    if !(fx >= 0.0 && fy >= 0.0 && fx < f32(p.nx) && fy < f32(p.ny)) {
        return OFF_MAP_CELL;
    }
    return cells[u32(fy) * p.nx + u32(fx)];
}

// reference.rs `lateral_sum`, `long_residual`, `yaw_residual`, `newton_update`.
// (f, df)
fn lateral_sum(n: u32, beta: f32) -> vec2<f32> {
    var f = 0.0;
    var df = 0.0;
    for (var i = 0u; i < n; i++) {
        let j = janosi_both(beta, aa[i]);
        f += cap[i] * j.x;
        df += cap[i] * j.y;
    }
    return vec2<f32>(f, df);
}

// (G, G'); writes hh and sl.
fn long_residual(n: u32, v: f32, omega: f32, v_n: f32, grav_x: f32) -> vec2<f32> {
    var f = -grav_x;
    var df = 0.0;
    let rn = 1.0 / sqrt(v * v + V_EPS * V_EPS);
    let sat = v * rn;
    let dsat = V_EPS * V_EPS * rn * rn * rn;
    for (var i = 0u; i < n; i++) {
        let xb = p.wheels[i].x;
        let yb = p.wheels[i].y;
        let vg = (v - omega * yb) * ex[i] + omega * xb * ey[i];
        let sd = slip(s.u[i], vg);
        let x = abs(sd.x);
        let j = janosi_both(x, aa[i]);
        var hi = capx[i] * j.x;
        if sd.x < 0.0 {
            hi = -hi;
        }
        let dh = capx[i] * j.y * sd.y * ex[i];
        hh[i] = hi;
        sl[i] = sd.x;
        f += ex[i] * (hi - rc[i] * sat);
        df += ex[i] * (dh - rc[i] * dsat);
    }
    let g = p.mass_kg * (v - v_n) / p.dt - f;
    let dg = p.mass_kg / p.dt - df;
    return vec2<f32>(g, dg);
}

fn yaw_residual(n: u32, v: f32, omega: f32, omega_n: f32) -> vec2<f32> {
    var m = 0.0;
    var dm = 0.0;
    for (var i = 0u; i < n; i++) {
        let xb = p.wheels[i].x;
        let yb = p.wheels[i].y;
        let vg = v - omega * yb;
        let sd = slip(s.u[i], vg);
        let x = abs(sd.x);
        let j = janosi_both(x, aa[i]);
        var hi = capx[i] * j.x;
        if sd.x < 0.0 {
            hi = -hi;
        }
        let dh = capx[i] * j.y * sd.y * (-yb);
        m += -yb * hi;
        dm += -yb * dh;
        let vlat = omega * xb;
        let den = max(max(abs(vg), abs(vlat)), 1e-3);
        let beta = abs(vlat) / den;
        let jl = janosi_both(beta, aa[i]);
        var sgn = 1.0;
        if omega < 0.0 {
            sgn = -1.0;
        }
        m -= abs(xb) * cap[i] * jl.x * sgn;
        if abs(vlat) < den {
            dm -= abs(xb) * abs(xb) * cap[i] * jl.y / den;
        }
    }
    let g = p.yaw_inertia * (omega - omega_n) / p.dt - m;
    let dg = p.yaw_inertia / p.dt - dm;
    return vec2<f32>(g, dg);
}

// One safeguarded Newton update; returns (x, lo, hi).
fn newton_update(x: f32, g: f32, dg: f32, lo_in: f32, hi_in: f32) -> vec3<f32> {
    var lo = lo_in;
    var hi = hi_in;
    if g > 0.0 {
        hi = x;
    } else {
        lo = x;
    }
    let xn = x - g / dg;
    if xn >= lo && xn <= hi {
        return vec3<f32>(xn, lo, hi);
    }
    return vec3<f32>(0.5 * (lo + hi), lo, hi);
}

// reference.rs `attitude`, model step 1: wheel positions, heights, soils and attitude into `cls`,
// `att` and `heading`; false on a stop.
fn attitude() -> bool {
    let n = N_WHEELS;
    let sc = sin_cos_approx(s.yaw);
    let cy = sc.y;
    let sy = sc.x;
    let c0 = cell_at(s.x, s.y);
    if c0 == OFF_MAP_CELL {
        s.status = OFF_MAP;
        return false;
    }
    if c0 == OBSTACLE_CELL {
        s.status = OBSTACLE;
        return false;
    }
    var z: array<f32, 8>;
    // No return from inside the loop: the stop is recorded and acted on after it.
    var stop = RUNNING;
    for (var i = 0u; i < n; i++) {
        let xb = p.wheels[i].x;
        let yb = p.wheels[i].y;
        let wx = s.x + cy * xb - sy * yb;
        let wy = s.y + sy * xb + cy * yb;
        let c = cell_at(wx, wy);
        if c == OFF_MAP_CELL && stop == RUNNING {
            stop = OFF_MAP;
        }
        if c == OBSTACLE_CELL && stop == RUNNING {
            stop = OBSTACLE;
        }
        cls[i] = min(c, p.n_classes - 1u);
        z[i] = height_at(wx, wy);
    }
    if stop != RUNNING {
        s.status = stop;
        return false;
    }
    var slope_x = 0.0;
    var slope_y = 0.0;
    for (var i = 0u; i < n; i++) {
        slope_x += p.wheels[i].z * z[i];
        slope_y += p.wheels[i].w * z[i];
    }
    let cp = 1.0 / sqrt(1.0 + slope_x * slope_x);
    let cn = 1.0 / sqrt(1.0 + slope_x * slope_x + slope_y * slope_y);
    att = vec4<f32>(cp, slope_x * cp, cn / cp, slope_y * cn);
    heading = sc;
    return true;
}

// reference.rs `physics`: model steps 3-8 after the wheel commands in `uc`, `ex`, `ey`. Writes
// `ph`; false on a stop.
fn physics(omega_cmd: f32) -> bool {
    step_3_motors();
    if !step_4_loads() {
        return false;
    }
    step_5_contact();
    let lat = step_6_lateral();
    if s.status != RUNNING {
        return false;
    }
    let v_n = s.v;
    let vw = step_7_longitudinal(omega_cmd);
    step_8_integrate(vw.x, vw.y, lat.x, lat.y, v_n);
    return true;
}

// reference.rs `step_3_motors`, model step 3: u += (u_cmd - u)(1 - exp(-dt/tau)), the command
// clamped to the rim-speed limit.
fn step_3_motors() {
    let lag = 1.0 - exp_approx(-p.dt / p.motor_tau_s);
    for (var i = 0u; i < N_WHEELS; i++) {
        s.u[i] += (clamp(uc[i], -p.max_speed_mps, p.max_speed_mps) - s.u[i]) * lag;
    }
}

// reference.rs `step_4_loads`, model step 4: W_i = m g cos(pitch) cos(roll) / N plus the load
// transfer of pitch and acceleration (over sum x_i^2) and of roll and centripetal acceleration
// (over sum y_i^2), into `ww`; false (tip-over) when a side, the front or the rear has no load.
fn step_4_loads() -> bool {
    let n = N_WHEELS;
    let cp = att.x;
    let sp = att.y;
    let cr = att.z;
    let sr = att.w;
    let m = p.mass_kg;
    let g = p.gravity;
    let w0 = m * g * cp * cr / f32(n);
    let ax_eff = g * sp + s.accel;
    let ay_eff = g * cp * sr + s.v * s.omega;
    var left = 0.0;
    var right = 0.0;
    var front = 0.0;
    var rear = 0.0;
    for (var i = 0u; i < n; i++) {
        let xb = p.wheels[i].x;
        let yb = p.wheels[i].y;
        ww[i] = w0 - m * p.cg_height_m * ax_eff * xb / p.sum_x2 - m * p.cg_height_m * ay_eff * yb / p.sum_y2;
        if yb > 0.0 {
            left += ww[i];
        } else {
            right += ww[i];
        }
        if xb > 0.0 {
            front += ww[i];
        } else if xb < 0.0 {
            rear += ww[i];
        }
    }
    if left <= 0.0 || right <= 0.0 || front <= 0.0 || rear <= 0.0 {
        s.status = TIP_OVER;
        return false;
    }
    return true;
}

// reference.rs `step_5_contact`, model step 5: Bekker sinkage (Wong eq. 2.47) capped at the
// radius, compaction resistance (Wong eq. 2.48), contact length sqrt(D z), Mohr-Coulomb shear
// capacity, into `rc`, `cap`, `aa` (L/K).
fn step_5_contact() {
    let d = 2.0 * p.wheel_radius_m;
    let ln_r = ln_approx(p.wheel_radius_m);
    for (var i = 0u; i < N_WHEELS; i++) {
        let soil = soils[job.soil_sample * p.n_classes + cls[i]];
        let wi = max(ww[i], 0.0);
        let ln_z = min(soil.sink_e * (soil.ln_sink_c + ln_approx(max(wi, 1e-30))), ln_r);
        let zs = exp_approx(ln_z);
        let l = max(sqrt(d * zs), 1e-4);
        rc[i] = soil.rc_c * exp_approx((soil.n + 1.0) * ln_z);
        cap[i] = soil.bc * l + wi * soil.tan_phi;
        aa[i] = l * soil.inv_k;
    }
}

// reference.rs `step_6_lateral`, model step 6: the lateral demand m (g cp sin(roll) + v omega)
// against the wheels' Janosi lateral shear at slip beta (safeguarded Newton), a slide beyond
// the capacity at beta = 1; the capacity left for thrust into `capx`. Sets s.beta; returns
// (beta, sign of the demand), s.status SLIDE on a stop.
fn step_6_lateral() -> vec2<f32> {
    let n = N_WHEELS;
    let f_req = p.mass_kg * (p.gravity * att.x * att.w + s.v * s.omega);
    var beta = 0.0;
    if abs(f_req) > LATERAL_MIN_N {
        var f_lb = 0.0;
        for (var i = 0u; i < n; i++) {
            f_lb += cap[i] * max(1.0 - 1.0 / aa[i], 0.0);
        }
        if abs(f_req) > f_lb {
            let f_cap = lateral_sum(n, 1.0).x;
            if abs(f_req) > f_cap {
                s.status = SLIDE;
                return vec2<f32>(0.0, 1.0);
            }
        }
        beta = clamp(s.beta, 0.0, 1.0);
        var blo = 0.0;
        var bhi = 1.0;
        var more = true;
        for (var it = 0u; it < NEWTON_ITERS && more; it++) {
            let fd = lateral_sum(n, beta);
            let df = max(fd.y, 1e-6);
            if abs((fd.x - abs(f_req)) / df) < BETA_TOL {
                more = false;
            } else {
                let r = newton_update(beta, fd.x - abs(f_req), df, blo, bhi);
                beta = r.x;
                blo = r.y;
                bhi = r.z;
            }
        }
    }
    s.beta = beta;
    for (var i = 0u; i < n; i++) {
        let fy = cap[i] * janosi(beta, aa[i]);
        capx[i] = sqrt(max(cap[i] * cap[i] - fy * fy, 0.0));
    }
    var sgn_req = 1.0;
    if f_req < 0.0 {
        sgn_req = -1.0;
    }
    return vec2<f32>(beta, sgn_req);
}

// reference.rs `step_7_longitudinal`, model step 7: m (v - v_n)/dt = sum (H_i - R_c,i sgn v)
// - m g sin(pitch), implicit in v (safeguarded Newton); skid steer adds the yaw balance implicit
// in omega and the thrusts at the new yaw rate. Returns (v, omega); thrust and slip in `hh`,
// `sl`.
fn step_7_longitudinal(omega_cmd: f32) -> vec2<f32> {
    let n = N_WHEELS;
    let m = p.mass_kg;
    var omega = s.omega;
    if p.steer_mode == 1u {
        omega = omega_cmd;
    }
    let grav_x = m * p.gravity * att.y;
    var amax = abs(grav_x);
    for (var i = 0u; i < n; i++) {
        amax += cap[i] + rc[i];
    }
    let v_n = s.v;
    var lo = v_n - amax / m * p.dt - 1e-4;
    var hi = v_n + amax / m * p.dt + 1e-4;
    var v = v_n;
    var more = true;
    for (var it = 0u; it <= NEWTON_ITERS && more; it++) {
        let gd = long_residual(n, v, omega, v_n, grav_x);
        if it == NEWTON_ITERS || abs(gd.x / gd.y) < SPEED_TOL_MPS {
            more = false;
        } else {
            let r = newton_update(v, gd.x, gd.y, lo, hi);
            v = r.x;
            lo = r.y;
            hi = r.z;
        }
    }
    if p.steer_mode == 0u {
        var mmax = 0.0;
        for (var i = 0u; i < n; i++) {
            mmax += (abs(p.wheels[i].x) + abs(p.wheels[i].y)) * cap[i];
        }
        var wlo = s.omega - mmax / p.yaw_inertia * p.dt - 1e-4;
        var whi = s.omega + mmax / p.yaw_inertia * p.dt + 1e-4;
        var wmore = true;
        for (var it = 0u; it < NEWTON_ITERS && wmore; it++) {
            let gd = yaw_residual(n, v, omega, s.omega);
            if abs(gd.x / gd.y) < YAW_TOL_RPS {
                wmore = false;
            } else {
                let r = newton_update(omega, gd.x, gd.y, wlo, whi);
                omega = r.x;
                wlo = r.y;
                whi = r.z;
            }
        }
        long_residual(n, v, omega, v_n, grav_x);
    }
    return vec2<f32>(v, omega);
}

// reference.rs `step_8_integrate`, model step 8: the pose along the heading at the middle of the
// step (its cosine and sine by Taylor series), the drift, the acceleration's 0.2 s low-pass,
// and into `ph` the power (eq. 3), mean |slip| and mean rim speed.
fn step_8_integrate(v: f32, omega: f32, beta: f32, sgn_req: f32, v_n: f32) {
    let n = N_WHEELS;
    let g = p.gravity;
    let sy = heading.x;
    let cy = heading.y;
    let half = 0.5 * omega * p.dt;
    let ch = 1.0 - 0.5 * half * half;
    let sh = half * (1.0 - half * half / 6.0);
    let cm = cy * ch - sy * sh;
    let sm = sy * ch + cy * sh;
    let v_y = -sgn_req * beta * abs(v);
    let vh = v * att.x;
    s.x += (cm * vh - sm * v_y) * p.dt;
    s.y += (sm * vh + cm * v_y) * p.dt;
    s.yaw = wrap_angle(s.yaw + omega * p.dt);
    let accel_raw = clamp((v - v_n) / p.dt, -0.5 * g, 0.5 * g);
    s.accel += (accel_raw - s.accel) * (1.0 - exp_approx(-p.dt / ACCEL_TAU_S));
    s.v = v;
    s.v_y = v_y;
    s.omega = omega;
    var power = 0.0;
    var slip_abs = 0.0;
    var u_mean = 0.0;
    for (var i = 0u; i < n; i++) {
        power += abs(s.u[i] * hh[i]);
        slip_abs += abs(sl[i]);
        u_mean += s.u[i] * ex[i];
    }
    ph = vec3<f32>(power, slip_abs / f32(n), u_mean / f32(n));
}

// reference.rs `sensed_pose`: the pose a cycle sees at the share f of the step just taken,
// interpolated back from its end (`before` its start), (x, y, yaw, v).
fn sensed_pose(before: vec4<f32>, f: f32) -> vec4<f32> {
    let b = 1.0 - f;
    return vec4<f32>(
        s.x - b * (s.x - before.x),
        s.y - b * (s.y - before.y),
        wrap_angle(s.yaw - b * wrap_angle(s.yaw - before.z)),
        s.v - b * (s.v - before.w),
    );
}

// reference.rs `sense_follow`: the follower (eq. 5, or eq. 6 with the radius from the sensed
// speed) on the sensed pose; records the path error and progress, returns the carrot.
fn sense_follow(pose: vec4<f32>) -> vec2<f32> {
    let r = radius(p.gains, pose.w);
    let fol = follow(p.gains, pose.xy, r);
    s.err_m = fol.path_err_m;
    s.progress_m = fol.progress_m;
    return fol.carrot;
}

// reference.rs `issue`: queue the cycle's body command for the motors; arriving when arrived.
fn issue(pose: vec4<f32>, v_cmd: f32, omega_cmd: f32, dgoal_m: f32) {
    let k = s.n_sensed % COMMAND_QUEUE;
    s.queue_v[k] = v_cmd;
    s.queue_omega[k] = omega_cmd;
    s.n_sensed += 1u;
    let r = radius(p.gains, pose.w);
    if arrived(p.gains, s.wp, pose.xy, r, dgoal_m) {
        s.arriving = 1u;
    }
}

// reference.rs `arrive_due`: REACHED once the arriving cycle's instant is within half a step.
fn arrive_due() {
    if s.arriving != 0u && cycle_at(p.period_steps, s.n_sensed - 1u) <= f32(s.step) + 0.5 {
        s.status = REACHED;
    }
}

// reference.rs `sense`: one cycle on the sensed pose.
fn sense(pose: vec4<f32>) {
    let carrot = sense_follow(pose);
    let goal = points[job.path_start + job.path_len - 1u];
    let b = body_command(p.gains, pose.xyz, carrot, goal);
    issue(pose, b.x, b.y, b.z);
}

// reference.rs `sense_start`: before the first step, the cycles that see the start.
fn sense_start() {
    for (var q = 0u; q < COMMAND_QUEUE; q++) {
        if s.arriving == 0u && sensed_at(p.period_steps, p.sense_latency_steps, s.n_sensed) <= 0.0 {
            sense(vec4<f32>(s.x, s.y, s.yaw, s.v));
        }
    }
    arrive_due();
}

// reference.rs `sense_after` (with `senses_in_step`): the cycle whose pose the step just taken
// passed, then `arrive_due`.
fn sense_after(before: vec4<f32>) {
    if s.status != RUNNING {
        return;
    }
    let at = sensed_at(p.period_steps, p.sense_latency_steps, s.n_sensed);
    let end = f32(s.step);
    if s.arriving == 0u && at <= end {
        let f = clamp(at - (end - 1.0), 0.0, 1.0);
        sense(sensed_pose(before, f));
    }
    arrive_due();
}

// reference.rs `apply_due`: commands landed by the step's start take effect (the twin's
// `while`, bounded by the queue's length); one landing inside the step drives the share after
// it. The step's body commands into `cmd`.
fn apply_due() {
    let now = f32(s.step);
    for (var q = 0u; q < COMMAND_QUEUE; q++) {
        if s.n_applied < s.n_sensed && lands_at(p.period_steps, p.command_latency_steps, s.n_applied) <= now {
            let ka = s.n_applied % COMMAND_QUEUE;
            s.v_cmd = s.queue_v[ka];
            s.omega_cmd = s.queue_omega[ka];
            s.n_applied += 1u;
        }
    }
    var v = s.v_cmd;
    var w = s.omega_cmd;
    if s.n_applied < s.n_sensed {
        let lands = lands_at(p.period_steps, p.command_latency_steps, s.n_applied);
        let after = now + 1.0 - lands;
        if after > 0.0 {
            let k = s.n_applied % COMMAND_QUEUE;
            v += (s.queue_v[k] - v) * after;
            w += (s.queue_omega[k] - w) * after;
        }
    }
    cmd = vec2<f32>(v, w);
}

// reference.rs `command`, model steps 1-2: before the first step `sense_start`; `attitude`; the
// commands in effect. False when the rover stopped.
fn command() -> bool {
    if s.step == 0u {
        sense_start();
        if s.status != RUNNING {
            return false;
        }
    }
    if !attitude() {
        return false;
    }
    apply_due();
    return true;
}

// reference.rs `wheel_commands`, model step 3: rim-speed commands into `uc`, rolling directions
// into `ex`, `ey` (skid-steer sides, or each wheel along its own velocity).
fn wheel_commands(v_cmd: f32, omega_cmd: f32) {
    for (var i = 0u; i < N_WHEELS; i++) {
        let xb = p.wheels[i].x;
        let yb = p.wheels[i].y;
        ex[i] = 1.0;
        ey[i] = 0.0;
        uc[i] = v_cmd - omega_cmd * yb;
        if p.steer_mode == 1u {
            let wvx = v_cmd - omega_cmd * yb;
            let wvy = omega_cmd * xb;
            let mag = sqrt(wvx * wvx + wvy * wvy);
            if mag > 1e-4 {
                ex[i] = wvx / mag;
                ey[i] = wvy / mag;
            }
            uc[i] = mag;
        }
    }
}

// reference.rs `account`, the rest of model step 8: costs (energy eq. 3, path error eq. 2 on the
// last sensed error, slip) and stops.
fn account() {
    let v = s.v;
    let v_y = s.v_y;
    s.energy_j += ph.x * p.dt;
    s.peak_power_w = max(s.peak_power_w, ph.x);
    s.path_error_ms += s.err_m * p.dt;
    s.slip_time += ph.y * p.dt;
    s.slip_dist_m += sqrt((ph.z - v) * (ph.z - v) + v_y * v_y) * p.dt;
    s.dist_m += sqrt(v * v + v_y * v_y) * p.dt;
    s.t += p.dt;
    s.step += 1u;
    if v - s.v_cmd > 0.5 * p.gains.cruise_speed_mps {
        s.overspeed_steps += 1u;
    }
    if v < -0.5 * p.gains.cruise_speed_mps {
        s.status = SLIDE;
    } else if s.step % p.stuck_window_steps == 0u {
        if s.overspeed_steps >= p.stuck_window_steps {
            s.status = RUNAWAY;
        } else if s.progress_m - s.checkpoint_m < p.stuck_min_progress_m {
            s.status = STUCK;
        }
        s.checkpoint_m = s.progress_m;
        s.overspeed_steps = 0u;
    }
    if s.status == RUNNING && s.step >= job.max_steps {
        s.status = TIMEOUT;
    }
}

// reference.rs `step`: `command`, `wheel_commands`, `physics`, `account`, `sense_after`.
fn step() {
    if s.status != RUNNING {
        return;
    }
    if !command() {
        return;
    }
    let before = vec4<f32>(s.x, s.y, s.yaw, s.v);
    let omega_cmd = cmd.y;
    wheel_commands(cmd.x, omega_cmd);
    if !physics(omega_cmd) {
        return;
    }
    account();
    sense_after(before);
}

// ==== entry: src/rollout/gpu/mod.rs (reference.rs `run_job`, a chunk of steps) ================

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let par = live.parity;
    if gid.x >= atomicLoad(&live.count[par]) {
        return;
    }
    let idx = live.list[par * chunk.n_jobs + gid.x];
    s = states[idx];
    if s.status != RUNNING {
        return;
    }
    job = jobs[idx];
    for (var k = 0u; k < chunk.steps && s.status == RUNNING; k++) {
        step();
    }
    states[idx] = s;
    if s.status == RUNNING {
        let slot = atomicAdd(&live.count[1u - par], 1u);
        live.list[(1u - par) * chunk.n_jobs + slot] = idx;
    } else {
        totals[idx] = totals_of();
    }
}

// Between two chunks: the next dispatch covers exactly the rollouts still running.
@compute @workgroup_size(1)
fn next() {
    let par = live.parity;
    let left = atomicLoad(&live.count[1u - par]);
    next_args[0] = (left + WORKGROUP - 1u) / WORKGROUP;
    next_args[1] = 1u;
    next_args[2] = 1u;
    atomicStore(&live.count[par], 0u);
    live.parity = 1u - par;
}

// types.rs `Totals::from(&State)`.
fn totals_of() -> Totals {
    return Totals(s.status, s.t, s.energy_j, s.path_error_ms, s.slip_time, s.slip_dist_m, s.dist_m, s.step, s.peak_power_w);
}
