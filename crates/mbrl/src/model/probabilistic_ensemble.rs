//! [`ProbabilisticEnsemble`]: the PETS dynamics model, an ensemble of Gaussian MLPs that
//! predict the change of the observation from z-scored inputs.

use crate::model::ensemble_mlp::{EnsembleMlp, EnsembleShape, Workspace};
use crate::model::gaussian_nll::LogVarBounds;
use crate::model::normalizer::Normalizer;

/// The network, its log-variance bounds and its input normaliser.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbabilisticEnsemble {
    /// The B networks; outputs are `2 × output_dim` (mean, raw log-variance).
    pub net: EnsembleMlp,
    /// Soft log-variance bounds.
    pub bounds: LogVarBounds,
    /// Input z-scoring.
    pub input_norm: Normalizer,
    /// Target z-scoring: the network predicts normalised deltas, so that the log-variance
    /// bounds (−10..0.5) fit every dimension, however small its raw changes (the blob area
    /// changes by ~1e-4 of the image per tick, below the bounds' e^−5 floor of σ).
    pub target_norm: Normalizer,
    /// Members ranked best by hold-out error, best first (all members until trained).
    pub elites: Vec<usize>,
    /// Latent dimensions: the last inputs of the network are z (0: no latent).
    pub latent_dims: usize,
    /// The training tasks' posteriors, after meta-training (empty without latent).
    pub latents: Vec<crate::model::gaussian::Gaussian>,
    /// A context encoder trained with the network, which gives z from the current task's
    /// transitions (`context_encoder`); `None`: z is inferred (or there is none).
    pub encoder: Option<crate::model::context_encoder::ContextEncoder>,
}

impl ProbabilisticEnsemble {
    /// An initialised ensemble for `input_dim` inputs and `output_dim` predicted dimensions.
    pub fn new(
        members: usize,
        input_dim: usize,
        hidden: Vec<usize>,
        output_dim: usize,
        activation: crate::model::ensemble_mlp::Activation,
        uniform: impl FnMut() -> f32,
    ) -> Self {
        let shape = EnsembleShape {
            members,
            input_dim,
            hidden,
            output_dim: 2 * output_dim,
            activation,
        };
        Self {
            net: EnsembleMlp::init(shape, uniform),
            bounds: LogVarBounds::initial(output_dim),
            input_norm: Normalizer::identity(input_dim),
            target_norm: Normalizer::identity(output_dim),
            elites: (0..members).collect(),
            latent_dims: 0,
            latents: Vec::new(),
            encoder: None,
        }
    }

    /// Declares the last `dims` of the inputs as the latent z.
    pub fn with_latent(mut self, dims: usize) -> Self {
        self.latent_dims = dims.min(self.input_dim());
        self
    }

    /// Members.
    pub fn members(&self) -> usize {
        self.net.shape().members
    }

    /// Raw input width.
    pub fn input_dim(&self) -> usize {
        self.net.shape().input_dim
    }

    /// Predicted dimensions.
    pub fn output_dim(&self) -> usize {
        self.bounds.max.len()
    }

    /// Normalises member-major raw inputs into `out` (same layout).
    pub fn normalise(&self, raw: &[f32], out: &mut [f32]) {
        let d = self.input_dim();
        for (r, o) in raw.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
            self.input_norm.apply(r, o);
        }
    }

    /// Mean and bounded log-variance of each member's prediction of the raw delta for the
    /// workspace's last forward pass, written as `members × rows × d` each.
    pub fn split_output(&self, ws: &Workspace, mean: &mut [f32], logvar: &mut [f32]) {
        let d = self.output_dim();
        let t = &self.target_norm;
        for (r, out) in ws.output().chunks_exact(2 * d).enumerate() {
            for j in 0..d {
                mean[r * d + j] = out[j] * t.std[j] + t.mean[j];
                logvar[r * d + j] = self.bounds.bound(j, out[d + j]).0 + 2.0 * t.std[j].ln();
            }
        }
    }
}
