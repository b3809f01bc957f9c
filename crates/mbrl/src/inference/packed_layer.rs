//! [`PackedLayer`]: one layer's weights for all members, laid out once for a kernel (column
//! panels as wide as its tile, k-major inside a panel, padded with zeros), and the loop that
//! runs the kernel's tiles over a block of rows.

use crate::inference::kernel::Kernel;
use crate::inference::portable;
use crate::inference::tile_output::{Epilogue, Store};
use crate::model::ensemble_mlp::Layer;

/// The number format of a layer's weights and input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// f32 weights in panels of `lanes`-wide vectors (the portable kernel: row-major).
    F32,
    /// bf16 weights in k-pairs; the layer reads bf16 activations.
    Bf16,
}

/// A layer packed for one kernel.
#[derive(Debug, Clone)]
pub struct PackedLayer {
    kernel: Kernel,
    // An output layer of at most 8 columns on an AVX-512 kernel: packed 8 wide and run on
    // the AVX2 tile (12 rows), whose ymm FMAs go twice as fast as a 16-lane zmm panel that
    // would compute 16 columns for 8 or fewer.
    narrow: bool,
    /// Input width.
    pub in_dim: usize,
    /// Output width.
    pub out_dim: usize,
    format: Format,
    // (first column, width) of each panel; widths are one or two vectors.
    panels: Vec<(usize, usize)>,
    padded_out: usize,
    member_len: usize,
    f32_weights: Vec<f32>,
    bf16_weights: Vec<u16>,
    /// Bias per member, padded to the panels' width.
    bias: Vec<f32>,
}

/// f32 → bf16, round to nearest even (the kernels' rounding of activations).
pub fn bf16(x: f32) -> u16 {
    let bits = x.to_bits();
    ((bits + 0x7FFF + ((bits >> 16) & 1)) >> 16) as u16
}

fn lanes(kernel: Kernel, narrow: bool) -> usize {
    match kernel {
        Kernel::Avx512Bf16 | Kernel::Avx512 if narrow => 8,
        Kernel::Avx512Bf16 | Kernel::Avx512 => 16,
        Kernel::Avx2 => 8,
        Kernel::Portable => 1,
    }
}

/// Rows per tile of the narrow output layer on the AVX2 tile (12 ymm accumulators).
const NARROW_MR: usize = 12;

/// Dispatches a tile to its `M` (rows, 1..=MR) and `V` (vectors per row, 1 or 2) instance.
macro_rules! tile_rows {
    ($tile:ident, $mr:expr, $m:expr, $v:expr, $($arg:expr),*) => {{
        macro_rules! inst {
            ($vv:literal) => {
                match $m {
                    1 => $tile::<1, $vv>($($arg),*),
                    2 => $tile::<2, $vv>($($arg),*),
                    3 => $tile::<3, $vv>($($arg),*),
                    4 => $tile::<4, $vv>($($arg),*),
                    5 => $tile::<5, $vv>($($arg),*),
                    6 => $tile::<6, $vv>($($arg),*),
                    7 => $tile::<7, $vv>($($arg),*),
                    8 => $tile::<8, $vv>($($arg),*),
                    9 => $tile::<9, $vv>($($arg),*),
                    10 => $tile::<10, $vv>($($arg),*),
                    11 => $tile::<11, $vv>($($arg),*),
                    _ => $tile::<12, $vv>($($arg),*),
                }
            };
        }
        debug_assert!((1..=$mr).contains(&$m));
        if $v == 2 { inst!(2) } else { inst!(1) }
    }};
}

/// Runs `$tile` over `$n` rows, `$mr` at a time (the last tile shorter): rows of `$a`
/// (row stride `$k`, `$kloop` steps of the tile's k loop), the rest as [`tile_rows`].
#[cfg(target_arch = "x86_64")]
macro_rules! over_rows {
    ($tile:ident, $mr:expr, $n:expr, $k:expr, $kloop:expr, $a:expr, $v:expr,
     $panel:expr, $bias:expr, $cols:expr, $epilogue:expr, $store:expr) => {{
        let mut i0 = 0;
        while i0 < $n {
            let m = $mr.min($n - i0);
            let a = $a.add(i0 * $k);
            let s = $store.offset(i0, 0);
            tile_rows!($tile, $mr, m, $v, $kloop, a, $k, $panel, $bias, $cols, $epilogue, s);
            i0 += m;
        }
    }};
}

impl PackedLayer {
    /// Packs the layer `l` of `members` members for `kernel` in `format` (bf16 only on the
    /// bf16 kernel and for an even input width).
    pub fn pack(l: &Layer, members: usize, kernel: Kernel, format: Format) -> Self {
        Self::pack_as(l, members, kernel, format, false)
    }

