//! The estimator's loop.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use mbrl::model::history::normalise_obs;
use mbrl::model::model_file::ModelFile;
use mbrl::model::online_posterior::{InferenceConfig, InferenceMethod, OnlinePosterior};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::task_window::TaskWindow;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use runtime::config::{ClockConfig, ClockMode, MissionFile};
use runtime::lockstep::{await_step, Awaited};
use runtime::{
    EventLoop, Flow, HealthReporter, Input, LoopStats, ProcessContext, Publisher, Shutdown,
    Subscriber, Wake,
};
use serde::Deserialize;
use shared_types::topics::{LATENT_ESTIMATE, PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{
    LatentEstimate, PayloadObservation, ProcessState, TaskEvent, TrackState, VelocityCommand,
};

/// The `[latent_estimator]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Model file, relative to the mission file.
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
    /// Reads `[latent_estimator]`; `model` is resolved against the mission file.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut cfg: EstimatorConfig = mission.section("latent_estimator")?;
        cfg.model = mission.resolve(&cfg.model);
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

/// Observations remembered for pairing with the commands that name them.
const REMEMBERED_FRAMES: usize = 64;

/// The flight since the last task change, as transitions, and the posterior fitted to it.
struct Estimator<'a> {
    cfg: &'a EstimatorConfig,
    model: &'a ProbabilisticEnsemble,
    window: TaskWindow,
    q: OnlinePosterior,
    rng: ChaCha8Rng,
    /// Recent observations by camera frame (normalised; `None`: untracked).
    frames: BTreeMap<u64, Option<[f32; 3]>>,
    epoch: u32,
    /// Commands before this tick are left out (the settling after a task change).
    settle_until: u64,
    /// Real time: commands from ticks too far ahead of the clock and observations stamped
    /// in the future, refused.
    refused: u64,
}

