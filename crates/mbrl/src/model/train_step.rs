//! [`TrainStep`]: one optimisation step of training, its buffers allocated once — the batch
//! of every member's bootstrap rows (normalised, history dropped out, z sampled from its
//! task's posterior by reparameterisation), the Gaussian NLL's gradients through the
//! network, the ELBO's gradients of the task posteriors, and the Adam updates.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::context_encoder::ContextEncoder;
use crate::model::context_training::ContextTrainer;
use crate::model::ensemble_mlp::{EnsembleMlp, Workspace};
use crate::model::gaussian::Gaussian;
use crate::model::gaussian_nll::{gaussian_nll, LogVarBounds};
use crate::model::latent::LatentTraining;
use crate::model::normalizer::Normalizer;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::model::trainer::TrainConfig;
use crate::model::transitions::Transitions;
use crate::optim::adam::Adam;

/// The widths training works with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Dims {
    /// Model input (features then z).
    pub din: usize,
    /// Targets.
    pub d: usize,
    /// Members.
    pub m: usize,
    /// Latent dimensions.
    pub dz: usize,
    /// Features (the data's inputs).
    pub f: usize,
}

/// The task of row `i` (0 without task labels).
pub(crate) fn task_of(data: &Transitions, i: usize) -> usize {
    data.tasks.get(i).map_or(0, |&t| t as usize)
}

/// The feature and target normalisers, fitted to the training rows.
pub(crate) struct Norms {
    pub features: Normalizer,
    pub targets: Normalizer,
}

impl Norms {
    pub(crate) fn pair(&self) -> (&Normalizer, &Normalizer) {
        (&self.features, &self.targets)
    }
}

/// One step's buffers and the optimisers.
pub(crate) struct TrainStep {
    dims: Dims,
    batch: usize,
    ws: Workspace,
    batch_in: Vec<f32>,
    batch_y: Vec<f32>,
    batch_task: Vec<usize>,
    batch_eps: Vec<f32>,
    d_out: Vec<f32>,
    d_in: Vec<f32>,
    grads: EnsembleMlp,
    d_bounds: LogVarBounds,
    d_post: Vec<Gaussian>,
    decay: Vec<f32>,
    adam: Adam,
    adam_z: Adam,
    share: Vec<f32>,
    /// Training rows per task (the ELBO's per-row share of each task's KL).
    task_rows: Vec<usize>,
}

impl TrainStep {
    /// Buffers for batches of `batch` rows per member of `model`, and `posteriors`' tasks
    /// with `task_rows` training rows each.
    pub(crate) fn new(
        model: &ProbabilisticEnsemble,
        cfg: &TrainConfig,
        dims: Dims,
        posteriors: &[Gaussian],
        task_rows: Vec<usize>,
    ) -> Self {
        let (m, b, din, d, dz) = (dims.m, cfg.batch_size.max(1), dims.din, dims.d, dims.dz);
        let shape = model.net.shape().clone();
        let mut sizes: Vec<usize> = Vec::new();
        let mut decay: Vec<f32> = Vec::new();
        for l in &model.net.layers {
            sizes.extend([l.weights.len(), l.bias.len()]);
            decay.extend([cfg.weight_decay, 0.0]);
        }
        sizes.extend([d, d]);
        decay.extend([0.0, 0.0]);
        Self {
            dims,
            batch: b,
            ws: Workspace::new(&shape, b),
            batch_in: vec![0.0; m * b * din],
            batch_y: vec![0.0; m * b * d],
            batch_task: vec![0; m * b],
            batch_eps: vec![0.0; m * b * dz],
            d_out: vec![0.0; m * b * 2 * d],
            d_in: vec![0.0; m * b * din],
            grads: EnsembleMlp::zeros(shape),
            d_bounds: LogVarBounds::zeros(d),
            d_post: posteriors
                .iter()
                .map(|q| Gaussian::prior(q.dims()))
                .collect(),
            adam: Adam::new(cfg.lr, &sizes),
            adam_z: Adam::new(cfg.lr, &vec![dz; 2 * posteriors.len()]),
            share: vec![0.0; posteriors.len()],
            task_rows,
            decay,
        }
    }

