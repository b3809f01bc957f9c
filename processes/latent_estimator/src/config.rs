//! The `[latent_estimator]` section of a mission file.

use std::path::PathBuf;

use anyhow::bail;
use mbrl::model::online_posterior::{InferenceConfig, InferenceMethod};
use runtime::config::MissionFile;
use serde::Deserialize;

/// The `[latent_estimator]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// The model file: the mission's `[model] path` (not a key of this section).
    #[serde(skip)]
    pub model: PathBuf,
    /// Transitions kept: every one since the task change, up to this many (oldest dropped).
    #[serde(default = "default_window")]
    pub window: usize,
    /// `variational` (the method: Adam on the Gaussian's μ, log σ), `grid` (the exact
    /// posterior on a grid of z; 1-D and 2-D z) or `encoder` (the model's context encoder).
    #[serde(default = "default_method")]
    pub method: InferenceMethod,
    /// Variational: inference steps per tick in lockstep (about what real time fits in
    /// `budget_ms` on a 2-core machine: 2.6 ms a step in `latent_step`).
    #[serde(default = "default_steps")]
    pub steps_per_tick: u64,
    /// Variational: minibatch of one step (released: 16).
    #[serde(default = "default_batch")]
    pub batch: usize,
    /// Variational: Adam step size of the posterior.
    #[serde(default = "default_lr")]
    pub lr: f32,
    /// Variational: Adam's second-moment decay (see `InferenceConfig::adam_beta2`).
    #[serde(default = "default_adam_beta2")]
    pub adam_beta2: f32,
    /// KL weight, as in training.
    #[serde(default = "default_beta")]
    pub beta: f32,
    /// The likelihood's Huber threshold in predicted standard deviations (robust to tracker
    /// outliers); `inf`: the method's plain Gaussian.
    #[serde(default = "default_huber_k")]
    pub huber_k: f32,
    /// Grid: points per dimension.
    #[serde(default = "default_grid_points")]
    pub grid_points: usize,
    /// Grid: it spans [−grid_range, grid_range] per dimension.
    #[serde(default = "default_grid_range")]
    pub grid_range: f32,
    /// Real time: wall-clock time per tick for inference steps (as many as fit).
    #[serde(default = "default_budget_ms")]
    pub budget_ms: u64,
    /// Ticks after a pickup or dropoff whose transitions are left out: the jolt of the
    /// change itself (the drone's velocity loop catching the new weight) is not the new
    /// task's dynamics, and no dataset shows it. Default 12 (3 s, twice the velocity
    /// loop's integral time, `sim::PayloadDroneParams::integral_time_s`): with 4, the
    /// transient pulled the carry's estimate away on the realistic rig
    /// (`results/pickup-realistic.md`).
    #[serde(default = "default_settle_ticks")]
    pub settle_ticks: u64,
}

fn default_window() -> usize {
    400
}
fn default_method() -> InferenceMethod {
    InferenceConfig::default().method
}
fn default_steps() -> u64 {
    25
}
fn default_batch() -> usize {
    InferenceConfig::default().batch
}
fn default_lr() -> f32 {
    InferenceConfig::default().lr
}
fn default_adam_beta2() -> f32 {
    InferenceConfig::default().adam_beta2
}
fn default_beta() -> f32 {
    InferenceConfig::default().beta
}
fn default_huber_k() -> f32 {
    InferenceConfig::default().huber_k
}
fn default_grid_points() -> usize {
    InferenceConfig::default().grid_points
}
fn default_grid_range() -> f32 {
    InferenceConfig::default().grid_range
}
fn default_budget_ms() -> u64 {
    60
}
fn default_settle_ticks() -> u64 {
    12
}

impl EstimatorConfig {
    /// Reads `[latent_estimator]`, and the model from `[model]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        mission.refuse_moved("latent_estimator", "model", "[model] path")?;
        let mut cfg: EstimatorConfig = mission.section("latent_estimator")?;
        cfg.model = mission.model()?.path;
        if cfg.window < 2 {
            bail!(mission.invalid("latent_estimator", "window ≥ 2 is required"));
        }
        // The latent's dimensions are checked against the model when it is loaded.
        let dims = if cfg.method == InferenceMethod::Grid {
            1
        } else {
            0
        };
        if let Err(e) = cfg.inference().validate(dims) {
            bail!(mission.invalid("latent_estimator", e.to_string()));
        }
        Ok(cfg)
    }

    /// The inference settings.
    pub fn inference(&self) -> InferenceConfig {
        InferenceConfig {
            method: self.method,
            batch: self.batch,
            lr: self.lr,
            adam_beta2: self.adam_beta2,
            beta: self.beta,
            huber_k: self.huber_k,
            grid_points: self.grid_points,
            grid_range: self.grid_range,
        }
    }
}
