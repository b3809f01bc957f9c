//! [`Estimator`]: the flight since the last task change, as transitions, and the posterior
//! fitted to it through the frozen model.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{bail, Context};
use mbrl::model::history::normalise_obs;
use mbrl::model::model_file::ModelFile;
use mbrl::model::online_posterior::OnlinePosterior;
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::task_window::TaskWindow;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use shared_types::{LatentEstimate, PayloadObservation, TaskEvent, VelocityCommand};

use crate::config::EstimatorConfig;

/// Observations remembered for pairing with the commands that name them.
const REMEMBERED_FRAMES: usize = 64;

/// Mixed into the run's seed for the estimator's own random stream (its minibatches).
const SEED_SALT: u64 = 0x4c41_5445_4e54;

/// The transitions since the last task change and the posterior fitted to them.
pub struct Estimator {
    cfg: EstimatorConfig,
    model: ProbabilisticEnsemble,
    /// The model file's hash, carried by every estimate.
    model_hash: u64,
    window: TaskWindow,
    q: OnlinePosterior,
    rng: ChaCha8Rng,
    /// Recent observations by camera frame (normalised; `None`: untracked).
    frames: BTreeMap<u64, Option<[f32; 3]>>,
    epoch: u32,
    /// Commands before this tick are left out (the settling after a task change).
    settle_until: u64,
}

impl Estimator {
    /// Loads the model `cfg` names (it must have a latent input); the random stream is
    /// seeded from the run's `seed`.
    pub fn new(cfg: EstimatorConfig, seed: u64) -> anyhow::Result<Self> {
        let (file, model_hash) = ModelFile::load_hashed(&cfg.model)
            .with_context(|| format!("loading the model {}", cfg.model.display()))?;
        let model = file.model;
        if model.latent_dims == 0 {
            bail!(
                "{}: the model has no latent input; the estimator needs a latent model",
                cfg.model.display()
            );
        }
        let q = OnlinePosterior::new(&model, model.latent_dims, &cfg.inference())
            .with_context(|| format!("[latent_estimator] for the model {}", cfg.model.display()))?;
        Ok(Self {
            window: TaskWindow::new(file.history, cfg.window),
            q,
            rng: ChaCha8Rng::seed_from_u64(seed ^ SEED_SALT),
            frames: BTreeMap::new(),
            epoch: 0,
            settle_until: 0,
            model,
            model_hash,
            cfg,
        })
    }

    /// The hash of the model file it infers through (each estimate carries it).
    pub fn model_hash(&self) -> u64 {
        self.model_hash
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// A pickup or dropoff starts a new task: the posterior and the window start over.
    pub fn on_event(&mut self, e: &TaskEvent) {
        if e.kind().is_some_and(|kind| kind.flushes_adaptation()) {
            self.q.reset();
            self.window.clear();
            self.frames.clear();
            self.epoch = self.epoch.wrapping_add(1);
            self.settle_until = e.header.step + self.cfg.settle_ticks;
        }
    }

    /// Remembers the observation for the command that will name it; returns it normalised
    /// (`None`: untracked).
    pub fn on_observation(&mut self, o: &PayloadObservation) -> Option<[f32; 3]> {
        let obs = o
            .is_tracked()
            .then(|| normalise_obs(o.u_px, o.v_px, o.area_px));
        self.frames.insert(o.frame_seq, obs);
        while self.frames.len() > REMEMBERED_FRAMES {
            self.frames.pop_first();
        }
        obs
    }

    /// Lockstep: observation `k` closes tick k − 1 at once (its command is in).
    pub fn close_tick(&mut self, k: u64, obs: Option<[f32; 3]>) {
        if k >= self.settle_until {
            self.window.observe(k, obs);
        }
    }

    /// Command k answers the observation it names: together they are tick k (the window
    /// ignores old and repeated ticks and restarts its history after skipped ones).
    pub fn on_command(&mut self, c: &VelocityCommand) {
        if c.header.step < self.settle_until {
            return; // the settling after a task change
        }
        let obs = self.frames.get(&c.obs_frame_seq).copied().flatten();
        self.window.observe(c.header.step, obs);
        self.window.act(c.header.step, [c.vx, c.vy, c.vz]);
    }

    /// Fits the posterior to the window (at most `max_steps` steps, within `budget`) and
    /// returns the estimate for tick `step`. Nothing is fitted while the payload is
    /// untracked: a blind tick adds no evidence, so z holds.
    pub fn estimate(
        &mut self,
        step: u64,
        stamp_ns: u64,
        max_steps: u64,
        budget: Duration,
    ) -> LatentEstimate {
        let steps = if self.window.tracking() {
            self.q.fit(
                &self.model,
                self.window.rows(),
                self.window.first_id(),
                &mut self.rng,
                max_steps,
                budget,
            )
        } else {
            0
        };
        let q = self.q.posterior();
        let mut est = LatentEstimate {
            model_hash: self.model_hash,
            window_len: self.window.len() as u32,
            inference_steps: steps as u32,
            task_epoch: self.epoch,
            dims: q.dims() as u8,
            ..Default::default()
        };
        for i in 0..q.dims().min(4) {
            est.mean[i] = q.mean[i];
            est.sigma[i] = q.sigma(i);
        }
        est.header.step = step;
        est.header.stamp_ns = stamp_ns;
        est
    }
}
