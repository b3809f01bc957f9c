//! [`RandomShooting`]: uniform random action sequences, the best one wins — the baseline
//! optimiser with CEM's interface.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::planning::cem::CemConfig;
use crate::planning::objective::{Objective, PlanOutcome};

/// Random shooting over the bounds of a [`CemConfig`] (its population per iteration; the
/// elite and momentum settings are unused).
#[derive(Debug, Clone)]
pub struct RandomShooting {
    cfg: CemConfig,
    best: Vec<f32>,
    best_cost: f32,
    samples: Vec<f32>,
    costs: Vec<f32>,
    rng: ChaCha8Rng,
}

impl RandomShooting {
    /// An optimiser with these bounds and population.
    pub fn new(cfg: CemConfig) -> Self {
        let n = cfg.horizon * cfg.action_dim;
        Self {
            best: (0..n)
                .map(|j| 0.5 * (cfg.lower[j % cfg.action_dim] + cfg.upper[j % cfg.action_dim]))
                .collect(),
            best_cost: f32::INFINITY,
            samples: vec![0.0; cfg.population * n],
            costs: vec![0.0; cfg.population],
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
        }
    }

    /// The best sequence of the last plan.
    pub fn solution(&self) -> &[f32] {
        &self.best
    }

    /// Samples `iterations` populations (or until `deadline`) and keeps the best sequence.
    pub fn optimize(
        &mut self,
        objective: &mut impl Objective,
        deadline: Option<Instant>,
    ) -> PlanOutcome {
        let a = self.cfg.action_dim;
        let n = self.cfg.horizon * a;
        self.best_cost = f32::INFINITY;
        let mut outcome = PlanOutcome {
            cost: f32::INFINITY,
            iterations: 0,
            budget_exhausted: false,
        };
        for _ in 0..self.cfg.iterations {
            if deadline.is_some_and(|d| Instant::now() >= d) {
                outcome.budget_exhausted = true;
                break;
            }
            for (j, x) in self.samples.iter_mut().enumerate() {
                let d = (j % n) % a;
                *x = self.rng.random_range(self.cfg.lower[d]..=self.cfg.upper[d]);
            }
            objective.evaluate(&self.samples, &mut self.costs);
            for (k, &c) in self.costs.iter().enumerate() {
                if c < self.best_cost {
                    self.best_cost = c;
                    self.best.copy_from_slice(&self.samples[k * n..(k + 1) * n]);
                }
            }
            outcome.iterations += 1;
        }
        outcome.cost = self.best_cost;
        outcome
    }
}
