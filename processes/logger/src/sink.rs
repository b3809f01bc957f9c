//! [`TopicSink`]: one topic's subscriber and its channel(s) in the log.

use std::any::Any;
use std::cell::RefCell;
use std::rc::Rc;

use flight_log::{ChannelId, LogWriter};
use runtime::event_loop::Wakeable;
use runtime::send_ledger::LedgerRecord;
use runtime::{BusError, ReceiveError, Subscriber};
use shared_types::topics::MAX_SUBSCRIBER_BUFFER;
use shared_types::topics::{visit_topics, PAYLOAD_OBSERVATION};
use shared_types::{Topic, TopicVisitor, WireMessage};

use crate::foxglove_view::{FoxgloveView, ImageSampling};
use crate::log_queue::LogQueue;
use crate::loss::{topic_loss, Tally, TopicLoss};

/// One topic as the logger records it.
pub trait TopicSink: Wakeable {
    /// Queues every buffered message for the log; returns how many were received (a
    /// message the queue had no room for is counted as lost, not as heard).
    fn drain(&self, log: &mut LogQueue) -> Result<usize, ReceiveError>;
    /// What the log lacks of what the topic's publishers sent since `since_ns` (see
    /// [`topic_loss`]).
    fn loss(&self, ledgers: &[LedgerRecord], since_ns: u64, is_final: bool) -> TopicLoss;
    /// The topic's service name.
    fn topic(&self) -> &'static str;
}

struct Sink<T: WireMessage> {
    subscriber: Subscriber<T>,
    channel: ChannelId,
    // The Foxglove channels drawn from this topic's messages (shared by every sink).
    view: Rc<RefCell<FoxgloveView>>,
    tally: RefCell<Tally>,
}

impl<T: WireMessage> Wakeable for Sink<T> {
    fn wake_listener(&self) -> &runtime::event_loop::Listener {
        self.subscriber.wake_listener()
    }

    fn consume(&self) {
        self.subscriber.consume();
    }
}

impl<T: WireMessage> TopicSink for Sink<T> {
    fn drain(&self, log: &mut LogQueue) -> Result<usize, ReceiveError> {
        let mut n = 0;
        while let Some((msg, publisher)) = self.subscriber.receive_from()? {
            let now = runtime::realtime_ns();
            let seq = msg.header().seq;
            if log.message(self.channel, &msg, now) {
                self.tally.borrow_mut().heard(publisher, seq);
            } else {
                self.tally.borrow_mut().not_logged(publisher, seq);
            }
            self.view.borrow_mut().message(&msg as &dyn Any, log, now);
            n += 1;
        }
        Ok(n)
    }

    fn loss(&self, ledgers: &[LedgerRecord], since_ns: u64, is_final: bool) -> TopicLoss {
        topic_loss(
            self.topic(),
            &self.tally.borrow(),
            ledgers,
            since_ns,
            is_final,
        )
    }

    fn topic(&self) -> &'static str {
        self.subscriber.topic().info.name
    }
}

/// Builds a sink for every topic of the table, and the frames' sink.
pub struct SinkBuilder<'a> {
    bus: &'a runtime::Bus,
    log: &'a mut LogWriter,
    view: Rc<RefCell<FoxgloveView>>,
    sinks: Vec<Box<dyn TopicSink>>,
    error: Option<anyhow::Error>,
}

/// Every sink of a log.
pub struct Sinks {
    /// One per topic, in table order.
    pub topics: Vec<Box<dyn TopicSink>>,
    /// The camera frames.
    pub frames: FrameSink,
}

impl<'a> SinkBuilder<'a> {
    /// Subscribes to every topic and the frames on `bus`, adding their channels to `log`
    /// (the Foxglove channels first).
    pub fn build(
        bus: &'a runtime::Bus,
        log: &'a mut LogWriter,
        sampling: ImageSampling,
    ) -> anyhow::Result<Sinks> {
        let view = FoxgloveView::create(
            log,
            &flight_log::foxglove::point2_topic(PAYLOAD_OBSERVATION.info.name),
            sampling,
        )?;
        let mut builder = SinkBuilder {
            bus,
            log,
            view: Rc::new(RefCell::new(view)),
            sinks: Vec::new(),
            error: None,
        };
        visit_topics(&mut builder);
        if let Some(e) = builder.error.take() {
            return Err(e);
        }
        Ok(Sinks {
            topics: builder.sinks,
            frames: FrameSink {
                frames: runtime::FrameSubscriber::create(bus)?,
                view: builder.view,
            },
        })
    }
}

impl TopicVisitor for SinkBuilder<'_> {
    fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
        if self.error.is_some() {
            return;
        }
        let result = (|| -> anyhow::Result<Box<dyn TopicSink>> {
            // The whole buffer the topic allows: the logger is the slowest reader.
            let subscriber = self
                .bus
                .subscriber(topic, MAX_SUBSCRIBER_BUFFER)
                .map_err(|e: BusError| anyhow::anyhow!(e))?;
            let channel = self.log.add_topic::<T>(&topic.info)?;
            Ok(Box::new(Sink {
                subscriber,
                channel,
                view: Rc::clone(&self.view),
                tally: RefCell::default(),
            }))
        })();
        match result {
            Ok(sink) => self.sinks.push(sink),
            Err(e) => self.error = Some(e),
        }
    }
}

/// The camera frames, into the Foxglove image channel at its rate.
pub struct FrameSink {
    frames: runtime::FrameSubscriber,
    view: Rc<RefCell<FoxgloveView>>,
}

impl Wakeable for FrameSink {
    fn wake_listener(&self) -> &runtime::event_loop::Listener {
        self.frames.wake_listener()
    }

    fn consume(&self) {
        self.frames.consume();
    }
}

impl FrameSink {
    /// Takes every buffered frame (the ones due are logged); returns how many.
    pub fn drain(&self, log: &mut LogQueue) -> Result<usize, ReceiveError> {
        let mut n = 0;
        let mut view = self.view.borrow_mut();
        while self.frames.receive(|h, pixels| {
            view.frame(h, pixels, log, runtime::realtime_ns());
        })? {
            n += 1;
        }
        Ok(n)
    }
}
