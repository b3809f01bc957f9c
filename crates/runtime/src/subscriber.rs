//! [`Subscriber`]: receives a wire message, with loss and reordering counted per publisher.

use std::cell::Cell;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use shared_types::topics::MAX_SUBSCRIBER_BUFFER;
use shared_types::{Topic, WireMessage};

use crate::bus::Bus;
use crate::error::{ipc, BusError, ReceiveError};
use crate::ports::{open_services, DataService};
use crate::sequence::{SequenceCheck, SequenceTracker};

/// Counters of one subscriber since it was created.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SubscriberStats {
    /// Messages received.
    pub received: u64,
    /// Messages that never arrived: gaps in a publisher's sequence numbers (overflow of this
    /// subscriber's buffer).
    pub lost: u64,
    /// Messages that arrived with a sequence number at or below one already seen.
    pub reordered: u64,
}

/// A typed subscriber paired with the topic's event listener.
///
/// Wake-ups coalesce, so after a wake the caller drains the subscriber completely
/// ([`Subscriber::drain`] / [`Subscriber::latest`]). Methods take `&self` so that the
/// listener can be attached to an event loop while the subscriber is read.
pub struct Subscriber<T: WireMessage> {
    topic: Topic<T>,
    data: DataService<T>,
    subscriber: IoxSubscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    sequences: Cell<SequenceTracker>,
    stats: Cell<SubscriberStats>,
}

impl<T: WireMessage> std::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscriber")
            .field("topic", &self.topic.info.name)
            .field("stats", &self.stats.get())
            .finish()
    }
}

impl<T: WireMessage> Subscriber<T> {
    pub(crate) fn create(bus: &Bus, topic: Topic<T>, buffer: usize) -> Result<Self, BusError> {
        let (data, events) = open_services(bus, topic)?;
        let port_err = |port, e| BusError::Port {
            topic: topic.info.name,
            port,
            source: e,
        };
        let subscriber = data
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_SUBSCRIBER_BUFFER))
            .create()
            .map_err(|e| port_err("subscriber", ipc(e)))?;
        let listener = events
            .listener_builder()
            .create()
            .map_err(|e| port_err("listener", ipc(e)))?;
        Ok(Self {
            topic,
            data,
            subscriber,
            listener,
            sequences: Cell::new(SequenceTracker::default()),
            stats: Cell::new(SubscriberStats::default()),
        })
    }

    /// The topic.
    pub fn topic(&self) -> Topic<T> {
        self.topic
    }

    /// Publishers currently connected to the topic (in any process).
    pub fn publisher_count(&self) -> usize {
        self.data.dynamic_config().number_of_publishers()
    }

    /// Waits until at least `n` publishers exist, for at most `timeout`; returns whether
    /// they do (lockstep start-up: the simulator waits for the planner).
    pub fn wait_for_publishers(
        &self,
        n: usize,
        timeout: std::time::Duration,
        shutdown: &crate::Shutdown,
    ) -> bool {
        let start = std::time::Instant::now();
        while self.publisher_count() < n {
            if start.elapsed() >= timeout || shutdown.requested() {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        true
    }

    /// The wake-up listener, to attach to an event loop.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Counters since creation.
    pub fn stats(&self) -> SubscriberStats {
        self.stats.get()
    }

    /// Consumes pending wake-up events (so the event loop does not wake again for them).
    pub fn consume_wakeups(&self) -> Result<(), ReceiveError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| ReceiveError::Wait {
                topic: self.topic.info.name,
                source: ipc(e),
            })
    }

    /// Blocks up to `timeout` for a wake-up event; returns whether one came. A signal
    /// arriving meanwhile (SIGINT/SIGTERM, handled by [`crate::Shutdown`]) ends the wait
    /// early without an error; the caller looks at its shutdown flag.
    pub fn wait_wakeup(&self, timeout: std::time::Duration) -> Result<bool, ReceiveError> {
        wait_on(&self.listener, timeout, self.topic.info.name)
    }

    /// Takes the oldest buffered message, if any.
    pub fn receive(&self) -> Result<Option<T>, ReceiveError> {
        Ok(self.receive_from()?.map(|(msg, _)| msg))
    }

    /// Takes the oldest buffered message, if any, with the id of the publisher that sent it
    /// (a recorder matches it against the publishers' [`crate::send_ledger`]).
    pub fn receive_from(&self) -> Result<Option<(T, u128)>, ReceiveError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| ReceiveError::Receive {
                topic: self.topic.info.name,
                source: ipc(e),
            })?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let msg = *sample.payload();
        let origin = sample.origin().value();
        let mut tracker = self.sequences.get();
        let mut stats = self.stats.get();
        stats.received += 1;
        match tracker.check(origin, msg.header().seq) {
            SequenceCheck::InOrder { missed } => stats.lost += missed,
            SequenceCheck::Reordered => stats.reordered += 1,
        }
        self.sequences.set(tracker);
        self.stats.set(stats);
        Ok(Some((msg, origin)))
    }

    /// Takes every buffered message, oldest first; returns how many.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<usize, ReceiveError> {
        let mut n = 0;
        while let Some(msg) = self.receive()? {
            f(msg);
            n += 1;
        }
        Ok(n)
    }

    /// Takes every buffered message and returns the newest.
    pub fn latest(&self) -> Result<Option<T>, ReceiveError> {
        let mut last = None;
        self.drain(|m| last = Some(m))?;
        Ok(last)
    }
}

/// Blocks up to `timeout` on `listener` (the wake-ups of service `topic`); whether one came.
/// A signal ends the wait early without an error (the caller looks at its shutdown flag).
pub(crate) fn wait_on(
    listener: &Listener<ipc::Service>,
    timeout: std::time::Duration,
    topic: &'static str,
) -> Result<bool, ReceiveError> {
    let mut woke = false;
    match listener.timed_wait(|_| woke = true, timeout) {
        Ok(_) => Ok(woke),
        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(false),
        Err(e) => Err(ReceiveError::Wait {
            topic,
            source: ipc(e),
        }),
    }
}
