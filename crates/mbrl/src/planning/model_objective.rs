//! [`ModelObjective`]: the adapter that turns "ensemble + history + latent + cost + goals"
//! into an [`Objective`] for the optimiser (mbrl-lib's `create_trajectory_optim_agent_for_model`).
//!
//! Rollouts are TS∞ (Chua et al.): every candidate sequence is rolled out by `particles`
//! particles; each particle keeps one ensemble member for the whole horizon (particle i of
//! the batch uses member i mod B) and samples every step from that member's Gaussian. Each
//! particle carries its own history, rolled forward with its predicted observations and the
//! candidate's actions, and its own z drawn from the current posterior. All particles of a
//! horizon step go through the network as one batch per member (`forward_parallel`, both
//! cores); the cost of a candidate is the mean over its particles. Buffers live in
//! [`RolloutScratch`], allocated once for a population and particle count.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::model::ensemble_mlp::ParallelScratch;
use crate::model::history::{HistoryWindow, ACTION_DIM, OBS_DIM};
use crate::model::latent::Gaussian;
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::planning::cost::TrackingCost;
use crate::planning::objective::Objective;
use crate::planning::paths::Point;

/// Preallocated rollout buffers.
#[derive(Debug, Clone)]
pub struct RolloutScratch {
    population: usize,
    particles: usize,
    rows_per_member: usize,
    // Per particle: current observation, histories (newest first), z, accumulated cost.
    current: Vec<f32>,
    obs_hist: Vec<f32>,
    act_hist: Vec<f32>,
    z: Vec<f32>,
    cost: Vec<f32>,
    // The plan-time features (current observation and histories).
    start: Vec<f32>,
    // Network batch, member-major.
    input: Vec<f32>,
    output: Vec<f32>,
    parallel: ParallelScratch,
    /// Forward passes run (for diagnostics and tests).
    pub forward_passes: u64,
    // Mean over particles of candidate 0's predicted observations, step by step.
    path: Vec<[f32; OBS_DIM]>,
}

impl RolloutScratch {
    /// The mean predicted path (current observation first) of the first candidate of the
    /// last evaluation; see [`ModelObjective::predict_path`].
    pub fn predicted_path(&self) -> &[[f32; OBS_DIM]] {
        &self.path
    }

    /// Each particle's accumulated tracking cost from the last evaluation (particle i of
    /// candidate c is index c · particles + i).
    pub fn particle_costs(&self) -> &[f32] {
        &self.cost
    }
}

