//! The `[tello_link]` section.

use std::net::{IpAddr, SocketAddr};
use std::time::Duration;

use runtime::config::MissionFile;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;
use shared_types::CommandSource;

/// The `[tello_link]` section.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// The drone's command address (a real Tello: 192.168.10.1:8889).
    pub drone: SocketAddr,
    /// Local address for commands and replies (port 0: any free port).
    #[serde_inline_default(SocketAddr::from(([0, 0, 0, 0], 0)))]
    pub command_bind: SocketAddr,
    /// Local address for state packets (a real Tello sends them to port 8890).
    #[serde_inline_default(SocketAddr::from(([0, 0, 0, 0], tello_protocol::STATE_PORT)))]
    pub state_bind: SocketAddr,
    /// Longest wait for a reply.
    #[serde_inline_default(0.5)]
    pub reply_timeout_s: f64,
    /// Longest wait for the reply to `takeoff` (the drone answers once airborne).
    #[serde_inline_default(10.0)]
    pub takeoff_timeout_s: f64,
    /// Quiet time after each reply, so duplicated or reordered copies are not taken as the
    /// answer to the next command.
    #[serde_inline_default(0.2)]
    pub settle_s: f64,
    /// Tries of the `command` handshake (and of `land`).
    #[serde_inline_default(5)]
    pub handshake_attempts: u32,
    /// Take off after the handshake (false: stay on the ground, stream nothing).
    #[serde_inline_default(true)]
    pub takeoff: bool,
    /// Take off only once the pilot's first valid command arrives, not at once: a run split
    /// across hosts (config/drone_side.toml), whose planner may come up after the drone side.
    #[serde(default)]
    pub wait_for_pilot: bool,
    /// Normalised command × scale = `rc` fraction, per axis (right, forward, up).
    #[serde_inline_default([1.0; 3])]
    pub rc_scale: [f32; 3],
    /// Period at which the current `rc` is re-sent (lost datagrams heal, and it keeps the
    /// drone from landing by itself after 15 s).
    #[serde_inline_default(0.1)]
    pub rc_period_s: f64,
    /// Land after this long without a valid command.
    #[serde_inline_default(3.0)]
    pub land_after_s: f64,
    /// Refuse to take off below this battery charge.
    #[serde_inline_default(20.0)]
    pub min_battery_pct: f64,
    /// Land in flight once the battery is below this charge (from the state stream or the
    /// `battery?` query): a Tello whose battery runs out lands by itself, wherever it is and
    /// without warning; this lands it first. At most `min_battery_pct`.
    #[serde_inline_default(10.0)]
    pub land_battery_pct: f64,
    /// Period of the `battery?` query in flight.
    #[serde_inline_default(2.0)]
    pub status_period_s: f64,
    /// Who flies the drone: the link takes the commands of this source alone, so that two
    /// commanding processes never fly at once (the planner and a teleop, say).
    #[serde(default)]
    pub pilot: Pilot,
    /// Allow a drone address that is neither loopback nor private (a real Tello is on its
    /// own 192.168.10.x network; anything else is most likely a mistake).
    #[serde(default)]
    pub allow_public_address: bool,
}

/// Whose commands the link flies (`[tello_link] pilot`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pilot {
    /// The planner: its plans and its failsafe hovers.
    #[default]
    Planner,
    /// The data-collection explorer.
    Explorer,
    /// A person, through the `teleop` process.
    Manual,
}

impl Pilot {
    /// Whether a command of `source` is flown.
    pub fn accepts(self, source: Option<CommandSource>) -> bool {
        matches!(
            (self, source),
            (
                Pilot::Planner,
                Some(CommandSource::Planner | CommandSource::Failsafe)
            ) | (Pilot::Explorer, Some(CommandSource::Explorer))
                | (Pilot::Manual, Some(CommandSource::Manual))
        )
    }
}

/// Whether a drone address may be commanded without `allow_public_address`.
pub fn is_local(ip: IpAddr) -> bool {
    match ip {
        IpAddr::V4(v4) => v4.is_loopback() || v4.is_private() || v4.is_link_local(),
        IpAddr::V6(v6) => v6.is_loopback(),
    }
}

impl LinkConfig {
    /// Reads and checks `[tello_link]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let cfg: LinkConfig = mission.section("tello_link")?;
        for (key, v) in [
            ("tello_link.reply_timeout_s", cfg.reply_timeout_s),
            ("tello_link.takeoff_timeout_s", cfg.takeoff_timeout_s),
            ("tello_link.rc_period_s", cfg.rc_period_s),
            ("tello_link.land_after_s", cfg.land_after_s),
            ("tello_link.status_period_s", cfg.status_period_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(mission
                    .invalid(key, "must be a positive number of seconds")
                    .into());
            }
        }
        if !(cfg.settle_s.is_finite() && cfg.settle_s >= 0.0) {
            return Err(mission
                .invalid("tello_link.settle_s", "must be a number of seconds >= 0")
                .into());
        }
        if cfg.handshake_attempts == 0 {
            return Err(mission
                .invalid("tello_link.handshake_attempts", "must be at least 1")
                .into());
        }
        if !cfg
            .rc_scale
            .iter()
            .all(|s| s.is_finite() && (0.0..=1.0).contains(s))
        {
            return Err(mission
                .invalid("tello_link.rc_scale", "each scale must be in 0..=1")
                .into());
        }
        if !(0.0..=100.0).contains(&cfg.min_battery_pct) {
            return Err(mission
                .invalid(
                    "tello_link.min_battery_pct",
                    "must be a percentage in 0..=100",
                )
                .into());
        }
        if !(0.0..=cfg.min_battery_pct).contains(&cfg.land_battery_pct) {
            return Err(mission
                .invalid(
                    "tello_link.land_battery_pct",
                    format!(
                        "must be a percentage in 0..=min_battery_pct ({}%)",
                        cfg.min_battery_pct
                    ),
                )
                .into());
        }
        if !cfg.allow_public_address && !is_local(cfg.drone.ip()) {
            return Err(mission
                .invalid(
                    "tello_link.drone",
                    format!(
                        "{} is neither loopback nor a private address; a Tello is on its own \
                         network (192.168.10.1). Set allow_public_address = true if this is meant",
                        cfg.drone
                    ),
                )
                .into());
        }
        Ok(cfg)
    }

    /// The client's part.
    pub fn client(&self) -> tello_protocol::ClientConfig {
        tello_protocol::ClientConfig {
            drone: self.drone,
            command_bind: self.command_bind,
            state_bind: self.state_bind,
            reply_timeout: Duration::from_secs_f64(self.reply_timeout_s),
            settle: Duration::from_secs_f64(self.settle_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_pilot_flies_its_own_source_alone() {
        use CommandSource::{Explorer, Failsafe, Manual, Planner};
        let flown = |p: Pilot| -> Vec<CommandSource> {
            [Planner, Failsafe, Manual, Explorer]
                .into_iter()
                .filter(|&s| p.accepts(Some(s)))
                .collect()
        };
        assert_eq!(flown(Pilot::Planner), [Planner, Failsafe]);
        assert_eq!(flown(Pilot::Explorer), [Explorer]);
        assert_eq!(flown(Pilot::Manual), [Manual]);
        assert!(
            !Pilot::Planner.accepts(None),
            "an unknown source is not flown"
        );
    }
}
