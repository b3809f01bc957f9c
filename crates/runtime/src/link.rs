//! What a link to another host (the tunnel process) needs of the bus: the iceoryx2 config
//! its own node and the mirrors it creates use, and a wake-up on a topic without reading it.

use iceoryx2::config::Config;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use shared_types::TopicInfo;

use crate::bus::Bus;
use crate::error::{ipc, BusError};
use crate::event_loop::Listener;

/// A node for the link itself on `config`, named `name`, iceoryx2's signal handling off (as
/// every node of ours, see [`Bus::open`]). A node of its own: the link relays no sample its
/// own node sent, so the process's ports (the clock handshake's) are on another.
pub fn link_node(config: &Config, name: &str) -> Result<Node<ipc::Service>, BusError> {
    let node_name = NodeName::new(name).map_err(|_| BusError::InvalidNodeName {
        name: name.to_owned(),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| BusError::Node {
            name: name.to_owned(),
            source: ipc(e),
        })
}

/// The event service of `topic` (what wakes its subscribers), on `node`.
fn topic_events(
    node: &Node<ipc::Service>,
    topic: &'static TopicInfo,
) -> Result<crate::ports::EventService, BusError> {
    let service_name = ServiceName::new(topic.name).map_err(|e| BusError::Service {
        topic: topic.name,
        source: ipc(e),
    })?;
    crate::ports::event_service(node, &service_name, topic.name)
}

/// A notifier that wakes the subscribers of `topic` on `node` (the link's own: the link
/// relays no notification its own node sent, so this one wakes this host's subscribers
/// only).
pub fn topic_notifier(
    node: &Node<ipc::Service>,
    topic: &'static TopicInfo,
) -> Result<Notifier<ipc::Service>, BusError> {
    topic_events(node, topic)?
        .notifier_builder()
        .create()
        .map_err(|e| BusError::Port {
            topic: topic.name,
            port: "notifier",
            source: ipc(e),
        })
}

impl Bus {
    /// This bus's iceoryx2 config with the topics' settings as its defaults (the mirrors of
    /// the other host's services are created with those).
    pub fn link_config(&self) -> Config {
        let mut config = self.config().clone();
        crate::ports::topic_defaults(&mut config);
        config
    }

    /// A listener woken whenever a message is sent on `topic`, which reads none (the link
    /// wakes on what leaves the host, which its bridge reads).
    pub fn topic_listener(&self, topic: &'static TopicInfo) -> Result<Listener, BusError> {
        topic_events(self.node(), topic)?
            .listener_builder()
            .create()
            .map_err(|e| BusError::Port {
                topic: topic.name,
                port: "listener",
                source: ipc(e),
            })
    }
}
