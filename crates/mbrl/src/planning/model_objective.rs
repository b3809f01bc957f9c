//! [`ModelObjective`]: the adapter that turns "ensemble + history + latent + cost + goals"
//! into an [`Objective`] for the optimiser (mbrl-lib's `create_trajectory_optim_agent_for_model`).
//!
//! Rollouts are TS∞ (Chua et al.): every candidate sequence is rolled out by `particles`
//! particles; each particle keeps one ensemble member for the whole horizon (particle i of
//! the batch uses member i mod B) and samples every step from that member's Gaussian. Each
//! particle carries its own history, rolled forward with its predicted observations and the
//! candidate's actions, and its own z drawn from the current posterior. The particles are
//! split into contiguous ranges of batch slots, one per thread of a persistent worker pool,
//! and each range is rolled over the whole horizon at once ([`crate::planning::rollout`]:
//! one wake-up of the pool per evaluation); the cost of a candidate is the mean over its
//! particles. Buffers live in [`RolloutScratch`], allocated once for a population and
//! particle count (the noise and trail buffers on the first evaluation, for its horizon).

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::inference::kernel::Kernel;
use crate::inference::packed_ensemble::{BlockScratch, PackedEnsemble, MIN_ROWS_PER_PART};
use crate::inference::worker_pool::{WorkerPool, MAX_THREADS};
use crate::model::gaussian::Gaussian;
use crate::model::gaussian_nll::SigmaBounds;
use crate::model::history::{HistoryWindow, ACTION_DIM, OBS_DIM};
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::planning::cost::TrackingCost;
use crate::planning::objective::Objective;
use crate::planning::paths::Point;
use crate::planning::rollout::{Shared, SlotBuffers};
use crate::planning::shared_inputs::SharedInputs;

/// Preallocated rollout buffers. Per-particle buffers are in slot order (see
/// [`crate::planning::rollout`]): slot `member · r + row` holds particle `row · B + member`.
#[derive(Debug)]
pub struct RolloutScratch {
    population: usize,
    particles: usize,
    rows_per_member: usize,
    // Per slot: the particles' state and their network rows.
    slots: SlotBuffers,
    // Per particle: the sampling noise of every step, the accumulated cost (particle order).
    noise: Vec<f32>,
    particle_cost: Vec<f32>,
    // The plan-time features (current observation and histories).
    start: Vec<f32>,
    // The network packed for the kernel (it is frozen while planning), the threads of the
    // rollouts and one block scratch per thread.
    packed: PackedEnsemble,
    pool: WorkerPool,
    blocks: Vec<BlockScratch>,
    // The first layer split into its shared and varying inputs, for the last horizon.
    inputs: Option<SharedInputs>,
    // The σ bounds' log-free form (the model is frozen while planning).
    sigma: SigmaBounds,
    /// Forward passes run (horizon steps evaluated; for diagnostics and tests).
    pub forward_passes: u64,
    // Mean over particles of candidate 0's predicted observations, step by step.
    path: Vec<[f32; OBS_DIM]>,
}

impl RolloutScratch {
    /// The kernel of the forward passes.
    pub fn kernel(&self) -> Kernel {
        self.packed.kernel()
    }

    /// The mean predicted path (current observation first) of the first candidate of the
    /// last evaluation; see [`ModelObjective::predict_path`].
    pub fn predicted_path(&self) -> &[[f32; OBS_DIM]] {
        &self.path
    }

    /// Each particle's accumulated tracking cost from the last evaluation (particle i of
    /// candidate c is index c · particles + i).
    pub fn particle_costs(&self) -> &[f32] {
        &self.particle_cost
    }
}

