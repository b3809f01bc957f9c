//! The estimator's loop.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context};
use mbrl::model::history::{normalise_obs, transitions, Tick};
use mbrl::model::latent::{InferenceConfig, LatentPosterior};
use mbrl::model::model_file::ModelFile;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use runtime::config::{ClockMode, MissionFile};
use runtime::lockstep::{await_step, Awaited};
use runtime::{HealthReporter, LoopStats, ProcessContext};
use serde::Deserialize;
use shared_types::topics::{LATENT_ESTIMATE, PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{LatentEstimate, ProcessState, TrackState};

/// The `[latent_estimator]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Model file, relative to the mission file.
    pub model: PathBuf,
    /// Transitions kept (the last N since the task change).
    #[serde(default = "default_window")]
    pub window: usize,
    /// Inference steps per tick in lockstep.
    #[serde(default = "default_steps")]
    pub steps_per_tick: u64,
    /// Minibatch of one step (released: 16).
    #[serde(default = "default_batch")]
    pub batch: usize,
    /// Adam step size of the posterior.
    #[serde(default = "default_lr")]
    pub lr: f32,
    /// KL weight, as in training.
    #[serde(default = "default_beta")]
    pub beta: f32,
}

fn default_window() -> usize {
    40
}
fn default_steps() -> u64 {
    25
}
fn default_batch() -> usize {
    16
}
fn default_lr() -> f32 {
    0.05
}
fn default_beta() -> f32 {
    0.1
}

impl EstimatorConfig {
    /// Reads `[latent_estimator]`; `model` is resolved against the mission file.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut cfg: EstimatorConfig = mission.section("latent_estimator")?;
        cfg.model = mission.resolve(&cfg.model);
        if cfg.window < 2 || cfg.batch == 0 || !(cfg.lr > 0.0 && cfg.lr.is_finite()) {
            bail!(mission.invalid(
                "latent_estimator",
                "window ≥ 2, batch ≥ 1 and lr > 0 are required"
            ));
        }
        Ok(cfg)
    }
}

/// Runs until shutdown.
pub fn run(cfg: &EstimatorConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (clock, seed, bus, shutdown) = (&ctx.clock, ctx.seed, &ctx.bus, &ctx.shutdown);
    if clock.mode != ClockMode::Lockstep {
        bail!("latent_estimator runs in lockstep only so far ([clock] mode = \"lockstep\"); real time is the next part of issue 6");
    }
    let file = ModelFile::load(&cfg.model)
        .with_context(|| format!("loading the model {}", cfg.model.display()))?;
    let model = file.model;
    if model.latent_dims == 0 {
        bail!(
            "{}: the model has no latent input; the estimator needs a latent model",
            cfg.model.display()
        );
    }
    let layout = file.history;
    // Subscribers first, then the publisher: a planner that sees the publisher knows the
    // estimator already listens to tick 0.
    let observations = bus.subscriber(PAYLOAD_OBSERVATION, 16)?;
    let commands = bus.subscriber(VELOCITY_COMMAND, 16)?;
    let events = bus.subscriber(TASK_EVENT, 16)?;
    let mut publisher = bus.publisher(LATENT_ESTIMATE)?;
    let mut health = HealthReporter::new(bus, "latent_estimator")?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Running, 0)?;

    let inference = InferenceConfig {
        batch: cfg.batch,
        lr: cfg.lr,
        beta: cfg.beta,
    };
    let mut q = LatentPosterior::new(&model, model.latent_dims, inference);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4c41_5445_4e54);
    let mut ticks: Vec<Tick> = Vec::new();
    let mut pending_obs: BTreeMap<u64, Option<[f32; 3]>> = BTreeMap::new();
    let mut epoch = 0u32;
    let timeout = Duration::from_secs_f64(clock.lockstep_timeout_s);
    let mut stale = 0;
    let mut k = 0u64;
    while !shutdown.requested() {
        let started = std::time::Instant::now();
        let obs = match await_step(&observations, k, timeout, shutdown, &mut stale)? {
            Awaited::Arrived(o) => o,
            Awaited::TimedOut => {
                stats.missed_deadlines += 1;
                continue;
            }
            Awaited::Shutdown => break,
        };
        k = obs.header.step;
        events.drain(|e| {
            if e.kind().is_some_and(|kind| kind.flushes_adaptation()) {
                q.reset();
                ticks.clear();
                pending_obs.clear();
                epoch = epoch.wrapping_add(1);
            }
        })?;
        let tracked = matches!(obs.track(), Some(TrackState::Stable | TrackState::Held));
        pending_obs.insert(
            k,
            tracked.then(|| normalise_obs(obs.u_px, obs.v_px, obs.area_px)),
        );
        // Commands answer the observation of their tick: pair each with it.
        commands.drain(|c| {
            if let Some(o) = pending_obs.remove(&c.header.step) {
                ticks.push(Tick {
                    obs: o,
                    action: [c.vx, c.vy, c.vz],
                });
            }
        })?;
        // The current observation closes the last transition (its action is not known yet).
        let mut with_now = ticks.clone();
        if let Some(&o) = pending_obs.get(&k) {
            with_now.push(Tick {
                obs: o,
                action: [0.0; 3],
            });
        }
        let keep = cfg.window + layout.obs_history.max(layout.action_history) + 1;
        if ticks.len() > keep {
            ticks.drain(..ticks.len() - keep);
        }
        pending_obs.retain(|&s, _| s + 8 > k);
        let mut window = transitions(layout, &[(with_now, 0)]);
        // Ticks before the window are kept only as history: drop their rows, whose own
        // history would be padded (the episode-start fill) rather than what was flown.
        let excess = window.rows().saturating_sub(cfg.window);
        if excess > 0 {
            window.inputs.drain(..excess * window.input_dim);
            window.targets.drain(..excess * window.target_dim);
            window.tasks.drain(..excess);
        }
        let steps = if window.rows() > 0 {
            q.run(&model, &window, &mut rng, cfg.steps_per_tick, Duration::MAX)
        } else {
            0
        };
        let mut est = LatentEstimate {
            window_len: window.rows() as u32,
            inference_steps: steps as u32,
            task_epoch: epoch,
            dims: q.q.dims() as u8,
            ..Default::default()
        };
        for i in 0..q.q.dims().min(4) {
            est.mean[i] = q.q.mean[i];
            est.sigma[i] = q.q.sigma(i);
        }
        est.header.step = k;
        est.header.stamp_ns = obs.header.stamp_ns;
        publisher.send(est)?;
        stats.record(started.elapsed());
        stats.dropped_messages = observations.stats().lost + commands.stats().lost;
        health.maybe_report(&mut stats, ProcessState::Running, k)?;
        k += 1;
    }
    let _ = health.report(&mut stats, ProcessState::Stopping, k);
    Ok(ExitCode::SUCCESS)
}
