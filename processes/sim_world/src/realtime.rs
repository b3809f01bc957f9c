//! The real-time loop: camera at its frame rate, telemetry at 10 Hz, the truth every tick,
//! on the wall clock; a command flies until its deadline, then the drone hovers.

use std::time::Duration;

use nalgebra::Vector3;
use runtime::config::ClockConfig;
use runtime::{
    CommandWatchdog, EventLoop, Flow, HealthReporter, Input, LoopStats, Publisher, Shutdown,
    Subscriber, Wake,
};
use shared_types::{
    DroneTelemetry, PayloadObservation, SimGroundTruth, TaskEvent, VelocityCommand,
};
use sim::SimWorld;

use crate::camera_out::{frozen_at, CameraOut};
use crate::config::SimWorldConfig;
use crate::event_schedule::EventSchedule;
use crate::run::{apply_due, Ports, Summary};

pub(crate) fn realtime(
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
        apply_due(&mut self.events, flown_s, step, stamp, world, ports.task)?;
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
