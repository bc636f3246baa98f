//! Hostile and extreme input: every reproduction of the issue gives a clear error (naming the
//! field and what was expected) or a correct result, never a panic, an abort or an endless
//! run; and a property test sweeps extreme values through every numeric manifest field.

use std::path::Path;
use std::time::{Duration, Instant};

use hfta::terrain::Terrain;
use proptest::prelude::*;

/// A manifest of a small heightmap file (`dem.asc`, 4 x 3 cells of 1 m) with `height_extra`
/// lines in its `[height.file]` table and `top` lines at the top.
fn file_terrain(dir: &Path, top: &str, height_extra: &str) -> Result<Terrain, String> {
    std::fs::write(
        dir.join("dem.asc"),
        "ncols 4\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4\n5 6 7 8\n9 10 11 12\n",
    )
    .unwrap();
    let m = format!(
        "name = \"t\"\n{top}\n[height.file]\npath = \"dem.asc\"\n{height_extra}\n[soil]\ndefault = \"roams-sand\"\n"
    );
    let p = dir.join("t.toml");
    std::fs::write(&p, &m).unwrap();
    Terrain::load(p.to_str().unwrap()).map_err(|e| e.to_string())
}

fn generated(top: &str, height: &str) -> Result<Terrain, String> {
    let m = format!("name = \"g\"\n{top}\n{height}\n[soil]\ndefault = \"roams-sand\"\n");
    Terrain::from_manifest_text(Path::new("g.toml"), &m).map_err(|e| e.to_string())
}

#[test]
fn cell_sizes_that_overflow_or_exhaust_memory_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An image's file_cell_m 1e30 (was: index out of bounds in Grid::resampled).
    let mut pgm = b"P5\n4 3\n255\n".to_vec();
    pgm.extend_from_slice(&[10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120]);
    std::fs::write(d.join("img.pgm"), pgm).unwrap();
    let m = "name = \"i\"\ncell_m = 0.5\n[height.file]\npath = \"img.pgm\"\nfile_cell_m = 1e30\nrange = { min_m = 0.0, max_m = 1.0 }\n[soil]\ndefault = \"roams-sand\"\n";
    std::fs::write(d.join("i.toml"), m).unwrap();
    let e = Terrain::load(d.join("i.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cell_m") && e.contains("cells"), "{e}");
    // cell_m 1e-9 for a file (was: abort allocating 4.8e18 bytes).
    let e = file_terrain(d, "cell_m = 1e-9", "").unwrap_err();
    assert!(e.contains("cell_m") && e.contains("16777216 cells"), "{e}");
    // The ASC's own cellsize 1e30.
    std::fs::write(
        d.join("big.asc"),
        "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1e30\n1 2\n3 4\n",
    )
    .unwrap();
    let m = "name = \"b\"\ncell_m = 1\n[height.file]\npath = \"big.asc\"\n[soil]\ndefault = \"roams-sand\"\n";
    std::fs::write(d.join("b.toml"), m).unwrap();
    let e = Terrain::load(d.join("b.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cells"), "{e}");
    // size_m [1999.9, 1999.9] at 0.1 m: under 20,000 cells a side, 4e8 cells in all.
    let e = generated("cell_m = 0.1", "[height.flat]\nsize_m = [1999.9, 1999.9]").unwrap_err();
    assert!(e.contains("height.size_m") && e.contains("19999"), "{e}");
    // The Mars yard generator at 1e-9 m cells.
    let e = generated("cell_m = 1e-9", "[height.mars-yard]\nseed = 1").unwrap_err();
    assert!(e.contains("height.size_m"), "{e}");
    // A sane file terrain still loads (and resamples).
    let t = file_terrain(d, "cell_m = 0.5", "").unwrap();
    assert_eq!((t.height.nx, t.height.ny), (8, 6));
}

#[test]
fn a_pgm_without_maxval_says_so_without_printing_its_pixels() {
    let mut pgm = b"P5\n4 3\n".to_vec();
    pgm.extend_from_slice(&[200, 201, 202, 203, 204, 205, 206, 207, 208, 209, 210, 211]);
    let e = hfta::terrain::pgm::parse_pgm(
        Path::new("x.pgm"),
        &pgm,
        1.0,
        hfta::terrain::HeightRange {
            min_m: 0.0,
            max_m: 1.0,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("maxval") && e.contains("binary data"), "{e}");
    assert!(e.is_ascii(), "{e}");
}

#[test]
fn nan_zero_and_negative_numbers_name_their_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (extra, field) in [
        ("file_cell_m = nan", "height.file_cell_m"),
        ("file_cell_m = 0.0", "height.file_cell_m"),
        ("file_cell_m = -1.0", "height.file_cell_m"),
        ("origin_m = [nan, 0.0]", "height.origin_m"),
        ("origin_m = [0.0, inf]", "height.origin_m"),
        ("range = { min_m = nan, max_m = 1.0 }", "height.range"),
        ("range = { min_m = 0.0, max_m = inf }", "height.range"),
        ("z_scale = nan", "height.z_scale"),
    ] {
        let e = file_terrain(d, "cell_m = 1", extra).unwrap_err();
        assert!(e.contains(field), "{extra}: {e}");
    }
    for cell in ["nan", "0.0", "-1.0", "inf"] {
        let e = generated(
            &format!("cell_m = {cell}"),
            "[height.flat]\nsize_m = [4.0, 4.0]",
        )
        .unwrap_err();
        assert!(e.contains("cell_m"), "{cell}: {e}");
    }
}

