//! `teleop`: the drone flown by hand through the pipeline, by keyboard (or a gamepad,
//! [`gamepad`], while its enable button is held). The terminal is put
//! in raw mode; a reader thread decodes the keys ([`keys`]) and hands them over a channel to
//! the node ([`TeleopNode`]), which each control tick turns them into a `VelocityCommand` of
//! source `manual` ([`Sticks`]: each axis holds while its key repeats and drops to zero
//! 0.5 s after it, the dead-man rule). The link flies these only when the mission's
//! `[tello_link] pilot` is `manual`, so a planner and teleop never command at once. `q` or
//! Ctrl-C ends teleop, and the run with it: its ordered stop lands the drone. Under the
//! launcher the terminal is handed to teleop (`[launch] terminal = "teleop"`).
#![warn(missing_docs)]

pub mod config;
pub mod gamepad;
pub mod input;
pub mod keys;
mod node;
pub mod sticks;
pub mod terminal;

pub use config::TeleopConfig;
pub use node::{TeleopInputs, TeleopNode, TeleopOutputs};
pub use sticks::Sticks;
