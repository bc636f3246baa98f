//! Every command that takes a terrain opens it the one way (`terrain::open`), so each terrain
//! option it accepts changes what it works on. `--window` cuts DEMs only: on a generated
//! terrain every command must refuse it naming `height.window` (before, `validate` ignored it
//! and planned on the whole terrain); on a DEM it must change the grid. `--triage` must reach
//! the maps of every command that makes maps.

mod common;

use std::path::Path;
use std::process::Output;

fn run(args: &[String]) -> Output {
    common::hfta().args(args).output().expect("hfta runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `words` as owned arguments.
fn args(words: &[&str]) -> Vec<String> {
    words.iter().map(|w| w.to_string()).collect()
}

/// The three commands that plan from `start` to `goal` on `terrain`, each writing into `dir`.
fn planners(terrain: &str, start: &str, goal: &str, dir: &Path) -> Vec<Vec<String>> {
    let out = |f: &str| dir.join(f).display().to_string();
    [
        ("plan", "--out", out("p.json")),
        ("path", "--out", out("path.json")),
        ("validate", "--out-dir", out("v")),
    ]
    .into_iter()
    .map(|(cmd, flag, file)| {
        let mut a = args(&[cmd, terrain, "--start", start, "--goal", goal, flag]);
        a.push(file);
        a
    })
    .collect()
}

/// Run `command` with `extra`: it must fail, its stderr naming `what`.
fn refused(command: &[String], extra: &[&str], what: &str, why: &str) {
    let mut a = command.to_vec();
    a.extend(args(extra));
    let o = run(&a);
    assert!(!o.status.success(), "{}: {why}", a[0]);
    assert!(stderr(&o).contains(what), "{}: {}", a[0], stderr(&o));
}

/// Run `command`: it must succeed, its stderr saying `what`.
fn says(command: &[String], what: &str) {
    let o = run(command);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains(what), "{}", stderr(&o));
}

#[test]
fn every_terrain_command_applies_the_window() {
    let d = tempfile::tempdir().unwrap();
    let png = d.path().join("m.png").display().to_string();
    let mut commands = planners("hemisphere", "12,6", "32,6", d.path());
    commands.push(args(&["map", "hemisphere", "--png", &png]));
    commands.push(args(&["rank", "hemisphere"]));
    commands.push(args(&[
        "sim-robot",
        "--terrain",
        "hemisphere",
        "--listen",
        "127.0.0.1:0",
    ]));
    for c in &commands {
        refused(
            c,
            &["--window", "0,0,5,5"],
            "height.window",
            "accepted a window on a generated terrain",
        );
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
    says(&args(&["map", &dem, "--png", &png]), "40 x 40 cells");
    says(
        &args(&["map", &dem, "--png", &png, "--window", "0,0,10,10"]),
        "20 x 20 cells",
    );
    // Planning and validation on the cut DEM: a goal beyond the window is off its map.
    for c in planners(&dem, "3,3", "15,15", d.path()) {
        refused(
            &c,
            &["--window", "0,0,10,10", "--candidates", "4"],
            "goal",
            "planned to a goal outside the window",
        );
    }
}

#[test]
fn triage_reaches_the_maps_of_every_command_that_makes_them() {
    let d = tempfile::tempdir().unwrap();
    let png = d.path().join("m.png").display().to_string();
    // Goodness lies in 0..1 and only flat cells reach 1: at abs:1,1 every sloping cell is not
    // traversable, the start of hfta-512 among them (it lies near the hemisphere's foot).
    says(
        &args(&["map", "hemisphere", "--png", &png, "--triage", "abs:1,1"]),
        "thresholds 1.000 / 1.000",
    );
    for c in planners("hemisphere", "12,6", "32,6", d.path()) {
        refused(
            &c,
            &["--triage", "abs:1,1"],
            "not-traversable",
            "planned on ground triaged all not traversable",
        );
    }
}
