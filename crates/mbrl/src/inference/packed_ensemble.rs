//! [`PackedEnsemble`]: a frozen [`EnsembleMlp`] packed once for one [`Kernel`], and its
//! inference-only forward pass: rows go through all layers in blocks (of [`BLOCK_ROWS`]
//! for the packed kernels, whose activations then stay in L1/L2; of
//! [`PORTABLE_BLOCK_ROWS`] for matrixmultiply, which re-packs both operands on every call),
//! each layer's bias and activation fused into the kernel's store, spread over a
//! [`WorkerPool`]. Allocates nothing per pass.

use std::sync::Mutex;

use crate::inference::kernel::Kernel;
use crate::inference::packed_layer::{Format, PackedLayer};
use crate::inference::tile_output::{Epilogue, Store};
use crate::inference::worker_pool::{WorkerPool, MAX_THREADS};
use crate::model::ensemble_mlp::EnsembleMlp;

/// Rows per block of the packed kernels: a multiple of every tile height (12 and 6).
pub const BLOCK_ROWS: usize = 96;

/// Rows per block of the portable kernel (fewer calls amortise matrixmultiply's packing).
pub const PORTABLE_BLOCK_ROWS: usize = 1024;

/// Fewest rows worth a part of their own on another thread (below, waking a worker costs
/// more than it saves).
pub const MIN_ROWS_PER_PART: usize = 16;

/// The packed network.
#[derive(Debug, Clone)]
pub struct PackedEnsemble {
    kernel: Kernel,
    members: usize,
    input_dim: usize,
    output_dim: usize,
    activation: Epilogue,
    layers: Vec<PackedLayer>,
    widest: usize,
    block_rows: usize,
}

/// One part of a parallel pass: its first row, its output rows, its scratch.
type PartOf<'a> = (usize, &'a mut [f32], &'a mut BlockScratch);

/// One thread's activation buffers for a block (f32 and bf16 ping-pong pairs).
#[derive(Debug, Clone)]
pub struct BlockScratch {
    f32_buffers: [Vec<f32>; 2],
    bf16_buffers: [Vec<u16>; 2],
}

impl PackedEnsemble {
    /// Packs `net` for `kernel`.
    ///
    /// # Panics
    /// If this CPU cannot run `kernel` ([`Kernel::select`] checks a setting first).
    pub fn new(net: &EnsembleMlp, kernel: Kernel) -> Self {
        if let Some(missing) = kernel.missing_feature() {
            panic!("the {kernel} kernel needs {missing}, which this CPU lacks");
        }
        let shape = net.shape();
        let last = net.layers.len() - 1;
        let layers = net
            .layers
            .iter()
            .enumerate()
            .map(|(li, l)| {
                if li == last {
                    return PackedLayer::pack_output(l, shape.members, kernel);
                }
                let bf16 = kernel == Kernel::Avx512Bf16 && li > 0 && l.in_dim % 2 == 0;
                let format = if bf16 { Format::Bf16 } else { Format::F32 };
                PackedLayer::pack(l, shape.members, kernel, format)
            })
            .collect();
        Self {
            kernel,
            members: shape.members,
            input_dim: shape.input_dim,
            output_dim: shape.output_dim,
            activation: match shape.activation.into() {
                Epilogue::Silu if kernel == Kernel::Avx512Bf16 => Epilogue::SiluBf16,
                other => other,
            },
            layers,
            widest: shape.widths().into_iter().max().unwrap_or(0),
            block_rows: if kernel == Kernel::Portable {
                PORTABLE_BLOCK_ROWS
            } else {
                BLOCK_ROWS
            },
        }
    }

    /// The kernel it was packed for.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Buffers for one thread.
    pub fn block_scratch(&self) -> BlockScratch {
        let n = self.block_rows * self.widest;
        BlockScratch {
            f32_buffers: [vec![0.0; n], vec![0.0; n]],
            bf16_buffers: [vec![0; n], vec![0; n]],
        }
    }

    /// Member `member`'s pass over `n` rows of `x` (`n × input_dim`) into `out`
    /// (`n × output_dim`).
    pub fn forward_rows(
        &self,
        member: usize,
        x: &[f32],
        n: usize,
        out: &mut [f32],
        scratch: &mut BlockScratch,
    ) {
        let first = &self.layers[0];
        self.forward_rows_with(member, first, first.bias(member), x, n, out, scratch);
    }

