//! [`ContextEncoder`]: the context-encoder comparison (PEARL, Rakelly et al. 2019; CaDM,
//! Lee et al. 2020): a network that reads the current task's transitions and gives z at
//! once, trained jointly with the dynamics ensemble, in place of inferring z by
//! optimisation. It separates "the information is not in the transitions" (the encoder
//! cannot find it either) from "the inference is slow" (the encoder has it at once).
//!
//! Permutation-invariant as PEARL's: each transition (the model's normalised features and
//! normalised target) gives a Gaussian factor N(μᵢ, 1/wᵢ) per dimension, and the posterior
//! is their product with the prior N(0, 1):
//!
//!   precision P = 1 + Σ wᵢ,  mean = Σ wᵢ μᵢ / P,  σ = P^(−½),
//!
//! so it narrows as transitions accumulate, as a posterior should, and a transition the
//! network finds uninformative can give wᵢ ≈ 0.

use crate::model::ensemble_mlp::{Activation, EnsembleMlp, EnsembleShape, Workspace};
use crate::model::gaussian::Gaussian;

/// Bound on a factor's log precision ln wᵢ: e^±10 keeps P finite over any window and the
/// gradient of a saturated factor at zero.
pub const LOG_PRECISION_BOUND: f32 = 10.0;

/// The encoder network: one MLP, transition → (μᵢ, ln wᵢ) per latent dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct ContextEncoder {
    /// One member; input `feature_dim + target_dim`, output `2 × latent_dims`.
    pub net: EnsembleMlp,
    /// Model features per transition (z excluded).
    pub feature_dim: usize,
    /// Target dimensions per transition.
    pub target_dim: usize,
    /// Latent dimensions.
    pub latent_dims: usize,
}

impl ContextEncoder {
    /// An initialised encoder.
    pub fn new(
        feature_dim: usize,
        target_dim: usize,
        latent_dims: usize,
        hidden: Vec<usize>,
        activation: Activation,
        uniform: impl FnMut() -> f32,
    ) -> Self {
        let shape = EnsembleShape {
            members: 1,
            input_dim: feature_dim + target_dim,
            hidden,
            output_dim: 2 * latent_dims,
            activation,
        };
        Self {
            net: EnsembleMlp::init(shape, uniform),
            feature_dim,
            target_dim,
            latent_dims,
        }
    }

    /// Input width: features, then target.
    pub fn input_dim(&self) -> usize {
        self.feature_dim + self.target_dim
    }

    /// The factors of `ws.rows()` transitions (`rows × input_dim`, normalised as the model
    /// normalises them) into `ws.output()`: `rows × (μ, ln w)`.
    pub fn encode(&self, inputs: &[f32], ws: &mut Workspace) {
        self.net.forward(inputs, ws);
    }

    /// One factor's (μ, w) in dimension `j` from its row of the network's output.
    fn factor(row: &[f32], dz: usize, j: usize) -> (f32, f32) {
        let lw = row[dz + j].clamp(-LOG_PRECISION_BOUND, LOG_PRECISION_BOUND);
        (row[j], lw.exp())
    }

    /// The posterior of the factors in `factors` (`rows × 2 dz`; rows whose `active` is
    /// false are left out) and the prior.
    pub fn combine(factors: &[f32], dz: usize, active: impl Fn(usize) -> bool) -> Gaussian {
        let mut q = Gaussian::prior(dz);
        for j in 0..dz {
            let (mut p, mut s) = (1.0f64, 0.0f64);
            for (i, row) in factors.chunks_exact(2 * dz).enumerate() {
                if active(i) {
                    let (mu, w) = Self::factor(row, dz, j);
                    p += f64::from(w);
                    s += f64::from(w * mu);
                }
            }
            q.mean[j] = (s / p) as f32;
            q.log_sigma[j] = (-0.5 * p.ln()) as f32;
        }
        q
    }

    /// The gradient w.r.t. the factors (`d_factors`, same layout; zero for inactive rows)
    /// of a loss whose gradient w.r.t. `q = combine(factors)` is (`d_mean`, `d_log_sigma`).
    pub fn combine_backward(
        factors: &[f32],
        dz: usize,
        active: impl Fn(usize) -> bool,
        q: &Gaussian,
        d_mean: &[f32],
        d_log_sigma: &[f32],
        d_factors: &mut [f32],
    ) {
        for (i, (row, d)) in factors
            .chunks_exact(2 * dz)
            .zip(d_factors.chunks_exact_mut(2 * dz))
            .enumerate()
        {
            d.fill(0.0);
            if !active(i) {
                continue;
            }
            for j in 0..dz {
                // 1/P = σ².
                let inv_p = (2.0 * q.log_sigma[j]).exp();
                let (mu, w) = Self::factor(row, dz, j);
                d[j] = d_mean[j] * w * inv_p;
                let raw = row[dz + j];
                if raw.abs() < LOG_PRECISION_BOUND {
                    d[dz + j] = (d_mean[j] * (mu - q.mean[j]) - 0.5 * d_log_sigma[j]) * w * inv_p;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn factors_combine_as_a_product_of_gaussians_with_the_prior() {
        // Two factors in 1-D: N(1, 1/e^0) and N(3, 1/e^ln 3): P = 1 + 1 + 3 = 5.
        let f = [1.0, 0.0, 3.0, 3f32.ln(), 99.0, 0.0];
        let q = ContextEncoder::combine(&f, 1, |i| i < 2);
        assert!((q.mean[0] - (1.0 + 9.0) / 5.0).abs() < 1e-6, "{q:?}");
        assert!((q.sigma(0) - 5f32.powf(-0.5)).abs() < 1e-6);
        // No factor: the prior.
        assert_eq!(
            ContextEncoder::combine(&f, 1, |_| false),
            Gaussian::prior(1)
        );
    }

    #[test]
    fn the_combination_s_gradient_matches_finite_differences() {
        let f = vec![0.4f32, -0.3, 1.2, 0.8, -0.7, 0.1, 0.2, -1.5];
        let (dm, dl) = ([0.7f32, -0.4], [0.3f32, 0.9]);
        let loss = |f: &[f32]| {
            let q = ContextEncoder::combine(f, 2, |_| true);
            (0..2)
                .map(|j| dm[j] * q.mean[j] + dl[j] * q.log_sigma[j])
                .sum::<f32>()
        };
        let q = ContextEncoder::combine(&f, 2, |_| true);
        let mut d = vec![0.0; f.len()];
        ContextEncoder::combine_backward(&f, 2, |_| true, &q, &dm, &dl, &mut d);
        for i in 0..f.len() {
            let (mut a, mut b) = (f.clone(), f.clone());
            a[i] += 1e-3;
            b[i] -= 1e-3;
            let num = (loss(&a) - loss(&b)) / 2e-3;
            assert!(
                (num - d[i]).abs() < 2e-3,
                "factor {i}: {num} against {}",
                d[i]
            );
        }
    }
}
