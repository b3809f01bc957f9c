//! Training a [`ProbabilisticEnsemble`] by Gaussian NLL: bootstrap resamples per member,
//! a hold-out split with early stopping that keeps the best weights, elite ranking.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::context_encoder::ContextEncoder;
use crate::model::context_training::ContextTrainer;
use crate::model::ensemble_mlp::{EnsembleMlp, Workspace};
use crate::model::gaussian::Gaussian;
use crate::model::gaussian_nll::LogVarBounds;
use crate::model::latent::LatentTraining;
use crate::model::normalizer::Normalizer;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::model::train_step::{task_of, Dims, Norms, TrainStep};
use crate::model::transitions::Transitions;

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

impl Holdout {
    /// The rows `hold_idx` of `data`, normalised, once per member.
    fn new(data: &Transitions, hold_idx: &[usize], norms: &Norms, dims: Dims) -> Self {
        let Dims { din, d, m, f, .. } = dims;
        let n_hold = hold_idx.len();
        let mut h = Self {
            rows: n_hold,
            inputs: vec![0.0; m * n_hold * din],
            targets: vec![0.0; m * n_hold * d],
        };
        for member in 0..m {
            for (r, &i) in hold_idx.iter().enumerate() {
                let k = member * n_hold + r;
                norms.features.apply(
                    &data.inputs[i * f..(i + 1) * f],
                    &mut h.inputs[k * din..k * din + f],
                );
                norms.targets.apply(
                    &data.targets[i * d..(i + 1) * d],
                    &mut h.targets[k * d..(k + 1) * d],
                );
            }
        }
        h
    }

