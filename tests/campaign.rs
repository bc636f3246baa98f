//! Campaigns: a spec of 42 jobs over three terrains run locally with a pool, and the same
//! spec through a real single-node SLURM cluster started here (`scripts/slurm-local.sh`):
//! an array task cancelled mid-run with `scancel`, the campaign resubmitted, finished jobs not
//! rerun, and the merged table byte-identical to the local one. Also `hfta rank --shard`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn hfta() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hfta"))
}

fn ok(o: Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// 3 terrains x 7 pairs (hemisphere: one explicit, six random) x 2 rovers = 42 jobs.
const SPEC: &str = r#"
seed = 5
rovers = ["rocky8", "p3at"]
candidates = [64]
soil_samples = [2]
[[terrains]]
terrain = "hemisphere"
pairs = [[12, 6, 32, 6]]
random_pairs = 6
[[terrains]]
terrain = "bump-turns"
random_pairs = 7
[[terrains]]
terrain = "rough-field"
random_pairs = 7
"#;

fn results_in(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let Ok(rd) = std::fs::read_dir(dir.join("jobs")) else {
        return BTreeMap::new();
    };
    rd.filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().to_string(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_local_campaign_resumes_and_merges() {
    let d = tempfile::tempdir().unwrap();
    let spec = d.path().join("c.toml");
    // 2 + 1 + 1 pairs x 2 rovers.
    let small = SPEC
        .replace("random_pairs = 7", "random_pairs = 1")
        .replace("random_pairs = 6", "random_pairs = 1");
    std::fs::write(&spec, small).unwrap();
    let jobs = ok(hfta()
        .args(["campaign", "jobs"])
        .arg(&spec)
        .output()
        .unwrap());
    assert!(jobs.contains("8 jobs"), "{jobs}");
    // A first run, then a rerun that finds everything finished.
    let out = ok(hfta()
        .args(["campaign", "run", "--jobs", "2"])
        .arg(&spec)
        .output()
        .unwrap());
    assert!(out.contains("8 done, 0 failed, 0 pending"), "{out}");
    let first = results_in(&d.path().join("c"));
    assert_eq!(first.len(), 8);
    // Losing a result (a crash before its rename) reruns that job alone.
    let lost = first.keys().nth(3).unwrap().clone();
    std::fs::remove_file(d.path().join("c/jobs").join(&lost)).unwrap();
    let out = ok(hfta()
        .args(["campaign", "run"])
        .arg(&spec)
        .output()
        .unwrap());
    assert!(out.contains("7 finished, 1 to run"), "{out}");
    let second = results_in(&d.path().join("c"));
    for (k, v) in &first {
        if *k != lost {
            assert_eq!(&second[k], v, "{k} was rerun");
        }
    }
    let st = ok(hfta()
        .args(["campaign", "status"])
        .arg(&spec)
        .output()
        .unwrap());
    assert!(st.contains("8 done, 0 failed, 0 pending"), "{st}");
    let m = ok(hfta()
        .args(["campaign", "merge"])
        .arg(&spec)
        .output()
        .unwrap());
    assert!(m.contains("results.csv"), "{m}");
    let csv = std::fs::read_to_string(d.path().join("c/results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("c/results.json")).unwrap()).unwrap();
    assert_eq!(j["rows"].as_array().unwrap().len(), 8);
    // A spec error names the file and the field.
    std::fs::write(
        &spec,
        "candidates = [0]\n[[terrains]]\nterrain = 'hemisphere'\npairs = [[1,1,2,2]]\n",
    )
    .unwrap();
    let o = hfta()
        .args(["campaign", "run"])
        .arg(&spec)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("c.toml") && e.contains("candidates"),
        "{e}"
    );
}

/// A single-node SLURM cluster under a temporary folder, stopped on drop.
struct LocalSlurm {
    dir: tempfile::TempDir,
}

impl LocalSlurm {
    /// Start it, or `None` with a message where SLURM is missing (a failure when
    /// `HFTA_REQUIRE_SLURM` is set, as in CI).
    fn start() -> Option<Self> {
        let required = std::env::var_os("HFTA_REQUIRE_SLURM").is_some();
        let missing = |why: &str| {
            let msg = format!("{why} (scripts/setup-system.sh --slurm installs SLURM and munge)");
            assert!(!required, "{msg}; HFTA_REQUIRE_SLURM is set");
            eprintln!("skipping the SLURM campaign test: {msg}");
            None
        };
        if Command::new("slurmctld").arg("-V").output().is_err() {
            return missing("no slurmctld");
        }
        let root = Command::new("id")
            .arg("-u")
            .output()
            .map(|o| o.stdout == b"0\n");
        if !root.unwrap_or(false) {
            return missing("the local cluster's daemons need root");
        }
        let dir = tempfile::tempdir().unwrap();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm-local.sh");
        let o = Command::new("bash")
            .arg(&script)
            .arg("start")
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "slurm-local.sh start: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        Some(Self { dir })
    }

    fn conf(&self) -> PathBuf {
        self.dir.path().join("slurm.conf")
    }

    fn cmd(&self, prog: &str) -> Command {
        let mut c = Command::new(prog);
        c.env("SLURM_CONF", self.conf());
        c
    }

    fn queued(&self, job: &str) -> usize {
        let o = self
            .cmd("squeue")
            .args(["-h", "-r", "-j", job])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).lines().count()
    }

    fn wait_gone(&self, job: &str, limit: Duration) {
        let t0 = Instant::now();
        while self.queued(job) > 0 {
            assert!(
                t0.elapsed() < limit,
                "SLURM job {job} still queued after {limit:?}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for LocalSlurm {
    fn drop(&mut self) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/slurm-local.sh");
        let _ = Command::new("bash")
            .arg(script)
            .arg("stop")
            .arg(self.dir.path())
            .output();
    }
}

fn submitted_id(out: &str) -> String {
    out.split_whitespace()
        .skip_while(|w| *w != "job")
        .nth(1)
        .unwrap_or_else(|| panic!("no job id in `{out}`"))
        .to_string()
}

#[test]
fn a_slurm_campaign_survives_a_cancel_and_merges_to_the_local_table() {
    let Some(slurm) = LocalSlurm::start() else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let spec = d.path().join("c.toml");
    std::fs::write(&spec, SPEC).unwrap();
    // The local run, the reference.
    let local = d.path().join("local");
    ok(hfta()
        .args(["campaign", "run", "--dir"])
        .arg(&local)
        .arg(&spec)
        .output()
        .unwrap());
    ok(hfta()
        .args(["campaign", "merge", "--dir"])
        .arg(&local)
        .arg(&spec)
        .output()
        .unwrap());
    // Through SLURM, 8 jobs per array task (6 tasks); cancelled as soon as results appear,
    // while tasks are in the middle of their chunks.
    let sl = d.path().join("slurm");
    let submit = || {
        let mut c = hfta();
        c.env("SLURM_CONF", slurm.conf())
            .args([
                "campaign", "run", "--slurm", "--chunk", "8", "--time", "00:10:00", "--dir",
            ])
            .arg(&sl)
            .arg(&spec);
        submitted_id(&ok(c.output().unwrap()))
    };
    let first = submit();
    let t0 = Instant::now();
    while results_in(&sl).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no result from SLURM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    ok(slurm.cmd("scancel").arg(&first).output().unwrap());
    slurm.wait_gone(&first, Duration::from_secs(60));
    let kept = results_in(&sl);
    assert!(
        !kept.is_empty() && kept.len() < 42,
        "the cancel left {} of 42 results",
        kept.len()
    );
    let mut st = hfta();
    st.env("SLURM_CONF", slurm.conf())
        .args(["campaign", "status", "--dir"])
        .arg(&sl)
        .arg(&spec);
    let status = ok(st.output().unwrap());
    assert!(
        status.contains(&format!("{} pending", 42 - kept.len())),
        "{status}"
    );
    assert!(status.contains("SLURM submissions"), "{status}");
    // Resubmitted: only tasks with pending jobs, finished results untouched.
    let second = submit();
    slurm.wait_gone(&second, Duration::from_secs(240));
    let all = results_in(&sl);
    assert_eq!(all.len(), 42, "after the resubmission");
    for (k, v) in &kept {
        assert_eq!(&all[k], v, "{k} was rerun after the resubmission");
    }
    ok(hfta()
        .args(["campaign", "merge", "--dir"])
        .arg(&sl)
        .arg(&spec)
        .output()
        .unwrap());
    let a = std::fs::read_to_string(local.join("results.csv")).unwrap();
    let b = std::fs::read_to_string(sl.join("results.csv")).unwrap();
    assert_eq!(a.lines().count(), 43);
    assert_eq!(a, b, "the SLURM table differs from the local one");
    assert_eq!(
        std::fs::read(local.join("summary.json")).unwrap(),
        std::fs::read(sl.join("summary.json")).unwrap()
    );
}

#[test]
fn four_shards_of_4096_rollouts_merge_to_the_unsharded_ranking() {
    let d = tempfile::tempdir().unwrap();
    let paths = d.path().join("paths.json");
    ok(hfta()
        .args([
            "path",
            "hemisphere",
            "--start",
            "12,6",
            "--goal",
            "32,6",
            "--candidates",
            "512",
            "--smooth",
            "--out",
        ])
        .arg(&paths)
        .output()
        .unwrap());
    let rank = |extra: &[&str], out: &Path| {
        ok(hfta()
            .args([
                "rank",
                "hemisphere",
                "--backend",
                "cpu",
                "--soil-samples",
                "8",
                "--paths",
            ])
            .arg(&paths)
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap())
    };
    let full = d.path().join("full.json");
    let text = rank(&[], &full);
    assert!(text.contains("512 paths x 8 soil samples"), "{text}");
    let mut shards = Vec::new();
    for i in [2, 0, 3, 1] {
        let p = d.path().join(format!("shard{i}.json"));
        let t = rank(&["--shard", &format!("{i}/4")], &p);
        assert!(t.contains("1024 rollouts"), "{t}");
        shards.push(p);
    }
    let merged = d.path().join("merged.json");
    ok(hfta()
        .arg("rank-merge")
        .args(&shards)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap());
    assert_eq!(
        std::fs::read_to_string(&full).unwrap(),
        std::fs::read_to_string(&merged).unwrap(),
        "merged shards differ from the unsharded batch"
    );
    // A missing shard, or one given twice, is an error naming the file.
    let o = hfta()
        .arg("rank-merge")
        .args(&shards[..3])
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("shard"));
    let o = hfta()
        .arg("rank-merge")
        .args(&shards)
        .arg(&shards[0])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("shard 2/4 is given twice"),
        "{e}"
    );
}
