//! The `[camera_tracker]` section of a mission file.

use std::path::PathBuf;

use anyhow::bail;
use runtime::config::MissionFile;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;
use vision::TrackerConfig;

/// A V4L2 webcam (`kind = "v4l2"`; needs the `v4l2` feature), YUYV or MJPEG.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct V4l2Source {
    /// The device.
    pub device: PathBuf,
    /// Frame width.
    #[serde_inline_default(shared_types::IMAGE_WIDTH_PX as usize)]
    pub width: usize,
    /// Frame height.
    #[serde_inline_default(shared_types::IMAGE_HEIGHT_PX as usize)]
    pub height: usize,
    /// Frames a second at least.
    #[serde_inline_default(30.0)]
    pub fps: f64,
    /// `auto` (YUYV if the camera gives the size and rate in it, else MJPEG), `yuyv` or
    /// `mjpeg`.
    #[serde(default)]
    pub format: vision::FormatChoice,
}

/// Where frames come from.
#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum SourceConfig {
    /// Shared-memory frames (sim_world's "pixels" mode, or any producer on the bus).
    Shm,
    /// A YUV4MPEG2 file.
    Y4m {
        /// The file, relative to the mission file.
        path: PathBuf,
    },
    /// A recorded MJPEG stream (JPEG images back to back, as a webcam gives them).
    Mjpeg {
        /// The file, relative to the mission file.
        path: PathBuf,
        /// The rate it was captured at (frames are stamped `1/fps` apart).
        fps: f64,
    },
    /// A V4L2 webcam.
    V4l2(V4l2Source),
    /// Packed RGB8 frames with one capture time (ns) per line in `timestamps`.
    Raw {
        /// The frames, relative to the mission file.
        path: PathBuf,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// The timestamps file, relative to the mission file.
        timestamps: PathBuf,
    },
}

/// The `[camera_tracker]` section.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerProcessConfig {
    /// The frame source.
    pub source: SourceConfig,
    /// Replays: 1 plays at the recorded rate, 0 as fast as frames are tracked.
    #[serde_inline_default(1.0)]
    pub replay_speed: f64,
    /// HSV range, gating and minimum blob size.
    #[serde(default)]
    pub tracker: TrackerConfig,
}

impl TrackerProcessConfig {
    /// Reads and checks `[camera_tracker]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut cfg: TrackerProcessConfig = mission.section("camera_tracker")?;
        match &mut cfg.source {
            SourceConfig::Shm | SourceConfig::V4l2(_) => {}
            SourceConfig::Y4m { path } | SourceConfig::Mjpeg { path, .. } => {
                *path = mission.resolve(path);
            }
            SourceConfig::Raw {
                path, timestamps, ..
            } => {
                *path = mission.resolve(path);
                *timestamps = mission.resolve(timestamps);
            }
        }
        let fps = match &cfg.source {
            SourceConfig::V4l2(V4l2Source { fps, .. }) | SourceConfig::Mjpeg { fps, .. } => *fps,
            _ => 1.0,
        };
        if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
            bail!(mission.invalid(
                "camera_tracker.source.fps",
                "must be in (0, 240] frames a second"
            ));
        }
        if !(cfg.replay_speed.is_finite() && cfg.replay_speed >= 0.0) {
            bail!(mission.invalid("camera_tracker.replay_speed", "must be a number >= 0"));
        }
        let g = cfg.tracker.gate;
        if g.stable_frames == 0 || !(g.max_jump_px.is_finite() && g.max_jump_px > 0.0) {
            bail!(mission.invalid(
                "camera_tracker.tracker.gate",
                "stable_frames >= 1 and max_jump_px > 0 are required"
            ));
        }
        Ok(cfg)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    fn parse(toml: &str) -> anyhow::Result<TrackerProcessConfig> {
        let mission = MissionFile::parse(PathBuf::from("/m/mission.toml"), toml.to_owned())?;
        TrackerProcessConfig::from_mission(&mission)
    }

    #[test]
    fn a_webcam_defaults_to_the_pipelines_image_size_and_refuses_unknown_keys() {
        let cfg =
            parse("[camera_tracker]\nsource = { kind = \"v4l2\", device = \"/dev/video0\" }\n")
                .unwrap();
        let SourceConfig::V4l2(cam) = cfg.source else {
            panic!("not a webcam: {:?}", cfg.source)
        };
        assert_eq!(
            (cam.width as u32, cam.height as u32),
            (shared_types::IMAGE_WIDTH_PX, shared_types::IMAGE_HEIGHT_PX)
        );
        assert_eq!(cfg.replay_speed, 1.0);
        assert_eq!((cam.fps, cam.format), (30.0, vision::FormatChoice::Auto));
        let err = parse(
            "[camera_tracker]\nsource = { kind = \"v4l2\", device = \"/dev/video0\", exposure = 30 }\n",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("exposure"), "{err:#}");
        let err = parse(
            "[camera_tracker]\nsource = { kind = \"v4l2\", device = \"/dev/video0\", format = \"h264\" }\n",
        )
        .unwrap_err();
        assert!(format!("{err:#}").contains("h264"), "{err:#}");
        let err =
            parse("[camera_tracker]\nsource = { kind = \"mjpeg\", path = \"a.mjpeg\", fps = 0 }\n")
                .unwrap_err();
        assert!(
            format!("{err:#}").contains("camera_tracker.source.fps"),
            "{err:#}"
        );
    }

    #[test]
    fn replay_paths_are_relative_to_the_mission_file() {
        let cfg =
            parse("[camera_tracker]\nsource = { kind = \"y4m\", path = \"clip.y4m\" }\n").unwrap();
        let SourceConfig::Y4m { path } = cfg.source else {
            panic!("not a replay")
        };
        assert_eq!(path, PathBuf::from("/m/clip.y4m"));
    }
}
