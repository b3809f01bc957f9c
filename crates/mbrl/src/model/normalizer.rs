//! [`Normalizer`]: z-scoring of the network inputs with statistics of the training set.

/// Per-column mean and standard deviation.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    /// Column means.
    pub mean: Vec<f32>,
    /// Column standard deviations (never below `MIN_STD`).
    pub std: Vec<f32>,
}

/// Columns with a smaller spread are only centred, not scaled (constant inputs).
pub const MIN_STD: f32 = 1e-6;

impl Normalizer {
    /// The identity for `dims` columns.
    pub fn identity(dims: usize) -> Self {
        Self {
            mean: vec![0.0; dims],
            std: vec![1.0; dims],
        }
    }

    /// Statistics of the rows of `data` (`rows × dims`, row-major), accumulated in f64.
    pub fn fit(data: &[f32], dims: usize) -> Self {
        let rows = data.len() / dims.max(1);
        let mut mean = vec![0.0f64; dims];
        for row in data.chunks_exact(dims) {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        for m in &mut mean {
            *m /= rows.max(1) as f64;
        }
        let mut var = vec![0.0f64; dims];
        for row in data.chunks_exact(dims) {
            for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (f64::from(x) - m).powi(2);
            }
        }
        Self {
            mean: mean.iter().map(|&m| m as f32).collect(),
            std: var
                .iter()
                .map(|&v| {
                    let s = (v / rows.max(1) as f64).sqrt() as f32;
                    if s < MIN_STD {
                        1.0
                    } else {
                        s
                    }
                })
                .collect(),
        }
    }

    /// Columns.
    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// Normalises one row into `out`.
    #[inline]
    pub fn apply(&self, row: &[f32], out: &mut [f32]) {
        for (((o, &x), m), s) in out.iter_mut().zip(row).zip(&self.mean).zip(&self.std) {
            *o = (x - m) / s;
        }
    }
}
