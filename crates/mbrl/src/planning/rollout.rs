//! The TS∞ rollout of one part of the batch over the whole horizon: build the network's
//! input rows, run them through the packed network, sample each particle's next observation
//! from its member's Gaussian, roll its histories and add its cost. Each part of a
//! [`crate::planning::model_objective::ModelObjective`] evaluation owns a contiguous range of
//! batch slots (and so of every per-slot buffer), so the parts run on the worker pool with
//! no sharing but read-only inputs.
//!
//! Slots are member-major: slot `member · r + row` holds particle `row · B + member`, which
//! keeps one member for the whole horizon. The sampling noise is drawn before the parts run,
//! in particle order, so results do not depend on how the batch is split.

use std::sync::Mutex;

use crate::inference::packed_ensemble::{BlockScratch, PackedEnsemble};
use crate::inference::worker_pool::MAX_THREADS;
use crate::model::gaussian_nll::SigmaBounds;
use crate::model::history::{HistoryLayout, ACTION_DIM, OBS_DIM};
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;
use crate::planning::cost::TrackingCost;
use crate::planning::paths::Point;
use crate::planning::shared_inputs::{SharedInputs, Source};

/// What every part reads.
pub(crate) struct Shared<'a> {
    pub model: &'a ProbabilisticEnsemble,
    pub packed: &'a PackedEnsemble,
    /// The first layer's split per step (rows carry only the varying inputs).
    pub inputs: &'a SharedInputs,
    /// The model's σ bounds in their log-free form.
    pub sigma: &'a SigmaBounds,
    /// Candidate sequences, `population × horizon × ACTION_DIM`.
    pub sequences: &'a [f32],
    /// Standard normal noise, `horizon × particles × OBS_DIM` in particle order.
    pub noise: &'a [f32],
    pub goals: &'a [Point],
    pub cost: &'a TrackingCost,
    pub horizon: usize,
    /// Particles in all, particles per candidate, members, rows per member.
    pub particles: usize,
    pub per_candidate: usize,
    pub members: usize,
    pub rows: usize,
    /// History lengths (observations, actions).
    pub obs_history: usize,
    pub action_history: usize,
}

/// The per-slot buffers of a rollout: each particle's state and its network rows.
#[derive(Debug, Clone)]
pub(crate) struct SlotBuffers {
    /// Current observation, histories (newest first), z, accumulated cost.
    pub current: Vec<f32>,
    pub obs_hist: Vec<f32>,
    pub act_hist: Vec<f32>,
    pub z: Vec<f32>,
    pub cost: Vec<f32>,
    /// The predicted observations of the last evaluation (`horizon × OBS_DIM` per slot;
    /// sized by the first evaluation).
    pub trail: Vec<f32>,
    /// Network rows (compact: the varying inputs) and outputs.
    pub input: Vec<f32>,
    pub output: Vec<f32>,
}

/// Splits `buf` (`width` values per slot) at the parts' slot bounds.
fn split<'a>(
    mut buf: &'a mut [f32],
    width: usize,
    bounds: &[usize],
) -> [&'a mut [f32]; MAX_THREADS] {
    let mut out: [&mut [f32]; MAX_THREADS] = std::array::from_fn(|_| <&mut [f32]>::default());
    for (p, w) in bounds.windows(2).enumerate() {
        let (mine, rest) = std::mem::take(&mut buf).split_at_mut((w[1] - w[0]) * width);
        out[p] = mine;
        buf = rest;
    }
    out
}

impl SlotBuffers {
    /// Buffers for `slots` slots of `model` with `layout`.
    pub fn new(model: &ProbabilisticEnsemble, layout: HistoryLayout, slots: usize) -> Self {
        Self {
            current: vec![0.0; slots * OBS_DIM],
            obs_hist: vec![0.0; slots * layout.obs_history * OBS_DIM],
            act_hist: vec![0.0; slots * layout.action_history * ACTION_DIM],
            z: vec![0.0; slots * model.latent_dims],
            cost: vec![0.0; slots],
            trail: Vec::new(),
            input: vec![0.0; slots * model.input_dim()],
            output: vec![0.0; slots * 2 * model.output_dim()],
        }
    }

