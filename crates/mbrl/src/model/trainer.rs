//! Training a [`ProbabilisticEnsemble`] by Gaussian NLL: bootstrap resamples per member,
//! a hold-out split with early stopping that keeps the best weights, elite ranking.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use rand_distr::{Distribution, StandardNormal};

use crate::model::context_training::ContextTrainer;
use crate::model::ensemble_mlp::{EnsembleMlp, Workspace};
use crate::model::gaussian::Gaussian;
use crate::model::gaussian_nll::{gaussian_nll, LogVarBounds};
use crate::model::latent::LatentTraining;
use crate::model::normalizer::Normalizer;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::model::transitions::Transitions;
use crate::optim::adam::Adam;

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
    /// Seed of the split, the bootstrap, the batch order and the latent samples.
    pub seed: u64,
    /// Latent meta-training (the ELBO); `None` trains a model without latent.
    pub latent: Option<LatentTraining>,
    /// History dropout: with this probability a training row's history columns are set to
    /// their mean (0 after z-scoring), so that the model must also predict without them —
    /// from z, when it has one. 0: off.
    pub history_dropout: f32,
    /// The input columns that hold the history (`HistoryLayout::history_columns`).
    pub history_columns: std::ops::Range<usize>,
    /// With a context encoder (`model.encoder`): the largest context a step draws per task
    /// (`context_training`); the encoder gives every task's posterior, which `latent`
    /// (unstructured, of the encoder's dimensions) weights in the ELBO.
    pub context_rows: usize,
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
            latent: None,
            history_dropout: 0.0,
            history_columns: 0..0,
            context_rows: 64,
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
    /// Task indices are missing, or name a task the latent settings do not have.
    #[error("task labels: {0}")]
    Tasks(String),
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
    /// A setting that cannot apply to this data.
    #[error("training settings: {0}")]
    Config(String),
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
    /// Hold-out mean-squared error of the mean prediction in normalised target units (1 is
    /// the targets' own variance), mean over members and dimensions.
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
    /// Hold-out NLL of the kept weights (of the normalised targets).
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

/// The rows in hold-out-first order and the hold-out size: whole episodes, drawn at random
/// until they hold at least `n_hold` rows, when `data` names its episodes; single rows
/// otherwise.
fn holdout_order(data: &Transitions, n_hold: usize, rng: &mut ChaCha8Rng) -> (Vec<usize>, usize) {
    let n = data.rows();
    if data.episodes.len() != n {
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(rng);
        return (order, n_hold);
    }
    let mut ids: Vec<u32> = data.episodes.clone();
    ids.sort_unstable();
    ids.dedup();
    ids.shuffle(rng);
    let mut held = std::collections::HashSet::new();
    let mut count = 0;
    let size = |e: u32| data.episodes.iter().filter(|&&x| x == e).count();
    for &e in &ids {
        if count >= n_hold || held.len() + 1 >= ids.len() {
            break;
        }
        held.insert(e);
        count += size(e);
    }
    let (mut hold, mut rest): (Vec<usize>, Vec<usize>) =
        (0..n).partition(|&i| held.contains(&data.episodes[i]));
    let n_hold = hold.len();
    hold.append(&mut rest);
    (hold, n_hold)
}

