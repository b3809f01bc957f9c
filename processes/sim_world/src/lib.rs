//! The simulator as a process, as a library: its config, its payload event schedule, the
//! camera's output, the loops of its clocks (lockstep, real time, link mode) and the
//! dataset collectors; `main.rs` is the thin shell.

pub mod camera_out;
pub mod collect;
pub mod collect_quad;
pub mod config;
pub mod event_schedule;
mod link_mode;
mod realtime;
pub mod run;
pub mod world_node;
