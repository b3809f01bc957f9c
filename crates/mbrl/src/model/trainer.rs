//! Training a [`ProbabilisticEnsemble`] by Gaussian NLL: bootstrap resamples per member,
//! a hold-out split with early stopping that keeps the best weights, elite ranking.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::ensemble_mlp::{EnsembleMlp, Workspace};
use crate::model::gaussian_nll::{gaussian_nll, LogVarBounds};
use crate::model::normalizer::Normalizer;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::optim::adam::Adam;

/// Supervised pairs: inputs `rows × input_dim`, targets `rows × target_dim`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Transitions {
    /// Inputs.
    pub inputs: Vec<f32>,
    /// Targets (the observation deltas).
    pub targets: Vec<f32>,
    /// Input width.
    pub input_dim: usize,
    /// Target width.
    pub target_dim: usize,
}

impl Transitions {
    /// Rows.
    pub fn rows(&self) -> usize {
        self.inputs.len() / self.input_dim.max(1)
    }
}

/// Training settings (mbrl-lib's PETS defaults where they apply).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Rows per member per step.
    pub batch_size: usize,
    /// Upper limit of epochs.
    pub max_epochs: usize,
    /// Adam step size.
    pub lr: f32,
    /// L2 weight decay on the weights (not biases or bounds).
    pub weight_decay: f32,
    /// Share of the rows held out for early stopping and elite ranking.
    pub holdout_fraction: f32,
    /// Epochs without a hold-out improvement before stopping.
    pub patience: usize,
    /// Members kept as elites.
    pub elites: usize,
    /// Seed of the split, the bootstrap and the batch order.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            batch_size: 256,
            max_epochs: 200,
            lr: 1e-3,
            weight_decay: 5e-5,
            holdout_fraction: 0.1,
            patience: 8,
            elites: 5,
            seed: 1,
        }
    }
}

/// What went wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// The data's widths do not match the model's.
    #[error("data has {data} {what} columns, the model {model}")]
    Shape {
        /// Inputs or targets.
        what: &'static str,
        /// Columns in the data.
        data: usize,
        /// Columns the model expects.
        model: usize,
    },
    /// Too few rows for a hold-out set and one batch.
    #[error("{rows} rows: need at least {needed} (one batch of {batch} plus a hold-out)")]
    TooFewRows {
        /// Rows given.
        rows: usize,
        /// Rows needed.
        needed: usize,
        /// The batch size.
        batch: usize,
    },
    /// A value of the data is NaN or infinite.
    #[error("{what} row {row}, column {column} is not finite")]
    NonFinite {
        /// Inputs or targets.
        what: &'static str,
        /// The row.
        row: usize,
        /// The column.
        column: usize,
    },
    /// The loss became NaN or infinite (a learning rate too high).
    #[error("the loss is not finite at epoch {epoch}")]
    Diverged {
        /// The epoch.
        epoch: usize,
    },
}

/// One epoch's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochReport {
    /// Epoch number from 1.
    pub epoch: usize,
    /// Mean training loss over the epoch's steps.
    pub train_loss: f32,
    /// Hold-out NLL, mean over members.
    pub holdout_nll: f32,
    /// Hold-out mean-squared error of the mean prediction, mean over members.
    pub holdout_mse: f32,
    /// Whether this epoch is the best so far (its weights are kept).
    pub improved: bool,
}

/// The result of training.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Epochs run.
    pub epochs: usize,
    /// The epoch whose weights were kept.
    pub best_epoch: usize,
    /// Hold-out NLL of the kept weights.
    pub holdout_nll: f32,
    /// Hold-out MSE per target dimension, mean over elites.
    pub holdout_mse_per_dim: Vec<f32>,
    /// Elite members, best first.
    pub elites: Vec<usize>,
    /// Training rows and hold-out rows.
    pub split: (usize, usize),
}

struct Holdout {
    rows: usize,
    inputs: Vec<f32>,  // members × rows × in (normalised, same rows for each member)
    targets: Vec<f32>, // members × rows × d
}

