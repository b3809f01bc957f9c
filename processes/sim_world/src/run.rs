//! The two loops of the simulator: lockstep (publish tick k, wait for command k, advance one
//! period) and real time (camera at its frame rate, telemetry at 10 Hz, on the wall clock).

use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use crate::camera_out::{CameraMode, CameraOut};
use anyhow::{bail, Context};
use nalgebra::Vector3;
use runtime::config::{ClockConfig, ClockMode, MissionFile};
use runtime::lockstep::{await_step, Awaited};
use runtime::{
    CommandWatchdog, EventLoop, Flow, HealthReporter, Input, LoopStats, Publisher, Shutdown,
    Subscriber, Wake,
};
use serde::Deserialize;
use shared_types::topics::{
    DRONE_TELEMETRY, PAYLOAD_OBSERVATION, SIM_GROUND_TRUTH, TASK_EVENT, VELOCITY_COMMAND,
};
use shared_types::{
    DroneTelemetry, PayloadObservation, ProcessState, SimGroundTruth, TaskEvent, TaskEventKind,
    VelocityCommand,
};
use sim::{EmulatorConfig, ExplorerStyle, Faults, Rig, SimWorld, SimWorldParams, TelloEmulator};

/// The `[sim_world]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimWorldConfig {
    /// Seconds to fly.
    pub duration_s: f64,
    /// Lockstep: how long to wait at start for the planner's command publisher.
    #[serde(default = "default_wait_for_planner_s")]
    pub wait_for_planner_s: f64,
    /// Seconds of hover before tick 0, so the camera track is stable when control starts.
    #[serde(default = "default_settle_s")]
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
}

/// `[[sim_world.link.faults]]`: the link's faults from `from_s` to `to_s` seconds after
/// take-off (world time of link mode).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFaultWindow {
    /// Start, seconds after take-off (default: take-off).
    #[serde(default)]
    pub from_s: f64,
    /// End, seconds after take-off (default: never).
    #[serde(default = "forever")]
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

fn forever() -> f64 {
    f64::INFINITY
}

