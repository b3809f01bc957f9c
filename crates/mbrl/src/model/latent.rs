//! Latent context variables: a task's posterior q(z) = N(μ, diag σ²) against the prior
//! N(0, I), the KL term of the ELBO, and the meta-training settings (DESIGN.md §1). Online
//! inference of the current task's posterior is [`crate::model::online_posterior`].

/// A diagonal Gaussian over z.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    /// Means.
    pub mean: Vec<f32>,
    /// Log standard deviations.
    pub log_sigma: Vec<f32>,
}

impl Gaussian {
    /// The prior N(0, I).
    pub fn prior(dims: usize) -> Self {
        Self {
            mean: vec![0.0; dims],
            log_sigma: vec![0.0; dims],
        }
    }

    /// Dimensions.
    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// Standard deviation of dimension `i`.
    pub fn sigma(&self, i: usize) -> f32 {
        self.log_sigma[i].exp()
    }

    /// KL(q ‖ N(0, I)) and its gradients w.r.t. mean and log σ (added into the slices).
    pub fn kl_to_prior(&self, d_mean: &mut [f32], d_log_sigma: &mut [f32], weight: f32) -> f32 {
        let mut kl = 0.0;
        for i in 0..self.dims() {
            let (m, ls) = (self.mean[i], self.log_sigma[i]);
            let var = (2.0 * ls).exp();
            kl += 0.5 * (var + m * m - 1.0) - ls;
            d_mean[i] += weight * m;
            d_log_sigma[i] += weight * (var - 1.0);
        }
        kl
    }
}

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
