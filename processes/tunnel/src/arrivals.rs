//! [`Arrivals`]: wakes this host's subscribers of a topic the other side sends once the link
//! has delivered its samples.
//!
//! The link relays a topic's notifications apart from its samples, and a notification can
//! overtake its sample: the sending side's link passes its samples, then its
//! notifications, and a publisher that writes between the two has its notification sent
//! in this pass and its sample in the next. A subscriber here woken by it finds nothing
//! and sleeps until the topic's next notification: the logs showed observations taken up
//! tens of milliseconds late that way. So the tunnel watches each topic it receives with a
//! subscriber of its own and, when samples came, notifies the topic's listeners itself,
//! from the link's node (whose notifications the link does not send back).

use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::ipc;
use runtime::{Bus, Subscriber};
use shared_types::topics::{visit_topics, TopicVisitor};
use shared_types::{Topic, TopicInfo, WireMessage};

/// The subscriber's buffer: more than arrives between two of the tunnel's turns.
const BUFFER: usize = 16;

/// One watched topic.
trait Watched {
    /// Takes what arrived; whether anything did.
    fn arrived(&self) -> anyhow::Result<bool>;
    /// Wakes the topic's listeners.
    fn notify(&self) -> anyhow::Result<()>;
}

struct Watch<T: WireMessage> {
    subscriber: Subscriber<T>,
    notifier: Notifier<ipc::Service>,
}

impl<T: WireMessage> Watched for Watch<T> {
    fn arrived(&self) -> anyhow::Result<bool> {
        // Its own wake-ups are never waited on; keep their queue empty.
        self.subscriber.consume_wakeups()?;
        let mut any = false;
        while self.subscriber.receive()?.is_some() {
            any = true;
        }
        Ok(any)
    }

    fn notify(&self) -> anyhow::Result<()> {
        self.notifier
            .notify()
            .map_err(|e| anyhow::anyhow!("notifying: {e:?}"))?;
        Ok(())
    }
}

/// The topics watched, with what the watching counted.
pub struct Arrivals {
    watched: Vec<(&'static str, Box<dyn Watched>)>,
    /// Notifications sent.
    pub notified: u64,
}

struct Opener<'a> {
    bus: &'a Bus,
    link_node: &'a Node<ipc::Service>,
    topics: &'a [&'static TopicInfo],
    watched: Vec<(&'static str, Box<dyn Watched>)>,
    failed: Option<anyhow::Error>,
}

impl TopicVisitor for Opener<'_> {
    fn visit<T: WireMessage>(&mut self, topic: Topic<T>) {
        let Some(info) = self.topics.iter().find(|t| t.name == topic.info.name) else {
            return;
        };
        if self.failed.is_some() {
            return;
        }
        let opened = (|| -> anyhow::Result<Box<dyn Watched>> {
            Ok(Box::new(Watch {
                subscriber: self.bus.subscriber(topic, BUFFER)?,
                notifier: runtime::link::topic_notifier(self.link_node, info)?,
            }))
        })();
        match opened {
            Ok(w) => self.watched.push((info.name, w)),
            Err(e) => self.failed = Some(e.context(format!("watching {}", info.name))),
        }
    }
}

impl Arrivals {
    /// Watches `topics` on `bus`, notifying from `link_node`.
    pub fn open(
        bus: &Bus,
        link_node: &Node<ipc::Service>,
        topics: &[&'static TopicInfo],
    ) -> anyhow::Result<Self> {
        let mut opener = Opener {
            bus,
            link_node,
            topics,
            watched: Vec::with_capacity(topics.len()),
            failed: None,
        };
        visit_topics(&mut opener);
        match opener.failed {
            Some(e) => Err(e),
            None => Ok(Self {
                watched: opener.watched,
                notified: 0,
            }),
        }
    }

    /// After the link moved what was pending: wakes the listeners of each topic whose
    /// samples came.
    pub fn wake(&mut self) -> anyhow::Result<()> {
        for (name, w) in &self.watched {
            if w.arrived()
                .map_err(|e| e.context(format!("reading {name}")))?
            {
                w.notify()
                    .map_err(|e| e.context(format!("waking the subscribers of {name}")))?;
                self.notified += 1;
            }
        }
        Ok(())
    }

    /// The topics watched.
    pub fn len(&self) -> usize {
        self.watched.len()
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.watched.is_empty()
    }
}
