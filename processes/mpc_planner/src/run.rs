//! The planner's loop.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use mbrl::inference::kernel::{Kernel, KERNEL_ENV};
use mbrl::model::history::normalise_obs;
use mbrl::model::latent::Gaussian;
use mbrl::model::model_file::ModelFile;
use mbrl::planning::cem::CemConfig;
use mbrl::planning::controllers::{
    Controller, ControllerKind, MpcController, PidController, PidGains,
};
use mbrl::planning::cost::TrackingCost;
use mbrl::planning::paths::{circle, figure8, hover, sine, square, Path, Point, DEFAULT_AREA};
use mbrl::planning::probe::{Probe, ProbeConfig};
use mbrl::planning::waypoints::WaypointFollower;
use runtime::config::{ClockConfig, ClockMode, MissionFile};
use runtime::lockstep::{await_step, Awaited};
use runtime::{
    HealthReporter, LoopStats, ProcessContext, Publisher, Shutdown, Subscriber, TickClock,
};
use serde::Deserialize;
use shared_types::topics::{
    LATENT_ESTIMATE, PAYLOAD_OBSERVATION, PLAN_DIAGNOSTICS, VELOCITY_COMMAND, WAYPOINTS,
};
use shared_types::{
    CommandSource, LatentEstimate, PayloadObservation, PlanDiagnostics, ProcessState, TrackState,
    VelocityCommand, Waypoints, CONTROL_PERIOD_NS, MAX_HORIZON, NO_FRAME,
};

/// The `[mpc_planner]` section.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// `latent`, `known_latent`, `history`, `no_history` or `pid`.
    pub controller: String,
    /// `hover`, `square`, `circle`, `figure8` or `sine`.
    pub path: String,
    /// Model file (model-based controllers), relative to the mission file.
    #[serde(default)]
    pub model: Option<PathBuf>,
    /// The true latent, for `known_latent`.
    #[serde(default)]
    pub known_latent: Option<Vec<f32>>,
    /// CEM population.
    #[serde(default = "d_pop")]
    pub population: usize,
    /// CEM elites.
    #[serde(default = "d_elites")]
    pub elites: usize,
    /// CEM iterations.
    #[serde(default = "d_iters")]
    pub iterations: u32,
    /// Particles per candidate (TS∞).
    #[serde(default = "d_particles")]
    pub particles: usize,
    /// Planning horizon in ticks.
    #[serde(default = "d_horizon")]
    pub horizon: usize,
    /// Time budget of one plan (the anytime deadline).
    #[serde(default = "d_budget")]
    pub budget_ms: u64,
    /// Distance (normalised image units) at which the first waypoint counts as reached.
    #[serde(default = "d_tol")]
    pub start_tolerance: f32,
    /// Scale of the observation dimensions in the cost.
    #[serde(default = "d_sigma")]
    pub obs_sigma: [f32; 3],
    /// Real time: after this long without seeing the payload (lost, or no fresh frame), the
    /// planner stops commanding, so the drone side hovers and then lands (`tello_link`'s
    /// `land_after_s`) rather than hover blind until the battery is flat. 0: never.
    #[serde(default = "d_blind")]
    pub blind_land_after_s: f64,
    /// The PID controller's gains (`controller = "pid"`).
    #[serde(default)]
    pub pid: PidGains,
    /// The dither after each task change (`controller = "latent"`; off by default).
    #[serde(default)]
    pub probe: ProbeConfig,
    /// The rollouts' inference kernel: `auto` (the fastest this CPU runs: bf16 where it has
    /// AVX512-BF16), `f32` (the fastest f32 one) or one of `avx512-bf16`, `avx512`, `avx2`,
    /// `portable`. `LF_KERNEL`, when set, overrides it.
    #[serde(default = "d_kernel")]
    pub kernel: String,
    /// Join the path at the waypoint nearest the payload (`mpc_planner --rejoin`, a restart
    /// while the drone flies), not at its start. Not a mission key.
    #[serde(skip)]
    pub rejoin: bool,
}

