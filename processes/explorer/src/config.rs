//! The `[explorer]` section of a mission file.

use anyhow::bail;
use runtime::config::MissionFile;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;
use sim::{ExplorerParams, ExplorerStyle};

/// The `[explorer]` section: how the exploration moves, and its safety bounds.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplorerConfig {
    /// `pilot` (each stick held about a second, around the paths' working area: what a
    /// person flying by hand gives) or `random` (a new random target every tick): the
    /// styles of `sim_world collect`.
    #[serde_inline_default(ExplorerStyle::Pilot)]
    pub style: ExplorerStyle,
    /// Largest command per axis (normalised, 0..=1; the style's own is 0.8). A first real
    /// flight wants less.
    #[serde_inline_default(0.5)]
    pub max_command: f64,
    /// Distance from the image edge (px) at which steering back starts (default: the
    /// style's, 120 px for `pilot`).
    #[serde(default)]
    pub margin_px: Option<f64>,
    /// Length of one episode (s of flight): each starts with a `TaskEvent` (path start), so
    /// that a dataset's episodes are flights of this length.
    #[serde_inline_default(30.0)]
    pub episode_s: f64,
    /// After the payload is lost (not tracked, or no fresh frame), steer towards the image
    /// centre from where it was last seen for this long, then hover.
    #[serde_inline_default(1.0)]
    pub recover_s: f64,
    /// After this long without seeing the payload, stop commanding, so the drone side hovers
    /// and then lands (`tello_link`'s `land_after_s`), as the planner does. 0: never.
    #[serde_inline_default(5.0)]
    pub blind_land_after_s: f64,
    /// Height bounds (m, the drone's own height from its state packets): below the lower one
    /// no command descends, above the upper one none climbs and the drone is brought down.
    #[serde_inline_default(0.5)]
    pub min_height_m: f64,
    /// Upper height bound (m).
    #[serde_inline_default(2.0)]
    pub max_height_m: f64,
}

impl ExplorerConfig {
    /// Reads and checks `[explorer]` (every key has a default; the section may be absent).
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let cfg: ExplorerConfig = mission.section_or_empty("explorer")?;
        if !(cfg.max_command.is_finite() && cfg.max_command > 0.0 && cfg.max_command <= 1.0) {
            bail!(mission.invalid("explorer.max_command", "must be in (0, 1]"));
        }
        let (w, h) = (
            f64::from(shared_types::IMAGE_WIDTH_PX),
            f64::from(shared_types::IMAGE_HEIGHT_PX),
        );
        if let Some(m) = cfg.margin_px {
            if !(m.is_finite() && m >= 0.0 && 2.0 * m < w.min(h)) {
                bail!(mission.invalid(
                    "explorer.margin_px",
                    format!("must be >= 0 and leave room in the {w}x{h} image")
                ));
            }
        }
        for (key, v) in [
            ("explorer.episode_s", cfg.episode_s),
            ("explorer.recover_s", cfg.recover_s),
            ("explorer.blind_land_after_s", cfg.blind_land_after_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                bail!(mission.invalid(key, "must be a number of seconds >= 0"));
            }
        }
        if cfg.episode_s == 0.0 {
            bail!(mission.invalid("explorer.episode_s", "must be > 0"));
        }
        if !(cfg.min_height_m.is_finite()
            && cfg.max_height_m.is_finite()
            && 0.0 <= cfg.min_height_m
            && cfg.min_height_m < cfg.max_height_m)
        {
            bail!(mission.invalid(
                "explorer.min_height_m",
                "the height bounds must satisfy 0 <= min_height_m < max_height_m"
            ));
        }
        Ok(cfg)
    }

    /// The random explorer's parameters: the style's, with this section's bounds.
    pub fn params(&self) -> ExplorerParams {
        let mut p = self.style.params();
        p.max_command = self.max_command;
        if let Some(m) = self.margin_px {
            p.margin_px = m;
        }
        p
    }
}
