//! The `[sim_world]` section of a mission file: the flight, the rig it flies (its `world`
//! keys over the rig's parameters), the camera, link mode and its faults, payload events.

use std::net::SocketAddr;
use std::time::Duration;

use anyhow::{bail, Context};
use runtime::config::MissionFile;
use serde::Deserialize;
use serde_inline_default::serde_inline_default;
use sim::{ExplorerStyle, Faults, Rig, SimWorld, SimWorldParams};

use crate::camera_out::CameraMode;

/// The `[sim_world]` section.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimWorldConfig {
    /// Seconds to fly.
    pub duration_s: f64,
    /// Lockstep: how long to wait at start for the planner's command publisher.
    #[serde_inline_default(10.0)]
    pub wait_for_planner_s: f64,
    /// Seconds of hover before tick 0, so the camera track is stable when control starts.
    #[serde_inline_default(1.0)]
    pub settle_s: f64,
    /// The rig `world` starts from: "ideal" (every effect off) or "realistic" (the real
    /// Tello rig's latency, noise, onboard loop, downwash, battery and thrust limit).
    #[serde(default)]
    pub rig: Rig,
    /// How `sim_world collect` flies: "random" (a new random target every tick) or
    /// "pilot" (sticks held about a second, around the working area).
    #[serde(default)]
    pub explorer: ExplorerStyle,
    /// The simulated drone, payload, camera and tracker: the rig's parameters with these
    /// keys over them.
    #[serde(default)]
    pub world: SimWorldParams,
    /// "model" (observations from the tracker model) or "pixels" (rendered frames for a
    /// real camera_tracker; real time only).
    #[serde(default)]
    pub camera: CameraMode,
    /// "link" mode (real time only): the drone is a Tello emulator on UDP, flown by a real
    /// `tello_link`, instead of taking `VelocityCommand`s from the bus.
    #[serde(default)]
    pub link: Option<LinkModeConfig>,
    /// Pickups and dropoffs during the flight, in time order.
    #[serde(default)]
    pub payload_events: Vec<PayloadEvent>,
    /// Intervals `[start_s, end_s]` of world time (as `world.occlusions`) in which the
    /// camera is stuck: it sends the same image again and again, with fresh stamps
    /// ("pixels" only).
    #[serde(default)]
    pub frozen_frames: Vec<[f64; 2]>,
    /// The rig on its stand (`sim_world stand`, link mode with rendered frames): before a
    /// take-off the camera shows the payload hanging at the start pose, as a real camera sees
    /// the payload held in view for `preflight`. Not a mission key.
    #[serde(skip)]
    pub stand: bool,
}

/// `[[sim_world.payload_events]]`: the payload changes at a time of the flight.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadEvent {
    /// Seconds of flight (from tick 0) at which it happens (at the first tick from then).
    pub at_s: f64,
    /// "pickup" or "dropoff".
    pub kind: PayloadEventKind,
    /// String length from then on (dropoff: 0).
    #[serde(default)]
    pub string_length_m: f64,
    /// Payload mass from then on (dropoff: 0).
    #[serde(default)]
    pub payload_mass_kg: f64,
    /// The latent label of the new task (the truth the estimate is scored against).
    pub latent: Vec<f32>,
}

/// What a payload event does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PayloadEventKind {
    /// A payload is attached.
    Pickup,
    /// The payload is released.
    Dropoff,
}

/// `[sim_world.link]`: the emulated Tello of "link" mode.
#[serde_inline_default]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkModeConfig {
    /// Command address of the emulated drone.
    pub listen: SocketAddr,
    /// Where its state packets go (default: the commanding client's address, port 8890).
    #[serde(default)]
    pub state_to: Option<SocketAddr>,
    /// The link's faults, each over an interval of the flight (a window without bounds is
    /// the whole flight); none outside every window. Windows may not overlap.
    #[serde(default)]
    pub faults: Vec<LinkFaultWindow>,
    /// The emulated battery's charge at start (%; a low one rehearses `preflight` and the
    /// link's refusal to take off).
    #[serde_inline_default(100.0)]
    pub battery_pct: f64,
}

/// `[[sim_world.link.faults]]`: the link's faults from `from_s` to `to_s` seconds after
/// take-off (world time of link mode).
#[serde_inline_default]
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFaultWindow {
    /// Start, seconds after take-off (default: take-off).
    #[serde(default)]
    pub from_s: f64,
    /// End, seconds after take-off (default: never).
    #[serde_inline_default(f64::INFINITY)]
    pub to_s: f64,
    /// Percentage of datagrams lost, each direction.
    #[serde(default)]
    pub loss_pct: f64,
    /// Percentage of sent datagrams duplicated.
    #[serde(default)]
    pub duplicate_pct: f64,
    /// Percentage of sent datagrams reordered.
    #[serde(default)]
    pub reorder_pct: f64,
    /// Delay of every datagram, each direction, in milliseconds.
    #[serde(default)]
    pub delay_ms: u64,
    /// The drone sends nothing (it still obeys what it hears).
    #[serde(default)]
    pub silent: bool,
}

