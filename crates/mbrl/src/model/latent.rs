//! The latent context's meta-training settings (DESIGN.md §1): how the training tasks'
//! posteriors ([`Gaussian`]) are treated and weighted.

use crate::model::gaussian::Gaussian;

/// How the training tasks' latent values are treated.
#[derive(Debug, Clone, PartialEq)]
pub enum LatentMode {
    /// μ_k held at the known label of task k (e.g. −1 / +1 for 18 / 30 cm); σ_k learned.
    Structured {
        /// One label vector per task.
        labels: Vec<Vec<f32>>,
    },
    /// μ_k and σ_k learned freely.
    Unstructured {
        /// Training tasks.
        tasks: usize,
    },
}

/// Meta-training settings of the latent variables.
#[derive(Debug, Clone, PartialEq)]
pub struct LatentTraining {
    /// Latent dimensions (the model's last input columns).
    pub dims: usize,
    /// Structured or unstructured.
    pub mode: LatentMode,
    /// KL weight β (released: 0.1).
    pub beta: f32,
}

impl LatentTraining {
    /// Training tasks.
    pub fn tasks(&self) -> usize {
        match &self.mode {
            LatentMode::Structured { labels } => labels.len(),
            LatentMode::Unstructured { tasks } => *tasks,
        }
    }

    /// The initial posteriors: at the labels (structured, σ = 0.1) or the prior with a
    /// small deterministic spread of means, so tasks can separate (unstructured).
    pub fn initial_posteriors(&self) -> Vec<Gaussian> {
        match &self.mode {
            LatentMode::Structured { labels } => labels
                .iter()
                .map(|l| Gaussian {
                    mean: l.clone(),
                    log_sigma: vec![0.1f32.ln(); self.dims],
                })
                .collect(),
            LatentMode::Unstructured { tasks } => (0..*tasks)
                .map(|k| Gaussian {
                    mean: (0..self.dims)
                        .map(|i| 0.1 * ((k + i) as f32 - (*tasks as f32 - 1.0) / 2.0))
                        .collect(),
                    log_sigma: vec![0.0; self.dims],
                })
                .collect(),
        }
    }

    /// Whether the means are learned.
    pub fn learns_means(&self) -> bool {
        matches!(self.mode, LatentMode::Unstructured { .. })
    }
}
