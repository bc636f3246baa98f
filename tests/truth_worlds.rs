//! Truth worlds (`hfta::yard::sim::truth`): the loader's errors, what each kind of difference
//! changes and nothing else, the scatter's spread against `--soil-samples`' sigmas, seeds, the
//! height error's bound, the shipped scenarios, one closed-loop validation in a world that is
//! firmer than the map, and an in-process drive of every shipped scenario learning the ground
//! and re-ranking.

mod common;

use std::path::{Path, PathBuf};

use hfta::pipeline::PlanRequest;
use hfta::rollout::Rover;
use hfta::rollout::backend::Backend;
use hfta::terrain::Terrain;
use hfta::yard::review::validate::{self, DrivenWorld, ValidateRequest};
use hfta::yard::sim::truth::TruthWorld;

fn parse(text: &str) -> Result<TruthWorld, String> {
    TruthWorld::parse(Path::new("scenario.toml"), text).map_err(|e| e.to_string())
}

fn world(text: &str) -> (Terrain, Terrain) {
    let w = parse(text).unwrap();
    let map = w.open_map().unwrap();
    let world = w.world(&map).unwrap();
    (map, world)
}

/// The class name of cell `k`, without a scatter variant's `#n`.
fn base(t: &Terrain, k: usize) -> &str {
    let n = &t.soils[t.soil.data[k] as usize].name;
    n.split('#').next().unwrap()
}

const HEAD: &str = "terrain = \"mars-yard\"\nsays = \"test\"\nseed = 1\n";

#[test]
fn loader_errors_name_the_file_the_field_and_what_was_expected() {
    let cases = [
        (format!("{HEAD}sead = 3\n"), "sead"),
        (
            format!("{HEAD}[[swap]]\nfrom = \"beach-sand\"\nto = \"quicksand\"\n"),
            "swap[0].to",
        ),
        (format!("{HEAD}[height]\nsigma_m = 0.02\n"), "height.sigma_m"),
        (format!("{HEAD}[scatter]\nwidth = -1.0\n"), "scatter.width"),
        (
            format!("{HEAD}[[patch]]\nto = \"dry-sand\"\ncentre_m = [1.0, 1.0]\n"),
            "patch[0].radius_m",
        ),
        (
            format!("{HEAD}[[patch]]\nto = \"dry-sand\"\nrect_m = [50.0, 50.0, 60.0, 60.0]\n"),
            "patch[0].rect_m",
        ),
        (
            format!("{HEAD}[[swap]]\nfrom = \"clay\"\nto = \"dry-sand\"\n"),
            "swap[0].from",
        ),
        (
            "terrain = \"mars-yard\"\nsays = \"x\"\nseed = 1\n[scatter]\nwidth = 1.0\nvariants = 100\n"
                .into(),
            "scatter.variants",
        ),
        (
            "terrain = \"no-such-yard\"\nsays = \"x\"\nseed = 1\n".into(),
            "terrain",
        ),
    ];
    for (text, field) in cases {
        let e = parse(&text).unwrap_err();
        assert!(
            e.contains("scenario.toml") && e.contains(field),
            "{field}: {e}"
        );
    }
    // Unknown classes list the known ones; the sigma names the cell it must stay under.
    let e = parse(&format!(
        "{HEAD}[[patch]]\nto = \"quicksand\"\nrect_m = [0.0, 0.0, 1.0, 1.0]\n"
    ))
    .unwrap_err();
    assert!(
        e.contains("quicksand") && e.contains("dry-sand, sandy-loam"),
        "{e}"
    );
    let e = parse(&format!("{HEAD}[height]\nsigma_m = 0.05\n")).unwrap_err();
    assert!(e.contains("0.02") && e.contains("0.05"), "{e}");
    // A class on the map, but gone by the time the swap reads it.
    let e = parse(&format!(
        "{HEAD}[[swap]]\nfrom = \"wood-board\"\nto = \"dry-sand\"\n[[swap]]\nfrom = \"wood-board\"\nto = \"clay\"\n"
    ))
    .unwrap_err();
    assert!(e.contains("swap[1].from"), "{e}");
    // An empty file, read from disk: the file and the missing field.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("empty.toml");
    std::fs::write(&p, "").unwrap();
    let e = TruthWorld::load(&p).unwrap_err().to_string();
    assert!(e.contains("empty.toml") && e.contains("terrain"), "{e}");
    let e = parse("terrain = \"mars-yard\"\nsays = \"\"\nseed = 1\n").unwrap_err();
    assert!(e.contains("says"), "{e}");
}