#[test]
fn goodness_planning_and_rollout_knobs_out_of_range_are_errors() {
    use hfta::terrain::maps::{self, GoodnessParams};
    let t = Terrain::load("hemisphere").unwrap();
    for f in [-1.0, f32::NAN, f32::INFINITY, 0.0, 1e9] {
        let gp = GoodnessParams {
            footprint_radius_m: f,
            ..Default::default()
        };
        let t0 = Instant::now();
        let e = maps::compute(&t, &gp, t.triage).unwrap_err().to_string();
        assert!(e.contains("footprint_radius_m"), "{f}: {e}");
        assert!(
            t0.elapsed() < Duration::from_secs(1),
            "refused before the work"
        );
    }
    // A terrain at the cell budget with a 40-cell footprint (hours with a per-cell window
    // scan): the map's cost per cell does not grow with the window, so it is computed, right.
    let big = generated("cell_m = 0.01", "[height.flat]\nsize_m = [40.0, 40.0]").unwrap();
    let gp = GoodnessParams {
        footprint_radius_m: 0.4,
        ..Default::default()
    };
    let m = maps::compute(&big, &gp, big.triage).unwrap();
    assert_eq!(m.goodness.data.len(), 4000 * 4000);
    assert!(m.goodness.data.iter().all(|g| *g == 1.0));
    // A window beyond 256 cells of half-width: refused, with the way out.
    let gp = GoodnessParams {
        footprint_radius_m: 2.6,
        ..Default::default()
    };
    let e = maps::compute(&big, &gp, big.triage)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("256 cells") && e.contains("coarser cell_m"),
        "{e}"
    );
    let maps = maps::compute(&t, &GoodnessParams::default(), t.triage).unwrap();
    let mut pp = hfta::plan::PlanParams::default();
    pp.perturb.count = 1_000_000;
    let e = hfta::plan::plan(&t, &maps, [12.0, 6.0], [32.0, 6.0], &pp)
        .unwrap_err()
        .to_string();
    assert!(e.contains("candidates") && e.contains("65536"), "{e}");
    // Start and goal in one cell: an error, not a one-point path.
    let e = hfta::plan::plan(
        &t,
        &maps,
        [12.0, 6.0],
        [12.01, 6.01],
        &hfta::plan::PlanParams::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("same cell"), "{e}");
    // dt 1e-7 would be 1e9 steps a rollout.
    let path = t.paths[0].clone();
    let spec = hfta::rollout::BatchSpec {
        dt: 1e-7,
        ..Default::default()
    };
    let e = hfta::rollout::Batch::new(&t, &hfta::rollout::Rover::rocky8(), &[path], &spec)
        .unwrap_err()
        .to_string();
    assert!(e.contains("dt") && e.contains("0.001"), "{e}");
    // 300 candidates x 4096 soil samples: 1.2 million rollouts, refused before allocating.
    let paths = vec![t.paths[0].clone(); 300];
    let spec = hfta::rollout::BatchSpec {
        soil_samples: 4096,
        ..Default::default()
    };
    let e = hfta::rollout::Batch::new(&t, &hfta::rollout::Rover::rocky8(), &paths, &spec)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("candidates x soil samples") && e.contains("1228800"),
        "{e}"
    );
}

#[test]
fn cli_numbers_out_of_range_are_errors_naming_the_option() {
    let hfta = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args(args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        err
    };
    let plan = ["plan", "hemisphere", "--start", "12,6", "--goal", "32,6"];
    let with = |extra: &[&'static str]| [&plan[..], extra].concat();
    assert!(hfta(&with(&["--energy-weight", "nan"])).contains("--energy-weight"));
    assert!(hfta(&with(&["--footprint-m=-1"])).contains("footprint"));
    assert!(hfta(&with(&["--footprint-m", "inf"])).contains("footprint"));
    assert!(hfta(&with(&["--dt", "1e-7"])).contains("dt"));
    assert!(hfta(&with(&["--candidates", "1000000"])).contains("candidates"));
    // Poses beyond any yard (the robot froze, or a drive's time budget ran to 1e10 s).
    for (cmd, opt, v) in [
        ("sim-robot", "--start", "nan,nan,0"),
        ("sim-robot", "--start", "1e30,0,0"),
        ("sim-robot", "--start", "1,1,1e9"),
        ("drive", "--yard-offset", "1e30,0,0"),
    ] {
        let e = hfta(&[cmd, opt, v]);
        assert!(
            e.contains(opt) && e.contains("X,Y,DEG"),
            "{cmd} {opt} {v}: {e}"
        );
    }
    // A map's declared height error: its RMS, its correlation, its form, and a correlation
    // finer than the map's cell (known once the map is read, before any planning).
    let validate = [
        "validate",
        "rough-field",
        "--start",
        "2,8",
        "--goal",
        "10,8",
        "--learn",
    ];
    for (v, says) in [
        ("0", "SIGMA_M"),
        ("nan,1", "finite"),
        ("2", "at most 1 m"),
        ("0.03,1e9", "CORR_M"),
        ("0.03,1,2", "SIGMA_M,CORR_M"),
        ("0.03,0.05", "the map's cell of 0.1 m"),
    ] {
        let e = hfta(&[&validate[..], &["--height-error", v]].concat());
        assert!(e.contains("--height-error") && e.contains(says), "{v}: {e}");
    }
    let e = hfta(&["drive", "--plan", "p.json", "--height-error", "0.03"]);
    assert!(e.contains("--learn"), "{e}");
}

/// Manifests with every numeric field a generated terrain has, each a `@N` placeholder,
/// with the value it takes when another field is being varied.
const TEMPLATES: [(&str, &[&str]); 6] = [
    (
        "cell_m = @0\n[height.hemisphere]\nsize_m = [@1, @2]\ncenter_m = [@3, 10.0]\nradius_m = @4\nheight_m = @5",
        &["0.1", "20.0", "20.0", "10.0", "8.0", "2.0"],
    ),
    (
        "cell_m = 0.1\n[height.plane]\nsize_m = [10.0, 8.0]\npitch_deg = @0\nroll_deg = @1",
        &["10.0", "5.0"],
    ),
    (
        "cell_m = 0.1\n[height.bumps]\nsize_m = [10.0, 8.0]\nbumps = [{ center_m = [@0, 4.0], sigma_m = @1, height_m = @2 }]",
        &["5.0", "1.0", "0.5"],
    ),
    (
        "cell_m = 0.1\n[height.rough]\nsize_m = [10.0, 8.0]\nseed = 3\namplitude_m = @0\ncorrelation_m = @1",
        &["0.05", "1.0"],
    ),
    (
        "cell_m = 0.05\n[height.mars-yard]\nboards_m = [[@0, 0.2, @1, 0.5]]\nboulders_m = [[3.0, 1.5, @2]]",
        &["1.0", "2.0", "0.15"],
    ),
    (
        "cell_m = 0.1\ntriage = \"abs:@0,0.6\"\n[height.flat]\nsize_m = [10.0, 8.0]\n[[obstacles]]\ncircle_m = [@1, 4.0, @2]\n[[obstacles]]\nrect_m = [1.0, @3, 2.0, 3.0]",
        &["0.3", "5.0", "0.5", "1.0"],
    ),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, .. ProptestConfig::default() })]

    /// Any extreme value in any numeric field of a generated manifest: a terrain (within the
    /// cell budget, and its maps or an error) or an error naming the problem; never a panic or
    /// an abort (the budget keeps memory bounded).
    #[test]
    fn extreme_manifest_numbers_give_a_terrain_or_an_error(
        template in 0..TEMPLATES.len(),
        field in 0..6usize,
        v in prop::sample::select(vec![
            "0.0", "-1.0", "nan", "inf", "-inf", "1e-9", "1e30", "-1e30", "1e6", "3.0",
        ]),
    ) {
        let (text, defaults) = TEMPLATES[template];
        let field = field % defaults.len();
        let mut top_height = text.to_string();
        for (k, d) in defaults.iter().enumerate().rev() {
            top_height = top_height.replace(&format!("@{k}"), if k == field { v } else { d });
        }
        let (top, height) = top_height.split_at(top_height.find("[height").unwrap());
        match generated(top, height) {
            Ok(t) => {
                prop_assert!(t.height.len() <= hfta::terrain::grid::MAX_CELLS);
                if t.height.len() <= 1 << 20 {
                    let m = hfta::terrain::maps::compute(
                        &t,
                        &hfta::terrain::maps::GoodnessParams::default(),
                        t.triage,
                    );
                    if let Ok(m) = m {
                        prop_assert!(m.goodness.data.iter().all(|g| (0.0..=1.0).contains(g)));
                    }
                }
            }
            // The error names the field (or the cell budget the field broke).
            Err(e) => {
                let at = text.find(&format!("@{field}")).unwrap();
                let before = &text[..at];
                let name = before[..before.rfind('=').unwrap()]
                    .trim_end()
                    .rsplit(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .next()
                    .unwrap();
                prop_assert!(e.contains(name) || e.contains("cells"), "{name} = {v}: {e}");
            }
        }
    }
}

