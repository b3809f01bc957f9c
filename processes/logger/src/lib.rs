//! The logger as a library: its config and loop (`run`), the log it writes (`sink`), the losses it counts (`loss`); `main.rs` is the thin shell.

pub mod loss;
pub mod run;
pub mod sink;