fn d_pop() -> usize {
    200
}
fn d_elites() -> usize {
    20
}
fn d_iters() -> u32 {
    4
}
fn d_particles() -> usize {
    5
}
fn d_horizon() -> usize {
    5
}
fn d_budget() -> u64 {
    150
}
fn d_tol() -> f32 {
    0.05
}
fn d_sigma() -> [f32; 3] {
    [0.1, 0.1, 2e-4]
}
fn d_blind() -> f64 {
    5.0
}
fn d_kernel() -> String {
    "auto".to_owned()
}

impl PlannerConfig {
    /// Reads and checks `[mpc_planner]`.
    pub fn from_mission(mission: &MissionFile) -> anyhow::Result<Self> {
        let mut cfg: PlannerConfig = mission.section("mpc_planner")?;
        cfg.model = cfg.model.map(|m| mission.resolve(&m));
        if ControllerKind::from_name(&cfg.controller).is_none() {
            bail!(mission.invalid(
                "mpc_planner.controller",
                format!(
                    "{:?}: one of latent, known_latent, history, no_history, pid",
                    cfg.controller
                )
            ));
        }
        if path_named(&cfg.path, DEFAULT_AREA).is_none() {
            bail!(mission.invalid(
                "mpc_planner.path",
                format!(
                    "{:?}: one of hover, square, circle, figure8, sine",
                    cfg.path
                )
            ));
        }
        if !(cfg.blind_land_after_s.is_finite() && cfg.blind_land_after_s >= 0.0) {
            bail!(mission.invalid(
                "mpc_planner.blind_land_after_s",
                "must be a number of seconds >= 0 (0: never)"
            ));
        }
        if cfg.horizon == 0
            || cfg.horizon > MAX_HORIZON
            || cfg.population == 0
            || cfg.particles == 0
        {
            bail!(mission.invalid(
                "mpc_planner",
                format!("horizon in 1..={MAX_HORIZON}, population and particles ≥ 1")
            ));
        }
        if let Err(e) = Kernel::select(Some(&cfg.kernel)) {
            bail!(mission.invalid("mpc_planner.kernel", e.to_string()));
        }
        cfg.inference_kernel()?;
        if let Err(e) = cfg.probe.check() {
            bail!(mission.invalid("mpc_planner.probe", e));
        }
        let g = &cfg.pid;
        let mut gains = g.kp.iter().chain(&g.ki).chain(&g.kd);
        if !(gains.all(|x| x.is_finite() && *x >= 0.0) && g.limit > 0.0 && g.limit <= 1.0) {
            bail!(mission.invalid(
                "mpc_planner.pid",
                "gains must be finite and >= 0, limit in (0, 1]"
            ));
        }
        Ok(cfg)
    }

    /// The inference kernel: `LF_KERNEL` if set, else the `kernel` key.
    pub fn inference_kernel(&self) -> anyhow::Result<Kernel> {
        let setting = std::env::var(KERNEL_ENV).ok();
        match Kernel::from_env() {
            Ok(Some(k)) => Ok(k),
            Ok(None) => Ok(Kernel::select(Some(&self.kernel))?),
            Err(e) => bail!("{KERNEL_ENV}={}: {e}", setting.unwrap_or_default()),
        }
    }
}

fn path_named(name: &str, area: f32) -> Option<Path> {
    Some(match name {
        "hover" => hover([0.5, 0.5, area]),
        "square" => square(14, area),
        "circle" => circle(50, area),
        "figure8" => figure8(80, area),
        "sine" => sine(60, area),
        _ => return None,
    })
}

