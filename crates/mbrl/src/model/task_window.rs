//! [`TaskWindow`]: the current task's transitions for online inference — every row since the
//! last task change, up to a cap (oldest dropped), built tick by tick with the same
//! [`RowBuilder`] as the training rows.

use crate::model::history::{HistoryLayout, RowBuilder, ACTION_DIM, OBS_DIM};
use crate::model::transitions::Transitions;

/// The current task's rows, oldest first, each with a running id (ids continue across
/// [`TaskWindow::clear`], so a cache keyed by id, such as the grid posterior's, can follow).
#[derive(Debug, Clone)]
pub struct TaskWindow {
    builder: RowBuilder,
    rows: Transitions,
    capacity: usize,
    /// Rows ever added (the id of the next row).
    added: u64,
    /// The tick observed last, and whether its action was seen.
    step: Option<u64>,
}

impl TaskWindow {
    /// An empty window holding at most `capacity` rows (at least one).
    pub fn new(layout: HistoryLayout, capacity: usize) -> Self {
        let capacity = capacity.max(1);
        let f = layout.feature_dim();
        Self {
            builder: RowBuilder::new(layout),
            rows: Transitions {
                inputs: Vec::with_capacity((capacity + 1) * f),
                targets: Vec::with_capacity((capacity + 1) * OBS_DIM),
                input_dim: f,
                target_dim: OBS_DIM,
                tasks: Vec::new(),
                episodes: Vec::new(),
            },
            capacity,
            added: 0,
            step: None,
        }
    }

    /// The rows (features without z, and targets).
    pub fn rows(&self) -> &Transitions {
        &self.rows
    }

    /// Rows held.
    pub fn len(&self) -> usize {
        self.rows.rows()
    }

    /// Whether no row is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The id of the oldest row held (equal to [`TaskWindow::next_id`] when empty).
    pub fn first_id(&self) -> u64 {
        self.added - self.len() as u64
    }

    /// The id the next row will get.
    pub fn next_id(&self) -> u64 {
        self.added
    }

    /// Whether the newest observation was tracked (a blind tick adds no evidence).
    pub fn tracking(&self) -> bool {
        self.builder.tracked()
    }

    /// A task change: every row goes, and the history starts again.
    pub fn clear(&mut self) {
        self.rows.inputs.clear();
        self.rows.targets.clear();
        self.builder.restart();
        self.step = None;
    }

    /// The observation of tick `step` (`None`: untracked). A tick at or before the one
    /// observed last is ignored (a repeat, or a late duplicate); a tick that does not follow
    /// it (a gap: skipped ticks, or no action at the last one) starts the history again,
    /// keeping the rows.
    pub fn observe(&mut self, step: u64, obs: Option<[f32; OBS_DIM]>) {
        match self.step {
            Some(s) if step <= s => return,
            Some(s) if s + 1 == step => {}
            _ => self.builder.restart(),
        }
        self.step = Some(step);
        if let Some((features, target)) = self.builder.observe(obs) {
            self.rows.inputs.extend_from_slice(features);
            self.rows.targets.extend_from_slice(&target);
            self.added += 1;
            if self.len() > self.capacity {
                // Within the reserved capacity: no allocation, a shift of the rows.
                self.rows.inputs.drain(..self.rows.input_dim);
                self.rows.targets.drain(..OBS_DIM);
            }
        }
    }

    /// The action taken at tick `step`, after its observation; ignored for any other tick.
    pub fn act(&mut self, step: u64, action: [f32; ACTION_DIM]) {
        if self.step == Some(step) {
            self.builder.act(action);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::history::{transitions, Tick};

    const LAYOUT: HistoryLayout = HistoryLayout {
        obs_history: 2,
        action_history: 2,
    };

    fn tick(i: u64) -> Tick {
        let x = i as f32 * 0.01;
        Tick {
            obs: (i % 7 != 3).then_some([0.3 + x, 0.5 - x, 0.001]),
            action: [x, -x, 0.5 * x],
        }
    }

    #[test]
    fn the_rows_are_the_training_rows_of_the_same_ticks() {
        let ticks: Vec<Tick> = (0..30).map(tick).collect();
        let expected = transitions(LAYOUT, &[(ticks.clone(), 0)]);
        let mut w = TaskWindow::new(LAYOUT, 100);
        for (i, t) in ticks.iter().enumerate() {
            w.observe(i as u64, t.obs);
            w.observe(i as u64, t.obs); // a repeat changes nothing
            w.act(i as u64, t.action);
        }
        assert_eq!(w.rows().inputs, expected.inputs);
        assert_eq!(w.rows().targets, expected.targets);
        assert_eq!((w.first_id(), w.next_id()), (0, expected.rows() as u64));
    }

    #[test]
    fn the_oldest_rows_go_past_the_capacity_and_ids_run_on_across_a_clear() {
        let ticks: Vec<Tick> = (0..30).map(tick).collect();
        let all = transitions(LAYOUT, &[(ticks.clone(), 0)]);
        let mut w = TaskWindow::new(LAYOUT, 5);
        for (i, t) in ticks.iter().enumerate() {
            w.observe(i as u64, t.obs);
            w.act(i as u64, t.action);
        }
        let f = LAYOUT.feature_dim();
        assert_eq!(w.len(), 5);
        assert_eq!(w.rows().inputs, all.inputs[(all.rows() - 5) * f..]);
        assert_eq!(w.first_id(), all.rows() as u64 - 5);
        w.clear();
        assert!(w.is_empty());
        assert_eq!(w.first_id(), all.rows() as u64);
    }

    #[test]
    fn a_gap_restarts_the_history_but_keeps_the_rows() {
        let mut w = TaskWindow::new(LAYOUT, 100);
        for i in 0..5 {
            w.observe(i, tick(i).obs);
            w.act(i, tick(i).action);
        }
        let before = w.len();
        assert_eq!(before, 2); // 0→1, 1→2 (tick 3 is untracked)
                               // Tick 5 is skipped: 6 starts a new history, 7 gives its first row.
        w.observe(6, tick(6).obs);
        assert_eq!(w.len(), before);
        w.act(6, tick(6).action);
        w.observe(7, tick(7).obs);
        assert_eq!(w.len(), before + 1);
        let f = LAYOUT.feature_dim();
        let row = &w.rows().inputs[before * f..];
        // Tick 6's history is its own observation repeated and zero actions.
        assert_eq!(
            row[3..6],
            tick(6).obs.map(|o| o.to_vec()).unwrap_or_default()
        );
        assert_eq!(&row[9..12], &[0.0; 3]);
        // An action for a tick not observed (9) is ignored; tick 7 had none, so 8 restarts.
        w.act(9, [1.0; 3]);
        w.observe(8, tick(8).obs);
        assert_eq!(w.len(), before + 1);
        // An old tick changes nothing.
        w.observe(2, tick(2).obs);
        w.act(8, tick(8).action);
        w.observe(9, tick(9).obs);
        assert_eq!(w.len(), before + 2);
    }
}
