//! The model's input layout with history (DESIGN.md §1): the current observation, the last
//! `H_o` observations and `H_a` actions (newest first), the current action, then z. The
//! same [`HistoryWindow`] builds the rows for training and at run time, so both fill the
//! history the same way at an episode's start: **the first observation repeated and zero
//! actions**, as if the drone had hovered there before the episode began.
//!
//! Observations are normalised as in the released code: (u/640, v/480, area/(640·480)).
//! The target is the change of the normalised observation over one tick.

use crate::model::transitions::Transitions;

/// Observation dimensions (u, v, area).
pub const OBS_DIM: usize = 3;
/// Action dimensions (vx, vy, vz).
pub const ACTION_DIM: usize = 3;

/// Image width and height used for normalisation: the camera's (one definition, on the
/// wire contract).
pub const IMAGE_PX: (f32, f32) = shared_types::IMAGE_SIZE_PX;

/// How much history the model sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HistoryLayout {
    /// Past observations (H_o; released: 10).
    pub obs_history: usize,
    /// Past actions (H_a; released: 10).
    pub action_history: usize,
}

impl HistoryLayout {
    /// The released model's 10 and 10.
    pub const RELEASED: HistoryLayout = HistoryLayout {
        obs_history: 10,
        action_history: 10,
    };

    /// No history ("MBRL without history").
    pub const NONE: HistoryLayout = HistoryLayout {
        obs_history: 0,
        action_history: 0,
    };

    /// The feature columns of the past observations and actions (between the current
    /// observation and the current action).
    pub fn history_columns(&self) -> std::ops::Range<usize> {
        OBS_DIM..OBS_DIM * (1 + self.obs_history) + ACTION_DIM * self.action_history
    }

    /// Input width without z: o + H_o·o + H_a·a + a (67 − 1 for the released layout).
    pub fn feature_dim(&self) -> usize {
        OBS_DIM * (1 + self.obs_history) + ACTION_DIM * (1 + self.action_history)
    }
}

/// Normalises a pixel observation (u_px, v_px, area_px).
pub fn normalise_obs(u_px: f32, v_px: f32, area_px: f32) -> [f32; OBS_DIM] {
    [
        u_px / IMAGE_PX.0,
        v_px / IMAGE_PX.1,
        area_px / (IMAGE_PX.0 * IMAGE_PX.1),
    ]
}

/// A normalised observation (or path point) in pixels: [`normalise_obs`] undone.
pub fn obs_pixels(o: &[f32; OBS_DIM]) -> [f32; OBS_DIM] {
    [
        o[0] * IMAGE_PX.0,
        o[1] * IMAGE_PX.1,
        o[2] * IMAGE_PX.0 * IMAGE_PX.1,
    ]
}

/// The rolling history of one episode.
#[derive(Debug, Clone)]
pub struct HistoryWindow {
    layout: HistoryLayout,
    // Newest first; filled by `start`.
    obs: Vec<[f32; OBS_DIM]>,
    actions: Vec<[f32; ACTION_DIM]>,
    current: [f32; OBS_DIM],
}

impl HistoryWindow {
    /// A window that starts at `first` (normalised).
    pub fn new(layout: HistoryLayout, first: [f32; OBS_DIM]) -> Self {
        Self {
            layout,
            obs: vec![first; layout.obs_history],
            actions: vec![[0.0; ACTION_DIM]; layout.action_history],
            current: first,
        }
    }

    /// The layout.
    pub fn layout(&self) -> HistoryLayout {
        self.layout
    }

    /// The current observation.
    pub fn current(&self) -> [f32; OBS_DIM] {
        self.current
    }

    /// Writes the model input for taking `action` now (`layout.feature_dim()` values).
    pub fn features(&self, action: [f32; ACTION_DIM], out: &mut [f32]) {
        debug_assert_eq!(out.len(), self.layout.feature_dim());
        out[..OBS_DIM].copy_from_slice(&self.current);
        let mut i = OBS_DIM;
        for o in &self.obs {
            out[i..i + OBS_DIM].copy_from_slice(o);
            i += OBS_DIM;
        }
        for a in &self.actions {
            out[i..i + ACTION_DIM].copy_from_slice(a);
            i += ACTION_DIM;
        }
        out[i..i + ACTION_DIM].copy_from_slice(&action);
    }

    /// Moves one tick on: `action` was taken and `next` observed.
    pub fn push(&mut self, action: [f32; ACTION_DIM], next: [f32; OBS_DIM]) {
        if !self.obs.is_empty() {
            self.obs.rotate_right(1);
            self.obs[0] = self.current;
        }
        if !self.actions.is_empty() {
            self.actions.rotate_right(1);
            self.actions[0] = action;
        }
        self.current = next;
    }
}

/// One tick of an episode: the observation (normalised; `None` when the payload was not
/// tracked) and the action taken after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The normalised observation, if tracked.
    pub obs: Option<[f32; OBS_DIM]>,
    /// The action (vx, vy, vz).
    pub action: [f32; ACTION_DIM],
}

/// Builds the model's rows tick by tick, the same way in training and at run time: each
/// tick [`RowBuilder::observe`] then [`RowBuilder::act`]. Tick t gives a row when its
/// observation and the next one are tracked: input = features of the history at t and
/// action a_t, target = o_{t+1} − o_t. An untracked observation is held at the last tracked
/// one inside the history (as the tracker holds a lost blob), but never used as a target.
/// An episode starts at its first tracked observation.
#[derive(Debug, Clone)]
pub struct RowBuilder {
    layout: HistoryLayout,
    window: Option<HistoryWindow>,
    /// Whether the current observation was tracked (the window holds it otherwise).
    tracked: bool,
    /// The action taken at the current tick.
    action: Option<[f32; ACTION_DIM]>,
    row: Vec<f32>,
}

