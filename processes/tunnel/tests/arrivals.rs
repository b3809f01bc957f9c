//! `tunnel::arrivals`: a sample that reaches this host without a notification (as the
//! link's mirror publishes it, or with its notification gone ahead of it) wakes the topic's
//! subscribers once the tunnel's turn has seen it, and nothing is woken when nothing came.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use harness::DomainGuard;
use iceoryx2::prelude::*;
use runtime::{Bus, BusConfig};
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::PayloadObservation;
use tunnel::arrivals::Arrivals;

#[test]
fn a_sample_that_came_without_a_notification_wakes_its_subscribers() {
    let domain = DomainGuard::new("arrivals");
    let cfg = BusConfig::with_prefix(domain.prefix());
    let bus = Bus::open(&cfg, "tunnel").unwrap();
    let config = bus.link_config();
    let link_node = runtime::link::link_node(&config, "tunnel.link").unwrap();
    // The link's way: the mirror created with the topics' defaults, a plain publisher on the
    // link's node, no notification.
    let service = link_node
        .service_builder(&ServiceName::new(PAYLOAD_OBSERVATION.info.name).unwrap())
        .publish_subscribe::<PayloadObservation>()
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let app = Bus::open(&cfg, "app").unwrap();
    let subscriber = app.subscriber(PAYLOAD_OBSERVATION, 4).unwrap();
    let mut arrivals = Arrivals::open(&bus, &link_node, &[&PAYLOAD_OBSERVATION.info]).unwrap();
    assert_eq!(arrivals.len(), 1);
    subscriber.consume_wakeups().unwrap();
    arrivals.wake().unwrap();
    assert_eq!(arrivals.notified, 0, "nothing came, nothing is woken");

    publisher.send_copy(PayloadObservation::default()).unwrap();
    assert!(
        !subscriber.wait_wakeup(Duration::from_millis(50)).unwrap(),
        "the plain publisher woke the subscriber: the test shows nothing"
    );
    arrivals.wake().unwrap();
    assert!(subscriber.wait_wakeup(Duration::from_secs(1)).unwrap());
    assert!(subscriber.receive().unwrap().is_some());
    assert_eq!(arrivals.notified, 1);
}
