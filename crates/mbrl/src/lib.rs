//! Model-based reinforcement learning for latent-flight (DESIGN.md §1): the PETS ensemble of
//! probabilistic networks with history and latent inputs, its ELBO meta-training and online
//! latent inference ([`model`], [`optim`]), the CEM planner over TS∞ rollouts
//! ([`planning`]), and the frozen network's inference kernels the planner runs on
//! ([`inference`]). Pure computation: no IPC, no files but the model files.
#![warn(missing_docs)]

pub mod inference;
pub mod model;
pub mod optim;
pub mod planning;
