//! Planning: trajectory optimisers over an [`objective::Objective`], the reference paths and
//! waypoint logic, and the tracking cost.

pub mod cem;
pub mod controllers;
pub mod cost;
pub mod model_objective;
pub mod objective;
pub mod paths;
pub mod point;
pub mod probe;
pub mod random_shooting;
mod rollout;
pub mod shared_inputs;
pub mod waypoints;
