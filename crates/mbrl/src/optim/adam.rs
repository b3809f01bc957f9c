//! [`Adam`]: the optimiser of the network weights and of the latent posteriors.

/// Adam (Kingma & Ba) with optional L2 weight decay added to the gradient.
#[derive(Debug, Clone)]
pub struct Adam {
    /// Step size.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator floor.
    pub eps: f32,
    first: Vec<Vec<f32>>,
    second: Vec<Vec<f32>>,
    steps: i32,
}

impl Adam {
    /// An optimiser for tensors of these sizes.
    pub fn new(lr: f32, sizes: &[usize]) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            first: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            second: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            steps: 0,
        }
    }

    /// The same with another second-moment decay.
    pub fn with_beta2(mut self, beta2: f32) -> Self {
        self.beta2 = beta2;
        self
    }

    /// Steps taken.
    pub fn steps(&self) -> i32 {
        self.steps
    }

    /// Forgets the moments (a fresh start, e.g. when online inference restarts).
    pub fn reset(&mut self) {
        for v in self.first.iter_mut().chain(self.second.iter_mut()) {
            v.fill(0.0);
        }
        self.steps = 0;
    }

    /// One step: `params[i] -= lr · m̂ / (√v̂ + ε)` with `grads[i]` (+ `decay[i] · params[i]`).
    pub fn step(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]], decay: &[f32]) {
        assert_eq!(params.len(), self.first.len(), "tensor count");
        self.steps += 1;
        let c1 = 1.0 - self.beta1.powi(self.steps);
        let c2 = 1.0 - self.beta2.powi(self.steps);
        for (i, p) in params.iter_mut().enumerate() {
            let (m, v) = (&mut self.first[i], &mut self.second[i]);
            let wd = decay.get(i).copied().unwrap_or(0.0);
            for (((p, &g), m), v) in p
                .iter_mut()
                .zip(grads[i])
                .zip(m.iter_mut())
                .zip(v.iter_mut())
            {
                let g = g + wd * *p;
                *m = self.beta1 * *m + (1.0 - self.beta1) * g;
                *v = self.beta2 * *v + (1.0 - self.beta2) * g * g;
                *p -= self.lr * (*m / c1) / ((*v / c2).sqrt() + self.eps);
            }
        }
    }
}
