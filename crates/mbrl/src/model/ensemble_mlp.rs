//! [`EnsembleMlp`]: B independent MLPs evaluated together, written by hand on a GEMM crate.
//!
//! Every member has the same layer sizes and its own weights. Data is row-major f32 laid out
//! member-major: an input batch is `members × rows × input_dim`, so that one GEMM per member
//! per layer covers all of that member's rows. Forward keeps each layer's pre-activations in a
//! [`Workspace`] (allocated once for a row count, reused) for the backward pass, which gives
//! gradients for every weight and bias and, on request, for the input (the latent step of
//! online inference needs only the input gradient of a frozen network). The planner's
//! inference-only passes run on [`crate::inference`]'s packed kernels instead.

use crate::model::fast_exp;

/// Hidden-layer non-linearity (in a model file's metadata: `silu`, `relu`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// x · sigmoid(x) (PETS's choice), with the deterministic [`fast_exp::exp`].
    Silu,
    /// max(0, x).
    Relu,
}

impl Activation {
    #[inline(always)]
    fn apply(self, z: f32) -> f32 {
        match self {
            Activation::Silu => z / (1.0 + fast_exp::exp(-z)),
            Activation::Relu => z.max(0.0),
        }
    }

    #[inline(always)]
    fn derivative(self, z: f32) -> f32 {
        match self {
            Activation::Silu => {
                let s = 1.0 / (1.0 + fast_exp::exp(-z));
                s * (1.0 + z * (1.0 - s))
            }
            Activation::Relu => {
                if z > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// Shape of an ensemble.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnsembleShape {
    /// Ensemble members.
    pub members: usize,
    /// Input width.
    pub input_dim: usize,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Output width.
    pub output_dim: usize,
    /// Hidden non-linearity (the output layer is linear).
    pub activation: Activation,
}

impl EnsembleShape {
    /// Layer widths from input to output.
    pub fn widths(&self) -> Vec<usize> {
        let mut w = vec![self.input_dim];
        w.extend(&self.hidden);
        w.push(self.output_dim);
        w
    }

    /// Multiply-adds of one forward pass of one row through one member.
    pub fn flops_per_row(&self) -> usize {
        let w = self.widths();
        w.windows(2).map(|p| 2 * p[0] * p[1]).sum()
    }
}

/// One layer's parameters for all members: weights `members × in × out`, bias `members × out`.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Input width.
    pub in_dim: usize,
    /// Output width.
    pub out_dim: usize,
    /// Weights, member-major, each member's `in × out` row-major.
    pub weights: Vec<f32>,
    /// Biases, member-major.
    pub bias: Vec<f32>,
}

impl Layer {
    fn zeros(members: usize, in_dim: usize, out_dim: usize) -> Self {
        Self {
            in_dim,
            out_dim,
            weights: vec![0.0; members * in_dim * out_dim],
            bias: vec![0.0; members * out_dim],
        }
    }
}

/// The ensemble's parameters (also used, with the same shapes, for their gradients).
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleMlp {
    shape: EnsembleShape,
    /// Layers from input to output.
    pub layers: Vec<Layer>,
}

/// Buffers of one forward/backward pass over `rows` rows per member.
#[derive(Debug, Clone)]
pub struct Workspace {
    rows: usize,
    // Per layer: the layer's input (the previous activation) and its pre-activation.
    inputs: Vec<Vec<f32>>,
    pre: Vec<Vec<f32>>,
    output: Vec<f32>,
    // Backward scratch: gradient w.r.t. a layer's pre-activation and input.
    d_pre: Vec<f32>,
    d_in: Vec<f32>,
}

impl Workspace {
    /// Buffers for `rows` rows per member.
    pub fn new(shape: &EnsembleShape, rows: usize) -> Self {
        let w = shape.widths();
        let m = shape.members;
        let widest = w.iter().copied().max().unwrap_or(0);
        Self {
            rows,
            inputs: w[..w.len() - 1]
                .iter()
                .map(|&d| vec![0.0; m * rows * d])
                .collect(),
            pre: w[1..].iter().map(|&d| vec![0.0; m * rows * d]).collect(),
            output: vec![0.0; m * rows * shape.output_dim],
            d_pre: vec![0.0; m * rows * widest],
            d_in: vec![0.0; m * rows * widest],
        }
    }

    /// Rows per member.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The last forward pass's output, `members × rows × output_dim`.
    pub fn output(&self) -> &[f32] {
        &self.output
    }
}

/// C = A · B (+ C if `accumulate`), row-major, A `m × k`, B `k × n`, with optional
/// transposes expressed through strides.
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_transposed: bool,
    b: &[f32],
    b_transposed: bool,
    c: &mut [f32],
    accumulate: bool,
) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    let (rsa, csa) = if a_transposed {
        (1, m as isize)
    } else {
        (k as isize, 1)
    };
    let (rsb, csb) = if b_transposed {
        (1, k as isize)
    } else {
        (n as isize, 1)
    };
    // SAFETY: the slices hold at least m×k, k×n and m×n elements (asserted above in debug
    // builds, guaranteed by the callers' shapes), and the strides describe row-major or
    // transposed row-major matrices inside them; c does not alias a or b.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            if accumulate { 1.0 } else { 0.0 },
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

impl EnsembleMlp {
    /// An ensemble with all parameters zero.
    pub fn zeros(shape: EnsembleShape) -> Self {
        let w = shape.widths();
        let layers = w
            .windows(2)
            .map(|p| Layer::zeros(shape.members, p[0], p[1]))
            .collect();
        Self { shape, layers }
    }

