//! [`Publisher`]: sends a wire message and wakes the topic's subscribers.

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use shared_types::{Topic, WireMessage};

use crate::bus::Bus;
use crate::error::{ipc, BusError, SendError};
use crate::ports::{open_services, DataService};
use crate::send_ledger::SendLedger;

/// A typed publisher paired with the topic's event notifier.
///
/// Every sent message gets the next per-publisher sequence number in `header.seq`, so that
/// subscribers can count loss and reordering, and the count sent so far goes into the
/// instance's [`SendLedger`], so that a recorder can count what it never heard.
pub struct Publisher<T: WireMessage> {
    topic: Topic<T>,
    data: DataService<T>,
    publisher: IoxPublisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    ledger: SendLedger,
    next_seq: u64,
}

impl<T: WireMessage> std::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.topic.info.name)
            .field("next_seq", &self.next_seq)
            .finish()
    }
}

impl<T: WireMessage> Publisher<T> {
    pub(crate) fn create(bus: &Bus, topic: Topic<T>) -> Result<Self, BusError> {
        let (data, events) = open_services(bus, topic)?;
        let port_err = |port, e| BusError::Port {
            topic: topic.info.name,
            port,
            source: e,
        };
        let publisher = data
            .publisher_builder()
            .create()
            .map_err(|e| port_err("publisher", ipc(e)))?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", ipc(e)))?;
        let ledger = SendLedger::create(&bus.prefix(), topic.info.name, publisher.id().value())
            .map_err(|source| BusError::Ledger {
                topic: topic.info.name,
                source,
            })?;
        Ok(Self {
            topic,
            data,
            publisher,
            notifier,
            ledger,
            next_seq: 0,
        })
    }

    /// The topic.
    pub fn topic(&self) -> Topic<T> {
        self.topic
    }

    /// Subscribers currently connected to the topic (in any process).
    pub fn subscriber_count(&self) -> usize {
        self.data.dynamic_config().number_of_subscribers()
    }

    /// Waits until at least `n` subscribers are connected, for at most `timeout`; returns
    /// whether they are. Start-up helper: a message sent before a subscriber connects is
    /// not delivered to it (beyond the topic's history).
    pub fn wait_for_subscribers(&self, n: usize, timeout: std::time::Duration) -> bool {
        let start = std::time::Instant::now();
        while self.subscriber_count() < n {
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        true
    }

    /// Messages sent so far (the next `header.seq`).
    pub fn sent(&self) -> u64 {
        self.next_seq
    }

    /// Stamps `header.seq`, writes the message into shared memory, sends it, then notifies
    /// (in that order, so a woken subscriber always finds the message). Returns the sequence
    /// number used.
    pub fn send(&mut self, mut msg: T) -> Result<u64, SendError> {
        let topic = self.topic.info.name;
        let seq = self.next_seq;
        msg.header_mut().seq = seq;
        let sample = self.publisher.loan_uninit().map_err(|e| SendError::Loan {
            topic,
            source: ipc(e),
        })?;
        sample
            .write_payload(msg)
            .send()
            .map_err(|e| SendError::Send {
                topic,
                source: ipc(e),
            })?;
        self.next_seq += 1;
        self.ledger.record(self.next_seq);
        self.notifier.notify().map_err(|e| SendError::Notify {
            topic,
            source: ipc(e),
        })?;
        Ok(seq)
    }
}

/// How long a process keeps its publishers after its last message.
pub const LINGER: std::time::Duration = std::time::Duration::from_millis(250);

/// Waits [`LINGER`] before a process drops its publishers. iceoryx2 reclaims the samples of
/// a publisher that has gone away, so a subscriber (the logger) that has not yet read the
/// last messages would lose them; a lockstep simulator can finish its flight and exit within
/// milliseconds of its last tick.
pub fn linger() {
    std::thread::sleep(LINGER);
}
