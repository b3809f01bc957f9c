//! Model-based reinforcement learning for latent-flight (DESIGN.md §1): the PETS ensemble of
//! probabilistic networks with history and latent inputs, its ELBO meta-training and online
//! latent inference, and (later) the CEM planner. Pure computation: no IPC, no files but the
//! model files.
//!
//! So far: [`model::ensemble_mlp::EnsembleMlp`] (B MLPs evaluated together on a GEMM,
//! forward and backward on preallocated buffers), the PETS Gaussian head with learnable
//! soft log-variance bounds ([`model::gaussian_nll`]), and [`optim::adam::Adam`].
#![warn(missing_docs)]

pub mod inference;
pub mod model;
pub mod optim;
pub mod planning;
