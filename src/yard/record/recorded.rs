//! A recorded run read back whole: its metrics JSON and, where it is still there, its drive
//! log, each checked as any input is and against each other (the log holds one row per cycle
//! the metrics count), so a report never draws on a log that is empty, cut short, garbled or
//! out of range.

use std::path::{Path, PathBuf};

use crate::io::InputError;
use crate::yard::record::log::{self, LogRow};
use crate::yard::record::metrics::Metrics;

/// One run as `hfta report` reads it.
#[derive(Clone, Debug)]
pub struct RecordedRun {
    /// The metrics (from the JSON beside the log, or the JSON given).
    pub metrics: Metrics,
    /// The drive log's rows; `None` where the CSV is gone (the run still has its metrics).
    pub rows: Option<Vec<LogRow>>,
    /// The drive log's path.
    pub log_path: PathBuf,
}

impl RecordedRun {
    /// Read the run of `path`: a drive log (`run.csv`, its metrics `run.json` beside it) or
    /// its metrics (`run.json`, the log `run.csv` beside it). A log that is there but does
    /// not read, or holds another number of rows than the metrics count cycles, is an error
    /// naming it.
    pub fn read(path: &Path) -> Result<Self, InputError> {
        let metrics = Metrics::read(path)?;
        let log_path = if path.extension().is_some_and(|e| e == "csv") {
            path.to_path_buf()
        } else {
            path.with_extension("csv")
        };
        let rows = match log::read(&log_path) {
            Ok(rows) => Some(rows),
            Err(InputError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
                None
            }
            Err(e) => return Err(e),
        };
        if let Some(r) = &rows
            && r.len() as u64 != metrics.cycles
        {
            return Err(InputError::format(
                &log_path,
                format!(
                    "{} rows, where its metrics count {} cycles (a log cut short, or not this run's)",
                    r.len(),
                    metrics.cycles
                ),
            ));
        }
        Ok(Self {
            metrics,
            rows,
            log_path,
        })
    }

    /// The driven track (yard frame, f32 for the figures): empty without the log.
    pub fn track(&self) -> Vec<[f32; 2]> {
        self.rows
            .iter()
            .flatten()
            .map(|r| [r.pose.x_m as f32, r.pose.y_m as f32])
            .collect()
    }
}
