//! `tunnel`: joins this host's bus to another host's over iceoryx2's link tunnel (Zenoh),
//! for a run split across two hosts (the drone side and a base station).
//!
//! - Only the topics `[tunnel]` names cross, each one way, and the clock handshake's.
//! - The Zenoh session meets only the endpoints named (no multicast scouting, no gossip).
//! - Reactive: a message crosses when it is sent, not at the next poll.
//! - The clock: the drone side leads, the base station follows ([`clock_role`]).
#![warn(missing_docs)]

pub mod arrivals;
pub mod clock_role;
pub mod clock_sync;
pub mod config;
pub mod discovery;
pub mod local_services;
pub mod peer;
pub mod run;
pub mod shared_carrier;
pub mod zenoh_config;
