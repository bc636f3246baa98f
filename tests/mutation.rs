//! Mutation tests of every file format hfta reads: for each, 1,000 or more mutants of a valid
//! file (a number token replaced by an extreme, a bit flipped, a span deleted, duplicated or
//! cut, junk inserted), each read in-process on a watchdog and, where it reads, used as the
//! product would use it (a terrain's maps, a rover's rollout, a plan file's path). Every
//! mutant must give a value or an error naming its file: 0 panics, 0 runs past 10 s.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use hfta::terrain::Terrain;

/// Mutants per format.
const CASES: usize = 1_000;

/// What a mutant did.
#[derive(Debug, Default)]
struct Tally {
    ok: usize,
    refused: usize,
    panics: Vec<String>,
    hangs: Vec<String>,
    unnamed: Vec<String>,
}

/// Numbers a hostile file holds in place of a sensible one.
const EXTREMES: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e39",
    "1e-40",
    "0",
    "-0",
    "-1",
    "4294967296",
    "18446744073709551616",
    "1e9",
    "-2147483649",
    "0.0000001",
    "\"x\"",
    "",
];

/// The number tokens of `s` (byte ranges).
fn numbers(s: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < s.len() {
        let starts =
            s[i].is_ascii_digit() || (s[i] == b'-' && i + 1 < s.len() && s[i + 1].is_ascii_digit());
        let glued = i > 0 && (s[i - 1].is_ascii_alphanumeric() || s[i - 1] == b'_');
        if starts && !glued {
            let a = i;
            i += 1;
            while i < s.len() && (s[i].is_ascii_digit() || b".eE+-".contains(&s[i])) {
                i += 1;
            }
            out.push((a, i));
        } else {
            i += 1;
        }
    }
    out
}

/// One mutant of `seed`, and a line saying what was done.
fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> (Vec<u8>, String) {
    let mut v = seed.to_vec();
    let n = v.len().max(1);
    let at = rng.random_range(0..n);
    match rng.random_range(0..8) {
        0..=2 => {
            let nums = numbers(&v);
            if nums.is_empty() {
                return (v, "no number".into());
            }
            let (a, b) = nums[rng.random_range(0..nums.len())];
            let x = EXTREMES[rng.random_range(0..EXTREMES.len())];
            let was = String::from_utf8_lossy(&v[a..b]).to_string();
            v.splice(a..b, x.bytes());
            (v, format!("number {was} at byte {a} -> {x:?}"))
        }
        3 => {
            if at < v.len() {
                v[at] ^= 1 << rng.random_range(0..8);
            }
            (v, format!("bit flipped at byte {at}"))
        }
        4 => {
            let len = rng.random_range(1..=16).min(v.len() - at.min(v.len()));
            v.drain(at..(at + len).min(v.len()));
            (v, format!("{len} bytes deleted at {at}"))
        }
        5 => {
            let len = rng.random_range(1..=32).min(v.len() - at.min(v.len()));
            let span: Vec<u8> = v[at..at + len].to_vec();
            v.splice(at..at, span);
            (v, format!("{len} bytes duplicated at {at}"))
        }
        6 => {
            v.truncate(at);
            (v, format!("cut at byte {at}"))
        }
        _ => {
            const JUNK: &[&[u8]] = &[
                b"\"",
                b"{",
                b"]",
                b"=",
                b"\0",
                b"nan",
                b"\n",
                b"[[",
                b"\xff\xfe",
            ];
            let j = JUNK[rng.random_range(0..JUNK.len())];
            v.splice(at.min(v.len())..at.min(v.len()), j.iter().copied());
            (
                v,
                format!("{:?} inserted at {at}", String::from_utf8_lossy(j)),
            )
        }
    }
}

/// Read every mutant of `seed` (written to `dir/name`) with `read`, which returns `Ok` when
/// the file was read and used, or the error's text. Panics, hangs and errors that do not name
/// the file are tallied.
fn sweep(
    name: &str,
    seed: &[u8],
    dir: &Path,
    read: impl Fn(&Path) -> Result<(), String> + Send + Sync + Clone + 'static,
) -> Tally {
    let mut rng = ChaCha8Rng::seed_from_u64(name.bytes().map(u64::from).sum());
    let mut t = Tally::default();
    for k in 0..CASES {
        let (bytes, what) = mutate(seed, &mut rng);
        let path = dir.join(format!("{k}-{name}"));
        std::fs::write(&path, &bytes).unwrap();
        let (tx, rx) = mpsc::channel();
        let (read, p) = (read.clone(), path.clone());
        std::thread::spawn(move || {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&p)));
            let _ = tx.send(r);
        });
        let case = format!("{name} #{k}: {what}");
        match rx.recv_timeout(Duration::from_secs(10)) {
            Ok(Ok(Ok(()))) => t.ok += 1,
            Ok(Ok(Err(e))) => {
                t.refused += 1;
                let file = path.file_name().unwrap().to_string_lossy().to_string();
                if !e.contains(&file) {
                    t.unnamed.push(format!("{case}: {e}"));
                }
            }
            Ok(Err(_)) => t.panics.push(case),
            Err(_) => t.hangs.push(case),
        }
        let _ = std::fs::remove_file(&path);
    }
    t
}