    /// Packs an output layer (f32, stored f32): one of at most 8 columns goes on the
    /// narrow path on the AVX-512 kernels.
    pub fn pack_output(l: &Layer, members: usize, kernel: Kernel) -> Self {
        let narrow = matches!(kernel, Kernel::Avx512 | Kernel::Avx512Bf16) && l.out_dim <= 8;
        Self::pack_as(l, members, kernel, Format::F32, narrow)
    }

    fn pack_as(l: &Layer, members: usize, kernel: Kernel, format: Format, narrow: bool) -> Self {
        let (din, dout) = (l.in_dim, l.out_dim);
        let lanes = lanes(kernel, narrow);
        let mut panels = Vec::new();
        if kernel == Kernel::Portable {
            panels.push((0, dout));
        } else {
            // Two vectors wide, then one; on the AVX-512 kernels a tail of at most 8 columns
            // gets an 8-wide (ymm) panel.
            let ymm_tail = lanes == 16;
            let mut c = 0;
            while c < dout {
                let w = match dout - c {
                    r if r > lanes => 2 * lanes,
                    r if ymm_tail && r <= 8 => 8,
                    _ => lanes,
                };
                panels.push((c, w));
                c += w;
            }
        }
        let padded_out = panels.iter().map(|p| p.1).sum::<usize>();
        let member_len = din * padded_out;
        let at = |m: usize, k: usize, c: usize| {
            if c < dout && k < din {
                l.weights[(m * din + k) * dout + c]
            } else {
                0.0
            }
        };
        let mut f32_weights = Vec::new();
        let mut bf16_weights = Vec::new();
        for m in 0..members {
            for &(c0, w) in &panels {
                match format {
                    Format::F32 => {
                        for k in 0..din {
                            f32_weights.extend((c0..c0 + w).map(|c| at(m, k, c)));
                        }
                    }
                    Format::Bf16 => {
                        for kp in 0..din / 2 {
                            for c in c0..c0 + w {
                                bf16_weights.push(bf16(at(m, 2 * kp, c)));
                                bf16_weights.push(bf16(at(m, 2 * kp + 1, c)));
                            }
                        }
                    }
                }
            }
        }
        let mut bias = vec![0.0; members * padded_out];
        for m in 0..members {
            bias[m * padded_out..m * padded_out + dout]
                .copy_from_slice(&l.bias[m * dout..(m + 1) * dout]);
        }
        Self {
            kernel,
            narrow,
            in_dim: din,
            out_dim: dout,
            format,
            panels,
            padded_out,
            member_len,
            f32_weights,
            bf16_weights,
            bias,
        }
    }

    /// Packs only the input rows `rows` of layer `l` (in that order), in f32: the layer as
    /// it acts on those inputs alone, the others' contribution left to the bias.
    pub fn pack_rows(l: &Layer, members: usize, kernel: Kernel, rows: &[usize]) -> Self {
        let (din, dout) = (l.in_dim, l.out_dim);
        let mut weights = Vec::with_capacity(members * rows.len() * dout);
        for m in 0..members {
            for &r in rows {
                let at = (m * din + r) * dout;
                weights.extend_from_slice(&l.weights[at..at + dout]);
            }
        }
        let sub = Layer {
            in_dim: rows.len(),
            out_dim: dout,
            weights,
            bias: l.bias.clone(),
        };
        Self::pack(&sub, members, kernel, Format::F32)
    }

    /// The kernel it was packed for.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The layer's format.
    pub fn format(&self) -> Format {
        self.format
    }

    /// Member `member`'s bias (padded).
    pub fn bias(&self, member: usize) -> &[f32] {
        &self.bias[member * self.padded_out..(member + 1) * self.padded_out]
    }

    /// Padded output width (what a bias for [`PackedLayer::run`] must hold).
    pub fn padded_out(&self) -> usize {
        self.padded_out
    }

