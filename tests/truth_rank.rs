//! `hfta rank --truth`: paths rolled out on a truth world's ground. Held against a ground
//! built another way (the soil override `--soil` of every command) and against the map
//! itself, and the truth file's map enforced.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn hfta(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hfta"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn ok(dir: &Path, args: &[&str]) {
    let o = hfta(dir, args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Energy and outcome of every path of a `rank --out` file, by name.
fn ranked(path: &Path) -> Vec<(String, String, f64)> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let mut r: Vec<_> = v["ranking"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["name"].as_str().unwrap().to_string(),
                s["outcome"].as_str().unwrap().to_string(),
                s["energy_j"].as_f64().unwrap(),
            )
        })
        .collect();
    r.sort_by(|a, b| a.0.cmp(&b.0));
    r
}

fn truth(name: &str) -> String {
    let p: PathBuf = [env!("CARGO_MANIFEST_DIR"), "terrains", "truth", name]
        .iter()
        .collect();
    p.display().to_string()
}

#[test]
fn rank_on_the_truth_ground_is_the_ground_built_another_way() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let yard = ["mars-yard", "--rover", "p3at"];
    ok(
        d,
        &[
            &["path"][..],
            &yard[..],
            &[
                "--start",
                "0.5,1.5",
                "--goal",
                "5.5,1.5",
                "--candidates",
                "12",
            ],
            &["--smooth", "--out", "paths.json"],
        ]
        .concat(),
    );
    let rank = |extra: &[&str], out: &str| {
        let args = [
            &["rank"][..],
            &yard[..],
            &["--paths", "paths.json", "--out", out],
            extra,
        ]
        .concat();
        ok(d, &args);
        ranked(&d.join(out))
    };
    // firm-yard swaps both of the yard's sands for wood-board: the ground `--soil` makes.
    let firm = rank(&["--truth", &truth("firm-yard.toml")], "firm.json");
    let wood = rank(&["--soil", "wood-board"], "wood.json");
    assert_eq!(firm.len(), 12);
    for (a, b) in firm.iter().zip(&wood) {
        assert_eq!((&a.0, &a.1), (&b.0, &b.1));
        assert!((a.2 - b.2).abs() <= 1e-6 * b.2, "{a:?} against {b:?}");
    }
    // ... and on it every path spends far less than on the map's sand.
    let map = rank(&[], "map.json");
    for (a, m) in firm.iter().zip(&map) {
        assert!(a.2 < 0.5 * m.2, "{a:?} against the map's {m:?}");
    }
}

#[test]
fn rank_truth_refuses_another_map() {
    let dir = tempfile::tempdir().unwrap();
    let o = hfta(
        dir.path(),
        &["rank", "rough-field", "--truth", &truth("firm-yard.toml")],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("not the map the truth file names (`mars-yard`)"),
        "{e}"
    );
}
