//! [`Node`]: a process's logic as plain data in, plain data out, one tick at a time.
//!
//! A node declares its ports (topics of the table, and where each message goes in its own
//! `Inputs` / `Outputs` structs) and handles a tick without any I/O. One driver runs every
//! node on the three clocks: real time and lockstep on the bus ([`crate::drive`]), and replay
//! of a recorded flight ([`crate::replay`]). Tests call [`Node::tick`] directly.

use crate::config::ClockMode;
use crate::node_ports::{InputPort, Lockstep, OutputPort};

/// What a node's tick may fail with (anything the process's own logic raises).
pub type TickError = Box<dyn std::error::Error + Send + Sync>;

/// A node's tick failed (on the bus or in a replay).
#[derive(Debug, thiserror::Error)]
#[error("{node}: tick {k}: {source}")]
pub struct TickFailed {
    /// The node.
    pub node: &'static str,
    /// The tick.
    pub k: u64,
    /// Its error.
    #[source]
    pub source: TickError,
}

/// The tick being run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Control tick k.
    pub k: u64,
    /// When it runs: in real time the monotonic clock (the start of tick k on the grid, or
    /// the arrival of the message that started it); in lockstep and replay the stamp of the
    /// lockstep trigger's message (simulated time).
    pub now_ns: u64,
    /// Which clock runs it: replay runs a node as lockstep does.
    pub clock: ClockMode,
    /// The control period.
    pub period_ns: u64,
}

/// When a node's real-time ticks happen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Realtime {
    /// At the start of every tick of the shared monotonic grid ([`crate::TickClock`]).
    Period,
    /// When a message arrives on this input (a topic's service name); k is its step.
    OnInput(&'static str),
}

/// What a node tells the driver about itself, for its health reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeStatus {
    /// Messages received but unusable (too old, say); counted as dropped.
    pub unusable: u64,
    /// Alive but not doing its job (a planner that has given up commanding).
    pub degraded: bool,
}

/// A node's port table.
pub struct Ports<I, O> {
    /// Inputs: subscribed first, in this order.
    pub inputs: Vec<InputPort<I>>,
    /// Outputs, published in this order after each tick. They are opened in the reverse
    /// order, so the first one (the node's product, which others wait for) appears last:
    /// whoever sees it knows every other port of the node is up.
    pub outputs: Vec<OutputPort<O>>,
    /// When real-time ticks happen.
    pub realtime: Realtime,
}

/// A port table that cannot be run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("node {node}: {problem}")]
pub struct PortsError {
    /// The node.
    pub node: &'static str,
    /// What is wrong.
    pub problem: String,
}

impl<I, O> Ports<I, O> {
    /// Index of the lockstep trigger (`None`: a source, which clocks itself: no trigger and
    /// a [`Lockstep::Reply`] input), and of the real-time trigger input if ticks are started
    /// by one.
    pub fn check(&self, node: &'static str) -> Result<(Option<usize>, Option<usize>), PortsError> {
        let err = |problem: String| PortsError { node, problem };
        let with = |rule: Lockstep| -> Vec<usize> {
            (0..self.inputs.len())
                .filter(|&i| self.inputs[i].lockstep == rule)
                .collect()
        };
        let (triggers, replies) = (with(Lockstep::Trigger), with(Lockstep::Reply));
        let trigger = match (&triggers[..], replies.is_empty()) {
            ([t], _) => Some(*t),
            ([], false) => None,
            (t, _) => {
                return Err(err(format!(
                    "{} inputs are the lockstep trigger; exactly one must be (or none, and a \
                     reply input: a source)",
                    t.len()
                )))
            }
        };
        let realtime = match self.realtime {
            Realtime::Period => None,
            Realtime::OnInput(name) => Some(
                self.inputs
                    .iter()
                    .position(|p| p.info.name == name)
                    .ok_or_else(|| err(format!("real-time trigger {name} is not an input")))?,
            ),
        };
        for (i, p) in self.inputs.iter().enumerate() {
            if self.inputs[..i].iter().any(|q| q.info.name == p.info.name) {
                return Err(err(format!("input {} is declared twice", p.info.name)));
            }
        }
        Ok((trigger, realtime))
    }
}

/// A process's logic: declares its ports, handles one tick, does no I/O.
pub trait Node {
    /// One tick's inputs, plain data (filled by the driver; by hand in tests).
    type Inputs: Default;
    /// One tick's outputs, plain data (each port's field is `None` until the tick sets it).
    type Outputs: Default;
    /// The process's name (its bus node and health reports).
    const NAME: &'static str;

    /// The port table (it may depend on the node's configuration).
    fn ports(&self) -> Ports<Self::Inputs, Self::Outputs>;

    /// Handles tick `tick` from `inputs` (only what arrived for it), writing `outputs`.
    fn tick(
        &mut self,
        tick: &Tick,
        inputs: &Self::Inputs,
        outputs: &mut Self::Outputs,
    ) -> Result<(), TickError>;

    /// Counters and state for the health reports.
    fn status(&self) -> NodeStatus {
        NodeStatus::default()
    }

    /// Whether the node is done (a simulator that has flown its duration): the driver stops
    /// after the tick that made it so.
    fn finished(&self) -> bool {
        false
    }
}
