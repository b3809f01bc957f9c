//! [`Gaussian`]: a task's latent posterior q(z) = N(μ, diag σ²), against the prior N(0, I)
//! with the KL term of the ELBO. Online inference of the current task's posterior is
//! `online_posterior`; meta-training's settings are `latent`.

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
