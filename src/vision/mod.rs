//! Overhead-camera localization (thesis 5.2.2, 5.3, Appendix A) and the synthetic overhead
//! camera of the simulated yard.
//!
//! - [`config`]: the localizer's settings and the image-to-world homography (pure Rust).
//! - [`camera_model`], [`render`], [`stream`], [`camera_server`]: the synthetic camera, its
//!   frame stream and the thread that runs it for `hfta sim-robot` (pure Rust, always built).
//! - `locate`, `source`, `calibrate` (feature `vision`, OpenCV): the Appendix A pipeline, frame
//!   sources (camera device, video file, image folder, the simulator's stream) and the
//!   homography fit.

pub mod camera_model;
pub mod camera_server;
pub mod config;
pub mod pairs;
pub mod render;
pub mod stream;

#[cfg(feature = "vision")]
pub mod bench;
#[cfg(feature = "vision")]
pub mod calibrate;
#[cfg(feature = "vision")]
pub mod locate;
#[cfg(feature = "vision")]
pub mod source;

/// Fail with a clear message where there is no display to open a window on (Qt's highgui would
/// abort the process instead); `instead` says what to do without one.
pub fn require_display(instead: &str) -> Result<(), VisionError> {
    let has = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
    if has("DISPLAY") || has("WAYLAND_DISPLAY") {
        Ok(())
    } else {
        Err(VisionError::Source {
            source_name: "window".into(),
            msg: format!("no display (DISPLAY is not set): {instead}"),
        })
    }
}

/// Localizer, calibration and frame-source failures.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// A config file was malformed.
    #[error(transparent)]
    Parse(#[from] crate::terrain::InputError),
    /// A config or calibration value was out of range.
    #[error("{path}: {msg}")]
    Config {
        /// The file.
        path: String,
        /// What was wrong.
        msg: String,
    },
    /// A frame source could not be opened or read.
    #[error("{source_name}: {msg}")]
    Source {
        /// The source.
        source_name: String,
        /// What went wrong.
        msg: String,
    },
    /// OpenCV failed.
    #[cfg(feature = "vision")]
    #[error("opencv: {0}")]
    OpenCv(#[from] opencv::Error),
}