    /// The parts `bounds` marks out (slot `bounds[p]` to `bounds[p + 1]`), each with its
    /// slices of every buffer and a block scratch, ready for the pool (one lock each).
    pub fn parts<'a>(
        &'a mut self,
        model: &ProbabilisticEnsemble,
        layout: HistoryLayout,
        horizon: usize,
        bounds: &[usize],
        blocks: &'a mut [BlockScratch],
    ) -> [Mutex<Option<Part<'a>>>; MAX_THREADS] {
        let (dz, din, dout) = (model.latent_dims, model.input_dim(), 2 * model.output_dim());
        let (ho, ha) = (
            layout.obs_history * OBS_DIM,
            layout.action_history * ACTION_DIM,
        );
        let mut current = split(&mut self.current, OBS_DIM, bounds).into_iter();
        let mut obs_hist = split(&mut self.obs_hist, ho, bounds).into_iter();
        let mut act_hist = split(&mut self.act_hist, ha, bounds).into_iter();
        let mut cost = split(&mut self.cost, 1, bounds).into_iter();
        let mut trail = split(&mut self.trail, horizon * OBS_DIM, bounds).into_iter();
        let mut input = split(&mut self.input, din, bounds).into_iter();
        let mut output = split(&mut self.output, dout, bounds).into_iter();
        let mut blocks = blocks.iter_mut();
        let z = &self.z;
        let parts = bounds.len() - 1;
        std::array::from_fn(|p| {
            Mutex::new((p < parts).then(|| {
                let (first, len) = (bounds[p], bounds[p + 1] - bounds[p]);
                Part {
                    first,
                    len,
                    current: current.next().unwrap_or_default(),
                    obs_hist: obs_hist.next().unwrap_or_default(),
                    act_hist: act_hist.next().unwrap_or_default(),
                    z: &z[first * dz..(first + len) * dz],
                    cost: cost.next().unwrap_or_default(),
                    trail: trail.next().unwrap_or_default(),
                    input: input.next().unwrap_or_default(),
                    output: output.next().unwrap_or_default(),
                    block: blocks
                        .next()
                        .unwrap_or_else(|| unreachable!("a block scratch per thread")),
                }
            }))
        })
    }
}

/// One part's slots `[first, first + len)` and its slices of the per-slot buffers.
pub(crate) struct Part<'a> {
    pub first: usize,
    pub len: usize,
    pub current: &'a mut [f32],
    pub obs_hist: &'a mut [f32],
    pub act_hist: &'a mut [f32],
    pub z: &'a [f32],
    pub cost: &'a mut [f32],
    /// Each slot's predicted observations, `horizon × OBS_DIM` per slot.
    pub trail: &'a mut [f32],
    pub input: &'a mut [f32],
    pub output: &'a mut [f32],
    pub block: &'a mut BlockScratch,
}

