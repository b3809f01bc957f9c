//! The planner's loop.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use mbrl::model::history::normalise_obs;
use mbrl::model::latent::Gaussian;
use mbrl::model::model_file::ModelFile;
use mbrl::planning::cem::CemConfig;
use mbrl::planning::controllers::{
    Controller, ControllerKind, MpcController, PidController, PidGains,
};
use mbrl::planning::cost::TrackingCost;
use mbrl::planning::paths::{circle, figure8, hover, sine, square, Path, Point, DEFAULT_AREA};
use mbrl::planning::waypoints::WaypointFollower;
use runtime::config::{ClockMode, MissionFile};
use runtime::lockstep::{await_step, Awaited};
use runtime::{HealthReporter, LoopStats, ProcessContext};
use serde::Deserialize;
use shared_types::topics::{
    LATENT_ESTIMATE, PAYLOAD_OBSERVATION, PLAN_DIAGNOSTICS, VELOCITY_COMMAND, WAYPOINTS,
};
use shared_types::{
    CommandSource, PlanDiagnostics, ProcessState, TrackState, VelocityCommand, Waypoints,
    CONTROL_PERIOD_NS, MAX_HORIZON,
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
        Ok(cfg)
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
        return Ok(Box::new(PidController::new(PidGains::default())));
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
    Ok(Box::new(mpc))
}