/// A 30 x 30 ESRI grid of 1 m cells (gentle ripples) with header `key` set to `val`.
fn asc_with(dir: &Path, key: &str, val: &str) -> std::path::PathBuf {
    let mut h = [
        ("ncols", "30".to_string()),
        ("nrows", "30".into()),
        ("xllcorner", "0".into()),
        ("yllcorner", "0".into()),
        ("cellsize", "1".into()),
    ];
    for kv in h.iter_mut() {
        if kv.0 == key {
            kv.1 = val.into();
        }
    }
    let mut text: String = h.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
    for j in 0..30 {
        let row: Vec<String> = (0..30)
            .map(|i| format!("{:.2}", 0.01 * ((i * 7 + j * 3) % 5) as f32))
            .collect();
        text += &(row.join(" ") + "\n");
    }
    let p = dir.join(format!("{key}-{}.asc", val.replace(['.', '-'], "_")));
    std::fs::write(&p, text).unwrap();
    p
}

/// ESRI grid header values are checked in the f32 the grid keeps them in (NaN and infinite
/// corners, a cell size that overflows or is a denormal were accepted, then hung or panicked
/// the figures or blamed the footprint); a grid at UTM magnitude is made local, and plans.
#[test]
fn dem_header_values_are_checked_after_their_cast_and_far_grids_are_made_local() {
    let dir = tempfile::tempdir().unwrap();
    for (key, val) in [
        ("xllcorner", "nan"),
        ("xllcorner", "inf"),
        ("yllcorner", "-1e300"),
        ("cellsize", "1e39"),
        ("cellsize", "1e-40"),
        ("cellsize", "1e-6"),
    ] {
        let p = asc_with(dir.path(), key, val);
        let e = Terrain::load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains(&format!("field `{key}`")), "{key} {val}: {e}");
    }
    // xllcorner 500000, yllcorner 4500000: f32 world coordinates there resolve a quarter metre
    // and every candidate ended stuck; local now, with the grid's own coordinates kept.
    let mut text = std::fs::read_to_string(asc_with(dir.path(), "ncols", "30")).unwrap();
    text = text
        .replace("xllcorner 0", "xllcorner 500000")
        .replace("yllcorner 0", "yllcorner 4500000");
    let p = dir.path().join("utm.asc");
    std::fs::write(&p, text).unwrap();
    let t = Terrain::load(p.to_str().unwrap()).unwrap();
    assert_eq!(t.height.origin_w, [0.0, 0.0]);
    let g = t.georef.as_ref().expect("the grid's own coordinates");
    assert_eq!(g.origin, [500_000.0, 4_500_000.0]);
    assert_eq!(g.to_crs([3.0, 4.0]), [500_003.0, 4_500_004.0]);
    let req = hfta::pipeline::PlanRequest::new([3.0, 3.0], [25.0, 25.0]).candidates(16);
    let out = hfta::pipeline::plan(
        &t,
        &req,
        &mut hfta::rollout::backend::Backend::Cpu,
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(
        out.chosen().unwrap().outcome,
        hfta::rollout::Outcome::Reached
    );
}

