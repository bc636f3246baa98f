//! The drive log as MCAP (<https://mcap.dev>), so Foxglove and other MCAP tools open a run:
//! the path once, then per control cycle the pose, the commands, the measured wheel speeds,
//! the slip, the follower's carrot and whether the pose source had a fix, each a timestamped
//! JSON message on its own topic with a JSON Schema. The CSV ([`crate::yard::record::log`]) stays the
//! format hfta reads back; this module owns the MCAP topics and schemas.
//!
//! Every cycle's messages are flushed as one chunk, so a run that is killed keeps every cycle
//! it ran (the summary at the end is then missing; `mcap recover` rebuilds it).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde_json::json;

use crate::yard::record::log::LogRow;

/// A topic: name, schema name and JSON Schema of its messages.
struct Topic {
    name: &'static str,
    schema: &'static str,
    properties: serde_json::Value,
}

fn number(desc: &str) -> serde_json::Value {
    json!({ "type": "number", "description": desc })
}

fn topics() -> Vec<Topic> {
    vec![
        Topic {
            name: "/path",
            schema: "hfta.Path",
            properties: json!({
                "name": { "type": "string" },
                "points_m": { "type": "array", "items": { "type": "array", "items": { "type": "number" } },
                              "description": "path vertices x, y in the yard frame, m" }
            }),
        },
        Topic {
            name: "/pose",
            schema: "hfta.Pose2",
            properties: json!({
                "x_m": number("yard frame x, m"),
                "y_m": number("yard frame y, m"),
                "yaw_rad": number("heading, rad, counter-clockwise from +x")
            }),
        },
        Topic {
            name: "/command",
            schema: "hfta.Command",
            properties: json!({
                "v_cmd_mps": number("follower body speed command, m/s"),
                "w_cmd_rps": number("follower yaw-rate command, rad/s"),
                "left_mps": number("left wheel speed commanded, m/s"),
                "right_mps": number("right wheel speed commanded, m/s"),
                "controller": { "type": "string" }
            }),
        },
        Topic {
            name: "/wheels",
            schema: "hfta.Wheels",
            properties: json!({
                "left_mps": number("left wheel speed reported by the robot, m/s"),
                "right_mps": number("right wheel speed reported by the robot, m/s")
            }),
        },
        Topic {
            name: "/slip",
            schema: "hfta.Slip",
            properties: json!({
                "x_m": number("slip vector over the slip window (thesis eq. 4), yard x, m"),
                "y_m": number("slip vector, yard y, m"),
                "magnitude_m": number("its length, m"),
                "yaw_rad": number("its direction relative to the heading, rad")
            }),
        },
        Topic {
            name: "/carrot",
            schema: "hfta.Carrot",
            properties: json!({
                "radius_m": number("carrot radius, m"),
                "heading_error_rad": number("heading error to the carrot, rad"),
                "path_error_m": number("distance to the path (thesis eq. 1), m"),
                "path_error_dir_rad": number("direction to the nearest path point, rad")
            }),
        },
        Topic {
            name: "/soil_estimate",
            schema: "hfta.SoilEstimate",
            properties: json!({
                "update": { "type": "string", "description": "what the window did: the class it updated, or why it was skipped" },
                "classes": { "type": "array", "description": "per soil class of the map: its name, the library soil most likely under it and its share, the posterior mean soil (SI), the sd of ln k_phi, the friction angle's mean and sd (deg), cohesion (kPa), updates, the energy likelihood's sigma scale learnt (energy_noise_scale, 1: the default)" },
                "windows_used": number("windows that updated the estimate so far"),
                "windows_skipped": number("windows skipped so far"),
                "height_error": { "type": ["object", "null"], "description": "the map's height error the filter allowed for (--height-error): sigma_m, the RMS, and correlation_m, m; null where none was declared" }
            }),
        },
        Topic {
            name: "/fix",
            schema: "hfta.Fix",
            properties: json!({
                "ok": { "type": "boolean", "description": "the pose source gave a reliable pose" },
                "source": { "type": "string", "description": "camera, simulator or odometry" }
            }),
        },
    ]
}

/// Channel ids, in [`topics`]' order.
#[derive(Clone, Copy)]
enum Ch {
    Path,
    Pose,
    Command,
    Wheels,
    Slip,
    Carrot,
    SoilEstimate,
    Fix,
}

/// An open MCAP drive log.
pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Vec<u16>,
    sequence: u32,
    source: String,
}

/// Writing the MCAP log failed.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot write the MCAP log: {msg}")]
pub struct McapError {
    /// The file.
    pub path: PathBuf,
    /// What failed.
    pub msg: String,
}

fn ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

