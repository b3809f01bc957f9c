//! [`ExplorerNode`]: each tick, the newest observation through the random explorer (the one
//! `sim_world collect` flies) and the [`Guard`], to a command; a `TaskEvent` starts each
//! episode.

use runtime::config::ClockMode;
use runtime::{
    InputPort, Lockstep, Node, NodeStatus, OutputPort, Ports, Realtime, Tick, TickError,
};
use shared_types::topics::{DRONE_TELEMETRY, PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{
    CommandSource, DroneTelemetry, FlightState, PayloadObservation, TaskEvent, TaskEventKind,
    Text32, VelocityCommand, NO_FRAME,
};
use sim::{NoiseStreams, RandomExplorer};

use crate::config::ExplorerConfig;
use crate::guard::{Decision, Guard};

/// One tick's inputs.
#[derive(Debug, Clone, Default)]
pub struct ExplorerInputs {
    /// The newest observation (lockstep: observation k).
    pub observation: Option<PayloadObservation>,
    /// The newest drone telemetry (lockstep: telemetry k): whether it flies, how high.
    pub telemetry: Option<DroneTelemetry>,
}

/// One tick's outputs.
#[derive(Debug, Clone, Default)]
pub struct ExplorerOutputs {
    /// Command k (none while the drone is not flying, or once the explorer went silent).
    pub command: Option<VelocityCommand>,
    /// The start of an episode.
    pub event: Option<TaskEvent>,
}

/// Telemetry older than this says nothing about the drone's height now.
const TELEMETRY_MAX_AGE_NS: u64 = 1_000_000_000;

/// The explorer, its bounds, and the episode it is in.
pub struct ExplorerNode {
    explorer: RandomExplorer,
    guard: Guard,
    episode_ticks: u64,
    /// The current episode: (epoch, first tick); `None` while the drone is not flying.
    episode: Option<(u32, u64)>,
    epochs: u32,
    /// Real time: the newest observation and telemetry received.
    newest: Option<PayloadObservation>,
    telemetry: Option<DroneTelemetry>,
    /// Observations too old to explore from when a tick came.
    unusable: u64,
}

impl ExplorerNode {
    /// The node of `cfg` on `clock`, its random commands seeded from `seed`.
    pub fn new(cfg: &ExplorerConfig, seed: u64, clock: &runtime::config::ClockConfig) -> Self {
        let period_s = clock.period_ns() as f64 * 1e-9;
        Self {
            explorer: RandomExplorer::new(cfg.params(), &NoiseStreams::new(seed)),
            guard: Guard::new(cfg, clock.mode == ClockMode::Realtime),
            episode_ticks: ((cfg.episode_s / period_s).round() as u64).max(1),
            episode: None,
            epochs: 0,
            newest: None,
            telemetry: None,
            unusable: 0,
        }
    }

    /// Episode bookkeeping at tick `k`: a new one when the drone starts flying or the
    /// current one is over.
    fn episode_at(&mut self, k: u64, now_ns: u64, out: &mut ExplorerOutputs) {
        if self
            .episode
            .is_some_and(|(_, start)| k.saturating_sub(start) < self.episode_ticks)
        {
            return;
        }
        let epoch = self.epochs;
        self.epochs += 1;
        self.episode = Some((epoch, k));
        let mut e = TaskEvent {
            kind: TaskEventKind::PathStart.to_wire(),
            task_epoch: epoch,
            label: Text32::new("explore episode"),
            ..Default::default()
        };
        e.header.step = k;
        e.header.stamp_ns = now_ns;
        out.event = Some(e);
        tracing::info!(episode = epoch, "exploring");
    }
}

impl Node for ExplorerNode {
    type Inputs = ExplorerInputs;
    type Outputs = ExplorerOutputs;
    const NAME: &'static str = "explorer";

    fn ports(&self) -> Ports<ExplorerInputs, ExplorerOutputs> {
        Ports {
            inputs: vec![
                InputPort::latest(PAYLOAD_OBSERVATION, |i: &mut ExplorerInputs| {
                    &mut i.observation
                })
                .lockstep(Lockstep::Trigger),
                InputPort::latest(DRONE_TELEMETRY, |i: &mut ExplorerInputs| &mut i.telemetry)
                    .lockstep(Lockstep::Await),
            ],
            // The command first: sim_world starts tick 0 once it sees its publisher.
            outputs: vec![
                OutputPort::new(VELOCITY_COMMAND, |o: &mut ExplorerOutputs| &mut o.command),
                OutputPort::new(TASK_EVENT, |o: &mut ExplorerOutputs| &mut o.event),
            ],
            realtime: Realtime::Period,
        }
    }

    fn tick(
        &mut self,
        tick: &Tick,
        inputs: &ExplorerInputs,
        out: &mut ExplorerOutputs,
    ) -> Result<(), TickError> {
        let (k, now_ns, period_ns) = (tick.k, tick.now_ns, tick.period_ns);
        if inputs.observation.is_some() {
            self.newest = inputs.observation;
        }
        if inputs.telemetry.is_some() {
            self.telemetry = inputs.telemetry;
        }
        // Fresh: the tick's own (lockstep), or at most a period old (real time).
        let fresh = match tick.clock {
            ClockMode::Lockstep => inputs.observation,
            ClockMode::Realtime => self.newest.filter(|o| o.is_fresh_at(now_ns, period_ns)),
        };
        if self.newest.is_some() && fresh.is_none() {
            self.unusable += 1;
        }
        let telemetry = self.telemetry.filter(|t| {
            tick.clock == ClockMode::Lockstep
                || now_ns.saturating_sub(t.header.stamp_ns) <= TELEMETRY_MAX_AGE_NS
        });
        // Only a flying drone explores: ticks on the ground would teach the model nothing.
        if telemetry.and_then(|t| t.flight()) != Some(FlightState::Flying) {
            self.episode = None;
            return Ok(());
        }
        self.episode_at(k, now_ns, out);
        let seen = fresh
            .filter(PayloadObservation::is_tracked)
            .map(|o| (f64::from(o.u_px), f64::from(o.v_px), f64::from(o.area_px)));
        let c = match self.guard.decide(now_ns, seen) {
            Decision::Silent => return Ok(()),
            Decision::Explore => match fresh {
                Some(o) => self.explorer.next(&o),
                None => [0.0; 3],
            },
            Decision::Recover(c) => c,
            Decision::Hover => [0.0; 3],
        };
        let c = self
            .guard
            .bound_height(c, telemetry.map(|t| f64::from(t.height_m)));
        let (obs_step, obs_frame_seq) =
            fresh.map_or((k, NO_FRAME), |o| (o.header.step, o.frame_seq));
        let mut command = VelocityCommand {
            vx: c[0] as f32,
            vy: c[1] as f32,
            vz: c[2] as f32,
            obs_step,
            obs_frame_seq,
            // Real time: until the next tick's command is due, plus a fifth of a period for
            // delivery (a stopped explorer makes the drone hover within 1.2 periods).
            deadline_ns: now_ns + period_ns + period_ns / 5,
            source: CommandSource::Explorer.to_wire(),
            ..Default::default()
        };
        command.header.step = k;
        command.header.stamp_ns = now_ns;
        out.command = Some(command);
        Ok(())
    }

    fn status(&self) -> NodeStatus {
        NodeStatus {
            unusable: self.unusable,
            degraded: self.guard.given_up(),
        }
    }
}
