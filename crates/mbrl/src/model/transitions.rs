//! [`Transitions`]: the supervised pairs the model learns from and latent inference fits
//! (inputs with history, targets = the observation's change over a tick).

/// Supervised pairs: inputs `rows × input_dim`, targets `rows × target_dim`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Transitions {
    /// Inputs.
    pub inputs: Vec<f32>,
    /// Targets (the observation deltas).
    pub targets: Vec<f32>,
    /// Input width.
    pub input_dim: usize,
    /// Target width.
    pub target_dim: usize,
    /// Task index of each row (meta-training with latent variables); empty otherwise.
    pub tasks: Vec<u32>,
    /// Episode (flight) index of each row: the hold-out split keeps episodes whole, so
    /// early stopping measures how the model does on flights it has not seen, not on other
    /// ticks of the same flights. Empty: rows are held out one by one.
    pub episodes: Vec<u32>,
}

impl Transitions {
    /// Rows.
    pub fn rows(&self) -> usize {
        self.inputs.len() / self.input_dim.max(1)
    }
}