impl Shared<'_> {
    /// The particle in `slot`, if the slot holds one (the last rows of a member may not).
    pub fn particle(&self, slot: usize) -> Option<usize> {
        let (member, row) = (slot / self.rows, slot % self.rows);
        let i = row * self.members + member;
        (i < self.particles).then_some(i)
    }

    /// Rolls the part's particles over the horizon.
    pub fn roll(&self, p: &mut Part) {
        for t in 0..self.horizon {
            self.build_inputs(p, t);
            self.forward(p, t);
            self.step(p, t);
        }
    }

    fn action(&self, i: usize, t: usize) -> &[f32] {
        let c = i / self.per_candidate;
        let at = (c * self.horizon + t) * ACTION_DIM;
        &self.sequences[at..at + ACTION_DIM]
    }

    /// Normalised input rows for step `t`: only the columns that vary between particles
    /// (the others are in the step's folded bias), in [`SharedInputs`]' order.
    fn build_inputs(&self, p: &mut Part, t: usize) {
        let m = self.model;
        let dz = m.latent_dims;
        let (ho, ha) = (self.obs_history * OBS_DIM, self.action_history * ACTION_DIM);
        let w = self.inputs.step(t).varying.len();
        let norm = &m.input_norm;
        let runs = &self.inputs.step(t).runs;
        for s in 0..p.len {
            let Some(i) = self.particle(p.first + s) else {
                continue;
            };
            let action = self.action(i, t);
            let x = &mut p.input[s * w..(s + 1) * w];
            // The varying columns come in a few runs, each a slice of one part of the
            // particle's state.
            for run in runs {
                let src = match run.source {
                    Source::Observation => &p.current[s * OBS_DIM..(s + 1) * OBS_DIM],
                    Source::ObsHistory => &p.obs_hist[s * ho..(s + 1) * ho],
                    Source::ActionHistory => &p.act_hist[s * ha..(s + 1) * ha],
                    Source::Action => action,
                    Source::Latent => &p.z[s * dz..(s + 1) * dz],
                };
                let (c0, n) = (run.column, run.len);
                let (mean, std) = (&norm.mean[c0..c0 + n], &norm.std[c0..c0 + n]);
                let dst = &mut x[run.at..run.at + n];
                let src = &src[run.offset..run.offset + n];
                for (((v, &r), m), sd) in dst.iter_mut().zip(src).zip(mean).zip(std) {
                    *v = (r - m) / sd;
                }
            }
        }
    }

    /// The part's rows through the network, one member's run of slots at a time (slots
    /// without a particle skipped).
    fn forward(&self, p: &mut Part, t: usize) {
        let step = self.inputs.step(t);
        let (din, dout) = (step.varying.len(), 2 * self.model.output_dim());
        let mut s = p.first;
        let end = p.first + p.len;
        while s < end {
            let member = s / self.rows;
            let used = self.particles.saturating_sub(member).div_ceil(self.members);
            let stop = end.min(member * self.rows + used);
            if s < stop {
                let (a, n) = (s - p.first, stop - s);
                let x = &p.input[a * din..(a + n) * din];
                let y = &mut p.output[a * dout..(a + n) * dout];
                let base = step.base(member);
                self.packed
                    .forward_rows_with(member, &step.layer, base, x, n, y, p.block);
            }
            s = end.min((member + 1) * self.rows);
        }
    }

    /// Samples every particle's next observation, rolls its histories, adds its cost.
    fn step(&self, p: &mut Part, t: usize) {
        let m = self.model;
        let d = m.output_dim();
        let (ho, ha) = (self.obs_history * OBS_DIM, self.action_history * ACTION_DIM);
        let goal = self.goals[(t + 1).min(self.goals.len() - 1)];
        for s in 0..p.len {
            let Some(i) = self.particle(p.first + s) else {
                continue;
            };
            let out = &p.output[s * 2 * d..(s + 1) * 2 * d];
            let noise = &self.noise[(t * self.particles + i) * OBS_DIM..];
            let cur = &mut p.current[s * OBS_DIM..(s + 1) * OBS_DIM];
            let mut next = [0.0f32; OBS_DIM];
            for j in 0..OBS_DIM.min(d) {
                let sigma = self.sigma.sigma(j, out[d + j]);
                let delta =
                    (out[j] + noise[j] * sigma) * m.target_norm.std[j] + m.target_norm.mean[j];
                next[j] = cur[j] + delta;
            }
            if ho > 0 {
                let h = &mut p.obs_hist[s * ho..(s + 1) * ho];
                h.copy_within(0..ho - OBS_DIM, OBS_DIM);
                h[..OBS_DIM].copy_from_slice(cur);
            }
            if ha > 0 {
                let h = &mut p.act_hist[s * ha..(s + 1) * ha];
                h.copy_within(0..ha - ACTION_DIM, ACTION_DIM);
                h[..ACTION_DIM].copy_from_slice(self.action(i, t));
            }
            cur.copy_from_slice(&next);
            let tr = (s * self.horizon + t) * OBS_DIM;
            p.trail[tr..tr + OBS_DIM].copy_from_slice(&next);
            p.cost[s] += self.cost.step(&next, &goal);
        }
    }
}
