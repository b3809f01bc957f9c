//! The camera tracker as a library: its config, its per-frame logic ([`observer`], tested
//! in process), its frame sources (`source`) and loops (`run`), and `calibrate` (HSV bounds
//! from a camera or a recording); `main.rs` is the thin shell.

pub mod calibrate;
pub mod config;
pub mod observer;
pub mod run;
pub mod source;
