//! The figures of `hfta plan`, `hfta map` and `hfta path` carry a framed plot area with
//! ticks, labels and a title (checked on the decoded pixels), SVG copies on `--svg`, and the
//! check itself rejects a bare raster. `hfta train` and `hfta report` figures are checked in
//! `tests/yard.rs`, where their logs are driven.

mod common;

use common::figure::assert_readable_figure;
use common::hfta;

#[test]
fn plan_figures_are_framed_and_labelled_with_svg_copies() {
    let dir = tempfile::tempdir().unwrap();
    let o = hfta()
        .args(["plan", "bump-turns", "--start", "3,3", "--goal", "17,17"])
        .args(["--candidates", "24", "--iterations", "2", "--svg", "--out"])
        .arg(dir.path().join("p.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["p.png", "p-power.png", "p-refine.png"] {
        assert_readable_figure(&dir.path().join(f));
        let svg = std::fs::read_to_string(dir.path().join(f).with_extension("svg")).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<text"),
            "{f}: SVG without text"
        );
    }
    let svg = std::fs::read_to_string(dir.path().join("p.svg")).unwrap();
    for label in [
        "x east (m)",
        "y north (m)",
        "height (m)",
        "HFTA cost",
        "chosen path",
        "D* Lite path",
        "start",
        "goal",
    ] {
        assert!(svg.contains(label), "plan figure lacks `{label}`");
    }
    let power = std::fs::read_to_string(dir.path().join("p-power.svg")).unwrap();
    assert!(power.contains("time (s)") && power.contains("power (W)") && power.contains(" J"));
}

#[test]
fn map_and_path_figures_are_framed_and_labelled() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("m.png");
    let o = hfta()
        .args(["map", "rough-field", "--svg", "--png"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_readable_figure(&png);
    let svg = std::fs::read_to_string(png.with_extension("svg")).unwrap();
    for label in [
        "height (m)",
        "goodness (-)",
        "traversable",
        "not traversable",
        "unknown",
    ] {
        assert!(svg.contains(label), "map figure lacks `{label}`");
    }
    let png = dir.path().join("path.png");
    let o = hfta()
        .args([
            "path",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--candidates",
            "6",
        ])
        .arg("--out")
        .arg(dir.path().join("path.json"))
        .arg("--png")
        .arg(&png)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_readable_figure(&png);
}

/// The check is not vacuous: a raster without axes or text, as the old pictures were, fails.
#[test]
fn the_figure_check_rejects_a_bare_raster() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bare.png");
    let (w, h) = (300u32, 200u32);
    let rgb: Vec<u8> = (0..w * h)
        .flat_map(|k| [(k % 251) as u8, (k / 7 % 256) as u8, 200])
        .collect();
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header().unwrap().write_image_data(&rgb).unwrap();
    }
    std::fs::write(&path, out).unwrap();
    let r = std::panic::catch_unwind(|| assert_readable_figure(&path));
    assert!(r.is_err(), "a bare raster passed the figure check");
}
