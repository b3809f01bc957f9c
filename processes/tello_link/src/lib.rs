//! `tello_link`: the Tello SDK client as a process. Handshake (with retries), battery check,
//! take-off; then every `VelocityCommand` becomes `rc` (scaled by config, re-sent at a steady
//! rate), state packets become `DroneTelemetry`, and the drone-side failsafes run here: hover
//! (`rc 0 0 0 0`) once a command's deadline passes, land after a configured silence or on a
//! low battery, land on shutdown. The protocol is [`LinkMachine`] (pure, unit-tested); `run`
//! is its UDP and bus shell.
#![warn(missing_docs)]

mod config;
mod link_machine;
mod run;
mod telemetry;

pub use config::{is_local, LinkConfig, Pilot};
pub use link_machine::{
    Action, Counters, Input, LinkMachine, Start, AIRBORNE_CM, FIRST_STATE_WAIT, HOVER,
    LAND_REPLY_WAIT, LAND_TRIES, STATE_SILENCE, TAKEOFF_TRIES,
};
pub use run::run;
pub use telemetry::from_state;