fn controller(
    cfg: &PlannerConfig,
    kind: ControllerKind,
    seed: u64,
    budget: Option<Duration>,
) -> anyhow::Result<Box<dyn Controller>> {
    if kind == ControllerKind::Pid {
        return Ok(Box::new(PidController::new(cfg.pid.clone())));
    }
    let path = cfg
        .model
        .as_ref()
        .context("mpc_planner.model: a model-based controller needs a model file")?;
    let file =
        ModelFile::load(path).with_context(|| format!("loading the model {}", path.display()))?;
    let wants_latent = matches!(kind, ControllerKind::Latent | ControllerKind::KnownLatent);
    if wants_latent != (file.model.latent_dims > 0) {
        bail!(
            "{}: controller {} needs a model {} latent input",
            path.display(),
            kind.name(),
            if wants_latent { "with" } else { "without" }
        );
    }
    let known = match (kind, &cfg.known_latent) {
        (ControllerKind::KnownLatent, Some(z)) => Some(Gaussian {
            mean: z.clone(),
            log_sigma: vec![(1e-3f32).ln(); z.len()],
        }),
        (ControllerKind::KnownLatent, None) => {
            bail!("mpc_planner.known_latent: known_latent needs the true latent")
        }
        _ => None,
    };
    let cem = CemConfig {
        horizon: cfg.horizon,
        action_dim: 3,
        lower: vec![-1.0; 3],
        upper: vec![1.0; 3],
        population: cfg.population,
        elites: cfg.elites,
        iterations: cfg.iterations,
        alpha: 0.1,
        seed,
    };
    let cost = TrackingCost {
        obs_sigma: cfg.obs_sigma,
        ..Default::default()
    };
    let mut mpc = MpcController::new(
        kind,
        file.model,
        file.history,
        cem,
        cfg.particles,
        2,
        cost,
        known,
        seed,
    );
    mpc.budget = budget;
    mpc.kernel = cfg.inference_kernel()?;
    let kernel = mpc.prepare();
    tracing::info!(
        %kernel,
        detected = %Kernel::detect(),
        population = cfg.population,
        particles = cfg.particles,
        "rollouts on the {kernel} inference kernel"
    );
    if kind == ControllerKind::Latent && cfg.probe.duration_s > 0.0 {
        mpc.probe = Some(Probe::new(cfg.probe, CONTROL_PERIOD_NS as f32 * 1e-9));
    }
    Ok(Box::new(mpc))
}

/// The planner's outputs.
struct Ports {
    commands: Publisher<VelocityCommand>,
    diagnostics: Publisher<PlanDiagnostics>,
    waypoints: Publisher<Waypoints>,
}

/// What one tick works on: the controller, the path and where along it the payload is.
struct Planner<'a> {
    cfg: &'a PlannerConfig,
    ctl: Box<dyn Controller>,
    follower: Option<WaypointFollower>,
    goals: Vec<Point>,
    ports: Ports,
    /// The task epoch of the last estimate (a new one starts the probe).
    epoch: Option<u32>,
}