    /// Runs `n` rows through member `member`: `input` is f32 (`n × in_dim`, row stride
    /// `in_dim`) for an f32 layer, `input_bf16` for a bf16 one; `bias` is the padded bias
    /// to add (the member's own, or one with a shared part of the input folded in).
    ///
    /// # Safety
    /// This CPU runs the layer's kernel ([`Kernel::missing_feature`] is `None`); `store`
    /// addresses `n` rows of `out_dim` elements, in bf16 only on the bf16 kernel.
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn run(
        &self,
        member: usize,
        input: &[f32],
        input_bf16: &[u16],
        n: usize,
        bias: &[f32],
        epilogue: Epilogue,
        store: Store,
    ) {
        assert!(bias.len() >= self.padded_out, "bias width");
        match self.format {
            Format::F32 => assert!(input.len() >= n * self.in_dim, "input size"),
            Format::Bf16 => assert!(input_bf16.len() >= n * self.in_dim, "input size"),
        }
        let base = member * self.member_len;
        let mut offset = base;
        for &(c0, w) in &self.panels {
            // SAFETY: the panel's weights, the bias's columns c0.. and the input rows are
            // inside their buffers (asserted above, and by packing); the store's by the
            // caller's condition.
            unsafe {
                let call = PanelCall {
                    n,
                    input,
                    input_bf16,
                    bias: bias.as_ptr().add(c0),
                    cols: w.min(self.out_dim - c0),
                    w,
                    offset,
                    epilogue,
                    store: store.offset(0, c0),
                };
                match self.kernel {
                    Kernel::Portable => portable::layer(
                        n,
                        self.in_dim,
                        self.out_dim,
                        input,
                        &self.f32_weights[base..base + self.member_len],
                        call.bias,
                        epilogue,
                        call.store,
                    ),
                    #[cfg(target_arch = "x86_64")]
                    _ => match self.format {
                        Format::F32 => self.f32_panel(&call),
                        Format::Bf16 => self.bf16_panel(&call),
                    },
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => unreachable!("only the portable kernel is selectable off x86_64"),
                }
            }
            offset += self.in_dim * w;
        }
    }

    /// One panel of an f32 layer through its tile: AVX2's, the narrow output layer's on
    /// the AVX2 tile, the 8-wide ymm tail's, or AVX-512's.
    ///
    /// # Safety
    /// As [`PackedLayer::run`]'s, for the panel `c` describes.
    #[cfg(target_arch = "x86_64")]
    unsafe fn f32_panel(&self, c: &PanelCall<'_>) {
        let k = self.in_dim;
        // SAFETY: the caller's.
        unsafe {
            let (panel, a) = (self.f32_weights.as_ptr().add(c.offset), c.input.as_ptr());
            let (n, bias, cols, epilogue, store) = (c.n, c.bias, c.cols, c.epilogue, c.store);
            if self.kernel == Kernel::Avx2 {
                use crate::inference::avx2::{tile, LANES, MR};
                let v = c.w / LANES;
                over_rows!(tile, MR, n, k, k, a, v, panel, bias, cols, epilogue, store)
            } else if self.narrow {
                use crate::inference::avx2::{tile, LANES};
                let v = c.w / LANES;
                over_rows!(tile, NARROW_MR, n, k, k, a, v, panel, bias, cols, epilogue, store)
            } else if c.w == 8 {
                use crate::inference::avx512_ymm::tile;
                over_rows!(tile, NARROW_MR, n, k, k, a, 1, panel, bias, cols, epilogue, store)
            } else {
                use crate::inference::avx512::{tile, LANES, MR};
                let v = c.w / LANES;
                over_rows!(tile, MR, n, k, k, a, v, panel, bias, cols, epilogue, store)
            }
        }
    }

    /// One panel of a bf16 layer: the 8-wide ymm tail's tile, or AVX512-BF16's.
    ///
    /// # Safety
    /// As [`PackedLayer::run`]'s, for the panel `c` describes.
    #[cfg(target_arch = "x86_64")]
    unsafe fn bf16_panel(&self, c: &PanelCall<'_>) {
        let k = self.in_dim;
        // SAFETY: the caller's.
        unsafe {
            let (panel, a) = (
                self.bf16_weights.as_ptr().add(c.offset),
                c.input_bf16.as_ptr(),
            );
            let (n, bias, cols, epilogue, store) = (c.n, c.bias, c.cols, c.epilogue, c.store);
            let kp = k / 2;
            if c.w == 8 {
                use crate::inference::avx512_ymm::tile_bf16;
                over_rows!(tile_bf16, NARROW_MR, n, k, kp, a, 1, panel, bias, cols, epilogue, store)
            } else {
                use crate::inference::avx512::{LANES, MR};
                use crate::inference::avx512_bf16::tile;
                let v = c.w / LANES;
                over_rows!(tile, MR, n, k, kp, a, v, panel, bias, cols, epilogue, store)
            }
        }
    }
}

/// What one panel's tile loop needs besides the kernel.
#[derive(Clone, Copy)]
struct PanelCall<'a> {
    n: usize,
    input: &'a [f32],
    input_bf16: &'a [u16],
    /// The bias from the panel's first column.
    bias: *const f32,
    /// The panel's real columns (the last panel may be padded).
    cols: usize,
    /// The panel's width.
    w: usize,
    /// Where its weights start.
    offset: usize,
    epilogue: Epilogue,
    /// The store from the panel's first column.
    store: Store,
}