/// Evaluates the hold-out set: (NLL per member, squared error per member and dimension).
fn evaluate(
    model: &ProbabilisticEnsemble,
    h: &Holdout,
    ws: &mut Workspace,
) -> (Vec<f32>, Vec<Vec<f64>>) {
    let (m, d) = (model.members(), model.output_dim());
    model.net.forward(&h.inputs, ws);
    let mut nll = vec![0.0f32; m];
    let mut se = vec![vec![0.0f64; d]; m];
    let out = ws.output();
    for member in 0..m {
        let mut sum = 0.0f64;
        for r in 0..h.rows {
            let o = &out[(member * h.rows + r) * 2 * d..(member * h.rows + r + 1) * 2 * d];
            let y = &h.targets[(member * h.rows + r) * d..(member * h.rows + r + 1) * d];
            for j in 0..d {
                let lv = model.bounds.bound(j, o[d + j]).0;
                let e = y[j] - o[j];
                sum += f64::from(e * e * (-lv).exp() + lv);
                se[member][j] += f64::from(e * e);
            }
        }
        nll[member] = (sum / (h.rows * d) as f64) as f32;
        for v in &mut se[member] {
            *v /= h.rows as f64;
        }
    }
    (nll, se)
}

/// Trains `model` on `data`; the input normaliser is fitted to the training rows. Returns
/// with the weights of the best hold-out epoch; deterministic for a seed.
pub fn train(
    model: &mut ProbabilisticEnsemble,
    data: &Transitions,
    cfg: &TrainConfig,
    mut on_epoch: impl FnMut(&EpochReport),
) -> Result<TrainReport, TrainError> {
    let (din, d, m) = (model.input_dim(), model.output_dim(), model.members());
    if data.input_dim != din {
        return Err(TrainError::Shape {
            what: "input",
            data: data.input_dim,
            model: din,
        });
    }
    if data.target_dim != d {
        return Err(TrainError::Shape {
            what: "target",
            data: data.target_dim,
            model: d,
        });
    }
    for (what, values, width) in [("input", &data.inputs, din), ("target", &data.targets, d)] {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(TrainError::NonFinite {
                what,
                row: i / width,
                column: i % width,
            });
        }
    }
    let n = data.rows();
    let b = cfg.batch_size.max(1);
    let n_hold = ((n as f32 * cfg.holdout_fraction).round() as usize).max(1);
    if n < b + n_hold {
        return Err(TrainError::TooFewRows {
            rows: n,
            needed: b + n_hold,
            batch: b,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let (hold_idx, train_idx) = order.split_at(n_hold);

    let mut train_inputs = Vec::with_capacity(train_idx.len() * din);
    for &i in train_idx {
        train_inputs.extend_from_slice(&data.inputs[i * din..(i + 1) * din]);
    }
    model.input_norm = Normalizer::fit(&train_inputs, din);

    let mut holdout = Holdout {
        rows: n_hold,
        inputs: vec![0.0; m * n_hold * din],
        targets: vec![0.0; m * n_hold * d],
    };
    for member in 0..m {
        for (r, &i) in hold_idx.iter().enumerate() {
            let k = member * n_hold + r;
            model.input_norm.apply(
                &data.inputs[i * din..(i + 1) * din],
                &mut holdout.inputs[k * din..(k + 1) * din],
            );
            holdout.targets[k * d..(k + 1) * d].copy_from_slice(&data.targets[i * d..(i + 1) * d]);
        }
    }

    // Each member trains on its own bootstrap resample of the training rows.
    let mut bootstrap: Vec<Vec<usize>> = (0..m)
        .map(|_| {
            (0..train_idx.len())
                .map(|_| train_idx[rng.random_range(0..train_idx.len())])
                .collect()
        })
        .collect();

    let shape = model.net.shape().clone();
    let mut ws = Workspace::new(&shape, b);
    let mut ws_eval = Workspace::new(&shape, n_hold);
    let mut batch_in = vec![0.0f32; m * b * din];
    let mut batch_y = vec![0.0f32; m * b * d];
    let mut d_out = vec![0.0f32; m * b * 2 * d];
    let mut grads = EnsembleMlp::zeros(shape.clone());
    let mut d_bounds = LogVarBounds::zeros(d);
    let mut sizes: Vec<usize> = Vec::new();
    let mut decay: Vec<f32> = Vec::new();
    for l in &model.net.layers {
        sizes.extend([l.weights.len(), l.bias.len()]);
        decay.extend([cfg.weight_decay, 0.0]);
    }
    sizes.extend([d, d]);
    decay.extend([0.0, 0.0]);
    let mut adam = Adam::new(cfg.lr, &sizes);

    let (_, se0) = evaluate(model, &holdout, &mut ws_eval);
    let score =
        |se: &[Vec<f64>]| se.iter().map(|s| s.iter().sum::<f64>()).sum::<f64>() / (m * d) as f64;
    let mut best = (model.net.clone(), model.bounds.clone(), score(&se0), 0usize);
    let mut since_best = 0;
    let mut epochs = 0;
    for epoch in 1..=cfg.max_epochs {
        epochs = epoch;
        for list in &mut bootstrap {
            list.shuffle(&mut rng);
        }
        let steps = train_idx.len() / b;
        let mut loss_sum = 0.0f64;
        for s in 0..steps {
            for (member, rows) in bootstrap.iter().enumerate() {
                for (r, &i) in rows[s * b..(s + 1) * b].iter().enumerate() {
                    let k = member * b + r;
                    model.input_norm.apply(
                        &data.inputs[i * din..(i + 1) * din],
                        &mut batch_in[k * din..(k + 1) * din],
                    );
                    batch_y[k * d..(k + 1) * d].copy_from_slice(&data.targets[i * d..(i + 1) * d]);
                }
            }
            model.net.forward(&batch_in, &mut ws);
            d_bounds.max.fill(0.0);
            d_bounds.min.fill(0.0);
            let loss = gaussian_nll(
                ws.output(),
                &batch_y,
                m,
                &model.bounds,
                &mut d_out,
                &mut d_bounds,
            );
            if !loss.is_finite() {
                return Err(TrainError::Diverged { epoch });
            }
            loss_sum += f64::from(loss);
            grads.fill_zero();
            model.net.backward(&mut ws, &d_out, Some(&mut grads), None);
            let mut params: Vec<&mut [f32]> = Vec::with_capacity(sizes.len());
            for l in &mut model.net.layers {
                params.push(&mut l.weights);
                params.push(&mut l.bias);
            }
            params.push(&mut model.bounds.max);
            params.push(&mut model.bounds.min);
            let mut g: Vec<&[f32]> = Vec::with_capacity(sizes.len());
            for l in &grads.layers {
                g.push(&l.weights);
                g.push(&l.bias);
            }
            g.push(&d_bounds.max);
            g.push(&d_bounds.min);
            adam.step(&mut params, &g, &decay);
        }
        let (nll, se) = evaluate(model, &holdout, &mut ws_eval);
        let current = score(&se);
        let improved = current < best.2 * (1.0 - 1e-4);
        if improved {
            best = (model.net.clone(), model.bounds.clone(), current, epoch);
            since_best = 0;
        } else {
            since_best += 1;
        }
        let report = EpochReport {
            epoch,
            train_loss: (loss_sum / steps.max(1) as f64) as f32,
            holdout_nll: nll.iter().sum::<f32>() / m as f32,
            holdout_mse: current as f32,
            improved,
        };
        if !report.holdout_nll.is_finite() {
            return Err(TrainError::Diverged { epoch });
        }
        on_epoch(&report);
        if since_best >= cfg.patience {
            break;
        }
    }
    model.net = best.0;
    model.bounds = best.1;
    let (nll, se) = evaluate(model, &holdout, &mut ws_eval);
    let mut ranked: Vec<usize> = (0..m).collect();
    ranked.sort_by(|&a, &b| {
        se[a]
            .iter()
            .sum::<f64>()
            .total_cmp(&se[b].iter().sum::<f64>())
    });
    ranked.truncate(cfg.elites.clamp(1, m));
    let per_dim = (0..d)
        .map(|j| (ranked.iter().map(|&e| se[e][j]).sum::<f64>() / ranked.len() as f64) as f32)
        .collect();
    model.elites = ranked.clone();
    Ok(TrainReport {
        epochs,
        best_epoch: best.3,
        holdout_nll: ranked.iter().map(|&e| nll[e]).sum::<f32>() / ranked.len() as f32,
        holdout_mse_per_dim: per_dim,
        elites: ranked,
        split: (train_idx.len(), n_hold),
    })
}
