//! The drive log: one CSV row per control cycle, written by the drive loop and read back by
//! `hfta view`, `hfta report` and `hfta train`. This module owns its columns.

use std::path::Path;

use clap::ValueEnum;

use crate::control::ControllerKind;
use crate::control::neural::Sample;
use crate::io::{InputError, read_text};
use crate::pose::Pose2;
use crate::yard::record::limits::Quantity;

/// The CSV header of every run log (autonomous and teleoperated alike). Slip is the vector of
/// eq. 4 over the last slip-dt window in the yard frame; `slip_yaw_rad` is its direction
/// relative to the heading.
pub const LOG_HEADER: &str = "t_s,x_m,y_m,th_rad,v_cmd_mps,w_cmd_rps,left_cmd_mps,right_cmd_mps,left_mps,right_mps,slip_x_m,slip_y_m,slip_mag_m,slip_yaw_rad,path_err_m,path_err_dir_rad,phi_err_rad,carrot_r_m,controller,soil";

/// One control cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    /// Run time, s.
    pub t_s: f64,
    /// Pose, yard frame (columns `x_m`, `y_m`, `th_rad`).
    pub pose: Pose2,
    /// The follower's body speed command, m/s.
    pub v_cmd_mps: f64,
    /// The follower's yaw-rate command, rad/s.
    pub w_cmd_rps: f64,
    /// Wheel speeds commanded (left, right), m/s.
    pub cmd_mps: [f64; 2],
    /// Wheel speeds the robot reported (left, right), m/s.
    pub wheels_mps: [f64; 2],
    /// Slip vector of the last window (eq. 4), yard frame, m.
    pub slip_m: [f64; 2],
    /// Its length, m.
    pub slip_mag_m: f64,
    /// Its direction relative to the heading, rad.
    pub slip_yaw_rad: f64,
    /// Path error (eq. 1), m.
    pub path_err_m: f64,
    /// Direction from the rover to the nearest path point, rad.
    pub path_err_dir_rad: f64,
    /// Heading error to the carrot, rad.
    pub phi_err_rad: f64,
    /// Carrot radius, m.
    pub carrot_r_m: f64,
    /// Controller name.
    pub controller: String,
    /// The soil filter's newest estimate (`drive --learn`), one `class=likely share, k_phi,
    /// phi` per map class joined by `;` (no commas); empty without learning. Optional when
    /// reading (logs from before it was recorded).
    pub soil: String,
}

impl LogRow {
    /// The row as a CSV line (no newline), in [`LOG_HEADER`]'s order.
    pub fn to_csv(&self) -> String {
        format!(
            "{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{},{}",
            self.t_s,
            self.pose.x_m,
            self.pose.y_m,
            self.pose.yaw_rad,
            self.v_cmd_mps,
            self.w_cmd_rps,
            self.cmd_mps[0],
            self.cmd_mps[1],
            self.wheels_mps[0],
            self.wheels_mps[1],
            self.slip_m[0],
            self.slip_m[1],
            self.slip_mag_m,
            self.slip_yaw_rad,
            self.path_err_m,
            self.path_err_dir_rad,
            self.phi_err_rad,
            self.carrot_r_m,
            self.controller,
            self.soil.replace(',', ";")
        )
    }
}

/// What each numeric column of [`LOG_HEADER`] holds, in its order: the range a drive can
/// write there.
const COLUMN_QUANTITIES: [Quantity; 18] = [
    Quantity::Time,
    Quantity::Position,
    Quantity::Position,
    Quantity::Heading,
    Quantity::Speed,
    Quantity::YawRate,
    Quantity::Speed,
    Quantity::Speed,
    Quantity::Speed,
    Quantity::Speed,
    Quantity::Displacement,
    Quantity::Displacement,
    Quantity::Distance,
    Quantity::Wrapped,
    Quantity::Distance,
    Quantity::Wrapped,
    Quantity::Wrapped,
    Quantity::Distance,
];

