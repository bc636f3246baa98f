//! A campaign as a SLURM job array: SLURM distributes, hfta only runs a task. The batch
//! script runs `hfta campaign run-task SPEC --index $SLURM_ARRAY_TASK_ID --chunk K`, which
//! plans jobs `[i K, (i + 1) K)` and skips those already finished, so a resubmission after a
//! cancel or a crash runs only what is missing. `sbatch`, `squeue` and `sacct` are SLURM's own
//! commands, run as a user would.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use super::Campaign;

/// How to submit.
#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` (e.g. `00:30:00`).
    pub time: Option<String>,
    /// `--cpus-per-task`.
    pub cpus_per_task: Option<u32>,
    /// Jobs per array task.
    pub chunk: usize,
    /// More `sbatch` arguments, passed as given.
    pub extra: Vec<String>,
}

/// A recorded submission.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Submission {
    /// SLURM's job id of the array.
    pub job_id: String,
    /// Array task indices submitted.
    pub array: String,
    /// Jobs per task.
    pub chunk: usize,
    /// The batch script.
    pub script: PathBuf,
}

/// SLURM could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// A command could not be started (not installed, not on PATH).
    #[error("cannot run `{cmd}`: {source} (is SLURM installed and on PATH?)")]
    Spawn {
        /// The command.
        cmd: String,
        /// Why.
        source: std::io::Error,
    },
    /// A command failed.
    #[error("`{cmd}` failed: {stderr}")]
    Failed {
        /// The command.
        cmd: String,
        /// What it said.
        stderr: String,
    },
    /// Writing the script or the record failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Nothing to do or too much for one array.
    #[error("{0}")]
    Plan(String),
}

/// `[0, 1, 2, 5, 7, 8]` as SLURM's array syntax `0-2,5,7-8`.
pub fn array_spec(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut k = 0;
    while k < indices.len() {
        let mut e = k;
        while e + 1 < indices.len() && indices[e + 1] == indices[e] + 1 {
            e += 1;
        }
        parts.push(if e == k {
            indices[k].to_string()
        } else {
            format!("{}-{}", indices[k], indices[e])
        });
        k = e + 1;
    }
    parts.join(",")
}

fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', "'\\''"))
}

/// The batch script for `c` with `chunk` jobs per task, running `exe`.
pub fn script(c: &Campaign, exe: &Path, chunk: usize) -> String {
    format!(
        "#!/bin/bash\n\
         # hfta campaign `{name}`: array task i plans jobs [i*{chunk}, (i+1)*{chunk}) of the spec,\n\
         # skipping those with a result; results go to {dir}/jobs.\n\
         #SBATCH --job-name=hfta-{name}\n\
         exec {exe} campaign run-task {spec} --dir {dirq} --index \"$SLURM_ARRAY_TASK_ID\" --chunk {chunk}\n",
        name = c.name,
        dir = c.dir.display(),
        exe = quote(exe),
        spec = quote(&c.spec_path),
        dirq = quote(&c.dir),
    )
}