impl Planner<'_> {
    fn set_latent(&mut self, e: &LatentEstimate) {
        if self.epoch != Some(e.task_epoch) {
            self.epoch = Some(e.task_epoch);
            self.ctl.task_changed();
        }
        let d = usize::from(e.dims).min(4);
        self.ctl.set_latent(&Gaussian {
            mean: e.mean[..d].to_vec(),
            log_sigma: e.sigma[..d].iter().map(|s| s.max(1e-6).ln()).collect(),
        });
    }

    /// Plans tick `k` from `obs` (`None`: no usable observation) and publishes the command,
    /// the waypoints and the diagnostics. `deadline_ns`: when the command stops being valid.
    fn tick(
        &mut self,
        k: u64,
        obs: Option<&PayloadObservation>,
        stamp_ns: u64,
        deadline_ns: u64,
    ) -> anyhow::Result<()> {
        let started = Instant::now();
        let tracked =
            obs.is_some_and(|o| matches!(o.track(), Some(TrackState::Stable | TrackState::Held)));
        let o: Option<Point> = obs
            .filter(|_| tracked)
            .map(|obs| normalise_obs(obs.u_px, obs.v_px, obs.area_px));
        // Which observation the command answers (the estimator pairs them by frame).
        let seen = obs.map_or((k, NO_FRAME), |o| (o.header.step, o.frame_seq));
        // The path's area is the payload's own at the start (depth is held).
        let f = match (&mut self.follower, o) {
            (Some(f), _) => f,
            (None, Some(o)) => {
                let f = self.follower.insert(WaypointFollower::new(
                    path_named(&self.cfg.path, o[2]).context("path")?,
                    self.cfg.start_tolerance,
                ));
                if self.cfg.rejoin {
                    f.rejoin(o);
                    tracing::info!(waypoint = f.index(), "rejoined the path");
                }
                f
            }
            (None, None) => {
                let c = command(
                    k,
                    seen,
                    stamp_ns,
                    deadline_ns,
                    [0.0; 3],
                    CommandSource::Failsafe,
                );
                self.ports.commands.send(c)?;
                return Ok(());
            }
        };
        f.tick(o);
        f.goals(&mut self.goals);
        let a = self.ctl.act(o, &self.goals);
        let plan_ms = started.elapsed().as_secs_f64() * 1e3;
        // Blind ticks hover: say so, so the log and the link can tell them from a plan.
        let source = if o.is_some() {
            CommandSource::Planner
        } else {
            CommandSource::Failsafe
        };
        let c = command(k, seen, stamp_ns, deadline_ns, a, source);
        self.ports.commands.send(c)?;
        let mut wp = Waypoints {
            index: f.index() as u32,
            path_points: f.path().points.len() as u32,
            count: self.goals.len() as u8,
            started: u8::from(f.started()),
            ..Default::default()
        };
        for (i, g) in self
            .goals
            .iter()
            .enumerate()
            .take(shared_types::MAX_PATH_POINTS)
        {
            wp.u_px[i] = g[0] * 640.0;
            wp.v_px[i] = g[1] * 480.0;
            wp.area_px[i] = g[2] * 640.0 * 480.0;
        }
        wp.header.step = k;
        wp.header.stamp_ns = stamp_ns;
        self.ports.waypoints.send(wp)?;
        let plan = self.ctl.last_plan();
        let mut d = PlanDiagnostics {
            predicted_cost: plan.map_or(0.0, |p| p.cost),
            plan_time_ms: plan_ms as f32,
            iterations: plan.map_or(0, |p| p.iterations),
            budget_exhausted: u8::from(plan.is_some_and(|p| p.budget_exhausted)),
            ..Default::default()
        };
        let path = self.ctl.predicted_path();
        d.path_len = path.len().min(shared_types::MAX_PATH_POINTS) as u8;
        for (i, p) in path.iter().take(shared_types::MAX_PATH_POINTS).enumerate() {
            d.path_u_px[i] = p[0] * 640.0;
            d.path_v_px[i] = p[1] * 480.0;
            d.path_area_px[i] = p[2] * 640.0 * 480.0;
        }
        d.header.step = k;
        d.header.stamp_ns = stamp_ns;
        self.ports.diagnostics.send(d)?;
        Ok(())
    }
}

