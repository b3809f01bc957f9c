//! [`EstimatorNode`]: the estimator on the driver's ticks. Lockstep: observation k starts
//! tick k, after the events up to k and command k − 1; a fixed number of inference steps.
//! Real time: each command starts a tick (it names the observation it was planned from);
//! as many steps as fit the budget.

use std::time::Duration;

use runtime::config::ClockMode;
use runtime::{InputPort, Lockstep, Node, OutputPort, Ports, Realtime, Tick, TickError};
use shared_types::topics::{LATENT_ESTIMATE, PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{LatentEstimate, PayloadObservation, TaskEvent, VelocityCommand};

use crate::estimator::Estimator;

/// One tick's inputs, each oldest first.
#[derive(Debug, Clone, Default)]
pub struct EstimatorInputs {
    /// Task changes (lockstep: up to tick k; the simulator announces one before its
    /// observation).
    pub events: Vec<TaskEvent>,
    /// Observations (lockstep: observation k).
    pub observations: Vec<PayloadObservation>,
    /// Commands (lockstep: up to command k − 1, which the simulator waited for).
    pub commands: Vec<VelocityCommand>,
}

/// One tick's output.
#[derive(Debug, Clone, Default)]
pub struct EstimatorOutputs {
    /// Estimate k.
    pub estimate: Option<LatentEstimate>,
}

/// The estimator as a node.
pub struct EstimatorNode {
    est: Estimator,
}

impl EstimatorNode {
    /// The node over `est`.
    pub fn new(est: Estimator) -> Self {
        Self { est }
    }
}

impl Node for EstimatorNode {
    type Inputs = EstimatorInputs;
    type Outputs = EstimatorOutputs;
    const NAME: &'static str = "latent_estimator";

    fn ports(&self) -> Ports<EstimatorInputs, EstimatorOutputs> {
        Ports {
            // Events first: a tick applies them before the observations and commands.
            inputs: vec![
                InputPort::queue(TASK_EVENT, |i: &mut EstimatorInputs| &mut i.events),
                InputPort::queue(PAYLOAD_OBSERVATION, |i: &mut EstimatorInputs| {
                    &mut i.observations
                })
                .lockstep(Lockstep::Trigger)
                .buffer(64),
                InputPort::queue(VELOCITY_COMMAND, |i: &mut EstimatorInputs| &mut i.commands)
                    .lockstep(Lockstep::UpTo { lag: 1 }),
            ],
            // Subscribed before it publishes: a planner that sees the estimate's publisher
            // knows the estimator already listens to tick 0.
            outputs: vec![OutputPort::new(
                LATENT_ESTIMATE,
                |o: &mut EstimatorOutputs| &mut o.estimate,
            )],
            realtime: Realtime::OnInput(VELOCITY_COMMAND.info.name),
        }
    }

    fn tick(
        &mut self,
        tick: &Tick,
        inputs: &EstimatorInputs,
        out: &mut EstimatorOutputs,
    ) -> Result<(), TickError> {
        let est = &mut self.est;
        for e in &inputs.events {
            est.on_event(e);
        }
        match tick.clock {
            ClockMode::Lockstep => {
                for c in &inputs.commands {
                    est.on_command(c);
                }
                let Some(obs) = inputs.observations.last() else {
                    return Ok(());
                };
                let now = est.on_observation(obs);
                est.close_tick(tick.k, now);
                let steps = est.config().steps_per_tick;
                out.estimate =
                    Some(est.estimate(tick.k, obs.header.stamp_ns, steps, Duration::MAX));
            }
            ClockMode::Realtime => {
                // Observations first: a command may name the newest.
                for o in &inputs.observations {
                    est.on_observation(o);
                }
                for c in &inputs.commands {
                    est.on_command(c);
                }
                let Some(c) = inputs.commands.last() else {
                    return Ok(());
                };
                let budget = Duration::from_millis(est.config().budget_ms);
                out.estimate =
                    Some(est.estimate(c.header.step, c.header.stamp_ns, u64::MAX, budget));
            }
        }
        Ok(())
    }
}