impl LinkModeConfig {
    /// The faults in force `t_s` seconds after take-off.
    fn faults_at(&self, t_s: f64) -> Faults {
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

fn default_wait_for_planner_s() -> f64 {
    10.0
}

fn default_settle_s() -> f64 {
    1.0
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

struct Ports {
    task: Publisher<TaskEvent>,
    observation: Publisher<PayloadObservation>,
    telemetry: Publisher<DroneTelemetry>,
    truth: Publisher<SimGroundTruth>,
    command: Subscriber<VelocityCommand>,
    health: HealthReporter,
}

fn command_vector(c: &VelocityCommand) -> Vector3<f64> {
    let v = Vector3::new(f64::from(c.vx), f64::from(c.vy), f64::from(c.vz));
    // A non-finite command (a faulty planner) is treated as hover, never integrated.
    if v.iter().all(|x| x.is_finite()) {
        v
    } else {
        Vector3::zeros()
    }
}

/// Counters printed at the end of a run.
#[derive(Debug, Default)]
struct Summary {
    ticks: u64,
    missed: u64,
    stale: u64,
}

/// Runs the simulator until the configured duration has been flown or shutdown.
pub fn run(cfg: &SimWorldConfig, ctx: &runtime::ProcessContext) -> anyhow::Result<ExitCode> {
    let (clock, seed, bus, shutdown) = (&ctx.clock, ctx.seed, &ctx.bus, &ctx.shutdown);
    let mut world = SimWorld::new(cfg.world.clone(), seed).context("building the world")?;
    let mut ports = Ports {
        task: bus.publisher(TASK_EVENT)?,
        observation: bus.publisher(PAYLOAD_OBSERVATION)?,
        telemetry: bus.publisher(DRONE_TELEMETRY)?,
        truth: bus.publisher(SIM_GROUND_TRUTH)?,
        command: bus.subscriber(VELOCITY_COMMAND, 16)?,
        health: HealthReporter::new(bus, "sim_world")?,
    };
    let mut stats = LoopStats::default();
    ports.health.report(&mut stats, ProcessState::Starting, 0)?;
    world.advance(Vector3::zeros(), cfg.settle_s, |_| {});
    let mut camera = CameraOut::new(cfg.camera, &cfg.world, seed, bus)?;
    let summary = match (clock.mode, &cfg.link) {
        (ClockMode::Lockstep, _) if cfg.camera == CameraMode::Pixels => {
            bail!("sim_world.camera = \"pixels\" runs in real time only ([clock] mode = \"realtime\")")
        }
        (_, Some(_)) if !cfg.payload_events.is_empty() => {
            bail!("sim_world.payload_events: not in link mode (the emulated Tello owns its world)")
        }
        (ClockMode::Lockstep, Some(_)) => {
            bail!("sim_world.link: the link mode runs in real time only ([clock] mode = \"realtime\")")
        }
        (ClockMode::Lockstep, None) => {
            lockstep(cfg, clock, &mut world, &mut ports, &mut stats, shutdown)?
        }
        (ClockMode::Realtime, None) => realtime(
            cfg,
            clock,
            &mut world,
            &mut ports,
            &mut camera,
            &mut stats,
            shutdown,
        )?,
        (ClockMode::Realtime, Some(link_cfg)) => link(
            cfg,
            link_cfg,
            clock,
            seed,
            &mut ports,
            &mut camera,
            &mut stats,
            shutdown,
        )?,
    };
    ports
        .health
        .report(&mut stats, ProcessState::Stopping, summary.ticks)?;
    println!(
        "sim_world: {} ticks, {} missed command deadlines, {} stale commands",
        summary.ticks, summary.missed, summary.stale
    );
    // The logger reads the last ticks while the publishers still exist.
    runtime::linger();
    Ok(ExitCode::SUCCESS)
}

fn lockstep(
    cfg: &SimWorldConfig,
    clock: &ClockConfig,
    world: &mut SimWorld,
    ports: &mut Ports,
    stats: &mut LoopStats,
    shutdown: &Shutdown,
) -> anyhow::Result<Summary> {
    // The planner opens its observation subscriber before its command publisher, so once
    // its publisher is seen, tick 0 reaches it.
    let wait = Duration::from_secs_f64(cfg.wait_for_planner_s);
    if !ports.command.wait_for_publishers(1, wait, shutdown) {
        if shutdown.requested() {
            return Ok(Summary::default());
        }
        bail!(
            "lockstep: no planner published on {} within {} s",
            VELOCITY_COMMAND.info.name,
            cfg.wait_for_planner_s
        );
    }
    let ticks = (cfg.duration_s / clock.period_s).round() as u64;
    let timeout = Duration::from_secs_f64(clock.lockstep_timeout_s);
    let mut summary = Summary::default();
    let mut events = EventSchedule::new(&cfg.payload_events);
    for k in 0..ticks {
        let started = Instant::now();
        // Before observation k: the estimator reads the event first and starts a new task.
        events.apply_due(k as f64 * clock.period_s, k, 0, world, &mut ports.task)?;
        let out = world.tick_output(k);
        ports.observation.send(out.observation)?;
        ports.telemetry.send(out.telemetry)?;
        ports.truth.send(out.truth)?;
        let command = match await_step(&ports.command, k, timeout, shutdown, &mut summary.stale)? {
            Awaited::Arrived(c) if c.header.step == k => command_vector(&c),
            // A command for a later tick than the one simulated: the planner is confused.
            Awaited::Arrived(_) => {
                summary.stale += 1;
                Vector3::zeros()
            }
            Awaited::TimedOut => {
                // A missed deadline: hover for this period, as the Tello link would.
                summary.missed += 1;
                stats.missed_deadlines += 1;
                Vector3::zeros()
            }
            Awaited::Shutdown => break,
        };
        world.advance_tick(command, clock.period_s, |_| {});
        summary.ticks += 1;
        stats.record(started.elapsed());
        stats.dropped_messages = ports.command.stats().lost;
        let state = stats.state();
        ports.health.maybe_report(stats, state, k)?;
    }
    Ok(summary)
}

fn realtime(
    cfg: &SimWorldConfig,
    clock: &ClockConfig,
    world: &mut SimWorld,
    ports: &mut Ports,
    camera: &mut CameraOut,
    stats: &mut LoopStats,
    shutdown: &Shutdown,
) -> anyhow::Result<Summary> {
    let frame_period = Duration::from_secs_f64(1.0 / world.params().camera.fps);
    let mut rt = Realtime::new(cfg, clock, world);
    let mut failure: Option<anyhow::Error> = None;
    let Ports {
        task,
        observation,
        telemetry,
        truth,
        command,
        health,
    } = ports;
    let mut out = Outputs {
        task,
        observation,
        telemetry,
        truth,
        health,
    };
    EventLoop::new()
        .input(Input::of(&*command).deadline(None))
        .interval(frame_period)
        .run(shutdown, stats, |wake, stats| {
            rt.wake(wake, world, command, &mut out, camera, stats)
                .unwrap_or_else(|e| {
                    failure = Some(e);
                    Flow::Stop
                })
        })?;
    match failure {
        Some(e) => Err(e),
        None => Ok(rt.summary),
    }
}

/// The world's outputs, borrowed apart from the command subscriber (the event loop holds
/// its listener).
struct Outputs<'p> {
    task: &'p mut Publisher<TaskEvent>,
    observation: &'p mut Publisher<PayloadObservation>,
    telemetry: &'p mut Publisher<DroneTelemetry>,
    truth: &'p mut Publisher<SimGroundTruth>,
    health: &'p mut HealthReporter,
}

/// The real-time world: sim time follows the wall clock from the start; the camera and the
/// drone run whether or not a planner is there yet (the drone hovers until the first
/// command); only a command stream that stops counts as missed.
struct Realtime<'a> {
    cfg: &'a SimWorldConfig,
    /// The monotonic time at the start.
    start_ns: u64,
    /// Sim time at the start: stamps are the wall clock, sim time follows it.
    sim_origin_ns: u64,
    end_ns: u64,
    period_ns: u64,
    watchdog: CommandWatchdog,
    was_hovering: bool,
    events: EventSchedule<'a>,
    summary: Summary,
    next_telemetry_ns: u64,
    next_truth_ns: u64,
}

impl<'a> Realtime<'a> {
    fn new(cfg: &'a SimWorldConfig, clock: &ClockConfig, world: &SimWorld) -> Self {
        let sim_origin_ns = world.time_ns();
        let period_ns = clock.period_ns();
        Self {
            cfg,
            start_ns: runtime::monotonic_ns(),
            sim_origin_ns,
            end_ns: sim_origin_ns + (cfg.duration_s * 1e9) as u64,
            period_ns,
            watchdog: CommandWatchdog::new(period_ns),
            was_hovering: true,
            events: EventSchedule::new(&cfg.payload_events),
            summary: Summary::default(),
            next_telemetry_ns: sim_origin_ns,
            next_truth_ns: sim_origin_ns,
        }
    }