    /// Xavier-uniform-like weights from a caller's source of uniform numbers in [0, 1),
    /// biases zero (deterministic for a deterministic source).
    pub fn init(shape: EnsembleShape, mut uniform: impl FnMut() -> f32) -> Self {
        let mut net = Self::zeros(shape);
        for layer in &mut net.layers {
            let limit = (6.0 / (layer.in_dim + layer.out_dim) as f32).sqrt();
            for w in &mut layer.weights {
                *w = (2.0 * uniform() - 1.0) * limit;
            }
        }
        net
    }

    /// The shape.
    pub fn shape(&self) -> &EnsembleShape {
        &self.shape
    }

    /// Parameters in all layers.
    pub fn parameter_count(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.weights.len() + l.bias.len())
            .sum()
    }

    /// Sets every parameter to zero (for reuse as a gradient accumulator).
    pub fn fill_zero(&mut self) {
        for l in &mut self.layers {
            l.weights.fill(0.0);
            l.bias.fill(0.0);
        }
    }

    /// Runs `input` (`members × rows × input_dim`) through every member; the output is in
    /// `ws.output()`. Allocates nothing.
    pub fn forward(&self, input: &[f32], ws: &mut Workspace) {
        let (m, rows) = (self.shape.members, ws.rows);
        assert_eq!(input.len(), m * rows * self.shape.input_dim, "input size");
        ws.inputs[0].copy_from_slice(input);
        let last = self.layers.len() - 1;
        for (li, layer) in self.layers.iter().enumerate() {
            let (din, dout) = (layer.in_dim, layer.out_dim);
            for member in 0..m {
                let x = &ws.inputs[li][member * rows * din..(member + 1) * rows * din];
                let w = &layer.weights[member * din * dout..(member + 1) * din * dout];
                let z = &mut ws.pre[li][member * rows * dout..(member + 1) * rows * dout];
                gemm(rows, din, dout, x, false, w, false, z, false);
                let b = &layer.bias[member * dout..(member + 1) * dout];
                for row in z.chunks_exact_mut(dout) {
                    for (v, bias) in row.iter_mut().zip(b) {
                        *v += bias;
                    }
                }
            }
            // Bias added above; the activation is fused into the copy to the next input.
            if li < last {
                let act = self.shape.activation;
                let (pre, inputs) = (&ws.pre[li], &mut ws.inputs[li + 1]);
                for (o, &z) in inputs.iter_mut().zip(pre) {
                    *o = act.apply(z);
                }
            } else {
                ws.output.copy_from_slice(&ws.pre[li]);
            }
        }
    }

    /// Back-propagates `d_output` (the loss gradient w.r.t. the last forward's output)
    /// through the pass recorded in `ws`. Adds the parameter gradients into `grads` when
    /// given (skip them for a frozen network) and writes the input gradient into `d_input`
    /// when given.
    pub fn backward(
        &self,
        ws: &mut Workspace,
        d_output: &[f32],
        mut grads: Option<&mut EnsembleMlp>,
        d_input: Option<&mut [f32]>,
    ) {
        let (m, rows) = (self.shape.members, ws.rows);
        assert_eq!(
            d_output.len(),
            m * rows * self.shape.output_dim,
            "d_output size"
        );
        let last = self.layers.len() - 1;
        ws.d_in[..d_output.len()].copy_from_slice(d_output);
        for li in (0..self.layers.len()).rev() {
            let layer = &self.layers[li];
            let (din, dout) = (layer.in_dim, layer.out_dim);
            let n_out = m * rows * dout;
            // d(pre-activation) = d(activation) ⊙ f'(pre); the output layer is linear.
            if li == last {
                ws.d_pre[..n_out].copy_from_slice(&ws.d_in[..n_out]);
            } else {
                let act = self.shape.activation;
                for ((dp, &da), &z) in ws.d_pre[..n_out]
                    .iter_mut()
                    .zip(&ws.d_in[..n_out])
                    .zip(&ws.pre[li])
                {
                    *dp = da * act.derivative(z);
                }
            }
            if let Some(g) = grads.as_deref_mut() {
                let gl = &mut g.layers[li];
                for member in 0..m {
                    let x = &ws.inputs[li][member * rows * din..(member + 1) * rows * din];
                    let dz = &ws.d_pre[member * rows * dout..(member + 1) * rows * dout];
                    let gw = &mut gl.weights[member * din * dout..(member + 1) * din * dout];
                    // dW = Xᵀ · dZ
                    gemm(din, rows, dout, x, true, dz, false, gw, true);
                    let gb = &mut gl.bias[member * dout..(member + 1) * dout];
                    for row in dz.chunks_exact(dout) {
                        for (b, d) in gb.iter_mut().zip(row) {
                            *b += d;
                        }
                    }
                }
            }
            let need_input_grad = li > 0 || d_input.is_some();
            if need_input_grad {
                for member in 0..m {
                    let dz = &ws.d_pre[member * rows * dout..(member + 1) * rows * dout];
                    let w = &layer.weights[member * din * dout..(member + 1) * din * dout];
                    let dx = &mut ws.d_in[member * rows * din..(member + 1) * rows * din];
                    // dX = dZ · Wᵀ
                    gemm(rows, dout, din, dz, false, w, true, dx, false);
                }
            }
        }
        if let Some(d_input) = d_input {
            let n = m * rows * self.shape.input_dim;
            d_input.copy_from_slice(&ws.d_in[..n]);
        }
    }
}