impl RolloutScratch {
    /// Buffers for `population` candidates × `particles` particles through `model`, whose
    /// network is packed for `kernel` (one this CPU runs: [`Kernel::select`]) and run on
    /// `threads` threads (started here, kept until the scratch drops).
    ///
    /// # Panics
    /// If the worker threads cannot be started.
    pub fn new(
        model: &ProbabilisticEnsemble,
        history: &HistoryWindow,
        population: usize,
        particles: usize,
        threads: usize,
        kernel: Kernel,
    ) -> Self {
        let packed = PackedEnsemble::new(&model.net, kernel);
        let threads = threads.clamp(1, MAX_THREADS);
        let pool = WorkerPool::new(threads)
            .unwrap_or_else(|e| panic!("cannot start the planner's {threads} threads: {e}"));
        let n = population * particles.max(1);
        let b = model.members();
        let r = n.div_ceil(b);
        let slots = b * r;
        let l = history.layout();
        Self {
            population,
            particles: particles.max(1),
            rows_per_member: r,
            slots: SlotBuffers::new(model, l, slots),
            noise: Vec::new(),
            particle_cost: vec![0.0; n],
            start: vec![0.0; l.feature_dim()],
            blocks: (0..pool.threads())
                .map(|_| packed.block_scratch())
                .collect(),
            packed,
            pool,
            inputs: None,
            sigma: SigmaBounds::new(&model.bounds),
            forward_passes: 0,
            path: Vec::with_capacity(16),
        }
    }
}

/// One plan's objective.
pub struct ModelObjective<'a> {
    /// The dynamics model.
    pub model: &'a ProbabilisticEnsemble,
    /// The history at plan time (the current observation and the past).
    pub history: &'a HistoryWindow,
    /// The posterior z is drawn from (ignored for a model without latent).
    pub latent: Option<&'a Gaussian>,
    /// Goals: the current waypoint and the next `horizon` (`horizon + 1` points).
    pub goals: &'a [Point],
    /// The cost.
    pub cost: &'a TrackingCost,
    /// The action being executed now (for the smoothness term).
    pub previous_action: [f32; ACTION_DIM],
    /// Rollout buffers.
    pub scratch: &'a mut RolloutScratch,
    /// Sampling stream of particle noise and z.
    pub rng: &'a mut ChaCha8Rng,
}

impl ModelObjective<'_> {
    /// Rolls `sequence` (`horizon × action_dim`) out with the particles of one candidate and
    /// returns the mean predicted path, current observation first (`horizon + 1` points): what
    /// the planner expects the payload to do. Consumes the sampling stream like a plan does.
    pub fn predict_path(&mut self, sequence: &[f32]) -> &[[f32; OBS_DIM]] {
        let mut cost = [0.0f32];
        self.evaluate(sequence, &mut cost);
        &self.scratch.path
    }
}

impl ModelObjective<'_> {
    /// Every particle starts from the plan-time history, with its own z; the noise of
    /// every step is drawn now, in particle order (z first, then step by step).
    fn start(&mut self, n: usize, horizon: usize) {
        let s = &mut *self.scratch;
        let m = self.model;
        let (b, r, dz) = (m.members(), n.div_ceil(m.members()), m.latent_dims);
        let layout = self.history.layout();
        let (ho, ha) = (
            layout.obs_history * OBS_DIM,
            layout.action_history * ACTION_DIM,
        );
        self.history.features([0.0; ACTION_DIM], &mut s.start);
        let (obs, rest) = s.start.split_at(OBS_DIM);
        let (oh, rest) = rest.split_at(ho);
        let ah = &rest[..ha];
        let v = &mut s.slots;
        for i in 0..n {
            let slot = (i % b) * r + i / b;
            v.current[slot * OBS_DIM..(slot + 1) * OBS_DIM].copy_from_slice(obs);
            v.obs_hist[slot * ho..(slot + 1) * ho].copy_from_slice(oh);
            v.act_hist[slot * ha..(slot + 1) * ha].copy_from_slice(ah);
            for j in 0..dz {
                let q = self.latent;
                let e: f32 = StandardNormal.sample(&mut *self.rng);
                v.z[slot * dz + j] = q.map_or(0.0, |q| q.mean[j] + e * q.sigma(j));
            }
            v.cost[slot] = 0.0;
        }
        // Sized on the first evaluation (the horizon is the optimiser's); reused after.
        s.noise.resize(horizon * n * OBS_DIM, 0.0);
        v.trail.resize(b * r * horizon * OBS_DIM, 0.0);
        let sampled = OBS_DIM.min(m.output_dim());
        for e in s.noise.chunks_exact_mut(OBS_DIM) {
            for v in &mut e[..sampled] {
                *v = StandardNormal.sample(&mut *self.rng);
            }
        }
    }
}