impl RolloutScratch {
    /// Buffers for `population` candidates × `particles` particles through `model`.
    pub fn new(
        model: &ProbabilisticEnsemble,
        history: &HistoryWindow,
        population: usize,
        particles: usize,
        threads: usize,
    ) -> Self {
        let n = population * particles.max(1);
        let b = model.members();
        let r = n.div_ceil(b);
        let l = history.layout();
        Self {
            population,
            particles: particles.max(1),
            rows_per_member: r,
            current: vec![0.0; n * OBS_DIM],
            obs_hist: vec![0.0; n * l.obs_history * OBS_DIM],
            act_hist: vec![0.0; n * l.action_history * ACTION_DIM],
            z: vec![0.0; n * model.latent_dims],
            cost: vec![0.0; n],
            start: vec![0.0; l.feature_dim()],
            input: vec![0.0; b * r * model.input_dim()],
            output: vec![0.0; b * r * 2 * model.output_dim()],
            parallel: ParallelScratch::new(model.net.shape(), threads),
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

impl Objective for ModelObjective<'_> {
    fn evaluate(&mut self, sequences: &[f32], costs: &mut [f32]) {
        let s = &mut *self.scratch;
        let m = self.model;
        let (pop, k) = (costs.len(), s.particles);
        assert!(pop <= s.population, "population larger than the scratch");
        let n = pop * k;
        let horizon = sequences.len() / (pop * ACTION_DIM).max(1);
        // Rows per member for this batch (a smaller population uses a tighter layout).
        let b = m.members();
        let r = n.div_ceil(b);
        debug_assert!(r <= s.rows_per_member);
        let (din, d, dz) = (m.input_dim(), m.output_dim(), m.latent_dims);
        let layout = self.history.layout();
        let (ho, ha) = (layout.obs_history, layout.action_history);

        // Every particle starts from the plan-time history, with its own z.
        self.history.features([0.0; ACTION_DIM], &mut s.start);
        let start_buf = &s.start;
        for i in 0..n {
            s.current[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&start_buf[..OBS_DIM]);
            s.obs_hist[i * ho * OBS_DIM..(i + 1) * ho * OBS_DIM]
                .copy_from_slice(&start_buf[OBS_DIM..OBS_DIM * (1 + ho)]);
            s.act_hist[i * ha * ACTION_DIM..(i + 1) * ha * ACTION_DIM].copy_from_slice(
                &start_buf[OBS_DIM * (1 + ho)..OBS_DIM * (1 + ho) + ACTION_DIM * ha],
            );
            for j in 0..dz {
                let q = self.latent;
                let e: f32 = StandardNormal.sample(&mut *self.rng);
                s.z[i * dz + j] = q.map_or(0.0, |q| q.mean[j] + e * q.sigma(j));
            }
            s.cost[i] = 0.0;
        }

        s.path.clear();
        s.path.push([start_buf[0], start_buf[1], start_buf[2]]);
        for t in 0..horizon {
            // Build the batch: particle i → member i % b, row i / b.
            for i in 0..n {
                let (member, row) = (i % b, i / b);
                let x = &mut s.input[(member * r + row) * din..(member * r + row + 1) * din];
                let cand = i / k;
                let a = &sequences
                    [(cand * horizon + t) * ACTION_DIM..(cand * horizon + t + 1) * ACTION_DIM];
                x[..OBS_DIM].copy_from_slice(&s.current[i * OBS_DIM..(i + 1) * OBS_DIM]);
                let mut o = OBS_DIM;
                x[o..o + ho * OBS_DIM]
                    .copy_from_slice(&s.obs_hist[i * ho * OBS_DIM..(i + 1) * ho * OBS_DIM]);
                o += ho * OBS_DIM;
                x[o..o + ha * ACTION_DIM]
                    .copy_from_slice(&s.act_hist[i * ha * ACTION_DIM..(i + 1) * ha * ACTION_DIM]);
                o += ha * ACTION_DIM;
                x[o..o + ACTION_DIM].copy_from_slice(a);
                o += ACTION_DIM;
                x[o..o + dz].copy_from_slice(&s.z[i * dz..(i + 1) * dz]);
                for (v, (mean, std)) in x
                    .iter_mut()
                    .zip(m.input_norm.mean.iter().zip(&m.input_norm.std))
                {
                    *v = (*v - mean) / std;
                }
            }
            m.net.forward_parallel(
                &s.input[..b * r * din],
                r,
                &mut s.output[..b * r * 2 * d],
                &mut s.parallel,
            );
            s.forward_passes += 1;
            // Sample each particle's next observation from its member's Gaussian.
            for i in 0..n {
                let (member, row) = (i % b, i / b);
                let out = &s.output[(member * r + row) * 2 * d..(member * r + row + 1) * 2 * d];
                let cand = i / k;
                let a = &sequences
                    [(cand * horizon + t) * ACTION_DIM..(cand * horizon + t + 1) * ACTION_DIM];
                let cur = &mut s.current[i * OBS_DIM..(i + 1) * OBS_DIM];
                let mut next = [0.0f32; OBS_DIM];
                for j in 0..OBS_DIM.min(d) {
                    let lv = m.bounds.bound(j, out[d + j]).0;
                    let e: f32 = StandardNormal.sample(&mut *self.rng);
                    let delta = (out[j] + e * (0.5 * lv).exp()) * m.target_norm.std[j]
                        + m.target_norm.mean[j];
                    next[j] = cur[j] + delta;
                }
                // Roll the particle's history forward.
                if ho > 0 {
                    let h = &mut s.obs_hist[i * ho * OBS_DIM..(i + 1) * ho * OBS_DIM];
                    h.copy_within(0..(ho - 1) * OBS_DIM, OBS_DIM);
                    h[..OBS_DIM].copy_from_slice(cur);
                }
                if ha > 0 {
                    let h = &mut s.act_hist[i * ha * ACTION_DIM..(i + 1) * ha * ACTION_DIM];
                    h.copy_within(0..(ha - 1) * ACTION_DIM, ACTION_DIM);
                    h[..ACTION_DIM].copy_from_slice(a);
                }
                cur.copy_from_slice(&next);
                let goal = self.goals[(t + 1).min(self.goals.len() - 1)];
                s.cost[i] += self.cost.step(&next, &goal);
            }
            let mut mean = [0.0f32; OBS_DIM];
            for i in 0..k {
                for (m, c) in mean
                    .iter_mut()
                    .zip(&s.current[i * OBS_DIM..(i + 1) * OBS_DIM])
                {
                    *m += c / k as f32;
                }
            }
            s.path.push(mean);
        }
        for (cand, c) in costs.iter_mut().enumerate() {
            let particles = &s.cost[cand * k..(cand + 1) * k];
            let mean = particles.iter().sum::<f32>() / k as f32;
            let seq = &sequences[cand * horizon * ACTION_DIM..(cand + 1) * horizon * ACTION_DIM];
            *c = mean + self.cost.actions(seq, &self.previous_action);
        }
    }
}
