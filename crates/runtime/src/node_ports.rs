//! A node's ports: each a topic of the table, the field of the node's `Inputs` or `Outputs`
//! its messages go to, and (inputs) which messages tick k sees in lockstep and replay.

use shared_types::{Topic, TopicInfo, WireMessage};

use crate::bus::Bus;
use crate::error::BusError;
use crate::live_ports::{LiveInput, LiveOutput, LivePublisher, LiveSubscriber};

/// Which of an input's messages tick k sees in lockstep and replay (real time delivers
/// whatever arrived since the last tick).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lockstep {
    /// Tick k starts when this input's message of step k arrives (exactly one input is the
    /// trigger); older ones are stale.
    Trigger,
    /// Tick k waits, up to the lockstep timeout, for this input's message of step k (a
    /// timeout is a missed deadline); older ones are stale.
    Await,
    /// Tick k takes the messages of steps up to k − `lag` that have arrived; later ones wait
    /// for their tick.
    UpTo {
        /// How many ticks behind the tick a message may be at most (1: the previous tick's).
        lag: u64,
    },
    /// The answer to the node's own tick k − 1 (a simulator's command for the observation it
    /// published): tick k ≥ 1 waits for this input's message of step k − 1, up to the
    /// lockstep timeout (a timeout is a missed deadline, and the tick goes on without it).
    /// A node with such an input and no [`Lockstep::Trigger`] is a *source*: it clocks the
    /// lockstep run itself, tick 0 at once.
    Reply,
}

/// Where a message falls for tick k under a [`Lockstep`] rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Due {
    /// Too old: dropped.
    Stale,
    /// Delivered to tick k.
    Now,
    /// Kept for a later tick.
    Later,
}

impl Lockstep {
    /// Where a message of `step` falls for tick `k`.
    pub(crate) fn due(self, step: u64, k: u64) -> Due {
        match self {
            Lockstep::Trigger | Lockstep::Await if step < k => Due::Stale,
            Lockstep::Trigger | Lockstep::Await if step == k => Due::Now,
            Lockstep::Trigger | Lockstep::Await => Due::Later,
            Lockstep::UpTo { lag } if step.saturating_add(lag) <= k => Due::Now,
            Lockstep::UpTo { .. } => Due::Later,
            Lockstep::Reply if k == 0 || step >= k => Due::Later,
            Lockstep::Reply if step + 1 == k => Due::Now,
            Lockstep::Reply => Due::Stale,
        }
    }
}

/// The field of `I` an input's messages go to.
pub(crate) enum Field<T, I> {
    /// Only the newest message of the tick.
    Latest(fn(&mut I) -> &mut Option<T>),
    /// Every message of the tick, oldest first.
    Queue(fn(&mut I) -> &mut Vec<T>),
}

impl<T, I> Clone for Field<T, I> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T, I> Copy for Field<T, I> {}

impl<T, I> Field<T, I> {
    pub(crate) fn put(self, inputs: &mut I, msg: T) {
        match self {
            Field::Latest(f) => *f(inputs) = Some(msg),
            Field::Queue(f) => f(inputs).push(msg),
        }
    }

    pub(crate) fn clear(self, inputs: &mut I) {
        match self {
            Field::Latest(f) => *f(inputs) = None,
            Field::Queue(f) => f(inputs).clear(),
        }
    }
}

/// An input, its message type erased.
pub(crate) trait InputSlot<I> {
    /// Empties the input's field.
    fn clear(&self, inputs: &mut I);
    /// Subscribes to the topic on `bus`.
    fn open(&self, bus: &Bus, buffer: usize) -> Result<Box<dyn LiveInput<I>>, BusError>;
    /// Puts the message rendered as `json` into the field.
    fn put_json(&self, json: &[u8], inputs: &mut I) -> Result<(), String>;
}

struct TypedInput<T: WireMessage, I> {
    topic: Topic<T>,
    field: Field<T, I>,
}

