//! [`OnlinePosterior`]: the current task's posterior over z, inferred online with the
//! network frozen, by the method's variational inference or by the exact grid
//! ([`InferenceMethod`]), both fitting the same β-ELBO of the [`TaskWindow`]'s rows; or
//! given at once by a context encoder trained with the model (the comparison).

use std::time::{Duration, Instant};

use rand_chacha::ChaCha8Rng;

use crate::model::encoder_posterior::EncoderPosterior;
use crate::model::gaussian::Gaussian;
use crate::model::grid_posterior::{GridPosterior, MAX_GRID_DIMS};
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
#[cfg(doc)]
use crate::model::task_window::TaskWindow;
use crate::model::transitions::Transitions;
use crate::model::variational_posterior::VariationalPosterior;

/// Most grid points: a new row costs one forward pass of points × members rows (121 × 5 for
/// the 1-D default, ~5 ms here; 2048 points ≈ 80 ms, past the estimator's budget).
pub const MAX_GRID_POINTS: usize = 2048;

/// How the posterior is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InferenceMethod {
    /// Adam on (μ, log σ) of a Gaussian (the method; DESIGN.md §1).
    Variational,
    /// The exact optimum on a grid of z (1-D and 2-D z).
    Grid,
    /// The model's context encoder (`train --latent encoder`): no optimisation.
    Encoder,
}

/// Settings of online inference.
#[derive(Debug, Clone, PartialEq)]
pub struct InferenceConfig {
    /// Variational or grid.
    pub method: InferenceMethod,
    /// Variational: rows per step (released: 16).
    pub batch: usize,
    /// Variational: Adam step size.
    pub lr: f32,
    /// Variational: Adam's second-moment decay. 0.9, not Adam's usual 0.999: the ELBO's
    /// gradient shrinks by orders of magnitude as q tightens, and a 1000-step memory of the
    /// first, large gradients keeps the steps tiny long after (measured: σ reaches the
    /// grid's in ~300 steps at 0.9, not in 2000 at 0.999; `tests/latent.rs`).
    pub adam_beta2: f32,
    /// KL weight β, as in meta-training (released: 0.1).
    pub beta: f32,
    /// The likelihood's Huber threshold in predicted standard deviations
    /// (`gaussian_nll::value_nll`); infinite: the plain Gaussian of the method.
    pub huber_k: f32,
    /// Grid: points per dimension (the grid has grid_points^dims points, at most
    /// [`MAX_GRID_POINTS`]: 121 for 1-D z, e.g. 31 for 2-D).
    pub grid_points: usize,
    /// Grid: it spans [−range, range] in each dimension (the prior's ±3 σ by default).
    pub grid_range: f32,
}

impl Default for InferenceConfig {
    fn default() -> Self {
        Self {
            method: InferenceMethod::Variational,
            batch: 16,
            lr: 0.02,
            adam_beta2: 0.9,
            beta: 0.1,
            huber_k: f32::INFINITY,
            grid_points: 121,
            grid_range: 3.0,
        }
    }
}

/// A setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InferenceError {
    /// The grid was asked for a z it cannot cover.
    #[error("a grid posterior covers 1-D and 2-D z; this model's z has {0} dimensions")]
    GridDims(usize),
    /// The grid would cost too much a tick (each new row is evaluated at every point).
    #[error(
        "a grid of {points} points ({dims}-D z): at most {MAX_GRID_POINTS}; lower grid_points \
         (e.g. 31 for 2-D z)"
    )]
    GridSize {
        /// Points the grid would have.
        points: usize,
        /// Latent dimensions.
        dims: usize,
    },
    /// A value out of its range.
    #[error("{0}")]
    Invalid(&'static str),
    /// The encoder was asked of a model without one.
    #[error(
        "method \"encoder\" needs a model trained with a context encoder (train --latent encoder)"
    )]
    NoEncoder,
}

