//! [`SharedInputs`]: the part of the first layer that is the same for every particle.
//!
//! At horizon step t a particle's input row holds its predicted observations of steps 1…t
//! and its candidate's actions of steps 0…t, and its own z; every other column (the
//! plan-time observation and the plan-time histories, shifted t places) is the same in
//! every row. Those columns' product with the first layer's weights is computed once per
//! plan and member and folded into the bias; the rows then carry only the varying columns
//! (4 of the released layout's 67 at step 0, 28 at step 4), through a first layer packed for
//! just those inputs. Which columns vary is found by rolling a flag per column exactly as
//! the rollout rolls the particles' histories.

use crate::inference::kernel::Kernel;
use crate::inference::packed_layer::PackedLayer;
use crate::model::history::{HistoryLayout, ACTION_DIM, OBS_DIM};
use crate::model::probabilistic_ensemble::ProbabilisticEnsemble;

/// Which part of a particle's state an input column comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The current observation.
    Observation,
    /// The observation history (newest first).
    ObsHistory,
    /// The action history (newest first).
    ActionHistory,
    /// The candidate's action of this step.
    Action,
    /// The particle's z.
    Latent,
}

/// A run of consecutive varying columns from one source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// Where the run's values are.
    pub source: Source,
    /// The first value's index in the source.
    pub offset: usize,
    /// The first column's index in the full input row (for its normalisation).
    pub column: usize,
    /// Where the run starts in the compact row.
    pub at: usize,
    /// Columns.
    pub len: usize,
}

/// One step's split of the first layer.
#[derive(Debug, Clone)]
pub struct StepInputs {
    /// The varying input columns, in the order the compact rows hold them.
    pub varying: Vec<usize>,
    /// The same columns as runs per source.
    pub runs: Vec<Run>,
    /// The first layer restricted to those columns.
    pub layer: PackedLayer,
    // Per member: bias + the shared columns' contribution (padded as the layer's bias).
    base: Vec<f32>,
    // Per column: (which plan-time feature it holds, if shared).
    source: Vec<Option<usize>>,
}

impl StepInputs {
    /// Member `member`'s bias with the shared inputs folded in.
    pub fn base(&self, member: usize) -> &[f32] {
        let w = self.layer.padded_out();
        &self.base[member * w..(member + 1) * w]
    }
}

/// The split for every step of a horizon, and the plan-time features it was folded for.
#[derive(Debug, Clone)]
pub struct SharedInputs {
    steps: Vec<StepInputs>,
    features: Vec<f32>,
    folded: bool,
}

/// Rolls one column map a step on, as a particle's history rolls: the newest observation
/// and the action taken enter the histories (newest first), the new observation and action
/// vary. `None`: varies; `Some(f)`: plan-time feature f.
fn roll(map: &mut [Option<usize>], layout: HistoryLayout) {
    let (ho, ha) = (
        layout.obs_history * OBS_DIM,
        layout.action_history * ACTION_DIM,
    );
    let oh = OBS_DIM;
    let ah = OBS_DIM + ho;
    let action = ah + ha;
    if ho > 0 {
        map.copy_within(oh..oh + ho - OBS_DIM, oh + OBS_DIM);
        map.copy_within(0..OBS_DIM, oh);
    }
    if ha > 0 {
        map.copy_within(ah..ah + ha - ACTION_DIM, ah + ACTION_DIM);
        map.copy_within(action..action + ACTION_DIM, ah);
    }
    map[..OBS_DIM].fill(None);
}

/// Where column `c` of the input row comes from: (source, index in it).
fn source(c: usize, layout: HistoryLayout) -> (Source, usize) {
    let (ho, ha) = (
        layout.obs_history * OBS_DIM,
        layout.action_history * ACTION_DIM,
    );
    let (oh, ah, act) = (OBS_DIM, OBS_DIM + ho, OBS_DIM + ho + ha);
    if c < oh {
        (Source::Observation, c)
    } else if c < ah {
        (Source::ObsHistory, c - oh)
    } else if c < act {
        (Source::ActionHistory, c - ah)
    } else if c < act + ACTION_DIM {
        (Source::Action, c - act)
    } else {
        (Source::Latent, c - act - ACTION_DIM)
    }
}

/// The varying columns grouped into runs of consecutive columns of one source.
fn runs(varying: &[usize], layout: HistoryLayout) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (at, &c) in varying.iter().enumerate() {
        let (source, offset) = source(c, layout);
        match out.last_mut() {
            Some(r) if r.source == source && r.column + r.len == c => r.len += 1,
            _ => out.push(Run {
                source,
                offset,
                column: c,
                at,
                len: 1,
            }),
        }
    }
    out
}

