//! [`Objective`]: what a trajectory optimiser minimises. The optimiser never sees the model
//! (mbrl-lib's `optimize(obj_fun, x0)`): an objective scores a batch of action sequences, and
//! an adapter turns "ensemble + latent + cost + path" into one.

/// Scores action sequences.
pub trait Objective {
    /// Writes the cost of each of the `costs.len()` sequences in `sequences`
    /// (`population × horizon × action_dim`, row-major) into `costs`; lower is better.
    fn evaluate(&mut self, sequences: &[f32], costs: &mut [f32]);
}

impl<F: FnMut(&[f32], &mut [f32])> Objective for F {
    fn evaluate(&mut self, sequences: &[f32], costs: &mut [f32]) {
        self(sequences, costs)
    }
}

/// The result of one optimisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOutcome {
    /// Cost of the returned sequence's distribution mean as estimated by the last population
    /// (the elite mean's cost is not evaluated separately): the mean cost of the elites.
    pub cost: f32,
    /// Iterations completed.
    pub iterations: u32,
    /// Whether the time budget ended the optimisation early.
    pub budget_exhausted: bool,
}