/// Work bounded by what is physical, and hfta's own plan.json read as input: a carrot radius
/// of a nanometre (a 240 GB and an 876 GB path once) is refused naming the field, from a rover
/// TOML and from `drive --carrot-m`; a plan whose rover has a negative top speed (a panic in
/// `f32::clamp` once) is refused when read.
#[test]
fn carrot_radii_are_bounded_and_a_plans_rover_is_checked_on_read() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rover = d.join("r.toml");
    std::fs::write(
        &rover,
        "base = \"p3at\"\n[follower]\ncarrot_radius_m = 1e-9\n",
    )
    .unwrap();
    let e = hfta::rollout::Rover::load(rover.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("follower.carrot_radius_m") && e.contains("0.02 to 100 m"),
        "{e}"
    );
    let t0 = Instant::now();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(["drive", "--path"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/mars-yard.paths.json"))
        .args(["--carrot-m", "1e-9"])
        .current_dir(d)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("follower.carrot_radius_m"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(10));
    // A plan written by hfta, its rover then made nonsense.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(["plan", "mars-yard", "--rover", "p3at", "--start", "0.5,1.5"])
        .args(["--goal", "5.5,1.5", "--candidates", "8"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plan = d.join("plan.json");
    hfta::plan_file::PlanFile::read(&plan).unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&plan).unwrap()).unwrap();
    v["rover"]["max_speed_mps"] = serde_json::json!(-0.5);
    std::fs::write(&plan, serde_json::to_vec(&v).unwrap()).unwrap();
    let e = hfta::plan_file::PlanFile::read(&plan)
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_speed_mps"), "{e}");
    // A short hop (0.4 m) travels under the half metre energy per metre needs: the field is
    // absent, never `null` (which `drive --plan` then refused, citing only a line); nor is
    // any other field of the plan written as null.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(["plan", "mars-yard", "--rover", "p3at", "--start", "0.5,1.5"])
        .args([
            "--goal",
            "0.9,1.5",
            "--candidates",
            "8",
            "--out",
            "hop.json",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(d.join("hop.json")).unwrap();
    assert!(!text.contains("null"), "a null in the plan");
    let hop = hfta::plan_file::PlanFile::read(&d.join("hop.json")).unwrap();
    assert!(hop.ranking.iter().all(|s| s.energy_per_m.is_none()));
}

/// Run `hfta` with `args` in `dir`, killed after 10 s: its exit status and stderr.
fn hfta_within_10s(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(10) {
            child.kill().unwrap();
            panic!("hfta {args:?} ran past 10 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// A drive's metrics JSON of `cycles` cycles along a 2 m path, with `v_avg` as given.
fn metrics_json(cycles: usize, v_avg: &str) -> String {
    format!(
        r#"{{"controller": "Carrot", "terrain": "sand", "path": "line", "pose": "sim",
  "length_m": 2.0, "time_s": 10.0, "v_avg": {v_avg}, "path_error_ms": 0.1, "delta_avg": 0.01,
  "total_slip_m": 0.2, "sigma_avg": 0.02, "cycles": {cycles}, "reached": true,
  "link_errors": 0, "path_points": [[0.0, 0.0], [2.0, 0.0]]}}"#
    )
}

/// `hfta report` of an empty, truncated, random, NaN, infinite or 1e300 drive log (or
/// metrics) exits non-zero with an error naming the file, the line or field and what was
/// expected, within 10 s (it exited 0 on all of them, and hung drawing a log of inf).
#[test]
fn report_refuses_empty_truncated_random_and_out_of_range_logs() {
    use hfta::yard::record::log::{LOG_HEADER, LogRow};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let row = |k: usize| LogRow {
        t_s: k as f64 * 0.1,
        pose: hfta::pose::Pose2::from_array([k as f64 * 0.5, 0.0, 0.0]),
        v_cmd_mps: 0.3,
        w_cmd_rps: 0.0,
        cmd_mps: [0.3, 0.3],
        wheels_mps: [0.3, 0.3],
        slip_m: [0.0, 0.0],
        slip_mag_m: 0.0,
        slip_yaw_rad: 0.0,
        path_err_m: 0.01,
        path_err_dir_rad: 1.5,
        phi_err_rad: 0.0,
        carrot_r_m: 0.45,
        controller: "Carrot".into(),
        soil: String::new(),
    };
    let good: String = std::iter::once(LOG_HEADER.to_string())
        .chain((0..5).map(|k| row(k).to_csv()))
        .map(|l| l + "\n")
        .collect();
    let report = |name: &str, csv: &[u8], json: &str| {
        std::fs::write(d.join(format!("{name}.csv")), csv).unwrap();
        std::fs::write(d.join(format!("{name}.json")), json).unwrap();
        hfta_within_10s(d, &["report", &format!("{name}.csv")])
    };
    // A sane run reports, and draws its track.
    let (code, err) = report("good", good.as_bytes(), &metrics_json(5, "0.2"));
    assert_eq!(code, Some(0), "{err}");
    let every_number = |v: &str| {
        let r: Vec<String> = row(1)
            .to_csv()
            .split(',')
            .map(|x| {
                if x.parse::<f64>().is_ok() {
                    v.into()
                } else {
                    x.into()
                }
            })
            .collect();
        let r = r.join(",");
        format!("{LOG_HEADER}\n{}\n{r}\n", row(0).to_csv())
    };
    let cut = &good[..good.len() - 20];
    let whole_lines = &good[..good.rfind(&row(4).to_csv()).unwrap()];
    let mut random = vec![0u8; 4096];
    for (k, b) in random.iter_mut().enumerate() {
        *b = (k as u32).wrapping_mul(2_654_435_761).rotate_right(13) as u8;
    }
    for (name, csv, cycles, want) in [
        (
            "empty",
            String::new(),
            0,
            vec!["empty.csv", "line 1", "header"],
        ),
        ("cut", cut.to_string(), 5, vec!["cut.csv", "line 6"]),
        (
            "lines",
            whole_lines.to_string(),
            5,
            vec!["lines.csv", "4 rows", "5 cycles"],
        ),
        (
            "nan",
            every_number("NaN"),
            2,
            vec!["nan.csv", "line 3", "t_s", "got NaN"],
        ),
        (
            "inf",
            every_number("inf"),
            2,
            vec!["inf.csv", "line 3", "t_s", "got inf"],
        ),
        (
            "huge",
            every_number("1e300"),
            2,
            vec!["huge.csv", "line 3", "t_s", "604800"],
        ),
        (
            "ascii",
            "oops\nwhat,is,this\n".into(),
            1,
            vec!["ascii.csv", "line 1", "t_s"],
        ),
    ] {
        let (code, err) = report(name, csv.as_bytes(), &metrics_json(cycles, "0.2"));
        assert_eq!(code, Some(1), "{name}: {err}");
        for w in want {
            assert!(err.contains(w), "{name}: `{w}` not in {err}");
        }
    }
    let (code, err) = report("random", &random, &metrics_json(5, "0.2"));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("random.csv") && err.contains("UTF-8"), "{err}");
    // The metrics JSON: empty, cut short, random, and numbers beyond any drive.
    for (name, json, want) in [
        ("j-empty", String::new(), vec!["j-empty.json", "line 1"]),
        (
            "j-cut",
            metrics_json(5, "0.2")[..120].to_string(),
            vec!["j-cut.json", "line"],
        ),
        (
            "j-huge",
            metrics_json(5, "1e300"),
            vec!["j-huge.json", "v_avg", "got 1e300"],
        ),
        (
            "j-points",
            metrics_json(5, "0.2").replace("[2.0, 0.0]", "[1e300, 0.0]"),
            vec!["path_points[1][0]", "got 1e300"],
        ),
    ] {
        let (code, err) = report(name, good.as_bytes(), &json);
        assert_eq!(code, Some(1), "{name}: {err}");
        for w in want {
            assert!(err.contains(w), "{name}: `{w}` not in {err}");
        }
    }
    let (code, err) = hfta_within_10s(d, &["report", "nothing-here.csv"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("nothing-here.json"), "{err}");
}

/// Campaign files read as input: a pair with NaN is refused naming it (it was written as
/// `null`, never read back and stayed pending forever); a kept `expansion.json` whose job id
/// is `../../escaped` is refused, and nothing is written outside the campaign folder.
#[test]
fn campaign_pairs_and_kept_job_ids_are_checked() {
    use hfta::campaign::Campaign;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = d.join("c.toml");
    std::fs::write(
        &spec,
        "[[terrains]]\nterrain = 'hemisphere'\npairs = [[12, 6, 32, 6], [nan, 6, 32, 6]]\n",
    )
    .unwrap();
    let e = Campaign::load(&spec, None).unwrap_err().to_string();
    assert!(
        e.contains("c.toml") && e.contains("terrains[0].pairs[1]") && e.contains("finite"),
        "{e}"
    );
    std::fs::write(
        &spec,
        "[[terrains]]\nterrain = 'hemisphere'\npairs = [[12, 6, 32, 6]]\n",
    )
    .unwrap();
    let c = Campaign::load(&spec, None).unwrap();
    let cache = c.dir.join("expansion.json");
    let text = std::fs::read_to_string(&cache).unwrap();
    let id = c.jobs[0].id.to_string();
    std::fs::write(&cache, text.replace(&id, "../../escaped")).unwrap();
    let e = Campaign::load(&spec, None).unwrap_err().to_string();
    assert!(
        e.contains("expansion.json") && e.contains("../../escaped") && e.contains("job id"),
        "{e}"
    );
    // Refused, not overwritten, and no job ran outside the folder.
    assert!(
        std::fs::read_to_string(&cache)
            .unwrap()
            .contains("../../escaped")
    );
    assert!(!d.join("escaped.json").exists() && !c.dir.join("escaped.json").exists());
}

/// A plan whose figures are not finite is recorded as a failed job with the reason, never
/// as a result that cannot be read back.
#[test]
fn a_job_with_non_finite_figures_is_recorded_as_failed() {
    let f = hfta::campaign::job::Found {
        chosen: "c0".into(),
        outcome: "reached".into(),
        cost: f32::NAN,
        cost_mean: 0.5,
        cost_cvar90: 0.6,
        p_fail: 0.0,
        energy_j: 10.0,
        path_error_ms: 0.1,
        time_s: 20.0,
        ranked: 4,
        failed_candidates: 0,
        top: vec!["c0".into()],
    };
    let e = f.clone().finite().unwrap_err();
    assert!(e.contains("cost is NaN"), "{e}");
    let ok = hfta::campaign::job::Found { cost: 0.5, ..f };
    assert_eq!(ok.clone().finite(), Ok(ok));
}

/// `rank-merge` refuses a shard whose results were replaced by another shard's of the same
/// count (it merged them into a ranking of the wrong rollouts): each shard's file carries a
/// digest of its place and its rollouts.
#[test]
fn rank_merge_refuses_a_shard_holding_another_shards_results() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rank = |i: usize| {
        let out = d.join(format!("s{i}.json"));
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args([
                "rank",
                "hemisphere",
                "--backend",
                "cpu",
                "--soil-samples",
                "2",
            ])
            .args(["--shard", &format!("{i}/2"), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    };
    let (s0, s1) = (rank(0), rank(1));
    let merge = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args(["rank-merge"])
            .args([&s0, &s1])
            .output()
            .unwrap()
    };
    assert!(merge().status.success());
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
    };
    let mut v1 = read(&s1);
    assert_ne!(v1["results"], read(&s0)["results"], "the shards differ");
    v1["results"] = read(&s0)["results"].clone();
    std::fs::write(&s1, serde_json::to_vec_pretty(&v1).unwrap()).unwrap();
    let o = merge();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("s1.json: shard 1/2") && e.contains("digest") && !e.contains("line 0"),
        "{e}"
    );
}

/// Drive the P3-AT in process along a straight 1.5 m line of the Mars yard, the simulated
/// robot starting at `start` (x, y, heading), logging to `log`.
fn drive_line_from(
    start: [f32; 3],
    log: &Path,
) -> Result<hfta::yard::record::metrics::Metrics, hfta::yard::drive::error::DriveError> {
    let stop = std::sync::atomic::AtomicBool::new(false);
    drive_line(start, log, None, &stop, None)
}

/// The line of [`drive_line_from`] resampled at `spacing_m` (the follower's, else).
fn line_points(spacing_m: f32) -> Vec<[f64; 2]> {
    let line = [[1.0f32, 1.5], [2.5, 1.5]];
    hfta::path::resample(&line, spacing_m)
        .iter()
        .map(|q| [q[0] as f64, q[1] as f64])
        .collect()
}

/// [`drive_line_from`] with an MCAP log, the stop flag and a view.
fn drive_line(
    start: [f32; 3],
    log: &Path,
    mcap: Option<&Path>,
    stop: &std::sync::atomic::AtomicBool,
    viewer: Option<&mut dyn hfta::yard::drive::viewer::Viewer>,
) -> Result<hfta::yard::record::metrics::Metrics, hfta::yard::drive::error::DriveError> {
    drive_points(start, None, log, mcap, stop, viewer)
}

/// [`drive_line`] along `points` (the line at the follower's spacing, else).
fn drive_points(
    start: [f32; 3],
    points: Option<Vec<[f64; 2]>>,
    log: &Path,
    mcap: Option<&Path>,
    stop: &std::sync::atomic::AtomicBool,
    viewer: Option<&mut dyn hfta::yard::drive::viewer::Viewer>,
) -> Result<hfta::yard::record::metrics::Metrics, hfta::yard::drive::error::DriveError> {
    use hfta::yard::drive::config::DriveConfig;
    use hfta::yard::drive::pose_source::SimTruth;
    use hfta::yard::drive::run::{Extras, Run, drive_with};
    let t = Terrain::load("mars-yard").unwrap();
    let rover = hfta::rollout::Rover::p3at();
    let cfg = DriveConfig::for_rover(&rover, hfta::control::ControllerKind::Carrot, 0.05).unwrap();
    let pts = points.unwrap_or_else(|| line_points(cfg.rover.follower.spacing_m()));
    let sim = hfta::yard::sim::pioneer::SimConfig {
        start,
        ..Default::default()
    };
    let mut robot = hfta::yard::sim::in_process::InProcessSim::start(&t, sim).unwrap();
    let mut ctl = cfg.make_controller(None, None).unwrap();
    let run = Run {
        path: &pts,
        path_name: "line",
        terrain_label: "yard",
        cfg: &cfg,
        log_path: log,
        mcap_path: mcap,
        predicted: None,
    };
    let extras = Extras {
        viewer: viewer.map(|v| &mut *v as &mut dyn hfta::yard::drive::viewer::Viewer),
        ..Extras::default()
    };
    drive_with(
        &mut robot,
        &mut SimTruth::default(),
        &mut *ctl,
        &run,
        stop,
        extras,
    )
}

/// SIGQUIT, SIGUSR1 and every other ending signal a user can send end a drive as SIGTERM
/// does (they killed it at once: no metrics, an MCAP without its footer): the signal, raised
/// in the loop's own thread at its first cycle, leaves the process running, and the drive
/// stops the robot, writes its metrics as interrupted and finishes the MCAP.
#[cfg(unix)]
#[test]
fn every_ending_signal_ends_a_drive_as_sigterm_does() {
    use hfta::yard::drive::viewer::{ViewFrame, Viewer};
    use hfta::yard::record::metrics::{Ending, Metrics};
    use std::sync::atomic::Ordering;
    /// A view that raises its signal once, at the first cycle it shows.
    struct RaiseAtFirstCycle(i32, bool);
    impl Viewer for RaiseAtFirstCycle {
        fn show(&mut self, _: &ViewFrame) -> Vec<hfta::control::key::Key> {
            if !std::mem::replace(&mut self.1, true) {
                signal_hook::low_level::raise(self.0).unwrap();
            }
            Vec::new()
        }
    }
    // `hfta drive`'s flag (`stop_flag`) is set on these signals and ctrlc's; ctrlc's own (SIGINT
    // among them) are left to the test harness, so Ctrl-C still ends a test run.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let ending = hfta::stop_signals::OTHER_ENDING_SIGNALS;
    hfta::stop_signals::set_on(&stop, ending).unwrap();
    let dir = tempfile::tempdir().unwrap();
    assert!(ending.iter().any(|s| s.1 == "SIGQUIT") && ending.iter().any(|s| s.1 == "SIGUSR1"));
    for &(sig, name) in ending {
        stop.store(false, Ordering::SeqCst);
        let log = dir.path().join(format!("{name}.csv"));
        let mcap = log.with_extension("mcap");
        let mut view = RaiseAtFirstCycle(sig, false);
        let e =
            drive_line([1.0, 1.5, 0.0], &log, Some(&mcap), &stop, Some(&mut view)).expect_err(name);
        assert!(
            matches!(e, hfta::yard::drive::error::DriveError::Interrupted),
            "{name}: {e}"
        );
        let m = Metrics::read(&log).unwrap();
        assert_eq!(m.ended, Some(Ending::Interrupted), "{name}");
        assert!(m.cycles >= 1, "{name}: {m:?}");
        // The MCAP ends with its footer's magic: it was finished.
        let bytes = std::fs::read(&mcap).unwrap();
        assert!(
            bytes.ends_with(b"\x89MCAP0\r\n"),
            "{name}: MCAP not finished"
        );
    }
}

/// A drive whose robot starts at the goal is refused, naming the distance and the
/// tolerance (it "reached" at once, v_avg 3.38 m/s on a rover that tops out at 0.7); and
/// v_avg is the distance the poses drove over the time, not the path's length over it.
#[test]
fn a_drive_far_from_its_start_is_refused_and_v_avg_is_what_was_driven() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("goal.csv");
    let e = drive_line_from([2.5, 1.5, 0.0], &log)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("1.50 m from the path's start (1.00, 1.50)") && e.contains("within 1 m"),
        "{e}"
    );
    let m = hfta::yard::record::metrics::Metrics::read(&log).unwrap();
    assert_eq!(m.ended, Some(hfta::yard::record::metrics::Ending::Failed));
    assert!(!m.reached && m.v_avg == 0.0, "{m:?}");
    // Starting 0.6 m along the line: it drives what is left, and v_avg says so.
    let log = dir.path().join("along.csv");
    let m = drive_line_from([1.6, 1.5, 0.0], &log).unwrap();
    assert!(m.reached, "{m:?}");
    assert!(
        m.driven_m > 0.6 && m.driven_m < m.length_m - 0.4,
        "driven {} m of {}",
        m.driven_m,
        m.length_m
    );
    assert!((m.v_avg - m.driven_m / m.time_s).abs() < 1e-9, "{m:?}");
    assert!(m.v_avg <= hfta::rollout::Rover::p3at().max_speed_mps as f64);
}