impl<T: WireMessage, I: 'static> InputSlot<I> for TypedInput<T, I> {
    fn clear(&self, inputs: &mut I) {
        self.field.clear(inputs);
    }

    fn open(&self, bus: &Bus, buffer: usize) -> Result<Box<dyn LiveInput<I>>, BusError> {
        let subscriber = bus.subscriber(self.topic, buffer)?;
        Ok(Box::new(LiveSubscriber::new(
            subscriber, self.field, buffer,
        )))
    }

    fn put_json(&self, json: &[u8], inputs: &mut I) -> Result<(), String> {
        self.field.put(inputs, T::from_json(json)?);
        Ok(())
    }
}

/// Messages an input buffers unless it says otherwise.
pub const DEFAULT_INPUT_BUFFER: usize = 16;

/// An input of a node whose inputs are `I`.
pub struct InputPort<I> {
    pub(crate) info: TopicInfo,
    pub(crate) lockstep: Lockstep,
    pub(crate) buffer: usize,
    /// In lockstep, how long the first tick waits for a publisher (`None`: it does not).
    pub(crate) required: Option<std::time::Duration>,
    pub(crate) slot: Box<dyn InputSlot<I>>,
}

impl<I: 'static> InputPort<I> {
    fn new<T: WireMessage>(topic: Topic<T>, field: Field<T, I>) -> Self {
        Self {
            info: topic.info,
            lockstep: Lockstep::UpTo { lag: 0 },
            buffer: DEFAULT_INPUT_BUFFER,
            required: None,
            slot: Box::new(TypedInput { topic, field }),
        }
    }

    /// An input of which each tick sees the newest message (`field`: `None` if none came).
    pub fn latest<T: WireMessage>(topic: Topic<T>, field: fn(&mut I) -> &mut Option<T>) -> Self {
        Self::new(topic, Field::Latest(field))
    }

    /// An input of which each tick sees every message that came for it, oldest first.
    pub fn queue<T: WireMessage>(topic: Topic<T>, field: fn(&mut I) -> &mut Vec<T>) -> Self {
        Self::new(topic, Field::Queue(field))
    }

    /// Its rule in lockstep and replay (default: `UpTo { lag: 0 }`).
    pub fn lockstep(mut self, rule: Lockstep) -> Self {
        self.lockstep = rule;
        self
    }

    /// Messages buffered between ticks (default [`DEFAULT_INPUT_BUFFER`]); older ones are
    /// lost, and counted.
    pub fn buffer(mut self, messages: usize) -> Self {
        self.buffer = messages.max(1);
        self
    }

    /// In lockstep, the first tick waits for a publisher of this input (an error after
    /// [`crate::drive::REQUIRED_PUBLISHER_WAIT`]).
    pub fn required(self) -> Self {
        self.required_within(crate::drive::REQUIRED_PUBLISHER_WAIT)
    }

    /// [`InputPort::required`], waiting up to `wait`.
    pub fn required_within(mut self, wait: std::time::Duration) -> Self {
        self.required = Some(wait);
        self
    }

    /// The topic.
    pub fn topic(&self) -> &TopicInfo {
        &self.info
    }
}

/// An output, its message type erased.
pub(crate) trait OutputSlot<O> {
    /// Empties the output's field.
    fn clear(&self, outputs: &mut O);
    /// Creates the publisher on `bus`.
    fn open(&self, bus: &Bus) -> Result<Box<dyn LiveOutput<O>>, BusError>;
    /// Takes the message from its field, numbered `seq`: its step and its JSON rendering.
    fn take_json(&self, outputs: &mut O, seq: u64) -> Option<(u64, String)>;
}

struct TypedOutput<T: WireMessage, O> {
    topic: Topic<T>,
    field: OutField<T, O>,
}

