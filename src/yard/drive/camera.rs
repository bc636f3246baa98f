//! The overhead camera as the control loop's pose source (thesis 5.2.2): a thread reads frames
//! as fast as the camera sends them, localizes each with the Appendix A pipeline and keeps the
//! newest fix; the loop takes the newest reliable one and gets `None` (hold, then slow) when
//! the newest frame failed its checks or is stale. Every frame is logged; where the source
//! knows the truth (the synthetic camera) the errors are summed up into [`crate::yard::drive::pose_source::CameraStats`].

#[cfg(feature = "vision")]
pub use with_opencv::{CameraFeed, CameraPose, CameraTally, FRAME_LOG_HEADER};

#[cfg(feature = "vision")]
mod with_opencv {
    use std::io::Write;
    use std::path::Path;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex};
    use std::time::{Duration, Instant};

    use crate::pose::{Pose2, wrap_angle};
    use crate::vision::VisionError;
    use crate::vision::config::LocatorConfig;
    use crate::vision::locate::{Fix, FixStatus, Locator};
    use crate::vision::source::{Captured, FrameSource};
    use crate::yard::drive::pose_source::{CameraReport, PoseSource};
    use crate::yard::error::YardError;
    use crate::yard::record::metrics::CameraStats;

    /// The newest frame and its dot centroids (captured-frame pixels), for the driver's view.
    pub type CameraFeed = Arc<Mutex<Option<(opencv::core::Mat, [Option<[f64; 2]>; 3])>>>;

    /// Columns of the per-frame camera log (`drive`'s `<log>.camera.csv`, `locate --out`).
    pub const FRAME_LOG_HEADER: &str = "seq,t_s,status,x_m,y_m,th_rad,true_x_m,true_y_m,true_th_rad,err_cm,err_deg,ms,sim_flags,detail";

    /// Running tallies of a camera's frames: outcomes, errors against the truth where the
    /// source knows it, processing time and the source's rate (from capture times).
    #[derive(Default)]
    pub struct CameraTally {
        stats: CameraStats,
        pos_cm: Vec<f64>,
        head_deg: Vec<f64>,
        ms: Vec<f64>,
        t_span: Option<(f64, f64)>,
    }

    impl CameraTally {
        /// Count one frame and its fix; returns its row of the frame log.
        pub fn add(&mut self, cap: &Captured, fix: &Fix) -> String {
            let s = &mut self.stats;
            s.frames += 1;
            self.ms.push(fix.ms);
            self.t_span = Some(match self.t_span {
                Some((a, b)) => (a.min(cap.t_s), b.max(cap.t_s)),
                None => (cap.t_s, cap.t_s),
            });
            let corrupted = cap.flags & 1 != 0;
            s.corrupted_by_sim += corrupted as u64;
            let (status, detail) = match &fix.status {
                FixStatus::Ok => {
                    s.ok += 1;
                    s.corrupted_accepted += corrupted as u64;
                    ("ok", String::new())
                }
                FixStatus::NotFound => {
                    s.not_found += 1;
                    ("not-found", String::new())
                }
                FixStatus::Unreliable(why) => {
                    s.unreliable += 1;
                    ("unreliable", why.replace(',', ";"))
                }
            };
            let (mut ec, mut ed) = (f64::NAN, f64::NAN);
            if let (Some(p), Some(t)) = (fix.pose, cap.truth) {
                ec = ((p.x_m - t.x_m).powi(2) + (p.y_m - t.y_m).powi(2)).sqrt() * 100.0;
                ed = wrap_angle(p.yaw_rad - t.yaw_rad).to_degrees().abs();
                self.pos_cm.push(ec);
                self.head_deg.push(ed);
            }
            let nan = Pose2::from_array([f64::NAN; 3]);
            let (p, t) = (fix.pose.unwrap_or(nan), cap.truth.unwrap_or(nan));
            format!(
                "{},{:.3},{status},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{ec:.2},{ed:.2},{:.3},{},{detail}",
                cap.seq,
                cap.t_s,
                p.x_m,
                p.y_m,
                p.yaw_rad,
                t.x_m,
                t.y_m,
                t.yaw_rad,
                fix.ms,
                cap.flags
            )
        }

        /// The statistics so far.
        pub fn stats(&self) -> CameraStats {
            let mut st = self.stats.clone();
            st.mean_ms = self.ms.iter().sum::<f64>() / self.ms.len().max(1) as f64;
            if let Some((a, b)) = self.t_span {
                st.rate_hz = st.frames.saturating_sub(1) as f64 / (b - a).max(1e-9);
            }
            st.position_cm = CameraStats::summary(&mut self.pos_cm.clone());
            st.heading_deg = CameraStats::summary(&mut self.head_deg.clone());
            st
        }

        /// Processing time per frame, ms: p50, p95, max.
        pub fn ms_summary(&self) -> Vec<f64> {
            CameraStats::summary(&mut self.ms.clone())
        }
    }

    /// The newest fix and the running tallies.
    #[derive(Default)]
    struct Shared {
        newest: Option<(Instant, Option<Pose2>)>,
        tally: CameraTally,
        error: Option<String>,
        ended: bool,
    }

    /// Pose source `camera:SPEC`.
    pub struct CameraPose {
        shared: Arc<Mutex<Shared>>,
        feed: CameraFeed,
        feed_on: Arc<AtomicBool>,
        stop: Arc<AtomicBool>,
        name: String,
        /// A fix older than this is stale.
        pub max_age: Duration,
    }

    impl CameraPose {
        /// Open `spec` (a [`FrameSource`] spec), start localizing, and log every frame to
        /// `frames_csv`. Waits up to `wait` for the first frame so a wrong address fails early.
        pub fn start(
            spec: &str,
            cfg: LocatorConfig,
            frames_csv: &Path,
            wait: Duration,
        ) -> Result<Self, VisionError> {
            let mut src = FrameSource::open(spec)?;
            let mut loc = Locator::new(cfg)?;
            let mut log =
                std::io::BufWriter::new(std::fs::File::create(frames_csv).map_err(|e| {
                    VisionError::Io {
                        path: frames_csv.display().to_string(),
                        source: e,
                    }
                })?);
            let _ = writeln!(log, "{FRAME_LOG_HEADER}");
            let shared: Arc<Mutex<Shared>> = Arc::default();
            let stop = Arc::new(AtomicBool::new(false));
            let (sh, st) = (shared.clone(), stop.clone());
            let feed: CameraFeed = Arc::default();
            let feed_on = Arc::new(AtomicBool::new(false));
            let (fd, fon) = (feed.clone(), feed_on.clone());
            std::thread::spawn(move || {
                while !st.load(Ordering::SeqCst) {
                    let cap = match src.next_frame() {
                        Ok(Some(c)) => c,
                        Ok(None) => {
                            sh.lock().expect("camera lock").ended = true;
                            break;
                        }
                        Err(e) => {
                            sh.lock().expect("camera lock").error = Some(e.to_string());
                            break;
                        }
                    };
                    let fix = match loc.locate(&cap.image, cap.t_s) {
                        Ok(f) => f,
                        Err(e) => {
                            sh.lock().expect("camera lock").error = Some(e.to_string());
                            break;
                        }
                    };
                    let mut s = sh.lock().expect("camera lock");
                    let row = s.tally.add(&cap, &fix);
                    s.newest = Some((cap.at, fix.pose));
                    drop(s);
                    if fon.load(Ordering::Relaxed) {
                        *fd.lock().expect("feed lock") = Some((cap.image, fix.dots_px));
                    }
                    let _ = writeln!(log, "{row}");
                }
                let _ = log.flush();
            });
            let me = Self {
                shared,
                feed,
                feed_on,
                stop,
                name: spec.to_string(),
                max_age: Duration::from_millis(400),
            };
            let t0 = Instant::now();
            loop {
                {
                    let s = me.shared.lock().expect("camera lock");
                    if let Some(e) = &s.error {
                        return Err(VisionError::Source {
                            source_name: spec.into(),
                            msg: e.clone(),
                        });
                    }
                    if s.tally.stats.frames > 0 {
                        break;
                    }
                    if s.ended {
                        return Err(VisionError::Source {
                            source_name: spec.into(),
                            msg: "no frames".into(),
                        });
                    }
                }
                if t0.elapsed() > wait {
                    return Err(VisionError::Source {
                        source_name: spec.into(),
                        msg: format!("no frame within {:.1} s", wait.as_secs_f64()),
                    });
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            Ok(me)
        }

        /// The newest frames for a view (kept from now on).
        pub fn feed(&self) -> CameraFeed {
            self.feed_on.store(true, Ordering::Relaxed);
            self.feed.clone()
        }

        /// The camera's statistics, for the drive beside this source.
        pub fn report(&self) -> Box<dyn CameraReport> {
            Box::new(Tallies(self.shared.clone()))
        }

        /// The first good pose, waiting up to `wait` (the thesis's "the system searches for the
        /// robot" before a run).
        pub fn first_pose(&self, wait: Duration) -> Option<Pose2> {
            let t0 = Instant::now();
            while t0.elapsed() < wait {
                if let Some((_, Some(p))) = self.shared.lock().expect("camera lock").newest {
                    return Some(p);
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            None
        }
    }

    impl Drop for CameraPose {
        fn drop(&mut self) {
            self.stop.store(true, Ordering::SeqCst);
        }
    }

    impl PoseSource for CameraPose {
        fn pose(
            &mut self,
            _robot: &dyn crate::yard::robot::Robot,
        ) -> Result<Option<Pose2>, YardError> {
            let s = self.shared.lock().expect("camera lock");
            if let Some(e) = &s.error {
                return Err(YardError::Camera(format!("{}: {e}", self.name)));
            }
            if s.ended {
                return Err(YardError::Camera(format!(
                    "{}: the frames ended",
                    self.name
                )));
            }
            let Some((at, pose)) = s.newest else {
                return Ok(None);
            };
            if at.elapsed() > self.max_age {
                return Ok(None);
            }
            Ok(pose)
        }

        fn name(&self) -> &'static str {
            "camera"
        }
    }

    /// A camera's tallies, shared with its frame thread.
    struct Tallies(Arc<Mutex<Shared>>);

    impl CameraReport for Tallies {
        fn camera_stats(&self) -> CameraStats {
            self.0.lock().expect("camera lock").tally.stats()
        }
    }
}
