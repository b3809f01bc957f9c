//! The `[preflight]` section: how long each check looks, and its thresholds.

use anyhow::bail;
use runtime::config::MissionFile;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;

/// The `[preflight]` section (every key has a default; the section may be absent).
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PreflightConfig {
    /// The tracker must hold a stable track of the payload this long without a break (s).
    #[serde_inline_default(2.0)]
    pub track_s: f64,
    /// The camera is watched this long at most for it (s).
    #[serde_inline_default(5.0)]
    pub camera_s: f64,
    /// State packets are counted this long (s).
    #[serde_inline_default(2.0)]
    pub state_s: f64,
    /// A Tello sends state at 10 Hz; fewer than this a second fails (Hz).
    #[serde_inline_default(8.0)]
    pub min_state_hz: f64,
    /// Frames must come at this share of the configured rate at least.
    #[serde_inline_default(0.8)]
    pub min_fps_share: f64,
    /// Free space the log directory needs (MB): a flight's log is a few MB a minute (images
    /// at 10 Hz), so this is many flights' worth.
    #[serde_inline_default(500.0)]
    pub min_free_mb: f64,
}

impl PreflightConfig {
    /// Reads and checks `[preflight]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let cfg: PreflightConfig = mission.section_or_empty("preflight")?;
        for (key, v) in [
            ("preflight.track_s", cfg.track_s),
            ("preflight.camera_s", cfg.camera_s),
            ("preflight.state_s", cfg.state_s),
            ("preflight.min_state_hz", cfg.min_state_hz),
            ("preflight.min_fps_share", cfg.min_fps_share),
            ("preflight.min_free_mb", cfg.min_free_mb),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                bail!(mission.invalid(key, "must be a number >= 0"));
            }
        }
        if cfg.camera_s < cfg.track_s {
            bail!(mission.invalid(
                "preflight.camera_s",
                format!("must be at least track_s ({} s)", cfg.track_s)
            ));
        }
        Ok(cfg)
    }
}
