//! Where frames come from: a camera device (`device:0`), a video file (`video:FILE`), a folder
//! of images (`dir:FOLDER`, sorted by name, with an optional `truth.csv`), or the simulator's
//! frame stream (`tcp:HOST:PORT`). A bare path is a folder or a video file.

use std::io::BufReader;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};

use super::VisionError;
use super::locate::bgr_mat;
use super::stream;
use crate::pose::Pose2;

/// One captured frame.
pub struct Captured {
    /// The BGR image.
    pub image: Mat,
    /// Frame counter.
    pub seq: u64,
    /// Capture time, s (source clock; frame index / rate for files).
    pub t_s: f64,
    /// When it arrived here.
    pub at: Instant,
    /// True pose, where the source knows it (the simulator, a folder with `truth.csv`).
    pub truth: Option<Pose2>,
    /// Simulator flags (bit 0 corrupted, bit 1 the corruption crossed the rover).
    pub flags: u8,
}

enum Kind {
    Capture {
        cap: videoio::VideoCapture,
        fps: f64,
    },
    Folder {
        files: Vec<PathBuf>,
        truth: Truths,
        fps: f64,
    },
    Stream {
        r: BufReader<TcpStream>,
    },
}

/// An open frame source.
pub struct FrameSource {
    kind: Kind,
    /// The spec it was opened from.
    pub name: String,
    seq: u64,
}

impl FrameSource {
    /// Open `spec` (see the module docs).
    pub fn open(spec: &str) -> Result<Self, VisionError> {
        let err = |msg: String| VisionError::Source {
            source_name: spec.to_string(),
            msg,
        };
        let (scheme, rest) = match spec.split_once(':') {
            Some((s, r)) if ["device", "video", "dir", "tcp"].contains(&s) => (s, r),
            _ if Path::new(spec).is_dir() => ("dir", spec),
            _ => ("video", spec),
        };
        let kind = match scheme {
            "device" => {
                let idx: i32 = rest
                    .parse()
                    .map_err(|_| err(format!("expected device:INDEX, got `{spec}`")))?;
                let cap = videoio::VideoCapture::new(idx, videoio::CAP_ANY)?;
                if !cap.is_opened()? {
                    return Err(err(format!("cannot open camera device {idx}")));
                }
                let fps = cap.get(videoio::CAP_PROP_FPS)?;
                Kind::Capture {
                    cap,
                    fps: if fps > 0.0 { fps } else { 30.0 },
                }
            }
            "video" => {
                if !Path::new(rest).is_file() {
                    return Err(err("no such video file".into()));
                }
                let cap = videoio::VideoCapture::from_file(rest, videoio::CAP_ANY)?;
                if !cap.is_opened()? {
                    return Err(err("OpenCV cannot decode this video".into()));
                }
                let fps = cap.get(videoio::CAP_PROP_FPS)?;
                Kind::Capture {
                    cap,
                    fps: if fps > 0.0 { fps } else { 30.0 },
                }
            }
            "dir" => {
                let dir = Path::new(rest);
                let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
                    .map_err(|e| err(format!("cannot list: {e}")))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| {
                        p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                            ["png", "jpg", "jpeg", "bmp", "ppm", "tif", "tiff"]
                                .contains(&e.to_ascii_lowercase().as_str())
                        })
                    })
                    .collect();
                files.sort();
                if files.is_empty() {
                    return Err(err(
                        "no images (png, jpg, bmp, ppm, tif) in this folder".into()
                    ));
                }
                let (truth, fps) = read_truth(dir, &files)?;
                Kind::Folder { files, truth, fps }
            }
            _ => {
                let s =
                    TcpStream::connect(rest).map_err(|e| err(format!("cannot connect: {e}")))?;
                s.set_read_timeout(Some(Duration::from_secs(3)))
                    .map_err(|e| err(e.to_string()))?;
                Kind::Stream {
                    r: BufReader::with_capacity(1 << 20, s),
                }
            }
        };
        Ok(Self {
            kind,
            name: spec.to_string(),
            seq: 0,
        })
    }

    /// The next frame; `None` at the end of a file or folder.
    pub fn next_frame(&mut self) -> Result<Option<Captured>, VisionError> {
        let seq = self.seq;
        self.seq += 1;
        let err = |msg: String| VisionError::Source {
            source_name: self.name.clone(),
            msg,
        };
        match &mut self.kind {
            Kind::Capture { cap, fps } => {
                let mut m = Mat::default();
                if !cap.read(&mut m)? || m.empty() {
                    return Ok(None);
                }
                Ok(Some(Captured {
                    image: m,
                    seq,
                    t_s: seq as f64 / *fps,
                    at: Instant::now(),
                    truth: None,
                    flags: 0,
                }))
            }
            Kind::Folder { files, truth, fps } => {
                let Some(f) = files.get(seq as usize) else {
                    return Ok(None);
                };
                let m = imgcodecs::imread(&f.to_string_lossy(), imgcodecs::IMREAD_COLOR)?;
                if m.empty() {
                    return Err(err(format!(
                        "{}: not an image OpenCV can read",
                        f.display()
                    )));
                }
                let (t, fl) = match truth.get(seq as usize).copied().flatten() {
                    Some((t, fl)) => (Some(t), fl),
                    None => (None, 0),
                };
                Ok(Some(Captured {
                    image: m,
                    seq,
                    t_s: seq as f64 / *fps,
                    at: Instant::now(),
                    truth: t,
                    flags: fl,
                }))
            }
            Kind::Stream { r } => match stream::read_frame(r) {
                Ok((h, bgr)) => {
                    let image = bgr_mat(&bgr, h.width as u32, h.height as u32)?;
                    let t = h.truth;
                    let known = t.x_m.is_finite() && t.y_m.is_finite() && t.yaw_rad.is_finite();
                    let truth = known.then_some(t);
                    Ok(Some(Captured {
                        image,
                        seq: h.seq,
                        t_s: h.t_s,
                        at: Instant::now(),
                        truth,
                        flags: h.flags,
                    }))
                }
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(None),
                Err(e) => Err(err(e.to_string())),
            },
        }
    }
}

/// Per image: the true pose and simulator flags, where known.
type Truths = Vec<Option<(Pose2, u8)>>;

/// `truth.csv` beside a folder's images: `file,t_s,x_m,y_m,th_rad,flags`; also gives the rate.
fn read_truth(dir: &Path, files: &[PathBuf]) -> Result<(Truths, f64), VisionError> {
    let p = dir.join("truth.csv");
    let mut out = vec![None; files.len()];
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Ok((out, 10.0));
    };
    let mut times = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || VisionError::Config {
            path: p.display().to_string(),
            msg: format!("line {}: expected file,t_s,x_m,y_m,th_rad,flags", n + 1),
        };
        if f.len() != 6 {
            return Err(bad());
        }
        let num = |s: &str| s.trim().parse::<f64>().map_err(|_| bad());
        let (t, x, y, th) = (num(f[1])?, num(f[2])?, num(f[3])?, num(f[4])?);
        let fl: u8 = f[5].trim().parse().map_err(|_| bad())?;
        times.push(t);
        if let Some(i) = files
            .iter()
            .position(|q| q.file_name().is_some_and(|n| n == f[0].trim()))
        {
            out[i] = Some((
                Pose2 {
                    x_m: x,
                    y_m: y,
                    yaw_rad: th,
                },
                fl,
            ));
        }
    }
    let fps = if times.len() > 1 {
        (times.len() - 1) as f64 / (times[times.len() - 1] - times[0]).max(1e-6)
    } else {
        10.0
    };
    Ok((out, fps))
}
