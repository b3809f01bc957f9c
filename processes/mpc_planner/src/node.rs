//! [`PlannerNode`]: each tick, the observation (and for the `latent` controller the tick's
//! latent estimate) through the controller, to a command, the waypoints and diagnostics.

use std::time::{Duration, Instant};

use anyhow::bail;
use mbrl::inference::kernel::Kernel;
use mbrl::model::gaussian::Gaussian;
use mbrl::model::history::{normalise_obs, obs_pixels};
use mbrl::planning::controllers::{Controller, ControllerKind};
use mbrl::planning::paths::Point;
use mbrl::planning::waypoints::WaypointFollower;
use runtime::config::{ClockConfig, ClockMode};
use runtime::{
    BlindWatch, InputPort, Lockstep, Node, NodeStatus, OutputPort, Ports, Realtime, Tick, TickError,
};
use shared_types::topics::{
    LATENT_ESTIMATE, PAYLOAD_OBSERVATION, PLAN_DIAGNOSTICS, VELOCITY_COMMAND, WAYPOINTS,
};
use shared_types::{
    CommandSource, LatentEstimate, PayloadObservation, PlanDiagnostics, Text32, VelocityCommand,
    Waypoints, MAX_PATH_POINTS, NO_FRAME,
};

use crate::config::PlannerConfig;
use crate::controller::{controller, Built};

/// One tick's inputs.
#[derive(Debug, Clone, Default)]
pub struct PlannerInputs {
    /// The newest observation (lockstep: observation k).
    pub observation: Option<PayloadObservation>,
    /// The newest latent estimate (lockstep: estimate k); the `latent` controller only.
    pub latent: Option<LatentEstimate>,
}

/// One tick's outputs.
#[derive(Debug, Clone, Default)]
pub struct PlannerOutputs {
    /// Command k.
    pub command: Option<VelocityCommand>,
    /// The path's targets over the horizon.
    pub waypoints: Option<Waypoints>,
    /// The plan's figures and predicted payload path.
    pub diagnostics: Option<PlanDiagnostics>,
}

/// The controller, the path and where along it the payload is.
pub struct PlannerNode {
    cfg: PlannerConfig,
    ctl: Box<dyn Controller>,
    uses_latent: bool,
    /// The hash of the model file flown (`None`: PID).
    model_hash: Option<u64>,
    /// The rollouts' inference kernel (empty: PID).
    kernel: Text32,
    /// Estimates refused: inferred through another model than the one flown.
    foreign_estimates: u64,
    follower: Option<WaypointFollower>,
    goals: Vec<Point>,
    /// The task epoch of the last estimate (a new one starts the probe).
    epoch: Option<u32>,
    /// Real time: the plan budget (ns).
    budget_ns: u64,
    /// Real time: the newest observation received, and those too old to plan from.
    newest: Option<PayloadObservation>,
    unusable: u64,
    blind: BlindWatch,
}

impl PlannerNode {
    /// The node of `cfg` on `clock`, its random streams seeded from `seed` (the model, if any,
    /// loaded and packed for the inference kernel now).
    pub fn new(cfg: PlannerConfig, seed: u64, clock: &ClockConfig) -> anyhow::Result<Self> {
        let kind = cfg.controller;
        let budget_ns = cfg.budget_ms * 1_000_000;
        // Lockstep plans run every iteration: a wall-clock budget would make runs irreproducible.
        let budget =
            (clock.mode == ClockMode::Realtime).then(|| Duration::from_millis(cfg.budget_ms));
        if budget.is_some() && (budget_ns == 0 || budget_ns >= clock.period_ns()) {
            bail!(
                "mpc_planner.budget_ms = {}: must be > 0 and shorter than the control period ({} ms)",
                cfg.budget_ms,
                clock.period_ns() / 1_000_000
            );
        }
        let Built {
            ctl,
            model_hash,
            kernel,
        } = controller(&cfg, kind, seed, budget)?;
        Ok(Self {
            ctl,
            kernel: Text32::new(kernel.map_or("", Kernel::name)),
            uses_latent: kind == ControllerKind::Latent,
            model_hash,
            foreign_estimates: 0,
            follower: None,
            goals: vec![[0.0f32; 3]; cfg.horizon + 1],
            epoch: None,
            budget_ns,
            newest: None,
            unusable: 0,
            blind: BlindWatch::new(cfg.blind_land_after_s),
            cfg,
        })
    }