/// A full disk where the metrics go (their temporary file a link to `/dev/full`, so the
/// write fails with ENOSPC): the drive says the metrics could not be written and how the
/// drive itself ended, keeps its CSV, finishes its MCAP, and leaves no `*.tmp` behind (a
/// 0-byte `run.json.tmp` was left).
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_under_the_metrics_leaves_no_temporary_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.csv");
    let mcap = dir.path().join("run.mcap");
    std::os::unix::fs::symlink("/dev/full", dir.path().join("run.json.tmp")).unwrap();
    // Interrupted before its first cycle: the ending is known, the write is what is tried.
    let stop = std::sync::atomic::AtomicBool::new(true);
    let e = drive_line([1.0, 1.5, 0.0], &log, Some(&mcap), &stop, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run.json") && e.contains("No space left") && e.contains("interrupted"),
        "{e}"
    );
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|f| f.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["run.csv", "run.mcap"]);
    let bytes = std::fs::read(&mcap).unwrap();
    assert!(bytes.ends_with(b"\x89MCAP0\r\n"), "MCAP not finished");
}

/// The metrics refer to the path (its point count and length, the file it came from when
/// there is one) and keep an outline of it, not every point: `--carrot-m 1e-6` wrote a
/// 1.9 GB `run.json`. A path of 150,001 points, the drive interrupted before its first cycle.
#[test]
fn the_metrics_of_a_finely_spaced_path_stay_small() {
    use hfta::yard::record::metrics::{Metrics, OUTLINE_POINTS};
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("fine.csv");
    let pts = line_points(1e-5);
    assert!(pts.len() > 100 * OUTLINE_POINTS, "{}", pts.len());
    let stop = std::sync::atomic::AtomicBool::new(true);
    let _ = drive_points([1.0, 1.5, 0.0], Some(pts.clone()), &log, None, &stop, None);
    let json = log.with_extension("json");
    let bytes = std::fs::metadata(&json).unwrap().len();
    assert!(bytes < 100_000, "{bytes} bytes of metrics");
    let m = Metrics::read(&log).unwrap();
    assert_eq!(m.path_point_count, pts.len() as u64);
    assert_eq!(m.path_points.len(), OUTLINE_POINTS);
    assert_eq!(m.path_points[0], pts[0]);
    assert_eq!(m.path_points[OUTLINE_POINTS - 1], pts[pts.len() - 1]);
    assert!((m.length_m - 1.5).abs() < 1e-3, "{}", m.length_m);
}

