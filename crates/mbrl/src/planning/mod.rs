//! Planning: trajectory optimisers over an [`objective::Objective`].

pub mod cem;
pub mod objective;
pub mod random_shooting;
