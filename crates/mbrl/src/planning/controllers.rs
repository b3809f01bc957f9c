//! The controllers compared in the method's experiments, behind one [`Controller`] trait
//! (observation in, command out), selected by [`ControllerKind`]:
//! `latent` (PETS + latent inferred online, set each tick with [`Controller::set_latent`]),
//! `known_latent` (PETS + the true latent), `history` (PETS with history, no latent),
//! `no_history` (PETS without history) and `pid` (PID on the pixel error).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::inference::kernel::Kernel;
use crate::model::gaussian::Gaussian;
use crate::model::history::{HistoryWindow, ACTION_DIM};
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::planning::cem::{CemConfig, CemOptimizer};
use crate::planning::cost::TrackingCost;
use crate::planning::model_objective::{ModelObjective, RolloutScratch};
use crate::planning::objective::PlanOutcome;
use crate::planning::paths::Point;
use crate::planning::probe::Probe;

/// Which controller (in a mission file: `latent`, `known_latent`, `history`, `no_history`,
/// `pid`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// PETS with the latent inferred online (the method).
    Latent,
    /// PETS with the true latent.
    KnownLatent,
    /// PETS with history, without latent.
    History,
    /// PETS without history.
    NoHistory,
    /// PID on the pixel error.
    Pid,
}

impl ControllerKind {
    /// Every kind, in the report's table order.
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::Latent,
        ControllerKind::KnownLatent,
        ControllerKind::History,
        ControllerKind::NoHistory,
        ControllerKind::Pid,
    ];

    /// The kind with this config name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The config name (`latent`, `known_latent`, `history`, `no_history`, `pid`).
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Latent => "latent",
            ControllerKind::KnownLatent => "known_latent",
            ControllerKind::History => "history",
            ControllerKind::NoHistory => "no_history",
            ControllerKind::Pid => "pid",
        }
    }
}

/// Observation history in, command out.
pub trait Controller {
    /// The command (vx, vy, vz, normalised) for this tick, from the latest observation
    /// (`None`: the payload is not tracked) and the goals (current waypoint first).
    fn act(&mut self, observation: Option<Point>, goals: &[Point]) -> [f32; ACTION_DIM];
    /// The latent posterior to plan with (ignored by controllers without latent).
    fn set_latent(&mut self, _posterior: &Gaussian) {}
    /// The task changed (a pickup, a dropoff, the flight's start): start the probe, if any.
    fn task_changed(&mut self) {}
    /// Forgets the episode (history, warm start, integrators).
    fn reset(&mut self);
    /// The last plan's figures, for model-based controllers.
    fn last_plan(&self) -> Option<PlanOutcome> {
        None
    }
    /// The payload path the last plan predicts (current observation first; empty for
    /// controllers without a model).
    fn predicted_path(&self) -> &[Point] {
        &[]
    }
}

/// PID gains on the pixel error, per axis (u → vx, v → −vz, area → −vy); a mission's
/// `[mpc_planner.pid]` (each key defaults to the value below).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// Proportional gains (command per normalised error).
    pub kp: [f32; 3],
    /// Integral gains (per normalised error · tick).
    pub ki: [f32; 3],
    /// Derivative gains (per normalised error change per tick).
    pub kd: [f32; 3],
    /// Command limit.
    pub limit: f32,
}

impl Default for PidGains {
    /// Tuned by hand on the simulator (0.25 s ticks, 0.6 m/s full command, camera 2.5 m
    /// away, 30 cm string): a 110 px step (0.15 in u, 0.08 in v) comes within 8 px in 3 s,
    /// then wanders within 25 px while the payload swings, 11–16 px after 12 s (test
    /// `pid_tracks_a_step_in_the_image`). A larger integral gain (0.3, 0.5) overshoots to
    /// 55–75 px.
    fn default() -> Self {
        Self {
            kp: [2.0, 2.0, 400.0],
            ki: [0.1, 0.1, 0.0],
            kd: [0.8, 0.8, 0.0],
            limit: 1.0,
        }
    }
}

/// PID on the image-space error.
#[derive(Debug, Clone)]
pub struct PidController {
    gains: PidGains,
    integral: [f32; 3],
    previous: Option<[f32; 3]>,
}

impl PidController {
    /// A controller with these gains.
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: [0.0; 3],
            previous: None,
        }
    }
}

impl Controller for PidController {
    fn act(&mut self, observation: Option<Point>, goals: &[Point]) -> [f32; ACTION_DIM] {
        let (Some(o), Some(g)) = (observation, goals.first()) else {
            // Lost track: hover, and do not let the integrator wind up.
            self.previous = None;
            return [0.0; 3];
        };
        // Error signs: u right is +vx; v down is −vz; a bigger blob (too close) is +vy.
        let e = [g[0] - o[0], o[1] - g[1], o[2] - g[2]];
        let d = self
            .previous
            .map_or([0.0; 3], |p| [e[0] - p[0], e[1] - p[1], e[2] - p[2]]);
        self.previous = Some(e);
        let gains = &self.gains;
        let mut cmd = [0.0f32; 3];
        for j in 0..3 {
            self.integral[j] = (self.integral[j] + e[j]).clamp(-5.0, 5.0);
            cmd[j] = (gains.kp[j] * e[j] + gains.ki[j] * self.integral[j] + gains.kd[j] * d[j])
                .clamp(-gains.limit, gains.limit);
        }
        // Command order is (vx, vy, vz): u → vx, area → vy, v → vz.
        [cmd[0], cmd[2], cmd[1]]
    }

