//! Opening the mission's frame source: one place for every kind, used by the tracking loop
//! and by `calibrate`.

use anyhow::Context;
use vision::{FrameSource, MjpegReplay, RawReplay, Y4mReplay};

use crate::config::SourceConfig;

/// The configured source, opened.
pub enum OpenedSource {
    /// Frames come from the frame service (nothing to open here).
    Shm,
    /// A camera: frames are tracked as they come, never paced.
    Live(Box<dyn FrameSource>),
    /// A recording: played at the recorded rate (or as fast as it is tracked).
    Recording(Box<dyn FrameSource>),
}

/// Opens `source`; a webcam says which mode it negotiated.
pub fn open_source(source: &SourceConfig) -> anyhow::Result<OpenedSource> {
    Ok(match source {
        SourceConfig::Shm => OpenedSource::Shm,
        #[cfg(feature = "v4l2")]
        SourceConfig::V4l2(cam) => {
            let src =
                vision::V4l2Camera::open(&cam.device, (cam.width, cam.height), cam.fps, cam.format)
                    .context("opening the camera")?;
            let m = src.mode();
            tracing::info!(
                "camera {}: {:?} {}×{} at {:.2} fps",
                cam.device.display(),
                m.coding,
                m.width,
                m.height,
                m.fps()
            );
            OpenedSource::Live(Box::new(src))
        }
        #[cfg(not(feature = "v4l2"))]
        SourceConfig::V4l2(cam) => anyhow::bail!(
            "camera_tracker.source: {} at {}×{} needs V4L2 support; build with \
             `cargo build --release -p camera_tracker --features v4l2`",
            cam.device.display(),
            cam.width,
            cam.height
        ),
        SourceConfig::Y4m { path } => OpenedSource::Recording(Box::new(
            Y4mReplay::open(path).context("opening the replay")?,
        )),
        SourceConfig::Mjpeg { path, fps } => OpenedSource::Recording(Box::new(
            MjpegReplay::open(path, *fps).context("opening the replay")?,
        )),
        SourceConfig::Raw {
            path,
            width,
            height,
            timestamps,
        } => OpenedSource::Recording(Box::new(
            RawReplay::open(path, *width, *height, timestamps).context("opening the replay")?,
        )),
    })
}