impl InferenceConfig {
    /// Checks the values for a `dims`-dimensional z.
    pub fn validate(&self, dims: usize) -> Result<(), InferenceError> {
        if self.batch == 0 {
            return Err(InferenceError::Invalid("batch must be at least 1"));
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return Err(InferenceError::Invalid("lr must be positive"));
        }
        if !(0.0..1.0).contains(&self.adam_beta2) {
            return Err(InferenceError::Invalid("adam_beta2 must be in [0, 1)"));
        }
        if !(self.beta > 0.0 && self.beta.is_finite()) {
            return Err(InferenceError::Invalid("beta must be positive"));
        }
        if self.huber_k.is_nan() || self.huber_k <= 0.0 {
            return Err(InferenceError::Invalid(
                "huber_k must be positive (inf: Gaussian)",
            ));
        }
        if self.method == InferenceMethod::Grid {
            if !(1..=MAX_GRID_DIMS).contains(&dims) {
                return Err(InferenceError::GridDims(dims));
            }
            if self.grid_points < 3 || !(self.grid_range > 0.0 && self.grid_range.is_finite()) {
                return Err(InferenceError::Invalid(
                    "grid_points must be at least 3 and grid_range positive",
                ));
            }
            let points = self.grid_points.saturating_pow(dims as u32);
            if points > MAX_GRID_POINTS {
                return Err(InferenceError::GridSize { points, dims });
            }
        }
        Ok(())
    }
}

/// The posterior being inferred.
#[derive(Debug, Clone)]
pub enum OnlinePosterior {
    /// Variational inference.
    Variational(VariationalPosterior),
    /// The grid.
    Grid(GridPosterior),
    /// The context encoder.
    Encoder(EncoderPosterior),
}

impl OnlinePosterior {
    /// A posterior at the prior for `model`, whose last `dims` inputs are z.
    pub fn new(
        model: &ProbabilisticEnsemble,
        dims: usize,
        cfg: &InferenceConfig,
    ) -> Result<Self, InferenceError> {
        cfg.validate(dims)?;
        Ok(match cfg.method {
            InferenceMethod::Variational => {
                Self::Variational(VariationalPosterior::new(model, dims, cfg))
            }
            InferenceMethod::Grid => Self::Grid(GridPosterior::new(
                model,
                dims,
                cfg.grid_points,
                cfg.grid_range,
                cfg.beta,
                cfg.huber_k,
            )),
            InferenceMethod::Encoder => Self::Encoder(
                EncoderPosterior::new(model)
                    .filter(|_| {
                        model
                            .encoder
                            .as_ref()
                            .is_some_and(|e| e.latent_dims == dims)
                    })
                    .ok_or(InferenceError::NoEncoder)?,
            ),
        })
    }

    /// The posterior now.
    pub fn posterior(&self) -> &Gaussian {
        match self {
            Self::Variational(v) => &v.q,
            Self::Grid(g) => &g.q,
            Self::Encoder(e) => &e.q,
        }
    }

    /// Back to the prior (a task change).
    pub fn reset(&mut self) {
        match self {
            Self::Variational(v) => v.reset(),
            Self::Grid(g) => g.reset(),
            Self::Encoder(e) => e.reset(),
        }
    }

    /// Fits the posterior to `window` (a [`TaskWindow`]'s rows; `first_id` names its oldest,
    /// so the posterior notices the window move on). Variational: steps until `max_steps` are done or
    /// `budget` is spent (checked between steps, so one step may overrun it) — the
    /// real-time estimator runs as many as fit the control period, lockstep a fixed count;
    /// grid and encoder: evaluate the rows that entered the window (budget and count do not
    /// apply: a tick adds one). Returns the steps, or rows, done.
    pub fn fit(
        &mut self,
        model: &ProbabilisticEnsemble,
        window: &Transitions,
        first_id: u64,
        rng: &mut ChaCha8Rng,
        max_steps: u64,
        budget: Duration,
    ) -> u64 {
        match self {
            Self::Variational(v) => {
                if window.rows() == 0 {
                    return 0;
                }
                let start = Instant::now();
                let mut n = 0;
                while n < max_steps && start.elapsed() < budget {
                    v.step(model, window, first_id, rng);
                    n += 1;
                }
                n
            }
            Self::Grid(g) => g.update(model, window, first_id),
            Self::Encoder(e) => e.update(model, window, first_id),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_grid_too_big_for_a_tick_is_refused_naming_its_size() {
        let grid = InferenceConfig {
            method: InferenceMethod::Grid,
            ..Default::default()
        };
        assert_eq!(grid.validate(1), Ok(()));
        // The 1-D default squared: 14,641 points.
        let e = grid.validate(2).unwrap_err();
        assert_eq!(
            e,
            InferenceError::GridSize {
                points: 14_641,
                dims: 2
            }
        );
        assert!(e.to_string().contains("14641 points"), "{e}");
        let small = InferenceConfig {
            grid_points: 31,
            ..grid
        };
        assert_eq!(small.validate(2), Ok(()));
        assert_eq!(small.validate(3), Err(InferenceError::GridDims(3)));
    }
}