impl RowBuilder {
    /// A builder at the start of an episode.
    pub fn new(layout: HistoryLayout) -> Self {
        Self {
            layout,
            window: None,
            tracked: false,
            action: None,
            row: vec![0.0; layout.feature_dim()],
        }
    }

    /// Whether the newest observation was tracked.
    pub fn tracked(&self) -> bool {
        self.tracked
    }

    /// A new episode: the history is filled again from the next tracked observation.
    pub fn restart(&mut self) {
        self.window = None;
        self.tracked = false;
        self.action = None;
    }

    /// The observation of a new tick; returns the row the previous tick completes, as
    /// (features, target), if it gives one.
    pub fn observe(&mut self, obs: Option<[f32; OBS_DIM]>) -> Option<(&[f32], [f32; OBS_DIM])> {
        let Some(window) = self.window.as_mut() else {
            // The episode starts at its first tracked observation.
            self.window = obs.map(|first| HistoryWindow::new(self.layout, first));
            self.tracked = obs.is_some();
            return None;
        };
        let Some(action) = self.action.take() else {
            // No action since the last observation: the spacing is broken, start over.
            self.restart();
            return self.observe(obs);
        };
        let prev = window.current();
        let row = match (self.tracked, obs) {
            (true, Some(o)) => {
                window.features(action, &mut self.row);
                Some(std::array::from_fn(|j| o[j] - prev[j]))
            }
            _ => None,
        };
        window.push(action, obs.unwrap_or(prev));
        self.tracked = obs.is_some();
        row.map(|target| (&self.row[..], target))
    }

    /// The action taken after this tick's observation.
    pub fn act(&mut self, action: [f32; ACTION_DIM]) {
        if self.window.is_some() {
            self.action = Some(action);
        }
    }
}

/// Builds training rows from episodes with a [`RowBuilder`]; `task` labels every row, and
/// each row names its episode (its index in `episodes`).
pub fn transitions(layout: HistoryLayout, episodes: &[(Vec<Tick>, u32)]) -> Transitions {
    let mut out = Transitions {
        inputs: Vec::new(),
        targets: Vec::new(),
        input_dim: layout.feature_dim(),
        target_dim: OBS_DIM,
        tasks: Vec::new(),
        episodes: Vec::new(),
    };
    let mut rows = RowBuilder::new(layout);
    for (e, (ticks, task)) in episodes.iter().enumerate() {
        rows.restart();
        for tick in ticks {
            if let Some((features, target)) = rows.observe(tick.obs) {
                out.inputs.extend_from_slice(features);
                out.targets.extend_from_slice(&target);
                out.tasks.push(*task);
                out.episodes.push(e as u32);
            }
            rows.act(tick.action);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_released_layout_has_66_features_and_history_is_newest_first() {
        assert_eq!(HistoryLayout::RELEASED.feature_dim(), 66);
        assert_eq!(HistoryLayout::RELEASED.history_columns(), 3..63);
        let layout = HistoryLayout {
            obs_history: 2,
            action_history: 2,
        };
        let mut w = HistoryWindow::new(layout, [0.5, 0.5, 0.001]);
        let mut f = vec![0.0; layout.feature_dim()];
        w.features([0.1, 0.2, 0.3], &mut f);
        // Start: the first observation repeated, zero actions.
        assert_eq!(
            f,
            [
                0.5, 0.5, 0.001, 0.5, 0.5, 0.001, 0.5, 0.5, 0.001, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                0.1, 0.2, 0.3
            ]
        );
        w.push([0.1, 0.2, 0.3], [0.6, 0.4, 0.002]);
        w.push([0.4, 0.5, 0.6], [0.7, 0.3, 0.003]);
        w.features([0.0, 0.0, 0.0], &mut f);
        assert_eq!(&f[..3], &[0.7, 0.3, 0.003]);
        assert_eq!(&f[3..9], &[0.6, 0.4, 0.002, 0.5, 0.5, 0.001]);
        assert_eq!(&f[9..15], &[0.4, 0.5, 0.6, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn untracked_ticks_give_no_rows_and_are_held_in_the_history() {
        let t = |o: Option<f32>, a: f32| Tick {
            obs: o.map(|u| [u, 0.5, 0.001]),
            action: [a, 0.0, 0.0],
        };
        let ep = vec![
            t(None, 9.0),
            t(Some(0.1), 1.0),
            t(Some(0.2), 2.0),
            t(None, 3.0),
            t(Some(0.4), 4.0),
            t(Some(0.5), 5.0),
        ];
        let layout = HistoryLayout {
            obs_history: 1,
            action_history: 1,
        };
        let tr = transitions(layout, &[(ep, 7)]);
        // Rows: 0.1→0.2 and 0.4→0.5 (no row touches the untracked ticks).
        assert_eq!(tr.rows(), 2);
        assert_eq!(tr.tasks, vec![7, 7]);
        assert!((tr.targets[0] - 0.1).abs() < 1e-6);
        let f = layout.feature_dim();
        let second = &tr.inputs[f..2 * f];
        // At 0.4 the previous observation is the held 0.2, the previous action 3.0.
        assert_eq!(second[0], 0.4);
        assert_eq!(second[3], 0.2);
        assert_eq!(second[6], 3.0);
        assert_eq!(second[9], 4.0);
    }
}
