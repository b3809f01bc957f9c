//! Latent context variables: a task's posterior q(z) = N(μ, diag σ²) against the prior
//! N(0, I), the KL term of the ELBO, and [`LatentPosterior`], online inference of the
//! current task's posterior through the frozen network (DESIGN.md §1).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::ensemble_mlp::Workspace;
use crate::model::gaussian_nll::{gaussian_nll, LogVarBounds};
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::model::trainer::Transitions;
use crate::optim::adam::Adam;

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

/// Settings of online inference.
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceConfig {
    /// Transitions per step (released: 16).
    pub batch: usize,
    /// Adam step size (released: 1e-3).
    pub lr: f32,
    /// KL weight β, as in meta-training.
    pub beta: f32,
}

impl Default for InferenceConfig {
    fn default() -> Self {
        Self {
            batch: 16,
            lr: 1e-3,
            beta: 0.1,
        }
    }
}

/// The current task's posterior, inferred online with the network frozen: Adam on (μ, log σ)
/// with the ELBO gradient through the network into its z input, on minibatches of a window
/// of the task's transitions. [`LatentPosterior::reset`] starts over at the prior when the
/// task changes.
#[derive(Debug, Clone)]
pub struct LatentPosterior {
    /// The posterior.
    pub q: Gaussian,
    cfg: InferenceConfig,
    adam: Adam,
    ws: Workspace,
    input: Vec<f32>,
    target: Vec<f32>,
    eps: Vec<f32>,
    d_out: Vec<f32>,
    d_input: Vec<f32>,
    d_mean: Vec<f32>,
    d_log_sigma: Vec<f32>,
    steps: u64,
}

impl LatentPosterior {
    /// A posterior at the prior for `model`, whose last `dims` inputs are z.
    pub fn new(model: &ProbabilisticEnsemble, dims: usize, cfg: InferenceConfig) -> Self {
        let m = model.members();
        let b = cfg.batch.max(1);
        let din = model.input_dim();
        let d = model.output_dim();
        Self {
            q: Gaussian::prior(dims),
            adam: Adam::new(cfg.lr, &[dims, dims]),
            ws: Workspace::new(model.net.shape(), b),
            input: vec![0.0; m * b * din],
            target: vec![0.0; m * b * d],
            eps: vec![0.0; m * b * dims],
            d_out: vec![0.0; m * b * 2 * d],
            d_input: vec![0.0; m * b * din],
            d_mean: vec![0.0; dims],
            d_log_sigma: vec![0.0; dims],
            steps: 0,
            cfg,
        }
    }

    /// Back to the prior (a task change).
    pub fn reset(&mut self) {
        self.q = Gaussian::prior(self.q.dims());
        self.adam.reset();
        self.steps = 0;
    }

    /// Steps since the last reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Steps until `max_steps` are done or `budget` is spent (checked between steps, so one
    /// step may overrun it); returns the steps run. The real-time estimator runs as many as
    /// fit the control period; lockstep runs a fixed count with an unlimited budget.
    pub fn run(
        &mut self,
        model: &ProbabilisticEnsemble,
        window: &Transitions,
        rng: &mut ChaCha8Rng,
        max_steps: u64,
        budget: std::time::Duration,
    ) -> u64 {
        let start = std::time::Instant::now();
        let mut n = 0;
        while n < max_steps && start.elapsed() < budget {
            self.step(model, window, rng);
            n += 1;
        }
        n
    }

    /// One inference step on a minibatch drawn from `window` (features without z); returns
    /// the negative ELBO of the step. Allocates nothing.
    pub fn step(
        &mut self,
        model: &ProbabilisticEnsemble,
        window: &Transitions,
        rng: &mut ChaCha8Rng,
    ) -> f32 {
        let n = window.rows();
        if n == 0 {
            return 0.0;
        }
        let (m, b) = (model.members(), self.cfg.batch.max(1));
        let (din, d, dz) = (model.input_dim(), model.output_dim(), self.q.dims());
        let f = din - dz;
        for member in 0..m {
            for r in 0..b {
                let i = rng.random_range(0..n);
                let k = member * b + r;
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
        let mut unused_bounds = LogVarBounds::zeros(d);
        let nll = gaussian_nll(
            self.ws.output(),
            &self.target,
            m,
            &model.bounds,
            &mut self.d_out,
            &mut unused_bounds,
        );
        model
            .net
            .backward(&mut self.ws, &self.d_out, None, Some(&mut self.d_input));
        let (d_mean, d_ls) = (&mut self.d_mean, &mut self.d_log_sigma);
        d_mean.fill(0.0);
        d_ls.fill(0.0);
        for k in 0..m * b {
            for j in 0..dz {
                let g = self.d_input[k * din + f + j];
                d_mean[j] += g;
                d_ls[j] += g * self.eps[k * dz + j] * self.q.sigma(j);
            }
        }
        let kl_weight = self.cfg.beta * m as f32;
        let kl = self.q.kl_to_prior(d_mean, d_ls, kl_weight);
        let (mean, log_sigma) = (&mut self.q.mean, &mut self.q.log_sigma);
        self.adam.step(&mut [mean, log_sigma], &[d_mean, d_ls], &[]);
        self.steps += 1;
        nll + kl_weight * kl
    }
}
