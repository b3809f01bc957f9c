//! A node's ports on the bus: each input's subscriber with the messages received but not yet
//! delivered to a tick, and each output's publisher. Message types are erased behind
//! [`LiveInput`] / [`LiveOutput`], so the driver handles any node's table.

use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::time::Duration;

use shared_types::{Header, WireMessage};

use crate::error::{ReceiveError, SendError};
use crate::event_loop::Wakeable;
use crate::lockstep::{await_step, Awaited};
use crate::node_ports::{Due, Field, Lockstep, OutField};
use crate::publisher::Publisher;
use crate::shutdown::Shutdown;
use crate::subscriber::Subscriber;
use crate::tick_clock::{is_future_stamp, is_future_tick};

/// An input on the bus. Methods take `&self`: the subscriber's listener stays attached to an
/// event loop while the input is read.
pub(crate) trait LiveInput<I> {
    /// What wakes an event loop for this input.
    fn wakeable(&self) -> &dyn Wakeable;
    /// Waits up to `timeout` for a publisher; whether one is there.
    fn wait_for_publisher(&self, timeout: Duration, shutdown: &Shutdown) -> bool;
    /// Moves every received message to the pending ones. In real time (`now`: the monotonic
    /// time and the period, ns) a message from the future is refused; returns how many were.
    fn drain(&self, now: Option<(u64, u64)>) -> Result<u64, ReceiveError>;
    /// Lockstep: waits for a message of step k or later (older ones are stale).
    fn await_step(
        &self,
        k: u64,
        timeout: Duration,
        shutdown: &Shutdown,
    ) -> Result<Awaited<Header>, ReceiveError>;
    /// Delivers the pending messages due for tick `k` under `rule` (`None`: real time, every
    /// pending message) into `inputs`.
    fn deliver(&self, rule: Option<(Lockstep, u64)>, inputs: &mut I);
    /// The header of the newest pending message.
    fn newest(&self) -> Option<Header>;
    /// Messages lost: on the bus, overflowing the pending ones, or stale in lockstep.
    fn lost(&self) -> u64;
}

/// [`LiveInput`] over a subscriber of `T`.
pub(crate) struct LiveSubscriber<T: WireMessage, I> {
    subscriber: Subscriber<T>,
    field: Field<T, I>,
    pending: RefCell<VecDeque<T>>,
    capacity: usize,
    /// Pending messages pushed out by newer ones, and stale ones.
    dropped: Cell<u64>,
}

impl<T: WireMessage, I> LiveSubscriber<T, I> {
    pub(crate) fn new(subscriber: Subscriber<T>, field: Field<T, I>, capacity: usize) -> Self {
        Self {
            subscriber,
            field,
            pending: RefCell::new(VecDeque::with_capacity(capacity)),
            capacity,
            dropped: Cell::new(0),
        }
    }

    fn push(&self, msg: T) {
        let mut pending = self.pending.borrow_mut();
        if pending.len() >= self.capacity {
            pending.pop_front();
            self.dropped.set(self.dropped.get() + 1);
        }
        pending.push_back(msg);
    }
}

impl<T: WireMessage, I> LiveInput<I> for LiveSubscriber<T, I> {
    fn wakeable(&self) -> &dyn Wakeable {
        &self.subscriber
    }

    fn wait_for_publisher(&self, timeout: Duration, shutdown: &Shutdown) -> bool {
        self.subscriber.wait_for_publishers(1, timeout, shutdown)
    }

    fn drain(&self, now: Option<(u64, u64)>) -> Result<u64, ReceiveError> {
        let mut refused = 0;
        // Consumed first: a message sent after the drain leaves its wake-up pending.
        self.subscriber.consume_wakeups()?;
        self.subscriber.drain(|m| {
            let h = m.header();
            // Ticks are on the shared grid: one far ahead would lock out every honest
            // message after it, and a stamp from the future is no picture of now.
            let future = now.is_some_and(|(now_ns, period_ns)| {
                is_future_tick(h.step, now_ns, period_ns)
                    || is_future_stamp(h.stamp_ns, now_ns, period_ns)
            });
            if future {
                refused += 1;
            } else {
                self.push(m);
            }
        })?;
        Ok(refused)
    }

    fn await_step(
        &self,
        k: u64,
        timeout: Duration,
        shutdown: &Shutdown,
    ) -> Result<Awaited<Header>, ReceiveError> {
        // One that came with an earlier drain: the oldest of step k or later.
        let pending = self
            .pending
            .borrow()
            .iter()
            .find(|m| m.header().step >= k)
            .copied();
        if let Some(m) = pending {
            return Ok(Awaited::Arrived(*m.header()));
        }
        let mut stale = 0;
        let awaited = await_step(&self.subscriber, k, timeout, shutdown, &mut stale)?;
        self.dropped.set(self.dropped.get() + stale);
        Ok(match awaited {
            Awaited::Arrived(m) => {
                let h = *m.header();
                self.push(m);
                Awaited::Arrived(h)
            }
            Awaited::TimedOut => Awaited::TimedOut,
            Awaited::Shutdown => Awaited::Shutdown,
        })
    }

    fn deliver(&self, rule: Option<(Lockstep, u64)>, inputs: &mut I) {
        let mut pending = self.pending.borrow_mut();
        let Some((rule, k)) = rule else {
            pending.drain(..).for_each(|m| self.field.put(inputs, m));
            return;
        };
        let mut kept = 0;
        for _ in 0..pending.len() {
            let Some(m) = pending.pop_front() else { break };
            match rule.due(m.header().step, k) {
                Due::Stale => self.dropped.set(self.dropped.get() + 1),
                Due::Now => self.field.put(inputs, m),
                Due::Later => {
                    pending.push_back(m);
                    kept += 1;
                }
            }
        }
        debug_assert_eq!(pending.len(), kept);
    }

    fn newest(&self) -> Option<Header> {
        self.pending.borrow().back().map(|m| *m.header())
    }

    fn lost(&self) -> u64 {
        self.subscriber.stats().lost + self.dropped.get()
    }
}

/// An output on the bus.
pub(crate) trait LiveOutput<O> {
    /// Sends the tick's message, if it left one, taking it from `outputs`.
    fn publish(&mut self, outputs: &mut O) -> Result<(), SendError>;
}

/// [`LiveOutput`] over a publisher of `T`.
pub(crate) struct LivePublisher<T: WireMessage, O> {
    publisher: Publisher<T>,
    field: OutField<T, O>,
}

impl<T: WireMessage, O> LivePublisher<T, O> {
    pub(crate) fn new(publisher: Publisher<T>, field: OutField<T, O>) -> Self {
        Self { publisher, field }
    }
}

impl<T: WireMessage, O> LiveOutput<O> for LivePublisher<T, O> {
    fn publish(&mut self, outputs: &mut O) -> Result<(), SendError> {
        while let Some(m) = self.field.take(outputs) {
            self.publisher.send(m)?;
        }
        Ok(())
    }
}