impl ModelObjective<'_> {
    /// Rolls the particles out on the pool, one contiguous range of slots per part.
    fn roll(&mut self, sequences: &[f32], n: usize, horizon: usize) {
        let m = self.model;
        let (b, k) = (m.members(), self.scratch.particles);
        let r = n.div_ceil(b);
        let layout = self.history.layout();
        let s = &mut *self.scratch;
        let kernel = s.packed.kernel();
        let inputs = match &mut s.inputs {
            Some(i) if i.horizon() == horizon => i,
            slot => slot.insert(SharedInputs::new(m, layout, horizon, kernel)),
        };
        inputs.fold(m, &s.start);
        let shared = Shared {
            model: m,
            packed: &s.packed,
            inputs,
            sigma: &s.sigma,
            sequences,
            noise: &s.noise,
            goals: self.goals,
            cost: self.cost,
            horizon,
            particles: n,
            per_candidate: k,
            members: b,
            rows: r,
            obs_history: layout.obs_history,
            action_history: layout.action_history,
        };
        // Contiguous slot ranges, at least MIN_ROWS_PER_PART slots each.
        let slots = b * r;
        let parts = s
            .pool
            .threads()
            .min(slots.div_ceil(MIN_ROWS_PER_PART))
            .max(1);
        let mut bounds = [0usize; MAX_THREADS + 1];
        for (p, v) in bounds.iter_mut().enumerate().take(parts + 1) {
            *v = p * slots / parts;
        }
        let bounds = &bounds[..=parts];
        let work = s.slots.parts(m, layout, horizon, bounds, &mut s.blocks);
        s.pool.run(parts, &|p| {
            // Each part's lock is taken once, by the one thread that runs it.
            let mut guard = work[p].lock().unwrap_or_else(|e| e.into_inner());
            if let Some(part) = guard.as_mut() {
                shared.roll(part);
            }
        });
        s.forward_passes += horizon as u64;
    }

    /// The candidates' costs (mean over their particles, plus the action terms) and the
    /// first candidate's mean path from the parts' results.
    fn finish(&mut self, sequences: &[f32], costs: &mut [f32], horizon: usize) {
        let s = &mut *self.scratch;
        let k = s.particles;
        let n = costs.len() * k;
        let b = self.model.members();
        let r = n.div_ceil(b);
        let slot = |i: usize| (i % b) * r + i / b;
        for (i, c) in s.particle_cost[..n].iter_mut().enumerate() {
            *c = s.slots.cost[slot(i)];
        }
        s.path.clear();
        s.path.push([s.start[0], s.start[1], s.start[2]]);
        for t in 0..horizon {
            let mut mean = [0.0f32; OBS_DIM];
            for i in 0..k {
                let tr = (slot(i) * horizon + t) * OBS_DIM;
                for (m, c) in mean.iter_mut().zip(&s.slots.trail[tr..tr + OBS_DIM]) {
                    *m += c / k as f32;
                }
            }
            s.path.push(mean);
        }
        for (cand, c) in costs.iter_mut().enumerate() {
            let particles = &s.particle_cost[cand * k..(cand + 1) * k];
            let mean = particles.iter().sum::<f32>() / k as f32;
            let seq = &sequences[cand * horizon * ACTION_DIM..(cand + 1) * horizon * ACTION_DIM];
            *c = mean + self.cost.actions(seq, &self.previous_action);
        }
    }
}

impl Objective for ModelObjective<'_> {
    fn evaluate(&mut self, sequences: &[f32], costs: &mut [f32]) {
        let m = self.model;
        let (pop, k) = (costs.len(), self.scratch.particles);
        assert!(
            pop <= self.scratch.population,
            "population larger than the scratch"
        );
        let n = pop * k;
        let horizon = sequences.len() / (pop * ACTION_DIM).max(1);
        // Rows per member for this batch (a smaller population uses a tighter layout).
        let b = m.members();
        let r = n.div_ceil(b);
        debug_assert!(r <= self.scratch.rows_per_member);
        self.start(n, horizon);
        self.roll(sequences, n, horizon);
        self.finish(sequences, costs, horizon);
    }
}
