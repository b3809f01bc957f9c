//! [`EncoderPosterior`]: the current task's posterior given at once by the model's
//! [`ContextEncoder`] from the [`TaskWindow`]'s rows, instead of inferred by optimisation.
//! A row's factor depends on the row alone, so each is encoded once, when it enters the
//! window, and kept until it leaves; a tick costs one encoder pass of one row.

use crate::model::context_encoder::ContextEncoder;
use crate::model::ensemble_mlp::Workspace;
use crate::model::gaussian::Gaussian;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
#[cfg(doc)]
use crate::model::task_window::TaskWindow;
use crate::model::transitions::Transitions;

/// The cached factors and the posterior they give.
#[derive(Debug, Clone)]
pub struct EncoderPosterior {
    /// The posterior.
    pub q: Gaussian,
    dims: usize,
    /// Factors of the cached rows, oldest first, `rows × 2 dims`.
    factors: Vec<f32>,
    first_id: u64,
    next_id: u64,
    ws: Workspace,
    input: Vec<f32>,
}

impl EncoderPosterior {
    /// The prior, for `model`'s encoder (`None` if it has none).
    pub fn new(model: &ProbabilisticEnsemble) -> Option<Self> {
        let e = model.encoder.as_ref()?;
        Some(Self {
            q: Gaussian::prior(e.latent_dims),
            dims: e.latent_dims,
            factors: Vec::new(),
            first_id: 0,
            next_id: 0,
            ws: Workspace::new(e.net.shape(), 1),
            input: vec![0.0; e.input_dim()],
        })
    }

    /// Back to the prior (a task change).
    pub fn reset(&mut self) {
        self.factors.clear();
        self.first_id = self.next_id;
        self.q = Gaussian::prior(self.dims);
    }

    /// Follows `window` (oldest row id `first_id`): drops the rows that left, encodes the
    /// rows that entered, and combines. Returns the rows encoded. A window that does not
    /// continue the cached one is encoded afresh.
    pub fn update(
        &mut self,
        model: &ProbabilisticEnsemble,
        window: &Transitions,
        first_id: u64,
    ) -> u64 {
        let Some(e) = model.encoder.as_ref() else {
            return 0;
        };
        let w = 2 * self.dims;
        let end_id = first_id + window.rows() as u64;
        if first_id < self.first_id || first_id > self.next_id || end_id < self.next_id {
            self.factors.clear();
            self.first_id = first_id;
            self.next_id = first_id;
        }
        let gone = (first_id - self.first_id) as usize;
        self.factors.drain(..gone * w);
        self.first_id = first_id;
        let (f, d) = (e.feature_dim, e.target_dim);
        let mut encoded = 0;
        while self.next_id < end_id {
            let i = (self.next_id - first_id) as usize;
            model
                .input_norm
                .apply(&window.inputs[i * f..(i + 1) * f], &mut self.input[..f]);
            model
                .target_norm
                .apply(&window.targets[i * d..(i + 1) * d], &mut self.input[f..]);
            e.encode(&self.input, &mut self.ws);
            self.factors.extend_from_slice(self.ws.output());
            self.next_id += 1;
            encoded += 1;
        }
        self.q = ContextEncoder::combine(&self.factors, self.dims, |_| true);
        encoded
    }
}