#[test]
fn a_swap_changes_exactly_the_cells_of_its_class() {
    let (map, w) = world(&format!(
        "{HEAD}[[swap]]\nfrom = \"wood-board\"\nto = \"dry-sand\"\n"
    ));
    let mut swapped = 0;
    for k in 0..map.soil.data.len() {
        if base(&map, k) == "wood-board" {
            assert_eq!(base(&w, k), "dry-sand");
            swapped += 1;
        } else {
            assert_eq!(base(&w, k), base(&map, k), "cell {k}");
        }
    }
    assert!(swapped > 1000, "{swapped}");
    assert!(w.soils.iter().all(|s| s.name != "wood-board"));
    assert_eq!(w.height.data, map.height.data);
    assert_eq!(w.obstacle.data, map.obstacle.data);
}

#[test]
fn a_patch_changes_exactly_the_cells_in_its_region() {
    let (map, w) = world(&format!(
        "{HEAD}[[patch]]\nto = \"dry-sand\"\ncentre_m = [3.0, 1.5]\nradius_m = 0.5\nrect_m = [0.0, 0.0, 0.8, 0.4]\n\
         [[patch]]\nfrom = \"wood-board\"\nto = \"clay\"\nrect_m = [2.0, 0.0, 6.0, 3.0]\n"
    ));
    let g = &map.soil;
    let (mut in_patch, mut clayed) = (0, 0);
    for j in 0..g.ny {
        for i in 0..g.nx {
            let k = g.idx(i, j);
            let [x, y] = g.center_w(i, j);
            let disc = (x - 3.0).powi(2) + (y - 1.5).powi(2) <= 0.25;
            let rect = x <= 0.8 && y <= 0.4;
            let board_east = base(&map, k) == "wood-board" && x >= 2.0;
            let want = if board_east {
                "clay"
            } else if disc || rect {
                "dry-sand"
            } else {
                base(&map, k)
            };
            assert_eq!(base(&w, k), want, "cell ({i}, {j}) at ({x}, {y})");
            in_patch += (disc || rect) as usize;
            clayed += board_east as usize;
        }
    }
    assert!(in_patch > 2000 && clayed > 100, "{in_patch} {clayed}");
}

/// The log-standard deviation over cells of class `class`'s `param` in `w`, against `map`'s
/// nominal value.
fn log_sd(
    map: &Terrain,
    w: &Terrain,
    class: &str,
    param: fn(&hfta::terrain::SoilParams) -> f32,
) -> f64 {
    let nominal = param(map.soils.iter().find(|s| s.name == class).unwrap()) as f64;
    let logs: Vec<f64> = (0..w.soil.data.len())
        .filter(|&k| base(w, k) == class)
        .map(|k| (param(&w.soils[w.soil.data[k] as usize]) as f64 / nominal).ln())
        .collect();
    let n = logs.len() as f64;
    let mean = logs.iter().sum::<f64>() / n;
    (logs.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n).sqrt()
}

#[test]
fn the_scatter_spreads_the_parameters_by_the_requested_width() {
    // --soil-samples' log-normal sigma of k_c and k_phi, written out here (SIGMA_MODULI).
    let sigma_moduli = 0.3;
    let sigma_k = 0.25;
    for width in [1.0, 2.0] {
        let (map, w) = world(&format!(
            "{HEAD}[scatter]\nwidth = {width}\nvariants = 32\n"
        ));
        assert_eq!(w.soils.len(), 3 * 32);
        for k in 0..map.soil.data.len() {
            assert_eq!(base(&w, k), base(&map, k));
        }
        let sd = log_sd(&map, &w, "beach-sand", |s| s.k_phi);
        let want = sigma_moduli * width;
        assert!(
            (sd / want - 1.0).abs() < 0.1,
            "width {width}: k_phi log-sd {sd} vs {want}"
        );
        let sd = log_sd(&map, &w, "beach-sand", |s| s.k_shear_m);
        let want = sigma_k * width;
        assert!(
            (sd / want - 1.0).abs() < 0.1,
            "width {width}: K log-sd {sd} vs {want}"
        );
        // The sinkage exponent and density are not scattered.
        assert!(w.soils.iter().all(|s| {
            let b = map
                .soils
                .iter()
                .find(|m| s.name.starts_with(&format!("{}#", m.name)))
                .unwrap();
            s.n == b.n && s.density_kg_m3 == b.density_kg_m3
        }));
    }
}