impl Estimator<'_> {
    fn on_event(&mut self, e: &TaskEvent) {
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
    fn on_observation(&mut self, o: &PayloadObservation) -> Option<[f32; 3]> {
        let tracked = matches!(o.track(), Some(TrackState::Stable | TrackState::Held));
        let obs = tracked.then(|| normalise_obs(o.u_px, o.v_px, o.area_px));
        self.frames.insert(o.frame_seq, obs);
        while self.frames.len() > REMEMBERED_FRAMES {
            self.frames.pop_first();
        }
        obs
    }

    /// Command k answers the observation it names: together they are tick k (the window
    /// ignores old and repeated ticks and restarts its history after skipped ones).
    fn on_command(&mut self, c: &VelocityCommand) {
        if c.header.step < self.settle_until {
            return; // the settling after a task change
        }
        let obs = self.frames.get(&c.obs_frame_seq).copied().flatten();
        self.window.observe(c.header.step, obs);
        self.window.act(c.header.step, [c.vx, c.vy, c.vz]);
    }

    /// Fits the posterior to the window and returns the estimate for tick `step`. Nothing
    /// is fitted while the payload is untracked: a blind tick adds no evidence, so z holds.
    fn estimate(
        &mut self,
        step: u64,
        stamp_ns: u64,
        max_steps: u64,
        budget: Duration,
    ) -> LatentEstimate {
        let steps = if self.window.tracking() {
            self.q.fit(
                self.model,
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

struct Inputs {
    observations: Subscriber<PayloadObservation>,
    commands: Subscriber<VelocityCommand>,
    events: Subscriber<TaskEvent>,
}

/// The estimator's nice value (0 is everyone else's).
const ESTIMATOR_NICE: i32 = 10;

/// Runs until shutdown.
pub fn run(cfg: &EstimatorConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (clock, seed, bus, shutdown) = (&ctx.clock, ctx.seed, &ctx.bus, &ctx.shutdown);
    // Inference is anytime and z changes slowly: when the cores are contended, the planner
    // and the camera must win (a late command makes the drone hover; a late z costs nothing).
    if let Err(e) = runtime::lower_priority(ESTIMATOR_NICE) {
        tracing::warn!("could not lower the estimator's priority: {e}");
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
    // Subscribers first, then the publisher: a planner that sees the publisher knows the
    // estimator already listens to tick 0.
    let inputs = Inputs {
        observations: bus.subscriber(PAYLOAD_OBSERVATION, 64)?,
        commands: bus.subscriber(VELOCITY_COMMAND, 16)?,
        events: bus.subscriber(TASK_EVENT, 16)?,
    };
    let mut publisher = bus.publisher(LATENT_ESTIMATE)?;
    let mut health = HealthReporter::new(bus, "latent_estimator")?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Running, 0)?;

    let q = OnlinePosterior::new(&model, model.latent_dims, &cfg.inference())
        .with_context(|| format!("[latent_estimator] for the model {}", cfg.model.display()))?;
    let mut est = Estimator {
        cfg,
        model: &model,
        window: TaskWindow::new(file.history, cfg.window),
        q,
        rng: ChaCha8Rng::seed_from_u64(seed ^ 0x4c41_5445_4e54),
        frames: BTreeMap::new(),
        epoch: 0,
        settle_until: 0,
        refused: 0,
    };
    let k = match clock.mode {
        ClockMode::Lockstep => lockstep(
            &mut est,
            &inputs,
            clock,
            shutdown,
            &mut publisher,
            &mut stats,
            &mut health,
        )?,
        ClockMode::Realtime => realtime(
            &mut est,
            &inputs,
            clock,
            shutdown,
            &mut publisher,
            &mut stats,
            &mut health,
        )?,
    };
    let _ = health.report(&mut stats, ProcessState::Stopping, k);
    runtime::linger();
    Ok(ExitCode::SUCCESS)
}

/// Lockstep: observation k closes the transition of command k−1; a fixed number of steps.
fn lockstep(
    est: &mut Estimator,
    inputs: &Inputs,
    clock: &ClockConfig,
    shutdown: &Shutdown,
    publisher: &mut Publisher<LatentEstimate>,
    stats: &mut LoopStats,
    health: &mut HealthReporter,
) -> anyhow::Result<u64> {
    let timeout = Duration::from_secs_f64(clock.lockstep_timeout_s);
    let mut stale = 0;
    let mut k = 0u64;
    while !shutdown.requested() {
        let obs = match await_step(&inputs.observations, k, timeout, shutdown, &mut stale)? {
            Awaited::Arrived(o) => o,
            Awaited::TimedOut => {
                stats.missed_deadlines += 1;
                continue;
            }
            Awaited::Shutdown => break,
        };
        let started = Instant::now();
        k = obs.header.step;
        inputs.events.drain(|e| est.on_event(&e))?;
        // Command k−1 arrived before observation k (sim_world waits for it).
        inputs.commands.drain(|c| est.on_command(&c))?;
        // Observation k closes tick k−1 at once (its command is in).
        let now = est.on_observation(&obs);
        if k >= est.settle_until {
            est.window.observe(k, now);
        }
        let e = est.estimate(
            k,
            obs.header.stamp_ns,
            est.cfg.steps_per_tick,
            Duration::MAX,
        );
        publisher.send(e)?;
        stats.record(started.elapsed());
        stats.dropped_messages = inputs.observations.stats().lost + inputs.commands.stats().lost;
        health.maybe_report(stats, ProcessState::Running, k)?;
        k += 1;
    }
    Ok(k)
}

/// Real time: each command closes a tick (it names the observation it was planned from);
/// the estimate follows it with as many steps as fit the budget.
fn realtime(
    est: &mut Estimator,
    inputs: &Inputs,
    clock: &ClockConfig,
    shutdown: &Shutdown,
    publisher: &mut Publisher<LatentEstimate>,
    stats: &mut LoopStats,
    health: &mut HealthReporter,
) -> anyhow::Result<u64> {
    let budget = Duration::from_millis(est.cfg.budget_ms);
    let period_ns = (clock.period_s * 1e9) as u64;
    let mut k = 0;
    let mut failure = None;
    EventLoop::new()
        .input(Input::of(&inputs.commands))
        .input(Input::of(&inputs.observations).deadline(None))
        .run(shutdown, stats, |wake, stats| {
            let mut body = || -> anyhow::Result<()> {
                inputs.events.drain(|e| est.on_event(&e))?;
                // Observations first: the command about to be read may name the newest.
                let now_ns = runtime::monotonic_ns();
                inputs.observations.drain(|o| {
                    // A picture from the future is no picture: never paired with a command.
                    if runtime::is_future_stamp(o.header.stamp_ns, now_ns, period_ns) {
                        est.refused += 1;
                    } else {
                        est.on_observation(&o);
                    }
                })?;
                if wake != Wake::Data(0) {
                    // No command (the planner is late or gone): still the heartbeat the
                    // watchdog listens for.
                    let state = stats.state();
                    health.maybe_report(stats, state, k)?;
                    return Ok(());
                }
                let mut newest = None;
                inputs.commands.drain(|c| {
                    // Ticks are on the shared grid: one far ahead would lock out the rest.
                    if runtime::is_future_tick(c.header.step, now_ns, period_ns) {
                        est.refused += 1;
                    } else {
                        est.on_command(&c);
                        newest = Some(c);
                    }
                })?;
                let Some(c) = newest else { return Ok(()) };
                k = c.header.step;
                let e = est.estimate(k, c.header.stamp_ns, u64::MAX, budget);
                publisher.send(e)?;
                stats.dropped_messages =
                    inputs.observations.stats().lost + inputs.commands.stats().lost + est.refused;
                let state = stats.state();
                health.maybe_report(stats, state, k)?;
                Ok(())
            };
            match body() {
                Ok(()) => Flow::Continue,
                Err(e) => {
                    failure = Some(e);
                    Flow::Stop
                }
            }
        })?;
    match failure {
        Some(e) => Err(e),
        None => Ok(k),
    }
}