    fn reset(&mut self) {
        self.integral = [0.0; 3];
        self.previous = None;
    }
}

/// MPC with CEM over a probabilistic ensemble (the four model-based controllers).
pub struct MpcController {
    kind: ControllerKind,
    model: ProbabilisticEnsemble,
    history: Option<HistoryWindow>,
    layout: crate::model::history::HistoryLayout,
    cem: CemOptimizer,
    scratch: Option<RolloutScratch>,
    particles: usize,
    threads: usize,
    cost: TrackingCost,
    latent: Option<Gaussian>,
    rng: ChaCha8Rng,
    last_action: [f32; ACTION_DIM],
    last_plan: Option<PlanOutcome>,
    path: Vec<Point>,
    /// Time budget per plan (the anytime deadline); `None`: all iterations.
    pub budget: Option<std::time::Duration>,
    /// The dither after a task change, added to the command it records and returns.
    pub probe: Option<Probe>,
    /// The inference kernel of the rollouts (set before [`MpcController::prepare`] or the
    /// first plan, which pack the network for it); [`Kernel::detect`] unless set.
    pub kernel: Kernel,
}

impl MpcController {
    /// A model-based controller. `known_latent` is used by `KnownLatent` (and as the start
    /// of `Latent` until [`Controller::set_latent`]); the model must match the kind (latent
    /// inputs for `Latent`/`KnownLatent`, none for `History`/`NoHistory`).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: ControllerKind,
        model: ProbabilisticEnsemble,
        layout: crate::model::history::HistoryLayout,
        cem: CemConfig,
        particles: usize,
        threads: usize,
        cost: TrackingCost,
        known_latent: Option<Gaussian>,
        seed: u64,
    ) -> Self {
        let latent = match kind {
            ControllerKind::Latent => Some(Gaussian::prior(model.latent_dims)),
            ControllerKind::KnownLatent => known_latent,
            _ => None,
        };
        Self {
            kind,
            model,
            history: None,
            layout,
            cem: CemOptimizer::new(cem),
            scratch: None,
            particles,
            threads,
            cost,
            latent,
            rng: ChaCha8Rng::seed_from_u64(seed),
            last_action: [0.0; ACTION_DIM],
            last_plan: None,
            path: Vec::with_capacity(16),
            budget: None,
            probe: None,
            kernel: Kernel::detect(),
        }
    }

    /// Which controller this is.
    pub fn kind(&self) -> ControllerKind {
        self.kind
    }

    /// Packs the network for [`MpcController::kernel`] and starts the rollout threads now
    /// rather than in the first plan (which would then miss its period); returns the kernel.
    pub fn prepare(&mut self) -> Kernel {
        let pop = self.cem.config().population;
        let history = HistoryWindow::new(self.layout, [0.0; 3]);
        let (model, particles, threads, kernel) =
            (&self.model, self.particles, self.threads, self.kernel);
        self.scratch
            .get_or_insert_with(|| {
                RolloutScratch::new(model, &history, pop, particles, threads, kernel)
            })
            .kernel()
    }
}

impl Controller for MpcController {
    fn act(&mut self, observation: Option<Point>, goals: &[Point]) -> [f32; ACTION_DIM] {
        // The history records what was commanded and seen; an untracked tick holds the
        // last observation, as in training.
        let history = match (&mut self.history, observation) {
            (Some(h), o) => {
                let held = o.unwrap_or(h.current());
                h.push(self.last_action, held);
                h
            }
            (None, Some(o)) => self.history.insert(HistoryWindow::new(self.layout, o)),
            (None, None) => return [0.0; ACTION_DIM],
        };
        if observation.is_none() {
            // Blind: hover rather than plan from a stale picture.
            self.last_action = [0.0; ACTION_DIM];
            return self.last_action;
        }
        let pop = self.cem.config().population;
        let scratch = self.scratch.get_or_insert_with(|| {
            RolloutScratch::new(
                &self.model,
                history,
                pop,
                self.particles,
                self.threads,
                self.kernel,
            )
        });
        let deadline = self.budget.map(|b| std::time::Instant::now() + b);
        let mut objective = ModelObjective {
            model: &self.model,
            history,
            latent: self.latent.as_ref(),
            goals,
            cost: &self.cost,
            previous_action: self.last_action,
            scratch,
            rng: &mut self.rng,
        };
        let outcome = self.cem.optimize(&mut objective, deadline);
        let s = self.cem.solution();
        self.path.clear();
        self.path.extend_from_slice(objective.predict_path(s));
        self.last_action = [s[0], s[1], s[2]];
        if let Some(p) = &mut self.probe {
            // Recorded dithered: the history holds what was commanded.
            p.apply(&mut self.last_action);
        }
        self.cem.shift();
        self.last_plan = Some(outcome);
        self.last_action
    }

    fn set_latent(&mut self, posterior: &Gaussian) {
        if self.kind == ControllerKind::Latent {
            self.latent = Some(posterior.clone());
        }
    }

    fn task_changed(&mut self) {
        if let Some(p) = &mut self.probe {
            p.restart();
        }
    }

    fn reset(&mut self) {
        self.history = None;
        self.cem.reset();
        self.last_action = [0.0; ACTION_DIM];
        self.last_plan = None;
    }

    fn last_plan(&self) -> Option<PlanOutcome> {
        self.last_plan
    }

    fn predicted_path(&self) -> &[Point] {
        &self.path
    }
}