#[test]
fn the_same_seed_gives_the_same_world_and_another_seed_another() {
    let text = |seed: u64| {
        format!(
            "terrain = \"rough-field\"\nsays = \"x\"\nseed = {seed}\n[scatter]\nwidth = 1.0\n[height]\nsigma_m = 0.02\n"
        )
    };
    let (_, a) = world(&text(7));
    let (_, b) = world(&text(7));
    let (_, c) = world(&text(8));
    assert_eq!(a.soil.data, b.soil.data);
    assert_eq!(a.soils, b.soils);
    assert_eq!(a.height.data, b.height.data);
    assert_ne!(a.soil.data, c.soil.data);
    assert_ne!(a.soils, c.soils);
    assert_ne!(a.height.data, c.height.data);
}

#[test]
fn the_height_error_has_its_rms_stays_below_the_cell_and_is_smooth() {
    let (map, w) = world(
        "terrain = \"rough-field\"\nsays = \"x\"\nseed = 3\n[height]\nsigma_m = 0.05\ncorrelation_m = 1.0\n",
    );
    let g = &map.height;
    let dz: Vec<f64> = w
        .height
        .data
        .iter()
        .zip(&g.data)
        .map(|(a, b)| (a - b) as f64)
        .collect();
    let rms = (dz.iter().map(|d| d * d).sum::<f64>() / dz.len() as f64).sqrt();
    assert!((rms / 0.05 - 1.0).abs() < 0.01, "{rms}");
    assert!(rms < g.cell_m as f64);
    // Smooth: neighbouring cells' errors differ by much less than the error itself.
    let mut d2 = 0.0;
    for j in 0..g.ny {
        for i in 1..g.nx {
            d2 += (dz[g.idx(i, j)] - dz[g.idx(i - 1, j)]).powi(2);
        }
    }
    let step_rms = (d2 / (g.ny * (g.nx - 1)) as f64).sqrt();
    assert!(step_rms < 0.3 * rms, "{step_rms} vs {rms}");
    assert_eq!(w.soil.data, map.soil.data);
}

