//! [`ContextTrainer`]: the [`ContextEncoder`]'s part of meta-training. Each step draws, for
//! every task, a context of 1 to `max_rows` of its training transitions (so the encoder
//! learns from short windows as from long ones), encodes it into that task's posterior —
//! the posterior the step's rows sample z from — and, once the ensemble's backward pass has
//! given the ELBO's gradient w.r.t. those posteriors, back-propagates it through the
//! product of factors into the encoder and steps its Adam. The ensemble and the encoder
//! train together on one loss, as PEARL trains its encoder with its dynamics.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::model::context_encoder::ContextEncoder;
use crate::model::ensemble_mlp::{EnsembleMlp, Workspace};
use crate::model::gaussian::Gaussian;
use crate::model::normalizer::Normalizer;
use crate::model::transitions::Transitions;
use crate::optim::adam::Adam;

/// The encoder's training state.
#[derive(Debug)]
pub struct ContextTrainer {
    max_rows: usize,
    /// Training row indices of each task.
    task_rows: Vec<Vec<usize>>,
    /// Rows in use of each task's context this step.
    active: Vec<usize>,
    /// `tasks × max_rows` encoder inputs.
    inputs: Vec<f32>,
    /// The last encoding's factors, `tasks × max_rows × 2 dz`.
    factors: Vec<f32>,
    d_factors: Vec<f32>,
    ws: Workspace,
    grads: EnsembleMlp,
    adam: Adam,
}

impl ContextTrainer {
    /// For `tasks` tasks whose training rows are `train_idx` (task of row i: `task_of(i)`),
    /// contexts of up to `max_rows`, Adam at `lr`.
    pub fn new(
        encoder: &ContextEncoder,
        tasks: usize,
        max_rows: usize,
        train_idx: &[usize],
        task_of: impl Fn(usize) -> usize,
        lr: f32,
    ) -> Self {
        let mut task_rows = vec![Vec::new(); tasks];
        for &i in train_idx {
            if let Some(rows) = task_rows.get_mut(task_of(i)) {
                rows.push(i);
            }
        }
        let shape = encoder.net.shape().clone();
        let rows = tasks * max_rows;
        let sizes: Vec<usize> = encoder
            .net
            .layers
            .iter()
            .flat_map(|l| [l.weights.len(), l.bias.len()])
            .collect();
        let dz = encoder.latent_dims;
        Self {
            max_rows,
            task_rows,
            active: vec![0; tasks],
            inputs: vec![0.0; rows * encoder.input_dim()],
            factors: vec![0.0; rows * 2 * dz],
            d_factors: vec![0.0; rows * 2 * dz],
            ws: Workspace::new(&shape, rows),
            grads: EnsembleMlp::zeros(shape),
            adam: Adam::new(lr, &sizes),
        }
    }

    /// Fills task `t`'s context slot `slot` with data row `i`, normalised as the model
    /// normalises it.
    fn put(
        &mut self,
        encoder: &ContextEncoder,
        data: &Transitions,
        norms: (&Normalizer, &Normalizer),
        (t, slot, i): (usize, usize, usize),
    ) {
        let (f, d, w) = (encoder.feature_dim, encoder.target_dim, encoder.input_dim());
        let k = t * self.max_rows + slot;
        let row = &mut self.inputs[k * w..(k + 1) * w];
        norms
            .0
            .apply(&data.inputs[i * f..(i + 1) * f], &mut row[..f]);
        norms
            .1
            .apply(&data.targets[i * d..(i + 1) * d], &mut row[f..]);
    }

    /// Encodes the filled contexts into `posteriors`.
    fn encode(&mut self, encoder: &ContextEncoder, posteriors: &mut [Gaussian]) {
        encoder.encode(&self.inputs, &mut self.ws);
        self.factors.copy_from_slice(self.ws.output());
        let (m, dz) = (self.max_rows, encoder.latent_dims);
        for (t, q) in posteriors.iter_mut().enumerate() {
            let part = &self.factors[t * m * 2 * dz..(t + 1) * m * 2 * dz];
            *q = ContextEncoder::combine(part, dz, |i| i < self.active[t]);
        }
    }

    /// Draws this step's contexts (each task: a size uniform in 1..=max_rows, rows drawn
    /// at random from its training rows) and encodes them into `posteriors`.
    pub fn draw(
        &mut self,
        encoder: &ContextEncoder,
        data: &Transitions,
        norms: (&Normalizer, &Normalizer),
        rng: &mut ChaCha8Rng,
        posteriors: &mut [Gaussian],
    ) {
        for t in 0..self.task_rows.len() {
            let n = self.task_rows[t].len();
            self.active[t] = if n == 0 {
                0
            } else {
                rng.random_range(1..=self.max_rows.min(n))
            };
            for slot in 0..self.active[t] {
                let i = self.task_rows[t][rng.random_range(0..n)];
                self.put(encoder, data, norms, (t, slot, i));
            }
        }
        self.encode(encoder, posteriors);
    }

    /// The posteriors of fixed contexts (each task: its first `max_rows` training rows),
    /// for the hold-out and the model's reported per-task posteriors.
    pub fn evaluate(
        &mut self,
        encoder: &ContextEncoder,
        data: &Transitions,
        norms: (&Normalizer, &Normalizer),
        posteriors: &mut [Gaussian],
    ) {
        for t in 0..self.task_rows.len() {
            self.active[t] = self.task_rows[t].len().min(self.max_rows);
            for slot in 0..self.active[t] {
                let i = self.task_rows[t][slot];
                self.put(encoder, data, norms, (t, slot, i));
            }
        }
        self.encode(encoder, posteriors);
    }

    /// Back-propagates the loss's gradient w.r.t. the drawn posteriors (`d_post`) into the
    /// encoder and steps it. `posteriors` are those [`ContextTrainer::draw`] gave.
    pub fn step(
        &mut self,
        encoder: &mut ContextEncoder,
        posteriors: &[Gaussian],
        d_post: &[Gaussian],
    ) {
        let (m, dz) = (self.max_rows, encoder.latent_dims);
        for (t, (q, g)) in posteriors.iter().zip(d_post).enumerate() {
            let r = t * m * 2 * dz..(t + 1) * m * 2 * dz;
            let active = self.active[t];
            ContextEncoder::combine_backward(
                &self.factors[r.clone()],
                dz,
                |i| i < active,
                q,
                &g.mean,
                &g.log_sigma,
                &mut self.d_factors[r],
            );
        }
        self.grads.fill_zero();
        encoder
            .net
            .backward(&mut self.ws, &self.d_factors, Some(&mut self.grads), None);
        let mut params: Vec<&mut [f32]> = Vec::new();
        for l in &mut encoder.net.layers {
            params.push(&mut l.weights);
            params.push(&mut l.bias);
        }
        let mut g: Vec<&[f32]> = Vec::new();
        for l in &self.grads.layers {
            g.push(&l.weights);
            g.push(&l.bias);
        }
        self.adam.step(&mut params, &g, &[]);
    }
}