    /// The hash of the model file flown (`None`: PID, no model).
    pub fn model_hash(&self) -> Option<u64> {
        self.model_hash
    }

    fn set_latent(&mut self, e: &LatentEstimate) {
        // z means something only to the model it was inferred through.
        if e.model_hash != 0 && Some(e.model_hash) != self.model_hash {
            if self.foreign_estimates == 0 {
                tracing::error!(
                    "latent estimates inferred through the model {:016x}, but this planner \
                     flies {:016x}: refused (the estimator and the planner must load the same \
                     model file)",
                    e.model_hash,
                    self.model_hash.unwrap_or(0)
                );
            }
            self.foreign_estimates += 1;
            return;
        }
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

    /// Real time: plans from the newest observation if it is fresh, blind otherwise; after
    /// `blind_land_after_s` out of sight, commands nothing.
    fn realtime_tick(
        &mut self,
        tick: &Tick,
        obs: Option<PayloadObservation>,
        out: &mut PlannerOutputs,
    ) -> anyhow::Result<()> {
        let (start_ns, period_ns) = (tick.now_ns, tick.period_ns);
        if obs.is_some() {
            self.newest = obs;
        }
        // An observation older than one period is no picture of now: plan blind (hover). A
        // 30 Hz camera's newest frame is tens of ms old; a dead one makes the drone hover
        // within two periods (age limit, then the next tick). (One from the future never
        // gets here: the driver refuses it.)
        let fresh = self.newest.filter(|o| o.is_fresh_at(start_ns, period_ns));
        if self.newest.is_some() && fresh.is_none() {
            self.unusable += 1;
        }
        if !self
            .blind
            .update(start_ns, fresh.is_some_and(|o| o.is_tracked()))
        {
            return Ok(());
        }
        // The command holds until the next one is due at the latest (next tick start plus
        // the plan budget), plus a fifth of a period for delivery and scheduling jitter: a
        // stream that stops makes the drone hover within period + budget + T/5 (≤ 0.45 s at
        // the defaults).
        let deadline_ns = start_ns + period_ns + self.budget_ns + period_ns / 5;
        self.plan(tick.k, fresh.as_ref(), start_ns, deadline_ns, out)
    }

    /// Plans tick `k` from `obs` (`None`: no usable observation) into `out`. `deadline_ns`:
    /// when the command stops being valid.
    fn plan(
        &mut self,
        k: u64,
        obs: Option<&PayloadObservation>,
        stamp_ns: u64,
        deadline_ns: u64,
        out: &mut PlannerOutputs,
    ) -> anyhow::Result<()> {
        let started = Instant::now();
        let o: Option<Point> = obs
            .filter(|o| o.is_tracked())
            .map(|obs| normalise_obs(obs.u_px, obs.v_px, obs.area_px));
        // Which observation the command answers (the estimator pairs them by frame).
        let seen = obs.map_or((k, NO_FRAME), |o| (o.header.step, o.frame_seq));
        // The path's area is the payload's own at the start (depth is held).
        let f = match (&mut self.follower, o) {
            (Some(f), _) => f,
            (None, Some(o)) => {
                let f = self.follower.insert(WaypointFollower::new(
                    self.cfg.path.path(o[2]),
                    self.cfg.start_tolerance,
                ));
                if self.cfg.rejoin {
                    f.rejoin(o);
                    tracing::info!(waypoint = f.index(), "rejoined the path");
                }
                f
            }
            (None, None) => {
                let hover = command(
                    k,
                    seen,
                    stamp_ns,
                    deadline_ns,
                    [0.0; 3],
                    CommandSource::Failsafe,
                );
                out.command = Some(hover);
                return Ok(());
            }
        };
        f.tick(o);
        f.goals(&mut self.goals);
        let waypoints = waypoints(f, &self.goals, k, stamp_ns);
        let a = self.ctl.act(o, &self.goals);
        let plan_ms = started.elapsed().as_secs_f64() * 1e3;
        // Blind ticks hover: say so, so the log and the link can tell them from a plan.
        let source = if o.is_some() {
            CommandSource::Planner
        } else {
            CommandSource::Failsafe
        };
        out.command = Some(command(k, seen, stamp_ns, deadline_ns, a, source));
        out.waypoints = Some(waypoints);
        let mut d = diagnostics(self.ctl.as_ref(), plan_ms, k, stamp_ns);
        d.kernel = self.kernel;
        out.diagnostics = Some(d);
        Ok(())
    }
}

impl Node for PlannerNode {
    type Inputs = PlannerInputs;
    type Outputs = PlannerOutputs;
    const NAME: &'static str = "mpc_planner";

