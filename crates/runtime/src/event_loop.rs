//! [`EventLoop`]: a WaitSet-driven loop over subscribers, with per-input deadlines and an
//! optional interval, that counts missed deadlines and times every loop body.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use shared_types::WireMessage;

use crate::error::{ipc, LoopError};
use crate::loop_stats::LoopStats;
use crate::shutdown::Shutdown;
use crate::subscriber::Subscriber;

/// The wake-up listener of a subscriber (iceoryx2's, over shared memory).
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// How often the loop looks at the shutdown flag when nothing else wakes it.
pub const SHUTDOWN_POLL: Duration = Duration::from_millis(50);

/// Something that wakes an event loop: a subscriber's listener.
pub trait Wakeable {
    /// The listener to attach.
    fn wake_listener(&self) -> &Listener;
    /// Consumes pending wake-up events after a wake.
    fn consume(&self);
}

impl<T: WireMessage> Wakeable for Subscriber<T> {
    fn wake_listener(&self) -> &Listener {
        self.listener()
    }

    fn consume(&self) {
        // A failed try_wait leaves events pending, so the loop wakes again and the
        // subscriber's own receive reports the real error.
        let _ = self.consume_wakeups();
    }
}

/// One input of an event loop: what wakes it and the longest silence it accepts.
pub struct Input<'a> {
    source: &'a dyn Wakeable,
    deadline: Option<Duration>,
}

impl<'a> Input<'a> {
    /// `subscriber` with the deadline of its topic (from the topic table).
    pub fn of<T: WireMessage>(subscriber: &'a Subscriber<T>) -> Self {
        Self {
            source: subscriber,
            deadline: subscriber.topic().info.deadline,
        }
    }

    /// Any wake source with a deadline (`None`: wake on data only).
    pub fn new(source: &'a dyn Wakeable, deadline: Option<Duration>) -> Self {
        Self { source, deadline }
    }

    /// Overrides the deadline (`None`: wake on data only).
    pub fn deadline(mut self, deadline: Option<Duration>) -> Self {
        self.deadline = deadline;
        self
    }
}

/// Why the loop body runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Input `i` has new data: drain its subscriber.
    Data(usize),
    /// Input `i` was silent for longer than its deadline (reported again every deadline
    /// period while the silence lasts); already counted in `stats.missed_deadlines`.
    MissedDeadline(usize),
    /// The interval elapsed.
    Tick,
}

/// What the loop does after a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// Leave the loop.
    Stop,
}

/// Why [`EventLoop::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The shutdown flag was set.
    Shutdown,
    /// The body returned [`Flow::Stop`].
    Stopped,
}

/// A loop over inputs and an optional interval.
pub struct EventLoop<'a> {
    inputs: Vec<Input<'a>>,
    interval: Option<Duration>,
}

impl<'a> Default for EventLoop<'a> {
    fn default() -> Self {
        Self::new()
    }
}

impl<'a> EventLoop<'a> {
    /// A loop with no inputs yet.
    pub fn new() -> Self {
        Self {
            inputs: Vec::new(),
            interval: None,
        }
    }

    /// Adds an input; its index in [`Wake`] is the order of the calls.
    pub fn input(mut self, input: Input<'a>) -> Self {
        self.inputs.push(input);
        self
    }

    /// Wakes every `period` as well.
    pub fn interval(mut self, period: Duration) -> Self {
        self.interval = Some(period);
        self
    }

    /// Runs until `shutdown` is set or `body` returns [`Flow::Stop`]. Every body run is
    /// timed into `stats`; missed deadlines are counted there before the body sees them.
    pub fn run(
        self,
        shutdown: &Shutdown,
        stats: &mut LoopStats,
        mut body: impl FnMut(Wake, &mut LoopStats) -> Flow,
    ) -> Result<Exit, LoopError> {
        let setup = |e| LoopError::Setup { source: e };
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| setup(ipc(e)))?;
        let mut guards = Vec::with_capacity(self.inputs.len());
        for input in &self.inputs {
            let listener = input.source.wake_listener();
            let guard = match input.deadline {
                Some(d) => waitset.attach_deadline(listener, d),
                None => waitset.attach_notification(listener),
            }
            .map_err(|e| setup(ipc(e)))?;
            guards.push(guard);
        }
        let tick = match self.interval {
            Some(p) => Some(waitset.attach_interval(p).map_err(|e| setup(ipc(e)))?),
            None => None,
        };

        let mut stop = false;
        while !shutdown.requested() {
            waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        let started = Instant::now();
                        let mut flow = Flow::Continue;
                        for (i, guard) in guards.iter().enumerate() {
                            if id.has_event_from(guard) {
                                self.inputs[i].source.consume();
                                flow = body(Wake::Data(i), stats);
                            } else if id.has_missed_deadline(guard) {
                                stats.missed_deadlines += 1;
                                flow = body(Wake::MissedDeadline(i), stats);
                            }
                        }
                        if tick.as_ref().is_some_and(|t| id.has_event_from(t)) {
                            flow = body(Wake::Tick, stats);
                        }
                        stats.record(started.elapsed());
                        if flow == Flow::Stop {
                            stop = true;
                            CallbackProgression::Stop
                        } else {
                            CallbackProgression::Continue
                        }
                    },
                    SHUTDOWN_POLL,
                )
                .map_err(|e| LoopError::Wait { source: ipc(e) })?;
            if stop {
                return Ok(Exit::Stopped);
            }
        }
        Ok(Exit::Shutdown)
    }
}