/// The shipped scenarios, each with what its `says` line claims, checked on the world.
fn shipped() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/truth");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_shipped_scenario_loads_and_differs_from_its_map_as_it_says() {
    let files = shipped();
    assert!(files.len() >= 5, "{files:?}");
    for f in files {
        let t = TruthWorld::load(&f).unwrap();
        let map = t.open_map().unwrap();
        let w = t.world(&map).unwrap();
        let stem = f.file_stem().unwrap().to_str().unwrap();
        assert!(!t.says.is_empty());
        let n = map.soil.data.len();
        let cells = |pred: &dyn Fn(usize) -> bool| (0..n).filter(|&k| pred(k)).count();
        let changed = cells(&|k| base(&w, k) != base(&map, k));
        match stem {
            "boards-sanded" => {
                assert_eq!(cells(&|k| base(&w, k) == "wood-board"), 0);
                assert_eq!(cells(&|k| base(&w, k) == "sand-board"), 0);
                let wood = cells(&|k| base(&map, k) == "wood-board");
                let boards = wood + cells(&|k| base(&map, k) == "sand-board");
                assert_eq!(changed, boards);
                assert_eq!(
                    cells(&|k| base(&map, k) == "wood-board" && base(&w, k) == "beach-sand"),
                    wood
                );
            }
            "loose-crossing" => {
                // The straight default route (0.5, 1.5) -> (5.5, 1.5) crosses 1 m of dry sand.
                let on_route = (0..550)
                    .filter(|s| {
                        let (i, j) = map.soil.cell_of([0.5 + *s as f32 * 0.01, 1.5]).unwrap();
                        base(&w, map.soil.idx(i, j)) == "dry-sand"
                    })
                    .count();
                assert!((95..=105).contains(&on_route), "{on_route}");
                assert_eq!(changed, cells(&|k| base(&w, k) == "dry-sand"));
            }
            "firm-yard" => {
                assert_eq!(w.soils.len(), 1);
                assert_eq!(w.soils[0].name, "wood-board");
                assert!(changed > n / 2);
            }
            "yard-scatter" => {
                assert_eq!(changed, 0);
                assert_eq!(w.soils.len(), map.soils.len() * 16);
                let sd = log_sd(&map, &w, "beach-sand", |s| s.k_phi);
                assert!((sd / 0.3 - 1.0).abs() < 0.15, "{sd}");
            }
            "field-swapped" => {
                assert_eq!(cells(&|k| base(&w, k) == "roams-sand"), 0);
                assert_eq!(changed, cells(&|k| base(&map, k) == "roams-sand"));
            }
            "field-hidden" => {
                let route = |name: &str| {
                    (0..800)
                        .filter(|s| {
                            let (i, j) = map.soil.cell_of([2.0 + *s as f32 * 0.01, 8.0]).unwrap();
                            base(&w, map.soil.idx(i, j)) == name
                        })
                        .count()
                };
                assert!(route("dry-sand") > 100 && route("mars-simulant") > 50);
                let sd = log_sd(&map, &w, "roams-sand", |s| s.k_phi);
                assert!((sd / 0.6 - 1.0).abs() < 0.15, "{sd}");
                let dz: f64 = w
                    .height
                    .data
                    .iter()
                    .zip(&map.height.data)
                    .map(|(a, b)| ((a - b) as f64).powi(2))
                    .sum();
                let rms = (dz / n as f64).sqrt();
                assert!((rms / 0.03 - 1.0).abs() < 0.01, "{rms}");
            }
            other => panic!("{other}: a shipped scenario without a check of what it says"),
        }
    }
}

#[test]
fn firmer_ground_than_the_map_drives_on_less_energy_than_predicted() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/truth/firm-yard.toml");
    let truth = TruthWorld::load(&f).unwrap();
    let map = truth.open_map().unwrap();
    let world = truth.world(&map).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let req = ValidateRequest {
        learn: false,
        replan: hfta::replan::ReplanMode::Off,
        replan_backend: hfta::rollout::backend::BackendChoice::Cpu,
        height_error: None,
        terrain: &map,
        world: Some(DrivenWorld {
            terrain: &world,
            file: &f,
            says: &truth.says,
        }),
        plan: PlanRequest::new([0.5, 1.5], [2.5, 1.4])
            .candidates(8)
            .rover(Rover::p3at()),
        drive: 2,
        sim: Default::default(),
        log_dir: dir.path(),
    };
    let t0 = std::time::Instant::now();
    let report = validate::validate(&req, &mut Backend::Cpu, &mut |_| {}).unwrap();
    print!("{}", validate::table(&report.rows));
    eprintln!("two drives in {:.1} s", t0.elapsed().as_secs_f64());
    assert_eq!(report.truth.as_ref().unwrap().says, truth.says);
    assert_eq!(report.rows.len(), 2);
    for r in &report.rows {
        let m = r
            .executed
            .as_ref()
            .unwrap_or_else(|| panic!("{:?}", r.error));
        assert!(m.reached, "{}", r.name);
        let e = m.energy_j.unwrap();
        // Wood costs about a third of beach sand's energy per metre on the yard.
        assert!(
            e < 0.8 * r.predicted.energy_j as f64,
            "{}: {e} J driven, {} J predicted",
            r.name,
            r.predicted.energy_j
        );
    }
}

