//! The `[teleop]` section.

use anyhow::bail;
use runtime::config::MissionFile;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;

/// The `[teleop]` section (every key has a default; the section may be absent).
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeleopConfig {
    /// The command a key gives its axis (normalised, 0..=1).
    #[serde_inline_default(0.4)]
    pub speed: f32,
    /// An axis drops to zero this long after its key last came (s): a held key repeats, a
    /// released one stops the drone.
    #[serde_inline_default(0.5)]
    pub dead_man_s: f64,
    /// A gamepad (`[teleop.gamepad]`); absent, the default one is used if its device
    /// exists.
    #[serde(default)]
    pub gamepad: Option<crate::gamepad::GamepadConfig>,
}

impl TeleopConfig {
    /// Reads and checks `[teleop]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let cfg: TeleopConfig = mission.section_or_empty("teleop")?;
        if !(cfg.speed.is_finite() && cfg.speed > 0.0 && cfg.speed <= 1.0) {
            bail!(mission.invalid("teleop.speed", "must be in (0, 1]"));
        }
        if !(cfg.dead_man_s.is_finite() && cfg.dead_man_s > 0.0 && cfg.dead_man_s <= 2.0) {
            bail!(mission.invalid(
                "teleop.dead_man_s",
                "must be in (0, 2] seconds: longer, a released key would fly on"
            ));
        }
        if let Some(g) = &cfg.gamepad {
            if !(0.0..1.0).contains(&g.deadzone) {
                bail!(mission.invalid("teleop.gamepad.deadzone", "must be in [0, 1)"));
            }
        }
        Ok(cfg)
    }

    /// The gamepad to read: the configured one, or the default device if it exists.
    pub fn pad(&self) -> Option<crate::gamepad::GamepadConfig> {
        self.gamepad.clone().or_else(|| {
            let default: crate::gamepad::GamepadConfig = toml::from_str("").ok()?;
            default.device.exists().then_some(default)
        })
    }
}
