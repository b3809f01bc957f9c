//! `mpc_planner`: each tick, the latest observation (and, for the `latent` controller, the
//! tick's latent estimate) goes through the configured controller; the command is published
//! with its diagnostics and the waypoints. Lockstep: waits for observation k and estimate k,
//! answers command k. The logic is [`PlannerNode`]; `main` drives it on the bus
//! ([`runtime::drive`]), `replay` over a recorded flight.
#![warn(missing_docs)]

mod config;
mod controller;
mod node;

pub use config::PlannerConfig;
pub use node::{PlannerInputs, PlannerNode, PlannerOutputs};