    /// Each hold-out row's z: its task's posterior mean.
    fn set_z(
        &mut self,
        data: &Transitions,
        hold_idx: &[usize],
        posteriors: &[Gaussian],
        dims: Dims,
    ) {
        let Dims { din, m, f, .. } = dims;
        for member in 0..m {
            for (r, &i) in hold_idx.iter().enumerate() {
                let k = member * self.rows + r;
                if let Some(q) = posteriors.get(task_of(data, i)) {
                    self.inputs[k * din + f..(k + 1) * din].copy_from_slice(&q.mean);
                }
            }
        }
    }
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
    let dims = check(model, data, cfg)?;
    let mut t = Trainer::new(model, data, cfg, dims)?;
    let (_, se0) = t.evaluate(model);
    let mut best = Best::of(model, &t.posteriors, t.score(&se0), 0);
    let mut since_best = 0;
    let mut epochs = 0;
    for epoch in 1..=cfg.max_epochs {
        epochs = epoch;
        let (train_loss, nll, current) = t.epoch(model, epoch)?;
        let improved = current < best.score * (1.0 - 1e-4);
        if improved {
            best = Best::of(model, &t.posteriors, current, epoch);
            since_best = 0;
        } else {
            since_best += 1;
        }
        let report = EpochReport {
            epoch,
            train_loss,
            holdout_nll: nll,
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
    Ok(t.finish(model, best, epochs))
}

/// Checks the data and the settings against the model; the widths.
fn check(
    model: &ProbabilisticEnsemble,
    data: &Transitions,
    cfg: &TrainConfig,
) -> Result<Dims, TrainError> {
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
    Ok(Dims { din, d, m, dz, f })
}

/// The tasks' initial posteriors (none without latent training); sets the model's latent
/// width.
fn task_posteriors(
    model: &mut ProbabilisticEnsemble,
    data: &Transitions,
    cfg: &TrainConfig,
    dz: usize,
) -> Result<Vec<Gaussian>, TrainError> {
    let Some(latent) = &cfg.latent else {
        return Ok(Vec::new());
    };
    let n = data.rows();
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
    model.latent_dims = dz;
    Ok(latent.initial_posteriors())
}

/// The weights (and posteriors, and encoder) of the best hold-out epoch so far.
struct Best {
    net: EnsembleMlp,
    bounds: LogVarBounds,
    posteriors: Vec<Gaussian>,
    score: f64,
    epoch: usize,
    encoder: Option<ContextEncoder>,
}

impl Best {
    fn of(
        model: &ProbabilisticEnsemble,
        posteriors: &[Gaussian],
        score: f64,
        epoch: usize,
    ) -> Self {
        Self {
            net: model.net.clone(),
            bounds: model.bounds.clone(),
            posteriors: posteriors.to_vec(),
            score,
            epoch,
            encoder: model.encoder.clone(),
        }
    }
}

/// One training run's state: the split, the normalisers, the hold-out set, each member's
/// bootstrap, the step's buffers, the posteriors and the random stream.
struct Trainer<'a> {
    data: &'a Transitions,
    cfg: &'a TrainConfig,
    dims: Dims,
    rng: ChaCha8Rng,
    hold_idx: Vec<usize>,
    train_idx: Vec<usize>,
    norms: Norms,
    holdout: Holdout,
    ws_eval: Workspace,
    bootstrap: Vec<Vec<usize>>,
    step: TrainStep,
    context: Option<ContextTrainer>,
    posteriors: Vec<Gaussian>,
}

impl<'a> Trainer<'a> {
    /// Draws the split and the bootstraps, fits the normalisers (into `model` too).
    fn new(
        model: &mut ProbabilisticEnsemble,
        data: &'a Transitions,
        cfg: &'a TrainConfig,
        dims: Dims,
    ) -> Result<Self, TrainError> {
        let posteriors = task_posteriors(model, data, cfg, dims.dz)?;
        let n = data.rows();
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
        let norms = fit_norms(model, data, train_idx, dims);
        let holdout = Holdout::new(data, hold_idx, &norms, dims);
        // Each member trains on its own bootstrap resample of the training rows.
        let bootstrap: Vec<Vec<usize>> = (0..dims.m)
            .map(|_| {
                (0..train_idx.len())
                    .map(|_| train_idx[rng.random_range(0..train_idx.len())])
                    .collect()
            })
            .collect();
        let mut task_rows = vec![0usize; posteriors.len()];
        for &i in train_idx {
            if let Some(n) = task_rows.get_mut(task_of(data, i)) {
                *n += 1;
            }
        }
        let step = TrainStep::new(model, cfg, dims, &posteriors, task_rows);
        let context = model.encoder.as_ref().map(|enc| {
            let tasks = posteriors.len();
            ContextTrainer::new(
                enc,
                tasks,
                cfg.context_rows,
                train_idx,
                |i| task_of(data, i),
                cfg.lr,
            )
        });
        let mut t = Self {
            data,
            cfg,
            dims,
            rng,
            ws_eval: Workspace::new(model.net.shape(), n_hold),
            hold_idx: hold_idx.to_vec(),
            train_idx: train_idx.to_vec(),
            norms,
            holdout,
            bootstrap,
            step,
            context,
            posteriors,
        };
        if let (Some(c), Some(enc)) = (&mut t.context, &model.encoder) {
            c.evaluate(enc, data, t.norms.pair(), &mut t.posteriors);
        }
        t.holdout.set_z(data, &t.hold_idx, &t.posteriors, dims);
        Ok(t)
    }

    /// The hold-out score: the mean squared error over members and dimensions.
    fn score(&self, se: &[Vec<f64>]) -> f64 {
        se.iter().map(|s| s.iter().sum::<f64>()).sum::<f64>() / (self.dims.m * self.dims.d) as f64
    }

    fn evaluate(&mut self, model: &ProbabilisticEnsemble) -> (Vec<f32>, Vec<Vec<f64>>) {
        evaluate(model, &self.holdout, &mut self.ws_eval)
    }