fn check(name: &str, t: Tally) {
    eprintln!(
        "{name}: {CASES} mutants, {} read, {} refused, {} panics, {} hangs, {} errors not naming the file",
        t.ok,
        t.refused,
        t.panics.len(),
        t.hangs.len(),
        t.unnamed.len()
    );
    assert!(t.panics.is_empty(), "{name} panicked on {:#?}", t.panics);
    assert!(t.hangs.is_empty(), "{name} ran past 10 s on {:#?}", t.hangs);
    assert!(
        t.unnamed.is_empty(),
        "{name}: errors without the file: {:#?}",
        &t.unnamed[..t.unnamed.len().min(5)]
    );
    assert!(
        t.refused > CASES / 20,
        "{name}: only {} mutants refused: the mutations miss",
        t.refused
    );
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn msg(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// A terrain read: its maps computed, as every command does next.
fn use_terrain(t: Terrain) -> Result<(), String> {
    let m = hfta::terrain::maps::compute(&t, &Default::default(), t.triage).map_err(msg)?;
    assert_eq!(m.goodness.data.len(), t.height.data.len());
    Ok(())
}

/// A small flat terrain the rover and path mutants are rolled out on.
fn flat() -> Terrain {
    Terrain::from_manifest_text(
        &repo("terrains/flat-mutation.toml"),
        "name = 'flat'\ncell_m = 0.1\n[height.flat]\nsize_m = [8.0, 4.0]\n[soil]\ndefault = 'dry-sand'\n",
    )
    .unwrap()
}

#[test]
fn manifests() {
    let dir = tempfile::tempdir().unwrap();
    let seed = "name = \"m\"\ncell_m = 0.1\ntriage = \"pct:20,80\"\n[height.bumps]\nsize_m = [10.0, 8.0]\nbumps = [{ center_m = [4.0, 4.0], sigma_m = 1.0, height_m = 0.3 }, { center_m = [7.0, 3.0], sigma_m = 0.5, height_m = -0.2 }]\n[soil]\ndefault = \"dry-sand\"\nregions = [{ class = \"wood-board\", rect_m = [1.0, 1.0, 3.0, 2.0] }, { class = \"clay\", circle_m = [6.0, 6.0, 1.5] }]\n[[obstacles]]\nrect_m = [8.0, 0.5, 9.0, 1.5]\n";
    // The seed itself reads.
    let p = dir.path().join("seed.toml");
    std::fs::write(&p, seed).unwrap();
    use_terrain(Terrain::load(p.to_str().unwrap()).unwrap()).unwrap();
    let t = sweep("manifest.toml", seed.as_bytes(), dir.path(), |p| {
        use_terrain(Terrain::load(p.to_str().unwrap()).map_err(msg)?)
    });
    check("manifest", t);
}

#[test]
fn esri_ascii_grids() {
    let dir = tempfile::tempdir().unwrap();
    let mut seed = String::from(
        "ncols 12\nnrows 9\nxllcorner 100.0\nyllcorner 200.0\ncellsize 0.5\nNODATA_value -9999\n",
    );
    for r in 0..9 {
        let row: Vec<String> = (0..12)
            .map(|c| {
                if (r, c) == (4, 4) {
                    "-9999".into()
                } else {
                    format!("{:.2}", 0.1 * (r * c) as f32)
                }
            })
            .collect();
        seed.push_str(&row.join(" "));
        seed.push('\n');
    }
    let t = sweep("dem.asc", seed.as_bytes(), dir.path(), |p| {
        use_terrain(Terrain::load(p.to_str().unwrap()).map_err(msg)?)
    });
    check("ESRI ASCII grid", t);
}

#[test]
fn geotiffs() {
    use std::io::Cursor;
    use tiff::encoder::{TiffEncoder, colortype};
    use tiff::tags::Tag;
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap();
        let mut img = enc.new_image::<colortype::Gray32Float>(16, 12).unwrap();
        let e = img.encoder();
        e.write_tag(Tag::ModelPixelScaleTag, &[30.0f64, 30.0, 0.0][..])
            .unwrap();
        e.write_tag(
            Tag::ModelTiepointTag,
            &[0.0f64, 0.0, 0.0, 500_000.0, 4_500_000.0, 0.0][..],
        )
        .unwrap();
        let keys: [u16; 12] = [1, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 32633];
        e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..]).unwrap();
        let z: Vec<f32> = (0..192).map(|k| 300.0 + (k % 16) as f32 * 0.5).collect();
        img.write_data(&z).unwrap();
    }
    let seed = buf.into_inner();
    let dir = tempfile::tempdir().unwrap();
    let t = sweep("dem.tif", &seed, dir.path(), |p| {
        use_terrain(Terrain::load(p.to_str().unwrap()).map_err(msg)?)
    });
    check("GeoTIFF", t);
}

