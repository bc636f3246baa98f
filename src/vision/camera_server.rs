//! The synthetic overhead camera at work: a thread that renders the yard with the rover where
//! the simulator says it is, at a fixed rate, streams each frame to the connected clients
//! ([`super::stream::FrameServer`]) and optionally records it (PNG per frame and `truth.csv`,
//! a folder `hfta locate dir:` reads).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::render::YardScene;
use super::stream::{FrameHeader, FrameServer};
use crate::pose::Pose2;

/// Frames to a folder: `frameNNNNNN.png` and a `truth.csv` line each.
pub struct Recorder {
    dir: PathBuf,
    truth_csv: std::io::BufWriter<std::fs::File>,
}

impl Recorder {
    /// Create `dir` and its `truth.csv`.
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let mut truth_csv = std::io::BufWriter::new(std::fs::File::create(dir.join("truth.csv"))?);
        writeln!(truth_csv, "file,t_s,x_m,y_m,th_rad,flags")?;
        Ok(Self {
            dir: dir.to_path_buf(),
            truth_csv,
        })
    }

    fn record(
        &mut self,
        seq: u64,
        t_s: f64,
        pose: Pose2,
        flags: u8,
        f: &super::render::Frame,
    ) -> std::io::Result<()> {
        let name = format!("frame{seq:06}.png");
        let rgb: Vec<u8> = f
            .bgr
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect();
        crate::viz::write_rgb_png(&self.dir.join(&name), f.width, f.height, &rgb)
            .map_err(std::io::Error::other)?;
        writeln!(
            self.truth_csv,
            "{name},{t_s:.4},{:.5},{:.5},{:.5},{flags}",
            pose.x_m, pose.y_m, pose.yaw_rad
        )?;
        self.truth_csv.flush()
    }
}

/// Run the camera on a thread of its own: every `1 / hz` s render `scene` with the pose
/// `truth()` gives, publish it on `server` and hand it to `recorder`. Frames are only rendered
/// while a client is connected or a recorder is on; a recorder that fails stops with a message.
pub fn spawn(
    mut scene: YardScene,
    server: FrameServer,
    hz: f64,
    mut recorder: Option<Recorder>,
    truth: impl Fn() -> Pose2 + Send + 'static,
) -> std::thread::JoinHandle<()> {
    let period = Duration::from_secs_f64(1.0 / hz);
    std::thread::spawn(move || {
        let t0 = Instant::now();
        let mut next = t0;
        let mut seq = 0u64;
        loop {
            next += period;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
            if server.clients() == 0 && recorder.is_none() {
                continue;
            }
            let t_s = t0.elapsed().as_secs_f64();
            let pose = truth();
            let f = scene.render(Some(pose), t_s);
            let flags = match f.corruption {
                Some((_, true)) => 3,
                Some((_, false)) => 1,
                None => 0,
            };
            let hdr = FrameHeader {
                seq,
                t_s,
                width: f.width as u16,
                height: f.height as u16,
                flags,
                truth: pose,
            };
            server.publish(&hdr, &f.bgr);
            if let Some(r) = recorder.as_mut() {
                if let Err(e) = r.record(seq, t_s, pose, flags, &f) {
                    eprintln!(
                        "sim-robot: cannot record to {}: {e}; recording stopped",
                        r.dir.display()
                    );
                    recorder = None;
                }
            }
            seq += 1;
        }
    })
}
