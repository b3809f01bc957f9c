//! Opening a topic's two iceoryx2 services (publish-subscribe for the data, event for the
//! wake-up) with the same settings in every role, as iceoryx2 requires.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use shared_types::topics::{MAX_NODES, MAX_PUBLISHERS, MAX_SUBSCRIBERS, MAX_SUBSCRIBER_BUFFER};
use shared_types::{Topic, WireMessage};

use crate::bus::Bus;
use crate::error::{ipc, BusError};

pub(crate) type DataService<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;
pub(crate) type EventService = event::PortFactory<ipc::Service>;

pub(crate) fn open_services<T: WireMessage>(
    bus: &Bus,
    topic: Topic<T>,
) -> Result<(DataService<T>, EventService), BusError> {
    let name = topic.info.name;
    let service_err = |e: Box<dyn std::error::Error + Send + Sync>| BusError::Service {
        topic: name,
        source: e,
    };
    let service_name = ServiceName::new(name).map_err(|e| service_err(ipc(e)))?;
    let data = bus
        .node()
        .service_builder(&service_name)
        .publish_subscribe::<T>()
        // Safe overflow: a slow subscriber (the logger) loses its oldest message, which it
        // sees as a sequence gap; the publisher is never blocked.
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(MAX_SUBSCRIBER_BUFFER)
        .history_size(topic.info.history)
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| service_err(ipc(e)))?;
    let events = event_service(bus.node(), &service_name, name)?;
    Ok((data, events))
}

/// The event service that wakes the subscribers of the data service `name` (the same
/// settings in every role).
pub(crate) fn event_service(
    node: &Node<ipc::Service>,
    service_name: &ServiceName,
    name: &'static str,
) -> Result<EventService, BusError> {
    node.service_builder(service_name)
        .event()
        .max_notifiers(MAX_PUBLISHERS)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| BusError::Service {
            topic: name,
            source: ipc(e),
        })
}

/// Makes the settings every topic's services are opened with the defaults of `config`: the
/// settings a link (the tunnel) creates the mirror of another host's service with, so that
/// this host's processes open the mirror as they would have created it. The history is the
/// largest any topic has (a service may offer more history than a subscriber asks for).
pub(crate) fn topic_defaults(config: &mut iceoryx2::config::Config) {
    let history = shared_types::topics::ALL_TOPICS
        .iter()
        .map(|t| t.history)
        .max()
        .unwrap_or(0);
    let ps = &mut config.defaults.publish_subscribe;
    ps.enable_safe_overflow = true;
    ps.subscriber_max_buffer_size = MAX_SUBSCRIBER_BUFFER;
    ps.publisher_history_size = history;
    ps.max_publishers = MAX_PUBLISHERS;
    ps.max_subscribers = MAX_SUBSCRIBERS;
    ps.max_nodes = MAX_NODES;
    let ev = &mut config.defaults.event;
    ev.max_notifiers = MAX_PUBLISHERS;
    ev.max_listeners = MAX_SUBSCRIBERS;
    ev.max_nodes = MAX_NODES;
}
