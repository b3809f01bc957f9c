//! The simulator's payload event schedule, in process: each event due at the first tick
//! from its time, in order, each a new task epoch announced by its `TaskEvent`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use shared_types::TaskEventKind;
use sim_world::config::{PayloadEvent, PayloadEventKind};
use sim_world::event_schedule::EventSchedule;

fn event(at_s: f64, kind: PayloadEventKind, length: f64, latent: f32) -> PayloadEvent {
    PayloadEvent {
        at_s,
        kind,
        string_length_m: length,
        payload_mass_kg: 0.02,
        latent: vec![latent],
    }
}

/// Every tick's due events, as (tick, kind, epoch, length), over `ticks` ticks of 0.25 s.
fn flown(events: &[PayloadEvent], ticks: u64) -> Vec<(u64, TaskEventKind, u32, f64)> {
    let mut s = EventSchedule::new(events);
    let mut out = Vec::new();
    for k in 0..ticks {
        while let Some(c) = s.next_due(k as f64 * 0.25, k, 1000 + k) {
            assert_eq!(c.event.header.step, k);
            assert_eq!(c.event.header.stamp_ns, 1000 + k);
            let kind = c.event.kind().unwrap();
            out.push((k, kind, c.event.task_epoch, c.string_length_m));
        }
    }
    out
}

#[test]
fn a_pickup_and_a_dropoff_are_due_at_the_first_tick_from_their_time_each_a_new_epoch() {
    let events = [
        event(2.1, PayloadEventKind::Pickup, 0.18, -1.0),
        event(5.0, PayloadEventKind::Dropoff, 0.5, 1.0),
    ];
    // 2.1 s falls between ticks 8 (2.0 s) and 9 (2.25 s); 5.0 s is tick 20 exactly.
    assert_eq!(
        flown(&events, 40),
        [
            (9, TaskEventKind::Pickup, 1, 0.18),
            (20, TaskEventKind::Dropoff, 2, 0.0)
        ]
    );
}

#[test]
fn events_due_at_one_tick_all_come_in_order_and_none_comes_twice() {
    let events = [
        event(0.0, PayloadEventKind::Pickup, 0.18, -1.0),
        event(0.0, PayloadEventKind::Dropoff, 0.0, -2.0),
        event(0.1, PayloadEventKind::Pickup, 0.30, 1.0),
    ];
    let got = flown(&events, 4);
    assert_eq!(
        got,
        [
            (0, TaskEventKind::Pickup, 1, 0.18),
            (0, TaskEventKind::Dropoff, 2, 0.0),
            (1, TaskEventKind::Pickup, 3, 0.30)
        ]
    );
    // Past the flight's end nothing is left; an event after it never comes.
    let late = [event(100.0, PayloadEventKind::Pickup, 0.18, -1.0)];
    assert!(flown(&late, 40).is_empty());
}

#[test]
fn a_change_carries_the_new_payload_its_latent_and_a_label_naming_the_string() {
    let events = [event(0.0, PayloadEventKind::Pickup, 0.3, 1.0)];
    let mut s = EventSchedule::new(&events);
    let c = s.next_due(0.0, 0, 0).unwrap();
    assert_eq!((c.string_length_m, c.payload_mass_kg), (0.3, 0.02));
    assert_eq!(c.latent, [1.0]);
    assert_eq!(c.event.label.as_str(), "0.30 m");
    assert!(s.next_due(10.0, 40, 0).is_none());
    // A tick's time in floats may fall a hair short of the event's: 3 · 0.3 s is
    // 0.8999999999999999, and the event at 0.9 s is due at that tick.
    let events = [event(0.9, PayloadEventKind::Pickup, 0.18, -1.0)];
    let mut s = EventSchedule::new(&events);
    let tick_3 = std::hint::black_box(3.0) * 0.3;
    assert!(tick_3 < 0.9);
    assert!(s.next_due(tick_3, 3, 0).is_some());
}
