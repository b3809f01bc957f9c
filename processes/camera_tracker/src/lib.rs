//! The camera tracker as a library: its config and its loop (`run`); `main.rs` is the thin shell.

pub mod run;