    fn ports(&self) -> Ports<PlannerInputs, PlannerOutputs> {
        let mut inputs = vec![
            InputPort::latest(PAYLOAD_OBSERVATION, |i: &mut PlannerInputs| {
                &mut i.observation
            })
            .lockstep(Lockstep::Trigger),
        ];
        if self.uses_latent {
            // Lockstep: command k is planned with estimate k, from a running estimator.
            inputs.push(
                InputPort::latest(LATENT_ESTIMATE, |i: &mut PlannerInputs| &mut i.latent)
                    .lockstep(Lockstep::Await)
                    .required(),
            );
        }
        Ports {
            inputs,
            // The command first: sim_world starts tick 0 once it sees its publisher.
            outputs: vec![
                OutputPort::new(VELOCITY_COMMAND, |o: &mut PlannerOutputs| &mut o.command),
                OutputPort::new(WAYPOINTS, |o: &mut PlannerOutputs| &mut o.waypoints),
                OutputPort::new(PLAN_DIAGNOSTICS, |o: &mut PlannerOutputs| {
                    &mut o.diagnostics
                }),
            ],
            // The planner's own 4 Hz loop defines the tick (DESIGN.md §2).
            realtime: Realtime::Period,
        }
    }

    fn tick(
        &mut self,
        tick: &Tick,
        inputs: &PlannerInputs,
        out: &mut PlannerOutputs,
    ) -> Result<(), TickError> {
        if let Some(e) = &inputs.latent {
            self.set_latent(e);
        }
        match tick.clock {
            ClockMode::Lockstep => {
                let Some(obs) = inputs.observation else {
                    return Ok(());
                };
                let stamp = obs.header.stamp_ns;
                self.plan(tick.k, Some(&obs), stamp, stamp + tick.period_ns, out)?;
            }
            ClockMode::Realtime => self.realtime_tick(tick, inputs.observation, out)?,
        }
        Ok(())
    }

    fn status(&self) -> NodeStatus {
        NodeStatus {
            unusable: self.unusable + self.foreign_estimates,
            degraded: self.blind.given_up() || self.foreign_estimates > 0,
        }
    }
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

fn waypoints(f: &WaypointFollower, goals: &[Point], k: u64, stamp_ns: u64) -> Waypoints {
    let mut wp = Waypoints {
        index: f.index() as u32,
        path_points: f.path().points.len() as u32,
        count: goals.len() as u8,
        started: u8::from(f.started()),
        ..Default::default()
    };
    for (i, g) in goals.iter().enumerate().take(MAX_PATH_POINTS) {
        [wp.u_px[i], wp.v_px[i], wp.area_px[i]] = obs_pixels(g);
    }
    wp.header.step = k;
    wp.header.stamp_ns = stamp_ns;
    wp
}

fn diagnostics(ctl: &dyn Controller, plan_ms: f64, k: u64, stamp_ns: u64) -> PlanDiagnostics {
    let plan = ctl.last_plan();
    let mut d = PlanDiagnostics {
        predicted_cost: plan.map_or(0.0, |p| p.cost),
        plan_time_ms: plan_ms as f32,
        iterations: plan.map_or(0, |p| p.iterations),
        budget_exhausted: u8::from(plan.is_some_and(|p| p.budget_exhausted)),
        ..Default::default()
    };
    let path = ctl.predicted_path();
    d.path_len = path.len().min(MAX_PATH_POINTS) as u8;
    for (i, p) in path.iter().take(MAX_PATH_POINTS).enumerate() {
        [d.path_u_px[i], d.path_v_px[i], d.path_area_px[i]] = obs_pixels(p);
    }
    d.header.step = k;
    d.header.stamp_ns = stamp_ns;
    d
}
