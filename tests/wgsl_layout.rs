//! Every WGSL file parses and validates with naga, and every struct shared with the GPU has
//! the same size and field offsets on both sides.

use std::mem::{offset_of, size_of};

use hfta::control::follower::Gains;
use hfta::rollout::kernel::types::{Job, SimParams, State, Totals};
use hfta::rollout::kernel::wheel::SoilGpu;

fn module(path: &std::path::Path) -> (naga::Module, naga::valid::ModuleInfo) {
    let src = std::fs::read_to_string(path).unwrap();
    let m = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&m)
    .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
    (m, info)
}

#[test]
fn every_shader_parses_and_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "wgsl") {
            module(&p);
            n += 1;
        }
    }
    assert!(n >= 1);
}

/// (size, [(field, offset)]) of a named WGSL struct.
fn layout(m: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).unwrap();
    for (h, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                assert_eq!(layouter[h].size, *span);
                return (
                    *span,
                    members
                        .iter()
                        .map(|mm| (mm.name.clone().unwrap(), mm.offset))
                        .collect(),
                );
            }
        }
    }
    panic!("no struct {name}");
}

/// The name of the type of member `field` of the WGSL struct `name`.
fn member_type(m: &naga::Module, name: &str, field: &str) -> String {
    for (_, ty) in m.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, .. } = &ty.inner {
                let mm = members
                    .iter()
                    .find(|mm| mm.name.as_deref() == Some(field))
                    .unwrap_or_else(|| panic!("{name}.{field} missing in WGSL"));
                return m.types[mm.ty].name.clone().unwrap_or_default();
            }
        }
    }
    panic!("no struct {name}");
}

macro_rules! check {
    ($m:expr, $wgsl:literal, $ty:ty, [$($f:ident),* $(,)?]) => {{
        let (size, fields) = layout($m, $wgsl);
        assert_eq!(size as usize, size_of::<$ty>(), "size of {}", $wgsl);
        let rust: Vec<(&str, usize)> = vec![$((stringify!($f), offset_of!($ty, $f))),*];
        for &(name, off) in &rust {
            let w = fields.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{}.{} missing in WGSL", $wgsl, name));
            assert_eq!(w.1 as usize, off, "offset of {}.{}", $wgsl, name);
        }
        // Every WGSL member but padding (`_pad0`, ...: the WGSL spells out what Rust pads with
        // an array) is one of the Rust fields checked above: none is left unchecked.
        for (n, _) in &fields {
            assert!(
                n.starts_with('_') || rust.iter().any(|(r, _)| r == n),
                "{}.{} in the WGSL is not checked against the Rust struct",
                $wgsl,
                n
            );
        }
    }};
}

#[test]
fn shared_structs_match_the_wgsl_layout() {
    let (m, _) =
        module(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/rollout.wgsl"));
    check!(
        &m,
        "SimParams",
        SimParams,
        [
            nx,
            ny,
            n_classes,
            n_wheels,
            origin_x,
            origin_y,
            cell_m,
            dt,
            mass_kg,
            gravity,
            cg_height_m,
            yaw_inertia,
            wheel_radius_m,
            wheel_width_m,
            max_speed_mps,
            motor_tau_s,
            steer_mode,
            sum_x2,
            sum_y2,
            stuck_window_steps,
            stuck_min_progress_m,
            inv_cell,
            period_steps,
            sense_latency_steps,
            command_latency_steps,
            gains,
            wheels
        ]
    );
    // The follower's constants, nested: the member is the WGSL `Gains`, laid out as the Rust one.
    assert_eq!(member_type(&m, "SimParams", "gains"), "Gains");
    check!(
        &m,
        "Gains",
        Gains,
        [
            carrot_radius_m,
            adaptive_alpha_s,
            carrot_min_m,
            carrot_max_m,
            heading_gain,
            slow_angle_rad,
            cruise_speed_mps,
            goal_tol_m,
            max_yaw_rate_rps,
            search_window,
        ]
    );
    check!(
        &m,
        "Soil",
        SoilGpu,
        [
            n, k_c, k_phi, c_pa, tan_phi, k_shear_m, ln_sink_c, sink_e, rc_c, inv_k, bc
        ]
    );
    check!(
        &m,
        "Job",
        Job,
        [path_start, path_len, soil_sample, max_steps, ds_m]
    );
    check!(
        &m,
        "State",
        State,
        [
            x,
            y,
            yaw,
            v,
            v_y,
            omega,
            t,
            energy_j,
            path_error_ms,
            slip_time,
            slip_dist_m,
            dist_m,
            beta,
            accel,
            checkpoint_m,
            peak_power_w,
            wp,
            step,
            status,
            n_sensed,
            u,
            n_applied,
            err_m,
            progress_m,
            v_cmd,
            omega_cmd,
            overspeed_steps,
            arriving,
            queue_v,
            queue_omega
        ]
    );
    check!(
        &m,
        "Totals",
        Totals,
        [
            status,
            t,
            energy_j,
            path_error_ms,
            slip_time,
            slip_dist_m,
            dist_m,
            step,
            peak_power_w
        ]
    );
}