    /// [`PackedEnsemble::forward_rows`] with another first layer and bias: the first layer
    /// of a network whose shared inputs were folded into `first_bias` (its rows then hold
    /// only the other inputs, `first.in_dim` wide).
    #[allow(clippy::too_many_arguments)]
    pub fn forward_rows_with(
        &self,
        member: usize,
        first: &PackedLayer,
        first_bias: &[f32],
        x: &[f32],
        n: usize,
        out: &mut [f32],
        scratch: &mut BlockScratch,
    ) {
        let (din, dout) = (first.in_dim, self.output_dim);
        assert!(member < self.members, "member");
        assert_eq!(first.out_dim, self.layers[0].out_dim, "first layer width");
        assert_eq!(
            first.kernel(),
            self.kernel,
            "first layer packed for another kernel"
        );
        assert!(x.len() >= n * din && out.len() >= n * dout, "forward sizes");
        let mut b0 = 0;
        while b0 < n {
            let nb = self.block_rows.min(n - b0);
            let x = &x[b0 * din..(b0 + nb) * din];
            let out = &mut out[b0 * dout..(b0 + nb) * dout];
            self.block(member, first, first_bias, x, nb, out, scratch);
            b0 += nb;
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn block(
        &self,
        member: usize,
        first: &PackedLayer,
        first_bias: &[f32],
        x: &[f32],
        nb: usize,
        out: &mut [f32],
        s: &mut BlockScratch,
    ) {
        let last = self.layers.len() - 1;
        let [fa, fb] = &mut s.f32_buffers;
        let [ba, bb] = &mut s.bf16_buffers;
        let (mut cur_f, mut nxt_f) = (fa, fb);
        let (mut cur_b, mut nxt_b) = (ba, bb);
        for li in 0..=last {
            let layer = if li == 0 { first } else { &self.layers[li] };
            let ld = layer.out_dim;
            let store = if li == last {
                Store::F32 {
                    ptr: out.as_mut_ptr(),
                    ld,
                }
            } else if self.layers[li + 1].format() == Format::Bf16 {
                Store::Bf16 {
                    ptr: nxt_b.as_mut_ptr(),
                    ld,
                }
            } else {
                Store::F32 {
                    ptr: nxt_f.as_mut_ptr(),
                    ld,
                }
            };
            let (bias, epilogue) = match li {
                0 if li == last => (first_bias, Epilogue::Linear),
                0 => (first_bias, self.activation),
                _ if li == last => (layer.bias(member), Epilogue::Linear),
                _ => (layer.bias(member), self.activation),
            };
            let input: &[f32] = if li == 0 { x } else { cur_f };
            // SAFETY: the kernel runs on this CPU (checked by `new`; `first` has the same
            // one, asserted); the store addresses `out` (nb × output_dim) or a scratch buffer of
            // block_rows × widest ≥ nb × ld elements, distinct from the input; bf16 stores
            // only where the next layer is bf16, i.e. on the bf16 kernel.
            unsafe { layer.run(member, input, cur_b, nb, bias, epilogue, store) };
            std::mem::swap(&mut cur_f, &mut nxt_f);
            std::mem::swap(&mut cur_b, &mut nxt_b);
        }
    }

    /// All members over `rows` rows each: `input` is `members × rows × input_dim`, `output`
    /// `members × rows × output_dim`, split into contiguous parts over the pool's threads
    /// (one [`BlockScratch`] each). Results do not depend on the split: each row's
    /// arithmetic is the same wherever it runs.
    pub fn forward(
        &self,
        input: &[f32],
        rows: usize,
        output: &mut [f32],
        pool: &mut WorkerPool,
        scratch: &mut [BlockScratch],
    ) {
        let (m, din, dout) = (self.members, self.input_dim, self.output_dim);
        assert_eq!(input.len(), m * rows * din, "input size");
        assert_eq!(output.len(), m * rows * dout, "output size");
        let total = m * rows;
        let parts = pool
            .threads()
            .min(scratch.len())
            .min(total.div_ceil(MIN_ROWS_PER_PART))
            .clamp(1, MAX_THREADS);
        // Part p: global rows [p·total/parts, (p+1)·total/parts), member-major; each part
        // owns its slice of the output and a scratch.
        let bound = |p: usize| p * total / parts;
        let mut rest = output;
        let mut scratches = scratch.iter_mut();
        let work: [Mutex<Option<PartOf<'_>>>; MAX_THREADS] = std::array::from_fn(|p| {
            let part = (p < parts).then(|| {
                let (mine, tail) =
                    std::mem::take(&mut rest).split_at_mut((bound(p + 1) - bound(p)) * dout);
                rest = tail;
                let s = scratches
                    .next()
                    .unwrap_or_else(|| unreachable!("parts ≤ scratches"));
                (bound(p), mine, s)
            });
            Mutex::new(part)
        });
        let task = |p: usize| {
            let mut guard = work[p].lock().unwrap_or_else(|e| e.into_inner());
            let Some((r0, out, s)) = guard.as_mut() else {
                return;
            };
            let r1 = *r0 + out.len() / dout;
            let mut r = *r0;
            while r < r1 {
                let (member, row) = (r / rows, r % rows);
                let n = (rows - row).min(r1 - r);
                let x = &input[r * din..(r + n) * din];
                let y = &mut out[(r - *r0) * dout..(r - *r0 + n) * dout];
                self.forward_rows(member, x, n, y, s);
                r += n;
            }
        };
        pool.run(parts, &task);
    }
}