    fn wall_to_sim(&self, wall_ns: u64) -> u64 {
        self.sim_origin_ns + wall_ns.saturating_sub(self.start_ns)
    }

    /// Stamps on the monotonic clock, ticks on its grid (runtime::TickClock), as the
    /// planner numbers them.
    fn stamp(&self, t_ns: u64) -> u64 {
        self.start_ns + t_ns.saturating_sub(self.sim_origin_ns)
    }

    fn step(&self, t_ns: u64) -> u64 {
        self.stamp(t_ns) / self.period_ns
    }

    /// One wake: the world up to the wall clock, the commands that arrived, then what is
    /// due (events, telemetry, truth) and health.
    fn wake(
        &mut self,
        wake: Wake,
        world: &mut SimWorld,
        command: &Subscriber<VelocityCommand>,
        ports: &mut Outputs<'_>,
        camera: &mut CameraOut,
        stats: &mut LoopStats,
    ) -> anyhow::Result<Flow> {
        let now = runtime::monotonic_ns();
        self.catch_up(now, world, ports, camera)?;
        // (Counts the expiry if the command ran out on the way.)
        let _ = self.watchdog.current(now);
        // Then take what arrived: it flies from now on.
        if matches!(wake, Wake::Data(_)) {
            let watchdog = &mut self.watchdog;
            command.drain(|c| {
                let _ = watchdog.offer(&c, now);
            })?;
        }
        let hovering = self.watchdog.current(now).is_none();
        let t = world.time_ns();
        self.publish_due(t, hovering, world, ports)?;
        stats.dropped_messages = command.stats().lost;
        self.summary.missed = self.watchdog.expiries;
        self.summary.stale = self.watchdog.rejected();
        stats.missed_deadlines = self.watchdog.expiries;
        let state = stats.state();
        ports.health.maybe_report(stats, state, self.step(t))?;
        Ok(if t >= self.end_ns {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }

    /// Brings the world up to the wall clock with the command that was in force: until its
    /// deadline, then hover (as the Tello link makes it), so the failsafe acts at the
    /// deadline itself, not at the next wake. Every camera frame on the way is sent.
    fn catch_up(
        &mut self,
        now: u64,
        world: &mut SimWorld,
        ports: &mut Outputs<'_>,
        camera: &mut CameraOut,
    ) -> anyhow::Result<()> {
        let now_sim = self.wall_to_sim(now).min(self.end_ns);
        let until_sim = self
            .wall_to_sim(self.watchdog.valid_until_ns())
            .min(now_sim);
        let v = self.watchdog.velocity();
        let flying = Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
        let mut send_error = None;
        let observation = &mut *ports.observation;
        let frozen_frames = &self.cfg.frozen_frames;
        let (start_ns, sim_origin_ns, period_ns) =
            (self.start_ns, self.sim_origin_ns, self.period_ns);
        let stamp = |t_ns: u64| start_ns + t_ns.saturating_sub(sim_origin_ns);
        let mut on_frame = |frame: &PayloadObservation, payload: Option<&Vector3<f64>>| {
            let mut f = *frame;
            camera.set_frozen(frozen_at(frozen_frames, f.frame_stamp_ns));
            f.header.step = stamp(f.frame_stamp_ns) / period_ns;
            f.header.stamp_ns = stamp(f.frame_stamp_ns);
            f.frame_stamp_ns = f.header.stamp_ns;
            if let Err(e) = camera.frame(observation, &f, payload) {
                send_error = Some(e);
            }
        };
        let t0 = world.time_ns();
        if until_sim > t0 {
            world.advance_with(flying, (until_sim - t0) as f64 * 1e-9, &mut on_frame);
        }
        let t1 = world.time_ns();
        if now_sim > t1 && !self.was_hovering {
            // The failsafe's moment, recorded when it happens, not at the next tick.
            let mut m = world.ground_truth(stamp(t1) / period_ns);
            m.header.stamp_ns = stamp(t1);
            m.hovering = 1;
            m.command = [0.0; 3];
            ports.truth.send(m)?;
        }
        if now_sim > t1 {
            world.advance_with(
                Vector3::zeros(),
                (now_sim - t1) as f64 * 1e-9,
                &mut on_frame,
            );
        }
        match send_error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// At world time `t`: the payload events due, telemetry at 10 Hz, the truth every tick
    /// (and at once when commands come back).
    fn publish_due(
        &mut self,
        t: u64,
        hovering: bool,
        world: &mut SimWorld,
        ports: &mut Outputs<'_>,
    ) -> anyhow::Result<()> {
        let flown_s = t.saturating_sub(self.sim_origin_ns) as f64 * 1e-9;
        let (step, stamp) = (self.step(t), self.stamp(t));
        self.events
            .apply_due(flown_s, step, stamp, world, ports.task)?;
        if t >= self.next_telemetry_ns {
            let mut m = world.telemetry(step);
            m.header.stamp_ns = stamp;
            ports.telemetry.send(m)?;
            self.next_telemetry_ns += 100_000_000;
        }
        if t >= self.next_truth_ns {
            let mut m = world.ground_truth(step);
            m.header.stamp_ns = stamp;
            m.hovering = u8::from(hovering);
            ports.truth.send(m)?;
            self.next_truth_ns += self.period_ns;
            self.summary.ticks += 1;
        } else if self.was_hovering && !hovering {
            // Commands are back: recorded at once as well.
            let mut m = world.ground_truth(step);
            m.header.stamp_ns = stamp;
            ports.truth.send(m)?;
        }
        self.was_hovering = hovering;
        Ok(())
    }
}

/// "link" mode: the drone is the Tello emulator, flown over UDP by `tello_link`; the camera
/// observes the emulator's world. The flight time counts from take-off.
#[allow(clippy::too_many_arguments)]
fn link(
    cfg: &SimWorldConfig,
    link_cfg: &LinkModeConfig,
    clock: &ClockConfig,
    seed: u64,
    ports: &mut Ports,
    camera: &mut CameraOut,
    stats: &mut LoopStats,
    shutdown: &Shutdown,
) -> anyhow::Result<Summary> {
    let mut ecfg = EmulatorConfig::new(link_cfg.listen);
    ecfg.state_to = link_cfg.state_to;
    ecfg.world = cfg.world.clone();
    ecfg.seed = seed;
    ecfg.faults = link_cfg.faults_at(0.0);
    let mut emulator =
        TelloEmulator::bind(ecfg).context("sim_world.link: starting the emulated Tello")?;
    println!("tello emulator listening on {}", emulator.local_addr()?);
    let period_ns = (clock.period_s * 1e9) as u64;
    let end_ns = (cfg.duration_s * 1e9) as u64;
    let mut summary = Summary::default();
    // Monotonic time minus world time, fixed for the flight (the world starts at take-off;
    // the run ends when the drone lands).
    let mut offset_ns: Option<u64> = None;
    let mut next_truth_ns = 0;
    let mut frames = Vec::new();
    let mut was_hovering = true;
    while !shutdown.requested() {
        let started = Instant::now();
        frames.clear();
        let faults = link_cfg.faults_at(emulator.world().time_ns() as f64 * 1e-9);
        if faults != emulator.faults() {
            println!("sim_world link: faults now {faults:?}");
            emulator.set_faults(faults)?;
        }
        emulator.poll(|f, p| frames.push((*f, p.copied())));
        let world = emulator.world();
        let t = world.time_ns();
        if !emulator.flying() {
            if offset_ns.is_some() {
                println!("sim_world link: the drone landed");
                // Keep answering a moment: the link may retry `land` if its reply was lost.
                let until = Instant::now() + Duration::from_millis(600);
                while Instant::now() < until && !shutdown.requested() {
                    emulator.poll(|_, _| {});
                }
                break;
            }
            continue;
        }
        let offset = *offset_ns.get_or_insert_with(|| runtime::monotonic_ns().saturating_sub(t));
        for (f, payload) in &frames {
            let mut o = *f;
            o.header.stamp_ns = f.frame_stamp_ns + offset;
            o.header.step = o.header.stamp_ns / period_ns;
            o.frame_stamp_ns = o.header.stamp_ns;
            camera.set_frozen(frozen_at(&cfg.frozen_frames, f.frame_stamp_ns));
            camera.frame(&mut ports.observation, &o, payload.as_ref())?;
        }
        // The drone flies its sticks: centred is hovering (the link's failsafe, or a zero
        // command), recorded at the change as well as every period.
        let rc = emulator.rc();
        let hovering = rc[..3] == [0; 3];
        if t >= next_truth_ns || hovering != was_hovering {
            let mut m = world.ground_truth((t + offset) / period_ns);
            m.header.stamp_ns = t + offset;
            m.hovering = u8::from(hovering);
            ports.truth.send(m)?;
            if t >= next_truth_ns {
                next_truth_ns += period_ns;
                summary.ticks += 1;
            }
        }
        was_hovering = hovering;
        stats.record(started.elapsed());
        ports
            .health
            .maybe_report(stats, ProcessState::Running, (t + offset) / period_ns)?;
        if t >= end_ns {
            break;
        }
    }
    let e = emulator.stats();
    println!(
        "sim_world link: {} datagrams received, {} sent, {} dropped, {} duplicated, {} reordered, {} malformed, {} silenced, {} auto-landings, {} take-offs",
        e.received, e.sent, e.dropped, e.duplicated, e.reordered, e.malformed, e.silenced, e.auto_landings, e.takeoffs
    );
    Ok(summary)
}

/// Whether world time `t_ns` is in one of the `frozen_frames` intervals.
fn frozen_at(intervals: &[[f64; 2]], t_ns: u64) -> bool {
    let t_s = t_ns as f64 * 1e-9;
    intervals.iter().any(|w| (w[0]..w[1]).contains(&t_s))
}

/// The payload events still to come.
struct EventSchedule<'a> {
    events: &'a [PayloadEvent],
    next: usize,
    epoch: u32,
}

impl<'a> EventSchedule<'a> {
    fn new(events: &'a [PayloadEvent]) -> Self {
        Self {
            events,
            next: 0,
            epoch: 0,
        }
    }

    /// Applies every event due at flight time `t_s` (tick `step`, stamped `stamp_ns`) to the
    /// world and announces it as a `TaskEvent`.
    fn apply_due(
        &mut self,
        t_s: f64,
        step: u64,
        stamp_ns: u64,
        world: &mut SimWorld,
        task: &mut Publisher<TaskEvent>,
    ) -> anyhow::Result<()> {
        while let Some(e) = self.events.get(self.next).filter(|e| e.at_s <= t_s + 1e-9) {
            self.next += 1;
            self.epoch += 1;
            let (length, mass, kind) = match e.kind {
                PayloadEventKind::Pickup => {
                    (e.string_length_m, e.payload_mass_kg, TaskEventKind::Pickup)
                }
                PayloadEventKind::Dropoff => (0.0, 0.0, TaskEventKind::Dropoff),
            };
            world
                .set_payload(length, mass, e.latent.clone())
                .context("sim_world.payload_events")?;
            let mut m = TaskEvent {
                kind: kind.to_wire(),
                task_epoch: self.epoch,
                label: shared_types::Text32::new(&format!("{length:.2} m")),
                ..Default::default()
            };
            m.header.step = step;
            m.header.stamp_ns = stamp_ns;
            task.send(m)?;
        }
        Ok(())
    }
}
