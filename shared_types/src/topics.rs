//! The topic table: every service name with its message type, nominal rate and deadline, in
//! one place, used by publishers, subscribers and the logger alike.

use core::marker::PhantomData;
use core::time::Duration;

use crate::{
    ClockOffset, ClockProbe, ClockReply, DroneTelemetry, Health, LatentEstimate, LogLine,
    PayloadObservation, PlanDiagnostics, QuadcopterSample, SimGroundTruth, TaskEvent,
    VelocityCommand, Waypoints, WireMessage,
};

/// Largest receive buffer any subscriber may ask for (the logger asks for all of it).
pub const MAX_SUBSCRIBER_BUFFER: usize = 256;
/// Publishers one topic may have at once.
pub const MAX_PUBLISHERS: usize = 8;
/// Subscribers one topic may have at once.
pub const MAX_SUBSCRIBERS: usize = 8;
/// Nodes one topic may be opened by at once.
pub const MAX_NODES: usize = 24;

/// A topic's properties, independent of its message type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopicInfo {
    /// iceoryx2 service name (the event service that wakes subscribers has the same name).
    pub name: &'static str,
    /// Versioned message type name.
    pub type_name: &'static str,
    /// Nominal publish rate in real time.
    pub rate_hz: f64,
    /// Longest gap between messages a subscriber accepts before it reports a missed deadline
    /// (real time only); `None` for sporadic topics.
    pub deadline: Option<Duration>,
    /// Messages a late-joining subscriber receives on connect.
    pub history: usize,
}

/// A topic carrying messages of type `T`.
#[derive(Debug)]
pub struct Topic<T> {
    /// The type-independent properties.
    pub info: TopicInfo,
    _message: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T: WireMessage> Topic<T> {
    const fn new(name: &'static str, rate_hz: f64, deadline_ms: u64, history: usize) -> Self {
        Self {
            info: TopicInfo {
                name,
                type_name: T::TYPE_NAME,
                rate_hz,
                deadline: if deadline_ms == 0 {
                    None
                } else {
                    Some(Duration::from_millis(deadline_ms))
                },
                history,
            },
            _message: PhantomData,
        }
    }
}

/// Called once per topic by [`visit_topics`] with the topic's message type.
pub trait TopicVisitor {
    /// Handles one topic.
    fn visit<T: WireMessage>(&mut self, topic: Topic<T>);
}

macro_rules! topic_table {
    ($( $(#[doc = $doc:literal])* $const_name:ident : $ty:ty = ($name:literal, $rate:expr, $deadline_ms:expr, $history:expr); )*) => {
        $(
            $(#[doc = $doc])*
            pub const $const_name: Topic<$ty> = Topic::new($name, $rate, $deadline_ms, $history);
        )*

        /// Every topic, in table order.
        pub const ALL_TOPICS: &[TopicInfo] = &[$($const_name.info),*];

        /// Calls `visitor` once per topic, with its message type.
        pub fn visit_topics<V: TopicVisitor>(visitor: &mut V) {
            $( visitor.visit($const_name); )*
        }
    };
}

topic_table! {
    /// Payload seen by the camera: camera rate (30 Hz) in real time, one per tick in lockstep.
    PAYLOAD_OBSERVATION: PayloadObservation = ("latent_flight/payload_observation", 30.0, 250, 0);
    /// Drone state from the Tello link (10 Hz).
    DRONE_TELEMETRY: DroneTelemetry = ("latent_flight/drone_telemetry", 10.0, 500, 0);
    /// Velocity command, one per tick (4 Hz). A command is sent within the plan budget after
    /// its tick starts, so gaps vary up to period + budget; the topic deadline is two periods,
    /// the longest any command holds (each command also carries its own `deadline_ns`).
    VELOCITY_COMMAND: VelocityCommand = ("latent_flight/velocity_command", 4.0, 500, 0);
    /// Latent posterior, one per tick; a late joiner gets the latest.
    LATENT_ESTIMATE: LatentEstimate = ("latent_flight/latent_estimate", 4.0, 500, 1);
    /// Planner diagnostics, one per tick.
    PLAN_DIAGNOSTICS: PlanDiagnostics = ("latent_flight/plan_diagnostics", 4.0, 0, 0);
    /// Path targets, one per tick.
    WAYPOINTS: Waypoints = ("latent_flight/waypoints", 4.0, 0, 0);
    /// Mission phase changes (sporadic); a late joiner gets the last few.
    TASK_EVENT: TaskEvent = ("latent_flight/task_event", 0.0, 0, 4);
    /// Every process's health, about 1 Hz each.
    HEALTH: Health = ("latent_flight/health", 1.0, 3000, 0);
    /// Simulator ground truth, for evaluation only.
    SIM_GROUND_TRUTH: SimGroundTruth = ("latent_flight/sim_ground_truth", 4.0, 0, 0);
    /// The 12-D quadcopter experiment's samples (simulation and its datasets only).
    SIM_QUADCOPTER: QuadcopterSample = ("latent_flight/sim_quadcopter", 20.0, 0, 0);
    /// Every process's log lines (sporadic), as they are written to its stderr.
    LOG_LINE: LogLine = ("latent_flight/log", 0.0, 0, 0);
    /// Clock probes from a host that follows the run's clock over the tunnel (2 Hz).
    CLOCK_PROBE: ClockProbe = ("latent_flight/clock_probe", 2.0, 0, 0);
    /// The leading host's replies to the probes.
    CLOCK_REPLY: ClockReply = ("latent_flight/clock_reply", 2.0, 0, 0);
    /// A following host's estimate of the leader's clock (its own bus only); a process that
    /// starts late gets the latest.
    CLOCK_OFFSET: ClockOffset = ("latent_flight/clock_offset", 2.0, 0, 1);
}

/// The topic with this service name, if any.
pub fn topic_by_name(name: &str) -> Option<&'static TopicInfo> {
    ALL_TOPICS.iter().find(|t| t.name == name)
}

/// The namespace every service name starts with.
pub const NAMESPACE: &str = "latent_flight/";

/// The topic with this name, with or without the [`NAMESPACE`] (mission files name topics
/// without it: `velocity_command`).
pub fn topic_by_short_name(name: &str) -> Option<&'static TopicInfo> {
    let short = name.strip_prefix(NAMESPACE).unwrap_or(name);
    ALL_TOPICS.iter().find(|t| t.short_name() == short)
}

impl TopicInfo {
    /// The service name without the [`NAMESPACE`].
    pub fn short_name(&self) -> &'static str {
        self.name.strip_prefix(NAMESPACE).unwrap_or(self.name)
    }
}
