//! The AVX512-BF16 micro-kernel: like [`crate::inference::avx512::tile`], but the panel and
//! the activations are bf16 pairs along k and each `vdpbf16ps` does two multiply-adds per
//! lane into f32 accumulators.

use std::arch::x86_64::*;

use crate::inference::avx512::{finish, LANES};
use crate::inference::tile_output::{Epilogue, Store};

/// One tile: `M` rows of bf16 activations `a` (row stride `lda` elements, `2 · kpairs` per
/// row) times a panel of `kpairs` bf16 row pairs × 16·V columns (interleaved per column),
/// then the f32 epilogue.
///
/// # Safety
/// The target has AVX-512F, BW, VL and BF16; `a` holds `M` rows of `2 · kpairs` values,
/// `panel` `kpairs · 32 · V` values, and [`finish`]'s conditions hold.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512bf16")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn tile<const M: usize, const V: usize>(
    kpairs: usize,
    a: *const u16,
    lda: usize,
    panel: *const u16,
    bias: *const f32,
    cols: usize,
    epilogue: Epilogue,
    store: Store,
) {
    let mut acc = [[_mm512_setzero_ps(); V]; M];
    for kp in 0..kpairs {
        let mut b = [_mm512_setzero_si512(); V];
        for (v, bv) in b.iter_mut().enumerate() {
            // SAFETY: pair kp of the panel is inside it.
            *bv = unsafe { _mm512_loadu_si512(panel.add((kp * V + v) * 2 * LANES).cast()) };
        }
        for (i, row) in acc.iter_mut().enumerate() {
            // SAFETY: the pair (i, 2kp..2kp+2) of `a` is inside it (read unaligned).
            let pair = unsafe { a.add(i * lda + 2 * kp).cast::<i32>().read_unaligned() };
            // SAFETY: __m512i and __m512bh are both 64-byte vectors; any bits are valid.
            let x: __m512bh = unsafe { std::mem::transmute(_mm512_set1_epi32(pair)) };
            for (r, &bv) in row.iter_mut().zip(&b) {
                // SAFETY: as above.
                let w: __m512bh = unsafe { std::mem::transmute(bv) };
                *r = _mm512_dpbf16_ps(*r, x, w);
            }
        }
    }
    // SAFETY: the caller's conditions.
    unsafe { finish::<M, V>(&acc, bias, cols, epilogue, store) };
}
