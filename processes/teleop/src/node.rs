//! [`TeleopNode`]: each tick, the keys that came since the last one onto the [`Sticks`],
//! and their command out (source `manual`); `q` or Ctrl-C ends the run.

use crossbeam_channel::Receiver;
use runtime::{InputPort, Lockstep, Node, OutputPort, Ports, Realtime, Shutdown, Tick, TickError};
use shared_types::topics::{PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
use shared_types::{CommandSource, PayloadObservation, VelocityCommand, NO_FRAME};

use crate::config::TeleopConfig;
use crate::gamepad::{GamepadConfig, Pad};
use crate::input::Input;
use crate::sticks::{action, Action, Sticks};

/// One tick's inputs.
#[derive(Debug, Clone, Default)]
pub struct TeleopInputs {
    /// The newest observation: what the command is flown against (and the status line).
    pub observation: Option<PayloadObservation>,
}

/// One tick's outputs.
#[derive(Debug, Clone, Default)]
pub struct TeleopOutputs {
    /// Command k.
    pub command: Option<VelocityCommand>,
}

/// The sticks, the pad, the inputs coming in, and the run's shutdown (which `q` requests).
pub struct TeleopNode {
    sticks: Sticks,
    speed: f32,
    pad: Option<(GamepadConfig, Pad)>,
    keys: Receiver<(Input, u64)>,
    shutdown: Shutdown,
    newest: Option<PayloadObservation>,
}

impl TeleopNode {
    /// The node of `cfg`, its inputs (with their monotonic arrival, ns) from `keys`; `pad`:
    /// the gamepad whose events come there too, if any.
    pub fn new(
        cfg: &TeleopConfig,
        pad: Option<GamepadConfig>,
        keys: Receiver<(Input, u64)>,
        shutdown: Shutdown,
    ) -> Self {
        Self {
            sticks: Sticks::new(cfg.speed, cfg.dead_man_s),
            speed: cfg.speed,
            pad: pad.map(|p| (p, Pad::default())),
            keys,
            shutdown,
            newest: None,
        }
    }

    fn take(&mut self, input: Input, at_ns: u64) {
        match input {
            Input::Key(key) => match action(key) {
                Some(Action::Quit) => {
                    tracing::info!("teleop: quit; the run stops and the drone lands");
                    self.shutdown.request();
                }
                Some(a) => self.sticks.press(a, at_ns),
                None => {}
            },
            Input::Pad(e) => {
                if let Some((_, pad)) = &mut self.pad {
                    pad.apply(e);
                }
            }
            Input::PadLost => {
                if let Some((_, pad)) = &mut self.pad {
                    tracing::warn!("gamepad lost: keys only");
                    pad.lost();
                }
            }
        }
    }

    /// The newest observation received.
    pub fn newest(&self) -> Option<&PayloadObservation> {
        self.newest.as_ref()
    }
}

impl Node for TeleopNode {
    type Inputs = TeleopInputs;
    type Outputs = TeleopOutputs;
    const NAME: &'static str = "teleop";

    fn ports(&self) -> Ports<TeleopInputs, TeleopOutputs> {
        Ports {
            inputs: vec![
                InputPort::latest(PAYLOAD_OBSERVATION, |i: &mut TeleopInputs| {
                    &mut i.observation
                })
                .lockstep(Lockstep::Trigger),
            ],
            outputs: vec![OutputPort::new(
                VELOCITY_COMMAND,
                |o: &mut TeleopOutputs| &mut o.command,
            )],
            realtime: Realtime::Period,
        }
    }

    fn tick(
        &mut self,
        tick: &Tick,
        inputs: &TeleopInputs,
        out: &mut TeleopOutputs,
    ) -> Result<(), TickError> {
        if inputs.observation.is_some() {
            self.newest = inputs.observation;
        }
        while let Ok((input, at_ns)) = self.keys.try_recv() {
            self.take(input, at_ns);
        }
        let (now_ns, period_ns) = (tick.now_ns, tick.period_ns);
        // The pad while its enable button is held, else the keys.
        let c = self
            .pad
            .as_ref()
            .and_then(|(cfg, pad)| pad.command(cfg, self.speed))
            .unwrap_or_else(|| self.sticks.command(now_ns));
        let (obs_step, obs_frame_seq) = self
            .newest
            .filter(|o| o.is_fresh_at(now_ns, period_ns))
            .map_or((tick.k, NO_FRAME), |o| (o.header.step, o.frame_seq));
        let mut command = VelocityCommand {
            vx: c[0],
            vy: c[1],
            vz: c[2],
            obs_step,
            obs_frame_seq,
            // Until the next tick's command is due, and a fifth of a period for delivery.
            deadline_ns: now_ns + period_ns + period_ns / 5,
            source: CommandSource::Manual.to_wire(),
            ..Default::default()
        };
        command.header.step = tick.k;
        command.header.stamp_ns = now_ns;
        out.command = Some(command);
        Ok(())
    }
}
