//! [`EventSchedule`]: the mission's payload events (pickups, dropoffs) in flight-time
//! order, each due at the first tick from its time, with the `TaskEvent` that announces it.

use shared_types::{TaskEvent, TaskEventKind};

use crate::config::{PayloadEvent, PayloadEventKind};

/// A payload change that is due: what the world's payload becomes, and its announcement.
#[derive(Debug, Clone, PartialEq)]
pub struct PayloadChange {
    /// String length from now on (0: no payload).
    pub string_length_m: f64,
    /// Payload mass from now on (0: no payload).
    pub payload_mass_kg: f64,
    /// The new task's latent label.
    pub latent: Vec<f32>,
    /// The `TaskEvent` to publish (before the tick's observation: the estimator reads it
    /// first and starts a new task).
    pub event: TaskEvent,
}

/// The payload events still to come.
#[derive(Debug, Clone)]
pub struct EventSchedule<'a> {
    events: &'a [PayloadEvent],
    next: usize,
    epoch: u32,
}

/// Flight time within which an event counts as due (a tick's time is k · period, in floats).
const DUE_TOLERANCE_S: f64 = 1e-9;

impl<'a> EventSchedule<'a> {
    /// The schedule of `events` (in time order: the config checks it).
    pub fn new(events: &'a [PayloadEvent]) -> Self {
        Self {
            events,
            next: 0,
            epoch: 0,
        }
    }

    /// The next event due at flight time `t_s` (tick `step`, stamped `stamp_ns`), if any;
    /// call until `None` (several may be due at one tick). Each is a new task epoch.
    pub fn next_due(&mut self, t_s: f64, step: u64, stamp_ns: u64) -> Option<PayloadChange> {
        let e = self
            .events
            .get(self.next)
            .filter(|e| e.at_s <= t_s + DUE_TOLERANCE_S)?;
        self.next += 1;
        self.epoch += 1;
        let (length, mass, kind) = match e.kind {
            PayloadEventKind::Pickup => {
                (e.string_length_m, e.payload_mass_kg, TaskEventKind::Pickup)
            }
            PayloadEventKind::Dropoff => (0.0, 0.0, TaskEventKind::Dropoff),
        };
        let mut event = TaskEvent {
            kind: kind.to_wire(),
            task_epoch: self.epoch,
            label: shared_types::Text32::new(&format!("{length:.2} m")),
            ..Default::default()
        };
        event.header.step = step;
        event.header.stamp_ns = stamp_ns;
        Some(PayloadChange {
            string_length_m: length,
            payload_mass_kg: mass,
            latent: e.latent.clone(),
            event,
        })
    }
}