#[test]
fn rover_files() {
    let seed = std::fs::read(repo("rovers/husky.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ground = std::sync::Arc::new(flat());
    let t = sweep("rover.toml", &seed, dir.path(), move |p| {
        let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
        let r = hfta::rollout::Rover::from_toml(p, &text).map_err(msg)?;
        // Rolled out as a plan would: a rover that reads must simulate.
        let path = hfta::path::NamedPath {
            name: "p".into(),
            points: vec![[1.0, 2.0], [6.0, 2.0]],
        };
        let spec = hfta::rollout::BatchSpec::default();
        let b = hfta::rollout::Batch::new(&ground, &r, &[path], &spec)
            .map_err(|e| format!("{}: {e}", p.display()))?;
        let res = b.run_cpu_with_progress(&mut |_, _| {});
        assert_eq!(res.len(), 1);
        Ok(())
    });
    check("rover TOML", t);
}

#[test]
fn soil_libraries() {
    let seed = std::fs::read(repo("terrains/soils.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let t = sweep("soils.toml", &seed, dir.path(), |p| {
        let lib = hfta::terrain::SoilLibrary::load(p).map_err(msg)?;
        for s in lib.classes() {
            let g = hfta::rollout::kernel::wheel::SoilGpu::from(s);
            let op = hfta::rollout::kernel::wheel::operating_point(&g, 100.0, 0.2, 0.1, 0.08);
            assert!(op.thrust_n.is_finite(), "{}: {op:?}", s.name);
        }
        Ok(())
    });
    check("soils TOML", t);
}

#[test]
fn paths_files() {
    let seed = std::fs::read(repo("terrains/hemisphere.paths.json")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let t = sweep("paths.json", &seed, dir.path(), |p| {
        let f = hfta::path::PathsFile::load(p).map_err(msg)?;
        for path in &f.paths {
            hfta::path::resample_checked(&path.name, &path.points, 0.1)
                .map_err(|e| format!("{}: {e}", p.display()))?;
        }
        Ok(())
    });
    check("paths JSON", t);
}

#[test]
fn truth_worlds() {
    let seed = std::fs::read(repo("terrains/truth/loose-crossing.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let map = std::sync::Arc::new(Terrain::load("mars-yard").unwrap());
    let t = sweep("truth.toml", &seed, dir.path(), move |p| {
        let w = hfta::yard::sim::truth::TruthWorld::load(p).map_err(msg)?;
        w.world(&map).map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(())
    });
    check("truth world", t);
}

/// A short plan of 8 candidates on hemisphere (p3at), its outcome and request.
fn short_plan() -> (
    Terrain,
    hfta::pipeline::PlanRequest,
    hfta::pipeline::PlanOutcome,
) {
    let t = Terrain::load("hemisphere").unwrap();
    let req = hfta::pipeline::PlanRequest::new([12.0, 6.0], [32.0, 6.0])
        .candidates(8)
        .rover(hfta::rollout::Rover::p3at());
    let mut cpu = hfta::rollout::backend::Backend::Cpu;
    let out = hfta::pipeline::plan(&t, &req, &mut cpu, &mut |_, _, _| {}).unwrap();
    (t, req, out)
}

#[test]
fn plan_files() {
    let (t, req, out) = short_plan();
    let f = hfta::plan_file::PlanFile::from_outcome(&t, &req, &out, Vec::new()).unwrap();
    let seed = serde_json::to_vec_pretty(&f).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let t = sweep("plan.json", &seed, dir.path(), |p| {
        let f = hfta::plan_file::PlanFile::read(p).map_err(msg)?;
        // As `hfta drive --plan` takes it: the chosen path resampled at the rover's spacing,
        // its follower set up under the plan's law and step.
        hfta::path::resample_checked("chosen", &f.chosen.points, 0.1)
            .map_err(|e| format!("{}: {e}", p.display()))?;
        f.rover
            .follower_setup(f.law, f.dt_s, 0.1)
            .map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(())
    });
    check("plan.json", t);
}

#[test]
fn rank_shards() {
    let (t, _, _) = short_plan();
    let rover = hfta::rollout::Rover::p3at();
    let spec = hfta::rollout::BatchSpec {
        soil_samples: 2,
        ..Default::default()
    };
    let paths = t.paths.clone();
    let shard = hfta::rollout::shard::ShardId { index: 0, count: 2 };
    let range = shard.paths(paths.len());
    let b = hfta::rollout::Batch::new(&t, &rover, &paths[range.clone()], &spec).unwrap();
    let s = hfta::rollout::shard::RankShard {
        shard,
        terrain: t.name.clone(),
        rover: rover.name.clone(),
        spec,
        weights: Default::default(),
        rank_by: hfta::rollout::cost::RankBy::Mean,
        backend: "cpu".into(),
        names: paths.iter().map(|p| p.name.clone()).collect(),
        first_path: range.start,
        results: b.run_cpu_with_progress(&mut |_, _| {}),
    };
    let seed = serde_json::to_vec_pretty(&s).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let t = sweep("shard.json", &seed, dir.path(), |p| {
        hfta::rollout::shard::RankShard::read(p).map_err(msg)?;
        Ok(())
    });
    check("rank shard", t);
}

const CAMPAIGN: &str = "seed = 3\nrovers = [\"p3at\"]\ncandidates = [8]\nsoil_samples = [1]\n[[terrains]]\nterrain = \"hemisphere\"\npairs = [[12.0, 6.0, 32.0, 6.0]]\n";

#[test]
fn campaign_specs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let t = sweep("spec.toml", CAMPAIGN.as_bytes(), dir.path(), move |p| {
        let _ = std::fs::remove_dir_all(&out);
        hfta::campaign::Campaign::load(p, Some(&out)).map_err(msg)?;
        Ok(())
    });
    check("campaign spec", t);
}

#[test]
fn campaign_expansions_and_results() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("c.toml");
    std::fs::write(&spec, CAMPAIGN).unwrap();
    let c = hfta::campaign::Campaign::load(&spec, None).unwrap();
    let kept = std::fs::read(c.dir.join("expansion.json")).unwrap();
    // A kept expansion, mutated: the campaign loads from it or refuses it.
    let work = tempfile::tempdir().unwrap();
    let s2 = spec.clone();
    let cache = c.dir.join("expansion.json");
    let t = sweep("expansion.json", &kept, work.path(), move |p| {
        std::fs::copy(p, &cache).unwrap();
        // Its errors name the kept file, which stands for the mutant here.
        let r = hfta::campaign::Campaign::load(&s2, None)
            .map(drop)
            .map_err(|e| {
                e.to_string()
                    .replace("expansion.json", &p.file_name().unwrap().to_string_lossy())
            });
        r
    });
    check("campaign expansion", t);
    std::fs::write(c.dir.join("expansion.json"), &kept).unwrap();
    // A job's result, mutated: the merged table reads it as a result or as pending, and says
    // which. (A result that does not read is the job still to run, as after a crash.)
    let c = std::sync::Arc::new(hfta::campaign::Campaign::load(&spec, None).unwrap());
    let job = c.jobs[0].clone();
    let r = hfta::campaign::job::run(&c, &job, &Default::default()).unwrap();
    let seed = serde_json::to_vec_pretty(&r).unwrap();
    let result = c.result_path(&job);
    let t = sweep("result.json", &seed, work.path(), move |p| {
        std::fs::copy(p, &result).unwrap();
        let m = hfta::campaign::table::merge(&c);
        let csv = hfta::campaign::table::csv(&m);
        assert!(csv.lines().count() >= 1);
        match hfta::campaign::job::JobResult::read(p) {
            Some(_) => Ok(()),
            None => Err(format!("{}: read as pending", p.display())),
        }
    });
    check("campaign job result", t);
}

#[test]
fn networks() {
    use hfta::control::neural::{N_HID, N_IN, Net};
    let net = Net {
        w1: (0..N_HID).map(|h| [0.1 * h as f32; N_IN]).collect(),
        b1: vec![0.05; N_HID],
        w2: vec![[0.2; N_HID], [-0.1; N_HID]],
        b2: vec![0.0, 0.1],
        input_scale: [1.0, 2.0, 2.0, 1.5, 1.5],
        top_speed_mps: 0.7,
        trained_on: vec!["carrot,mars-yard,curvy".into()],
        start_speed_mps: 0.3,
        cmd_range_mps: Some([0.0, 0.7]),
    };
    let seed = serde_json::to_vec_pretty(&net).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let t = sweep("net.json", &seed, dir.path(), |p| {
        let n = Net::load(p).map_err(msg)?;
        let (l, r) = n.control(&[0.1, 0.0, 0.0, 0.3, 0.3]);
        assert!(l.is_finite() && r.is_finite(), "{}: {l} {r}", p.display());
        Ok(())
    });
    check("network", t);
}