/// Runs until shutdown.
pub fn run(cfg: &PlannerConfig, ctx: &ProcessContext) -> anyhow::Result<ExitCode> {
    let (clock, seed, bus, shutdown) = (&ctx.clock, ctx.seed, &ctx.bus, &ctx.shutdown);
    if clock.mode != ClockMode::Lockstep {
        bail!("mpc_planner runs in lockstep only so far ([clock] mode = \"lockstep\"); real time is the next part of issue 6");
    }
    let kind = ControllerKind::from_name(&cfg.controller).context("mpc_planner.controller")?;
    // Lockstep plans run every iteration: a wall-clock budget would make runs irreproducible.
    let budget = (clock.mode == ClockMode::Realtime).then(|| Duration::from_millis(cfg.budget_ms));
    let mut ctl = controller(cfg, kind, seed, budget)?;
    let observations = bus.subscriber(PAYLOAD_OBSERVATION, 16)?;
    let latents = bus.subscriber(LATENT_ESTIMATE, 16)?;
    let uses_latent = kind == ControllerKind::Latent;
    if uses_latent && !latents.wait_for_publishers(1, Duration::from_secs(20), shutdown) {
        bail!(
            "the latent controller needs a latent_estimator on {} (none within 20 s)",
            LATENT_ESTIMATE.info.name
        );
    }
    // The command publisher last: sim_world starts tick 0 once it sees it.
    let mut diagnostics = bus.publisher(PLAN_DIAGNOSTICS)?;
    let mut waypoints = bus.publisher(WAYPOINTS)?;
    let mut commands = bus.publisher(VELOCITY_COMMAND)?;
    let mut health = HealthReporter::new(bus, "mpc_planner")?;
    let mut stats = LoopStats::default();
    health.report(&mut stats, ProcessState::Running, 0)?;

    let mut follower: Option<WaypointFollower> = None;
    let timeout = Duration::from_secs_f64(clock.lockstep_timeout_s);
    let horizon = cfg.horizon;
    let mut goals = vec![[0.0f32; 3]; horizon + 1];
    let mut stale = 0;
    let mut k = 0u64;
    while !shutdown.requested() {
        let obs = match await_step(&observations, k, timeout, shutdown, &mut stale)? {
            Awaited::Arrived(o) => o,
            Awaited::TimedOut => continue,
            Awaited::Shutdown => break,
        };
        k = obs.header.step;
        let started = Instant::now();
        if uses_latent {
            match await_step(&latents, k, timeout, shutdown, &mut stale)? {
                Awaited::Arrived(e) => {
                    let d = usize::from(e.dims).min(4);
                    ctl.set_latent(&Gaussian {
                        mean: e.mean[..d].to_vec(),
                        log_sigma: e.sigma[..d].iter().map(|s| s.max(1e-6).ln()).collect(),
                    });
                }
                Awaited::TimedOut => stats.missed_deadlines += 1,
                Awaited::Shutdown => break,
            }
        }
        let tracked = matches!(obs.track(), Some(TrackState::Stable | TrackState::Held));
        let o: Option<Point> = tracked.then(|| normalise_obs(obs.u_px, obs.v_px, obs.area_px));
        // The path's area is the payload's own at the start (depth is held).
        let f = match (&mut follower, o) {
            (Some(f), _) => f,
            (None, Some(o)) => follower.insert(WaypointFollower::new(
                path_named(&cfg.path, o[2]).context("path")?,
                cfg.start_tolerance,
            )),
            (None, None) => {
                send_command(&mut commands, k, &obs, [0.0; 3], CommandSource::Failsafe)?;
                k += 1;
                continue;
            }
        };
        f.tick(o);
        f.goals(&mut goals);
        let a = ctl.act(o, &goals);
        let plan_ms = started.elapsed().as_secs_f64() * 1e3;
        send_command(&mut commands, k, &obs, a, CommandSource::Planner)?;
        let mut wp = Waypoints {
            index: f.index() as u32,
            path_points: f.path().points.len() as u32,
            count: goals.len() as u8,
            started: u8::from(f.started()),
            ..Default::default()
        };
        for (i, g) in goals.iter().enumerate().take(shared_types::MAX_PATH_POINTS) {
            wp.u_px[i] = g[0] * 640.0;
            wp.v_px[i] = g[1] * 480.0;
            wp.area_px[i] = g[2] * 640.0 * 480.0;
        }
        wp.header.step = k;
        wp.header.stamp_ns = obs.header.stamp_ns;
        waypoints.send(wp)?;
        let plan = ctl.last_plan();
        let mut d = PlanDiagnostics {
            predicted_cost: plan.map_or(0.0, |p| p.cost),
            plan_time_ms: plan_ms as f32,
            iterations: plan.map_or(0, |p| p.iterations),
            budget_exhausted: u8::from(plan.is_some_and(|p| p.budget_exhausted)),
            ..Default::default()
        };
        let path = ctl.predicted_path();
        d.path_len = path.len().min(shared_types::MAX_PATH_POINTS) as u8;
        for (i, p) in path.iter().take(shared_types::MAX_PATH_POINTS).enumerate() {
            d.path_u_px[i] = p[0] * 640.0;
            d.path_v_px[i] = p[1] * 480.0;
            d.path_area_px[i] = p[2] * 640.0 * 480.0;
        }
        d.header.step = k;
        d.header.stamp_ns = obs.header.stamp_ns;
        diagnostics.send(d)?;
        stats.record(started.elapsed());
        health.maybe_report(&mut stats, ProcessState::Running, k)?;
        k += 1;
    }
    let _ = health.report(&mut stats, ProcessState::Stopping, k);
    Ok(ExitCode::SUCCESS)
}

fn send_command(
    commands: &mut runtime::Publisher<VelocityCommand>,
    k: u64,
    obs: &shared_types::PayloadObservation,
    a: [f32; 3],
    source: CommandSource,
) -> anyhow::Result<()> {
    let mut c = VelocityCommand {
        vx: a[0],
        vy: a[1],
        vz: a[2],
        obs_step: k,
        obs_frame_seq: obs.frame_seq,
        deadline_ns: obs.header.stamp_ns + CONTROL_PERIOD_NS,
        source: source.to_wire(),
        ..Default::default()
    };
    c.header.step = k;
    c.header.stamp_ns = obs.header.stamp_ns;
    commands.send(c)?;
    Ok(())
}
