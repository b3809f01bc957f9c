//! The watchdog as a library: who is alive (`liveness`, pure and unit-tested) and its loop (`run`); `main.rs` is the thin shell.

pub mod liveness;
pub mod run;