impl SharedInputs {
    /// The split of `model`'s first layer for `horizon` steps of a rollout with `layout`,
    /// packed for `kernel`.
    pub fn new(
        model: &ProbabilisticEnsemble,
        layout: HistoryLayout,
        horizon: usize,
        kernel: Kernel,
    ) -> Self {
        let din = model.input_dim();
        let fd = layout.feature_dim() - ACTION_DIM;
        // Step 0: the observation and histories are the plan's; action and z vary.
        let mut map: Vec<Option<usize>> = (0..din).map(|c| (c < fd).then_some(c)).collect();
        let layer = &model.net.layers[0];
        let members = model.members();
        let steps = (0..horizon)
            .map(|t| {
                if t > 0 {
                    roll(&mut map, layout);
                }
                let varying: Vec<usize> = (0..din).filter(|&c| map[c].is_none()).collect();
                let packed = PackedLayer::pack_rows(layer, members, kernel, &varying);
                StepInputs {
                    runs: runs(&varying, layout),
                    base: vec![0.0; members * packed.padded_out()],
                    layer: packed,
                    varying,
                    source: map.clone(),
                }
            })
            .collect();
        Self {
            steps,
            features: vec![0.0; fd],
            folded: false,
        }
    }

    /// Steps covered.
    pub fn horizon(&self) -> usize {
        self.steps.len()
    }

    /// Step `t`'s split.
    pub fn step(&self, t: usize) -> &StepInputs {
        &self.steps[t]
    }

    /// Folds the plan-time `features` (observation and histories, raw) into every step's
    /// bias; a no-op when they are the ones already folded (a plan's CEM iterations).
    pub fn fold(&mut self, model: &ProbabilisticEnsemble, features: &[f32]) {
        let fd = self.features.len();
        if self.folded && self.features[..] == features[..fd] {
            return;
        }
        self.features.copy_from_slice(&features[..fd]);
        self.folded = true;
        let layer = &model.net.layers[0];
        let (din, dout) = (layer.in_dim, layer.out_dim);
        let norm = &model.input_norm;
        for step in &mut self.steps {
            let w = step.layer.padded_out();
            for m in 0..model.members() {
                let base = &mut step.base[m * w..(m + 1) * w];
                base.fill(0.0);
                base[..dout].copy_from_slice(&layer.bias[m * dout..(m + 1) * dout]);
                for (c, src) in step.source.iter().enumerate() {
                    let Some(f) = *src else { continue };
                    let x = (self.features[f] - norm.mean[c]) / norm.std[c];
                    let row = &layer.weights[(m * din + c) * dout..(m * din + c + 1) * dout];
                    for (b, wv) in base[..dout].iter_mut().zip(row) {
                        *b += x * wv;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::model::ensemble_mlp::Activation;

    #[test]
    fn the_varying_columns_grow_with_the_step_as_the_histories_fill_with_predictions() {
        let layout = HistoryLayout::RELEASED;
        let model = ProbabilisticEnsemble::new(
            2,
            layout.feature_dim() + 1,
            vec![8],
            3,
            Activation::Silu,
            || 0.3,
        )
        .with_latent(1);
        let s = SharedInputs::new(&model, layout, 5, Kernel::Portable);
        let counts: Vec<usize> = (0..5).map(|t| s.step(t).varying.len()).collect();
        // Action + z; then + the observation and the newest action; then one observation
        // and one action more per step.
        assert_eq!(counts, [4, 10, 16, 22, 28]);
        // Step 2: current obs (0..3), the newest predicted obs in the history (3..6), the
        // two newest actions (33..39), the action (63..66) and z (66).
        let want: Vec<usize> = (0..6).chain(33..39).chain(63..67).collect();
        assert_eq!(s.step(2).varying, want);
        let runs: Vec<(Source, usize, usize)> = s
            .step(2)
            .runs
            .iter()
            .map(|r| (r.source, r.offset, r.len))
            .collect();
        assert_eq!(
            runs,
            [
                (Source::Observation, 0, 3),
                (Source::ObsHistory, 0, 3),
                (Source::ActionHistory, 0, 6),
                (Source::Action, 0, 3),
                (Source::Latent, 0, 1)
            ]
        );
        // And the plan-time current observation sits one place down the history at step 1.
        assert_eq!(s.step(1).source[3..6], [Some(0), Some(1), Some(2)]);
        assert_eq!(s.step(2).source[6..9], [Some(0), Some(1), Some(2)]);
    }
}
