//! The probabilistic head of PETS: the network's second half of outputs is a raw
//! log-variance, soft-bounded by learnable limits, and the loss is the Gaussian negative
//! log-likelihood with a penalty on the limits (Chua et al. 2018; mbrl-lib's
//! `GaussianMLP`): per member, mean over rows and dimensions of
//! `(y − μ)² e^{−lv} + lv`, summed over members, plus `0.01 · (Σ max − Σ min)`.

/// Learnable soft bounds of the log-variance, one pair per output dimension, shared by all
/// members.
#[derive(Debug, Clone, PartialEq)]
pub struct LogVarBounds {
    /// Upper bounds (initially 0.5).
    pub max: Vec<f32>,
    /// Lower bounds (initially −10).
    pub min: Vec<f32>,
}

/// Weight of the bound penalty.
pub const BOUND_PENALTY: f32 = 0.01;

impl LogVarBounds {
    /// The initial bounds for `dims` outputs.
    pub fn initial(dims: usize) -> Self {
        Self {
            max: vec![0.5; dims],
            min: vec![-10.0; dims],
        }
    }

    /// All zero (for use as a gradient).
    pub fn zeros(dims: usize) -> Self {
        Self {
            max: vec![0.0; dims],
            min: vec![0.0; dims],
        }
    }

    /// The bounded log-variance of a raw output in dimension `d`, with its derivatives with
    /// respect to the raw value, the upper and the lower bound.
    #[inline]
    pub fn bound(&self, d: usize, raw: f32) -> (f32, f32, f32, f32) {
        let (max, min) = (self.max[d], self.min[d]);
        let a = max - raw;
        let lv1 = max - softplus(a);
        let s1 = sigmoid(a);
        let b = lv1 - min;
        let lv = min + softplus(b);
        let s2 = sigmoid(b);
        // lv = min + sp(max − sp(max − raw) − min)
        (lv, s2 * s1, s2 * (1.0 - s1), 1.0 - s2)
    }
}

/// The bounded standard deviation e^{lv/2} of a raw output, in a form without logarithms
/// for the planner's sampling (the rollouts need σ, not lv). With sp(x) = ln(1 + eˣ) and
/// lv = min + sp(max − sp(max − raw) − min):
/// e^{lv/2} = e^{min/2} · √(1 + e^{max−min} / (1 + e^{max−raw})): one exponential.
#[derive(Debug, Clone, PartialEq)]
pub struct SigmaBounds {
    max: Vec<f32>,
    // e^{min/2} and e^{max−min} per dimension (f64 while computing: the spread can be large).
    scale: Vec<f32>,
    spread: Vec<f32>,
}

impl SigmaBounds {
    /// The form for `bounds`.
    pub fn new(bounds: &LogVarBounds) -> Self {
        let pairs = bounds.max.iter().zip(&bounds.min);
        Self {
            max: bounds.max.clone(),
            scale: pairs
                .clone()
                .map(|(_, &min)| (0.5 * f64::from(min)).exp() as f32)
                .collect(),
            spread: pairs
                .map(|(&max, &min)| (f64::from(max) - f64::from(min)).exp().min(1e30) as f32)
                .collect(),
        }
    }

    /// σ = e^{lv/2} in dimension `d` for the raw output `raw`.
    #[inline]
    pub fn sigma(&self, d: usize, raw: f32) -> f32 {
        let e = crate::model::fast_exp::exp(self.max[d] - raw);
        self.scale[d] * (1.0 + self.spread[d] / (1.0 + e)).sqrt()
    }
}

fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Loss and gradients of the Gaussian NLL.
///
/// `output` is the network output, `members × rows × 2d` (mean first, then raw log-variance
/// per row); `target` is `members × rows × d`. Writes the gradient w.r.t. `output` into
/// `d_output` and adds the bounds' gradient (penalty included) into `d_bounds`. Returns the
/// loss.
pub fn gaussian_nll(
    output: &[f32],
    target: &[f32],
    members: usize,
    bounds: &LogVarBounds,
    d_output: &mut [f32],
    d_bounds: &mut LogVarBounds,
) -> f32 {
    let d = bounds.max.len();
    let rows = target.len() / (members * d).max(1);
    assert_eq!(target.len(), members * rows * d, "target size");
    assert_eq!(output.len(), 2 * target.len(), "output size");
    assert_eq!(d_output.len(), output.len(), "d_output size");
    let scale = 1.0 / (rows * d) as f32;
    let mut loss = 0.0f64;
    for (r, (out, y)) in output
        .chunks_exact(2 * d)
        .zip(target.chunks_exact(d))
        .enumerate()
    {
        let g = &mut d_output[r * 2 * d..(r + 1) * 2 * d];
        for j in 0..d {
            let (mu, raw) = (out[j], out[d + j]);
            let (lv, dlv_raw, dlv_max, dlv_min) = bounds.bound(j, raw);
            let inv_var = (-lv).exp();
            let err = y[j] - mu;
            loss += f64::from((err * err * inv_var + lv) * scale);
            g[j] = -2.0 * err * inv_var * scale;
            let dl_dlv = (1.0 - err * err * inv_var) * scale;
            g[d + j] = dl_dlv * dlv_raw;
            d_bounds.max[j] += dl_dlv * dlv_max;
            d_bounds.min[j] += dl_dlv * dlv_min;
        }
    }
    let mut penalty = 0.0;
    for j in 0..d {
        penalty += BOUND_PENALTY * (bounds.max[j] - bounds.min[j]);
        d_bounds.max[j] += BOUND_PENALTY;
        d_bounds.min[j] -= BOUND_PENALTY;
    }
    loss as f32 + penalty
}

/// The negative log-likelihood of one target value, `ρ(r) + lv / 2` with the standardised
/// residual r = (y − μ) e^{−lv/2} (the constant ½ ln 2π left out), and its derivatives with
/// respect to μ and the raw log-variance output: the per-value term of a likelihood summed
/// over rows, as online latent inference weighs it (training uses the mean, [`gaussian_nll`]).
/// ρ is Huber's: r²/2 (the Gaussian) within `huber_k` standard deviations, linear beyond, so
/// that one wild value (a tracker outlier) cannot outweigh the evidence of many rows;
/// `f32::INFINITY` is the plain Gaussian.
#[inline]
pub fn value_nll(
    bounds: &LogVarBounds,
    d: usize,
    mu: f32,
    raw: f32,
    y: f32,
    huber_k: f32,
) -> (f32, f32, f32) {
    let (lv, dlv_raw, _, _) = bounds.bound(d, raw);
    let inv_sigma = (-0.5 * lv).exp();
    let r = (y - mu) * inv_sigma;
    let (rho, psi) = if r.abs() <= huber_k {
        (0.5 * r * r, r)
    } else {
        (
            huber_k * r.abs() - 0.5 * huber_k * huber_k,
            huber_k.copysign(r),
        )
    };
    (
        rho + 0.5 * lv,
        -psi * inv_sigma,
        0.5 * (1.0 - psi * r) * dlv_raw,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_free_sigma_matches_the_bounded_log_variance() {
        let bounds = LogVarBounds {
            max: vec![0.5, -1.0, 3.0],
            min: vec![-10.0, -12.0, -30.0],
        };
        let s = SigmaBounds::new(&bounds);
        let mut worst: f32 = 0.0;
        for d in 0..3 {
            let mut raw = -60.0f32;
            while raw < 60.0 {
                let want = (0.5 * bounds.bound(d, raw).0).exp();
                worst = worst.max((s.sigma(d, raw) - want).abs() / want);
                raw += 0.173;
            }
        }
        assert!(worst < 2e-6, "worst relative error {worst:e}");
    }
}