/// Parse a drive log's text by its header's column names; errors name the file, the line and
/// the column, and what the column holds: every number finite and in its range
/// ([`crate::yard::record::limits`]), the controller one hfta names.
pub fn parse(path: &Path, text: &str) -> Result<Vec<LogRow>, InputError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let names: Vec<&str> = LOG_HEADER.split(',').collect();
    let soil_col = header.iter().position(|h| *h == "soil");
    let idx: Vec<usize> = names[..names.len() - 1]
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| InputError::Line {
                    path: path.into(),
                    line: 1,
                    expected: format!("a drive log header with a `{n}` column"),
                })
        })
        .collect::<Result<_, _>>()?;
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let at_line = |expected: String| InputError::Line {
            path: path.into(),
            line: k + 2,
            expected,
        };
        let num = |c: usize| -> Result<f64, InputError> {
            let v = f
                .get(idx[c])
                .and_then(|s| s.trim().parse::<f64>().ok())
                .ok_or_else(|| at_line(format!("a number in column `{}`", names[c])))?;
            COLUMN_QUANTITIES[c]
                .check(v)
                .map_err(|e| at_line(format!("column `{}`: {e}", names[c])))
        };
        let controller = f.get(idx[18]).unwrap_or(&"").trim();
        if !ControllerKind::value_variants()
            .iter()
            .any(|v| format!("{v:?}") == controller)
        {
            return Err(at_line(format!(
                "column `controller`: one of {}, got `{controller}`",
                ControllerKind::value_variants()
                    .iter()
                    .map(|v| format!("{v:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        out.push(LogRow {
            t_s: num(0)?,
            pose: Pose2 {
                x_m: num(1)?,
                y_m: num(2)?,
                yaw_rad: num(3)?,
            },
            v_cmd_mps: num(4)?,
            w_cmd_rps: num(5)?,
            cmd_mps: [num(6)?, num(7)?],
            wheels_mps: [num(8)?, num(9)?],
            slip_m: [num(10)?, num(11)?],
            slip_mag_m: num(12)?,
            slip_yaw_rad: num(13)?,
            path_err_m: num(14)?,
            path_err_dir_rad: num(15)?,
            phi_err_rad: num(16)?,
            carrot_r_m: num(17)?,
            controller: controller.to_string(),
            soil: soil_col
                .and_then(|c| f.get(c))
                .map_or(String::new(), |s| s.trim().to_string()),
        });
    }
    Ok(out)
}

/// Read a drive log.
pub fn read(path: &Path) -> Result<Vec<LogRow>, InputError> {
    parse(path, &read_text(path)?)
}

/// The last stretch of a run left out of its training samples, m from where it ended.
pub const TRAINING_APPROACH_M: f64 = 0.5;

/// The neural network's training samples in a drive log: the inputs of each cycle with the
/// commands of the previous one, and the commands it chose; without the final approach (the
/// cycles within [`TRAINING_APPROACH_M`] of where the run ended). There the follower slows to
/// 30% and stops, and a network taught "slow in, slower out" made a resting point of it: on an
/// unseen path its speed decayed until it stalled mid-path. The neural controller needs none
/// of it: the follower's stop rule ends its runs.
pub fn training_samples(rows: &[LogRow]) -> Vec<Sample> {
    let Some(last) = rows.last() else {
        return Vec::new();
    };
    let near_end = |r: &LogRow| {
        (r.pose.x_m - last.pose.x_m).hypot(r.pose.y_m - last.pose.y_m) < TRAINING_APPROACH_M
    };
    let keep = rows.len() - rows.iter().rev().take_while(|r| near_end(r)).count();
    rows[..keep]
        .windows(2)
        .map(|w| {
            let (p, r) = (&w[0], &w[1]);
            Sample {
                x: [
                    r.phi_err_rad as f32,
                    r.slip_mag_m as f32,
                    r.slip_yaw_rad as f32,
                    p.cmd_mps[0] as f32,
                    p.cmd_mps[1] as f32,
                ],
                y: [r.cmd_mps[0] as f32, r.cmd_mps[1] as f32],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64) -> LogRow {
        LogRow {
            t_s: t,
            pose: Pose2::from_array([1.25, -0.5, 0.125]),
            v_cmd_mps: 0.25,
            w_cmd_rps: -0.5,
            cmd_mps: [0.2, 0.3],
            wheels_mps: [0.19, 0.31],
            slip_m: [0.01, -0.02],
            slip_mag_m: 0.0224,
            slip_yaw_rad: 1.5,
            path_err_m: 0.03,
            path_err_dir_rad: -1.25,
            phi_err_rad: 0.0625,
            carrot_r_m: 0.45,
            controller: "Adaptive".into(),
            soil: "beach-sand=dry-sand 93% k_phi 1.51e6 phi 28".into(),
        }
    }

    #[test]
    fn rows_round_trip_and_columns_are_found_by_name() {
        let rows = [row(0.0), row(0.111)];
        let text = format!("{LOG_HEADER}\n{}\n{}\n", rows[0].to_csv(), rows[1].to_csv());
        let back = parse(Path::new("run.csv"), &text).unwrap();
        assert_eq!(back, rows);
        // Columns in another order still read by name.
        let names: Vec<&str> = LOG_HEADER.split(',').collect();
        let vals: Vec<String> = rows[0].to_csv().split(',').map(String::from).collect();
        let order: Vec<usize> = (0..names.len()).rev().collect();
        let hdr: Vec<&str> = order.iter().map(|&i| names[i]).collect();
        let line: Vec<&str> = order.iter().map(|&i| vals[i].as_str()).collect();
        let text = format!("{}\n{}\n", hdr.join(","), line.join(","));
        assert_eq!(parse(Path::new("r.csv"), &text).unwrap()[0], rows[0]);
        // A log from before the soil column reads with an empty estimate.
        let old_hdr = LOG_HEADER.trim_end_matches(",soil");
        let old_row = rows[0].to_csv();
        let old_row = &old_row[..old_row.rfind(',').unwrap()];
        let back = parse(Path::new("old.csv"), &format!("{old_hdr}\n{old_row}\n")).unwrap();
        assert_eq!(back[0].soil, "");
        assert_eq!(back[0].pose, rows[0].pose);
    }

    #[test]
    fn a_bad_log_names_the_line_and_column() {
        let e = parse(Path::new("x.csv"), "t_s,x_m\n1,2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.csv") && e.contains("y_m"), "{e}");
        let text = format!(
            "{LOG_HEADER}\n{}\n",
            row(0.0).to_csv().replacen("1.2500", "oops", 1)
        );
        let e = parse(Path::new("x.csv"), &text).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("x_m"), "{e}");
    }

    #[test]
    fn training_samples_pair_each_cycle_with_the_last_command_and_skip_the_final_approach() {
        // A run along x at 0.1 m per cycle, ending at x = 2.0, back near its start (a loop).
        let rows: Vec<LogRow> = (0..=20)
            .map(|k| {
                let mut r = row(k as f64 * 0.1);
                r.pose = Pose2::from_array([k as f64 * 0.1, 0.0, 0.0]);
                r.cmd_mps = [k as f64, -(k as f64)];
                r.phi_err_rad = k as f64 * 0.01;
                r
            })
            .collect();
        let s = training_samples(&rows);
        // Rows 16..=20 lie within 0.5 m of the end (x >= 1.6): left out, and so is the pair
        // that would end in row 16.
        assert_eq!(s.len(), 15);
        for (k, smp) in s.iter().enumerate() {
            assert_eq!(smp.x[3], k as f32, "previous command");
            assert_eq!(smp.y, [(k + 1) as f32, -((k + 1) as f32)], "this command");
            assert!((smp.x[0] - (k + 1) as f32 * 0.01).abs() < 1e-6);
        }
        assert!(training_samples(&rows[..1]).is_empty());
    }
}