fn run(cmd: &mut Command) -> Result<String, SlurmError> {
    let name = format!("{cmd:?}");
    let o = cmd.output().map_err(|e| SlurmError::Spawn {
        cmd: name.clone(),
        source: e,
    })?;
    if !o.status.success() {
        return Err(SlurmError::Failed {
            cmd: name,
            stderr: String::from_utf8_lossy(&o.stderr).trim().to_string(),
        });
    }
    Ok(String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn submissions_path(c: &Campaign) -> PathBuf {
    c.dir.join("slurm").join("submissions.json")
}

/// The submissions recorded in the folder, oldest first.
pub fn submissions(c: &Campaign) -> Vec<Submission> {
    std::fs::read_to_string(submissions_path(c))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// Submit the tasks that still have pending jobs as one array; `exe` is the hfta binary the
/// tasks run (absolute).
pub fn submit(
    c: &Campaign,
    o: &SlurmOptions,
    exe: &Path,
    retry_failed: bool,
) -> Result<Submission, SlurmError> {
    let chunk = o.chunk.max(1);
    let tasks: Vec<usize> = (0..c.jobs.len().div_ceil(chunk))
        .filter(|&i| {
            c.chunk(i, chunk)
                .iter()
                .any(|j| super::job::pending(c, j, retry_failed))
        })
        .collect();
    if tasks.is_empty() {
        return Err(SlurmError::Plan(
            "every job has a result; nothing to submit (`hfta campaign merge` writes the table)"
                .into(),
        ));
    }
    let max = *tasks.last().expect("non-empty");
    if max >= 1000 {
        return Err(SlurmError::Plan(format!(
            "{} jobs need array indices up to {max}, past SLURM's default MaxArraySize of 1001; \
             give a larger --chunk (jobs per task)",
            c.jobs.len()
        )));
    }
    let dir = c.dir.join("slurm");
    std::fs::create_dir_all(&dir).map_err(|e| SlurmError::Io {
        path: dir.clone(),
        source: e,
    })?;
    let script_path = dir.join("array.sh");
    crate::io::write_atomic(&script_path, script(c, exe, chunk).as_bytes()).map_err(|e| {
        SlurmError::Io {
            path: script_path.clone(),
            source: e,
        }
    })?;
    let array = array_spec(&tasks);
    let mut cmd = Command::new("sbatch");
    cmd.arg("--parsable")
        .arg(format!("--array={array}"))
        .arg(format!("--output={}", dir.join("%A_%a.out").display()));
    if let Some(p) = &o.partition {
        cmd.arg(format!("--partition={p}"));
    }
    if let Some(t) = &o.time {
        cmd.arg(format!("--time={t}"));
    }
    if let Some(n) = o.cpus_per_task {
        cmd.arg(format!("--cpus-per-task={n}"));
    }
    cmd.args(&o.extra).arg(&script_path);
    let out = run(&mut cmd)?;
    // `--parsable` prints `jobid` or `jobid;cluster`.
    let job_id = out.split(';').next().unwrap_or("").trim().to_string();
    let s = Submission {
        job_id,
        array,
        chunk,
        script: script_path,
    };
    let mut all = submissions(c);
    all.push(s.clone());
    crate::io::write_json_atomic(&submissions_path(c), &all).map_err(|e| SlurmError::Io {
        path: submissions_path(c),
        source: e,
    })?;
    Ok(s)
}

/// What SLURM says about the campaign's submissions: `squeue` for tasks still queued or
/// running, `sacct` for finished ones where accounting is on. Lines to print; a tool that is
/// missing or refuses is one line saying so.
pub fn describe(c: &Campaign) -> Vec<String> {
    let subs = submissions(c);
    if subs.is_empty() {
        return Vec::new();
    }
    let ids: Vec<&str> = subs.iter().map(|s| s.job_id.as_str()).collect();
    let mut lines = vec![format!("SLURM submissions: {}", ids.join(", "))];
    let squeue = run(Command::new("squeue")
        .args(["-h", "-r", "-o", "%i %T", "-j"])
        .arg(ids.join(",")));
    match squeue {
        Ok(out) => {
            let mut states: std::collections::BTreeMap<String, usize> = Default::default();
            for l in out.lines() {
                if let Some(st) = l.split_whitespace().nth(1) {
                    *states.entry(st.to_string()).or_default() += 1;
                }
            }
            let s: Vec<String> = states.iter().map(|(k, v)| format!("{v} {k}")).collect();
            lines.push(if s.is_empty() {
                "squeue: no task of these submissions is queued or running".into()
            } else {
                format!("squeue: {}", s.join(", "))
            });
        }
        Err(e) => lines.push(format!("squeue: unavailable ({e})")),
    }
    match run(Command::new("sacct")
        .args(["-n", "-P", "-X", "-o", "JobID,State", "-j"])
        .arg(ids.join(",")))
    {
        Ok(out) if !out.is_empty() => {
            let mut states: std::collections::BTreeMap<String, usize> = Default::default();
            for l in out.lines() {
                if let Some(st) = l.split('|').nth(1) {
                    *states.entry(st.to_string()).or_default() += 1;
                }
            }
            let s: Vec<String> = states.iter().map(|(k, v)| format!("{v} {k}")).collect();
            lines.push(format!("sacct: {}", s.join(", ")));
        }
        Ok(_) => {}
        Err(_) => lines.push("sacct: no accounting on this cluster".into()),
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_compress_runs() {
        assert_eq!(array_spec(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(array_spec(&[3]), "3");
        assert_eq!(array_spec(&[]), "");
    }

    #[test]
    fn the_script_runs_one_task_of_the_spec() {
        let c = Campaign {
            name: "demo".into(),
            spec_path: "/data/it's.toml".into(),
            dir: "/data/demo".into(),
            jobs: Vec::new(),
        };
        let s = script(&c, Path::new("/opt/hfta"), 4);
        assert!(s.starts_with("#!/bin/bash\n"));
        assert!(s.contains("#SBATCH --job-name=hfta-demo"));
        assert!(s.contains(
            "exec '/opt/hfta' campaign run-task '/data/it'\\''s.toml' --dir '/data/demo' --index \"$SLURM_ARRAY_TASK_ID\" --chunk 4"
        ));
    }
}