    /// Fills the batch of step `s` from each member's `bootstrap` rows.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn fill(
        &mut self,
        bootstrap: &[Vec<usize>],
        s: usize,
        data: &Transitions,
        norms: &Norms,
        cfg: &TrainConfig,
        posteriors: &[Gaussian],
        rng: &mut ChaCha8Rng,
    ) {
        let Dims { din, d, dz, f, .. } = self.dims;
        let b = self.batch;
        for (member, rows) in bootstrap.iter().enumerate() {
            for (r, &i) in rows[s * b..(s + 1) * b].iter().enumerate() {
                let k = member * b + r;
                let row = &mut self.batch_in[k * din..(k + 1) * din];
                norms
                    .features
                    .apply(&data.inputs[i * f..(i + 1) * f], &mut row[..f]);
                if cfg.history_dropout > 0.0 && rng.random::<f32>() < cfg.history_dropout {
                    row[cfg.history_columns.clone()].fill(0.0);
                }
                let t = task_of(data, i);
                self.batch_task[k] = t;
                if let Some(q) = posteriors.get(t) {
                    for j in 0..dz {
                        let e: f32 = StandardNormal.sample(rng);
                        self.batch_eps[k * dz + j] = e;
                        row[f + j] = q.mean[j] + e * q.sigma(j);
                    }
                }
                norms.targets.apply(
                    &data.targets[i * d..(i + 1) * d],
                    &mut self.batch_y[k * d..(k + 1) * d],
                );
            }
        }
    }

    /// The batch through the network: its NLL, the gradients of the weights and bounds
    /// (and, with `want_z`, of the inputs, for the posteriors).
    pub(crate) fn network_gradients(&mut self, model: &ProbabilisticEnsemble, want_z: bool) -> f32 {
        model.net.forward(&self.batch_in, &mut self.ws);
        self.d_bounds.max.fill(0.0);
        self.d_bounds.min.fill(0.0);
        let loss = gaussian_nll(
            self.ws.output(),
            &self.batch_y,
            self.dims.m,
            &model.bounds,
            &mut self.d_out,
            &mut self.d_bounds,
        );
        self.grads.fill_zero();
        model.net.backward(
            &mut self.ws,
            &self.d_out,
            Some(&mut self.grads),
            want_z.then_some(&mut self.d_in[..]),
        );
        loss
    }

    /// The ELBO's gradients of the posteriors (their z through the network, and each
    /// task's KL), then their update: by the context encoder if there is one, by Adam on
    /// the posteriors otherwise. Adds the KL terms to `loss`.
    pub(crate) fn update_posteriors(
        &mut self,
        latent: &LatentTraining,
        posteriors: &mut [Gaussian],
        context: Option<(&mut ContextTrainer, &mut ContextEncoder)>,
        loss: &mut f32,
    ) {
        let Dims { din, d, m, dz, f } = self.dims;
        let b = self.batch;
        for g in &mut self.d_post {
            g.mean.fill(0.0);
            g.log_sigma.fill(0.0);
        }
        self.share.fill(0.0);
        for k in 0..m * b {
            let t = self.batch_task[k];
            let (q, g) = (&posteriors[t], &mut self.d_post[t]);
            self.share[t] += 1.0 / b as f32;
            for j in 0..dz {
                let dzj = self.d_in[k * din + f + j];
                g.mean[j] += dzj;
                g.log_sigma[j] += dzj * self.batch_eps[k * dz + j] * q.sigma(j);
            }
        }
        // The ELBO Σ_k [Σ_{rows of k} NLL + β KL_k], per row: each row of task k carries
        // β KL_k / N_k. In the units of the loss (Σ members' mean over rows and dimensions
        // of 2 NLL per dimension) that is 2 β KL_k / (d N_k) per row, times task k's share
        // of the batch.
        for (t, q) in posteriors.iter().enumerate() {
            if self.share[t] > 0.0 {
                let w = 2.0 * latent.beta * self.share[t] / (d as f32 * self.task_rows[t] as f32);
                let g = &mut self.d_post[t];
                *loss += w * q.kl_to_prior(&mut g.mean, &mut g.log_sigma, w);
            }
        }
        if !latent.learns_means() {
            for g in &mut self.d_post {
                g.mean.fill(0.0);
            }
        }
        match context {
            Some((c, enc)) => c.step(enc, posteriors, &self.d_post),
            None => {
                let mut params: Vec<&mut [f32]> = Vec::new();
                for q in posteriors.iter_mut() {
                    params.push(&mut q.mean);
                    params.push(&mut q.log_sigma);
                }
                let mut g: Vec<&[f32]> = Vec::new();
                for gq in &self.d_post {
                    g.push(&gq.mean);
                    g.push(&gq.log_sigma);
                }
                self.adam_z.step(&mut params, &g, &[]);
            }
        }
    }

    /// The Adam step of the network's weights, biases and log-variance bounds.
    pub(crate) fn update_network(&mut self, model: &mut ProbabilisticEnsemble) {
        let mut params: Vec<&mut [f32]> = Vec::with_capacity(self.decay.len());
        for l in &mut model.net.layers {
            params.push(&mut l.weights);
            params.push(&mut l.bias);
        }
        params.push(&mut model.bounds.max);
        params.push(&mut model.bounds.min);
        let mut g: Vec<&[f32]> = Vec::with_capacity(self.decay.len());
        for l in &self.grads.layers {
            g.push(&l.weights);
            g.push(&l.bias);
        }
        g.push(&self.d_bounds.max);
        g.push(&self.d_bounds.min);
        self.adam.step(&mut params, &g, &self.decay);
    }
}