/// Trains `model` on `data`; the input normaliser is fitted to the training rows. With
/// `cfg.latent`, meta-trains the ELBO: every row's z (the model's last inputs) is sampled
/// from its task's posterior by reparameterisation, the network and the posteriors are
/// optimised together, and the posteriors end up in `model.latents`. Returns with the
/// weights of the best hold-out epoch (hold-out rows use their task's posterior mean);
/// deterministic for a seed.
pub fn train(
    model: &mut ProbabilisticEnsemble,
    data: &Transitions,
    cfg: &TrainConfig,
    mut on_epoch: impl FnMut(&EpochReport),
) -> Result<TrainReport, TrainError> {
    let (din, d, m) = (model.input_dim(), model.output_dim(), model.members());
    let dz = cfg.latent.as_ref().map_or(0, |l| l.dims);
    let f = din.saturating_sub(dz);
    if data.input_dim != f || dz > din {
        return Err(TrainError::Shape {
            what: "input",
            data: data.input_dim,
            model: f,
        });
    }
    if data.target_dim != d {
        return Err(TrainError::Shape {
            what: "target",
            data: data.target_dim,
            model: d,
        });
    }
    for (what, values, width) in [("input", &data.inputs, f), ("target", &data.targets, d)] {
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(TrainError::NonFinite {
                what,
                row: i / width,
                column: i % width,
            });
        }
    }
    if !(0.0..1.0).contains(&cfg.history_dropout)
        || (cfg.history_dropout > 0.0 && cfg.history_columns.end > f)
    {
        return Err(TrainError::Config(format!(
            "history dropout {} over columns {:?} of {f} features (needs 0 ≤ p < 1, columns within)",
            cfg.history_dropout, cfg.history_columns
        )));
    }
    if let Some(enc) = &model.encoder {
        let fits = cfg
            .latent
            .as_ref()
            .is_some_and(|l| l.learns_means() && l.dims == enc.latent_dims && enc.feature_dim == f);
        if !fits || enc.target_dim != d || cfg.context_rows == 0 {
            return Err(TrainError::Config(format!(
                "a context encoder of {}-D z over {} features needs unstructured latent \
                 training of its dimensions and at least one context row",
                enc.latent_dims, enc.feature_dim
            )));
        }
    }
    let n = data.rows();
    let mut posteriors: Vec<Gaussian> = Vec::new();
    if let Some(latent) = &cfg.latent {
        if data.tasks.len() != n {
            return Err(TrainError::Tasks(format!(
                "{} task indices for {n} rows",
                data.tasks.len()
            )));
        }
        let tasks = latent.tasks();
        if let Some(t) = data.tasks.iter().find(|&&t| t as usize >= tasks) {
            return Err(TrainError::Tasks(format!(
                "task {t}, but only {tasks} are configured"
            )));
        }
        posteriors = latent.initial_posteriors();
        model.latent_dims = dz;
    }
    let b = cfg.batch_size.max(1);
    let n_hold = ((n as f32 * cfg.holdout_fraction).round() as usize).max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let (order, n_hold) = holdout_order(data, n_hold, &mut rng);
    let n_hold = n_hold.max(1).min(n.saturating_sub(1));
    if n < b + n_hold {
        return Err(TrainError::TooFewRows {
            rows: n,
            needed: b + n_hold,
            batch: b,
        });
    }
    let (hold_idx, train_idx) = order.split_at(n_hold);
    let task_of = |i: usize| data.tasks.get(i).map_or(0, |&t| t as usize);

    // z-score the features; z itself enters as it is.
    let mut train_inputs = Vec::with_capacity(train_idx.len() * f);
    for &i in train_idx {
        train_inputs.extend_from_slice(&data.inputs[i * f..(i + 1) * f]);
    }
    let feature_norm = Normalizer::fit(&train_inputs, f);
    model.input_norm = Normalizer::identity(din);
    model.input_norm.mean[..f].copy_from_slice(&feature_norm.mean);
    model.input_norm.std[..f].copy_from_slice(&feature_norm.std);
    let mut train_targets = Vec::with_capacity(train_idx.len() * d);
    for &i in train_idx {
        train_targets.extend_from_slice(&data.targets[i * d..(i + 1) * d]);
    }
    let target_norm = Normalizer::fit(&train_targets, d);
    model.target_norm = target_norm.clone();

    let mut holdout = Holdout {
        rows: n_hold,
        inputs: vec![0.0; m * n_hold * din],
        targets: vec![0.0; m * n_hold * d],
    };
    for member in 0..m {
        for (r, &i) in hold_idx.iter().enumerate() {
            let k = member * n_hold + r;
            feature_norm.apply(
                &data.inputs[i * f..(i + 1) * f],
                &mut holdout.inputs[k * din..k * din + f],
            );
            target_norm.apply(
                &data.targets[i * d..(i + 1) * d],
                &mut holdout.targets[k * d..(k + 1) * d],
            );
        }
    }
    let set_holdout_z = |holdout: &mut Holdout, posteriors: &[Gaussian]| {
        for member in 0..m {
            for (r, &i) in hold_idx.iter().enumerate() {
                let k = member * n_hold + r;
                if let Some(q) = posteriors.get(task_of(i)) {
                    holdout.inputs[k * din + f..(k + 1) * din].copy_from_slice(&q.mean);
                }
            }
        }
    };
    set_holdout_z(&mut holdout, &posteriors);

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
    let mut batch_task = vec![0usize; m * b];
    let mut batch_eps = vec![0.0f32; m * b * dz];
    let mut d_out = vec![0.0f32; m * b * 2 * d];
    let mut d_in = vec![0.0f32; m * b * din];
    let mut grads = EnsembleMlp::zeros(shape.clone());
    let mut d_bounds = LogVarBounds::zeros(d);
    let mut d_post: Vec<Gaussian> = posteriors
        .iter()
        .map(|q| Gaussian::prior(q.dims()))
        .collect();
    let mut sizes: Vec<usize> = Vec::new();
    let mut decay: Vec<f32> = Vec::new();
    for l in &model.net.layers {
        sizes.extend([l.weights.len(), l.bias.len()]);
        decay.extend([cfg.weight_decay, 0.0]);
    }
    sizes.extend([d, d]);
    decay.extend([0.0, 0.0]);
    let mut adam = Adam::new(cfg.lr, &sizes);
    let mut adam_z = Adam::new(cfg.lr, &vec![dz; 2 * posteriors.len()]);
    let norms = (&feature_norm, &target_norm);
    let mut context = model.encoder.as_ref().map(|enc| {
        let tasks = posteriors.len();
        ContextTrainer::new(enc, tasks, cfg.context_rows, train_idx, task_of, cfg.lr)
    });
    if let (Some(c), Some(enc)) = (&mut context, &model.encoder) {
        c.evaluate(enc, data, norms, &mut posteriors);
        set_holdout_z(&mut holdout, &posteriors);
    }
    let mut share = vec![0.0f32; posteriors.len()];
    let mut task_rows = vec![0usize; posteriors.len()];
    for &i in train_idx {
        if let Some(n) = task_rows.get_mut(task_of(i)) {
            *n += 1;
        }
    }

    let (_, se0) = evaluate(model, &holdout, &mut ws_eval);
    let score =
        |se: &[Vec<f64>]| se.iter().map(|s| s.iter().sum::<f64>()).sum::<f64>() / (m * d) as f64;
    let mut best = (
        model.net.clone(),
        model.bounds.clone(),
        posteriors.clone(),
        score(&se0),
        0usize,
        model.encoder.clone(),
    );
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
            if let (Some(c), Some(enc)) = (&mut context, &model.encoder) {
                c.draw(enc, data, norms, &mut rng, &mut posteriors);
            }
            for (member, rows) in bootstrap.iter().enumerate() {
                for (r, &i) in rows[s * b..(s + 1) * b].iter().enumerate() {
                    let k = member * b + r;
                    let row = &mut batch_in[k * din..(k + 1) * din];
                    feature_norm.apply(&data.inputs[i * f..(i + 1) * f], &mut row[..f]);
                    if cfg.history_dropout > 0.0 && rng.random::<f32>() < cfg.history_dropout {
                        row[cfg.history_columns.clone()].fill(0.0);
                    }
                    let t = task_of(i);
                    batch_task[k] = t;
                    if let Some(q) = posteriors.get(t) {
                        for j in 0..dz {
                            let e: f32 = StandardNormal.sample(&mut rng);
                            batch_eps[k * dz + j] = e;
                            row[f + j] = q.mean[j] + e * q.sigma(j);
                        }
                    }
                    target_norm.apply(
                        &data.targets[i * d..(i + 1) * d],
                        &mut batch_y[k * d..(k + 1) * d],
                    );
                }
            }
            model.net.forward(&batch_in, &mut ws);
            d_bounds.max.fill(0.0);
            d_bounds.min.fill(0.0);
            let mut loss = gaussian_nll(
                ws.output(),
                &batch_y,
                m,
                &model.bounds,
                &mut d_out,
                &mut d_bounds,
            );
            grads.fill_zero();
            let want_z = !posteriors.is_empty();
            model.net.backward(
                &mut ws,
                &d_out,
                Some(&mut grads),
                want_z.then_some(&mut d_in[..]),
            );
            if let Some(latent) = &cfg.latent {
                for g in &mut d_post {
                    g.mean.fill(0.0);
                    g.log_sigma.fill(0.0);
                }
                share.fill(0.0);
                for k in 0..m * b {
                    let (t, q, g) = (
                        batch_task[k],
                        &posteriors[batch_task[k]],
                        &mut d_post[batch_task[k]],
                    );
                    share[t] += 1.0 / b as f32;
                    for j in 0..dz {
                        let dzj = d_in[k * din + f + j];
                        g.mean[j] += dzj;
                        g.log_sigma[j] += dzj * batch_eps[k * dz + j] * q.sigma(j);
                    }
                }
                // The ELBO Σ_k [Σ_{rows of k} NLL + β KL_k], per row: each row of task k
                // carries β KL_k / N_k. In the units of the loss (Σ members' mean over rows
                // and dimensions of 2 NLL per dimension) that is 2 β KL_k / (d N_k) per row,
                // times task k's share of the batch.
                for (t, q) in posteriors.iter().enumerate() {
                    if share[t] > 0.0 {
                        let w = 2.0 * latent.beta * share[t] / (d as f32 * task_rows[t] as f32);
                        let g = &mut d_post[t];
                        loss += w * q.kl_to_prior(&mut g.mean, &mut g.log_sigma, w);
                    }
                }
                if !latent.learns_means() {
                    for g in &mut d_post {
                        g.mean.fill(0.0);
                    }
                }
                if let (Some(c), Some(enc)) = (&mut context, &mut model.encoder) {
                    c.step(enc, &posteriors, &d_post);
                } else {
                    let mut params: Vec<&mut [f32]> = Vec::new();
                    for q in &mut posteriors {
                        params.push(&mut q.mean);
                        params.push(&mut q.log_sigma);
                    }
                    let mut g: Vec<&[f32]> = Vec::new();
                    for gq in &d_post {
                        g.push(&gq.mean);
                        g.push(&gq.log_sigma);
                    }
                    adam_z.step(&mut params, &g, &[]);
                }
            }
            if !loss.is_finite() {
                return Err(TrainError::Diverged { epoch });
            }
            loss_sum += f64::from(loss);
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
        if let (Some(c), Some(enc)) = (&mut context, &model.encoder) {
            c.evaluate(enc, data, norms, &mut posteriors);
        }
        set_holdout_z(&mut holdout, &posteriors);
        let (nll, se) = evaluate(model, &holdout, &mut ws_eval);
        let current = score(&se);
        let improved = current < best.3 * (1.0 - 1e-4);
        if improved {
            best = (
                model.net.clone(),
                model.bounds.clone(),
                posteriors.clone(),
                current,
                epoch,
                model.encoder.clone(),
            );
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
    model.latents = best.2;
    model.encoder = best.5;
    set_holdout_z(&mut holdout, &model.latents);
    let (nll, se) = evaluate(model, &holdout, &mut ws_eval);
    let mut ranked: Vec<usize> = (0..m).collect();
    ranked.sort_by(|&a, &b| {
        se[a]
            .iter()
            .sum::<f64>()
            .total_cmp(&se[b].iter().sum::<f64>())
    });
    ranked.truncate(cfg.elites.clamp(1, m));
    // Reported in the targets' own units.
    let per_dim = (0..d)
        .map(|j| {
            let mse = ranked.iter().map(|&e| se[e][j]).sum::<f64>() / ranked.len() as f64;
            (mse * f64::from(target_norm.std[j]).powi(2)) as f32
        })
        .collect();
    model.elites = ranked.clone();
    Ok(TrainReport {
        epochs,
        best_epoch: best.4,
        holdout_nll: ranked.iter().map(|&e| nll[e]).sum::<f32>() / ranked.len() as f32,
        holdout_mse_per_dim: per_dim,
        elites: ranked,
        split: (train_idx.len(), n_hold),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(episodes: &[u32]) -> Transitions {
        Transitions {
            inputs: vec![0.0; episodes.len()],
            targets: vec![0.0; episodes.len()],
            input_dim: 1,
            target_dim: 1,
            tasks: Vec::new(),
            episodes: episodes.to_vec(),
        }
    }

    #[test]
    fn the_hold_out_takes_whole_episodes_and_never_all_of_them() {
        // 10 episodes of 20 rows, interleaved as no dataset would be.
        let eps: Vec<u32> = (0..200).map(|i| i % 10).collect();
        let data = rows(&eps);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (order, n_hold) = holdout_order(&data, 30, &mut rng);
        assert_eq!(n_hold, 40, "two whole episodes hold at least 30 rows");
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..200).collect::<Vec<_>>(), "every row once");
        let held: std::collections::HashSet<u32> =
            order[..n_hold].iter().map(|&i| eps[i]).collect();
        assert!(order[n_hold..].iter().all(|&i| !held.contains(&eps[i])));
        // However large the wish, one episode stays for training.
        let (_, n_hold) = holdout_order(&data, 1000, &mut rng);
        assert_eq!(n_hold, 180);
        // Without episodes: single rows.
        let single = Transitions {
            episodes: Vec::new(),
            ..data
        };
        let (order, n_hold) = holdout_order(&single, 30, &mut rng);
        assert_eq!((order.len(), n_hold), (200, 30));
    }
}
