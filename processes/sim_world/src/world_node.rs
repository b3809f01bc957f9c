//! [`WorldNode`]: the simulator's lockstep flight as a [`runtime::Node`], a *source* that
//! clocks the run: tick k flies command k − 1 for one period (hover if it never came), then
//! announces the payload events due and publishes observation, telemetry and truth k; the
//! tick after the last flies the last command and ends the flight.

use nalgebra::Vector3;
use runtime::{InputPort, Lockstep, Node, OutputPort, Ports, Realtime, Tick, TickError};
use shared_types::topics::{
    DRONE_TELEMETRY, PAYLOAD_OBSERVATION, SIM_GROUND_TRUTH, TASK_EVENT, VELOCITY_COMMAND,
};
use shared_types::{
    DroneTelemetry, PayloadObservation, SimGroundTruth, TaskEvent, VelocityCommand,
};
use sim::SimWorld;

use crate::config::SimWorldConfig;
use crate::event_schedule::EventSchedule;
use crate::run::Summary;

/// One tick's input: the command answering the previous tick's observation.
#[derive(Debug, Default)]
pub struct WorldInputs {
    /// Command k − 1.
    pub command: Option<VelocityCommand>,
}

/// One tick's outputs, in the order they are published.
#[derive(Debug, Default)]
pub struct WorldOutputs {
    /// The payload events of tick k (before its observation: the estimator reads them first
    /// and starts a new task).
    pub task: Vec<TaskEvent>,
    /// What the camera sees at tick k.
    pub observation: Option<PayloadObservation>,
    /// The drone's telemetry at tick k.
    pub telemetry: Option<DroneTelemetry>,
    /// The truth at tick k.
    pub truth: Option<SimGroundTruth>,
}

/// The simulated world flying `ticks` ticks in lockstep.
pub struct WorldNode<'a> {
    world: SimWorld,
    events: EventSchedule<'a>,
    ticks: u64,
    period_s: f64,
    wait_for_planner: std::time::Duration,
    summary: Summary,
    done: bool,
}

impl<'a> WorldNode<'a> {
    /// The flight of `cfg` (its `duration_s` in ticks of `period_s`) in `world` (settled).
    pub fn new(cfg: &'a SimWorldConfig, world: SimWorld, period_s: f64) -> Self {
        Self {
            world,
            events: EventSchedule::new(&cfg.payload_events),
            ticks: (cfg.duration_s / period_s).round() as u64,
            period_s,
            wait_for_planner: std::time::Duration::from_secs_f64(cfg.wait_for_planner_s),
            summary: Summary::default(),
            done: false,
        }
    }

    /// The flight's counters: ticks flown, commands that never came.
    pub fn summary(&self) -> &Summary {
        &self.summary
    }
}

impl Node for WorldNode<'_> {
    type Inputs = WorldInputs;
    type Outputs = WorldOutputs;
    const NAME: &'static str = "sim_world";

    fn ports(&self) -> Ports<WorldInputs, WorldOutputs> {
        Ports {
            // The planner opens its observation subscriber before its command publisher:
            // once the publisher is there, tick 0 reaches it.
            inputs: vec![
                InputPort::latest(VELOCITY_COMMAND, |i: &mut WorldInputs| &mut i.command)
                    .lockstep(Lockstep::Reply)
                    .required_within(self.wait_for_planner),
            ],
            outputs: vec![
                OutputPort::queue(TASK_EVENT, |o: &mut WorldOutputs| &mut o.task),
                OutputPort::new(PAYLOAD_OBSERVATION, |o: &mut WorldOutputs| {
                    &mut o.observation
                }),
                OutputPort::new(DRONE_TELEMETRY, |o: &mut WorldOutputs| &mut o.telemetry),
                OutputPort::new(SIM_GROUND_TRUTH, |o: &mut WorldOutputs| &mut o.truth),
            ],
            realtime: Realtime::Period,
        }
    }

    fn tick(
        &mut self,
        tick: &Tick,
        inputs: &WorldInputs,
        out: &mut WorldOutputs,
    ) -> Result<(), TickError> {
        let k = tick.k;
        if k > 0 {
            let command = match &inputs.command {
                Some(c) => crate::run::command_vector(c),
                None => {
                    // A missed deadline: hover for this period, as the Tello link would.
                    self.summary.missed += 1;
                    Vector3::zeros()
                }
            };
            self.world.advance_tick(command, self.period_s, |_| {});
            self.summary.ticks += 1;
        }
        if k >= self.ticks {
            self.done = true;
            return Ok(());
        }
        while let Some(c) = self.events.next_due(k as f64 * self.period_s, k, 0) {
            self.world
                .set_payload(c.string_length_m, c.payload_mass_kg, c.latent)
                .map_err(|e| format!("sim_world.payload_events: {e}"))?;
            out.task.push(c.event);
        }
        let o = self.world.tick_output(k);
        out.observation = Some(o.observation);
        out.telemetry = Some(o.telemetry);
        out.truth = Some(o.truth);
        Ok(())
    }

    fn finished(&self) -> bool {
        self.done
    }
}