/// The field of `O` an output's messages are left in.
pub(crate) enum OutField<T, O> {
    /// At most one message a tick.
    Latest(fn(&mut O) -> &mut Option<T>),
    /// Any number, published oldest first.
    Queue(fn(&mut O) -> &mut Vec<T>),
}

impl<T, O> Clone for OutField<T, O> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T, O> Copy for OutField<T, O> {}

impl<T, O> OutField<T, O> {
    /// The oldest message left in the field, taken out.
    pub(crate) fn take(self, outputs: &mut O) -> Option<T> {
        match self {
            OutField::Latest(f) => f(outputs).take(),
            OutField::Queue(f) => {
                let q = f(outputs);
                (!q.is_empty()).then(|| q.remove(0))
            }
        }
    }
}

impl<T: WireMessage, O: 'static> OutputSlot<O> for TypedOutput<T, O> {
    fn clear(&self, outputs: &mut O) {
        match self.field {
            OutField::Latest(f) => *f(outputs) = None,
            OutField::Queue(f) => f(outputs).clear(),
        }
    }

    fn open(&self, bus: &Bus) -> Result<Box<dyn LiveOutput<O>>, BusError> {
        Ok(Box::new(LivePublisher::new(
            bus.publisher(self.topic)?,
            self.field,
        )))
    }

    fn take_json(&self, outputs: &mut O, seq: u64) -> Option<(u64, String)> {
        let mut msg = self.field.take(outputs)?;
        msg.header_mut().seq = seq;
        Some((msg.header().step, msg.to_json()))
    }
}

/// An output of a node whose outputs are `O`: one message a tick at most
/// ([`OutputPort::new`]) or any number ([`OutputPort::queue`]).
pub struct OutputPort<O> {
    pub(crate) info: TopicInfo,
    pub(crate) slot: Box<dyn OutputSlot<O>>,
}

impl<O: 'static> OutputPort<O> {
    /// The output whose message a tick leaves in `field`.
    pub fn new<T: WireMessage>(topic: Topic<T>, field: fn(&mut O) -> &mut Option<T>) -> Self {
        Self {
            info: topic.info,
            slot: Box::new(TypedOutput {
                topic,
                field: OutField::Latest(field),
            }),
        }
    }

    /// The output whose messages (any number, oldest first) a tick leaves in `field`.
    pub fn queue<T: WireMessage>(topic: Topic<T>, field: fn(&mut O) -> &mut Vec<T>) -> Self {
        Self {
            info: topic.info,
            slot: Box::new(TypedOutput {
                topic,
                field: OutField::Queue(field),
            }),
        }
    }

    /// The topic.
    pub fn topic(&self) -> &TopicInfo {
        &self.info
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reply_is_the_answer_to_the_previous_tick_and_tick_0_has_none() {
        let r = Lockstep::Reply;
        assert_eq!(r.due(0, 0), Due::Later);
        assert_eq!(r.due(4, 5), Due::Now);
        assert_eq!(r.due(3, 5), Due::Stale);
        assert_eq!(r.due(5, 5), Due::Later);
    }

    #[test]
    fn trigger_and_await_take_step_k_only_and_up_to_takes_everything_lag_behind() {
        for rule in [Lockstep::Trigger, Lockstep::Await] {
            assert_eq!(rule.due(4, 5), Due::Stale);
            assert_eq!(rule.due(5, 5), Due::Now);
            assert_eq!(rule.due(6, 5), Due::Later);
        }
        let up_to = Lockstep::UpTo { lag: 1 };
        assert_eq!(up_to.due(0, 5), Due::Now);
        assert_eq!(up_to.due(4, 5), Due::Now);
        assert_eq!(up_to.due(5, 5), Due::Later);
        // Tick 0 has no previous tick.
        assert_eq!(up_to.due(0, 0), Due::Later);
        assert_eq!(Lockstep::UpTo { lag: 0 }.due(5, 5), Due::Now);
        assert_eq!(Lockstep::UpTo { lag: 0 }.due(u64::MAX, 5), Due::Later);
    }
}