/// `--cruise-mps 1e-9` (a time budget of 3.6e10 s) is refused naming the option and the
/// follower's range, as a rover file's `follower.cruise_speed_mps` is.
#[test]
fn a_cruise_speed_below_a_centimetre_a_second_is_refused() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(["drive", "--path"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/mars-yard.paths.json"))
        .args(["--cruise-mps", "1e-9"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--cruise-mps") && err.contains("1e-9") && err.contains("0.01 to 10"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let rover = dir.path().join("slow.toml");
    std::fs::write(
        &rover,
        "base = \"p3at\"\n[follower]\ncruise_speed_mps = 1e-9\n",
    )
    .unwrap();
    let e = hfta::rollout::Rover::load(rover.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("follower.cruise_speed_mps") && e.contains("0.01 to 10 m/s"),
        "{e}"
    );
}

/// Rovers and soils beyond what the terramechanics literature covers are refused naming the
/// field, the value and the range (a 1e-30 kg rover "reached"; a soil of k_c 1e-30 and k_phi 0
/// ranked cheaper than a board; collinear or coincident wheels failed every candidate
/// unexplained); every shipped rover and soil still loads.
#[test]
fn rovers_and_soils_outside_the_literatures_ranges_name_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let rover = |extra: &str| {
        let p = dir.path().join("r.toml");
        std::fs::write(&p, format!("base = \"p3at\"\n{extra}\n")).unwrap();
        hfta::rollout::Rover::load(p.to_str().unwrap()).map_err(|e| e.to_string())
    };
    for (extra, want) in [
        (
            "mass_kg = 1e-30",
            ["field `mass_kg`", "0.1 to 100000 kg", "got 1e-30"],
        ),
        (
            "wheel_radius_m = 1e-6",
            ["field `wheel_radius_m`", "0.01 to 2 m", "got 1e-6"],
        ),
        (
            "max_speed_mps = 1e9",
            ["field `max_speed_mps`", "0.01 to 50 m/s", "got 1e9"],
        ),
        (
            "wheels_b = [[0.3, 0.2], [0.0, 0.2], [-0.3, 0.2]]",
            ["field `wheels_b`", "one line", "collinear"],
        ),
        (
            "wheels_b = [[0.1, 0.2], [0.1, 0.2], [-0.1, -0.2], [0.1, -0.2]]",
            [
                "field `wheels_b[1]`",
                "wheels 0 and 1 are coincident",
                "wheel width",
            ],
        ),
    ] {
        let e = rover(extra).unwrap_err();
        for w in want {
            assert!(e.contains(w), "{extra}: `{w}` not in {e}");
        }
    }
    for r in [hfta::rollout::Rover::p3at(), hfta::rollout::Rover::rocky8()] {
        r.validate(Path::new(&r.name)).unwrap();
    }
    let husky = Path::new(env!("CARGO_MANIFEST_DIR")).join("rovers/husky.toml");
    hfta::rollout::Rover::load(husky.to_str().unwrap()).unwrap();
    let soil = |k_c: &str, k_phi: &str, c: &str, phi: &str| {
        let text = format!(
            "[[soil]]\nname = 'x'\nn = 1.0\nk_c_kn = {k_c}\nk_phi_kn = {k_phi}\nc_kpa = {c}\n\
             phi_deg = {phi}\nk_m = 0.01\ndensity_kg_m3 = 1500\nsource = 's'\n"
        );
        hfta::terrain::SoilLibrary::parse(Path::new("s.toml"), &text).map_err(|e| e.to_string())
    };
    let e = soil("1e-30", "0", "1.0", "30").unwrap_err();
    assert!(
        e.contains("k_phi_kn") && e.contains("pressure-sinkage") && e.contains("at least 10"),
        "{e}"
    );
    let e = soil("5", "1500", "0", "0").unwrap_err();
    assert!(e.contains("phi_deg") && e.contains("shear strength"), "{e}");
    // Wong's softest ground (snow, Sweden) passes.
    soil("10.55", "66.08", "6", "20.7").unwrap();
    let lib = hfta::terrain::SoilLibrary::builtin();
    assert!(lib.names().len() >= 9);
}

/// `--yard X0,Y0,X1,Y1` is a yard's extent in metres: 1e30, or a yard turned inside out, is
/// refused naming the option (the view was made to hold a yard of 1e30 m).
#[test]
fn a_yard_extent_beyond_any_yard_is_refused() {
    for v in ["0,0,1e30,5", "5,0,1,5", "0,nan,5,5"] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_hfta"))
            .args(["drive", "--path"])
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/mars-yard.paths.json"))
            .args(["--yard", v])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{v}: {err}");
        assert!(
            err.contains("--yard") && err.contains("X0,Y0,X1,Y1"),
            "{v}: {err}"
        );
    }
}

/// A drive log of three good rows with one token of row `row`, column `col` replaced.
fn log_with(row: usize, col: usize, token: &str) -> String {
    use hfta::yard::record::log::{LOG_HEADER, LogRow};
    let rows: Vec<String> = (0..3)
        .map(|k| {
            let r = LogRow {
                t_s: k as f64 * 0.1,
                pose: hfta::pose::Pose2::from_array([1.0 + k as f64 * 0.03, 1.5, 0.1]),
                v_cmd_mps: 0.3,
                w_cmd_rps: 0.1,
                cmd_mps: [0.28, 0.32],
                wheels_mps: [0.27, 0.31],
                slip_m: [0.01, -0.01],
                slip_mag_m: 0.014,
                slip_yaw_rad: -0.7,
                path_err_m: 0.02,
                path_err_dir_rad: 1.2,
                phi_err_rad: 0.05,
                carrot_r_m: 0.45,
                controller: "Adaptive".into(),
                soil: String::new(),
            };
            let mut f: Vec<String> = r.to_csv().split(',').map(String::from).collect();
            if k == row {
                f[col] = token.into();
            }
            f.join(",")
        })
        .collect();
    format!("{LOG_HEADER}\n{}\n", rows.join("\n"))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1_000, failure_persistence: None, .. ProptestConfig::default() })]

    /// Any extreme token in any column of any row of a drive log: rows whose every number is
    /// finite and in its range, or an error naming the file, the row's line and the column;
    /// and any cut or flipped byte gives rows or an error, never a panic.
    #[test]
    fn drive_logs_with_extreme_tokens_read_or_name_the_line(
        row in 0..3usize,
        col in 0..20usize,
        token in prop::sample::select(vec![
            "nan", "NaN", "inf", "-inf", "1e300", "-1e300", "1e-300", "", "x", "1e6", "-7",
            "0", "3.2", "Carrot", "Bogus",
        ]),
        cut in 0..2000usize,
        flip in 0..2000usize,
        byte in any::<u8>(),
    ) {
        use hfta::yard::record::log;
        let text = log_with(row, col, token);
        match log::parse(Path::new("m.csv"), &text) {
            Ok(rows) => {
                prop_assert_eq!(rows.len(), 3);
                for r in &rows {
                    prop_assert!(r.t_s.is_finite() && r.t_s >= 0.0);
                    prop_assert!(r.pose.x_m.abs() <= 1e6 && r.pose.y_m.abs() <= 1e6);
                    prop_assert!(r.wheels_mps.iter().all(|v| v.abs() <= 100.0));
                    prop_assert!(r.carrot_r_m.is_finite() && r.carrot_r_m >= 0.0);
                }
            }
            Err(e) => {
                let e = e.to_string();
                prop_assert!(e.contains("m.csv") && e.contains(&format!("line {}", row + 2)), "{}", e);
            }
        }
        let mut bytes = text.into_bytes();
        bytes.truncate(cut.min(bytes.len()));
        if !bytes.is_empty() {
            let k = flip % bytes.len();
            bytes[k] = byte;
        }
        if let Ok(t) = String::from_utf8(bytes) {
            let _ = log::parse(Path::new("m.csv"), &t);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1_000, failure_persistence: None, .. ProptestConfig::default() })]

    /// Any extreme number in any numeric field of a run's metrics JSON: metrics whose numbers
    /// are all in range, or an error naming the file (and the field, where the JSON parses).
    #[test]
    fn metrics_with_extreme_numbers_read_or_name_the_field(
        field in prop::sample::select(vec![
            "length_m", "time_s", "v_avg", "path_error_ms", "delta_avg", "total_slip_m",
            "sigma_avg", "cycles", "link_errors",
        ]),
        v in prop::sample::select(vec![
            "1e300", "-1e300", "1e-300", "-1", "0", "1e6", "1e15", "NaN", "Infinity", "2e308",
            "18446744073709551616", "0.5",
        ]),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.json");
        let text = metrics_json(5, "0.2");
        let at = text.find(&format!("\"{field}\": ")).unwrap() + field.len() + 4;
        let end = at + text[at..].find([',', '}']).unwrap();
        std::fs::write(&p, format!("{}{v}{}", &text[..at], &text[end..])).unwrap();
        match hfta::yard::record::metrics::Metrics::read(&p) {
            Ok(m) => {
                for x in [m.length_m, m.time_s, m.delta_avg, m.total_slip_m] {
                    prop_assert!(x.is_finite() && (0.0..=2e6).contains(&x), "{field} = {v}: {x}");
                }
                prop_assert!(m.v_avg.abs() <= 100.0 && m.sigma_avg.abs() <= 100.0);
            }
            Err(e) => {
                let e = e.to_string();
                prop_assert!(e.contains("m.json"), "{}", e);
                let parses = serde_json::from_str::<serde_json::Value>(
                    &std::fs::read_to_string(&p).unwrap(),
                ).is_ok();
                prop_assert!(!parses || e.contains(field) || e.contains("line"), "{}", e);
            }
        }
    }
}
