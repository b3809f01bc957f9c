//! `latent_estimator`: forms transitions (o_k, a_k, o_{k+1}) from the observations and the
//! commands of each tick, keeps those since the last task change (`TaskEvent`), runs online
//! inference of the latent posterior through the frozen model and publishes
//! `LatentEstimate{k}` every tick. Lockstep: a fixed number of inference steps per tick.
//! The logic is [`Estimator`], on the driver's ticks as [`EstimatorNode`].
#![warn(missing_docs)]

mod config;
mod estimator;
mod node;

pub use config::EstimatorConfig;
pub use estimator::Estimator;
pub use node::{EstimatorInputs, EstimatorNode, EstimatorOutputs};

/// The estimator's nice value (0 is everyone else's): inference is anytime and z changes
/// slowly, so when the cores are contended the planner and the camera must win (a late
/// command makes the drone hover; a late z costs nothing).
pub const ESTIMATOR_NICE: i32 = 10;