impl McapLog {
    /// Create `path` and write the path being driven; `source` names the pose source.
    pub fn create(
        path: &Path,
        path_name: &str,
        points_m: &[[f64; 2]],
        source: &str,
    ) -> Result<Self, McapError> {
        let err = |e: &dyn std::fmt::Display| McapError {
            path: path.to_path_buf(),
            msg: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let mut writer = mcap::WriteOptions::new()
            .library(concat!("hfta ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .chunk_size(None)
            .create(BufWriter::new(file))
            .map_err(|e| err(&e))?;
        let mut channels = Vec::new();
        for t in topics() {
            let schema = json!({
                "title": t.schema,
                "type": "object",
                "properties": t.properties,
            });
            let schema_id = writer
                .add_schema(t.schema, "jsonschema", schema.to_string().as_bytes())
                .map_err(|e| err(&e))?;
            let id = writer
                .add_channel(schema_id, t.name, "json", &BTreeMap::new())
                .map_err(|e| err(&e))?;
            channels.push(id);
        }
        let mut log = Self {
            path: path.to_path_buf(),
            writer,
            channels,
            sequence: 0,
            source: source.to_string(),
        };
        log.write(
            Ch::Path,
            0.0,
            &json!({ "name": path_name, "points_m": points_m }),
        )?;
        log.flush()?;
        Ok(log)
    }

    fn err(&self, e: impl std::fmt::Display) -> McapError {
        McapError {
            path: self.path.clone(),
            msg: e.to_string(),
        }
    }

    fn write(&mut self, ch: Ch, t_s: f64, v: &serde_json::Value) -> Result<(), McapError> {
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[ch as usize],
            sequence: self.sequence,
            log_time: ns(t_s),
            publish_time: ns(t_s),
        };
        self.sequence = self.sequence.wrapping_add(1);
        let data = v.to_string();
        self.writer
            .write_to_known_channel(&header, data.as_bytes())
            .map_err(|e| self.err(e))
    }

    fn flush(&mut self) -> Result<(), McapError> {
        self.writer.flush().map_err(|e| self.err(e))
    }

    /// One cycle with a pose: every topic, flushed.
    pub fn cycle(&mut self, r: &LogRow) -> Result<(), McapError> {
        let t = r.t_s;
        self.write(Ch::Fix, t, &json!({ "ok": true, "source": self.source }))?;
        let pose = json!({ "x_m": r.pose.x_m, "y_m": r.pose.y_m, "yaw_rad": r.pose.yaw_rad });
        self.write(Ch::Pose, t, &pose)?;
        let cmd = json!({
            "v_cmd_mps": r.v_cmd_mps, "w_cmd_rps": r.w_cmd_rps,
            "left_mps": r.cmd_mps[0], "right_mps": r.cmd_mps[1], "controller": r.controller
        });
        self.write(Ch::Command, t, &cmd)?;
        let wheels = json!({ "left_mps": r.wheels_mps[0], "right_mps": r.wheels_mps[1] });
        self.write(Ch::Wheels, t, &wheels)?;
        let slip = json!({
            "x_m": r.slip_m[0], "y_m": r.slip_m[1],
            "magnitude_m": r.slip_mag_m, "yaw_rad": r.slip_yaw_rad
        });
        self.write(Ch::Slip, t, &slip)?;
        let carrot = json!({
            "radius_m": r.carrot_r_m, "heading_error_rad": r.phi_err_rad,
            "path_error_m": r.path_err_m, "path_error_dir_rad": r.path_err_dir_rad
        });
        self.write(Ch::Carrot, t, &carrot)?;
        self.flush()
    }

    /// The soil filter's estimate after a window at `t_s`, with what the window did.
    pub fn soil_estimate(
        &mut self,
        t_s: f64,
        est: &crate::learn::SoilEstimate,
        update: &str,
    ) -> Result<(), McapError> {
        let mut v = serde_json::to_value(est).map_err(|e| self.err(e))?;
        v["update"] = json!(update);
        self.write(Ch::SoilEstimate, t_s, &v)?;
        self.flush()
    }

    /// A cycle without a reliable pose (the loop held or slowed its command).
    pub fn no_fix(&mut self, t_s: f64) -> Result<(), McapError> {
        self.write(Ch::Fix, t_s, &json!({ "ok": false, "source": self.source }))?;
        self.flush()
    }

    /// Write the summary and footer.
    pub fn finish(mut self) -> Result<(), McapError> {
        self.writer.finish().map_err(|e| self.err(e))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_s: f64) -> LogRow {
        LogRow {
            t_s,
            pose: crate::pose::Pose2::from_array([1.0, 2.0, 0.5]),
            v_cmd_mps: 0.3,
            w_cmd_rps: 0.1,
            cmd_mps: [0.28, 0.32],
            wheels_mps: [0.27, 0.31],
            slip_m: [0.01, 0.0],
            slip_mag_m: 0.01,
            slip_yaw_rad: 0.2,
            path_err_m: 0.05,
            path_err_dir_rad: 1.0,
            phi_err_rad: 0.1,
            carrot_r_m: 0.4,
            controller: "Carrot".into(),
            soil: String::new(),
        }
    }

    /// Read back with the crate's own reader: a second implementation of the format would be
    /// better, and `tests/yard.rs` uses the Python `mcap` package for that.
    #[test]
    fn a_log_reads_back_with_its_topics_and_times() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.mcap");
        let mut log = McapLog::create(&p, "line", &[[0.0, 0.0], [1.0, 0.0]], "simulator").unwrap();
        for k in 0..5 {
            log.cycle(&row(0.1 * k as f64)).unwrap();
        }
        log.no_fix(0.55).unwrap();
        let est = crate::learn::SoilEstimate {
            classes: Vec::new(),
            windows_used: 4,
            windows_skipped: 1,
            height_error: None,
        };
        log.soil_estimate(0.6, &est, "updated beach-sand").unwrap();
        log.finish().unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
        let mut last_pose_t = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if m.channel.topic == "/soil_estimate" {
                assert_eq!(
                    (v["windows_used"].as_u64(), v["update"].as_str()),
                    (Some(4), Some("updated beach-sand"))
                );
            }
            if m.channel.topic == "/pose" {
                assert_eq!(v["x_m"], 1.0);
                last_pose_t = m.log_time;
            }
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
        }
        assert_eq!(per_topic["/pose"], 5);
        assert_eq!(per_topic["/fix"], 6);
        assert_eq!(per_topic["/path"], 1);
        assert_eq!(per_topic["/soil_estimate"], 1);
        assert_eq!(last_pose_t, 400_000_000);
    }
}
