//! [`VariationalPosterior`]: the method's online inference (DESIGN.md §1) — the frozen
//! network, q(z) = N(μ, diag σ²) fitted by Adam on (μ, log σ) to the β-ELBO of the current
//! task's window,
//!
//!   −ELBO = Σ_{rows of the window} E_q[NLL(row | z)] + β · KL(q ‖ N(0, I)),
//!
//! the sum estimated from minibatches drawn without replacement (an epoch of the window at a
//! time) and scaled by window / batch, z reparameterised (μ + ε σ, one ε per member and
//! row), the NLL the mean over the ensemble's members. The window's size thus sets how much
//! the prior counts: one KL against all the evidence, as in meta-training.

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::ensemble_mlp::Workspace;
use crate::model::gaussian::Gaussian;
use crate::model::gaussian_nll::value_nll;
use crate::model::online_posterior::InferenceConfig;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::model::transitions::Transitions;
use crate::optim::adam::Adam;

/// The posterior and the buffers of its steps.
#[derive(Debug, Clone)]
pub struct VariationalPosterior {
    /// The posterior.
    pub q: Gaussian,
    batch: usize,
    beta: f32,
    huber_k: f32,
    adam: Adam,
    ws: Workspace,
    input: Vec<f32>,
    target: Vec<f32>,
    eps: Vec<f32>,
    d_out: Vec<f32>,
    d_input: Vec<f32>,
    d_mean: Vec<f32>,
    d_log_sigma: Vec<f32>,
    /// The epoch's order of the window's rows, the next position in it, and the window it
    /// was drawn for (first id, rows): a changed window starts a new epoch.
    order: Vec<u32>,
    cursor: usize,
    drawn_for: (u64, usize),
}

impl VariationalPosterior {
    /// A posterior at the prior for `model`, whose last `dims` inputs are z, with `cfg`'s
    /// batch, Adam settings and β.
    pub fn new(model: &ProbabilisticEnsemble, dims: usize, cfg: &InferenceConfig) -> Self {
        let m = model.members();
        let b = cfg.batch.max(1);
        let din = model.input_dim();
        let d = model.output_dim();
        Self {
            q: Gaussian::prior(dims),
            batch: b,
            beta: cfg.beta,
            huber_k: cfg.huber_k,
            adam: Adam::new(cfg.lr, &[dims, dims]).with_beta2(cfg.adam_beta2),
            ws: Workspace::new(model.net.shape(), b),
            input: vec![0.0; m * b * din],
            target: vec![0.0; m * b * d],
            eps: vec![0.0; m * b * dims],
            d_out: vec![0.0; m * b * 2 * d],
            d_input: vec![0.0; m * b * din],
            d_mean: vec![0.0; dims],
            d_log_sigma: vec![0.0; dims],
            order: Vec::new(),
            cursor: 0,
            drawn_for: (u64::MAX, 0),
        }
    }

    /// Back to the prior (a task change).
    pub fn reset(&mut self) {
        self.q = Gaussian::prior(self.q.dims());
        self.adam.reset();
        self.drawn_for = (u64::MAX, 0);
    }

    /// The next minibatch's rows: `batch` distinct rows of the window (all of it when
    /// smaller), from a shuffled epoch order redrawn when spent or when the window changed.
    fn next_rows(&mut self, first_id: u64, n: usize, rng: &mut ChaCha8Rng) -> usize {
        let b = self.batch.min(n);
        if self.drawn_for != (first_id, n) || self.cursor + b > self.order.len() {
            self.order.clear();
            self.order.extend(0..n as u32);
            self.order.shuffle(rng);
            self.cursor = 0;
            self.drawn_for = (first_id, n);
        }
        self.cursor += b;
        b
    }

    /// One step on a minibatch of `window` (features without z; `first_id` names its
    /// oldest row, so a new window is noticed); returns the step's estimate of −ELBO.
    /// Allocates nothing once the window has reached its size.
    pub fn step(
        &mut self,
        model: &ProbabilisticEnsemble,
        window: &Transitions,
        first_id: u64,
        rng: &mut ChaCha8Rng,
    ) -> f32 {
        let n = window.rows();
        if n == 0 {
            return 0.0;
        }
        let b = self.next_rows(first_id, n, rng);
        let m = model.members();
        let (din, d, dz) = (model.input_dim(), model.output_dim(), self.q.dims());
        let f = din - dz;
        let rows = &self.order[self.cursor - b..self.cursor];
        // The forward pass runs the workspace's full batch; rows past `b` repeat the first
        // and get no gradient.
        for member in 0..m {
            for r in 0..self.batch {
                let i = rows[r.min(b - 1)] as usize;
                let k = member * self.batch + r;
                let row = &mut self.input[k * din..(k + 1) * din];
                model
                    .input_norm
                    .apply(&window.inputs[i * f..(i + 1) * f], &mut row[..f]);
                for j in 0..dz {
                    let e: f32 = StandardNormal.sample(rng);
                    self.eps[k * dz + j] = e;
                    row[f + j] = self.q.mean[j] + e * self.q.sigma(j);
                }
                model.target_norm.apply(
                    &window.targets[i * d..(i + 1) * d],
                    &mut self.target[k * d..(k + 1) * d],
                );
            }
        }
        model.net.forward(&self.input, &mut self.ws);
        // Σ over the window ≈ (n / b) Σ over the batch; the ensemble's mean over members.
        let scale = n as f32 / (b * m) as f32;
        let mut nll = 0.0f32;
        let out = self.ws.output();
        for member in 0..m {
            for r in 0..self.batch {
                let k = member * self.batch + r;
                let o = &out[k * 2 * d..(k + 1) * 2 * d];
                let g = &mut self.d_out[k * 2 * d..(k + 1) * 2 * d];
                if r >= b {
                    g.fill(0.0);
                    continue;
                }
                for j in 0..d {
                    let (l, d_mu, d_raw) = value_nll(
                        &model.bounds,
                        j,
                        o[j],
                        o[d + j],
                        self.target[k * d + j],
                        self.huber_k,
                    );
                    nll += scale * l;
                    g[j] = scale * d_mu;
                    g[d + j] = scale * d_raw;
                }
            }
        }
        model
            .net
            .backward(&mut self.ws, &self.d_out, None, Some(&mut self.d_input));
        let (d_mean, d_ls) = (&mut self.d_mean, &mut self.d_log_sigma);
        d_mean.fill(0.0);
        d_ls.fill(0.0);
        for k in 0..m * self.batch {
            for j in 0..dz {
                let g = self.d_input[k * din + f + j];
                d_mean[j] += g;
                d_ls[j] += g * self.eps[k * dz + j] * self.q.sigma(j);
            }
        }
        let kl = self.q.kl_to_prior(d_mean, d_ls, self.beta);
        let (mean, log_sigma) = (&mut self.q.mean, &mut self.q.log_sigma);
        self.adam.step(&mut [mean, log_sigma], &[d_mean, d_ls], &[]);
        nll + self.beta * kl
    }
}