#[test]
fn the_commands_take_the_map_from_the_truth_file_and_refuse_what_contradicts_it() {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/truth/firm-yard.toml");
    let f = f.display().to_string();
    let run = |a: &[&str]| {
        let o = common::hfta().args(a).output().expect("hfta runs");
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let pair = ["--start", "0.5,1.5", "--goal", "5.5,1.5"];
    let validate = |extra: &[&str]| {
        let mut a = vec!["validate"];
        a.extend(extra);
        a.extend(pair);
        run(&a)
    };
    // Another map than the file's.
    let (ok, e) = validate(&["rough-field", "--truth", &f]);
    assert!(
        !ok && e.contains("not the map the truth file names") && e.contains("mars-yard"),
        "{e}"
    );
    // A soil override beside a file that says what the ground is.
    let (ok, e) = validate(&["--truth", &f, "--soil", "beach-sand"]);
    assert!(!ok && e.contains("--soil") && e.contains("--truth"), "{e}");
    // Neither a terrain nor a truth file.
    let (ok, e) = validate(&[]);
    assert!(!ok && e.contains("TERRAIN"), "{e}");
    let (ok, e) = run(&["sim-robot", "--truth", &f, "--soil", "wood-board"]);
    assert!(!ok && e.contains("--soil") && e.contains("--truth"), "{e}");
    let (ok, e) = run(&["sim-robot", "--truth", "no-such-world.toml"]);
    assert!(!ok && e.contains("no-such-world.toml"), "{e}");
}

/// The start and goal the README's tables drive each shipped scenario between.
fn pair(t: &Terrain) -> ([f32; 2], [f32; 2]) {
    match t.name.as_str() {
        "rough-field" => ([2.0, 8.0], [10.0, 8.0]),
        _ => ([0.5, 1.5], [5.5, 1.5]),
    }
}

/// Every shipped scenario driven in process, as `hfta validate --truth W --learn --replan auto
/// --drive 2 --candidates 8` does: every drive reaches (a drive that struck an obstacle or got
/// stuck would not), each learns (filter reports, the rest predicted after 2 m of the chosen path) and keeps a
/// decision log with a reason for every re-ranking; on the firm world the estimate settles on
/// firm ground. The scenarios run side by side (real time, about a minute in all).
#[test]
fn every_shipped_scenario_is_driven_learning_the_ground_and_re_ranking() {
    let runs: Vec<_> = shipped()
        .into_iter()
        .map(|f| {
            std::thread::spawn(move || {
                let truth = TruthWorld::load(&f).unwrap();
                let map = truth.open_map().unwrap();
                let world = truth.world(&map).unwrap();
                let dir = tempfile::tempdir().unwrap();
                let (start, goal) = pair(&map);
                let req = ValidateRequest {
                    learn: true,
                    replan: hfta::replan::ReplanMode::Auto,
                    replan_backend: hfta::rollout::backend::BackendChoice::Cpu,
                    height_error: None,
                    terrain: &map,
                    world: Some(DrivenWorld {
                        terrain: &world,
                        file: &f,
                        says: &truth.says,
                    }),
                    plan: PlanRequest::new(start, goal)
                        .candidates(8)
                        .rover(Rover::p3at()),
                    drive: 2,
                    sim: Default::default(),
                    log_dir: dir.path(),
                };
                let report = validate::validate(&req, &mut Backend::Cpu, &mut |_| {}).unwrap();
                (f, report)
            })
        })
        .collect();
    for run in runs {
        let (f, report) = run.join().unwrap();
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        print!("{name}\n{}", validate::table(&report.rows));
        assert_eq!(report.rows.len(), 2, "{name}");
        for r in &report.rows {
            let m = r
                .executed
                .as_ref()
                .unwrap_or_else(|| panic!("{name} {}: {:?}", r.name, r.error));
            assert!(m.reached, "{name} {}: {:?}", r.name, m.why);
            let l = m.learning.as_ref().expect("a learning drive reports");
            assert!(l.reports > 0, "{name} {}", r.name);
            assert!(!l.decisions.is_empty(), "{name} {}", r.name);
            assert!(l.decisions.iter().all(|d| !d.why.is_empty()), "{name}");
            if r.rank == 1 {
                assert!(l.rest.is_some(), "{name}: the rest after 2 m");
            }
            if name == "firm-yard" {
                let c = &l.estimate.classes[0];
                assert_eq!(c.likely, "wood-board", "{name} {}: {c:?}", r.name);
            }
        }
    }
}
