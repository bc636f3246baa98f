//! What a campaign folder holds: counts (done, failed with their errors, pending) and the
//! merged table (CSV and JSON, one row per job in the spec's order) with a summary per terrain
//! and rover. The table holds only what a job computed, never its wall time, so the same
//! campaign run anywhere, in any order, merges to the same bytes.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use super::Campaign;
use super::job::{JobResult, Status};

/// Counts of a campaign folder.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Counts {
    /// Jobs in the spec.
    pub jobs: usize,
    /// Done.
    pub done: usize,
    /// Failed, with (job id, error).
    pub failed: Vec<(String, String)>,
    /// Neither (not run, running, killed, or a result of an older spec).
    pub pending: usize,
    /// Wall time of the finished jobs, s.
    pub wall_s: f64,
}

/// Read every job's result (`None`: pending).
pub fn results(c: &Campaign) -> Vec<Option<JobResult>> {
    c.jobs
        .iter()
        .map(|j| JobResult::read(&c.result_path(j)).filter(|r| r.job == *j))
        .collect()
}

/// Count done, failed and pending jobs.
pub fn counts(c: &Campaign) -> Counts {
    let mut n = Counts {
        jobs: c.jobs.len(),
        ..Default::default()
    };
    for r in results(c) {
        match r {
            None => n.pending += 1,
            Some(r) => {
                n.wall_s += r.wall_s;
                match r.status {
                    Status::Done => n.done += 1,
                    Status::Failed => n
                        .failed
                        .push((r.job.id.into(), r.error.unwrap_or_default())),
                }
            }
        }
    }
    n
}

/// One row of the merged table: the job, how it ended, what it found.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The job.
    #[serde(flatten)]
    pub job: super::Job,
    /// done or failed.
    pub status: Status,
    /// Chosen candidate and figures (done jobs).
    #[serde(flatten)]
    pub found: Option<super::job::Found>,
    /// Error (failed jobs).
    pub error: Option<String>,
}

/// Per terrain and rover: jobs done and failed, median cost and energy of the done ones.
#[derive(Clone, Debug, Serialize)]
pub struct Group {
    /// Done.
    pub done: usize,
    /// Failed.
    pub failed: usize,
    /// Median ranking key.
    pub median_cost: Option<f32>,
    /// Median wheel energy, J.
    pub median_energy_j: Option<f32>,
}

/// The merged campaign.
#[derive(Clone, Debug, Serialize)]
pub struct Merged {
    /// Campaign name.
    pub campaign: String,
    /// Jobs in the spec.
    pub jobs: usize,
    /// Jobs without a result (not in the rows).
    pub pending: usize,
    /// One row per finished job, in the spec's order.
    pub rows: Vec<Row>,
    /// `terrain / rover` -> summary.
    pub summary: BTreeMap<String, Group>,
}

fn median(mut v: Vec<f32>) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    Some(v[v.len() / 2])
}

/// Merge the finished results.
pub fn merge(c: &Campaign) -> Merged {
    let mut rows = Vec::new();
    let mut pending = 0;
    for r in results(c) {
        let Some(r) = r else {
            pending += 1;
            continue;
        };
        rows.push(Row {
            job: r.job,
            status: r.status,
            found: r.found,
            error: r.error,
        });
    }
    let mut groups: BTreeMap<String, (usize, usize, Vec<f32>, Vec<f32>)> = BTreeMap::new();
    for r in &rows {
        let g = groups
            .entry(format!("{} / {}", r.job.terrain, r.job.rover))
            .or_default();
        match &r.found {
            Some(f) => {
                g.0 += 1;
                g.2.push(f.cost);
                g.3.push(f.energy_j);
            }
            None => g.1 += 1,
        }
    }
    let summary = groups
        .into_iter()
        .map(|(k, (done, failed, cost, energy))| {
            (
                k,
                Group {
                    done,
                    failed,
                    median_cost: median(cost),
                    median_energy_j: median(energy),
                },
            )
        })
        .collect();
    Merged {
        campaign: c.name.clone(),
        jobs: c.jobs.len(),
        pending,
        rows,
        summary,
    }
}

/// The table's CSV header.
pub const CSV_HEADER: &str = "id,terrain,pair,start_x_m,start_y_m,goal_x_m,goal_y_m,rover,soil_samples,candidates,iterations,status,chosen,outcome,cost,cost_mean,cost_cvar90,p_fail,energy_j,path_error_ms,time_s,ranked,failed_candidates,error";

/// The table as CSV (fields with commas or quotes quoted).
pub fn csv(m: &Merged) -> String {
    let q = |s: &str| {
        if s.contains([',', '"', '\n']) {
            format!("\"{}\"", s.replace('"', "\"\""))
        } else {
            s.to_string()
        }
    };
    let mut out = format!("{CSV_HEADER}\n");
    for r in &m.rows {
        let j = &r.job;
        let status = match r.status {
            Status::Done => "done",
            Status::Failed => "failed",
        };
        let found = r.found.as_ref().map_or_else(
            || ",,,,,,,,,,".to_string(),
            |f| {
                format!(
                    "{},{},{},{},{},{},{},{},{},{},{}",
                    q(&f.chosen),
                    f.outcome,
                    f.cost,
                    f.cost_mean,
                    f.cost_cvar90,
                    f.p_fail,
                    f.energy_j,
                    f.path_error_ms,
                    f.time_s,
                    f.ranked,
                    f.failed_candidates
                )
            },
        );
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{status},{found},{}\n",
            q(j.id.as_str()),
            q(&j.terrain),
            j.pair,
            j.start[0],
            j.start[1],
            j.goal[0],
            j.goal[1],
            q(&j.rover),
            j.soil_samples,
            j.candidates,
            j.iterations,
            q(r.error.as_deref().unwrap_or(""))
        ));
    }
    out
}

/// Write `results.csv`, `results.json` and `summary.json` into the campaign folder
/// (atomically); returns their paths.
pub fn write(c: &Campaign, m: &Merged) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(&c.dir)?;
    let (csv_p, json_p, sum_p) = (
        c.dir.join("results.csv"),
        c.dir.join("results.json"),
        c.dir.join("summary.json"),
    );
    crate::io::write_atomic(&csv_p, csv(m).as_bytes())?;
    crate::io::write_json_atomic(&json_p, m)?;
    let summary = serde_json::json!({
        "campaign": m.campaign,
        "jobs": m.jobs,
        "done": m.rows.iter().filter(|r| r.status == Status::Done).count(),
        "failed": m.rows.iter().filter(|r| r.status == Status::Failed).count(),
        "pending": m.pending,
        "groups": m.summary,
    });
    crate::io::write_json_atomic(&sum_p, &summary)?;
    Ok(vec![csv_p, json_p, sum_p])
}