/// Runs until shutdown.
pub fn run(cfg: &PlannerConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (clock, seed, bus, shutdown) = (&ctx.clock, ctx.seed, &ctx.bus, &ctx.shutdown);
    let kind = ControllerKind::from_name(&cfg.controller).context("mpc_planner.controller")?;
    // Lockstep plans run every iteration: a wall-clock budget would make runs irreproducible.
    let budget = (clock.mode == ClockMode::Realtime).then(|| Duration::from_millis(cfg.budget_ms));
    let ctl = controller(cfg, kind, seed, budget)?;
    let observations = bus.subscriber(PAYLOAD_OBSERVATION, 16)?;
    let latents = bus.subscriber(LATENT_ESTIMATE, 16)?;
    let uses_latent = kind == ControllerKind::Latent;
    if uses_latent
        && clock.mode == ClockMode::Lockstep
        && !latents.wait_for_publishers(1, Duration::from_secs(20), shutdown)
    {
        bail!(
            "the latent controller needs a latent_estimator on {} (none within 20 s)",
            LATENT_ESTIMATE.info.name
        );
    }
    // The command publisher last: sim_world starts tick 0 once it sees it.
    let ports = Ports {
        diagnostics: bus.publisher(PLAN_DIAGNOSTICS)?,
        waypoints: bus.publisher(WAYPOINTS)?,
        commands: bus.publisher(VELOCITY_COMMAND)?,
    };
    let mut health = HealthReporter::new(bus, "mpc_planner")?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Running, 0)?;
    let mut planner = Planner {
        cfg,
        ctl,
        follower: None,
        goals: vec![[0.0f32; 3]; cfg.horizon + 1],
        ports,
        epoch: None,
    };
    let inputs = Inputs {
        observations: &observations,
        latents: uses_latent.then_some(&latents),
    };
    let k = match clock.mode {
        ClockMode::Lockstep => lockstep(
            &mut planner,
            &inputs,
            clock,
            shutdown,
            &mut stats,
            &mut health,
        )?,
        ClockMode::Realtime => realtime(
            &mut planner,
            &inputs,
            clock,
            shutdown,
            &mut stats,
            &mut health,
        )?,
    };
    let _ = health.report(&mut stats, ProcessState::Stopping, k);
    runtime::linger();
    Ok(ExitCode::SUCCESS)
}

struct Inputs<'a> {
    observations: &'a Subscriber<PayloadObservation>,
    /// Only for the latent controller.
    latents: Option<&'a Subscriber<LatentEstimate>>,
}

/// Lockstep: wait for observation k (and latent k), answer it.
fn lockstep(
    planner: &mut Planner,
    inputs: &Inputs,
    clock: &ClockConfig,
    shutdown: &Shutdown,
    stats: &mut LoopStats,
    health: &mut HealthReporter,
) -> anyhow::Result<u64> {
    let timeout = Duration::from_secs_f64(clock.lockstep_timeout_s);
    let mut stale = 0;
    let mut k = 0u64;
    while !shutdown.requested() {
        let obs = match await_step(inputs.observations, k, timeout, shutdown, &mut stale)? {
            Awaited::Arrived(o) => o,
            Awaited::TimedOut => continue,
            Awaited::Shutdown => break,
        };
        k = obs.header.step;
        let started = Instant::now();
        if let Some(latents) = inputs.latents {
            match await_step(latents, k, timeout, shutdown, &mut stale)? {
                Awaited::Arrived(e) => planner.set_latent(&e),
                Awaited::TimedOut => stats.missed_deadlines += 1,
                Awaited::Shutdown => break,
            }
        }
        let stamp = obs.header.stamp_ns;
        planner.tick(k, Some(&obs), stamp, stamp + CONTROL_PERIOD_NS)?;
        stats.record(started.elapsed());
        health.maybe_report(stats, ProcessState::Running, k)?;
        k += 1;
    }
    Ok(k)
}

