//! A drive's parts from what a person asked for (`hfta drive`'s options): the pose source and,
//! for a camera, its report and frames; the driver's view. Each comes with the handles only it
//! has, which go to the drive beside it ([`crate::yard::drive::run::Extras`]).

use std::path::Path;

use crate::pose::Pose2;
use crate::yard::drive::error::DriveError;
pub use crate::yard::drive::learner::LearnSetup;
use crate::yard::drive::pose_source::{CameraReport, Odometry, PoseSource, SimTruth};
use crate::yard::drive::viewer::Viewer;

/// A pose source as built, with what only a camera has.
pub struct BuiltPose {
    /// The source.
    pub source: Box<dyn PoseSource>,
    /// The camera's report, for the metrics.
    pub camera: Option<Box<dyn CameraReport>>,
    /// The camera's newest frames, for the driver's view.
    #[cfg(feature = "vision")]
    pub feed: Option<crate::yard::drive::camera::CameraFeed>,
    /// What to tell the person (where the camera found the rover, where its frames go).
    pub note: Option<String>,
}

/// The pose source `spec` names: `robot` (odometry, its origin at `start`), `sim` (the
/// simulator's truth) or `camera:SOURCE` (the overhead camera with the localizer settings in
/// `camera_config`, its frames logged beside `log`; it must find the rover within 5 s).
pub fn pose_source(
    spec: &str,
    start: Pose2,
    camera_config: Option<&Path>,
    log: &Path,
) -> Result<BuiltPose, DriveError> {
    let plain = |source: Box<dyn PoseSource>| BuiltPose {
        source,
        camera: None,
        #[cfg(feature = "vision")]
        feed: None,
        note: None,
    };
    match spec {
        "robot" => Ok(plain(Box::new(Odometry { start }))),
        "sim" => Ok(plain(Box::<SimTruth>::default())),
        other => match other.strip_prefix("camera:") {
            Some(cam) => camera(cam, camera_config, log),
            None => Err(DriveError::Setup(format!(
                "--pose: expected robot, sim or camera:SOURCE, got `{other}`"
            ))),
        },
    }
}

/// The overhead-camera pose source; frames are logged beside the run log.
#[cfg(feature = "vision")]
fn camera(spec: &str, config: Option<&Path>, log: &Path) -> Result<BuiltPose, DriveError> {
    use std::time::Duration;
    let setup = |e: String| DriveError::Setup(e);
    let cfg_path = config.ok_or_else(|| {
        setup("--pose camera:... needs --camera-config FILE (from `hfta calibrate`)".into())
    })?;
    let cfg =
        crate::vision::config::LocatorConfig::load(cfg_path).map_err(|e| setup(e.to_string()))?;
    let frames = log.with_extension("camera.csv");
    let cam =
        crate::yard::drive::camera::CameraPose::start(spec, cfg, &frames, Duration::from_secs(5))
            .map_err(|e| setup(e.to_string()))?;
    let Some(p) = cam.first_pose(Duration::from_secs(5)) else {
        return Err(setup(format!(
            "camera {spec}: no rover found in 5 s of frames (see {})",
            frames.display()
        )));
    };
    let note = format!(
        "camera {spec}: rover found at ({:.3}, {:.3}, {:.1} deg); frames logged to {}",
        p.x_m,
        p.y_m,
        p.yaw_rad.to_degrees(),
        frames.display()
    );
    Ok(BuiltPose {
        camera: Some(cam.report()),
        feed: Some(cam.feed()),
        source: Box::new(cam),
        note: Some(note),
    })
}

#[cfg(not(feature = "vision"))]
fn camera(_spec: &str, _config: Option<&Path>, _log: &Path) -> Result<BuiltPose, DriveError> {
    Err(DriveError::Setup(
        "--pose camera:... needs the overhead-camera localizer, built with the `vision` feature: \
         `bash scripts/setup-system.sh --vision`, then `cargo run --release --features vision -- drive ...`"
            .into(),
    ))
}

/// The driver's view of `path` (and the yard `yard_m`, if given) in a window (`show`),
/// recorded to `record` if given (.avi, MJPG) at `rate_hz`, with the frames of `pose`'s camera
/// beside it, if it is one; `None` when neither is asked for.
#[cfg(feature = "vision")]
pub fn view(
    path: &[[f64; 2]],
    yard_m: Option<[f64; 4]>,
    rate_hz: f64,
    show: bool,
    record: Option<&Path>,
    pose: &BuiltPose,
) -> Result<Option<Box<dyn Viewer>>, DriveError> {
    if !show && record.is_none() {
        return Ok(None);
    }
    let view = crate::viz::driver_view::DriverView::around_yard(path, yard_m, 0.5, 120.0);
    let camera = pose.feed.clone();
    let w = crate::yard::drive::view_window::ViewWindow::open(view, camera, record, rate_hz, show)
        .map_err(|e| DriveError::Setup(e.to_string()))?;
    Ok(Some(Box::new(w)))
}

/// Without the `vision` feature there is no window: an error when one is asked for.
#[cfg(not(feature = "vision"))]
pub fn view(
    _path: &[[f64; 2]],
    _yard_m: Option<[f64; 4]>,
    _rate_hz: f64,
    show: bool,
    record: Option<&Path>,
    _pose: &BuiltPose,
) -> Result<Option<Box<dyn Viewer>>, DriveError> {
    if show || record.is_some() {
        return Err(DriveError::Setup(
            "--view and --view-record use an OpenCV window, built with the `vision` feature: \
             `bash scripts/setup-system.sh --vision`, then `cargo run --release --features vision -- drive ...`"
                .into(),
        ));
    }
    Ok(None)
}
