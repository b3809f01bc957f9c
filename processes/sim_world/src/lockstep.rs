//! The lockstep loop: publish tick k, wait for command k, advance one period.

use std::time::{Duration, Instant};

use anyhow::bail;
use nalgebra::Vector3;
use runtime::config::ClockConfig;
use runtime::lockstep::{await_step, Awaited};
use runtime::{LoopStats, Shutdown};
use shared_types::topics::VELOCITY_COMMAND;
use sim::SimWorld;

use crate::config::SimWorldConfig;
use crate::event_schedule::EventSchedule;
use crate::run::{apply_due, command_vector, Ports, Summary};

pub(crate) fn lockstep(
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
        apply_due(
            &mut events,
            k as f64 * clock.period_s,
            k,
            0,
            world,
            &mut ports.task,
        )?;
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
