//! A run of the simulator as a process: its ports, then the loop its clock and mode call
//! for (lockstep, real time, or link mode), and what it says at the end.

use std::process::ExitCode;

use anyhow::{bail, Context};
use nalgebra::Vector3;
use runtime::config::ClockMode;
use runtime::{HealthReporter, LoopStats, Publisher, Subscriber};
use shared_types::topics::{
    DRONE_TELEMETRY, PAYLOAD_OBSERVATION, SIM_GROUND_TRUTH, TASK_EVENT, VELOCITY_COMMAND,
};
use shared_types::{
    DroneTelemetry, PayloadObservation, ProcessState, SimGroundTruth, TaskEvent, VelocityCommand,
};
use sim::SimWorld;

use crate::camera_out::{CameraMode, CameraOut};
use crate::config::SimWorldConfig;
use crate::event_schedule::EventSchedule;
use crate::world_node::WorldNode;

/// The simulator's ports.
pub(crate) struct Ports {
    pub(crate) task: Publisher<TaskEvent>,
    pub(crate) observation: Publisher<PayloadObservation>,
    pub(crate) telemetry: Publisher<DroneTelemetry>,
    pub(crate) truth: Publisher<SimGroundTruth>,
    pub(crate) command: Subscriber<VelocityCommand>,
    pub(crate) health: HealthReporter,
}

/// A command as the world flies it.
pub(crate) fn command_vector(c: &VelocityCommand) -> Vector3<f64> {
    let v = Vector3::new(f64::from(c.vx), f64::from(c.vy), f64::from(c.vz));
    // A non-finite command (a faulty planner) is treated as hover, never integrated.
    if v.iter().all(|x| x.is_finite()) {
        v
    } else {
        Vector3::zeros()
    }
}

/// Counters printed at the end of a run.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Ticks flown.
    pub ticks: u64,
    /// Commands that did not come in time (hover instead).
    pub missed: u64,
    /// Commands refused (real time: past their deadline or out of order).
    pub stale: u64,
}

/// Runs the simulator until the configured duration has been flown or shutdown.
pub fn run(cfg: &SimWorldConfig, ctx: &runtime::ProcessContext) -> anyhow::Result<ExitCode> {
    match (ctx.clock.mode, &cfg.link) {
        (ClockMode::Lockstep, _) if cfg.camera == CameraMode::Pixels => {
            bail!("sim_world.camera = \"pixels\" runs in real time only ([clock] mode = \"realtime\")")
        }
        (_, Some(_)) if !cfg.payload_events.is_empty() => {
            bail!("sim_world.payload_events: not in link mode (the emulated Tello owns its world)")
        }
        (ClockMode::Lockstep, Some(_)) => {
            bail!("sim_world.link: the link mode runs in real time only ([clock] mode = \"realtime\")")
        }
        _ => {}
    }
    let mut world = SimWorld::new(cfg.world.clone(), ctx.seed).context("building the world")?;
    let summary = match ctx.clock.mode {
        ClockMode::Lockstep => {
            world.advance(Vector3::zeros(), cfg.settle_s, |_| {});
            let mut node = WorldNode::new(cfg, world, ctx.clock.period_s);
            runtime::drive(&mut node, ctx)?;
            node.summary().clone()
        }
        ClockMode::Realtime => on_the_wall_clock(cfg, ctx, world)?,
    };
    println!(
        "sim_world: {} ticks, {} missed command deadlines, {} stale commands",
        summary.ticks, summary.missed, summary.stale
    );
    Ok(ExitCode::SUCCESS)
}

/// Real time, with the simulated camera and drone or with the emulated Tello (link mode).
fn on_the_wall_clock(
    cfg: &SimWorldConfig,
    ctx: &runtime::ProcessContext,
    mut world: SimWorld,
) -> anyhow::Result<Summary> {
    let (clock, seed, bus, shutdown) = (&ctx.clock, ctx.seed, &ctx.bus, &ctx.shutdown);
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
    let summary = match &cfg.link {
        None => crate::realtime::realtime(
            cfg,
            clock,
            &mut world,
            &mut ports,
            &mut camera,
            &mut stats,
            shutdown,
        )?,
        Some(link_cfg) => crate::link_mode::link(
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
    // The logger reads the last ticks while the publishers still exist.
    runtime::linger();
    Ok(summary)
}

/// Applies every payload event due at flight time `t_s` (tick `step`, stamped `stamp_ns`)
/// to the world and announces it.
pub(crate) fn apply_due(
    events: &mut EventSchedule<'_>,
    t_s: f64,
    step: u64,
    stamp_ns: u64,
    world: &mut SimWorld,
    task: &mut Publisher<TaskEvent>,
) -> anyhow::Result<()> {
    while let Some(c) = events.next_due(t_s, step, stamp_ns) {
        world
            .set_payload(c.string_length_m, c.payload_mass_kg, c.latent)
            .context("sim_world.payload_events")?;
        task.send(c.event)?;
    }
    Ok(())
}