impl LinkModeConfig {
    /// The faults in force `t_s` seconds after take-off.
    pub fn faults_at(&self, t_s: f64) -> Faults {
        self.faults
            .iter()
            .find(|w| w.contains(t_s))
            .map(LinkFaultWindow::faults)
            .unwrap_or_default()
    }
}

impl LinkFaultWindow {
    fn contains(&self, t_s: f64) -> bool {
        (self.from_s..self.to_s).contains(&t_s)
    }

    fn faults(&self) -> Faults {
        Faults {
            loss_pct: self.loss_pct,
            delay: Duration::from_millis(self.delay_ms),
            duplicate_pct: self.duplicate_pct,
            reorder_pct: self.reorder_pct,
            silent: self.silent,
        }
    }
}

impl SimWorldConfig {
    /// `[sim_world]` with its `world` keys merged over the rig's parameters.
    fn parse_over_rig(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut table = mission.section_table("sim_world")?;
        // The rig first: the other keys go over its parameters.
        let rig: Rig = match table.get("rig") {
            None => Rig::default(),
            Some(v) => v
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| mission.invalid("sim_world.rig", e.message()))?,
        };
        let mut world = toml::Table::try_from(SimWorldParams::for_rig(rig))
            .context("the rig's parameters as TOML")?;
        match table.remove("world") {
            Some(toml::Value::Table(w)) => runtime::config::merge_toml(&mut world, w),
            Some(_) => return Err(mission.invalid("sim_world.world", "must be a table").into()),
            None => {}
        }
        table.insert("world".into(), toml::Value::Table(world));
        Ok(mission.deserialize_section("sim_world", table)?)
    }
}

impl SimWorldConfig {
    /// Reads and checks `[sim_world]` (the world's parameters are checked by building it).
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let cfg = Self::parse_over_rig(mission)?;
        for (key, v) in [
            ("sim_world.duration_s", cfg.duration_s),
            ("sim_world.wait_for_planner_s", cfg.wait_for_planner_s),
            ("sim_world.settle_s", cfg.settle_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(mission
                    .invalid(key, "must be a number of seconds >= 0")
                    .into());
            }
        }
        let interval = |[a, b]: [f64; 2]| a.is_finite() && b.is_finite() && 0.0 <= a && a <= b;
        if let Some(w) = cfg.frozen_frames.iter().find(|w| !interval(**w)) {
            return Err(mission
                .invalid(
                    "sim_world.frozen_frames",
                    format!("{w:?} is not an interval of seconds [start, end]"),
                )
                .into());
        }
        if !cfg.frozen_frames.is_empty() && cfg.camera != CameraMode::Pixels {
            return Err(mission
                .invalid(
                    "sim_world.frozen_frames",
                    "needs camera = \"pixels\" (a frozen image is a rendered one)",
                )
                .into());
        }
        if let Some(link) = &cfg.link {
            if !(0.0..=100.0).contains(&link.battery_pct) {
                bail!(mission.invalid(
                    "sim_world.link.battery_pct",
                    "must be a percentage in 0..=100"
                ));
            }
            for (i, w) in link.faults.iter().enumerate() {
                let key = format!("sim_world.link.faults[{i}]");
                // An open end (never) is allowed here; NaN fails the comparison.
                if !(w.from_s.is_finite() && w.from_s >= 0.0 && w.to_s >= w.from_s) {
                    return Err(mission
                        .invalid(&key, "from_s..to_s is not an interval of seconds")
                        .into());
                }
                w.faults()
                    .validate()
                    .map_err(|e| mission.invalid(&key, e.to_string()))?;
                if let Some(j) = link.faults[..i]
                    .iter()
                    .position(|o| o.from_s < w.to_s && w.from_s < o.to_s)
                {
                    return Err(mission
                        .invalid(&key, format!("overlaps sim_world.link.faults[{j}]"))
                        .into());
                }
            }
        }
        let mut probe = SimWorld::new(cfg.world.clone(), 0)
            .map_err(|e| mission.invalid("sim_world.world", e.to_string()))?;
        let mut last = 0.0;
        for (i, e) in cfg.payload_events.iter().enumerate() {
            let key = format!("sim_world.payload_events[{i}]");
            if !(e.at_s.is_finite() && e.at_s >= last) {
                return Err(mission
                    .invalid(&key, "at_s must be a time in seconds, in order")
                    .into());
            }
            last = e.at_s;
            let (l, m) = match e.kind {
                PayloadEventKind::Pickup => (e.string_length_m, e.payload_mass_kg),
                PayloadEventKind::Dropoff => (0.0, 0.0),
            };
            probe
                .set_payload(l, m, e.latent.clone())
                .map_err(|err| mission.invalid(&key, err.to_string()))?;
        }
        Ok(cfg)
    }
}