/// Real time: the planner's own 4 Hz loop defines the tick (DESIGN.md §2). At the start of
/// each tick of the monotonic grid it plans from the newest observation, within the budget.
fn realtime(
    planner: &mut Planner,
    inputs: &Inputs,
    clock: &ClockConfig,
    shutdown: &Shutdown,
    stats: &mut LoopStats,
    health: &mut HealthReporter,
) -> anyhow::Result<u64> {
    let mut ticks = TickClock::new(clock.period_s);
    let period_ns = ticks.period_ns();
    let budget_ns = planner.cfg.budget_ms * 1_000_000;
    if budget_ns == 0 || budget_ns >= period_ns {
        bail!(
            "mpc_planner.budget_ms = {}: must be > 0 and shorter than the control period ({} ms)",
            planner.cfg.budget_ms,
            period_ns / 1_000_000
        );
    }
    // An observation older than one period is no picture of now: plan blind (hover). A
    // 30 Hz camera's newest frame is tens of ms old; a dead one makes the drone hover
    // within two periods (age limit, then the next tick).
    let max_age_ns = period_ns;
    let mut newest: Option<PayloadObservation> = None;
    let mut unusable = 0u64;
    let mut k = 0;
    let blind_limit_ns = (planner.cfg.blind_land_after_s * 1e9) as u64;
    // Since when the payload has not been seen (from the start: never seen yet).
    let mut blind_since_ns = runtime::monotonic_ns();
    let mut given_up = false;
    while let Some(tick) = ticks.wait_next(shutdown) {
        k = tick;
        let started = Instant::now();
        let start_ns = ticks.start_ns(k);
        if let Some(o) = inputs.observations.latest()? {
            newest = Some(o);
        }
        if let Some(latents) = inputs.latents {
            if let Some(e) = latents.latest()? {
                planner.set_latent(&e);
            }
        }
        // Fresh: taken within the last period, and not stamped in the future (a
        // confused clock or sender); anything else is no picture of now, so plan blind.
        let fresh = newest.filter(|o| {
            !runtime::is_future_stamp(o.header.stamp_ns, start_ns, period_ns)
                && start_ns.saturating_sub(o.header.stamp_ns) <= max_age_ns
        });
        if newest.is_some() && fresh.is_none() {
            unusable += 1;
        }
        let seen =
            fresh.is_some_and(|o| matches!(o.track(), Some(TrackState::Stable | TrackState::Held)));
        if seen {
            blind_since_ns = start_ns;
            if given_up {
                given_up = false;
                tracing::warn!("the payload is in sight again: commanding");
            }
        } else if blind_limit_ns > 0
            && start_ns.saturating_sub(blind_since_ns) > blind_limit_ns
            && !given_up
        {
            given_up = true;
            tracing::warn!(
                "payload out of sight for {} s: no more commands, so the drone hovers and lands",
                planner.cfg.blind_land_after_s
            );
        }
        // The command holds until the next one is due at the latest (next tick start plus
        // the plan budget), plus a fifth of a period for delivery and scheduling jitter: a
        // stream that stops makes the drone hover within period + budget + T/5 (≤ 0.45 s at
        // the defaults).
        let deadline_ns = start_ns + period_ns + budget_ns + period_ns / 5;
        if !given_up {
            planner.tick(k, fresh.as_ref(), start_ns, deadline_ns)?;
        }
        let elapsed = started.elapsed();
        if elapsed.as_nanos() as u64 > period_ns {
            stats.missed_deadlines += 1;
        }
        stats.record(elapsed);
        stats.missed_deadlines += std::mem::take(&mut ticks.skipped);
        // Lost on the bus, or received but too old or from the future to plan from.
        stats.dropped_messages = inputs.observations.stats().lost + unusable;
        // Given up: alive and saying so, but commanding nothing.
        let state = if given_up {
            ProcessState::Degraded
        } else {
            stats.state()
        };
        health.maybe_report(stats, state, k)?;
    }
    Ok(k)
}

/// Command `k`, planned from the observation `(step, frame_seq)`.
fn command(
    k: u64,
    (obs_step, obs_frame_seq): (u64, u64),
    stamp_ns: u64,
    deadline_ns: u64,
    a: [f32; 3],
    source: CommandSource,
) -> VelocityCommand {
    let mut c = VelocityCommand {
        vx: a[0],
        vy: a[1],
        vz: a[2],
        obs_step,
        obs_frame_seq,
        deadline_ns,
        source: source.to_wire(),
        ..Default::default()
    };
    c.header.step = k;
    c.header.stamp_ns = stamp_ns;
    c
}
