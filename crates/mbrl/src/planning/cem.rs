//! [`CemOptimizer`]: the cross-entropy method over action sequences (PETS; mbrl-lib's
//! `CEMOptimizer`): truncated-normal samples within the bounds, initial variance
//! (ub − lb)²/16, momentum α on mean and variance, elite refits for a number of iterations,
//! warm start from the previous solution shifted by one tick. Returns the elite mean, not the
//! best sample (mbrl-lib found the latter unstable). Anytime: an iteration that would end past
//! the deadline (judged by the one before it) is not started, and the mean of the last
//! completed iteration is the answer. Allocates nothing per call.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::planning::objective::{Objective, PlanOutcome};

/// CEM settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CemConfig {
    /// Steps planned ahead.
    pub horizon: usize,
    /// Action dimensions.
    pub action_dim: usize,
    /// Lower bound per action dimension.
    pub lower: Vec<f32>,
    /// Upper bound per action dimension.
    pub upper: Vec<f32>,
    /// Sequences sampled per iteration.
    pub population: usize,
    /// Best sequences refitted to.
    pub elites: usize,
    /// Iterations per plan.
    pub iterations: u32,
    /// Momentum: weight of the old mean and variance in each refit.
    pub alpha: f32,
    /// Seed of the sampling stream.
    pub seed: u64,
}

impl CemConfig {
    fn dims(&self) -> usize {
        self.horizon * self.action_dim
    }
}

/// The optimiser with its sampling distribution (kept between plans for the warm start).
#[derive(Debug, Clone)]
pub struct CemOptimizer {
    cfg: CemConfig,
    mean: Vec<f32>,
    var: Vec<f32>,
    samples: Vec<f32>,
    costs: Vec<f32>,
    order: Vec<usize>,
    rng: ChaCha8Rng,
}

impl CemOptimizer {
    /// An optimiser at the centre of the bounds.
    pub fn new(cfg: CemConfig) -> Self {
        let n = cfg.dims();
        let mut o = Self {
            mean: vec![0.0; n],
            var: vec![0.0; n],
            samples: vec![0.0; cfg.population * n],
            costs: vec![0.0; cfg.population],
            order: (0..cfg.population).collect(),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
        };
        o.reset();
        o
    }

    /// The settings.
    pub fn config(&self) -> &CemConfig {
        &self.cfg
    }

    /// Forgets the warm start: mean at the centre of the bounds, initial variance.
    pub fn reset(&mut self) {
        let a = self.cfg.action_dim;
        for t in 0..self.cfg.horizon {
            for j in 0..a {
                let (lb, ub) = (self.cfg.lower[j], self.cfg.upper[j]);
                self.mean[t * a + j] = 0.5 * (lb + ub);
                self.var[t * a + j] = (ub - lb).powi(2) / 16.0;
            }
        }
    }

    /// Shifts the solution by one tick for the next plan: step t+1 becomes step t, the last
    /// step starts over at the centre with the initial variance.
    pub fn shift(&mut self) {
        let a = self.cfg.action_dim;
        let n = self.cfg.dims();
        self.mean.copy_within(a..n, 0);
        for j in 0..a {
            let (lb, ub) = (self.cfg.lower[j], self.cfg.upper[j]);
            self.mean[n - a + j] = 0.5 * (lb + ub);
        }
        for j in 0..n {
            let d = j % a;
            self.var[j] = (self.cfg.upper[d] - self.cfg.lower[d]).powi(2) / 16.0;
        }
    }

    /// The current solution (`horizon × action_dim`).
    pub fn solution(&self) -> &[f32] {
        &self.mean
    }

    /// Optimises `objective` from the current distribution. No iteration starts at or after
    /// `deadline`, nor one that would end after it if it took as long as the previous one;
    /// the solution is the last completed iteration's mean.
    pub fn optimize(
        &mut self,
        objective: &mut impl Objective,
        deadline: Option<Instant>,
    ) -> PlanOutcome {
        let (n, pop) = (self.cfg.dims(), self.cfg.population);
        let elites = self.cfg.elites.clamp(1, pop);
        let a = self.cfg.action_dim;
        let mut outcome = PlanOutcome {
            cost: f32::INFINITY,
            iterations: 0,
            budget_exhausted: false,
        };
        let mut last_iteration = std::time::Duration::ZERO;
        for _ in 0..self.cfg.iterations {
            let started = Instant::now();
            if deadline.is_some_and(|d| started + last_iteration >= d) {
                outcome.budget_exhausted = true;
                break;
            }
            // Sample within ±2σ, the σ itself limited so that the bounds are ≥ 2σ away.
            for k in 0..pop {
                for j in 0..n {
                    let (lb, ub) = (self.cfg.lower[j % a], self.cfg.upper[j % a]);
                    let mu = self.mean[j];
                    let limit = ((mu - lb) / 2.0).powi(2).min(((ub - mu) / 2.0).powi(2));
                    let sigma = self.var[j].min(limit).max(0.0).sqrt();
                    let z = loop {
                        let z: f32 = StandardNormal.sample(&mut self.rng);
                        if z.abs() <= 2.0 {
                            break z;
                        }
                    };
                    self.samples[k * n + j] = (mu + sigma * z).clamp(lb, ub);
                }
            }
            objective.evaluate(&self.samples, &mut self.costs);
            for (i, o) in self.order.iter_mut().enumerate() {
                *o = i;
            }
            let costs = &self.costs;
            // NaN costs (a diverging rollout) sort last.
            self.order.sort_by(|&x, &y| {
                let (cx, cy) = (costs[x], costs[y]);
                cx.partial_cmp(&cy)
                    .unwrap_or_else(|| cx.is_nan().cmp(&cy.is_nan()))
            });
            let alpha = self.cfg.alpha;
            for j in 0..n {
                let m = self.order[..elites]
                    .iter()
                    .map(|&k| self.samples[k * n + j])
                    .sum::<f32>()
                    / elites as f32;
                let v = self.order[..elites]
                    .iter()
                    .map(|&k| (self.samples[k * n + j] - m).powi(2))
                    .sum::<f32>()
                    / elites as f32;
                self.mean[j] = alpha * self.mean[j] + (1.0 - alpha) * m;
                self.var[j] = alpha * self.var[j] + (1.0 - alpha) * v;
            }
            outcome.cost = self.order[..elites]
                .iter()
                .map(|&k| self.costs[k])
                .sum::<f32>()
                / elites as f32;
            outcome.iterations += 1;
            last_iteration = started.elapsed();
        }
        outcome
    }
}
