//! `explorer`: data collection through the real pipeline. Each tick, the newest observation
//! from the camera tracker goes through the smoothed random explorer of `sim_world collect`
//! (one definition, `sim::RandomExplorer`) and the safety bounds of [`Guard`] (steer back
//! when the payload nears an edge or is lost, speed and height limits, hover and then go
//! silent on a lost track so the link lands the drone); the command goes to the Tello link,
//! which flies it when the mission's `[tello_link] pilot` is `explorer`. A `TaskEvent` starts
//! each episode; the logger's log of the flight, labelled (`[dataset]`, `launch --label`,
//! or `train dataset label`), is a dataset. The logic is [`ExplorerNode`]; `main` drives it.
#![warn(missing_docs)]

mod config;
mod guard;
mod node;

pub use config::ExplorerConfig;
pub use guard::{Decision, Guard};
pub use node::{ExplorerInputs, ExplorerNode, ExplorerOutputs};
