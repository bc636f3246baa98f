//! Every command that takes a terrain opens it the one way (`terrain::open`), so each terrain
//! option it accepts changes what it works on. `--window` cuts DEMs only: on a generated
//! terrain every command must refuse it naming `height.window` (before, `validate` ignored it
//! and planned on the whole terrain); on a DEM it must change the grid. `--triage` must reach
//! the maps of every command that makes maps.

mod common;

use std::process::Output;

fn run(args: &[&str]) -> Output {
    common::hfta().args(args).output().expect("hfta runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn every_terrain_command_applies_the_window() {
    let d = tempfile::tempdir().unwrap();
    let out = |f: &str| d.path().join(f).display().to_string();
    let (plan, png, path, vdir) = (out("p.json"), out("m.png"), out("path.json"), out("v"));
    let commands: [Vec<&str>; 6] = [
        vec![
            "plan",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--out",
            &plan,
        ],
        vec!["map", "hemisphere", "--png", &png],
        vec![
            "path",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--out",
            &path,
        ],
        vec![
            "validate",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--out-dir",
            &vdir,
        ],
        vec!["rank", "hemisphere"],
        vec![
            "sim-robot",
            "--terrain",
            "hemisphere",
            "--listen",
            "127.0.0.1:0",
        ],
    ];
    for c in &commands {
        let mut args = c.clone();
        args.extend(["--window", "0,0,5,5"]);
        let o = run(&args);
        assert!(
            !o.status.success(),
            "{} accepted a window on a generated terrain",
            c[0]
        );
        let e = stderr(&o);
        assert!(e.contains("height.window"), "{}: {e}", c[0]);
    }
}

#[test]
fn a_window_cuts_a_dem_for_every_command() {
    let d = tempfile::tempdir().unwrap();
    let dem = d.path().join("field.asc");
    let n = 40;
    let mut asc = format!("ncols {n}\nnrows {n}\nxllcorner 0\nyllcorner 0\ncellsize 0.5\n");
    for i in 0..n {
        let row: Vec<String> = (0..n)
            .map(|j| format!("{:.3}", 0.01 * ((i * 7 + j * 3) % 5) as f32))
            .collect();
        asc += &(row.join(" ") + "\n");
    }
    std::fs::write(&dem, asc).unwrap();
    let dem = dem.display().to_string();
    let png = d.path().join("m.png").display().to_string();
    let whole = run(&["map", &dem, "--png", &png]);
    assert!(whole.status.success(), "{}", stderr(&whole));
    assert!(
        stderr(&whole).contains("40 x 40 cells"),
        "{}",
        stderr(&whole)
    );
    let cut = run(&["map", &dem, "--png", &png, "--window", "0,0,10,10"]);
    assert!(cut.status.success(), "{}", stderr(&cut));
    assert!(stderr(&cut).contains("20 x 20 cells"), "{}", stderr(&cut));
    // Planning and validation on the cut DEM: a goal beyond the window is off its map.
    let vdir = d.path().join("v").display().to_string();
    let plan = d.path().join("p.json").display().to_string();
    for c in [
        vec![
            "plan", &dem, "--start", "3,3", "--goal", "15,15", "--out", &plan,
        ],
        vec![
            "validate",
            &dem,
            "--start",
            "3,3",
            "--goal",
            "15,15",
            "--out-dir",
            &vdir,
        ],
        vec![
            "path", &dem, "--start", "3,3", "--goal", "15,15", "--out", &plan,
        ],
    ] {
        let mut args = c.clone();
        args.extend(["--window", "0,0,10,10", "--candidates", "4"]);
        let o = run(&args);
        assert!(
            !o.status.success(),
            "{}: planned to a goal outside the window",
            c[0]
        );
        assert!(stderr(&o).contains("goal"), "{}: {}", c[0], stderr(&o));
    }
}

#[test]
fn triage_reaches_the_maps_of_every_command_that_makes_them() {
    let d = tempfile::tempdir().unwrap();
    let out = |f: &str| d.path().join(f).display().to_string();
    let (plan, png, path, vdir) = (out("p.json"), out("m.png"), out("path.json"), out("v"));
    // Goodness lies in 0..1 and only flat cells reach 1: at abs:1,1 every sloping cell is not
    // traversable, the start of hfta-512 among them (it lies near the hemisphere's foot).
    let o = run(&["map", "hemisphere", "--png", &png, "--triage", "abs:1,1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("thresholds 1.000 / 1.000"),
        "{}",
        stderr(&o)
    );
    for c in [
        vec![
            "plan",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--out",
            &plan,
        ],
        vec![
            "path",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--out",
            &path,
        ],
        vec![
            "validate",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--out-dir",
            &vdir,
        ],
    ] {
        let mut args = c.clone();
        args.extend(["--triage", "abs:1,1"]);
        let o = run(&args);
        assert!(
            !o.status.success(),
            "{}: planned on ground triaged all not traversable",
            c[0]
        );
        assert!(
            stderr(&o).contains("not-traversable"),
            "{}: {}",
            c[0],
            stderr(&o)
        );
    }
}