    /// One epoch over every member's bootstrap; (mean training loss, hold-out NLL mean over
    /// members, hold-out score).
    fn epoch(
        &mut self,
        model: &mut ProbabilisticEnsemble,
        epoch: usize,
    ) -> Result<(f32, f32, f64), TrainError> {
        for list in &mut self.bootstrap {
            list.shuffle(&mut self.rng);
        }
        let steps = self.train_idx.len() / self.cfg.batch_size.max(1);
        let mut loss_sum = 0.0f64;
        for s in 0..steps {
            if let (Some(c), Some(enc)) = (&mut self.context, &model.encoder) {
                c.draw(
                    enc,
                    self.data,
                    self.norms.pair(),
                    &mut self.rng,
                    &mut self.posteriors,
                );
            }
            let (data, cfg) = (self.data, self.cfg);
            self.step.fill(
                &self.bootstrap,
                s,
                data,
                &self.norms,
                cfg,
                &self.posteriors,
                &mut self.rng,
            );
            let want_z = !self.posteriors.is_empty();
            let mut loss = self.step.network_gradients(model, want_z);
            if let Some(latent) = &cfg.latent {
                let context = match (&mut self.context, &mut model.encoder) {
                    (Some(c), Some(enc)) => Some((c, enc)),
                    _ => None,
                };
                self.step
                    .update_posteriors(latent, &mut self.posteriors, context, &mut loss);
            }
            if !loss.is_finite() {
                return Err(TrainError::Diverged { epoch });
            }
            loss_sum += f64::from(loss);
            self.step.update_network(model);
        }
        if let (Some(c), Some(enc)) = (&mut self.context, &model.encoder) {
            c.evaluate(enc, self.data, self.norms.pair(), &mut self.posteriors);
        }
        self.holdout
            .set_z(self.data, &self.hold_idx, &self.posteriors, self.dims);
        let (nll, se) = self.evaluate(model);
        let train_loss = (loss_sum / steps.max(1) as f64) as f32;
        Ok((
            train_loss,
            nll.iter().sum::<f32>() / self.dims.m as f32,
            self.score(&se),
        ))
    }

    /// Restores the best epoch's weights, ranks the elites; the report.
    fn finish(
        mut self,
        model: &mut ProbabilisticEnsemble,
        best: Best,
        epochs: usize,
    ) -> TrainReport {
        let Dims { m, d, .. } = self.dims;
        model.net = best.net;
        model.bounds = best.bounds;
        model.latents = best.posteriors;
        model.encoder = best.encoder;
        self.holdout
            .set_z(self.data, &self.hold_idx, &model.latents, self.dims);
        let (nll, se) = self.evaluate(model);
        let mut ranked: Vec<usize> = (0..m).collect();
        ranked.sort_by(|&a, &b| {
            se[a]
                .iter()
                .sum::<f64>()
                .total_cmp(&se[b].iter().sum::<f64>())
        });
        ranked.truncate(self.cfg.elites.clamp(1, m));
        // Reported in the targets' own units.
        let per_dim = (0..d)
            .map(|j| {
                let mse = ranked.iter().map(|&e| se[e][j]).sum::<f64>() / ranked.len() as f64;
                (mse * f64::from(self.norms.targets.std[j]).powi(2)) as f32
            })
            .collect();
        model.elites = ranked.clone();
        TrainReport {
            epochs,
            best_epoch: best.epoch,
            holdout_nll: ranked.iter().map(|&e| nll[e]).sum::<f32>() / ranked.len() as f32,
            holdout_mse_per_dim: per_dim,
            elites: ranked,
            split: (self.train_idx.len(), self.hold_idx.len()),
        }
    }
}

/// Fits the normalisers to the training rows and sets the model's: the features are
/// z-scored, z enters as it is.
fn fit_norms(
    model: &mut ProbabilisticEnsemble,
    data: &Transitions,
    train_idx: &[usize],
    dims: Dims,
) -> Norms {
    let Dims { din, d, f, .. } = dims;
    let mut train_inputs = Vec::with_capacity(train_idx.len() * f);
    for &i in train_idx {
        train_inputs.extend_from_slice(&data.inputs[i * f..(i + 1) * f]);
    }
    let features = Normalizer::fit(&train_inputs, f);
    model.input_norm = Normalizer::identity(din);
    model.input_norm.mean[..f].copy_from_slice(&features.mean);
    model.input_norm.std[..f].copy_from_slice(&features.std);
    let mut train_targets = Vec::with_capacity(train_idx.len() * d);
    for &i in train_idx {
        train_targets.extend_from_slice(&data.targets[i * d..(i + 1) * d]);
    }
    let targets = Normalizer::fit(&train_targets, d);
    model.target_norm = targets.clone();
    Norms { features, targets }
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
